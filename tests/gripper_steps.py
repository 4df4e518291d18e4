"""A test helper: close a 2F-85 the way every gripper test does."""

from __future__ import annotations

import mujoco

from cablesort.sim.gripper import CTRL_MAX, ctrl_for_opening


def preclose_and_squeeze(
    m: mujoco.MjModel, d: mujoco.MjData, opening: float, pre: int, squeeze: int, act: int = 0
) -> None:
    """Bring the jaws to ``opening`` (m) for ``pre`` steps, then command full closure (the
    force limit squeezes) for ``squeeze`` steps; ``act`` is the gripper's actuator index."""
    d.ctrl[act] = ctrl_for_opening(opening)
    for _ in range(pre):
        mujoco.mj_step(m, d)
    d.ctrl[act] = CTRL_MAX
    for _ in range(squeeze):
        mujoco.mj_step(m, d)
