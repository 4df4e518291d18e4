"""``cablesort plot``: figures from benchmark results."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="figures from benchmark results: force-trace (Fig. 4)")
    ps = p.add_subparsers(dest="plot", required=True, metavar="PLOT")
    ft = ps.add_parser("force-trace", help="Fig. 4: one straightening trial's wrist forces")
    ft.add_argument("results", help="a table3*.jsonl file")
    ft.add_argument("--trial", type=int, required=True, help="the trial's scene seed")
    ft.add_argument("--rule", default="force_jump", help="its stop rule (default force_jump)")
    ft.add_argument("--out", default="fig4.png", help="PNG to write (default fig4.png)")
    ft.set_defaults(func=_force_trace)


def _force_trace(a: argparse.Namespace) -> None:
    from cablesort.plots import load_trial, plot_force_trace

    path = plot_force_trace(load_trial(a.results, a.trial, a.rule), a.out)
    print(f"-> {path}")
