"""``cablesort robot``: renders of both fingertip pads (Fig. 2)."""

from __future__ import annotations

import argparse

from cablesort.cli._flags import add_out

PADS = ["flat", "eagle_claw"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robot", help="render the gripper pads (Fig. 2)")
    p.add_argument("--pad", nargs="+", default=PADS, choices=PADS, help="pads to render")
    add_out(p, "out/robot")
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.io import ensure_writable_dir, write_png
    from cablesort.sim.render_robot import render_pads

    out = ensure_writable_dir(a.out)
    for pad in a.pad:
        for view, img in render_pads(pad).items():
            write_png(out / f"pad_{pad}_{view}.png", img)
            print(f"{out}/pad_{pad}_{view}.png")
