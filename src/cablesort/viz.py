"""Pictures for people: instance-mask overlays with centerlines and crossings (over/under)."""

from __future__ import annotations

import colorsys

import cv2
import numpy as np

from cablesort.dataset.groundtruth import Centerline, Crossing

__all__ = ["instance_colours", "overlay_instances", "put_title", "grid"]


def _text(
    bgr: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.45, thickness: int = 1
) -> None:
    """White text with a black outline (in place; the same in RGB and BGR)."""
    for colour, th in (((0, 0, 0), thickness + 2), ((255, 255, 255), thickness)):
        cv2.putText(bgr, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, th, cv2.LINE_AA)


def put_title(img: np.ndarray, title: str, scale: float = 0.7) -> None:
    """Write ``title`` in the bottom-left corner of an (H, W, 3) uint8 image, in place."""
    _text(img, title, (8, img.shape[0] - 10), scale, thickness=2)


def grid(tiles: list[np.ndarray], cols: int = 3) -> np.ndarray:
    """Tiles (equal (h, w, 3) shapes) in rows of ``cols``, padded with black."""
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // cols)
    out = np.zeros((rows * h, min(cols, len(tiles)) * w, 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        out[r * h : (r + 1) * h, c * w : (c + 1) * w] = t
    return out


def _mark_crossing(
    bgr: np.ndarray,
    uv: np.ndarray,
    direction: np.ndarray | None,
    colour: tuple[int, int, int],
    label: str,
) -> None:
    """A white ring at a crossing, a bar along the upper cable in its colour, and a label."""
    p = tuple(int(v) for v in np.rint(uv))
    cv2.circle(bgr, p, 9, (255, 255, 255), 2, cv2.LINE_AA)
    if direction is not None:
        d = direction / (np.linalg.norm(direction) + 1e-9) * 11
        p0 = tuple(int(v) for v in np.rint(uv - d))
        p1 = tuple(int(v) for v in np.rint(uv + d))
        cv2.line(bgr, p0, p1, (255, 255, 255), 5, cv2.LINE_AA)
        cv2.line(bgr, p0, p1, colour, 3, cv2.LINE_AA)
    _text(bgr, label, (p[0] + 10, p[1] - 8), 0.42)


def instance_colours(n: int) -> np.ndarray:
    """(n, 3) uint8 well-separated RGB colours."""
    cols = [colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.85, 1.0) for i in range(n)]
    return (np.array(cols).reshape(-1, 3) * 255).astype(np.uint8)


def overlay_instances(
    rgb: np.ndarray,
    seg: np.ndarray,
    lines: list[Centerline] | None = None,
    crossings: list[Crossing] | None = None,
    alpha: float = 0.55,
) -> np.ndarray:
    """Blend instance masks over an image and draw centerlines and crossings.

    Each crossing is a white ring with a short bar along the *over* cable's direction in that
    cable's colour, and the label ``over/under`` (cable indices).

    Args:
        rgb: (H, W, 3) uint8 image.
        seg: (H, W) int instance index per pixel, -1 for background.
        lines: Centerlines to draw (visible points solid, hidden points as dots).
        crossings: Crossings to mark.
        alpha: Mask opacity.

    Returns:
        (H, W, 3) uint8 overlay.
    """
    n = int(seg.max()) + 1 if seg.size else 0
    cols = instance_colours(max(n, 1))
    out = rgb.astype(np.float32).copy()
    fg = seg >= 0
    out[fg] = (1 - alpha) * out[fg] + alpha * cols[seg[fg]]
    out = out.astype(np.uint8)
    bgr = np.ascontiguousarray(out[..., ::-1])
    for line in lines or []:
        c = tuple(int(v) for v in cols[line.cable % len(cols)][::-1])
        pts = np.rint(line.uv).astype(np.int32)
        for k in range(len(pts) - 1):
            if line.visible[k] and line.visible[k + 1]:
                cv2.line(bgr, tuple(pts[k]), tuple(pts[k + 1]), (0, 0, 0), 3, cv2.LINE_AA)
                cv2.line(bgr, tuple(pts[k]), tuple(pts[k + 1]), c, 1, cv2.LINE_AA)
            elif k % 2 == 0:
                cv2.circle(bgr, tuple(pts[k]), 1, c, -1)
    for x in crossings or []:
        over = next((ln for ln in lines or [] if ln.cable == x.over), None)
        direction = None
        if over is not None:
            k = int(np.argmin(np.linalg.norm(over.uv - x.uv, axis=1)))
            direction = over.uv[min(k + 3, len(over.uv) - 1)] - over.uv[max(k - 3, 0)]
        c = tuple(int(v) for v in cols[x.over % len(cols)][::-1])
        _mark_crossing(bgr, x.uv, direction, c, f"{x.over}/{x.under}")
    return np.ascontiguousarray(bgr[..., ::-1])


def overlay_plan(rgb: np.ndarray, structure, plan, alpha: float = 0.45) -> np.ndarray:
    """Fig. 3-style picture: masks, centerlines, crossings (over/under), grasp points, tangents.

    Yellow circles mark the grasp points and red segments their tangents; each crossing is a
    ring with a bar in the colour of the cable on top and the label ``over/under``.

    Args:
        rgb: (H, W, 3) uint8 image.
        structure: :class:`cablesort.structure.Structure` (with its masks).
        plan: :class:`cablesort.grasp.GraspPlan`, or None (no calibration: nothing planned).
        alpha: Mask opacity.
    """
    n = len(structure.masks)
    cols = instance_colours(max(n, 1))
    out = rgb.astype(np.float32).copy()
    for i, m in enumerate(structure.masks):
        out[m] = (1 - alpha) * out[m] + alpha * cols[i]
    bgr = np.ascontiguousarray(out.astype(np.uint8)[..., ::-1])
    for g in structure.graphs:
        c = tuple(int(v) for v in cols[g.instance][::-1])
        for seg in g.segments:
            pts = np.rint(seg.uv).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(bgr, [pts], False, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.polylines(bgr, [pts], False, c, 1, cv2.LINE_AA)
        for e in g.endpoints:
            if e.kind == "free":
                cv2.circle(bgr, tuple(int(v) for v in np.rint(e.uv)), 3, c, -1, cv2.LINE_AA)
    for s in structure.sites:
        k = 0 if s.over == s.a else 1
        c = tuple(int(v) for v in cols[s.over][::-1])
        _mark_crossing(bgr, s.uv, s.tangents[k], c, f"{s.over}/{s.under}")
    if plan is None:
        return np.ascontiguousarray(bgr[..., ::-1])
    if plan.ok:
        for q in range(2):
            p = plan.uv[q]
            t = plan.tangent_uv[q] * 18
            a = tuple(int(v) for v in np.rint(p - t))
            b = tuple(int(v) for v in np.rint(p + t))
            cv2.line(bgr, a, b, (0, 0, 255), 3, cv2.LINE_AA)
            cv2.circle(bgr, tuple(int(v) for v in np.rint(p)), 8, (0, 255, 255), 2, cv2.LINE_AA)
        msg = f"target {plan.target} ({plan.target_reason}), {100 * plan.separation:.1f} cm apart"
    else:
        msg = f"no grasp: {plan.reason}"
    (tw, th), _ = cv2.getTextSize(msg, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    cv2.rectangle(bgr, (4, 4), (12 + tw, 10 + th + 4), (0, 0, 0), -1)
    cv2.putText(
        bgr, msg, (8, 8 + th), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
    )
    return np.ascontiguousarray(bgr[..., ::-1])
