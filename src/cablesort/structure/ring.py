"""Closed rings: instance masks with no free ends, which a cable cannot be.

A cable has two ends. In a mask, each shows as a free end of the skeleton, unless the cable
leaves the image or an end hides under another cable, and then the mask ends there and the
skeleton with it. Even a cable that loops over itself keeps its two tails past the crossing.
What a segmenter sees as a closed thin ring is something else: the outline of a box, a can or
a roll of tape (fastseg's masks of such objects are their rims, long in widths, so the length
test of :func:`cablesort.structure.shape.long_enough` keeps them).

:func:`closed_ring` prunes the skeleton's free ends, one pixel each pass, for as many passes as
a short spur can be long: if nothing is left to prune and a loop remains, the mask is a ring.
Only a hole wider than the cable counts as the inside of a loop: a segmenter often leaves a
slit along a cable's highlight (a hole a few pixels across and many long), and the skeleton
runs round it in a small loop; such gaps are filled first (:mod:`cablesort.structure.shape`),
or an arc of cable with a slit near each end would look closed.
"""

from __future__ import annotations

import cv2
import numpy as np

from cablesort.structure.centerline import prune_free_ends
from cablesort.structure.shape import MaskShape, mask_shape

__all__ = ["closed_ring", "ring_hosts"]


def closed_ring(
    mask: np.ndarray | MaskShape | None, max_tail_widths: float, min_loop_widths: float = 6.0
) -> bool:
    """Whether ``mask`` is a closed thin ring: a loop with no tail longer than a spur.

    Args:
        mask: (H, W) bool instance mask, or its :class:`cablesort.structure.shape.MaskShape`
            (gaps filled; its skeleton is reused).
        max_tail_widths: Longest free end a ring may carry, in mask widths (the skeleton's
            width, at least 2 px): spurs where an outline bulges. A longer one is a cable's
            tail.
        min_loop_widths: The loop left after pruning must be at least this long (skeleton
            pixels, in widths).

    Returns:
        True for a ring; False for an empty mask, one without a hole left once its gaps are
        filled, or one with a long tail.
    """
    shape = mask if isinstance(mask, MaskShape) or mask is None else mask_shape(mask)
    if shape is None or not shape.loop_hole:
        return False
    skel, width = shape.skeleton()
    loops = prune_free_ends(skel, int(np.ceil(max_tail_widths * width)))
    # None: still pruning after a spur's length, so a tail longer than a spur
    return loops is not None and np.count_nonzero(loops) >= min_loop_widths * width


def ring_hosts(
    rgb: np.ndarray,
    masks: list[np.ndarray],
    is_ring: list[bool],
    reach: float,
    max_colour_dist: float,
    lightness_weight: float,
) -> list[int]:
    """Where each ring goes: the instance it is the loop of, or -1 (not a cable: dropped).

    A segmenter that cuts a cable at its own crossing can leave the loop an instance of its
    own, a closed ring that touches the rest of its cable at the crossing and has its colour.
    A ring joins the non-ring instance with the most pixels within ``reach`` of it whose mean
    colour is closer than ``max_colour_dist`` (the chain merge's CIELAB distance, lightness
    divided by ``lightness_weight``); a ring with no such neighbour is a rim.

    Args:
        rgb: (H, W, 3) uint8 image.
        masks: (H, W) bool instance masks.
        is_ring: Per mask, whether it is a closed ring (:func:`closed_ring`).
        reach: Contact distance, px.
        max_colour_dist: Colour bar (OpenCV 8-bit Lab units).
        lightness_weight: Lightness difference divided by this.

    Returns:
        Per mask: its own index for a non-ring, a host index or -1 for a ring.
    """
    host = [-1 if r else i for i, r in enumerate(is_ring)]
    if not any(is_ring) or all(is_ring):
        return host
    lab = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2LAB).astype(float)
    weight = np.array([lightness_weight, 1.0, 1.0])

    def colour(m: np.ndarray) -> np.ndarray:
        return lab[m].mean(axis=0) / weight

    pad = int(np.ceil(reach)) + 1
    k = 2 * int(np.ceil(reach)) + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    h, w = masks[0].shape
    for i, m in enumerate(masks):
        if not is_ring[i] or not m.any():
            continue
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + 1 + pad, h)
        c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + 1 + pad, w)
        near = cv2.dilate(m[r0:r1, c0:c1].astype(np.uint8), disc) > 0
        ci, best, best_contact = colour(m), -1, 0
        for j, o in enumerate(masks):
            if is_ring[j]:
                continue
            contact = np.count_nonzero(near & o[r0:r1, c0:c1])
            if contact > best_contact and np.linalg.norm(colour(o) - ci) < max_colour_dist:
                best, best_contact = j, contact
        host[i] = best
    return host
