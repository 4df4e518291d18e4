"""``cablesort bench grouping``: the geometric chains of true masks, scored."""

from __future__ import annotations

import json

import numpy as np

from cablesort.bench.grouping import bench_grouping, chain_errors, format_grouping
from cablesort.dataset.coco import encode_mask


def _band(shape: tuple[int, int], rows: slice, cols: slice) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[rows, cols] = True
    return m


def test_chain_errors_count_a_join_and_a_fragment():
    a = _band((50, 60), slice(10, 15), slice(0, 60))
    b = _band((50, 60), slice(30, 35), slice(0, 60))
    left, right = a & (np.arange(60) < 30)[None], a & (np.arange(60) >= 30)[None]
    assert chain_errors([a, b], [a, b]) == (0, 0)
    assert chain_errors([a | b], [a, b]) == (1, 0)  # one chain holds both cables
    assert chain_errors([left, right, b], [a, b]) == (0, 1)  # cable a in two chains
    assert chain_errors([], [a]) == (0, 0)


def test_two_crossing_cables_give_two_chains_and_a_bad_image_is_listed(tmp_path):
    import cv2

    shape = (200, 240)
    over = _band(shape, slice(96, 105), slice(10, 230))  # horizontal, on top
    under = _band(shape, slice(5, 195), slice(116, 125)) & ~over  # vertical, cut by it
    (tmp_path / "images").mkdir()
    rgb = np.full((*shape, 3), 90, np.uint8)
    rgb[over], rgb[under] = (200, 40, 40), (40, 40, 200)
    cv2.imwrite(str(tmp_path / "images" / "0.png"), rgb[..., ::-1])
    (tmp_path / "images" / "1.png").touch()  # no cable: not read
    (tmp_path / "images" / "2.png").write_bytes(b"not a png")
    images = [
        {"id": k, "file_name": f"images/{k}.png", "height": 200, "width": 240} for k in (0, 1, 2)
    ]
    anns = [
        {"id": j, "image_id": k, "category_id": 1, "segmentation": encode_mask(m)}
        for k in (0, 2)
        for j, m in enumerate((over, under), start=2 * k)
    ]
    (tmp_path / "annotations.json").write_text(json.dumps({"images": images, "annotations": anns}))
    for colour in (True, False):
        s = bench_grouping(tmp_path, tmp_path / "out", colour=colour)
        assert s["n_images"] == 2 + (not colour) and s["n_chains"] == 2 * (1 + (not colour))
        assert s["f1"] == 1.0 and s["inst_miou"] > 0.95  # the under cable joined across
        assert s["false_joins"] == 0 and s["fragmented"] == 0
        reasons = [f["reason"] for f in s["failed"]]
        assert len(reasons) == colour and all(
            r.endswith("2.png: not a readable image") for r in reasons
        )
    written = json.loads((tmp_path / "out" / "grouping.summary.json").read_text())
    assert written["inst_miou"] == s["inst_miou"] and written["colour"] is False
    assert "false joins 0" in format_grouping(s) and "geometry alone" in format_grouping(s)
    s = bench_grouping(tmp_path, tmp_path / "out", pair_model="rule")
    assert s["n_chains"] == 2 and "hand rule with colour" in format_grouping(s)
