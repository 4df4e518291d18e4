"""``cablesort plan``: structure and the grasp pair of one image (Fig. 3 style overlay)."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_model, add_out


def add_parser(sub: argparse._SubParsersAction) -> None:
    from cablesort.grasp import GraspCfg

    p = sub.add_parser("plan", help="structure + grasp pair for one image")
    p.add_argument("image", help="an RGB image")
    add_out(p, None)
    p.add_argument(
        "--gt",
        default=None,
        help="COCO json with the image's masks (the oracle; a dataset's annotations.json or "
        "parts/<seed>.json, or scene_S.coco.json)",
    )
    add_model(p, "fastseg", ", when --gt is not given")
    p.add_argument(
        "--camera",
        default=None,
        help="calibration JSON (K, T_world_cam, table_z); found beside dataset/scene images",
    )
    p.add_argument("--d-min", type=float, default=GraspCfg().d_min, help="min grasp separation, m")
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.grasp import GraspCfg
    from cablesort.grasp.inputs import find_calibration, gt_instances
    from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb, write_png
    from cablesort.pipeline import plan_image
    from cablesort.viz import overlay_plan

    rgb = read_rgb(a.image)
    if a.gt is not None:
        inst = gt_instances(a.gt, a.image)
    else:
        from cablesort.perception.segmenter import get_segmenter

        inst = get_segmenter(a.model, a.checkpoint).predict(rgb)
    calib = find_calibration(a.image, a.camera)
    out = ensure_writable_dir(a.out)
    st, plan = plan_image(rgb, [i.mask for i in inst], calib, GraspCfg(d_min=a.d_min))
    atomic_write_json(
        out / "plan.json",
        {"image": str(a.image), "plan": plan.to_dict(), "structure": st.to_dict()},
    )
    write_png(out / "plan.overlay.png", overlay_plan(rgb, st, plan))
    for g in st.graphs:
        print(g)
    if plan.ok:
        print(
            f"grasp: target {plan.target} ({plan.target_reason}), points "
            f"{plan.xyz.round(3).tolist()} m, {100 * plan.separation:.1f} cm apart -> {out}"
        )
    else:
        print(f"no grasp pair: {plan.reason} -> {out}")
