"""Group instance fragments by geometry: a cable goes on through a crossing, bending little.

A learned embedding cuts a cable that crosses itself (or a same-coloured neighbour) into
fragments. Here the union of all predicted masks is traced as a skeleton; at each junction the
arms pair by straight continuation (minimal bending, as classical DLO trackers such as mBEST
do; :func:`cablesort.structure.split.split_at_junctions`), which turns each connected piece of
foreground into *chains*, one per cable as geometry sees it. Predicted instances lying on the
same chain are merged when their mean colours agree (CIELAB distance below
``max_colour_dist``): geometry says they continue each other, colour does not object.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablesort.structure.split import SplitCfg, split_at_junctions

__all__ = ["ContinuationCfg", "geometric_chains", "merge_along_chains"]


@dataclass(frozen=True)
class ContinuationCfg:
    """Settings.

    Attributes:
        max_colour_dist: Instances on one chain merge when their mean CIELAB colours (OpenCV's
            8-bit Lab) are closer than this.
        min_area: Foreground pieces smaller than this (px) are left as they are.
        split: The junction pairing's settings.
    """

    max_colour_dist: float = 30.0
    min_area: int = 800
    split: SplitCfg = SplitCfg()


def geometric_chains(
    masks: list[np.ndarray], cfg: ContinuationCfg | None = None
) -> list[np.ndarray]:
    """The cables geometry sees in the union of ``masks`` ((H, W) bool each): per connected
    piece of foreground, its chains through the skeleton's junctions (a partition of it)."""
    cfg = cfg or ContinuationCfg()
    if not masks:
        return []
    union = np.logical_or.reduce(masks).astype(np.uint8)
    n, lab = cv2.connectedComponents(union, connectivity=8)
    out: list[np.ndarray] = []
    for k in range(1, n):
        piece = lab == k
        if piece.sum() < cfg.min_area:
            out.append(piece)
            continue
        out += split_at_junctions(piece, cfg.split, min_area=cfg.min_area)
    return out


def merge_along_chains(
    rgb: np.ndarray, masks: list[np.ndarray], cfg: ContinuationCfg | None = None
) -> list[list[int]]:
    """Groups of instance indices to merge: instances that mostly lie on the same geometric
    chain and whose mean colours agree (every index appears in exactly one group).

    Args:
        rgb: (H, W, 3) uint8 image.
        masks: (H, W) bool instance masks.
        cfg: Settings.
    """
    cfg = cfg or ContinuationCfg()
    if len(masks) < 2:
        return [[i] for i in range(len(masks))]
    owner = np.zeros(masks[0].shape, np.int32)
    for k, c in enumerate(geometric_chains(masks, cfg)):
        owner[c] = k + 1
    lab = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(float)
    chain, colour = [], []
    for i, m in enumerate(masks):
        v = owner[m]
        v = v[v > 0]
        chain.append(int(np.bincount(v).argmax()) if v.size else -1 - i)
        colour.append(lab[m.ravel()].mean(axis=0) if m.any() else np.zeros(3))
    parent = list(range(len(masks)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(masks)):
        for j in range(i + 1, len(masks)):
            if chain[i] == chain[j] and np.linalg.norm(colour[i] - colour[j]) < cfg.max_colour_dist:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(masks)):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())
