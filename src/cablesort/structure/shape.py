"""How long and how closed an instance mask is, with the gaps in the mask filled.

A segmenter's mask of a cable often has gaps: a slit along the jacket's highlight, pinholes,
specks where a printed page's text was left out. Each such hole makes the skeleton run round
it, so a box or a page whose mask is speckled looks like a mesh of thin strands, and an arc of
cable with a slit near each end looks like a closed loop. Here a hole shallower than the mask
is thick (its deepest point nearer the mask than the mask's own deepest point is to the
background) or smaller than a pinhole is a gap and is filled; only a hole wider than the cable,
such as the inside of a loop, stays open.

:class:`MaskShape` holds the filled crop and measures it once for the last steps of ``+geo``:
:meth:`MaskShape.length_in_widths` (area / width²: a cable is tens of widths long, a box, a
blob of paint or a printed glyph a few) and the skeleton that
:func:`cablesort.structure.ring.closed_ring` prunes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from cablesort.structure.centerline import _bbox_crop, count_free_ends, skeleton_width

__all__ = [
    "MIN_HOLE_PX",
    "MaskShape",
    "fill_thin_holes",
    "length_in_widths",
    "long_enough",
    "mask_shape",
]

# a hole smaller than this (px) is a pinhole in the mask, not the inside of a loop (the
# junction split fills holes up to the same area before it skeletonises)
MIN_HOLE_PX = 64


def _max_depth(crop: np.ndarray) -> float:
    """Largest distance (px) from a pixel of the (h, w) bool mask to the background (DIST_L2
    with a 5 x 5 mask: within 2 % of exact; the crop's border counts as background)."""
    pad = np.pad(crop, 1).astype(np.uint8)
    return float(cv2.distanceTransform(pad, cv2.DIST_L2, 5).max())


def fill_thin_holes(crop: np.ndarray, depth: float) -> tuple[np.ndarray, bool]:
    """``crop`` with its holes shallower than ``depth`` or smaller than a pinhole filled.

    Args:
        crop: (h, w) bool mask.
        depth: A hole whose deepest pixel lies less than this far from the mask (px) is a gap:
            the mask's own largest distance to the background, for a gap narrower than the
            mask is thick.

    Returns:
        The (h, w) bool mask with those holes filled, and whether a hole is left open (at
        least ``depth`` deep and :data:`MIN_HOLE_PX` in area).
    """
    pad = np.pad(crop, 1)
    back = (~pad).astype(np.uint8)
    # 4-connected background: the holes of an 8-connected mask; label 1 is the outside
    n, holes = cv2.connectedComponents(back, connectivity=4)  # its statistics are slow
    if n <= 2:
        return crop, False
    # a hole is deep when one of its pixels lies at least ``depth`` from the mask
    deep = np.zeros(n, bool)
    deep[holes[(holes > 1) & (cv2.distanceTransform(back, cv2.DIST_L2, 5) >= depth)]] = True
    wide = deep & (np.bincount(holes.ravel(), minlength=n) >= MIN_HOLE_PX)
    wide[:2] = False
    gap = ~wide
    gap[:2] = False
    if gap.any():
        pad = pad | gap[holes]
    return pad[1:-1, 1:-1], bool(wide.any())


@dataclass
class MaskShape:
    """A mask cut to its bounding box with its gaps filled (:func:`mask_shape`).

    Attributes:
        crop: (h, w) bool, the filled crop.
        depth: Its largest distance to the background, px (half its thickest part).
        loop_hole: Whether a hole at least ``depth`` deep is left: the inside of a loop.
    """

    crop: np.ndarray
    depth: float
    loop_hole: bool
    _skel: tuple[np.ndarray, float] | None = field(default=None, repr=False)

    @property
    def area(self) -> int:
        """Pixels of the filled crop."""
        return int(np.count_nonzero(self.crop))

    def skeleton(self) -> tuple[np.ndarray, float]:
        """(h, w) bool skeleton of the filled crop and its width, px, at least 2
        (:func:`cablesort.structure.centerline.skeleton_width`; computed once)."""
        if self._skel is None:
            skel, width = skeleton_width(self.crop)
            self._skel = (skel, max(width, 2.0))
        return self._skel

    def free_ends(self, spur_widths: float) -> int:
        """Free ends of the skeleton once branches up to ``spur_widths`` widths long are
        pruned (:func:`cablesort.structure.centerline.count_free_ends`): a cable has two, or
        none where it is a ring; more mean more than one cable."""
        skel, width = self.skeleton()
        return count_free_ends(skel, int(np.ceil(spur_widths * width)))

    def length_in_widths(self) -> float:
        """Area / width²: how many of its own widths long the mask is."""
        return self.area / self.skeleton()[1] ** 2

    def long_enough(self, widths: float) -> bool:
        """``length_in_widths() >= widths``, skipping the skeleton where the largest distance
        already decides: the skeleton's median distance is at most ``depth``, so the width is
        at most 2 ``depth`` - 1. Most cables are decided without a skeleton."""
        if self.area / max(2 * self.depth - 1, 2.0) ** 2 >= widths:
            return True
        return self.length_in_widths() >= widths


def mask_shape(mask: np.ndarray) -> MaskShape | None:
    """The :class:`MaskShape` of an (H, W) bool mask (None for an empty one)."""
    crop = _bbox_crop(mask)
    if crop is None:
        return None
    depth = _max_depth(crop)
    filled, loop = fill_thin_holes(crop, depth)
    if np.count_nonzero(filled) > np.count_nonzero(crop):
        depth = _max_depth(filled)
    return MaskShape(filled, depth, loop)


def length_in_widths(mask: np.ndarray) -> float:
    """How many of its own widths long an (H, W) bool mask is, its gaps filled (0 if empty)."""
    shape = mask_shape(mask)
    return shape.length_in_widths() if shape else 0.0


def long_enough(mask: np.ndarray, widths: float) -> bool:
    """``length_in_widths(mask) >= widths``, mostly without a skeleton."""
    shape = mask_shape(mask)
    return shape.long_enough(widths) if shape else widths <= 0
