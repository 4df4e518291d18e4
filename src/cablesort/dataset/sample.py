"""Render one seeded scene into an image with its COCO instances and ground truth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

from cablesort.dataset.coco import encode_mask
from cablesort.dataset.groundtruth import Centerline, Crossing, centerline, find_crossings
from cablesort.sim.scene import SceneCfg, SceneSpec, sample_scene
from cablesort.sim.world import World

__all__ = ["Sample", "render_sample", "coco_annotations", "gt_record"]

GT_SPACING = 0.005  # arc-length spacing of ground-truth centerlines, m


@dataclass(frozen=True)
class Sample:
    """A settled, rendered scene.

    Attributes:
        scene: The scene spec it was built from.
        rgb: (H, W, 3) uint8 image (with the camera's sensor model applied).
        seg: (H, W) int32 cable index per pixel, -1 for background.
        depth: (H, W) float32 depth along the optical axis, m.
        centerlines: One per cable, in cable order.
        crossings: All crossings of projected centerlines.
        settled: Whether the pile came to rest before the settle time limit.
        sim_time: Simulated settling time, s.
    """

    scene: SceneSpec
    rgb: np.ndarray
    seg: np.ndarray
    depth: np.ndarray
    centerlines: list[Centerline]
    crossings: list[Crossing]
    settled: bool
    sim_time: float


def render_sample(seed: int, cfg: SceneCfg | None = None, scene: SceneSpec | None = None) -> Sample:
    """Sample (or take) a scene, settle it, render it and extract its ground truth.

    Args:
        seed: Scene seed (ignored when ``scene`` is given).
        cfg: Randomisation ranges.
        scene: A ready scene spec to use instead of sampling one.

    Raises:
        SimulationUnstable: if the pile blows up while settling.
    """
    scene = scene if scene is not None else sample_scene(seed, cfg)
    with World(scene) as world:
        settled = world.settle()
        rgb = world.render_rgb()
        seg = world.render_segmentation()
        depth = world.render_depth()
        lines = [
            centerline(i, world.cable_vertices(i), scene.camera, seg, GT_SPACING)
            for i in range(world.n_cables)
        ]
        sim_time = world.time
    return Sample(scene, rgb, seg, depth, lines, find_crossings(lines), settled, sim_time)


def coco_annotations(sample: Sample, image_id: int) -> list[dict[str, Any]]:
    """COCO instance annotations, one per cable with at least one visible pixel.

    Fully hidden cables (covered by others or out of frame) get no annotation, so the instance
    count is the cable count minus the fully hidden ones. Annotation ids are
    ``image_id * 100 + cable index``, stable whatever else is in the dataset.
    """
    anns = []
    for i in range(sample.scene.n_cables):
        mask = sample.seg == i
        if not mask.any():
            continue
        rle = encode_mask(mask)
        anns.append(
            {
                "id": int(image_id) * 100 + i,
                "image_id": int(image_id),
                "category_id": 1,
                "segmentation": rle,
                "area": float(mask_utils.area(rle)),
                "bbox": [round(float(v), 2) for v in mask_utils.toBbox(rle)],
                "iscrowd": 0,
                "cable": i,
            }
        )
    return anns


def _r(a: np.ndarray, nd: int) -> list:
    return np.round(np.asarray(a, float), nd).tolist()


def gt_record(sample: Sample) -> dict[str, Any]:
    """Per-image ground truth: camera, cables (centerline px + visibility + 3D), crossings."""
    sc = sample.scene
    cam = sc.camera
    cables = []
    for c, line in zip(sc.cables, sample.centerlines, strict=True):
        npix = int((sample.seg == line.cable).sum())
        cables.append(
            {
                "index": line.cable,
                "length": round(c.length, 5),
                "diameter": round(c.diameter, 5),
                "young": round(c.young, 1),
                "rgba": _r(c.rgba, 4),
                "n_pixels": npix,
                "visible_fraction": round(float(line.visible.mean()), 4),
                "centerline_uv": _r(line.uv, 2),
                "centerline_visible": line.visible.astype(int).tolist(),
                "centerline_xyz": _r(line.xyz, 5),
            }
        )
    crossings = [
        {
            "uv": _r(x.uv, 2),
            "over": x.over,
            "under": x.under,
            "z_over": round(x.z_over, 5),
            "z_under": round(x.z_under, 5),
            "s_over": round(x.s_over, 4),
            "s_under": round(x.s_under, 4),
            "xyz": _r(x.xyz, 5),
        }
        for x in sample.crossings
    ]
    return {
        "seed": sc.seed,
        "width": int(cam.width),
        "height": int(cam.height),
        "K": _r(cam.K, 6),
        "T_world_cam": _r(cam.T_world_cam, 7),
        "table_z": 0.0,
        "spacing": GT_SPACING,
        "settled": bool(sample.settled),
        "sim_time": round(sample.sim_time, 4),
        "cables": cables,
        "crossings": crossings,
    }
