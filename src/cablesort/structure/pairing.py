"""A learned test for which arms of a skeleton junction are one cable going on.

At a junction the skeleton's arms pair into cables (:mod:`cablesort.structure.split`). The hand
rule pairs the straightest arms within 50° whose starts lie on one line and, given the image,
whose colours agree. Here a logistic model gives each pair of arms a probability of being one
cable from seven numbers the rule looks at too (and, fit with ``cablesort pairing --width``, the
arms' width ratio), and the arms pair greedily, most probable first,
while it exceeds one half. It is fit on the true masks of the training range
(:func:`cablesort.structure.pairing_fit.samples_from_dataset`, ``cablesort pairing``): a
junction's arms carry the label of the true cable their skeleton lies on.

Features of a pair of arms i, j (outward unit tangents t, starts p, px; width w of the mask):
``bend`` (rad, 0 = straight on), ``offset`` (distance of p_j from the line through p_i along the
arms' mean direction, in widths), ``gap`` (|p_i - p_j| in widths), ``colour`` (distance of the
arms' mean colours; 0 without an image), ``arms`` (arms of the junction), ``excess_i`` and
``excess_j`` (how much more the pair bends than the straightest partner each arm has, rad),
``width`` (px; recorded, not used by the model), ``width_ratio`` (|log(w_i / w_j)| of the two
arms' own widths near the junction, 0 = alike or not measured; since 0.20.0, used only by models
fit with it: the shipped model and those fit before it have the first eight features).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = [
    "BASE_FEATURES",
    "FEATURES",
    "PairModel",
    "DEFAULT_PAIR_MODEL",
    "pair_features",
    "design",
    "fit_pair_model",
    "load_pair_model",
    "line_offset",
]

FEATURES = (
    "bend",
    "offset",
    "gap",
    "colour",
    "arms",
    "excess_i",
    "excess_j",
    "width",
    "width_ratio",
)
BASE_FEATURES = FEATURES[:8]
"""The features of models fit before ``width_ratio`` existed (11 weights)."""
DEFAULT_PAIR_MODEL = Path(__file__).resolve().parents[1] / "models" / "pairing.json"
COLOUR_SCALE = 30.0  # the chain merge's colour threshold: the colour feature in its units


def line_offset(pa: np.ndarray, ta: np.ndarray, pb: np.ndarray) -> float:
    """Distance of point ``pb`` from the line through ``pa`` along unit ``ta``, px."""
    d = pb - pa
    return float(abs(d[0] * ta[1] - d[1] * ta[0]))


def pair_features(
    arms: list[tuple[int, np.ndarray, np.ndarray]],
    colours: list[np.ndarray] | None,
    width: float,
    widths: list[float] | None = None,
) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Every pair (i < j) of one junction's arms and its features.

    Args:
        arms: (branch label, start (col, row) px, unit outward tangent) per arm.
        colours: Mean colour (3,) per arm, or None (the colour feature is then 0).
        width: Mask width, px.
        widths: Each arm's own width near the junction, px, or None (``width_ratio`` 0).

    Returns:
        The pairs and their features, (m, len(FEATURES)).
    """
    na = len(arms)
    if na < 2:
        return [], np.zeros((0, len(FEATURES)))
    t = np.array([a[2] for a in arms])
    bend = np.pi - np.arccos(np.clip(t @ t.T, -1.0, 1.0))
    np.fill_diagonal(bend, np.inf)
    best = bend.min(axis=1)
    w = max(width, 1.0)
    pairs, rows = [], []
    for i in range(na):
        for j in range(i + 1, na):
            (_, pa, ta), (_, pb, tb) = arms[i], arms[j]
            mean = ta - tb
            nm = float(np.linalg.norm(mean))
            off = line_offset(pa, mean / nm, pb) / w if nm > 1e-9 else 5.0
            col = 0.0 if colours is None else float(np.linalg.norm(colours[i] - colours[j]))
            wr = 0.0
            if widths is not None:
                wr = abs(float(np.log(max(widths[i], 1.0) / max(widths[j], 1.0))))
            b = float(bend[i, j])
            pairs.append((i, j))
            gap = float(np.linalg.norm(pa - pb)) / w
            rows.append([b, off, gap, col, na, b - best[i], b - best[j], w, wr])
    return pairs, np.array(rows, float)


def design(x: np.ndarray, width_ratio: bool = False) -> np.ndarray:
    """The model's inputs (m, 11) from features (m, len(FEATURES)): a constant, the bend and its
    square, offset and gap (capped at 5 and 10 widths), colour in units of 30 (capped at 80) and
    whether it passes 30, the arm count (capped at 8), both excesses and their product; with
    ``width_ratio`` a twelfth, the width ratio (capped at 1.5: 4.5 times as wide)."""
    bend, off, gap, col, na, ei, ej = x.T[:7]
    cols = [
        np.ones(len(x)),
        bend,
        bend**2,
        np.minimum(off, 5.0),
        np.minimum(gap, 10.0),
        np.minimum(col, 80.0) / COLOUR_SCALE,
        col > COLOUR_SCALE,
        np.minimum(na, 8.0),
        ei,
        ej,
        ei * ej,
    ]
    if width_ratio:
        cols.append(np.minimum(x[:, FEATURES.index("width_ratio")], 1.5))
    return np.column_stack(cols)


@dataclass(frozen=True)
class PairModel:
    """Logistic weights over :func:`design`, the features they were fit on (:data:`FEATURES`,
    or :data:`BASE_FEATURES` for a model without ``width_ratio``) and where they came from."""

    weights: tuple[float, ...]
    meta: dict
    features: tuple[str, ...] = FEATURES

    @property
    def uses_width(self) -> bool:
        """Whether the arms' width ratio is one of the model's inputs."""
        return "width_ratio" in self.features

    def prob(self, x: np.ndarray) -> np.ndarray:
        """P(one cable) (m,) for features (m, len(FEATURES))."""
        if not len(x):
            return np.zeros(0)
        a = design(x, self.uses_width)
        return 1.0 / (1.0 + np.exp(-(a @ np.asarray(self.weights))))

    def save(self, path: str | Path) -> None:
        """Write as JSON (weights, feature names, ``meta``)."""
        d = {"features": list(self.features), "weights": list(self.weights), "meta": self.meta}
        Path(path).write_text(json.dumps(d, indent=1) + "\n")


def fit_pair_model(
    x: np.ndarray,
    y: np.ndarray,
    l2: float = 1e-3,
    meta: dict | None = None,
    features: tuple[str, ...] = BASE_FEATURES,
):
    """Fit the logistic model (mean log-loss plus ``l2`` times the squared weights, the constant
    free) to features (m, len(FEATURES)) and labels (m,) 1 = one cable; ``features``
    :data:`BASE_FEATURES` leaves the width ratio out.

    Raises:
        ValueError: no samples, or only one class.
    """
    from scipy.optimize import minimize

    y = np.asarray(y, float)
    if not len(y) or y.min() == y.max():
        raise ValueError("pairing: need arm pairs of both kinds (one cable and two) to fit")
    features = tuple(features)
    a = design(np.asarray(x, float), "width_ratio" in features)
    reg = np.r_[0.0, np.ones(a.shape[1] - 1)]

    def loss(w: np.ndarray) -> tuple[float, np.ndarray]:
        p = 1.0 / (1.0 + np.exp(-(a @ w)))
        eps = 1e-9
        f = -np.mean(y * np.log(p + eps) + (1 - y) * np.log(1 - p + eps)) + l2 * (reg * w) @ w
        return float(f), a.T @ (p - y) / len(y) + 2 * l2 * reg * w

    res = minimize(loss, np.zeros(a.shape[1]), jac=True, method="L-BFGS-B")
    w = tuple(float(v) for v in res.x)
    return PairModel(w, dict(meta or {}, l2=l2, n_pairs=len(y)), features)


@lru_cache(maxsize=8)
def load_pair_model(path: str | Path = DEFAULT_PAIR_MODEL) -> PairModel:
    """A model written by :meth:`PairModel.save`.

    Raises:
        SpecError: missing, unreadable, or made for other features.
    """
    from cablesort.errors import SpecError

    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise SpecError("pair_model", f"cannot read {p}: {e}") from None
    feats, n = d.get("features"), len(d.get("weights", ()))
    if (feats, n) not in ((list(FEATURES), 12), (list(BASE_FEATURES), 11)):
        raise SpecError("pair_model", f"{p} is not a pairing model for features {FEATURES}")
    return PairModel(tuple(float(v) for v in d["weights"]), d.get("meta", {}), tuple(feats))
