"""The Menagerie 2F-85: its linkage's kinematics, the grip-force calibration (a load cell
between the pads) and the pull-out force of a pinched cable against Coulomb's 2 mu F."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.sim.gripper import (
    MOUNT_TO_TCP,
    STROKE,
    GripperCfg,
    attach_gripper,
    ctrl_for_opening,
    gripper_spec,
    jaw_table,
    opening_of,
    tip_depth,
)
from gripper_steps import preclose_and_squeeze

PINCH_Z = MOUNT_TO_TCP


def _gripper_down(spec: mujoco.MjSpec, z_tcp: float, cfg: GripperCfg) -> None:
    """Attach a fixed 2F-85 pointing down, its TCP at (0, 0, z_tcp); it closes along world x."""
    mount = spec.worldbody.add_frame(pos=[0, 0, z_tcp + PINCH_Z], quat=[0, 1, 0, 0])
    attach_gripper(spec, "g_", cfg, frame=mount)


def test_the_linkage_opens_85_mm_and_its_tips_move_on_an_arc():
    q, o, depth = jaw_table()
    assert abs(o[0] - STROKE) < 0.001 and o[-1] < 0.002  # 85 mm open, closed to ~0
    assert np.all(np.diff(o) < 0)
    # the fingertips go ~13 mm deeper from open to closed (the 2F-85's parallel-linkage arc)
    assert 0.010 < depth.max() - depth[0] < 0.016
    for target in (0.01, 0.03, 0.06):
        qd = ctrl_for_opening(target) / 255 * 0.8
        assert abs(opening_of(qd) - target) < 1e-4


def _load_cell(width: float, grip: float) -> float:
    """Normal force (N) on one face of a rigid block ``width`` (m) wide squeezed by the pads."""
    spec = mujoco.MjSpec.from_string(
        '<mujoco><option timestep="0.002" integrator="discrete" solver="Newton" '
        'cone="elliptic" impratio="1000" tolerance="1e-6"/></mujoco>'
    )  # the scene's solver options
    cell = spec.worldbody.add_body(name="cell", pos=[0, 0, 0.0])
    cell.add_geom(name="cell", type=mujoco.mjtGeom.mjGEOM_BOX, size=[width / 2, 0.02, 0.008])
    _gripper_down(spec, tip_depth(width) - 0.007, GripperCfg(grip_force=grip))  # at the tips
    m = spec.compile()
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    d.ctrl[0] = 255.0
    for _ in range(2000):
        mujoco.mj_step(m, d)
    gid, f, total = m.geom("cell").id, np.zeros(6), 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if gid in (c.geom[0], c.geom[1]) and c.pos[0] > 0:  # the +x face
            mujoco.mj_contactForce(m, d, i, f)
            total += f[0]
    return total


@pytest.mark.parametrize("width", [0.005, 0.010, 0.015])
@pytest.mark.parametrize("grip", [20.0, 40.0, 100.0, 235.0])
def test_grip_force_is_calibrated_to_the_2f85_range(width, grip):
    force = _load_cell(width, grip)
    assert abs(force - grip) < 0.1 * grip, f"{force:.1f} N at {grip} N commanded"


def _pull_out(mu: float, grip: float, rate: float) -> float:
    """Pull a straight 10 mm cable along its axis out of a closed gripper with a force rising at
    ``rate`` N/s; the force (N) at which the pinched point has slid 1 mm."""
    n, length, z = 13, 0.3, 0.2
    pts = " ".join(f"0 {-0.05 + length * i / (n - 1):.5f} {z}" for i in range(n))
    xml = f"""<mujoco><option timestep="0.002" integrator="discrete" solver="Newton"
      cone="elliptic" impratio="1000" tolerance="1e-6" gravity="0 0 0"/><worldbody>
      <flexcomp name="cable0" type="direct" dim="1" radius="0.005" mass="0.03" point="{pts}">
      <edge equality="true" solref="0.002 1"/><elasticity young="1e7" poisson="0.35"
      damping="0.002"/><contact condim="6" friction="{mu} 0.005 0.001" selfcollide="none"
      priority="2" solref="-300000 -1095"/></flexcomp></worldbody></mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    # a fingertip pinch, as on the table: the cable's axis one radius above the fingertips (the
    # 2F-85 is underactuated: a contact higher up the pads curls the fingers into a wrap)
    _gripper_down(spec, z + tip_depth(0.010) - 0.005, GripperCfg(grip_force=grip))
    m = spec.compile()
    m.opt.gravity[:] = 0.0  # (attach resets the host's gravity option)
    d = mujoco.MjData(m)
    preclose_and_squeeze(m, d, 0.02, 300, 500)
    end = m.body(f"cable0_{n - 1}").id
    k = int(np.argmin(np.abs(d.flexvert_xpos[:, 1])))  # the vertex between the pads
    y0, t0 = d.flexvert_xpos[k, 1], d.time
    while True:
        pull = rate * (d.time - t0)
        d.xfrc_applied[end, 1] = pull
        mujoco.mj_step(m, d)
        if d.flexvert_xpos[k, 1] - y0 > 0.001:
            return pull
        assert pull < 4 * mu * grip, "never slid"


@pytest.mark.parametrize("mu, grip", [(0.5, 40.0), (0.8, 40.0), (0.7, 20.0)])
def test_pull_out_force_is_coulombs_two_mu_f(mu, grip):
    """Both pads hold with mu * F each; the cable's own friction decides (its priority)."""
    force = _pull_out(mu, grip, rate=5.0)
    assert abs(force - 2 * mu * grip) < 0.2 * 2 * mu * grip, f"{force:.1f} N vs {2 * mu * grip}"


def test_gripper_config_is_validated():
    with pytest.raises(SpecError, match="^pad:"):
        GripperCfg(pad="suction").validate()
    with pytest.raises(SpecError, match="^grip_force:"):
        GripperCfg(grip_force=500).validate()
    with pytest.raises(SpecError, match="^lip_angle:"):
        GripperCfg(lip_angle=85).validate()


def test_only_the_eagle_claw_has_lips_and_both_keep_the_menagerie_linkage():
    flat = gripper_spec(GripperCfg(pad="flat")).compile()
    claw = gripper_spec(GripperCfg(pad="eagle_claw")).compile()
    names = lambda m: {m.geom(i).name for i in range(m.ngeom)}  # noqa: E731
    assert names(claw) - names(flat) == {"left_lip", "right_lip"}
    assert flat.njnt == claw.njnt == 8 and flat.neq == claw.neq == 3
    np.testing.assert_allclose(flat.body_mass, claw.body_mass)
