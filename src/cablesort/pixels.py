"""Pixel indices of 2-D masks, faster than NumPy's own on this NumPy, with the same results.

``np.nonzero`` and ``np.argwhere`` of a 2-D bool array take its slow multi-dimensional path:
on NumPy 2.4, about 1 ms for a 480 × 640 mask against 0.05 ms for ``np.flatnonzero`` of the
same mask split into rows and columns, and the post-processing of one image calls them dozens
of times. :func:`nonzero` and :func:`argwhere` are that split: the same indices, in the same
(row-major) order and dtype, for any memory layout (a Fortran-ordered mask is read in C order,
as ``np.nonzero`` reads it). :func:`label_boxes` gives the bounding boxes of some pieces of a
label image from their own pixels, where ``scipy.ndimage.find_objects`` reads the whole image
and OpenCV's ``connectedComponentsWithStats`` takes several times as long as its labelling
alone (OpenCV 5.1: 2.6 against 0.3 ms at 640 × 480).
"""

from __future__ import annotations

import numpy as np

__all__ = ["nonzero", "argwhere", "label_boxes"]


def nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of an (H, W) array: (rows, cols), each (n,) intp, row-major order."""
    return np.divmod(np.flatnonzero(mask), mask.shape[1])


def argwhere(mask: np.ndarray) -> np.ndarray:
    """``np.argwhere`` of an (H, W) array: (n, 2) intp (row, col) pairs, row-major order."""
    rows, cols = nonzero(mask)
    return np.stack([rows, cols], axis=1)


def label_boxes(labels: np.ndarray, ids: np.ndarray) -> dict[int, tuple[slice, slice]]:
    """Bounding boxes of the pieces ``ids`` of an (H, W) int label image.

    Returns:
        ``{id: (row slice, column slice)}``, each as ``scipy.ndimage.find_objects`` gives it,
        for the ids that have pixels.
    """
    if not labels.size:
        return {}
    want = np.zeros(int(labels.max()) + 1, bool)
    ids = np.asarray(ids, np.int64)
    want[ids[(ids >= 0) & (ids < len(want))]] = True
    flat = np.flatnonzero(want[labels])
    if not len(flat):
        return {}
    lab = labels.ravel()[flat]
    order = np.argsort(lab, kind="stable")
    lab, (rows, cols) = lab[order], np.divmod(flat[order], labels.shape[1])
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    r0, r1 = np.minimum.reduceat(rows, starts), np.maximum.reduceat(rows, starts)
    c0, c1 = np.minimum.reduceat(cols, starts), np.maximum.reduceat(cols, starts)
    return {
        int(k): (slice(int(a), int(b) + 1), slice(int(c), int(d) + 1))
        for k, a, b, c, d in zip(lab[starts], r0, r1, c0, c1, strict=True)
    }
