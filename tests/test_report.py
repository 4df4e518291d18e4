"""``cablesort report`` turns the committed results into one Markdown and one self-contained
HTML, and refuses a folder with nothing to report."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from cablesort.errors import SpecError
from cablesort.report import build_report

RESULTS = Path(__file__).parents[1] / "results"


def test_the_report_of_the_committed_results(tmp_path):
    md, html = build_report(RESULTS, tmp_path / "r.md", n_traces=1)
    text = md.read_text()
    for section in ("Table I", "Table II", "Table III", "Where trials fail", "Hardware"):
        assert f"## {section}" in text
    assert "## Segmentation under photo-like changes" in text
    grey = json.loads((RESULTS / "robustness.fastseg.json").read_text())["grey"]["inst_miou"]
    assert f"{grey:.3f}" in text  # the greyscale row, read from its file
    real = json.loads((RESULTS / "real" / "real.fastseg_geo.json").read_text())["S1"]
    assert "## Real photos" in text and f"{real['grouping_miou']:.3f}" in text
    assert "0.82" in text  # the paper's eagle-claw grasp rate sits beside ours
    speed = json.loads((RESULTS / "seg-speed" / "classic-val" / "seg_speed.json").read_text())
    geo = speed["models"]["fastseg+geo"]
    assert (
        "## Segmentation speed" in text and f"| fastseg+geo | {geo['ms_per_image']:.1f} |" in text
    )
    cmp = json.loads((RESULTS / "compare" / "ck2-classic" / "compare.json").read_text())
    d = cmp["vs_first"][1]["inst_miou"]
    assert "## Segmenters compared on the same images" in text
    assert f"{d[0]:.4f} [{d[1]:.4f}, {d[2]:.4f}]" in text  # a paired difference, from its file
    # each summary's environment, or that it did not record one
    assert "| `table4.summary.json` | not recorded |" in text
    env = json.loads((RESULTS / "real" / "real.fastseg_geo.json").read_text())["environment"]
    assert (
        f"| `real/real.fastseg_geo.json` | {env['cpu']} | {env['packages']['cablesort']} |" in text
    )
    for link in re.findall(r"\]\((r_assets/[^)]+)\)", text):
        assert (tmp_path / link).stat().st_size > 1000  # every picture it links exists
    page = html.read_text()
    assert page.count("data:image/") == text.count("![")  # the HTML carries them inline
    assert "<table>" in page and "r_assets/" not in page


def test_a_folder_without_results_is_a_clear_error(tmp_path):
    with pytest.raises(SpecError, match="no table1/2/3/4 summary"):
        build_report(tmp_path)
    with pytest.raises(SpecError, match="no such folder"):
        build_report(tmp_path / "missing")


def test_the_report_names_the_shipped_weights_a_summary_was_made_with(tmp_path):
    """Since 0.24.0 every summary's environment holds the shipped files' digests; the report's
    environment table shows those of the two fastseg checkpoints."""
    from cablesort.bench.environment import shipped_weights

    (tmp_path / "real").mkdir()
    (tmp_path / "table2.summary.json").write_text((RESULTS / "table2.summary.json").read_text())
    real = json.loads((RESULTS / "real" / "real.fastseg_geo.json").read_text())
    weights = shipped_weights()
    real["environment"]["weights"] = weights
    (tmp_path / "real" / "real.fastseg_geo.json").write_text(json.dumps(real))
    text = build_report(tmp_path, tmp_path / "r.md", n_traces=0)[0].read_text()
    shown = f"{weights['fastseg.pt'][:7]} / {weights['fastseg-mono.pt'][:7]}"
    row = next(line for line in text.splitlines() if line.startswith("| `real/real.fastseg_geo"))
    assert row.endswith(f"| {shown} |")
    assert "fastseg.pt / fastseg-mono.pt" in text
