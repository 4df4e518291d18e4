"""Ground truth of a rendered scene: projected centerlines with visibility, and crossings.

Crossings are where two cables' projected centerlines intersect in the image; which cable is
over is decided from the 3D rod state (the higher axis at that point), never from pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablesort.geometry import resample_polyline, segment_intersections
from cablesort.sim.camera import CameraSpec

__all__ = ["Centerline", "Crossing", "SELF_MIN_ARC", "centerline", "find_crossings"]


@dataclass(frozen=True)
class Centerline:
    """One cable's centerline in the image.

    Attributes:
        cable: Cable index (flex id).
        xyz: (N, 3) world points along the rod axis, m, equally spaced in arc length.
        uv: (N, 2) their pixel coordinates (column, row).
        visible: (N,) bool, the point is inside the image and the pixel there shows this cable.
    """

    cable: int
    xyz: np.ndarray
    uv: np.ndarray
    visible: np.ndarray


@dataclass(frozen=True)
class Crossing:
    """A crossing of two projected centerlines.

    Attributes:
        uv: (2,) pixel location.
        over: Index of the cable on top.
        under: Index of the cable below.
        z_over: Height of the upper rod axis there, m.
        z_under: Height of the lower rod axis there, m.
        s_over: Arc length along the upper cable, m.
        s_under: Arc length along the lower cable, m.
        xyz: (3,) world point midway between the two axes, m.
    """

    uv: np.ndarray
    over: int
    under: int
    z_over: float
    z_under: float
    s_over: float
    s_under: float
    xyz: np.ndarray


def centerline(
    cable: int, verts: np.ndarray, cam: CameraSpec, seg: np.ndarray, spacing: float = 0.005
) -> Centerline:
    """Project one cable's axis and mark which points are seen.

    Args:
        cable: Cable index.
        verts: (n, 3) rod vertices, m.
        cam: Camera.
        seg: (H, W) cable index per pixel (-1 for none).
        spacing: Arc-length spacing of the output, m.
    """
    xyz = resample_polyline(verts, spacing)
    uv, depth = cam.project(xyz)
    h, w = seg.shape
    col = np.rint(uv[:, 0]).astype(int)
    row = np.rint(uv[:, 1]).astype(int)
    inside = (depth > 0) & (col >= 0) & (col < w) & (row >= 0) & (row < h)
    visible = np.zeros(len(xyz), bool)
    for dr in (-1, 0, 1):  # 3x3 neighbourhood: thin cables can be 1-2 px off the rounded axis
        for dc in (-1, 0, 1):
            r = np.clip(row + dr, 0, h - 1)
            c = np.clip(col + dc, 0, w - 1)
            visible |= inside & (seg[r, c] == cable)
    return Centerline(cable, xyz, uv, visible)


def _interp(arr: np.ndarray, t: float) -> np.ndarray:
    i = min(int(np.floor(t)), len(arr) - 2)
    f = t - i
    return (1 - f) * arr[i] + f * arr[i + 1]


def _spacing(line: Centerline) -> float:
    """Arc length between consecutive centerline points, m."""
    return float(np.linalg.norm(np.diff(line.xyz, axis=0), axis=1).sum() / (len(line.xyz) - 1))


SELF_MIN_ARC = 0.04
"""A cable crosses itself where two of its stretches at least this far apart along it (m)
cross in the image."""


def find_crossings(lines: list[Centerline], merge_px: float = 6.0) -> list[Crossing]:
    """Crossings between every pair of projected centerlines, and of each with itself.

    A self-crossing (a cable looping over itself) has ``over == under``: its two stretches at
    least :data:`SELF_MIN_ARC` apart along the cable cross in the image, the higher one over.

    Args:
        lines: Centerlines, equally spaced in arc length.
        merge_px: Intersections of the same pair closer than this (px) are one crossing.

    Returns:
        Crossings sorted by (over, under, s_over).
    """
    out: list[Crossing] = []
    for ia in range(len(lines)):
        for ib in range(ia, len(lines)):
            la, lb = lines[ia], lines[ib]
            da, db = _spacing(la), _spacing(lb)
            fa, fb = segment_intersections(la.uv, lb.uv)  # fractional vertex indices
            if ia == ib:  # each self-crossing appears twice (a with b, b with a): keep one
                far = (fb - fa) * da >= SELF_MIN_ARC
                fa, fb = fa[far], fb[far]
            kept: list[np.ndarray] = []
            for x, y in sorted(zip(fa, fb, strict=True)):
                uv = _interp(la.uv, x)
                if any(np.linalg.norm(uv - k) < merge_px for k in kept):
                    continue
                kept.append(uv)
                a = (la.cable, x * da, _interp(la.xyz, x))
                b = (lb.cable, y * db, _interp(lb.xyz, y))
                (o, so, po), (u, su, pu) = (a, b) if a[2][2] >= b[2][2] else (b, a)
                out.append(
                    Crossing(
                        uv=uv,
                        over=int(o),
                        under=int(u),
                        z_over=float(po[2]),
                        z_under=float(pu[2]),
                        s_over=float(so),
                        s_under=float(su),
                        xyz=0.5 * (po + pu),
                    )
                )
    out.sort(key=lambda c: (c.over, c.under, c.s_over))
    return out
