"""The other segmenters: classical baseline, Mask2Former (HF, from config), YOLOv8-seg."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.perception.segmenter import get_segmenter, registered


def _fg_iou(pred, sample) -> float:
    fg = np.logical_or.reduce([p.mask for p in pred]) if pred else np.zeros_like(sample.seg, bool)
    true_fg = sample.seg >= 0
    return float((fg & true_fg).sum() / (fg | true_fg).sum())


def test_classical_finds_cables_and_nothing_on_a_plain_table(samples):
    seg = get_segmenter("classical")
    s = samples[3]
    pred = seg.predict(s.rgb)
    assert pred and all(p.mask.shape == s.seg.shape for p in pred)
    assert _fg_iou(pred, s) > 0.4
    assert seg.predict(np.full((240, 320, 3), 120, np.uint8)) == []
    with pytest.raises(SpecError, match="^image:"):
        seg.predict(np.zeros((10, 10), np.uint8))
    with pytest.raises(SpecError, match="^--checkpoint:"):
        get_segmenter("classical", __file__)


def test_every_builtin_model_is_registered():
    names = registered()
    assert {"fastseg", "classical"} <= set(names)
    with pytest.raises(SpecError, match="registered: "):
        get_segmenter("no-such-model")


@pytest.fixture(scope="module")
def tiny_ds(tmp_path_factory):
    from cablesort.dataset.writer import write_dataset

    root = tmp_path_factory.mktemp("models") / "ds"
    write_dataset(root, [3, 5, 11], progress=False)
    return root


def test_mask2former_builds_from_config_trains_and_round_trips(tiny_ds, tmp_path):
    pytest.importorskip("transformers")
    torch = pytest.importorskip("torch")
    from cablesort.perception.mask2former import Mask2Former, Mask2FormerCfg
    from cablesort.perception.train import TrainCfg, train_model
    from cablesort.perception.trainers import make_adapter

    torch.manual_seed(0)
    mcfg = Mask2FormerCfg(
        width=128, hidden_sizes=(16, 16, 32, 32), embedding_size=16, hidden_dim=32, num_queries=6
    )
    ad = make_adapter("mask2former", mcfg)
    cfg = TrainCfg(steps=24, batch=2, lr=1e-3, val_frac=0.34, val_every=24, ckpt_every=8)
    train_model(ad, tiny_ds, tmp_path / "run", cfg, progress=False)
    log = [json.loads(x) for x in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert np.mean([r["loss"] for r in log[-6:]]) < 0.8 * np.mean([r["loss"] for r in log[:6]])
    seg = Mask2Former.from_checkpoint(tmp_path / "run" / "best.pt")
    assert seg.cfg == mcfg and seg.meta["seed_range"] == [3, 11]
    rgb = np.random.default_rng(0).integers(0, 255, (100, 150, 3), dtype=np.uint8)
    pred = seg.predict(rgb)  # any size; masks come back at the input size, never overlapping
    assert all(p.mask.shape == (100, 150) for p in pred)
    if len(pred) > 1:
        assert np.sum([p.mask for p in pred], axis=0).max() == 1
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(SpecError, match="^--checkpoint: cannot load"):
        Mask2Former.from_checkpoint(bad)


def test_yolo_polygons_cover_the_masks_and_a_tiny_run_trains(tiny_ds, tmp_path):
    pytest.importorskip("ultralytics")  # the optional [yolo] extra (own venv in .ci/run)
    import cv2
    from ultralytics.data.utils import polygon2mask

    from cablesort.dataset.reader import load_coco_dir
    from cablesort.perception.instance import instances_from_coco
    from cablesort.perception.yolo import (
        YoloSeg,
        export_yolo_dataset,
        mask_polygon,
        train_yolo,
        tune_yolo,
    )

    # a cable cut in two by another stays one polygon whose fill covers both pieces
    for _, anns, _ in load_coco_dir(tiny_ds):
        for inst in instances_from_coco(anns):
            poly = mask_polygon(inst.mask)
            fill = np.zeros(inst.mask.shape, np.uint8)
            cv2.fillPoly(fill, [np.round(poly).astype(np.int32)], 1)
            inter = (fill.astype(bool) & inst.mask).sum()
            assert inter / inst.mask.sum() > 0.85
    # the exported labels, rasterised the way ultralytics does, are the masks (not shifted)
    export_yolo_dataset(tiny_ds, tmp_path / "yds")
    ious = []
    for _, anns, img_id in load_coco_dir(tiny_ds):
        part = "val" if (tmp_path / "yds/labels/val" / f"{img_id}.txt").is_file() else "train"
        text = (tmp_path / f"yds/labels/{part}/{img_id}.txt").read_text()
        lines = [ln for ln in text.splitlines() if ln.strip()]
        masks = [i.mask for i in instances_from_coco(anns) if i.mask.any()]
        assert len(lines) == len(masks)
        for line, m in zip(lines, masks, strict=True):
            h, w = m.shape
            xy = np.array(line.split()[1:], float).reshape(-1, 2) * [w, h]
            lab = polygon2mask((h, w), [xy.reshape(-1)], color=1).astype(bool)
            ious.append((lab & m).sum() / (lab | m).sum())
    assert np.mean(ious) > 0.95, np.mean(ious)
    with pytest.raises(SpecError, match="--mask-ratio"):
        train_yolo(tiny_ds, tmp_path / "ybad", epochs=1, mask_ratio=3)
    best = train_yolo(tiny_ds, tmp_path / "yrun", epochs=1, batch=2, workers=0)
    assert best.is_file()
    seg = YoloSeg.from_checkpoint(best)
    assert seg.post.min_score == 0.25  # ultralytics' default until tuned
    # tune: the threshold chosen on the hold-out travels in the checkpoint
    chosen = tune_yolo(best, tiny_ds, tmp_path / "tuned.pt", grid=(0.02, 0.3))
    assert chosen["min_score"] in (0.02, 0.3)
    tuned = YoloSeg.from_checkpoint(tmp_path / "tuned.pt")
    assert tuned.post.min_score == chosen["min_score"]
    from cablesort.dataset.reader import split_holdout
    from cablesort.io import read_rgb
    from cablesort.perception.metrics import aggregate, score_image
    from cablesort.perception.tune import objective

    hold = split_holdout(tiny_ds, 0.1)[1]  # the objective recomputed on the hold-out
    again = aggregate(
        [
            score_image(
                [p.mask for p in tuned.predict(read_rgb(path))],
                [g.mask for g in instances_from_coco(anns)],
            )
            for path, anns, _ in hold
        ]
    )
    assert chosen["objective"] == pytest.approx(objective(again), abs=1e-3)
    import torch

    threads = torch.get_num_threads()
    pred = seg.predict(np.zeros((120, 160, 3), np.uint8))
    assert all(p.mask.shape == (120, 160) for p in pred)
    assert torch.get_num_threads() == threads  # ultralytics would pin cpu_count - 1
    meta = json.loads((tmp_path / "yrun" / "cablesort_meta.json").read_text())
    assert meta["seed_range"] == [3, 11]
    # --init: a new run starts from those weights (not from random ones)
    with pytest.raises(SpecError, match="--init"):
        train_yolo(tiny_ds, tmp_path / "ybad", epochs=1, init=tmp_path / "missing.pt")
    best2 = train_yolo(tiny_ds, tmp_path / "yrun2", epochs=1, batch=2, workers=0, init=best)
    meta2 = json.loads((tmp_path / "yrun2" / "cablesort_meta.json").read_text())
    assert meta2["init"] == str(best) and best2.is_file()
