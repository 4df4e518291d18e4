"""``cablesort demo``: the pipeline so far on one scene and one cable, pixels to physics."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_model, add_out
from cablesort.cli.robot import PADS
from cablesort.error_model import ERROR_PRESETS


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="pixels to physics on one scene: segment, plan, grasp, lift, straighten by force "
        "jump, carry, release",
    )
    p.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    add_out(p, "out/demo")
    p.add_argument("--pad", default="eagle_claw", choices=PADS, help="fingertip pad")
    add_model(p, "fastseg")
    p.add_argument(
        "--errors",
        default="realistic",
        choices=sorted(ERROR_PRESETS),
        help="perception-to-action errors (default realistic; none: the controller is exact)",
    )
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.demo import run_demo

    r = run_demo(a.seed, a.out, pad=a.pad, model=a.model, checkpoint=a.checkpoint, errors=a.errors)
    t = r.get("trial", {})
    flags = ", ".join(
        f"{k} {'yes' if t.get(k) else 'no'}" for k in ("grasp", "lifted", "straightened", "placed")
    )
    extra = ""
    if "stop_reason" in t:
        extra = (
            f" (stop: {t['stop_reason']} after {t['pull_mm']} mm of pull, slack {t['slack_mm']} "
            f"mm, sag {t['sag_lift_mm']} -> {t['sag_mm']} mm)"
        )
    from pathlib import Path

    pics = [
        n
        for n in ("plan", "grasp", "lift", "stretch", "place", "force_trace")
        if (Path(a.out) / f"{n}.png").is_file()
    ]
    print(
        f"scene {r['seed']}: {r['n_cables']} cables, {r['n_instances']} segmented by {r['model']}; "
        f"{flags}{extra}; failure: {r['failure']} -> {a.out}/demo.json, "
        + ", ".join(f"{n}.png" for n in pics)
    )
