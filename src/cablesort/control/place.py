"""Carry a held, straightened cable to a lane of the target region, lower it and release it.

The target region (``SceneSpec.target_region``, an x-y rectangle) is cut into ``n_lanes``
parallel lanes along x; sorted cables lie side by side, one per lane, filled from the middle
lane outwards (:func:`lane_centres`).

- :func:`place` does it all: the pair rises to the carry height (the free ends off the table),
  is carried, goes down over the lane, is lowered and released.
- :func:`carry`: both TCPs move as one rigid body at their height, the pair's midpoint
  going straight to the lane centre while the pair turns about the vertical so the chord lies
  along the lane; the grippers' distance stays as it was, so a taut cable stays taut.
- :func:`lower`: the grasp's guarded descent, each arm stopping when its fingertips meet the
  table.
- :func:`release`, three tangent-aligned phases: open the jaws to the pre-grasp width with the
  fingertips held at their height (:func:`open_level`: the pads and an eagle-claw lip under the
  cable back off along the jaw normal, across the tangent, rather than rising along the
  linkage's arc and scooping the cable up); back off slowly along the approach axis until the
  fingertips are above the cable's top; then lift clear at the normal speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cablesort.control.motion import DualArm, MoveResult
from cablesort.errors import SpecError

__all__ = [
    "PlaceCfg",
    "lane_centres",
    "lane_width",
    "carry",
    "lower",
    "open_level",
    "release",
    "place",
    "fit_footprint",
]

SIDES = ("left", "right")


@dataclass(frozen=True)
class PlaceCfg:
    """Carry, lower and release settings (m, m/s).

    Attributes:
        n_lanes: Lanes the target region is cut into.
        carry_height: The TCPs rise to this height above the believed table before the carry,
            so the cable's free ends (up to about 0.28 m below the jaws on a 0.7 m cable) clear
            the table and the pile instead of trailing over them, m.
        carry_speed: Speed of the pair's midpoint (and of its ends while it turns), and of the
            rise and of the descent to ``approach_height``.
        approach_height: Over the lane the TCPs go down at the carry speed to this height above
            the believed table; the guarded descent (:func:`lower`) takes over from there, m.
        open_extra: Jaws open to the cable's diameter plus this: 12 mm clear of it on each
            side, twice the pre-grasp's, because a released cable may lie a few mm off the jaws'
            centre (with 6 mm an eagle-claw lip still caught the flank of a cable 2.5 mm off).
        backoff: Phase 2 withdraws the fingertips this far plus the cable's diameter.
        backoff_speed: Phase 2 speed.
        retreat: Phase 3 lifts this far.
        fit_footprint: Choose the chord's yaw and the pair's position along the lane so that the
            cable's observed shape, moved rigidly with the grasp pair, lies inside the target
            region as far as possible (:func:`fit_footprint`); off: chord along the lane, pair
            at the lane centre. Experimental (measured on development seeds only).
        fit_yaws_deg: Chord yaws tried, degrees from the lane direction (+x).
        fit_xs: Pair midpoint offsets along the lane tried, m from the region's centre.
    """

    n_lanes: int = 5
    carry_height: float = 0.30
    carry_speed: float = 0.08
    approach_height: float = 0.05
    open_extra: float = 0.024
    backoff: float = 0.005
    backoff_speed: float = 0.01
    retreat: float = 0.10
    fit_footprint: bool = False
    fit_yaws_deg: tuple[float, ...] = (-40.0, -30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0, 40.0)
    fit_xs: tuple[float, ...] = (-0.2, -0.1, 0.0, 0.1, 0.2)

    def validate(self) -> None:
        """Raise :class:`SpecError` naming the first impossible field."""
        if self.n_lanes < 1:
            raise SpecError("place.n_lanes", f"must be >= 1, got {self.n_lanes!r}")
        for k in ("carry_speed", "backoff_speed"):
            if not 0 < getattr(self, k) <= 0.2:
                raise SpecError(f"place.{k}", f"must be in (0, 0.2] m/s, got {getattr(self, k)!r}")


def lane_width(region: tuple[float, float, float, float], n_lanes: int) -> float:
    """Width (m, along y) of one lane of the target region."""
    return (region[3] - region[1]) / n_lanes


def lane_centres(region: tuple[float, float, float, float], n_lanes: int) -> np.ndarray:
    """(n_lanes, 2) lane centres (x, y), m, in filling order: the middle lane first, then
    outwards alternately, the side farther from the pile (larger y) first, so the first cables
    have the most room for their ends."""
    w = lane_width(region, n_lanes)
    ys = region[1] + w * (np.arange(n_lanes) + 0.5)
    mid = 0.5 * (region[1] + region[3])
    order = sorted(range(n_lanes), key=lambda i: (round(abs(ys[i] - mid), 9), -ys[i]))
    return np.c_[np.full(n_lanes, 0.5 * (region[0] + region[2])), ys[order]]


def fit_footprint(
    points: np.ndarray,
    grasp: np.ndarray,
    region: tuple[float, float, float, float],
    lane_y: float,
    cfg: PlaceCfg,
) -> tuple[np.ndarray, float, float]:
    """Where to put the pair so the cable's footprint stays in the region.

    The cable springs back towards its rest shape once released; the shape it had on the table
    (seen by the camera) stands in for it. That shape is moved rigidly with the grasp pair, the
    midpoint to ``(x, lane_y)`` and the chord turned to ``yaw``, for every ``x`` in
    ``cfg.fit_xs`` and ``yaw`` in ``cfg.fit_yaws_deg``; the pose keeping the largest share of it
    inside ``region`` wins (ties within 2 %: the smaller turn, then the nearer centre).

    Args:
        points: (N, 2) the target cable's observed points on the table (x, y), m.
        grasp: (2, 2) the left and right grasp points (x, y), m.
        region: Target region (x0, y0, x1, y1), m.
        lane_y: The lane's centre line, m.
        cfg: Settings.

    Returns:
        ``(centre (2,), yaw_rad, share inside)``.
    """
    mid0 = grasp.mean(axis=0)
    d0 = grasp[1] - grasp[0]
    rel = points - mid0
    x_mid = 0.5 * (region[0] + region[2])
    best_key: tuple[float, float, float] | None = None
    chosen = (np.array([x_mid, lane_y]), 0.0, 0.0)
    for yaw_deg in cfg.fit_yaws_deg:
        yaw = np.radians(yaw_deg)
        phi = yaw - np.arctan2(d0[1], d0[0])
        c, s = np.cos(phi), np.sin(phi)
        turned = rel @ np.array([[c, s], [-s, c]])
        for dx in cfg.fit_xs:
            centre = np.array([x_mid + dx, lane_y])
            p = turned + centre
            share = float(
                np.mean(
                    (p[:, 0] >= region[0])
                    & (p[:, 0] <= region[2])
                    & (p[:, 1] >= region[1])
                    & (p[:, 1] <= region[3])
                )
            )
            key = (round(share / 0.02), -abs(yaw_deg), -abs(dx))
            if best_key is None or key > best_key:
                best_key, chosen = key, (centre, float(yaw), share)
    return chosen


def carry(arms: DualArm, centre: np.ndarray, speed: float, yaw: float = 0.0) -> MoveResult:
    """Carry the pair rigidly: midpoint to ``centre`` (x, y; m) at its current height, chord
    turned onto ``yaw`` (rad from +x; |yaw| < 90°, so the left gripper keeps the smaller x).

    Returns:
        The move's outcome (never guarded); its ``time`` is the carry's duration, s.
    """
    start = {a: arms.ik.tcp(a) for a in SIDES}
    mid0 = 0.5 * (start["left"][0] + start["right"][0])
    chord = start["right"][0] - start["left"][0]
    theta = yaw - float(np.arctan2(chord[1], chord[0]))  # turn onto the yaw
    mid1 = np.array([centre[0], centre[1], mid0[2]])
    half = 0.5 * float(np.linalg.norm(chord[:2]))
    dur = max(
        float(np.linalg.norm(mid1 - mid0)) / speed,
        abs(theta) * half / speed,
        abs(theta) / arms.cfg.rot_speed,
    )
    n = max(1, int(np.ceil(dur / arms.cfg.control_dt)))
    t0 = arms.world.time
    for k in range(1, n + 1):
        f = k / n
        Rz = Rotation.from_rotvec([0.0, 0.0, f * theta]).as_matrix()
        step = {
            a: (mid0 + f * (mid1 - mid0) + Rz @ (start[a][0] - mid0), Rz @ start[a][1])
            for a in SIDES
        }
        arms.tick(step)
    final = {a: (mid1 + Rz @ (start[a][0] - mid0), Rz @ start[a][1]) for a in SIDES}
    arms.hold(0.3)
    err = max(float(np.linalg.norm(arms.tcp(a)[0] - final[a][0])) for a in SIDES)
    return MoveResult(False, arms.world.time - t0, err)


def lower(arms: DualArm, z_tip: dict[str, float]) -> dict[str, bool]:
    """Lower the held cable onto the table: the guarded descent of the grasp
    (:meth:`~cablesort.control.motion.DualArm.descend`, each arm stopping on its own wrist-force
    rise when its fingertips meet the table, then backing off 1 mm), to at most ``z_tip``
    (m, per arm: the fingertips' floor below the believed table). The cable hangs at the pads'
    pinch height, below their tips' reach, so it lies on the table when they stop.

    Returns:
        Per arm, whether its guard stopped it (False: it reached the floor).
    """
    return arms.descend(z_tip)


def open_level(arms: DualArm, opening: float, start: float) -> None:
    """Open both jaws to ``opening`` (m) with the fingertips kept at their height: the
    2F-85's tips rise along their arc as the jaws open (:func:`~cablesort.sim.gripper.tip_depth`),
    so the TCPs go down by as much, and the tips (and an eagle-claw lip under the cable) move
    out along the jaw normal instead of scooping the cable up.

    Args:
        arms: Both arms.
        opening: Final opening, m.
        start: The pads' distance now (the cable's diameter when holding one), m.
    """
    from cablesort.sim.gripper import ctrl_for_opening, tip_depth

    d = arms.world.data
    pose = {a: arms.ik.tcp(a) for a in SIDES}
    n = max(1, int(np.ceil(abs(opening - start) / arms.cfg.grip_speed / arms.cfg.control_dt)))
    for k in range(1, n + 1):
        o = start + (opening - start) * k / n
        drop = tip_depth(o) - tip_depth(start)  # > 0: the tips would go deeper
        for a in SIDES:
            d.ctrl[arms.grip_act[a]] = ctrl_for_opening(o)
        arms.tick({a: (pose[a][0] - np.array([0.0, 0.0, drop]), pose[a][1]) for a in SIDES})
    arms.hold(0.3)


def place(
    arms: DualArm,
    lane_xy: np.ndarray,
    table_z: float,
    floor: dict[str, float],
    radius: float,
    cfg: PlaceCfg,
    before_release: Callable[[], None] | None = None,
    yaw: float = 0.0,
) -> dict[str, bool]:
    """Rise, :func:`carry` to ``lane_xy``, go down, :func:`lower` onto the table, :func:`release`.

    Args:
        arms: Both arms holding the straightened cable.
        lane_xy: (2,) lane centre, m.
        table_z: The table height the controller believes in, m.
        floor: Per arm, the guarded descent's fingertip floor (m; below the believed table).
        radius: The cable radius the controller believes in, m.
        cfg: Settings.
        before_release: Called once the cable is down, before the jaws open.
        yaw: The chord's direction after the carry, rad from +x (:func:`fit_footprint`).

    Returns:
        Per arm, whether its guard stopped the lowering (it met the table).
    """
    up = {a: np.array([0.0, 0.0, table_z + cfg.carry_height - arms.ik.tcp(a)[0][2]]) for a in SIDES}
    arms.move(up, speed=cfg.carry_speed)
    carry(arms, lane_xy, cfg.carry_speed, yaw)
    down = {
        a: np.array([0.0, 0.0, table_z + cfg.approach_height - arms.ik.tcp(a)[0][2]]) for a in SIDES
    }
    arms.move(down, speed=cfg.carry_speed)
    touched = lower(arms, floor)
    if before_release is not None:
        before_release()
    release(arms, radius, cfg)
    return touched


def release(arms: DualArm, radius: float, cfg: PlaceCfg) -> None:
    """The three release phases (module docstring): open level, back off, lift.

    Args:
        arms: Both arms, holding the lowered cable.
        radius: The cable radius the controller believes in (its plan's estimate), m.
        cfg: Settings.
    """
    from cablesort.sim.gripper import STROKE

    open_level(arms, min(STROKE, 2 * radius + cfg.open_extra), 2 * radius)
    up = np.array([0.0, 0.0, 2 * radius + cfg.backoff])
    arms.move({a: up for a in SIDES}, speed=cfg.backoff_speed)
    arms.move({a: np.array([0.0, 0.0, cfg.retreat]) for a in SIDES})
