"""``cablesort dataset``: a synthetic COCO dataset (deterministic, parallel, resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path

from cablesort.cli._flags import add_out
from cablesort.seeds import SPLITS
from cablesort.sim.scene import SCENE_PRESETS


def add_parser(sub: argparse._SubParsersAction) -> None:
    train, val = SPLITS["train"], SPLITS["val"]
    p = sub.add_parser("dataset", help="write a synthetic COCO dataset (resumable)")
    add_out(p, None)
    p.add_argument("--n", type=int, default=1000, help="images (of the train split with --split)")
    p.add_argument(
        "--seed-start",
        type=int,
        default=None,
        help=f"first seed (default: {train[0]}, or the split's start)",
    )
    p.add_argument(
        "--split",
        choices=["train", "val", "both"],
        default=None,
        help=f"write OUT/<split>/ from the split's seeds (train {train[0]}-{train[1] - 1}, "
        f"val {val[0]}-{val[1] - 1})",
    )
    p.add_argument("--n-val", type=int, default=200, help="val images with --split both")
    p.add_argument("--workers", type=int, default=1, help="processes")
    p.add_argument("--width", type=int, default=640, help="image width, px")
    p.add_argument("--height", type=int, default=480, help="image height, px")
    p.add_argument(
        "--scenes",
        default="classic",
        choices=sorted(SCENE_PRESETS),
        help="scene distribution: classic (the benchmarks' and the shipped models'; default), "
        "rich (adds self-crossing loops, same-colour cables, objects that are not cables, busy "
        "tops, other cameras and image shapes) or loops (classic with self-crossing loops and "
        "same-colour cables only)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.dataset.writer import split_seeds, write_dataset

    jobs: list[tuple[Path, list[int]]] = []
    if a.split is None:
        start = SPLITS["train"][0] if a.seed_start is None else a.seed_start
        jobs.append((Path(a.out), list(range(start, start + a.n))))
    elif a.split == "both":
        jobs.append((Path(a.out) / "train", split_seeds("train", a.n, a.seed_start)))
        jobs.append((Path(a.out) / "val", split_seeds("val", a.n_val)))
    else:
        jobs.append((Path(a.out) / a.split, split_seeds(a.split, a.n, a.seed_start)))
    for out, seeds in jobs:
        rep = write_dataset(
            out,
            seeds,
            workers=a.workers,
            width=a.width,
            height=a.height,
            progress=not a.quiet,
            scenes=a.scenes,
        )
        print(
            f"{out}: {rep.written} written, {rep.skipped} already done, "
            f"{len(rep.failed)} failed; annotations.json has {rep.n_images} images, "
            f"{rep.n_annotations} instances"
        )
        for seed, why in sorted(rep.failed.items()):
            print(f"  seed {seed} failed: {why}")
