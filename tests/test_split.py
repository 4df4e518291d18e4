"""Splitting instance masks that hold several crossing cables (hand-drawn masks)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.perception.instance import Instance
from cablesort.perception.metrics import score_image
from cablesort.perception.segmenter import PostFilterCfg, postfilter
from cablesort.structure.split import SplitCfg, split_at_junctions

H, W = 240, 320


def line_mask(p0, p1, width=9, shape=(H, W)) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.line(m, p0, p1, 1, width)
    return m.astype(bool)


def curve_mask(pts: np.ndarray, width=9, shape=(H, W)) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.polylines(m, [np.rint(pts).astype(np.int32)], False, 1, width)
    return m.astype(bool)


def two_cables_at(angle: float) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal cable and one crossing it at ``angle`` degrees in the middle."""
    a = line_mask((20, 120), (300, 120))
    t = np.deg2rad(angle)
    d = 150 * np.array([np.cos(t), np.sin(t)])
    b = line_mask(
        tuple(np.rint((160, 120) - d).astype(int)), tuple(np.rint((160, 120) + d).astype(int))
    )
    return a, b


def check_partition(parts: list[np.ndarray], mask: np.ndarray) -> None:
    total = np.sum([p.astype(int) for p in parts], axis=0)
    assert total.max() == 1 and np.array_equal(total > 0, mask)  # disjoint, cover the mask


@pytest.mark.parametrize("angle", [90, 50, 30])
def test_x_of_two_cables_is_split_into_both(angle):
    a, b = two_cables_at(angle)
    parts = split_at_junctions(a | b)
    assert len(parts) == 2
    check_partition(parts, a | b)
    ious = score_image(parts, [a & ~b, b & ~a]).matched_ious  # the crossing is shared
    assert min(ious) > 0.85


def test_t_and_two_crossings_give_each_cable():
    bar = line_mask((20, 60), (300, 60))
    stem = line_mask((160, 60), (160, 220))  # a cable ending under another
    parts = split_at_junctions(bar | stem)
    assert len(parts) == 2
    assert min(score_image(parts, [bar, stem & ~bar]).matched_ious) > 0.85
    c1 = line_mask((20, 40), (300, 200))
    c2 = line_mask((20, 200), (300, 40))
    c3 = line_mask((20, 120), (300, 120))  # three cables, three crossings near the middle
    parts = split_at_junctions(c1 | c2 | c3)
    assert len(parts) == 3
    check_partition(parts, c1 | c2 | c3)


def test_single_cables_stay_whole():
    u = np.linspace(-1.6, 1.6, 600)  # a cable crossing itself: its loop joins the chains
    loop = curve_mask(np.c_[160 + 90 * (u**2 - 1), 120 + 60 * u * (u**2 - 1)], 7)
    s = np.linspace(0, 1, 400)
    wavy = curve_mask(np.c_[20 + 280 * s, 120 + 60 * np.sin(6 * s)])
    bumpy = line_mask((30, 120), (290, 120)).astype(np.uint8)
    for c in (80, 150, 220):
        cv2.circle(bumpy, (c, 125), 5, 1, -1)
    bend = line_mask((40, 200), (160, 60)) | line_mask((160, 60), (280, 200))
    short = line_mask((20, 120), (300, 120)) | line_mask((160, 120), (160, 150))  # a stub
    apart = line_mask((20, 60), (140, 60)) | line_mask(
        (180, 60), (300, 60)
    )  # seen past an occluder
    for m in (loop, wavy, bumpy.astype(bool), bend, short, apart, np.zeros((H, W), bool)):
        (part,) = split_at_junctions(m)
        assert part is m or np.array_equal(part, m)


def test_occluded_pieces_go_with_their_nearest_cable():
    a = line_mask((20, 120), (300, 120))
    b = line_mask((160, 10), (160, 230))
    far = line_mask((20, 200), (100, 200))  # a third, separate part of the same mask
    parts = split_at_junctions(a | b | far)
    assert len(parts) == 2
    check_partition(parts, a | b | far)
    assert any((p & far).sum() == far.sum() for p in parts)


def test_postfilter_splits_when_asked_and_keeps_scores():
    x = line_mask((20, 120), (300, 120)) | line_mask((160, 10), (160, 230))
    inst = [Instance(x, 0.8, 3)]
    assert len(postfilter(inst, PostFilterCfg())) == 1  # off by default
    out = postfilter(inst, PostFilterCfg(split_junctions=True))
    assert len(out) == 2 and all(i.score == 0.8 and i.label == 3 for i in out)


def test_split_suffix_wraps_any_registered_model(monkeypatch):
    from cablesort.perception import segmenter as sg

    x = line_mask((20, 120), (300, 120)) | line_mask((160, 10), (160, 230))

    class Merged:  # a plug-in model that gives two crossing cables one mask
        name = "merged"

        def predict(self, rgb):
            return [Instance(x, 0.9)]

    monkeypatch.setitem(sg._REGISTRY, "merged", lambda ck: Merged())
    seg = sg.get_segmenter("merged+split")
    assert isinstance(seg, sg.JunctionSplit) and seg.name == "merged+split"
    rgb = np.zeros((H, W, 3), np.uint8)
    assert len(sg.get_segmenter("merged").predict(rgb)) == 1
    out = seg.predict(rgb)
    assert len(out) == 2 and all(i.score == 0.9 for i in out)
    with pytest.raises(SpecError, match="^--model: unknown model suffix '\\+nope'"):
        sg.get_segmenter("merged+nope")


@pytest.mark.parametrize("width", [5, 9])
def test_cable_bending_where_it_crosses_is_still_followed_through(width):
    bent = np.zeros((H, W), np.uint8)
    cv2.polylines(bent, [np.array([(20, 190), (160, 130), (300, 30)], np.int32)], False, 1, width)
    bent = bent.astype(bool)  # bends by about 13 degrees at the crossing
    other = line_mask((60, 20), (250, 230), width)
    parts = split_at_junctions(bent | other)
    assert len(parts) == 2
    assert min(score_image(parts, [bent & ~other, other & ~bent]).matched_ious) > 0.8


def test_a_real_merged_crossing_is_split():
    """fastseg's mask of two thin cables crossing (test seed 16, cables 1 and 3, the split off):
    the first merge of two thin crossing cables in a scan of test seeds from 0; one of them is
    also broken twice by an occluder. Labels: 1 and 2 the true cables, 3 mask pixels of
    neither."""
    from pathlib import Path

    lab = cv2.imread(str(Path(__file__).parent / "data" / "merged_x_seed16.png"), 0)
    parts = split_at_junctions(lab > 0)
    assert len(parts) == 2
    ious = score_image(parts, [lab == 1, lab == 2]).matched_ious
    assert min(ious) > 0.6, ious


def test_masks_in_fortran_order_with_small_holes_split_as_c_order_ones():
    """pycocotools decodes masks in Fortran order; hole filling must take them too."""
    x = line_mask((40, 40), (280, 200)) | line_mask((40, 200), (280, 40))
    x[79:82, 99:102] = False  # a 9 px hole inside one line, filled before skeletonising
    parts_c = split_at_junctions(x)
    parts_f = split_at_junctions(np.asfortranarray(x))
    assert len(parts_c) == len(parts_f) == 2
    assert all(np.array_equal(a, b) for a, b in zip(parts_c, parts_f, strict=True))


def _alpha(size: float, cx: float = 110, cy: float = 120, tmax: float = 2.2) -> np.ndarray:
    """(n, 2) col, row points of a cable with one loop (the nodal cubic): its two strands cross
    at the loop's neck, the loop is about ``size`` px long and 0.4 ``size`` px wide."""
    t = np.linspace(-tmax, tmax, 800)
    return np.c_[cx + size * (t**2 - 1), cy + 0.5 * size * (t**3 - t)]


@pytest.mark.parametrize("size", [20, 30, 40, 60])
@pytest.mark.parametrize("width", [5, 9, 13])
def test_a_tight_loop_stays_with_its_cable(size, width):
    """A loop as small as two to six widths: filled in, its skeleton is a spur beside the neck
    (two arms left: one cable bending); open, its two ends meet at the neck (a loop chain,
    which has no free end, joins the cable going through)."""
    cable = curve_mask(_alpha(size), width)
    assert len(split_at_junctions(cable)) == 1


@pytest.mark.parametrize(("size", "tmax", "col"), [(30, 1.9, 160), (60, 1.6, 180)])
def test_a_looped_cable_and_a_crossing_one_are_two(size, tmax, col):
    looped = curve_mask(_alpha(size, tmax=tmax), 7)
    straight = line_mask((col, 10), (col, 230), 7)  # crosses both tails, away from the loop
    parts = split_at_junctions(looped | straight)
    assert len(parts) == 2
    check_partition(parts, looped | straight)
    ious = score_image(parts, [looped & ~straight, straight & ~looped]).matched_ious
    assert min(ious) > 0.85


def test_a_cable_crossing_the_loop_itself_leaves_the_loop_with_its_cable():
    looped = curve_mask(_alpha(60), 7)  # the loop spans columns 50-110, rows 108-132
    straight = line_mask((80, 10), (80, 230), 7)
    parts = split_at_junctions(looped | straight)
    assert len(parts) == 2
    ious = score_image(parts, [looped & ~straight, straight & ~looped]).matched_ious
    assert min(ious) > 0.85


def test_bridge_seeds_match_lines_drawn_on_the_whole_crop():
    """The bridges across junctions seed their cable exactly as a line drawn over the whole
    crop would, earlier seeds kept, also for bridges that reach the crop's edge."""
    from cablesort.structure.split import _nearest_cable

    rng = np.random.default_rng(4)
    branches = np.zeros((40, 60), np.int32)
    branches[10, 5:55] = 1
    branches[5:35, 30] = 2
    branches[30, 0:20] = 3
    roots = np.array([0, 1, 2, 1])
    bridges = [
        (int(rng.integers(1, 4)), rng.uniform(0, 59, 2), rng.uniform(0, 39, 2)) for _ in range(12)
    ]
    bridges += [
        (1, np.array([0.0, 0.0]), np.array([59.0, 39.0])),
        (2, np.array([59.4, 0.2]), np.array([0.0, 39.0])),
    ]
    cables = [1, 2]
    seeds = np.zeros(branches.shape, np.int32)  # the reference: one full-crop canvas per line
    for k, c in enumerate(cables, start=1):
        seeds[(branches > 0) & (roots[branches] == c)] = k
    for b, pa, pb in bridges:
        if int(roots[b]) in cables:
            line = np.zeros_like(seeds, np.uint8)
            p0, p1 = np.rint(pa).astype(int), np.rint(pb).astype(int)
            cv2.line(line, (int(p0[0]), int(p0[1])), (int(p1[0]), int(p1[1])), 1, 1)
            seeds[(line > 0) & (seeds == 0)] = cables.index(int(roots[b])) + 1
    _, near = cv2.distanceTransformWithLabels(
        (seeds == 0).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    lut = np.zeros(int(near.max()) + 1, np.int32)
    lut[near[seeds > 0]] = seeds[seeds > 0]
    assert np.array_equal(_nearest_cable(branches, roots, bridges, cables), lut[near])


@pytest.mark.parametrize("angle", [16, 20, 25])
def test_shallow_crossing_pairs_across_its_two_forks(angle):
    # At a small angle the skeleton of the overlap is a short branch with a fork at each end:
    # each fork on its own pairs the branch with one arm, and one cable ends there.
    a, b = two_cables_at(angle)
    truth = [a & ~b, b & ~a]
    forks = split_at_junctions(a | b, SplitCfg(fork_pair_widths=0))
    assert len(forks) != 2 or min(score_image(forks, truth).matched_ious) < 0.6
    parts = split_at_junctions(a | b, SplitCfg(fork_pair_widths=4))
    assert len(parts) == 2
    check_partition(parts, a | b)
    assert min(score_image(parts, truth).matched_ious) > 0.85


@pytest.mark.parametrize("spread", [15, 20])
def test_cable_crossing_itself_at_a_small_angle_stays_whole(spread):
    u = np.linspace(-1.6, 1.6, 800)  # an alpha loop whose crossing is 19 and 25 deg
    loop = curve_mask(np.c_[160 + 90 * (u**2 - 1), 120 + spread * u * (u**2 - 1)], 7)
    assert len(split_at_junctions(loop, SplitCfg(fork_pair_widths=0))) == 2  # cut at it
    (part,) = split_at_junctions(loop, SplitCfg(fork_pair_widths=4))
    assert np.array_equal(part, loop)
    x = line_mask((20, 120), (300, 120)) | line_mask((160, 10), (160, 230))  # a right-angle X
    assert len(split_at_junctions(x, SplitCfg(fork_pair_widths=4))) == 2  # forks only
