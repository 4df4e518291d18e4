"""``cablesort bench table4``: the whole system, one configuration (:mod:`cablesort.presets`)
per row, on the same scenes and the same error draws.

One trial (the paper's definition) = one scene seed: settle, render, segment with the preset's
model, plan, then pick the planned cable, lift it, stretch it under the preset's stop rule,
carry it to the first lane of the target region and release it. ``grasp`` = the cable was
lifted (held by both grippers, clear of the table, having risen with them); ``straighten`` =
it reached the straightened state before release (Table III's criteria); ``task`` = both, and
it lies placed in the lane after release. All three over all trials.

Presets that share masks, pad and errors share one settle, one plan and one grasp and lift per
seed; each stop rule then runs from the same saved lifted state (as Table III does). The physics
is deterministic, so this is the trial each preset would run alone, at a fraction of the cost.
A pick planned on an instance that shows no cable is carried out like any other; it is scored on
the cable nearest the instance (``target_is_cable`` false).

``--episodes`` runs whole sorting episodes (:func:`cablesort.episode.run_episode`) instead and
reports the scene-clear rate and the cables sorted per episode.

Files (in ``--out``): ``table4.jsonl`` and ``table4.summary.json``; ``table4.episodes.jsonl`` and
``table4.episodes.summary.json``. One JSON line per (seed, config) as it ends; a rerun skips
finished ones.
"""

from __future__ import annotations

import dataclasses
import statistics
from collections import Counter
from pathlib import Path
from typing import Any

from cablesort.bench.environment import environment, hardware
from cablesort.bench.runner import RunCfg, run_seed_jobs
from cablesort.bench.stats import wilson
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir
from cablesort.presets import PRESETS, Preset, get_preset
from cablesort.seeds import BENCH_SEED_START

__all__ = [
    "PAPER_TABLE4",
    "TRIAL_SIM_BUDGET",
    "bench_table4",
    "bench_episodes",
    "summarize_table4",
    "summarize_episodes",
    "format_table4",
    "format_episodes",
]

_M2F = "Mask2Former + Eagle-claw + Force jump"
PAPER_TABLE4: dict[str, dict[str, Any]] = {
    "full": {"row": _M2F, "grasp": 0.78, "straighten": 0.56, "task": 0.48},
    "mask2former": {"row": _M2F, "grasp": 0.78, "straighten": 0.56, "task": 0.48},
    "native_pad": {
        "row": "Mask2Former + Native pad + Force jump",
        "grasp": 0.40,
        "straighten": 0.32,
        "task": 0.30,
    },
    "fixed_distance": {
        "row": "Mask2Former + Eagle-claw + Fixed distance",
        "grasp": 0.68,
        "straighten": 0.40,
        "task": 0.26,
    },
    "fixed_force": {
        "row": "Mask2Former + Eagle-claw + Fixed force",
        "grasp": 0.66,
        "straighten": 0.48,
        "task": 0.42,
    },
    "yolo": {
        "row": "YOLOv8-seg + Eagle-claw + Force jump",
        "grasp": 0.46,
        "straighten": 0.34,
        "task": 0.28,
    },
}
"""The paper's Table IV, keyed by our preset that runs the same configuration (the paper's
system segments with Mask2Former; our ``full`` uses the shipped fastseg, ``mask2former`` is the
paper's row as configured)."""

TRIAL_SIM_BUDGET = 40.0
"""Simulated seconds a Table IV trial may take (grasp, lift, stretch, carry, release); a trial
over it is reported (``over_budget`` in the summary), not cut."""

RATES = ("grasp", "straighten", "placed", "task")


def _presets(configs: tuple[str, ...]) -> tuple[Preset, ...]:
    if not configs:
        raise SpecError("--configs", "name at least one preset")
    ps = tuple(get_preset(c).validate() for c in configs)
    for p in ps:
        p.segmenter()  # a missing model, checkpoint or dependency fails before any physics
    return ps


def _groups(presets: tuple[Preset, ...]) -> dict[tuple[Any, ...], list[Preset]]:
    """Presets by what their picks share: masks, checkpoint, pad and errors."""
    out: dict[tuple[Any, ...], list[Preset]] = {}
    for p in presets:
        out.setdefault((p.masks, p.checkpoint, p.pad, p.errors), []).append(p)
    return out


def _threads(presets: tuple[Preset, ...]) -> None:
    if any(p.masks != "gt" for p in presets):
        import torch

        torch.set_num_threads(1)  # one process per core


def _trial_job(seed: int, presets: tuple[Preset, ...]) -> list[dict[str, Any]]:
    """All presets' trials of one seed."""
    from cablesort.pipeline import capture_scene, nearest_cable, prepare_scene
    from cablesort.straightening import run_straighten

    _threads(presets)
    captured = capture_scene(seed)
    rows: list[dict[str, Any]] = []
    for (masks, _, _, errors), ps in _groups(presets).items():
        prep = prepare_scene(seed, ps[0].segmenter(), errors=errors, captured=captured)
        is_cable = prep.target >= 0 if prep.plan.ok else None  # None: nothing was planned
        if is_cable is False:
            prep = dataclasses.replace(
                prep, target=nearest_cable(prep.masks[prep.plan.target], prep.seg)
            )
        rules = tuple(dict.fromkeys(p.rule for p in ps))
        by_rule = {r["rule"]: r for r in run_straighten(prep, rules, ps[0].straighten_cfg())}
        for p in ps:
            r = dict(by_rule[p.rule])
            r.pop("trace", None)  # Table III keeps the traces
            r["grasp_closed"] = r.pop("grasp")
            r["grasp"] = r.pop("lifted")
            r["straighten"] = r.pop("straightened")
            trial = (r.get("sim_time_lift") or 0.0) + (r.get("sim_time") or 0.0)
            r.update(
                config=p.name,
                masks=masks,
                target=prep.target,
                target_is_cable=is_cable,
                n_instances=len(prep.masks),
                n_cables=prep.scene.n_cables,
                sim_time_trial=round(trial, 2),
            )
            rows.append(r)
    return rows


def _episode_job(seed: int, presets: tuple[Preset, ...], max_steps: int) -> list[dict[str, Any]]:
    """Each preset's whole episode of one seed (traces dropped)."""
    from cablesort.episode import run_episode

    _threads(presets)
    rows = []
    for p in presets:
        rec = run_episode(seed, p.segmenter(), p.episode_cfg(max_steps=max_steps))
        rec.pop("traces", None)
        rec["config"] = p.name
        rows.append(rec)
    return rows


def _in_file(done: dict, presets: tuple[Preset, ...]) -> tuple[str, ...]:
    """The configurations run now and those already in the file (another run, another venv:
    ``yolo`` needs its own), in :data:`PRESETS` order: the summary covers them all."""
    have = {k[1] for k in done} | {p.name for p in presets}
    return tuple(c for c in PRESETS if c in have) + tuple(sorted(have - set(PRESETS)))


def _check(trials: int, workers: int, progress: bool, run: RunCfg | None) -> RunCfg:
    if trials < 1:
        raise SpecError("--trials", f"must be >= 1, got {trials}")
    return (run or RunCfg(workers=workers, progress=progress)).validate()


def bench_table4(
    out: str | Path,
    trials: int = 50,
    seed_start: int = BENCH_SEED_START,
    workers: int = 1,
    configs: tuple[str, ...] = tuple(PRESETS),
    progress: bool = True,
    run: RunCfg | None = None,
) -> dict[str, Any]:
    """Run (or resume) Table IV; returns the summary also written to ``table4.summary.json``
    (``{"<config>": {"grasp", "straighten", "task", "n", ...}}``, every configuration with rows
    for these seeds in the file, not only those run now).

    Raises:
        SpecError: an unknown preset, a bad count, a missing model or checkpoint (before any
            physics).
    """
    run = _check(trials, workers, progress, run)

    def failed(seed: int, config: str, message: str) -> dict[str, Any]:
        return {
            "seed": seed,
            "config": config,
            "failure": message,
            "reason": "error",
            "grasp_closed": False,
            **{k: False for k in RATES},
        }

    return _run_presets(
        out,
        "table4",
        range(seed_start, seed_start + trials),
        _presets(configs),
        _trial_job,
        (),
        failed,
        summarize_table4,
        {"trial_sim_budget_s": TRIAL_SIM_BUDGET},
        run,
    )


def _run_presets(
    out: str | Path,
    stem: str,
    seeds: range,
    presets: tuple[Preset, ...],
    job: Any,
    args: tuple[Any, ...],
    failed: Any,
    summarize: Any,
    extra: dict[str, Any],
    run: RunCfg,
) -> dict[str, Any]:
    """Run ``job(seed, presets, *args)`` for every seed missing a row per preset into
    ``<stem>.jsonl``; summarize every configuration in the file into ``<stem>.summary.json``
    (with ``presets``, ``hardware``, ``seeds`` and ``extra``)."""
    root = ensure_writable_dir(out)
    seeds = list(seeds)
    done = run_seed_jobs(
        root / f"{stem}.jsonl",
        seeds,
        tuple(p.name for p in presets),
        lambda r: (r["seed"], r["config"]),
        job,
        (presets, *args),
        failed,
        run,
        stem.split(".")[-1],
    )
    names = _in_file(done, presets)
    rows = [done[(s, c)] for s in seeds for c in names if (s, c) in done]
    summary = summarize(rows, names)
    summary["presets"] = {c: PRESETS[c].to_dict() for c in names if c in PRESETS}
    summary["hardware"] = hardware()
    summary["environment"] = environment()
    summary["seeds"] = [seeds[0], seeds[-1]]
    summary.update(extra)
    atomic_write_json(root / f"{stem}.summary.json", summary, indent=1)
    return summary


def _median(vals: list[float]) -> float | None:
    return round(statistics.median(vals), 2) if vals else None


def summarize_table4(rows: list[dict[str, Any]], configs: tuple[str, ...]) -> dict[str, Any]:
    """Per config: ``grasp``, ``straighten``, ``placed``, ``task`` over all trials with 95 %
    Wilson intervals, ``n``, the mean vertical sag of the trials still held after the hold,
    trials planned on a false instance, simulated time per trial (mean, max, over budget) and
    the count of each failure reason."""
    summary: dict[str, Any] = {}
    for c in configs:
        rs = [r for r in rows if r.get("config") == c]
        n = len(rs)
        s: dict[str, Any] = {"n": n, "ci95": {}}
        for k in RATES:
            hits = sum(bool(r.get(k)) for r in rs)
            s[k] = round(hits / n, 4) if n else None
            s["ci95"][k] = [round(v, 3) for v in wilson(hits, n)]
        held = [r for r in rs if r.get("grasp") and r.get("reason") != "let_go"]
        sags = [r["sag_mm"] for r in held if r.get("sag_mm") is not None]
        s["sag_mm"] = round(statistics.fmean(sags), 2) if sags else None
        s["sag_median_mm"] = _median(sags)
        s["false_instance"] = sum(
            r.get("target_is_cable") is False and r.get("reason") != "no_plan" for r in rs
        )
        t = [r["sim_time_trial"] for r in rs if r.get("sim_time_trial") is not None]
        s["sim_time_mean_s"] = round(statistics.fmean(t), 2) if t else None
        s["sim_time_max_s"] = round(max(t), 2) if t else None
        s["over_budget"] = sum(v > TRIAL_SIM_BUDGET for v in t)
        s["reasons"] = dict(Counter(r.get("reason", "unknown") for r in rs))
        summary[c] = s
    return summary


def format_table4(summary: dict[str, Any]) -> str:
    """The paper's Table IV beside ours (95 % Wilson intervals)."""
    lines = [
        "Table IV  (paper | ours [95% CI]; the paper's rows use Mask2Former)",
        f"{'config':<16}{'grasp':>26}{'straighten':>26}{'task':>26}   n   sim s mean/max",
    ]
    for c, s in summary.items():
        if not isinstance(s, dict) or "ci95" not in s:
            continue
        p = PAPER_TABLE4.get(c, {})
        cells = []
        for k in ("grasp", "straighten", "task"):
            paper = f"{p[k]:.2f}" if k in p else "  - "
            lo, hi = s["ci95"][k]
            cells.append(f"{paper:>6} | {s[k]:.2f} [{lo:.2f},{hi:.2f}]")
        lines.append(
            f"{c:<16}" + "".join(f"{x:>26}" for x in cells) + f"  {s['n']:>3}   "
            f"{s['sim_time_mean_s']}/{s['sim_time_max_s']}"
        )
    for c, s in summary.items():
        if isinstance(s, dict) and "reasons" in s:
            lines.append(
                f"  {c}: reasons {s['reasons']}; false instances {s['false_instance']}; "
                f"sag {s['sag_mm']} mm; over {TRIAL_SIM_BUDGET:.0f} s: {s['over_budget']}"
            )
    return "\n".join(lines)


def bench_episodes(
    out: str | Path,
    trials: int = 10,
    seed_start: int = BENCH_SEED_START,
    workers: int = 1,
    configs: tuple[str, ...] = ("full",),
    max_steps: int = 8,
    progress: bool = True,
    run: RunCfg | None = None,
) -> dict[str, Any]:
    """Run (or resume) whole sorting episodes; the summary goes to
    ``table4.episodes.summary.json``.

    Raises:
        SpecError: as :func:`bench_table4`, or ``max_steps`` < 1.
    """
    run = _check(trials, workers, progress, run)
    if max_steps < 1:
        raise SpecError("--max-steps", f"must be >= 1, got {max_steps}")

    def failed(seed: int, config: str, message: str) -> dict[str, Any]:
        return {
            "seed": seed,
            "config": config,
            "end": message,
            "steps": [],
            "n_sorted": 0,
            "cleared": False,
            "sorted": [],
        }

    return _run_presets(
        out,
        "table4.episodes",
        range(seed_start, seed_start + trials),
        _presets(configs),
        _episode_job,
        (max_steps,),
        failed,
        summarize_episodes,
        {"max_steps": max_steps},
        run,
    )


def summarize_episodes(rows: list[dict[str, Any]], configs: tuple[str, ...]) -> dict[str, Any]:
    """Per config: ``cleared`` (every cable sorted) with its 95 % interval, mean cables sorted
    per episode and their share of the cables, picks per episode, picks that lifted and that
    placed, cables dragged along, simulated time per episode and the count of each end."""
    summary: dict[str, Any] = {}
    for c in configs:
        rs = [r for r in rows if r.get("config") == c]
        n = len(rs)
        cleared = sum(bool(r.get("cleared")) for r in rs)
        steps = [s for r in rs for s in r.get("steps", [])]
        cables = sum(r.get("n_cables", 0) for r in rs)
        sims = [r["sim_time"] for r in rs if r.get("sim_time") is not None]
        summary[c] = {
            "n": n,
            "cleared": round(cleared / n, 4) if n else None,
            "cleared_ci95": [round(v, 3) for v in wilson(cleared, n)],
            "sorted_per_episode": round(statistics.fmean(r.get("n_sorted", 0) for r in rs), 2)
            if n
            else None,
            "sorted_share": round(sum(r.get("n_sorted", 0) for r in rs) / cables, 4)
            if cables
            else None,
            "picks_per_episode": round(len(steps) / n, 2) if n else None,
            "picks_lifted": sum(bool(s.get("lifted")) for s in steps),
            "picks_placed": sum(bool(s.get("placed")) for s in steps),
            "picks": len(steps),
            "dragged": sum(len(s.get("dragged", [])) for s in steps),
            "fell_back": sum(bool(s.get("fell_back")) for s in steps),
            "sim_time_mean_s": round(statistics.fmean(sims), 1) if sims else None,
            "ends": dict(Counter(str(r.get("end", "?")).split(":")[0] for r in rs)),
        }
    return summary


def format_episodes(summary: dict[str, Any]) -> str:
    """One line per config."""
    lines = ["Episodes (whole sorting runs)"]
    for c, s in summary.items():
        if not isinstance(s, dict) or "cleared" not in s:
            continue
        lo, hi = s["cleared_ci95"]
        lines.append(
            f"{c:<16} cleared {s['cleared']:.2f} [{lo:.2f},{hi:.2f}]  sorted/episode "
            f"{s['sorted_per_episode']} ({s['sorted_share']:.0%} of cables)  picks/episode "
            f"{s['picks_per_episode']} (lifted {s['picks_lifted']}, placed {s['picks_placed']} "
            f"of {s['picks']}; dragged {s['dragged']}, fell back {s['fell_back']})  "
            f"{s['sim_time_mean_s']} s simulated  n={s['n']}  ends {s['ends']}"
        )
    return "\n".join(lines)
