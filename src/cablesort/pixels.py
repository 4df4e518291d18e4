"""Pixel indices of 2-D masks, faster than NumPy's own on this NumPy, with the same results.

``np.nonzero`` and ``np.argwhere`` of a 2-D bool array take its slow multi-dimensional path:
on NumPy 2.4, about 1 ms for a 480 × 640 mask against 0.05 ms for ``np.flatnonzero`` of the
same mask split into rows and columns, and the post-processing of one image calls them dozens
of times. :func:`nonzero` and :func:`argwhere` are that split: the same indices, in the same
(row-major) order and dtype, for any memory layout (a Fortran-ordered mask is read in C order,
as ``np.nonzero`` reads it).
"""

from __future__ import annotations

import numpy as np

__all__ = ["nonzero", "argwhere"]


def nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of an (H, W) array: (rows, cols), each (n,) intp, row-major order."""
    return np.divmod(np.flatnonzero(mask), mask.shape[1])


def argwhere(mask: np.ndarray) -> np.ndarray:
    """``np.argwhere`` of an (H, W) array: (n, 2) intp (row, col) pairs, row-major order."""
    rows, cols = nonzero(mask)
    return np.stack([rows, cols], axis=1)
