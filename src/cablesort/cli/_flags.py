"""Flags several commands share, each written once."""

from __future__ import annotations

import argparse


def add_model(
    p: argparse.ArgumentParser, default: str | None = "fastseg", what: str = "", many: bool = False
) -> None:
    """``--model NAME`` (a registered segmenter; with post-step suffixes too; several names with
    ``many``) and ``--checkpoint``."""
    p.add_argument(
        "--model",
        default=default,
        nargs="+" if many else None,
        help="segmenter: fastseg, fastseg-mono, mask2former, yolov8-seg, classical, with "
        f"post-steps +split / +geo / +chains / +edge, chained (e.g. fastseg+geo+edge){what} "
        f"(default: {default or 'all'})",
    )
    p.add_argument("--checkpoint", default=None, help="its checkpoint (default: the shipped one)")


def add_masks(p: argparse.ArgumentParser) -> None:
    """``--masks gt|NAME`` (alias ``--model``): the instance masks a robot bench plans on."""
    p.add_argument(
        "--masks",
        "--model",
        dest="masks",
        default="gt",
        help="masks to plan on: gt (the true masks, the oracle) or a segmenter's masks of the "
        "rendered image (fastseg, mask2former, ...); default gt",
    )
    p.add_argument(
        "--checkpoint", default=None, help="the segmenter's checkpoint (default: shipped)"
    )


def add_out(p: argparse.ArgumentParser, default: str | None) -> None:
    """``--out DIR`` (required when there is no default)."""
    if default is None:
        p.add_argument("--out", required=True, help="output folder")
    else:
        p.add_argument("--out", default=default, help=f"output folder (default: {default})")


def add_errors(p: argparse.ArgumentParser) -> None:
    """``--errors realistic|none``: the perception-to-action error preset."""
    from cablesort.error_model import ERROR_PRESETS

    p.add_argument(
        "--errors",
        default="realistic",
        choices=sorted(ERROR_PRESETS),
        help="perception-to-action errors: realistic (calibration, table height, TCP offset, "
        "F/T noise; default) or none (the controller knows the truth: an ablation)",
    )


def add_run(p: argparse.ArgumentParser) -> None:
    """How a robot bench's jobs run: ``--workers``, ``--backend``, ``--address``,
    ``--time-limit`` (:class:`cablesort.bench.runner.RunCfg`)."""
    p.add_argument("--workers", type=int, default=2, help="processes or Ray CPUs (default 2)")
    p.add_argument(
        "--backend",
        default="pool",
        choices=["pool", "ray"],
        help="pool: local worker processes (default); ray: a Ray cluster (cablesort[ray])",
    )
    p.add_argument(
        "--address", default=None, help="Ray cluster address (default: a local Ray instance)"
    )
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="wall seconds per scene before it is stopped and recorded failed (default: none)",
    )


def run_cfg(a: argparse.Namespace) -> object:
    """The :class:`~cablesort.bench.runner.RunCfg` of :func:`add_run`'s flags."""
    from cablesort.bench.runner import RunCfg

    return RunCfg(
        workers=a.workers, backend=a.backend, address=a.address, time_limit=a.time_limit
    ).validate()
