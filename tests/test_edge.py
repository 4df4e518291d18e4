"""Snapping mask boundaries to the colour edge (`perception.edge`, the `+edge` suffix)."""

from __future__ import annotations

import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.perception.edge import colour_edge_keep, snap_to_colour_edge
from cablesort.perception.instance import Instance


def _bar_with_halo(halo: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A red bar (rows 20-31) on black, with a one-pixel halo of grey level ``halo`` around
    it; the mask covers the bar and its halo. Returns (rgb, mask, bar)."""
    rgb = np.zeros((52, 80, 3), np.uint8)
    bar = np.zeros((52, 80), bool)
    bar[20:32, 10:70] = True
    mask = np.zeros_like(bar)
    mask[19:33, 9:71] = True
    rgb[mask] = halo
    rgb[bar] = (200, 30, 30)
    return rgb, mask, bar


def test_a_halo_closer_to_the_background_is_cut_and_one_closer_to_the_cable_kept():
    rgb, mask, bar = _bar_with_halo(halo=25)  # dark: mostly background
    assert np.array_equal(colour_edge_keep(rgb, mask), bar)
    rgb, mask, _ = _bar_with_halo(halo=0)
    rgb[mask & ~_bar_with_halo(0)[2]] = (170, 30, 30)  # a halo of nearly the cable's colour
    assert np.array_equal(colour_edge_keep(rgb, mask), mask)


def test_only_boundaries_with_the_background_move():
    rgb, mask, bar = _bar_with_halo(halo=25)
    left = mask.copy()
    left[:, 40:] = False
    right = mask & ~left
    rgb[:, 39:41][mask[:, 39:41]] = 25  # a dark seam where the two instances meet
    out = snap_to_colour_edge(rgb, [left, right])
    assert out[0][25, 39] and out[1][25, 40]  # the seam between them stays
    assert not out[0][19, 20] and not out[1][32, 60]  # the halo on the background goes
    assert not np.any(out[0] & out[1]) and snap_to_colour_edge(rgb, []) == []


def test_nothing_to_compare_leaves_the_mask_alone():
    rgb = np.full((30, 30, 3), 90, np.uint8)
    full = np.ones((30, 30), bool)  # no background anywhere
    assert np.array_equal(colour_edge_keep(rgb, full), full)
    empty = np.zeros((30, 30), bool)
    assert not colour_edge_keep(rgb, empty).any()


def test_edge_suffix_chains_after_others_and_unknown_suffixes_fail(monkeypatch):
    from cablesort.perception import segmenter
    from cablesort.perception.segmenter import EdgeSnap, get_segmenter

    rgb, mask, bar = _bar_with_halo(halo=25)

    class Fixed:
        name = "fixed-test"

        def predict(self, image: np.ndarray) -> list[Instance]:
            return [Instance(mask.copy(), 0.9), Instance(np.zeros_like(mask), 0.8)]

    monkeypatch.setitem(segmenter._REGISTRY, "fixed-test", lambda checkpoint: Fixed())
    seg = get_segmenter("fixed-test+split+edge")
    assert isinstance(seg, EdgeSnap) and seg.name == "fixed-test+split+edge"
    out = seg.predict(rgb)
    assert len(out) == 1 and np.array_equal(out[0].mask, bar)  # the empty mask is dropped
    with pytest.raises(SpecError, match=r"unknown model suffix '\+blur'"):
        get_segmenter("fixed-test+edge+blur")
