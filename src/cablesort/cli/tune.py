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
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    if a.model == "yolov8-seg":
        from cablesort.perception.yolo import tune_yolo as tune
    else:
        from cablesort.perception.tune import tune_fastseg as tune
    best = tune(a.checkpoint, a.data, a.out, limit=a.limit)
    print(f"best on the training hold-out: {best} -> {a.out}")
