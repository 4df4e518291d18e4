"""Colour split: one mask over two touching cables of different colours is cut in two; one
cable in light and shade, or with a highlight along it, stays whole."""

from __future__ import annotations

import cv2
import numpy as np

from cablesort.perception.segmenter import Instance, merge_fragments
from cablesort.structure.colour_split import split_by_colour
from cablesort.structure.continuation import ContinuationCfg

H, W = 360, 480


def _thick(poly: list[list[float]], width: int = 11) -> np.ndarray:
    img = np.zeros((H, W), np.uint8)
    cv2.polylines(img, [np.rint(np.array(poly)).astype(np.int32)], False, 1, width, cv2.LINE_AA)
    return img > 0


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def _two_touching_cables() -> tuple[np.ndarray, np.ndarray]:
    """A red cable and a blue one that run side by side over 120 px and part as a V: one
    connected mask whose skeleton has no X, so the junction split cannot cut it."""
    a = _thick([[40, 200], [200, 190], [320, 190], [440, 90]])
    b = _thick([[40, 168], [200, 179], [320, 179], [440, 300]]) & ~a
    return a, b


def test_two_touching_cables_of_different_colours_in_one_mask_are_cut_in_two():
    a, b = _two_touching_cables()
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[a], rgb[b] = (210, 40, 40), (40, 70, 210)
    parts = split_by_colour(rgb, [a | b])[0]
    assert len(parts) == 2
    best = sorted(max(_iou(p, t) for p in parts) for t in (a, b))
    assert best[0] > 0.9
    assert not (parts[0] & parts[1]).any() and ((parts[0] | parts[1]) == (a | b)).all()


def test_merge_fragments_cuts_the_merged_pair_unless_colour_split_is_off():
    a, b = _two_touching_cables()
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[a], rgb[b] = (210, 40, 40), (40, 70, 210)
    one = [Instance(a | b, 0.9)]
    assert len(merge_fragments(rgb, one)) == 2
    assert len(merge_fragments(rgb, one, ContinuationCfg(colour_split=False))) == 1


def test_two_cables_of_one_colour_are_left_to_geometry():
    a, b = _two_touching_cables()
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[a | b] = (210, 40, 40)
    assert len(split_by_colour(rgb, [a | b])[0]) == 1


def test_one_cable_in_light_and_shade_stays_one():
    """Lightness counts half (as in the chain merge, whose test uses the same red): a red
    cable whose far half lies in shadow, 32 % darker, more than 30 plain Lab units from its
    lit half, is one cable."""
    m = _thick([[40, 180], [440, 180]], 13)
    rgb = np.full((H, W, 3), 90, np.uint8)
    ramp = np.clip((np.arange(W) - 200) / 40.0, 0, 1)[None, :, None]  # shade from x = 200 on
    red = np.array([220, 60, 50], float)
    img = red * (1 - 0.32 * ramp) * np.ones((H, 1, 1))
    rgb[m] = img[m].astype(np.uint8)
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(float)
    left, right = m & (np.arange(W) < 180)[None], m & (np.arange(W) > 260)[None]
    assert np.linalg.norm(lab[left].mean(0) - lab[right].mean(0)) > 30  # plain Lab would cut
    assert len(split_by_colour(rgb, [m])[0]) == 1


def test_a_highlight_along_one_cable_stays_part_of_it():
    """A white specular streak 3 px wide down the middle of a dark cable: two colour groups
    far apart, but one of them is much thinner than the cable."""
    m = _thick([[40, 180], [440, 180]], 15)
    streak = _thick([[40, 180], [440, 180]], 3) & m
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[m] = (30, 30, 120)
    rgb[streak] = (245, 245, 245)
    assert len(split_by_colour(rgb, [m])[0]) == 1


def test_a_small_instance_is_never_cut():
    a = _thick([[40, 200], [90, 200]])
    b = _thick([[40, 188], [90, 188]]) & ~a
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[a], rgb[b] = (210, 40, 40), (40, 70, 210)
    assert len(split_by_colour(rgb, [a | b])[0]) == 1  # under twice the 800 px minimum


def test_geo_drops_what_is_too_short_for_a_cable():
    """A box 60 px square (one width long) is not a cable; a cable 400 px long and 11 wide
    (about 36 widths) is; ``min_length_widths=0`` keeps both."""
    from cablesort.structure.shape import length_in_widths

    cable = _thick([[40, 300], [440, 300]])
    box = np.zeros((H, W), bool)
    box[40:100, 200:260] = True
    assert length_in_widths(box) < 3 and length_in_widths(cable) > 25
    rgb = np.full((H, W, 3), 90, np.uint8)
    rgb[cable], rgb[box] = (210, 40, 40), (40, 70, 210)
    inst = [Instance(cable, 0.9), Instance(box, 0.9)]
    kept = merge_fragments(rgb, inst)
    assert len(kept) == 1 and (kept[0].mask == cable).all()
    assert len(merge_fragments(rgb, inst, ContinuationCfg(min_length_widths=0))) == 2


def test_long_enough_agrees_with_the_skeleton_measure():
    from cablesort.structure.shape import length_in_widths, long_enough

    box = np.zeros((H, W), bool)
    box[40:100, 200:260] = True
    shapes = [_thick([[40, 300], [440, 300]]), box, _thick([[40, 40], [120, 60]], 9)]
    shapes.append(np.zeros((H, W), bool))
    for m in shapes:
        for n in (1, 5, 10, 30):
            assert long_enough(m, n) == (length_in_widths(m) >= n)


def _speckled_box() -> np.ndarray:
    """A page 120 px square whose mask has a speck missing every 15 px (printed text) and a
    3 px slit (a fold): holes narrower than anything the page is wide."""
    box = np.zeros((H, W), bool)
    box[40:160, 200:320] = True
    for r in range(48, 160, 15):
        for c in range(208, 320, 15):
            box[r : r + 3, c : c + 3] = False
    box[60:140, 250:253] = False
    return box


def test_specks_and_slits_do_not_make_a_page_look_like_a_cable():
    from cablesort.structure.shape import length_in_widths, long_enough

    box = _speckled_box()
    assert length_in_widths(box) < 5 and not long_enough(box, 10)
    cable = _thick([[40, 300], [440, 300]])
    cable[298:301, 100:200] = False  # a slit along its highlight: still a cable, as long
    assert length_in_widths(cable) > 25 and long_enough(cable, 10)
    for n in (1, 5, 10, 30):
        assert long_enough(box, n) == (length_in_widths(box) >= n)


def _embedding_of(parts: list[np.ndarray], values: list[float], noise: float = 0.1) -> np.ndarray:
    """(6, H/2, W/2) embeddings: value k along the first axis on part k (half resolution),
    with noise, 0 elsewhere."""
    rng = np.random.default_rng(0)
    emb = rng.normal(0, noise, (6, H // 2, W // 2)).astype(np.float32)
    for p, v in zip(parts, values, strict=True):
        half = cv2.resize(p.astype(np.uint8), (W // 2, H // 2), interpolation=cv2.INTER_NEAREST)
        emb[0][half > 0] += v
    return emb


def test_two_same_coloured_cables_one_mask_are_cut_by_their_embeddings():
    """Two touching cables of one colour in one mask (the grouping radius took both): their
    embeddings 2 units apart cut it into the two cables, 1 unit apart (inside the 1.3 bar) do
    not; one cable stays whole, also when a short stretch at its end has another embedding
    (too short for a cable)."""
    from cablesort.perception.fastseg import split_by_embedding

    a, b = _two_touching_cables()
    one = [Instance(a | b, 0.9, 0)]
    parts = split_by_embedding(_embedding_of([a, b], [0.0, 2.0]), one, 1.3)
    assert len(parts) == 2 and all(p.score == 0.9 for p in parts)
    best = sorted(max(_iou(p.mask, t) for p in parts) for t in (a, b))
    assert best[0] > 0.9
    assert len(split_by_embedding(_embedding_of([a, b], [0.0, 1.0]), one, 1.3)) == 1
    # one cable with one embedding, and one whose end carries a short patch of another: whole
    cable = [Instance(a, 0.9, 0)]
    assert len(split_by_embedding(_embedding_of([a], [1.0]), cable, 1.3)) == 1
    tip = a & (np.arange(W)[None, :] > 420)
    assert tip.sum() > 0
    emb = _embedding_of([a & ~tip, tip], [0.0, 3.0])
    assert len(split_by_embedding(emb, cable, 1.3)) == 1  # the tip is too short for a cable


def test_geo_turns_the_embedding_split_on_for_fastseg_and_its_mono_twin():
    """``fastseg+geo`` cuts by embedding (ContinuationCfg.embed_split), plain fastseg does not,
    and a checkpoint that sets it negative keeps it off under ``+geo``."""
    from dataclasses import replace

    from cablesort.perception.fastseg import FastSeg, FastSegCfg, FastSegNet
    from cablesort.perception.segmenter import GeometricMerge

    seg = FastSeg(FastSegNet(FastSegCfg(channels=(8, 16, 24))), FastSegCfg(channels=(8, 16, 24)))
    seg.mono_twin = FastSeg(FastSegNet(FastSegCfg(channels=(8, 16, 24))), seg.cfg)
    assert seg.cfg.embed_split == 0
    geo = GeometricMerge(seg)
    assert seg.cfg.embed_split == geo.cfg.embed_split == 1.3
    assert seg.mono_twin.cfg.embed_split == 1.3
    off = FastSeg(seg.net, replace(seg.cfg, embed_split=-1.0))
    GeometricMerge(off)
    assert off.cfg.embed_split == -1.0
