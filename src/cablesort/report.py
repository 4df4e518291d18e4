"""``cablesort report DIR``: whatever results DIR holds, as one Markdown and one self-contained
HTML report.

It reads the benches' summaries (``table1*.summary.json``, ``table2.summary.json``,
``table3*.summary.json``, ``table4.summary.json``, ``table4.episodes.summary.json``,
``robustness.*.json``, ``[real/]real.*.json``, ``sim_speed*.json``, ``[*/[*/]]seg_speed.json``,
``[*/[*/]]compare.json``),
their row files for the failure chart and the force traces, and the pictures in ``DIR/fig3``
and ``DIR/fig4``. Each table puts the paper's numbers beside ours with 95 % Wilson intervals.
The Markdown links its pictures from ``<out stem>_assets/``; the HTML carries them inline
(base64), so it can be mailed as one file. Nothing is recomputed: a report of a results folder
says what its files say.
"""

from __future__ import annotations

import base64
import html
import json
import platform
import subprocess
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cablesort
from cablesort.errors import SpecError
from cablesort.io import atomic_write_bytes, ensure_writable_dir

__all__ = ["Report", "build_report"]


@dataclass
class Report:
    """An ordered list of blocks, rendered to Markdown and HTML alike.

    Each block is ``("h", level, text)``, ``("p", text)``, ``("table", header, rows)`` or
    ``("img", path, caption, width_px)``.
    """

    title: str
    blocks: list[tuple[Any, ...]] = field(default_factory=list)

    def h(self, text: str, level: int = 2) -> None:
        self.blocks.append(("h", level, text))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.blocks.append(("table", header, rows))

    def img(self, path: Path, caption: str, width: int = 640) -> None:
        self.blocks.append(("img", Path(path), caption, width))

    def markdown(self, assets_rel: Path, assets: Path) -> str:
        """Markdown; pictures are copied into ``assets`` and linked as ``assets_rel/<name>``."""
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "table":
                out.append("| " + " | ".join(b[1]) + " |")
                out.append("|" + "---|" * len(b[1]))
                out += ["| " + " | ".join(r) + " |" for r in b[2]]
                out.append("")
            else:
                _, path, caption, _ = b
                target = assets / path.name
                if path.resolve() != target.resolve():
                    atomic_write_bytes(target, path.read_bytes())
                out += [
                    f"![{caption}]({(assets_rel / path.name).as_posix()})",
                    "",
                    f"*{caption}*",
                    "",
                ]
        return "\n".join(out)

    def html(self) -> str:
        """A self-contained HTML page (pictures inline)."""
        e = html.escape
        body = [f"<h1>{e(self.title)}</h1>"]
        for b in self.blocks:
            if b[0] == "h":
                body.append(f"<h{b[1]}>{e(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                body.append(f"<p>{_inline(b[1])}</p>")
            elif b[0] == "table":
                head = "".join(f"<th>{e(c)}</th>" for c in b[1])
                rows = "".join(
                    "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in b[2]
                )
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            else:
                _, path, caption, width = b
                kind = "jpeg" if path.suffix.lower() in (".jpg", ".jpeg") else "png"
                data = base64.b64encode(path.read_bytes()).decode()
                body.append(
                    f'<figure><img src="data:image/{kind};base64,{data}" '
                    f'style="max-width:{width}px;width:100%" alt="{e(caption)}">'
                    f"<figcaption>{e(caption)}</figcaption></figure>"
                )
        style = (
            "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
            "color:#222}table{border-collapse:collapse;margin:1em 0;font-size:14px}"
            "th,td{border:1px solid #ccc;padding:4px 8px;text-align:left}th{background:#f2f2f2}"
            "figure{display:inline-block;margin:0.5em;vertical-align:top}"
            "figcaption{font-size:13px;color:#555;max-width:640px}code{background:#f4f4f4}"
        )
        return (
            f"<!doctype html><html><head><meta charset='utf-8'><title>{e(self.title)}</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>"
        )


def _inline(text: str) -> str:
    """Escape, then render ``code`` and **bold** spans."""
    import re

    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", t)


def _ci(s: dict[str, Any], k: str, ci_key: str = "ci95") -> str:
    v = s.get(k)
    if v is None:
        return "–"
    ci = s.get(ci_key, {}).get(k)
    return f"{v:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else f"{v:.2f}"


def _num(v: Any, fmt: str = ".2f") -> str:
    return "–" if v is None else format(v, fmt)


def _load(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _rows(path: Path) -> list[dict[str, Any]]:
    out = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:
                continue
    return out


def _variant(stem: str, base: str) -> str:
    """A result file's variant in words: ``table3.flat.fastseg.errors-none`` → ``flat pad,
    fastseg masks, no errors``; the defaults (true masks, realistic errors, and for Table III
    the eagle claw) are named too."""
    parts = [x for x in stem[len(base) :].split(".") if x]
    pad = "flat pad" if "flat" in parts else "eagle claw"
    errors = next((x.removeprefix("errors-") for x in parts if x.startswith("errors-")), None)
    masks = next(
        (x for x in parts if x not in ("flat", "fit") and not x.startswith("errors-")), "true"
    )
    words = [f"{masks} masks", "realistic errors" if errors is None else f"errors {errors}"]
    words += ["footprint-fitted placement"] if "fit" in parts else []
    return ", ".join(([pad] if base == "table3" else []) + words)


# ----------------------------------------------------------------------------- sections


def _table1(rep: Report, root: Path) -> list[tuple[str, dict[str, int]]]:
    from cablesort.bench.table1 import PAPER_TABLE1

    bars = []
    files = sorted(root.glob("table1*.summary.json"), key=lambda f: (len(f.name), f.name))
    if not files:
        return bars
    rep.h("Table I: grasp, lift 10 cm, move 10 cm")
    rep.p(
        "Rates over all trials, 95 % Wilson intervals in brackets. Variants: the masks planned "
        "on and the perception-to-action error preset."
    )
    rows = []
    for f in files:
        s = _load(f) or {}
        v = _variant(f.name.removesuffix(".summary.json"), "table1")
        for pad in ("flat", "eagle_claw"):
            if pad not in s:
                continue
            p = PAPER_TABLE1[pad]
            rows.append(
                [v, pad]
                + [x for k in ("grasp", "lift", "move") for x in (f"{p[k]:.2f}", _ci(s[pad], k))]
                + [str(s[pad].get("n", "–"))]
            )
            bars.append((f"table1 {v} {pad}", s[pad].get("reasons", {})))
    head = [f"{k} ({w})" for k in ("grasp", "lift", "move") for w in ("paper", "ours")]
    rep.table(["variant", "pad", *head, "n"], rows)
    return bars


def _table2(rep: Report, root: Path) -> None:
    from cablesort.bench.table2 import PAPER_TABLE2

    s = _load(root / "table2.summary.json")
    if not s:
        return
    rep.h("Table II: segmentation (validation images)")
    rep.p("FPS: end-to-end `predict` on the hardware named in each row (the paper's on its GPU).")
    rows = [
        [f"{k} (paper)", f"{a:.2f}", f"{b:.2f}", f"{c:.2f}", "–", f"{d:.2f}", "paper's GPU"]
        for k, (a, b, c, d) in PAPER_TABLE2.items()
    ]
    for name, m in s.items():
        if not isinstance(m, dict) or "sem_iou" not in m:
            continue
        rows.append(
            [
                name,
                _num(m.get("sem_iou")),
                _num(m.get("inst_miou")),
                _num(m.get("f1")),
                _num(m.get("ap")),
                _num(m.get("fps"), ".1f"),
                str(m.get("hardware", "")),
            ]
        )
    rep.table(["model", "SemIoU", "InstmIoU", "F1", "mask AP", "FPS", "hardware"], rows)


def _segmentation_extra(rep: Report, root: Path) -> None:
    """Robustness to photo-like changes (``robustness.<model>.json``) and real photos
    (``real.<model>.json``): InstmIoU per change, and per photo folder."""
    rob = sorted(root.glob("robustness.*.json"))
    if rob:
        rep.h("Segmentation under photo-like changes (InstmIoU)")
        rep.p("`cablesort bench robustness`: the validation images put through one change each.")
        loaded = [(p.stem.split(".", 1)[1], _load(p) or {}) for p in rob]
        changes = sorted(
            {k for _, d in loaded for k, v in d.items() if isinstance(v, dict) and "inst_miou" in v}
        )
        changes.sort(key=lambda k: (k != "clean", k != "grey", k))
        rows = [
            [name, *(_num((d.get(k) or {}).get("inst_miou"), ".3f") for k in changes)]
            for name, d in loaded
        ]
        rep.table(["model", *changes], rows)
    real = sorted(root.glob("real.*.json")) + sorted(root.glob("real/real.*.json"))
    if real:
        rep.h("Real photos")
        rep.p(
            "`cablesort bench real`: InstmIoU / SemIoU / F1 per photo folder, and grouping "
            "InstmIoU (predicted masks cut to the true foreground: telling cables apart, "
            "whatever the boundary). The photos are not part of this folder."
        )
        rows = []
        for p in real:
            d = _load(p) or {}
            for k, v in d.items():
                if isinstance(v, dict) and "inst_miou" in v:
                    rows.append(
                        [
                            str(d.get("model", p.stem)),
                            k,
                            _num(v.get("inst_miou"), ".3f"),
                            _num(v.get("sem_iou"), ".3f"),
                            _num(v.get("f1"), ".3f"),
                            _num(v.get("grouping_miou"), ".3f"),
                            _num(v.get("fps"), ".1f"),
                            str(v.get("n_images", "")),
                        ]
                    )
        rep.table(
            ["model", "folder", "InstmIoU", "SemIoU", "F1", "grouping", "FPS", "photos"], rows
        )


def _table3(rep: Report, root: Path) -> list[tuple[str, dict[str, int]]]:
    from cablesort.bench.table3 import PAPER_TABLE3

    bars = []
    files = sorted(root.glob("table3*.summary.json"), key=lambda f: (len(f.name), f.name))
    if not files:
        return bars
    rep.h("Table III: straightening stop rules")
    rep.p(
        "Straighten, placed and task over all trials; sag: mean vertical sag after the hold "
        "of the trials still held (mm)."
    )
    rows = []
    for f in files:
        s = _load(f) or {}
        v = _variant(f.name.removesuffix(".summary.json"), "table3")
        for rule, p in PAPER_TABLE3.items():
            if rule not in s:
                continue
            r = s[rule]
            rows.append(
                [
                    v,
                    rule,
                    f"{p['straighten']:.2f}",
                    _ci(r, "straighten"),
                    f"{p['sag_mm']:.1f}",
                    _num(r.get("sag_mm"), ".1f"),
                    _ci(r, "placed"),
                    _ci(r, "task"),
                    str(r.get("n", "–")),
                ]
            )
            bars.append((f"table3 {v} {rule}", r.get("reasons", {})))
    rep.table(
        [
            "variant",
            "rule",
            "straighten (paper)",
            "straighten (ours)",
            "sag mm (paper)",
            "sag mm (ours)",
            "placed",
            "task",
            "n",
        ],
        rows,
    )
    return bars


def _table4(rep: Report, root: Path) -> list[tuple[str, dict[str, int]]]:
    from cablesort.bench.table4 import PAPER_TABLE4

    bars = []
    s = _load(root / "table4.summary.json")
    if s:
        rep.h("Table IV: the whole system, one pick per trial")
        rep.p(
            "Grasp (lifted), straighten and task over all trials. The paper's system segments "
            "with Mask2Former: its row is shown beside `full` (our shipped fastseg) and "
            "`mask2former`."
        )
        from cablesort.presets import PRESETS

        rows = []
        order = [c for c in PRESETS if c in s] + sorted(c for c in s if c not in PRESETS)
        for c in order:
            r = s[c]
            if not isinstance(r, dict) or "ci95" not in r:
                continue
            p = PAPER_TABLE4.get(c, {})

            preset = s.get("presets", {}).get(c, {})
            rows.append(
                [
                    c,
                    f"{preset.get('masks', '?')} + {preset.get('pad', '?')} + "
                    f"{preset.get('rule', '?')}",
                    *[
                        x
                        for k in ("grasp", "straighten", "task")
                        for x in (f"{p[k]:.2f}" if k in p else "–", _ci(r, k))
                    ],
                    str(r.get("n", "–")),
                    f"{_num(r.get('sim_time_mean_s'), '.1f')} / "
                    f"{_num(r.get('sim_time_max_s'), '.1f')}",
                ]
            )
            bars.append((f"table4 {c}", r.get("reasons", {})))
        head = [f"{k} ({w})" for k in ("grasp", "straighten", "task") for w in ("paper", "ours")]
        rep.table(["config", "masks + pad + rule", *head, "n", "sim s mean/max"], rows)
    e = _load(root / "table4.episodes.summary.json")
    if e:
        rep.h("Whole sorting episodes", 3)
        rows = []
        for c, r in e.items():
            if not isinstance(r, dict) or "cleared" not in r:
                continue
            rows.append(
                [
                    c,
                    f"{r['cleared']:.2f} [{r['cleared_ci95'][0]:.2f}, {r['cleared_ci95'][1]:.2f}]",
                    f"{r['sorted_per_episode']} ({r['sorted_share']:.0%})",
                    f"{r['picks_per_episode']}",
                    f"{r['picks_lifted']} / {r['picks_placed']} of {r['picks']}",
                    str(r.get("dragged")),
                    str(r["n"]),
                    ", ".join(f"{k} {v}" for k, v in r.get("ends", {}).items()),
                ]
            )
        rep.table(
            [
                "config",
                "scene cleared",
                "sorted / episode",
                "picks / episode",
                "lifted / placed",
                "dragged",
                "n",
                "ends",
            ],
            rows,
        )
    return bars


def _failure_chart(bars: list[tuple[str, dict[str, int]]], out: Path) -> Path | None:
    """One horizontal stacked bar per (bench, variant): its trials by reason."""
    bars = [(k, v) for k, v in bars if v]
    if not bars:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reasons = [r for r, _ in Counter(k for _, v in bars for k in v).most_common()]
    reasons = ["ok"] + [r for r in reasons if r != "ok"] if "ok" in reasons else reasons
    palette = [  # no greens: green is "ok"
        "#1f77b4", "#ff7f0e", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
        "#bcbd22", "#17becf", "#aec7e8", "#ffbb78", "#ff9896", "#c5b0d5", "#c49c94",
        "#f7b6d2", "#c7c7c7", "#dbdb8d", "#9edae5",
    ]  # fmt: skip

    def colour(j: int, r: str) -> str:
        return "#4caf50" if r == "ok" else palette[j % len(palette)]

    fig, ax = plt.subplots(figsize=(9, 0.32 * len(bars) + 1.6), dpi=110)
    for i, (_, counts) in enumerate(bars):
        n = sum(counts.values())
        left = 0.0
        for j, r in enumerate(reasons):
            w = counts.get(r, 0) / n
            if w:
                ax.barh(i, w, left=left, color=colour(j, r))
                left += w
    ax.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("share of trials")
    handles = [plt.Rectangle((0, 0), 1, 1, color=colour(j, r)) for j, r in enumerate(reasons)]
    ax.legend(handles, reasons, fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.1))
    ax.set_title("Where trials end, per bench and variant", fontsize=10)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def _figures(rep: Report, root: Path, assets: Path, n_traces: int) -> None:
    fig3 = sorted((root / "fig3").glob("*.jpg"))[:2]
    fig4 = sorted((root / "fig4").glob("*.png"))
    traces = []
    rows = [r for r in _rows(root / "table3.jsonl") if r.get("trace") and r.get("lifted")]
    rows = [r for r in rows if r.get("rule") == "force_jump"][:n_traces]
    if fig3 or fig4 or rows:
        rep.h("Figures")
    for f in fig3:
        rep.img(
            f, f"Fig. 3 style panels, image {f.stem}: masks, centerlines, crossings, grasp pair"
        )
    for f in fig4:
        rep.img(f, f"Fig. 4 style force trace: scene {f.stem}", 560)
    if rows:
        from cablesort.plots import plot_force_trace

        for r in rows:
            p = assets / f"trace_{r['seed']}_{r['rule']}.png"
            traces.append(plot_force_trace(r, p))
            rep.img(
                p,
                f"Trace thumbnail, scene {r['seed']} ({r['rule']}): {r.get('reason')}, "
                f"sag {r.get('sag_mm')} mm",
                300,
            )


def _speed(rep: Report, root: Path) -> None:
    import statistics

    files = sorted(root.glob("sim_speed*.json"))
    jobs = []
    for f in sorted(root.glob("table*.jsonl")):
        # one job = one seed's rows sharing a wall time; runs of other variants are their own
        made: dict[tuple[Any, float], set[str]] = {}
        for r in _rows(f):
            if r.get("job_wall_s"):
                v = r.get("config") or r.get("rule") or r.get("pad") or "?"
                made.setdefault((r.get("seed"), r["job_wall_s"]), set()).add(str(v))
        by_kind: dict[str, list[float]] = {}
        for (_, wall), variants in made.items():
            by_kind.setdefault(" + ".join(sorted(variants)), []).append(wall)
        for kind, walls in sorted(by_kind.items()):
            jobs.append([f.name, kind, str(len(walls)), f"{statistics.median(walls):.1f}"])
    _seg_speed(rep, root)
    _compare(rep, root)
    if not files and not jobs:
        return
    rep.h("Simulation speed")
    if jobs:
        rep.p("Wall time of one scene's job (all its variants) in one worker:")
        rep.table(["file", "variants per job", "jobs timed", "median wall s per job"], jobs)
    for f in files:
        s = _load(f) or {}
        rep.p(
            f"`{f.name}` ({s.get('hardware', '?')}, {'with' if s.get('robot') else 'without'} "
            "the arms; one core):"
        )
        rep.table(
            ["cables", "vertices", "ms per step", "× real time", "scenes"],
            [
                [
                    str(r["n_cables"]),
                    f"{r['n_vertices']:.0f}",
                    f"{r['ms_per_step']:.2f}",
                    f"{r['rtf']:.2f}",
                    str(r["n_scenes"]),
                ]
                for r in s.get("rows", [])
            ],
        )


def _down_two(root: Path, name: str) -> list[Path]:
    """The files called ``name`` in ``root`` and up to two folders below it, sorted per depth."""
    return [f for pat in (name, f"*/{name}", f"*/*/{name}") for f in sorted(root.glob(pat))]


def _seg_speed(rep: Report, root: Path) -> None:
    """``seg_speed.json`` files (``cablesort bench seg-speed``) here and two folders down."""
    from cablesort.bench.seg_speed import pipeline_order

    files = _down_two(root, "seg_speed.json")
    if not files:
        return
    rep.h("Segmentation speed")
    for f in files:
        s = _load(f) or {}
        shape = s.get("image_shape") or ["?", "?"]
        rep.p(
            f"`{f.relative_to(root)}`: {s.get('n_images', '?')} images ({shape[1]}x{shape[0]}), "
            f"median of {s.get('rounds', '?')} rounds, {s.get('hardware', '?')}:"
        )
        rep.table(
            ["model", "ms per image", "FPS", "stages, ms per image"],
            [
                [
                    m,
                    f"{r['ms_per_image']:.1f}",
                    f"{r['fps']:.2f}",
                    ", ".join(f"{k} {v:.1f}" for k, v in pipeline_order(m, r.get("stages", {}))),
                ]
                for m, r in s.get("models", {}).items()
            ],
        )


def _compare(rep: Report, root: Path) -> None:
    """``compare.json`` files (``cablesort bench compare``) here and two folders down."""
    from cablesort.bench.stats import METRICS

    files = _down_two(root, "compare.json")
    if not files:
        return
    rep.h("Segmenters compared on the same images")
    rep.p(
        "Each value with its 95 % bootstrap interval over images; each difference from the first "
        "model with a paired interval (the same resampled images; * : the interval excludes 0)."
    )

    def cell(v: list, star: bool = False) -> str:
        mark = " *" if star and (v[1] > 0 or v[2] < 0) else ""
        return f"{v[0]:.4f} [{v[1]:.4f}, {v[2]:.4f}]{mark}"

    for f in files:
        s = _load(f) or {}
        models = s.get("models", [])
        if not models:
            continue
        rep.p(
            f"`{f.relative_to(root)}`: {s.get('n_images', '?')} images of `{s.get('data', '?')}` "
            f"({s.get('perturb', '?')}), {s.get('n_boot', '?')} resamples:"
        )
        rows = [[m["label"], *(cell(m[k]) for k in METRICS)] for m in models]
        rows += [
            [f"{d['label']} − first", *(cell(d[k], True) for k in METRICS)]
            for d in s.get("vs_first", [])[1:]
        ]
        rep.table(["model", *METRICS], rows)


SHOWN_WEIGHTS = ("fastseg.pt", "fastseg-mono.pt")
"""The shipped files whose hashes the report's environment table shows (every summary records
all of them: ``bench.environment.shipped_weights``)."""


def _environment(rep: Report, root: Path) -> None:
    import importlib.metadata as md

    def version(pkg: str) -> str:
        try:
            return md.version(pkg)
        except md.PackageNotFoundError:
            return "not installed"

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    files = sorted(
        [
            *root.glob("*.summary.json"),
            *root.glob("*/*.summary.json"),
            *root.glob("robustness.*.json"),
            *root.glob("real/*.json"),
        ]
    )
    measured = {f: _environments(_load(f)) for f in files}
    hardware = sorted({hw for envs in measured.values() for _, hw, _ in envs if hw})
    rep.h("Hardware and versions")
    rep.table(
        ["what", "value"],
        [
            ["results measured on", ", ".join(hardware) or "not recorded"],
            [
                "report built on",
                f"{platform.machine()} {platform.system()}, Python {platform.python_version()}",
            ],
            ["cablesort", cablesort.__version__],
            ["mujoco", version("mujoco")],
            ["torch", version("torch")],
            ["numpy", version("numpy")],
            ["git commit of DIR", commit or "not a git checkout"],
        ],
    )
    rows = []
    for f, envs in measured.items():
        name = f"`{f.relative_to(root)}`"
        for key, _, env in envs or [("", "", None)]:
            pk = (env or {}).get("packages", {})
            w = (env or {}).get("weights", {})
            rows.append(
                [f"{name} {key}".strip(), str(env.get("cpu")) if env else "not recorded"]
                + [str(pk.get(k, "")) for k in ("cablesort", "mujoco", "numpy", "torch")]
                + [" / ".join(w.get(f, "–")[:7] for f in SHOWN_WEIGHTS) if w else ""]
            )
    if rows:
        rep.p(
            "Where each summary was measured (summaries written before 0.10.0 did not record "
            "it; physics episodes can change with the MuJoCo and numpy builds and the CPU; "
            "the shipped weights by the first digits of their SHA-256, recorded since 0.24.0):"
        )
        rep.table(
            ["summary", "CPU", "cablesort", "mujoco", "numpy", "torch", " / ".join(SHOWN_WEIGHTS)],
            rows,
        )


def _environments(s: object) -> list[tuple[str, str, dict | None]]:
    """(row key, hardware, environment) of a summary: its own, or per row (Table II and the
    structure bench keep one per model)."""

    def recorded(d: object) -> bool:
        return isinstance(d, dict) and ("hardware" in d or "environment" in d)

    def entry(key: str, d: dict) -> tuple[str, str, dict | None]:
        env = d.get("environment")
        return key, str(d.get("hardware") or ""), env if isinstance(env, dict) else None

    if not isinstance(s, dict):
        return []
    if recorded(s):
        return [entry("", s)]
    return [entry(k, v) for k, v in s.items() if recorded(v)]


def build_report(
    root: str | Path, out: str | Path | None = None, n_traces: int = 4
) -> tuple[Path, Path]:
    """Write ``out`` (Markdown, default ``DIR/report.md``) and the same stem ``.html``.

    Raises:
        SpecError: DIR does not exist or holds no result this report knows.
    """
    root = Path(root)
    if not root.is_dir():
        raise SpecError("DIR", f"no such folder: {root}")
    md_path = Path(out) if out is not None else root / "report.md"
    ensure_writable_dir(md_path.parent)
    assets = ensure_writable_dir(md_path.parent / f"{md_path.stem}_assets")
    rep = Report(f"CableSort results: {root.resolve().name}")
    rep.p(
        "Built by `cablesort report` from the files in this folder; every number is read "
        "from a bench's summary, nothing is recomputed. Rates with 95 % Wilson intervals."
    )
    bars = _table1(rep, root)
    _table2(rep, root)
    _segmentation_extra(rep, root)
    bars += _table3(rep, root)
    bars += _table4(rep, root)
    if not rep.blocks[1:]:
        raise SpecError("DIR", f"{root} holds no table1/2/3/4 summary")
    chart = _failure_chart(bars, assets / "failures.png")
    if chart is not None:
        rep.h("Where trials fail")
        rep.img(
            chart, "Trials by the reason they ended, per bench and variant ('ok' in green)", 900
        )
    _figures(rep, root, assets, n_traces)
    _speed(rep, root)
    _environment(rep, root)
    rel = Path(assets.name)
    atomic_write_bytes(md_path, rep.markdown(rel, assets).encode())
    html_path = md_path.with_suffix(".html")
    atomic_write_bytes(html_path, rep.html().encode())
    return md_path, html_path
