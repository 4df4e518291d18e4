"""Small statistics for reports: Wilson score intervals, and bootstrap intervals of the
segmentation metrics (one model's, and the paired difference of two models' on the same
images)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["wilson", "image_totals", "metrics_from_totals", "bootstrap_metrics"]

METRICS = ("inst_miou", "sem_iou", "f1", "objective")
"""The metrics :func:`bootstrap_metrics` returns; ``objective`` is the mean of the other three
(the number this project's model choices compare)."""


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n (``(0, 1)`` for n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def image_totals(scores: list) -> np.ndarray:
    """Per-image sums from which every pooled metric follows.

    Args:
        scores: :class:`cablesort.perception.metrics.ImageScore` of N images.

    Returns:
        (N, 5) float: SemIoU, sum of the matched IoUs (one per true instance, 0 if unmatched),
        true instances, true positives, predicted instances.
    """
    return np.array(
        [[s.sem_iou, float(sum(s.matched_ious)), s.n_gt, s.tp, s.n_pred] for s in scores],
        float,
    ).reshape(-1, 5)


def metrics_from_totals(t: np.ndarray, n_images: np.ndarray | float) -> dict[str, np.ndarray]:
    """The metrics of :func:`cablesort.perception.metrics.aggregate` from summed
    :func:`image_totals` (columns last, any leading shape): SemIoU averaged over images,
    InstmIoU pooled over true instances, F1 = 2 TP / (predicted + true)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        inst = np.where(t[..., 2] > 0, t[..., 1] / t[..., 2], 0.0)
        den = t[..., 4] + t[..., 2]
        f1 = np.where((t[..., 3] > 0) & (den > 0), 2 * t[..., 3] / den, 0.0)
    sem = t[..., 0] / n_images
    return {"inst_miou": inst, "sem_iou": sem, "f1": f1, "objective": (inst + sem + f1) / 3}


def bootstrap_metrics(
    totals: list[np.ndarray], n_boot: int = 2000, seed: int = 0, level: float = 0.95
) -> dict[str, list]:
    """Bootstrap intervals over images of each model's metrics and of every model's difference
    from the first, all on the same resamples (a paired comparison: an image that is hard for
    one model is hard for the other, so the difference's interval is much narrower than
    either model's).

    Args:
        totals: One (N, 5) :func:`image_totals` array per model, rows the same N images.
        n_boot: Resamples of the N images, with replacement.
        seed: Seed of the resampling.
        level: Interval coverage (percentile interval).

    Returns:
        ``{"models": [{metric: [value, lo, hi]}], "vs_first": [{metric: [diff, lo, hi]}]}``
        (``vs_first[0]`` is the first model against itself: all zeros).

    Raises:
        ValueError: no model, or models scored on different numbers of images.
    """
    if not totals or len({t.shape for t in totals}) != 1 or totals[0].shape[0] == 0:
        raise ValueError("bootstrap_metrics: one (N, 5) array per model, the same N > 0")
    n = totals[0].shape[0]
    rng = np.random.default_rng(seed)
    counts = np.zeros((n_boot, n))
    np.add.at(counts, (np.repeat(np.arange(n_boot), n), rng.integers(0, n, n_boot * n)), 1.0)
    q = [50 * (1 - level), 50 * (1 + level)]
    full = [metrics_from_totals(t.sum(0), n) for t in totals]
    boot = [metrics_from_totals(counts @ t, n) for t in totals]

    def row(point: dict, samples: dict) -> dict[str, list[float]]:
        return {
            k: [
                round(float(point[k]), 4),
                *(round(float(v), 4) for v in np.percentile(samples[k], q)),
            ]
            for k in METRICS
        }

    return {
        "models": [row(f, b) for f, b in zip(full, boot, strict=True)],
        "vs_first": [
            row(
                {k: f[k] - full[0][k] for k in METRICS},
                {k: b[k] - boot[0][k] for k in METRICS},
            )
            for f, b in zip(full, boot, strict=True)
        ],
    }
