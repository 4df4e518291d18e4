"""``cablesort bench grouping``: how well geometry alone groups cables, on the true masks.

``+geo`` and ``+chains`` (and fastseg's junction split) lean on one step: the foreground's
skeleton is cut at its junctions and the arms are paired by straight continuation into
*chains*, one per cable as geometry sees it
(:func:`cablesort.structure.continuation.geometric_chains`). This bench feeds that step the
best foreground there is, the union of a dataset's true instance masks, with the image's colour
as ``+geo`` gives it (arms pair by the learned test, :mod:`cablesort.structure.pairing`; or a
model file of your own, or ``"rule"``: the hand rule with its colour check; ``colour=False``:
the hand rule on geometry alone), and scores the chains as instances against the truth, so the
continuation is measured apart from any network:

- ``inst_miou``, ``f1``, ``precision``, ``recall``: the Table II metrics
  (:mod:`cablesort.perception.metrics`) of the chains of at least ``min_area`` px (what an
  instance filter keeps);
- ``false_joins``: chains of which two or more true cables each hold at least 20 % (one chain
  running on through a crossing into another cable, or along a cable lying beside it);
- ``fragmented``: true cables of which two or more chains each cover at least 15 % (a
  continuation that was not made);
- ``ms_per_image``: the chain step's wall time.

An image whose masks cannot be read or scored is listed under ``failed`` with its reason; the
others are scored.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from cablesort.bench.environment import environment, hardware
from cablesort.errors import CableSortError, SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir

__all__ = ["JOIN_SHARE", "FRAG_SHARE", "chain_errors", "bench_grouping", "format_grouping"]

JOIN_SHARE = 0.2
FRAG_SHARE = 0.15


def chain_errors(chains: list[np.ndarray], gt: list[np.ndarray]) -> tuple[int, int]:
    """(false joins, fragmented cables) of ``chains`` against ``gt`` ((H, W) bool masks each):
    chains two or more true cables each hold at least :data:`JOIN_SHARE` of, and true cables
    two or more chains each cover at least :data:`FRAG_SHARE` of."""
    if not chains or not gt:
        return 0, 0
    inter = np.array([[np.logical_and(c, g).sum() for g in gt] for c in chains], float)
    of_chain = inter / np.maximum(inter.sum(axis=1, keepdims=True), 1.0)
    of_cable = inter / np.maximum(np.array([g.sum() for g in gt], float)[None], 1.0)
    joins = int(((of_chain >= JOIN_SHARE).sum(axis=1) >= 2).sum())
    frags = int(((of_cable >= FRAG_SHARE).sum(axis=0) >= 2).sum())
    return joins, frags


def bench_grouping(
    data: str | Path,
    out: str | Path,
    limit: int | None = None,
    min_area: int = 800,
    colour: bool = True,
    pair_model: str = "default",
    fork_pair_widths: float | None = None,
) -> dict[str, Any]:
    """Score the geometric chains of each image's true foreground; writes
    ``DIR/grouping.summary.json`` and returns it.

    Args:
        data: A COCO dataset folder (a cablesort dataset, or your own labelled images).
        out: Output folder.
        limit: Score only the first this many images.
        min_area: Chains smaller than this (px) are not counted as instances.
        colour: Give the chains the image's colour; False: the hand rule on geometry alone
            (the images are then not read).
        pair_model: With colour, the pairing: ``"default"`` (the shipped model), a model file
            (``cablesort pairing``), or ``"rule"`` (the hand rule with its colour check).
        fork_pair_widths: Join two forks joined by a branch of at most this many widths into
            one shallow crossing (:attr:`cablesort.structure.split.SplitCfg.fork_pair_widths`);
            None: ``+geo``'s setting
            (:data:`cablesort.structure.continuation.GEO_SPLIT`), 0: off.

    Raises:
        SpecError: no images in ``data``, or a negative ``fork_pair_widths``.
    """
    from dataclasses import replace

    from cablesort.dataset.reader import load_coco_dir
    from cablesort.io import read_rgb
    from cablesort.perception.instance import instances_from_coco
    from cablesort.perception.metrics import aggregate, score_image
    from cablesort.structure.continuation import GEO_SPLIT, ContinuationCfg, geometric_chains

    items = load_coco_dir(data)[:limit]
    if not items:
        raise SpecError("--data", f"no images in {data}")
    root = ensure_writable_dir(out)
    if fork_pair_widths is None:
        fork_pair_widths = GEO_SPLIT.fork_pair_widths
    if fork_pair_widths < 0:
        raise SpecError("--fork-pair-widths", f"must be 0 (off) or more, got {fork_pair_widths}")
    split = replace(
        GEO_SPLIT,
        pair_model=None if pair_model == "rule" else pair_model,
        fork_pair_widths=fork_pair_widths,
    )
    cfg = ContinuationCfg(split=split)
    scores, failed, times = [], [], []
    joins = frags = n_chains = 0
    for path, anns, _ in items:
        try:
            gt = [i.mask for i in instances_from_coco(anns)]
            rgb = read_rgb(path) if colour and gt else None
            if rgb is not None and rgb.shape[:2] != gt[0].shape:
                raise SpecError(str(path), f"image {rgb.shape[:2]} and masks {gt[0].shape} differ")
            t0 = time.perf_counter()
            chains = geometric_chains(gt, cfg, rgb) if gt else []
            times.append(time.perf_counter() - t0)
            chains = [c for c in chains if int(c.sum()) >= min_area]
            scores.append(score_image(chains, gt))
            j, f = chain_errors(chains, gt)
        except (CableSortError, ValueError) as e:  # one bad image never stops the bench
            failed.append({"image": str(path), "reason": str(e)})
            continue
        joins, frags, n_chains = joins + j, frags + f, n_chains + len(chains)
    s = aggregate(scores)
    summary = {
        "data": str(data),
        "n_images": len(scores),
        "n_cables": int(sum(sc.n_gt for sc in scores)),
        "n_chains": n_chains,
        "inst_miou": s.inst_miou,
        "f1": s.f1,
        "precision": s.precision,
        "recall": s.recall,
        "false_joins": joins,
        "fragmented": frags,
        "ms_per_image": 1000.0 * float(np.mean(times)) if times else 0.0,
        "min_area": min_area,
        "colour": colour,
        "pair_model": pair_model if colour else None,
        "fork_pair_widths": fork_pair_widths,
        "failed": failed,
        "hardware": hardware(),
        "environment": environment(),
    }
    atomic_write_json(root / "grouping.summary.json", summary)
    return summary


def _pairing(summary: dict[str, Any]) -> str:
    """How the arms were paired, in words."""
    if not summary["colour"]:
        return "hand rule, geometry alone"
    m = summary.get("pair_model")
    return "hand rule with colour" if m == "rule" else f"learned pairing: {m}"


def format_grouping(summary: dict[str, Any]) -> str:
    """The summary as a few lines of text."""
    lines = [
        f"geometric chains of the true masks ({_pairing(summary)}; {summary['n_images']} images, "
        f"{summary['n_cables']} cables, {summary['n_chains']} chains):",
        f"  InstmIoU {summary['inst_miou']:.3f}  F1 {summary['f1']:.3f}  "
        f"(precision {summary['precision']:.3f}, recall {summary['recall']:.3f})",
        f"  false joins {summary['false_joins']}  fragmented cables {summary['fragmented']}  "
        f"{summary['ms_per_image']:.1f} ms per image ({summary['hardware']})",
    ]
    if summary["failed"]:
        lines.append(f"  failed: {len(summary['failed'])} images (reasons in the summary)")
    return "\n".join(lines)
