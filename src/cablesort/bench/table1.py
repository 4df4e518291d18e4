"""``cablesort bench table1``: gripper pads compared on grasp → lift 10 cm → lateral move 10 cm.

Per scene seed (from 10000 up) :func:`cablesort.pipeline.prepare_scene` settles, renders and
plans the pile once (on the true masks: the oracle; or, with ``masks=MODEL``, on a segmenter's
masks of the rendered image: pixels to physics), and :func:`cablesort.pipeline.run_trial` runs
it for each pad, so both pads see the same scene and the same grasp points. One JSON line per
trial is appended as it ends; a rerun skips trials already in the file.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import platform
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from cablesort.bench.stats import wilson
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


_SEGMENTERS: dict[tuple[str, str | None], Any] = {}  # one per worker process and model


def _segmenter(masks: str, checkpoint: str | None) -> Any:
    if masks == "gt":
        return None
    if (masks, checkpoint) not in _SEGMENTERS:
        from cablesort.perception.segmenter import get_segmenter

        _SEGMENTERS[masks, checkpoint] = get_segmenter(masks, checkpoint)
    return _SEGMENTERS[masks, checkpoint]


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
    prep = prepare_scene(seed, _segmenter(masks, checkpoint), errors=errors)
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
    if workers < 1:
        raise SpecError("--workers", f"must be >= 1, got {workers}")
    error_preset(errors)  # an unknown preset, a missing model or checkpoint fail before physics
    _segmenter(masks, checkpoint)
    root = ensure_writable_dir(out)
    stem = table1_stem(masks, errors)
    path = root / f"{stem}.jsonl"
    done: dict[tuple[int, str], dict[str, Any]] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
                done[(r["seed"], r["pad"])] = r
            except (ValueError, KeyError):
                continue  # a line cut off by an interruption
    seeds = list(range(seed_start, seed_start + trials))
    todo = [s for s in seeds if any((s, p) not in done for p in pads)]
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="table1", unit="scene", disable=not progress)
    with open(path, "a") as f:

        def write(recs: list[dict[str, Any]]) -> None:
            for r in recs:
                if (r["seed"], r["pad"]) not in done:
                    done[(r["seed"], r["pad"])] = r
                    f.write(json.dumps(r) + "\n")
            f.flush()
            bar.update()

        if workers == 1:
            for s in todo:
                write(_seed_job(s, pads, masks, checkpoint, errors))
        else:
            with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(_seed_job, s, pads, masks, checkpoint, errors): s for s in todo}
                for fu in as_completed(futs):
                    try:
                        write(fu.result())
                    except Exception as e:  # a crashed worker must not lose the others' results
                        write(
                            [
                                {
                                    "seed": futs[fu],
                                    "pad": p,
                                    "failure": f"error: {e}",
                                    **{k: False for k in FLAGS},
                                }
                                for p in pads
                            ]
                        )
    bar.close()
    summary = summarize_table1([done[(s, p)] for s in seeds for p in pads if (s, p) in done], pads)
    summary["hardware"] = f"{platform.machine()} CPU"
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
