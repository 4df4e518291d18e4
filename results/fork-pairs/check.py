"""`+geo` with and without the shallow-crossing join, on the same network output.

For each image the inner segmenter (fastseg, with `+geo`'s embedding split) runs once and
`merge_fragments` runs once per `fork_pair_widths`, so only the post-step differs; prints and
writes each setting's InstmIoU / SemIoU / F1 and the paired bootstrap of every setting's
difference from the first (`cablesort.bench.stats.bootstrap_metrics`, 2000 resamples).

    python results/fork-pairs/check.py OUT.json DATA [DATA ...] [--grey] [--widths 0 4]
"""

import argparse
import json
from dataclasses import replace

import numpy as np
import torch

from cablesort.bench.robustness import PERTURBATIONS
from cablesort.bench.stats import bootstrap_metrics, image_totals
from cablesort.dataset.reader import load_coco_dir
from cablesort.io import read_rgb
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import score_image
from cablesort.perception.segmenter import get_segmenter, merge_fragments

p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("data", nargs="+")
p.add_argument("--grey", action="store_true")
p.add_argument("--widths", type=float, nargs="+", default=[0.0, 4.0])
p.add_argument("--threads", type=int, default=1)
a = p.parse_args()
torch.set_num_threads(a.threads)
seg = get_segmenter("fastseg+geo")
cfgs = [replace(seg.cfg, split=replace(seg.cfg.split, fork_pair_widths=w)) for w in a.widths]
perturb = PERTURBATIONS["grey" if a.grey else "clean"]
rows = {w: [] for w in a.widths}
for d in a.data:
    for path, anns, _ in load_coco_dir(d):
        rgb, gt = perturb(read_rgb(path), [g.mask for g in instances_from_coco(anns)])
        inner = seg.inner.predict(rgb)
        for w, cfg in zip(a.widths, cfgs):
            rows[w].append(score_image([i.mask for i in merge_fragments(rgb, inner, cfg)], gt))
totals = [image_totals(rows[w]) for w in a.widths]
boot = bootstrap_metrics(totals)
res = {"data": a.data, "grey": a.grey, "widths": a.widths, "n_images": len(rows[a.widths[0]])}
res.update(boot)
res["per_image"] = {str(w): t.tolist() for w, t in zip(a.widths, totals)}
with open(a.out, "w") as f:
    json.dump(res, f, indent=1, default=lambda o: o.tolist() if isinstance(o, np.ndarray) else o)
print(json.dumps({k: v for k, v in res.items() if k != "per_image"}, indent=1, default=str))
