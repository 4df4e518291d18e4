"""``cablesort demo``: one sorting episode, pixels to physics, with a learning-free segmenter
(fast) and one step."""

from __future__ import annotations

import json

import pytest

from cablesort.demo import run_demo
from cablesort.errors import SpecError


def test_demo_runs_an_episode_and_writes_every_stage(tmp_path):
    rec = run_demo(seed=3, out=tmp_path, model="classical", max_steps=1, fps=2.0)
    for name in ("scene.png", "step0_plan.png", "episode.json", "episode.mp4"):
        assert (tmp_path / name).stat().st_size > 0
    saved = json.loads((tmp_path / "episode.json").read_text())
    assert saved["seed"] == 3 and len(saved["steps"]) == len(rec["steps"]) <= 1
    assert rec["video_frames"] > 10
    if rec["steps"]:  # the plan found something: the physics ran and its flags are ordered
        t = rec["steps"][0]
        assert not t["placed"] or t["lifted"]
        assert not t["straightened"] or t["lifted"]
        assert not t["lifted"] or t["grasp"]
        assert not t["lifted"] or (tmp_path / "step0_force.png").is_file()
        assert rec["end"] in ("max_steps", "sorted") or rec["end"].startswith("gave_up")
    else:
        assert rec["end"].startswith("no_graspable")


def test_demo_with_a_missing_checkpoint_fails_before_any_physics(tmp_path):
    with pytest.raises(SpecError, match="^--checkpoint"):
        run_demo(seed=3, out=tmp_path, checkpoint=str(tmp_path / "nope.pt"))
    assert not (tmp_path / "scene.png").exists()
