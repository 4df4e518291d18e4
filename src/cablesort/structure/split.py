"""Split an instance mask that holds several cables at its skeleton junctions.

A segmenter that gives two crossing cables one mask (the commonest instance error of ours: same-
coloured cables whose embeddings do not separate) leaves an X- or T-shaped skeleton. Around each
junction (:func:`~cablesort.structure.centerline.skeleton_junctions`) the skeleton is cut out,
the arms leaving the cut disc are paired by straight continuation (a cable goes on through a
crossing, bending little), and the branches joined through pairs form *chains*. One chain means
one cable (a cable crossing itself joins up through its loop); several chains, each long enough
to be a cable, split the mask: every pixel goes to the chain nearest to it in the image.

Given the image's colour, arms pair only when their colours agree too (``max_colour_dist``): at a
shallow crossing, two cables that touch and part again look as straight as two that cross, and
their colours tell which.

Two rules keep a tight loop with its cable, where its crossing is too bent to pair straight: a
loop small enough to be filled in leaves a short spur into a blob beside the neck, and a
junction with two arms besides such spurs is one cable bending; an open loop whose chain has no
free end and returns to the junction it left is joined to the chain going through there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from cablesort import pixels
from cablesort.structure.centerline import (
    junction_radius,
    skeleton_ends,
    skeleton_junctions,
    skeleton_width_dist,
)
from cablesort.structure.pairing import (
    DEFAULT_PAIR_MODEL,
    FEATURES,
    line_offset,
    load_pair_model,
    pair_features,
)

if TYPE_CHECKING:
    from scipy.cluster.hierarchy import DisjointSet

__all__ = ["SplitCfg", "split_at_junctions"]


@dataclass(frozen=True)
class SplitCfg:
    """Junction splitting settings.

    Attributes:
        max_bend_deg: Two arms pair up (one cable going through) when they bend less than this
            from a straight line, deg.
        min_chain_widths: A chain shorter than this many mask widths (skeleton length) is a
            stub of the chain it touches, not a cable of its own.
        max_hole_area: Holes in the mask up to this area (px) are filled before skeletonising.
        spur_widths: A branch that ends free within this many mask widths of a junction, in
            a blob thicker than the cable, is the skeleton of a tight loop filled in: a
            junction with two arms besides such spurs is one cable bending there, whatever
            the angle.
        join_loops: A chain without a free end whose two open ends meet at one junction is
            a loop of the cable going through that junction (a cable has two ends; only its
            own loop comes back to the crossing it left), and joins it.
        max_colour_dist: Given the image's colour (``split_at_junctions(colour=...)``), two
            arms pair only when their mean colours along the arm (up to twice the tangent's
            reach from the junction, where the crossing's shade has faded) are closer than
            this: a cable keeps its colour through a crossing. In the units of the colour
            given (:func:`cablesort.structure.continuation.geometric_chains` gives CIELAB
            with lightness divided by its ``lightness_weight``). 0: geometry alone.
        pair_model: Given the image's colour, arms pair by a learned test instead
            (:mod:`cablesort.structure.pairing`): the shipped model (``"default"``,
            ``cablesort/models/pairing.json``), a model file of your own (``cablesort
            pairing``), or None for the rule above. Without an image the rule decides.
        fork_pair_widths: Two forks (junctions of three arms) joined by a skeleton branch of
            at most this many mask widths, whose other arms on each side continue that branch
            within ``max_bend_deg``, are one shallow crossing (two cables, or one cable and
            its own loop, crossing at a small angle: the skeleton of their overlap is a short
            branch with a fork at each end): the two discs and the branch become one junction
            region with four arms, which pair across it. 0: off (each fork pairs on its own,
            and one of the two cables ends there).
    """

    max_bend_deg: float = 50.0
    min_chain_widths: float = 6.0
    max_hole_area: int = 64
    spur_widths: float = 2.0
    join_loops: bool = True
    max_colour_dist: float = 30.0
    pair_model: str | None = "default"
    fork_pair_widths: float = 0.0


def _label8(img: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components of a bool image: (labels int32, count without background)."""
    n, lab = cv2.connectedComponents(img.astype(np.uint8), connectivity=8)
    return lab, n - 1


def _fill_small_holes(mask: np.ndarray, max_area: int) -> np.ndarray:
    """``mask`` (bool) with its holes of up to ``max_area`` px (contour area) filled."""
    u8 = np.ascontiguousarray(mask, dtype=np.uint8)  # COCO-decoded masks are Fortran-ordered
    contours, hier = cv2.findContours(u8, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hier is None:
        return mask
    small = [
        c
        for c, h in zip(contours, hier[0], strict=True)
        if h[3] >= 0 and cv2.contourArea(c) <= max_area  # a hole: has a parent
    ]
    if not small:
        return mask
    cv2.drawContours(u8, small, -1, 1, -1)
    return u8 > 0


def _arms(
    branches: np.ndarray, region: np.ndarray, reach: float
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Arms leaving one junction region: where skeleton branches start outside it.

    Args:
        branches: (h, w) int branch labels (0 = none), the skeleton minus every junction disc.
        region: (h, w) bool, one connected union of junction discs.
        reach: Length of arm (px from the region) over which its direction is measured.

    Returns:
        (branch label, start point (col, row), unit outward tangent) per arm.
    """
    rows, cols = np.flatnonzero(region.any(axis=1)), np.flatnonzero(region.any(axis=0))
    box = (rows[0], rows[-1] + 1, cols[0], cols[-1] + 1)
    return _arms_in_box(branches, region.view(np.uint8), 1, box, reach)


def _arms_in_box(
    branches: np.ndarray,
    regions: np.ndarray,
    g: int,
    box: tuple[int, int, int, int],
    reach: float,
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """:func:`_arms` of the region ``regions == g`` ((h, w) int labels), given its bounding
    box (r0, r1, c0, c1): only the labels near it are read."""
    m = int(np.ceil(reach)) + 3
    y0, x0 = max(box[0] - m, 0), max(box[2] - m, 0)
    y1, x1 = min(box[1] + m, regions.shape[0]), min(box[3] + m, regions.shape[1])
    reg, br = regions[y0:y1, x0:x1] == g, branches[y0:y1, x0:x1]
    dreg = cv2.distanceTransform((~reg).astype(np.uint8), cv2.DIST_L2, 5)
    lab, n = _label8((br > 0) & (dreg <= reach))
    out = []
    for k in range(1, n + 1):
        r, c = pixels.nonzero(lab == k)
        d = dreg[r, c]
        if d.min() > 2.5:  # a piece of branch near the region that does not leave it
            continue
        start = d <= d.min() + 1.5
        far = d >= d.max() - 1.5
        p0 = np.array([c[start].mean() + x0, r[start].mean() + y0])
        p1 = np.array([c[far].mean() + x0, r[far].mean() + y0])
        v = p1 - p0
        nv = float(np.linalg.norm(v))
        if nv > 1.0:
            b = int(np.bincount(br[r, c]).argmax())
            out.append((b, p0, v / nv))
    return out


def split_at_junctions(
    mask: np.ndarray,
    cfg: SplitCfg | None = None,
    min_area: int = 0,
    colour: np.ndarray | None = None,
) -> list[np.ndarray]:
    """The cables one instance mask holds.

    Args:
        mask: (H, W) bool instance mask.
        cfg: Settings.
        min_area: A part smaller than this (px) goes to the part it borders most (an instance
            filter would drop it, and the foreground with it).
        colour: (H, W, 3) float colour of the image the mask is of, for the colour test of
            ``cfg.max_colour_dist``; None pairs arms by geometry alone.

    Returns:
        (H, W) bool masks partitioning ``mask``: ``[mask]`` itself unless its skeleton has
        junctions whose arms pair up into two or more cable-long chains.
    """

    cfg = cfg or SplitCfg()
    mask = np.asarray(mask, bool)
    g = _graph(mask, cfg)
    if g is None:
        return [mask]
    (r0, r1, c0, c1), crop, width, radius, inside, branches, tips, dist = g
    col = None if colour is None else colour[r0:r1, c0:c1]
    spur = _spurs(branches, dist, tips, width, cfg)
    roots, bridges = _pair_arms(branches, inside, width, radius, cfg, tips, spur, col, dist)
    parts, _ = _label8(crop)
    cables_in = _cables_per_part(branches, roots, parts, cfg.min_chain_widths * max(width, 2.0))
    cables = [c for cs in cables_in.values() if len(cs) >= 2 for c in cs]
    if len(cables) < 2:
        return [mask]
    owner = _nearest_cable(branches, roots, bridges, cables)
    split = [p for p, cs in cables_in.items() if len(cs) >= 2]
    whole = (parts > 0) & ~np.isin(parts, split)
    for p in np.unique(parts[whole]):  # a part left whole goes to one cable: its pixels' mode
        sel = parts == p
        owner[sel] = np.bincount(owner[sel]).argmax()
    owner = np.where(mask[r0:r1, c0:c1], owner, 0)
    _absorb_small(owner, min_area)
    out = []
    for k in np.unique(owner[owner > 0]):
        m = np.zeros_like(mask)
        m[r0:r1, c0:c1] = owner == k
        out.append(m)
    return out if len(out) > 1 else [mask]


def _graph(mask: np.ndarray, cfg: SplitCfg) -> tuple | None:
    """The skeleton graph of one mask, on its crop: box (r0, r1, c0, c1), the crop with small
    holes filled, width and junction radius (px), the junction discs (bool), branch labels 1..n
    (the skeleton minus the discs), free ends per label (n + 1,) and the crop's distance to
    the background (px); None when the skeleton has no junction with two or more branches."""
    if np.count_nonzero(mask) < 30:
        return None
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    r0, c0 = max(rows[0] - 2, 0), max(cols[0] - 2, 0)
    r1, c1 = min(rows[-1] + 3, mask.shape[0]), min(cols[-1] + 3, mask.shape[1])
    crop = _fill_small_holes(mask[r0:r1, c0:c1], cfg.max_hole_area)
    skel, width, dist = skeleton_width_dist(crop)
    if np.count_nonzero(skel) < 4:
        return None
    radius = junction_radius(width)
    junctions = skeleton_junctions(skel, radius)  # (K, 2) col, row
    if not len(junctions):
        return None
    discs = np.zeros(skel.shape, np.uint8)
    for jc in junctions:
        cv2.circle(discs, (int(round(jc[0])), int(round(jc[1]))), int(round(radius)), 1, -1)
    inside = discs > 0
    branches, n = _label8(skel & ~inside)
    if n < 2:
        return None
    ends = skeleton_ends(skel)
    tips = np.bincount(branches[ends & (branches > 0)], minlength=n + 1)
    if cfg.fork_pair_widths > 0 and _join_fork_pairs(branches, inside, tips, width, cfg):
        branches, n = _label8(skel & ~inside)
        tips = np.bincount(branches[ends & (branches > 0)], minlength=n + 1)
    return (r0, r1, c0, c1), crop, width, radius, inside, branches, tips, dist


def _join_fork_pairs(
    branches: np.ndarray, inside: np.ndarray, tips: np.ndarray, width: float, cfg: SplitCfg
) -> bool:
    """Join each pair of forks that is one shallow crossing (``cfg.fork_pair_widths``) into
    one junction region, in place: the branch between them, widened by a pixel, is added to
    ``inside``. Returns whether any pair was joined.

    Args:
        branches: (h, w) int branch labels 1..n (the skeleton minus ``inside``).
        inside: (h, w) bool junction discs; changed in place.
        tips: (n + 1,) free skeleton ends per branch label.
        width: Mask width, px.
        cfg: Settings (``fork_pair_widths``, ``max_bend_deg``).
    """
    regions, n_regions = _label8(inside)
    if n_regions < 2:
        return False
    length = np.bincount(branches.ravel(), minlength=len(tips))
    short = (tips == 0) & (length <= cfg.fork_pair_widths * max(width, 2.0))
    short[0] = False
    if not short.any():
        return False
    reach = _arm_reach(width)
    boxes = pixels.label_boxes(regions, np.arange(1, n_regions + 1))
    forks: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for g in range(1, n_regions + 1):
        ys, xs = boxes[g]
        arms = _arms_in_box(branches, regions, g, (ys.start, ys.stop, xs.start, xs.stop), reach)
        if len(arms) == 3:
            forks[g] = arms
    cos_max = -np.cos(np.deg2rad(cfg.max_bend_deg))
    joined = np.zeros(len(tips), bool)
    at: dict[int, list[int]] = {}  # short branch -> the forks it is an arm of, once each
    for g, arms in forks.items():
        labels = [a[0] for a in arms]
        for b in labels:
            if short[b] and labels.count(b) == 1:
                at.setdefault(b, []).append(g)
    for b, gs in at.items():
        if len(gs) != 2:
            continue
        straight = True
        for g in gs:  # the fork's other two arms go on from the branch, bending little
            t = next(a[2] for a in forks[g] if a[0] == b)
            straight &= all(float(a[2] @ t) < cos_max for a in forks[g] if a[0] != b)
        joined[b] = straight
    if not joined.any():
        return False
    band = cv2.dilate(joined[branches].astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    inside |= band
    return True


def junction_pair_samples(
    masks: list[np.ndarray], colour: np.ndarray | None, cfg: SplitCfg | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Training samples for :class:`cablesort.structure.pairing.PairModel` from one image's
    true instance masks: for every junction of their union's skeleton, each pair of its arms
    (spurs of filled loops left out), its features and whether both arms lie on one true cable.

    Args:
        masks: (H, W) bool true instance masks.
        colour: (H, W, 3) float colour as :func:`cablesort.structure.continuation.
            geometric_chains` gives it (CIELAB, lightness divided by 2), or None.
        cfg: Settings.

    Returns:
        Features (m, len(pairing.FEATURES)) and labels (m,) 1 = one cable.
    """
    cfg = cfg or SplitCfg()
    xs, ys = [np.zeros((0, len(FEATURES)))], [np.zeros(0)]
    if not masks:
        return xs[0], ys[0]
    truth = np.zeros(masks[0].shape, np.int32)
    for k, m in enumerate(masks, start=1):
        truth[m] = k
    n_pieces, pieces = cv2.connectedComponents((truth > 0).astype(np.uint8), connectivity=8)
    for k in range(1, n_pieces):
        g = _graph(pieces == k, cfg)
        if g is None:
            continue
        (r0, r1, c0, c1), crop, width, _, inside, branches, tips, dist = g
        spur = _spurs(branches, dist, tips, width, cfg)
        members = _members(branches)
        label = np.zeros(len(members), np.int64)  # the true cable under most of each branch
        t = truth[r0:r1, c0:c1]
        for b in range(1, len(members)):
            v = t[members[b]]
            v = v[v > 0]
            label[b] = np.bincount(v).argmax() if v.size else 0
        col = None if colour is None else colour[r0:r1, c0:c1]
        regions, n_regions = _label8(inside)
        reach = _arm_reach(width)
        for r in range(1, n_regions + 1):
            arms = [a for a in _arms(branches, regions == r, reach) if not spur[a[0]]]
            ac = None if col is None else [_arm_colour(members, a, col, 2 * reach) for a in arms]
            aw = [_arm_width(members, a, dist, 2 * reach) for a in arms]
            pairs, x = pair_features(arms, ac, width, aw)
            if not pairs:
                continue
            la = [label[a[0]] for a in arms]
            xs.append(x)
            ys.append(np.array([float(la[i] == la[j] and la[i] > 0) for i, j in pairs]))
    return np.concatenate(xs), np.concatenate(ys)


def _pair_arms(
    branches: np.ndarray,
    inside: np.ndarray,
    width: float,
    radius: float,
    cfg: SplitCfg,
    tips: np.ndarray,
    spur: np.ndarray,
    colour: np.ndarray | None = None,
    dist: np.ndarray | None = None,
) -> tuple[np.ndarray, list[tuple[int, np.ndarray, np.ndarray]]]:
    """Join skeleton branches through each junction region where one cable goes on.

    Args:
        branches: (h, w) int branch labels 1..n (the skeleton minus the junction discs).
        inside: (h, w) bool junction discs.
        width: Mask width, px.
        radius: Junction disc radius, px.
        cfg: Settings (``spur_widths``, ``join_loops``).
        tips: (n + 1,) free skeleton ends per branch label.
        spur: (n + 1,) bool, the branches that are spurs of a filled loop (:func:`_spurs`).
        colour: (h, w, 3) float image colour (``cfg.max_colour_dist``), or None.
        dist: (h, w) distance to the background, px, for the arms' widths when the pairing
            model uses them (:attr:`cablesort.structure.pairing.PairModel.uses_width`).

    Returns:
        roots: (n + 1,) chain id per branch label (index 0 unused).
        bridges: (branch, start a, start b) of every pair, the starts (col, row) px.
    """
    from scipy.cluster.hierarchy import DisjointSet

    n = int(branches.max())
    chains = DisjointSet(range(n + 1))
    bridges: list[tuple[int, np.ndarray, np.ndarray]] = []
    cos_max = -np.cos(np.deg2rad(cfg.max_bend_deg))  # outward tangents nearly opposite
    n_regions, regions = cv2.connectedComponents(inside.astype(np.uint8), connectivity=8)
    n_regions -= 1
    boxes = pixels.label_boxes(regions, np.arange(1, n_regions + 1))
    region_arms: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    open_arms: list[tuple[int, tuple[int, np.ndarray, np.ndarray]]] = []  # (region, arm)
    members = None  # each branch's pixels, for the colour test
    model = _model(cfg) if colour is not None else None
    reach = _arm_reach(width)
    for g in range(1, n_regions + 1):
        ys, xs = boxes[g]
        arms = _arms_in_box(branches, regions, g, (ys.start, ys.stop, xs.start, xs.stop), reach)
        long_arms = [a for a in arms if not spur[a[0]]]
        bend = len(long_arms) == 2 < len(arms)  # spurs aside, one cable bending here
        if bend:
            arms = long_arms
        region_arms[g] = arms
        free = set(range(len(arms)))
        ac = None
        if colour is not None and not bend and (model is not None or cfg.max_colour_dist > 0):
            if members is None:
                members = _members(branches)
            ac = [_arm_colour(members, a, colour, 2 * reach) for a in arms]
        if model is not None and not bend:  # the learned test, most probable pair first
            aw = None
            if model.uses_width and dist is not None:
                if members is None:
                    members = _members(branches)
                aw = [_arm_width(members, a, dist, 2 * reach) for a in arms]
            idx, x = pair_features(arms, ac, width, aw)
            prob = model.prob(x)
            for k in np.argsort(-prob, kind="stable"):
                i, j = idx[k]
                if prob[k] <= 0.5:
                    break
                if i in free and j in free:
                    free -= {i, j}
                    chains.merge(arms[i][0], arms[j][0])
                    bridges.append((arms[i][0], arms[i][1], arms[j][1]))
            open_arms += [(g, arms[i]) for i in sorted(free)]
            continue
        pairs = sorted(
            (float(arms[i][2] @ arms[j][2]), i, j)
            for i in range(len(arms))
            for j in range(i + 1, len(arms))
        )
        if ac is not None:  # the rule's colour test
            pairs = [
                p for p in pairs if float(np.linalg.norm(ac[p[1]] - ac[p[2]])) < cfg.max_colour_dist
            ]
        for cosang, i, j in pairs:
            if cosang > cos_max and not bend:
                break
            (bi, pa, ta), (bj, pb, tb) = arms[i], arms[j]
            # one cable goes through: the starts lie near one line along the arms' mean
            # direction (a bend keeps them on it; two side-by-side cables are off it)
            mean = ta - tb
            nm = float(np.linalg.norm(mean))
            if not bend and (nm < 1e-9 or line_offset(pa, mean / nm, pb) > radius):
                continue
            if i in free and j in free:
                free -= {i, j}
                chains.merge(bi, bj)
                bridges.append((bi, pa, pb))
        open_arms += [(g, arms[i]) for i in sorted(free)]
    if cfg.join_loops:
        _join_loops(chains, bridges, region_arms, open_arms, tips, n)
    return np.array([chains[b] for b in range(n + 1)]), bridges


def _arm_reach(width: float) -> float:
    """Length of arm over which its direction is measured, px (its colour: twice as far)."""
    return max(6.0, 1.5 * width)


def _model(cfg: SplitCfg):
    """The pairing model ``cfg.pair_model`` names (None: the hand rule)."""
    if not cfg.pair_model:
        return None
    return load_pair_model(DEFAULT_PAIR_MODEL if cfg.pair_model == "default" else cfg.pair_model)


def _members(branches: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(rows, cols) of each branch label's pixels, index 0 unused (one sort, not one scan of
    the crop per branch)."""
    flat = branches.ravel()
    idx = np.flatnonzero(flat)
    idx = idx[np.argsort(flat[idx], kind="stable")]
    bounds = np.searchsorted(flat[idx], np.arange(int(branches.max()) + 2))
    rows, cols = np.divmod(idx, branches.shape[1])
    return [
        (rows[bounds[b] : bounds[b + 1]], cols[bounds[b] : bounds[b + 1]])
        for b in range(len(bounds) - 1)
    ]


def _arm_colour(
    members: list[tuple[np.ndarray, np.ndarray]],
    arm: tuple[int, np.ndarray, np.ndarray],
    colour: np.ndarray,
    reach: float,
) -> np.ndarray:
    """Mean colour (3,) of an arm's skeleton pixels within ``reach`` px of its start (twice
    the tangent's reach: further out, less of the crossing's shade)."""
    r, c = _arm_pixels(members, arm, reach)
    return colour[r, c].mean(axis=0)


def _arm_pixels(
    members: list[tuple[np.ndarray, np.ndarray]],
    arm: tuple[int, np.ndarray, np.ndarray],
    reach: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of an arm's skeleton pixels within ``reach`` px of its start (all of its
    branch's, should none be)."""
    b, p, _ = arm
    r, c = members[b]
    near = (c - p[0]) ** 2 + (r - p[1]) ** 2 <= reach**2
    if not near.any():  # cannot happen for an arm (it starts on its branch); be safe
        return r, c
    return r[near], c[near]


def _arm_width(
    members: list[tuple[np.ndarray, np.ndarray]],
    arm: tuple[int, np.ndarray, np.ndarray],
    dist: np.ndarray,
    reach: float,
) -> float:
    """An arm's own width near its junction, px: twice the median distance to the background
    of its skeleton pixels within ``reach`` px of its start, less one (as the mask's width)."""
    r, c = _arm_pixels(members, arm, reach)
    return float(2 * np.median(dist[r, c]) - 1) if len(r) else 1.0


def _spurs(
    branches: np.ndarray, dist: np.ndarray, tips: np.ndarray, width: float, cfg: SplitCfg
) -> np.ndarray:
    """(n + 1,) bool per branch label: short branches (at most ``cfg.spur_widths`` widths)
    ending free in a blob thicker than the cable (the mask reaches at least 0.75 widths from
    its boundary there, a cable half a width): the skeleton of a tight loop filled in."""
    n = len(tips) - 1
    w = max(width, 2.0)
    short = (tips > 0) & (np.bincount(branches.ravel(), minlength=n + 1) <= cfg.spur_widths * w)
    short[0] = False
    if not short.any():
        return short
    on = short[branches]  # the pixels of short free branches
    deep = np.zeros(n + 1, np.float32)
    np.maximum.at(deep, branches[on], dist[on])
    return short & (deep >= 0.75 * w)


def _join_loops(
    chains: DisjointSet,
    bridges: list[tuple[int, np.ndarray, np.ndarray]],
    region_arms: dict[int, list[tuple[int, np.ndarray, np.ndarray]]],
    open_arms: list[tuple[int, tuple[int, np.ndarray, np.ndarray]]],
    tips: np.ndarray,
    n: int,
) -> None:
    """Join each loop chain (no free end, its two open arms in one junction region) to the
    chain of the region's other arm that continues one of its arms most straightly (outward
    tangents most nearly opposite), in place (``chains``: a DisjointSet of branch labels)."""
    free_ends = np.zeros(n + 1, np.int64)
    for b in range(1, n + 1):
        free_ends[chains[b]] += tips[b]
    by_chain: dict[int, list[tuple[int, tuple[int, np.ndarray, np.ndarray]]]] = {}
    for g, arm in open_arms:
        by_chain.setdefault(chains[arm[0]], []).append((g, arm))
    joins = []
    for root, ends in by_chain.items():
        if free_ends[root] or len(ends) != 2 or ends[0][0] != ends[1][0]:
            continue
        best = None
        for _, (b, p, t) in ends:
            for b2, p2, t2 in region_arms[ends[0][0]]:
                if chains[b2] != root and (best is None or float(t @ t2) < best[0]):
                    best = (float(t @ t2), b, p, b2, p2)
        if best is not None:
            joins.append(best[1:])
    for b, p, b2, p2 in joins:  # decided on the chains as paired, then joined
        chains.merge(b, b2)
        bridges.append((b, p, p2))


def _cables_per_part(
    branches: np.ndarray, roots: np.ndarray, parts: np.ndarray, min_len: float
) -> dict[int, list[int]]:
    """The chains at least ``min_len`` px of skeleton long (cables), per connected mask part.

    A part is split only when it holds two or more: the pieces of one cable seen past an
    occluder are separate parts, one cable each.
    """
    length = np.bincount(branches.ravel(), minlength=len(roots)).astype(float)
    part_of = np.zeros(len(roots), np.int64)
    on = branches > 0
    part_of[branches[on]] = parts[on]
    out: dict[int, list[int]] = {}
    for c in np.unique(roots[1:]):
        members = np.flatnonzero(roots == c)
        if length[members].sum() >= min_len:
            part = int(np.bincount(part_of[members], weights=length[members]).argmax())
            out.setdefault(part, []).append(int(c))
    return out


def _nearest_cable(
    branches: np.ndarray,
    roots: np.ndarray,
    bridges: list[tuple[int, np.ndarray, np.ndarray]],
    cables: list[int],
) -> np.ndarray:
    """(h, w) int: 1 + the index in ``cables`` of the chain (its branches and the straight
    bridges across its junctions) nearest to each pixel."""
    index = np.zeros(int(roots.max()) + 1, np.int32)  # chain id -> 1 + index in cables
    index[np.asarray(cables, np.int64)] = np.arange(1, len(cables) + 1, dtype=np.int32)
    seeds = index[roots[branches]]
    seeds[branches == 0] = 0
    h, w = seeds.shape
    for b, pa, pb in bridges:
        k = int(index[roots[b]])
        if k:  # the bridge's pixels, drawn on its own box; earlier seeds are kept
            p0, p1 = np.rint(pa).astype(int), np.rint(pb).astype(int)
            x0, y0 = max(min(p0[0], p1[0]), 0), max(min(p0[1], p1[1]), 0)
            x1, y1 = min(max(p0[0], p1[0]) + 1, w), min(max(p0[1], p1[1]) + 1, h)
            if x0 >= x1 or y0 >= y1:
                continue
            line = np.zeros((y1 - y0, x1 - x0), np.uint8)
            q0, q1 = (int(p0[0] - x0), int(p0[1] - y0)), (int(p1[0] - x0), int(p1[1] - y0))
            cv2.line(line, q0, q1, 1, 1)
            sub = seeds[y0:y1, x0:x1]
            sub[(line > 0) & (sub == 0)] = k
    _, near = cv2.distanceTransformWithLabels(
        (seeds == 0).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    lut = np.zeros(int(near.max()) + 1, np.int32)  # each seed pixel has its own index
    lut[near[seeds > 0]] = seeds[seeds > 0]
    return lut[near]


def _absorb_small(owner: np.ndarray, min_area: int) -> None:
    """Give each part (label > 0) under ``min_area`` px, smallest first, to the part it borders
    most, in place."""
    kernel = np.ones((3, 3), np.uint8)
    while True:
        ids, area = np.unique(owner[owner > 0], return_counts=True)
        if len(ids) < 2 or area.min() >= min_area:
            return
        k = ids[area.argmin()]
        piece = owner == k
        ring = (cv2.dilate(piece.astype(np.uint8), kernel) > 0) & ~piece
        nb = owner[ring]
        nb = nb[nb > 0]
        owner[piece] = np.bincount(nb).argmax() if len(nb) else ids[area.argmax()]
