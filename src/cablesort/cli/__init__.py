"""The ``cablesort`` command line: one module per command, each a few lines calling the library.

Every command module has ``add_parser(sub)`` (its flags, documented in ``--help``) and
``run(args)``. User errors (:class:`~cablesort.errors.CableSortError`) print one line,
``cablesort: error: <field>: <problem>``, and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys

from cablesort.cli import (
    bench,
    dataset,
    demo,
    pairing,
    plan,
    plot,
    report,
    robot,
    scene,
    segment,
    train,
    tune,
)
from cablesort.errors import CableSortError

__all__ = ["main", "build_parser", "COMMANDS"]

COMMANDS = (demo, scene, dataset, segment, plan, train, tune, pairing, robot, bench, plot, report)
"""The command modules, in the order ``--help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cablesort``."""
    from cablesort import __version__

    p = argparse.ArgumentParser(
        prog="cablesort",
        description="CableSort: force-guided dual-arm sorting of stacked cables in MuJoCo.",
    )
    p.add_argument("--version", action="version", version=f"cablesort {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    for mod in COMMANDS:
        mod.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; user errors print one line and return 2."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except CableSortError as e:
        print(f"cablesort: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cablesort: interrupted (finished work is kept; rerun to resume)", file=sys.stderr)
        return 130
    return 0
