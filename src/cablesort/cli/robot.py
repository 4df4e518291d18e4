"""``cablesort robot``: renders of both fingertip pads (Fig. 2)."""

from __future__ import annotations

import argparse

import numpy as np

from cablesort.cli._flags import add_out

PADS = ["flat", "eagle_claw"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robot", help="render the gripper pads (Fig. 2)")
    p.add_argument("--pad", nargs="+", default=PADS, choices=PADS, help="pads to render")
    add_out(p, "out/robot")
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.io import ensure_writable_dir, write_jpg, write_png
    from cablesort.sim.render_robot import render_pads
    from cablesort.viz import grid, put_title

    out = ensure_writable_dir(a.out)
    tiles = []
    for pad in a.pad:
        for view, img in render_pads(pad).items():
            write_png(out / f"pad_{pad}_{view}.png", img)
            print(f"{out}/pad_{pad}_{view}.png")
            tile = np.ascontiguousarray(img[::2, ::2])
            put_title(tile, f"{pad} {view}", 0.5)
            tiles.append(tile)
    write_jpg(out / "fig2.jpg", grid(tiles, cols=4))  # one row per pad
    print(f"{out}/fig2.jpg")
