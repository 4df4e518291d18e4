"""Stop rules on synthetic force traces, and the sag measure on known shapes."""

from __future__ import annotations

import numpy as np
import pytest

from cablesort.control.straighten import (
    FixedDistance,
    FixedDistanceCfg,
    FixedForce,
    FixedForceCfg,
    ForceJump,
    make_rule,
)
from cablesort.errors import SpecError
from cablesort.geometry import chord_sag

RATE = 0.0002  # m of pull per tick (10 mm/s per arm at 100 Hz, both arms)
LIMIT = 0.12


def _run(rule, left: np.ndarray, right: np.ndarray, seed: int = 0) -> tuple[int, str]:
    """Feed per-tick force magnitudes (N, along z) plus 0.1 N sensor noise per axis; returns
    (the tick it stopped at, its reason)."""
    rng = np.random.default_rng(seed)
    noise = lambda: rng.normal(0, 0.1, 3)  # noqa: E731
    rule.reset({a: np.array([noise() for _ in range(20)]) for a in ("left", "right")})
    for k in range(len(left)):
        reads = {"left": noise() + [0, 0, left[k]], "right": noise() + [0, 0, right[k]]}
        if rule.update(reads, (k + 1) * RATE, LIMIT):
            return k, rule.reason
    return len(left), rule.reason


def _ramp_then_jump(n: int = 600, at: int = 300, slow: float = 0.003, fast: float = 0.8):
    k = np.arange(n)
    return slow * k + fast * np.clip(k - at, 0, None)


def test_force_jump_stops_at_the_jump():
    f = _ramp_then_jump()
    for seed in range(5):
        k, why = _run(ForceJump(), f, f, seed)
        assert why == "event"
        assert 300 <= k <= 305  # within 5 ticks (1 mm of pull) after the jump


def test_force_jump_ignores_noise_and_runs_to_the_limit():
    n = int(LIMIT / RATE)
    for seed in range(5):
        k, why = _run(ForceJump(), np.zeros(n), np.zeros(n), seed)
        assert why == "limit" and k == n - 1


def test_a_one_arm_spike_does_not_stop_the_force_jump():
    n = int(LIMIT / RATE)
    left = np.zeros(n)
    left[100:104] = 6.0  # the left pad knocks a neighbour for 40 ms
    k, why = _run(ForceJump(), left, np.zeros(n))
    assert why == "limit"
    # the same spike on both arms is an event
    k2, why2 = _run(ForceJump(), left, left)
    assert why2 == "event" and 100 <= k2 <= 102


def test_a_slow_ramp_without_a_jump_stops_only_the_fixed_force_rule():
    n = int(LIMIT / RATE)
    ramp = 0.02 * np.arange(n)  # 2 N/s: a stiff cable straightening, never a jump
    for seed in range(5):
        assert _run(ForceJump(), ramp, ramp, seed)[1] == "limit"
    k, why = _run(FixedForce(FixedForceCfg(force=5.0)), ramp, ramp)
    assert why == "event" and abs(k - 250) <= 10  # 5 N / 0.02 N per tick


def test_fixed_distance_stops_at_its_pull():
    n = int(LIMIT / RATE)
    k, why = _run(FixedDistance(FixedDistanceCfg(distance=0.03)), np.zeros(n), np.zeros(n))
    assert why == "event" and k + 1 == 150


def test_rule_settings_are_checked():
    with pytest.raises(SpecError, match="unknown stop rule"):
        make_rule("by_eye")
    with pytest.raises(SpecError, match="alpha"):
        FixedForce(FixedForceCfg(alpha=0.0))
    with pytest.raises(SpecError, match="distance"):
        FixedDistance(FixedDistanceCfg(distance=-1.0))


def test_sag_of_a_straight_rod_is_zero():
    pts = np.c_[np.linspace(0, 0.4, 17), np.linspace(0, 0.1, 17), np.linspace(0.1, 0.15, 17)]
    v, p = chord_sag(pts, 0.02, 0.35)
    assert v < 1e-9 and p < 1e-9


def test_sag_of_a_catenary():
    # y = a cosh(x / a) between x = -0.15 and 0.15 (a = 0.5 m), along a tilted horizontal line
    a, x = 0.5, np.linspace(-0.15, 0.15, 13)  # 25 mm vertex spacing, as the rods have
    z = a * np.cosh(x / a)
    d = np.array([0.6, 0.8])
    pts = np.c_[x * d[0], x * d[1], 0.2 + z - z.max()]
    s_end = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    v, p = chord_sag(pts, 0.0, s_end)
    true = a * (np.cosh(0.15 / a) - 1)  # 22.6 mm
    assert v == pytest.approx(true, abs=1e-9)  # the lowest point is a vertex
    assert p == pytest.approx(true, abs=1e-9)  # a horizontal chord: the same distance
    # a sub-span from arc 0.04 to the end: measured from its own chord
    v2, _ = chord_sag(pts, 0.04, s_end)
    assert 0 < v2 < true


def test_sag_vertical_and_perpendicular_differ_for_a_sloped_chord():
    # a V: down 10 mm in the middle, ends at different heights
    pts = np.array([[0.0, 0, 0.10], [0.1, 0, 0.09], [0.2, 0, 0.12]])
    v, p = chord_sag(pts, 0, 10)
    assert v == pytest.approx(0.02, abs=1e-9)  # chord at x = 0.1 is at 0.11
    assert p < v  # perpendicular distance to a sloped line is shorter


def test_lanes_fill_from_the_middle_outwards():
    from cablesort.control.place import lane_centres, lane_width

    region = (-0.45, 0.25, 0.45, 0.42)
    c = lane_centres(region, 5)
    w = lane_width(region, 5)
    assert w == pytest.approx(0.034)
    assert np.allclose(c[:, 0], 0.0)
    assert c[0, 1] == pytest.approx(0.335)  # the middle lane first
    assert c[1, 1] == pytest.approx(0.335 + w) and c[2, 1] == pytest.approx(0.335 - w)
    assert sorted(np.round(c[:, 1], 4)) == sorted(np.round(0.25 + w * (np.arange(5) + 0.5), 4))


def test_fit_footprint_turns_a_curled_cable_into_the_region():
    import numpy as np

    from cablesort.control.place import PlaceCfg, fit_footprint

    region = (-0.45, 0.25, 0.45, 0.42)
    # a hook: the grasped piece along x, then a 0.25 m leg going off at 60 degrees
    piece = np.c_[np.linspace(-0.1, 0.1, 50), np.zeros(50)]
    leg = np.array([0.1, 0.0]) + np.linspace(0, 0.25, 60)[:, None] * [np.cos(1.05), np.sin(1.05)]
    pts = np.r_[piece, leg] + [0.0, -0.3]
    grasp = np.array([[-0.05, -0.3], [0.05, -0.3]])
    lane_y = 0.335
    _, _, plain = fit_footprint(
        pts, grasp, region, lane_y, PlaceCfg(fit_yaws_deg=(0.0,), fit_xs=(0.0,))
    )
    centre, yaw, share = fit_footprint(pts, grasp, region, lane_y, PlaceCfg())
    assert plain < 0.85 and share > plain + 0.1  # the leg leaves the 0.17 m band unless turned
    assert centre[1] == lane_y and abs(np.degrees(yaw)) <= 40
    # a straight cable needs no turn: the plain pose already fits, and the tie rule keeps it
    _, yaw0, s0 = fit_footprint(piece + [0, -0.3], grasp, region, lane_y, PlaceCfg())
    assert s0 == 1.0 and yaw0 == 0.0
