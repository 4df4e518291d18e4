"""Split an instance whose pixels hold two cable colours.

The counterpart of :func:`cablesort.structure.continuation.merge_along_chains`: there,
fragments merge when geometry continues them *and* their colours agree; here, one predicted
instance is cut in two when its pixels form two colour groups that each look like a cable.
A learned embedding sometimes gives two crossing or touching cables of different colours one
group (on `classic` validation images most such merged pairs differ by 30 or more CIELAB units),
and where they touch without an X-shaped skeleton the junction split cannot separate them.

Per instance: its inner pixels (the mask eroded by one pixel: rim pixels mix with the table)
are clustered in two by colour (2-means in OpenCV's 8-bit Lab, lightness divided by
``lightness_weight`` as in the chain merge, started from the split along the principal axis,
so the result is deterministic); the centres must lie ``max_colour_dist`` or more apart, the same
bar the chain merge uses in the other direction. Rim pixels take the group of the nearest
inner pixel, and pieces of a group under a quarter of ``min_area`` go to the other group. The
split stands only if both groups look like cables: each at least ``min_area`` px, each at
least ``colour_split_thin`` times as thick as the whole (a highlight or a shaded side along one
cable is thinner), and each at least ``split.min_chain_widths`` widths long (area / width², as
the junction split asks of a chain). Otherwise the instance stays whole.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from cablesort import pixels
from cablesort.structure.centerline import half_thickness
from cablesort.structure.continuation import ContinuationCfg, _mask_box, image_lab
from cablesort.structure.shape import length_in_widths

__all__ = ["split_by_colour", "split_in_two", "colour_centres"]

_MAX_SAMPLES = 2000  # inner pixels the 2-means runs on (a fixed stride); all are then assigned


def colour_centres(lab: np.ndarray) -> np.ndarray:
    """Centres (2, 3) of two colour groups of (n, 3) float32 colours: 2-means (OpenCV) started
    from the split along the principal axis, on at most ``_MAX_SAMPLES`` of them (a fixed
    stride). One colour gives the same centre twice."""
    X = np.ascontiguousarray(lab[:: max(1, int(np.ceil(len(lab) / _MAX_SAMPLES)))], np.float32)
    mu = X.mean(axis=0)
    _, _, vt = np.linalg.svd(X - mu, full_matrices=False)
    side = ((X - mu) @ vt[0] > 0).astype(np.int32)
    if side.all() or not side.any():
        return np.stack([mu, mu])
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.1)
    _, _, C = cv2.kmeans(X, 2, side[:, None].copy(), crit, 1, cv2.KMEANS_USE_INITIAL_LABELS)
    return C


def split_by_colour(
    rgb: np.ndarray,
    masks: list[np.ndarray],
    cfg: ContinuationCfg | None = None,
    lab: np.ndarray | None = None,
) -> list[list[np.ndarray]]:
    """Per instance, its parts by colour: ``[mask]``, or two masks that partition it.

    Args:
        rgb: (H, W, 3) uint8 image.
        masks: (H, W) bool instance masks.
        cfg: Settings (``max_colour_dist``, ``lightness_weight``, ``min_area`` at 640 px wide and
            scaled by area, ``colour_split_thin``, ``split.min_chain_widths``).
        lab: ``rgb`` as :func:`cablesort.structure.continuation.image_lab` gives it, if
            already converted.
    """
    cfg = cfg or ContinuationCfg()
    weight = np.array([cfg.lightness_weight, 1.0, 1.0], np.float32)
    conv: list[np.ndarray] = [] if lab is None else [lab]

    def colour(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        if not conv:  # once per image, when first needed
            conv.append(image_lab(rgb))
        return conv[0][rows, cols].astype(np.float32) / weight

    return split_in_two(masks, colour, cfg.max_colour_dist, cfg)


def split_in_two(
    masks: list[np.ndarray],
    features: Callable[[np.ndarray, np.ndarray], np.ndarray],
    min_dist: float,
    cfg: ContinuationCfg | None = None,
) -> list[list[np.ndarray]]:
    """Per instance, ``[mask]``, or two masks that partition it: its inner pixels' features
    form two groups (2-means, :func:`colour_centres`) whose centres lie ``min_dist`` or more
    apart and that both look like cables (the module's tests: area, thickness, length).

    Args:
        masks: (H, W) bool instance masks.
        features: ``features(rows, cols)``: the (n, D) float32 features of those (n,) image
            pixels (a colour: :func:`split_by_colour`; an embedding:
            :func:`cablesort.perception.fastseg.split_by_embedding`). The 2-means first reads
            only its samples; every inner pixel is read only where the centres lie far enough
            apart.
        min_dist: The least distance between the two centres, in the features' units.
        cfg: The cable tests' settings (``min_area`` at 640 px wide and scaled by area,
            ``colour_split_thin``, ``split.min_chain_widths``).
    """
    cfg = cfg or ContinuationCfg()
    out: list[list[np.ndarray]] = []
    if not masks:
        return out
    W = masks[0].shape[1]
    min_area = cfg.min_area * (W / 640.0) ** 2
    kernel = np.ones((3, 3), np.uint8)
    for m in masks:
        out.append([m])
        box = _mask_box(m)
        if box is None:
            continue
        r0, r1, c0, c1 = box
        mc = m[r0:r1, c0:c1]
        if np.count_nonzero(mc) < 2 * min_area:
            continue
        core = cv2.erode(mc.astype(np.uint8), kernel).astype(bool)
        if np.count_nonzero(core) < min_area:
            continue
        rows, cols = pixels.nonzero(core)  # row-major, as core's own order
        step = max(1, int(np.ceil(len(rows) / _MAX_SAMPLES)))  # colour_centres' own stride
        C = colour_centres(features(rows[::step] + r0, cols[::step] + c0))
        if np.linalg.norm(C[0] - C[1]) < min_dist:
            continue
        X = features(rows + r0, cols + c0)
        group = np.zeros(mc.shape, np.int32)  # every inner pixel to the nearer centre
        group[rows, cols] = 1 + (((X - C[1]) ** 2).sum(axis=1) < ((X - C[0]) ** 2).sum(axis=1))
        rest = mc & ~core
        if rest.any():  # rim pixels: the group of the nearest inner pixel
            _, near = cv2.distanceTransformWithLabels(
                (~core).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
            )
            lut = np.zeros(int(near.max()) + 1, np.int32)
            lut[near[core]] = group[core]
            group[rest] = lut[near[rest]]
        for k in (1, 2):  # small pieces of one group go to the other
            n, cc = cv2.connectedComponents((group == k).astype(np.uint8), connectivity=8)
            small = np.bincount(cc.ravel(), minlength=n) < min_area / 4
            small[0] = False  # the background of this group
            group[small[cc]] = 3 - k
        parts = [group == 1, group == 2]
        if min(np.count_nonzero(p) for p in parts) < min_area:
            continue
        if min(half_thickness(p) for p in parts) < cfg.colour_split_thin * half_thickness(mc):
            continue
        if min(length_in_widths(p) for p in parts) < cfg.split.min_chain_widths:
            continue
        full = []
        for p in parts:
            f = np.zeros_like(m)
            f[r0:r1, c0:c1] = p
            full.append(f)
        out[-1] = full
    return out
