"""``cablesort demo``: pixels to physics on one scene, with a learning-free segmenter (fast)."""

from __future__ import annotations

import json

import pytest

from cablesort.demo import run_demo
from cablesort.errors import SpecError


def test_demo_runs_the_pipeline_and_writes_every_stage(tmp_path):
    rec = run_demo(seed=3, out=tmp_path, model="classical")
    for name in ("scene.png", "segmentation.png", "plan.png", "demo.json"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "demo.json").read_text())["seed"] == 3
    assert rec["n_instances"] >= 1
    if "trial" in rec:  # the plan found a cable: the physics ran and its flags are ordered
        t = rec["trial"]
        assert (tmp_path / "grasp.png").is_file()
        assert not t["placed"] or (t["lifted"] and (tmp_path / "place.png").is_file())
        assert not t["straightened"] or t["lifted"]
        assert not t["lifted"] or t["grasp"]
        assert not t["lifted"] or (tmp_path / "force_trace.png").is_file()
        assert rec["failure"] == t["failure"]
    else:
        assert rec["failure"].startswith(("no_plan", "target_not_a_cable"))


def test_demo_with_a_missing_checkpoint_fails_before_any_physics(tmp_path):
    with pytest.raises(SpecError, match="^--checkpoint"):
        run_demo(seed=3, out=tmp_path, checkpoint=str(tmp_path / "nope.pt"))
    assert not (tmp_path / "scene.png").exists()
