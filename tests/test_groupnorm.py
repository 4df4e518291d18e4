"""``StableGroupNorm``: exact on large channels-last maps on any thread count, the plain
kernel elsewhere, and a drop-in for ``nn.GroupNorm`` (same parameters, same outputs)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from cablesort.perception.groupnorm import StableGroupNorm, stabilise_group_norms


def _norm() -> StableGroupNorm:
    g = StableGroupNorm(4, 8)
    with torch.no_grad():
        g.weight.uniform_(0.5, 1.5)
        g.bias.uniform_(-1.0, 1.0)
    return g


def test_exact_on_a_large_channels_last_map_whatever_the_thread_count():
    torch.manual_seed(0)
    # a full-resolution map whose mean is large against its spread: where one float32 pass
    # of sums (torch's channels-last CPU kernel, 2.13) loses about 0.1 of the output
    x = (torch.randn(1, 8, 480, 640) * 0.5 + 20.0).contiguous(memory_format=torch.channels_last)
    g = _norm()
    ref = F.group_norm(x.double().contiguous(), 4, g.weight.double(), g.bias.double(), g.eps)
    before = torch.get_num_threads()
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            with torch.no_grad():
                y = g(x)
            assert y.is_contiguous(memory_format=torch.channels_last)
            assert (y.double() - ref).abs().max().item() < 1e-4
    finally:
        torch.set_num_threads(before)


def test_contiguous_and_small_maps_take_the_plain_kernel_and_parameters_are_groupnorms():
    torch.manual_seed(1)
    g = _norm()
    plain = nn.GroupNorm(4, 8)
    plain.load_state_dict(g.state_dict())  # same keys and shapes
    for x in (
        torch.randn(2, 8, 30, 40),
        torch.randn(1, 8, 30, 40).contiguous(memory_format=torch.channels_last),
    ):
        with torch.no_grad():
            assert torch.equal(g(x), plain(x))
    net = nn.Sequential(nn.Conv2d(3, 8, 3), nn.GroupNorm(4, 8), nn.ReLU())
    stabilise_group_norms(net)
    assert type(net[1]) is StableGroupNorm and type(net[0]) is nn.Conv2d
