"""One call from image + instance masks to the structure of the scene."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from cablesort.structure.centerline import CenterlineCfg, mask_pieces
from cablesort.structure.crossings import (
    CrossingCfg,
    CrossingSite,
    edge_gradients,
    find_self_sites,
    find_sites,
    order_self_site,
    order_site,
    reference_colour,
)
from cablesort.structure.graph import CableGraph, build_graph

__all__ = ["StructureCfg", "Structure", "analyze"]


@dataclass(frozen=True)
class StructureCfg:
    """Settings of :func:`analyze`."""

    centerline: CenterlineCfg = field(default_factory=CenterlineCfg)
    crossing: CrossingCfg = field(default_factory=CrossingCfg)


@dataclass(frozen=True)
class Structure:
    """Structure of a scene: one graph per instance, the crossing sites and the masks used."""

    graphs: list[CableGraph]
    sites: list[CrossingSite]
    masks: list[np.ndarray] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "graphs": [g.to_dict() for g in self.graphs],
            "crossings": [
                {
                    "uv": np.round(s.uv, 2).tolist(),
                    "a": s.a,
                    "b": s.b,
                    "over": s.over,
                    "under": s.under,
                    "confidence": round(s.confidence, 3),
                    "cues": {k: round(v, 3) for k, v in s.cues.items()},
                }
                for s in self.sites
            ],
        }


def analyze(rgb: np.ndarray, masks: list[np.ndarray], cfg: StructureCfg | None = None) -> Structure:
    """Centerlines, crossings with over/under, and segments from an image and its masks.

    Args:
        rgb: (H, W, 3) uint8 image.
        masks: Instance masks, each (H, W) bool.
        cfg: Settings.
    """
    cfg = cfg or StructureCfg()
    masks = [np.asarray(m, bool) for m in masks]
    pieces = [mask_pieces(m, cfg.centerline) for m in masks]
    widths = [max((p.width_px for p in ps), default=0.0) for ps in pieces]
    raw = find_sites(pieces, cfg.crossing)
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.float32)
    refs = []
    for i, m in enumerate(masks):
        avoid = [uv for uv, a, b, _ in raw if i in (a, b)]
        refs.append(reference_colour(lab, m, avoid, radius=2.0 * max(widths[i], 4.0)))
    lines = [np.concatenate([p.uv for p in ps]) if ps else np.zeros((0, 2)) for ps in pieces]
    sp = cfg.centerline.spacing_px
    sites = [order_site(lab, masks, refs, widths, lines, sp, s, cfg.crossing) for s in raw]
    grad = None
    for i, ps in enumerate(pieces):  # a cable crossing itself
        for s in find_self_sites(ps, i, cfg.crossing):
            if grad is None:  # computed once, for the first self-crossing
                grad = edge_gradients(lab)
            sites.append(order_self_site(grad, widths[i], s))
    shape = rgb.shape[:2]
    graphs = [build_graph(i, pieces[i], sites, shape, widths) for i in range(len(masks))]
    return Structure(graphs, sites, masks)
