"""The dual-arm cell: two Menagerie UR5e arms, each with a Menagerie Robotiq 2F-85, left and
right of the table, built with ``MjSpec.attach`` (nothing of the models is rewritten by hand).

Names in the compiled model, per arm ``a`` in :data:`ARMS`: joints ``{a}_{j}_joint`` and position
actuators ``{a}_{j}`` for ``j`` in :data:`~cablesort.sim.arm.JOINT_NAMES`; the gripper's bodies,
joints and geoms ``{a}_2f85_*``; its actuator ``{a}_grip`` (ctrl 0-255, open..closed); sites
``{a}_tcp`` (the pinch point) and ``{a}_ft`` (the wrist sensor frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from cablesort.sim.arm import JOINT_NAMES, arm_spec
from cablesort.sim.gripper import STROKE, GripperCfg, attach_gripper, ctrl_for_opening

__all__ = [
    "ARMS",
    "RobotCfg",
    "add_robot",
    "robot_only_spec",
    "arm_joint_names",
    "gripper_prefix",
    "arm_actuator_names",
    "set_home",
]

ARMS = ("left", "right")


@dataclass(frozen=True)
class RobotCfg:
    """The dual-arm cell.

    Attributes:
        gripper: Gripper (pad, grip force).
        base_x: |x| of the two arm bases on the table top, m (left at -x, right at +x).
        home_left: Joint angles of the left arm's home pose (rad), out of the camera's view.
        home_right: The same for the right arm.
    """

    gripper: GripperCfg = field(default_factory=GripperCfg)
    base_x: float = 0.62
    home_left: tuple[float, ...] = (0.0, -2.2, 2.5, -1.87, -1.5708, 0.0)
    home_right: tuple[float, ...] = (0.0, -2.2, 2.5, -1.87, -1.5708, 0.0)

    def home(self, arm: str) -> tuple[float, ...]:
        """Home joint angles of ``arm``."""
        return self.home_left if arm == "left" else self.home_right


def arm_joint_names(arm: str) -> list[str]:
    """Joint names of one arm, base to wrist."""
    return [f"{arm}_{j}_joint" for j in JOINT_NAMES]


def arm_actuator_names(arm: str) -> list[str]:
    """Position actuator names of one arm, base to wrist."""
    return [f"{arm}_{j}" for j in JOINT_NAMES]


def gripper_prefix(arm: str) -> str:
    """Name prefix of ``arm``'s 2F-85 in the model."""
    return f"{arm}_2f85_"


def add_robot(spec: mujoco.MjSpec, cfg: RobotCfg | None = None) -> None:
    """Attach both arms with their grippers to a scene spec (bases on the table top at
    ``x = -/+ base_x``, each facing the table centre)."""
    cfg = cfg or RobotCfg()
    for arm, sx in (("left", -1.0), ("right", 1.0)):
        ur = arm_spec()
        # the scene's solver options govern; say so to attach
        ur.option.integrator = spec.option.integrator
        ur.option.cone, ur.option.impratio = spec.option.cone, spec.option.impratio
        attach_gripper(ur, "2f85_", cfg.gripper, site=ur.site("attachment_site"))
        # Menagerie's UR5e base faces -y (its base quat turns it by 180 deg); turn it to face
        # the table centre
        yaw = np.pi / 2 if sx < 0 else -np.pi / 2
        frame = spec.worldbody.add_frame(
            pos=[sx * cfg.base_x, 0.0, 0.0],
            quat=[float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))],
        )
        spec.attach(ur, frame=frame, prefix=f"{arm}_")
        spec.actuator(f"{arm}_2f85_fingers_actuator").name = f"{arm}_grip"
        pre = gripper_prefix(arm)
        spec.site(f"{pre}tcp").name = f"{arm}_tcp"
        spec.site(f"{pre}ft").name = f"{arm}_ft"


def robot_only_spec(cfg: RobotCfg | None = None) -> mujoco.MjSpec:
    """A model with the table and the two arms only: the kinematic model for IK."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.8, 0.6, 0.02], pos=[0, 0, -0.02]
    )
    add_robot(spec, cfg)
    return spec


def set_home(model: mujoco.MjModel, data: mujoco.MjData, cfg: RobotCfg) -> None:
    """Put both arms (joints and servo targets) in the home pose, grippers open."""
    for arm in ARMS:
        for j, a, q in zip(
            arm_joint_names(arm), arm_actuator_names(arm), cfg.home(arm), strict=True
        ):
            data.joint(j).qpos = q
            data.actuator(a).ctrl = q
        data.actuator(f"{arm}_grip").ctrl = ctrl_for_opening(STROKE)
    mujoco.mj_forward(model, data)
