"""Instance mask → ordered centerline polylines (one per connected mask part).

Each connected part is skeletonised (scikit-image), short spurs are pruned, and the skeleton is
traced into one ordered polyline: from each skeleton end the tracer walks pixel by pixel and, at
a junction, keeps going the straightest way (so a cable that loops over itself is followed
through its own crossing). The longest trace is kept, smoothed, resampled at a fixed pixel
spacing and extended at both ends to the mask boundary (a skeleton stops half a width short of
the tip). The part with the longest polyline is the dominant centerline; the other parts are
extra visible pieces.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from cablesort import pixels
from cablesort.geometry import resample_polyline

__all__ = [
    "CenterlineCfg",
    "Piece",
    "mask_pieces",
    "trace_skeleton",
    "skeleton_junctions",
    "skeleton_width",
    "skeleton_width_dist",
    "half_thickness",
    "skeleton_ends",
    "prune_free_ends",
    "count_free_ends",
    "junction_radius",
]

_NEIGH = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass(frozen=True)
class CenterlineCfg:
    """Centerline extraction settings (pixels).

    Attributes:
        spacing_px: Resampling step of the output polylines.
        min_part_area: Mask parts smaller than this (px) are ignored.
        min_piece_px: Polylines shorter than this are dropped.
        smooth: Moving-average window (samples) applied before resampling.
        max_hole_area: Holes in a mask up to this area (px) are filled first.
    """

    spacing_px: float = 3.0
    min_part_area: int = 30
    min_piece_px: float = 8.0
    smooth: int = 5
    max_hole_area: int = 64


@dataclass(frozen=True)
class Piece:
    """An ordered centerline of one connected mask part.

    Attributes:
        uv: (N, 2) points (column, row), equally spaced by ``spacing_px``.
        width_px: Median mask width along it, px.
        junctions: (K, 2) points (column, row) where the part's skeleton branches into three
            or more long arms: a cable looping over itself, or two cables one mask holds
            (a segmenter's merge). No single-cable stretch passes through one.
    """

    uv: np.ndarray
    width_px: float
    junctions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def length_px(self) -> float:
        """Polyline length, px."""
        return float(np.linalg.norm(np.diff(self.uv, axis=0), axis=1).sum())


def _adjacency(skel: np.ndarray) -> tuple[np.ndarray, list[list[int]]]:
    """Skeleton pixels (n, 2) as (row, col) and their 8-neighbour index lists."""
    pix = pixels.argwhere(skel)
    idx = np.full((skel.shape[0] + 2, skel.shape[1] + 2), -1, np.int64)
    idx[pix[:, 0] + 1, pix[:, 1] + 1] = np.arange(len(pix))
    nb = np.stack([idx[pix[:, 0] + 1 + dr, pix[:, 1] + 1 + dc] for dr, dc in _NEIGH], axis=1)
    return pix, [[int(j) for j in row if j >= 0] for row in nb]


def _prune_spurs(adj: list[list[int]], alive: np.ndarray, max_len: int) -> None:
    """Mark end branches of at most ``max_len`` px that end at a junction as not alive."""
    deg = [len(a) for a in adj]
    ends = [i for i, d in enumerate(deg) if d == 1]
    if len(ends) <= 2:
        return
    for e in ends:
        branch, prev, cur = [e], -1, e
        while len(branch) <= max_len:
            nxt = [q for q in adj[cur] if q != prev and q not in branch]
            if len(nxt) != 1:
                break
            prev, cur = cur, nxt[0]
            if deg[cur] > 2:  # reached a junction: the branch is a spur
                alive[branch] = False
                break
            branch.append(cur)


def trace_skeleton(
    skel: np.ndarray, max_starts: int = 6, lookahead: int = 4, spur_px: int = 6
) -> np.ndarray:
    """Order skeleton pixels into the longest straight-through walk.

    Args:
        skel: (H, W) bool one-pixel-wide skeleton (one connected part).
        max_starts: Ends tried as starting points.
        lookahead: Radius (px) searched straight ahead for unvisited skeleton when the walk
            runs into pixels it already visited (crossing its own path); about a mask width.
        spur_px: End branches up to this length that meet a junction are pruned first.

    Returns:
        (N, 2) pixel path as (row, col).
    """
    pix, adj = _adjacency(skel)
    if not len(pix):
        return np.zeros((0, 2))
    alive = np.ones(len(pix), bool)
    _prune_spurs(adj, alive, spur_px)
    adj = [[q for q in a if alive[q]] if alive[i] else [] for i, a in enumerate(adj)]
    deg = np.array([len(a) for a in adj])
    ends = [int(i) for i in np.nonzero(alive & (deg == 1))[0]]
    simple = deg[alive].max(initial=0) <= 2
    starts = (ends[:1] if simple else ends[:max_starts]) or [int(np.nonzero(alive)[0][0])]
    grid = None
    best: list[int] = []
    for start in starts:
        path = [start]
        seen = np.zeros(len(pix), bool)
        seen[start] = True
        while True:
            cur = path[-1]
            cand = [q for q in adj[cur] if not seen[q]]
            if len(cand) == 1:
                nxt = cand[0]
            else:
                ref = path[max(0, len(path) - 6)]
                d = (pix[cur] - pix[ref]).astype(float)
                nd = float(np.hypot(*d))
                if not cand and nd > 0 and not simple:
                    # look ahead across a self-crossing whose junction was visited already
                    if grid is None:
                        grid = {tuple(p): i for i, p in enumerate(pix.tolist()) if alive[i]}
                    la = range(-lookahead, lookahead + 1)
                    r0, c0 = pix[cur]
                    cand = [
                        grid[(r0 + dr, c0 + dc)]
                        for dr in la
                        for dc in la
                        if (r0 + dr, c0 + dc) in grid
                        and not seen[grid[(r0 + dr, c0 + dc)]]
                        and (dr * d[0] + dc * d[1]) / (np.hypot(dr, dc) * nd + 1e-9) > 0.6
                    ]
                if not cand:
                    break
                if nd == 0:
                    nxt = cand[0]
                else:
                    v = (pix[cand] - pix[cur]).astype(float)
                    cosang = (v @ d) / (np.linalg.norm(v, axis=1) * nd)
                    nxt = cand[int(np.argmax(cosang))]
            path.append(nxt)
            seen[nxt] = True
        if len(path) > len(best):
            best = path
    return pix[best].astype(float)


# the 8 neighbours in circular order (bit k of a pixel's ring code), and per code (0..255) the
# number of separate runs of skeleton around the ring (the crossing number) and of neighbours
_RING = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)]
_BRANCHES = np.array(
    [sum((c >> k) & 1 and not (c >> ((k - 1) % 8)) & 1 for k in range(8)) for c in range(256)],
    np.uint8,
)
_DEGREE = np.array([bin(c).count("1") for c in range(256)], np.uint8)


def _ring_codes(pad: np.ndarray, pix: np.ndarray) -> np.ndarray:
    """Ring code (bit k: neighbour k of ``_RING`` is skeleton) of each of the (n, 2) row, col
    pixels ``pix`` of a skeleton padded by one pixel (``pad``, indices of the unpadded one)."""
    code = np.zeros(len(pix), np.int64)
    for k, (dr, dc) in enumerate(_RING):
        code |= pad[pix[:, 0] + 1 + dr, pix[:, 1] + 1 + dc].astype(np.int64) << k
    return code


def skeleton_ends(skel: np.ndarray) -> np.ndarray:
    """(H, W) bool: the skeleton pixels that end it, those whose 8 neighbours hold at most one
    run of skeleton (a tip, also where it ends in a small triangle or a 2 × 2 block)."""
    pad = np.pad(np.asarray(skel, bool), 1)
    pix = pixels.argwhere(pad[1:-1, 1:-1])
    out = np.zeros(pad[1:-1, 1:-1].shape, bool)
    end = _BRANCHES[_ring_codes(pad, pix)] <= 1
    out[pix[end, 0], pix[end, 1]] = True
    return out


def prune_free_ends(skel: np.ndarray, passes: int) -> np.ndarray | None:
    """The skeleton left when its free ends (:func:`skeleton_ends`) are pruned one pixel per
    pass until none is left: its loops (empty for a tree). None when ends are still left
    after ``passes`` passes (a branch longer than that many px)."""
    pad = np.pad(np.asarray(skel, bool), 1)
    pix = pixels.argwhere(pad[1:-1, 1:-1])
    for _ in range(passes + 1):
        end = _BRANCHES[_ring_codes(pad, pix)] <= 1
        if not end.any():
            return pad[1:-1, 1:-1]
        pad[pix[end, 0] + 1, pix[end, 1] + 1] = False
        pix = pix[~end]
    return None


def count_free_ends(skel: np.ndarray, spur_px: int) -> int:
    """Free ends of a skeleton once ``spur_px`` pixels are pruned from every free end (short
    spurs vanish, long branches keep their tips); an end drawn as a small cluster of end
    pixels counts once."""
    pad = np.pad(np.asarray(skel, bool), 1)
    pix = pixels.argwhere(pad[1:-1, 1:-1])
    for _ in range(spur_px):
        end = _BRANCHES[_ring_codes(pad, pix)] <= 1
        if not end.any():
            break
        pad[pix[end, 0] + 1, pix[end, 1] + 1] = False
        pix = pix[~end]
    ends = skeleton_ends(pad[1:-1, 1:-1]).astype(np.uint8)
    return int(cv2.connectedComponents(ends, connectivity=8)[0] - 1)


def skeleton_junctions(skel: np.ndarray, radius: float) -> np.ndarray:
    """Branch points of a skeleton with at least three arms reaching ``radius``.

    Candidates are skeleton pixels whose 8-neighbourhood holds three or more separate runs of
    skeleton (the crossing number; a staircase pixel of a diagonal line has two) or four or
    more skeleton pixels (a 2 x 2 block at a junction), grouped within ``radius`` (an X-shaped
    skeleton has two branch pixels about a width apart). A group is a junction when the
    skeleton leaves the disc of ``radius`` around it at three or more separate places on its
    rim: bumps of the mask outline make short spurs that never reach the rim.

    Args:
        skel: (H, W) bool one-pixel-wide skeleton.
        radius: Arm length a branch needs, px (about 1.5 mask widths).

    Returns:
        (K, 2) junction points (column, row), px.
    """
    pix = pixels.argwhere(skel)
    if len(pix) < 4:
        return np.zeros((0, 2))
    code = _ring_codes(np.pad(np.asarray(skel, bool), 1), pix)
    left = pix[(_BRANCHES[code] >= 3) | (_DEGREE[code] >= 4)].astype(float)
    out = []
    while len(left):
        near = np.linalg.norm(left - left[0], axis=1) <= radius
        c = left[near].mean(axis=0)
        left = left[~near]
        rim = pix[np.abs(np.linalg.norm(pix - c, axis=1) - radius) <= 1.5]
        if len(rim) < 3:
            continue
        lo = rim.min(axis=0)
        img = np.zeros(tuple(rim.max(axis=0) - lo + 1), np.uint8)
        img[rim[:, 0] - lo[0], rim[:, 1] - lo[1]] = 1
        if cv2.connectedComponents(img, connectivity=8)[0] - 1 >= 3:  # arms leaving the disc
            out.append(c[::-1])
    return np.array(out, float).reshape(-1, 2)


def skeleton_width(part: np.ndarray) -> tuple[np.ndarray, float]:
    """Skeleton (H, W) bool of a mask part and the part's width, px: twice the median distance
    from the skeleton to the background, less one (1.0 for an empty skeleton)."""
    skel, width, _ = skeleton_width_dist(part)
    return skel, width


def skeleton_width_dist(part: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """:func:`skeleton_width` and the part's distance to the background (H, W) float32, px
    (OpenCV's 5 x 5 L2; the crop's border counts as background)."""
    from skimage.morphology import skeletonize

    # a zero border: a part filling its crop (at the image edge) still has background
    padded = np.pad(part.astype(np.uint8), 1)
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]
    skel = skeletonize(part)
    sk = pixels.argwhere(skel)
    width = float(2 * np.median(dist[sk[:, 0], sk[:, 1]]) - 1) if len(sk) else 1.0
    return skel, width, dist


def _bbox_crop(mask: np.ndarray) -> np.ndarray | None:
    """``mask`` cut to the bounding box of its pixels (None when it has none)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(mask[rows[0] : rows[-1] + 1].any(axis=0))
    return mask[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]


def half_thickness(mask: np.ndarray) -> float:
    """90th percentile of the distance to the mask's boundary, px: about half a cable's width,
    much more for a blob (0 for an empty mask)."""
    crop = _bbox_crop(mask)
    if crop is None:
        return 0.0
    padded = np.pad(crop, 1).astype(np.uint8)
    dt = cv2.distanceTransform(padded, cv2.DIST_L2, 3)
    return float(np.percentile(dt[padded > 0], 90))


def junction_radius(width: float) -> float:
    """Arm length a skeleton branch needs to make a junction, px, for a mask ``width`` px wide."""
    return max(8.0, 1.5 * width)


def _extend_to_boundary(uv: np.ndarray, mask: np.ndarray, max_px: float) -> np.ndarray:
    """Extend both ends of a (col, row) polyline along its end tangents while inside ``mask``."""
    h, w = mask.shape

    def grow(pts: np.ndarray) -> np.ndarray:
        tip = pts[-1]
        t = tip - pts[max(0, len(pts) - 4)]
        n = np.linalg.norm(t)
        added = []
        if n > 0:
            for k in range(1, int(max_px) + 1):
                q = tip + k * t / n
                c, r = int(round(q[0])), int(round(q[1]))
                if not (0 <= r < h and 0 <= c < w) or not mask[r, c]:
                    break
                added.append(q)
        return np.array(added, float).reshape(-1, 2)

    if len(uv) < 3:
        return uv
    return np.concatenate([grow(uv[::-1])[::-1], uv, grow(uv)])


def mask_pieces(mask: np.ndarray, cfg: CenterlineCfg | None = None) -> list[Piece]:
    """Centerline pieces of an instance mask, longest first.

    Args:
        mask: (H, W) bool.
        cfg: Settings.

    Returns:
        One :class:`Piece` per connected part that is large enough, longest first.
    """
    from skimage.morphology import remove_small_holes

    cfg = cfg or CenterlineCfg()
    mask = np.asarray(mask, bool)
    if not mask.any():
        return []
    rows, cols = np.any(mask, axis=1), np.any(mask, axis=0)
    br0, br1 = np.argmax(rows), len(rows) - np.argmax(rows[::-1])
    bc0, bc1 = np.argmax(cols), len(cols) - np.argmax(cols[::-1])
    labels = np.zeros(mask.shape, np.int32)
    labels[br0:br1, bc0:bc1], _ = ndimage.label(mask[br0:br1, bc0:bc1], structure=np.ones((3, 3)))
    objs = [
        (slice(sl[0].start + br0, sl[0].stop + br0), slice(sl[1].start + bc0, sl[1].stop + bc0))
        for sl in ndimage.find_objects(labels[br0:br1, bc0:bc1])
    ]
    pieces = []
    for k, sl in enumerate(objs, start=1):
        r0, c0 = max(sl[0].start - 2, 0), max(sl[1].start - 2, 0)
        r1 = min(sl[0].stop + 2, mask.shape[0])
        c1 = min(sl[1].stop + 2, mask.shape[1])
        part = labels[r0:r1, c0:c1] == k
        if np.count_nonzero(part) < cfg.min_part_area:
            continue
        # pinholes (rendering specks, segmenter noise) would make skeleton loops
        part = remove_small_holes(part, max_size=cfg.max_hole_area)
        skel, width = skeleton_width(part)
        path = trace_skeleton(
            skel, lookahead=max(4, int(np.ceil(width)) + 2), spur_px=max(6, int(width))
        )
        if len(path) < 2:
            continue
        uv = path[:, ::-1].copy()  # (col, row)
        if cfg.smooth > 1 and len(uv) > cfg.smooth:
            ker = np.ones(cfg.smooth) / cfg.smooth
            pad = cfg.smooth // 2
            padded = np.pad(uv, ((pad, pad), (0, 0)), mode="edge")
            uv = np.c_[
                np.convolve(padded[:, 0], ker, "valid"), np.convolve(padded[:, 1], ker, "valid")
            ]
        uv = _extend_to_boundary(uv, part, max_px=width + 2)
        uv = resample_polyline(uv, cfg.spacing_px) + np.array([c0, r0], float)
        junctions = skeleton_junctions(skel, junction_radius(width)) + np.array([c0, r0], float)
        piece = Piece(uv, width, junctions)
        if piece.length_px >= cfg.min_piece_px:
            pieces.append(piece)
    pieces.sort(key=lambda p: -p.length_px)
    return pieces
