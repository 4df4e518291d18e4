"""The faster inference forms in ``perception.fastops`` compute what the plain torch ops do."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from cablesort.perception.fastops import cat_conv, upsample_bilinear


@pytest.mark.parametrize("channels_last", [False, True])
@pytest.mark.parametrize("shape", [(1, 8, 12, 16), (2, 32, 7, 5), (1, 3, 1, 1)])
def test_upsample_matches_interpolate_at_twice_the_size(shape, channels_last):
    torch.manual_seed(0)
    x = torch.randn(shape)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    size = (2 * shape[2], 2 * shape[3])
    ref = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
    with torch.no_grad():
        out = upsample_bilinear(x, size)
    assert out.shape == ref.shape
    assert torch.allclose(out, ref, atol=1e-6)


def test_upsample_falls_back_where_the_kernel_does_not_apply():
    torch.manual_seed(1)
    x = torch.randn(1, 4, 5, 7)
    with torch.no_grad():  # not twice the size: the plain interpolation, same numbers
        out = upsample_bilinear(x, (11, 13))
    assert torch.equal(out, F.interpolate(x, size=(11, 13), mode="bilinear", align_corners=False))
    x.requires_grad_(True)  # training: the plain op, so its gradient is autograd's own
    upsample_bilinear(x, (10, 14)).sum().backward()
    assert x.grad is not None and x.grad.shape == x.shape


@pytest.mark.parametrize("grad", [False, True])
def test_cat_conv_is_the_convolution_of_the_concatenation(grad):
    torch.manual_seed(2)
    seq = nn.Sequential(nn.Conv2d(10, 6, 3, padding=1, bias=False), nn.GroupNorm(2, 6), nn.ReLU())
    a, b = torch.randn(1, 4, 9, 11), torch.randn(1, 6, 9, 11)
    with torch.set_grad_enabled(grad):
        out = cat_conv(seq, a, b)
        ref = seq(torch.cat([a, b], dim=1))
    assert torch.allclose(out, ref, atol=1e-5)
