"""How much a rod stretches under tension (MuJoCo's default edge impedance against ours, which
is inextensible), and how a hanging rod's sag compares with a catenary."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from cablesort.geometry import chord_sag
from cablesort.sim.cable import CableSpec, cable_mjcf
from cablesort.sim.scene import SimCfg


def _rod(pts: np.ndarray, young: float, edge_solimp, pins: str, gravity: bool) -> mujoco.MjModel:
    length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    cable = CableSpec(length, 0.008, young, 1500.0, 0.7, (1, 0, 0, 1), pts)
    mjcf = cable_mjcf(
        cable, "c", (0.005, 0.001), 0.002, (-300000.0, -1095.0), (0.002, 1.0), edge_solimp
    )
    mjcf = mjcf.replace("</flexcomp>", f'<pin id="{pins}"/></flexcomp>')
    g = "0 0 -9.81" if gravity else "0 0 0"
    return mujoco.MjModel.from_xml_string(
        '<mujoco><option timestep="0.002" integrator="discrete" solver="Newton" '
        f'gravity="{g}"/><worldbody>{mjcf}</worldbody></mujoco>'
    )


def _strain(edge_solimp=None, pull: float = 20.0, hang: bool = False) -> float:
    """A 0.5 m, 30 g rod of 21 vertices, its first vertex pinned, loaded at the other end with
    ``pull`` N (along its axis without gravity; or hanging straight down under gravity, the
    load a weight): its relative elongation after 1 s."""
    n, length = 21, 0.5
    if hang:
        pts = np.c_[np.zeros(n), np.zeros(n), 0.6 - np.linspace(0, length, n)]
    else:
        pts = np.c_[np.linspace(0, length, n), np.zeros(n), np.full(n, 0.1)]
    m = _rod(pts, 1e7, edge_solimp, "0", gravity=hang)
    d = mujoco.MjData(m)
    end = m.body(f"c_{n - 1}").id
    load = np.array([0, 0, -pull]) if hang else np.array([pull, 0, 0])
    for _ in range(500):
        d.xfrc_applied[end, :3] = load
        mujoco.mj_step(m, d)
    v = d.flexvert_xpos
    return float(np.linalg.norm(np.diff(v, axis=0), axis=1).sum() / length - 1)


def test_mujocos_default_edge_stretches_and_ours_does_not():
    assert _strain() > 0.05  # MuJoCo's default solimp: several % at 20 N
    assert _strain(edge_solimp=SimCfg.edge_solimp) < 0.005  # the bar: < 0.5 % at 20 N
    assert _strain(edge_solimp=SimCfg.edge_solimp, hang=True) < 0.005  # a 2 kg weight


def test_a_hanging_rod_sags_like_a_catenary():
    # a soft rod (negligible bending stiffness) of length 0.5 m, its ends pinned 0.45 m apart
    n, L, span = 21, 0.5, 0.45
    a = brentq(lambda a: 2 * a * np.sinh(span / (2 * a)) - L, 0.01, 10.0)
    x = np.linspace(-span / 2, span / 2, n)  # start on the catenary itself, re-spaced
    z = a * np.cosh(x / a)
    pts = np.c_[x, np.zeros(n), z]
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    t = np.linspace(0, s[-1], n)
    pts = np.c_[np.interp(t, s, x), np.zeros(n), np.interp(t, s, z)]
    pts[:, 2] += 0.4 - pts[:, 2].max()
    m = _rod(pts, 1e3, SimCfg.edge_solimp, f"0 {n - 1}", gravity=True)
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    v = d.flexvert_xpos.copy()
    total = float(np.linalg.norm(np.diff(v, axis=0), axis=1).sum())
    vert, perp = chord_sag(v, 0.0, total)
    true = a * (np.cosh(span / (2 * a)) - 1)  # 120 mm
    assert vert == pytest.approx(true, rel=0.03)
    assert perp == pytest.approx(vert, abs=1e-6)  # the chord is horizontal
