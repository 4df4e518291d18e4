"""The command line: outputs and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from cablesort.cli import main


def test_scene_command_writes_picture_overlay_spec_and_gt(tmp_path, capsys):
    assert main(["scene", "--seed", "2", "--out", str(tmp_path)]) == 0
    for suffix in (".png", ".overlay.png", ".spec.json", ".gt.json", ".coco.json"):
        assert (tmp_path / f"scene_2{suffix}").stat().st_size > 100
    gt = json.loads((tmp_path / "scene_2.gt.json").read_text())
    spec = json.loads((tmp_path / "scene_2.spec.json").read_text())
    assert len(gt["cables"]) == len(spec["cables"])
    assert "crossings" in capsys.readouterr().out


def test_unwritable_out_prints_one_line_and_exits_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "cablesort.cli",
            "dataset",
            "--out",
            str(blocker / "d"),
            "--n",
            "1",
            "--seed-start",
            "5",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert r.stderr.startswith("cablesort: error: --out: cannot write to")


def test_bad_split_range_is_one_line_error(tmp_path, capsys):
    rc = main(["dataset", "--out", str(tmp_path), "--split", "val", "--n", "2000"])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("cablesort: error: --seed-start:")


def test_segment_command_handles_any_size_and_bad_files(samples, tmp_path, capsys):
    from pycocotools import mask as mask_utils

    rgb = samples[5].rgb
    big = cv2.resize(rgb, (1000, 750))  # a "photo" of another size and aspect
    cv2.imwrite(str(tmp_path / "a.png"), rgb[..., ::-1])
    cv2.imwrite(str(tmp_path / "b.jpg"), big[::-1, :, ::-1][:700])
    (tmp_path / "c.png").write_text("not an image")
    out = tmp_path / "out"
    images = [tmp_path / n for n in ("a.png", "missing.png", "b.jpg", "c.png")]
    rc = main(["segment", *map(str, images), "--out", str(out), "--model", "classical"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        sum("no such file" in e for e in err) == 1 and sum("not a readable" in e for e in err) == 1
    )
    for stem, shape in (("a", (480, 640)), ("b", (700, 1000))):
        rec = json.loads((out / f"{stem}.json").read_text())
        recs = rec["instances"]
        assert rec["image"] == str(tmp_path / f"{stem}.{'png' if stem == 'a' else 'jpg'}")
        assert recs and (out / f"{stem}.overlay.png").stat().st_size > 0
        for r in recs:
            m = mask_utils.decode({**r["segmentation"], "counts": r["segmentation"]["counts"]})
            assert m.shape == shape and int(m.sum()) == r["area"] and 0 < r["score"] <= 1
            assert np.allclose(mask_utils.toBbox(r["segmentation"]), r["bbox"], atol=0.01)


def test_segment_keeps_inputs_with_the_same_stem_apart(tmp_path):
    from cablesort.cli.segment import output_stems

    assert output_stems(["a/img0.jpg", "b/img0.jpg", "c/x.png"]) == ["a_img0", "b_img0", "x"]
    assert output_stems(["a/x.png", "a/x.jpg"]) == ["a_x_0", "a_x_1"]
    twice = output_stems([tmp_path / "p.png"] * 2)  # the same file given twice
    assert twice == [f"{tmp_path.name}_p_0", f"{tmp_path.name}_p_1"]
    img = np.zeros((60, 80, 3), np.uint8)
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        cv2.imwrite(str(tmp_path / d / "img0.png"), img)
    out = tmp_path / "out"
    paths = [str(tmp_path / d / "img0.png") for d in ("a", "b")]
    assert main(["segment", *paths, "--out", str(out), "--model", "classical"]) == 0
    for d, p in zip(("a", "b"), paths, strict=True):
        assert json.loads((out / f"{d}_img0.json").read_text())["image"] == p
    assert not (out / "img0.json").exists()


def test_bench_robustness_needs_data_and_known_changes(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:  # argparse: a required flag of this bench
        main(["bench", "robustness", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert "the following arguments are required: --data" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    rc = main(
        ["bench", "robustness", "--data", str(empty), "--out", str(tmp_path), "--perturb", "fog"]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("cablesort: error: --perturb: unknown ['fog']")


@pytest.mark.parametrize(
    "model, flags, msg",
    [
        ("yolov8-seg", ["--photo-aug"], "--photo-aug: fastseg only (not yolov8-seg)"),
        ("yolov8-seg", ["--val-every", "50"], "--val-every: fastseg, mask2former only"),
        ("mask2former", ["--epochs", "3"], "--epochs: yolov8-seg only (not mask2former)"),
        ("fastseg", ["--mask-ratio", "4"], "--mask-ratio: yolov8-seg only (not fastseg)"),
    ],
)
def test_train_refuses_an_option_its_model_does_not_take(tmp_path, capsys, model, flags, msg):
    # before any data is read or any model built: the folder need not even exist
    args = ["train", "--model", model, "--data", str(tmp_path / "none"), "--out", str(tmp_path)]
    assert main([*args, *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
