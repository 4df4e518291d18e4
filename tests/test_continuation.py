"""Geometric continuation: fragments of one looping cable merge, two crossing cables of one
colour stay apart."""

from __future__ import annotations

import cv2
import numpy as np

from cablesort.structure.continuation import ContinuationCfg, geometric_chains, merge_along_chains
from cablesort.structure.split import SplitCfg

H, W = 360, 480


def _thick(poly: np.ndarray, width: int = 9) -> np.ndarray:
    img = np.zeros((H, W), np.uint8)
    cv2.polylines(img, [np.rint(poly).astype(np.int32)], False, 1, width, cv2.LINE_AA)
    return img > 0


def _figure_eight(n: int = 400) -> np.ndarray:
    t = np.linspace(0.15, 2 * np.pi - 0.15, n)  # open ends, one self-crossing in the middle
    return np.c_[W / 2 + 150 * np.sin(t), H / 2 + 110 * np.sin(t) * np.cos(t)]


def test_a_figure_eight_cut_into_fragments_is_merged_into_one_cable():
    poly = _figure_eight()
    whole = _thick(poly)
    # a learned embedding's kind of error: the cable in three pieces, cut at arbitrary points
    cuts = [0, 130, 260, len(poly)]
    frags = [_thick(poly[a : b + 1]) & whole for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[whole] = (200, 60, 40)
    assert len(geometric_chains([whole])) == 1  # the skeleton's chain runs through its crossing
    groups = merge_along_chains(rgb, frags)
    assert sorted(map(sorted, groups)) == [[0, 1, 2]]


def test_two_crossing_cables_of_one_colour_stay_two():
    a = _thick(np.array([[60, 60], [420, 300]], float))
    b = _thick(np.array([[60, 300], [420, 60]], float))
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[a | b] = (30, 30, 30)  # both black
    inst = [a, b & ~a]
    assert len(geometric_chains(inst)) == 2
    assert sorted(map(sorted, merge_along_chains(rgb, inst))) == [[0], [1]]


def test_pieces_of_different_colours_on_one_chain_are_not_merged():
    poly = _figure_eight()
    first, second = _thick(poly[:200]), _thick(poly[199:]) & ~_thick(poly[:200])
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[first], rgb[second] = (220, 40, 40), (40, 60, 220)
    assert sorted(map(sorted, merge_along_chains(rgb, [first, second]))) == [[0], [1]]


def test_embeddings_far_apart_refuse_a_merge_that_grey_cannot():
    """Two grey pieces on one chain merge by colour alone; with mean embeddings ``embed_veto``
    (2.0) or more apart they stay two (a grey camera: colour cannot refuse), with closer ones
    they merge; ``embed_veto`` 0 turns the veto off; ``merge_fragments`` uses the embeddings
    fastseg puts on its instances on a grey image and not on a colour one."""
    from cablesort.perception.instance import Instance
    from cablesort.perception.segmenter import merge_fragments

    poly = _figure_eight()
    first, second = _thick(poly[:200]), _thick(poly[199:]) & ~_thick(poly[:200])
    rgb = np.full((H, W, 3), 20, np.uint8)
    rgb[first | second] = 128
    pair = [first, second]
    near, far = [np.zeros(6), np.full(6, 0.5)], [np.zeros(6), np.r_[2.5, np.zeros(5)]]
    assert sorted(map(sorted, merge_along_chains(rgb, pair))) == [[0, 1]]
    assert sorted(map(sorted, merge_along_chains(rgb, pair, embeddings=near))) == [[0, 1]]
    assert sorted(map(sorted, merge_along_chains(rgb, pair, embeddings=far))) == [[0], [1]]
    off = ContinuationCfg(embed_veto=0.0)
    assert sorted(map(sorted, merge_along_chains(rgb, pair, off, embeddings=far))) == [[0, 1]]
    inst = [Instance(m, 0.9, -1, e) for m, e in zip(pair, far, strict=True)]
    assert len(merge_fragments(rgb, inst)) == 2
    assert len(merge_fragments(rgb, [Instance(m, 0.9) for m in pair])) == 1
    rgb[first | second] = (150, 120, 100)  # a colour image: colour decides, not the embedding
    assert len(merge_fragments(rgb, inst)) == 1


def test_one_cable_in_light_and_shade_merges_but_black_and_white_do_not():
    """Shading changes a jacket's lightness along the cable far more than its hue (CIE94's
    textile weighting, k_L = 2): a red cable half in shadow is one cable; a black and a white
    cable on one chain stay two."""
    poly = _figure_eight()
    first, second = _thick(poly[:200]), _thick(poly[199:]) & ~_thick(poly[:200])
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[first] = (220, 60, 50)
    rgb[second] = (150, 40, 34)  # the same red, 32 % darker: Lab distance > 30, chroma close
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(float)
    assert np.linalg.norm(lab[first].mean(0) - lab[second].mean(0)) > 30  # plain Lab refuses
    assert sorted(map(sorted, merge_along_chains(rgb, [first, second]))) == [[0, 1]]
    rgb[first], rgb[second] = (235, 235, 235), (25, 25, 25)
    assert sorted(map(sorted, merge_along_chains(rgb, [first, second]))) == [[0], [1]]


def test_a_thin_rim_along_a_cable_joins_it_and_a_crossing_cable_does_not():
    from cablesort.structure.continuation import absorb_slivers

    body = _thick(np.array([[40, 180], [440, 180]], float), 15)
    rim = body & ~_thick(np.array([[40, 180], [440, 180]], float), 9)  # its two 3 px edges
    core = body & ~rim
    under = _thick(np.array([[240, 20], [240, 340]], float), 15) & ~body  # crosses below it
    assert absorb_slivers([core, rim, under]) == [0, 0, 2]
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[body | under] = (30, 30, 30)  # one colour: only the shapes tell them apart
    groups = merge_along_chains(rgb, [core, rim, under])
    assert sorted(map(sorted, groups)) == [[0, 1], [2]]
    # a thin cable lying alongside a thick one, but along less than half of itself, stays
    thin = _thick(np.array([[200, 192], [440, 300]], float), 5) & ~body
    assert absorb_slivers([core | rim, thin]) == [0, 1]


def test_chains_split_two_same_coloured_cables_given_one_group_and_keep_a_figure_eight():
    """An embedding that leans on colour gives two crossing black cables one instance: four
    free ends, so ``+chains`` splits it at the junction into the two cables. A figure-eight,
    one cable with two ends, stays whole; ``+geo`` alone leaves the pair as one."""
    from cablesort.perception.instance import Instance
    from cablesort.perception.segmenter import merge_fragments, split_many_ended
    from cablesort.structure.shape import mask_shape

    a = _thick(np.array([[60, 60], [420, 300]], float))
    b = _thick(np.array([[60, 300], [420, 60]], float))
    rgb = np.full((H, W, 3), 200, np.uint8)
    rgb[a | b] = (30, 30, 30)
    assert mask_shape(a | b).free_ends(2.0) == 4
    assert len(merge_fragments(rgb, [Instance(a | b, 0.9)])) == 1
    out = split_many_ended(rgb, merge_fragments(rgb, [Instance(a | b, 0.9)]))
    assert len(out) == 2
    for m in (a, b):
        assert max((o.mask & m).sum() / (o.mask | m).sum() for o in out) > 0.8
    eight = _thick(_figure_eight())
    rgb8 = np.full((H, W, 3), 200, np.uint8)
    rgb8[eight] = (30, 30, 30)
    assert mask_shape(eight).free_ends(2.0) == 2
    kept = split_many_ended(rgb8, [Instance(eight, 0.9)])
    assert len(kept) == 1 and (kept[0].mask == eight).all()


def test_colour_tells_two_cables_that_touch_and_part_from_two_that_cross():
    """A red V over a blue Λ, touching at their tips: each cable's way in continues the other's
    way out more straightly (2° against 44°), so geometry alone pairs them as an X; with the
    image's colour each chain keeps one cable."""

    def poly(pts: list[tuple[int, int]]) -> np.ndarray:
        m = np.zeros((200, 240), np.uint8)
        cv2.polylines(m, [np.array(pts, np.int32)], False, 1, 9)
        return m > 0

    red = poly([(10, 50), (120, 98), (230, 50)])
    blue = poly([(10, 150), (120, 106), (230, 150)]) & ~red
    rgb = np.full((200, 240, 3), 90, np.uint8)
    rgb[red], rgb[blue] = (200, 40, 40), (40, 40, 200)
    for image, pure in ((rgb, True), (None, False)):
        chains = [
            c for c in geometric_chains([red, blue], ContinuationCfg(), image) if c.sum() > 200
        ]
        share = sorted(float((c & red).sum() / c.sum()) for c in chains)
        assert len(chains) == 2
        assert (share[0] < 0.05 and share[1] > 0.95) == pure, share
    off = ContinuationCfg(split=SplitCfg(max_colour_dist=0.0))  # the switch: geometry alone
    chains = [c for c in geometric_chains([red, blue], off, rgb) if c.sum() > 200]
    assert all(0.3 < (c & red).sum() / c.sum() < 0.7 for c in chains)
