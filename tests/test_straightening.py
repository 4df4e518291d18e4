"""A straightening trial in the physics, end to end through the Table III bench and Fig. 4:
the force-jump rule stops where the cable goes taut; a pull far past it fails by the physics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cablesort.bench.table3 import bench_table3, format_table3
from cablesort.control.straighten import FixedDistanceCfg, RuleCfgs
from cablesort.straightening import StraightenCfg

SEED = 2  # a test seed whose planned pair leaves ~27 mm of slack on a thin, soft cable


def _bench(out, cfg):
    rules = ("force_jump", "fixed_distance")
    return bench_table3(out, trials=1, seed_start=SEED, rules=rules, cfg=cfg, progress=False)


@pytest.fixture(scope="module")
def table3(tmp_path_factory):
    out = tmp_path_factory.mktemp("t3")
    cfg = StraightenCfg(rules=RuleCfgs(fixed_distance=FixedDistanceCfg(distance=0.10)))
    summary = _bench(out, cfg)
    rows = {
        json.loads(x)["rule"]: json.loads(x)
        for x in (out / "table3.jsonl").read_text().splitlines()
    }
    return out, summary, rows, cfg


def test_force_jump_stops_where_the_cable_goes_taut(table3):
    _, _, rows, cfg = table3
    r = rows["force_jump"]
    assert r["lifted"] and r["stop_reason"] == "event"
    assert 15 < r["slack_mm"] < 40
    tr = r["trace"]
    ten, pulled = np.array(tr["tension"]), np.array(tr["pulled"])
    taut = pulled[np.argmax(ten > 2.0)]  # full extension: the span's true tension passes 2 N
    assert abs(r["pull_mm"] - taut) < 3.0
    assert r["pull_mm"] < r["slack_mm"] + 3.0
    assert r["sag_lift_mm"] > 15 and r["sag_mm"] <= 1000 * cfg.sag_max
    assert r["peak_tension"] < cfg.tension_max and max(r["slip_mm"].values()) < 10
    assert r["straightened"] and r["reason"] in ("ok", "not_placed")
    # released: the fingers are off the cable and it lies still where it was laid
    assert r["finger_touch"] is False and r["rest_speed_mm_s"] < 10
    assert r["task"] == (r["straightened"] and r["placed"])


def test_a_pull_far_past_taut_fails_by_the_physics(table3):
    _, _, rows, cfg = table3
    r = rows["fixed_distance"]
    assert r["stop_reason"] == "event" and r["pull_mm"] >= 95
    assert r["slack_mm"] == rows["force_jump"]["slack_mm"]  # the same lifted cable
    assert not r["straightened"]
    assert r["reason"] in ("over_tension", "slipped", "let_go")
    assert r["peak_tension"] >= cfg.tension_max or max(r["slip_mm"].values()) >= 10


def test_replaying_force_jump_on_the_longer_pull_finds_the_same_stop(table3):
    # the same lifted cable and noise stream: until force_jump stops, both pulls are identical
    from cablesort.control.straighten import ForceJump, replay

    _, _, rows, cfg = table3
    long, fj = rows["fixed_distance"]["trace"], rows["force_jump"]["trace"]
    k = replay(ForceJump(cfg.rules.force_jump), long, cfg.stretch.max_pull)
    assert k == fj["hold_from"] - 1
    assert long["pulled"][k] == pytest.approx(rows["force_jump"]["pull_mm"], abs=0.05)


def test_the_bench_summary_resume_and_fig4(table3, tmp_path):
    out, summary, rows, cfg = table3
    assert summary["force_jump"]["n"] == 1 and summary["fixed_distance"]["n"] == 1
    assert summary["force_jump"]["straighten"] == 1.0
    assert summary["fixed_distance"]["straighten"] == 0.0
    assert "Table III" in format_table3(summary)
    again = _bench(out, cfg)  # resumes: nothing left to run
    assert len((out / "table3.jsonl").read_text().splitlines()) == 2
    assert again["force_jump"] == summary["force_jump"]
    from cablesort.plots import load_trial, plot_force_trace

    png = plot_force_trace(load_trial(out / "table3.jsonl", SEED), tmp_path / "fig4.png")
    assert png.stat().st_size > 10_000
