"""The ``rich`` scene kinds: self-crossing loops with exact ground truth, shared colours, and
the classic scenes (every benchmark) drawn exactly as before."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.sim.appearance import BUSY_KINDS, table_texture
from cablesort.sim.cable import self_crossings
from cablesort.sim.scene import sample_scene, scene_preset

RICH = scene_preset("rich")


def _first(pred, seeds=range(0, 200)):
    return next(s for s in seeds if pred(sample_scene(s, RICH)))


def _min_colour_gap(sc) -> float:
    cols = np.array([c.rgba[:3] for c in sc.cables])
    d = np.linalg.norm(cols[:, None] - cols[None], axis=-1)
    return float(d[np.triu_indices(len(cols), 1)].min())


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
    # (the camera's height and tilt may come from the wide range; everything else is classic's)
    plain = _first(
        lambda sc: (
            not any(c.self_collide for c in sc.cables)
            and _min_colour_gap(sc) > 0.2
            and not sc.distractors
            and sc.table.kind not in BUSY_KINDS
            and (sc.camera.width, sc.camera.height) == (640, 480)
        )
    )
    rich, base = sample_scene(plain, RICH).to_dict(), sample_scene(plain).to_dict()
    cam_r, cam_b = rich.pop("camera"), base.pop("camera")
    assert rich == base
    for k in ("fovy", "exposure", "gamma", "noise_std", "width", "height"):
        assert cam_r[k] == cam_b[k]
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


def test_rich_scenes_draw_busy_tops_other_image_shapes_and_closer_cameras():
    from cablesort.dataset.sample import render_sample

    scenes = [sample_scene(s, RICH) for s in range(40)]
    kinds = {sc.table.kind for sc in scenes}
    assert kinds & set(BUSY_KINDS) and kinds - set(BUSY_KINDS)
    assert {(sc.camera.width, sc.camera.height) for sc in scenes} == {
        (640, 480),
        (480, 640),
        (640, 360),
    }
    heights = [float(sc.camera.pos[2]) for sc in scenes]
    assert min(heights) < 0.5 and max(heights) > 0.8  # classic: 0.55-0.75 m
    for kind in BUSY_KINDS:  # every busy top is a real picture with detail, not a flat colour
        sc = next(sc for sc in scenes if sc.table.kind == kind) if kind in kinds else None
        table = sc.table if sc else dataclasses.replace(scenes[0].table, kind=kind)
        tex = table_texture(table)
        assert tex.dtype == np.uint8 and tex.shape == (2048, 2048, 3)
        assert tex.std() > 10, kind
    portrait = next(sc.seed for sc in scenes if sc.camera.width == 480)
    sample = render_sample(portrait, RICH)
    assert sample.rgb.shape == (640, 480, 3)
    assert sample.seg.shape == (640, 480) and (sample.seg >= 0).any()


def test_loops_scenes_are_classic_ones_with_loops_and_shared_colours_only():
    loops = scene_preset("loops")
    scenes = {s: sample_scene(s, loops) for s in range(40)}
    assert any(c.self_collide for sc in scenes.values() for c in sc.cables)
    assert any(_min_colour_gap(sc) < 0.15 for sc in scenes.values())
    plain = 0
    for s, sc in scenes.items():  # never rich's objects, busy tops, cameras or image shapes
        classic = sample_scene(s)
        got, base = sc.to_dict(), classic.to_dict()
        assert not sc.distractors and len(got.pop("cables")) == len(base.pop("cables"))
        assert got == base  # table, camera, lights, image size: classic's
        if not any(c.self_collide for c in sc.cables) and _min_colour_gap(sc) > 0.2:
            assert sc.to_json() == classic.to_json()  # nothing drawn: the classic scene
            plain += 1
    assert plain
