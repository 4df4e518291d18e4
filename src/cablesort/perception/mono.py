"""Monochrome images: turning an RGB image grey, as a monochrome camera gives it, and telling
whether an image already is (torch-free: the robustness bench and fastseg share it)."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["to_mono", "is_mono"]


def to_mono(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB → the same shape and dtype with every channel its luma (OpenCV's
    ITU-R BT.601 weights), as a monochrome camera would give it."""
    return cv2.cvtColor(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB)


def is_mono(rgb: np.ndarray, tol: int = 3) -> bool:
    """Whether an (H, W, 3) uint8 image is monochrome: on every 4th row and column its three
    channels differ by at most ``tol`` grey levels (a grey JPEG decoded to RGB stays within
    that)."""
    s = rgb[::4, ::4].astype(np.int16)
    return bool(np.abs(s[..., 0] - s[..., 1]).max(initial=0) <= tol) and bool(
        np.abs(s[..., 1] - s[..., 2]).max(initial=0) <= tol
    )
