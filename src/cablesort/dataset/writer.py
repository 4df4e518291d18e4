"""Write a synthetic COCO dataset: parallel over processes, deterministic, resumable.

Layout of ``DIR``::

    images/<seed>.png      RGB image
    parts/<seed>.json      that image's COCO ``image`` entry and ``annotations``
    gt/<seed>.json         ground truth; written last, so its presence means "seed finished"
    failed/<seed>.json     reason a seed could not be made (e.g. sim_unstable); not retried
    annotations.json       COCO instances of every finished seed, rebuilt at the end of a run

Every file is written atomically (temporary file + rename), so an interrupted run leaves no
half-written file behind and a rerun skips exactly the finished seeds.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cablesort.dataset.coco import CATEGORIES
from cablesort.dataset.layout import DatasetDir
from cablesort.errors import SpecError
from cablesort.io import atomic_write_json, ensure_writable_dir, write_png
from cablesort.seeds import SPLITS

__all__ = ["SPLITS", "DatasetReport", "split_seeds", "write_dataset", "merge_annotations"]


@dataclass(frozen=True)
class DatasetReport:
    """What a run did: seeds written now, skipped as already finished, failed (with reasons)."""

    written: int
    skipped: int
    failed: dict[int, str]
    n_images: int
    n_annotations: int


def split_seeds(split: str, n: int, seed_start: int | None = None) -> list[int]:
    """Seeds of ``n`` images of a split, checked to stay inside the split's range.

    Raises:
        SpecError: unknown split, or a range that leaves the split.
    """
    if split not in SPLITS:
        raise SpecError("--split", f"must be one of {sorted(SPLITS)}, got {split!r}")
    lo, hi = SPLITS[split]
    start = lo if seed_start is None else int(seed_start)
    if start < lo or start + n > hi:
        raise SpecError(
            "--seed-start", f"{split} seeds must lie in [{lo}, {hi}), got [{start}, {start + n})"
        )
    return list(range(start, start + n))


def _is_done(out: Path, seed: int) -> bool:
    d = DatasetDir(out)
    return d.gt(seed).exists() or d.failed(seed).exists()


def _make_one(
    seed: int, out: str, width: int, height: int, scenes: str = "classic"
) -> tuple[int, str | None]:
    """Worker: render one seed and write its files. Returns (seed, failure reason or None)."""
    from cablesort.dataset.sample import coco_annotations, gt_record, render_sample
    from cablesort.errors import SimulationUnstable
    from cablesort.sim.scene import scene_preset

    d = DatasetDir(out)
    try:
        sample = render_sample(seed, scene_preset(scenes, width, height))
    except SimulationUnstable as e:
        atomic_write_json(
            d.failed(seed),
            {"seed": seed, "reason": "sim_unstable", "detail": str(e)},
        )
        return seed, f"sim_unstable: {e}"
    write_png(d.image(seed), sample.rgb)
    h, w = sample.rgb.shape[:2]  # the scene may draw its own size (rich scenes)
    image = {"id": seed, "file_name": f"images/{seed}.png", "width": w, "height": h}
    atomic_write_json(
        d.part(seed),
        {"image": image, "annotations": coco_annotations(sample, seed)},
    )
    atomic_write_json(d.gt(seed), gt_record(sample))
    return seed, None


def merge_annotations(out: Path) -> tuple[int, int]:
    """Rebuild ``annotations.json`` from every finished seed's part file.

    Returns:
        (number of images, number of annotations).
    """
    images: list[dict[str, Any]] = []
    anns: list[dict[str, Any]] = []
    d = DatasetDir(out)
    for p in d.parts():
        if not d.gt(p.stem).exists():
            continue
        part = json.loads(p.read_text())
        images.append(part["image"])
        anns.extend(part["annotations"])
    coco = {
        "info": {"description": "CableSort synthetic stacked cables", "version": "1"},
        "images": images,
        "annotations": anns,
        "categories": CATEGORIES,
    }
    atomic_write_json(d.annotations, coco)
    return len(images), len(anns)


def write_dataset(
    out: str | Path,
    seeds: Sequence[int] | Iterable[int],
    workers: int = 1,
    width: int = 640,
    height: int = 480,
    progress: bool = True,
    scenes: str = "classic",
) -> DatasetReport:
    """Render every seed not yet finished in ``out`` and rebuild ``annotations.json``.

    Args:
        out: Output folder (created if needed).
        seeds: Scene seeds, one image each.
        workers: Worker processes (each renders with its own EGL context).
        width: Image width, px.
        height: Image height, px.
        progress: Show a progress bar.
        scenes: Scene distribution (:data:`cablesort.sim.scene.SCENE_PRESETS`); recorded in
            ``out/scenes.json``, and a folder refuses seeds of another distribution.

    Raises:
        OutputError: ``out`` cannot be written.
        SpecError: bad ``workers``/size.
    """
    if workers < 1:
        raise SpecError("--workers", f"must be >= 1, got {workers}")
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise SpecError("--width/--height", f"must be in [16, 8192] px, got {width}x{height}")
    from cablesort.sim.scene import scene_preset

    scene_preset(scenes)  # an unknown name fails before any work
    root = ensure_writable_dir(out)
    meta = root / "scenes.json"
    if meta.is_file() and json.loads(meta.read_text()).get("scenes") != scenes:
        raise SpecError("--scenes", f"{root} holds {meta.read_text().strip()}, not {scenes!r}")
    atomic_write_json(meta, {"scenes": scenes})
    for sub in DatasetDir.SUBDIRS:
        (root / sub).mkdir(exist_ok=True)
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if any(s < 0 for s in seeds):
        raise SpecError("--seed-start", "seeds must be >= 0")
    todo = [s for s in seeds if not _is_done(root, s)]
    failed: dict[int, str] = {}
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="dataset", unit="img", disable=not progress)
    try:
        if workers == 1 or len(todo) <= 1:
            for s in todo:
                _, err = _make_one(s, str(root), width, height, scenes)
                if err:
                    failed[s] = err
                bar.update()
        else:
            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futs = [pool.submit(_make_one, s, str(root), width, height, scenes) for s in todo]
                for f in as_completed(futs):
                    try:
                        s, err = f.result()
                    except Exception as e:  # a crashed worker must not kill the run
                        s, err = -1, str(e)
                    if err:
                        failed[s] = err
                    bar.update()
    finally:
        bar.close()
        n_img, n_ann = merge_annotations(root)
    return DatasetReport(len(todo) - len(failed), len(seeds) - len(todo), failed, n_img, n_ann)
