"""Post-processing thresholds of fastseg, chosen on the training hold-out (never on val seeds).

The network runs once per hold-out image; the settings (foreground threshold, grouping radius,
centre merge distance, core threshold, smallest piece, smallest instance, splitting masks at
skeleton junctions, merging fragments by geometry) are chosen by
coordinate descent over a grid (each setting in turn, the others held, two sweeps), scored from
the cached outputs by the mean of the three Table II quality metrics (InstmIoU, SemIoU, F1:
InstmIoU alone ignores false-positive instances, which the planner cannot), and the best is
written into a copy of the checkpoint.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from cablesort.dataset.reader import load_training_dir, split_holdout
from cablesort.io import read_rgb
from cablesort.perception.fastseg import FastSeg, instances_from_outputs
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import SegScores, aggregate, score_image
from cablesort.perception.segmenter import PostFilterCfg, merge_fragments

__all__ = ["DEFAULT_GRID", "objective", "tune_fastseg"]

DEFAULT_GRID: dict[str, tuple[float, ...]] = {
    "fg_threshold": (0.4, 0.5),
    "merge_dist": (0.0, 1.5, 2.5),
    "min_piece": (40, 100),
    "min_area": (60, 200, 400, 800),
    "core_threshold": (0.0, 0.8),
    "group_radius": (1.5, 2.0, 2.5),
    "max_half_width": (0.0, 8.0, 12.0),
    "split_junctions": (0.0, 1.0),
    "split_rejoin": (0.0, 0.5, 0.8),
    "geo_merge": (0.0, 1.0),
}


def objective(s: SegScores) -> float:
    """The tuning objective: mean of InstmIoU, SemIoU and F1 (InstmIoU alone ignores false
    positives, which the planner cannot)."""
    return (s.inst_miou + s.sem_iou + s.f1) / 3


def tune_fastseg(
    checkpoint: str | Path,
    data: str | Path,
    out: str | Path,
    val_frac: float = 0.1,
    grid: dict[str, tuple[float, ...]] | None = None,
    limit: int | None = None,
) -> dict[str, Any]:
    """Choose fastseg's post-processing on the last ``val_frac`` of a *training* folder (1: all
    of it, a folder of hold-out images written on their own).

    Writes the checkpoint with the best settings to ``out``; returns the best settings with
    their hold-out scores.

    Raises:
        SpecError: a CableSort folder of validation/benchmark seeds (>= 9000).
    """
    grid = grid or DEFAULT_GRID
    if val_frac >= 1.0:  # a folder of hold-out images only
        hold = load_training_dir(data)[:limit]
    else:
        hold = split_holdout(data, val_frac)[1][:limit]  # the hold-out training validated on
    seg = FastSeg.from_checkpoint(checkpoint)
    cache = []
    for path, anns, _ in hold:
        rgb = read_rgb(path)
        fg, emb = seg.raw(rgb)
        cache.append((rgb, fg, emb, [g.mask for g in instances_from_coco(anns)]))

    def make(p: dict[str, float]):
        return replace(
            seg.cfg,
            fg_threshold=p["fg_threshold"],
            merge_dist=p["merge_dist"],
            min_piece=int(p["min_piece"]),
            core_threshold=p["core_threshold"],
            group_radius=p["group_radius"],
            max_half_width=p["max_half_width"],
            split_rejoin=p["split_rejoin"],
            geo_merge=bool(p["geo_merge"]),
            post=PostFilterCfg(
                seg.cfg.post.min_score,
                int(p["min_area"]),
                seg.cfg.post.dup_iou,
                split_junctions=bool(p["split_junctions"]),
            ),
        )

    def predict(rgb, fg, emb, cfg):
        inst = instances_from_outputs(fg, emb, cfg)
        return merge_fragments(rgb, inst) if cfg.geo_merge else inst

    def score(p: dict[str, float]):
        cfg = make(p)
        return aggregate(
            [
                score_image([i.mask for i in predict(rgb, fg, emb, cfg)], gt)
                for rgb, fg, emb, gt in cache
            ]
        )

    c = seg.cfg
    cur = {
        "fg_threshold": c.fg_threshold,
        "merge_dist": c.merge_dist,
        "min_piece": c.min_piece,
        "core_threshold": c.core_threshold,
        "group_radius": c.group_radius or 1.5 * c.delta_v + 0.5 * (c.delta_d - c.delta_v),
        "min_area": c.post.min_area,
        "max_half_width": c.max_half_width,
        "split_junctions": float(c.post.split_junctions),
        "split_rejoin": c.split_rejoin,
        "geo_merge": float(c.geo_merge),
    }

    a = score(cur)
    best = {**cur, "inst_miou": a.inst_miou, "sem_iou": a.sem_iou, "f1": a.f1, "obj": objective(a)}
    for _ in range(2):
        for key, values in grid.items():
            for v in values:
                if v == cur[key]:
                    continue
                a = score({**cur, key: v})
                if objective(a) > best["obj"]:
                    cur = {**cur, key: v}
                    best = {
                        **cur,
                        "inst_miou": a.inst_miou,
                        "sem_iou": a.sem_iou,
                        "f1": a.f1,
                        "obj": objective(a),
                    }
    best["cfg"] = make(cur)
    tuned = FastSeg(seg.net, best.pop("cfg"), seg.meta)
    meta = {**seg.meta, "tuned_on": [hold[0][2], hold[-1][2]], "tuned": dict(best)}
    from cablesort.perception.checkpoint import save_checkpoint

    save_checkpoint(Path(out), tuned.state(meta))
    return best
