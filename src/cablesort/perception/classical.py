"""``classical``: a learning-free baseline (background difference + connected components).

Cables are thin (5–11 px at 640×480): a median filter wider than that removes them and leaves
an estimate of the table. Pixels whose colour differs from that estimate by more than an Otsu
threshold (floored at ``min_diff``) are foreground; each 8-connected foreground component is one
instance. No crossing is resolved, so touching or crossing cables merge — the floor the learned
models must beat, playing the part of the paper's non-learned DLO baselines.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from cablesort.errors import SpecError
from cablesort.perception.instance import Instance
from cablesort.perception.segmenter import PostFilterCfg, postfilter, register

__all__ = ["ClassicalCfg", "Classical"]


@dataclass(frozen=True)
class ClassicalCfg:
    """Settings (pixels at the working width).

    Attributes:
        width: Working width, px (the image is resized to it, masks back to the image).
        median: Median-filter aperture of the background estimate, px (odd, wider than a cable).
        min_diff: Lowest colour difference counted as foreground (0–255 scale).
        open_px: Opening radius removing speckle, px.
        post: Shared post-filters (area only: every component scores 1).
    """

    width: int = 640
    median: int = 31
    min_diff: float = 18.0
    open_px: int = 1
    post: PostFilterCfg = field(default_factory=lambda: PostFilterCfg(min_score=0.0, min_area=150))


class Classical:
    """The learning-free baseline behind the :class:`~cablesort.perception.Segmenter` protocol."""

    name = "classical"

    def __init__(self, cfg: ClassicalCfg | None = None) -> None:
        self.cfg = cfg or ClassicalCfg()

    def foreground(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W) bool foreground of an (H, W, 3) uint8 image at the working width."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise SpecError("image", f"expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        h, w = rgb.shape[:2]
        s = self.cfg.width / w
        img = cv2.resize(rgb, (self.cfg.width, max(1, round(h * s))), interpolation=cv2.INTER_AREA)
        lab = cv2.cvtColor(img, cv2.COLOR_RGB2LAB)
        bg = cv2.medianBlur(lab, self.cfg.median | 1)
        diff = np.linalg.norm(lab.astype(np.float32) - bg.astype(np.float32), axis=2)
        d8 = np.clip(diff, 0, 255).astype(np.uint8)
        otsu, _ = cv2.threshold(d8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        fg = diff > max(float(otsu), self.cfg.min_diff)
        if self.cfg.open_px:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * self.cfg.open_px + 1,) * 2)
            fg = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN, k).astype(bool)
        if fg.shape != (h, w):
            fg = cv2.resize(fg.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
        return fg

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image of any size."""
        n, cc = cv2.connectedComponents(self.foreground(rgb).astype(np.uint8), connectivity=8)
        return postfilter([Instance(cc == i, 1.0) for i in range(1, n)], self.cfg.post)


@register("classical")
def _factory(checkpoint: Path | None) -> Classical:
    if checkpoint is not None:
        raise SpecError("--checkpoint", "the classical baseline has no checkpoint")
    return Classical()
