"""``cablesort bench robustness``: how a segmenter degrades on images unlike its training data.

No real photograph was available to us, so this is the next best evidence for users who will
point a model at their own photos: the validation images, each put through one image-space
change a real camera or photo brings, scored with the Table II metrics (SemIoU, InstmIoU, F1
of :mod:`cablesort.perception.metrics`). The changes (:data:`PERTURBATIONS`):

- ``clean``: the image as rendered (the Table II numbers, without AP and FPS);
- ``jpeg50`` / ``jpeg20``: JPEG at quality 50 / 20 (phone and web photos);
- ``blur2``: Gaussian blur, σ = 2 px (out of focus);
- ``motion9``: a 9-px horizontal motion blur (camera shake);
- ``noise12``: Gaussian read noise, σ = 12 grey levels (a dim room, high ISO);
- ``dark`` / ``bright``: exposure × 0.45 / × 1.8, clipped (under- and over-exposed);
- ``grey``: one channel (a monochrome camera; every cable the same colour);
- ``photo2x``: the image upscaled to 1280×960 (a higher-resolution photo of the same view);
- ``zoom1.5``: the centre two thirds enlarged to the full frame (a closer camera: cables 1.5×
  wider in pixels than in training, 8–16 px).

Geometric changes are applied to the true masks too (nearest neighbour), so every score
compares like with like. The rows are written after each change
(``DIR/robustness.<model>.json``): an interrupted run keeps what it finished, and a run of some
changes keeps the rows of the others (same model and checkpoint). ``DIR/robustness.<model>.jpg``
shows the model's masks on the first image under each change run.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from cablesort.bench.environment import environment, hardware
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb, write_jpg
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import aggregate, score_image
from cablesort.perception.mono import to_mono

__all__ = ["PERTURBATIONS", "bench_robustness", "format_robustness"]

Perturbation = Callable[[np.ndarray, list[np.ndarray]], tuple[np.ndarray, list[np.ndarray]]]


def _jpeg(quality: int) -> Perturbation:
    def f(rgb: np.ndarray, masks: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        ok, buf = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy(), masks

    return f


def _photometric(fn: Callable[[np.ndarray], np.ndarray]) -> Perturbation:
    """A change of pixel values only: float (H, W, 3) in 0–255 → clipped uint8."""

    def f(rgb: np.ndarray, masks: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        return np.clip(fn(rgb.astype(np.float32)), 0, 255).astype(np.uint8), masks

    return f


def _motion(px: int) -> Callable[[np.ndarray], np.ndarray]:
    k = np.full((1, px), 1.0 / px, np.float32)
    return lambda x: cv2.filter2D(x, -1, k, borderType=cv2.BORDER_REFLECT)


def _noise(sigma: float) -> Callable[[np.ndarray], np.ndarray]:
    def f(x: np.ndarray) -> np.ndarray:
        # seeded by the image itself: the same image always gets the same noise
        rng = np.random.default_rng(int(x[::37, ::41].sum()) % (2**32))
        return x + rng.normal(0.0, sigma, x.shape).astype(np.float32)

    return f


def _resize(rgb: np.ndarray, masks: list[np.ndarray], w: int, h: int):
    img = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_LINEAR)
    ms = [
        cv2.resize(m.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0 for m in masks
    ]
    return img, ms


def _upscale(s: float) -> Perturbation:
    def f(rgb: np.ndarray, masks: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        h, w = rgb.shape[:2]
        return _resize(rgb, masks, int(round(w * s)), int(round(h * s)))

    return f


def _zoom(s: float) -> Perturbation:
    def f(rgb: np.ndarray, masks: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        h, w = rgb.shape[:2]
        ch, cw = int(round(h / s)), int(round(w / s))
        y0, x0 = (h - ch) // 2, (w - cw) // 2
        crop = (slice(y0, y0 + ch), slice(x0, x0 + cw))
        img, ms = _resize(rgb[crop], [m[crop] for m in masks], w, h)
        return img, [m for m in ms if m.any()]  # cables outside the crop are not in the image

    return f


PERTURBATIONS: dict[str, Perturbation] = {
    "clean": lambda rgb, masks: (rgb, masks),
    "jpeg50": _jpeg(50),
    "jpeg20": _jpeg(20),
    "blur2": _photometric(lambda x: cv2.GaussianBlur(x, (0, 0), 2.0)),
    "motion9": _photometric(_motion(9)),
    "noise12": _photometric(_noise(12.0)),
    "dark": _photometric(lambda x: x * 0.45),
    "bright": _photometric(lambda x: x * 1.8),
    # on the uint8 image, as a monochrome camera or a grey PNG gives it (the luma rounded; through
    # _photometric's float path it would be floored, a grey level darker at half the pixels)
    "grey": lambda rgb, masks: (to_mono(rgb), masks),
    "photo2x": _upscale(2.0),
    "zoom1.5": _zoom(1.5),
}


def bench_robustness(
    data: str | Path,
    out: str | Path,
    model: str = "fastseg",
    checkpoint: str | None = None,
    limit: int | None = None,
    which: list[str] | None = None,
    holdout: bool = False,
) -> dict[str, Any]:
    """Score one segmenter on every image of ``data`` under each perturbation.

    Args:
        data: A dataset folder (the val split for reported numbers).
        holdout: Score the training hold-out of ``data`` instead (a *training* folder: its last
            10 %, the images ``train`` validates and ``tune`` tunes on), for design decisions
            that must not look at validation seeds; writes ``robustness.<model>.holdout.json``.
        model: A registered segmenter name (also ``NAME+split``).
        which: Perturbation names (default: all of :data:`PERTURBATIONS`).

    Returns:
        ``{perturbation: {"sem_iou", "inst_miou", "f1", "n_images", "errors"?}, "model": …,
        "hardware": …}``, also written to ``DIR/robustness.<model>.json``.

    Raises:
        SpecError: unknown perturbation, empty dataset, or a model that cannot load.
    """
    from cablesort.dataset.reader import load_coco_dir
    from cablesort.perception.segmenter import get_segmenter

    which = which or list(PERTURBATIONS)
    bad = [w for w in which if w not in PERTURBATIONS]
    if bad:
        raise SpecError("--perturb", f"unknown {bad}; known: {list(PERTURBATIONS)}")
    if holdout:
        from cablesort.dataset.reader import split_holdout

        items = split_holdout(Path(data), 0.1)[1][:limit]
    else:
        items = load_coco_dir(Path(data))[:limit]
    if not items:
        raise SpecError("--data", f"no images in {data}")
    seg = get_segmenter(model, checkpoint)
    root = ensure_writable_dir(out)
    dest = root / f"robustness.{model}{'.holdout' if holdout else ''}.json"
    summary: dict[str, Any] = {}
    if dest.is_file():  # rows of changes run before for this model and checkpoint are kept
        old = json.loads(dest.read_text())
        if (old.get("model"), old.get("checkpoint")) == (model, checkpoint):
            summary = old
    summary.update(
        model=model, checkpoint=checkpoint, hardware=hardware(), environment=environment()
    )
    tiles: list[np.ndarray] = []
    for name in which:
        scores, errors = [], []
        for k, (path, anns, _) in enumerate(items):
            rgb, gt = PERTURBATIONS[name](
                read_rgb(path), [g.mask for g in instances_from_coco(anns)]
            )
            try:
                pred = [p.mask for p in seg.predict(rgb)]
            except Exception as e:  # noqa: BLE001 - one bad image must not end the benchmark
                errors.append(f"{path.name}: {type(e).__name__}: {e}")
                pred = []
            scores.append(score_image(pred, gt))
            if k == 0:
                tiles.append(_tile(rgb, pred, name))
        s = aggregate(scores)
        row = {
            "sem_iou": round(s.sem_iou, 4),
            "inst_miou": round(s.inst_miou, 4),
            "f1": round(s.f1, 4),
            "n_images": len(items),
        }
        if errors:
            row["errors"] = errors[:20]
        summary[name] = row
        atomic_write_json(dest, summary, indent=1)  # after every change: nothing finished is lost
    from cablesort.viz import grid

    write_jpg(root / f"robustness.{model}.jpg", grid(tiles, cols=4)[::2, ::2])
    return summary


def _tile(rgb: np.ndarray, masks: list[np.ndarray], title: str) -> np.ndarray:
    """The predicted masks over the changed image, 640×480, titled."""
    from cablesort.geometry import label_image
    from cablesort.viz import overlay_instances, put_title

    lab = label_image(masks, rgb.shape[:2])
    tile = cv2.resize(np.ascontiguousarray(overlay_instances(rgb, lab)), (640, 480))
    put_title(tile, title, 0.9)
    return tile


def format_robustness(summary: dict[str, Any]) -> str:
    """One line per perturbation, with the change from ``clean`` where it was run."""
    rows = {k: summary[k] for k in PERTURBATIONS if isinstance(summary.get(k), dict)}
    base = rows.get("clean")
    lines = [f"robustness of {summary['model']}: SemIoU  InstmIoU  F1"]
    for k, r in rows.items():
        line = f"  {k:<10} {r['sem_iou']:.3f}   {r['inst_miou']:.3f}    {r['f1']:.3f}"
        if base is not None and k != "clean":
            line += f"   (InstmIoU {r['inst_miou'] - base['inst_miou']:+.3f})"
        lines.append(line)
    return "\n".join(lines)
