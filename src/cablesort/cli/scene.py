"""``cablesort scene``: one settled random scene: image, overlay, spec, ground truth, COCO."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_out


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scene", help="render one random scene: image, overlay, spec, GT")
    p.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    add_out(p, "out/scene")
    p.add_argument("--width", type=int, default=640, help="image width, px")
    p.add_argument("--height", type=int, default=480, help="image height, px")
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.dataset.coco import CATEGORIES
    from cablesort.dataset.sample import coco_annotations, gt_record, render_sample
    from cablesort.io import atomic_write_json, ensure_writable_dir, write_png
    from cablesort.sim.scene import SceneCfg
    from cablesort.viz import overlay_instances

    out = ensure_writable_dir(a.out)
    s = render_sample(a.seed, SceneCfg(width=a.width, height=a.height))
    stem = f"scene_{a.seed}"
    write_png(out / f"{stem}.png", s.rgb)
    write_png(
        out / f"{stem}.overlay.png", overlay_instances(s.rgb, s.seg, s.centerlines, s.crossings)
    )
    atomic_write_json(out / f"{stem}.spec.json", s.scene.to_dict(), indent=1)
    atomic_write_json(out / f"{stem}.gt.json", gt_record(s))
    anns = coco_annotations(s, a.seed)
    image = {"id": a.seed, "file_name": f"{stem}.png", "width": a.width, "height": a.height}
    coco = {"images": [image], "annotations": anns, "categories": CATEGORIES}
    atomic_write_json(out / f"{stem}.coco.json", coco)
    print(
        f"seed {a.seed}: {s.scene.n_cables} cables ({len(anns)} visible), "
        f"{len(s.crossings)} crossings, table '{s.scene.table.kind}', "
        f"settled={s.settled} after {s.sim_time:.2f} s -> {out}/{stem}.*"
    )
