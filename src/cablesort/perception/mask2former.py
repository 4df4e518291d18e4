"""``mask2former``: the paper's segmenter, HF transformers' Mask2Former built from a config.

No hub download: the backbone is a small ResNet (``transformers.ResNetConfig``, basic blocks)
with random initial weights, the pixel decoder and transformer decoder are shrunk to fit a CPU,
and the model has a single ``cable`` class and few queries (a scene holds at most 5 cables).
Masks come out at a quarter of the input resolution and are upsampled to the image; pixels
claimed by several kept queries go to the highest-scoring one (cable masks never overlap).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from cablesort.errors import SpecError
from cablesort.io import read_rgb
from cablesort.models import shipped_checkpoint
from cablesort.perception.fastseg import net_size, to_tensor
from cablesort.perception.instance import Instance
from cablesort.perception.segmenter import (
    PostFilterCfg,
    checkpoint_or_default,
    postfilter,
    register,
)

__all__ = [
    "Mask2FormerCfg",
    "cfg_from_dict",
    "build_model",
    "Mask2Former",
    "Mask2FormerAdapter",
    "DEFAULT_CHECKPOINT",
]

DEFAULT_CHECKPOINT = shipped_checkpoint("mask2former")


@dataclass(frozen=True)
class Mask2FormerCfg:
    """Architecture and inference settings.

    Attributes:
        width: Network input width, px (height by the image aspect, multiple of 32).
        embedding_size: ResNet stem channels.
        hidden_sizes: ResNet stage channels.
        depths: ResNet blocks per stage.
        hidden_dim: Transformer decoder width (also pixel-decoder feature size).
        encoder_layers: Deformable pixel-decoder layers.
        decoder_layers: Masked-attention decoder layers.
        num_queries: Object queries.
        train_num_points: Sampled points per mask in the matching/mask loss.
        score_threshold: Keep queries whose class x mask-quality score is at least this.
        post: Shared post-filters.
    """

    width: int = 512
    embedding_size: int = 32
    hidden_sizes: tuple[int, ...] = (32, 64, 128, 256)
    depths: tuple[int, ...] = (1, 1, 1, 1)
    hidden_dim: int = 128
    encoder_layers: int = 2
    decoder_layers: int = 3
    num_queries: int = 12
    train_num_points: int = 4096
    score_threshold: float = 0.5
    post: PostFilterCfg = field(default_factory=lambda: PostFilterCfg(min_score=0.5, min_area=60))


def build_model(cfg: Mask2FormerCfg) -> torch.nn.Module:
    """A randomly initialised ``Mask2FormerForUniversalSegmentation`` of ``cfg``."""
    import transformers
    from transformers import Mask2FormerConfig, Mask2FormerForUniversalSegmentation, ResNetConfig

    transformers.logging.set_verbosity_error()  # "resnet is not a supported backbone": it is
    backbone = ResNetConfig(
        embedding_size=cfg.embedding_size,
        hidden_sizes=list(cfg.hidden_sizes),
        depths=list(cfg.depths),
        layer_type="basic",
        out_features=["stage1", "stage2", "stage3", "stage4"],
    )
    mc = Mask2FormerConfig(
        backbone_config=backbone,
        num_labels=1,
        id2label={0: "cable"},
        label2id={"cable": 0},
        feature_size=cfg.hidden_dim,
        mask_feature_size=cfg.hidden_dim,
        hidden_dim=cfg.hidden_dim,
        encoder_feedforward_dim=2 * cfg.hidden_dim,
        encoder_layers=cfg.encoder_layers,
        decoder_layers=cfg.decoder_layers,
        num_attention_heads=4,
        dim_feedforward=4 * cfg.hidden_dim,
        num_queries=cfg.num_queries,
        train_num_points=cfg.train_num_points,
    )
    return Mask2FormerForUniversalSegmentation(mc)


def cfg_from_dict(d: dict[str, Any]) -> Mask2FormerCfg:
    """A :class:`Mask2FormerCfg` from its ``asdict`` form (a checkpoint's ``cfg``).

    Raises:
        TypeError: keys that are not Mask2FormerCfg fields (another model's config).
    """
    return Mask2FormerCfg(
        **{
            **d,
            "hidden_sizes": tuple(d["hidden_sizes"]),
            "depths": tuple(d["depths"]),
            "post": PostFilterCfg(**d["post"]),
        }
    )


class Mask2Former:
    """Mask2Former behind the :class:`~cablesort.perception.Segmenter` protocol."""

    name = "mask2former"

    def __init__(
        self, net: torch.nn.Module, cfg: Mask2FormerCfg, meta: dict[str, Any] | None = None
    ) -> None:
        self.net = net.eval()
        self.cfg = cfg
        self.meta = meta or {}

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> Mask2Former:
        """Load a checkpoint written by ``cablesort train --model mask2former``.

        Raises:
            SpecError: missing or unreadable checkpoint.
        """
        from cablesort.perception.checkpoint import load_checkpoint

        def build(d: dict[str, Any]) -> tuple[Mask2FormerCfg, torch.nn.Module]:
            cfg = cfg_from_dict(d)
            return cfg, build_model(cfg)

        cfg, net, meta = load_checkpoint(path, build)
        return cls(net, cfg, meta)

    def state(self, meta: dict[str, Any]) -> dict[str, Any]:
        """Checkpoint dict (weights, config, metadata)."""
        return {"model": self.net.state_dict(), "cfg": asdict(self.cfg), "meta": meta}

    @torch.no_grad()
    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image of any size."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise SpecError("image", f"expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        h, w = rgb.shape[:2]
        dev = next(self.net.parameters()).device
        out = self.net(pixel_values=to_tensor(rgb, net_size(h, w, self.cfg.width)).to(dev))
        cls_p = out.class_queries_logits[0].softmax(-1)[:, 0].cpu()  # (Q,) P(cable)
        logits = out.masks_queries_logits[0].cpu()  # (Q, h/4, w/4)
        prob = F.interpolate(logits[None], size=(h, w), mode="bilinear", align_corners=False)[0]
        prob = prob.sigmoid()
        on = prob > 0.5
        quality = (prob * on).sum((1, 2)) / on.sum((1, 2)).clamp(min=1)
        score = (cls_p * quality).numpy()
        keep = np.flatnonzero(score >= self.cfg.score_threshold)
        if not len(keep):
            return []
        p = prob[keep].numpy()
        owner = (p * score[keep, None, None]).argmax(axis=0)
        fg = p.max(axis=0) > 0.5
        insts = [
            Instance(fg & (owner == j), float(score[k]))
            for j, k in enumerate(keep)
            if (fg & (owner == j)).any()
        ]
        return postfilter(insts, self.cfg.post)


class Mask2FormerAdapter:
    """Mask2Former in the training loop (HF's own Hungarian-matched mask/dice/class loss)."""

    default_lr = 3e-4

    def __init__(self, mcfg: Mask2FormerCfg | None = None) -> None:
        self.cfg = mcfg or Mask2FormerCfg()
        self.net = build_model(self.cfg)

    def batch(self, items, rng, cfg):
        from cablesort.perception.augment import augment, coco_labels

        xs, masks, classes = [], [], []
        for path, anns, _ in items:
            rgb = read_rgb(path)
            lab = coco_labels(anns, rgb.shape[:2])
            rgb, lab = augment(rgb, lab, rng)
            size = net_size(*rgb.shape[:2], self.cfg.width)
            lab = cv2.resize(lab, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)
            xs.append(to_tensor(rgb, size)[0])
            ids = [i for i in np.unique(lab) if i > 0]
            m = np.stack([lab == i for i in ids]) if ids else np.zeros((0, *lab.shape), bool)
            masks.append(torch.from_numpy(m.astype(np.float32)))
            classes.append(torch.zeros(len(ids), dtype=torch.long))
        return torch.stack(xs), masks, classes

    def loss_of(self, batch):
        dev = next(self.net.parameters()).device
        x, masks, classes = batch
        out = self.net(
            pixel_values=x.to(dev),
            mask_labels=[m.to(dev) for m in masks],
            class_labels=[c.to(dev) for c in classes],
        )
        return out.loss, {}

    def segmenter(self):
        return Mask2Former(self.net, self.cfg)

    def checkpoint(self, meta):
        return Mask2Former(self.net, self.cfg).state(meta)


@register("mask2former")
def _factory(checkpoint: Path | None) -> Mask2Former:
    import importlib.util

    if importlib.util.find_spec("transformers") is None:
        raise SpecError("--model", "mask2former needs transformers: pip install -e '.[seg]'")
    path = checkpoint_or_default(
        "mask2former", checkpoint, DEFAULT_CHECKPOINT, "pip install -e '.[seg]'"
    )
    return Mask2Former.from_checkpoint(path)
