"""GroupNorm that keeps its accuracy on channels-last maps on the CPU.

torch's CPU GroupNorm kernel for channels-last input (torch 2.13) gathers each group's mean
and variance in one pass of float32 sums. On a large map whose mean is large against its
spread the variance cancels, by an amount that depends on how many threads split the sums: on
a 672 × 896 photo fastseg's full-resolution GroupNorm was off by up to 10.7 (in its output's
units) on one thread, and the foreground logit by 1.2 (0.10 on two threads), against 2e-5 for
the contiguous kernel. :class:`StableGroupNorm` normalises a channels-last map through the
contiguous kernel instead (a copy there and back), which is exact to float rounding whatever
the thread count. Contiguous input, as in training, goes straight to the plain kernel. The
parameters and ``state_dict`` are ``nn.GroupNorm``'s.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["StableGroupNorm", "stabilise_group_norms"]


class StableGroupNorm(nn.GroupNorm):
    """``nn.GroupNorm`` computed in contiguous memory for a channels-last (B, C, H, W) input;
    the output keeps the input's memory format.

    Only maps of at least ``min_pixels`` pixels take the exact path (the copies cost about 5 ms
    per 8-channel 640 × 480 map on two threads); smaller ones keep the channels-last kernel,
    whose error there stays small (fastseg's foreground logit within 1e-3 of a float64 pass
    with the default, on one thread and on two)."""

    min_pixels: int = 1 << 17

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 4 and x.shape[2] * x.shape[3] >= self.min_pixels and not x.is_contiguous():
            y = F.group_norm(x.contiguous(), self.num_groups, self.weight, self.bias, self.eps)
            return y.contiguous(memory_format=torch.channels_last)
        return F.group_norm(x, self.num_groups, self.weight, self.bias, self.eps)


def stabilise_group_norms(net: nn.Module) -> nn.Module:
    """Make every ``nn.GroupNorm`` of ``net`` a :class:`StableGroupNorm` in place (same
    parameters); returns ``net``."""
    for m in net.modules():
        if type(m) is nn.GroupNorm:
            m.__class__ = StableGroupNorm
    return net
