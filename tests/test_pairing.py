"""The learned junction pairing: samples from true masks, the fit, the model file, the command."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cablesort.errors import SpecError
from cablesort.structure.pairing import (
    DEFAULT_PAIR_MODEL,
    FEATURES,
    fit_pair_model,
    load_pair_model,
    pair_features,
)
from cablesort.structure.split import junction_pair_samples


def _line(p0, p1, shape=(240, 320)) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.line(m, p0, p1, 1, 9)
    return m > 0


def test_an_x_gives_six_arm_pairs_of_which_the_two_straight_ones_are_one_cable():
    a = _line((20, 40), (300, 200))
    b = _line((20, 200), (300, 40)) & ~a  # under a
    x, y = junction_pair_samples([a, b], None)
    assert x.shape == (6, len(FEATURES)) and y.sum() == 2
    bend = x[:, FEATURES.index("bend")]
    assert set(np.flatnonzero(y)) == set(np.argsort(bend)[:2])  # the straight-on pairs
    assert (x[:, FEATURES.index("colour")] == 0).all() and (x[:, FEATURES.index("arms")] == 4).all()


def test_pair_features_of_two_opposite_arms():
    arms = [
        (1, np.array([0.0, 0.0]), np.array([-1.0, 0.0])),
        (2, np.array([9.0, 0.0]), np.array([1.0, 0.0])),
    ]
    pairs, x = pair_features(arms, [np.zeros(3), np.array([30.0, 40.0, 0.0])], 9.0)
    assert pairs == [(0, 1)]
    assert x[0, 0] == pytest.approx(0.0) and x[0, 2] == pytest.approx(1.0) and x[0, 3] == 50.0


def test_the_fit_separates_what_it_can_and_the_model_file_round_trips(tmp_path):
    rng = np.random.default_rng(3)
    x = np.zeros((400, len(FEATURES)))
    x[:, 0] = rng.uniform(0, np.pi, 400)  # bend
    y = (x[:, 0] < 0.6).astype(float)  # one cable: nearly straight on
    model = fit_pair_model(x, y, meta={"sets": ["toy"]})
    assert ((model.prob(x) > 0.5) == (y > 0.5)).mean() > 0.97
    model.save(tmp_path / "m.json")
    again = load_pair_model(tmp_path / "m.json")
    assert again.weights == model.weights and again.meta["sets"] == ["toy"]
    with pytest.raises(ValueError, match="both kinds"):
        fit_pair_model(x, np.ones(400))
    (tmp_path / "bad.json").write_text(json.dumps({"features": ["bend"], "weights": [1.0]}))
    with pytest.raises(SpecError, match="^pair_model: .*bad.json is not a pairing model"):
        load_pair_model(tmp_path / "bad.json")


def test_the_shipped_model_was_fit_on_training_seeds_only():
    model = load_pair_model(DEFAULT_PAIR_MODEL)
    ranges = [s["ids"] for s in model.meta["sets"]]
    assert ranges and all(1000 <= lo <= hi < 9000 for lo, hi in ranges)
    f = {k: i for i, k in enumerate(FEATURES)}
    rows = np.zeros((3, len(FEATURES)))
    rows[:, f["arms"]] = 4
    rows[1, f["colour"]] = 60.0  # straight on, but another colour
    rows[2, [f["bend"], f["excess_i"], f["excess_j"]]] = np.deg2rad(80)  # each arm has a
    rows[2, [f["offset"], f["gap"]]] = 1.0, 2.0  # straight partner, the starts off one line
    p_straight, p_colour, p_bent = model.prob(rows)
    assert p_straight > 0.5 > p_colour and p_bent < p_straight


def test_the_command_fits_a_folder_and_refuses_validation_seeds(tmp_path, capsys):
    from cablesort.cli import main
    from cablesort.dataset.coco import encode_mask

    a = _line((20, 40), (300, 200))
    b = _line((20, 200), (300, 40)) & ~a
    rgb = np.full((240, 320, 3), 80, np.uint8)
    rgb[a], rgb[b] = (200, 30, 30), (30, 30, 200)
    for name, seed in (("train", 1000), ("val", 9000)):
        d = tmp_path / name
        (d / "images").mkdir(parents=True)
        cv2.imwrite(str(d / "images" / f"{seed}.png"), rgb[..., ::-1])
        im = {"id": seed, "file_name": f"images/{seed}.png", "height": 240, "width": 320}
        anns = [
            {"id": k, "image_id": seed, "category_id": 1, "segmentation": encode_mask(m)}
            for k, m in enumerate((a, b))
        ]
        (d / "annotations.json").write_text(json.dumps({"images": [im], "annotations": anns}))
        (d / "scenes.json").write_text("{}")
    out = tmp_path / "pairing.json"
    assert main(["pairing", "--data", str(tmp_path / "train"), "--out", str(out)]) == 0
    assert "6 arm pairs (2 one cable)" in capsys.readouterr().out
    assert load_pair_model(out).meta["sets"][0]["ids"] == [1000, 1000]
    assert main(["pairing", "--data", str(tmp_path / "val"), "--out", str(out)]) == 2
    assert "seeds from 9000 up" in capsys.readouterr().err


def test_arm_widths_tell_a_thin_cable_from_a_thick_one_at_their_crossing(tmp_path):
    a = np.zeros((240, 320), np.uint8)
    cv2.line(a, (20, 40), (300, 200), 1, 5)
    b = np.zeros_like(a)
    cv2.line(b, (20, 200), (300, 40), 1, 15)
    b, a = b > 0, (a > 0) & ~(b > 0)  # the thin one under the thick one
    x, y = junction_pair_samples([a, b], None)
    wr = x[:, FEATURES.index("width_ratio")]
    assert (wr[y == 1] < 0.25).all() and (wr[y == 0] > 0.6).all()  # 5 px against 15 px
    rng = np.random.default_rng(5)  # a width-only toy problem: the bend tells nothing
    t = np.zeros((400, len(FEATURES)))
    t[:, FEATURES.index("width_ratio")] = rng.uniform(0, 1.2, 400)
    ty = (t[:, FEATURES.index("width_ratio")] < 0.4).astype(float)
    model = fit_pair_model(t, ty, features=FEATURES)
    assert model.uses_width and ((model.prob(t) > 0.5) == (ty > 0.5)).mean() > 0.95
    model.save(tmp_path / "w.json")
    assert load_pair_model(tmp_path / "w.json").uses_width
    base = load_pair_model(DEFAULT_PAIR_MODEL)  # fit before the width ratio: 11 weights
    assert not base.uses_width and len(base.weights) == 11
    assert np.allclose(base.prob(x), base.prob(np.c_[x[:, :-1], np.zeros(len(x))]))


def test_a_pairing_file_of_your_own_reaches_geo_and_chains(tmp_path):
    from cablesort.perception.segmenter import get_segmenter

    rng = np.random.default_rng(2)
    x = np.zeros((300, len(FEATURES)))
    x[:, FEATURES.index("bend")] = rng.uniform(0, np.pi, 300)
    x[:, FEATURES.index("width_ratio")] = rng.uniform(0, 1.0, 300)
    y = ((x[:, 0] < 0.6) & (x[:, FEATURES.index("width_ratio")] < 0.4)).astype(float)
    fit_pair_model(x, y, features=FEATURES).save(tmp_path / "mine.json")
    seg = get_segmenter("classical+geo+chains", pair_model=str(tmp_path / "mine.json"))
    assert seg.cfg.split.pair_model == str(tmp_path / "mine.json")  # +chains
    assert seg.inner.cfg.split.pair_model == str(tmp_path / "mine.json")  # +geo
    img = np.zeros((120, 160, 3), np.uint8)
    cv2.line(img, (10, 20), (150, 100), (200, 60, 60), 7)
    cv2.line(img, (10, 100), (150, 20), (200, 60, 60), 3)
    assert isinstance(seg.predict(img), list)
    assert get_segmenter("classical+geo", pair_model="rule").cfg.split.pair_model is None
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(SpecError, match="^pair_model: .*bad.json"):
        get_segmenter("classical+geo", pair_model=str(tmp_path / "bad.json"))
    with pytest.raises(SpecError, match="^--pair-model: only \\+geo and \\+chains"):
        get_segmenter("classical", pair_model=str(tmp_path / "mine.json"))
