"""One runner for every robot bench: independent jobs (one scene seed each) run in worker
processes (or on a Ray cluster), each job's rows appended to the bench's JSONL as it ends.

A job is a plain, picklable call ``job(seed, *args) -> list[row]`` (one row per variant: pad,
stop rule, configuration). The runner guarantees:

- **Resume.** Rows already in the file are not run again; a line cut off by an interruption is
  ignored; a key is never written twice.
- **Failures become rows.** A job that raises, a worker process that dies (killed, out of
  memory, a segfault) and a job past ``time_limit`` each become failed rows with their reason
  (``failed(seed, variant, message)``), and the run goes on. A job whose worker died is retried
  ``retries`` times (default once) in a fresh worker before it is recorded failed: a killed
  worker is usually not the job's fault.
- **Ctrl-C** stops every worker (no orphans), keeps what was written, and re-raises.
- **Progress** shows jobs done, failures so far and the estimated time left.
- Every row gets ``job_wall_s``: the wall time of the job that made it (all its variants).

Backends: ``pool`` (default; ``workers`` spawned processes, each running one job at a time;
``workers=1`` without a time limit runs in this process), ``ray`` (``ray.init(address)``, or a
local instance with ``workers`` CPUs; install ``cablesort[ray]``; on a cluster every node needs
cablesort installed).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import signal
import time
from collections import deque
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cablesort.errors import CableSortError, SpecError

__all__ = ["RunCfg", "BACKENDS", "load_rows", "run_seed_jobs"]

Row = dict[str, Any]
BACKENDS = ("pool", "ray")


@dataclass(frozen=True)
class RunCfg:
    """How a bench's jobs are run.

    Attributes:
        workers: Processes (pool) or CPUs of a local Ray instance.
        backend: ``pool`` or ``ray``.
        address: Ray cluster address (``ray.init(address=...)``); None: a local instance.
        time_limit: Wall seconds a job may take before it is stopped and recorded failed
            (None: no limit).
        retries: Times a job whose worker died is run again before it is recorded failed.
        progress: Show a progress bar.
    """

    workers: int = 1
    backend: str = "pool"
    address: str | None = None
    time_limit: float | None = None
    retries: int = 1
    progress: bool = True

    def validate(self) -> RunCfg:
        """Raise :class:`SpecError` naming the first impossible field."""
        if self.workers < 1:
            raise SpecError("--workers", f"must be >= 1, got {self.workers}")
        if self.backend not in BACKENDS:
            raise SpecError("--backend", f"one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.time_limit is not None and self.time_limit <= 0:
            raise SpecError("--time-limit", f"must be > 0 s, got {self.time_limit}")
        if self.retries < 0:
            raise SpecError("retries", f"must be >= 0, got {self.retries}")
        if self.address is not None and self.backend != "ray":
            raise SpecError("--address", "only with --backend ray")
        return self


def load_rows(path: Path, key: Callable[[Row], Hashable]) -> dict[Hashable, Row]:
    """Rows already in a JSONL file, by ``key``; a line cut off by an interruption is skipped."""
    done: dict[Hashable, Row] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
                done[key(r)] = r
            except (ValueError, KeyError, TypeError):
                continue
    return done


class _Sink:
    """Appends rows to the JSONL file once per key; counts and shows progress."""

    def __init__(
        self,
        path: Path,
        key: Callable[[Row], Hashable],
        done: dict[Hashable, Row],
        total: int,
        cfg: RunCfg,
        desc: str,
    ) -> None:
        from tqdm import tqdm

        self.done = done  # the rows already in the file (load_rows)
        self.key = key
        self.failures = 0
        last = b"\n"
        if path.exists() and path.stat().st_size:
            with open(path, "rb") as f:
                f.seek(-1, 2)
                last = f.read(1)
        self.f = open(path, "a")  # noqa: SIM115 - closed in close()
        if last != b"\n":  # a cut-off last line would glue onto the next row
            self.f.write("\n")
        self.bar = tqdm(total=total, desc=desc, unit="job", disable=not cfg.progress)

    def write(self, rows: list[Row], failed: bool = False, wall: float | None = None) -> None:
        for r in rows:
            k = self.key(r)
            if wall is not None:
                r["job_wall_s"] = round(wall, 2)  # the whole job's, shared by its rows
            if k not in self.done:
                self.done[k] = r
                self.f.write(json.dumps(r) + "\n")
        self.f.flush()
        self.failures += failed
        self.bar.set_postfix(failed=self.failures)
        self.bar.update()

    def close(self) -> None:
        self.bar.close()
        self.f.close()


def run_seed_jobs(
    path: Path,
    seeds: list[int],
    variants: tuple[str, ...],
    key: Callable[[Row], Hashable],
    job: Callable[..., list[Row]],
    args: tuple[Any, ...],
    failed: Callable[[int, str, str], Row],
    run: RunCfg | None = None,
    desc: str = "trials",
) -> dict[Hashable, Row]:
    """Run ``job(seed, *args)`` for every seed missing a row for some variant; append its rows.

    Args:
        path: The bench's JSONL file (appended to).
        seeds: Scene seeds.
        variants: What each seed is run for; ``key(row) == (seed, variant)``.
        key: A row's identity.
        job: Picklable (module-level) function returning one row per variant.
        args: Its further arguments (picklable).
        failed: ``failed(seed, variant, message)``: the row of a job that raised, died or ran
            out of time.
        run: How to run (default: one job at a time in this process).
        desc: Progress label.

    Returns:
        Every row now in the file, by key.
    """
    cfg = (run or RunCfg()).validate()
    done = load_rows(path, key)
    todo = [s for s in seeds if any((s, v) not in done for v in variants)]
    sink = _Sink(path, key, done, len(todo), cfg, desc)

    def fail(seed: int, message: str) -> None:
        sink.write([failed(seed, v, message) for v in variants], failed=True)

    try:
        if cfg.backend == "ray":
            _run_ray(todo, job, args, cfg, sink, fail)
        elif cfg.workers == 1 and cfg.time_limit is None:
            for s in todo:
                t0 = time.monotonic()
                try:
                    sink.write(job(s, *args), wall=time.monotonic() - t0)
                except Exception as e:  # noqa: BLE001 - a job's bug must not stop the run
                    fail(s, f"error: {type(e).__name__}: {e}")
        else:
            _run_pool(todo, job, args, cfg, sink, fail)
    finally:
        sink.close()
    return sink.done


# ----------------------------------------------------------------------------- process pool


def _worker_main(conn: Any, job: Callable[..., list[Row]], args: tuple[Any, ...]) -> None:
    """A worker: run the seeds it is sent, one at a time, until it gets None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us on Ctrl-C
    conn.send(("ready", None, None))  # bootstrapped: a death from now on is a job's
    while True:
        seed = conn.recv()
        if seed is None:
            return
        try:
            conn.send(("ok", seed, job(seed, *args)))
        except Exception as e:  # noqa: BLE001
            conn.send(("error", seed, f"error: {type(e).__name__}: {e}"))


class _Slot:
    """One worker process and the job it runs."""

    def __init__(self, ctx: Any, job: Callable[..., list[Row]], args: tuple[Any, ...]) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, job, args), daemon=True)
        self.proc.start()
        child.close()
        self.seed: int | None = None
        self.t0 = 0.0
        self.started = False  # it said "ready"

    def give(self, seed: int) -> None:
        self.conn.send(seed)
        self.seed, self.t0 = seed, time.monotonic()

    def stop(self, force: bool = False) -> None:
        if self.proc.is_alive():
            if force:
                self.proc.kill()
            else:
                try:
                    self.conn.send(None)
                except OSError:
                    self.proc.kill()
        self.proc.join(timeout=5 if not force else None)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


def _run_pool(todo, job, args, cfg: RunCfg, sink: _Sink, fail) -> None:
    from multiprocessing.connection import wait

    if not todo:
        return
    ctx = mp.get_context("spawn")
    pending = deque(todo)
    tries: dict[int, int] = {}
    slots = [_Slot(ctx, job, args) for _ in range(min(cfg.workers, len(todo)))]
    try:
        while pending or any(s.seed is not None for s in slots):
            for s in slots:
                if s.seed is None and pending:
                    s.give(pending.popleft())
            busy = [s for s in slots if s.seed is not None]
            ready = wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=1.0)
            for i, s in enumerate(slots):
                if s.seed is None:
                    continue
                if s.conn in ready:
                    try:
                        status, seed, payload = s.conn.recv()
                    except (EOFError, OSError):
                        status = "died"
                    else:
                        if status == "ready":
                            s.started = True
                            continue
                        s.seed = None
                        if status == "ok":
                            sink.write(payload, wall=time.monotonic() - s.t0)
                        else:
                            fail(seed, payload)
                        continue
                if not s.proc.is_alive():
                    seed, code = s.seed, s.proc.exitcode
                    if not s.started:
                        raise CableSortError(
                            f"worker processes die before they start (exit code {code}); a "
                            "script that runs a bench with --workers > 1 needs the "
                            "`if __name__ == '__main__':` guard (workers are spawned and "
                            "import it again)"
                        )
                    s.stop(force=True)
                    slots[i] = _Slot(ctx, job, args)
                    tries[seed] = tries.get(seed, 0) + 1
                    if tries[seed] <= cfg.retries:
                        pending.appendleft(seed)  # retried in a fresh worker
                    else:
                        fail(seed, f"worker_died: exit code {code} (tried {tries[seed]}x)")
                elif cfg.time_limit is not None and time.monotonic() - s.t0 > cfg.time_limit:
                    seed = s.seed
                    s.stop(force=True)
                    slots[i] = _Slot(ctx, job, args)
                    fail(seed, f"time_limit: stopped after {cfg.time_limit:g} s")
    finally:  # normal end, Ctrl-C or any error: no worker outlives the run
        for s in slots:
            s.stop(force=s.seed is not None)


# ----------------------------------------------------------------------------- Ray


def _ray_call(job: Callable[..., list[Row]], seed: int, args: tuple[Any, ...]) -> list[Row]:
    return job(seed, *args)


def _run_ray(todo, job, args, cfg: RunCfg, sink: _Sink, fail) -> None:
    try:
        import ray
    except ImportError as e:
        raise SpecError("--backend", "ray is not installed: pip install 'cablesort[ray]'") from e
    if not todo:
        return
    started_here = not ray.is_initialized()
    if started_here:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if cfg.address is None:
            kw["num_cpus"] = cfg.workers
        ray.init(address=cfg.address, **kw)
    remote = ray.remote(num_cpus=1, max_retries=cfg.retries)(_ray_call)
    pending = deque(todo)
    running: dict[Any, tuple[int, float]] = {}
    width = cfg.workers if cfg.address is None else max(int(ray.cluster_resources()["CPU"]), 1)
    try:
        while pending or running:
            while pending and len(running) < width:  # at most one job per CPU in flight
                s = pending.popleft()
                running[remote.remote(job, s, args)] = (s, time.monotonic())
            ready, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
            for ref in ready:
                seed, t0 = running.pop(ref)
                try:
                    sink.write(ray.get(ref), wall=time.monotonic() - t0)
                except ray.exceptions.RayTaskError as e:
                    cause = e.cause if getattr(e, "cause", None) is not None else e
                    fail(seed, f"error: {type(cause).__name__}: {cause}")
                except ray.exceptions.RayError as e:  # worker crashed past its retries
                    fail(seed, f"worker_died: {type(e).__name__}")
            if cfg.time_limit is not None:
                now = time.monotonic()
                for ref, (seed, t0) in list(running.items()):
                    if now - t0 > cfg.time_limit:
                        ray.cancel(ref, force=True)
                        running.pop(ref)
                        fail(seed, f"time_limit: stopped after {cfg.time_limit:g} s")
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
