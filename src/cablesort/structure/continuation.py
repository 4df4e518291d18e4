"""Group instance fragments by geometry: a cable goes on through a crossing, bending little.

A learned embedding cuts a cable that crosses itself (or a same-coloured neighbour) into
fragments. Here the union of all predicted masks is traced as a skeleton; at each junction the
arms pair by straight continuation (minimal bending, as classical DLO trackers such as mBEST
do; :func:`cablesort.structure.split.split_at_junctions`) where their colours agree (since
0.15.0: at a shallow crossing the colour tells two cables that cross from two that touch and
part), which turns each connected piece of
foreground into *chains*, one per cable as geometry sees it. Predicted instances lying on the
same chain are merged when their mean colours agree (CIELAB distance below
``max_colour_dist``): geometry says they continue each other, colour does not object.

Before that, *slivers* are absorbed (:func:`absorb_slivers`): a thin instance that runs along
the side of a thicker one (an embedding that gives a cable's shaded or highlighted edge a
group of its own, as on real photos of shiny jackets) joins the instance it lies against.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablesort.structure.centerline import half_thickness
from cablesort.structure.split import SplitCfg, split_at_junctions

__all__ = [
    "GEO_SPLIT",
    "ContinuationCfg",
    "absorb_slivers",
    "chain_colour",
    "geometric_chains",
    "image_lab",
    "merge_along_chains",
]


GEO_SPLIT = SplitCfg(fork_pair_widths=8.0)
"""The junction split ``+geo`` pairs arms with: the shipped learned pairing, and two forks joined
by up to 8 widths of skeleton read as one shallow crossing (chosen on the true masks of
training-range images: ``results/fork-pairs/``)."""


@dataclass(frozen=True)
class ContinuationCfg:
    """Settings.

    Attributes:
        max_colour_dist: Instances on one chain merge when their mean CIELAB colours (OpenCV's
            8-bit Lab) are closer than this ...
        lightness_weight: ... with the lightness difference divided by this (CIE94's k_L: 1
            for graphic arts, 2 for textiles, where shading varies a colour's lightness more
            than its hue).
        min_area: Foreground pieces smaller than this (px) are left as they are.
        split: The junction pairing's settings (:data:`GEO_SPLIT`).
        sliver_contact: An instance is a sliver of a neighbour when at least this share of
            its pixels lies within ``sliver_reach`` px of the neighbour ...
        sliver_thin: ... and its thickness (90th percentile of its own distance transform)
            is at most this fraction of the neighbour's. 0 turns sliver absorption off.
        sliver_reach: Contact distance, px (at 640 px wide; scaled with the image width).
        colour_split: After merging, cut an instance whose pixels form two cable-like colour
            groups ``max_colour_dist`` or more apart
            (:func:`cablesort.structure.colour_split.split_by_colour`).
        colour_split_thin: Each colour group must be at least this fraction as thick as the
            whole instance (a highlight or shaded side along one cable is thinner).
        min_length_widths: Last, an instance less than this many of its widths long
            (:func:`cablesort.structure.shape.length_in_widths`, its gaps filled) is not a
            cable and is dropped: a box, a blob of paint, a printed glyph. 0 keeps every
            instance.
        ring_tail_widths: And an instance that is a closed thin ring, with no free end longer
            than this many widths (:func:`cablesort.structure.ring.closed_ring`), is not a
            cable either: the rim of a box or a can. 0 keeps rings.
        ring_join: A ring that touches an instance of its colour is instead the loop of
            that cable, cut off at its own crossing, and joins it
            (:func:`cablesort.structure.ring.ring_hosts`; contact within ``sliver_reach``,
            colour as the chain merge).
        chain_split: Last, an instance whose skeleton has three or more free ends (spurs
            of up to ``ring_tail_widths`` widths, at least 2, not counted) holds more than
            one cable and is split into its chains through the junctions (minimal bending),
            and the result merged once more: same-coloured cables that the embedding gave
            one group. Off in ``+geo``; the ``+chains`` suffix
            (:class:`cablesort.perception.segmenter.ChainSplit`) runs it.
        embed_veto: On a monochrome image, two instances whose mean embeddings (where the
            segmenter gives them: :attr:`cablesort.perception.instance.Instance.embedding`)
            lie this far apart or further do not merge along a chain (the embedding's push
            margin δd; chosen on the grey training hold-outs, where colour cannot refuse;
            :func:`cablesort.perception.segmenter.merge_fragments` applies it to grey images
            only). 0: no veto.
        embed_split: For a segmenter with an instance embedding (fastseg), ``+geo`` first cuts
            an instance whose embeddings form two cable-like groups at least this far apart
            (:func:`cablesort.perception.fastseg.split_by_embedding`; embedding units, chosen
            on the training hold-outs). 0: off.
    """

    max_colour_dist: float = 30.0
    lightness_weight: float = 2.0
    min_area: int = 800
    split: SplitCfg = GEO_SPLIT
    sliver_contact: float = 0.5
    sliver_thin: float = 0.6
    sliver_reach: float = 3.0
    colour_split: bool = True
    colour_split_thin: float = 0.5
    min_length_widths: float = 10.0
    ring_tail_widths: float = 2.0
    ring_join: bool = True
    chain_split: bool = False
    embed_veto: float = 2.0
    embed_split: float = 1.3


def chain_colour(
    rgb: np.ndarray, lightness_weight: float, lab: np.ndarray | None = None
) -> np.ndarray:
    """(H, W, 3) float32 colour of an (H, W, 3) uint8 RGB image as the chains compare it:
    OpenCV's 8-bit CIELAB with lightness divided by ``lightness_weight`` (``lab``: that image
    already converted, :func:`image_lab`)."""
    if lab is None:
        lab = image_lab(rgb)
    return lab / np.array([lightness_weight, 1.0, 1.0], np.float32)


def image_lab(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 OpenCV 8-bit CIELAB of an (H, W, 3) uint8 RGB image (a per-pixel
    conversion: a crop of the result is the conversion of the crop)."""
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2LAB)


def _mask_box(m: np.ndarray) -> tuple[int, int, int, int] | None:
    """Bounding box (r0, r1, c0, c1) of an (H, W) bool mask's pixels (None when empty)."""
    rows = np.flatnonzero(m.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(m[rows[0] : rows[-1] + 1].any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def geometric_chains(
    masks: list[np.ndarray],
    cfg: ContinuationCfg | None = None,
    rgb: np.ndarray | None = None,
    lab: np.ndarray | None = None,
) -> list[np.ndarray]:
    """The cables geometry sees in the union of ``masks`` ((H, W) bool each): per connected
    piece of foreground, its chains through the skeleton's junctions (a partition of it).

    With ``rgb`` ((H, W, 3) uint8, the image) and ``cfg.split.max_colour_dist`` > 0, two arms
    of a junction pair only when their colours agree as well (CIELAB, lightness divided by
    ``cfg.lightness_weight``, as the chain merge measures colour; ``lab``: the image already
    converted by :func:`image_lab`)."""
    cfg = cfg or ContinuationCfg()
    if not masks:
        return []
    union = np.logical_or.reduce(masks).astype(np.uint8)
    n, comp = cv2.connectedComponents(union, connectivity=8)
    out: list[np.ndarray] = []
    colour = None
    if rgb is not None and cfg.split.max_colour_dist > 0:  # converted on the union's box only
        rows, cols = np.flatnonzero(union.any(axis=1)), np.flatnonzero(union.any(axis=0))
        box = np.s_[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
        colour = np.empty(rgb.shape, np.float32)  # read only on the masks, inside the box
        colour[box] = chain_colour(
            rgb[box], cfg.lightness_weight, None if lab is None else lab[box]
        )
    for k in range(1, n):
        piece = comp == k
        if np.count_nonzero(piece) < cfg.min_area:
            out.append(piece)
            continue
        out += split_at_junctions(piece, cfg.split, min_area=cfg.min_area, colour=colour)
    return out


def absorb_slivers(masks: list[np.ndarray], cfg: ContinuationCfg | None = None) -> list[int]:
    """For each instance, the index of the instance it belongs to: itself, or the neighbour it
    is a sliver of (thin, and lying mostly along that neighbour; see :class:`ContinuationCfg`).
    Chains of slivers resolve to their final host.

    Args:
        masks: (H, W) bool instance masks.
        cfg: Settings.
    """
    cfg = cfg or ContinuationCfg()
    n = len(masks)
    host = list(range(n))
    if n < 2 or cfg.sliver_thin <= 0:
        return host
    reach = cfg.sliver_reach * max(masks[0].shape[1] / 640.0, 1.0)
    pad = int(np.ceil(reach)) + 2
    boxes, thick = [], []
    for m in masks:  # thickness and box of each, on its own crop
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        if not len(rows):
            boxes.append(None)
            thick.append(0.0)
            continue
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        boxes.append((r0, r1, c0, c1))
        thick.append(half_thickness(m[r0:r1, c0:c1]))
    for i, m in enumerate(masks):
        if boxes[i] is None:
            continue
        r0, r1, c0, c1 = boxes[i]
        r0, c0 = max(r0 - pad, 0), max(c0 - pad, 0)
        r1, c1 = min(r1 + pad, m.shape[0]), min(c1 + pad, m.shape[1])
        own = m[r0:r1, c0:c1]
        best, best_share = -1, cfg.sliver_contact
        for j in range(n):
            if j == i or boxes[j] is None or thick[i] > cfg.sliver_thin * thick[j]:
                continue
            bj = boxes[j]
            if bj[0] >= r1 or bj[1] <= r0 or bj[2] >= c1 or bj[3] <= c0:
                continue  # too far apart to touch
            other = masks[j][r0:r1, c0:c1]
            dist = cv2.distanceTransform((~other).astype(np.uint8), cv2.DIST_L2, 3)
            share = float((dist[own] <= reach).mean())
            if share >= best_share:
                best, best_share = j, share
        if best >= 0:
            host[i] = best
    for i in range(n):  # follow chains (a sliver of a sliver); thickness order breaks cycles
        seen = {i}
        while host[host[i]] != host[i] and host[host[i]] not in seen:
            seen.add(host[i])
            host[i] = host[host[i]]
    return host


def merge_along_chains(
    rgb: np.ndarray,
    masks: list[np.ndarray],
    cfg: ContinuationCfg | None = None,
    lab: np.ndarray | None = None,
    embeddings: list[np.ndarray] | None = None,
) -> list[list[int]]:
    """Groups of instance indices to merge: instances that mostly lie on the same geometric
    chain and whose mean colours agree (every index appears in exactly one group), and, with
    ``embeddings``, whose mean embeddings lie closer than ``cfg.embed_veto``.

    Args:
        rgb: (H, W, 3) uint8 image.
        masks: (H, W) bool instance masks.
        cfg: Settings.
        lab: ``rgb`` as :func:`image_lab` gives it, if already converted.
        embeddings: One (D,) mean embedding per mask (fastseg's), or None.
    """
    cfg = cfg or ContinuationCfg()
    if len(masks) < 2:
        return [[i] for i in range(len(masks))]
    host = absorb_slivers(masks, cfg)
    parent = list(host)
    owner = np.zeros(masks[0].shape, np.int32)
    if lab is None:
        lab = image_lab(rgb)
    for k, c in enumerate(geometric_chains(masks, cfg, rgb, lab)):
        owner[c] = k + 1
    weight = np.array([cfg.lightness_weight, 1.0, 1.0])  # lightness counts less than hue
    chain, colour = [], []
    for i, m in enumerate(masks):
        box = _mask_box(m)
        if box is None:
            chain.append(-1 - i)
            colour.append(np.zeros(3))
            continue
        r0, r1, c0, c1 = box
        mc = m[r0:r1, c0:c1]
        v = owner[r0:r1, c0:c1][mc]
        v = v[v > 0]
        chain.append(int(np.bincount(v).argmax()) if v.size else -1 - i)
        # an exact integer sum: the same mean as summing the pixels as floats
        px = lab[r0:r1, c0:c1][mc]
        colour.append(px.sum(axis=0, dtype=np.int64) / len(px) / weight)

    veto = embeddings is not None and cfg.embed_veto > 0

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(masks)):
        for j in range(i + 1, len(masks)):
            if host[i] != i or host[j] != j:
                continue  # slivers go with their host
            if chain[i] != chain[j] or np.linalg.norm(colour[i] - colour[j]) >= cfg.max_colour_dist:
                continue
            if veto and np.linalg.norm(embeddings[i] - embeddings[j]) >= cfg.embed_veto:
                continue
            parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(masks)):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())
