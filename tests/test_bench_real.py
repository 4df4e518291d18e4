"""``bench real``: photos paired with label maps by stem, scored as Table II, bad photos are
rows with their error, and impossible inputs are one-line errors."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cablesort.bench.real import bench_real, pair_photos
from cablesort.errors import SpecError
from cablesort.perception.metrics import aggregate, score_image


def _photo_set(root, n=2):
    """Rendered test scenes (seeds 40..) saved as photos with label maps (0 bg, k cable k)."""
    from cablesort.sim import World, sample_scene

    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    truth = []
    for k in range(n):
        with World(sample_scene(40 + k)) as w:
            w.settle()
            rgb, seg = w.render_rgb(), w.render_segmentation()
        cv2.imwrite(str(root / "images" / f"img{k}.png"), rgb[..., ::-1])
        cv2.imwrite(str(root / "labels" / f"img{k}.png"), (seg + 1).astype(np.uint8))
        truth.append((rgb, [seg == i for i in np.unique(seg) if i >= 0]))
    return truth


def test_bench_real_scores_like_table2_and_keeps_going_past_a_bad_photo(tmp_path):
    truth = _photo_set(tmp_path / "S2")
    (tmp_path / "S2" / "images" / "img9.jpg").write_bytes(b"not a jpeg")
    (tmp_path / "S2" / "labels" / "img9.png").write_bytes(b"nor a png")
    (tmp_path / "S2" / "images" / "img8.jpg").write_bytes(b"no label map")
    s = bench_real(
        [tmp_path / "S2" / "images"], [tmp_path / "S2" / "labels"], tmp_path / "out", "classical"
    )
    rows = [json.loads(x) for x in (tmp_path / "out" / "real.classical.jsonl").open()]
    assert [r["image"] for r in rows] == ["img0.png", "img1.png", "img9.jpg"]
    assert "error" in rows[2] and s["S2"]["n_images"] == 2
    # the same numbers as scoring the model's masks against the rendered truth directly
    from cablesort.perception.segmenter import get_segmenter

    seg = get_segmenter("classical")
    direct = aggregate([score_image([p.mask for p in seg.predict(rgb)], gt) for rgb, gt in truth])
    assert s["all"]["inst_miou"] == round(direct.inst_miou, 4)
    assert s["all"]["sem_iou"] == round(direct.sem_iou, 4)
    # grouping: the same masks cut to the true foreground; never below InstmIoU
    fg_cut = aggregate(
        [
            score_image([p.mask & np.logical_or.reduce(gt) for p in seg.predict(rgb)], gt)
            for rgb, gt in truth
        ]
    )
    assert s["all"]["grouping_miou"] == round(fg_cut.inst_miou, 4)
    assert s["all"]["grouping_miou"] >= s["all"]["inst_miou"]
    assert len(list((tmp_path / "out" / "real_overlays").glob("*.jpg"))) == 2
    from cablesort.bench.real import format_real

    # header, the folder, the pooled row, then what was not scored and why
    assert s["not_scored"] == {"S2": {"failed": 1, "unlabelled": 1}}
    assert format_real(s).splitlines()[3] == (
        "  not scored in S2: 1 failed (their errors are in the .jsonl rows), 1 without a label map"
    )
    # the summary records what it ran on
    from importlib.metadata import version

    written = json.loads((tmp_path / "out" / "real.classical.json").read_text())
    assert written["environment"]["packages"]["numpy"] == version("numpy")
    assert isinstance(written["environment"]["simd"], list)
    assert written["environment"]["packages"]["mujoco"] == version("mujoco")
    assert written["environment"]["cpu"] and written["hardware"].startswith(
        written["environment"]["cpu"]
    )
    # and which shipped weights were there: a file's digest, so a summary that says "the
    # shipped checkpoint" names the file it was (they change between versions)
    import hashlib

    from cablesort.models import shipped_checkpoint

    mono = shipped_checkpoint("fastseg-mono")
    digest = hashlib.sha256(mono.read_bytes()).hexdigest()[:12]
    assert written["environment"]["weights"]["fastseg-mono.pt"] == digest
    assert {"fastseg.pt", "pairing.json"} <= set(written["environment"]["weights"])


def test_bench_real_draws_the_worst_photos_too(tmp_path):
    """``worst``: besides the first ``overlays`` photos, the lowest-InstmIoU others are drawn
    and named in the summary, lowest first."""
    from cablesort.bench.real import format_real

    _photo_set(tmp_path / "S2", n=3)
    out = tmp_path / "out"
    s = bench_real(
        [tmp_path / "S2" / "images"],
        [tmp_path / "S2" / "labels"],
        out,
        "classical",
        overlays=1,
        worst=1,
    )
    rows = [json.loads(x) for x in (out / "real.classical.jsonl").open()]
    lowest = min(rows[1:], key=lambda r: (r["inst_miou"], r["image"]))  # not the first photo
    assert s["worst"] == {"S2": [[lowest["image"], lowest["inst_miou"]]]}
    drawn = sorted(p.name for p in (out / "real_overlays").glob("*.jpg"))
    stem = lowest["image"].rsplit(".", 1)[0]
    assert drawn == sorted(["S2_img0.classical.jpg", f"S2_{stem}.classical.jpg"])
    assert format_real(s).splitlines()[-1] == (
        f"  worst in S2: {lowest['image']} {lowest['inst_miou']:.3f}"
    )


def test_bench_real_refuses_missing_folders_and_unpaired_photos(tmp_path):
    with pytest.raises(SpecError, match="^--images: no such folder"):
        pair_photos(tmp_path / "nope", tmp_path)
    (tmp_path / "im").mkdir()
    (tmp_path / "lab").mkdir()
    cv2.imwrite(str(tmp_path / "im" / "a.jpg"), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(SpecError, match="^--labels: no photo"):
        pair_photos(tmp_path / "im", tmp_path / "lab")
    with pytest.raises(SpecError, match="^--labels: 2 folders for 1"):
        bench_real([tmp_path / "im"], [tmp_path / "lab"] * 2, tmp_path / "out")
