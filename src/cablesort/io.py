"""Small file helpers: reading images, atomic writes and output-folder checks."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from cablesort.errors import OutputError, SpecError

__all__ = [
    "read_rgb",
    "ensure_writable_dir",
    "atomic_write_bytes",
    "atomic_write_json",
    "write_png",
]


def read_rgb(path: str | Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB image; a one-line :class:`SpecError` if missing or not an image."""
    import cv2

    p = Path(path)
    if not p.is_file():
        raise SpecError(str(p), "no such file")
    img = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if img is None or img.ndim != 3:
        raise SpecError(str(p), "not a readable image")
    return np.ascontiguousarray(img[..., ::-1])


def ensure_writable_dir(path: str | Path, field: str = "--out") -> Path:
    """Create ``path`` if needed and check a file can be written in it.

    Raises:
        OutputError: one line naming ``field`` and the reason.
    """
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / f".write-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise OutputError(f"{field}: cannot write to {p}: {e.strerror or e}") from None
    return p


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader never sees a partial file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj: Any, indent: int | None = None) -> None:
    """Atomically write ``obj`` as JSON (sorted keys, so equal objects give equal bytes)."""
    atomic_write_bytes(path, json.dumps(obj, indent=indent, sort_keys=True).encode())


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Atomically write an (H, W, 3) uint8 image as PNG."""
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise OutputError(f"{path}: PNG encoding failed")
    atomic_write_bytes(path, buf.tobytes())


def write_jpg(path: Path, rgb: np.ndarray, quality: int = 90) -> None:
    """Atomically write an (H, W, 3) uint8 image as JPEG (figures: a tenth of a PNG's size)."""
    import cv2

    bgr = np.ascontiguousarray(rgb[..., ::-1])
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise OutputError(f"{path}: JPEG encoding failed")
    atomic_write_bytes(path, buf.tobytes())
