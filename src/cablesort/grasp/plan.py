"""Target selection and the dual-arm grasp pair.

The target is a cable nothing lies on (the one with the longest graspable segment among them);
if every cable is covered, the least covered one, with the reason recorded. On its segments,
lifted to the table plane in metres, samples near the cable's own free ends, near any detected
crossing, near a junction of its own skeleton (a self-crossing, or a second cable a segmenter
merged into the mask: segments are also cut there, so a pair never spans one), and closer to
any other cable than a finger needs (which also catches shallow crossings the detector rejects
as parallel neighbours) are excluded; a sliding pair search then picks two points on one
continuous segment
that are ``d_min``..``d_max`` apart along the cable, maximising their clearance from the
excluded zones. Tangents come from neighbouring centerline samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.geometry import arc_length, resample_polyline
from cablesort.grasp.calib import Calibration
from cablesort.structure.analyze import Structure
from cablesort.structure.graph import CableGraph, Segment

__all__ = ["GraspCfg", "GraspPlan", "plan_grasp"]


@dataclass(frozen=True)
class GraspCfg:
    """Planner distances, all in metres.

    Attributes:
        d_min: Smallest arc distance between the two grasp points.
        d_max: Largest arc distance between them.
        end_margin: Keep-out along the cable from its free ends.
        crossing_margin: Keep-out (horizontal distance) around every crossing of the target and
            every junction of its skeleton.
        neighbour_margin: Free space a finger needs: no other cable's mask closer than this
            (a 2F-85 finger pre-opened to the cable diameter + 12 mm reaches r + 19 mm out).
        comfort_clearance: Clearance beyond which a wider pair is preferred to a safer one.
        spacing: Sample spacing along the lifted centerline.
        tangent_half: Half-window of the tangent estimate along the cable.
        avoid_margin: Keep-out (horizontal distance) around the points passed as ``avoid``
            (grasp points that already failed).
    """

    d_min: float = 0.12
    d_max: float = 0.30
    end_margin: float = 0.04
    crossing_margin: float = 0.035
    neighbour_margin: float = 0.025
    comfort_clearance: float = 0.02
    spacing: float = 0.004
    tangent_half: float = 0.01
    avoid_margin: float = 0.03


@dataclass(frozen=True)
class GraspPlan:
    """Where to grasp.

    Attributes:
        ok: A valid pair was found.
        reason: ``ok`` or why not (``no_instances``, ``segment_too_short``, ``no_valid_pair``).
        target: Instance index of the target (-1 if none).
        target_reason: ``uncovered`` (nothing lies on it) or ``least_covered``.
        uv: (2, 2) grasp pixels (p1, p2).
        xyz: (2, 3) grasp points on the cable axis in the world, m.
        tangent: (2, 3) unit world tangents (horizontal), pointing from p1 towards p2.
        tangent_uv: (2, 2) unit image tangents.
        separation: Arc distance between the points, m.
        clearance: Smallest distance of either point to an excluded zone, m.
        radius: Estimated cable radius, m.
        segment: (instance, piece) of the segment used.
        considered: Per candidate instance, why it was not used.
    """

    ok: bool
    reason: str
    target: int = -1
    target_reason: str = ""
    uv: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    xyz: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    tangent: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    tangent_uv: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    separation: float = 0.0
    clearance: float = 0.0
    radius: float = 0.0
    segment: tuple[int, int] = (-1, -1)
    considered: dict[int, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        r = lambda a, n: np.round(np.asarray(a, float), n).tolist()  # noqa: E731
        return {
            "ok": self.ok,
            "reason": self.reason,
            "target": self.target,
            "target_reason": self.target_reason,
            "uv": r(self.uv, 2),
            "xyz": r(self.xyz, 5),
            "tangent": r(self.tangent, 4),
            "tangent_uv": r(self.tangent_uv, 4),
            "separation": round(self.separation, 4),
            "clearance": round(self.clearance, 4),
            "radius": round(self.radius, 5),
            "segment": list(self.segment),
            "considered": {str(k): v for k, v in self.considered.items()},
        }


def _lifted(seg: Segment, calib: Calibration, radius: float, spacing: float):
    """Segment samples at ``spacing`` metres: world points (N, 3), pixels (N, 2), arc (N,)."""
    xyz = calib.lift(seg.uv, radius)
    ok = np.isfinite(xyz).all(axis=1)
    xyz, uv = xyz[ok], seg.uv[ok]
    if len(xyz) < 2:
        return None
    s = arc_length(xyz)
    if s[-1] <= 0:
        return None
    both = resample_polyline(np.c_[xyz, uv], spacing, arc=s)  # by the world arc length
    return both[:, :3], both[:, 3:], np.linspace(0.0, s[-1], len(both))


def _try_cable(
    g: CableGraph,
    structure: Structure,
    calib: Calibration,
    cfg: GraspCfg,
    avoid: np.ndarray | None = None,
) -> tuple[GraspPlan | None, str]:
    if not g.segments:
        return None, "no_segment"
    radius = float(0.5 * g.width_px * np.median(calib.metres_per_px(g.segments[0].uv)))
    sites = [structure.sites[c.site] for c in g.crossings]
    others = [m for k, m in enumerate(structure.masks) if k != g.instance]
    free_px = None
    if others:
        import cv2

        occupied = np.logical_or.reduce(others)
        free_px = cv2.distanceTransform((~occupied).astype(np.uint8), cv2.DIST_L2, 5)
    # keep-outs: its crossings, and its skeleton junctions (a self-crossing, or a second cable
    # the segmenter merged into this mask: neither is a place for a finger)
    hazards = [s.uv for s in sites] + list(g.junctions)
    site_xyz = calib.lift(np.array(hazards), radius) if hazards else np.zeros((0, 3))
    best: tuple[float, GraspPlan] | None = None
    longest = 0.0
    for seg in g.segments:
        lifted = _lifted(seg, calib, radius, cfg.spacing)
        if lifted is None:
            continue
        xyz, uv, s = lifted
        longest = max(longest, float(s[-1]))
        if s[-1] < cfg.d_min:
            continue
        # clearance of every sample from the excluded zones (negative: inside one)
        clear = np.full(len(s), np.inf)
        if seg.ends[0] == "free":
            clear = np.minimum(clear, s - cfg.end_margin)
        else:  # occluded or border: the cable continues out of sight
            clear = np.minimum(clear, s - cfg.crossing_margin)
        if seg.ends[1] == "free":
            clear = np.minimum(clear, s[-1] - s - cfg.end_margin)
        else:
            clear = np.minimum(clear, s[-1] - s - cfg.crossing_margin)
        for p in site_xyz:
            dh = np.linalg.norm(xyz[:, :2] - p[None, :2], axis=1)
            clear = np.minimum(clear, dh - cfg.crossing_margin)
        for p in avoid if avoid is not None else ():
            dh = np.linalg.norm(xyz[:, :2] - p[None, :2], axis=1)
            clear = np.minimum(clear, dh - cfg.avoid_margin)
        if free_px is not None:
            h, w = free_px.shape
            c = np.clip(np.rint(uv[:, 0]).astype(int), 0, w - 1)
            r = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
            gap = free_px[r, c] * calib.metres_per_px(uv, radius)
            clear = np.minimum(clear, gap - cfg.neighbour_margin)
        valid = clear >= 0
        if valid.sum() < 2:
            continue
        sep = s[None, :] - s[:, None]
        pair_ok = valid[:, None] & valid[None, :] & (sep >= cfg.d_min) & (sep <= cfg.d_max)
        if not pair_ok.any():
            continue
        pair_clear = np.minimum(clear[:, None], clear[None, :])
        # clearance first (up to comfort_clearance), then the wider pair
        score = np.where(
            pair_ok, np.minimum(pair_clear, cfg.comfort_clearance) + 1e-3 * sep, -np.inf
        )
        i, j = np.unravel_index(int(np.argmax(score)), score.shape)
        half = max(1, int(round(cfg.tangent_half / cfg.spacing)))

        def tangent(m: int, arr: np.ndarray, half: int = half) -> np.ndarray:
            v = arr[min(m + half, len(arr) - 1)] - arr[max(m - half, 0)]
            return v / (np.linalg.norm(v) + 1e-12)

        t_xyz = np.stack([tangent(i, xyz), tangent(j, xyz)])
        t_xyz[:, 2] = 0.0
        t_xyz /= np.linalg.norm(t_xyz, axis=1, keepdims=True) + 1e-12
        plan = GraspPlan(
            ok=True,
            reason="ok",
            target=g.instance,
            uv=np.stack([uv[i], uv[j]]),
            xyz=np.stack([xyz[i], xyz[j]]),
            tangent=t_xyz,
            tangent_uv=np.stack([tangent(i, uv), tangent(j, uv)]),
            separation=float(s[j] - s[i]),
            clearance=float(pair_clear[i, j]),
            radius=radius,
            segment=(g.instance, seg.piece),
        )
        if best is None or score[i, j] > best[0]:
            best = (float(score[i, j]), plan)
    if best is None:
        return None, "segment_too_short" if longest < cfg.d_min else "no_valid_pair"
    return best[1], "ok"


def plan_grasp(
    structure: Structure,
    calib: Calibration,
    cfg: GraspCfg | None = None,
    avoid: np.ndarray | None = None,
) -> GraspPlan:
    """Choose the target cable and its two grasp points.

    Args:
        structure: Result of :func:`cablesort.structure.analyze`.
        calib: Camera calibration and table height.
        cfg: Planner distances (metres).
        avoid: (K, 2) world x-y points (m) no grasp point may come within
            ``cfg.avoid_margin`` of (an episode passes the points of grasps that failed).

    Returns:
        The plan; ``plan.ok`` is False with a reason when no valid pair exists.
    """
    cfg = cfg or GraspCfg()
    graphs = [g for g in structure.graphs if g.segments]
    if not graphs:
        return GraspPlan(False, "no_instances")
    longest = {g.instance: max(s.length_px for s in g.segments) for g in graphs}
    order = sorted(graphs, key=lambda g: (g.n_covering, -longest[g.instance]))
    considered: dict[int, str] = {}
    last = "segment_too_short"
    for g in order:
        plan, why = _try_cable(g, structure, calib, cfg, avoid)
        if plan is not None:
            reason = "uncovered" if g.n_covering == 0 else "least_covered"
            return GraspPlan(**{**plan.__dict__, "target_reason": reason, "considered": considered})
        considered[g.instance] = why
        last = why
    return GraspPlan(False, last, considered=considered)
