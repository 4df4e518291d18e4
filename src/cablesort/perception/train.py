"""``cablesort train``: train a segmenter on a cablesort COCO dataset (resumable).

One loop serves every torch model: a model plugs in through a small adapter
(:class:`TrainAdapter`: batch loss, an eval-mode segmenter, a checkpoint dict; which model
has which adapter: :mod:`cablesort.perception.trainers`). ``yolov8-seg`` trains with
ultralytics' own trainer instead (see :mod:`cablesort.perception.yolo`).

Reads ``DIR/annotations.json`` + ``DIR/images/`` of one or more dataset folders; holds out the
last ``val_frac`` of the images of the *last* folder for periodic validation (InstmIoU on the
held-out set), so adding folders in front keeps the hold-out. Augmentation: colour jitter,
blur, noise, flips (:mod:`cablesort.perception.augment`). Every ``ckpt_every`` steps,
``RUN/last.pt`` (weights, optimiser, step, config, dataset seed range) is written atomically;
``RUN/best.pt`` keeps the best validation InstmIoU. A rerun with the same RUN resumes from
``last.pt``, only with the settings it was trained with (:func:`check_resume`).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from cablesort.dataset.reader import DataDirs, split_holdout
from cablesort.errors import SpecError
from cablesort.io import read_rgb
from cablesort.perception.batches import step_batches
from cablesort.perception.checkpoint import read_checkpoint, save_checkpoint
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import aggregate, score_image

__all__ = [
    "TrainCfg",
    "TrainAdapter",
    "torch_device",
    "draw_probs",
    "evaluate",
    "init_weights",
    "trainable",
    "train_model",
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
        zoom: fastseg: half of the images are enlarged by a factor drawn in [1, zoom] before
            cropping (cables up to ``zoom`` times wider than the renderer's 5-11 px; a
            closer camera or a photo of thick cables). 1: off.
        grey: fastseg, with ``photo_aug``: the probability of a monochrome image.
        defocus: fastseg: the probability of a defocus blur, σ 0.5–2 px, labels unchanged
            (a camera's edge halo; :func:`cablesort.perception.augment.augment`). 0: off.
        workers: Processes that read and augment the next batches while the network steps
            (:mod:`cablesort.perception.batches`; 0: each batch here, before its step). Every
            step's batch is the same whatever this is.
        train_only: Weight-name prefixes (e.g. ``("fg_head",)``): only the weights under them
            train, every other weight stays as ``--init`` gave it (a new head on a trained
            network: the rest of its outputs stay exactly the same). Empty: every weight
            trains.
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
    zoom: float = 1.0
    grey: float = 0.1
    defocus: float = 0.0
    workers: int = 0
    train_only: tuple[str, ...] = ()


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


def evaluate(seg: Any, items: list) -> float:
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

    def batch(self, items: list, rng: np.random.Generator, cfg: TrainCfg) -> Any:
        """A batch of (path, anns, id) items, read and augmented: CPU tensors (it may run in a
        worker process). An adapter without it has ``loss(items, rng, cfg)`` instead, and
        trains without workers."""
        ...

    def loss_of(self, batch: Any) -> tuple[torch.Tensor, dict[str, float]]:
        """Loss of a batch (moved to the network's device), and its parts for the log."""
        ...

    def segmenter(self) -> Any:
        """An eval-mode segmenter around the current weights."""
        ...

    def checkpoint(self, meta: dict[str, Any]) -> dict[str, Any]:
        """A checkpoint dict its ``from_checkpoint`` loads."""
        ...


RESUME_KEYS = (
    "batch", "crop", "seed", "val_frac", "data_weights", "photo_aug", "zoom", "grey", "defocus",
    "train_only",
)  # fmt: skip
"""The :class:`TrainCfg` fields a resumed run must share with the run it continues: they choose
its batches and what is trained (``steps``, ``lr`` and the machine's settings may change)."""


def run_settings(adapter: Any, cfg: TrainCfg, meta: dict[str, Any]) -> dict[str, Any]:
    """What a run's steps depend on, beyond its weights: the :data:`RESUME_KEYS` of ``cfg``,
    the images (seed range and counts of ``meta``) and the adapter's own loss and input settings
    (its ``run_settings()``, when it has one: fastseg's foreground loss, contact weight, mono
    input), as written into ``RUN/last.pt``."""
    out: dict[str, Any] = {k: getattr(cfg, k) for k in RESUME_KEYS}
    out |= {k: meta[k] for k in ("seed_range", "n_train", "n_val")}
    if hasattr(adapter, "run_settings"):
        out |= adapter.run_settings()
    return out


def check_resume(last: Path, saved: dict[str, Any] | None, now: dict[str, Any]) -> None:
    """Refuse to resume ``last`` with settings other than those it was trained with.

    Args:
        last: The run's ``last.pt`` (for the message).
        saved: Its :func:`run_settings` (None for a run written before 0.24.0: not checked).
        now: This run's.

    Raises:
        SpecError: one line naming every setting that differs.
    """
    if saved is None:
        return

    def same(a: Any, b: Any) -> bool:  # a tuple saved, a list given (or the reverse) agree
        if isinstance(a, list | tuple) and isinstance(b, list | tuple):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        return a == b

    diff = [
        f"{k} {saved[k]!r} (now {now[k]!r})"
        for k in saved
        if k in now and not same(saved[k], now[k])
    ]
    if diff:
        raise SpecError(
            "--out",
            f"cannot resume {last}: it was trained with {', '.join(diff)}; give the same "
            "settings to resume it, or a new --out",
        )


def _batch_fns(adapter: Any, cfg: TrainCfg) -> tuple[Any, Any]:
    """``(make batch, loss of a batch)`` of an adapter: its ``batch`` and ``loss_of``, or, for
    one with only ``loss(items, rng, cfg)``, the items and generator as the batch.

    Raises:
        SpecError: ``workers`` asked of an adapter that cannot make batches apart.
    """
    if hasattr(adapter, "batch") and hasattr(adapter, "loss_of"):
        return partial(adapter.batch, cfg=cfg), adapter.loss_of
    if cfg.workers:
        raise SpecError("--workers", f"{type(adapter).__name__} makes no batches apart (loss only)")
    return (lambda items, rng: (items, rng)), (lambda b: adapter.loss(b[0], b[1], cfg))


def init_weights(net: torch.nn.Module, path: str | Path) -> list[str]:
    """Start ``net`` from a checkpoint's weights (a model checkpoint or a run's ``last.pt``).

    Layers the checkpoint lacks (e.g. a context level added since) keep their fresh
    initialisation; they are returned. Weights under the prefixes that ``net.replaced`` names
    (a network built with another head than the checkpoint's) are left out on purpose.

    Raises:
        SpecError: missing/unreadable file, or weights this network has no place for.
    """
    replaced = tuple(getattr(net, "replaced", ()))

    def load(ck: dict[str, Any]) -> Any:
        kept = {k: v for k, v in ck["model"].items() if not k.startswith(replaced)}
        return net.load_state_dict(kept, False)

    missing, unexpected = read_checkpoint(path, "--init", "cannot start from", load)
    if unexpected:
        raise SpecError("--init", f"{path} has weights this network lacks: {unexpected[:3]}")
    return list(missing)


def trainable(net: torch.nn.Module, prefixes: tuple[str, ...]) -> list[torch.nn.Parameter]:
    """The parameters that train: all of them without ``prefixes``, else only those whose names
    start with one (the others get ``requires_grad = False``).

    Raises:
        SpecError: a prefix that names no weight of this network.
    """
    if not prefixes:
        return list(net.parameters())
    named = list(net.named_parameters())
    for p in prefixes:
        if not any(n.startswith(p) for n, _ in named):
            tops = sorted({n.split(".")[0] for n, _ in named})
            raise SpecError("--train-only", f"{p!r} names no weight (layers: {', '.join(tops)})")
    out = []
    for n, w in named:
        w.requires_grad_(n.startswith(prefixes))
        if w.requires_grad:
            out.append(w)
    return out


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
    params = trainable(net, cfg.train_only)
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=1e-4)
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
    if cfg.zoom > 1:
        meta["zoom"] = cfg.zoom
    if cfg.photo_aug and cfg.grey != 0.1:
        meta["grey"] = cfg.grey
    if cfg.defocus > 0:
        meta["defocus"] = cfg.defocus
    if cfg.train_only:
        meta["train_only"] = list(cfg.train_only)
    settings = run_settings(adapter, cfg, meta)
    last = run / "last.pt"
    if init is not None and not last.is_file():
        fresh = init_weights(net, init)
        meta["init"] = {
            "from": str(init),
            "fresh": sorted({k.rsplit(".", 1)[0] for k in fresh}),
        }
    if last.is_file():
        resume_settings = None

        def resume(ck: dict[str, Any]) -> tuple[int, float]:
            nonlocal resume_settings
            resume_settings = ck.get("settings")
            net.load_state_dict(ck["model"])
            opt.load_state_dict(ck["opt"])
            return ck["step"], ck.get("best", -1.0)

        step, best = read_checkpoint(last, "--out", "cannot resume from", resume)
        check_resume(last, resume_settings, settings)
    make, loss_of = _batch_fns(adapter, cfg)
    batches = step_batches(
        make, train_items, probs, cfg.batch, cfg.seed, step, cfg.steps, cfg.workers
    )
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.steps, last_epoch=step - 1 if step else -1
    )
    from tqdm import tqdm

    bar = tqdm(total=cfg.steps, initial=step, desc="train", disable=not progress)
    log: dict[str, Any] = {}
    t0 = time.time()
    while step < cfg.steps:
        net.train()
        loss, parts = loss_of(next(batches))
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 10.0)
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
                    "settings": settings,
                },
            )
        with open(run / "log.jsonl", "a") as f:
            f.write(json.dumps(log) + "\n")
    bar.close()
    return log
