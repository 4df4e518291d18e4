"""Seed discipline: every training and tuning entry point refuses validation/benchmark seeds."""

from __future__ import annotations

import json

import pytest

from cablesort.cli import main
from cablesort.models import shipped_checkpoint
from cablesort.seeds import BENCH_SEED_START, SPLITS, TEST_STOP, is_eval_seed


def _folder(root, name, info, ids):
    (root / name).mkdir()
    images = [{"id": i, "file_name": f"{i}.png", "height": 8, "width": 8} for i in ids]
    for im in images:
        (root / name / im["file_name"]).touch()
    coco = {"info": info, "images": images, "annotations": []}
    (root / name / "annotations.json").write_text(json.dumps(coco))
    return root / name


def test_ranges_do_not_overlap():
    assert TEST_STOP <= SPLITS["train"][0] < SPLITS["train"][1] <= SPLITS["val"][0]
    assert SPLITS["val"][1] <= BENCH_SEED_START
    assert not is_eval_seed(SPLITS["train"][1] - 1) and is_eval_seed(SPLITS["val"][0])
    assert is_eval_seed(BENCH_SEED_START)


@pytest.mark.parametrize(
    "args",
    [
        ["train", "--model", "fastseg", "--steps", "1"],
        ["train", "--model", "mask2former", "--steps", "1"],
        ["train", "--model", "yolov8-seg", "--epochs", "1"],
        ["tune", "--model", "fastseg", "--checkpoint", str(shipped_checkpoint("fastseg"))],
        ["tune", "--model", "yolov8-seg", "--checkpoint", str(shipped_checkpoint("yolov8-seg"))],
    ],
    ids=["train-fastseg", "train-mask2former", "train-yolo", "tune-fastseg", "tune-yolo"],
)
def test_every_training_and_tuning_entry_point_refuses_eval_seeds(tmp_path, capsys, args):
    val = _folder(tmp_path, "val", {"description": "CableSort synthetic"}, range(9000, 9010))
    out = tmp_path / "out"
    rc = main([*args, "--data", str(val), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"--data: {val} holds CableSort seeds >= 9000" in err
    assert not out.exists()  # refused before anything was written


def test_own_photos_with_any_ids_are_not_refused(tmp_path):
    from cablesort.dataset.reader import load_training_dir, split_holdout

    own = _folder(tmp_path, "own", {}, range(9000, 9010))
    assert len(load_training_dir(own)) == 10
    assert len(split_holdout(own, 0.1)[1]) == 1
