"""``cablesort bench table2``: segmentation quality and speed of every registered model.

SemIoU, InstmIoU and F1 as in :mod:`cablesort.perception.metrics`; COCO mask AP from
pycocotools; FPS of end-to-end ``predict`` (one image at a time, wall clock) on this machine.

For the first ``figures`` images, Fig. 3-style panels (masks, centerlines, crossings, the planned
grasp points as yellow circles and their tangents in red) are drawn for the ground truth and for
every model, side by side: ``DIR/fig3/<image id>.jpg`` (each panel also as
``DIR/fig3/<image id>.<source>.png``). A model that fails on an image counts
that image as empty (its error is kept in the summary); a model that cannot load is reported
and skipped (a row an earlier run measured for it, e.g. from the YOLO venv, is kept).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from cablesort.bench.environment import environment, hardware, torch_threads
from cablesort.dataset.layout import DatasetDir
from cablesort.errors import CableSortError, SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import (
    aggregate,
    by_luma_gap,
    ideal_grouping,
    luma_gaps,
    score_image,
)

__all__ = ["PAPER_TABLE2", "bench_table2", "format_table2"]

PAPER_TABLE2 = {
    "FASTDLO": (0.55, 0.16, 0.32, 1.87),
    "RT-DLO": (0.43, 0.12, 0.27, 4.29),
    "YOLOv8-seg": (0.82, 0.36, 0.55, 52.19),
    "Mask2Former": (0.95, 0.93, 0.99, 1.91),
}


def _coco_ap(data: Path, dets: list[dict[str, Any]], img_ids: list[int]) -> float:
    import contextlib
    import io

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    if not dets:
        return 0.0
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(DatasetDir(data).annotations))
        dt = gt.loadRes(dets)
        ev = COCOeval(gt, dt, "segm")
        ev.params.imgIds = img_ids
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return float(ev.stats[0])


def _fig3_panel(rgb: np.ndarray, masks: list[np.ndarray], image: Path, title: str) -> np.ndarray:
    """One Fig. 3 panel: segmentation + structure + grasp plan, titled."""
    from cablesort.grasp.inputs import find_calibration
    from cablesort.pipeline import plan_image
    from cablesort.viz import overlay_plan, put_title

    try:
        calib = find_calibration(image, None)
    except CableSortError:  # no calibration beside the image: segmentation + structure only
        calib = None
    st, plan = plan_image(rgb, masks, calib)
    panel = overlay_plan(rgb, st, plan)
    panel = np.ascontiguousarray(panel)
    put_title(panel, title)
    return panel


def bench_table2(
    data: str | Path,
    out: str | Path,
    models: list[tuple[str, str | None]],
    limit: int | None = None,
    figures: int = 4,
) -> dict[str, Any]:
    """Score ``(name, checkpoint)`` models on a dataset folder; writes ``table2.summary.json``
    and, for the first ``figures`` images, Fig. 3 panels in ``DIR/fig3/``."""
    from cablesort.dataset.coco import encode_mask
    from cablesort.dataset.reader import load_coco_dir
    from cablesort.perception.segmenter import get_segmenter

    data = Path(data)
    items = load_coco_dir(data)[:limit]
    if not items:
        raise SpecError("--data", f"no images in {data}")
    root = ensure_writable_dir(out)
    summary: dict[str, Any] = {}
    done = root / "table2.summary.json"
    if done.is_file():  # rows of models benchmarked before (e.g. from another venv) are kept
        summary = json.loads(done.read_text())
    fig_items = items[:figures]
    panels: dict[int, dict[str, np.ndarray]] = {}
    for path, anns, img_id in fig_items:
        rgb = read_rgb(path)
        gt = [g.mask for g in instances_from_coco(anns)]
        panels[img_id] = {"ground truth": _fig3_panel(rgb, gt, path, "ground truth")}
    for name, ckpt in models:
        try:
            seg = get_segmenter(name, ckpt)
        except CableSortError as e:
            if "error" not in summary.get(name, {"error": ""}):
                continue  # keep the row an earlier run (e.g. another venv) measured
            summary[name] = {"error": str(e)}
            continue
        scores, ideal, dets, secs, errors = [], [], [], [], []
        gaps: list[float] = []
        for path, anns, img_id in items:
            rgb = read_rgb(path)
            t0 = time.perf_counter()
            try:
                pred = seg.predict(rgb)
            except Exception as e:  # noqa: BLE001 - one bad image must not end the benchmark
                errors.append(f"{path.name}: {type(e).__name__}: {e}")
                pred = []
            secs.append(time.perf_counter() - t0)
            if img_id in panels:
                panels[img_id][name] = _fig3_panel(rgb, [p.mask for p in pred], path, name)
            masks, gt = [p.mask for p in pred], [g.mask for g in instances_from_coco(anns)]
            scores.append(score_image(masks, gt))
            ideal.append(score_image(ideal_grouping(masks, gt), gt))
            gaps += luma_gaps(rgb, gt)
            for p in pred:
                dets.append(
                    {
                        "image_id": img_id,
                        "category_id": 1,
                        "score": p.score,
                        "segmentation": encode_mask(p.mask),
                    }
                )
        s = aggregate(scores)
        summary[name] = {
            "sem_iou": round(s.sem_iou, 4),
            "inst_miou": round(s.inst_miou, 4),
            "f1": round(s.f1, 4),
            # diagnostic: InstmIoU of this foreground under ideal grouping (metrics.ideal_grouping)
            "inst_miou_ideal_grouping": round(aggregate(ideal).inst_miou, 4),
            # diagnostic: per true cable, IoU by the luma gap to the cables it touches
            "inst_miou_by_luma_gap": by_luma_gap([v for s in scores for v in s.matched_ious], gaps),
            "ap": round(_coco_ap(data, dets, [i for *_, i in items]), 4),
            "fps": round(1.0 / float(np.mean(secs[1:] or secs)), 2),
            "n_images": len(items),
            "hardware": hardware(torch_threads()),
            "environment": environment(),
        }
        if errors:
            summary[name]["errors"] = errors[:20]
        atomic_write_json(done, summary, indent=1)  # after every model: nothing finished is lost
    if panels:
        _write_fig3(root / "fig3", panels)
    atomic_write_json(done, summary, indent=1)
    with open(root / "table2.models.json", "w") as f:
        json.dump([{"name": n, "checkpoint": c} for n, c in models], f)
    return summary


def _write_fig3(folder: Path, panels: dict[int, dict[str, np.ndarray]]) -> None:
    """Per image: one panel file per source, and the grid of all panels present in the folder
    (ground truth first), so models benchmarked in separate runs share one figure."""
    import imageio.v3 as iio

    from cablesort.io import write_jpg, write_png
    from cablesort.viz import grid

    folder.mkdir(exist_ok=True)
    for img_id, row in panels.items():
        for name, tile in row.items():
            write_png(folder / f"{img_id}.{name.replace(' ', '_')}.png", tile)
        files = sorted(
            folder.glob(f"{img_id}.*.png"), key=lambda f: (".ground_truth." not in f.name, f.name)
        )
        write_jpg(folder / f"{img_id}.jpg", grid([iio.imread(f)[..., :3] for f in files]))


def format_table2(summary: dict[str, Any]) -> str:
    """The paper's Table II beside ours."""
    lines = ["Table II  SemIoU  InstmIoU  F1    AP    FPS", "paper:"]
    for k, (a, b, c, d) in PAPER_TABLE2.items():
        lines.append(f"  {k:<12} {a:.2f}    {b:.2f}     {c:.2f}   -     {d:.2f}")
    lines.append("ours:")
    for k, s in summary.items():
        if "error" in s:
            lines.append(f"  {k:<12} {s['error']}")
        else:
            lines.append(
                f"  {k:<12} {s['sem_iou']:.2f}    {s['inst_miou']:.2f}     {s['f1']:.2f}"
                f"   {s['ap']:.2f}  {s['fps']:.2f}  (n={s['n_images']}, {s['hardware']})"
            )
            if "inst_miou_ideal_grouping" in s:
                lines.append(
                    f"  {'':<12} InstmIoU if its foreground were grouped ideally: "
                    f"{s['inst_miou_ideal_grouping']:.2f}"
                )
            if s.get("inst_miou_by_luma_gap"):
                parts = [
                    f"{k} {v['inst_miou']:.2f} (n={v['n']})"
                    for k, v in s["inst_miou_by_luma_gap"].items()
                ]
                lines.append(
                    f"  {'':<12} InstmIoU by luma gap to a touching cable: " + ", ".join(parts)
                )
    return "\n".join(lines)
