"""``cablesort report DIR``: the results in DIR as one Markdown and one self-contained HTML."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="turn a results folder into report.md and report.html: the paper's tables beside "
        "ours, failure chart, figures, speed, versions",
    )
    p.add_argument("dir", metavar="DIR", help="results folder (e.g. results/ or a bench --out)")
    p.add_argument("--out", default=None, help="Markdown path (default DIR/report.md)")
    p.add_argument(
        "--traces", type=int, default=4, help="force-trace thumbnails from table3.jsonl (default 4)"
    )
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    from cablesort.report import build_report

    md, html = build_report(a.dir, a.out, n_traces=a.traces)
    print(f"-> {md}, {html}")
