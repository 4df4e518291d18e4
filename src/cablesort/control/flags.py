"""Stage flags read from the physics, never from the controller's belief.

Every flag here reads the simulated state (contacts, cable vertices); none reads a command or a
target. ``travelled`` is how far the *cable* moved where it is held, so an arm that stalled short
of its target does not count as having lifted or moved the cable.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cablesort.geometry import arc_length, chord_sag, closest_on_polyline
from cablesort.sim.gripper import finger_geoms
from cablesort.sim.robot import ARMS, gripper_prefix
from cablesort.sim.world import World

__all__ = [
    "TRAVEL_TOL",
    "finger_contacts",
    "holding",
    "pinch_height",
    "held_above_table",
    "arc_position",
    "point_at_arc",
    "held_points",
    "travelled",
    "other_displacement",
    "edge_tension",
    "cable_sag",
    "held_arcs",
    "span_tension",
]

TRAVEL_TOL = 0.01
"""How far (m) a held cable point may fall short of a commanded lift or move (10 % of 10 cm)."""


def _finger_geoms(model: mujoco.MjModel, arm: str, finger: str) -> set[int]:
    names = finger_geoms(gripper_prefix(arm), finger)
    return {
        model.geom(n).id
        for n in names
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) >= 0
    }


def finger_contacts(world: World, cable: int) -> dict[str, bool]:
    """Per ``{arm}_{a|b}`` finger: does its pad (or eagle-claw lip) touch cable ``cable``?"""
    m, d = world.model, world.data
    out = {}
    geoms = {f"{a}_{f}": _finger_geoms(m, a, f) for a in ARMS for f in ("a", "b")}
    touching = {k: False for k in geoms}
    for i in range(d.ncon):
        c = d.contact[i]
        if cable not in (int(c.flex[0]), int(c.flex[1])):
            continue
        for k, gs in geoms.items():
            if int(c.geom[0]) in gs or int(c.geom[1]) in gs:
                touching[k] = True
    out.update(touching)
    return out


def pinch_height(world: World, cable: int, arm: str) -> float | None:
    """Mean height (m, world z) of the contacts between ``arm``'s pads (or lips) and cable
    ``cable``; None if they do not touch."""
    m, d = world.model, world.data
    geoms = _finger_geoms(m, arm, "a") | _finger_geoms(m, arm, "b")
    zs = [
        float(d.contact[i].pos[2])
        for i in range(d.ncon)
        if cable in (int(d.contact[i].flex[0]), int(d.contact[i].flex[1]))
        and (int(d.contact[i].geom[0]) in geoms or int(d.contact[i].geom[1]) in geoms)
    ]
    return float(np.mean(zs)) if zs else None


def holding(world: World, cable: int) -> bool:
    """Both pads of both grippers touch the cable."""
    return all(finger_contacts(world, cable).values())


def held_above_table(world: World, cable: int, radius: float, reach: float = 0.03) -> bool:
    """The cable points within ``reach`` (horizontal) of each TCP are clear of the table."""
    v = world.cable_vertices(cable)
    for a in ARMS:
        tcp = world.data.site(f"{a}_tcp").xpos
        near = np.linalg.norm(v[:, :2] - tcp[:2], axis=1) < reach
        if not near.any() or v[near, 2].min() < radius + 0.003:
            return False
    return True


def arc_position(verts: np.ndarray, point: np.ndarray) -> float:
    """Arc length (m) along a polyline of the point on it closest to ``point``."""
    return closest_on_polyline(verts, point)[1]


def point_at_arc(verts: np.ndarray, s: float) -> np.ndarray:
    """(3,) point of a polyline ``verts`` (N, 3) at arc length ``s`` (m; clipped to its ends)."""
    L = arc_length(verts)
    return np.array([np.interp(s, L, verts[:, k]) for k in range(verts.shape[1])])


def held_points(world: World, cable: int, arcs: dict[str, float]) -> dict[str, np.ndarray]:
    """Where the cable's material points at arc lengths ``arcs`` (m, per arm) are now (m)."""
    v = world.cable_vertices(cable)
    return {a: point_at_arc(v, s) for a, s in arcs.items()}


def travelled(
    before: dict[str, np.ndarray],
    after: dict[str, np.ndarray],
    delta: np.ndarray,
    tol: float = TRAVEL_TOL,
) -> bool:
    """Did every held cable point move at least ``|delta| - tol`` (m) along ``delta``?

    Args:
        before: Per arm, the held point (3,) before the motion.
        after: The same points after it.
        delta: (3,) commanded displacement, m.
        tol: Allowed shortfall, m.
    """
    d = np.asarray(delta, float)
    n = float(np.linalg.norm(d))
    u = d / n
    return all(float((after[a] - before[a]) @ u) >= n - tol for a in before)


def other_displacement(before: list[np.ndarray], after: list[np.ndarray], target: int) -> float:
    """Largest vertex displacement (m) of any cable other than ``target``."""
    return max(
        (
            float(np.linalg.norm(b - a, axis=1).max())
            for i, (b, a) in enumerate(zip(before, after, strict=True))
            if i != target
        ),
        default=0.0,
    )


def edge_tension(world: World, cable: int) -> np.ndarray:
    """(n_edges,) axial force in each edge of cable ``cable``, N (tension positive), in the
    order of its vertices: the force of the rod's edge-length equality constraint, the
    simulator's own internal force."""
    m, d = world.model, world.data
    eq = [
        i
        for i in range(m.neq)
        if m.eq_type[i] == mujoco.mjtEq.mjEQ_FLEX and int(m.eq_obj1id[i]) == cable
    ]
    if not eq:
        return np.zeros(0)
    rows = (d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (
        d.efc_id[: d.nefc] == eq[0]
    )
    return -d.efc_force[: d.nefc][rows].copy()


def held_arcs(world: World, cable: int) -> dict[str, float]:
    """Per arm, the arc length (m) of the cable point nearest its TCP: where it holds the cable
    now (a gripper that slipped holds another point than it grasped)."""
    v = world.cable_vertices(cable)
    return {a: arc_position(v, world.data.site(f"{a}_tcp").xpos) for a in ARMS}


def cable_sag(world: World, cable: int) -> tuple[float, float]:
    """(vertical, perpendicular) sag (m) of cable ``cable`` between the points the two grippers
    hold now (:func:`held_arcs`), from their chord (:func:`cablesort.geometry.chord_sag`)."""
    s = held_arcs(world, cable)
    return chord_sag(world.cable_vertices(cable), s["left"], s["right"])


def span_tension(world: World, cable: int, margin: float = 0.015) -> float:
    """Largest axial tension (N) in the free span of cable ``cable`` between the two grippers:
    over the edges whose midpoints lie between the held points (:func:`held_arcs`), ``margin``
    (m) away from each (inside the jaws the pads' squeeze and friction load the edges too).
    0 if the span is shorter than the margins."""
    ten = edge_tension(world, cable)
    v = world.cable_vertices(cable)
    if len(ten) != len(v) - 1:
        return 0.0
    s = arc_length(v)
    mid = 0.5 * (s[1:] + s[:-1])
    h = held_arcs(world, cable)
    a, b = sorted((h["left"], h["right"]))
    inside = (mid > a + margin) & (mid < b - margin)
    return float(ten[inside].max()) if inside.any() else 0.0
