"""The command reference (``docs/cli.md``), generated from the parser itself so that it cannot
drift from ``--help``: ``python -m cablesort.cli.reference > docs/cli.md`` (a test checks it)."""

from __future__ import annotations

import argparse
from functools import partial

from cablesort.cli import build_parser

__all__ = ["markdown"]

WIDTH = 100


def _walk(p: argparse.ArgumentParser, name: str):
    """(command name, parser) of ``p`` and every subcommand under it, depth first."""
    yield name, p
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _walk(sub, f"{name} {sub_name}")


def markdown() -> str:
    """Every command's ``--help`` (at a fixed width), as one Markdown page."""
    out = [
        "# Command reference",
        "",
        "Generated from the parser by `python -m cablesort.cli.reference > docs/cli.md`; the same",
        "text as `cablesort ... --help`. Every user error is one line,",
        "`cablesort: error: <field>: <problem>`, and exit status 2.",
        "",
    ]
    for name, p in _walk(build_parser(), "cablesort"):
        p.formatter_class = partial(argparse.HelpFormatter, width=WIDTH)
        out += [f"## `{name}`", "", "```", p.format_help().rstrip(), "```", ""]
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown(), end="")
