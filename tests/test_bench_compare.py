"""``bench compare``: pooled metrics from per-image sums equal ``aggregate``'s, paired bootstrap
intervals see a consistent gain that the models' own intervals hide, and the bench scores each
model as ``bench robustness`` does."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cablesort.bench.stats import bootstrap_metrics, image_totals, metrics_from_totals
from cablesort.cli import main
from cablesort.dataset.coco import encode_mask
from cablesort.perception.metrics import ImageScore, aggregate


def _scores(rng, n, bonus=0.0):
    """n images with 1-4 cables each, matched IoUs spread widely; ``bonus`` raises every one."""
    out = []
    for _ in range(n):
        k = int(rng.integers(1, 5))
        ious = list(np.clip(rng.uniform(0.2, 0.95, k) + bonus, 0, 1))
        tp = sum(v >= 0.5 for v in ious)
        out.append(
            ImageScore(float(rng.uniform(0.6, 0.95)), ious, tp, k + int(rng.integers(0, 2)), k)
        )
    return out


def test_pooled_metrics_from_totals_equal_aggregate():
    s = _scores(np.random.default_rng(1), 40)
    m = metrics_from_totals(image_totals(s).sum(0), len(s))
    a = aggregate(s)
    assert m["inst_miou"] == pytest.approx(a.inst_miou, abs=1e-12)
    assert m["sem_iou"] == pytest.approx(a.sem_iou, abs=1e-12)
    assert m["f1"] == pytest.approx(a.f1, abs=1e-12)


def test_paired_interval_sees_a_small_consistent_gain_the_model_intervals_hide():
    rng = np.random.default_rng(2)
    base = _scores(rng, 60)
    better = [  # the same images, every matched IoU 0.01 higher
        ImageScore(s.sem_iou, [min(1.0, v + 0.01) for v in s.matched_ious], s.tp, s.n_pred, s.n_gt)
        for s in base
    ]
    r = bootstrap_metrics([image_totals(base), image_totals(better)], n_boot=1000, seed=0)
    lo_b, hi_b = r["models"][0]["inst_miou"][1:]
    lo_g, hi_g = r["models"][1]["inst_miou"][1:]
    assert lo_g < hi_b  # alone, the two models' intervals overlap ...
    d, lo, hi = r["vs_first"][1]["inst_miou"]
    assert 0.008 < d < 0.011 and lo > 0  # ... paired, the gain is clear
    assert r["vs_first"][1]["sem_iou"] == [0.0, 0.0, 0.0]  # SemIoU did not change
    assert r["vs_first"][0]["objective"] == [0.0, 0.0, 0.0]  # the baseline against itself
    with pytest.raises(ValueError):
        bootstrap_metrics([image_totals(base), image_totals(base[:-1])])


def _band(shape, rows, cols):
    m = np.zeros(shape, bool)
    m[rows, cols] = True
    return m


def _folder(root, n=3):
    """Hand-made COCO folder: two crossing bands per image, and one image that cannot be read."""
    import cv2

    shape = (120, 160)
    (root / "images").mkdir(parents=True)
    images, anns = [], []
    for k in range(n + 1):
        over = _band(shape, slice(50 + k, 57 + k), slice(8, 150))
        under = _band(shape, slice(6, 114), slice(70 + 5 * k, 77 + 5 * k)) & ~over
        rgb = np.full((*shape, 3), 80, np.uint8)
        rgb[over], rgb[under] = (210, 50, 40), (40, 60, 210)
        if k < n:
            cv2.imwrite(str(root / "images" / f"{k}.png"), rgb[..., ::-1])
        else:
            (root / "images" / f"{k}.png").write_bytes(b"not a png")
        images.append({"id": k, "file_name": f"images/{k}.png", "height": 120, "width": 160})
        anns += [
            {"id": 2 * k + j, "image_id": k, "category_id": 1, "segmentation": encode_mask(m)}
            for j, m in enumerate((over, under))
        ]
    (root / "annotations.json").write_text(json.dumps({"images": images, "annotations": anns}))


def test_compare_scores_each_model_as_robustness_does(tmp_path, capsys):
    import torch

    from cablesort.bench.compare import bench_compare
    from cablesort.bench.robustness import bench_robustness

    threads = torch.get_num_threads()
    _folder(tmp_path / "d")
    args = ["bench", "compare", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "o")]
    flags = ["--model", "classical", "classical+split", "--boot", "200", "--threads", "1"]
    assert main([*args, *flags]) == 0
    printed = capsys.readouterr().out
    assert "difference from classical" in printed and "1 unreadable images left out" in printed
    r = json.loads((tmp_path / "o" / "compare.json").read_text())
    assert r["n_images"] == 3 and r["images"] == [0, 1, 2] and len(r["skipped"]) == 1
    assert r["threads"] == 1 and torch.get_num_threads() == threads  # recorded, then restored
    assert all(len(v) == 3 for v in r["per_image"].values())
    assert r["vs_first"][0]["inst_miou"] == [0.0, 0.0, 0.0]
    for m in r["models"]:  # the point values are the robustness bench's on the readable images
        rob = bench_robustness(
            tmp_path / "d", tmp_path / "rob", m["model"], limit=3, which=["clean"]
        )
        assert m["inst_miou"][0] == rob["clean"]["inst_miou"]
        assert m["f1"][0] == rob["clean"]["f1"] and m["sem_iou"][0] == rob["clean"]["sem_iou"]
        assert m["inst_miou"][1] <= m["inst_miou"][0] <= m["inst_miou"][2]
    # two folders are one set, their images named by folder
    _folder(tmp_path / "e", n=2)
    two = bench_compare([tmp_path / "d", tmp_path / "e"], [("classical", None)], n_boot=100)
    assert two["n_images"] == 5 and two["images"][-1] == f"{tmp_path / 'e'}:1"


@pytest.mark.parametrize(
    "flags, msg",
    [
        (["--model", "classical", "--checkpoint", "a.pt", "b.pt"], "--checkpoint: one per --model"),
        (["--model", "classical", "classical"], "--model: a model is listed twice"),
        (["--model", "classical", "--perturb", "sepia"], "--perturb: unknown 'sepia'"),
    ],
)
def test_compare_refuses_impossible_requests_in_one_line(tmp_path, capsys, flags, msg):
    _folder(tmp_path / "d", n=1)
    args = ["bench", "compare", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "o")]
    assert main([*args, *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1


def test_compare_keeps_each_image_and_goes_on_after_an_interruption(tmp_path, monkeypatch):
    import cablesort.perception.segmenter as S
    from cablesort.bench.compare import bench_compare

    _folder(tmp_path / "d", n=3)
    full = bench_compare(tmp_path / "d", [("classical", None)], tmp_path / "a", n_boot=100)
    real = S.get_segmenter("classical")
    calls = {"n": 0}

    class Stops:  # segments two images, then the run is killed
        def predict(self, rgb):
            calls["n"] += 1
            if calls["n"] > 2:
                raise KeyboardInterrupt
            return real.predict(rgb)

    monkeypatch.setattr(S, "get_segmenter", lambda name, checkpoint=None: Stops())
    with pytest.raises(KeyboardInterrupt):
        bench_compare(tmp_path / "d", [("classical", None)], tmp_path / "b", n_boot=100)
    rows = (tmp_path / "b" / "compare.rows.jsonl").read_text().splitlines()
    assert len(rows) == 1 + 2  # the header, then the two images scored before the stop
    monkeypatch.setattr(S, "get_segmenter", lambda name, checkpoint=None: real)
    again = bench_compare(tmp_path / "d", [("classical", None)], tmp_path / "b", n_boot=100)
    assert again["per_image"] == full["per_image"] and again["models"] == full["models"]
    # another comparison in the same folder starts afresh rather than mixing rows
    other = bench_compare(
        tmp_path / "d", [("classical", None)], tmp_path / "b", limit=1, n_boot=100
    )
    assert other["n_images"] == 1
