"""``cablesort bench compare``: several segmenters on the same images, with bootstrap intervals.

Every model (a registered name, each with its own checkpoint or the shipped one) segments every
image of one dataset folder, optionally under one of :data:`cablesort.bench.robustness.
PERTURBATIONS` (``grey`` for a monochrome camera). Each model's InstmIoU, SemIoU, F1 and their
mean (the *objective*) get a 95 % bootstrap interval over images, and every model's difference
from the first gets a *paired* interval (the same resampled images for both). Two checkpoints
whose difference interval straddles zero are not told apart by this set of images, whatever their
point values say. The per-image sums are written too, so any other statistic can be computed
from ``compare.json`` without segmenting again. With an output folder every image's row is
appended to ``compare.rows.jsonl`` as soon as it is scored, and a run of the same comparison
started again goes on from there.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cablesort.bench.environment import environment, hardware, torch_threads
from cablesort.bench.stats import METRICS, bootstrap_metrics, image_totals
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb

__all__ = ["Entry", "bench_compare", "format_compare", "entry_label"]

Entry = tuple[str, str | None]
"""(segmenter name, checkpoint path or None for the shipped weights)."""


def entry_label(entry: Entry) -> str:
    """``model`` or ``model@checkpoint``: how a compared model is named in tables."""
    model, ck = entry
    return model if ck is None else f"{model}@{ck}"


def bench_compare(
    data: str | Path | list[str | Path],
    entries: list[Entry],
    out: str | Path | None = None,
    perturb: str = "clean",
    limit: int | None = None,
    holdout: bool = False,
    n_boot: int = 2000,
    seed: int = 0,
) -> dict[str, Any]:
    """Score each model on the same images and bootstrap their metrics and differences.

    Args:
        data: A dataset folder (COCO ``annotations.json``; a cablesort dataset or your photos),
            or several, scored as one set (image ids as ``folder:id`` then).
        entries: The models, the first one the baseline of the differences.
        out: Folder for ``compare.json`` (None: not written).
        perturb: One image change of :data:`~cablesort.bench.robustness.PERTURBATIONS`.
        limit: At most this many images (the first of each folder).
        holdout: Score the training hold-out of each folder (its last 10 %) instead.
        n_boot: Bootstrap resamples of the images.
        seed: Seed of the resampling.

    Returns:
        ``{"models": [{"label", "model", "checkpoint", metric: [value, lo, hi], "errors"?}],
        "vs_first": [{"label", metric: [diff, lo, hi]}], "images": [image ids scored],
        "per_image": {label: (N, 5) sums as lists}, "n_images", "skipped": [unreadable images,
        left out for every model], "perturb", "n_boot", ...}``.

    Raises:
        SpecError: no model, an unknown change, an empty folder, or a model that cannot load
            (before the first image is segmented).
    """
    from cablesort.bench.robustness import PERTURBATIONS
    from cablesort.dataset.reader import load_coco_dir, split_holdout
    from cablesort.perception.instance import instances_from_coco
    from cablesort.perception.metrics import score_image
    from cablesort.perception.segmenter import get_segmenter

    if not entries:
        raise SpecError("--model", "at least one model to compare")
    if perturb not in PERTURBATIONS:
        raise SpecError("--perturb", f"unknown {perturb!r}; known: {list(PERTURBATIONS)}")
    if n_boot < 100:
        raise SpecError("--boot", f"at least 100 resamples, got {n_boot}")
    folders = [Path(d) for d in (data if isinstance(data, list) else [data])]
    items = []
    for d in folders:
        got = split_holdout(d, 0.1)[1] if holdout else load_coco_dir(d)
        if not got:
            raise SpecError("--data", f"no images in {d}")
        name = f"{d}:" if len(folders) > 1 else ""
        items += [(p, a, f"{name}{i}" if name else i) for p, a, i in got[:limit]]
    labels = [entry_label(e) for e in entries]
    if len(set(labels)) != len(labels):
        raise SpecError("--model", f"a model is listed twice: {labels}")
    segs = [get_segmenter(m, ck) for m, ck in entries]  # every model loads before any image
    header = {
        "data": [str(d) for d in folders],
        "models": labels,
        "perturb": perturb,
        "holdout": holdout,
        "limit": limit,
    }
    rows_file = ensure_writable_dir(out) / "compare.rows.jsonl" if out is not None else None
    done = _rows_done(rows_file, header)
    if rows_file is not None and not done:
        rows_file.write_text(json.dumps({"header": header}) + "\n")  # a fresh file
    for path, anns, image_id in items:
        if str(image_id) in done:
            continue
        try:
            rgb, gt = PERTURBATIONS[perturb](
                read_rgb(path), [g.mask for g in instances_from_coco(anns)]
            )
        except Exception as e:  # noqa: BLE001 - an unreadable image is left out, for every model
            row: dict[str, Any] = {
                "image": image_id,
                "skipped": f"{path.name}: {type(e).__name__}: {e}",
            }
        else:
            row = {"image": image_id, "totals": [], "errors": []}
            for seg in segs:
                try:
                    pred = [p.mask for p in seg.predict(rgb)]
                    err = None
                except Exception as e:  # noqa: BLE001 - one bad image must not end the benchmark
                    pred, err = [], f"{path.name}: {type(e).__name__}: {e}"
                row["totals"].append(image_totals([score_image(pred, gt)])[0].tolist())
                row["errors"].append(err)
        done[str(image_id)] = row
        if rows_file is not None:  # after every image: nothing finished is lost
            with rows_file.open("a") as f:
                f.write(json.dumps(row) + "\n")
    rows = [done[str(i)] for _, _, i in items if str(i) in done]
    used = [r["image"] for r in rows if "skipped" not in r]
    skipped = [r["skipped"] for r in rows if "skipped" in r]
    errors = [
        [r["errors"][k] for r in rows if r.get("errors") and r["errors"][k]]
        for k in range(len(entries))
    ]
    if not used:
        where = ", ".join(str(d) for d in folders)
        raise SpecError("--data", f"no readable image in {where}: {skipped[0]}")
    totals = [
        np.array([r["totals"][k] for r in rows if "skipped" not in r]) for k in range(len(entries))
    ]
    boot = bootstrap_metrics(totals, n_boot=n_boot, seed=seed)
    models = []
    for (model, ck), label, row, err in zip(entries, labels, boot["models"], errors, strict=True):
        models.append({"label": label, "model": model, "checkpoint": ck, **row})
        if err:
            models[-1]["errors"] = err[:20]
    result = {
        "data": ", ".join(str(d) for d in folders),
        "perturb": perturb,
        "holdout": holdout,
        "n_images": len(used),
        "skipped": skipped[:20],
        "n_boot": n_boot,
        "seed": seed,
        "models": models,
        "vs_first": [{"label": lb, **d} for lb, d in zip(labels, boot["vs_first"], strict=True)],
        "images": used,
        "per_image_columns": ["sem_iou", "matched_iou_sum", "n_gt", "tp", "n_pred"],
        "per_image": {lb: t.tolist() for lb, t in zip(labels, totals, strict=True)},
        "threads": torch_threads(),
        "hardware": hardware(torch_threads()),
        "environment": environment(),
    }
    if out is not None:
        atomic_write_json(Path(out) / "compare.json", result, indent=1)
    return result


def _rows_done(rows_file: Path | None, header: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The rows of an earlier run of the same comparison (same folders, models, change and
    limit), by image id; empty when there is none or it compared something else (it is then
    started again). A last line cut off by an interrupted write is dropped."""
    if rows_file is None or not rows_file.is_file():
        return {}
    lines = rows_file.read_text().splitlines()
    try:
        if json.loads(lines[0]).get("header") != header:
            return {}
    except (ValueError, IndexError, AttributeError):
        return {}
    done: dict[str, dict[str, Any]] = {}
    for line in lines[1:]:
        try:
            r = json.loads(line)
        except ValueError:
            continue
        done[str(r["image"])] = r
    return done


def format_compare(r: dict[str, Any]) -> str:
    """Each model's metrics with their intervals, then each model against the first (a ``*``
    marks a difference whose interval excludes zero)."""
    W = 28
    head = f"{'model':<40} " + " ".join(f"{m:>{W}}" for m in METRICS)

    def cell(v: list[float], star: bool = False) -> str:
        mark = "*" if star and (v[1] > 0 or v[2] < 0) else " "
        return f"{v[0]:.4f} [{v[1]:.4f}, {v[2]:.4f}]{mark}".rjust(W)

    lines = [
        f"compare: {r['n_images']} images of {r['data']} ({r['perturb']}), 95 % bootstrap "
        f"intervals over images ({r['n_boot']} resamples)",
        head,
    ]
    lines += [
        f"{m['label'][:40]:<40} " + " ".join(cell(m[k]) for k in METRICS) for m in r["models"]
    ]
    if len(r["models"]) > 1:
        lines += [f"difference from {r['models'][0]['label']} (paired; * interval excludes 0)"]
        lines += [
            f"{d['label'][:40]:<40} " + " ".join(cell(d[k], True) for k in METRICS)
            for d in r["vs_first"][1:]
        ]
    if r.get("skipped"):
        lines.append(f"{len(r['skipped'])} unreadable images left out, e.g. {r['skipped'][0]}")
    for m in r["models"]:
        if m.get("errors"):
            lines.append(f"{m['label']}: {len(m['errors'])} images failed, e.g. {m['errors'][0]}")
    return "\n".join(lines)
