"""Loading what ``cablesort plan`` needs: an image, ground-truth masks and a calibration."""

from __future__ import annotations

import json
from pathlib import Path

from cablesort.dataset.layout import DatasetDir
from cablesort.errors import SpecError
from cablesort.grasp.calib import Calibration
from cablesort.io import read_rgb
from cablesort.perception.instance import Instance, instances_from_coco

__all__ = ["read_rgb", "gt_instances", "find_calibration"]


def gt_instances(coco_path: str | Path, image: str | Path) -> list[Instance]:
    """Instances of ``image`` from a COCO file: a dataset ``annotations.json``, a dataset
    ``parts/<seed>.json`` or a ``scene_<seed>.coco.json``.

    The image entry is found by file name; a file with a single image entry is used as is.
    """
    p = Path(coco_path)
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise SpecError("--gt", f"cannot read {p}: {e}") from None
    if "image" in d:  # a dataset part file
        return instances_from_coco(d["annotations"])
    images = d.get("images", [])
    name = Path(image).name
    match = [im for im in images if Path(im["file_name"]).name == name]
    if not match and len(images) == 1:
        match = images
    if not match:
        raise SpecError("--gt", f"{p} has no image named {name}")
    anns = [a for a in d.get("annotations", []) if a["image_id"] == match[0]["id"]]
    return instances_from_coco(anns)


def find_calibration(image: str | Path, camera: str | Path | None) -> Calibration:
    """The calibration given, or the one a cablesort dataset/scene keeps beside the image."""
    if camera is not None:
        return Calibration.from_json(camera)
    img = Path(image)
    for cand in (
        DatasetDir(img.parent.parent).gt(img.stem),
        img.with_name(f"{img.stem}.gt.json"),
    ):
        if cand.is_file():
            return Calibration.from_json(cand)
    raise SpecError(
        "--camera",
        "a calibration (JSON with K, T_world_cam, table_z) is needed to "
        "convert metres to pixels; none was given or found beside the image",
    )
