"""One straightening trial: grasp, lift, stretch (a stop rule), hold, carry, lower, release.

:func:`run_straighten` grasps and lifts the planned pair once
(:func:`~cablesort.pipeline.grasp_target`), saves the physics state, and runs every stop rule
from that same lifted state (the sensor noise re-seeded alike), so the rules are compared on
the same scenes, grasps and lifted cables.

Every flag is read from the simulation, never from the controller's belief:

- ``lifted``: held by both pads of both grippers after the lift, the cable clear of the table
  near each gripper and risen the commanded height (within ``travel_tol``);
- ``straightened``: after the stop and the hold (``StretchCfg.hold``), both grippers still hold
  the cable, neither slipped more than ``slip_max`` along it since the pull began, the vertical
  sag between the held points is at most ``sag_max`` (S*), and the cable's largest edge tension
  over the pull and hold stayed below ``tension_max`` (T*, the damage limit);
- ``placed``: after release, retreat and ``settle``: at least ``region_fraction`` of the cable's
  vertices in the target region, the piece that was held (the part the robot lays down; the
  free ends fall where they fall) centred in its lane (its mean y within the lane; a curly
  piece springs back wider than a 34 mm lane, so ``in_lane``, the share of it inside, is
  recorded but not required), the cable at rest (no vertex
  faster than ``rest_speed``), no finger touching it, and the piece that was held lying straight
  (its in-plane sag from the chord at most ``straight_tol`` more than the same piece of its
  rest shape has: the rest curl is elastic memory, so a released cable springs back towards it;
  straighter than its own memory no cable can be expected to lie).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from cablesort.control.place import PlaceCfg
from cablesort.control.straighten import STOP_RULES, RuleCfgs
from cablesort.control.stretch import StretchCfg
from cablesort.pipeline import PreparedScene, grasp_target, plan_refusal

__all__ = [
    "StraightenCfg",
    "RULES",
    "STRAIGHTEN_REASONS",
    "run_straighten",
    "straighten_and_place",
    "slack_mm",
]

RULES = tuple(STOP_RULES)
"""The stop rules a trial compares, in table order."""

STRAIGHTEN_REASONS = (
    "ok",
    "not_lifted",
    "let_go",
    "slipped",
    "over_tension",
    "sagging",
    "not_placed",
)
"""Why a straightening trial ended as it did (the first that applies); ``ok``: straightened and
placed. A trial that never reached the robot has ``no_plan``, ``target_not_a_cable``,
``unreachable`` or ``sim_unstable``."""


@dataclass(frozen=True)
class StraightenCfg:
    """A straightening trial's settings (m, s, N).

    Attributes:
        pad: Fingertip pad.
        lift: Commanded lift before the stretch, m.
        descend_depth: Guarded-descent limit below the believed table, m.
        travel_tol: Allowed shortfall of the lift, m.
        stretch: The stretch (the same for every rule).
        rules: Each rule's settings.
        place: Carry, lower, release.
        sag_max: S*, the largest vertical sag that counts as straight, m.
        tension_max: T*, the damage limit on the cable's tension, N.
        slip_max: Largest slide of a held point along the cable during pull and hold, m.
        settle: Time after the retreat before ``placed`` is read, s.
        region_fraction: Share of vertices that must lie in the target region.
        rest_speed: No vertex may move faster than this when placed, m/s.
        straight_tol: Largest in-plane sag of the held piece on the table beyond that of its
            rest shape, m.
    """

    pad: str = "eagle_claw"
    lift: float = 0.10
    descend_depth: float = 0.01
    travel_tol: float = 0.01
    stretch: StretchCfg = field(default_factory=StretchCfg)
    rules: RuleCfgs = field(default_factory=RuleCfgs)
    place: PlaceCfg = field(default_factory=PlaceCfg)
    sag_max: float = 0.005
    tension_max: float = 30.0
    slip_max: float = 0.010
    settle: float = 1.0
    region_fraction: float = 0.9
    rest_speed: float = 0.01
    straight_tol: float = 0.01


def _mm(v: float) -> float:
    return round(1000 * float(v), 2)


def slack_mm(g: Any) -> float:
    """Arc length minus chord (mm) between the cable points in the jaws of a
    :class:`~cablesort.pipeline.Grasped` at closing."""
    arc = abs(g.arcs["left"] - g.arcs["right"])
    return _mm(arc - float(np.linalg.norm(g.held["left"] - g.held["right"])))


def _edge_strain(world: Any, cable: int) -> float:
    """Largest relative elongation of cable ``cable``'s edges."""
    m, d = world.model, world.data
    a, n = int(m.flex_edgeadr[cable]), int(m.flex_edgenum[cable])
    v = d.flexvert_xpos
    e = m.flex_edge[a : a + n] + int(m.flex_vertadr[cable])
    length = np.linalg.norm(v[e[:, 1]] - v[e[:, 0]], axis=1)
    return float((length / m.flexedge_length0[a : a + n] - 1).max())


def _columns(trace: list[dict[str, Any]]) -> dict[str, Any]:
    """A stretch trace as columns (compact JSON): ``t``, ``pulled``, ``f_left``, ``f_right``,
    ``f_bar_left``, ``f_bar_right``, ``tension``, ``sag`` lists, and ``hold_from`` (index of
    the first tick of the hold)."""
    hold = [i for i, r in enumerate(trace) if r["phase"] == "hold"]
    return {
        "t": [r["t"] for r in trace],
        "pulled": [round(1000 * r["pulled"], 2) for r in trace],
        **{f"f_{a}": [r["f"][a] for r in trace] for a in ("left", "right")},
        **{f"f_bar_{a}": [r["f_bar"][a] for r in trace] for a in ("left", "right")},
        "tension": [r["tension"] for r in trace],
        "sag": [r["sag"] for r in trace],
        "hold_from": hold[0] if hold else len(trace),
    }


def _placed(world: Any, prep: PreparedScene, arcs: dict[str, float], cfg: StraightenCfg, lane: int):
    """The ``placed`` flag and its measurements, after the settle."""
    from cablesort.control.flags import finger_contacts
    from cablesort.control.place import lane_centres, lane_width
    from cablesort.geometry import arc_length, chord_sag

    t = prep.target
    region = prep.scene.target_region
    v0 = world.cable_vertices(t)
    world.step(10)
    v = world.cable_vertices(t)
    speed = float(np.linalg.norm(v - v0, axis=1).max() / (10 * world.model.opt.timestep))
    inside = (
        (v[:, 0] >= region[0])
        & (v[:, 0] <= region[2])
        & (v[:, 1] >= region[1])
        & (v[:, 1] <= region[3])
    )
    yc = lane_centres(region, cfg.place.n_lanes)[lane][1]
    s = arc_length(v)
    piece = (s >= min(arcs.values())) & (s <= max(arcs.values()))
    half = 0.5 * lane_width(region, cfg.place.n_lanes)
    in_lane = np.abs(v[piece, 1] - yc) <= half
    lane_off = float(abs(v[piece, 1].mean() - yc)) if piece.any() else float("inf")
    touching = any(finger_contacts(world, t).values())
    straight = chord_sag(v, arcs["left"], arcs["right"])[1]
    rest = chord_sag(np.asarray(prep.scene.cables[t].points), arcs["left"], arcs["right"])[1]
    m = {
        "in_region": round(float(inside.mean()), 3),
        "in_lane": round(float(in_lane.mean()), 3) if in_lane.size else 0.0,
        "lane_offset_mm": _mm(lane_off),
        "rest_speed_mm_s": round(1000 * speed, 2),
        "finger_touch": touching,
        "placed_sag_mm": _mm(straight),
        "rest_sag_mm": _mm(rest),
    }
    ok = (
        m["in_region"] >= cfg.region_fraction
        and lane_off <= half
        and speed <= cfg.rest_speed
        and not touching
        and straight <= rest + cfg.straight_tol
    )
    return ok, m


def _fit(prep: PreparedScene, lane_xy: np.ndarray, cfg: StraightenCfg):
    """:func:`~cablesort.control.place.fit_footprint` on what the controller saw: the planned
    instance's pixels lifted to the table through the believed calibration, and the plan's
    grasp points (left = smaller x)."""
    from cablesort.control.place import fit_footprint

    ys, xs = np.nonzero(prep.masks[prep.plan.target])
    step = max(1, len(xs) // 2000)
    uv = np.c_[xs[::step], ys[::step]].astype(float)
    pts = prep.calib.lift(uv, prep.plan.radius)[:, :2]
    pts = pts[np.isfinite(pts).all(axis=1)]
    grasp = prep.plan.xyz[np.argsort(prep.plan.xyz[:, 0]), :2]
    return fit_footprint(pts, grasp, prep.scene.target_region, float(lane_xy[1]), cfg.place)


def straighten_and_place(
    w: Any,
    arms: Any,
    prep: PreparedScene,
    name: str,
    cfg: StraightenCfg,
    lane: int,
    base: dict[str, Any],
    shot: Callable[[str, Any], None],
) -> dict[str, Any]:
    """One rule's part of a trial on a lifted cable: stretch, hold, the straightened check,
    then (if still held) rise, carry, lower, release and the placed check.

    Args:
        w: The world, the cable ``prep.target`` lifted by both grippers.
        arms: Its arms.
        prep: The scene and plan the cable was grasped from.
        name: Stop rule.
        cfg: Trial settings.
        lane: Target lane.
        base: Fields every row starts with (the grasp's and lift's).
        shot: ``shot(stage, world)`` after ``<rule>:stretched`` and ``<rule>:placed``.

    Returns:
        The row (:func:`run_straighten` lists its fields).
    """
    from cablesort.control.flags import cable_sag, held_arcs, holding, span_tension
    from cablesort.control.place import lane_centres, place
    from cablesort.control.straighten import make_rule
    from cablesort.control.stretch import stretch

    t = prep.target
    lane_xy = lane_centres(prep.scene.target_region, cfg.place.n_lanes)[lane]
    t0 = w.time
    s_start = held_arcs(w, t)

    def observe() -> dict[str, Any]:
        return {
            "tension": round(span_tension(w, t), 3),
            "sag": _mm(cable_sag(w, t)[0]),
        }

    row = {**base, "rule": name, "lane": lane}
    res = stretch(arms, make_rule(name, cfg.rules), cfg.stretch, observe)
    shot(f"{name}:stretched", w)
    stop_k = max(i for i, r in enumerate(res.trace) if r["phase"] == "pull")
    sag_v, sag_p = cable_sag(w, t)
    arcs = held_arcs(w, t)
    slip = {a: abs(arcs[a] - s_start[a]) for a in arcs}
    peak_t = max(r["tension"] for r in res.trace)
    row.update(
        stop_reason=res.reason,
        pull_mm=_mm(res.pulled),
        stop_force={a: round(v, 3) for a, v in res.stop_force.items()},
        peak_force={a: max(r["f"][a] for r in res.trace) for a in ("left", "right")},
        peak_tension=round(peak_t, 2),
        strain=round(_edge_strain(w, t), 6),
        slip_mm={a: _mm(v) for a, v in slip.items()},
        sag_stop_mm=res.trace[stop_k]["sag"],
        sag_mm=_mm(sag_v),
        sag_perp_mm=_mm(sag_p),
        trace=_columns(res.trace),
    )
    held = holding(w, t)
    if not held:
        reason = "let_go"
    elif max(slip.values()) > cfg.slip_max:
        reason = "slipped"
    elif peak_t >= cfg.tension_max:
        reason = "over_tension"
    elif sag_v > cfg.sag_max:
        reason = "sagging"
    else:
        reason = "ok"
    row["straightened"] = reason == "ok"
    if held:
        floor = prep.calib.table_z - cfg.descend_depth
        centre, yaw = lane_xy, 0.0
        if cfg.place.fit_footprint:
            centre, yaw, share = _fit(prep, lane_xy, cfg)
            row.update(place_yaw_deg=round(float(np.degrees(yaw)), 1), place_fit=round(share, 3))
            row["place_x"] = round(float(centre[0]), 3)
        row["touched_table"] = place(
            arms,
            centre,
            prep.calib.table_z,
            {a: floor + prep.error_draw.tcp[a][2] for a in ("left", "right")},
            prep.plan.radius,
            cfg.place,
            lambda: row.__setitem__("held_at_release", holding(w, t)),
            yaw,
        )
        w.step(int(round(cfg.settle / w.model.opt.timestep)))
        row["placed"], pm = _placed(w, prep, arcs, cfg, lane)
        shot(f"{name}:placed", w)
        row.update(pm)
    row["task"] = bool(row["straightened"] and row["placed"])
    if reason == "ok" and not row["placed"]:
        reason = "not_placed"
    row["reason"] = reason
    row["failure"] = None if row["task"] else reason
    row["sim_time"] = round(w.time - t0, 3)
    return row


def run_straighten(
    prep: PreparedScene,
    rules: tuple[str, ...] = RULES,
    cfg: StraightenCfg | None = None,
    lane: int = 0,
    snapshot: Callable[[str, Any], None] | None = None,
) -> list[dict[str, Any]]:
    """Grasp and lift once, then stretch, check, carry, lower and release once per rule.

    Never raises for physics or planning failures (they are recorded in every rule's row).

    Args:
        prep: A :func:`~cablesort.pipeline.prepare_scene` result.
        rules: Stop rules (:data:`RULES`).
        cfg: Trial settings.
        lane: Target lane (0: the first to fill).
        snapshot: Called as ``snapshot(stage, world)`` after ``grasp`` and ``lift``, and per
            rule after ``<rule>:stretched`` and ``<rule>:placed``.

    Returns:
        One JSON-ready row per rule: ``seed``, ``rule``, ``pad``, the flags ``grasp``,
        ``lifted``, ``straightened``, ``placed``, ``task`` (all three), ``reason``
        (:data:`STRAIGHTEN_REASONS`), ``failure`` (detail), and the measurements: ``slack_mm``
        (arc length minus chord between the held points at closing), ``stop_reason``,
        ``pull_mm``, ``stop_force`` (per arm, the rule's filtered force, N), ``peak_force``
        (per arm, largest bias-compensated reading, N), ``peak_tension`` (N), ``strain``
        (largest edge strain), ``slip_mm`` (per arm), ``sag_lift_mm`` / ``sag_stop_mm`` /
        ``sag_mm`` (vertical sag when lifted, at the stop, after the hold), ``sag_perp_mm``,
        the placement measurements, ``sim_time`` (s) and ``trace`` (columns per control tick
        from the start of the pull: ``t`` s, ``pulled`` mm, ``f_left`` / ``f_right`` and
        ``f_bar_left`` / ``f_bar_right`` N, ``tension`` N, ``sag`` mm; ``hold_from``).
    """
    from cablesort.control.flags import (
        cable_sag,
        held_above_table,
        held_points,
        holding,
        travelled,
    )
    from cablesort.control.ik import Unreachable
    from cablesort.control.motion import DualArm
    from cablesort.error_model import error_preset
    from cablesort.errors import SimulationUnstable, SpecError

    cfg = cfg or StraightenCfg()
    for r in rules:
        if r not in STOP_RULES:
            raise SpecError("rules", f"unknown stop rule {r!r}; one of {', '.join(STOP_RULES)}")
    base: dict[str, Any] = {
        "seed": prep.seed,
        "pad": cfg.pad,
        "errors": prep.errors,
        "grasp": False,
        "lifted": False,
        "straightened": False,
        "placed": False,
        "task": False,
    }
    if (refusal := plan_refusal(prep)) is not None:
        return [{**base, "rule": r, **refusal} for r in rules]
    t = prep.target
    radius = prep.scene.cables[t].radius
    rows: list[dict[str, Any]] = []
    shot = snapshot or (lambda stage, world: None)
    w = None
    try:
        g = grasp_target(prep, cfg.pad, cfg.descend_depth, base)
        w, arms = g.world, g.arms
        shot("grasp", w)
        base["slack_mm"] = slack_mm(g)
        up = np.array([0.0, 0.0, cfg.lift])
        arms.lift(cfg.lift)
        shot("lift", w)
        now = held_points(w, t, g.arcs)
        base["sim_time_lift"] = round(w.time, 3)  # grasp and lift, s simulated
        base["lifted"] = bool(
            base["grasp"]
            and holding(w, t)
            and held_above_table(w, t, radius)
            and travelled(g.held, now, up, cfg.travel_tol)
        )
        if not base["lifted"]:
            reason = "not_lifted"
            fail = "grasp" if not base["grasp"] else "lift"
            return [{**base, "rule": r, "reason": reason, "failure": fail} for r in rules]
        base["sag_lift_mm"] = _mm(cable_sag(w, t)[0])
        spec = mujoco.mjtState.mjSTATE_INTEGRATION | mujoco.mjtState.mjSTATE_WARMSTART
        state = np.empty(mujoco.mj_stateSize(w.model, spec))
        mujoco.mj_getState(w.model, w.data, state, spec)
        plastic = w.data.plastic.copy()
        robot, ft = arms.robot, error_preset(prep.errors).ft
        for name in rules:
            mujoco.mj_setState(w.model, w.data, state, spec)
            w.data.plastic[:] = plastic
            mujoco.mj_forward(w.model, w.data)
            arms = DualArm(w, robot, ft=ft, seed=prep.seed)
            row = straighten_and_place(w, arms, prep, name, cfg, lane, base, shot)
            rows.append(row)
    except Unreachable as e:
        rows += [
            {**base, "rule": r, "failure": f"unreachable: {e}", "reason": "unreachable"}
            for r in rules[len(rows) :]
        ]
    except SimulationUnstable as e:
        rows += [
            {**base, "rule": r, "failure": f"sim_unstable: {e}", "reason": "sim_unstable"}
            for r in rules[len(rows) :]
        ]
    finally:
        if w is not None:  # grasp_target made it; close it on every way out
            w.close()
    return rows
