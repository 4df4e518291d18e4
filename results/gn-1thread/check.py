"""Does the 0.25.0 GroupNorm fix change what the robot benches' fastseg sees (one thread, 640x480)?
Segments classic val with plain fastseg on one thread, with the old channels-last kernel
(StableGroupNorm disabled) and with the fix; compares the masks with each other and with GT.

    python results/gn-1thread/check.py DATA OUT [MODEL]
"""
import json, sys, time
import numpy as np, torch
from cablesort.dataset.reader import load_coco_dir
from cablesort.perception.instance import instances_from_coco
from cablesort.perception.metrics import score_image, aggregate, iou_matrix
from cablesort.perception.segmenter import get_segmenter
from cablesort.perception.groupnorm import StableGroupNorm
from cablesort.io import read_rgb
from scipy.optimize import linear_sum_assignment

torch.set_num_threads(1)
data, out = sys.argv[1], sys.argv[2]
model = sys.argv[3] if len(sys.argv) > 3 else "fastseg"
seg = get_segmenter(model)
items = load_coco_dir(data)
rows, s_old, s_new = [], [], []
default = StableGroupNorm.min_pixels
t0 = time.time()
for path, anns, i in items:
    rgb = read_rgb(path)
    gt = [g.mask for g in instances_from_coco(anns)]
    StableGroupNorm.min_pixels = 1 << 40
    old = [p.mask for p in seg.predict(rgb)]
    StableGroupNorm.min_pixels = default
    new = [p.mask for p in seg.predict(rgb)]
    iou = iou_matrix(old, new)
    if iou.size:
        r, c = linear_sum_assignment(-iou)
        matched = iou[r, c]
        worst = float(matched.min()) if len(matched) else 0.0
        mean = float(matched.sum() / max(len(old), len(new)))
    else:
        worst = mean = 1.0 if not old and not new else 0.0
    so, sn = score_image(old, gt), score_image(new, gt)
    s_old.append(so); s_new.append(sn)
    px = int(sum(int(np.logical_xor(a, b).sum()) for a, b in zip(
        [np.zeros_like(gt[0]) if not old else np.max(np.stack(old), 0)],
        [np.zeros_like(gt[0]) if not new else np.max(np.stack(new), 0)])))
    rows.append(dict(image=i, n_old=len(old), n_new=len(new), mean_iou=mean, worst_iou=worst, fg_xor_px=px))
a_old, a_new = aggregate(s_old), aggregate(s_new)
summary = dict(
    model=model, threads=1, images=len(rows), seconds=round(time.time() - t0, 1),
    same_count=sum(r["n_old"] == r["n_new"] for r in rows),
    mean_mask_iou=float(np.mean([r["mean_iou"] for r in rows])),
    images_mask_iou_below_0_99=sum(r["mean_iou"] < 0.99 for r in rows),
    images_worst_below_0_9=sum(r["worst_iou"] < 0.9 for r in rows),
    fg_xor_px_mean=float(np.mean([r["fg_xor_px"] for r in rows])),
    old=a_old.__dict__ if hasattr(a_old, "__dict__") else str(a_old),
    new=a_new.__dict__ if hasattr(a_new, "__dict__") else str(a_new),
)
import pathlib
p = pathlib.Path(out); p.mkdir(parents=True, exist_ok=True)
(p / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
(p / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
print(json.dumps(summary, indent=1, default=str))
