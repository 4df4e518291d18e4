"""Structure on hand-drawn masks with known answers, and on rendered test scenes."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cablesort.structure import CableGraph, analyze, mask_pieces

H, W = 240, 320


def line_mask(p0, p1, width=9, shape=(H, W)) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.line(m, p0, p1, 1, width)
    return m.astype(bool)


def test_straight_line_is_one_ordered_piece():
    m = line_mask((30, 120), (290, 120), width=9)
    (piece,) = mask_pieces(m)
    cols = piece.uv[:, 0]
    assert np.all(np.diff(cols) > 0) or np.all(np.diff(cols) < 0)  # ordered end to end
    assert abs(piece.length_px - 260) < 12  # reaches (nearly) both tips
    np.testing.assert_allclose(piece.uv[:, 1], 120, atol=1.0)
    assert 8 <= piece.width_px <= 12


def test_mask_touching_the_image_border():
    m = np.zeros((H, W), bool)
    m[:, :12] = True  # a wide blob along the whole left edge: no background in its crop
    m |= line_mask((0, 120), (319, 120), width=7)
    pieces = mask_pieces(m)
    assert pieces and all(np.isfinite(p.width_px) for p in pieces)


def test_mask_split_in_two_keeps_both_parts_as_segments():
    m = line_mask((20, 100), (140, 100)) | line_mask((180, 100), (300, 100))
    pieces = mask_pieces(m)
    assert len(pieces) == 2
    st = analyze(np.full((H, W, 3), 128, np.uint8), [m])
    assert len(st.graphs[0].segments) == 2
    assert all(s.length_px > 100 for s in st.graphs[0].segments)


def test_t_junction_gives_one_simple_path_along_the_longest_route():
    bar = line_mask((40, 60), (280, 60), width=9)
    stem = line_mask((160, 60), (160, 200), width=9)
    (piece,) = mask_pieces(bar | stem)
    steps = np.linalg.norm(np.diff(piece.uv, axis=0), axis=1)
    assert steps.max() < 4.0  # no jumps: one continuous path
    # the longest end-to-end routes are bar (240 px) or half bar + stem (~260 px)
    assert piece.length_px > 0.9 * 240


def test_loop_is_followed_through_its_own_crossing():
    m = np.zeros((300, 300), np.uint8)
    s = np.linspace(-1.6, 1.6, 600)
    curve = np.c_[150 + 90 * (s**2 - 1), 150 + 60 * s * (s**2 - 1)]
    cv2.polylines(m, [curve.astype(np.int32)], False, 1, 7)
    (piece,) = mask_pieces(m.astype(bool))
    true_len = np.linalg.norm(np.diff(curve, axis=0), axis=1).sum()
    assert abs(piece.length_px - true_len) < 0.06 * true_len


def test_skeleton_junctions_are_branches_with_long_arms_only():
    """An X or a T in one mask (two cables a segmenter merged) and a loop's self-crossing are
    junctions; a bump on the outline, a diagonal line's staircase and a bend are not."""
    from skimage.morphology import skeletonize

    from cablesort.structure.centerline import skeleton_junctions

    def junctions(m):
        return skeleton_junctions(skeletonize(m), 1.5 * 9)

    x = line_mask((40, 40), (280, 200)) | line_mask((40, 200), (280, 40))
    (j,) = junctions(x)
    assert np.linalg.norm(j - (160, 120)) < 4
    t = line_mask((40, 60), (280, 60)) | line_mask((160, 60), (160, 200))
    (j,) = junctions(t)
    assert np.linalg.norm(j - (160, 60)) < 6
    bumpy = line_mask((30, 120), (290, 120)).astype(np.uint8)
    for c in (80, 150, 220):
        cv2.circle(bumpy, (c, 125), 5, 1, -1)  # blobs on the outline: short skeleton spurs
    assert len(junctions(bumpy.astype(bool))) == 0
    assert len(junctions(line_mask((20, 10), (300, 230)))) == 0
    bend = line_mask((40, 200), (160, 60)) | line_mask((160, 60), (280, 200))
    assert len(junctions(bend)) == 0
    m = np.zeros((300, 300), np.uint8)
    u = np.linspace(-1.6, 1.6, 600)
    cv2.polylines(
        m, [np.c_[150 + 90 * (u**2 - 1), 150 + 60 * u * (u**2 - 1)].astype(np.int32)], False, 1, 7
    )
    (j,) = skeleton_junctions(skeletonize(m.astype(bool)), 1.5 * 7)
    assert np.linalg.norm(j - (150, 150)) < 5  # the curve crosses itself at u = ±1
    (piece,) = mask_pieces(x)
    assert len(piece.junctions) == 1  # pieces carry them


def draw_x(over_colour, under_colour, amodal=False):
    """Red horizontal cable over a blue vertical one (drawn in that order)."""
    img = np.full((H, W, 3), 90, np.uint8)
    cv2.line(img, (160, 20), (160, 220), under_colour, 11)
    cv2.line(img, (20, 120), (300, 120), over_colour, 11)
    over = line_mask((20, 120), (300, 120), 11)
    under = line_mask((160, 20), (160, 220), 11)
    if not amodal:
        under &= ~over
    return img, over, under


@pytest.mark.parametrize("amodal", [False, True])
def test_x_crossing_over_under_from_masks_and_colour(amodal):
    img, over, under = draw_x((220, 40, 40), (40, 60, 220), amodal)
    st = analyze(img, [under, over])  # instance 0 is the lower cable
    (site,) = st.sites
    np.testing.assert_allclose(site.uv, [160, 120], atol=3)
    assert (site.over, site.under) == (1, 0)
    assert site.confidence > 0.2
    if amodal:  # overlapping masks: only the colour cues can decide
        assert abs(site.cues["mask_continuity"]) < 0.2
        assert site.cues["reference_colour"] < 0 and site.cues["colour_variation"] < 0
    g_under, g_over = st.graphs
    assert g_under.n_covering == 1 and g_over.n_covering == 0
    assert len(g_under.segments) == 2  # split at the occluded crossing
    assert "occluded" in {k for s in g_under.segments for k in s.ends}
    assert len(g_over.segments) == 1 and g_over.segments[0].ends == ("free", "free")


def test_parallel_neighbours_are_not_a_crossing():
    a = line_mask((20, 100), (300, 100), 9)
    b = line_mask((20, 110), (300, 110), 9) & ~a
    st = analyze(np.full((H, W, 3), 100, np.uint8), [a, b])
    assert st.sites == []


def test_cable_graph_prints_and_serialises():
    img, over, under = draw_x((200, 200, 30), (30, 160, 30))
    st = analyze(img, [under, over])
    g: CableGraph = st.graphs[0]
    d = json.loads(g.to_json())
    assert d["n_covering"] == 1 and len(d["segments"]) == 2
    assert "under 1" in str(g)
    json.dumps(st.to_dict())


def test_rendered_scenes_over_under_matches_ground_truth(samples):
    from scipy.optimize import linear_sum_assignment

    n_match = n_ok = 0
    for s in samples.values():
        labels = [i for i in range(s.scene.n_cables) if (s.seg == i).any()]
        st = analyze(s.rgb, [s.seg == i for i in labels])
        gts = [x for x in s.crossings if 0 <= x.uv[0] < W * 2 and 0 <= x.uv[1] < H * 2]
        if not gts or not st.sites:
            continue
        D = np.array(
            [
                [
                    np.linalg.norm(x.uv - p.uv)
                    if {labels[p.a], labels[p.b]} == {x.over, x.under}
                    else 1e6
                    for p in st.sites
                ]
                for x in gts
            ]
        )
        r, c = linear_sum_assignment(D)
        for i, j in zip(r, c, strict=True):
            if D[i, j] < 12:
                n_match += 1
                n_ok += labels[st.sites[j].over] == gts[i].over
    assert n_match >= 8
    assert n_ok / n_match >= 0.9


def test_a_figure_eight_crossing_itself_is_a_self_crossing_with_its_upper_strand():
    """One mask, one colour: the strand drawn last (on top) keeps its shading across the
    crossing; the lower one's line crosses the upper strand's dark edges."""
    img = np.full((300, 300, 3), 200, np.uint8)
    u = np.linspace(-1.6, 1.6, 600)
    curve = np.c_[150 + 90 * (u**2 - 1), 150 + 60 * u * (u**2 - 1)]
    first, second = curve[u < 0], curve[u >= 0]  # they cross at u = -1 and u = +1

    def draw(poly):
        cv2.polylines(img, [poly.astype(np.int32)], False, (20, 20, 20), 11)  # dark rim
        cv2.polylines(img, [poly.astype(np.int32)], False, (60, 160, 60), 7)  # jacket

    draw(first)
    draw(second)  # on top
    mask = np.zeros((300, 300), np.uint8)
    cv2.polylines(mask, [curve.astype(np.int32)], False, 1, 11)
    st = analyze(img, [mask.astype(bool)])
    (site,) = st.sites
    assert site.is_self and site.a == site.b == site.over == 0
    np.testing.assert_allclose(site.uv, [150, 150], atol=5)
    i = int(np.argmin(np.linalg.norm(second - 150, axis=1)))  # the upper strand's direction
    t_up = second[min(i + 5, len(second) - 1)] - second[max(i - 5, 0)]
    t_up /= np.linalg.norm(t_up)
    assert abs(float(site.tangents[0] @ t_up)) > 0.9
    (g,) = st.graphs
    assert [c.role for c in g.crossings] == ["self"] and g.n_covering == 0
    assert "occluded" not in {k for e in g.endpoints for k in [e.kind]}


def test_self_crossing_order_holds_under_a_lighting_ramp_along_the_upper_strand():
    """Light that fades along the upper strand changes its colour along its length (the cue
    of 0.9.0 read that as the lower strand); its silhouette stays sharp across the crossing."""
    img = np.full((300, 300, 3), 200, np.uint8)
    u = np.linspace(-1.6, 1.6, 600)
    curve = np.c_[150 + 90 * (u**2 - 1), 150 + 60 * u * (u**2 - 1)]
    first, second = curve[u < 0], curve[u >= 0]
    for poly in (first, second):  # the second on top
        cv2.polylines(img, [poly.astype(np.int32)], False, (20, 20, 20), 11)
        cv2.polylines(img, [poly.astype(np.int32)], False, (60, 160, 60), 7)
    i = int(np.argmin(np.linalg.norm(second - 150, axis=1)))
    t_up = second[min(i + 5, len(second) - 1)] - second[max(i - 5, 0)]
    t_up /= np.linalg.norm(t_up)
    yy, xx = np.mgrid[:300, :300]
    along = (xx - 150) * t_up[0] + (yy - 150) * t_up[1]  # px along the upper strand
    light = np.clip(0.65 + along / 40.0, 0.25, 1.0)
    img = (img * light[..., None]).astype(np.uint8)
    mask = np.zeros((300, 300), np.uint8)
    cv2.polylines(mask, [curve.astype(np.int32)], False, 1, 11)
    (site,) = analyze(img, [mask.astype(bool)]).sites
    assert site.is_self
    assert abs(float(site.tangents[0] @ t_up)) > 0.9
