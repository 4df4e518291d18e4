"""``CableGraph``: per instance, its endpoints, crossings and graspable visible segments."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cablesort.structure.centerline import Piece
from cablesort.structure.crossings import CrossingSite

__all__ = ["Endpoint", "CrossingRef", "Segment", "CableGraph", "build_graph"]


@dataclass(frozen=True)
class Endpoint:
    """A piece end: ``free`` (a cable end), ``occluded`` (runs under another cable) or
    ``border`` (leaves the image); a segment's end can also be a ``junction`` (see
    :attr:`Piece.junctions`)."""

    uv: np.ndarray
    kind: str


@dataclass(frozen=True)
class CrossingRef:
    """A crossing seen from one instance: the site index, the other instance, and its role."""

    site: int
    other: int
    role: str  # "over" | "under" | "self" (the cable crosses itself there)
    uv: np.ndarray


@dataclass(frozen=True)
class Segment:
    """A continuous visible stretch of one instance's centerline.

    Attributes:
        piece: Index of the piece it lies on.
        uv: (N, 2) centerline points, px.
        ends: Kinds of its two ends (see :class:`Endpoint`; ``occluded`` also where a crossing
            split it, ``junction`` where the skeleton branches).
    """

    piece: int
    uv: np.ndarray
    ends: tuple[str, str]

    @property
    def length_px(self) -> float:
        """Length, px."""
        return float(np.linalg.norm(np.diff(self.uv, axis=0), axis=1).sum())


@dataclass(frozen=True)
class CableGraph:
    """Structure of one instance.

    Attributes:
        instance: Instance index.
        pieces: Centerline pieces (piece 0 is the dominant, longest one).
        width_px: Mask width, px.
        endpoints: Ends of all pieces with their kinds.
        crossings: Crossings this instance takes part in.
        segments: Graspable visible segments, longest first.
    """

    instance: int
    pieces: list[Piece]
    width_px: float
    endpoints: list[Endpoint] = field(default_factory=list)
    crossings: list[CrossingRef] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)

    @property
    def junctions(self) -> np.ndarray:
        """(K, 2) skeleton junctions of all its pieces (column, row), px."""
        return np.concatenate([np.zeros((0, 2)), *(p.junctions for p in self.pieces)])

    @property
    def n_covering(self) -> int:
        """How many crossings lie on top of this instance."""
        return sum(c.role == "under" for c in self.crossings)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (pixel coordinates rounded to 0.01 px)."""
        r = lambda a: np.round(np.asarray(a, float), 2).tolist()  # noqa: E731
        return {
            "instance": self.instance,
            "width_px": round(self.width_px, 2),
            "n_covering": self.n_covering,
            "endpoints": [{"uv": r(e.uv), "kind": e.kind} for e in self.endpoints],
            "junctions": r(self.junctions),
            "crossings": [
                {"site": c.site, "other": c.other, "role": c.role, "uv": r(c.uv)}
                for c in self.crossings
            ],
            "segments": [
                {
                    "piece": s.piece,
                    "ends": list(s.ends),
                    "length_px": round(s.length_px, 1),
                    "uv": r(s.uv),
                }
                for s in self.segments
            ],
        }

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict())

    def __str__(self) -> str:
        cr = ", ".join(f"{c.role} {c.other}" for c in self.crossings) or "none"
        segs = ", ".join(f"{s.length_px:.0f}px[{s.ends[0]}-{s.ends[1]}]" for s in self.segments)
        return (
            f"CableGraph(instance={self.instance}, width={self.width_px:.1f}px, "
            f"pieces={len(self.pieces)}, crossings: {cr}; segments: {segs})"
        )


def build_graph(
    i: int,
    pieces: list[Piece],
    sites: list[CrossingSite],
    shape: tuple[int, int],
    widths: list[float],
) -> CableGraph:
    """Endpoints, crossings and segments of instance ``i``.

    A piece is split where a site puts ``i`` under another instance and the piece runs through
    it (overlapping masks), and where it runs through a junction of its own skeleton (two
    cables in one mask, or a self-crossing); a piece end near such a site is ``occluded``.
    """
    h, w = shape
    width = max((p.width_px for p in pieces), default=0.0)
    refs = [
        CrossingRef(
            k, s.other(i), "self" if s.is_self else "over" if s.over == i else "under", s.uv
        )
        for k, s in enumerate(sites)
        if i in (s.a, s.b)
    ]
    under = [s for s in sites if s.under == i and not s.is_self]

    def end_kind(p: np.ndarray) -> str:
        for s in under:
            if np.linalg.norm(p - s.uv) <= 0.5 * (width + widths[s.over]) + 4.0:
                return "occluded"
        if p[0] < 3 or p[1] < 3 or p[0] > w - 4 or p[1] > h - 4:
            return "border"
        return "free"

    endpoints, segments = [], []
    for k, piece in enumerate(pieces):
        uv = piece.uv
        kinds = (end_kind(uv[0]), end_kind(uv[-1]))
        endpoints += [Endpoint(uv[0], kinds[0]), Endpoint(uv[-1], kinds[1])]
        cuts: dict[int, str] = {}
        for q, kind in [(s.uv, "occluded") for s in under] + [
            (j, "junction") for j in piece.junctions
        ]:
            d = np.linalg.norm(uv - q, axis=1)
            j = int(np.argmin(d))
            if d[j] <= 0.5 * width + 1.0 and 0 < j < len(uv) - 1:
                cuts.setdefault(j, kind)
        bounds = [0, *sorted(cuts), len(uv) - 1]
        for m in range(len(bounds) - 1):
            lo, hi = bounds[m], bounds[m + 1]
            if hi - lo < 2:
                continue
            e0 = kinds[0] if lo == 0 else cuts[lo]
            e1 = kinds[1] if hi == len(uv) - 1 else cuts[hi]
            segments.append(Segment(k, uv[lo : hi + 1], (e0, e1)))
    segments.sort(key=lambda s: -s.length_px)
    return CableGraph(i, pieces, width, endpoints, refs, segments)
