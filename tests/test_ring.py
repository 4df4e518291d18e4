"""Closed rings (a box's or a can's rim) are told from cables, which have ends."""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from cablesort.perception.instance import Instance
from cablesort.perception.segmenter import merge_fragments
from cablesort.structure.centerline import skeleton_ends
from cablesort.structure.continuation import ContinuationCfg
from cablesort.structure.ring import closed_ring, ring_hosts

W = 8  # cable width, px


def _canvas() -> np.ndarray:
    return np.zeros((240, 320), np.uint8)


def _can_rim() -> np.ndarray:
    m = _canvas()
    cv2.circle(m, (160, 120), 70, 1, W)
    return m > 0


def _box_rim_with_a_bump() -> np.ndarray:
    m = _canvas()
    cv2.rectangle(m, (60, 50), (250, 190), 1, W)
    cv2.circle(m, (155, 50), W, 1, -1)  # an outline that bulges: a spur of the skeleton
    return m > 0


def _cable_looping_over_itself() -> np.ndarray:
    m = _canvas()
    cv2.circle(m, (160, 100), 50, 1, W)
    # the two tails leave the crossing at the bottom of the loop, each 12 widths long
    cv2.line(m, (160, 150), (60, 230), 1, W)
    cv2.line(m, (160, 150), (260, 230), 1, W)
    return m > 0


def test_rims_of_a_can_and_a_box_are_rings():
    assert closed_ring(_can_rim(), max_tail_widths=2.0)
    assert closed_ring(_box_rim_with_a_bump(), max_tail_widths=2.0)


def test_a_cable_is_not_a_ring_even_where_it_loops_over_itself():
    assert not closed_ring(_cable_looping_over_itself(), max_tail_widths=2.0)
    m = _canvas()
    cv2.line(m, (20, 120), (300, 100), 1, W)
    assert not closed_ring(m > 0, max_tail_widths=2.0)  # no hole at all
    assert not closed_ring(np.zeros((10, 10), bool), max_tail_widths=2.0)


def test_a_ring_too_small_for_a_loop_is_not_one():
    m = _canvas()
    cv2.circle(m, (160, 120), 10, 1, W)  # a washer: a hole, but its loop is short
    assert not closed_ring(m > 0, max_tail_widths=2.0, min_loop_widths=12.0)


def test_skeleton_ends_are_the_tips():
    line = np.zeros((20, 30), bool)
    line[10, 3:27] = True
    assert np.argwhere(skeleton_ends(line)).tolist() == [[10, 3], [10, 26]]
    ring = np.zeros((40, 40), np.uint8)
    cv2.circle(ring, (20, 20), 12, 1, 1)
    assert not skeleton_ends(ring > 0).any()


def test_merge_fragments_drops_rings_only_when_asked():
    rgb = np.full((240, 320, 3), 40, np.uint8)
    rim, cable = _can_rim(), _cable_looping_over_itself()
    rgb[rim] = (200, 160, 120)
    inst = [Instance(rim, 0.9)]
    assert len(merge_fragments(rgb, inst, ContinuationCfg(ring_tail_widths=0.0))) == 1
    assert merge_fragments(rgb, inst, ContinuationCfg(ring_tail_widths=2.0)) == []
    rgb2 = np.full((240, 320, 3), 40, np.uint8)
    rgb2[cable] = (30, 90, 200)
    kept = merge_fragments(rgb2, [Instance(cable, 0.9)], ContinuationCfg(ring_tail_widths=2.0))
    assert len(kept) == 1 and (kept[0].mask == cable).all()


def test_slits_along_a_highlight_do_not_close_an_arc():
    """An arc of cable whose mask has a thin slit near each end (a missed highlight) has holes,
    but no hole as wide as the cable: not a ring. A rim with such a slit still is one."""
    m = _canvas()
    cv2.ellipse(m, (160, 120), (70, 70), 0, 90, 270, 1, 2 * W)
    slits = np.zeros_like(m)
    for a0 in (110, 230):  # a 3 px slit, 30 px long, along the arc near each end
        cv2.ellipse(slits, (160, 120), (70, 70), 0, a0, a0 + 25, 1, 3)
    arc = (m > 0) & (slits == 0)
    assert ndimage_holes(arc) == 2
    assert ndimage.sum_labels(~arc, ndimage.label(~arc)[0], [1, 2, 3]).min() >= 64
    assert not closed_ring(arc, max_tail_widths=2.0)
    rim = _can_rim()
    rim[118:124, 89:91] = False  # a slit across the rim's left side
    assert closed_ring(rim, max_tail_widths=2.0)


def ndimage_holes(mask: np.ndarray) -> int:
    return ndimage.label(~np.pad(mask, 1))[1] - 1


def test_a_loop_cut_off_at_its_crossing_joins_its_cable_of_the_same_colour():
    loop = _canvas()
    cv2.circle(loop, (160, 100), 50, 1, W)
    tails = _cable_looping_over_itself() & (loop == 0)  # the rest of the cable, touching it
    far = np.zeros_like(tails)
    far[200:208, 20:300] = True  # a cable that does not touch the loop
    masks = [loop > 0, tails, far]
    rgb = np.full((240, 320, 3), 40, np.uint8)
    rgb[masks[0]] = rgb[masks[1]] = (200, 60, 60)
    rgb[far] = (200, 60, 60)
    kw = {"reach": 3.0, "max_colour_dist": 30.0, "lightness_weight": 2.0}
    assert ring_hosts(rgb, masks, [True, False, False], **kw) == [1, 1, 2]
    rgb[masks[1]] = (60, 60, 200)  # the touching cable is blue: the red ring is not its loop
    assert ring_hosts(rgb, masks, [True, False, False], **kw) == [-1, 1, 2]
