"""``Instance``: one segmented cable, the value every segmenter returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Instance", "instances_from_coco", "to_rle"]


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


def to_rle(seg: Any, height: int | None = None, width: int | None = None) -> dict[str, Any]:
    """A COCO ``segmentation`` (compressed RLE, uncompressed RLE or polygons) as compressed RLE.

    Args:
        seg: The annotation's ``segmentation``.
        height, width: Image size, px (needed for polygons only; RLE carries its ``size``).

    Raises:
        ValueError: polygons without an image size, or not a COCO segmentation.
    """
    from pycocotools import mask as mask_utils

    if isinstance(seg, list):  # polygons: [[x0, y0, x1, y1, ...], ...]
        if not height or not width:
            raise ValueError("polygon segmentation needs the image's height and width")
        return mask_utils.merge(mask_utils.frPyObjects(seg, height, width))
    if not isinstance(seg, dict) or "counts" not in seg or "size" not in seg:
        raise ValueError(f"not a COCO segmentation: {str(seg)[:60]}")
    if isinstance(seg["counts"], list):  # uncompressed RLE
        h, w = seg["size"]
        return mask_utils.frPyObjects(seg, h, w)
    rle = dict(seg)
    if isinstance(rle["counts"], str):
        rle["counts"] = rle["counts"].encode("ascii")
    return rle


def instances_from_coco(
    anns: list[dict[str, Any]], height: int | None = None, width: int | None = None
) -> list[Instance]:
    """Decode COCO annotations (compressed or uncompressed RLE; polygons given the image's
    ``height`` and ``width``) into instances, keeping ``cable`` as label."""
    from pycocotools import mask as mask_utils

    out = []
    for a in anns:
        m = mask_utils.decode(to_rle(a["segmentation"], height, width)).astype(bool)
        out.append(Instance(m, float(a.get("score", 1.0)), int(a.get("cable", -1))))
    return out
