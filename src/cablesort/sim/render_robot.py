"""Pictures of the gripper pads on the real 2F-85 (the paper's Fig. 2)."""

from __future__ import annotations

import mujoco
import numpy as np

from cablesort.sim.gripper import (
    MOUNT_TO_TCP,
    GripperCfg,
    attach_gripper,
    ctrl_for_opening,
    tip_depth,
)

__all__ = ["render_pads"]


def render_pads(
    pad: str, size: tuple[int, int] = (480, 480), opening: float = 0.016
) -> dict[str, np.ndarray]:
    """Render the 2F-85 with the given pad, pointing down, jaws at ``opening`` (m) around a
    10 mm cable on the table: side (along the jaw), front (across it), an under-view and a
    close-up of the fingertips.

    Returns:
        Per view name, an (H, W, 3) uint8 image.
    """
    from cablesort.sim.world import _ensure_headless_gl

    _ensure_headless_gl()
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.visual.global_.offwidth, spec.visual.global_.offheight = size[1], size[0]
    spec.worldbody.add_light(pos=[0.3, -0.3, 0.6], dir=[-0.4, 0.4, -1.0])
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.2, 0.2, 0.01], rgba=[0.8, 0.8, 0.78, 1]
    )
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.005, 0.06, 0],
        pos=[0, 0, 0.005],
        quat=[0.7071068, 0.7071068, 0, 0],
        rgba=[0.9, 0.3, 0.1, 1],
        contype=0,
        conaffinity=0,
        group=1,
    )
    # gripper pointing down, its fingertips 1 mm above the table at this opening
    z = 0.001 + tip_depth(opening) + MOUNT_TO_TCP
    mount = spec.worldbody.add_frame(pos=[0, 0, z], quat=[0, 1, 0, 0])
    attach_gripper(spec, "g_", GripperCfg(pad=pad), frame=mount)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.ctrl[0] = ctrl_for_opening(opening)
    for _ in range(500):
        mujoco.mj_step(m, d)
    out = {}
    with mujoco.Renderer(m, *size) as r:
        for view, (az, el, dist, z) in {
            "side": (90.0, -5.0, 0.2, 0.025),
            "front": (0.0, -5.0, 0.2, 0.025),
            "under": (60.0, 12.0, 0.2, 0.025),
            "tip": (90.0, 0.0, 0.05, 0.008),  # the fingertips close up, without the cable
        }.items():
            cam = mujoco.MjvCamera()
            cam.lookat[:] = [0, 0, z]
            cam.distance, cam.azimuth, cam.elevation = dist, az, el
            opt = mujoco.MjvOption()
            opt.geomgroup[1] = view != "tip"
            r.update_scene(d, cam, opt)
            out[view] = r.render().copy()
    return out
