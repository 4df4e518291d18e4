"""Snapping mask boundaries to the colour edge: a mixed pixel goes to the side it resembles.

A network trained on renders puts a cable's boundary where the geometry is (the segmentation
render's pixel centres), dark shaded rim included. Photos labelled by a colour threshold put
it where the colour changes: on the 90 real photos of the benchmark, fastseg's foreground runs
about 1 px past the labels (precision 0.87–0.92, recall ≥ 0.997). :func:`snap_to_colour_edge`
re-decides only the outermost ring of foreground pixels, each by one rule with no threshold:
a pixel whose colour (CIE Lab) lies closer to the background just outside than to the cable
just inside is background (its cable covers less than half of it).

It is off by default (the ``+edge`` model suffix turns it on): on renders, whose ground truth
is geometric, it removes the shaded rim too (``classic`` hold-out foreground IoU 0.873 →
0.853; see docs/perception.md).
"""

from __future__ import annotations

import cv2
import numpy as np

from cablesort import pixels

__all__ = ["snap_to_colour_edge", "colour_edge_keep"]

_K3 = np.ones((3, 3), np.uint8)


def _window_means(
    lab: np.ndarray, ref: np.ndarray, rows: np.ndarray, cols: np.ndarray, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """Mean colour (n, 3) of the ``ref`` pixels in the ``window``² box around each of the n
    pixels (``rows``, ``cols``), from integral images, and whether the box holds any (n,)."""
    h, w = ref.shape
    r = ref.astype(np.uint8)
    s = cv2.integral(lab * r[..., None], sdepth=cv2.CV_32S)  # (h + 1, w + 1, 3), exact sums
    n = cv2.integral(r, sdepth=cv2.CV_32S)  # (h + 1, w + 1)
    half = window // 2
    r0, r1 = np.clip(rows - half, 0, h), np.clip(rows + half + 1, 0, h)
    c0, c1 = np.clip(cols - half, 0, w), np.clip(cols + half + 1, 0, w)
    count = n[r1, c1] - n[r0, c1] - n[r1, c0] + n[r0, c0]
    total = (s[r1, c1] - s[r0, c1] - s[r1, c0] + s[r0, c0]).astype(np.float64)
    return total / np.maximum(count, 1)[:, None], count > 0


def colour_edge_keep(rgb: np.ndarray, fg: np.ndarray, window: int = 7) -> np.ndarray:
    """The foreground with its outermost ring re-decided by colour.

    Args:
        rgb: (H, W, 3) uint8 image.
        fg: (H, W) bool foreground (the union of the instance masks).
        window: Side of the box, px, over which the colour just inside (the ring one pixel in)
            and just outside (the ring two pixels out, past the mixed pixels) is averaged.

    Returns:
        (H, W) bool: ``fg`` less the ring pixels whose colour is closer to the local background
        than to the local cable. A ring pixel with no background near it (where two cables
        touch, or at a mask that fills the window) or no cable inside near it is kept.
    """
    fg = np.asarray(fg, bool)
    if not fg.any():
        return fg
    m = fg.astype(np.uint8)
    inner = cv2.erode(m, _K3)  # outside the image counts as foreground: no ring there
    ring = fg & (inner == 0)
    ref_in = (inner > 0) & (cv2.erode(inner, _K3) == 0)
    d1 = cv2.dilate(m, _K3)
    ref_out = (cv2.dilate(d1, _K3) > 0) & (d1 == 0)
    if not ref_out.any() or not ref_in.any():
        return fg
    rows, cols = pixels.nonzero(ring)
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB)  # 8-bit Lab: L scaled to 0-255, a and b + 128
    mu_in, has_in = _window_means(lab, ref_in, rows, cols, window)
    mu_out, has_out = _window_means(lab, ref_out, rows, cols, window)
    c = lab[rows, cols].astype(np.float64)
    drop = (
        has_in & has_out & (np.linalg.norm(c - mu_out, axis=1) < np.linalg.norm(c - mu_in, axis=1))
    )
    out = fg.copy()
    out[rows[drop], cols[drop]] = False
    return out


def snap_to_colour_edge(
    rgb: np.ndarray, masks: list[np.ndarray], window: int = 7
) -> list[np.ndarray]:
    """Instance masks ((H, W) bool each) cut to :func:`colour_edge_keep` of their union; only
    boundaries with the background move, never those between two instances."""
    if not masks:
        return []
    keep = colour_edge_keep(rgb, np.logical_or.reduce(masks), window)
    return [m & keep for m in masks]
