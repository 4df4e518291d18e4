"""``cablesort tune``: fastseg's post-processing, or yolov8-seg's confidence, chosen on a
training folder's hold-out and written into a copy of the checkpoint."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tune",
        help="choose fastseg's post-processing (or yolov8-seg's confidence) on a training "
        "folder's hold-out",
    )
    p.add_argument("--model", default="fastseg", choices=["fastseg", "yolov8-seg"])
    p.add_argument("--checkpoint", required=True, help="checkpoint to tune")
    p.add_argument("--data", required=True, help="the training folder (its last 10 %%)")
    p.add_argument("--out", required=True, help="tuned checkpoint to write")
    p.add_argument("--limit", type=int, default=None, help="at most N hold-out images")
    p.add_argument(
        "--holdout-frac",
        type=float,
        default=0.1,
        help="fastseg: the folder's last fraction that is the hold-out (default 0.1; 1 = a "
        "folder of hold-out images only, e.g. seeds 1900-1999 written on their own)",
    )
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.errors import CableSortError

    if not 0.0 < a.holdout_frac <= 1.0:
        raise CableSortError(f"--holdout-frac: in (0, 1], got {a.holdout_frac}")
    if a.model == "yolov8-seg":
        if a.holdout_frac != 0.1:
            raise CableSortError("--holdout-frac: fastseg only")
        from cablesort.perception.yolo import tune_yolo

        best = tune_yolo(a.checkpoint, a.data, a.out, limit=a.limit)
    else:
        from cablesort.perception.tune import tune_fastseg

        best = tune_fastseg(a.checkpoint, a.data, a.out, val_frac=a.holdout_frac, limit=a.limit)
    print(f"best on the training hold-out: {best} -> {a.out}")
