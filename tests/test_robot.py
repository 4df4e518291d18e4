"""Robot: IK accuracy, wrist F/T against known loads, gripper hold, pads, home pose, Table I."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from cablesort.control.ft import FTCfg, WristFT
from cablesort.control.ik import DualArmIK, Unreachable, tcp_rotation
from cablesort.errors import SpecError
from cablesort.sim import World, sample_scene
from cablesort.sim.gripper import (
    MOUNT_TO_TCP,
    GripperCfg,
    attach_gripper,
    finger_geoms,
    tip_depth,
)
from cablesort.sim.robot import RobotCfg
from gripper_steps import preclose_and_squeeze


@pytest.fixture(scope="module")
def ik() -> DualArmIK:
    return DualArmIK(RobotCfg())


@pytest.mark.parametrize(
    "left, right",
    [
        (([-0.12, 0.05, 0.03], [0, 1, 0]), ([0.1, -0.04, 0.03], [1, 1, 0])),
        (([-0.3, -0.2, 0.15], [1, 0, 0]), ([0.25, 0.2, 0.08], [1, -1, 0])),
    ],
)
def test_ik_reaches_reachable_targets_within_2mm_and_1deg(ik, left, right):
    targets = {
        "left": (np.array(left[0], float), tcp_rotation(np.array(left[1], float))),
        "right": (np.array(right[0], float), tcp_rotation(np.array(right[1], float))),
    }
    ik.solve(targets)
    for arm, (p, R) in targets.items():
        dp, dr = ik.error(arm, p, R)
        assert dp < 0.002 and np.degrees(dr) < 1.0


def test_ik_says_clearly_when_a_target_is_unreachable(ik):
    far = {"left": (np.array([0.95, 0.0, 0.05]), tcp_rotation(np.array([0, 1.0, 0])))}
    with pytest.raises(Unreachable, match=r"unreachable \(left arm: \d+\.\d mm"):
        ik.solve(far, max_iters=150)


def test_tcp_rotation_points_down_with_jaws_across_the_cable():
    t = np.array([1.0, 2.0, 0.0]) / np.sqrt(5)
    R = tcp_rotation(t)
    np.testing.assert_allclose(R[:, 2], [0, 0, -1])
    assert abs(R[:, 0] @ t) < 1e-9  # closing axis perpendicular to the tangent
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


PINCH_Z = MOUNT_TO_TCP


def _hanging_cable(mass: float = 0.2, length: float = 0.3, pad: str = "flat"):
    """A fixed 2F-85 (pointing down) closed at its fingertips on the top of a hanging cable."""
    n = 13
    tip = 0.5 - PINCH_Z - tip_depth(0.008)  # fingertips at the closed opening, m
    top = tip + 0.004
    pts = " ".join(f"0 0 {top - length * i / (n - 1):.5f}" for i in range(n))
    xml = f"""<mujoco><option timestep="0.002" integrator="discrete" solver="Newton"
      cone="elliptic" impratio="1000" tolerance="1e-6"/><worldbody>
      <flexcomp name="cable0" type="direct" dim="1" radius="0.004" mass="{mass}" point="{pts}">
      <edge equality="true" solref="0.002 1"/><elasticity young="1e7" poisson="0.35"
      damping="0.002"/><contact condim="6" friction="0.7 0.005 0.001" selfcollide="none"
      priority="2" solref="-300000 -1095"/></flexcomp></worldbody></mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    mount = spec.worldbody.add_body(name="mount", pos=[0, 0, 0.5], quat=[0, 1, 0, 0])
    attach_gripper(spec, "t_2f85_", GripperCfg(pad=pad), frame=mount.add_frame())
    spec.site("t_2f85_ft").name = "t_ft"  # as the cell names them: {arm}_2f85_*, {arm}_ft
    m = spec.compile()
    d = mujoco.MjData(m)
    g = np.array([0.0, 0.0, -9.81])
    m.opt.gravity[:] = 0  # close on the cable before it starts to fall
    preclose_and_squeeze(m, d, 0.016, 200, 300)
    m.opt.gravity[:] = g
    for _ in range(800):
        mujoco.mj_step(m, d)
    return m, d


def test_wrist_ft_reads_a_hanging_mass_and_a_known_pull_within_5_percent():
    mass = 0.2
    m, d = _hanging_cable(mass)
    ft = WristFT(m, "t_", FTCfg(0.0, 0.0))
    g = 9.81
    w = ft.read(d)
    assert abs(w[2] - ft.mass * g - mass * g) < 0.05 * mass * g  # the cable alone, within 5 %
    d.xfrc_applied[m.body("cable0_12").id, 2] = -5.0  # a 5 N pull at the free end
    for _ in range(500):
        mujoco.mj_step(m, d)
    pull = ft.read(d)[2] - w[2]
    assert abs(pull - 5.0) < 0.25
    assert abs(ft.read(d)[0]) < 0.05 and abs(ft.read(d)[1]) < 0.05


def test_ft_noise_has_the_configured_level():
    m, d = _hanging_cable()
    ft = WristFT(m, "t_", FTCfg(0.1, 0.005), np.random.default_rng(1))
    reads = np.array([ft.read(d) for _ in range(400)])
    assert 0.08 < reads[:, :3].std(axis=0).mean() < 0.12
    assert 0.004 < reads[:, 3:].std(axis=0).mean() < 0.006


def test_gripper_picks_a_rigid_rod_off_the_table(pad="flat"):
    """A 2F-85 on a vertical slide closes at its fingertips on a 10 mm rod lying on a table and
    lifts it 5 cm: both pads squeeze it and it rises with the gripper. (The eagle-claw lips do
    not pass this: loaded at the fingertip, the underactuated follower tilts and the lips ride
    up over the rod; docs/physics.md.)"""
    spec = mujoco.MjSpec.from_string(
        '<mujoco><option timestep="0.002" integrator="discrete" solver="Newton" '
        'cone="elliptic" impratio="1000"/><worldbody/></mujoco>'
    )
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.2, 0.01], pos=[0, 0, -0.01], priority=2
    )
    z_mount = 0.001 + tip_depth(0.016) + PINCH_Z  # fingertips 1 mm above the table
    # a mount on a vertical slide joint with a position servo (a mocap body would teleport the
    # pads, and friction, which acts on velocities, would not drag the rod along)
    mount = spec.worldbody.add_body(name="mount", pos=[0, 0, z_mount], quat=[0, 1, 0, 0])
    mount.add_joint(name="lift", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, -1])
    mount.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], mass=1.0, contype=0, conaffinity=0
    )
    lift = spec.add_actuator(name="lift", target="lift", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    lift.set_to_position(kp=20000.0, kv=1000.0)
    attach_gripper(spec, "t_2f85_", GripperCfg(pad=pad), frame=mount.add_frame())
    rod = spec.worldbody.add_body(name="rod", pos=[0, 0, 0.005])
    rod.add_freejoint()
    rod.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.005, 0.08, 0],
        quat=[0.7071068, 0.7071068, 0, 0],  # along y, across the jaws (they close along x)
        mass=0.1,
        condim=6,
        friction=[0.7, 0.005, 0.001],
        priority=2,
        solref=[-300000.0, -1095.0],  # the cables' contact stiffness
    )
    m = spec.compile()
    m.opt.gravity[:] = [0.0, 0.0, -9.81]
    for b in range(m.nbody):
        m.body_gravcomp[b] = 0.0 if m.body(b).name == "rod" else 1.0
    d = mujoco.MjData(m)
    grip, up = m.actuator("t_2f85_fingers_actuator").id, m.actuator("lift").id
    preclose_and_squeeze(m, d, 0.016, 300, 400, act=grip)
    for k in range(600):  # lift 5 cm in 0.8 s
        d.ctrl[up] = 0.05 * min(1.0, k / 400)
        mujoco.mj_step(m, d)
    rod_geom = int(m.body("rod").geomadr[0])
    touching = set()
    for i in range(d.ncon):
        g1, g2 = (int(g) for g in d.contact[i].geom)
        if rod_geom in (g1, g2):
            other = m.geom(g2 if g1 == rod_geom else g1).name
            touching |= {f for f in "ab" if other in finger_geoms("t_2f85_", f)}
    assert touching == {"a", "b"}  # both fingers on the rod
    assert abs(d.body("rod").xpos[2] - (0.005 + 0.05)) < 0.005  # it rose with the gripper


def test_both_pads_compile_and_render_differently():
    from cablesort.sim.render_robot import render_pads

    flat, claw = render_pads("flat", (96, 96)), render_pads("eagle_claw", (96, 96))
    for views in (flat, claw):
        assert set(views) == {"side", "front", "under", "tip"}
        assert all(v.shape == (96, 96, 3) and v.std() > 5 for v in views.values())
    assert np.abs(flat["side"].astype(int) - claw["side"].astype(int)).sum() > 0


def test_home_pose_is_out_of_the_camera_view():
    w = World(sample_scene(3), robot=RobotCfg())
    seg = w._render("rgb", "seg")
    geoms = seg[..., 0][seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)]
    bodies = {w.model.body(w.model.geom_bodyid[g]).name for g in np.unique(geoms)}
    assert bodies <= {"world"}
    w.close()


def test_table1_trial_and_resume(tmp_path):
    from cablesort.bench.table1 import bench_table1, format_table1

    s = bench_table1(tmp_path, trials=1, seed_start=20, workers=1, progress=False)
    lines = (tmp_path / "table1.jsonl").read_text().splitlines()
    assert len(lines) == 2
    for line in lines:
        r = json.loads(line)
        assert r["seed"] == 20 and r["pad"] in ("flat", "eagle_claw")
        assert set(r) >= {"grasp", "lift", "move", "slip_disturb", "failure"}
        assert not r["lift"] or r["grasp"]  # stages are nested
    assert s["flat"]["n"] == 1 and "Table I" in format_table1(s)
    bench_table1(tmp_path, trials=1, seed_start=20, workers=1, progress=False)
    assert len((tmp_path / "table1.jsonl").read_text().splitlines()) == 2  # resumed, not rerun
    # the same scene without errors: its own file, no error drawn, a different execution
    s0 = bench_table1(tmp_path, 1, 20, 1, ("flat",), progress=False, errors="none")
    (exact,) = [
        json.loads(x) for x in (tmp_path / "table1.errors-none.jsonl").read_text().split("\n") if x
    ]
    (real,) = [json.loads(x) for x in lines if json.loads(x)["pad"] == "flat"]
    assert s0["errors"] == "none" and exact["errors"] == "none" and real["errors"] == "realistic"
    assert exact["error_draw"]["cam_pos_mm"] == [0.0, 0.0, 0.0]
    assert real["error_draw"]["cam_pos_mm"] != [0.0, 0.0, 0.0]
    assert all(exact["touched"].values())  # the descent found the pile or the table by force
    off_exact = max(exact["plan_axis_mm"].values())
    assert off_exact < 2.0  # exact calibration and true masks: the plan is on the axis
    assert max(real["plan_axis_mm"].values()) > off_exact + 0.5  # the errors moved it
    assert exact["exec_offset_mm"] != real["exec_offset_mm"]


def test_table1_from_pixels_plans_on_a_segmenters_masks(tmp_path):
    """``masks=MODEL``: the plan comes from a segmenter's masks of the rendered image, its own
    files; a missing checkpoint fails before any physics."""
    from cablesort.bench.table1 import bench_table1
    from cablesort.pipeline import true_cable

    seg = np.full((4, 6), -1, np.int32)
    seg[:, :2], seg[:, 2:5] = 0, 2
    assert true_cable(np.ones((4, 6), bool), seg, 3) == 2  # most of the mask shows cable 2
    assert true_cable(seg < 0, seg, 3) == -1  # only background
    with pytest.raises(SpecError, match="^--checkpoint: no such file"):
        bench_table1(tmp_path, 1, 20, 1, masks="fastseg", checkpoint=str(tmp_path / "x.pt"))
    assert not list(tmp_path.iterdir())
    s = bench_table1(tmp_path, 1, 20, 1, ("flat",), progress=False, masks="classical")
    (line,) = (tmp_path / "table1.classical.jsonl").read_text().splitlines()
    r = json.loads(line)
    assert r["masks"] == "classical" and r["pad"] == "flat" and "failure" in r
    assert s["masks"] == "classical" and s["flat"]["n"] == 1
    assert (tmp_path / "table1.classical.summary.json").is_file()
    assert not (tmp_path / "table1.jsonl").exists()  # the oracle's file is not touched
