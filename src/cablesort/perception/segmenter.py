"""The ``Segmenter`` protocol, shared post-filters and the model registry."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from cablesort.errors import SpecError
from cablesort.perception.instance import Instance

__all__ = [
    "Segmenter",
    "PostFilterCfg",
    "postfilter",
    "min_area_px",
    "split_instances",
    "JunctionSplit",
    "GeometricMerge",
    "ChainSplit",
    "EdgeSnap",
    "split_many_ended",
    "register",
    "get_segmenter",
    "registered",
    "checkpoint_or_default",
]


@runtime_checkable
class Segmenter(Protocol):
    """Anything that turns an RGB image into cable instances."""

    name: str

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image of any size."""
        ...


@dataclass(frozen=True)
class PostFilterCfg:
    """Shared post-filters (paper §II-B).

    Attributes:
        min_score: Drop instances below this confidence.
        min_area: Drop masks smaller than this many pixels of an image ``ref_width`` wide.
        dup_iou: Of two masks overlapping more than this IoU, keep the higher-scoring one.
        split_junctions: First split every mask that holds several cables crossing (two or
            more straight-through chains at its skeleton's junctions,
            :func:`cablesort.structure.split.split_at_junctions`); the parts keep the score.
        ref_width: Image width, px, at which ``min_area`` holds; masks of another width scale
            it by area, (W / ref_width)², so a 4000-px photo drops the same fragments as the
            640-px images the models were tuned on (0: ``min_area`` is absolute).
    """

    min_score: float = 0.5
    min_area: int = 60
    dup_iou: float = 0.7
    split_junctions: bool = False
    ref_width: int = 640


def min_area_px(cfg: PostFilterCfg, width: int) -> int:
    """``cfg.min_area`` for masks ``width`` px wide, px (scaled by area from ``ref_width``)."""
    if cfg.ref_width <= 0:
        return cfg.min_area
    return int(round(cfg.min_area * (width / cfg.ref_width) ** 2))


def postfilter(instances: list[Instance], cfg: PostFilterCfg | None = None) -> list[Instance]:
    """Junction splitting (if on), confidence, area and duplicate-IoU filtering, highest score
    first."""
    cfg = cfg or PostFilterCfg()
    if not instances:
        return []
    min_area = min_area_px(cfg, instances[0].mask.shape[1])
    if cfg.split_junctions:
        instances = split_instances(instances, min_area)
    keep = [
        i for i in instances if i.score >= cfg.min_score and np.count_nonzero(i.mask) >= min_area
    ]
    keep.sort(key=lambda i: -i.score)
    out: list[Instance] = []
    kept_px: list[np.ndarray] = []  # flat pixel indices: sparse IoU, no full-image products
    for inst in keep:
        px = np.flatnonzero(inst.mask)
        dup = False
        for q in kept_px:
            inter = np.intersect1d(px, q, assume_unique=True).size
            if inter and inter / (px.size + q.size - inter) > cfg.dup_iou:
                dup = True
                break
        if not dup:
            out.append(inst)
            kept_px.append(px)
    return out


def split_instances(instances: list[Instance], min_area: int = 0) -> list[Instance]:
    """Each instance split into the cables it holds (crossing cables given one mask; parts
    under ``min_area`` px stay with a neighbour); the parts keep its score and label."""
    from cablesort.structure.split import split_at_junctions

    return [
        Instance(part, inst.score, inst.label)
        for inst in instances
        for part in split_at_junctions(inst.mask, min_area=min_area)
    ]


class JunctionSplit:
    """Any :class:`Segmenter` with :func:`split_instances` applied to its output (named
    ``<name>+split``): a plug-in model gets the same structure-aware post-step."""

    def __init__(self, inner: Segmenter) -> None:
        self.inner = inner
        self.name = f"{inner.name}+split"

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image, merged crossings split."""
        return split_instances(self.inner.predict(rgb))


class GeometricMerge:
    """Any :class:`Segmenter` whose fragments of one cable are merged by geometric continuation
    through crossings, gated by colour (:mod:`cablesort.structure.continuation`), and whose
    instances holding two cable colours are cut in two (:mod:`cablesort.structure.colour_split`;
    named ``<name>+geo``). A segmenter with an instance embedding (fastseg) first cuts the
    instances whose embeddings hold two cables (:func:`use_embedding_split`; it is set on the
    wrapped segmenter, which this wrapper owns)."""

    def __init__(self, inner: Segmenter, cfg: object | None = None) -> None:
        from cablesort.structure.continuation import ContinuationCfg

        self.inner = inner
        self.cfg = cfg or ContinuationCfg()
        self.name = f"{inner.name}+geo"
        use_embedding_split(inner, self.cfg.embed_split)

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image, fragments of one cable merged, two-colour
        instances cut."""
        return merge_fragments(rgb, self.inner.predict(rgb), self.cfg)


def use_embedding_split(seg: Segmenter, min_dist: float) -> None:
    """Turn on the embedding split (``FastSegCfg.embed_split``) of a segmenter that has one
    (fastseg, and its mono twin), unless its checkpoint already sets it; others are left
    as they are."""
    from dataclasses import replace

    for s in (seg, getattr(seg, "mono_twin", None)):
        cfg = getattr(s, "cfg", None)
        if s is not None and hasattr(cfg, "embed_split") and not cfg.embed_split:
            s.cfg = replace(cfg, embed_split=min_dist)


def merge_fragments(
    rgb: np.ndarray, inst: list[Instance], cfg: object | None = None
) -> list[Instance]:
    """``inst`` with the fragments of one cable merged (slivers and straight-through chains
    whose colours agree: :func:`cablesort.structure.continuation.merge_along_chains`), then
    any instance whose pixels hold two cable colours cut in two
    (:func:`cablesort.structure.colour_split.split_by_colour`, unless ``cfg.colour_split`` is
    off), instances too short for a cable (``cfg.min_length_widths``, measured with the mask's
    gaps filled: :mod:`cablesort.structure.shape`) dropped, and closed rings
    (``cfg.ring_tail_widths``: :func:`cablesort.structure.ring.closed_ring`) dropped, or
    joined to the touching cable of their colour whose loop they are (``cfg.ring_join``); a
    merged instance keeps the highest score of its parts, a cut one its score.

    Args:
        rgb: (H, W, 3) uint8 image the instances are of.
        inst: Instances.
        cfg: A :class:`cablesort.structure.continuation.ContinuationCfg` (default settings).
    """
    from cablesort.perception.mono import is_mono
    from cablesort.structure.colour_split import split_by_colour
    from cablesort.structure.continuation import ContinuationCfg, image_lab, merge_along_chains
    from cablesort.structure.ring import closed_ring, ring_hosts
    from cablesort.structure.shape import mask_shape

    cfg = cfg or ContinuationCfg()
    lab = image_lab(rgb) if inst else None  # converted once for every step
    embeddings = [i.embedding for i in inst]
    # the embedding veto on monochrome images only, where colour cannot refuse a merge
    have = bool(inst) and all(e is not None for e in embeddings) and is_mono(rgb)
    groups = merge_along_chains(rgb, [i.mask for i in inst], cfg, lab, embeddings if have else None)
    merged = [
        Instance(
            np.logical_or.reduce([inst[k].mask for k in g]),
            max(inst[k].score for k in g),
            inst[g[0]].label,
        )
        for g in groups
    ]
    if cfg.colour_split:
        parts = split_by_colour(rgb, [i.mask for i in merged], cfg, lab)
        merged = [
            Instance(p, i.score, i.label) for i, ps in zip(merged, parts, strict=True) for p in ps
        ]
    if cfg.min_length_widths <= 0 and cfg.ring_tail_widths <= 0 and not cfg.chain_split:
        return merged
    shapes = [mask_shape(i.mask) for i in merged]  # measured once for the last steps
    if cfg.min_length_widths > 0:
        keep = [s is not None and s.long_enough(cfg.min_length_widths) for s in shapes]
        merged = [i for i, k in zip(merged, keep, strict=True) if k]
        shapes = [s for s, k in zip(shapes, keep, strict=True) if k]
    if cfg.ring_tail_widths > 0 and merged:
        ring = [closed_ring(s, cfg.ring_tail_widths) for s in shapes]
        if cfg.ring_join and any(ring):
            reach = cfg.sliver_reach * max(rgb.shape[1] / 640.0, 1.0)
            host = ring_hosts(
                rgb,
                [i.mask for i in merged],
                ring,
                reach,
                cfg.max_colour_dist,
                cfg.lightness_weight,
            )
            for k, j in enumerate(host):
                if ring[k] and j >= 0:
                    merged[j] = Instance(
                        merged[j].mask | merged[k].mask, merged[j].score, merged[j].label
                    )
                    shapes[j] = mask_shape(merged[j].mask)
        merged = [i for i, r in zip(merged, ring, strict=True) if not r]
        shapes = [s for s, r in zip(shapes, ring, strict=True) if not r]
    if cfg.chain_split:
        merged = split_many_ended(rgb, merged, cfg, shapes)
    return merged


def split_many_ended(
    rgb: np.ndarray, inst: list[Instance], cfg: object | None = None, shapes: list | None = None
) -> list[Instance]:
    """``inst`` with each instance whose skeleton has more free ends than a cable (three or
    more, spurs of up to ``cfg.ring_tail_widths`` widths not counted; at least 2 widths) split
    into its chains through the skeleton's junctions
    (:func:`cablesort.structure.split.split_at_junctions`: minimal bending), the result merged
    once more by :func:`merge_fragments` (without this step), so that a chain cut in the wrong
    place rejoins its continuation of the same colour.

    Args:
        rgb: (H, W, 3) uint8 image.
        inst: Instances (after :func:`merge_fragments`).
        cfg: A :class:`cablesort.structure.continuation.ContinuationCfg` (default settings).
        shapes: Their :class:`cablesort.structure.shape.MaskShape` if already measured.
    """
    from dataclasses import replace

    from cablesort.structure.continuation import ContinuationCfg
    from cablesort.structure.shape import mask_shape
    from cablesort.structure.split import split_at_junctions

    cfg = cfg or ContinuationCfg()
    if shapes is None:
        shapes = [mask_shape(i.mask) for i in inst]
    spur = max(cfg.ring_tail_widths, 2.0)
    out: list[Instance] = []
    cut = False
    for i, s in zip(inst, shapes, strict=True):
        parts = [i.mask]
        if s is not None and s.free_ends(spur) >= 3:
            parts = split_at_junctions(i.mask, cfg.split)
        cut |= len(parts) > 1
        out += [Instance(p, i.score, i.label) for p in parts]
    return merge_fragments(rgb, out, replace(cfg, chain_split=False)) if cut else inst


class ChainSplit:
    """Any :class:`Segmenter` whose instances with more free ends than a cable are split into
    their chains through the junctions and merged once more (:func:`split_many_ended`; named
    ``<name>+chains``, meant after ``+geo``): for piles of same-coloured cables, which an
    embedding that leans on colour gives one group."""

    def __init__(self, inner: Segmenter, cfg: object | None = None) -> None:
        from cablesort.structure.continuation import ContinuationCfg

        self.inner = inner
        self.cfg = cfg or ContinuationCfg()
        self.name = f"{inner.name}+chains"

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image, many-ended ones split into cables."""
        return split_many_ended(rgb, self.inner.predict(rgb), self.cfg)


class EdgeSnap:
    """Any :class:`Segmenter` whose mask boundaries with the background are snapped to the
    colour edge (:func:`cablesort.perception.edge.snap_to_colour_edge`; named ``<name>+edge``):
    for photos whose labels follow the colour change rather than the geometry."""

    def __init__(self, inner: Segmenter) -> None:
        self.inner = inner
        self.name = f"{inner.name}+edge"

    def predict(self, rgb: np.ndarray) -> list[Instance]:
        """Instances of an (H, W, 3) uint8 RGB image, boundaries on the colour edge; a mask
        left under the post-filter's smallest area (60 px at 640 wide) is dropped."""
        from cablesort.perception.edge import snap_to_colour_edge

        inst = self.inner.predict(rgb)
        masks = snap_to_colour_edge(rgb, [i.mask for i in inst])
        floor = min_area_px(PostFilterCfg(), rgb.shape[1])
        return [
            Instance(m, i.score, i.label)
            for m, i in zip(masks, inst, strict=True)
            if int(m.sum()) >= floor
        ]


WRAPPERS = {"split": JunctionSplit, "geo": GeometricMerge, "chains": ChainSplit, "edge": EdgeSnap}
"""Post-steps any registered segmenter can take, as ``<name>+<suffix>``; several chain left to
right (``fastseg+geo+edge``)."""

_REGISTRY: dict[str, Callable[[Path | None], Segmenter]] = {}


def register(name: str) -> Callable:
    """Decorator registering a factory ``f(checkpoint: Path | None) -> Segmenter``."""

    def deco(factory: Callable[[Path | None], Segmenter]) -> Callable:
        _REGISTRY[name] = factory
        return factory

    return deco


def checkpoint_or_default(
    name: str, checkpoint: Path | None, default: Path, hint: str = ""
) -> Path:
    """The checkpoint a factory loads: the given one, else the model's shipped default.

    Raises:
        SpecError: neither exists (one line telling how to train one; ``hint``: e.g. an install).
    """
    path = Path(checkpoint or default)
    if not path.is_file():
        raise SpecError(
            "--checkpoint",
            f"no {name} checkpoint at {path}; train one with `cablesort train --model {name}`"
            + (f" ({hint})" if hint else ""),
        )
    return path


def registered() -> list[str]:
    """Names of the registered segmenters."""
    _load_builtin()
    return sorted(_REGISTRY)


def _load_builtin() -> None:
    import contextlib
    import importlib

    for mod in (  # need torch (and transformers / ultralytics when used)
        "cablesort.perception.fastseg",
        "cablesort.perception.mask2former",
        "cablesort.perception.yolo",
        "cablesort.perception.classical",
    ):
        # an optional dependency (torch) missing: the model is simply not offered
        with contextlib.suppress(ImportError):
            importlib.import_module(mod)


def get_segmenter(
    name: str, checkpoint: str | Path | None = None, pair_model: str | None = None
) -> Segmenter:
    """Build a registered segmenter; ``<name>+split`` wraps it in :class:`JunctionSplit`,
    ``<name>+geo`` in :class:`GeometricMerge`, ``<name>+chains`` in :class:`ChainSplit`,
    ``<name>+edge`` in :class:`EdgeSnap` (see
    :data:`WRAPPERS`); several suffixes apply left to right. ``pair_model``: the junction pairing
    of ``+geo`` and ``+chains`` (a model file written by ``cablesort pairing``, or ``"rule"`` for
    the hand rule; None: the shipped one).

    Raises:
        SpecError: unknown name (listing the valid ones), a missing checkpoint, or a pairing
            model that cannot be read or is given without ``+geo`` or ``+chains``.
    """
    _load_builtin()
    base, *suffixes = name.split("+")
    for suffix in suffixes:
        if suffix not in WRAPPERS:
            raise SpecError(
                "--model",
                f"unknown model suffix {'+' + suffix!r}; there are: "
                + ", ".join(f"+{k}" for k in WRAPPERS),
            )
    if base not in _REGISTRY:
        raise SpecError(
            "--model",
            f"unknown model {base!r}; registered: {sorted(_REGISTRY)} (each also as <name>+split, "
            "<name>+geo, <name>+chains, <name>+edge, chained left to right)",
        )
    if checkpoint is not None and not Path(checkpoint).is_file():
        raise SpecError("--checkpoint", f"no such file: {checkpoint}")
    from cablesort.perception.blas import limit_blas_threads
    from cablesort.perception.heap import keep_freed_heap

    keep_freed_heap()  # CPU inference: no page faults for each image's feature maps
    limit_blas_threads()  # no spinning BLAS workers beside the network's threads
    cont = None
    if pair_model is not None:
        from dataclasses import replace

        from cablesort.structure.continuation import GEO_SPLIT, ContinuationCfg
        from cablesort.structure.pairing import load_pair_model

        if not {"geo", "chains"} & set(suffixes):
            raise SpecError(
                "--pair-model", f"only +geo and +chains pair arms; {name!r} has neither"
            )
        if pair_model != "rule":
            load_pair_model(pair_model)  # a clear error now, not at the first image
        cont = ContinuationCfg(
            split=replace(GEO_SPLIT, pair_model=None if pair_model == "rule" else pair_model)
        )
    seg = _REGISTRY[base](Path(checkpoint) if checkpoint else None)
    for suffix in suffixes:
        seg = (
            WRAPPERS[suffix](seg, cont)
            if cont is not None and suffix in ("geo", "chains")
            else WRAPPERS[suffix](seg)
        )
    return seg
