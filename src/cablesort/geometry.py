"""Small array helpers every layer shares (no MuJoCo, no torch): polylines and label images."""

from __future__ import annotations

import numpy as np

__all__ = [
    "segment_intersections",
    "arc_length",
    "resample_polyline",
    "closest_on_polyline",
    "polyline_distance",
    "label_image",
    "chord_sag",
]


def arc_length(points: np.ndarray) -> np.ndarray:
    """(n,) cumulative arc length of an (n, d) polyline, starting at 0."""
    points = np.asarray(points, float)
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]


def resample_polyline(
    points: np.ndarray, spacing: float, arc: np.ndarray | None = None
) -> np.ndarray:
    """Resample a polyline at equal arc-length steps of at most ``spacing``, keeping both ends.

    Args:
        points: (n, d) vertices (pixels or metres).
        spacing: Largest step, in the units of the arc length.
        arc: (n,) arc length to resample by (default: the points' own, :func:`arc_length`);
            e.g. the world arc length of a polyline whose columns are world points and pixels.

    Returns:
        (m, d) float points, m = max(2, ceil(length / spacing) + 1); a single point or a
        polyline of zero length comes back as its first point.
    """
    points = np.asarray(points, float)
    if len(points) < 2:
        return points.copy()
    s = arc_length(points) if arc is None else np.asarray(arc, float)
    if s[-1] <= 0:
        return points[:1].copy()
    m = max(2, int(np.ceil(s[-1] / spacing)) + 1)
    t = np.linspace(0.0, s[-1], m)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(points.shape[1])], axis=1)


def closest_on_polyline(points: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """The point of the polyline ``points`` (n, d) nearest to ``p`` (d,).

    Returns:
        (its distance from ``p``, its arc length along the polyline), in the points' units.
    """
    points, p = np.asarray(points, float), np.asarray(p, float)
    if len(points) == 1:
        return float(np.linalg.norm(points[0] - p)), 0.0
    a, seg = points[:-1], np.diff(points, axis=0)
    L = np.linalg.norm(seg, axis=1)
    t = np.clip(np.einsum("ij,ij->i", p - a, seg) / (L**2 + 1e-12), 0, 1)
    d = np.linalg.norm(a + t[:, None] * seg - p, axis=1)
    k = int(np.argmin(d))
    return float(d[k]), float(np.r_[0.0, np.cumsum(L)][k] + t[k] * L[k])


def polyline_distance(points: np.ndarray, p: np.ndarray) -> float:
    """Distance from ``p`` (d,) to the nearest point of the polyline ``points`` (n, d)."""
    return closest_on_polyline(points, p)[0]


def label_image(masks: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int32 instance index per pixel, -1 for background; earlier masks win overlaps.

    Args:
        masks: (H, W) bool masks.
        shape: (H, W) of the label image (used when ``masks`` is empty).
    """
    lab = np.full(shape, -1, np.int32)
    for k, m in enumerate(masks):
        lab[m & (lab < 0)] = k
    return lab


def segment_intersections(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All proper intersections between polylines ``a`` (n, 2) and ``b`` (m, 2).

    Returns:
        ta, tb: fractional vertex indices of each intersection along ``a`` and ``b``.
    """
    p, r = a[:-1], np.diff(a, axis=0)  # (n-1, 2)
    q, s = b[:-1], np.diff(b, axis=0)  # (m-1, 2)
    rxs = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]
    qp = q[None, :, :] - p[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[None, :, 1] - qp[..., 1] * s[None, :, 0]) / rxs
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / rxs
    hit = (np.abs(rxs) > 1e-12) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    i, j = np.nonzero(hit)
    return i + t[i, j], j + u[i, j]


def chord_sag(
    points: np.ndarray, s0: float, s1: float, spacing: float = 0.001
) -> tuple[float, float]:
    """How far a polyline sags between two of its points, from the chord joining them.

    The piece of ``points`` between arc lengths ``s0`` and ``s1`` is sampled at its vertices and
    every ``spacing`` between them; the chord runs from the polyline's point at ``s0`` to the one at
    ``s1``.

    Args:
        points: (n, 3) polyline (a cable axis), m, z up.
        s0: Arc length of one end, m (clipped to the polyline).
        s1: Arc length of the other end, m.
        spacing: Largest sample step, m.

    Returns:
        (vertical, perpendicular), m: the largest ``|z|`` offset of a sample from the chord's
        height above the same horizontal point (the sample projected onto the chord's horizontal
        line), and the largest 3D distance of a sample from the chord's line. Both 0 for a
        straight piece; a chord of zero length gives (0, 0).
    """
    points = np.asarray(points, float)
    s = arc_length(points)
    a, b = sorted((float(np.clip(s0, 0, s[-1])), float(np.clip(s1, 0, s[-1]))))
    inner = (s > a) & (s < b)
    # samples every ``spacing`` plus the vertices themselves (where a rod bends)
    arc = np.unique(np.r_[a, s[inner], np.arange(a, b, spacing), b])
    q = np.stack([np.interp(arc, s, points[:, k]) for k in range(3)], axis=1)
    p0, p1 = q[0], q[-1]
    c = p1 - p0
    L = float(np.linalg.norm(c))
    if L <= 1e-12:
        return 0.0, 0.0
    u = c / L
    rel = q - p0
    perp = float(np.linalg.norm(rel - np.outer(rel @ u, u), axis=1).max())
    h = c[:2]
    Lh = float(np.linalg.norm(h))
    if Lh <= 1e-12:  # a vertical chord: no height to compare with
        return 0.0, perp
    t = (rel[:, :2] @ h) / Lh**2  # where each sample projects onto the chord, horizontally
    vert = float(np.abs(p0[2] + t * c[2] - q[:, 2]).max())
    return vert, perp
