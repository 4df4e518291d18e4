"""Training augmentation shared by every trained segmenter, and the label image it works on."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from cablesort.geometry import label_image
from cablesort.perception.instance import instances_from_coco

__all__ = ["photo_augment", "augment", "coco_labels"]


def coco_labels(anns: list[dict[str, Any]], shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int32 training labels of an image's COCO annotations: 0 background, instance
    ``k`` as ``k + 1`` (:func:`cablesort.geometry.label_image` shifted by one)."""
    return label_image([i.mask for i in instances_from_coco(anns)], shape) + 1


def photo_augment(x: np.ndarray, rng: np.random.Generator, grey: float = 0.1) -> np.ndarray:
    """Changes a real camera or photo brings that the renderer's randomisation does not, on a
    float (H, W, 3) image in 0–255, before the read noise: a monochrome camera (p ``grey``),
    exposure × 0.4–1.9 (p 0.15), a 3–9 px motion blur at a random angle (p 0.1). JPEG comes
    last, in :func:`augment`."""
    if rng.uniform() < grey:
        g = cv2.cvtColor(x.astype(np.float32), cv2.COLOR_RGB2GRAY)
        x = cv2.cvtColor(g, cv2.COLOR_GRAY2RGB)
    if rng.uniform() < 0.15:
        x = x * rng.uniform(0.4, 1.9)
    if rng.uniform() < 0.1:
        n = int(rng.integers(3, 10))
        k = np.zeros((n, n), np.float32)
        k[n // 2] = 1.0 / n
        rot = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(rng.uniform(0, 180)), 1)
        k = cv2.warpAffine(k, rot, (n, n))
        x = cv2.filter2D(x, -1, k / max(float(k.sum()), 1e-6), borderType=cv2.BORDER_REFLECT)
    return x


def augment(
    rgb: np.ndarray,
    lab: np.ndarray,
    rng: np.random.Generator,
    photo: bool = False,
    grey: float = 0.1,
    defocus: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One training augmentation of an image and its label image, for every trained model.

    Flips (labels too), colour/brightness jitter, a light blur (p 0.3), read noise; with
    ``photo`` also :func:`photo_augment` and JPEG at quality 20-90 (p 0.3); with ``defocus``
    > 0, a Gaussian blur of σ 0.5–2 px with that probability, the labels untouched.

    The renderer's edges are as sharp as its 4× multisampling; a real lens, the demosaicing
    and JPEG spread a cable's edge over 2–4 px. A network that never saw such a halo counts
    all of it as cable (on the training hold-out, blurred with σ 1.5: foreground precision
    0.946 → 0.898 at an unchanged recall). With ``defocus`` it learns the geometric edge,
    which under blur lies at the halo's half-way colour.

    Args:
        rgb: (H, W, 3) uint8 image.
        lab: (H, W) int label image (flipped with the image, otherwise untouched).
        rng: Random generator.
        photo: Add what real photos bring beyond the renderer's range.
        grey: With ``photo``, the probability of a monochrome image.
        defocus: Probability of a defocus blur (σ 0.5–2 px at the image's own size).

    Returns:
        (augmented (H, W, 3) uint8 image, its (H, W) labels).
    """
    if rng.uniform() < 0.5:
        rgb, lab = rgb[:, ::-1], lab[:, ::-1]
    if rng.uniform() < 0.5:
        rgb, lab = rgb[::-1], lab[::-1]
    x = rgb.astype(np.float32)
    x = x * rng.uniform(0.7, 1.3, 3) + rng.uniform(-25, 25)  # colour/brightness jitter
    if rng.uniform() < 0.3:
        x = cv2.GaussianBlur(x, (3, 3), rng.uniform(0.3, 1.0))
    if defocus > 0 and rng.uniform() < defocus:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.5, 2.0), borderType=cv2.BORDER_REFLECT)
    if photo:
        x = photo_augment(x, rng, grey)
    x += rng.normal(0, rng.uniform(0, 6), x.shape)
    out = np.clip(x, 0, 255).astype(np.uint8)
    if photo and rng.uniform() < 0.3:  # JPEG at quality 20-90, last as in a camera
        q = int(rng.integers(20, 91))
        _, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)  # channel order does not matter here
    return out, np.ascontiguousarray(lab)
