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


def _straight_cable(calib: Calibration, half: float):
    """Structure of one straight 9 px wide cable, ``2 * half`` m long, across the image
    centre; and its mask."""
    k = px_per_m(calib)
    x0, x1 = int(W / 2 - half * k), int(W / 2 + half * k)
    m = np.zeros((H, W), np.uint8)
    cv2.line(m, (x0, H // 2), (x1, H // 2), 1, 9)
    return analyze(np.full((H, W, 3), 120, np.uint8), [m.astype(bool)]), m


def test_single_long_cable_gets_a_valid_pair(calib):
    st, m = _straight_cable(calib, 0.2)  # a 40 cm straight cable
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
    cfg = GraspCfg(d_min=0.08)
    plan = plan_grasp(st, calib, cfg)
    assert plan.ok and plan.target_reason == "least_covered"
    mask = (a_vis, b_vis)[plan.target]
    for (u, v), p in zip(plan.uv, plan.xyz, strict=True):
        assert mask[int(round(v)), int(round(u))]  # both points on the chosen cable
        for site in st.sites:  # and away from both crossings
            q = calib.lift(site.uv[None], plan.radius)[0]
            assert np.linalg.norm(p[:2] - q[:2]) >= cfg.crossing_margin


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
    assert s["ms_per_image"] > 0
    rows = [
        json.loads(x) for x in (tmp_path / "out" / "structure.gt.jsonl").read_text().splitlines()
    ]
    assert [r["seed"] for r in rows] == [3, 5]
    tp = sum(r["n_matched"] for r in rows)  # the summary is pooled from the rows
    assert s["crossing_precision"] == round(tp / sum(r["n_pred_crossings"] for r in rows), 4)
    assert s["crossing_recall"] == round(tp / sum(r["n_gt_crossings"] for r in rows), 4)
    assert s["over_under_acc"] == round(sum(r["n_over_under_ok"] for r in rows) / tp, 4)
    assert s["grasp_valid"] == sum(r["grasp_valid"] for r in rows) / 2
    assert sum(s["grasp_outcomes"].values()) == 2
    # another mask source adds its row and keeps this one
    again = bench_structure(tmp_path / "ds", tmp_path / "out", masks="classical", limit=1)
    assert set(again) == {"gt", "classical"} and again["gt"] == s


def _two_cable_truth(cam):
    """A hand-made ground truth: cable 0 along x (40 cm, 8 mm) on the table, cable 1 along y
    (30 cm, 8 mm) lying over it at the origin; their masks as the camera sees them."""
    n0, n1 = 81, 61
    x0 = np.c_[np.linspace(-0.2, 0.2, n0), np.zeros(n0), np.full(n0, 0.004)]
    x1 = np.c_[np.zeros(n1), np.linspace(-0.15, 0.15, n1), np.full(n1, 0.012)]
    z = np.zeros((H, W), np.uint8)
    masks = {}
    for i, xyz in enumerate((x0, x1)):
        uv, _ = cam.project(xyz)
        m = z.copy()
        cv2.polylines(m, [np.round(uv).astype(np.int32)], False, 1, 7)
        masks[i] = m.astype(bool)
    masks[0] &= ~masks[1]  # cable 1 is on top
    uv_x, _ = cam.project(np.array([[0.0, 0.0, 0.012]]))
    gt = {
        "spacing": 0.005,
        "T_world_cam": cam.T_world_cam.tolist(),
        "cables": [
            {"index": 0, "length": 0.4, "diameter": 0.008, "centerline_xyz": x0.tolist()},
            {"index": 1, "length": 0.3, "diameter": 0.008, "centerline_xyz": x1.tolist()},
        ],
        "crossings": [
            {
                "uv": uv_x[0].tolist(),
                "over": 1,
                "under": 0,
                "s_over": 0.15,
                "s_under": 0.2,
                "xyz": [0.0, 0.0, 0.012],
            }
        ],
    }
    return gt, masks


def _plan_at(cam, xs_ys, z=0.004):
    from cablesort.grasp import GraspPlan

    xyz = np.array([[x, y, z] for x, y in xs_ys])
    uv, _ = cam.project(xyz)
    return GraspPlan(True, "ok", 0, "uncovered", uv, xyz, np.tile([1.0, 0, 0], (2, 1)))


@pytest.mark.parametrize(
    "points, why",
    [
        ([(-0.15, 0.0), (-0.06, 0.0)], "ok"),
        ([(-0.10, 0.0), (0.10, 0.0)], "covered_between"),  # the crossing lies between them
        ([(-0.19, 0.0), (-0.06, 0.0)], "near_end"),  # 1 cm from the free end
        ([(-0.15, 0.0), (-0.02, 0.0)], "near_crossing"),  # 2 cm from the crossing
        ([(-0.15, 0.0), (0.0, 0.0)], "covered_at_point"),  # under cable 1
        ([(-0.15, 0.0), (-0.06, 0.03)], "off_target_mask"),  # 3 cm beside the cable
    ],
)
def test_structure_bench_grasp_check_known_answers(points, why):
    from cablesort.bench.structure import _check_grasp

    eye = np.array([0.0, 0.0, 0.6])
    cam = CameraSpec(width=W, height=H, fovy=50, pos=eye, R=look_at(eye, np.zeros(3), 0.0))
    gt, masks = _two_cable_truth(cam)
    if why == "covered_at_point":
        masks[0] = masks[0] | masks[1]  # the mask test passes, the 3D test must not
    ok, got, errs, errs_xy, angs = _check_grasp(_plan_at(cam, points), 0, gt, masks, GraspCfg())
    assert (ok, got) == (why == "ok", why)
    if why == "ok":
        np.testing.assert_allclose(errs, [0.0, 0.0], atol=1e-6)  # on the axis exactly
        np.testing.assert_allclose(angs, [0.0, 0.0], atol=0.01)  # degrees


def test_structure_bench_matches_crossings_and_scores_over_under():
    from cablesort.bench.structure import evaluate_image

    eye = np.array([0.0, 0.0, 0.6])
    cam = CameraSpec(width=W, height=H, fovy=50, pos=eye, R=look_at(eye, np.zeros(3), 0.0))
    cal = Calibration(cam.K, cam.T_world_cam, 0.0)
    gt, masks = _two_cable_truth(cam)
    img = np.full((H, W, 3), 90, np.uint8)
    img[masks[0]] = (40, 60, 220)
    img[masks[1]] = (220, 40, 40)
    pred = [masks[1], masks[0]]  # the prediction lists the cables in the other order
    r = evaluate_image(img, pred, gt, masks, cal)
    assert (r["n_gt_crossings"], r["n_pred_crossings"], r["n_matched"]) == (1, 1, 1)
    assert r["n_over_under_ok"] == 1
    assert r["grasp_valid"] and r["target"] == 1  # nothing lies on cable 1
    flipped = {**gt, "crossings": [{**gt["crossings"][0], "over": 0, "under": 1}]}
    masks_f = {0: masks[0] | masks[1], 1: masks[1] & ~masks[0]}  # cable 0 visible on top
    r = evaluate_image(img, pred, flipped, masks_f, cal)
    assert r["n_matched"] == 1 and r["n_over_under_ok"] == 0  # the image says the opposite
    far = {**gt, "crossings": [{**gt["crossings"][0], "uv": [10.0, 10.0]}]}  # not visible
    assert evaluate_image(img, pred, far, masks, cal)["n_gt_crossings"] == 0


def test_points_to_avoid_move_the_pair(calib):
    st, _ = _straight_cable(calib, 0.25)  # a 50 cm straight cable
    cfg = GraspCfg()
    first = plan_grasp(st, calib, cfg)
    assert plan_grasp(st, calib, cfg, avoid=None).xyz.tolist() == first.xyz.tolist()
    again = plan_grasp(st, calib, cfg, avoid=first.xyz[:, :2])  # a grasp there failed
    assert again.ok
    for p in again.xyz:
        d = np.linalg.norm(first.xyz[:, :2] - p[:2], axis=1).min()
        assert d >= cfg.avoid_margin - cfg.spacing
