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
from cablesort.sim.gripper import TCP_OFFSET, GripperCfg, add_gripper
from cablesort.sim.robot import RobotCfg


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


def _hanging_cable(mass: float = 0.2, length: float = 0.3, pad: str = "flat"):
    """A fixed gripper (pointing down) closed on the top of a hanging vertical cable."""
    n = 13
    top = 0.5 - TCP_OFFSET + 0.01
    pts = " ".join(f"0 0 {top - length * i / (n - 1):.5f}" for i in range(n))
    xml = f"""<mujoco><option timestep="0.002" integrator="discrete" solver="Newton"
      cone="elliptic" impratio="100" tolerance="1e-6"/><worldbody>
      <flexcomp name="cable0" type="direct" dim="1" radius="0.004" mass="{mass}" point="{pts}">
      <edge equality="true" solref="0.002 1"/><elasticity young="1e7" poisson="0.35"
      damping="0.002"/><contact condim="6" friction="0.7 0.005 0.001" selfcollide="none"
      solref="-300000 -1095"/></flexcomp></worldbody></mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    mount = spec.worldbody.add_body(name="mount", pos=[0, 0, 0.5], quat=[0, 1, 0, 0])
    add_gripper(spec, mount, "t_", GripperCfg(pad=pad))
    m = spec.compile()
    d = mujoco.MjData(m)
    g = m.opt.gravity.copy()
    m.opt.gravity[:] = 0  # close on the cable before it starts to fall
    for f in ("t_finger_a", "t_finger_b"):
        d.joint(f).qpos = 0.02
    for k in range(300):
        d.ctrl[m.actuator("t_grip").id] = max(0.0, 0.04 - k * 0.0004)
        mujoco.mj_step(m, d)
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
    expected = (ft.mass + mass) * g  # gripper + hanging cable, along the flange z (down)
    assert abs(w[2] - expected) < 0.05 * expected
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


@pytest.mark.parametrize("pad", ["flat", "eagle_claw"])
def test_gripper_closes_on_and_holds_a_rigid_rod(pad):
    spec = mujoco.MjSpec.from_string(
        '<mujoco><option timestep="0.002" integrator="discrete" solver="Newton" '
        'cone="elliptic" impratio="100"/><worldbody/></mujoco>'
    )
    mount = spec.worldbody.add_body(name="mount", pos=[0, 0, 0.5], quat=[0, 1, 0, 0])
    add_gripper(spec, mount, "t_", GripperCfg(pad=pad))
    rod = spec.worldbody.add_body(name="rod", pos=[0, 0, 0.5 - TCP_OFFSET])
    rod.add_freejoint()
    rod.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.005, 0.08, 0],
        quat=[0.7071068, 0.7071068, 0, 0],
        mass=0.1,
        condim=6,
        friction=[0.7, 0.005, 0.001],
    )
    m = spec.compile()
    d = mujoco.MjData(m)
    for f in ("t_finger_a", "t_finger_b"):
        d.joint(f).qpos = 0.02
    z0 = 0.5 - TCP_OFFSET
    g = m.opt.gravity.copy()
    m.opt.gravity[:] = 0
    for k in range(300):
        d.ctrl[m.actuator("t_grip").id] = max(0.0, 0.04 - k * 0.0004)
        mujoco.mj_step(m, d)
    m.opt.gravity[:] = g
    for _ in range(1000):
        mujoco.mj_step(m, d)
    opening = d.joint("t_finger_a").qpos[0] + d.joint("t_finger_b").qpos[0]
    assert 0.008 < opening < 0.0105  # closed on the 10 mm rod, not through it
    assert abs(d.body("rod").xpos[2] - z0) < 0.003  # held against gravity for 2 s


def test_gripper_config_is_validated():
    with pytest.raises(SpecError, match="^pad:"):
        GripperCfg(pad="suction").validate()
    with pytest.raises(SpecError, match="^grip_force:"):
        GripperCfg(grip_force=500).validate()


def test_both_pads_compile_and_render_differently():
    from cablesort.sim.render_robot import render_pads

    flat, claw = render_pads("flat", (96, 96)), render_pads("eagle_claw", (96, 96))
    for views in (flat, claw):
        assert set(views) == {"side", "front", "under"}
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
