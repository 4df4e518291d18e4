"""``yolov8-seg``: ultralytics' YOLOv8-seg, built from its yaml and trained from scratch.

An optional extra (ultralytics is AGPL-3.0; it needs torchvision, i.e. the torch pairing of
DEVELOPERS.md: ``pip install torch==2.14.1 torchvision==0.29.1`` then ``pip install -e '.[yolo]'``).
Nothing is downloaded: the network comes from ``yolov8n-seg.yaml`` with ``pretrained=False``,
plots are off (they fetch a font), AMP is off (its check fetches weights) and
``faster-coco-eval`` is a declared dependency (ultralytics would pip-install it at run time).

Our COCO RLE masks are exported as YOLO polygons; a cable cut in pieces by a cable on top of it
becomes one polygon joined by zero-width bridges (ultralytics' ``merge_multi_segment``).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from cablesort.errors import SpecError
from cablesort.models import shipped_checkpoint
from cablesort.perception.instance import Instance, instances_from_coco
from cablesort.perception.segmenter import (
    PostFilterCfg,
    checkpoint_or_default,
    postfilter,
    register,
)

__all__ = [
    "export_yolo_dataset",
    "mask_polygon",
    "YoloSeg",
    "train_yolo",
    "tune_yolo",
    "DEFAULT_CHECKPOINT",
]

DEFAULT_CHECKPOINT = shipped_checkpoint("yolov8-seg")
TUNED_KEY = "cablesort_post"  # checkpoint entry with the settings tune_yolo chose
SCORE_GRID = (0.01, 0.02, 0.03, 0.05, 0.08, 0.1, 0.15, 0.25, 0.4)


def _need_ultralytics():
    os.environ.setdefault("YOLO_OFFLINE", "1")  # no update checks or hub calls
    try:
        import ultralytics
    except ImportError:
        raise SpecError(
            "--model",
            "yolov8-seg needs ultralytics: pip install torch==2.14.1 torchvision==0.29.1 "
            "&& pip install -e '.[yolo]'",
        ) from None
    return ultralytics


def mask_polygon(mask: np.ndarray) -> np.ndarray | None:
    """One YOLO polygon (N, 2) in px of a possibly multi-piece mask; None if empty."""
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cs = [c.reshape(-1, 2).astype(np.float32) for c in cs if len(c) >= 3]
    if not cs:
        return None
    if len(cs) == 1:
        return cs[0]
    from ultralytics.data.converter import merge_multi_segment

    return np.concatenate(merge_multi_segment([c.reshape(-1).tolist() for c in cs]), axis=0)


def export_yolo_dataset(data: str | Path, out: str | Path, val_frac: float = 0.1) -> Path:
    """Write a cablesort COCO folder as an ultralytics dataset; returns its ``data.yaml``.

    The last ``val_frac`` of the images are the validation part (the same hold-out as
    ``cablesort train`` uses for the other models). Images are symlinked, not copied.
    """
    from cablesort.dataset.reader import load_training_dir

    items = load_training_dir(data)
    _need_ultralytics()
    n_val = max(1, int(round(val_frac * len(items))))
    out = Path(out).resolve()
    for i, (path, anns, img_id) in enumerate(items):
        part = "val" if i >= len(items) - n_val else "train"
        (out / "images" / part).mkdir(parents=True, exist_ok=True)
        (out / "labels" / part).mkdir(parents=True, exist_ok=True)
        img = out / "images" / part / f"{img_id}{path.suffix}"
        if not img.exists():
            img.symlink_to(path.resolve())
        lines = []
        for inst in instances_from_coco(anns):
            poly = mask_polygon(inst.mask)
            if poly is None:
                continue
            h, w = inst.mask.shape
            # Vertices are boundary-pixel centres; ultralytics rasterises labels with an int32
            # cast (truncation) before cv2.fillPoly, so +0.5 px makes that cast land on the
            # pixel itself. Without it every label mask sits ~0.5 px up-left of the cable:
            # IoU 0.88 with the true mask instead of 0.99 (7-px cables).
            xy = ((poly + 0.5) / np.array([w, h], np.float32)).clip(0, 1).reshape(-1)
            lines.append("0 " + " ".join(f"{v:.6f}" for v in xy))
        (out / "labels" / part / f"{img_id}.txt").write_text("\n".join(lines) + "\n")
    yaml = out / "data.yaml"
    yaml.write_text(f"path: {out}\ntrain: images/train\nval: images/val\nnames:\n  0: cable\n")
    return yaml


class YoloSeg:
    """YOLOv8-seg behind the :class:`~cablesort.perception.Segmenter` protocol."""

    name = "yolov8-seg"

    def __init__(self, model: Any, post: PostFilterCfg | None = None, imgsz: int = 640) -> None:
        self.model = model
        self.post = post or PostFilterCfg(min_score=0.25, min_area=60)
        self.imgsz = imgsz

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> YoloSeg:
        """Load ultralytics weights (``best.pt`` of ``cablesort train --model yolov8-seg``)."""
        _need_ultralytics()
        from ultralytics import YOLO

        p = Path(path)
        if not p.is_file():
            raise SpecError("--checkpoint", f"no such file: {p}")
        try:
            model = YOLO(str(p), task="segment")
        except Exception as e:  # noqa: BLE001 - any corrupt file is one clear error
            raise SpecError("--checkpoint", f"cannot load {p}: {e}") from None
        seg = cls(model)
        extra = (model.ckpt or {}).get(TUNED_KEY, {})  # the checkpoint dict ultralytics read
        if "min_score" in extra:  # written by tune_yolo
            seg.post = replace(seg.post, min_score=float(extra["min_score"]))
        return seg

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image of any size."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise SpecError("image", f"expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        import torch

        threads = torch.get_num_threads()
        res = self.model.predict(
            np.ascontiguousarray(rgb[..., ::-1]),  # ultralytics takes BGR arrays
            imgsz=self.imgsz,
            conf=self.post.min_score,
            retina_masks=True,  # masks at the input resolution
            device="cpu",
            verbose=False,
        )[0]
        # ultralytics' first predict pins torch to cpu_count - 1 threads (1 on 2 cores); give
        # back the caller's setting so YOLO runs on the same threads as the other models
        torch.set_num_threads(threads)
        if res.masks is None:
            return []
        masks = res.masks.data.cpu().numpy() > 0.5
        scores = res.boxes.conf.cpu().numpy()
        insts = [Instance(m, float(s)) for m, s in zip(masks, scores, strict=True)]
        return postfilter(insts, self.post)


def train_yolo(
    data: str | Path,
    run: str | Path,
    epochs: int = 10,
    batch: int = 8,
    imgsz: int = 640,
    device: str = "cpu",
    workers: int = 2,
    model_yaml: str = "yolov8n-seg.yaml",
    init: str | Path | None = None,
    mask_ratio: int = 2,
    hours: float | None = None,
    lr0: float | None = None,
) -> Path:
    """Train (or resume) YOLOv8-seg from scratch or from ``init``'s weights; returns
    ``RUN/weights/best.pt``.

    ultralytics' trainer does the augmentation (HSV jitter, flips, mosaic, scale), the
    validation on the hold-out each epoch and the checkpoints; ``RUN/weights/last.pt`` resumes.
    Some of its defaults are changed for our data. Each batch is one optimiser step:
    ultralytics accumulates gradients to a nominal batch of 64, so at batch 8 an epoch of 900
    images was 14 steps, and a CPU run of a few epochs barely trained. Random scaling is ±25 %
    instead of ±50 % (cables are 5–11 px wide at 640 px and the camera distance varies by
    ±15 %; half scale would make them thinner than any test image), and mosaic is switched off
    for the second half of the epochs (ultralytics' ``close_mosaic=10`` never fires in runs
    under 10 epochs).

    The mask loss is computed at ``imgsz / mask_ratio`` (ultralytics' default 4). A 7-px cable
    is under 2 px wide at 1/4 resolution, where the label masks themselves keep IoU 0.75 with
    the true masks; at 1/2 they keep 0.86 and at full resolution 0.99. On the 2-core CPU at
    batch 8 an iteration takes about 4.1 s at ratio 4, 4.5 s at 2 and 8.3 s at 1.

    Args:
        init: A ``best.pt``/``last.pt`` of an earlier run to start from (a new schedule, not a
            resume), e.g. the shipped ``models/yolov8-seg.pt``. Its warm-up is one epoch
            (ultralytics: 3), the bias learning rate rising from 0.
        mask_ratio: Downsampling of the label masks for the mask loss (1, 2 or 4).
        hours: Train for this long instead of ``epochs`` (ultralytics' ``time``: the schedule
            is fitted to the time after the first epoch; mosaic is off for the last
            ``epochs // 2`` epochs).
        lr0: Initial learning rate (default: ultralytics' choice, AdamW 0.002 for short runs).
    """
    from cablesort.dataset.reader import load_training_dir

    items = load_training_dir(data)  # refuses val/benchmark seeds before anything else
    _need_ultralytics()
    from ultralytics import YOLO

    if init is not None and not Path(init).is_file():
        raise SpecError("--init", f"no such file: {init}")
    if mask_ratio not in (1, 2, 4):
        raise SpecError("--mask-ratio", f"1, 2 or 4, got {mask_ratio}")
    if hours is not None and not hours > 0:
        raise SpecError("--hours", f"must be > 0, got {hours}")
    run = Path(run).resolve()
    run.mkdir(parents=True, exist_ok=True)
    yaml = export_yolo_dataset(data, run / "dataset")
    last = run / "weights" / "last.pt"
    seeds = sorted(i for *_, i in items)
    meta = {"data": str(data), "seed_range": [seeds[0], seeds[-1]], "model": model_yaml}
    meta["mask_ratio"] = mask_ratio
    if init is not None:
        meta["init"] = str(init)
    (run / "cablesort_meta.json").write_text(json.dumps(meta))
    common = dict(plots=False, amp=False, device=device, workers=workers, verbose=False)
    if last.is_file():
        YOLO(str(last)).train(resume=True, **common)
    else:
        YOLO(model_yaml, task="segment").train(
            data=str(yaml),
            epochs=epochs,
            batch=batch,
            imgsz=imgsz,
            pretrained=str(Path(init).resolve()) if init is not None else False,
            scale=0.25,
            close_mosaic=max(1, epochs // 2),
            mask_ratio=mask_ratio,
            nbs=batch,  # one optimiser step per batch (ultralytics accumulates up to 64 images)
            **({"time": hours} if hours is not None else {}),
            **({"lr0": lr0, "optimizer": "AdamW"} if lr0 is not None else {}),
            **({"warmup_epochs": 1.0, "warmup_bias_lr": 0.0} if init is not None else {}),
            project=str(run.parent),
            name=run.name,
            exist_ok=True,
            seed=0,
            **common,
        )
    best = run / "weights" / "best.pt"
    if not best.is_file():
        raise SpecError("--out", f"ultralytics wrote no {best}")
    return best


def tune_yolo(
    checkpoint: str | Path,
    data: str | Path,
    out: str | Path,
    val_frac: float = 0.1,
    grid: tuple[float, ...] = SCORE_GRID,
    limit: int | None = None,
) -> dict[str, Any]:
    """Choose YOLO's confidence threshold on the last ``val_frac`` of a *training* folder.

    Scored by :func:`~cablesort.perception.tune.objective`, as fastseg's tune (mean of
    InstmIoU, SemIoU and F1). Writes a copy of the checkpoint that carries the threshold
    (``YoloSeg.from_checkpoint`` applies it); returns the threshold with its hold-out scores.

    Raises:
        SpecError: a CableSort folder of validation/benchmark seeds (>= 9000).
    """
    import torch

    from cablesort.dataset.reader import split_holdout
    from cablesort.io import read_rgb
    from cablesort.perception.metrics import aggregate, score_image
    from cablesort.perception.tune import objective

    hold = split_holdout(data, val_frac)[1][:limit]
    seg = YoloSeg.from_checkpoint(checkpoint)
    seg.post = replace(seg.post, min_score=min(grid))
    cache = []
    for path, anns, _ in hold:
        cache.append((seg.predict(read_rgb(path)), [g.mask for g in instances_from_coco(anns)]))
    rows = []
    for t in grid:  # a kept mask depends only on higher-scored ones: filtering later is exact
        s = aggregate([score_image([p.mask for p in pr if p.score >= t], g) for pr, g in cache])
        obj = objective(s)
        rows.append(
            {
                "min_score": t,
                "objective": obj,
                "inst_miou": s.inst_miou,
                "sem_iou": s.sem_iou,
                "f1": s.f1,
            }
        )
    best = max(rows, key=lambda r: r["objective"])
    ck = torch.load(Path(checkpoint), map_location="cpu", weights_only=False)
    ck[TUNED_KEY] = {"min_score": best["min_score"], "holdout": rows, "n_holdout": len(cache)}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    torch.save(ck, out)
    return best


@register("yolov8-seg")
def _factory(checkpoint: Path | None) -> YoloSeg:
    _need_ultralytics()
    path = checkpoint_or_default("yolov8-seg", checkpoint, DEFAULT_CHECKPOINT)
    return YoloSeg.from_checkpoint(path)
