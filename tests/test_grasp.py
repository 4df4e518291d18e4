"""Grasp planning: calibration, target choice, the pair rules, and the plan command."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cablesort.cli import main
from cablesort.grasp import Calibration, GraspCfg, plan_grasp
from cablesort.sim import CameraSpec, look_at
from cablesort.structure import analyze

H, W = 480, 640


@pytest.fixture()
def calib() -> Calibration:
    eye = np.array([0.0, 0.0, 0.6])
    cam = CameraSpec(width=W, height=H, fovy=50, pos=eye, R=look_at(eye, np.zeros(3), 0.0))
    return Calibration(cam.K, cam.T_world_cam, 0.0)


def px_per_m(calib: Calibration) -> float:
    return 1.0 / float(calib.metres_per_px(np.array([[W / 2, H / 2]]))[0])


def test_lift_inverts_projection():
    eye = np.array([0.05, -0.1, 0.7])
    cam = CameraSpec(pos=eye, R=look_at(eye, np.array([0.02, 0.01, 0]), 0.2))
    cal = Calibration(cam.K, cam.T_world_cam, 0.0)
    pts = np.array([[0.1, 0.05, 0.004], [-0.2, 0.1, 0.004]])
    uv, _ = cam.project(pts)
    np.testing.assert_allclose(cal.lift(uv, 0.004), pts, atol=1e-9)


def test_single_long_cable_gets_a_valid_pair(calib):
    k = px_per_m(calib)
    x0, x1 = int(W / 2 - 0.2 * k), int(W / 2 + 0.2 * k)  # a 40 cm straight cable
    m = np.zeros((H, W), np.uint8)
    cv2.line(m, (x0, H // 2), (x1, H // 2), 1, 9)
    st = analyze(np.full((H, W, 3), 120, np.uint8), [m.astype(bool)])
    cfg = GraspCfg()
    plan = plan_grasp(st, calib, cfg)
    assert plan.ok and plan.target == 0 and plan.target_reason == "uncovered"
    assert cfg.d_min <= plan.separation <= cfg.d_max
    ends = np.array([[-0.2, 0.0], [0.2, 0.0]])
    for p in plan.xyz:
        assert np.min(np.linalg.norm(ends - p[:2], axis=1)) >= cfg.end_margin - 0.003
        assert abs(p[2] - plan.radius) < 1e-9  # on the cable axis above the table plane
    assert np.all(np.abs(plan.tangent[:, 0]) > 0.99)  # tangents along the cable
    width_px = m[:, W // 2].sum()
    mpp = calib.metres_per_px(np.array([[W / 2, H / 2]]))[0]
    assert abs(plan.radius - 0.5 * width_px * mpp) < 0.15 * plan.radius


def test_short_cable_is_refused_with_a_reason(calib):
    k = px_per_m(calib)
    m = np.zeros((H, W), np.uint8)
    cv2.line(m, (W // 2 - int(0.05 * k), H // 2), (W // 2 + int(0.05 * k), H // 2), 1, 9)
    plan = plan_grasp(analyze(np.zeros((H, W, 3), np.uint8), [m.astype(bool)]), calib)
    assert not plan.ok and plan.reason == "segment_too_short"
    assert plan_grasp(analyze(np.zeros((H, W, 3), np.uint8), []), calib).reason == "no_instances"


def test_covered_cable_is_not_chosen_and_grasps_avoid_crossings(calib):
    k = px_per_m(calib)
    img = np.full((H, W, 3), 90, np.uint8)
    y, xa, xb = H // 2, int(W / 2 - 0.22 * k), int(W / 2 + 0.22 * k)
    # long blue cable under a red one crossing it at the middle
    cv2.line(img, (xa, y), (xb, y), (40, 60, 220), 9)
    cv2.line(img, (W // 2, y - int(0.15 * k)), (W // 2, y + int(0.15 * k)), (220, 40, 40), 9)
    blue = np.zeros((H, W), np.uint8)
    cv2.line(blue, (xa, y), (xb, y), 1, 9)
    red = np.zeros((H, W), np.uint8)
    cv2.line(red, (W // 2, y - int(0.15 * k)), (W // 2, y + int(0.15 * k)), 1, 9)
    blue = blue.astype(bool) & ~red.astype(bool)
    st = analyze(img, [blue, red.astype(bool)])
    plan = plan_grasp(st, calib, GraspCfg(d_min=0.1))
    assert plan.ok and plan.target == 1  # the red one: nothing lies on it
    site = calib.lift(st.sites[0].uv[None], plan.radius)[0]
    for p in plan.xyz:
        assert np.linalg.norm(p[:2] - site[:2]) >= GraspCfg().crossing_margin


def test_two_cables_in_one_mask_are_not_grasped_across_their_junction(calib):
    """A segmenter's merge: two crossing cables as one instance. The pair stays on one side of
    the skeleton junction, on one cable, and a crossing margin away from it."""
    k = px_per_m(calib)
    y, xa, xb = H // 2, int(W / 2 - 0.22 * k), int(W / 2 + 0.22 * k)
    m = np.zeros((H, W), np.uint8)
    cv2.line(m, (xa, y), (xb, y), 1, 9)
    cv2.line(m, (W // 2, y - int(0.2 * k)), (W // 2, y + int(0.2 * k)), 1, 9)
    st = analyze(np.full((H, W, 3), 120, np.uint8), [m.astype(bool)])
    (j,) = st.graphs[0].junctions
    assert np.linalg.norm(j - (W / 2, y)) < 4
    cfg = GraspCfg()
    plan = plan_grasp(st, calib, cfg)
    assert plan.ok and cfg.d_min <= plan.separation <= cfg.d_max
    centre = calib.lift(j[None], plan.radius)[0]
    rel = plan.xyz[:, :2] - centre[:2]
    on_x = np.all(np.abs(rel[:, 1]) < 0.005)  # both on the horizontal cable, or both on the
    on_y = np.all(np.abs(rel[:, 0]) < 0.005)  # vertical one
    assert on_x or on_y
    along = rel[:, 0] if on_x else rel[:, 1]
    assert along[0] * along[1] > 0  # same side of the junction
    assert np.all(np.abs(along) >= cfg.crossing_margin - 0.002)


def test_least_covered_when_every_cable_is_under_another(calib):
    k = px_per_m(calib)
    img = np.full((H, W, 3), 90, np.uint8)
    y = H // 2
    a = np.zeros((H, W), np.uint8)
    cv2.line(a, (int(W / 2 - 0.25 * k), y), (int(W / 2 + 0.25 * k), y), 1, 9)
    b = np.zeros((H, W), np.uint8)  # a U crossing a twice
    xs = (int(W / 2 - 0.12 * k), int(W / 2 + 0.12 * k))
    top = y - int(0.1 * k)
    cv2.line(b, (xs[0], top), (xs[0], y + int(0.1 * k)), 1, 9)
    cv2.line(b, (xs[1], top), (xs[1], y + int(0.1 * k)), 1, 9)
    cv2.line(b, (xs[0], top), (xs[1], top), 1, 9)
    a, b = a.astype(bool), b.astype(bool)
    left = np.zeros_like(a)
    left[:, : W // 2] = True
    a_vis = a & ~(b & left)  # b over a on the left
    b_vis = b & ~(a & ~left)  # a over b on the right
    img[a_vis] = (200, 50, 50)
    img[b_vis] = (50, 200, 50)
    st = analyze(img, [a_vis, b_vis])
    assert sorted(g.n_covering for g in st.graphs) == [1, 1]
    plan = plan_grasp(st, calib, GraspCfg(d_min=0.08))
    assert plan.target_reason == "least_covered" or not plan.ok


def test_plan_command_writes_plan_and_overlay(tmp_path, samples):
    from cablesort.dataset.writer import write_dataset

    write_dataset(tmp_path / "ds", [3], progress=False)
    img = tmp_path / "ds" / "images" / "3.png"
    rc = main(
        [
            "plan",
            str(img),
            "--gt",
            str(tmp_path / "ds" / "annotations.json"),
            "--out",
            str(tmp_path / "p"),
        ]
    )
    assert rc == 0
    plan = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert plan["plan"]["ok"] is True
    assert (tmp_path / "p" / "plan.overlay.png").stat().st_size > 1000
    # bad inputs: one-line errors
    (tmp_path / "bad.png").write_bytes(b"not a png")
    assert main(["plan", str(tmp_path / "bad.png"), "--gt", "x", "--out", str(tmp_path)]) == 2
    missing = str(tmp_path / "none.pt")
    assert main(["plan", str(img), "--checkpoint", missing, "--out", str(tmp_path / "q")]) == 2


def test_structure_bench_on_a_tiny_dataset(tmp_path):
    from cablesort.bench.structure import bench_structure
    from cablesort.dataset.writer import write_dataset

    write_dataset(tmp_path / "ds", [3, 5], progress=False)
    s = bench_structure(tmp_path / "ds", tmp_path / "out")["gt"]
    assert s["n"] == 2 and s["n_errors"] == 0
    for k in ("crossing_precision", "crossing_recall", "over_under_acc", "grasp_valid"):
        assert 0.0 <= s[k] <= 1.0
    assert s["ms_per_image"] > 0
    lines = (tmp_path / "out" / "structure.gt.jsonl").read_text().splitlines()
    assert len(lines) == 2
    # another mask source adds its row and keeps this one
    again = bench_structure(tmp_path / "ds", tmp_path / "out", masks="classical", limit=1)
    assert set(again) == {"gt", "classical"} and again["gt"] == s
