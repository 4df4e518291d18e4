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


def test_shallow_crossing_needs_the_fork_pair_join(tmp_path):
    import cv2
    import pytest

    from cablesort.errors import SpecError

    shape = (240, 320)
    a, b = np.zeros(shape, np.uint8), np.zeros(shape, np.uint8)
    cv2.line(a, (20, 120), (300, 120), 1, 9)
    d = 150 * np.array([np.cos(np.deg2rad(20)), np.sin(np.deg2rad(20))])
    p0, p1 = np.rint((160, 120) - d).astype(int), np.rint((160, 120) + d).astype(int)
    cv2.line(b, tuple(int(v) for v in p0), tuple(int(v) for v in p1), 1, 9)
    over, under = a > 0, (b > 0) & (a == 0)  # cables at 20 deg: their overlap has two forks
    (tmp_path / "images").mkdir()
    rgb = np.full((*shape, 3), 90, np.uint8)
    rgb[over | under] = (200, 40, 40)  # one colour: geometry must tell them apart
    cv2.imwrite(str(tmp_path / "images" / "0.png"), rgb[..., ::-1])
    images = [{"id": 0, "file_name": "images/0.png", "height": 240, "width": 320}]
    anns = [
        {"id": j, "image_id": 0, "category_id": 1, "segmentation": encode_mask(m)}
        for j, m in enumerate((over, under))
    ]
    (tmp_path / "annotations.json").write_text(json.dumps({"images": images, "annotations": anns}))
    off = bench_grouping(tmp_path, tmp_path / "off", fork_pair_widths=0, min_area=200)
    on = bench_grouping(tmp_path, tmp_path / "on", min_area=200)  # +geo's default: on
    assert on["fork_pair_widths"] > 0 and off["fork_pair_widths"] == 0
    assert on["f1"] == 1.0 and on["inst_miou"] > 0.85 and on["fragmented"] == 0
    assert off["inst_miou"] < on["inst_miou"] - 0.2
    with pytest.raises(SpecError, match="fork-pair-widths"):
        bench_grouping(tmp_path, tmp_path / "bad", fork_pair_widths=-1)
