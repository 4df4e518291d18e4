"""``cablesort pairing``: fit the junction-pairing model on datasets' true masks."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "pairing",
        help="fit the learned junction pairing (+geo's chains) on datasets' true masks",
    )
    p.add_argument("--data", nargs="+", required=True, help="dataset folder(s), training seeds")
    p.add_argument("--out", required=True, help="model file to write (JSON)")
    p.add_argument("--limit", type=int, default=None, help="at most N images per folder")
    p.add_argument("--l2", type=float, default=1e-3, help="weight penalty (default 1e-3)")
    p.add_argument(
        "--width",
        action="store_true",
        help="add the arms' width ratio to the features (the shipped model has it not)",
    )
    p.set_defaults(func=run)


def run(a: argparse.Namespace) -> None:
    import numpy as np

    from cablesort import __version__
    from cablesort.errors import CableSortError
    from cablesort.structure.pairing import BASE_FEATURES, FEATURES, fit_pair_model
    from cablesort.structure.pairing_fit import samples_from_dataset

    xs, ys, sets = [], [], []
    for d in a.data:
        x, y, rec = samples_from_dataset(d, a.limit)
        xs.append(x)
        ys.append(y)
        sets.append(rec | {"pairs": len(y), "one_cable": int(y.sum())})
    try:
        model = fit_pair_model(
            np.concatenate(xs),
            np.concatenate(ys),
            a.l2,
            {"sets": sets, "cablesort": __version__},
            FEATURES if a.width else BASE_FEATURES,
        )
    except ValueError as e:
        raise CableSortError(str(e)) from None
    model.save(a.out)
    x, y = np.concatenate(xs), np.concatenate(ys)
    acc = float(((model.prob(x) > 0.5) == (y > 0.5)).mean())
    print(
        f"{len(y)} arm pairs ({int(y.sum())} one cable) from {len(a.data)} folder(s); "
        f"training accuracy {acc:.3f} -> {a.out}"
    )
