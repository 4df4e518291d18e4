"""Training samples for the learned junction pairing from COCO datasets' true masks
(:mod:`cablesort.structure.pairing`; the ``cablesort pairing`` command)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cablesort.structure.pairing import FEATURES

__all__ = ["samples_from_dataset"]


def samples_from_dataset(
    data: str | Path, limit: int | None = None, lightness_weight: float | None = None
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Arm-pair samples (:func:`cablesort.structure.split.junction_pair_samples`) of every image
    of a COCO dataset folder, with the image's colour as ``+geo`` sees it (lightness divided by
    ``lightness_weight``; None: ``ContinuationCfg``'s, as the chains use it).

    Returns:
        Features (m, len(FEATURES)), labels (m,), and a record (folder, images, image ids).

    Raises:
        SpecError: no images, an unreadable image, or a cablesort dataset with validation or
            benchmark seeds (9000 and up): fit on the training range only.
    """
    from cablesort.dataset.reader import load_coco_dir
    from cablesort.errors import SpecError
    from cablesort.io import read_rgb
    from cablesort.perception.instance import instances_from_coco
    from cablesort.structure.continuation import GEO_SPLIT, ContinuationCfg, chain_colour
    from cablesort.structure.split import junction_pair_samples

    items = load_coco_dir(data)[:limit]
    if not items:
        raise SpecError("--data", f"no images in {data}")
    ids = [int(i) for *_, i in items]
    if (Path(data) / "scenes.json").is_file() and max(ids) >= 9000:
        raise SpecError(
            "--data", f"{data} holds seeds from 9000 up (validation, benchmarks): fit on 1000-8999"
        )
    if lightness_weight is None:
        lightness_weight = ContinuationCfg().lightness_weight
    xs, ys = [], []
    for path, anns, _ in items:
        masks = [i.mask for i in instances_from_coco(anns)]
        if not masks:
            continue
        rgb = read_rgb(path)
        colour = chain_colour(rgb, lightness_weight)
        x, y = junction_pair_samples(masks, colour, GEO_SPLIT)  # at +geo's junctions
        xs.append(x)
        ys.append(y)
    x = np.concatenate(xs) if xs else np.zeros((0, len(FEATURES)))
    y = np.concatenate(ys) if ys else np.zeros(0)
    return x, y, {"data": Path(data).name, "images": len(items), "ids": [min(ids), max(ids)]}
