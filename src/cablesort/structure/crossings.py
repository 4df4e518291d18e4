"""Crossing sites between instances and their over/under order from RGB colour continuity.

Sites come from nearest-neighbour matching (a KD-tree) between the centerline points of two
instances: points closer than half the sum of the two widths (plus a margin) whose local
directions are transverse. Near-by matches are clustered into one site. The order at a site
combines three cues, each in [-1, 1] (positive: instance ``a`` is on top):

- *mask continuity*: how much of a disc around the site each cable's centerline (skeleton of
  its mask) covers; the upper cable's mask runs through, the lower one's breaks;
- *reference colour*: the colour at the site against each cable's reference colour (median
  colour of its mask away from crossings); the pixel there shows the upper cable;
- *colour variation*: the mean colour deviation from the reference along each cable's line
  through the site; it stays low for the upper cable and jumps for the lower one.

A cable that loops over itself crosses *itself* (:func:`find_self_sites`): where its traced
centerline passes one of its own skeleton junctions twice, the two passes are the two strands.
Neither mask nor colour can tell them apart (one mask, one jacket), so the order there comes
from *edge continuity* (:func:`order_self_site`): the upper strand's silhouette edges run on
through the crossing, the lower strand's are hidden under the upper one. Where the other strand
covers it, each strand's two edge lines are read for image gradient across that strand; the
strand whose edges stay sharp is on top. (The colour-variation cue used for self-crossings in
0.9.0 was right at 50 % of the self-crossings of 80 training-range ``rich`` scenes, the edge
cue at 81 %: shadows and table texture change a strand's colour along its length, but not
the contrast of its own silhouette.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from cablesort import pixels
from cablesort.structure.centerline import Piece

__all__ = [
    "CrossingCfg",
    "CrossingSite",
    "find_sites",
    "find_self_sites",
    "order_site",
    "order_self_site",
    "reference_colour",
    "edge_gradients",
]


@dataclass(frozen=True)
class CrossingCfg:
    """Crossing detection and ordering settings.

    Attributes:
        margin_px: Extra distance allowed beyond half the summed widths.
        min_angle_deg: Directions closer than this are parallel neighbours, not a crossing.
        weights: Weights of (mask continuity, reference colour, colour variation).
    """

    margin_px: float = 3.0
    min_angle_deg: float = 20.0
    weights: tuple[float, float, float] = (0.5, 0.25, 0.25)


@dataclass(frozen=True)
class CrossingSite:
    """A crossing of instances ``a`` < ``b``, or of one instance with itself (``a == b``).

    Attributes:
        uv: (2,) pixel location.
        a: First instance index.
        b: Second instance index.
        over: Instance on top.
        under: Instance below.
        confidence: |combined score| in [0, 1].
        cues: The three cue values (positive favours ``a`` on top).
        tangents: (2, 2) unit image directions of ``a`` and ``b`` at the site; at a
            self-crossing, of the upper strand (row 0) and the lower one.
    """

    uv: np.ndarray
    a: int
    b: int
    over: int
    under: int
    confidence: float
    cues: dict[str, float] = field(default_factory=dict)
    tangents: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))

    def other(self, i: int) -> int:
        """The instance crossing ``i`` here."""
        return self.b if i == self.a else self.a

    @property
    def is_self(self) -> bool:
        """A cable crossing itself."""
        return self.a == self.b


def _points(pieces: list[Piece]) -> tuple[np.ndarray, np.ndarray]:
    """All points of an instance's pieces and their unit tangents."""
    pts, tans = [], []
    for p in pieces:
        t = np.gradient(p.uv, axis=0) if len(p.uv) > 1 else np.zeros_like(p.uv)
        t /= np.linalg.norm(t, axis=1, keepdims=True) + 1e-9
        pts.append(p.uv)
        tans.append(t)
    if not pts:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(pts), np.concatenate(tans)


def _local_line(pts: np.ndarray, centre: np.ndarray, radius: float):
    """Mean and principal direction of the points within ``radius`` of ``centre``."""
    near = pts[np.linalg.norm(pts - centre, axis=1) <= radius]
    if len(near) < 2:
        return None
    mean = near.mean(axis=0)
    _, _, vt = np.linalg.svd(near - mean, full_matrices=False)
    return mean, vt[0]


def _intersect(p: np.ndarray, t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray | None:
    """Intersection of lines p + x t and q + y s (None if near-parallel)."""
    A = np.array([t, -s]).T
    if abs(np.linalg.det(A)) < 1e-3:
        return None
    x, _ = np.linalg.solve(A, q - p)
    return p + x * t


def _sin(t: np.ndarray, s: np.ndarray) -> float:
    """|sin| of the angle between two unit image directions (2,)."""
    return float(abs(t[0] * s[1] - t[1] * s[0]))


def find_sites(
    pieces: list[list[Piece]], cfg: CrossingCfg | None = None
) -> list[tuple[np.ndarray, int, int, np.ndarray]]:
    """Candidate crossing sites between every pair of instances.

    Matches closer than half the summed widths (+ margin) are clustered; at each cluster both
    centerlines are fitted by a local line and the site is their intersection; transverse
    sites only (angle >= ``min_angle_deg``); sites of the same pair closer than the gap a
    crossing leaves along the lower cable are merged.

    Args:
        pieces: Per instance, its centerline pieces.
        cfg: Settings.

    Returns:
        (uv (2,), a, b, tangents (2, 2)) per site, a < b.
    """
    cfg = cfg or CrossingCfg()
    data = [_points(p) for p in pieces]
    widths = [max((q.width_px for q in p), default=0.0) for p in pieces]
    trees = [cKDTree(pts) if len(pts) else None for pts, _ in data]
    sin_min = np.sin(np.deg2rad(cfg.min_angle_deg))
    sites = []
    for a in range(len(pieces)):
        for b in range(a + 1, len(pieces)):
            if trees[a] is None or trees[b] is None:
                continue
            wsum = widths[a] + widths[b]
            pairs = trees[a].query_ball_tree(trees[b], 0.5 * wsum + cfg.margin_px)
            ia = np.array([i for i, js in enumerate(pairs) for _ in js], int)
            ib = np.array([j for js in pairs for j in js], int)
            if not len(ia):
                continue
            mid = 0.5 * (data[a][0][ia] + data[b][0][ib])
            found: list[tuple[np.ndarray, np.ndarray]] = []
            for g in _cluster(mid, max(widths[a], widths[b]) + 2 * cfg.margin_px):
                centre = mid[g].mean(axis=0)
                la = _local_line(data[a][0], centre, 1.5 * wsum + 6)
                lb = _local_line(data[b][0], centre, 1.5 * wsum + 6)
                if la is None or lb is None:
                    continue
                sin = _sin(la[1], lb[1])
                if sin < sin_min:
                    continue  # parallel neighbours, not a crossing
                x = _intersect(la[0], la[1], lb[0], lb[1])
                uv = x if x is not None and np.linalg.norm(x - centre) < wsum + 6 else centre
                tans = np.stack([la[1], lb[1]])
                gap = 0.5 * wsum / max(sin, sin_min) + 2 * cfg.margin_px
                dup = next(
                    (k for k, (u, _) in enumerate(found) if np.linalg.norm(u - uv) < gap), None
                )
                if dup is None:
                    found.append((uv, tans))
                else:
                    found[dup] = (0.5 * (found[dup][0] + uv), found[dup][1])
            sites += [(uv, a, b, tans) for uv, tans in found]
    return sites


def find_self_sites(
    pieces: list[Piece], i: int, cfg: CrossingCfg | None = None
) -> list[tuple[np.ndarray, int, int, np.ndarray]]:
    """Self-crossings of instance ``i``: skeleton junctions its traced centerline passes twice
    (the tracer goes straight through a junction, so a loop's polyline runs through its own
    crossing), with the two passes transverse (>= ``min_angle_deg``).

    Returns:
        (uv (2,), i, i, tangents (2, 2): first pass, second pass) per site.
    """
    cfg = cfg or CrossingCfg()
    sin_min = np.sin(np.deg2rad(cfg.min_angle_deg))
    out = []
    for piece in pieces:
        uv, w = piece.uv, max(piece.width_px, 2.0)
        if len(uv) < 8 or not len(piece.junctions):
            continue
        step = float(np.median(np.linalg.norm(np.diff(uv, axis=0), axis=1))) or 1.0
        k = max(2, int(round(1.5 * w / step)))  # tangent half-window, samples
        for j in piece.junctions:
            near = np.nonzero(np.linalg.norm(uv - j, axis=1) <= 0.75 * w + 3.0)[0]
            if len(near) < 2:
                continue
            runs = np.split(near, np.nonzero(np.diff(near) > 2 + (1.5 * w + 6) / step)[0] + 1)
            if len(runs) != 2:
                continue
            tans = []
            for run in runs:
                mid = int(run[len(run) // 2])
                t = uv[min(mid + k, len(uv) - 1)] - uv[max(mid - k, 0)]
                tans.append(t / max(float(np.linalg.norm(t)), 1e-9))
            if _sin(tans[0], tans[1]) < sin_min:
                continue
            out.append((np.asarray(j, float), i, i, np.stack(tans)))
    return out


def edge_gradients(lab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lightness gradients (d/du, d/dv) of an (H, W, 3) CIE Lab image, each (H, W) float32 in
    L units per px, after a σ = 1 px Gaussian (for :func:`order_self_site`)."""
    import cv2

    g = cv2.GaussianBlur(np.ascontiguousarray(lab[..., 0], np.float32), (0, 0), 1.0)
    return (
        cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0,
        cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0,
    )


def order_self_site(
    grad: tuple[np.ndarray, np.ndarray],
    width: float,
    site: tuple[np.ndarray, int, int, np.ndarray],
) -> CrossingSite:
    """Decide which strand of a self-crossing is on top by edge continuity.

    For each strand (unit tangent ``t``, normal ``n``) the gradient across it, ``|∇L · n|``,
    is read on its two edge lines (offsets 0.4, 0.5 and 0.6 × ``width`` on each side, the
    largest kept) over the stretch the other strand covers (``|s| <= width / 2 / sin``). The
    upper strand's silhouette runs on there; the lower one's is covered by the upper strand.

    Args:
        grad: ``edge_gradients`` of the image.
        width: The instance's mask width, px.
        site: A site from :func:`find_self_sites`.

    Returns:
        The site with ``a == b == over == under`` and ``tangents`` ordered upper strand first;
        ``cues["edge_continuity"]`` (in [-1, 1]) > 0 when the first pass is the upper one.
    """
    uv, i, _, tans = site
    half = 0.5 * width / max(_sin(tans[0], tans[1]), 0.3)
    s = np.linspace(-half, half, 9)
    score = []
    for t in tans:
        n = np.array([-t[1], t[0]])
        sides = []
        for sign in (-1.0, 1.0):
            g = [
                np.abs(_across(grad, uv[None] + s[:, None] * t + sign * f * width * n, n))
                for f in (0.4, 0.5, 0.6)
            ]
            sides.append(np.max(g, axis=0))
        score.append(float(np.mean(sides)))
    cue = (score[0] - score[1]) / (score[0] + score[1] + 1e-6)
    order = tans if cue >= 0 else tans[::-1]
    return CrossingSite(
        uv, i, i, i, i, float(min(abs(cue), 1.0)), {"edge_continuity": cue}, np.array(order)
    )


def _across(grad: tuple[np.ndarray, np.ndarray], pts: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Gradient component along ``n`` (2,) at sub-pixel points (k, 2) (u, v), bilinear."""
    import cv2

    u = np.ascontiguousarray(pts[:, :1], np.float32)
    v = np.ascontiguousarray(pts[:, 1:], np.float32)
    gu, gv = (cv2.remap(g, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE) for g in grad)
    return gu[:, 0] * n[0] + gv[:, 0] * n[1]


def _cluster(points: np.ndarray, link: float) -> list[np.ndarray]:
    """Connected components of points within ``link`` of each other (index arrays)."""
    from scipy.sparse.csgraph import connected_components

    tree = cKDTree(points)
    adj = tree.sparse_distance_matrix(tree, link, output_type="coo_matrix")
    n, lab = connected_components(adj, directed=False)
    return [np.nonzero(lab == k)[0] for k in range(n)]


def _line_samples(uv: np.ndarray, t: np.ndarray, half: float, n: int = 15) -> np.ndarray:
    s = np.linspace(-half, half, n)
    return uv[None, :] + s[:, None] * t[None, :]


def _inside(mask: np.ndarray, pts: np.ndarray) -> np.ndarray:
    h, w = mask.shape
    c = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    r = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    return mask[r, c]


def _colours(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    c = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    r = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    return img[r, c].astype(float)


def reference_colour(lab: np.ndarray, mask: np.ndarray, avoid: list[np.ndarray], radius: float):
    """Median Lab colour of ``mask`` pixels farther than ``radius`` from every ``avoid`` point."""
    rows_any, cols_any = np.any(mask, axis=1), np.any(mask, axis=0)
    if not rows_any.any():
        return np.zeros(3)
    r0, c0 = int(np.argmax(rows_any)), int(np.argmax(cols_any))
    r1 = len(rows_any) - int(np.argmax(rows_any[::-1]))
    c1 = len(cols_any) - int(np.argmax(cols_any[::-1]))
    rows, cols = pixels.nonzero(mask[r0:r1, c0:c1])
    rows, cols = rows + r0, cols + c0
    keep = np.ones(len(rows), bool)
    for p in avoid:
        keep &= (cols - p[0]) ** 2 + (rows - p[1]) ** 2 > radius**2
    if keep.sum() < 10:
        keep[:] = True
    return np.median(lab[rows[keep], cols[keep]].astype(float), axis=0)


def order_site(
    lab: np.ndarray,
    masks: list[np.ndarray],
    refs: list[np.ndarray],
    widths: list[float],
    centerlines: list[np.ndarray],
    spacing_px: float,
    site: tuple[np.ndarray, int, int, np.ndarray],
    cfg: CrossingCfg | None = None,
) -> CrossingSite:
    """Decide which instance is on top at a site.

    Args:
        lab: (H, W, 3) image in CIE Lab (float).
        masks: Instance masks.
        refs: Reference Lab colour per instance.
        widths: Mask width per instance, px.
        centerlines: Per instance, all its centerline points (M, 2).
        spacing_px: Centerline point spacing, px.
        site: A site from :func:`find_sites`.
        cfg: Settings.
    """
    cfg = cfg or CrossingCfg()
    uv, a, b, tans = site
    sin = max(_sin(tans[0], tans[1]), 0.3)
    half = 0.5 * (widths[a] + widths[b]) / sin + 3.0
    cont, var = [], []
    for k, inst in enumerate((a, b)):
        # centerline coverage of a disc around the site: the lower cable's breaks there
        n_in = int((np.linalg.norm(centerlines[inst] - uv, axis=1) <= half).sum())
        cont.append(min(1.0, n_in * spacing_px / (2 * half)))
        line = _line_samples(uv, tans[k], half)
        var.append(float(np.linalg.norm(_colours(lab, line) - refs[inst], axis=1).mean()))
    r_s = max(1.5, 0.35 * min(widths[a], widths[b]))
    g = np.arange(-int(np.ceil(r_s)), int(np.ceil(r_s)) + 1)
    disc = np.array([[dx, dy] for dx in g for dy in g if dx * dx + dy * dy <= r_s * r_s], float)
    disc = uv + disc
    inside = _inside(masks[a], disc) | _inside(masks[b], disc)
    c_site = _colours(lab, disc[inside] if inside.any() else disc).mean(axis=0)
    da, db = (float(np.linalg.norm(c_site - refs[i])) for i in (a, b))
    cues = {
        "mask_continuity": cont[0] - cont[1],
        "reference_colour": (db - da) / (da + db + 1e-6),
        "colour_variation": (var[1] - var[0]) / (var[0] + var[1] + 1e-6),
    }
    w = cfg.weights
    score = (
        w[0] * cues["mask_continuity"]
        + w[1] * cues["reference_colour"]
        + w[2] * cues["colour_variation"]
    ) / sum(w)
    over, under = (a, b) if score >= 0 else (b, a)
    return CrossingSite(uv, a, b, over, under, float(min(abs(score), 1.0)), cues, tans)
