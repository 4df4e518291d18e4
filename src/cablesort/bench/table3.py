"""``cablesort bench table3``: straightening stop rules compared on the same lifted cables.

Per scene seed (from 10000 up) :func:`cablesort.pipeline.prepare_scene` settles, renders and
plans the pile once, and :func:`cablesort.straightening.run_straighten` grasps and lifts the
cable once and runs every stop rule from that lifted state. One JSON line per (seed, rule) is
appended as it ends (with its force trace); a rerun skips finished trials.
"""

from __future__ import annotations

import statistics
from collections import Counter
from pathlib import Path
from typing import Any

from cablesort.bench.environment import environment, hardware
from cablesort.bench.runner import RunCfg, run_seed_jobs
from cablesort.bench.stats import wilson
from cablesort.bench.trials import cached_segmenter
from cablesort.error_model import error_preset
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir
from cablesort.pipeline import prepare_scene
from cablesort.seeds import BENCH_SEED_START
from cablesort.straightening import RULES, StraightenCfg, run_straighten

__all__ = ["PAPER_TABLE3", "bench_table3", "summarize_table3", "format_table3", "table3_stem"]

PAPER_TABLE3 = {
    "fixed_distance": {"straighten": 0.60, "sag_mm": 1.3},
    "fixed_force": {"straighten": 0.64, "sag_mm": 0.5},
    "force_jump": {"straighten": 0.78, "sag_mm": 0.3},
}
RATES = ("lifted", "straightened", "placed", "task")


def table3_stem(
    masks: str = "gt", errors: str = "realistic", pad: str = "eagle_claw", fit: bool = False
) -> str:
    """File stem: ``table3``, plus ``.<pad>`` for a pad other than the eagle claw, ``.<masks>``
    for a segmenter's masks, ``.errors-<preset>`` for errors other than ``realistic`` and
    ``.fit`` for the footprint-fitted placement."""
    return (
        "table3"
        + (f".{pad}" if pad != "eagle_claw" else "")
        + (f".{masks}" if masks != "gt" else "")
        + (f".errors-{errors}" if errors != "realistic" else "")
        + (".fit" if fit else "")
    )


def _seed_job(
    seed: int,
    rules: tuple[str, ...],
    masks: str,
    checkpoint: str | None,
    errors: str,
    cfg: StraightenCfg,
) -> list[dict[str, Any]]:
    if masks != "gt":
        import torch

        torch.set_num_threads(1)  # one process per core
    prep = prepare_scene(seed, cached_segmenter(masks, checkpoint), errors=errors)
    rows = run_straighten(prep, rules, cfg)
    for r in rows:
        r["target"], r["masks"] = prep.target, masks
    return rows


def bench_table3(
    out: str | Path,
    trials: int = 50,
    seed_start: int = BENCH_SEED_START,
    workers: int = 1,
    rules: tuple[str, ...] = RULES,
    pad: str = "eagle_claw",
    progress: bool = True,
    run: RunCfg | None = None,
    masks: str = "gt",
    checkpoint: str | None = None,
    errors: str = "realistic",
    cfg: StraightenCfg | None = None,
) -> dict[str, Any]:
    """Run (or resume) Table III; returns the summary also written to ``<stem>.summary.json``.

    ``cfg``: the trial settings (default :class:`StraightenCfg` with ``pad``; its ``pad`` wins
    over the argument). Files: ``<stem>.jsonl`` (one row per trial and rule,
    :func:`run_straighten`'s fields) and ``<stem>.summary.json``, the stem from
    :func:`table3_stem`.
    """
    if trials < 1:
        raise SpecError("--trials", f"must be >= 1, got {trials}")
    run = (run or RunCfg(workers=workers, progress=progress)).validate()
    bad = [r for r in rules if r not in RULES]
    if bad:
        raise SpecError("--rules", f"unknown stop rule {bad[0]!r}; one of {', '.join(RULES)}")
    import dataclasses

    from cablesort.sim.gripper import GripperCfg

    cfg = cfg or StraightenCfg(pad=pad)
    pad = cfg.pad
    GripperCfg(pad=pad).validate()
    cfg.stretch.validate()
    cfg.place.validate()
    error_preset(errors)
    cached_segmenter(masks, checkpoint)  # a missing model or checkpoint fails before any physics
    root = ensure_writable_dir(out)
    stem = table3_stem(masks, errors, pad, cfg.place.fit_footprint)
    seeds = list(range(seed_start, seed_start + trials))

    def failed(seed: int, rule: str, message: str) -> dict[str, Any]:
        return {
            "seed": seed,
            "rule": rule,
            "pad": pad,
            "failure": message,
            "reason": "error",
            "grasp": False,
            **{k: False for k in RATES},
        }

    done = run_seed_jobs(
        root / f"{stem}.jsonl",
        seeds,
        rules,
        lambda r: (r["seed"], r["rule"]),
        _seed_job,
        (rules, masks, checkpoint, errors, cfg),
        failed,
        run,
        "table3",
    )
    rows = [done[(s, r)] for s in seeds for r in rules if (s, r) in done]
    summary = summarize_table3(rows, rules)
    summary.update(
        hardware=hardware(), environment=environment(), masks=masks, errors=errors, pad=pad
    )
    summary["settings"] = dataclasses.asdict(cfg)
    summary["criteria"] = {
        "sag_max_mm": 1000 * cfg.sag_max,
        "tension_max_N": cfg.tension_max,
        "slip_max_mm": 1000 * cfg.slip_max,
        "stretch_speed_mm_s": 1000 * cfg.stretch.speed,
        "max_pull_mm": 1000 * cfg.stretch.max_pull,
        "hold_s": cfg.stretch.hold,
    }
    atomic_write_json(root / f"{stem}.summary.json", summary, indent=1)
    return summary


def _median(vals: list[float]) -> float | None:
    return round(statistics.median(vals), 2) if vals else None


def summarize_table3(rows: list[dict[str, Any]], rules: tuple[str, ...]) -> dict[str, Any]:
    """Per rule: ``straighten`` (= the straightened rate), ``placed`` and ``task`` over all
    trials with 95 % Wilson intervals, ``lifted``; ``sag_mm``: mean vertical sag after the hold
    over the trials still held by both grippers then (``n_sag`` of them), and its median;
    ``sag_perp_mm`` and its median: the same for the 3D distance from the chord (in-plane curl
    included); the
    medians of slack, pull, stop force and peak tension; and the counts of each reason and stop
    reason."""
    summary: dict[str, Any] = {}
    for rule in rules:
        rs = [r for r in rows if r["rule"] == rule]
        n = len(rs)
        s: dict[str, Any] = {"n": n, "ci95": {}}
        for k in RATES:
            hits = sum(bool(r.get(k)) for r in rs)
            s["straighten" if k == "straightened" else k] = round(hits / n, 4) if n else None
            s["ci95"]["straighten" if k == "straightened" else k] = [
                round(v, 3) for v in wilson(hits, n)
            ]
        held = [r for r in rs if r.get("lifted") and r.get("reason") not in ("let_go", None)]
        sags = [r["sag_mm"] for r in held if r.get("sag_mm") is not None]
        s["sag_mm"] = round(statistics.fmean(sags), 2) if sags else None
        s["sag_median_mm"] = _median(sags)
        s["n_sag"] = len(sags)
        perp = [r["sag_perp_mm"] for r in held if r.get("sag_perp_mm") is not None]
        s["sag_perp_mm"] = round(statistics.fmean(perp), 2) if perp else None
        s["sag_perp_median_mm"] = _median(perp)
        lifted = [r for r in rs if r.get("lifted")]
        s["slack_median_mm"] = _median([r["slack_mm"] for r in lifted if "slack_mm" in r])
        s["pull_median_mm"] = _median([r["pull_mm"] for r in lifted if "pull_mm" in r])
        s["stop_force_median_N"] = _median(
            [max(r["stop_force"].values()) for r in lifted if "stop_force" in r]
        )
        s["peak_tension_median_N"] = _median(
            [r["peak_tension"] for r in lifted if "peak_tension" in r]
        )
        s["reasons"] = dict(Counter(r.get("reason", "unknown") for r in rs))
        s["stop_reasons"] = dict(Counter(r["stop_reason"] for r in lifted if "stop_reason" in r))
        summary[rule] = s
    return summary


def format_table3(summary: dict[str, Any]) -> str:
    """Paper's Table III beside ours (95 % Wilson intervals)."""
    lines = [
        f"Table III  (paper | ours [95% CI]; pad {summary.get('pad')}, masks "
        f"{summary.get('masks', 'gt')}, errors {summary.get('errors')})",
        f"{'rule':<15}{'straighten':>28}{'sag mm (mean)':>22}{'placed':>20}{'task':>20}",
    ]
    for rule in RULES:
        if rule not in summary:
            continue
        s, p = summary[rule], PAPER_TABLE3[rule]
        ci = s["ci95"]
        sag = "-" if s["sag_mm"] is None else f"{s['sag_mm']:.1f}"
        lines.append(
            f"{rule:<15}"
            f"{p['straighten']:>8.2f} | {s['straighten']:.2f} "
            f"[{ci['straighten'][0]:.2f},{ci['straighten'][1]:.2f}]"
            f"{p['sag_mm']:>10.1f} | {sag:>6}"
            f"{s['placed']:>14.2f} [{ci['placed'][0]:.2f},{ci['placed'][1]:.2f}]"
            f"{s['task']:>8.2f}   n={s['n']}"
        )
    for rule in RULES:
        if rule in summary:
            s = summary[rule]
            lines.append(
                f"  {rule}: reasons {s['reasons']}; stops {s['stop_reasons']}; 3D sag mean "
                f"{s.get('sag_perp_mm')} mm (median {s.get('sag_perp_median_mm')}); median pull "
                f"{s['pull_median_mm']} mm, stop force {s['stop_force_median_N']} N, peak "
                f"tension {s['peak_tension_median_N']} N, slack {s['slack_median_mm']} mm"
            )
    return "\n".join(lines)
