"""Perception-to-action errors: what the controller believes differs from the world.

A real cell never knows its camera, its table or its tool exactly. :class:`ErrorModel` holds the
standard deviations; :func:`draw_errors` samples one :class:`ErrorDraw` per trial from the scene
seed (so both pads, and every configuration, see the same errors on the same scene), and the
pipeline plans through :func:`believed_calibration` (the erroneous camera and table height) and
drives each arm with its TCP offset. The controller then finds the table or the cable by a
guarded descent on the wrist force, never at a known height.

Default magnitudes (preset ``realistic``), per axis, one standard deviation:

- camera position 2 mm and orientation 0.2°: an eye-to-hand extrinsic calibration with a
  checkerboard (hand-eye methods such as Tsai–Lenz or Park–Martin typically reach 1–3 mm and
  0.1–0.5° on industrial arms);
- focal length 0.3 % and principal point 1.5 px: Zhang's method with a reprojection error of a few
  tenths of a pixel leaves errors of this order at 640×480;
- table height 1.5 mm: a plane touched off or fitted from a depth image;
- TCP (hand-eye / tool offset) 1 mm: a taught tool centre point of a parallel gripper (the UR5e's
  own repeatability, ±0.03 mm, is far below it);
- wrist F/T noise 0.1 N / 0.005 N m: the Robotiq FT 300-S's stated force resolution
  (:mod:`cablesort.control.ft`).

Preset ``none`` sets every error, and the F/T noise, to zero (an ablation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cablesort.control.ft import FTCfg
from cablesort.errors import SpecError
from cablesort.grasp.calib import Calibration
from cablesort.sim.robot import ARMS

__all__ = ["ErrorModel", "ErrorDraw", "ERROR_PRESETS", "error_preset", "draw_errors"]


@dataclass(frozen=True)
class ErrorModel:
    """Standard deviations of the controller's errors (all zero-mean Gaussian, per axis).

    Attributes:
        cam_pos: Camera position, m.
        cam_rot: Camera orientation (rotation vector components), rad.
        focal: Relative focal-length error (fx and fy scaled by the same factor).
        principal: Principal point, px.
        table_z: Believed table height, m.
        tcp: Each arm's TCP offset (where the gripper really goes minus where it is told), m.
        ft_force: Wrist force noise, N.
        ft_torque: Wrist torque noise, N m.
    """

    cam_pos: float = 0.0
    cam_rot: float = 0.0
    focal: float = 0.0
    principal: float = 0.0
    table_z: float = 0.0
    tcp: float = 0.0
    ft_force: float = 0.0
    ft_torque: float = 0.0

    @property
    def ft(self) -> FTCfg:
        """The wrist sensor's noise."""
        return FTCfg(self.ft_force, self.ft_torque)


ERROR_PRESETS: dict[str, ErrorModel] = {
    "none": ErrorModel(),
    "realistic": ErrorModel(
        cam_pos=0.002,
        cam_rot=np.radians(0.2),
        focal=0.003,
        principal=1.5,
        table_z=0.0015,
        tcp=0.001,
        ft_force=0.1,
        ft_torque=0.005,
    ),
}


def error_preset(name: str) -> ErrorModel:
    """The named preset.

    Raises:
        SpecError: an unknown name (the valid ones are listed).
    """
    if name not in ERROR_PRESETS:
        raise SpecError("--errors", f"unknown preset {name!r}; one of {sorted(ERROR_PRESETS)}")
    return ERROR_PRESETS[name]


@dataclass(frozen=True)
class ErrorDraw:
    """One trial's errors (a sample of an :class:`ErrorModel`).

    Attributes:
        cam_pos: (3,) camera position error, m.
        cam_rot: (3,) camera rotation error (rotation vector in the camera frame), rad.
        focal_scale: Factor on fx and fy.
        principal: (2,) principal point error, px.
        table_z: Believed minus true table height, m.
        tcp: Per arm, (3,) TCP offset, m.
    """

    cam_pos: np.ndarray
    cam_rot: np.ndarray
    focal_scale: float
    principal: np.ndarray
    table_z: float
    tcp: dict[str, np.ndarray]

    def believed_calibration(self, K: np.ndarray, T_world_cam: np.ndarray, table_z: float):
        """The calibration the controller believes in, given the true one."""
        Kb = np.array(K, float)
        Kb[0, 0] *= self.focal_scale
        Kb[1, 1] *= self.focal_scale
        Kb[:2, 2] += self.principal
        Tb = np.array(T_world_cam, float)
        Tb[:3, :3] = Tb[:3, :3] @ Rotation.from_rotvec(self.cam_rot).as_matrix()
        Tb[:3, 3] += self.cam_pos
        return Calibration(Kb, Tb, table_z + self.table_z)

    def to_dict(self) -> dict:
        """JSON-ready, in mm, degrees and px (the trial row's ``error_draw``)."""
        r = lambda a, n=3: np.round(np.asarray(a, float), n).tolist()  # noqa: E731
        return {
            "cam_pos_mm": r(1000 * self.cam_pos),
            "cam_rot_deg": r(np.degrees(self.cam_rot), 4),
            "focal_scale": round(float(self.focal_scale), 6),
            "principal_px": r(self.principal),
            "table_z_mm": round(1000 * float(self.table_z), 3),
            "tcp_mm": {a: r(1000 * v) for a, v in self.tcp.items()},
        }


def draw_errors(model: ErrorModel, seed: int, arms: tuple[str, ...] = ARMS) -> ErrorDraw:
    """Sample one trial's errors from the scene seed (the same seed gives the same errors).

    Args:
        model: Standard deviations.
        seed: Scene seed.
        arms: Arm names that get a TCP offset.

    Returns:
        An :class:`ErrorDraw`.
    """
    rng = np.random.default_rng([int(seed), 0xE5])  # its own stream: scene draws stay as they are
    n = lambda s, k: rng.normal(0.0, s, k) if s > 0 else np.zeros(k)  # noqa: E731
    cam_pos, cam_rot = n(model.cam_pos, 3), n(model.cam_rot, 3)
    focal = 1.0 + float(n(model.focal, 1)[0])
    principal, table_z = n(model.principal, 2), float(n(model.table_z, 1)[0])
    tcp = {a: n(model.tcp, 3) for a in arms}
    return ErrorDraw(cam_pos, cam_rot, focal, principal, table_z, tcp)
