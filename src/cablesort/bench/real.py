"""``cablesort bench real``: a segmenter on real photographs with instance label maps.

A label map is a PNG (uint8 or uint16) the size of its photo: 0 = background, k = cable k (the
layout of the mBEST data set). Photos and label maps pair by file stem (``img7.jpg`` with
``img7.png``). Scores as Table II (:mod:`cablesort.perception.metrics`: SemIoU, InstmIoU, F1
matched per image), FPS of end-to-end ``predict`` at the photo's own size, per folder and
pooled, and overlays (true | predicted) of the first ``overlays`` photos of each folder
(and, asked for, of its ``worst`` ones).
A fourth score, *grouping* InstmIoU, cuts the predicted masks to the true foreground first: it
tells how well the cables are told apart from one another, apart from where a photo's label
puts a cable's edge (a 1 px rim on a 14 px cable is 0.13 of its IoU).

Real photos are a measuring stick: never train or tune on them.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from cablesort.bench.environment import environment, hardware, torch_threads
from cablesort.errors import CableSortError, SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb

__all__ = ["pair_photos", "photo_listing", "read_labels", "bench_real", "format_real"]

PHOTO_EXTS = (".jpg", ".jpeg", ".png")


def pair_photos(images: Path, labels: Path) -> list[tuple[Path, Path]]:
    """(photo, label map) pairs of two folders, by stem, sorted by name.

    Raises:
        SpecError: a folder is missing, or no photo has a label map.
    """
    return photo_listing(images, labels)[0]


def photo_listing(images: Path, labels: Path) -> tuple[list[tuple[Path, Path]], list[Path]]:
    """The (photo, label map) pairs of two folders, by stem and sorted by name, and the photos
    that have no label map (not scored), from one listing of each folder.

    Raises:
        SpecError: a folder is missing, or no photo has a label map.
    """
    for flag, d in (("--images", images), ("--labels", labels)):
        if not Path(d).is_dir():
            raise SpecError(flag, f"no such folder: {d}")
    lab = _label_maps(labels)
    photos = _photos(images)
    pairs = [(p, lab[p.stem]) for p in photos if p.stem in lab]
    if not pairs:
        raise SpecError("--labels", f"no photo in {images} has a label map in {labels}")
    return pairs, [p for p in photos if p.stem not in lab]


def _photos(images: Path) -> list[Path]:
    """The photos of a folder (:data:`PHOTO_EXTS`), by name (``img9`` before ``img10``)."""
    found = (p for p in Path(images).iterdir() if p.suffix.lower() in PHOTO_EXTS)
    return sorted(found, key=lambda q: (len(q.stem), q.stem))


def _label_maps(labels: Path) -> dict[str, Path]:
    """A folder's label maps by file stem."""
    return {p.stem: p for p in Path(labels).glob("*.png")}


def read_labels(path: Path, shape: tuple[int, int]) -> list[np.ndarray]:
    """The (H, W) bool masks of a label map, one per label value > 0.

    Raises:
        SpecError: unreadable, or not the photo's size.
    """
    import cv2

    lab = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if lab is None:
        raise SpecError(str(path), "not a readable label map")
    if lab.ndim == 3:
        lab = lab[..., 0]
    if lab.shape != shape:
        raise SpecError(str(path), f"label map is {lab.shape}, the photo {shape}")
    return [lab == k for k in np.unique(lab) if k > 0]


def _overlay(rgb: np.ndarray, masks: list[np.ndarray], title: str) -> np.ndarray:
    from cablesort.geometry import label_image
    from cablesort.viz import overlay_instances, put_title

    out = np.ascontiguousarray(overlay_instances(rgb, label_image(masks, rgb.shape[:2])))
    put_title(out, title)
    return out


def bench_real(
    images: list[str | Path],
    labels: list[str | Path],
    out: str | Path,
    model: str = "fastseg",
    checkpoint: str | None = None,
    limit: int | None = None,
    overlays: int = 3,
    worst: int = 0,
) -> dict[str, Any]:
    """Score one segmenter on folders of labelled photos.

    Args:
        images: Photo folders.
        labels: Their label-map folders (same order).
        out: Output folder: ``real.<model>.jsonl`` (one row per photo), ``real.<model>.json``
            (per folder and pooled) and ``real_overlays/<folder>_<stem>.<model>.jpg``.
        model: A registered segmenter (``NAME+split`` too).
        checkpoint: Its checkpoint (default: the shipped one).
        limit: At most this many photos per folder.
        overlays: Overlays drawn per folder (its first photos).
        worst: Also draw the photos of each folder with the lowest InstmIoU, this many (those
            not drawn already; each is segmented once more, so it costs ``worst`` predictions
            per folder). Their names and InstmIoU are in the summary's ``worst``.

    Returns:
        The summary: per folder and ``all``: sem_iou, inst_miou, grouping_miou (InstmIoU of the
        predicted masks cut to the true foreground: how well the cables are told apart,
        whatever the boundary), f1, fps, n_images; ``not_scored``, where a folder had any:
        ``{folder: {"failed": photos that could not be read or scored (their rows hold the
        error), "unlabelled": photos without a label map}}``; ``worst``, with ``worst`` > 0:
        ``{folder: [[photo name, InstmIoU], ...]}``, lowest first.
    """
    from cablesort.io import write_jpg
    from cablesort.perception.metrics import aggregate, score_image
    from cablesort.perception.segmenter import get_segmenter
    from cablesort.viz import grid

    if len(images) != len(labels):
        raise SpecError("--labels", f"{len(labels)} folders for {len(images)} --images folders")
    sets = []
    for i, lb in zip(images, labels, strict=True):
        pairs, unlabelled = photo_listing(Path(i), Path(lb))
        sets.append((Path(i), pairs[:limit], len(unlabelled)))
    seg = get_segmenter(model, checkpoint)  # refuses a missing checkpoint before any work
    root = ensure_writable_dir(out)
    tag = model.replace("+", "_")
    (root / "real_overlays").mkdir(exist_ok=True)
    rows, summary = [], {}
    pooled_scores, pooled_secs, pooled_group = [], [], []
    with open(root / f"real.{tag}.jsonl", "w") as f:
        for folder, pairs, unlabelled in sets:
            name = folder.parent.name if folder.name == "images" else folder.name
            scores, secs, group_scores, failed = [], [], [], 0
            undrawn: list[tuple[float, Path, Path]] = []  # (InstmIoU, photo, label)
            for k, (photo, label) in enumerate(pairs):
                row: dict[str, Any] = {"set": name, "image": photo.name}
                try:
                    rgb = read_rgb(photo)
                    gt = read_labels(label, rgb.shape[:2])
                    t0 = time.perf_counter()
                    pred = [p.mask for p in seg.predict(rgb)]
                    secs.append(time.perf_counter() - t0)
                except CableSortError as e:  # a bad photo is a row, not the end of the run
                    row["error"] = str(e)
                    f.write(json.dumps(row) + "\n")
                    failed += 1
                    continue
                s = score_image(pred, gt)
                scores.append(s)
                fg = np.logical_or.reduce(gt) if gt else np.zeros(rgb.shape[:2], bool)
                grouping = score_image([m & fg for m in pred], gt)
                group_scores.append(grouping)
                row.update(
                    n_true=len(gt),
                    n_pred=len(pred),
                    sem_iou=round(s.sem_iou, 4),
                    inst_miou=round(_miou(s), 4),
                    grouping_miou=round(_miou(grouping), 4),
                )
                rows.append(row)
                f.write(json.dumps(row) + "\n")
                if k < overlays:
                    tile = grid([_overlay(rgb, gt, "true"), _overlay(rgb, pred, model)], cols=2)
                    write_jpg(root / "real_overlays" / f"{name}_{photo.stem}.{tag}.jpg", tile)
                else:
                    undrawn.append((row["inst_miou"], photo, label))
            if worst > 0 and undrawn:
                picked = sorted(undrawn, key=lambda t: (t[0], t[1].name))[:worst]
                for _, photo, label in picked:  # read and scored once already: no errors here
                    rgb = read_rgb(photo)
                    gt = read_labels(label, rgb.shape[:2])
                    pred = [p.mask for p in seg.predict(rgb)]
                    tile = grid([_overlay(rgb, gt, "true"), _overlay(rgb, pred, model)], cols=2)
                    write_jpg(root / "real_overlays" / f"{name}_{photo.stem}.{tag}.jpg", tile)
                summary.setdefault("worst", {})[name] = [[p.name, v] for v, p, _ in picked]
            if failed or unlabelled:
                summary.setdefault("not_scored", {})[name] = {
                    "failed": failed,
                    "unlabelled": unlabelled,
                }
            if scores:
                summary[name] = _row(aggregate(scores), secs, aggregate(group_scores))
                pooled_scores += scores
                pooled_secs += secs
                pooled_group += group_scores
    if not pooled_scores:
        raise SpecError("--images", "no photo could be scored (see the rows' errors)")
    summary["all"] = _row(aggregate(pooled_scores), pooled_secs, aggregate(pooled_group))
    summary["model"] = model
    summary["hardware"] = hardware(torch_threads())
    summary["environment"] = environment()
    atomic_write_json(root / f"real.{tag}.json", summary, indent=1)
    return summary


def _miou(s: Any) -> float:
    return float(np.mean(s.matched_ious)) if s.matched_ious else 1.0


def _row(s: Any, secs: list[float], grouping: Any) -> dict[str, Any]:
    return {
        "sem_iou": round(s.sem_iou, 4),
        "inst_miou": round(s.inst_miou, 4),
        "grouping_miou": round(grouping.inst_miou, 4),
        "f1": round(s.f1, 4),
        "fps": round(1.0 / float(np.mean(secs[1:] or secs)), 2),
        "n_images": len(secs),
    }


def format_real(summary: dict[str, Any]) -> str:
    """One line per photo folder and the pooled row."""
    lines = [f"real photos, {summary['model']}:   SemIoU  InstmIoU  grouping  F1     FPS    n"]
    for k, s in summary.items():
        if isinstance(s, dict) and "inst_miou" in s:  # a folder's row (not "environment")
            lines.append(
                f"  {k:<12} {s['sem_iou']:.3f}   {s['inst_miou']:.3f}    "
                f"{s.get('grouping_miou', float('nan')):.3f}     {s['f1']:.3f}  "
                f"{s['fps']:5.1f}  {s['n_images']}"
            )
    for k, n in summary.get("not_scored", {}).items():
        lines.append(
            f"  not scored in {k}: {n['failed']} failed (their errors are in the .jsonl rows), "
            f"{n['unlabelled']} without a label map"
        )
    for k, w in summary.get("worst", {}).items():
        lines.append(f"  worst in {k}: " + ", ".join(f"{n} {v:.3f}" for n, v in w))
    return "\n".join(lines)
