"""``Instance``: one segmented cable, the value every segmenter returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.dataset.coco import to_rle

__all__ = ["Instance", "instances_from_coco"]


@dataclass(frozen=True)
class Instance:
    """One cable instance in an image.

    Attributes:
        mask: (H, W) bool mask.
        score: Confidence in [0, 1] (1 for ground truth).
        label: Optional id carried along (e.g. the ground-truth cable index), -1 if unknown.
        embedding: (D,) mean instance embedding, from a segmenter that has one (fastseg sets
            it on grey images), for the post-steps (``+geo``'s chain merge on a grey image);
            None otherwise. Not part of equality.
    """

    mask: np.ndarray
    score: float = 1.0
    label: int = -1
    embedding: np.ndarray | None = field(default=None, compare=False, repr=False)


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
