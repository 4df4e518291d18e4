"""COCO encodings of instance masks (pycocotools), shared by the dataset writer, the readers and
the segment command."""

from __future__ import annotations

from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

__all__ = ["CATEGORIES", "encode_mask", "to_rle"]

CATEGORIES = [{"id": 1, "name": "cable", "supercategory": "dlo"}]
"""The one COCO category of every CableSort dataset."""


def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """COCO RLE of a boolean (H, W) mask, with ``counts`` as a str (JSON-ready)."""
    rle = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    rle["counts"] = rle["counts"].decode("ascii")
    return rle


def to_rle(seg: Any, height: int | None = None, width: int | None = None) -> dict[str, Any]:
    """A COCO ``segmentation`` (compressed RLE, uncompressed RLE or polygons) as compressed RLE.

    Args:
        seg: The annotation's ``segmentation``.
        height, width: Image size, px (needed for polygons only; RLE carries its ``size``).

    Raises:
        ValueError: polygons without an image size, or not a COCO segmentation.
    """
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
