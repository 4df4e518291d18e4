"""``cablesort segment``: instance masks of any images (COCO RLE JSON and an overlay each)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cablesort.cli._flags import add_model, add_out
from cablesort.errors import CableSortError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("segment", help="instance masks for any images")
    p.add_argument("images", nargs="+", help="image files (any size; unreadable ones are skipped)")
    add_out(p, None)
    add_model(p, "fastseg")
    p.add_argument(
        "--pair-model",
        default=None,
        help="junction pairing of +geo / +chains: a model file (cablesort pairing) or 'rule' "
        "(default: the shipped one)",
    )
    p.set_defaults(func=run)


def output_stems(paths: list[str | Path]) -> list[str]:
    """A distinct output name per input: its stem, or, where stems collide, the parent folder's
    name and the stem (``a/img0.jpg``, ``b/img0.jpg`` -> ``a_img0``, ``b_img0``), then a running
    number if that still collides (the same file given twice, ``x.png`` beside ``x.jpg``)."""
    ps = [Path(p) for p in paths]
    stems = [p.stem for p in ps]
    names = [
        f"{p.resolve().parent.name}_{p.stem}" if stems.count(p.stem) > 1 else p.stem for p in ps
    ]
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        seen[n] = k + 1
        out.append(n if k == 0 and names.count(n) == 1 else f"{n}_{k}")
    return out


def run(a: argparse.Namespace) -> None:
    from pycocotools import mask as mask_utils

    from cablesort.dataset.coco import encode_mask
    from cablesort.geometry import label_image
    from cablesort.io import atomic_write_json, ensure_writable_dir, read_rgb, write_png
    from cablesort.perception.segmenter import get_segmenter
    from cablesort.viz import overlay_instances

    seg = get_segmenter(a.model, a.checkpoint, a.pair_model)
    out = ensure_writable_dir(a.out)
    failed = 0
    for path, stem in zip(a.images, output_stems(a.images), strict=True):
        try:
            rgb = read_rgb(path)
        except CableSortError as e:
            print(f"cablesort: error: {e}", file=sys.stderr)
            failed += 1
            continue
        insts = seg.predict(rgb)
        recs = []
        for inst in insts:
            rle = encode_mask(inst.mask)
            recs.append(
                {
                    "segmentation": rle,
                    "score": round(inst.score, 4),
                    "area": int(inst.mask.sum()),
                    "bbox": [round(float(v), 2) for v in mask_utils.toBbox(rle)],
                }
            )
        atomic_write_json(out / f"{stem}.json", {"image": str(path), "instances": recs})
        lab = label_image([i.mask for i in insts], rgb.shape[:2])
        write_png(out / f"{stem}.overlay.png", overlay_instances(rgb, lab))
        print(f"{path}: {len(insts)} instances -> {out}/{stem}.json")
    if failed:
        raise CableSortError(f"{failed} of {len(a.images)} images could not be read")
