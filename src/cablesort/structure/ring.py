"""Closed rings: instance masks with no free ends, which a cable cannot be.

A cable has two ends. In a mask, each shows as a free end of the skeleton, unless the cable
leaves the image or an end hides under another cable, and then the mask ends there and the
skeleton with it. Even a cable that loops over itself keeps its two tails past the crossing.
What a segmenter sees as a closed thin ring is something else: the outline of a box, a can or
a roll of tape (fastseg's masks of such objects are their rims, long in widths, so the length
test of :func:`cablesort.structure.centerline.long_enough` keeps them).

:func:`closed_ring` prunes the skeleton's free ends, one pixel each pass, for as many passes as
a short spur can be long: if nothing is left to prune and a loop remains, the mask is a ring.
"""

from __future__ import annotations

import cv2
import numpy as np

from cablesort.structure.centerline import _bbox_crop, prune_free_ends, skeleton_width

__all__ = ["closed_ring"]

# a hole smaller than this (px) is a pinhole in the mask, not the inside of a loop (the
# junction split fills holes up to the same area before it skeletonises)
_MIN_HOLE_PX = 64


def _has_hole(crop: np.ndarray, min_area: float) -> bool:
    """Whether the (h, w) bool mask encloses a hole of at least ``min_area`` px."""
    u8 = np.ascontiguousarray(np.pad(crop, 1), dtype=np.uint8)
    contours, hier = cv2.findContours(u8, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hier is None:
        return False
    return any(
        h[3] >= 0 and cv2.contourArea(c) >= min_area for c, h in zip(contours, hier[0], strict=True)
    )


def closed_ring(mask: np.ndarray, max_tail_widths: float, min_loop_widths: float = 6.0) -> bool:
    """Whether ``mask`` is a closed thin ring: a loop with no tail longer than a spur.

    Args:
        mask: (H, W) bool instance mask.
        max_tail_widths: Longest free end a ring may carry, in mask widths (the skeleton's
            width, at least 2 px): spurs where an outline bulges. A longer one is a cable's
            tail.
        min_loop_widths: The loop left after pruning must be at least this long (skeleton
            pixels, in widths).

    Returns:
        True for a ring; False for an empty mask, one without a hole, or one with a long tail.
    """
    crop = _bbox_crop(mask)
    if crop is None or not _has_hole(crop, _MIN_HOLE_PX):
        return False
    skel, width = skeleton_width(crop)
    width = max(width, 2.0)
    loops = prune_free_ends(skel, int(np.ceil(max_tail_widths * width)))
    # None: still pruning after a spur's length, so a tail longer than a spur
    return loops is not None and int(loops.sum()) >= min_loop_widths * width
