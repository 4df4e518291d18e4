"""fastseg: a tiny training run lowers the loss, and checkpoints round-trip."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, replace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cablesort.errors import SpecError  # noqa: E402
from cablesort.io import read_rgb  # noqa: E402
from cablesort.perception.fastseg import FastSeg, FastSegCfg  # noqa: E402
from cablesort.perception.fastseg_train import train_fastseg  # noqa: E402
from cablesort.perception.instance import instances_from_coco  # noqa: E402
from cablesort.perception.train import TrainCfg  # noqa: E402


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    from cablesort.dataset.writer import write_dataset

    root = tmp_path_factory.mktemp("seg")
    write_dataset(root / "ds", [3, 5, 11], progress=False)
    return root


def test_tiny_training_lowers_the_loss_and_checkpoints_round_trip(tiny_data):
    run = tiny_data / "run"
    mcfg = FastSegCfg(width=160, channels=(8, 16, 24))  # GroupNorm(4) needs multiples of 4
    cfg = TrainCfg(steps=30, batch=2, lr=5e-3, val_frac=0.34, val_every=30, ckpt_every=10)
    train_fastseg(tiny_data / "ds", run, cfg, mcfg, progress=False)
    log = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    first = np.mean([r["loss"] for r in log[:5]])
    last = np.mean([r["loss"] for r in log[-5:]])
    assert last < 0.8 * first
    assert "val_inst_miou" in log[-1]
    seg = FastSeg.from_checkpoint(run / "best.pt")
    assert seg.meta["seed_range"] == [3, 11]
    rgb = np.zeros((96, 128, 3), np.uint8)
    a = seg.predict(rgb)
    b = FastSeg.from_checkpoint(run / "best.pt").predict(rgb)
    assert len(a) == len(b)
    # resume: a second call with more steps continues from last.pt
    train_fastseg(
        tiny_data / "ds",
        run,
        TrainCfg(steps=32, batch=2, lr=5e-3, val_frac=0.34, val_every=100, ckpt_every=10),
        mcfg,
        progress=False,
    )
    steps = [json.loads(x)["step"] for x in (run / "log.jsonl").read_text().splitlines()]
    assert steps[-2:] == [31, 32]
    # the run's last step loads as a model as well (its architecture, not its training settings)
    last = FastSeg.from_checkpoint(run / "last.pt")
    assert (last.cfg.width, last.cfg.channels) == (160, (8, 16, 24))
    saved = torch.load(run / "last.pt", weights_only=False)["model"]
    assert all(torch.equal(v, saved[k]) for k, v in last.net.state_dict().items())
    # post-processing chosen on the training hold-out, written into a loadable checkpoint
    from cablesort.perception.tune import tune_fastseg

    grid = {"fg_threshold": (0.5,), "merge_dist": (0.0, 1.5), "min_piece": (40,), "min_area": (60,)}
    best = tune_fastseg(run / "best.pt", tiny_data / "ds", run / "tuned.pt", 0.34, grid)
    tuned = FastSeg.from_checkpoint(run / "tuned.pt")
    assert tuned.cfg.merge_dist == best["merge_dist"] and tuned.meta["tuned_on"] == [11, 11]
    from cablesort.dataset.reader import load_coco_dir
    from cablesort.io import read_rgb
    from cablesort.perception.instance import instances_from_coco
    from cablesort.perception.metrics import aggregate, score_image

    items = load_coco_dir(tiny_data / "ds")

    def scored(seg, its):  # the metrics recomputed here, image by image
        return aggregate(
            [
                score_image(
                    [p.mask for p in seg.predict(read_rgb(path))],
                    [g.mask for g in instances_from_coco(anns)],
                )
                for path, anns, _ in its
            ]
        )

    assert best["inst_miou"] == pytest.approx(scored(tuned, items[-1:]).inst_miou, abs=1e-4)
    # a folder of hold-out images only: all of it is scored
    best_all = tune_fastseg(run / "best.pt", tiny_data / "ds", run / "tuned_all.pt", 1.0, grid)
    assert FastSeg.from_checkpoint(run / "tuned_all.pt").meta["tuned_on"] == [3, 11]
    assert best_all["inst_miou"] == pytest.approx(
        scored(FastSeg.from_checkpoint(run / "tuned_all.pt"), items).inst_miou, abs=1e-4
    )
    # Table II on the same tiny set: every metric present and in range
    from cablesort.bench.table2 import bench_table2, format_table2

    summ = bench_table2(tiny_data / "ds", tiny_data / "t2", [("fastseg", str(run / "best.pt"))])
    s = summ["fastseg"]
    assert s["n_images"] == 3 and s["fps"] > 0
    direct = scored(FastSeg.from_checkpoint(run / "best.pt"), items)
    for k in ("sem_iou", "inst_miou", "f1"):
        assert s[k] == pytest.approx(getattr(direct, k), abs=1e-4), k
    assert s["inst_miou_ideal_grouping"] >= s["inst_miou"] - 0.05
    by_gap = s["inst_miou_by_luma_gap"]  # every true cable in one bin, the same pooled mean
    assert sum(b["n"] for b in by_gap.values()) == sum(len(a) for _, a, _ in items)
    pooled = sum(b["n"] * b["inst_miou"] for b in by_gap.values()) / sum(
        b["n"] for b in by_gap.values()
    )
    assert pooled == pytest.approx(s["inst_miou"], abs=1e-3)
    assert "InstmIoU by luma gap" in format_table2(summ)
    # a model that cannot load (here: a missing checkpoint) keeps the row measured before
    again = bench_table2(tiny_data / "ds", tiny_data / "t2", [("fastseg", "/nonexistent.pt")])
    assert again["fastseg"] == s
    figs = sorted((tiny_data / "t2" / "fig3").glob("*.jpg"))  # grids: ground truth + the model
    assert len(figs) == 3
    assert (tiny_data / "t2" / "fig3" / "3.ground_truth.png").is_file()
    import imageio.v3 as iio

    assert iio.imread(figs[0]).shape == (480, 2 * 640, 3)


def test_bench_table2_with_several_models_draws_one_grid_of_all(tiny_data, capsys):
    """``--model A B`` benchmarks both in one run, so the Fig. 3 grids hold every panel even
    where the panel files of an earlier run are gone (they are not committed)."""
    from cablesort.cli import main

    out = tiny_data / "t2many"
    assert (
        main(
            ["bench", "table2", "--data", str(tiny_data / "ds"), "--out", str(out)]
            + ["--model", "classical", "classical+split"]
        )
        == 0
    )
    summ = json.loads((out / "table2.summary.json").read_text())
    assert set(summ) == {"classical", "classical+split"}
    import imageio.v3 as iio

    grid = iio.imread(sorted((out / "fig3").glob("*.jpg"))[0])
    assert grid.shape[1] == 3 * 640  # ground truth and both models
    assert "classical+split" in capsys.readouterr().out


def test_corrupt_checkpoint_is_a_one_line_error(tmp_path):
    from cablesort.errors import SpecError

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    with pytest.raises(SpecError, match="^--checkpoint: cannot load"):
        FastSeg.from_checkpoint(bad)
    with pytest.raises(SpecError, match="^--checkpoint: no such file"):
        FastSeg.from_checkpoint(tmp_path / "missing.pt")


def test_shipped_checkpoint_loads_and_finds_cables(samples):
    from cablesort.perception.segmenter import get_segmenter

    seg = get_segmenter("fastseg")  # the shipped checkpoint
    s = samples[5]
    pred = seg.predict(s.rgb)
    assert pred and all(p.mask.shape == s.seg.shape for p in pred)
    fg = np.logical_or.reduce([p.mask for p in pred])
    true_fg = s.seg >= 0
    assert (fg & true_fg).sum() / (fg | true_fg).sum() > 0.6  # 0.77 for this test scene
    # a photo of another size: the pixel-count thresholds scale with it (fragments that are
    # small at 640 px stay small at 1920 px)
    import cv2

    s = samples[3]  # at 3x, the unscaled 0.4.3 thresholds gave this scene 6 instances for 5
    big = seg.predict(cv2.resize(s.rgb, None, fx=3, fy=3, interpolation=cv2.INTER_LINEAR))
    assert len(big) == len(seg.predict(s.rgb))


def test_context_level_starts_as_the_network_it_extends(tmp_path):
    """A checkpoint without context levels starts a deeper net unchanged (zero residual); the
    reverse, and a file that is not a checkpoint, are one-line errors."""
    from cablesort.errors import SpecError
    from cablesort.perception.fastseg import FastSegNet
    from cablesort.perception.train import init_weights

    torch.manual_seed(0)
    base = FastSegNet(FastSegCfg(channels=(8, 16, 24))).eval()
    for p in base.parameters():  # not the default init: the check must see every weight
        p.data.normal_(0, 0.3)
    torch.save({"model": base.state_dict()}, tmp_path / "base.pt")
    deep = FastSegNet(FastSegCfg(channels=(8, 16, 24), deep_channels=(32, 40), refine=1)).eval()
    fresh = init_weights(deep, tmp_path / "base.pt")
    assert fresh and all(k.startswith(("deep.", "deep_up.", "refine.")) for k in fresh)
    assert any(k.startswith("refine.") for k in fresh)
    x = torch.randn(1, 3, 96, 128)
    with torch.no_grad():
        (fa, ea), (fb, eb) = base(x), deep(x)
    assert torch.allclose(fa, fb, atol=1e-5) and torch.allclose(ea, eb, atol=1e-5)
    # the residual does learn: one step moves the output
    opt = torch.optim.SGD(deep.parameters(), lr=0.1)
    deep.train()
    deep(x)[0].mean().backward()
    opt.step()
    with torch.no_grad():
        assert not torch.allclose(deep.eval()(x)[0], fa, atol=1e-4)
    torch.save({"model": deep.state_dict()}, tmp_path / "deep.pt")
    with pytest.raises(SpecError, match="^--init: .* weights this network lacks"):
        init_weights(FastSegNet(FastSegCfg(channels=(8, 16, 24))), tmp_path / "deep.pt")
    (tmp_path / "junk.pt").write_bytes(b"x")
    with pytest.raises(SpecError, match="^--init: cannot start from"):
        init_weights(base, tmp_path / "junk.pt")


def test_new_run_starts_from_init_weights(tiny_data, tmp_path):
    from cablesort.perception.fastseg import FastSegNet

    small = FastSegCfg(width=160, channels=(8, 16, 24))
    torch.save({"model": FastSegNet(small).state_dict()}, tmp_path / "base.pt")
    deeper = FastSegCfg(width=160, channels=(8, 16, 24), deep_channels=(32,))
    cfg = TrainCfg(steps=2, batch=1, val_frac=0.34, val_every=2, ckpt_every=2)
    train_fastseg(tiny_data / "ds", tmp_path / "run", cfg, deeper, False, tmp_path / "base.pt")
    seg = FastSeg.from_checkpoint(tmp_path / "run" / "best.pt")
    assert seg.cfg.deep_channels == (32,)
    assert seg.meta["init"]["from"] == str(tmp_path / "base.pt")
    assert seg.meta["init"]["fresh"] == ["deep.0.0", "deep.0.1", "deep.0.3", "deep.0.4"] + [
        "deep_up.0.0",
        "deep_up.0.1",
        "deep_up.0.3",
    ]


def test_init_takes_the_architecture_of_the_checkpoint(tiny_data, tmp_path, capsys):
    """``train --init CK`` rebuilds CK's network (a model checkpoint or a run's last.pt) without
    its architecture flags; a flag given changes it; another model's checkpoint is one line."""
    from cablesort.cli import main

    arch = FastSegCfg(width=160, channels=(8, 16, 24), deep_channels=(32,), refine=1)
    cfg = TrainCfg(steps=2, batch=1, val_frac=0.34, val_every=2, ckpt_every=2)
    train_fastseg(tiny_data / "ds", tmp_path / "a", cfg, arch, False)
    args = ["train", "--data", str(tiny_data / "ds"), "--steps", "2", "--batch", "1"]
    for ck, run in (("a/best.pt", "b"), ("a/last.pt", "c")):
        assert main([*args, "--out", str(tmp_path / run), "--init", str(tmp_path / ck)]) == 0
        seg = FastSeg.from_checkpoint(tmp_path / run / "best.pt")
        assert (seg.cfg.width, seg.cfg.channels) == (160, (8, 16, 24))
        assert (seg.cfg.deep_channels, seg.cfg.refine) == ((32,), 1)
        assert seg.meta["init"]["fresh"] == []  # every weight came from the checkpoint
    init = ["--init", str(tmp_path / "a/best.pt")]
    assert main([*args, "--out", str(tmp_path / "d"), *init, "--refine", "2"]) == 0
    seg = FastSeg.from_checkpoint(tmp_path / "d" / "best.pt")
    assert (seg.cfg.deep_channels, seg.cfg.refine) == ((32,), 2)
    assert seg.meta["init"]["fresh"] == ["refine.1.0", "refine.1.1", "refine.1.3"]
    capsys.readouterr()
    rc = main([*args, "--model", "mask2former", "--out", str(tmp_path / "e"), *init])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.endswith("is not a mask2former checkpoint") and "\n" not in err
    assert main([*args, "--out", str(tmp_path / "f"), "--refine", "-1"]) == 2


def test_s2d_head_predicts_each_pixel_of_its_two_by_two_block():
    """The half-resolution head's four logits land on the four pixels of their block: with a
    head that copies the red channel of the space-to-depth image, the foreground logits are
    the (normalised) red channel at full resolution, pixel for pixel."""
    from cablesort.perception.fastseg import FastSegNet

    net = FastSegNet(FastSegCfg(channels=(8, 16, 24), fg_head="s2d", head_channels=4)).eval()
    conv, out = net.fg_head[0], net.fg_head[-1]
    with torch.no_grad():
        conv.weight.zero_()
        for k in range(4):  # hidden channel k = red of sub-pixel k (s2d channel 4c + k, c = 0)
            conv.weight[k, 8 + k, 1, 1] = 1.0
        net.fg_head[1] = torch.nn.Identity()  # no GroupNorm, ReLU: the bare copy
        net.fg_head[2] = torch.nn.Identity()
        out.weight.copy_(torch.eye(4)[:, :, None, None])
        out.bias.zero_()
        x = torch.randn(2, 3, 64, 96)
        fg, emb = net(x)
    assert fg.shape == (2, 64, 96) and emb.shape == (2, 6, 32, 48)
    assert torch.allclose(fg, x[:, 0], atol=1e-6)
    assert not hasattr(net, "full") and net.replaced == ("full.", "squeeze.", "fg.")


def test_a_new_head_trains_alone_on_an_unchanged_network(tiny_data, tmp_path, capsys):
    """``train --init CK --fg-head s2d --train-only fg_head``: the old head's weights are left
    out on purpose, the new head trains, every other weight and so the embeddings stay exactly
    CK's; a prefix that names no weight and a bad head size are one-line errors."""
    from cablesort.cli import main
    from cablesort.perception.fastseg import FastSegNet
    from cablesort.perception.train import init_weights

    arch = FastSegCfg(width=160, channels=(8, 16, 24))
    torch.manual_seed(1)
    base = FastSegNet(arch)
    torch.save({"model": base.state_dict(), "cfg": asdict(arch)}, tmp_path / "base.pt")
    args = ["train", "--data", str(tiny_data / "ds"), "--steps", "3", "--batch", "1"]
    init = ["--init", str(tmp_path / "base.pt"), "--fg-head", "s2d", "--head-channels", "8"]
    run = tmp_path / "run"
    assert main([*args, "--out", str(run), *init, "--train-only", "fg_head", "--lr", "0.05"]) == 0
    seg = FastSeg.from_checkpoint(run / "last.pt")
    assert (seg.cfg.fg_head, seg.cfg.head_channels) == ("s2d", 8)
    new, old = seg.net.state_dict(), base.state_dict()
    body = [k for k in new if not k.startswith("fg_head.")]
    assert body and all(torch.equal(new[k], old[k]) for k in body)
    fresh = FastSegNet(seg.cfg)
    init_weights(fresh, tmp_path / "base.pt")  # the head as it started
    assert not torch.equal(new["fg_head.0.weight"], fresh.state_dict()["fg_head.0.weight"])
    x = torch.randn(1, 3, 96, 160)
    with torch.no_grad():
        # (the loaded network runs channels-last: the same weights, float rounding apart)
        assert torch.allclose(seg.net(x)[1], base.eval()(x)[1], atol=1e-5)
    assert FastSeg.from_checkpoint(run / "best.pt").meta["train_only"] == ["fg_head"]
    capsys.readouterr()
    rc = main([*args, "--out", str(tmp_path / "b"), *init, "--train-only", "nosuch"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--train-only" in err and "names no weight" in err and "\n" not in err
    rc = main([*args, "--out", str(tmp_path / "c"), *init[:4], "--head-channels", "6"])
    assert rc == 2 and "--head-channels" in capsys.readouterr().err
    # the other way round: a full-head network from an s2d checkpoint drops the s2d head
    full = FastSegNet(arch)
    assert init_weights(full, run / "last.pt") == [
        "full.0.weight", "full.1.weight", "full.1.bias", "squeeze.weight", "squeeze.bias",
        "fg.0.weight", "fg.1.weight", "fg.1.bias", "fg.3.weight", "fg.3.bias",
    ]  # fmt: skip


def test_val_every_sets_when_the_hold_out_is_scored(tiny_data, tmp_path, capsys):
    """``train --val-every N`` scores the hold-out every N steps and at the last one (best.pt is
    the best of those); below 1 it is a one-line error before any work."""
    import json

    from cablesort.cli import main

    base = FastSegCfg(width=160, channels=(8, 16, 24))
    train_fastseg(tiny_data / "ds", tmp_path / "a", TrainCfg(steps=1, batch=1), base, False)
    args = ["train", "--data", str(tiny_data / "ds"), "--steps", "5", "--batch", "1"]
    init = ["--init", str(tmp_path / "a" / "best.pt")]
    assert main([*args, "--out", str(tmp_path / "r"), *init, "--val-every", "2"]) == 0
    rows = [json.loads(x) for x in (tmp_path / "r" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows if "val_inst_miou" in r] == [2, 4, 5]
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "z"), "--val-every", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "cablesort: error: --val-every: at least 1, got 0"
    assert not (tmp_path / "z").exists()


def test_training_device_names_and_their_errors(tiny_data, tmp_path, capsys):
    from cablesort.cli import main
    from cablesort.errors import SpecError
    from cablesort.perception.train import torch_device

    assert torch_device("cpu") == torch.device("cpu")
    for bad in ("gpu", "tpu:0", ""):
        with pytest.raises(SpecError, match="^--device: cpu, cuda, cuda:N or N"):
            torch_device(bad)
    n = torch.cuda.device_count() if torch.cuda.is_available() else 0
    with pytest.raises(SpecError, match="^--device: cuda:7: "):
        torch_device("7") if n <= 7 else pytest.skip("8 GPUs here")
    if n == 0:  # the CPU machine: asking for a GPU is one line, before any work is done
        args = ["train", "--data", str(tiny_data / "ds"), "--out", str(tmp_path / "r")]
        assert main([*args, "--device", "cuda", "--steps", "1"]) == 2
        err = capsys.readouterr().err.strip()
        assert err == "cablesort: error: --device: cuda: this torch has no CUDA device (CPU build?)"
        assert not (tmp_path / "r" / "last.pt").exists()


def test_sparse_bilinear_read_matches_cv2_resize():
    import cv2

    from cablesort.perception.fastseg import _sample_bilinear

    emb = np.random.default_rng(0).normal(size=(6, 30, 40)).astype(np.float32)
    up = cv2.resize(np.ascontiguousarray(emb.transpose(1, 2, 0)), (80, 60), cv2.INTER_LINEAR)
    r, c = np.nonzero(np.random.default_rng(1).uniform(size=(60, 80)) < 0.3)
    assert np.allclose(_sample_bilinear(emb, r, c, (60, 80)), up[r, c], atol=1e-5)


def test_lovasz_hinge_is_twice_the_iou_loss_at_unit_margin_predictions():
    """At logits ±1 a right pixel has hinge error 0 and a wrong one 2, so the Lovász extension
    of the Jaccard loss is exactly 2 (1 − IoU); a margin ≥ 1 everywhere right costs nothing."""
    from cablesort.perception.fastseg_train import lovasz_hinge

    rng = np.random.default_rng(0)
    gt = torch.from_numpy(rng.uniform(size=(2, 12, 16)) < 0.3).float()
    pred = gt.clone()
    pred[0, :3] = 1 - pred[0, :3]  # some wrong rows in image 0
    pred[1, :, 5] = 1.0  # a false-positive column in image 1
    logits = 2 * pred - 1
    iou = [float((p * g).sum() / ((p + g) > 0).sum()) for p, g in zip(pred, gt, strict=True)]
    expect = np.mean([2 * (1 - i) for i in iou])
    assert lovasz_hinge(logits, gt).item() == pytest.approx(expect, rel=1e-5)
    assert lovasz_hinge(3 * (2 * gt - 1), gt).item() == 0.0
    # and it trains: the gradient pushes a wrong pixel's logit towards its label
    lg = logits.clone().requires_grad_(True)
    lovasz_hinge(lg, gt).backward()
    wrong = pred != gt
    assert (lg.grad[wrong] * (2 * gt[wrong] - 1) < 0).all()


def test_contact_loss_acts_only_where_two_cables_touch():
    """Two crossing stripes: embeddings that meet the margins cost nothing, one shared
    embedding costs exactly the push hinge on every contact pixel, a far-away third cable adds
    no contact pixels, and the gradient falls on the contact zone only."""
    from cablesort.perception.fastseg_train import contact_loss

    lab = torch.zeros(40, 40, dtype=torch.long)
    lab[18:22, :] = 1  # horizontal cable
    lab[:, 18:22] = 2  # vertical cable, over it
    lab[:3, :3] = 0
    dv, dd = 0.5, 2.0
    emb = torch.zeros(2, 40, 40)
    emb[0][lab == 2] = 2 * dd  # means 2 dd apart, every pixel on its mean
    assert contact_loss(emb, lab, dv, dd).item() == 0.0
    same = torch.zeros(2, 40, 40, requires_grad=True)
    # every contact pixel lies on its own mean (pull 0) and on the other's (push (2dd-dv)^2)
    assert contact_loss(same, lab, dv, dd).item() == pytest.approx((2 * dd - dv) ** 2)
    lab3 = lab.clone()
    lab3[0:2, 30:40] = 3  # a third cable far from both
    emb3 = emb.clone()
    emb3[1][lab3 == 3] = 2 * dd
    assert contact_loss(emb3, lab3, dv, dd).item() == 0.0
    g = 0.1 * torch.randn(2, 40, 40, generator=torch.Generator().manual_seed(0))
    g.requires_grad_(True)
    contact_loss(g, lab, dv, dd).backward()
    far = torch.zeros(40, 40, dtype=torch.bool)
    far[18:22, :8] = True  # the horizontal cable, more than 4 px from the vertical one
    assert g.grad[:, far].abs().max().item() == 0.0
    assert g.grad[:, 22:26, 18:22].abs().sum().item() > 0
    one = torch.zeros(40, 40, dtype=torch.long)
    one[18:22, :] = 1
    assert contact_loss(same, one, dv, dd).item() == 0.0  # one cable: nothing to separate


def test_contact_weight_is_a_fastseg_option_recorded_in_its_checkpoint(tiny_data, tmp_path, capsys):
    from cablesort.cli import main

    args = ["train", "--data", str(tiny_data / "ds"), "--steps", "1", "--batch", "1"]
    assert main([*args, "--out", str(tmp_path / "a"), "--contact-weight", "1.5"]) == 0
    assert FastSeg.from_checkpoint(tmp_path / "a" / "best.pt").meta["contact_weight"] == 1.5
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "b"), "--contact-weight", "-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--contact-weight" in err and "\n" not in err
    rc = main(
        [*args, "--model", "mask2former", "--out", str(tmp_path / "c"), "--contact-weight", "1"]
    )
    assert rc == 2 and "--contact-weight: fastseg only" in capsys.readouterr().err


def test_holdout_is_the_end_of_the_last_folder(tmp_path):
    from cablesort.dataset.reader import split_holdout
    from cablesort.errors import SpecError
    from cablesort.perception.fastseg_train import FastSegAdapter
    from cablesort.perception.train import draw_probs

    for name, seeds in (("a", range(100, 120)), ("b", range(200, 210))):
        (tmp_path / name / "images").mkdir(parents=True)
        for s in seeds:
            (tmp_path / name / "images" / f"{s}.png").touch()
        images = [{"id": s, "file_name": f"images/{s}.png"} for s in seeds]
        (tmp_path / name / "annotations.json").write_text(
            json.dumps({"images": images, "annotations": []})
        )
    train, hold, sizes = split_holdout([tmp_path / "a", tmp_path / "b"], 0.2)
    assert [i for *_, i in hold] == [208, 209] and sizes == [20, 8]
    assert [i for *_, i in train] == [*range(100, 120), *range(200, 208)]
    train, hold, _ = split_holdout(tmp_path / "a", 0.1)  # one folder: as before
    assert [i for *_, i in hold] == [118, 119] and len(train) == 18
    # folder weights: equal shares for 20 and 8 images; none given = every image alike
    p = draw_probs([20, 8], (1.0, 1.0))
    assert p.shape == (28,) and p[:20].sum() == pytest.approx(0.5)
    assert p[20] == pytest.approx(1 / 16)
    assert draw_probs([20, 8], ()) is None
    assert draw_probs([20, 0], (1.0, 5.0))[:20].sum() == pytest.approx(1.0)
    with pytest.raises(SpecError, match="^--data-weights: one weight >= 0 per --data folder"):
        draw_probs([20, 8], (1.0,))
    with pytest.raises(SpecError, match="^--data-weights: every folder .* weight 0"):
        draw_probs([20, 8], (0.0, 0.0))
    with pytest.raises(SpecError, match="^--data: .*missing has no annotations.json"):
        split_holdout([tmp_path / "a", tmp_path / "missing"], 0.1)
    with pytest.raises(SpecError, match="^--fg-loss: one of dice, lovasz"):
        FastSegAdapter(fg_loss="focal")


def test_a_run_folder_of_another_network_is_a_one_line_error(tiny_data, tmp_path):
    from cablesort.errors import SpecError
    from cablesort.perception.fastseg import FastSegNet

    run = tmp_path / "run"
    run.mkdir()
    other = FastSegNet(FastSegCfg(channels=(8, 16)))
    torch.save({"model": other.state_dict(), "opt": {}, "step": 3}, run / "last.pt")
    cfg = TrainCfg(steps=5, batch=1, val_frac=0.34)
    with pytest.raises(SpecError, match="^--out: cannot resume from .*last.pt"):
        train_fastseg(tiny_data / "ds", run, cfg, FastSegCfg(width=160, channels=(8, 16, 24)))
    with pytest.raises(SpecError, match="^--checkpoint: .*last.pt without its architecture"):
        FastSeg.from_checkpoint(run / "last.pt")


def test_a_run_resumes_only_with_the_settings_it_was_trained_with(tiny_data, tmp_path):
    """Another loss, contact weight, input or data stream on resume is a one-line error naming
    what differs; more steps with the same settings continue the run."""
    from cablesort.errors import SpecError
    from cablesort.perception.fastseg_train import FastSegAdapter
    from cablesort.perception.train import train_model

    run = tmp_path / "run"
    arch = FastSegCfg(width=128, channels=(8, 16))
    cfg = TrainCfg(steps=2, batch=1, val_frac=0.34, val_every=100, ckpt_every=1)
    train_model(FastSegAdapter(arch, "dice", 0.0), tiny_data / "ds", run, cfg, False)
    more = replace(cfg, steps=3)
    for adapter, cf, what in (
        (FastSegAdapter(arch, "dice", 0.5), more, "contact_weight 0.0 \\(now 0.5\\)"),
        (FastSegAdapter(arch, "lovasz", 0.0), more, "fg_loss 'dice' \\(now 'lovasz'\\)"),
        (FastSegAdapter(replace(arch, mono=True)), more, "mono False \\(now True\\)"),
        (
            FastSegAdapter(arch),
            replace(more, seed=1, crop=64),
            "crop 320 \\(now 64\\), seed 0 \\(now 1\\)",
        ),
    ):
        with pytest.raises(SpecError, match=f"^--out: cannot resume .*last.pt: .*{what}"):
            train_model(adapter, tiny_data / "ds", run, cf, False)
    assert torch.load(run / "last.pt", weights_only=False)["step"] == 2  # left as it was
    train_model(FastSegAdapter(arch), tiny_data / "ds", run, replace(more, lr=1e-3), False)
    steps = [json.loads(x)["step"] for x in (run / "log.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3]


def test_own_photos_with_polygon_labels_train(tmp_path):
    """A folder as a user labels it: JPEGs of another size, COCO polygons and uncompressed RLE;
    it loads, trains, and a listed image that is missing or unreadable is a one-line error."""
    import cv2

    from cablesort.dataset.reader import load_coco_dir
    from cablesort.errors import SpecError
    from cablesort.perception.instance import instances_from_coco

    d = tmp_path / "photos"
    d.mkdir()
    rng = np.random.default_rng(0)
    images, anns = [], []
    for k in range(3):
        img = rng.integers(0, 255, (150, 200, 3), np.uint8)
        cv2.line(img, (10, 20 + 30 * k), (190, 60 + 20 * k), (20, 20, 20), 6)
        cv2.imwrite(str(d / f"p{k}.jpg"), img)
        images.append({"id": k, "file_name": f"p{k}.jpg", "height": 150, "width": 200})
        y0, y1 = 20 + 30 * k, 60 + 20 * k
        poly = [10, y0 - 3, 190, y1 - 3, 190, y1 + 3, 10, y0 + 3]
        anns.append({"id": k, "image_id": k, "category_id": 1, "segmentation": [poly]})
    counts = [150 * 50, 150 * 10, 150 * 140]  # uncompressed RLE (column-major): columns 50-59
    anns.append({"id": 9, "image_id": 0, "segmentation": {"size": [150, 200], "counts": counts}})
    (d / "annotations.json").write_text(json.dumps({"images": images, "annotations": anns}))
    items = load_coco_dir(d)
    masks = [i.mask for i in instances_from_coco(items[0][1])]
    assert [m.shape for m in masks] == [(150, 200)] * 2
    assert 150 * 6 < masks[0].sum() < 190 * 8  # the polygon: a band ~7 px thick, 180 px long
    assert masks[1].sum() == 1500 and masks[1][:, 50:60].all()
    run = tmp_path / "run"
    cfg = TrainCfg(steps=2, batch=2, val_frac=0.34, val_every=2, ckpt_every=2, crop=96)
    cfg = replace(cfg, data_weights=(1.0,))  # the weighted draw
    train_fastseg(d, run, cfg, FastSegCfg(width=128, channels=(8, 16)), progress=False)
    meta = FastSeg.from_checkpoint(run / "best.pt").meta
    assert meta["n_train"] == 2 and meta["data_weights"] == [1.0]
    (d / "p1.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(SpecError, match="p1.jpg: not a readable image"):
        train_fastseg(
            d, tmp_path / "run2", TrainCfg(steps=3, batch=3, val_frac=0.34), progress=False
        )
    (d / "p1.jpg").unlink()
    with pytest.raises(SpecError, match="^--data: .* 1 listed images missing, e.g. p1.jpg"):
        load_coco_dir(d)
    (d / "annotations.json").write_text(
        json.dumps({"images": images, "annotations": [{"image_id": 0, "segmentation": 5}]})
    )
    with pytest.raises(SpecError, match="^--data: .*annotations.json is not COCO instances"):
        load_coco_dir(d)


def test_a_missing_default_checkpoint_says_how_to_train_one(tmp_path):
    from cablesort.errors import SpecError
    from cablesort.perception.segmenter import checkpoint_or_default

    (tmp_path / "given.pt").touch()
    assert (
        checkpoint_or_default("m", tmp_path / "given.pt", tmp_path / "x.pt")
        == tmp_path / "given.pt"
    )
    with pytest.raises(
        SpecError,
        match=r"^--checkpoint: no m checkpoint at .*x.pt; train one with "
        r"`cablesort train --model m` \(pip install it\)$",
    ):
        checkpoint_or_default("m", None, tmp_path / "x.pt", "pip install it")


def test_split_crossings_unless_the_embeddings_say_one_cable():
    """fastseg splits a merged X at its junction; with ``split_rejoin`` the parts rejoin when
    their embeddings agree (one cable), and stay apart when they differ (two cables)."""
    from dataclasses import replace

    import cv2

    from cablesort.perception.fastseg import FastSegCfg, instances_from_outputs
    from cablesort.perception.segmenter import PostFilterCfg

    h, w = 240, 320
    a, b = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    cv2.line(a, (20, 120), (300, 120), 1, 9)
    cv2.line(b, (160, 10), (160, 230), 1, 9)
    fg = np.where(a | b, 0.95, 0.02).astype(np.float32)
    # the embedding grouping itself merges them: both cables' embeddings within one radius
    lo = cv2.resize((b & ~a).astype(np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    cfg = FastSegCfg(post=PostFilterCfg(min_area=60, split_junctions=True))
    for gap, rejoin, n in [(0.0, 0.0, 2), (0.0, 0.5, 1), (1.2, 0.5, 2)]:
        emb = np.zeros((6, h // 2, w // 2), np.float32)
        emb[0] = gap * lo  # vertical cable shifted by `gap` in embedding space
        c = replace(cfg, split_rejoin=rejoin)
        assert len(instances_from_outputs(fg, emb, c)) == n, (gap, rejoin)
    off = replace(cfg, post=PostFilterCfg(min_area=60))
    assert len(instances_from_outputs(fg, np.zeros((6, h // 2, w // 2), np.float32), off)) == 1


def test_robustness_changes_keep_image_and_masks_aligned():
    from cablesort.bench.robustness import PERTURBATIONS
    from cablesort.perception.mono import to_mono

    rgb = np.zeros((480, 640, 3), np.uint8)
    m = np.zeros((480, 640), bool)
    m[200:260, 250:420] = True
    rgb[m] = (255, 40, 40)
    for name in ("photo2x", "zoom1.5"):
        img, (mm,) = PERTURBATIONS[name](rgb, [m])
        red = img[..., 0] > 128
        assert img.shape[:2] == mm.shape
        assert (red & mm).sum() / (red | mm).sum() > 0.97, name
    img, (mm,) = PERTURBATIONS["zoom1.5"](rgb, [m])
    assert mm.sum() > 2.0 * m.sum()  # enlarged 1.5x each way
    for name, f in PERTURBATIONS.items():  # photometric ones keep shape, dtype and masks
        img, ms = f(rgb, [m])
        assert img.dtype == np.uint8 and img.shape[2] == 3 and len(ms) == 1, name
    assert not np.array_equal(PERTURBATIONS["jpeg20"](rgb, [m])[0], rgb)
    grey = PERTURBATIONS["grey"](rgb, [m])[0]
    assert np.array_equal(grey[..., 0], grey[..., 2])
    # the bench's grey image is the one a grey copy of the data set holds (to_mono of the uint8
    # image, the luma rounded, not floored)
    odd = np.random.default_rng(5).integers(0, 256, (32, 32, 3), dtype=np.uint8)
    assert np.array_equal(PERTURBATIONS["grey"](odd, [])[0], to_mono(odd))
    assert grey[220, 300, 0] == 104


def test_bench_robustness_scores_like_table2_and_keeps_rows(tiny_data):
    from cablesort.bench.robustness import bench_robustness
    from cablesort.dataset.reader import load_coco_dir
    from cablesort.perception.metrics import aggregate, score_image
    from cablesort.perception.segmenter import get_segmenter

    ds, out = tiny_data / "ds", tiny_data / "rb"
    s = bench_robustness(ds, out, "fastseg", limit=2, which=["clean", "jpeg20", "zoom1.5"])
    assert set(s) >= {"clean", "jpeg20", "zoom1.5", "model", "hardware"}
    seg = get_segmenter("fastseg")
    direct = aggregate(
        [
            score_image(
                [p.mask for p in seg.predict(read_rgb(p))], [g.mask for g in instances_from_coco(a)]
            )
            for p, a, _ in load_coco_dir(ds)[:2]
        ]
    )
    assert s["clean"]["inst_miou"] == round(direct.inst_miou, 4)
    assert s["clean"]["n_images"] == 2
    assert json.loads((out / "robustness.fastseg.json").read_text())["jpeg20"] == s["jpeg20"]
    again = bench_robustness(ds, out, "fastseg", limit=2, which=["grey"])  # earlier rows kept
    assert again["clean"] == s["clean"] and "grey" in again
    import imageio.v3 as iio

    assert iio.imread(out / "robustness.fastseg.jpg").shape == (240, 320, 3)  # one tile: grey
    with pytest.raises(SpecError, match="^--perturb: unknown"):
        bench_robustness(ds, out, "fastseg", which=["fog"])


def test_photo_augmentation_changes_pixels_not_labels(tiny_data):
    from cablesort.perception.augment import augment as _augment

    rgb = np.random.default_rng(1).integers(0, 256, (96, 128, 3)).astype(np.uint8)
    lab = np.zeros((96, 128), np.int32)
    lab[40:50, 10:120] = 1
    grey = []
    for seed in range(40):
        a, la = _augment(rgb, lab, np.random.default_rng(seed), photo=False)
        b, lb = _augment(rgb, lab, np.random.default_rng(seed), photo=True)
        assert b.dtype == np.uint8 and b.shape == rgb.shape
        assert np.array_equal(la, lb) and np.array_equal(
            la, _augment(rgb, lab, np.random.default_rng(seed))[1]
        )
        # colour differences: ~85 levels in this image, only the read noise (σ ≤ 6) when grey
        spread = [np.abs(np.diff(im.astype(float), axis=2)).mean() for im in (a, b)]
        assert spread[0] > 25  # the renderer's range: always colour
        grey.append(spread[1] < 10)
    assert 0 < sum(grey) < 20  # a monochrome camera now and then (p 0.1)
    # the flag reaches the checkpoint's record
    run = tiny_data / "photo"
    cfg = TrainCfg(
        steps=2, batch=2, val_frac=0.34, val_every=2, ckpt_every=2, photo_aug=True, defocus=0.5
    )
    train_fastseg(
        tiny_data / "ds", run, cfg, FastSegCfg(width=96, channels=(8, 16)), progress=False
    )
    meta = FastSeg.from_checkpoint(run / "best.pt").meta
    assert meta["photo_aug"] is True and meta["defocus"] == 0.5


def test_defocus_widens_the_edge_halo_and_keeps_labels():
    from cablesort.perception.augment import augment as _augment

    rgb = np.zeros((64, 96, 3), np.uint8)
    rgb[:, 40:56] = 200  # a sharp vertical cable, 16 px wide
    lab = np.zeros((64, 96), np.int32)
    lab[:, 40:56] = 1

    def halo(im: np.ndarray) -> float:  # px per row between 15 % and 85 % of the step
        g = im[8:-8].astype(float).mean(axis=2)
        return float(((g > 30) & (g < 170)).sum(axis=1).mean())

    plain, blurred = [], []
    for seed in range(30):
        a, la = _augment(rgb, lab, np.random.default_rng(seed))
        b, lb = _augment(rgb, lab, np.random.default_rng(seed), defocus=1.0)
        assert np.array_equal(la, lb)  # the labels stay the geometric edge
        # off by default: the same draws as before the option existed
        assert np.array_equal(a, _augment(rgb, lab, np.random.default_rng(seed), defocus=0.0)[0])
        plain.append(halo(a))
        blurred.append(halo(b))
    assert np.mean(blurred) > np.mean(plain) + 3  # σ 0.5-2 px spreads each edge (4.5 → 8.8 px)


def test_zoom_enlarges_cables_in_the_training_batch(tiny_data):
    from cablesort.dataset.reader import load_training_dir
    from cablesort.perception.fastseg_train import fastseg_batch

    items = load_training_dir(tiny_data / "ds")
    cfg = FastSegCfg()

    def widths(zoom: float) -> list[float]:
        out = []
        rng = np.random.default_rng(0)
        for _ in range(40):
            _, y, _ = fastseg_batch(items[:1], cfg, rng, crop=320, zoom=zoom)
            fg = (y[0] > 0).numpy()
            if fg.sum() > 200:  # fg area over skeleton length: the cable's width
                from skimage.morphology import skeletonize

                out.append(fg.sum() / max(skeletonize(fg).sum(), 1))
        return out

    plain, zoomed = widths(1.0), widths(3.0)
    ref = np.median(plain)
    assert max(plain) < 1.2 * ref  # without zoom the cable keeps its width in every crop
    wide = sum(w > 1.2 * ref for w in zoomed)  # with it about half the images are enlarged
    assert 6 <= wide <= len(zoomed) - 6
    x, _, _ = fastseg_batch(items[:1], cfg, np.random.default_rng(3), crop=320, zoom=3.0)
    assert tuple(x.shape) == (1, 3, 320, 320)


def test_geo_merge_is_a_setting_that_travels_in_the_checkpoint(samples, tmp_path, monkeypatch):
    from dataclasses import asdict

    import cablesort.perception.segmenter as segmod
    from cablesort.perception.fastseg import cfg_from_dict
    from cablesort.perception.segmenter import get_segmenter

    seg = get_segmenter("fastseg")
    assert cfg_from_dict(asdict(replace(seg.cfg, geo_merge=True))).geo_merge is True
    old = asdict(seg.cfg)
    old.pop("geo_merge")  # a checkpoint written before the setting existed loads without it
    assert cfg_from_dict(old).geo_merge is False
    calls = []

    def spy(rgb, inst, cfg=None):
        calls.append(len(inst))
        return inst[:1]

    monkeypatch.setattr(segmod, "merge_fragments", spy)
    plain = seg.predict(samples[5].rgb)
    merged = FastSeg(seg.net, replace(seg.cfg, geo_merge=True), seg.meta).predict(samples[5].rgb)
    assert calls == [len(plain)] and len(merged) == 1  # only the merging checkpoint merges


def test_keep_freed_heap_switch():
    """The heap setting is applied once per process, and CABLESORT_KEEP_HEAP=0 turns it off."""
    import subprocess
    import sys

    code = "from cablesort.perception.heap import keep_freed_heap as k; print(k(), k())"
    on = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    off = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "CABLESORT_KEEP_HEAP": "0"},
    )
    assert off.stdout.split() == ["False", "False"]
    import platform

    if sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc":
        assert on.stdout.split() == ["True", "True"]


def test_a_crossing_patch_with_an_embedding_of_its_own_joins_a_cable():
    """The embedding gives the patch where two cables cross a group of its own, too small to
    be an instance: it joins the cable it borders most and leaves no hole in the foreground;
    a speck touching nothing is still dropped; ``small_join`` off drops the patch."""
    import cv2

    from cablesort.perception.fastseg import FastSegCfg, instances_from_outputs
    from cablesort.perception.segmenter import PostFilterCfg

    h, w = 240, 320
    a, b = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    cv2.line(a, (20, 120), (300, 120), 1, 9)
    cv2.line(b, (160, 10), (160, 230), 1, 9)
    speck = np.zeros((h, w), np.uint8)
    cv2.circle(speck, (60, 40), 8, 1, -1)
    fg = np.where(a | b | speck, 0.95, 0.02).astype(np.float32)
    patch = np.zeros((h // 2, w // 2), np.float32)
    patch[57:64, 77:84] = 1  # the crossing, at half resolution
    emb = np.zeros((6, h // 2, w // 2), np.float32)
    emb[0] = 4 * cv2.resize(b.astype(np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    emb[0][patch > 0] = 0
    emb[1][patch > 0] = 4  # its own group, far from both cables' embeddings
    emb[2] = 4 * cv2.resize(speck.astype(np.float32), (w // 2, h // 2))
    cfg = FastSegCfg(post=PostFilterCfg(min_area=1200))  # 300 px at 320 px wide
    inst = instances_from_outputs(fg, emb, cfg)
    assert len(inst) == 2
    union = np.logical_or.reduce([i.mask for i in inst])
    assert union[(a | b) > 0].all() and not union[speck > 0].any()
    off = instances_from_outputs(fg, emb, replace(cfg, small_join=False))
    assert len(off) == 2 and not np.logical_or.reduce([i.mask for i in off])[118:123, 158:163].any()


def test_a_mono_model_sees_luma_only_in_training_and_at_inference(tiny_data, tmp_path, samples):
    """``train --mono``: every training image reaches the network grey, the checkpoint says
    so, and at inference a colour image and its greyscale twin give the same outputs."""
    from cablesort.cli import main
    from cablesort.dataset.reader import load_training_dir
    from cablesort.perception.fastseg_train import fastseg_batch
    from cablesort.perception.mono import to_mono

    rgb = samples[5].rgb
    grey = to_mono(rgb)
    assert grey.shape == rgb.shape and grey.dtype == np.uint8
    assert (grey[..., 0] == grey[..., 1]).all() and (grey[..., 1] == grey[..., 2]).all()
    assert np.array_equal(to_mono(grey), grey)  # luma of a grey image is itself
    items = load_training_dir(tiny_data / "ds")
    for mono in (False, True):
        x, _, _ = fastseg_batch(items[:1], FastSegCfg(mono=mono), np.random.default_rng(1), 320)
        spread = float((x[0] - x[0].mean(dim=0, keepdim=True)).abs().max())
        assert (spread < 1e-5) == mono  # the channels agree exactly when, and only when, mono
    base = FastSegCfg(width=160, channels=(8, 16, 24))
    train_fastseg(tiny_data / "ds", tmp_path / "a", TrainCfg(steps=1, batch=1), base, False)
    args = ["train", "--data", str(tiny_data / "ds"), "--steps", "1", "--batch", "1"]
    init = ["--init", str(tmp_path / "a" / "best.pt")]
    assert main([*args, "--out", str(tmp_path / "m"), *init, "--mono"]) == 0
    seg = FastSeg.from_checkpoint(tmp_path / "m" / "best.pt")
    assert seg.cfg.mono and not FastSeg.from_checkpoint(tmp_path / "a" / "best.pt").cfg.mono
    fg_c, emb_c = seg.raw(rgb)
    fg_g, emb_g = seg.raw(grey)
    assert np.array_equal(fg_c, fg_g) and np.array_equal(emb_c, emb_g)
    fg_plain, _ = FastSeg(seg.net, replace(seg.cfg, mono=False), seg.meta).raw(rgb)
    assert not np.array_equal(fg_plain, fg_c)  # the colour reaches a model that is not mono


def test_the_default_fastseg_hands_grey_images_to_its_mono_twin(samples, tmp_path, monkeypatch):
    """With the shipped mono weights beside the colour ones, ``fastseg`` segments a grey image
    (and a grey JPEG) with them and a colour image without; a checkpoint given is used for
    every image; a missing mono checkpoint is a one-line error for ``fastseg-mono``."""
    import imageio.v3 as iio

    import cablesort.perception.fastseg as fs
    from cablesort.perception.mono import is_mono, to_mono
    from cablesort.perception.segmenter import get_segmenter

    rgb = samples[5].rgb
    iio.imwrite(tmp_path / "g.jpg", to_mono(rgb), quality=60)
    jpeg = iio.imread(tmp_path / "g.jpg")
    jpeg = np.repeat(jpeg[..., None], 3, axis=2) if jpeg.ndim == 2 else jpeg[..., :3]
    assert is_mono(to_mono(rgb)) and is_mono(jpeg) and not is_mono(rgb)
    colour = get_segmenter("fastseg", fs.DEFAULT_CHECKPOINT)  # given: no twin
    assert colour.mono_twin is None
    mono = FastSeg(colour.net, replace(colour.cfg, mono=True), {})
    torch.save(mono.state({}), tmp_path / "mono.pt")
    monkeypatch.setattr(fs, "DEFAULT_MONO_CHECKPOINT", tmp_path / "mono.pt")
    seg = get_segmenter("fastseg")
    assert seg.mono_twin is not None and seg.mono_twin.cfg.mono and not seg.cfg.mono
    seen = []
    real = FastSeg.raw

    def spy(self, img):
        seen.append(self.cfg.mono)
        return real(self, img)

    monkeypatch.setattr(FastSeg, "raw", spy)
    seg.predict(rgb)
    seg.predict(to_mono(rgb))
    assert seen == [False, True]
    assert get_segmenter("fastseg-mono").cfg.mono
    monkeypatch.setattr(fs, "DEFAULT_MONO_CHECKPOINT", tmp_path / "none.pt")
    assert get_segmenter("fastseg").mono_twin is None  # no mono weights shipped: colour only
    with pytest.raises(SpecError, match="^--checkpoint: no fastseg checkpoint at .*none.pt"):
        get_segmenter("fastseg-mono")


def test_batches_are_the_same_in_workers_and_after_a_resume(tiny_data, tmp_path):
    """Every step's batch comes from its own seed: made here or in two worker processes, from
    step 0 or from step 3 on (a resumed run), the same tensors; and a run with workers logs the
    same losses as one without."""
    import json

    from cablesort.dataset.reader import load_coco_dir
    from cablesort.perception.batches import step_batches
    from cablesort.perception.fastseg_train import FastSegAdapter

    items = load_coco_dir(tiny_data / "ds")
    ad = FastSegAdapter(FastSegCfg(width=160, channels=(8, 16, 24)))
    cfg = TrainCfg(batch=2, crop=96, photo_aug=True)

    def make(it, rng):
        return ad.batch(it, rng, cfg)

    here = list(step_batches(make, items, None, 2, 7, 0, 6))
    apart = list(step_batches(make, items, None, 2, 7, 0, 6, workers=2))
    resumed = list(step_batches(make, items, None, 2, 7, 3, 6))
    for a, b in zip(here, apart, strict=True):
        assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    for a, b in zip(here[3:], resumed, strict=True):
        assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not torch.equal(here[0][0], here[1][0])  # each step its own draw

    arch = FastSegCfg(width=160, channels=(8, 16, 24))
    logs = []
    for w in (0, 2):
        run = tmp_path / f"w{w}"
        tc = TrainCfg(steps=4, batch=2, val_frac=0.34, val_every=4, threads=1, workers=w)
        torch.manual_seed(0)  # the same initial weights (they are drawn before the run starts)
        train_fastseg(tiny_data / "ds", run, tc, arch, progress=False)
        logs.append([json.loads(x)["loss"] for x in (run / "log.jsonl").read_text().splitlines()])
    assert logs[0] == logs[1]


def test_fastseg_instances_carry_their_mean_embedding():
    """``with_embeddings``: the mean of the half-resolution embedding over each mask (a mask
    thinner than the half-resolution grid still gets one, from the pixels it covers)."""
    from cablesort.perception.fastseg import with_embeddings
    from cablesort.perception.instance import Instance

    emb = np.zeros((6, 20, 30), np.float32)
    emb[0, :, 15:] = 2.0  # right half
    right = np.zeros((40, 60), bool)
    right[:, 40:] = True
    thin = np.zeros((40, 60), bool)
    thin[11, 5:9] = True  # one odd row: nearest-pixel downsampling keeps none of it
    a, b = with_embeddings([Instance(right, 0.8, 3), Instance(thin)], emb)
    assert a.embedding.shape == (6,) and a.embedding[0] == 2.0 and (a.score, a.label) == (0.8, 3)
    assert b.embedding is not None and b.embedding[0] == 0.0
    assert Instance(right) == Instance(right, embedding=a.embedding)  # not part of equality


def test_limit_blas_threads_switch():
    """Building a segmenter sets every loaded BLAS to one thread, once per process;
    CABLESORT_BLAS_THREADS=0 leaves them as they are and a bad value is a one-line error."""
    import subprocess
    import sys

    code = (
        "from threadpoolctl import threadpool_info as t\n"
        "from cablesort.perception.segmenter import get_segmenter\n"
        "get_segmenter('fastseg+geo')\n"
        "print(sorted({d['num_threads'] for d in t() if d['user_api'] == 'blas'}))\n"
        "print(len([d for d in t() if d['user_api'] == 'blas']))"
    )

    def run(value: str | None) -> subprocess.CompletedProcess:
        env = {k: v for k, v in os.environ.items() if k != "CABLESORT_BLAS_THREADS"}
        if value is not None:
            env["CABLESORT_BLAS_THREADS"] = value
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)

    on, two, off, bad = run(None), run("2"), run("0"), run("one")
    assert on.returncode == 0, on.stderr
    assert on.stdout.split("\n")[0] == "[1]" and int(on.stdout.split("\n")[1]) >= 2  # numpy, scipy
    assert two.stdout.split("\n")[0] == "[2]"
    if os.cpu_count() and os.cpu_count() > 1 and "OPENBLAS_NUM_THREADS" not in os.environ:
        assert off.stdout.split("\n")[0] != "[1]"  # untouched: one thread per core
    assert bad.returncode != 0 and "CABLESORT_BLAS_THREADS: a whole number >= 0" in bad.stderr
