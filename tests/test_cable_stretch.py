"""How much a rod stretches under tension: today's edge equality, and the inextensible setting
the straightening work will switch to (``SimCfg.edge_solimp``)."""

from __future__ import annotations

import mujoco
import numpy as np

from cablesort.sim.cable import CableSpec, cable_mjcf


def _strain(edge_solimp=None, pull: float = 20.0) -> float:
    """A 0.5 m, 30 g rod of 21 vertices, its first vertex pinned, pulled at the other end with
    ``pull`` N along its axis (no gravity): its relative elongation after 1 s."""
    n, length = 21, 0.5
    pts = np.c_[np.linspace(0, length, n), np.zeros(n), np.full(n, 0.1)]
    cable = CableSpec(length, 0.008, 1e7, 1500.0, 0.7, (1, 0, 0, 1), pts)
    mjcf = cable_mjcf(
        cable, "c", (0.005, 0.001), 0.002, (-300000.0, -1095.0), (0.002, 1.0), edge_solimp
    )
    mjcf = mjcf.replace("</flexcomp>", '<pin id="0"/></flexcomp>')
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><option timestep="0.002" integrator="discrete" solver="Newton" '
        f'gravity="0 0 0"/><worldbody>{mjcf}</worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    end = m.body(f"c_{n - 1}").id
    for _ in range(500):
        d.xfrc_applied[end, 0] = pull
        mujoco.mj_step(m, d)
    v = d.flexvert_xpos
    return float(np.linalg.norm(np.diff(v, axis=0), axis=1).sum() / length - 1)


def test_todays_rod_stretches_and_the_stiff_edge_setting_does_not():
    assert _strain() > 0.05  # the known limit (docs/physics.md): several % at 20 N
    assert _strain(edge_solimp=(0.9999, 0.99999, 0.001)) < 0.005  # the bar: < 0.5 %
