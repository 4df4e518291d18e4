"""Things on the table that are not cables: boxes, a keyboard-like slab of keys, printed paper
sheets and rolls (tape, tool handles), for the ``rich`` scenes.

They are static geoms (the cables collide with them), placed where no cable's rest shape lies,
inside the camera's usual view. The segmentation ground truth shows cables only, so every
distractor pixel is background: a segmenter must learn to leave them out.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["KINDS", "DistractorSpec", "sample_distractors", "add_distractors", "paper_texture"]

KINDS = ("box", "keyboard", "paper", "roll")


@dataclass(frozen=True)
class DistractorSpec:
    """One object on the table.

    Attributes:
        kind: One of :data:`KINDS`.
        xy: (2,) centre on the table, m.
        yaw: Rotation about the vertical, rad.
        size: Half extents (x, y, z), m (a roll: radius, half length, unused).
        rgba: Colour.
        seed: Seed of its texture (paper print, key labels).
    """

    kind: str
    xy: tuple[float, float]
    yaw: float
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    seed: int = 0


def _footprint(d: DistractorSpec) -> float:
    """Radius (m) of a disc around its centre that holds its footprint."""
    return float(np.hypot(d.size[0], d.size[1]))


def sample_distractors(
    rng: np.random.Generator,
    n: int,
    cable_xy: np.ndarray,
    region: tuple[float, float] = (0.3, 0.22),
    clearance: float = 0.02,
) -> tuple[DistractorSpec, ...]:
    """Up to ``n`` objects placed in ``|x| < region[0]``, ``|y| < region[1]`` (m) whose
    footprints keep ``clearance`` (m) from every cable rest-shape point ``cable_xy`` (k, 2)."""
    out: list[DistractorSpec] = []
    for _ in range(n):
        kind = str(rng.choice(KINDS))
        if kind == "box":
            size = (rng.uniform(0.02, 0.06), rng.uniform(0.02, 0.05), rng.uniform(0.01, 0.03))
            rgba = (*rng.uniform(0.1, 0.9, 3), 1.0)
        elif kind == "keyboard":
            size = (rng.uniform(0.08, 0.14), rng.uniform(0.04, 0.06), 0.008)
            rgba = (*(np.full(3, rng.uniform(0.05, 0.3))), 1.0)
        elif kind == "paper":
            size = (rng.uniform(0.05, 0.10), rng.uniform(0.04, 0.07), 0.0005)
            rgba = (*(np.full(3, rng.uniform(0.85, 1.0))), 1.0)
        else:
            size = (rng.uniform(0.008, 0.03), rng.uniform(0.02, 0.06), 0.0)
            rgba = (*rng.uniform(0.1, 0.9, 3), 1.0)
        for _try in range(20):
            xy = rng.uniform(-1, 1, 2) * np.asarray(region)
            d = DistractorSpec(
                kind,
                (float(xy[0]), float(xy[1])),
                float(rng.uniform(0, np.pi)),
                tuple(float(v) for v in size),
                tuple(float(v) for v in rgba),
                int(rng.integers(1 << 30)),
            )
            far_cables = (
                not len(cable_xy)
                or np.linalg.norm(cable_xy - xy, axis=1).min() > _footprint(d) + clearance
            )
            far_others = all(
                np.hypot(*(np.array(o.xy) - xy)) > _footprint(o) + _footprint(d) for o in out
            )
            if far_cables and far_others:
                out.append(d)
                break
    return tuple(out)


def paper_texture(seed: int, size: int = 256) -> np.ndarray:
    """(size, size, 3) uint8: lines of dark print on white, like a label or a page."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((size, size, 3), 245, np.uint8)
    y = int(rng.integers(12, 30))
    while y < size - 8:
        x = int(rng.integers(6, 30))
        while x < size - 20:
            word = "".join(
                rng.choice(list("abcdefghijklmnopqrstuvwxyz0123456789"), rng.integers(2, 8))
            )
            cv2.putText(img, word, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (30, 30, 30), 1)
            x += 8 * len(word) + int(rng.integers(6, 14))
        y += int(rng.integers(12, 22))
    return img


def add_distractors(spec: mujoco.MjSpec, distractors: tuple[DistractorSpec, ...]) -> None:
    """Add the objects to a scene spec as static world geoms (names ``distractor<i>_*``)."""
    for i, d in enumerate(distractors):
        quat = [float(np.cos(d.yaw / 2)), 0.0, 0.0, float(np.sin(d.yaw / 2))]
        name = f"distractor{i}"
        if d.kind == "roll":
            r, half = d.size[0], d.size[1]
            # lying on the table: its axis horizontal
            R = np.array(
                [[np.cos(d.yaw), -np.sin(d.yaw), 0], [np.sin(d.yaw), np.cos(d.yaw), 0], [0, 0, 1]]
            )
            axis = R @ np.array([1.0, 0.0, 0.0])
            c = np.array([*d.xy, r])
            spec.worldbody.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                fromto=[*(c - half * axis), *(c + half * axis)],
                size=[r, 0, 0],
                rgba=list(d.rgba),
            )
            continue
        geom = spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(d.size),
            pos=[*d.xy, d.size[2]],
            quat=quat,
            rgba=list(d.rgba),
        )
        if d.kind == "paper":
            img = paper_texture(d.seed)
            tex = spec.add_texture(
                name=f"{name}_tex",
                type=mujoco.mjtTexture.mjTEXTURE_2D,
                width=img.shape[1],
                height=img.shape[0],
                nchannel=3,
            )
            tex.data = img.tobytes()
            mat = spec.add_material(name=f"{name}_mat")
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}_tex"
            geom.material = f"{name}_mat"
            geom.rgba = [1, 1, 1, 1]
        elif d.kind == "keyboard":  # a grid of keys on the slab
            rng = np.random.default_rng(d.seed)
            kx, ky = 0.009, 0.009
            nx, ny = int(d.size[0] // (kx + 0.002)), int(d.size[1] // (ky + 0.002))
            grey = float(rng.uniform(0.15, 0.9))
            cy, sy = np.cos(d.yaw), np.sin(d.yaw)
            for a in range(nx):
                for b in range(ny):
                    lx = (a - (nx - 1) / 2) * 2 * (kx + 0.002)
                    ly = (b - (ny - 1) / 2) * 2 * (ky + 0.002)
                    spec.worldbody.add_geom(
                        name=f"{name}_key{a}_{b}",
                        type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[kx, ky, 0.003],
                        pos=[
                            d.xy[0] + cy * lx - sy * ly,
                            d.xy[1] + sy * lx + cy * ly,
                            2 * d.size[2] + 0.003,
                        ],
                        quat=quat,
                        rgba=[grey, grey, grey, 1],
                        contype=0,
                        conaffinity=0,
                    )
