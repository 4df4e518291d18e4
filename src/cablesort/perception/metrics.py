"""Segmentation metrics of Table II (definitions: docs/metrics.md).

- SemIoU: per image, IoU of the union of predicted masks with the union of true masks (1 when
  both are empty); averaged over images.
- InstmIoU: predicted and true instances matched one-to-one by mask IoU (Hungarian); the mean
  IoU over all true instances, an unmatched true instance counting 0.
- F1: detection F1 with one-to-one matches at IoU >= 0.5 (the paper does not define its F1).
  The matches are a maximum one-to-one matching on the thresholded IoU matrix
  (:func:`matches_at`), not InstmIoU's matching thresholded afterwards: the matching that
  maximises total IoU can pair every prediction with a mask it overlaps below 0.5 while another
  pairing has a match above it.

Diagnostics (not in the paper): :func:`ideal_grouping` splits a model's errors into foreground
errors and grouping errors: the InstmIoU its predicted foreground would reach with a perfect
split into instances. :func:`luma_gaps` and :func:`by_luma_gap` say which cables are lost: the
matched IoU of each true cable against how far its brightness lies from that of the closest in
brightness of the cables it touches (what a monochrome image leaves to tell them apart).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = [
    "iou_matrix",
    "matches_at",
    "ImageScore",
    "score_image",
    "SegScores",
    "aggregate",
    "ideal_grouping",
    "luma_gaps",
    "LUMA_BINS",
    "by_luma_gap",
]


def iou_matrix(pred: list[np.ndarray], gt: list[np.ndarray]) -> np.ndarray:
    """(len(pred), len(gt)) mask IoUs."""
    if not pred or not gt:
        return np.zeros((len(pred), len(gt)))
    P = np.stack([p.ravel() for p in pred]).astype(np.float32)
    G = np.stack([g.ravel() for g in gt]).astype(np.float32)
    inter = P @ G.T
    union = P.sum(1)[:, None] + G.sum(1)[None, :] - inter
    return inter / np.maximum(union, 1.0)


def matches_at(iou: np.ndarray, thr: float = 0.5) -> int:
    """Most one-to-one pairs with IoU >= ``thr`` (maximum bipartite matching).

    Args:
        iou: (n_pred, n_gt) mask IoUs.
        thr: IoU a pair needs to count.

    Returns:
        The number of true positives.
    """
    if not iou.size:
        return 0
    ok = (iou >= thr).astype(np.float64)
    r, c = linear_sum_assignment(-ok)
    return int(ok[r, c].sum())


@dataclass(frozen=True)
class ImageScore:
    """Per-image parts of the metrics."""

    sem_iou: float
    matched_ious: list[float]  # one per true instance (0 if unmatched)
    tp: int
    n_pred: int
    n_gt: int


def score_image(pred: list[np.ndarray], gt: list[np.ndarray], thr: float = 0.5) -> ImageScore:
    """Score one image's predicted masks against its true masks."""
    pu = np.logical_or.reduce(pred) if pred else None
    gu = np.logical_or.reduce(gt) if gt else None
    if pu is None and gu is None:
        sem = 1.0
    elif pu is None or gu is None:
        sem = 0.0
    else:
        sem = float(np.logical_and(pu, gu).sum() / max(np.logical_or(pu, gu).sum(), 1))
    M = iou_matrix(pred, gt)
    ious = [0.0] * len(gt)
    if M.size:
        r, c = linear_sum_assignment(-M)
        for i, j in zip(r, c, strict=True):
            ious[j] = float(M[i, j])
    return ImageScore(sem, ious, matches_at(M, thr), len(pred), len(gt))


@dataclass(frozen=True)
class SegScores:
    """Dataset-level metrics."""

    sem_iou: float
    inst_miou: float
    f1: float
    precision: float
    recall: float
    n_images: int
    extra: dict = field(default_factory=dict)


def aggregate(scores: list[ImageScore]) -> SegScores:
    """Combine per-image scores (SemIoU averaged over images; the rest pooled)."""
    if not scores:
        return SegScores(0.0, 0.0, 0.0, 0.0, 0.0, 0)
    ious = [v for s in scores for v in s.matched_ious]
    tp = sum(s.tp for s in scores)
    n_pred = sum(s.n_pred for s in scores)
    n_gt = sum(s.n_gt for s in scores)
    prec = tp / n_pred if n_pred else 0.0
    rec = tp / n_gt if n_gt else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return SegScores(
        float(np.mean([s.sem_iou for s in scores])),
        float(np.mean(ious)) if ious else 0.0,
        f1,
        prec,
        rec,
        len(scores),
    )


def ideal_grouping(pred: list[np.ndarray], gt: list[np.ndarray]) -> list[np.ndarray]:
    """The predicted foreground (union of ``pred``, (H, W) bool masks) grouped by the truth:
    each predicted pixel goes to the true instance it lies on; a pixel off every true instance
    goes to the nearest one if its connected foreground piece touches a true instance, and is
    left out (a separate false positive, which InstmIoU does not count) if not. Scored with
    :func:`score_image` it gives the InstmIoU of this foreground under ideal grouping: about
    ``ideal - actual`` is lost to grouping and ``1 - ideal`` to the foreground. (Not a strict
    bound: a model that cuts a fringe off into its own instance can score slightly above it.)

    Returns:
        One (H, W) bool mask per true instance (empty list when there is none).
    """
    if not gt:
        return []
    if not pred:
        return [np.zeros_like(g) for g in gt]
    from scipy import ndimage

    fg = np.logical_or.reduce(pred)
    lab = np.zeros(fg.shape, np.int32)
    for k, g in enumerate(gt, start=1):
        lab[g] = k
    pieces, n = ndimage.label(fg, structure=np.ones((3, 3)))
    touching = np.zeros(n + 1, bool)
    touching[np.unique(pieces[fg & (lab > 0)])] = True
    fg &= touching[pieces]
    _, (ri, ci) = ndimage.distance_transform_edt(lab == 0, return_indices=True)
    near = lab[ri, ci]
    return [fg & (near == k) for k in range(1, len(gt) + 1)]


LUMA_BINS = (0.0, 10.0, 25.0, 50.0)
"""Lower edges of the luma-gap bins of :func:`by_luma_gap` (8-bit grey levels); a last bin
holds the cables that touch no other."""


def luma_gaps(rgb: np.ndarray, gt: list[np.ndarray], touch_px: int = 4) -> list[float]:
    """Per true cable, the smallest difference of median luma (BT.601, 8-bit grey levels) to a
    cable it touches (one whose pixels lie within ``touch_px`` pixels of its own, at a crossing
    or side by side); ``inf`` for a cable that touches none.

    Args:
        rgb: (H, W, 3) uint8 image.
        gt: (H, W) bool true instance masks.
    """
    import cv2

    from cablesort.perception.mono import to_mono

    if not gt:
        return []
    grey = to_mono(np.ascontiguousarray(rgb))[..., 0]  # the grey image the mono weights see
    luma = [float(np.median(grey[g])) if g.any() else np.nan for g in gt]
    k = np.ones((2 * touch_px + 1, 2 * touch_px + 1), np.uint8)
    near = [cv2.dilate(g.astype(np.uint8), k) > 0 for g in gt]
    out = []
    for i in range(len(gt)):
        gaps = [
            abs(luma[i] - luma[j]) for j in range(len(gt)) if j != i and (near[i] & gt[j]).any()
        ]
        out.append(min(gaps) if gaps else float("inf"))
    return out


def by_luma_gap(ious: list[float], gaps: list[float]) -> dict[str, dict[str, float]]:
    """Matched IoUs (one per true cable, :attr:`ImageScore.matched_ious`) pooled by the luma gap
    of :func:`luma_gaps`: per bin of :data:`LUMA_BINS` (``"0-10"``, ..., ``">=50"``, and
    ``"alone"`` for cables touching none) the number of cables, their mean IoU and their share of
    the whole set's lost IoU (sum of 1 - IoU)."""
    iou, gap = np.asarray(ious, float), np.asarray(gaps, float)
    lost = float((1 - iou).sum())
    edges = [*LUMA_BINS, np.inf]
    bins = [
        (f"{edges[i]:g}-{edges[i + 1]:g}", (gap >= edges[i]) & (gap < edges[i + 1]))
        for i in range(len(LUMA_BINS) - 1)
    ]
    bins += [
        (f">={LUMA_BINS[-1]:g}", (gap >= LUMA_BINS[-1]) & np.isfinite(gap)),
        ("alone", ~np.isfinite(gap)),
    ]
    return {
        name: {
            "n": int(sel.sum()),
            "inst_miou": round(float(iou[sel].mean()), 4),
            "lost_share": round(float((1 - iou[sel]).sum()) / lost, 4) if lost else 0.0,
        }
        for name, sel in bins
        if sel.any()
    }
