"""Table IV's presets build, differ only in what their names say, and summarize honestly."""

from __future__ import annotations

import importlib.util

import pytest

from cablesort.bench.table4 import (
    PAPER_TABLE4,
    format_episodes,
    format_table4,
    summarize_episodes,
    summarize_table4,
)
from cablesort.errors import SpecError
from cablesort.presets import PRESETS, Preset, get_preset


@pytest.mark.parametrize("name", list(PRESETS))
def test_each_preset_builds(name):
    p = get_preset(name).validate()
    cfg = p.episode_cfg(max_steps=2)
    assert cfg.rule == p.rule and cfg.errors == p.errors and cfg.straighten.pad == p.pad
    assert cfg.max_steps == 2 and p.to_dict()["name"] == name
    if p.masks == "yolov8-seg" and importlib.util.find_spec("ultralytics") is None:
        with pytest.raises(SpecError, match="ultralytics"):
            p.segmenter()
        return
    seg = p.segmenter()
    assert (seg is None) == (p.masks == "gt")
    if seg is not None:
        assert callable(seg.predict)


def test_presets_differ_from_full_only_in_what_their_names_say():
    full = get_preset("full")
    assert (full.masks, full.pad, full.rule) == ("fastseg", "eagle_claw", "force_jump")
    changed = {
        n: {
            k
            for k, v in p.to_dict().items()
            if k not in ("name", "about") and v != getattr(full, k)
        }
        for n, p in PRESETS.items()
    }
    assert changed == {
        "full": set(),
        "native_pad": {"pad"},
        "fixed_distance": {"rule"},
        "fixed_force": {"rule"},
        "yolo": {"masks"},
        "mask2former": {"masks"},
        "oracle": {"masks"},
    }
    assert set(PAPER_TABLE4) <= set(PRESETS)


def test_an_unknown_or_impossible_preset_is_a_clear_error():
    with pytest.raises(SpecError, match="one of full"):
        get_preset("fastest")
    with pytest.raises(SpecError, match="stop rule"):
        Preset("x", rule="magic").validate()
    with pytest.raises(SpecError, match="pad"):
        Preset("x", pad="suction").validate()


def test_table4_summary_counts_over_all_trials():
    rows = [
        {
            "config": "full",
            "grasp": True,
            "straighten": True,
            "placed": True,
            "task": True,
            "reason": "ok",
            "sag_mm": 2.0,
            "sim_time_trial": 31.0,
            "target_is_cable": True,
        },
        {
            "config": "full",
            "grasp": True,
            "straighten": False,
            "placed": True,
            "task": False,
            "reason": "sagging",
            "sag_mm": 9.0,
            "sim_time_trial": 45.0,
            "target_is_cable": True,
        },
        {
            "config": "full",
            "grasp": False,
            "straighten": False,
            "placed": False,
            "task": False,
            "reason": "not_lifted",
            "sim_time_trial": 14.0,
            "target_is_cable": False,
        },
        {
            "config": "full",
            "reason": "error",
            "grasp": False,
            "straighten": False,
            "placed": False,
            "task": False,
        },
    ]
    s = summarize_table4(rows, ("full",))["full"]
    assert s["n"] == 4 and s["grasp"] == 0.5 and s["straighten"] == 0.25 and s["task"] == 0.25
    assert s["ci95"]["task"][0] < 0.25 < s["ci95"]["task"][1]
    assert s["sag_mm"] == 5.5 and s["false_instance"] == 1 and s["over_budget"] == 1
    assert s["sim_time_max_s"] == 45.0 and s["reasons"]["error"] == 1
    assert "full" in format_table4({"full": s})


def test_episode_summary_counts_cleared_scenes_and_sorted_cables():
    steps = [{"lifted": True, "placed": True, "dragged": [1], "fell_back": False}]
    rows = [
        {
            "config": "full",
            "cleared": True,
            "n_sorted": 2,
            "n_cables": 2,
            "steps": steps * 2,
            "sim_time": 80.0,
            "end": "sorted",
        },
        {
            "config": "full",
            "cleared": False,
            "n_sorted": 1,
            "n_cables": 3,
            "steps": steps,
            "sim_time": 120.0,
            "end": "gave_up: 3 picks in a row not lifted",
        },
    ]
    s = summarize_episodes(rows, ("full",))["full"]
    assert s["cleared"] == 0.5 and s["sorted_per_episode"] == 1.5 and s["sorted_share"] == 0.6
    assert s["picks"] == 3 and s["dragged"] == 3 and s["ends"] == {"sorted": 1, "gave_up": 1}
    assert "cleared 0.50" in format_episodes({"full": s})


def test_the_table4_summary_covers_configs_run_in_another_venv():
    from cablesort.bench.table4 import _in_file

    done = {(10000, "yolo"): {}, (10000, "full"): {}, (10001, "mine"): {}}
    assert _in_file(done, (get_preset("oracle"),)) == ("full", "yolo", "oracle", "mine")
