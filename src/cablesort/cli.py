"""The ``cablesort`` command line: each subcommand is a few lines calling the library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cablesort.errors import CableSortError

__all__ = ["main"]


def _cmd_scene(a: argparse.Namespace) -> None:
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
    atomic_write_json(
        out / f"{stem}.coco.json",
        {
            "images": [
                {"id": a.seed, "file_name": f"{stem}.png", "width": a.width, "height": a.height}
            ],
            "annotations": coco_annotations(s, a.seed),
            "categories": [{"id": 1, "name": "cable", "supercategory": "dlo"}],
        },
    )
    n_vis = len(coco_annotations(s, a.seed))
    print(
        f"seed {a.seed}: {s.scene.n_cables} cables ({n_vis} visible), "
        f"{len(s.crossings)} crossings, table '{s.scene.table.kind}', "
        f"settled={s.settled} after {s.sim_time:.2f} s -> {out}/{stem}.*"
    )


def _cmd_dataset(a: argparse.Namespace) -> None:
    from cablesort.dataset.writer import split_seeds, write_dataset

    jobs: list[tuple[Path, list[int]]] = []
    if a.split is None:
        start = 1000 if a.seed_start is None else a.seed_start
        jobs.append((Path(a.out), list(range(start, start + a.n))))
    elif a.split == "both":
        jobs.append((Path(a.out) / "train", split_seeds("train", a.n, a.seed_start)))
        jobs.append((Path(a.out) / "val", split_seeds("val", a.n_val)))
    else:
        jobs.append((Path(a.out) / a.split, split_seeds(a.split, a.n, a.seed_start)))
    for out, seeds in jobs:
        rep = write_dataset(
            out, seeds, workers=a.workers, width=a.width, height=a.height, progress=not a.quiet
        )
        print(
            f"{out}: {rep.written} written, {rep.skipped} already done, "
            f"{len(rep.failed)} failed; annotations.json has {rep.n_images} images, "
            f"{rep.n_annotations} instances"
        )
        for seed, why in sorted(rep.failed.items()):
            print(f"  seed {seed} failed: {why}")


def _cmd_plan(a: argparse.Namespace) -> None:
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


def _cmd_train(a: argparse.Namespace) -> None:
    if a.model == "yolov8-seg":
        from cablesort.perception.yolo import train_yolo

        if len(a.data) != 1:
            raise CableSortError("--data: yolov8-seg trains on one dataset folder")
        best = train_yolo(
            a.data[0],
            a.out,
            epochs=a.epochs,
            batch=a.batch,
            device=a.device,
            init=a.init,
            mask_ratio=a.mask_ratio,
            hours=a.hours,
            lr0=a.lr,
        )
        print(f"trained yolov8-seg -> {best}")
        return
    import torch

    from cablesort.perception.train import TrainCfg, make_adapter, train_model

    model_cfg = None
    if a.init is not None:  # the architecture of the checkpoint started from
        from cablesort.perception.train import init_arch

        model_cfg = init_arch(a.model, a.init)
    if a.deep_channels is not None or a.refine is not None:
        if a.model != "fastseg":
            raise CableSortError("--deep-channels, --refine: fastseg only")
        if (a.refine or 0) < 0 or any(c < 4 or c % 4 for c in a.deep_channels or ()):
            raise CableSortError("--refine >= 0; --deep-channels: multiples of 4 (GroupNorm)")
        from dataclasses import replace

        from cablesort.perception.fastseg import FastSegCfg

        base = model_cfg or FastSegCfg()
        model_cfg = replace(
            base,
            deep_channels=base.deep_channels if a.deep_channels is None else tuple(a.deep_channels),
            refine=base.refine if a.refine is None else a.refine,
        )
    if a.fg_loss != "dice" and a.model != "fastseg":
        raise CableSortError("--fg-loss: fastseg only")
    if a.photo_aug and a.model != "fastseg":
        raise CableSortError("--photo-aug: fastseg only")
    adapter = make_adapter(a.model, model_cfg, fg_loss=a.fg_loss)
    cfg = TrainCfg(
        steps=a.steps,
        batch=a.batch,
        lr=a.lr or adapter.default_lr,
        threads=a.threads or torch.get_num_threads(),
        data_weights=tuple(a.data_weights or ()),
        device=a.device,
        photo_aug=a.photo_aug,
    )
    log = train_model(adapter, a.data, a.out, cfg, init=a.init)
    print(f"trained to step {log.get('step')}: {log} -> {a.out}/best.pt, {a.out}/last.pt")


def _cmd_demo(a: argparse.Namespace) -> None:
    from cablesort.demo import run_demo

    r = run_demo(a.seed, a.out, pad=a.pad, model=a.model, checkpoint=a.checkpoint)
    t = r.get("trial", {})
    flags = ", ".join(f"{k} {'yes' if t.get(k) else 'no'}" for k in ("grasp", "lift", "move"))
    print(
        f"scene {r['seed']}: {r['n_cables']} cables, {r['n_instances']} segmented by {r['model']}; "
        f"{flags}; failure: {r['failure']} -> {a.out}/demo.json, plan.png, lift.png"
    )


def _cmd_tune(a: argparse.Namespace) -> None:
    if a.model == "yolov8-seg":
        from cablesort.perception.yolo import tune_yolo

        best = tune_yolo(a.checkpoint, a.data, a.out, limit=a.limit)
        print(f"best on the training hold-out: {best} -> {a.out}")
        return
    from cablesort.perception.tune import tune_fastseg

    best = tune_fastseg(a.checkpoint, a.data, a.out, limit=a.limit)
    print(f"best on the training hold-out: {best} -> {a.out}")


def _cmd_segment(a: argparse.Namespace) -> None:
    from pycocotools import mask as mask_utils

    from cablesort.dataset.sample import encode_mask
    from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb, write_png
    from cablesort.perception.instance import label_image
    from cablesort.perception.segmenter import get_segmenter
    from cablesort.viz import overlay_instances

    seg = get_segmenter(a.model, a.checkpoint)
    out = ensure_writable_dir(a.out)
    failed = 0
    for path in a.images:
        try:
            rgb = read_rgb(path)
        except CableSortError as e:
            print(f"cablesort: error: {e}", file=sys.stderr)
            failed += 1
            continue
        insts = seg.predict(rgb)
        recs = []
        for inst in insts:
            rle = encode_mask(inst.mask)
            recs.append(
                {
                    "segmentation": rle,
                    "score": round(inst.score, 4),
                    "area": int(inst.mask.sum()),
                    "bbox": [round(float(v), 2) for v in mask_utils.toBbox(rle)],
                }
            )
        stem = Path(path).stem
        atomic_write_json(out / f"{stem}.json", recs)
        write_png(
            out / f"{stem}.overlay.png", overlay_instances(rgb, label_image(insts, rgb.shape[:2]))
        )
        print(f"{path}: {len(insts)} instances -> {out}/{stem}.json")
    if failed:
        raise CableSortError(f"{failed} of {len(a.images)} images could not be read")


def _cmd_robot(a: argparse.Namespace) -> None:
    from cablesort.io import ensure_writable_dir, write_png
    from cablesort.sim.render_robot import render_pads

    out = ensure_writable_dir(a.out)
    for pad in a.pad:
        for view, img in render_pads(pad).items():
            write_png(out / f"pad_{pad}_{view}.png", img)
            print(f"{out}/pad_{pad}_{view}.png")


def _cmd_bench(a: argparse.Namespace) -> None:
    if a.which == "table2":
        from cablesort.bench.table2 import bench_table2, format_table2
        from cablesort.perception.segmenter import registered

        if a.data is None:
            raise CableSortError("--data: bench table2 needs a dataset folder (val split)")
        names = [a.model] if a.model != "gt" else registered()
        models = [(n, a.checkpoint) for n in names]
        print(format_table2(bench_table2(a.data, a.out, models, limit=a.limit)))
        print(f"-> {a.out}/table2.summary.json")
        return
    if a.which == "robustness":
        from cablesort.bench.robustness import bench_robustness, format_robustness

        if a.data is None:
            raise CableSortError("--data: bench robustness needs a dataset folder (val split)")
        model = "fastseg" if a.model == "gt" else a.model
        summary = bench_robustness(
            a.data,
            a.out,
            model,
            checkpoint=a.checkpoint,
            limit=a.limit,
            which=a.perturb,
            holdout=a.holdout,
        )
        print(format_robustness(summary))
        print(f"-> {a.out}/robustness.{model}{'.holdout' if a.holdout else ''}.json")
        return
    if a.which == "table1":
        from cablesort.bench.table1 import bench_table1, format_table1

        summary = bench_table1(
            a.out,
            trials=a.trials,
            seed_start=a.seed_start,
            workers=a.workers,
            masks=a.model,
            checkpoint=a.checkpoint,
        )
        print(format_table1(summary))
        stem = "table1" if a.model == "gt" else f"table1.{a.model}"
        print(f"-> {a.out}/{stem}.jsonl, {a.out}/{stem}.summary.json")
        return
    if a.which == "structure":
        from cablesort.bench.structure import bench_structure, format_structure

        if a.data is None:
            raise CableSortError("--data: bench structure needs a dataset folder (val split)")
        print(
            format_structure(
                bench_structure(
                    a.data, a.out, masks=a.model, limit=a.limit, checkpoint=a.checkpoint
                )
            )
        )
        print(f"-> {a.out}/structure.summary.json")
        return
    if a.which == "sim-speed":
        from cablesort.bench.sim_speed import format_sim_speed, sim_speed

        rows = sim_speed(scenes=a.scenes, steps=a.steps, robot=a.robot)
        print(format_sim_speed(rows, robot=a.robot))
    elif a.which == "dataset-speed":
        from cablesort.bench.dataset_speed import dataset_speed

        r = dataset_speed(n=a.n, workers=a.workers)
        print(
            f"dataset-speed: {r.n_images} images (640x480) with {r.workers} workers in "
            f"{r.seconds:.1f} s = {r.images_per_s:.2f} images/s -> "
            f"{r.minutes_per_1000:.1f} min per 1000 images"
        )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cablesort``."""
    p = argparse.ArgumentParser(prog="cablesort", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)

    sc = sub.add_parser("scene", help="render one random scene: image, overlay, spec, GT")
    sc.add_argument("--seed", type=int, default=0)
    sc.add_argument("--out", default="out/scene")
    sc.add_argument("--width", type=int, default=640)
    sc.add_argument("--height", type=int, default=480)
    sc.set_defaults(func=_cmd_scene)

    ds = sub.add_parser("dataset", help="write a synthetic COCO dataset (resumable)")
    ds.add_argument("--out", required=True)
    ds.add_argument("--n", type=int, default=1000, help="images (of the train split with --split)")
    ds.add_argument(
        "--seed-start",
        type=int,
        default=None,
        help="first seed (default: 1000, or the split's start)",
    )
    ds.add_argument(
        "--split",
        choices=["train", "val", "both"],
        default=None,
        help="write OUT/<split>/ from the split's seed range (DESIGN §6)",
    )
    ds.add_argument("--n-val", type=int, default=200, help="val images with --split both")
    ds.add_argument("--workers", type=int, default=1)
    ds.add_argument("--width", type=int, default=640)
    ds.add_argument("--height", type=int, default=480)
    ds.add_argument("--quiet", action="store_true", help="no progress bar")
    ds.set_defaults(func=_cmd_dataset)

    pl = sub.add_parser("plan", help="structure + grasp pair for one image")
    pl.add_argument("image")
    pl.add_argument("--out", required=True)
    pl.add_argument("--gt", default=None, help="COCO json with the image's masks (oracle)")
    pl.add_argument("--model", default="fastseg", help="segmentation model (without --gt)")
    pl.add_argument("--checkpoint", default=None, help="model checkpoint (default: shipped)")
    pl.add_argument(
        "--camera",
        default=None,
        help="calibration JSON (K, T_world_cam, table_z); found beside dataset images",
    )
    pl.add_argument("--d-min", type=float, default=0.12, help="min grasp separation, m")
    pl.set_defaults(func=_cmd_plan)

    tr = sub.add_parser("train", help="train a segmenter on a cablesort dataset (resumable)")
    tr.add_argument("--model", default="fastseg", choices=["fastseg", "mask2former", "yolov8-seg"])
    tr.add_argument(
        "--data",
        required=True,
        nargs="+",
        help="dataset folder(s); the hold-out is the last 10 %% of the last one",
    )
    tr.add_argument(
        "--data-weights",
        type=float,
        nargs="+",
        default=None,
        help="one weight per --data folder: its share of the images drawn (default: by size)",
    )
    tr.add_argument("--out", required=True, help="run folder (last.pt, best.pt, log.jsonl)")
    tr.add_argument(
        "--steps", type=int, default=2000, help="optimiser steps (fastseg, mask2former)"
    )
    tr.add_argument("--epochs", type=int, default=10, help="epochs (yolov8-seg)")
    tr.add_argument(
        "--hours", type=float, default=None, help="yolov8-seg: train this long instead of --epochs"
    )
    tr.add_argument(
        "--mask-ratio",
        type=int,
        default=2,
        help="yolov8-seg: label-mask downsampling for the mask loss (1, 2, 4; ultralytics: 4)",
    )
    tr.add_argument("--batch", type=int, default=4)
    tr.add_argument(
        "--lr", type=float, default=None, help="peak learning rate (default: per model)"
    )
    tr.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: all)")
    tr.add_argument("--device", default="cpu", help="cpu, cuda, cuda:N or a CUDA index N")
    tr.add_argument(
        "--photo-aug",
        action="store_true",
        help="fastseg: also augment with what real photos bring (greyscale, strong exposure, "
        "motion blur, JPEG)",
    )
    tr.add_argument(
        "--init",
        default=None,
        help="start a new run from this checkpoint's weights and architecture (fastseg, "
        "mask2former, yolov8-seg); --deep-channels/--refine change it, the layers added start "
        "fresh",
    )
    tr.add_argument(
        "--deep-channels",
        type=int,
        nargs="+",
        default=None,
        help="fastseg: channels of extra coarse context levels (e.g. 160; default none, or "
        "--init's)",
    )
    tr.add_argument(
        "--refine",
        type=int,
        default=None,
        help="fastseg: residual blocks on the half-resolution decoder output (start at zero; "
        "default 0, or --init's)",
    )
    tr.add_argument(
        "--fg-loss",
        default="dice",
        choices=["dice", "lovasz"],
        help="fastseg: foreground loss beside cross-entropy (lovasz: IoU surrogate, fine-tuning)",
    )
    tr.set_defaults(func=_cmd_train)

    de = sub.add_parser(
        "demo", help="pixels to physics on one scene: segment, plan, grasp, lift, move"
    )
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--out", default="out/demo")
    de.add_argument("--pad", default="eagle_claw", choices=["flat", "eagle_claw"])
    de.add_argument("--model", default="fastseg")
    de.add_argument("--checkpoint", default=None)
    de.set_defaults(func=_cmd_demo)

    tu = sub.add_parser(
        "tune",
        help="choose fastseg's post-processing (or yolov8-seg's confidence) on a training "
        "folder's hold-out",
    )
    tu.add_argument("--model", default="fastseg", choices=["fastseg", "yolov8-seg"])
    tu.add_argument("--checkpoint", required=True)
    tu.add_argument("--data", required=True, help="the training folder (its last 10 %%)")
    tu.add_argument("--out", required=True, help="tuned checkpoint to write")
    tu.add_argument("--limit", type=int, default=None, help="at most N hold-out images")
    tu.set_defaults(func=_cmd_tune)

    sg = sub.add_parser("segment", help="instance masks for any images")
    sg.add_argument("images", nargs="+")
    sg.add_argument("--out", required=True)
    sg.add_argument("--model", default="fastseg")
    sg.add_argument("--checkpoint", default=None)
    sg.set_defaults(func=_cmd_segment)

    rb = sub.add_parser("robot", help="render the gripper pads (Fig. 2)")
    rb.add_argument(
        "--pad", nargs="+", default=["flat", "eagle_claw"], choices=["flat", "eagle_claw"]
    )
    rb.add_argument("--out", default="out/robot")
    rb.set_defaults(func=_cmd_robot)

    b = sub.add_parser("bench", help="benchmarks (seeds >= 10000; structure: the val split)")
    b.add_argument(
        "which",
        choices=["sim-speed", "dataset-speed", "structure", "table1", "table2", "robustness"],
    )
    b.add_argument(
        "--checkpoint",
        default=None,
        help="table1/table2/structure/robustness: checkpoint of --model",
    )
    b.add_argument("--trials", type=int, default=50, help="table1: trials (scenes) per pad")
    b.add_argument("--seed-start", type=int, default=10000, help="table1: first scene seed")
    b.add_argument(
        "--data", default=None, help="structure/table2/robustness: dataset folder (val split)"
    )
    b.add_argument("--out", default="out/bench", help="structure: output folder")
    b.add_argument(
        "--model",
        default="gt",
        help="structure/table1: masks source ('gt' = true masks, or a segmenter on the "
        "rendered image); table2: one model (default: all); robustness: the model (default "
        "fastseg)",
    )
    b.add_argument(
        "--perturb",
        nargs="+",
        default=None,
        help="robustness: image changes to run (default: all; see cablesort.bench.robustness)",
    )
    b.add_argument(
        "--limit", type=int, default=None, help="structure/table2/robustness: at most N images"
    )
    b.add_argument(
        "--holdout",
        action="store_true",
        help="robustness: score the training hold-out of --data (a train folder) instead",
    )
    b.add_argument("--scenes", type=int, default=3, help="sim-speed: scenes per cable count")
    b.add_argument("--steps", type=int, default=500, help="sim-speed: steps per scene")
    b.add_argument("--robot", action="store_true", help="sim-speed: with both arms")
    b.add_argument("--n", type=int, default=40, help="dataset-speed: images")
    b.add_argument("--workers", type=int, default=2, help="dataset-speed/table1: processes")
    b.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; user errors print one line and return 2."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except CableSortError as e:
        print(f"cablesort: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cablesort: interrupted (finished work is kept; rerun to resume)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
