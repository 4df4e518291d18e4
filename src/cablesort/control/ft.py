"""Wrist force/torque at the flange, from the contact forces on the gripper.

A MuJoCo ``<force>``/``<torque>`` site sensor on the gripper does not see contacts with flex
(cable) elements, so the reading is assembled from what does: every contact on a gripper geom
(``mj_contactForce``, rigid and flex alike) plus the gripper's own weight, expressed in the
flange frame, as a strain-gauge sensor between flange and gripper would measure it (quasi-static:
the gripper's own inertial forces are neglected; the arm moves at <= 0.1 m/s).

Noise defaults to a standard deviation of 0.1 N per force axis, the force resolution Robotiq
states for the FT 300-S wrist sensor (300 N / 30 N m range, 100 Hz output; Robotiq FT 300
instruction manual), and 0.005 N m per torque axis, an assumption at the same fraction of the
torque range. The sensor is read at the 100 Hz control rate. Set both to 0 for an ideal sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["FTCfg", "WristFT"]


@dataclass(frozen=True)
class FTCfg:
    """Sensor noise (standard deviations).

    Attributes:
        force_noise: N.
        torque_noise: N m.
    """

    force_noise: float = 0.1
    torque_noise: float = 0.005


class WristFT:
    """Wrist wrench of one arm.

    Args:
        model: The model.
        prefix: Arm prefix (``left_``/``right_``); the sensor carries the arm's 2F-85 (body
            ``{prefix}2f85_base_mount`` and its subtree) and reads in site ``{prefix}ft``.
        cfg: Noise.
        rng: Noise generator.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        prefix: str,
        cfg: FTCfg | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.model = model
        self.cfg = cfg or FTCfg()
        self.rng = rng or np.random.default_rng(0)
        root = model.body(f"{prefix}2f85_base_mount").id
        bodies = [b for b in range(model.nbody) if self._in_subtree(b, root)]
        self.geoms = np.zeros(model.ngeom, bool)
        for b in bodies:
            self.geoms[model.body_geomadr[b] : model.body_geomadr[b] + model.body_geomnum[b]] = True
        self.mass = float(sum(model.body_mass[b] for b in bodies))
        self.site = model.site(f"{prefix}ft").id

    def _in_subtree(self, b: int, root: int) -> bool:
        while b > 0:
            if b == root:
                return True
            b = int(self.model.body_parentid[b])
        return False

    def contact_wrench_world(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Sum of contact forces on the gripper (world frame) and their moment about the
        sensor origin: (force (3,), torque (3,))."""
        f_tot, t_tot = np.zeros(3), np.zeros(3)
        origin = data.site_xpos[self.site]
        buf = np.zeros(6)
        for i in range(data.ncon):
            c = data.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            on1 = g1 >= 0 and self.geoms[g1]
            on2 = g2 >= 0 and self.geoms[g2]
            if on1 == on2:  # not touching the gripper, or gripper-gripper (internal)
                continue
            mujoco.mj_contactForce(self.model, data, i, buf)
            frame = c.frame.reshape(3, 3)
            f = frame.T @ buf[:3]  # force on the second side, world frame
            if on1:
                f = -f
            f_tot += f
            t_tot += np.cross(c.pos - origin, f)
        return f_tot, t_tot

    def read(self, data: mujoco.MjData, noisy: bool = True) -> np.ndarray:
        """(6,) [Fx, Fy, Fz, Tx, Ty, Tz] the gripper loads the flange with, in the sensor frame
        (N, N m)."""
        f, t = self.contact_wrench_world(data)
        f = f + self.mass * self.model.opt.gravity
        R = data.site_xmat[self.site].reshape(3, 3)
        w = np.r_[R.T @ f, R.T @ t]
        if noisy and (self.cfg.force_noise or self.cfg.torque_noise):
            w[:3] += self.rng.normal(0, self.cfg.force_noise, 3)
            w[3:] += self.rng.normal(0, self.cfg.torque_noise, 3)
        return w
