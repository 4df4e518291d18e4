"""``cablesort train``: train a segmenter on a cablesort COCO dataset (resumable).

One loop serves every torch model: a model plugs in through a small adapter
(:class:`TrainAdapter`: batch loss, an eval-mode segmenter, a checkpoint dict). ``yolov8-seg``
trains with ultralytics' own trainer instead (see :mod:`cablesort.perception.yolo`).

Reads ``DIR/annotations.json`` + ``DIR/images/`` of one or more dataset folders; holds out the
last ``val_frac`` of the images of the *last* folder for periodic validation (InstmIoU on the
held-out set), so adding folders in front keeps the hold-out. Augmentation: colour jitter, blur,
noise, flips. Every ``ckpt_every`` steps, ``RUN/last.pt`` (weights, optimiser, step, config,
dataset seed range) is written atomically; ``RUN/best.pt`` keeps the best validation InstmIoU. A
rerun with the same RUN resumes from ``last.pt``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
import torch

from cablesort.dataset.reader import (
    DataDirs,
    load_coco_dir,
    load_training_dir,
    refuse_eval_seeds,
    split_holdout,
)
from cablesort.errors import SpecError
from cablesort.io import read_rgb
from cablesort.perception.checkpoint import read_checkpoint, save_checkpoint
from cablesort.perception.fastseg import (
    FastSeg,
    FastSegCfg,
    FastSegNet,
    discriminative_loss,
    net_size,
    to_tensor,
)
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import aggregate, score_image

__all__ = [
    "TrainCfg",
    "TrainAdapter",
    "load_coco_dir",
    "load_training_dir",
    "make_adapter",
    "split_holdout",
    "draw_probs",
    "refuse_eval_seeds",
    "lovasz_hinge",
    "train_model",
    "train_fastseg",
    "init_weights",
    "init_arch",
    "torch_device",
]


@dataclass(frozen=True)
class TrainCfg:
    """Training settings.

    Attributes:
        steps: Optimiser steps.
        batch: Images per step.
        lr: AdamW learning rate.
        val_frac: Fraction of images held out for validation.
        val_every: Validate every N steps.
        ckpt_every: Write ``last.pt`` every N steps.
        seed: Seed of shuffling and augmentation.
        threads: Torch CPU threads.
        crop: Train on random square crops of this size (px at network resolution; 0 = whole
            images). Crops make steps ~3x cheaper; the network is fully convolutional.
        data_weights: One weight per ``--data`` folder: a folder's share of the training
            images drawn is proportional to it (empty: every training image equally likely;
            e.g. ``(1, 1)`` draws 30 photos of your own as often as 900 synthetic images).
        device: Torch device of the network and batches: ``cpu``, ``cuda``, ``cuda:N`` or a
            bare CUDA index ``N`` (see :func:`torch_device`).
        photo_aug: fastseg: also the changes real photos bring, beyond the renderer's range
            (:func:`_photo_augment`: greyscale, strong under/over-exposure, motion blur, JPEG).
    """

    steps: int = 2000
    batch: int = 4
    lr: float = 2e-3
    val_frac: float = 0.1
    val_every: int = 200
    ckpt_every: int = 50
    seed: int = 0
    threads: int = 2
    crop: int = 320
    data_weights: tuple[float, ...] = ()
    device: str = "cpu"
    photo_aug: bool = False


def torch_device(name: str) -> torch.device:
    """``cpu``, ``cuda``, ``cuda:N`` or a bare index ``N`` as a torch device that exists here.

    Raises:
        SpecError: an unknown name, or a CUDA device this torch build or machine lacks.
    """
    name = str(name).strip()
    if name.isdigit():
        name = f"cuda:{name}"
    try:
        dev = torch.device(name)
    except RuntimeError:
        raise SpecError("--device", f"cpu, cuda, cuda:N or N, got {name!r}") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise SpecError("--device", f"{name}: this torch has no CUDA device (CPU build?)")
        if (dev.index or 0) >= torch.cuda.device_count():
            raise SpecError("--device", f"{name}: only {torch.cuda.device_count()} CUDA devices")
    elif dev.type != "cpu":
        raise SpecError("--device", f"cpu, cuda, cuda:N or N, got {name!r}")
    return dev


def draw_probs(sizes: list[int], weights: tuple[float, ...]) -> np.ndarray | None:
    """Probability of drawing each training image (folder by folder, ``sizes`` images each)
    so that folder ``k``'s share is ``weights[k] / sum(weights)``; None (uniform) without
    weights.

    Raises:
        SpecError: a weight count that does not match the folders, or no positive weight on a
            folder that has training images.
    """
    if not weights:
        return None
    if len(weights) != len(sizes) or any(w < 0 for w in weights):
        raise SpecError(
            "--data-weights", f"one weight >= 0 per --data folder ({len(sizes)}), got {weights}"
        )
    w = np.array([wk if n else 0.0 for wk, n in zip(weights, sizes, strict=True)], float)
    if w.sum() <= 0:
        raise SpecError("--data-weights", "every folder with training images has weight 0")
    return np.repeat(w / w.sum() / np.maximum(sizes, 1), sizes)


def _photo_augment(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Changes a real camera or photo brings that the renderer's randomisation does not, on a
    float (H, W, 3) image in 0–255, before the read noise: a monochrome camera (p 0.1),
    exposure × 0.4–1.9 (p 0.15), a 3–9 px motion blur at a random angle (p 0.1). JPEG comes
    last, in :func:`_augment`."""
    if rng.uniform() < 0.1:
        g = cv2.cvtColor(x.astype(np.float32), cv2.COLOR_RGB2GRAY)
        x = cv2.cvtColor(g, cv2.COLOR_GRAY2RGB)
    if rng.uniform() < 0.15:
        x = x * rng.uniform(0.4, 1.9)
    if rng.uniform() < 0.1:
        n = int(rng.integers(3, 10))
        k = np.zeros((n, n), np.float32)
        k[n // 2] = 1.0 / n
        rot = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(rng.uniform(0, 180)), 1)
        k = cv2.warpAffine(k, rot, (n, n))
        x = cv2.filter2D(x, -1, k / max(float(k.sum()), 1e-6), borderType=cv2.BORDER_REFLECT)
    return x


def _augment(rgb: np.ndarray, lab: np.ndarray, rng: np.random.Generator, photo: bool = False):
    if rng.uniform() < 0.5:
        rgb, lab = rgb[:, ::-1], lab[:, ::-1]
    if rng.uniform() < 0.5:
        rgb, lab = rgb[::-1], lab[::-1]
    x = rgb.astype(np.float32)
    x = x * rng.uniform(0.7, 1.3, 3) + rng.uniform(-25, 25)  # colour/brightness jitter
    if rng.uniform() < 0.3:
        x = cv2.GaussianBlur(x, (3, 3), rng.uniform(0.3, 1.0))
    if photo:
        x = _photo_augment(x, rng)
    x += rng.normal(0, rng.uniform(0, 6), x.shape)
    out = np.clip(x, 0, 255).astype(np.uint8)
    if photo and rng.uniform() < 0.3:  # JPEG at quality 20-90, last as in a camera
        q = int(rng.integers(20, 91))
        _, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)  # channel order does not matter here
    return out, np.ascontiguousarray(lab)


def _label_image(anns: list[dict[str, Any]], shape: tuple[int, int]) -> np.ndarray:
    lab = np.zeros(shape, np.int64)
    for k, inst in enumerate(instances_from_coco(anns), start=1):
        lab[inst.mask] = k
    return lab


def _batch(items, cfg: FastSegCfg, rng: np.random.Generator, crop: int = 0, photo: bool = False):
    """Images (B, 3, h, w), full-resolution labels (B, h, w), half-resolution labels."""
    xs, ys, hs = [], [], []
    for path, anns, _ in items:
        rgb = read_rgb(path)
        lab = _label_image(anns, rgb.shape[:2]).astype(np.int32)
        rgb, lab = _augment(rgb, lab, rng, photo)
        size = net_size(*rgb.shape[:2], cfg.width)
        if size != rgb.shape[:2]:
            rgb = cv2.resize(rgb, (size[1], size[0]), interpolation=cv2.INTER_AREA)
            lab = cv2.resize(lab, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)
        if crop:
            ch, cw = min(crop, size[0]) // 32 * 32, min(crop, size[1]) // 32 * 32
            y0 = int(rng.integers(0, size[0] - ch + 1))
            x0 = int(rng.integers(0, size[1] - cw + 1))
            rgb, lab = rgb[y0 : y0 + ch, x0 : x0 + cw], lab[y0 : y0 + ch, x0 : x0 + cw]
        xs.append(to_tensor(np.ascontiguousarray(rgb), rgb.shape[:2])[0])
        ys.append(torch.from_numpy(lab.astype(np.int64)))
        half = cv2.resize(
            lab, (lab.shape[1] // 2, lab.shape[0] // 2), interpolation=cv2.INTER_NEAREST
        )
        hs.append(torch.from_numpy(half.astype(np.int64)))
    return torch.stack(xs), torch.stack(ys), torch.stack(hs)


def lovasz_hinge(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Lovász hinge loss (Berman et al., CVPR 2018), per image, averaged: a convex surrogate of
    1 − IoU of the foreground that, unlike soft Dice, weights each pixel's hinge error by how
    much it changes the image's IoU.

    Args:
        logits: (B, H, W) foreground logits.
        target: (B, H, W) float {0, 1} foreground.
    """
    losses = []
    for lg, t in zip(logits.flatten(1), target.flatten(1), strict=True):
        err = 1.0 - lg * (2.0 * t - 1.0)
        err, order = torch.sort(err, descending=True)
        t = t[order]
        n_pos = t.sum()
        inter = n_pos - t.cumsum(0)
        union = n_pos + (1.0 - t).cumsum(0)
        jac = 1.0 - inter / union  # IoU loss of predicting the first k pixels as cable
        grad = torch.cat([jac[:1], jac[1:] - jac[:-1]])
        losses.append(torch.dot(torch.relu(err), grad))
    return torch.stack(losses).mean()


FG_LOSSES = ("dice", "lovasz")


def fastseg_loss(
    fg_logit: torch.Tensor,
    emb: torch.Tensor,
    y: torch.Tensor,
    y_half: torch.Tensor,
    cfg: FastSegCfg,
    fg_loss: str = "dice",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, foreground, embedding) losses of a batch.

    Foreground: binary cross-entropy + soft Dice (``fg_loss="dice"``; Dice keeps thin cables
    from being traded for background) or + Lovász hinge (``"lovasz"``; for fine-tuning towards
    IoU) at full resolution. Embedding: the discriminative loss at half resolution.
    """
    fg = (y > 0).float()
    bce = torch.nn.functional.binary_cross_entropy_with_logits(fg_logit, fg)
    if fg_loss == "lovasz":
        fl = bce + lovasz_hinge(fg_logit, fg)
    else:
        p = torch.sigmoid(fg_logit)
        dice = 1 - (2 * (p * fg).sum((1, 2)) + 1) / (p.sum((1, 2)) + fg.sum((1, 2)) + 1)
        fl = bce + dice.mean()
    disc = sum(
        discriminative_loss(emb[b], y_half[b], cfg.delta_v, cfg.delta_d) for b in range(len(y))
    ) / len(y)
    return fl + disc, fl, disc


def evaluate(seg: FastSeg, items) -> float:
    """InstmIoU of a segmenter on (path, anns, id) items."""
    scores = []
    for path, anns, _ in items:
        rgb = read_rgb(path)
        pred = [i.mask for i in seg.predict(rgb)]
        gt = [i.mask for i in instances_from_coco(anns)]
        scores.append(score_image(pred, gt))
    return aggregate(scores).inst_miou


class TrainAdapter(Protocol):
    """What the training loop needs of a model."""

    net: torch.nn.Module
    cfg: Any  # the architecture dataclass (written to last.pt as ``model_cfg``)
    default_lr: float

    def loss(
        self, items: list, rng: np.random.Generator, cfg: TrainCfg
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """Loss of a batch of (path, anns, id) items, and its parts for the log."""
        ...

    def segmenter(self) -> Any:
        """An eval-mode segmenter around the current weights."""
        ...

    def checkpoint(self, meta: dict[str, Any]) -> dict[str, Any]:
        """A checkpoint dict its ``from_checkpoint`` loads."""
        ...


class FastSegAdapter:
    """fastseg in the training loop."""

    default_lr = 2e-3

    def __init__(self, mcfg: FastSegCfg | None = None, fg_loss: str = "dice") -> None:
        if fg_loss not in FG_LOSSES:
            raise SpecError("--fg-loss", f"one of {', '.join(FG_LOSSES)}, got {fg_loss!r}")
        self.cfg = mcfg or FastSegCfg()
        self.net = FastSegNet(self.cfg)
        self.fg_loss = fg_loss

    def loss(self, items, rng, cfg):
        dev = next(self.net.parameters()).device
        x, y, y_half = (t.to(dev) for t in _batch(items, self.cfg, rng, cfg.crop, cfg.photo_aug))
        fg_logit, emb = self.net(x)
        loss, fl, disc = fastseg_loss(fg_logit, emb, y, y_half, self.cfg, self.fg_loss)
        return loss, {"fg": float(fl.item()), "disc": float(disc.item())}

    def segmenter(self):
        return FastSeg(self.net, self.cfg)

    def checkpoint(self, meta):
        return FastSeg(self.net, self.cfg).state({**meta, "fg_loss": self.fg_loss})


def make_adapter(model: str, model_cfg: Any = None, fg_loss: str = "dice") -> TrainAdapter:
    """The training adapter of a model name (``fg_loss``: fastseg's foreground loss).

    Raises:
        SpecError: a model this loop cannot train.
    """
    if model == "fastseg":
        return FastSegAdapter(model_cfg, fg_loss)
    if model == "mask2former":
        from cablesort.perception.mask2former import Mask2FormerAdapter

        return Mask2FormerAdapter(model_cfg)
    raise SpecError(
        "--model", f"cannot train {model!r} here; trainable: fastseg, mask2former, yolov8-seg"
    )


def train_fastseg(
    data: DataDirs,
    run: str | Path,
    cfg: TrainCfg | None = None,
    model_cfg: FastSegCfg | None = None,
    progress: bool = True,
    init: str | Path | None = None,
) -> dict[str, Any]:
    """Train (or resume) fastseg; returns the final log entry (``init``: see train_model)."""
    return train_model(FastSegAdapter(model_cfg), data, run, cfg, progress, init)


def init_weights(net: torch.nn.Module, path: str | Path) -> list[str]:
    """Start ``net`` from a checkpoint's weights (a model checkpoint or a run's ``last.pt``).

    Layers the checkpoint lacks (e.g. a context level added since) keep their fresh
    initialisation; they are returned.

    Raises:
        SpecError: missing/unreadable file, or weights this network has no place for.
    """
    missing, unexpected = read_checkpoint(
        path, "--init", "cannot start from", lambda ck: net.load_state_dict(ck["model"], False)
    )
    if unexpected:
        raise SpecError("--init", f"{path} has weights this network lacks: {unexpected[:3]}")
    return list(missing)


def init_arch(model: str, path: str | Path) -> Any:
    """The architecture (and inference settings) a checkpoint was trained with.

    Reads a model checkpoint's ``cfg`` or a run's ``last.pt``'s ``model_cfg``, so that
    ``--init CK`` rebuilds the network CK holds without repeating its architecture flags.

    Returns:
        A :class:`FastSegCfg` or ``Mask2FormerCfg``; ``None`` for a file without one (a
        ``last.pt`` written before runs recorded their architecture, bare weights): the
        architecture flags decide.

    Raises:
        SpecError: missing/unreadable file, or a checkpoint of another model.
    """
    if model == "fastseg":
        from cablesort.perception.fastseg import cfg_from_dict
    elif model == "mask2former":
        from cablesort.perception.mask2former import cfg_from_dict
    else:
        raise SpecError("--init", f"fastseg or mask2former only, not {model!r}")

    def use(ck: dict[str, Any]) -> Any:
        d = ck.get("model_cfg") if "opt" in ck else ck.get("cfg")
        if d is None:
            return None
        try:
            return cfg_from_dict(d)
        except (TypeError, KeyError):
            raise SpecError("--init", f"{path} is not a {model} checkpoint") from None

    return read_checkpoint(path, "--init", "cannot start from", use)


def train_model(
    adapter: TrainAdapter,
    data: DataDirs,
    run: str | Path,
    cfg: TrainCfg | None = None,
    progress: bool = True,
    init: str | Path | None = None,
) -> dict[str, Any]:
    """Train (or resume from ``RUN/last.pt``) any adapter's model; returns the last log entry.

    ``init``: a checkpoint to start a *new* run from (ignored when ``RUN/last.pt`` exists; the
    learning-rate schedule starts afresh).
    """
    cfg = cfg or TrainCfg()
    device = torch_device(cfg.device)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    train_items, val_items, sizes = split_holdout(data, cfg.val_frac)
    probs = draw_probs(sizes, cfg.data_weights)
    items = train_items + val_items
    run = Path(run)
    run.mkdir(parents=True, exist_ok=True)
    net = adapter.net.to(device)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=1e-4)
    step, best = 0, -1.0
    seeds = sorted(i for _, _, i in items)
    meta = {
        "data": str(data) if isinstance(data, str | Path) else [str(d) for d in data],
        "seed_range": [seeds[0], seeds[-1]],
        "n_train": len(train_items),
        "n_val": len(val_items),
        "holdout_seeds": [val_items[0][2], val_items[-1][2]],
    }
    if cfg.data_weights:
        meta["data_weights"] = list(cfg.data_weights)
    if cfg.photo_aug:
        meta["photo_aug"] = True
    last = run / "last.pt"
    if init is not None and not last.is_file():
        fresh = init_weights(net, init)
        meta["init"] = {
            "from": str(init),
            "fresh": sorted({k.rsplit(".", 1)[0] for k in fresh}),
        }
    if last.is_file():

        def resume(ck: dict[str, Any]) -> tuple[int, float]:
            net.load_state_dict(ck["model"])
            opt.load_state_dict(ck["opt"])
            return ck["step"], ck.get("best", -1.0)

        step, best = read_checkpoint(last, "--out", "cannot resume from", resume)
    rng = np.random.default_rng([cfg.seed, step])
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.steps, last_epoch=step - 1 if step else -1
    )
    from tqdm import tqdm

    bar = tqdm(total=cfg.steps, initial=step, desc="train", disable=not progress)
    log: dict[str, Any] = {}
    t0 = time.time()
    while step < cfg.steps:
        net.train()
        few = len(train_items) < cfg.batch or probs is not None
        pick = rng.choice(len(train_items), size=cfg.batch, replace=few, p=probs)
        loss, parts = adapter.loss([train_items[i] for i in pick], rng, cfg)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
        opt.step()
        sched.step()
        step += 1
        bar.update()
        bar.set_postfix(loss=f"{loss.item():.3f}")
        log = {"step": step, "loss": float(loss.item()), **parts}
        log["seconds"] = round(time.time() - t0, 1)
        if step % cfg.val_every == 0 or step == cfg.steps:
            net.eval()
            miou = evaluate(adapter.segmenter(), val_items)
            log["val_inst_miou"] = miou
            if miou > best:
                best = miou
                save_checkpoint(
                    run / "best.pt",
                    adapter.checkpoint({**meta, "step": step, "val_inst_miou": miou}),
                )
        if step % cfg.ckpt_every == 0 or step == cfg.steps:
            save_checkpoint(
                last,
                {
                    "model": net.state_dict(),
                    "opt": opt.state_dict(),
                    "step": step,
                    "best": best,
                    "cfg": {**cfg.__dict__},
                    "model_cfg": asdict(adapter.cfg),
                    "meta": meta,
                },
            )
        with open(run / "log.jsonl", "a") as f:
            f.write(json.dumps(log) + "\n")
    bar.close()
    return log
