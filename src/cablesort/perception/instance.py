"""``Instance``: one segmented cable, the value every segmenter returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Instance", "instances_from_coco", "label_image"]


@dataclass(frozen=True)
class Instance:
    """One cable instance in an image.

    Attributes:
        mask: (H, W) bool mask.
        score: Confidence in [0, 1] (1 for ground truth).
        label: Optional id carried along (e.g. the ground-truth cable index), -1 if unknown.
    """

    mask: np.ndarray
    score: float = 1.0
    label: int = -1


def instances_from_coco(anns: list[dict[str, Any]]) -> list[Instance]:
    """Decode COCO annotations (RLE or polygons) into instances, keeping ``cable`` as label."""
    from pycocotools import mask as mask_utils

    out = []
    for a in anns:
        seg = a["segmentation"]
        if isinstance(seg, list):  # polygons
            raise ValueError("polygon segmentations are not supported; use RLE")
        rle = dict(seg)
        if isinstance(rle["counts"], str):
            rle["counts"] = rle["counts"].encode("ascii")
        m = mask_utils.decode(rle).astype(bool)
        out.append(Instance(m, float(a.get("score", 1.0)), int(a.get("cable", -1))))
    return out


def label_image(instances: list[Instance], shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int32 instance index per pixel, -1 for background; earlier instances win overlaps."""
    lab = np.full(shape, -1, np.int32)
    for k, inst in enumerate(instances):
        lab[inst.mask & (lab < 0)] = k
    return lab
