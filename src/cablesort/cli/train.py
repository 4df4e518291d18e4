"""``cablesort train``: train a segmenter on CableSort (or your own COCO) data, resumable."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_out
from cablesort.errors import CableSortError

TRAINABLE = ["fastseg", "mask2former", "yolov8-seg"]

_STEPPED = ("fastseg", "mask2former")
ONLY_FOR: dict[str, tuple[str, ...]] = {
    "data_weights": _STEPPED,
    "steps": _STEPPED,
    "val_every": _STEPPED,
    "threads": _STEPPED,
    "workers": _STEPPED,
    "epochs": ("yolov8-seg",),
    "hours": ("yolov8-seg",),
    "mask_ratio": ("yolov8-seg",),
    "photo_aug": ("fastseg",),
    "grey": ("fastseg",),
    "defocus": ("fastseg",),
    "zoom": ("fastseg",),
    "deep_channels": ("fastseg",),
    "refine": ("fastseg",),
    "mono": ("fastseg",),
    "fg_loss": ("fastseg",),
    "contact_weight": ("fastseg",),
    "fg_head": ("fastseg",),
    "head_channels": ("fastseg",),
    "head_layers": ("fastseg",),
    "train_only": _STEPPED,
}
"""The options that only some models take (argparse ``dest`` -> models): any other model given
one away from its default is a one-line error rather than an option silently ignored."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a segmenter on a cablesort dataset (resumable)")
    p.add_argument("--model", default="fastseg", choices=TRAINABLE, help="model to train")
    p.add_argument(
        "--data",
        required=True,
        nargs="+",
        help="dataset folder(s); the hold-out is the last 10 %% of the last one",
    )
    p.add_argument(
        "--data-weights",
        type=float,
        nargs="+",
        default=None,
        help="one weight per --data folder: its share of the images drawn (default: by size)",
    )
    add_out(p, None)
    p.add_argument("--steps", type=int, default=2000, help="optimiser steps (fastseg, mask2former)")
    p.add_argument("--epochs", type=int, default=10, help="epochs (yolov8-seg)")
    p.add_argument(
        "--hours", type=float, default=None, help="yolov8-seg: train this long instead of --epochs"
    )
    p.add_argument(
        "--mask-ratio",
        type=int,
        default=2,
        help="yolov8-seg: label-mask downsampling for the mask loss (1, 2, 4; ultralytics: 4)",
    )
    p.add_argument("--batch", type=int, default=4, help="images per step")
    p.add_argument(
        "--val-every",
        type=int,
        default=200,
        help="fastseg, mask2former: score the hold-out every N steps (and at the last); "
        "best.pt is the best of those",
    )
    p.add_argument("--lr", type=float, default=None, help="peak learning rate (default: per model)")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: all)")
    p.add_argument(
        "--workers",
        type=int,
        default=0,
        help="processes that read and augment the next batches during each step (default 0: "
        "before it; the batches are the same either way)",
    )
    p.add_argument("--device", default="cpu", help="cpu, cuda, cuda:N or a CUDA index N")
    p.add_argument(
        "--photo-aug",
        action="store_true",
        help="fastseg: also augment with what real photos bring (greyscale, strong exposure, "
        "motion blur, JPEG)",
    )
    p.add_argument(
        "--grey",
        type=float,
        default=0.1,
        help="fastseg, with --photo-aug: probability of a monochrome image (default 0.1)",
    )
    p.add_argument(
        "--defocus",
        type=float,
        default=0.0,
        help="fastseg: probability of a defocus blur (sigma 0.5-2 px, labels unchanged: a real "
        "camera's edge halo; 0 = off)",
    )
    p.add_argument(
        "--zoom",
        type=float,
        default=1.0,
        help="fastseg: enlarge half of the images by up to this factor (thicker cables, closer "
        "cameras; 1 = off)",
    )
    p.add_argument(
        "--init",
        default=None,
        help="start a new run from this checkpoint's weights and architecture (fastseg, "
        "mask2former, yolov8-seg); --deep-channels/--refine change it, the layers added start "
        "fresh",
    )
    p.add_argument(
        "--deep-channels",
        type=int,
        nargs="+",
        default=None,
        help="fastseg: channels of extra coarse context levels (e.g. 160; default none, or "
        "--init's)",
    )
    p.add_argument(
        "--refine",
        type=int,
        default=None,
        help="fastseg: residual blocks on the half-resolution decoder output (start at zero; "
        "default 0, or --init's)",
    )
    p.add_argument(
        "--mono",
        action="store_true",
        help="fastseg: a model for monochrome cameras: the network sees every image's luma only, "
        "in training and at inference (recorded in the checkpoint)",
    )
    p.add_argument(
        "--fg-head",
        default=None,
        choices=["full", "s2d"],
        help="fastseg: full (a full-resolution foreground branch; default, or --init's) or s2d "
        "(a half-resolution head on the image's 2x2 space-to-depth: faster)",
    )
    p.add_argument(
        "--head-channels",
        type=int,
        default=None,
        help="fastseg, s2d head: channels of its 3x3 convolutions (default 16, or --init's)",
    )
    p.add_argument(
        "--head-layers",
        type=int,
        default=None,
        help="fastseg, s2d head: its 3x3 convolutions (default 1, or --init's)",
    )
    p.add_argument(
        "--train-only",
        nargs="+",
        default=None,
        help="train only the weights whose names start with these prefixes (e.g. fg_head: a "
        "new head on --init's network, the rest kept exactly)",
    )
    p.add_argument(
        "--fg-loss",
        default="dice",
        choices=["dice", "lovasz"],
        help="fastseg: foreground loss beside cross-entropy (lovasz: IoU surrogate, fine-tuning)",
    )
    p.add_argument(
        "--contact-weight",
        type=float,
        default=0.0,
        help="fastseg: weight of an embedding loss on the pixels where two cables touch or "
        "cross (each pulled to its cable, pushed from the other; 0 = off)",
    )
    p.set_defaults(func=run, only_for_defaults={d: p.get_default(d) for d in ONLY_FOR})


def _run_yolo(a: argparse.Namespace) -> None:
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


def _model_cfg(a: argparse.Namespace):
    """The architecture: --init's, changed by --deep-channels / --refine / --mono /
    --fg-head / --head-channels / --head-layers (fastseg)."""
    from cablesort.perception.trainers import init_arch

    model_cfg = None if a.init is None else init_arch(a.model, a.init)
    head = (a.fg_head, a.head_channels, a.head_layers)
    if a.deep_channels is None and a.refine is None and not a.mono and head == (None,) * 3:
        return model_cfg
    if a.model != "fastseg":
        raise CableSortError("--deep-channels, --refine, --mono, --fg-head: fastseg only")
    if (a.refine or 0) < 0 or any(c < 4 or c % 4 for c in a.deep_channels or ()):
        raise CableSortError("--refine >= 0; --deep-channels: multiples of 4 (GroupNorm)")
    if a.head_channels is not None and (a.head_channels < 4 or a.head_channels % 4):
        raise CableSortError(f"--head-channels: a multiple of 4 (GroupNorm), got {a.head_channels}")
    if a.head_layers is not None and a.head_layers < 1:
        raise CableSortError(f"--head-layers: at least 1, got {a.head_layers}")
    from dataclasses import replace

    from cablesort.perception.fastseg import FastSegCfg

    base = model_cfg or FastSegCfg()
    return replace(
        base,
        deep_channels=base.deep_channels if a.deep_channels is None else tuple(a.deep_channels),
        refine=base.refine if a.refine is None else a.refine,
        mono=base.mono or a.mono,
        fg_head=a.fg_head or base.fg_head,
        head_channels=a.head_channels or base.head_channels,
        head_layers=a.head_layers or base.head_layers,
    )


def check_model_options(a: argparse.Namespace) -> None:
    """Refuse an option that ``a.model`` does not take (:data:`ONLY_FOR`), set away from its
    default.

    Raises:
        CableSortError: naming the option and the models that take it.
    """
    defaults = getattr(a, "only_for_defaults", {})
    for dest, models in ONLY_FOR.items():
        if a.model not in models and dest in defaults and getattr(a, dest) != defaults[dest]:
            flag = "--" + dest.replace("_", "-")
            raise CableSortError(f"{flag}: {', '.join(models)} only (not {a.model})")


def run(a: argparse.Namespace) -> None:
    check_model_options(a)
    if a.model == "yolov8-seg":
        _run_yolo(a)
        return
    import torch

    from cablesort.perception.train import TrainCfg, train_model
    from cablesort.perception.trainers import make_adapter

    model_cfg = _model_cfg(a)
    if not 1.0 <= a.zoom <= 4.0:
        raise CableSortError("--zoom: in [1, 4]")
    if a.grey != 0.1 and (not a.photo_aug or not 0.0 <= a.grey <= 1.0):
        raise CableSortError("--grey: with --photo-aug, in [0, 1]")
    if not 0.0 <= a.defocus <= 1.0:
        raise CableSortError("--defocus: in [0, 1]")
    if a.val_every < 1:
        raise CableSortError(f"--val-every: at least 1, got {a.val_every}")
    if a.workers < 0:
        raise CableSortError(f"--workers: 0 or more, got {a.workers}")
    adapter = make_adapter(a.model, model_cfg, fg_loss=a.fg_loss, contact=a.contact_weight)
    cfg = TrainCfg(
        steps=a.steps,
        batch=a.batch,
        val_every=a.val_every,
        lr=a.lr or adapter.default_lr,
        threads=a.threads or torch.get_num_threads(),
        data_weights=tuple(a.data_weights or ()),
        device=a.device,
        photo_aug=a.photo_aug,
        zoom=a.zoom,
        grey=a.grey,
        defocus=a.defocus,
        workers=a.workers,
        train_only=tuple(a.train_only or ()),
    )
    log = train_model(adapter, a.data, a.out, cfg, init=a.init)
    print(f"trained to step {log.get('step')}: {log} -> {a.out}/best.pt, {a.out}/last.pt")
