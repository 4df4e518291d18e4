"""Stage flags: known answers for the geometry; each physical flag seen False where it must be."""

from __future__ import annotations

import numpy as np
import pytest

from cablesort.control.flags import (
    TRAVEL_TOL,
    arc_position,
    finger_contacts,
    held_above_table,
    held_points,
    holding,
    other_displacement,
    point_at_arc,
    travelled,
)

L_SHAPE = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0]])  # 0.1 m along x, 0.2 m along y


def test_arc_position_and_point_at_arc_are_inverse_on_a_polyline():
    assert arc_position(L_SHAPE, np.array([0.05, 0.01, 0])) == pytest.approx(0.05)
    assert arc_position(L_SHAPE, np.array([0.12, 0.15, 0.0])) == pytest.approx(0.25)
    assert arc_position(L_SHAPE, np.array([-1.0, 0, 0])) == 0.0  # clipped to the start
    np.testing.assert_allclose(point_at_arc(L_SHAPE, 0.25), [0.1, 0.15, 0])
    np.testing.assert_allclose(point_at_arc(L_SHAPE, 9.0), [0.1, 0.2, 0])
    for s in (0.0, 0.07, 0.1, 0.29):
        assert arc_position(L_SHAPE, point_at_arc(L_SHAPE, s)) == pytest.approx(s)


def test_other_displacement_ignores_the_target():
    a = np.zeros((3, 3))
    moved = a + [0, 0.03, 0]
    assert other_displacement([a, a], [moved, a], target=0) == 0.0
    assert other_displacement([a, a], [moved, a], target=1) == pytest.approx(0.03)
    assert other_displacement([a], [moved], target=0) == 0.0  # no other cable


def test_travelled_needs_the_commanded_distance_within_the_tolerance():
    up = np.array([0, 0, 0.10])
    p0 = {"left": np.zeros(3), "right": np.array([0.2, 0, 0])}
    full = {a: p + up for a, p in p0.items()}
    assert travelled(p0, full, up)
    short = {"left": full["left"], "right": p0["right"] + [0, 0, 0.10 - 2 * TRAVEL_TOL]}
    assert not travelled(p0, short, up)  # one arm stalled short
    sideways = {a: p + [0.10, 0, 0] for a, p in p0.items()}
    assert not travelled(p0, sideways, up)  # moved as far, but not where commanded
    assert travelled(p0, {a: p + [0, 0, 0.10 - TRAVEL_TOL / 2] for a, p in p0.items()}, up)


@pytest.fixture(scope="module")
def grasp_run():
    """Seed 20 (test range), eagle-claw pad: the flags read at each stage of a grasp, with one
    arm stalled (a lift of 2 cm for a command of 10 cm) and then one gripper opened."""
    from cablesort.control.motion import DualArm
    from cablesort.pipeline import prepare_scene, robot_world
    from cablesort.sim.gripper import GripperCfg
    from cablesort.sim.robot import RobotCfg

    prep = prepare_scene(20, errors="none")
    robot = RobotCfg(gripper=GripperCfg(pad="eagle_claw"))
    w = robot_world(prep, robot)
    c, plan = prep.target, prep.plan
    radius = prep.scene.cables[c].radius
    arms = DualArm(w, robot, seed=20)
    order = np.argsort(plan.xyz[:, 0])
    pts = {"left": plan.xyz[order[0]], "right": plan.xyz[order[1]]}
    tans = {"left": plan.tangent[order[0]], "right": plan.tangent[order[1]]}
    out = {"free": (holding(w, c), held_above_table(w, c, radius))}
    arms.approach(pts, tans, opening=2 * plan.radius + 0.012)
    arms.descend({a: 0.001 for a in pts})
    arms.close()
    out["closed"] = (holding(w, c), finger_contacts(w, c))
    v = w.cable_vertices(c)
    s0 = {a: arc_position(v, w.data.site(f"{a}_tcp").xpos) for a in pts}
    p0 = held_points(w, c, s0)
    arms.lift(0.02)  # stalled: 2 cm of a 10 cm lift
    p1 = held_points(w, c, s0)
    out["stalled"] = travelled(p0, p1, np.array([0, 0, 0.10]))
    out["short_ok"] = travelled(p0, p1, np.array([0, 0, 0.02]))
    arms.lift(0.08)
    p2 = held_points(w, c, s0)
    out["lifted"] = (holding(w, c), held_above_table(w, c, radius))
    out["full"] = travelled(p0, p2, np.array([0, 0, 0.10]))
    arms.open(("right",))
    arms.hold(1.0)
    out["one_gripper"] = (holding(w, c), finger_contacts(w, c), held_above_table(w, c, radius))
    w.close()
    return out


def test_flags_are_false_before_the_grasp(grasp_run):
    assert grasp_run["free"] == (False, False)  # cable lying free, arms at home


def test_holding_needs_all_four_pads(grasp_run):
    held, contacts = grasp_run["closed"]
    assert held and all(contacts.values())
    held, contacts, above = grasp_run["one_gripper"]
    assert not held  # held by the left gripper only
    assert contacts["left_a"] and contacts["left_b"]
    assert not contacts["right_a"] and not contacts["right_b"]
    assert not above  # the right end fell back to the table


def test_a_stalled_lift_does_not_count(grasp_run):
    assert not grasp_run["stalled"] and grasp_run["short_ok"]
    assert grasp_run["full"]
    assert grasp_run["lifted"] == (True, True)


def test_a_missed_grasp_counts_no_slip_and_summaries_say_the_denominator():
    """Grasp points 6 cm beside the cable (seed 20): nothing is held, so slip and disturbance are
    not scored (``None``), and the summary's slip rate is over the trials that held the cable."""
    from dataclasses import replace

    from cablesort.bench.table1 import summarize_table1
    from cablesort.pipeline import TrialCfg, prepare_scene, run_trial

    prep = prepare_scene(20, errors="none")
    side = np.cross(prep.plan.tangent, [0.0, 0.0, 1.0]) * 0.06  # across the cable, horizontal
    missed = replace(prep, plan=replace(prep.plan, xyz=prep.plan.xyz + side))
    r = run_trial(missed, TrialCfg(pad="flat"))
    assert r["failure"] == "grasp" and not r["grasp"] and not r["lift"] and not r["move"]
    assert r["slip_mm"] is None and r["slip_disturb"] is None
    held = {**r, "grasp": True, "lift": True, "move": True, "slip_disturb": True, "failure": None}
    s = summarize_table1([r, held, {**held, "slip_disturb": False}], ("flat",))["flat"]
    assert (s["n"], s["n_held"]) == (3, 2)
    assert s["grasp"] == pytest.approx(2 / 3, abs=1e-4)
    assert s["slip_disturb"] == 0.5  # 1 of the 2 held, not 1 of 3
    assert s["outcomes"] == {"grasp": 1, "ok": 2}


def test_failure_reasons_name_the_first_thing_that_went_wrong():
    from cablesort.pipeline import REASONS, TrialCfg, failure_reason

    cfg = TrialCfg()
    base = {"grasp": True, "lift": True, "move": True, "slip_mm": 2.0, "disturb_mm": 3.0}
    cases = [
        ({"grasp": False, "lift": False, "move": False}, "missed"),
        (
            {"lift": False, "move": False, "pinch_mm": {"left": 2.5, "right": 0.1}},
            "pinched_above_equator",
        ),
        (
            {"lift": False, "move": False, "pinch_mm": {"left": 0.2, "right": None}},
            "slipped_on_lift",
        ),
        ({"move": False}, "slipped_on_move"),
        ({"slip_mm": 12.0, "disturb_mm": 40.0}, "slipped_in_hand"),
        ({"disturb_mm": 25.0}, "disturbed_neighbour"),
        ({}, "ok"),
    ]
    for change, want in cases:
        assert failure_reason({**base, **change}, cfg) == want
    assert {w for _, w in cases} <= set(REASONS)
