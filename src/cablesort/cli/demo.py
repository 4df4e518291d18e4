"""``cablesort demo``: one sorting episode of one scene, pixels to physics."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_errors, add_model, add_out
from cablesort.cli.robot import PADS
from cablesort.demo import DEMO_SEED


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="sort one scene, pixels to physics: observe, segment, plan, grasp, lift, "
        "straighten by force jump, carry, release, repeat; video and episode.json",
    )
    p.add_argument("--seed", type=int, default=DEMO_SEED, help=f"scene seed (default {DEMO_SEED})")
    add_out(p, "out/demo")
    p.add_argument("--pad", default="eagle_claw", choices=PADS, help="fingertip pad")
    add_model(p, "fastseg")
    add_errors(p)
    p.add_argument("--max-steps", type=int, default=8, help="picks at most (default 8)")
    p.add_argument("--no-video", action="store_true", help="skip episode.mp4 (faster)")
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.demo import run_demo
    from cablesort.errors import SpecError

    if a.max_steps < 1:
        raise SpecError("--max-steps", f"must be >= 1, got {a.max_steps}")
    r = run_demo(
        a.seed,
        a.out,
        pad=a.pad,
        model=a.model,
        checkpoint=a.checkpoint,
        errors=a.errors,
        max_steps=a.max_steps,
        video=not a.no_video,
        progress=print,
    )
    print(
        f"scene {r['seed']}: {r['n_sorted']} of {r['n_cables']} cables sorted in "
        f"{len(r['steps'])} steps ({r['sim_time']:.0f} s simulated); end: {r['end']} -> "
        f"{a.out}/episode.json" + (f", {a.out}/{r['video']}" if r.get("video") else "")
    )
