"""Reading a dataset folder: a CableSort synthetic dataset or your own COCO-labelled photos.

A folder holds ``annotations.json`` (COCO instances) and the images it lists (for CableSort
datasets ``images/<seed>.png``; see ``docs/data-format.md``). Training and tuning read through
:func:`load_training_dir`, which refuses validation and benchmark seeds.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cablesort.dataset.layout import DatasetDir
from cablesort.errors import SpecError
from cablesort.seeds import SPLITS, is_eval_seed

__all__ = [
    "Item",
    "DataDirs",
    "load_coco_dir",
    "refuse_eval_seeds",
    "load_training_dir",
    "split_holdout",
]

Item = tuple[Path, list[dict[str, Any]], int]
"""(image path, COCO annotations, image id = scene seed) of one dataset image."""

DataDirs = str | Path | Sequence[str | Path]
"""One dataset folder or several."""


def load_coco_dir(data: str | Path) -> list[Item]:
    """(image path, annotations, image id) of every image of a COCO dataset folder.

    The folder holds ``annotations.json`` (COCO instances: ``images`` with ``id``,
    ``file_name`` relative to the folder, ``height``, ``width``; ``annotations`` with
    ``image_id`` and ``segmentation``) and the images: a cablesort dataset, or your own photos
    labelled in any COCO tool. Every segmentation comes back as compressed RLE (polygons and
    uncompressed RLE are converted).

    Raises:
        SpecError: no or unreadable annotations.json, a listed image that is missing, or a
            segmentation that is not COCO (one line, naming the file).
    """
    from cablesort.dataset.coco import to_rle

    d = Path(data)
    ann = DatasetDir(d).annotations
    if not ann.is_file():
        raise SpecError("--data", f"{d} has no annotations.json (not a cablesort dataset)")
    try:
        coco = json.loads(ann.read_text())
        images = {im["id"]: im for im in coco["images"]}
        by_img: dict[int, list] = {}
        for a in coco["annotations"]:
            im = images[a["image_id"]]
            seg = to_rle(a["segmentation"], im.get("height"), im.get("width"))
            by_img.setdefault(a["image_id"], []).append({**a, "segmentation": seg})
    except (ValueError, KeyError, TypeError) as e:
        raise SpecError("--data", f"{ann} is not COCO instances: {type(e).__name__} {e}") from None
    missing = [im["file_name"] for im in images.values() if not (d / im["file_name"]).is_file()]
    if missing:
        raise SpecError("--data", f"{d}: {len(missing)} listed images missing, e.g. {missing[0]}")
    return [(d / im["file_name"], by_img.get(i, []), i) for i, im in images.items()]


def refuse_eval_seeds(data: str | Path, items: list[Item]) -> None:
    """Refuse a CableSort synthetic folder (``info.description`` starts with "CableSort") whose
    image ids (= scene seeds) reach the val/benchmark range (:mod:`cablesort.seeds`); other
    COCO folders (your own photos) have arbitrary ids and pass.

    Raises:
        SpecError: such a folder.
    """
    first_eval = SPLITS["val"][0]
    if not any(is_eval_seed(i) for *_, i in items):
        return
    info = json.loads(DatasetDir(data).annotations.read_text()).get("info") or {}
    if str(info.get("description", "")).startswith("CableSort"):
        raise SpecError(
            "--data",
            f"{data} holds CableSort seeds >= {first_eval} (val/benchmark): train and tune on "
            "the train split",
        )


def load_training_dir(data: str | Path) -> list[Item]:
    """:func:`load_coco_dir` for training or tuning: every entry point that fits anything to
    data (``train`` for each model, ``tune``) reads its folders through here.

    Raises:
        SpecError: as :func:`load_coco_dir`, and a CableSort folder of val/benchmark seeds.
    """
    items = load_coco_dir(data)
    refuse_eval_seeds(data, items)
    return items


def split_holdout(data: DataDirs, val_frac: float) -> tuple[list[Item], list[Item], list[int]]:
    """(training items, hold-out items, training images per folder) of one or more folders.

    The hold-out is the last ``val_frac`` (at least one image) of the last folder; everything
    else trains, folder by folder in the order given.

    Raises:
        SpecError: a folder that is not a dataset, or fewer than 2 images in all.
    """
    dirs = [data] if isinstance(data, str | Path) else list(data)
    if not dirs:
        raise SpecError("--data", "no dataset folder given")
    per_dir = [load_training_dir(d) for d in dirs]
    if sum(len(x) for x in per_dir) < 2 or not per_dir[-1]:
        raise SpecError("--data", f"need at least 2 images, found {sum(len(x) for x in per_dir)}")
    last = per_dir[-1]
    n_val = min(len(last), max(1, int(round(val_frac * len(last)))))
    train = [it for x in per_dir[:-1] for it in x] + last[:-n_val]
    if not train:
        raise SpecError("--data", "every image would be held out: add images or folders")
    return train, last[-n_val:], [len(x) for x in per_dir[:-1]] + [len(last) - n_val]
