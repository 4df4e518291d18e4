"""``cablesort bench <name>``: the paper's tables and the speed benchmarks, each a subcommand
with its own flags. Robot benches use scene seeds from 10000 up; image benches the val split."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_errors, add_masks, add_model, add_out, add_run, run_cfg
from cablesort.control.straighten import STOP_RULES
from cablesort.presets import PRESETS
from cablesort.seeds import BENCH_SEED_START


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help=(
            "benchmarks: table1, table2, table3, table4, structure, grouping, robustness, real, "
            "sim-speed, dataset-speed, seg-speed"
        ),
    )
    bs = p.add_subparsers(dest="bench", required=True, metavar="BENCH")

    t1 = bs.add_parser("table1", help="Table I: both pads grasp, lift 10 cm, move 10 cm")
    _robot_flags(t1, "scenes, one trial per pad each (default 50)")
    t1.set_defaults(func=_table1)

    t3 = bs.add_parser(
        "table3", help="Table III: stop rules for straightening, then carry and release"
    )
    _robot_flags(t3, "scenes, one trial per rule each (default 50)")
    t3.add_argument(
        "--rules",
        nargs="+",
        default=list(STOP_RULES),
        choices=list(STOP_RULES),
        help="stop rules (default: all three)",
    )
    t3.add_argument(
        "--pad",
        default="eagle_claw",
        choices=["eagle_claw", "flat"],
        help="fingertip pad (default eagle_claw, the paper's)",
    )
    t3.add_argument(
        "--fit-footprint",
        action="store_true",
        help="experimental: turn and slide the pair so the cable's observed shape fits the "
        "target region (PlaceCfg.fit_footprint)",
    )
    t3.set_defaults(func=_table3)

    t4 = bs.add_parser(
        "table4",
        help="Table IV: the whole system per preset (pick, straighten, release); --episodes: "
        "whole sorting episodes",
    )
    t4.add_argument("--trials", type=int, default=None, help="scenes (default 50; 10 episodes)")
    _seed_flags(t4)
    t4.add_argument(
        "--configs",
        nargs="+",
        default=None,
        help=f"presets (default: all; yolo only where cablesort[yolo] is installed; --episodes: "
        "full); "
        f"one of {', '.join(PRESETS)}",
    )
    t4.add_argument(
        "--episodes", action="store_true", help="whole episodes: scene-clear rate, cables sorted"
    )
    t4.add_argument(
        "--max-steps", type=int, default=8, help="picks per episode at most (default 8)"
    )
    add_out(t4, "out/bench")
    t4.set_defaults(func=_table4)

    t2 = bs.add_parser("table2", help="Table II: SemIoU, InstmIoU, F1, AP, FPS per model")
    t2.add_argument("--data", required=True, help="dataset folder (the val split)")
    add_model(
        t2,
        None,
        "; several run one after the other and share the Fig. 3 grids; default: every "
        "registered model",
        many=True,
    )
    t2.add_argument("--limit", type=int, default=None, help="at most N images")
    add_out(t2, "out/bench")
    t2.set_defaults(func=_table2)

    st = bs.add_parser("structure", help="crossings, over/under and grasp pairs against 3D truth")
    st.add_argument("--data", required=True, help="dataset folder (the val split)")
    add_masks(st)
    st.add_argument("--limit", type=int, default=None, help="at most N images")
    add_out(st, "out/bench")
    st.set_defaults(func=_structure)

    gr = bs.add_parser(
        "grouping", help="geometric chains of the true masks: how well geometry groups cables"
    )
    gr.add_argument("--data", required=True, help="dataset folder (COCO; the val split)")
    gr.add_argument("--limit", type=int, default=None, help="at most N images")
    gr.add_argument(
        "--geometry-only",
        action="store_true",
        help="pair arms by the hand rule on geometry alone (default: with the image, as +geo)",
    )
    gr.add_argument(
        "--pair-model",
        default="default",
        help="with the image: the shipped learned pairing (default), a model file of yours "
        "(cablesort pairing), or 'rule' (the hand rule with its colour check)",
    )
    gr.add_argument(
        "--fork-pair-widths",
        type=float,
        default=None,
        help="two forks joined by a branch of at most this many widths are one shallow "
        "crossing (default: +geo's setting; 0: off)",
    )
    add_out(gr, "out/bench")
    gr.set_defaults(func=_grouping)

    rb = bs.add_parser("robustness", help="one model's metrics under photo-like image changes")
    rb.add_argument("--data", required=True, help="dataset folder (the val split)")
    add_model(rb, "fastseg")
    rb.add_argument(
        "--perturb",
        nargs="+",
        default=None,
        help="image changes to run (default: all; see cablesort.bench.robustness)",
    )
    rb.add_argument("--limit", type=int, default=None, help="at most N images")
    rb.add_argument(
        "--holdout",
        action="store_true",
        help="score the training hold-out of --data (a train folder) instead",
    )
    add_out(rb, "out/bench")
    rb.set_defaults(func=_robustness)

    cp = bs.add_parser(
        "compare", help="segmenters on the same images: metrics and paired bootstrap intervals"
    )
    cp.add_argument(
        "--data",
        required=True,
        nargs="+",
        help="dataset folder(s) (COCO annotations.json); several are scored as one set",
    )
    cp.add_argument(
        "--model",
        nargs="+",
        required=True,
        help="segmenters (as in segment --model), the first the baseline of the differences",
    )
    cp.add_argument(
        "--checkpoint",
        nargs="+",
        default=None,
        help="one per --model ('shipped' for the shipped weights; default: all shipped)",
    )
    cp.add_argument(
        "--perturb", default="clean", help="one image change (default clean; e.g. grey)"
    )
    cp.add_argument("--limit", type=int, default=None, help="at most N images")
    cp.add_argument(
        "--holdout", action="store_true", help="score the training hold-out of --data instead"
    )
    cp.add_argument("--boot", type=int, default=2000, help="bootstrap resamples (default 2000)")
    cp.add_argument("--seed", type=int, default=0, help="seed of the resampling (default 0)")
    cp.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads (default: torch's; float rounding, and so a few masks, differ "
        "between thread counts: compare within one run)",
    )
    add_out(cp, "out/bench")
    cp.set_defaults(func=_compare)

    rl = bs.add_parser("real", help="a segmenter on real photos with instance label maps")
    rl.add_argument("--images", nargs="+", required=True, help="photo folder(s)")
    rl.add_argument(
        "--labels",
        nargs="+",
        required=True,
        help="label-map folder(s), one per --images folder (PNG, 0 = background, k = cable k)",
    )
    add_model(rl, "fastseg")
    rl.add_argument("--limit", type=int, default=None, help="at most N photos per folder")
    rl.add_argument("--overlays", type=int, default=3, help="overlays per folder (default 3)")
    rl.add_argument(
        "--worst",
        type=int,
        default=0,
        help="also draw the N photos per folder with the lowest InstmIoU (default 0)",
    )
    add_out(rl, "out/bench")
    rl.set_defaults(func=_real)

    ss = bs.add_parser("sim-speed", help="ms per physics step for 2-5 cables (one core)")
    ss.add_argument("--scenes", type=int, default=3, help="scenes per cable count (default 3)")
    ss.add_argument("--steps", type=int, default=500, help="steps per scene (default 500)")
    ss.add_argument("--robot", action="store_true", help="with both arms")
    ss.add_argument(
        "--out", default=None, help="also write sim_speed[.robot].json there (for the report)"
    )
    ss.set_defaults(func=_sim_speed)

    dsp = bs.add_parser("dataset-speed", help="images per second of the dataset writer")
    dsp.add_argument("--n", type=int, default=40, help="images (default 40)")
    dsp.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    dsp.set_defaults(func=_dataset_speed)

    sg = bs.add_parser(
        "seg-speed", help="ms per image of segmenters, split into network and post-steps"
    )
    sg.add_argument("--data", required=True, help="a dataset folder (its images/) or images")
    sg.add_argument(
        "--model",
        nargs="+",
        default=["fastseg", "fastseg+geo"],
        help="segmenters, run in turns (default: fastseg fastseg+geo)",
    )
    sg.add_argument("--checkpoint", default=None, help="their checkpoint (default: shipped)")
    sg.add_argument("--n", type=int, default=40, help="images (default 40)")
    sg.add_argument("--rounds", type=int, default=3, help="rounds per model (default 3)")
    sg.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    sg.add_argument("--out", default=None, help="also write seg_speed.json there")
    sg.set_defaults(func=_seg_speed)


def _seed_flags(p: argparse.ArgumentParser) -> None:
    """``--seed-start`` and the runner's flags."""
    p.add_argument(
        "--seed-start",
        type=int,
        default=BENCH_SEED_START,
        help=f"first scene seed (default {BENCH_SEED_START}; a fresh block: 20000)",
    )
    add_run(p)


def _robot_flags(p: argparse.ArgumentParser, trials_help: str) -> None:
    """The flags the Table I and III benches share."""
    p.add_argument("--trials", type=int, default=50, help=trials_help)
    _seed_flags(p)
    add_masks(p)
    add_errors(p)
    add_out(p, "out/bench")


def _table3(a: argparse.Namespace) -> None:
    from cablesort.bench.table3 import bench_table3, format_table3, table3_stem
    from cablesort.control.place import PlaceCfg
    from cablesort.straightening import StraightenCfg

    cfg = StraightenCfg(pad=a.pad, place=PlaceCfg(fit_footprint=a.fit_footprint))
    summary = bench_table3(
        a.out,
        trials=a.trials,
        seed_start=a.seed_start,
        run=run_cfg(a),
        rules=tuple(a.rules),
        pad=a.pad,
        masks=a.masks,
        checkpoint=a.checkpoint,
        errors=a.errors,
        cfg=cfg,
    )
    print(format_table3(summary))
    stem = table3_stem(a.masks, a.errors, a.pad, a.fit_footprint)
    print(f"-> {a.out}/{stem}.jsonl, {a.out}/{stem}.summary.json")


def _table4(a: argparse.Namespace) -> None:
    import importlib.util

    from cablesort.bench.table4 import (
        bench_episodes,
        bench_table4,
        format_episodes,
        format_table4,
    )
    from cablesort.presets import get_preset

    if a.configs:
        configs = tuple(a.configs)
    elif a.episodes:
        configs = ("full",)
    else:
        configs = tuple(PRESETS)
        if importlib.util.find_spec("ultralytics") is None:
            configs = tuple(c for c in configs if c != "yolo")
            print("preset yolo skipped: ultralytics is not installed (cablesort[yolo])")
    for c in configs:
        p = get_preset(c)
        print(f"preset {p.name}: masks {p.masks}, pad {p.pad}, rule {p.rule}, errors {p.errors}")
    if a.episodes:
        s = bench_episodes(
            a.out,
            trials=a.trials or 10,
            seed_start=a.seed_start,
            configs=configs,
            max_steps=a.max_steps,
            run=run_cfg(a),
        )
        print(format_episodes(s))
        print(f"-> {a.out}/table4.episodes.jsonl, {a.out}/table4.episodes.summary.json")
        return
    s = bench_table4(
        a.out, trials=a.trials or 50, seed_start=a.seed_start, configs=configs, run=run_cfg(a)
    )
    print(format_table4(s))
    print(f"-> {a.out}/table4.jsonl, {a.out}/table4.summary.json")


def _table1(a: argparse.Namespace) -> None:
    from cablesort.bench.table1 import bench_table1, format_table1, table1_stem

    summary = bench_table1(
        a.out,
        trials=a.trials,
        seed_start=a.seed_start,
        run=run_cfg(a),
        masks=a.masks,
        checkpoint=a.checkpoint,
        errors=a.errors,
    )
    print(format_table1(summary))
    stem = table1_stem(a.masks, a.errors)
    print(f"-> {a.out}/{stem}.jsonl, {a.out}/{stem}.summary.json")


def _table2(a: argparse.Namespace) -> None:
    from cablesort.bench.table2 import bench_table2, format_table2
    from cablesort.perception.segmenter import registered

    names = a.model if a.model is not None else registered()
    models = [(n, a.checkpoint) for n in names]
    print(format_table2(bench_table2(a.data, a.out, models, limit=a.limit)))
    print(f"-> {a.out}/table2.summary.json")


def _real(a: argparse.Namespace) -> None:
    from cablesort.bench.real import bench_real, format_real

    s = bench_real(
        a.images,
        a.labels,
        a.out,
        a.model,
        a.checkpoint,
        limit=a.limit,
        overlays=a.overlays,
        worst=a.worst,
    )
    tag = a.model.replace("+", "_")
    print(format_real(s))
    print(f"-> {a.out}/real.{tag}.json, {a.out}/real.{tag}.jsonl, {a.out}/real_overlays/")


def _structure(a: argparse.Namespace) -> None:
    from cablesort.bench.structure import bench_structure, format_structure

    summary = bench_structure(a.data, a.out, masks=a.masks, limit=a.limit, checkpoint=a.checkpoint)
    print(format_structure(summary))
    print(f"-> {a.out}/structure.summary.json")


def _grouping(a: argparse.Namespace) -> None:
    from cablesort.bench.grouping import bench_grouping, format_grouping

    summary = bench_grouping(
        a.data,
        a.out,
        limit=a.limit,
        colour=not a.geometry_only,
        pair_model=a.pair_model,
        fork_pair_widths=a.fork_pair_widths,
    )
    print(format_grouping(summary))
    print(f"-> {a.out}/grouping.summary.json")


def _robustness(a: argparse.Namespace) -> None:
    from cablesort.bench.robustness import bench_robustness, format_robustness

    summary = bench_robustness(
        a.data,
        a.out,
        a.model,
        checkpoint=a.checkpoint,
        limit=a.limit,
        which=a.perturb,
        holdout=a.holdout,
    )
    print(format_robustness(summary))
    print(f"-> {a.out}/robustness.{a.model}{'.holdout' if a.holdout else ''}.json")


def _compare(a: argparse.Namespace) -> None:
    import torch

    from cablesort.bench.compare import bench_compare, format_compare
    from cablesort.errors import SpecError

    cks = a.checkpoint or ["shipped"] * len(a.model)
    if len(cks) != len(a.model):
        raise SpecError("--checkpoint", f"one per --model: {len(a.model)} models, {len(cks)} given")
    entries = [(m, None if c == "shipped" else c) for m, c in zip(a.model, cks, strict=True)]
    before = torch.get_num_threads()
    if a.threads is not None:
        torch.set_num_threads(max(1, a.threads))
    try:
        r = bench_compare(
            a.data,
            entries,
            a.out,
            perturb=a.perturb,
            limit=a.limit,
            holdout=a.holdout,
            n_boot=a.boot,
            seed=a.seed,
        )
    finally:
        torch.set_num_threads(before)
    print(format_compare(r))
    print(f"-> {a.out}/compare.json")


def _sim_speed(a: argparse.Namespace) -> None:
    from cablesort.bench.sim_speed import format_sim_speed, sim_speed, write_sim_speed

    rows = sim_speed(scenes=a.scenes, steps=a.steps, robot=a.robot)
    print(format_sim_speed(rows, robot=a.robot))
    if a.out is not None:
        path = write_sim_speed(rows, a.out, robot=a.robot)
        print(f"-> {path}")


def _seg_speed(a: argparse.Namespace) -> None:
    import torch

    from cablesort.bench.seg_speed import bench_seg_speed, format_seg_speed

    torch.set_num_threads(max(1, a.threads))
    r = bench_seg_speed(a.data, a.model, a.checkpoint, n=a.n, rounds=a.rounds, out=a.out)
    print(format_seg_speed(r))


def _dataset_speed(a: argparse.Namespace) -> None:
    from cablesort.bench.dataset_speed import dataset_speed

    r = dataset_speed(n=a.n, workers=a.workers)
    print(
        f"dataset-speed: {r.n_images} images (640x480) with {r.workers} workers in "
        f"{r.seconds:.1f} s = {r.images_per_s:.2f} images/s -> "
        f"{r.minutes_per_1000:.1f} min per 1000 images"
    )
