"""Benchmarks run and report sane numbers (on test seeds; real runs use seeds >= 10000)."""

from __future__ import annotations

import time

from cablesort.bench.sim_speed import format_sim_speed, sim_speed


def test_sim_speed_reports_positive_timings():
    rows = sim_speed(counts=(2, 3), scenes=1, steps=20, seed_start=7)
    assert [r.n_cables for r in rows] == [2, 3]
    assert all(r.ms_per_step > 0 and r.rtf > 0 for r in rows)
    assert rows[1].n_vertices > 0
    assert "real-time" in format_sim_speed(rows)


class _Net:
    """A stand-in model with a network stage: ``raw`` then post-processing."""

    name = "stub"

    def __init__(self) -> None:
        self.calls = 0

    def raw(self, rgb):
        time.sleep(0.004)
        return rgb.mean()

    def predict(self, rgb):
        self.calls += 1
        self.raw(rgb)
        time.sleep(0.002)
        return []


class _Wrap:
    def __init__(self, inner, suffix: str) -> None:
        self.inner, self.name = inner, inner.name + suffix

    def predict(self, rgb):
        out = self.inner.predict(rgb)
        time.sleep(0.003)
        return out


def test_seg_speed_splits_time_into_stages(tmp_path, monkeypatch):
    import json

    import imageio.v3 as iio
    import numpy as np

    import cablesort.perception.segmenter as S
    from cablesort.bench.seg_speed import (
        bench_seg_speed,
        format_seg_speed,
        pipeline_order,
        stage_layers,
    )

    seg = _Wrap(_Wrap(_Net(), "+geo"), "+chains")
    assert [s[0] for s in stage_layers(seg)] == ["network", "stub post", "+geo", "+chains"]
    (tmp_path / "images").mkdir()
    for k in range(3):
        iio.imwrite(tmp_path / "images" / f"{k}.png", np.full((24, 32, 3), 40 * k, np.uint8))
    monkeypatch.setattr(S, "get_segmenter", lambda name, checkpoint=None: seg)
    r = bench_seg_speed(tmp_path, ["stub+geo+chains"], n=3, rounds=2, warmup=1, out=tmp_path)
    m = r["models"]["stub+geo+chains"]
    st = m["stages"]
    # the sleeps: network 4 ms, post 2 ms, each wrapper 3 ms (a loaded machine only adds);
    # the stages add up to the total, so none can hold another's time
    assert st["network"] >= 4.0 and st["stub post"] >= 2.0
    assert st["+geo"] >= 3.0 and st["+chains"] >= 3.0
    assert abs(sum(st.values()) - m["ms_per_image"]) < 1.0
    assert seg.inner.inner.calls == 1 + 2 * 3  # warm-up, then every image in both rounds
    assert "predict" not in vars(seg) and "raw" not in vars(seg.inner.inner)  # timers removed
    assert (tmp_path / "seg_speed.json").is_file() and "stub+geo+chains" in format_seg_speed(r)
    # the BLAS thread counts in force are part of the record (numpy's BLAS at least is loaded)
    assert r["blas_threads"] and all(n >= 1 for n in r["blas_threads"])
    assert f"BLAS {'/'.join(map(str, r['blas_threads']))} thread" in format_seg_speed(r)
    # the file stores stages by key; the table lists them as the image passes them
    line = next(x for x in format_seg_speed(r).splitlines() if x.startswith("stub+geo+chains"))
    stages = line[len("stub+geo+chains") :]  # past the model name
    pos = [stages.index(f"{k} ") for k in ("network", "stub post", "+geo", "+chains")]
    assert pos == sorted(pos)
    stored = json.loads((tmp_path / "seg_speed.json").read_text())["models"]["stub+geo+chains"]
    assert [k for k, _ in pipeline_order("stub+geo+chains", stored["stages"])] == [
        "network",
        "stub post",
        "+geo",
        "+chains",
    ]


def test_seg_speed_refuses_an_empty_folder(tmp_path):
    import pytest

    from cablesort.bench.seg_speed import bench_seg_speed
    from cablesort.errors import SpecError

    with pytest.raises(SpecError, match="no images"):
        bench_seg_speed(tmp_path, ["classical"], n=2)
