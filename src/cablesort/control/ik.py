"""Differential IK for both arms with mink, on a kinematic copy of the robot.

The copy (:func:`cablesort.sim.robot.robot_only_spec`) has exactly the arms' kinematics and the
table, but no cables, so the QP stays small. Each tick solves for joint velocities that track a
TCP frame target per arm under joint position and velocity limits and collision avoidance
(arm–arm, arm–table), integrates them, and returns joint position targets for the servos.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from cablesort.errors import CableSortError
from cablesort.sim.arm import LINK_BODIES
from cablesort.sim.robot import ARMS, RobotCfg, arm_joint_names, robot_only_spec

__all__ = ["IKCfg", "DualArmIK", "Unreachable"]


class Unreachable(CableSortError):
    """An IK target that the arm cannot reach within tolerance."""


@dataclass(frozen=True)
class IKCfg:
    """IK settings.

    Attributes:
        max_joint_speed: Joint velocity limit, rad/s.
        posture_cost: Weight of staying near the home posture (regularises redundancy).
        collision_margin: Minimum distance kept between arm geoms and the table/other arm, m.
        pos_tol: Position tolerance of a static solve, m.
        rot_tol: Orientation tolerance of a static solve, rad.
    """

    max_joint_speed: float = 1.5
    posture_cost: float = 1e-3
    collision_margin: float = 0.01
    pos_tol: float = 0.002
    rot_tol: float = np.deg2rad(1.0)


def tcp_rotation(tangent: np.ndarray, current: np.ndarray | None = None) -> np.ndarray:
    """Top-down gripper rotation whose jaws close across a horizontal cable tangent.

    Gripper z points down, the closing axis x is horizontal and perpendicular to the tangent,
    and of the two symmetric choices the one closer to ``current`` (3, 3) is returned.
    """
    t = np.array([tangent[0], tangent[1], 0.0])
    t /= np.linalg.norm(t) + 1e-12
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(t, z)  # horizontal, perpendicular to the tangent
    x /= np.linalg.norm(x)
    if current is not None and x @ current[:, 0] < 0:
        x = -x
    return np.stack([x, np.cross(z, x), z], axis=1)


class DualArmIK:
    """mink IK over both arms.

    Args:
        robot: The robot configuration (must match the simulated one).
        cfg: IK settings.
    """

    def __init__(self, robot: RobotCfg, cfg: IKCfg | None = None) -> None:
        self.cfg = cfg or IKCfg()
        self.model = robot_only_spec(robot).compile()
        self.configuration = mink.Configuration(self.model)
        q = self.configuration.q.copy()
        self.qadr = {
            arm: [int(self.model.joint(n).qposadr[0]) for n in arm_joint_names(arm)] for arm in ARMS
        }
        for arm in ARMS:
            q[self.qadr[arm]] = robot.home(arm)
        self.configuration.update(q)
        self.tasks = {
            arm: mink.FrameTask(
                f"{arm}_tcp", "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3
            )
            for arm in ARMS
        }
        self.posture = mink.PostureTask(self.model, cost=self.cfg.posture_cost)
        self.posture.set_target(q)
        m = self.model

        def collision_geoms(arm: str, bodies: tuple[str, ...] | None) -> list[int]:
            """Primitive (non-mesh) collision geoms of ``arm``, of the named bodies."""
            out = []
            for g in range(m.ngeom):
                body = m.body(m.geom_bodyid[g]).name
                if not body.startswith(f"{arm}_") or m.geom_contype[g] == 0:
                    continue
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                    continue
                if bodies is None or body[len(arm) + 1 :] in bodies:
                    out.append(g)
            return out

        # the two arms keep apart (links and pads); the links above the shoulder keep off the
        # table; the gripper may touch it (that is what the guarded descent is for)
        arm_geoms = {arm: collision_geoms(arm, None) for arm in ARMS}
        arm_links = {arm: collision_geoms(arm, LINK_BODIES[1:5]) for arm in ARMS}
        table = [self.model.geom("table").id]
        pairs = [(arm_geoms["left"], arm_geoms["right"])]
        pairs += [(arm_links[a], table) for a in ARMS]
        velocities = {n: self.cfg.max_joint_speed for a in ARMS for n in arm_joint_names(a)}
        self.limits = [
            mink.ConfigurationLimit(self.model),
            mink.VelocityLimit(self.model, velocities),
            mink.CollisionAvoidanceLimit(
                self.model,
                pairs,
                minimum_distance_from_collisions=self.cfg.collision_margin,
                collision_detection_distance=self.cfg.collision_margin + 0.05,
            ),
        ]
        arm_dofs = {int(self.model.joint(n).dofadr[0]) for a in ARMS for n in arm_joint_names(a)}
        # the grippers' linkage joints are not the IK's to move
        self.finger_dofs = [k for k in range(self.model.nv) if k not in arm_dofs]

    # --- state sync ----------------------------------------------------------------------
    def sync(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Copy the simulated arm joint angles into the IK configuration."""
        q = self.configuration.q.copy()
        for arm in ARMS:
            for adr, name in zip(self.qadr[arm], arm_joint_names(arm), strict=True):
                q[adr] = data.joint(name).qpos[0]
        self.configuration.update(q)

    def joints(self, arm: str) -> np.ndarray:
        """(6,) current IK joint angles of ``arm``, rad."""
        return self.configuration.q[self.qadr[arm]].copy()

    def tcp(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """Current IK TCP (position (3,), rotation (3, 3)) of ``arm``."""
        T = self.configuration.get_transform_frame_to_world(f"{arm}_tcp", "site")
        return T.translation().copy(), T.rotation().as_matrix().copy()

    # --- solving -----------------------------------------------------------------------------
    def step(self, targets: dict[str, tuple[np.ndarray, np.ndarray]], dt: float) -> None:
        """One differential-IK step of ``dt`` seconds towards TCP targets (pos, rot) per arm."""
        tasks = [self.posture]
        for arm, (p, R) in targets.items():
            self.tasks[arm].set_target(
                mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), p)
            )
            tasks.append(self.tasks[arm])
        v = mink.solve_ik(
            self.configuration, tasks, dt, solver="daqp", damping=1e-4, limits=self.limits
        )
        v[self.finger_dofs] = 0.0
        self.configuration.integrate_inplace(v, dt)

    def error(self, arm: str, p: np.ndarray, R: np.ndarray) -> tuple[float, float]:
        """(position error m, rotation error rad) of ``arm``'s TCP to a target."""
        pc, Rc = self.tcp(arm)
        dR = Rc.T @ R
        ang = float(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
        return float(np.linalg.norm(pc - p)), ang

    def solve(
        self,
        targets: dict[str, tuple[np.ndarray, np.ndarray]],
        dt: float = 0.02,
        max_iters: int = 400,
    ) -> None:
        """Iterate to convergence on static targets.

        Raises:
            Unreachable: a target stays farther than the tolerances, with the residual.
        """
        for _ in range(max_iters):
            self.step(targets, dt)
            errs = {a: self.error(a, *t) for a, t in targets.items()}
            if all(e[0] < self.cfg.pos_tol and e[1] < self.cfg.rot_tol for e in errs.values()):
                return
        bad = {
            a: e for a, e in errs.items() if e[0] >= self.cfg.pos_tol or e[1] >= self.cfg.rot_tol
        }
        msg = ", ".join(
            f"{a} arm: {1000 * e[0]:.1f} mm / {np.degrees(e[1]):.1f} deg off"
            for a, e in bad.items()
        )
        raise Unreachable(f"IK target unreachable ({msg})")
