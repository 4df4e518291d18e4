"""A sorting episode on a tiny two-cable scene runs to its end, every step's outcome recorded
and read from the physics."""

from __future__ import annotations

from cablesort.episode import EpisodeCfg, run_episode, sorted_cables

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
