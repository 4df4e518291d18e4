"""``cablesort bench table1``: gripper pads compared on grasp → lift 10 cm → lateral move 10 cm.

Per scene seed (from 10000 up) :func:`cablesort.pipeline.prepare_scene` settles, renders and
plans the pile once (on the true masks: the oracle; or, with ``masks=MODEL``, on a segmenter's
masks of the rendered image: pixels to physics), and :func:`cablesort.pipeline.run_trial` runs
it for each pad, so both pads see the same scene and the same grasp points. One JSON line per
trial is appended as it ends; a rerun skips trials already in the file.
"""

from __future__ import annotations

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
from cablesort.pipeline import STAGES, TrialCfg, prepare_scene, run_trial
from cablesort.seeds import BENCH_SEED_START

__all__ = [
    "PAPER_TABLE1",
    "summarize_table1",
    "table1_stem",
    "bench_table1",
    "format_table1",
]

PAPER_TABLE1 = {
    "flat": {"grasp": 0.48, "lift": 0.44, "move": 0.38, "slip_disturb": 0.34},
    "eagle_claw": {"grasp": 0.82, "lift": 0.74, "move": 0.68, "slip_disturb": 0.26},
}
FLAGS = STAGES


def table1_stem(masks: str = "gt", errors: str = "realistic") -> str:
    """File stem of a Table I run: ``table1``, plus ``.<masks>`` for a segmenter's masks and
    ``.errors-<preset>`` for an error preset other than ``realistic``."""
    return (
        "table1"
        + (f".{masks}" if masks != "gt" else "")
        + (f".errors-{errors}" if errors != "realistic" else "")
    )


def _seed_job(
    seed: int,
    pads: tuple[str, ...],
    masks: str = "gt",
    checkpoint: str | None = None,
    errors: str = "realistic",
) -> list[dict[str, Any]]:
    if masks != "gt":
        import torch

        torch.set_num_threads(1)  # one process per core
    prep = prepare_scene(seed, cached_segmenter(masks, checkpoint), errors=errors)
    out = []
    for pad in pads:
        r = run_trial(prep, TrialCfg(pad=pad))
        r["target"] = prep.target
        r["masks"] = masks
        out.append(r)
    return out


def bench_table1(
    out: str | Path,
    trials: int = 50,
    seed_start: int = BENCH_SEED_START,
    workers: int = 1,
    pads: tuple[str, ...] = ("flat", "eagle_claw"),
    progress: bool = True,
    run: RunCfg | None = None,
    masks: str = "gt",
    checkpoint: str | None = None,
    errors: str = "realistic",
) -> dict[str, Any]:
    """Run (or resume) Table I; returns the summary also written to ``<stem>.summary.json``.

    ``masks``: ``gt`` (oracle masks) or a registered segmenter planned on from pixels
    (``checkpoint``: its weights, default the shipped ones). ``errors``: the perception-to-action
    error preset (:mod:`cablesort.error_model`; the same draws for both pads). Files:
    ``<stem>.jsonl`` and ``<stem>.summary.json`` with the stem of :func:`table1_stem`.
    """
    if trials < 1:
        raise SpecError("--trials", f"must be >= 1, got {trials}")
    run = (run or RunCfg(workers=workers, progress=progress)).validate()
    error_preset(errors)  # an unknown preset, a missing model or checkpoint fail before physics
    cached_segmenter(masks, checkpoint)
    root = ensure_writable_dir(out)
    stem = table1_stem(masks, errors)
    seeds = list(range(seed_start, seed_start + trials))

    def failed(seed: int, pad: str, message: str) -> dict[str, Any]:
        return {"seed": seed, "pad": pad, "failure": message, **{k: False for k in FLAGS}}

    done = run_seed_jobs(
        root / f"{stem}.jsonl",
        seeds,
        pads,
        lambda r: (r["seed"], r["pad"]),
        _seed_job,
        (pads, masks, checkpoint, errors),
        failed,
        run,
        "table1",
    )
    summary = summarize_table1([done[(s, p)] for s in seeds for p in pads if (s, p) in done], pads)
    summary["hardware"] = hardware()
    summary["environment"] = environment()
    summary["masks"] = masks
    summary["errors"] = errors
    atomic_write_json(root / f"{stem}.summary.json", summary, indent=1)
    return summary


def summarize_table1(rows: list[dict[str, Any]], pads: tuple[str, ...]) -> dict[str, Any]:
    """Rates per pad with 95 % Wilson intervals. grasp, lift and move are over all trials;
    slip_disturb over the trials that held the cable (``n_held``): a cable never held cannot
    slip. Also the count of each outcome (``ok`` or the failed stage) and of each reason
    (:data:`cablesort.pipeline.REASONS`)."""
    summary: dict[str, Any] = {}
    for pad in pads:
        rs = [r for r in rows if r["pad"] == pad]
        held = [r for r in rs if r["grasp"]]
        summary[pad] = {"n": len(rs), "n_held": len(held), "ci95": {}}
        for k in FLAGS:
            pool = held if k == "slip_disturb" else rs
            hits = sum(bool(r[k]) for r in pool)
            summary[pad][k] = round(hits / len(pool), 4) if pool else None
            summary[pad]["ci95"][k] = [round(v, 3) for v in wilson(hits, len(pool))]
        outcomes = Counter((r.get("failure") or "ok").split(":")[0] for r in rs)
        summary[pad]["outcomes"] = dict(outcomes)
        summary[pad]["reasons"] = dict(Counter(r.get("reason", "unknown") for r in rs))
    return summary


def format_table1(summary: dict[str, Any]) -> str:
    """Paper's Table I beside ours (with 95 % Wilson intervals)."""
    lines = [
        f"Table I  (paper | ours [95% CI]; masks: {summary.get('masks', 'gt')}, "
        f"errors: {summary.get('errors', 'none')})",
        f"{'pad':<11}" + "".join(f"{k:>26}" for k in FLAGS),
    ]
    for pad in ("flat", "eagle_claw"):
        if pad not in summary:
            continue
        s = summary[pad]
        cells = "".join(
            f"{PAPER_TABLE1[pad][k]:>8.2f} | "
            + (
                f"{s[k]:.2f} [{s['ci95'][k][0]:.2f},{s['ci95'][k][1]:.2f}]"
                if s[k] is not None
                else f"{'-':>16}"
            )
            for k in FLAGS
        )
        lines.append(f"{pad:<11}{cells}   n={s['n']} (slip/disturb over n_held={s['n_held']})")
    for pad in ("flat", "eagle_claw"):
        if pad in summary:
            lines.append(f"  {pad} outcomes: {summary[pad]['outcomes']}")
            lines.append(f"  {pad} reasons: {summary[pad].get('reasons', {})}")
    return "\n".join(lines)
