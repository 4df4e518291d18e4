"""Dual-arm motion on a simulated :class:`~cablesort.sim.World`: Cartesian moves through IK,
guarded moves, gripper commands, and the motion primitives built from them.

Nothing is teleported: every motion is a bounded-speed straight-line TCP trajectory, turned
into joint targets by differential IK at the control rate and tracked by the joint servos.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from cablesort.control.ft import FTCfg, WristFT
from cablesort.control.ik import DualArmIK, IKCfg, tcp_rotation
from cablesort.sim.gripper import STROKE, ctrl_for_opening, opening_of, tip_depth
from cablesort.sim.robot import ARMS, RobotCfg, arm_actuator_names, gripper_prefix
from cablesort.sim.world import World

__all__ = ["MotionCfg", "MoveResult", "DualArm"]

Pose = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class MotionCfg:
    """Motion settings.

    Attributes:
        control_dt: Control period, s.
        speed: Default TCP speed, m/s.
        descend_speed: Guarded-descent speed, m/s.
        rot_speed: Max TCP rotation speed, rad/s.
        grip_speed: Jaw opening/closing speed, m/s (2F-85: 0.02..0.15).
        contact_force: Guard threshold on the bias-compensated wrist force, N.
        touch_retract: After the guard fires the arm stops where it is and backs off this far
            (m), so the jaws close without dragging the pads over the table.
        settle_tol: TCP tracking tolerance to call a move finished, m.
    """

    control_dt: float = 0.01
    speed: float = 0.10
    descend_speed: float = 0.03
    rot_speed: float = 1.0
    grip_speed: float = 0.05
    contact_force: float = 2.0
    touch_retract: float = 0.001
    settle_tol: float = 0.003


@dataclass(frozen=True)
class MoveResult:
    """Outcome of a move: ``guarded`` is True if a guard stopped it early."""

    guarded: bool
    time: float
    tracking_error: float


class DualArm:
    """Both arms of a world that has a robot.

    Args:
        world: A :class:`World` built with ``robot=...``.
        robot: Its robot configuration.
        cfg: Motion settings.
        ik: IK settings.
        ft: Wrist sensor noise.
        seed: Seed of the sensor noise.
    """

    def __init__(
        self,
        world: World,
        robot: RobotCfg,
        cfg: MotionCfg | None = None,
        ik: IKCfg | None = None,
        ft: FTCfg | None = None,
        seed: int = 0,
    ) -> None:
        self.world = world
        self.robot = robot
        self.cfg = cfg or MotionCfg()
        self.ik = DualArmIK(robot, ik)
        self.ik.sync(world.model, world.data)
        rng = np.random.default_rng(seed)
        self.ft = {a: WristFT(world.model, f"{a}_", ft, rng) for a in ARMS}
        self.n_sub = max(1, int(round(self.cfg.control_dt / world.model.opt.timestep)))
        self.act = {a: [world.model.actuator(n).id for n in arm_actuator_names(a)] for a in ARMS}
        self.grip_act = {a: world.model.actuator(f"{a}_grip").id for a in ARMS}
        self.trace: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t, F_left, F_right)
        self.record = False
        self.on_tick: Callable[[World], None] | None = None  # e.g. a video recorder

    # --- reading the robot --------------------------------------------------------------
    def tcp(self, arm: str) -> Pose:
        """Simulated TCP (position (3,), rotation (3, 3))."""
        d = self.world.data
        s = d.site(f"{arm}_tcp")
        return s.xpos.copy(), s.xmat.reshape(3, 3).copy()

    def wrench(self, arm: str, noisy: bool = True) -> np.ndarray:
        """(6,) wrist F/T of ``arm`` in its sensor frame."""
        return self.ft[arm].read(self.world.data, noisy)

    def opening(self, arm: str) -> float:
        """Jaw opening (m) the driver joint's encoder reads: the pad faces' distance while the
        jaws move freely; on an object the underactuated linkage lets the driver run on while the
        pads stay put, so it then reads less than the pads' real distance."""
        q = self.world.data.joint(f"{gripper_prefix(arm)}right_driver_joint").qpos[0]
        return opening_of(float(q))

    # --- low level ------------------------------------------------------------------------
    def tick(self, targets: dict[str, Pose]) -> None:
        """One control period: IK towards ``targets`` (per arm, a TCP (position, rotation) set
        point; other arms keep their joint targets), the servos track, physics steps."""
        if targets:
            self.ik.step(targets, self.cfg.control_dt)
        d = self.world.data
        for a in ARMS:
            d.ctrl[self.act[a]] = self.ik.joints(a)
        self.world.step(self.n_sub)
        if self.record:
            self.trace.append((self.world.time, self.wrench("left"), self.wrench("right")))
        if self.on_tick is not None:
            self.on_tick(self.world)

    def hold(self, duration: float) -> None:
        """Keep the current joint targets for ``duration`` seconds."""
        for _ in range(max(1, int(round(duration / self.cfg.control_dt)))):
            self.tick({})

    def move_to(
        self,
        targets: dict[str, Pose],
        speed: float | None = None,
        guard: Callable[[], bool] | None = None,
        settle: float = 0.6,
    ) -> MoveResult:
        """Straight-line TCP move of the given arms to ``targets`` at bounded speed.

        Args:
            targets: Per arm, the TCP (position, rotation) goal; other arms hold.
            speed: TCP speed, m/s.
            guard: Called every control tick; True stops the move where it is.
            settle: Max time to wait after the trajectory for the servos to catch up, s.
        """
        speed = speed or self.cfg.speed
        start = {a: self.ik.tcp(a) for a in targets}
        dur = 0.0
        for a, (p, R) in targets.items():
            p0, R0 = start[a]
            ang = Rotation.from_matrix(R0.T @ R).magnitude()
            dur = max(dur, np.linalg.norm(p - p0) / speed, ang / self.cfg.rot_speed)
        n = max(1, int(np.ceil(dur / self.cfg.control_dt)))
        slerps = {
            a: Slerp([0, 1], Rotation.from_matrix([start[a][1], R]))
            for a, (_, R) in targets.items()
        }
        t0 = self.world.time
        for k in range(1, n + 1):
            f = k / n
            step = {
                a: ((1 - f) * start[a][0] + f * p, slerps[a](f).as_matrix())
                for a, (p, _) in targets.items()
            }
            self.tick(step)
            if guard is not None and guard():
                return MoveResult(True, self.world.time - t0, self._err(targets))
        for _ in range(int(settle / self.cfg.control_dt)):
            if self._err(targets) < self.cfg.settle_tol:
                break
            self.tick(targets)
            if guard is not None and guard():
                return MoveResult(True, self.world.time - t0, self._err(targets))
        return MoveResult(False, self.world.time - t0, self._err(targets))

    def _err(self, targets: dict[str, Pose]) -> float:
        return max(float(np.linalg.norm(self.tcp(a)[0] - p)) for a, (p, _) in targets.items())

    def grip(self, openings: dict[str, float], timeout: float = 2.0) -> None:
        """Move the jaws to the given openings (m) at the grip speed and wait until they stop."""
        d = self.world.data
        start = {a: self.opening(a) for a in openings}
        dist = max(abs(o - start[a]) for a, o in openings.items())
        n = max(1, int(np.ceil(dist / self.cfg.grip_speed / self.cfg.control_dt)))
        for k in range(1, n + 1):
            for a, o in openings.items():
                d.ctrl[self.grip_act[a]] = ctrl_for_opening(start[a] + (o - start[a]) * k / n)
            self.tick({})
        prev = {a: self.opening(a) for a in openings}
        for _ in range(int(timeout / self.cfg.control_dt)):
            self.tick({})
            now = {a: self.opening(a) for a in openings}
            if all(abs(now[a] - prev[a]) < 1e-5 for a in openings):
                break
            prev = now

    # --- primitives ----------------------------------------------------------------------------
    def approach(
        self,
        points: dict[str, np.ndarray],
        tangents: dict[str, np.ndarray],
        height: float = 0.08,
        opening: float = STROKE,
    ) -> MoveResult:
        """TCPs to ``height`` above each point, jaws pre-opened to ``opening`` (m) and across
        the cable tangent (a narrow pre-grasp keeps the fingers off neighbouring cables)."""
        self.grip({a: min(opening, STROKE) for a in points})
        tg = {
            a: (
                np.asarray(p, float) + np.array([0, 0, height]),
                tcp_rotation(tangents[a], self.ik.tcp(a)[1]),
            )
            for a, p in points.items()
        }
        # first above at a safe height, then down to the approach height
        high = {a: (np.array([p[0], p[1], max(p[2], 0.2)]), R) for a, (p, R) in tg.items()}
        self.move_to(high)
        return self.move_to(tg)

    def descend(self, z_tip: dict[str, float], settle: float = 0.3) -> dict[str, bool]:
        """Guarded descent, each arm on its own: its TCP goes straight down at the descend speed
        until its fingertips reach ``z_tip`` (m) or its own wrist force (bias-compensated: the
        bias is the mean of 10 readings before the move) changes by more than the guard
        threshold, i.e. it touched the pile or the table; an arm that stopped holds there while
        the other goes on.

        Returns:
            Per arm, whether its guard stopped it.
        """
        bias = {a: np.mean([self.wrench(a)[:3] for _ in range(10)], axis=0) for a in z_tip}
        start = {a: self.ik.tcp(a) for a in z_tip}
        # the fingertips are tip_depth(opening) beyond the TCP (the 2F-85 linkage's arc)
        goal = {
            a: np.array([*start[a][0][:2], z + tip_depth(self.opening(a))])
            for a, z in z_tip.items()
        }
        dist = max(float(np.linalg.norm(goal[a] - start[a][0])) for a in z_tip)
        n = max(1, int(np.ceil(dist / self.cfg.descend_speed / self.cfg.control_dt)))
        cmd = {a: start[a][0].copy() for a in z_tip}
        touched = dict.fromkeys(z_tip, False)
        for k in range(1, n + 1):
            for a in z_tip:
                if not touched[a]:
                    cmd[a] = start[a][0] + (goal[a] - start[a][0]) * k / n
            self.tick({a: (cmd[a], start[a][1]) for a in z_tip})
            for a in z_tip:
                force = np.linalg.norm(self.wrench(a)[:3] - bias[a])
                if not touched[a] and force > self.cfg.contact_force:
                    # stop at the height the arm is at (its encoders), backed off so the jaws
                    # close freely; horizontally it keeps the commanded line
                    touched[a] = True
                    z = self.tcp(a)[0][2] + self.cfg.touch_retract
                    cmd[a] = np.array([*start[a][0][:2], z])
            if all(touched.values()):
                break
        for _ in range(max(1, int(round(settle / self.cfg.control_dt)))):
            self.tick({a: (cmd[a], start[a][1]) for a in z_tip})
        return touched

    def close(self, arms: tuple[str, ...] = ARMS) -> None:
        """Close the jaws (the servo squeezes with the grip-force limit)."""
        self.grip({a: 0.0 for a in arms})

    def open(self, arms: tuple[str, ...] = ARMS) -> None:
        """Open the jaws fully."""
        self.grip({a: STROKE for a in arms})

    def move(self, delta: dict[str, np.ndarray], speed: float | None = None) -> MoveResult:
        """The ``move(dx)`` primitive: TCPs by ``delta`` (m, world frame), orientation kept."""
        tg = {}
        for a, dv in delta.items():
            p, R = self.ik.tcp(a)
            tg[a] = (p + np.asarray(dv, float), R)
        return self.move_to(tg, speed=speed)

    def lift(self, h: float, arms: tuple[str, ...] = ARMS) -> MoveResult:
        """Raise the TCPs by ``h`` metres."""
        return self.move({a: np.array([0, 0, h]) for a in arms})

    def home(self) -> MoveResult:
        """Back to the home pose via a safe height."""
        self.move({a: np.array([0, 0, max(0.0, 0.25 - self.ik.tcp(a)[0][2])]) for a in ARMS})
        q_home = {a: np.array(self.robot.home(a)) for a in ARMS}
        d = self.world.data
        start = {a: self.ik.joints(a) for a in ARMS}
        n = int(2.0 / self.cfg.control_dt)
        for k in range(1, n + 1):
            for a in ARMS:
                q = start[a] + (q_home[a] - start[a]) * k / n
                d.ctrl[self.act[a]] = q
            self.world.step(self.n_sub)
            if self.on_tick is not None:
                self.on_tick(self.world)
        mujoco.mj_forward(self.world.model, d)
        self.ik.sync(self.world.model, d)
        return MoveResult(False, 2.0, 0.0)
