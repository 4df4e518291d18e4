"""Faster CPU forms of two torch operations in fastseg's forward pass, with the same outputs.

* :func:`upsample_bilinear`: an exact ×2 bilinear upsampling of a map with few channels is a
  fixed depthwise transposed convolution (kernel ``[1, 3, 3, 1] / 4`` per axis) of the map with
  its border repeated once. oneDNN runs that about 4× faster than ``F.interpolate`` for the
  8-channel map that fastseg upsamples to full resolution (5.1 → 1.3 ms at 640×480, 2 threads).
* :func:`cat_conv`: a 3×3 convolution of a channel concatenation, computed as the sum of the
  convolution's halves, without the concatenated copy.

Both agree with the plain operations to float rounding (tested). They are used where no
gradient is recorded: training keeps the plain operations.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["upsample_bilinear", "cat_conv"]

# above this many channels F.interpolate is as fast or faster (measured at 64 / 96 / 160)
_MAX_CHANNELS = 48
_KERNELS: dict[tuple[int, torch.dtype, torch.device, bool], torch.Tensor] = {}


def _kernel(x: torch.Tensor) -> torch.Tensor:
    """The (C, 1, 4, 4) ×2 bilinear kernel for ``x``'s channels, dtype, device and layout."""
    cl = x.is_contiguous(memory_format=torch.channels_last)
    key = (x.shape[1], x.dtype, x.device, cl)
    if key not in _KERNELS:
        k = torch.tensor([0.25, 0.75, 0.75, 0.25], dtype=x.dtype, device=x.device)
        w = (k[:, None] * k[None, :]).expand(x.shape[1], 1, 4, 4).contiguous()
        _KERNELS[key] = w.contiguous(memory_format=torch.channels_last) if cl else w
    return _KERNELS[key]


def upsample_bilinear(x: torch.Tensor, size: tuple[int, int] | torch.Size) -> torch.Tensor:
    """``F.interpolate(x, size, mode="bilinear", align_corners=False)`` of a (B, C, h, w) map.

    Where ``size`` is exactly (2h, 2w), C is small and no gradient is recorded, the result is
    computed as a depthwise transposed convolution: with ``align_corners=False`` output pixel
    2i takes ``x[i-1] / 4 + 3 x[i] / 4`` and 2i + 1 takes ``3 x[i] / 4 + x[i+1] / 4`` along each
    axis, with the border pixel repeated (the clamp of the source coordinate).

    Returns:
        (B, C, size[0], size[1]).
    """
    h, w = x.shape[-2:]
    if (
        tuple(size) != (2 * h, 2 * w)
        or x.shape[1] > _MAX_CHANNELS
        or torch.is_grad_enabled()
        or not x.is_floating_point()
    ):
        return F.interpolate(x, size=tuple(size), mode="bilinear", align_corners=False)
    padded = F.pad(x, (1, 1, 1, 1), mode="replicate")
    # transposed output of the padded map is 2(h + 2) + 2 px; padding 3 keeps the middle 2h
    return F.conv_transpose2d(padded, _kernel(x), stride=2, padding=3, groups=x.shape[1])


def cat_conv(seq: nn.Sequential, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``seq(torch.cat([a, b], dim=1))`` for a ``seq`` that starts with a bias-free 3×3
    convolution, computed as the sum of that convolution's halves over ``a`` and ``b``: the same
    function and weights, without the concatenated copy (network forward at 640×480, median
    of 80 interleaved calls: 61 → 58 ms on 2 threads, 132 → 125 ms on 1)."""
    conv = seq[0]
    na = a.shape[1]
    w = conv.weight
    cl = torch.channels_last if a.is_contiguous(memory_format=torch.channels_last) else None
    wa, wb = w[:, :na], w[:, na:]
    if cl is not None:  # a sliced channels-last weight would take a slow convolution path
        wa, wb = wa.contiguous(memory_format=cl), wb.contiguous(memory_format=cl)
    y = F.conv2d(a, wa, padding=conv.padding)
    if torch.is_grad_enabled():
        y = y + F.conv2d(b, wb, padding=conv.padding)
    else:  # no autograd graph to keep: add in place, one full-size buffer fewer
        y += F.conv2d(b, wb, padding=conv.padding)
    return seq[1:](y)
