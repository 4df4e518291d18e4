"""``fastseg``: a small CPU-first instance segmenter of our own design.

A U-Net-style encoder–decoder (well-kept torch layers only) runs at half the input resolution and
predicts a 6-D instance embedding per pixel; a light full-resolution branch joins the decoder's
last features to predict the cable/background logit at the input resolution (cables are only
5–11 px wide at 640×480, and a half-resolution mask upsampled fattened them by 1–2 px a side).
Training pulls each cable's embeddings to their mean and pushes the means of different cables
apart (the discriminative loss of De Brabandere et al., 2017); inference thresholds the
foreground, groups embeddings around greedily chosen seeds (so the number of instances is not
fixed), assigns every foreground pixel to its nearest group centre and merges fragments.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from cablesort import pixels
from cablesort.errors import SpecError
from cablesort.models import shipped_checkpoint
from cablesort.perception.fastops import cat_conv, upsample_bilinear
from cablesort.perception.instance import Instance
from cablesort.perception.mono import is_mono, to_mono
from cablesort.perception.segmenter import (
    PostFilterCfg,
    checkpoint_or_default,
    min_area_px,
    postfilter,
    register,
)

__all__ = [
    "FastSegCfg",
    "cfg_from_dict",
    "FastSegNet",
    "FastSeg",
    "discriminative_loss",
    "instances_from_outputs",
    "split_by_embedding",
    "with_embeddings",
    "DEFAULT_CHECKPOINT",
    "DEFAULT_MONO_CHECKPOINT",
]

DEFAULT_CHECKPOINT = shipped_checkpoint("fastseg")
DEFAULT_MONO_CHECKPOINT = shipped_checkpoint("fastseg-mono")


@dataclass(frozen=True)
class FastSegCfg:
    """Architecture and inference settings.

    Attributes:
        width: Network input width, px (height follows the image aspect, multiple of 32); the
            embedding is predicted at half of it, the foreground at all of it.
        channels: Encoder channels per level (the first level runs at half resolution).
        deep_channels: Channels of extra, coarser context levels below the last one (each
            halves the resolution again). Each joins the level above through a residual whose
            last convolution starts at zero, so a checkpoint without them loads and starts
            unchanged (``FastSegNet.load_state_dict(..., strict=False)``).
        refine: Residual blocks on the decoder's half-resolution output (before the embedding
            and the foreground branch), each starting at zero like the context levels.
        full_channels: Channels of the full-resolution foreground branch (``fg_head``
            "full").
        fg_head: How the full-resolution foreground is predicted. ``"full"``: a branch at full
            resolution (a 3 → ``full_channels`` convolution of the image, joined with the
            upsampled decoder output by one more convolution). ``"s2d"``: a head at half
            resolution on the decoder output and the image's 2 × 2 space-to-depth (its 12
            channels hold every full-resolution pixel), whose last convolution gives each 2 × 2
            block's four logits (pixel shuffle): no full-resolution feature map at all.
        head_channels: Channels of the ``"s2d"`` head's 3 × 3 convolutions.
        head_layers: 3 × 3 convolutions (each with GroupNorm and ReLU) of the ``"s2d"`` head
            before its 1 × 1 output convolution.
        embed_dim: Instance embedding size.
        delta_v: Pull margin of the embedding loss (and the grouping radius at inference).
        delta_d: Push margin between instance means.
        fg_threshold: Foreground probability threshold.
        min_pixels: Smallest group (at embedding resolution) kept as an instance.
        merge_dist: Group centres closer than this (embedding units) are one instance.
        min_piece: Connected pieces smaller than this (px of an image ``width`` wide; scaled
            by area for other sizes, as is ``post.min_area``) join a neighbour.
        core_threshold: Foreground probability above which a pixel's embedding is trusted
            (0: all foreground pixels are assigned by embedding).
        group_radius: Embedding radius of one greedy group (0: from the loss margins, 1.5).
        max_half_width: Instances thicker than this (90th percentile of the distance to their
            boundary, px at ``width``; 0 = no limit) are not cables (blobs, dark corners).
        split_rejoin: With ``post.split_junctions``: parts of a split mask whose mean
            embeddings lie closer than this rejoin (one cable whose loop an occluder broke
            looks like two crossing cables; 0 = parts never rejoin).
        small_join: Groups too small for an instance (under ``post.min_area``): each of their
            connected pieces that touches two or more kept instances joins the one it borders
            most (the patch where two cables cross often gets an embedding of its own),
            instead of leaving a hole in the foreground there (after the junction split).
        geo_merge: Last, merge fragments of one cable by geometry: slivers along a cable's
            edge join it, and instances on one straight-through chain of the foreground's
            skeleton whose colours agree merge (:func:`cablesort.perception.segmenter.
            merge_fragments`; what ``fastseg+geo`` adds to a checkpoint without it).
        embed_split: Last, an instance whose inner pixels' embeddings form two groups at
            least this far apart (2-means centres, embedding units), each of which looks like a
            cable, is cut in two (:func:`split_by_embedding`: two same-coloured cables the
            grouping radius took as one). 0: off, and ``+geo`` turns it on
            (``ContinuationCfg.embed_split``); negative: off, also under ``+geo``.
        mono: The network sees the image's luma only (a model for monochrome cameras): every
            input, in training and at inference, is turned to grey (:func:`to_mono`) before
            it; the post-steps still see the image as given.
    """

    width: int = 640
    channels: tuple[int, ...] = (16, 32, 64, 96)
    deep_channels: tuple[int, ...] = ()
    refine: int = 0
    full_channels: int = 8
    fg_head: str = "full"
    head_channels: int = 16
    head_layers: int = 1
    embed_dim: int = 6
    delta_v: float = 0.5
    delta_d: float = 2.0
    fg_threshold: float = 0.5
    min_pixels: int = 15
    merge_dist: float = 1.5
    min_piece: int = 40
    core_threshold: float = 0.0
    group_radius: float = 0.0
    max_half_width: float = 0.0
    split_rejoin: float = 0.0
    small_join: bool = True
    geo_merge: bool = False
    embed_split: float = 0.0
    mono: bool = False
    post: PostFilterCfg = field(default_factory=lambda: PostFilterCfg(min_score=0.5, min_area=60))


def cfg_from_dict(d: dict[str, Any]) -> FastSegCfg:
    """A :class:`FastSegCfg` from its ``asdict`` form (a checkpoint's ``cfg``).

    Raises:
        TypeError: keys that are not FastSegCfg fields (another model's config).
    """
    return FastSegCfg(
        **{
            **d,
            "channels": tuple(d["channels"]),
            "deep_channels": tuple(d.get("deep_channels", ())),
            "post": PostFilterCfg(**d["post"]),
        }
    )


FG_HEADS = ("full", "s2d")


def _block(cin: int, cout: int) -> nn.Sequential:
    # GroupNorm, not BatchNorm: with batches of 4 correlated, augmented images BatchNorm's running
    # statistics did not match (eval-mode foreground IoU 0.27 vs 0.54 in train mode at step 1150)
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.GroupNorm(4, cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.GroupNorm(4, cout),
        nn.ReLU(inplace=True),
    )


def _residual(cin: int, cout: int) -> nn.Sequential:
    """A residual branch whose output starts at zero (its last convolution is zero)."""
    last = nn.Conv2d(cout, cout, 3, padding=1)
    nn.init.zeros_(last.weight)
    nn.init.zeros_(last.bias)
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.GroupNorm(4, cout),
        nn.ReLU(inplace=True),
        last,
    )


class FastSegNet(nn.Module):
    """(B, 3, H, W) → foreground logits (B, H, W) and embeddings (B, D, H/2, W/2)."""

    def __init__(self, cfg: FastSegCfg) -> None:
        super().__init__()
        ch, fc = cfg.channels, cfg.full_channels
        self.enc = nn.ModuleList([_block(3 if i == 0 else ch[i - 1], c) for i, c in enumerate(ch)])
        self.up = nn.ModuleList([_block(ch[i + 1] + ch[i], ch[i]) for i in range(len(ch) - 1)])
        self.emb = nn.Conv2d(ch[0], cfg.embed_dim, 1)
        dch = (ch[-1], *cfg.deep_channels)
        self.deep = nn.ModuleList(
            [_block(dch[i], dch[i + 1]) for i in range(len(cfg.deep_channels))]
        )
        self.deep_up = nn.ModuleList(
            [_residual(dch[i + 1] + dch[i], dch[i]) for i in range(len(cfg.deep_channels))]
        )
        self.refine = nn.ModuleList([_residual(ch[0], ch[0]) for _ in range(cfg.refine)])
        if cfg.fg_head not in FG_HEADS:
            raise SpecError("fg_head", f"one of {', '.join(FG_HEADS)}, got {cfg.fg_head!r}")
        self.fg_head_kind = cfg.fg_head
        self.replaced: tuple[str, ...] = ()
        """Weight-name prefixes of the other foreground head: a checkpoint's weights that this
        network drops on purpose when it starts from one (``cablesort train --init``)."""
        if cfg.fg_head == "s2d":
            hc, layers = cfg.head_channels, []
            for i in range(max(1, cfg.head_layers)):
                layers += [
                    nn.Conv2d(ch[0] + 12 if i == 0 else hc, hc, 3, padding=1, bias=False),
                    nn.GroupNorm(4, hc),
                    nn.ReLU(inplace=True),
                ]
            self.fg_head = nn.Sequential(*layers, nn.Conv2d(hc, 4, 1))
            self.replaced = ("full.", "squeeze.", "fg.")
            return
        self.replaced = ("fg_head.",)
        self.full = nn.Sequential(
            nn.Conv2d(3, fc, 3, padding=1, bias=False), nn.GroupNorm(4, fc), nn.ReLU(inplace=True)
        )
        self.squeeze = nn.Conv2d(ch[0], fc, 1)  # before upsampling: full-res convs stay cheap
        self.fg = nn.Sequential(
            nn.Conv2d(2 * fc, fc, 3, padding=1, bias=False),
            nn.GroupNorm(4, fc),
            nn.ReLU(inplace=True),
            nn.Conv2d(fc, 1, 1),
        )

    def forward(self, img: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = F.avg_pool2d(img, 2)
        skips = []
        for i, blk in enumerate(self.enc):
            x = blk(x if i == 0 else F.max_pool2d(x, 2))
            skips.append(x)
        if len(self.deep):
            x = self._context(x)
        for i in reversed(range(len(self.up))):
            x = upsample_bilinear(x, skips[i].shape[-2:])
            x = cat_conv(self.up[i], x, skips[i])
        for blk in self.refine:
            x = x + blk(x)
        if self.fg_head_kind == "s2d":
            # (B, 12, H/2, W/2): channel 4c + 2i + j holds colour c of pixel (2y + i, 2x + j)
            logits4 = cat_conv(self.fg_head, x, F.pixel_unshuffle(img, 2))
            return F.pixel_shuffle(logits4, 2)[:, 0], self.emb(x)
        up = upsample_bilinear(self.squeeze(x), img.shape[-2:])
        fg = cat_conv(self.fg, up, self.full(img))[:, 0]
        return fg, self.emb(x)

    def _context(self, x: torch.Tensor) -> torch.Tensor:
        """The deepest encoder features (B, C, h, w) refined by the coarser context levels."""
        feats = [x]
        for blk in self.deep:
            feats.append(blk(F.max_pool2d(feats[-1], 2)))
        y = feats[-1]
        for i in reversed(range(len(self.deep))):
            up = upsample_bilinear(y, feats[i].shape[-2:])
            y = feats[i] + self.deep_up[i](torch.cat([up, feats[i]], dim=1))
        return y


def discriminative_loss(
    emb: torch.Tensor, labels: torch.Tensor, delta_v: float, delta_d: float
) -> torch.Tensor:
    """De Brabandere et al. discriminative loss of one image.

    Args:
        emb: (D, H, W) embeddings.
        labels: (H, W) int instance ids, 0 = background.
    """
    ids = [int(i) for i in torch.unique(labels) if i > 0]
    if not ids:
        return emb.sum() * 0.0
    means, pull = [], emb.new_zeros(())
    for i in ids:
        e = emb[:, labels == i]  # (D, n)
        mu = e.mean(dim=1)
        means.append(mu)
        pull = pull + (F.relu((e - mu[:, None]).norm(dim=0) - delta_v) ** 2).mean()
    pull = pull / len(ids)
    M = torch.stack(means)
    push = emb.new_zeros(())
    if len(ids) > 1:
        d = torch.cdist(M, M)
        off = ~torch.eye(len(ids), dtype=torch.bool, device=d.device)
        push = (F.relu(2 * delta_d - d[off]) ** 2).mean()
    reg = M.norm(dim=1).mean() * 1e-3
    return pull + push + reg


def net_size(h: int, w: int, width: int) -> tuple[int, int]:
    """Network input (height, width) for an image of (h, w): width px wide, multiples of 32."""
    nw = max(32, int(round(width / 32)) * 32)
    nh = max(32, int(round(h * nw / w / 32)) * 32)
    return nh, nw


def to_tensor(rgb: np.ndarray, size: tuple[int, int]) -> torch.Tensor:
    """(H, W, 3) uint8 → (1, 3, h, w) float, resized and normalised."""
    import cv2

    img = cv2.resize(rgb, (size[1], size[0]), interpolation=cv2.INTER_AREA)
    t = torch.from_numpy(img).permute(2, 0, 1).float().div(255.0)
    return ((t - 0.45) / 0.25)[None]


def group_embeddings(fg: np.ndarray, emb: np.ndarray, cfg: FastSegCfg) -> list[np.ndarray]:
    """Greedy grouping of foreground embeddings into instance masks (network resolution).

    Args:
        fg: (h, w) foreground probabilities.
        emb: (D, h, w) embeddings.

    Returns:
        (h, w) bool masks.
    """
    on = fg > cfg.fg_threshold
    idx = np.flatnonzero(on)
    if not len(idx):
        return []
    E = emb.reshape(emb.shape[0], -1)[:, idx].T  # (n, D)
    unassigned = np.ones(len(idx), bool)
    masks = []
    radius = cfg.group_radius or 1.5 * cfg.delta_v + 0.5 * (cfg.delta_d - cfg.delta_v)
    while np.count_nonzero(unassigned) >= cfg.min_pixels:
        cand = np.flatnonzero(unassigned)
        Ec = E[cand]  # gathered once per group
        seed = Ec[len(cand) // 2]
        for _ in range(3):  # refine the seed to the local mean
            near = np.linalg.norm(Ec - seed, axis=1) < radius
            if not near.any():
                break
            seed = Ec[near].mean(axis=0)
        members = cand[np.linalg.norm(Ec - seed, axis=1) < radius]
        if len(members) == 0:
            members = cand[:1]
        unassigned[members] = False
        if len(members) >= cfg.min_pixels:
            m = np.zeros(on.size, bool)
            m[idx[members]] = True
            masks.append(m.reshape(on.shape))
    return masks


class FastSeg:
    """The fast CPU segmenter behind the :class:`~cablesort.perception.Segmenter` protocol."""

    name = "fastseg"

    def __init__(
        self,
        net: FastSegNet,
        cfg: FastSegCfg,
        meta: dict[str, Any] | None = None,
        threads: int | None = None,
    ) -> None:
        from cablesort.perception.blas import limit_blas_threads
        from cablesort.perception.heap import keep_freed_heap

        keep_freed_heap()  # no page faults for each image's feature maps (~30 % of a forward)
        limit_blas_threads()  # +geo's SVDs leave no spinning BLAS workers beside the network
        self.net = net.eval()
        self.cfg = cfg
        self.meta = meta or {}
        self.mono_twin: FastSeg | None = None
        """Weights for monochrome images: :meth:`predict` hands every image that
        :func:`is_mono` calls grey to it (the shipped default pairs ``fastseg.pt`` with
        ``fastseg-mono.pt``; None: this network segments every image)."""
        if threads:
            torch.set_num_threads(threads)

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> FastSeg:
        """Load a checkpoint written by ``cablesort train --model fastseg``.

        Raises:
            SpecError: missing or unreadable checkpoint.
        """
        from cablesort.perception.checkpoint import load_checkpoint
        from cablesort.perception.groupnorm import stabilise_group_norms

        def build(d: dict[str, Any]) -> tuple[FastSegCfg, FastSegNet]:
            cfg = cfg_from_dict(d)
            return cfg, FastSegNet(cfg)

        cfg, net, meta = load_checkpoint(path, build)
        # channels-last runs the convolutions ~30 % faster on the CPU (104 -> 75 ms at 640x480);
        # its GroupNorm kernel is inexact on the full-resolution maps (perception.groupnorm)
        net = stabilise_group_norms(net)
        return cls(net.to(memory_format=torch.channels_last), cfg, meta)

    def state(self, meta: dict[str, Any]) -> dict[str, Any]:
        """Checkpoint dict (weights, config, metadata)."""
        return {"model": self.net.state_dict(), "cfg": asdict(self.cfg), "meta": meta}

    @torch.no_grad()
    def raw(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Network outputs of an (H, W, 3) uint8 image: foreground probability (H, W) and
        embeddings (D, h, w) at half the network resolution."""
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise SpecError("image", f"expected (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        import cv2

        h, w = rgb.shape[:2]
        w0 = self.net.enc[0][0].weight
        if self.cfg.mono:
            rgb = to_mono(rgb)
        x = to_tensor(rgb, net_size(h, w, self.cfg.width)).to(w0.device)
        if w0.is_contiguous(memory_format=torch.channels_last):
            x = x.contiguous(memory_format=torch.channels_last)
        logit, emb = self.net(x)
        emb = emb.contiguous().cpu()[0].numpy()
        if tuple(logit.shape[-2:]) == (h, w):  # the sigmoid on torch's threads
            return torch.sigmoid(logit[0]).contiguous().cpu().numpy(), emb
        fg = cv2.resize(logit[0].contiguous().cpu().numpy(), (w, h), interpolation=cv2.INTER_LINEAR)
        return 1 / (1 + np.exp(-fg)), emb

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image of any size (a monochrome one by
        :attr:`mono_twin` when there is one)."""
        mono = rgb.ndim == 3 and rgb.shape[2] == 3 and is_mono(rgb)  # read once per image
        if self.mono_twin is not None and mono:
            return self.mono_twin.predict(rgb)
        fg, emb = self.raw(rgb)  # refuses an image of the wrong shape or dtype
        inst = instances_from_outputs(fg, emb, self.cfg)
        if mono:  # what +geo's chain merge reads on a grey image (merge_fragments)
            inst = with_embeddings(inst, emb)
        if self.cfg.geo_merge:
            from cablesort.perception.segmenter import merge_fragments

            inst = merge_fragments(rgb, inst)
        return inst


def merge_centres(C: np.ndarray, n: np.ndarray, dist: float) -> np.ndarray:
    """Merge group centres closer than ``dist`` (single linkage), count-weighted.

    Args:
        C: (K, D) centres. n: (K,) pixel counts.

    Returns:
        (K', D) merged centres.
    """
    from scipy.cluster.hierarchy import fcluster, linkage

    if len(C) < 2:
        return C
    lab = fcluster(linkage(C, "single"), dist, criterion="distance")
    return np.stack([np.average(C[lab == k], axis=0, weights=n[lab == k]) for k in np.unique(lab)])


def instances_from_outputs(fg: np.ndarray, emb: np.ndarray, cfg: FastSegCfg) -> list[Instance]:
    """Instances from foreground probabilities (H, W) and embeddings (D, h, w).

    Groups are found at the embedding resolution among confident foreground pixels
    (``cfg.core_threshold``; edge pixels carry blurred, in-between embeddings), centres closer
    than ``cfg.merge_dist`` are merged, the full-resolution *core* pixels (confident and one
    pixel inside the mask) join their nearest centre in embedding space, every other foreground
    pixel takes the label of the nearest core pixel in the image, and connected pieces smaller
    than ``cfg.min_piece`` px join the instance they touch most (or are dropped). With
    ``core_threshold`` 0 every foreground pixel is assigned by its embedding.
    """
    import cv2
    from scipy.spatial.distance import cdist

    h, w = fg.shape
    fg_lo = cv2.resize(fg, (emb.shape[2], emb.shape[1]), interpolation=cv2.INTER_AREA)
    thr_lo = max(cfg.fg_threshold, cfg.core_threshold)
    groups = group_embeddings(fg_lo, emb, replace(cfg, fg_threshold=thr_lo))
    if not groups:
        return []
    C = np.stack([emb[:, m].mean(axis=1) for m in groups])
    C = merge_centres(C, np.array([np.count_nonzero(m) for m in groups], float), cfg.merge_dist)
    on = fg > cfg.fg_threshold
    core = on
    if cfg.core_threshold > 0:
        inner = cv2.erode(on.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        core = inner & (fg > cfg.core_threshold)
        if not core.any():
            core = on
    E = _sample_bilinear(emb, *pixels.nonzero(core), (h, w))  # (n, D)
    lab = np.zeros((h, w), np.int32)
    lab[core] = 1 + cdist(E, C, "sqeuclidean").argmin(axis=1)  # nearest centre
    rest = on & ~core
    if rest.any():  # label of the nearest core pixel (OpenCV's 5x5 L2 approximation)
        _, near = cv2.distanceTransformWithLabels(
            (~core).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
        )
        lut = np.zeros(int(near.max()) + 1, np.int32)  # each core pixel has its own index
        lut[near[core]] = lab[core]
        lab[rest] = lut[near[rest]]
    # pixel-count thresholds hold at `width` (the post-filter's at its `ref_width`); an image of
    # another size scales them by area
    lab = _absorb_small_pieces(lab, int(round(cfg.min_piece * (w / cfg.width) ** 2)))
    from cablesort.structure.centerline import half_thickness

    insts = []
    max_hw = cfg.max_half_width * w / cfg.width if cfg.max_half_width > 0 else np.inf
    for k in range(1, len(C) + 1):
        m = lab == k
        if m.any() and (max_hw == np.inf or half_thickness(m) <= max_hw):
            insts.append(Instance(m, float(fg[m].mean())))
    min_area = min_area_px(cfg.post, w)
    post = cfg.post
    if cfg.post.split_junctions:  # here, where the embeddings can veto a split
        insts = [i for inst in insts for i in _split(inst, fg, emb, cfg, min_area)]
        post = replace(cfg.post, split_junctions=False)
    if cfg.small_join:  # after the split: a patch joined first would change its junctions
        insts = _join_small_groups(insts, min_area)
    insts = postfilter(insts, post)
    if cfg.embed_split > 0:
        insts = split_by_embedding(emb, insts, cfg.embed_split)
    return insts


def with_embeddings(insts: list[Instance], emb: np.ndarray) -> list[Instance]:
    """``insts`` with :attr:`Instance.embedding` set: the mean of ``emb`` (D, h, w) over each
    mask taken down to the embedding's size (nearest pixel; the full mask where that leaves
    nothing)."""
    import cv2

    h, w = emb.shape[1:]
    out = []
    for inst in insts:
        half = cv2.resize(inst.mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
        on = half.astype(bool)
        if not on.any():
            r, c = pixels.nonzero(inst.mask)
            on = np.zeros((h, w), bool)
            on[
                np.minimum(r * h // inst.mask.shape[0], h - 1),
                np.minimum(c * w // inst.mask.shape[1], w - 1),
            ] = True
        out.append(replace(inst, embedding=emb[:, on].mean(axis=1)))
    return out


def split_by_embedding(emb: np.ndarray, insts: list[Instance], min_dist: float) -> list[Instance]:
    """``insts`` with each instance whose inner pixels' embeddings form two cable-like groups
    at least ``min_dist`` apart cut in two (the colour split's 2-means and cable tests,
    :func:`cablesort.structure.colour_split.split_in_two`, on the embedding instead of the
    colour); the parts keep the instance's score and label.

    One instance's pixels lie within the pull margin ``delta_v`` of their mean once the loss is
    met, so two of its sub-groups have centres under ``2 delta_v`` apart; two same-coloured
    cables the grouping radius took as one often lie further apart than that.

    Args:
        emb: (D, h, w) embeddings (half the image's resolution); read bilinearly upsampled to
            the masks' size, at the pixels the split needs (:func:`_sample_bilinear`).
        insts: Instances, (H, W) masks.
        min_dist: Least distance of the two centres, embedding units.
    """
    from cablesort.structure.colour_split import split_in_two

    if not insts:
        return insts
    shape = insts[0].mask.shape
    table = np.ascontiguousarray(emb.reshape(emb.shape[0], -1).T)

    def features(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return _sample_bilinear(emb, rows, cols, shape, table).astype(np.float32, copy=False)

    parts = split_in_two([i.mask for i in insts], features, min_dist)
    return [Instance(p, i.score, i.label) for i, ps in zip(insts, parts, strict=True) for p in ps]


def _join_small_groups(insts: list[Instance], min_area: int) -> list[Instance]:
    """Disjoint instances with the pieces of those under ``min_area`` px that lie where two
    larger ones meet given to the one they border most (:func:`_absorb_small_groups`); the
    others keep their score and label, the small ones are left for the post-filter."""
    area = np.array([np.count_nonzero(i.mask) for i in insts])
    if len(insts) < 3 or not (area < min_area).any() or (area >= min_area).sum() < 2:
        return insts
    lab = np.zeros(insts[0].mask.shape, np.int32)
    for k, inst in enumerate(insts, start=1):
        lab[inst.mask] = k
    new = _absorb_small_groups(lab, min_area)
    moved = new != lab
    changed = np.union1d(new[moved], lab[moved])  # labels that gained or gave pixels
    out = list(insts)
    for k in changed[changed > 0]:
        out[k - 1] = Instance(new == k, insts[k - 1].score, insts[k - 1].label)
    return out


def _split(
    inst: Instance, fg: np.ndarray, emb: np.ndarray, cfg: FastSegCfg, min_area: int
) -> list[Instance]:
    """An instance split at its skeleton junctions (parts under ``min_area`` px stay with a
    neighbour); parts whose mean embeddings (D,) lie within ``cfg.split_rejoin`` of each other
    (single linkage) are one cable again."""
    from scipy.cluster.hierarchy import fcluster, linkage

    from cablesort.structure.split import split_at_junctions

    parts = split_at_junctions(inst.mask, min_area=min_area)
    if len(parts) > 1 and cfg.split_rejoin > 0:
        mus = np.stack([_sample_bilinear(emb, *pixels.nonzero(p), p.shape).mean(0) for p in parts])
        lab = fcluster(linkage(mus, "single"), cfg.split_rejoin, criterion="distance")
        parts = [np.any([parts[i] for i in np.flatnonzero(lab == k)], axis=0) for k in set(lab)]
    if len(parts) == 1:
        return [inst]
    return [Instance(p, float(fg[p].mean()), inst.label) for p in parts]


def _sample_bilinear(
    emb: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    shape: tuple[int, int],
    table: np.ndarray | None = None,
) -> np.ndarray:
    """Embeddings (D, h, w) bilinearly upsampled to ``shape`` (H, W), read only at the given
    full-resolution pixels (pixel centres aligned, as ``cv2.resize``); returns (n, D). Reading
    a few thousand pixels is ~5 ms cheaper than upsampling all of them. ``table``: ``emb`` as
    a C-ordered (h * w, D) array, for many reads of one image (the same values, faster)."""
    D, h, w = emb.shape
    y = np.clip((rows + 0.5) * (h / shape[0]) - 0.5, 0, h - 1)
    x = np.clip((cols + 0.5) * (w / shape[1]) - 0.5, 0, w - 1)
    y0, x0 = np.minimum(y.astype(np.int64), h - 2), np.minimum(x.astype(np.int64), w - 2)
    fy, fx = (y - y0)[:, None].astype(np.float32), (x - x0)[:, None].astype(np.float32)
    e = emb.reshape(D, -1).T if table is None else table  # (h*w, D)
    i = y0 * w + x0
    top = e[i] * (1 - fx) + e[i + 1] * fx
    bot = e[i + w] * (1 - fx) + e[i + w + 1] * fx
    return top * (1 - fy) + bot * fy


def _absorb_small_groups(lab: np.ndarray, min_area: int) -> np.ndarray:
    """Labels with fewer than ``min_area`` px in all: each connected piece of them that
    borders two or more labels of at least ``min_area`` px (where cables meet: their crossing)
    takes the one it borders most; the rest keep their label (the post-filter drops them).

    Args:
        lab: (H, W) int labels, 0 = background.
        min_area: Smallest instance the post-filter keeps, px.
    """
    import cv2

    area = np.bincount(lab.ravel())
    small = (area < min_area) & (area > 0)
    small[0] = False
    if not small.any() or small[1:].all():
        return lab
    # 8-connected pieces (OpenCV's labelling: several times faster than with its statistics);
    # each piece reads only `lab`, so their order is free
    n, pieces = cv2.connectedComponents(small[lab].astype(np.uint8), connectivity=8)
    out = lab.copy()
    boxes = pixels.label_boxes(pieces, np.arange(1, n))
    for k in range(1, n):
        sl, piece, ring = _piece_ring(pieces, k, boxes[k])
        nb = lab[sl][ring]
        nb = nb[(nb > 0) & ~small[nb]]
        if len(np.unique(nb)) >= 2:  # where two cables meet: their crossing
            out[sl][piece] = np.bincount(nb).argmax()
    return out


def _piece_ring(
    pieces: np.ndarray, k: int, box: tuple[slice, slice]
) -> tuple[tuple[slice, slice], np.ndarray, np.ndarray]:
    """Piece ``k`` of a labelled (H, W) image, given its ``ndimage.find_objects`` box: the box
    grown by one pixel (slices), the piece's mask in it and the ring of pixels around it."""
    import cv2

    ys, xs = box
    H, W = pieces.shape
    sl = (
        slice(max(ys.start - 1, 0), min(ys.stop + 1, H)),
        slice(max(xs.start - 1, 0), min(xs.stop + 1, W)),
    )
    piece = pieces[sl] == k
    ring = cv2.dilate(piece.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~piece
    return sl, piece, ring


def _absorb_small_pieces(lab: np.ndarray, min_piece: int) -> np.ndarray:
    """Reassign connected pieces under ``min_piece`` px to the label they border most.

    Args:
        lab: (H, W) int labels, 0 = background.
        min_piece: Smallest piece kept as it is, px.
    """
    from skimage.measure import label as cc_label

    cc = cc_label(lab, background=0, connectivity=2)  # one pass: same-label 8-connected pieces
    area = np.bincount(cc.ravel())
    small = np.flatnonzero(area < min_piece)
    small = small[small > 0]
    if not len(small):
        return lab
    out = lab.copy()
    boxes = pixels.label_boxes(cc, small)
    for c in small:
        sl, piece, ring = _piece_ring(cc, c, boxes[c])
        own = lab[sl][piece][0]
        nb = out[sl][ring]
        nb = nb[(nb > 0) & (nb != own)]
        out[sl][piece] = np.bincount(nb).argmax() if len(nb) else 0
    return out


@register("fastseg")
def _factory(checkpoint: Path | None) -> FastSeg:
    """The checkpoint given, for every image; without one the shipped colour weights, with the
    shipped monochrome weights (when present) for grey images."""
    seg = FastSeg.from_checkpoint(checkpoint_or_default("fastseg", checkpoint, DEFAULT_CHECKPOINT))
    if checkpoint is None and DEFAULT_MONO_CHECKPOINT.is_file():
        seg.mono_twin = FastSeg.from_checkpoint(DEFAULT_MONO_CHECKPOINT)
    return seg


@register("fastseg-mono")
def _mono_factory(checkpoint: Path | None) -> FastSeg:
    """The shipped monochrome weights (or the checkpoint given) for every image, colour or
    not."""
    path = checkpoint_or_default("fastseg", checkpoint, DEFAULT_MONO_CHECKPOINT, "with --mono")
    return FastSeg.from_checkpoint(path)
