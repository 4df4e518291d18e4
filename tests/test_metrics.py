"""Segmentation metrics and post-filters on hand-made masks with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.perception import Instance
from cablesort.perception.metrics import aggregate, ideal_grouping, matches_at, score_image
from cablesort.perception.segmenter import PostFilterCfg, get_segmenter, min_area_px, postfilter


def bar(r0, r1, c0, c1, shape=(40, 60)):
    m = np.zeros(shape, bool)
    m[r0:r1, c0:c1] = True
    return m


A, B = bar(5, 10, 5, 55), bar(25, 30, 5, 55)  # two horizontal cables, 250 px each


def test_perfect():
    s = aggregate([score_image([A, B], [A, B])])
    assert (s.sem_iou, s.inst_miou, s.f1) == (1.0, 1.0, 1.0)


def test_shifted():
    shifted = np.roll(A, 1, axis=0)  # 5 rows, one row off: IoU = 4/6
    s = aggregate([score_image([shifted], [A])])
    assert s.inst_miou == pytest.approx(4 / 6)
    assert s.sem_iou == pytest.approx(4 / 6)
    assert s.f1 == 1.0  # still matched at IoU >= 0.5


def test_merged():
    s = aggregate([score_image([A | B], [A, B])])
    assert s.sem_iou == 1.0  # the foreground is perfect
    assert s.inst_miou == pytest.approx(0.5 / 2)  # one match at IoU 0.5, one unmatched
    assert s.precision == 1.0 and s.recall == 0.5


def test_split():
    left, right = bar(5, 10, 5, 30), bar(5, 10, 30, 55)
    s = aggregate([score_image([left, right], [A])])
    assert s.inst_miou == pytest.approx(0.5)
    assert s.sem_iou == 1.0
    assert s.precision == 0.5 and s.recall == 1.0


def test_empty():
    assert aggregate([score_image([], [])]).sem_iou == 1.0
    s = aggregate([score_image([], [A])])
    assert (s.sem_iou, s.inst_miou, s.f1) == (0.0, 0.0, 0.0)
    s = aggregate([score_image([A], [])])
    assert s.sem_iou == 0.0 and s.precision == 0.0


def strip(a: int, b: int) -> np.ndarray:
    """Pixels [a, b) of a 1 x 200 image."""
    m = np.zeros((1, 200), bool)
    m[0, a:b] = True
    return m


def test_f1_matches_at_the_threshold_not_through_the_max_iou_matching():
    # the matrix: max total IoU pairs (0,1) and (1,0), both below 0.5; one pair >= 0.5
    assert matches_at(np.array([[0.504, 0.33], [0.33, 0.0]])) == 1
    assert matches_at(np.array([[0.6, 0.7], [0.9, 0.0]])) == 2
    assert matches_at(np.zeros((0, 3))) == 0
    # the same situation in masks: g0 = [0,100), g1 = [100,200); p0 = [0,190) has IoU 100/190
    # with g0 and 90/200 with g1; p1 = [0,33) has IoU 0.33 with g0 and none with g1
    g, p = [strip(0, 100), strip(100, 200)], [strip(0, 190), strip(0, 33)]
    s = score_image(p, g)
    assert s.tp == 1  # p0 with g0 (IoU 0.526)
    assert s.matched_ious == pytest.approx([0.33, 0.45])  # InstmIoU keeps the max-IoU pairs


def test_metrics_pool_over_several_images():
    g, p = [strip(0, 100), strip(100, 200)], [strip(0, 190), strip(0, 33)]
    s = aggregate([score_image([A, B], [A, B]), score_image(p, g)])
    assert s.n_images == 2
    assert s.sem_iou == pytest.approx((1.0 + 190 / 200) / 2)  # mean over images
    assert s.inst_miou == pytest.approx((1.0 + 1.0 + 0.33 + 0.45) / 4)  # pooled over instances
    assert s.precision == pytest.approx(3 / 4) and s.recall == pytest.approx(3 / 4)
    assert s.f1 == pytest.approx(3 / 4)


def test_ideal_grouping_separates_grouping_from_foreground_errors():
    # merged but pixel-perfect foreground: grouping loses everything lost, the bound is 1
    merged = [A | B]
    assert aggregate([score_image(ideal_grouping(merged, [A, B]), [A, B])]).inst_miou == 1.0
    # split cable: also a pure grouping error
    split = [bar(5, 10, 5, 30), bar(5, 10, 30, 55)]
    assert aggregate([score_image(ideal_grouping(split, [A]), [A])]).inst_miou == 1.0
    # a row too many on A (next to A, nearer A than B): a foreground error, A's IoU 250/300
    fat = [bar(4, 10, 5, 55), B]
    s = aggregate([score_image(ideal_grouping(fat, [A, B]), [A, B])])
    assert s.inst_miou == pytest.approx((250 / 300 + 1.0) / 2)
    # a blob far from every cable is a false positive, not a grouping loss
    blob = [A, B, bar(15, 20, 20, 30)]
    assert aggregate([score_image(ideal_grouping(blob, [A, B]), [A, B])]).inst_miou == 1.0
    # nothing predicted: bound 0; no truth: nothing to score
    assert aggregate([score_image(ideal_grouping([], [A]), [A])]).inst_miou == 0.0
    assert ideal_grouping([A], []) == []


def test_postfilter_confidence_area_and_duplicates():
    insts = [
        Instance(A, 0.9),
        Instance(np.roll(A, 1, axis=1), 0.8),
        Instance(B, 0.3),
        Instance(bar(0, 2, 0, 3), 0.99),
    ]
    out = postfilter(insts, PostFilterCfg(min_score=0.5, min_area=20, dup_iou=0.7, ref_width=0))
    assert [o.score for o in out] == [0.9]


def test_postfilter_min_area_scales_with_the_image_width():
    # 60 px at 640 wide: a 300-px fragment stays in a 640-px image, not in a 1920-px photo
    cfg = PostFilterCfg(min_score=0.0, min_area=60)
    for width, kept in ((640, True), (1920, False)):
        m = np.zeros((width * 3 // 4, width), bool)
        m[100:110, 100:130] = True  # 300 px
        assert bool(postfilter([Instance(m, 0.9)], cfg)) is kept
    assert min_area_px(cfg, 1920) == 540 and min_area_px(cfg, 320) == 15
    assert min_area_px(PostFilterCfg(min_area=60, ref_width=0), 1920) == 60


def test_unknown_model_lists_valid_ones():
    with pytest.raises(SpecError, match="^--model: unknown model 'nope'; registered:"):
        get_segmenter("nope")


def test_luma_gaps_and_their_bins():
    """Two crossing cables 8 grey levels apart, a third far from both: gaps 8, 8, inf; the bins
    pool IoUs and share the lost IoU between them."""
    from cablesort.perception.metrics import by_luma_gap, luma_gaps

    rgb = np.zeros((60, 60, 3), np.uint8)
    h, v, far = np.zeros((60, 60), bool), np.zeros((60, 60), bool), np.zeros((60, 60), bool)
    h[20:24, :40] = True
    v[:40, 10:14] = True
    h &= ~v  # v lies over h at the crossing
    far[50:54, 45:58] = True
    rgb[h], rgb[v], rgb[far] = (100, 100, 100), (108, 108, 108), (30, 200, 30)
    gaps = luma_gaps(rgb, [h, v, far])
    assert gaps[:2] == [8.0, 8.0] and gaps[2] == float("inf")
    b = by_luma_gap([0.5, 0.7, 1.0], gaps)
    assert b["0-10"] == {"n": 2, "inst_miou": 0.6, "lost_share": 1.0}
    assert b["alone"] == {"n": 1, "inst_miou": 1.0, "lost_share": 0.0}
    assert "10-25" not in b  # empty bins are left out
    rgb[v] = (160, 160, 160)  # now 60 levels apart
    assert by_luma_gap([0.5, 0.7, 1.0], luma_gaps(rgb, [h, v, far]))[">=50"]["n"] == 2
    assert luma_gaps(rgb, []) == []
