"""The bench runner: resumes, never records a trial twice, turns raising, killed and overdue
jobs into failed rows, and gives the same rows on a local Ray instance."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

import runner_jobs as jobs
from cablesort.bench.runner import RunCfg, run_seed_jobs
from cablesort.errors import SpecError

VARIANTS = ("a", "b")


def key(r):
    return (r["seed"], r["v"])


def failed(seed, v, message):
    return {"seed": seed, "v": v, "failure": message}


def _rows(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def _run(path, job, args=(), seeds=range(6), **kw):
    return run_seed_jobs(
        path, list(seeds), VARIANTS, key, job, args, failed, RunCfg(progress=False, **kw)
    )


def _once_each(path: Path, seeds) -> dict:
    rows = _rows(path)
    keys = [key(r) for r in rows]
    assert sorted(keys) == sorted((s, v) for s in seeds for v in VARIANTS)  # exactly once
    return {key(r): r for r in rows}


def test_a_raising_trial_becomes_a_failed_row_and_the_run_goes_on(tmp_path):
    for workers in (1, 2):
        path = tmp_path / f"r{workers}.jsonl"
        done = _run(path, jobs.raises_on_3, workers=workers)
        rows = _once_each(path, range(6))
        assert "a bug in trial 3" in rows[3, "a"]["failure"] and len(done) == 12
        assert all("failure" not in r for k, r in rows.items() if k[0] != 3)


def test_a_killed_worker_is_retried_once_and_a_rerun_records_nothing_twice(tmp_path):
    path = tmp_path / "t.jsonl"
    _run(path, jobs.killed_once, (str(tmp_path),), workers=2)
    rows = _once_each(path, range(6))
    assert "failure" not in rows[2, "a"]  # its second try, in a fresh worker, went through
    _run(path, jobs.killed_once, (str(tmp_path),), workers=2)  # rerun: nothing left to do
    _once_each(path, range(6))


def test_a_worker_killed_past_its_retries_is_a_failed_row(tmp_path):
    path = tmp_path / "t.jsonl"
    _run(path, jobs.killed_once, (str(tmp_path),), workers=2, retries=0)
    rows = _once_each(path, range(6))
    assert rows[2, "a"]["failure"].startswith("worker_died")
    _run(path, jobs.killed_once, (str(tmp_path),), workers=2, retries=0)
    _once_each(path, range(6))  # the rerun does not record seed 2 again


def test_a_job_past_the_time_limit_is_stopped_and_recorded(tmp_path):
    path = tmp_path / "t.jsonl"
    t0 = time.monotonic()
    _run(path, jobs.slow_on_1, workers=2, time_limit=3.0)
    assert time.monotonic() - t0 < 30  # it did not wait the 60 s out
    rows = _once_each(path, range(6))
    assert rows[1, "b"]["failure"].startswith("time_limit")


def test_a_run_killed_mid_way_resumes_without_duplicates(tmp_path):
    path = tmp_path / "t.jsonl"
    here, out = str(Path(__file__).parent), str(path)
    code = (
        f"import sys; sys.path.insert(0, {here!r})\n"
        "import runner_jobs as jobs\n"
        "from cablesort.bench.runner import RunCfg, run_seed_jobs\n"
        f"run_seed_jobs(__import__('pathlib').Path({out!r}), list(range(40)), ('a', 'b'),\n"
        "    lambda r: (r['seed'], r['v']), jobs.ok, (0.2,), lambda s, v, m: {},\n"
        "    RunCfg(workers=2, progress=False))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not path.exists() or len(_rows(path)) < 6):
        time.sleep(0.2)
    proc.kill()  # the whole run dies at once, workers and all
    proc.wait()
    partial = len(_rows(path))
    assert 6 <= partial < 80
    _run(path, jobs.ok, (0.0,), seeds=range(40), workers=2)
    _once_each(path, range(40))


def test_impossible_run_settings_are_clear_errors():
    with pytest.raises(SpecError, match="--workers"):
        RunCfg(workers=0).validate()
    with pytest.raises(SpecError, match="--backend"):
        RunCfg(backend="slurm").validate()
    with pytest.raises(SpecError, match="--address"):
        RunCfg(address="ray://x:10001").validate()


def test_the_ray_backend_gives_the_same_rows(tmp_path):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'cablesort[ray]')")
    path = tmp_path / "ray.jsonl"
    here = str(Path(__file__).parent)  # Ray's workers import the toy jobs from here
    ray.init(num_cpus=2, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": here}})
    try:
        _run(path, jobs.raises_on_3, workers=2, backend="ray")
    finally:
        ray.shutdown()
    rows = _once_each(path, range(6))
    assert "a bug in trial 3" in rows[3, "a"]["failure"]
    assert all("failure" not in r for k, r in rows.items() if k[0] != 3)


def test_ctrl_c_stops_every_worker_and_keeps_what_was_written(tmp_path):
    import os
    import signal

    path = tmp_path / "t.jsonl"
    here, out = str(Path(__file__).parent), str(path)
    code = (
        "import signal, sys\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"sys.path.insert(0, {here!r})\n"
        "import runner_jobs as jobs\n"
        "from cablesort.bench.runner import RunCfg, run_seed_jobs\n"
        "if __name__ == '__main__':\n"
        "    try:\n"
        f"        run_seed_jobs(__import__('pathlib').Path({out!r}), list(range(200)),\n"
        "            ('a', 'b'), lambda r: (r['seed'], r['v']), jobs.ok, (0.3,),\n"
        "            lambda s, v, m: {}, RunCfg(workers=2, progress=False))\n"
        "    except KeyboardInterrupt:\n"
        "        sys.exit(130)\n"
    )
    script = tmp_path / "run.py"
    script.write_text(code)
    proc = subprocess.Popen([sys.executable, str(script)])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not path.exists() or len(_rows(path)) < 6):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130
    rows = _rows(path)
    assert 6 <= len(rows) < 400
    for pid in {r["pid"] for r in rows if "pid" in r}:  # no worker outlives the run
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    _run(path, jobs.ok, (0.0,), seeds=range(200), workers=2)
    _once_each(path, range(200))


def test_workers_that_cannot_start_are_one_clear_error(tmp_path):
    path = tmp_path / "t.jsonl"
    here, out = str(Path(__file__).parent), str(path)
    script = tmp_path / "no_guard.py"  # no __main__ guard: every spawned worker dies at import
    script.write_text(
        f"import sys; sys.path.insert(0, {here!r})\n"
        "import runner_jobs as jobs\n"
        "from cablesort.bench.runner import RunCfg, run_seed_jobs\n"
        "from cablesort.errors import CableSortError\n"
        "try:\n"
        f"    run_seed_jobs(__import__('pathlib').Path({out!r}), list(range(20)), ('a', 'b'),\n"
        "        lambda r: (r['seed'], r['v']), jobs.ok, (0.0,), lambda s, v, m: {},\n"
        "        RunCfg(workers=2, progress=False))\n"
        "except CableSortError as e:\n"
        "    print('ERROR', e)\n"
        "    sys.exit(2)\n"
    )
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "__main__" in r.stdout.splitlines()[-1]
    assert not path.exists() or not _rows(path)  # nothing recorded as failed trials
