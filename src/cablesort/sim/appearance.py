"""Table appearance and lighting: procedural textures so segmenters see many backgrounds.

Textures are generated here with numpy from a seed (not MuJoCo's builtin checker only), so the
training data covers dark, light, wood, cloth, printed and noisy tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablesort.errors import SpecError

__all__ = [
    "TABLE_KINDS",
    "BUSY_KINDS",
    "TableSpec",
    "LightSpec",
    "table_texture",
    "sample_table",
    "sample_busy_table",
    "sample_lights",
]

TABLE_KINDS = ("flat", "noise", "wood", "cloth", "checker", "stripes", "blobs")
BUSY_KINDS = ("splatter", "tiles", "text", "photo")
"""Busier tops that only the ``rich`` scenes draw (:func:`sample_busy_table`): paint splatter,
tiles with grout lines, printed text and photo-like multi-scale colour noise, drawn at a finer
texel (2048 px across the top, under 1 mm) so their detail is at the cables' scale."""
BUSY_TEXTURE_SIZE = 2048


@dataclass(frozen=True)
class TableSpec:
    """The table top.

    Attributes:
        size: (half-x, half-y) of the top, m. The top surface is the plane z = 0.
        kind: One of :data:`TABLE_KINDS` or :data:`BUSY_KINDS`.
        rgb1: Primary colour, 3 floats in [0, 1].
        rgb2: Secondary colour (grain, weave, pattern), 3 floats in [0, 1].
        texture_seed: Seed of the procedural texture.
        texrepeat: Texture repeats across the top.
        reflectance: MuJoCo material reflectance, 0..1.
        friction: Sliding friction coefficient of the top.
    """

    size: tuple[float, float] = (0.8, 0.6)
    kind: str = "flat"
    rgb1: tuple[float, float, float] = (0.55, 0.55, 0.55)
    rgb2: tuple[float, float, float] = (0.45, 0.45, 0.45)
    texture_seed: int = 0
    texrepeat: float = 1.0
    reflectance: float = 0.0
    friction: float = 0.8

    def validate(self, name: str = "table") -> None:
        """Raise :class:`SpecError` naming the first impossible field."""
        if self.kind not in TABLE_KINDS + BUSY_KINDS:
            raise SpecError(
                f"{name}.kind", f"must be one of {TABLE_KINDS + BUSY_KINDS}, got {self.kind!r}"
            )
        if min(self.size) <= 0:
            raise SpecError(f"{name}.size", f"half-sizes must be > 0, got {self.size!r}")
        if not 0 <= self.friction < 10:
            raise SpecError(f"{name}.friction", f"must be in [0, 10), got {self.friction!r}")


@dataclass(frozen=True)
class LightSpec:
    """A directional spot light.

    Attributes:
        pos: (3,) position, m.
        dir: (3,) direction.
        diffuse: Diffuse intensity (grey), 0..1.
        castshadow: Whether it casts shadows.
    """

    pos: tuple[float, float, float]
    dir: tuple[float, float, float]
    diffuse: float
    castshadow: bool


def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Value noise in [0, 1], (size, size), from a cells x cells grid upsampled bicubically."""
    import cv2

    grid = rng.uniform(0, 1, (cells, cells)).astype(np.float32)
    return cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def table_texture(table: TableSpec, size: int = 512) -> np.ndarray:
    """Procedural RGB texture of the table top.

    Args:
        table: Appearance parameters.
        size: Texture side, px.

    Returns:
        (size, size, 3) uint8 image.
    """
    if table.kind in BUSY_KINDS:
        return _busy_texture(table, BUSY_TEXTURE_SIZE if size == 512 else size)
    rng = np.random.default_rng(table.texture_seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    kind = table.kind
    if kind == "flat":
        w = 0.03 * _smooth_noise(rng, size, 4)
    elif kind == "noise":
        w = 0.6 * _smooth_noise(rng, size, rng.integers(16, 128)) + 0.4 * rng.uniform(
            0, 1, (size, size)
        ).astype(np.float32)
    elif kind == "wood":
        warp = _smooth_noise(rng, size, 12) * rng.uniform(3.0, 8.0)
        freq = rng.uniform(16, 50)
        w = 0.5 + 0.5 * np.sin(2 * np.pi * (freq * yy + warp))
        w = w**3 * 0.8 + 0.2 * _smooth_noise(rng, size, 96)
    elif kind == "cloth":
        f = rng.integers(80, 180)
        w = 0.5 + 0.25 * np.sin(2 * np.pi * f * xx) * np.sin(2 * np.pi * f * yy)
        w += 0.25 * rng.uniform(0, 1, (size, size)).astype(np.float32)
    elif kind == "checker":
        f = rng.integers(4, 20)
        w = ((np.floor(xx * f) + np.floor(yy * f)) % 2).astype(np.float32)
    elif kind == "stripes":
        f = rng.uniform(6, 40)
        ang = rng.uniform(0, np.pi)
        w = (np.sin(2 * np.pi * f * (np.cos(ang) * xx + np.sin(ang) * yy)) > 0).astype(np.float32)
    else:  # blobs: printed pattern of soft spots
        w = (_smooth_noise(rng, size, rng.integers(8, 24)) > rng.uniform(0.45, 0.6)).astype(
            np.float32
        )
        w = 0.8 * w + 0.2 * _smooth_noise(rng, size, 64)
    w = np.clip(w, 0, 1)[..., None]
    c1 = np.asarray(table.rgb1, np.float32)
    c2 = np.asarray(table.rgb2, np.float32)
    img = (1 - w) * c1 + w * c2
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _random_colours(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) uint8 colours: saturated hues, greys, near-black and near-white mixed."""
    import cv2

    hsv = np.stack(
        [rng.integers(0, 180, n), rng.integers(0, 256, n), rng.integers(20, 256, n)], axis=1
    ).astype(np.uint8)
    rgb = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]
    grey = rng.uniform(size=n) < 0.3
    rgb[grey] = rng.integers(0, 256, (int(grey.sum()), 1))
    return rgb


def _busy_texture(table: TableSpec, size: int) -> np.ndarray:
    """(size, size, 3) uint8 texture of a busy kind (:data:`BUSY_KINDS`)."""
    import cv2

    rng = np.random.default_rng(table.texture_seed)
    c1 = tuple(int(255 * c) for c in table.rgb1)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = c1
    kind = table.kind
    if kind == "splatter":  # drops, flicks and thin trails of several paints
        cols = _random_colours(rng, int(rng.integers(2, 6)))
        for _ in range(int(rng.integers(300, 1500))):
            col = tuple(int(v) for v in cols[rng.integers(len(cols))])
            x, y = rng.integers(0, size, 2)
            r = int(np.clip(rng.lognormal(1.5, 0.8), 1, 60))
            if rng.uniform() < 0.15:  # a flick: a thin curved trail
                ang, n = rng.uniform(0, 2 * np.pi), int(rng.integers(3, 8))
                pts = [(int(x), int(y))]
                for _ in range(n):
                    ang += rng.normal(0, 0.4)
                    step = rng.uniform(10, 50)
                    pts.append(
                        (int(pts[-1][0] + step * np.cos(ang)), int(pts[-1][1] + step * np.sin(ang)))
                    )
                cv2.polylines(
                    img, [np.array(pts, np.int32)], False, col, max(1, r // 4), cv2.LINE_AA
                )
            else:
                cv2.ellipse(
                    img,
                    (int(x), int(y)),
                    (r, max(1, int(r * rng.uniform(0.5, 1)))),
                    float(rng.uniform(0, 180)),
                    0,
                    360,
                    col,
                    -1,
                    cv2.LINE_AA,
                )
    elif kind == "tiles":  # square tiles with grout lines, each tile a little different
        pitch = int(rng.integers(40, 160))
        grout = int(rng.integers(2, 7))
        gcol = np.clip(np.array(table.rgb2) * 255, 0, 255)
        noise = _smooth_noise(rng, size, 64)[..., None]
        img = (img.astype(np.float32) * (0.9 + 0.2 * noise)).clip(0, 255)
        for y0 in range(0, size, pitch):
            for x0 in range(0, size, pitch):
                img[y0 : y0 + pitch, x0 : x0 + pitch] *= rng.uniform(0.9, 1.1)
        img = img.clip(0, 255).astype(np.uint8)
        for k in range(0, size, pitch):
            img[k : k + grout] = gcol
            img[:, k : k + grout] = gcol
    elif kind == "text":  # printed sheets: lines of text in a few sizes and inks
        ink = tuple(int(v) for v in np.clip(np.array(table.rgb2) * 255, 0, 255))
        letters = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789 .,-/"
        y = int(rng.integers(5, 40))
        while y < size:
            scale = float(rng.uniform(0.4, 2.0))
            thick = int(rng.integers(1, 4))
            line = "".join(rng.choice(list(letters), int(rng.integers(20, 120))))
            font = int(
                rng.choice(
                    [
                        cv2.FONT_HERSHEY_SIMPLEX,
                        cv2.FONT_HERSHEY_DUPLEX,
                        cv2.FONT_HERSHEY_COMPLEX,
                        cv2.FONT_HERSHEY_PLAIN,
                    ]
                )
            )
            cv2.putText(
                img, line, (int(rng.integers(-50, 40)), y), font, scale, ink, thick, cv2.LINE_AA
            )
            y += int(30 * scale + rng.integers(4, 40))
    else:  # photo: colour noise at several scales, as a cluttered photo print
        cols = _random_colours(rng, 4).astype(np.float32)
        acc = np.zeros((size, size, 3), np.float32)
        wsum = 0.0
        for cells in (4, 16, 64, 256):
            w = rng.uniform(0.3, 1.0)
            idx = _smooth_noise(rng, size, cells)
            a = cols[(idx * 3.999).astype(int)]
            acc += w * a
            wsum += w
        img = (acc / wsum + rng.normal(0, 8, (size, size, 3))).clip(0, 255).astype(np.uint8)
    return img


def sample_busy_table(rng: np.random.Generator, size: tuple[float, float]) -> TableSpec:
    """A random busy table top (:data:`BUSY_KINDS`), for the ``rich`` scenes."""
    kind = str(rng.choice(BUSY_KINDS))
    base = np.clip(rng.uniform(0.05, 0.95) + rng.normal(0, 0.12, 3), 0, 1)
    if kind == "text":  # paper with ink
        base = np.clip(rng.uniform(0.75, 1.0) + rng.normal(0, 0.03, 3), 0, 1)
        second = np.clip(rng.uniform(0, 0.3) + rng.normal(0, 0.05, 3), 0, 1)
    else:
        second = rng.uniform(0, 1, 3)
    return TableSpec(
        size=size,
        kind=kind,
        rgb1=tuple(float(c) for c in base),
        rgb2=tuple(float(c) for c in second),
        texture_seed=int(rng.integers(0, 2**31)),
        texrepeat=1.0,
        reflectance=float(rng.uniform(0.0, 0.1)),
        friction=float(rng.uniform(0.5, 0.9)),
    )


def sample_table(rng: np.random.Generator, size: tuple[float, float]) -> TableSpec:
    """A random table appearance: dark, light, wood, cloth, printed, noisy."""
    kind = str(rng.choice(TABLE_KINDS))
    v = rng.uniform(0.05, 0.95)
    base = np.clip(v + rng.normal(0, 0.12, 3), 0, 1)
    if kind == "wood":
        base = np.array([0.55, 0.38, 0.22]) * rng.uniform(0.5, 1.5)
    second = np.clip(base * rng.uniform(0.5, 1.5) + rng.normal(0, 0.1, 3), 0, 1)
    if kind in ("checker", "stripes", "blobs") and rng.uniform() < 0.5:
        second = rng.uniform(0, 1, 3)
    return TableSpec(
        size=size,
        kind=kind,
        rgb1=tuple(float(c) for c in np.clip(base, 0, 1)),
        rgb2=tuple(float(c) for c in second),
        texture_seed=int(rng.integers(0, 2**31)),
        texrepeat=1.0,  # one image over the whole top: procedural textures do not tile
        reflectance=float(rng.uniform(0.0, 0.15)),
        friction=float(rng.uniform(0.5, 0.9)),
    )


def sample_lights(rng: np.random.Generator) -> tuple[LightSpec, ...]:
    """One to three spot lights above the table, at random places and intensities."""
    lights = []
    for i in range(int(rng.integers(1, 4))):
        r = rng.uniform(0.2, 1.0)
        a = rng.uniform(0, 2 * np.pi)
        pos = np.array([r * np.cos(a), r * np.sin(a), rng.uniform(0.8, 2.0)])
        target = np.r_[rng.uniform(-0.15, 0.15, 2), 0.0]
        d = target - pos
        d /= np.linalg.norm(d)
        lights.append(
            LightSpec(
                pos=tuple(float(c) for c in pos),
                dir=tuple(float(c) for c in d),
                diffuse=float(rng.uniform(0.25, 0.6) / (1 + 0.5 * i)),
                castshadow=bool(i == 0 or rng.uniform() < 0.3),
            )
        )
    return tuple(lights)
