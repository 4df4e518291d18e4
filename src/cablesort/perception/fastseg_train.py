"""fastseg's part of training: batches, its losses (soft Dice or Lovász hinge + the
discriminative embedding loss) and its adapter for
:func:`cablesort.perception.train.train_model`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from cablesort.dataset.reader import DataDirs, Item
from cablesort.errors import SpecError
from cablesort.io import read_rgb
from cablesort.perception.augment import augment, coco_labels
from cablesort.perception.fastseg import (
    FastSeg,
    FastSegCfg,
    FastSegNet,
    discriminative_loss,
    net_size,
    to_tensor,
)
from cablesort.perception.mono import to_mono
from cablesort.perception.train import TrainCfg, train_model

__all__ = [
    "FG_LOSSES",
    "fastseg_batch",
    "lovasz_hinge",
    "fastseg_loss",
    "contact_loss",
    "FastSegAdapter",
    "train_fastseg",
]


def fastseg_batch(
    items: list[Item],
    cfg: FastSegCfg,
    rng: np.random.Generator,
    crop: int = 0,
    photo: bool = False,
    zoom: float = 1.0,
    grey: float = 0.1,
    defocus: float = 0.0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Images (B, 3, h, w), full-resolution labels (B, h, w), half-resolution labels.

    With ``zoom`` > 1 half of the images are enlarged by a factor drawn in [1, zoom] (after
    the resize to the network's width, before the crop)."""
    xs, ys, hs = [], [], []
    for path, anns, _ in items:
        rgb = read_rgb(path)
        lab = coco_labels(anns, rgb.shape[:2])
        rgb, lab = augment(rgb, lab, rng, photo, grey, defocus)
        if cfg.mono:
            rgb = to_mono(rgb)
        size = net_size(*rgb.shape[:2], cfg.width)
        if size != rgb.shape[:2]:
            rgb = cv2.resize(rgb, (size[1], size[0]), interpolation=cv2.INTER_AREA)
            lab = cv2.resize(lab, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)
        if zoom > 1 and rng.uniform() < 0.5:
            z = float(rng.uniform(1.0, zoom))
            zs = (int(size[1] * z), int(size[0] * z))
            rgb = cv2.resize(rgb, zs, interpolation=cv2.INTER_LINEAR)
            lab = cv2.resize(lab, zs, interpolation=cv2.INTER_NEAREST)
            size = (zs[1], zs[0])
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

CONTACT_PX = 4
"""Contact zone of :func:`contact_loss`: pixels within this many half-resolution pixels (about
8 image pixels, one or two cable widths) of another cable's pixels."""


def contact_loss(
    emb: torch.Tensor, labels: torch.Tensor, delta_v: float, delta_d: float, px: int = CONTACT_PX
) -> torch.Tensor:
    """Embedding loss of one image on the pixels where two cables touch or cross.

    The discriminative loss averages over each cable's pixels, so the few pixels at a crossing,
    where the greedy grouping cuts or joins cables, weigh little in it. Here every pixel of
    cable j within ``px`` pixels of cable i counts once per such pair (i, j): it is pulled to
    j's mean (the same hinge as the discriminative pull) and pushed from i's mean to
    ``2 delta_d - delta_v``, the distance it has once the discriminative loss is met (means
    ``2 delta_d`` apart, pixels within ``delta_v`` of their own), so the two terms agree.

    Args:
        emb: (D, H, W) embeddings.
        labels: (H, W) int instance ids, 0 = background.
        px: half-width of the contact zone, pixels of ``labels``.

    Returns:
        The mean over contact (pixel, other cable) pairs; 0 where no two cables touch.
    """
    ids = [int(i) for i in torch.unique(labels) if i > 0]
    if len(ids) < 2:
        return emb.sum() * 0.0
    own = torch.stack([labels == i for i in ids])  # (K, H, W) bool
    near = F.max_pool2d(own.float()[None], 2 * px + 1, stride=1, padding=px)[0] > 0
    # the means are targets here (the discriminative loss moves them): the gradient falls on
    # the contact pixels alone
    means = torch.stack([emb[:, m].mean(dim=1) for m in own]).detach()  # (K, D)
    pull, push, n = emb.new_zeros(()), emb.new_zeros(()), 0
    for j in range(len(ids)):
        for i in range(len(ids)):
            if i == j:
                continue
            zone = own[j] & near[i]
            if not zone.any():
                continue
            e = emb[:, zone]  # (D, n)
            pull = pull + (F.relu((e - means[j][:, None]).norm(dim=0) - delta_v) ** 2).sum()
            d_other = (e - means[i][:, None]).norm(dim=0)
            push = push + (F.relu(2 * delta_d - delta_v - d_other) ** 2).sum()
            n += e.shape[1]
    if n == 0:
        return emb.sum() * 0.0
    return (pull + push) / n


def fastseg_loss(
    fg_logit: torch.Tensor,
    emb: torch.Tensor,
    y: torch.Tensor,
    y_half: torch.Tensor,
    cfg: FastSegCfg,
    fg_loss: str = "dice",
    contact: float = 0.0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, foreground, embedding) losses of a batch.

    Foreground: binary cross-entropy + soft Dice (``fg_loss="dice"``; Dice keeps thin cables
    from being traded for background) or + Lovász hinge (``"lovasz"``; for fine-tuning towards
    IoU) at full resolution. Embedding: the discriminative loss at half resolution, plus
    ``contact`` times :func:`contact_loss` (0: off, the shipped models' training).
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
    if contact > 0:
        disc = disc + contact * sum(
            contact_loss(emb[b], y_half[b], cfg.delta_v, cfg.delta_d) for b in range(len(y))
        ) / len(y)
    return fl + disc, fl, disc


class FastSegAdapter:
    """fastseg in the training loop."""

    default_lr = 2e-3

    def __init__(
        self, mcfg: FastSegCfg | None = None, fg_loss: str = "dice", contact: float = 0.0
    ) -> None:
        if fg_loss not in FG_LOSSES:
            raise SpecError("--fg-loss", f"one of {', '.join(FG_LOSSES)}, got {fg_loss!r}")
        if not contact >= 0.0:
            raise SpecError("--contact-weight", f"0 or more, got {contact}")
        self.cfg = mcfg or FastSegCfg()
        self.net = FastSegNet(self.cfg)
        self.fg_loss = fg_loss
        self.contact = float(contact)

    def batch(self, items, rng, cfg):
        return fastseg_batch(
            items, self.cfg, rng, cfg.crop, cfg.photo_aug, cfg.zoom, cfg.grey, cfg.defocus
        )

    def loss_of(self, batch):
        dev = next(self.net.parameters()).device
        x, y, y_half = (t.to(dev) for t in batch)
        fg_logit, emb = self.net(x)
        loss, fl, disc = fastseg_loss(
            fg_logit, emb, y, y_half, self.cfg, self.fg_loss, self.contact
        )
        return loss, {"fg": float(fl.item()), "disc": float(disc.item())}

    def segmenter(self):
        return FastSeg(self.net, self.cfg)

    def run_settings(self) -> dict[str, Any]:
        """The loss and input settings a resumed run must keep (``train.check_resume``)."""
        return {"fg_loss": self.fg_loss, "contact_weight": self.contact, "mono": self.cfg.mono}

    def checkpoint(self, meta):
        extra = {"contact_weight": self.contact} if self.contact else {}
        return FastSeg(self.net, self.cfg).state({**meta, "fg_loss": self.fg_loss, **extra})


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
