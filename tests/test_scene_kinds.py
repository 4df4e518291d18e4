"""The ``rich`` scene kinds: self-crossing loops with exact ground truth, shared colours, and
the classic scenes (every benchmark) drawn exactly as before."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.sim.cable import self_crossings
from cablesort.sim.scene import sample_scene, scene_preset

RICH = scene_preset("rich")


def _first(pred, seeds=range(0, 200)):
    return next(s for s in seeds if pred(sample_scene(s, RICH)))


def test_a_self_crossing_cable_has_its_crossing_in_the_ground_truth():
    from cablesort.dataset.sample import render_sample

    seed = _first(lambda sc: any(c.self_collide for c in sc.cables))
    sc = sample_scene(seed, RICH)
    loop = next(i for i, c in enumerate(sc.cables) if c.self_collide)
    assert len(self_crossings(sc.cables[loop].points[:, :2])) == 1  # drawn crossing once
    sample = render_sample(seed, RICH)
    own = [c for c in sample.crossings if c.over == c.under == loop]
    assert own, "the loop's crossing is missing from the ground truth"
    assert all(c.z_over > c.z_under + 0.5 * sc.cables[loop].diameter for c in own)
    # after settling the upper strand still lies on the lower one (the flex self-collides)
    assert all(abs(c.s_over - c.s_under) > 0.04 for c in own)


def test_shared_colours_and_classic_scenes_are_drawn_as_before():
    classic = json.loads(sample_scene(7).to_json())
    assert not any(c["self_collide"] for c in classic["cables"])
    # where the rich draw added nothing, it is the classic scene: the kinds use their own stream
    plain = _first(
        lambda sc: (
            not any(c.self_collide for c in sc.cables)
            and len({c.rgba for c in sc.cables}) == sc.n_cables
            and not sc.distractors
        )
    )
    assert sample_scene(plain, RICH).to_json() == sample_scene(plain).to_json()
    shared = _first(
        lambda sc: len({np.round(c.rgba, 1).tobytes() for c in sc.cables}) < sc.n_cables
    )
    cols = np.array([c.rgba[:3] for c in sample_scene(shared, RICH).cables])
    dist = np.linalg.norm(cols[:, None] - cols[None], axis=-1)
    assert (dist[np.triu_indices(len(cols), 1)] < 0.15).any()  # two jackets of one colour


def test_dataset_folders_keep_to_one_scene_distribution(tmp_path):
    from cablesort.dataset.writer import write_dataset

    write_dataset(tmp_path, [3], progress=False, scenes="rich")
    assert json.loads((tmp_path / "scenes.json").read_text()) == {"scenes": "rich"}
    with pytest.raises(SpecError, match="^--scenes:"):
        write_dataset(tmp_path, [4], progress=False, scenes="classic")
    with pytest.raises(SpecError, match="^--scenes: unknown preset"):
        scene_preset("photoreal")
    assert dataclasses.replace(RICH, width=320).width == scene_preset("rich", 320).width


def test_distractors_are_on_the_table_away_from_the_cables_and_never_a_cable_in_the_truth():
    from cablesort.sim import World
    from cablesort.sim.distractors import KINDS
    from cablesort.sim.scene import SceneSpec

    seed = _first(lambda sc: {d.kind for d in sc.distractors} >= {"keyboard"})
    sc = sample_scene(seed, RICH)
    assert SceneSpec.from_json(sc.to_json()).to_json() == sc.to_json()  # round trip
    assert {d.kind for d in sc.distractors} <= set(KINDS)
    xy = np.concatenate([c.points[:, :2] for c in sc.cables])
    for d in sc.distractors:  # placed clear of every cable's rest shape
        assert np.linalg.norm(xy - np.array(d.xy), axis=1).min() > np.hypot(*d.size[:2])
    with World(sc) as w:
        assert any(w.model.geom(g).name.startswith("distractor") for g in range(w.model.ngeom))
        w.settle()
        seg, rgb = w.render_segmentation(), w.render_rgb(sensor=False)
    from cablesort.sim.world import World as _W  # the same scene without its distractors

    with _W(dataclasses.replace(sc, distractors=())) as w0:
        w0.settle()
        rgb0 = w0.render_rgb(sensor=False)
    seen = np.abs(rgb.astype(int) - rgb0.astype(int)).max(-1) > 30
    assert seen.sum() > 500  # the objects are in the picture ...
    assert (seg[seen & (seg >= 0)]).size < 0.05 * seen.sum()  # ... and not labelled as cables
