"""A sorting episode on a tiny two-cable scene runs to its end, every step's outcome recorded
and read from the physics."""

from __future__ import annotations

import numpy as np

from cablesort.episode import EpisodeCfg, run_episode, sorted_cables
from cablesort.straightening import StraightenCfg

SEED = 11  # a test seed with two cables


def test_an_episode_on_two_cables_runs_to_its_end():
    lines: list[str] = []
    rec = run_episode(SEED, None, EpisodeCfg(max_steps=4), progress=lines.append)
    assert rec["n_cables"] == 2 and 1 <= len(rec["steps"]) <= 4
    assert len(lines) == len(rec["steps"]) == len(rec["traces"])
    for k, s in enumerate(rec["steps"]):
        assert s["step"] == k and s["reason"]
        assert not s["placed"] or s["lifted"]  # flags stay ordered
        assert not s["lifted"] or s["grasp"]
        assert set(s["sorted_after"]) <= {0, 1}
        assert (rec["traces"][k] is not None) == s["lifted"]  # a lifted cable was stretched
        assert set(s["moved_mm"]) == {"0", "1"} and s["moved_mm"][str(s["target"])] >= 0
        assert s["target"] not in s["dragged"]
        assert s["fell_back"] == (s["lifted"] and s["target"] not in s["sorted_after"])
    assert rec["sorted"] == rec["steps"][-1]["sorted_after"]
    assert rec["n_sorted"] == len(rec["sorted"]) and rec["cleared"] == (rec["n_sorted"] == 2)
    assert rec["end"] in ("sorted", "max_steps") or rec["end"].startswith(
        ("no_graspable", "gave_up")
    )
    assert rec["cleared"] == (rec["end"] == "sorted")


def test_sorted_cables_counts_vertices_in_the_region():
    class _W:
        n_cables = 2

        def cable_vertices(self, i):
            import numpy as np

            x = np.linspace(-0.2, 0.2, 10)
            y = np.full(10, 0.3 if i == 0 else 0.0)
            return np.c_[x, y, np.zeros(10)]

    assert sorted_cables(_W(), (-0.45, 0.25, 0.45, 0.42), 0.9) == [0]


def test_a_failed_grasp_is_retried_on_a_new_observation_away_from_the_failed_points():
    # the jaws close 3 cm above the believed table: no pick can hold the cable
    cfg = EpisodeCfg(
        max_steps=3, max_failed_in_row=2, straighten=StraightenCfg(descend_depth=-0.03)
    )
    observed: list[int] = []
    plans: list[np.ndarray] = []

    def on_plan(k, rgb, structure, plan):
        observed.append(k)
        plans.append(plan.xyz[:, :2].copy())

    rec = run_episode(SEED, None, cfg, on_plan=on_plan)
    assert [s["reason"] for s in rec["steps"]] == ["missed", "missed"]
    assert rec["end"].startswith("gave_up") and rec["n_sorted"] == 0
    assert observed == [0, 1]  # the retry planned on a new camera image
    gap = np.linalg.norm(plans[1][:, None] - plans[0][None], axis=-1).min()
    assert gap >= 0.03 - 1e-9  # GraspCfg.avoid_margin from the failed pair
