"""``cablesort bench structure``: crossings, over/under and grasp pairs against ground truth.

Per validation image: the instance masks (``gt``: the dataset's own masks; a segmenter's once
registered) go through :func:`cablesort.pipeline.plan_image` (structure, then the grasp plan)
and are compared with the dataset's 3D ground truth:

- a ground-truth crossing counts when it is *visible*: inside the image and its pixel shows the
  upper cable (a crossing buried under a third cable cannot be seen); predicted and true sites
  of the same cable pair are matched one-to-one (Hungarian) within ``match_px``;
- ``over_under_acc``: fraction of matched sites with the right upper cable (at a cable's
  crossing with itself: the right upper strand, told by direction);
- ``self_crossing_recall`` and ``self_over_under_acc``: the same for self-crossings alone
  (``rich`` scenes have them);
- ``grasp_valid``: fraction of *all* images whose plan has both points on the true target cable
  (pixel in its mask, and the camera ray through it passes within radius + 2 mm of its axis: a
  monocular plan cannot know how high a cable lies on the pile), nothing on top of it at either
  point and
  no crossing with the target underneath between them (3D state), and each point at least
  ``end_margin`` (along the cable) from its ends and ``crossing_margin`` (horizontally) from
  every crossing of the target; an image without a plan counts as invalid;
- ``grasp_err_mm``: distance of the planned 3D points (table-plane lift + radius) to the true
  axis, and ``grasp_err_xy_mm`` its horizontal part; the vertical part is the height of the cable
  on the pile, which the guarded descent finds; ``tangent_err_deg``: angle between planned and
  true horizontal tangents (folded to 0..90);
- ``ms_per_image``: ``plan_image`` wall time.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from cablesort.bench.environment import environment, hardware
from cablesort.dataset.layout import DatasetDir
from cablesort.errors import CableSortError, SpecError
from cablesort.grasp import Calibration, GraspCfg, GraspPlan
from cablesort.io import atomic_write_json, ensure_writable_dir
from cablesort.perception.instance import instances_from_coco
from cablesort.pipeline import plan_image

__all__ = ["evaluate_image", "bench_structure", "format_structure"]

MATCH_PX = 12.0


def _map_instances(pred: list[np.ndarray], gt: dict[int, np.ndarray]) -> dict[int, int]:
    """Predicted instance → ground-truth cable by one-to-one mask IoU matching (IoU > 0.3)."""
    labels = sorted(gt)
    if not pred or not labels:
        return {}
    iou = np.zeros((len(pred), len(labels)))
    for i, m in enumerate(pred):
        for j, c in enumerate(labels):
            inter = np.logical_and(m, gt[c]).sum()
            iou[i, j] = inter / max(np.logical_or(m, gt[c]).sum(), 1)
    r, c = linear_sum_assignment(-iou)
    return {int(i): labels[j] for i, j in zip(r, c, strict=True) if iou[i, j] > 0.3}


def _nearest_on_axis(xyz: np.ndarray, p: np.ndarray) -> tuple[float, int, float]:
    """(3D distance, nearest index, horizontal distance) of point p to an axis polyline."""
    d3 = np.linalg.norm(xyz - p, axis=1)
    k = int(np.argmin(d3))
    # refine on the two adjacent segments
    best = d3[k]
    for a, b in ((k - 1, k), (k, k + 1)):
        if a >= 0 and b < len(xyz):
            v = xyz[b] - xyz[a]
            t = np.clip((p - xyz[a]) @ v / (v @ v + 1e-12), 0, 1)
            best = min(best, float(np.linalg.norm(xyz[a] + t * v - p)))
    dh = float(np.linalg.norm(xyz[k, :2] - p[:2]))
    return float(best), k, dh


def _ray_to_axis(o: np.ndarray, p: np.ndarray, axis: np.ndarray) -> float:
    """Distance (m) between the ray o→p and an axis polyline (densified to 1 mm)."""
    from cablesort.geometry import resample_polyline

    a = resample_polyline(axis, 0.001)
    u = (p - o) / np.linalg.norm(p - o)
    v = a - o
    return float(np.linalg.norm(v - (v @ u)[:, None] * u[None, :], axis=1).min())


def _check_grasp(
    plan: GraspPlan,
    target: int,
    gt: dict[str, Any],
    masks: dict[int, np.ndarray],
    cfg: GraspCfg,
) -> tuple[bool, str, list[float], list[float], list[float]]:
    """Validity of a plan against the 3D ground truth; also per-point errors (mm, mm, deg)."""
    cables = {c["index"]: c for c in gt["cables"]}
    tc = cables[target]
    axis = np.asarray(tc["centerline_xyz"], float)
    r_t = 0.5 * tc["diameter"]
    spacing = float(gt["spacing"])
    errs, errs_xy, angs, s_pts = [], [], [], []
    cam_o = np.asarray(gt["T_world_cam"], float)[:3, 3]
    why = "ok"
    for q in range(2):
        p, uv = plan.xyz[q], plan.uv[q]
        d3, k, dh = _nearest_on_axis(axis, p)
        errs.append(1000 * d3)
        errs_xy.append(1000 * dh)
        t_true = axis[min(k + 1, len(axis) - 1), :2] - axis[max(k - 1, 0), :2]
        t_true /= np.linalg.norm(t_true) + 1e-12
        cosang = abs(float(t_true @ plan.tangent[q, :2]))
        angs.append(float(np.degrees(np.arccos(min(cosang, 1.0)))))
        s = k * spacing
        s_pts.append(s)
        c, r = int(round(uv[0])), int(round(uv[1]))
        m = masks.get(target)
        if why != "ok":
            continue
        if m is None or not (0 <= r < m.shape[0] and 0 <= c < m.shape[1]) or not m[r, c]:
            why = "off_target_mask"
        elif _ray_to_axis(cam_o, p, axis) > r_t + 0.002:
            why = "off_target_axis"
        elif s < cfg.end_margin or tc["length"] - s < cfg.end_margin:
            why = "near_end"
        else:
            z_t = axis[k, 2]
            for j, cj in cables.items():
                if j == target:
                    continue
                aj = np.asarray(cj["centerline_xyz"], float)
                dj = np.linalg.norm(aj[:, :2] - axis[k, :2], axis=1)
                kj = int(np.argmin(dj))
                if dj[kj] < r_t + 0.5 * cj["diameter"] and aj[kj, 2] > z_t:
                    why = "covered_at_point"
                    break
            if why == "ok":
                for x in gt["crossings"]:
                    near = np.linalg.norm(np.asarray(x["xyz"])[:2] - p[:2]) < cfg.crossing_margin
                    if target in (x["over"], x["under"]) and near:
                        why = "near_crossing"
                        break
    if why == "ok":
        lo, hi = sorted(s_pts)
        for x in gt["crossings"]:
            if x["under"] == target and lo <= x["s_under"] <= hi:
                why = "covered_between"
                break
    return why == "ok", why, errs, errs_xy, angs


def _strand_tangent(gt: dict[str, Any], cable: int, s: float) -> np.ndarray:
    """Unit image direction of a true cable's centerline at arc length ``s`` (m)."""
    uv = np.asarray(gt["cables"][cable]["centerline_uv"], float)
    k = int(np.clip(round(s / gt["spacing"]), 1, len(uv) - 2))
    t = uv[min(k + 2, len(uv) - 1)] - uv[max(k - 2, 0)]
    return t / max(float(np.linalg.norm(t)), 1e-9)


def _order_ok(site: Any, x: dict[str, Any], mapping: dict[int, int], gt: dict[str, Any]) -> bool:
    """Whether a matched site has the true upper cable on top; at a self-crossing, whether its
    upper strand runs along the true upper strand (closer in direction than the lower one)."""
    if x["over"] != x["under"]:
        return mapping.get(site.over) == x["over"]
    t = np.asarray(site.tangents[0], float)
    up = abs(float(t @ _strand_tangent(gt, x["over"], x["s_over"])))
    down = abs(float(t @ _strand_tangent(gt, x["over"], x["s_under"])))
    return up > down


def evaluate_image(
    rgb: np.ndarray,
    pred_masks: list[np.ndarray],
    gt: dict[str, Any],
    gt_masks: dict[int, np.ndarray],
    calib: Calibration,
    cfg: GraspCfg | None = None,
) -> dict[str, Any]:
    """Run structure + planning on one image and score it (see the module docstring)."""
    cfg = cfg or GraspCfg()
    t0 = time.perf_counter()
    st, plan = plan_image(rgb, pred_masks, calib, cfg)
    ms = 1000 * (time.perf_counter() - t0)
    mapping = _map_instances(pred_masks, gt_masks)
    h, w = rgb.shape[:2]
    visible = []
    for x in gt["crossings"]:
        c, r = int(round(x["uv"][0])), int(round(x["uv"][1]))
        m = gt_masks.get(x["over"])
        if m is not None and 0 <= r < h and 0 <= c < w and m[r, c]:
            visible.append(x)
    sites = st.sites
    matches: list[tuple[int, int]] = []
    if visible and sites:
        D = np.full((len(visible), len(sites)), 1e6)
        for i, x in enumerate(visible):
            for j, s in enumerate(sites):
                if {mapping.get(s.a), mapping.get(s.b)} == {x["over"], x["under"]}:
                    D[i, j] = float(np.linalg.norm(np.asarray(x["uv"]) - s.uv))
        r_, c_ = linear_sum_assignment(D)
        matches = [(int(i), int(j)) for i, j in zip(r_, c_, strict=True) if D[i, j] <= MATCH_PX]
    ok = [_order_ok(sites[j], visible[i], mapping, gt) for i, j in matches]
    is_self = [visible[i]["over"] == visible[i]["under"] for i, _ in matches]
    ou_ok, n_self = sum(ok), sum(is_self)
    self_ok = sum(o for o, s in zip(ok, is_self, strict=True) if s)
    rec: dict[str, Any] = {
        "seed": gt.get("seed"),
        "n_gt_crossings": len(visible),
        "n_pred_crossings": len(sites),
        "n_matched": len(matches),
        "n_over_under_ok": int(ou_ok),
        "n_self_gt": sum(x["over"] == x["under"] for x in visible),
        "n_self_matched": int(n_self),
        "n_self_ok": int(self_ok),
        "plan": plan.reason,
        "ms": round(ms, 2),
    }
    if plan.ok:
        target = mapping.get(plan.target)
        if target is None:
            rec.update(grasp_valid=False, grasp_why="target_unmatched")
        else:
            ok, why, errs, errs_xy, angs = _check_grasp(plan, target, gt, gt_masks, cfg)
            rec.update(
                grasp_valid=ok,
                grasp_why=why,
                target=target,
                target_reason=plan.target_reason,
                grasp_err_mm=[round(e, 2) for e in errs],
                grasp_err_xy_mm=[round(e, 2) for e in errs_xy],
                tangent_err_deg=[round(a, 2) for a in angs],
            )
    else:
        rec.update(grasp_valid=False, grasp_why=plan.reason)
    return rec


def _load_val(data: Path, seed: int) -> tuple[np.ndarray, dict, dict[int, np.ndarray], list]:
    import cv2

    d = DatasetDir(data)
    img = cv2.imread(str(d.image(seed)), cv2.IMREAD_COLOR)
    if img is None:
        raise SpecError(str(d.image(seed)), "missing or not an image")
    gt = json.loads(d.gt(seed).read_text())
    part = json.loads(d.part(seed).read_text())
    inst = instances_from_coco(part["annotations"])
    return img[..., ::-1].copy(), gt, {i.label: i.mask for i in inst}, inst


def bench_structure(
    data: str | Path,
    out: str | Path,
    masks: str = "gt",
    limit: int | None = None,
    checkpoint: str | None = None,
) -> dict[str, Any]:
    """Score every image of a dataset folder; writes ``structure.<masks>.jsonl`` and adds its
    row to ``structure.summary.json`` (rows of other mask sources are kept).

    Args:
        data: A dataset folder (``images/``, ``parts/``, ``gt/``), normally the val split.
        out: Output folder.
        masks: ``gt`` for the dataset's own masks, or a registered segmenter's name.
        limit: Score at most this many images.
        checkpoint: Segmenter checkpoint (default: the shipped one).
    """
    data = Path(data)
    segmenter = None
    if masks != "gt":
        from cablesort.perception.segmenter import get_segmenter

        segmenter = get_segmenter(masks, checkpoint)
    if not DatasetDir(data).has_gt():
        raise SpecError("--data", f"{data} has no gt/ folder (not a cablesort dataset)")
    out_dir = ensure_writable_dir(out)
    seeds = DatasetDir(data).finished()[:limit]
    cfg = GraspCfg()
    recs = []
    with open(out_dir / f"structure.{masks}.jsonl", "w") as f:
        for seed in seeds:
            try:
                rgb, gt, gt_masks, inst = _load_val(data, seed)
                calib = Calibration(
                    np.asarray(gt["K"]), np.asarray(gt["T_world_cam"]), gt["table_z"]
                )
                pred = [i.mask for i in (segmenter.predict(rgb) if segmenter else inst)]
                rec = evaluate_image(rgb, pred, gt, gt_masks, calib, cfg)
            except (CableSortError, OSError, ValueError, KeyError) as e:
                rec = {"seed": seed, "error": str(e).splitlines()[0] if str(e) else repr(e)}
            recs.append(rec)
            f.write(json.dumps(rec) + "\n")
            f.flush()
    good = [r for r in recs if "error" not in r]
    tp = sum(r["n_matched"] for r in good)
    n_pred = sum(r["n_pred_crossings"] for r in good)
    n_gt = sum(r["n_gt_crossings"] for r in good)
    planned = [r for r in good if "grasp_err_mm" in r]
    errs = [e for r in planned for e in r["grasp_err_mm"]]
    errs_xy = [e for r in planned for e in r["grasp_err_xy_mm"]]
    angs = [a for r in planned for a in r["tangent_err_deg"]]
    why: dict[str, int] = {}
    for r in good:
        why[r["grasp_why"]] = why.get(r["grasp_why"], 0) + 1
    summary = {
        masks: {
            "crossing_precision": round(tp / n_pred, 4) if n_pred else None,
            "crossing_recall": round(tp / n_gt, 4) if n_gt else None,
            "over_under_acc": round(sum(r["n_over_under_ok"] for r in good) / tp, 4)
            if tp
            else None,
            "self_crossing_recall": _ratio(good, "n_self_matched", "n_self_gt"),
            "self_over_under_acc": _ratio(good, "n_self_ok", "n_self_matched"),
            "grasp_valid": round(sum(bool(r["grasp_valid"]) for r in good) / len(good), 4)
            if good
            else None,
            "plan_rate": round(len(planned) / len(good), 4) if good else None,
            "grasp_err_mm": round(float(np.mean(errs)), 2) if errs else None,
            "grasp_err_xy_mm": round(float(np.mean(errs_xy)), 2) if errs_xy else None,
            "tangent_err_deg": round(float(np.mean(angs)), 2) if angs else None,
            "ms_per_image": round(float(np.mean([r["ms"] for r in good])), 2) if good else None,
            "n": len(good),
            "n_errors": len(recs) - len(good),
            "grasp_outcomes": why,
            "hardware": f"{hardware()}, 1 thread (Python)",
            "environment": environment(),
        }
    }
    done = out_dir / "structure.summary.json"
    if done.is_file():  # rows of other mask sources measured before are kept
        with contextlib.suppress(ValueError):
            summary = {**json.loads(done.read_text()), **summary}
    atomic_write_json(done, summary, indent=1)
    return summary


def _ratio(rows: list[dict[str, Any]], num: str, den: str) -> float | None:
    d = sum(r.get(den, 0) for r in rows)
    return round(sum(r.get(num, 0) for r in rows) / d, 4) if d else None


def format_structure(summary: dict[str, Any]) -> str:
    """Plain-text report with the issue's targets."""
    lines = []
    for name, s in summary.items():
        lines.append(f"structure benchmark, masks = {name}, n = {s['n']} images")
        for k, target in (
            ("crossing_precision", None),
            ("crossing_recall", None),
            ("over_under_acc", 0.95),
            ("self_crossing_recall", None),
            ("self_over_under_acc", None),
            ("grasp_valid", 0.95),
            ("plan_rate", None),
            ("grasp_err_mm", None),
            ("grasp_err_xy_mm", None),
            ("tangent_err_deg", None),
            ("ms_per_image", 30.0),
        ):
            t = (
                ""
                if target is None
                else f"   (target {'<=' if k == 'ms_per_image' else '>='} {target})"
            )
            lines.append(f"  {k:<20} {s.get(k)}{t}")
        lines.append(f"  grasp outcomes       {s['grasp_outcomes']}")
    return "\n".join(lines)
