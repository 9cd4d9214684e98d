"""F(2x2, 3x3) Winograd convolution (mocha/winograd.py) against PyTorch's direct one."""

import pytest
import torch
import torch.nn.functional as F

from mocha import winograd
from mocha.layers import plain_kernels
from mocha.winograd import WinogradConv2d, kernel_transform, winograd_conv3x3


@pytest.mark.parametrize("shape,out", [((1, 5, 6, 8), 7), ((2, 3, 2, 2), 4),
                                       ((3, 8, 10, 4), 2), ((1, 300, 12, 18), 260)])
def test_winograd_conv_values_and_gradients_equal_conv2d(shape, out, monkeypatch):
    """Values and the gradients of input, weight and bias equal F.conv2d's (batch 1 to 3,
    non-square, one tile, many bands) up to float rounding."""
    monkeypatch.setattr(winograd, "BAND_FLOATS", 1)  # a band per tile row
    torch.manual_seed(0)
    conv = WinogradConv2d(shape[1], out, 3, 1, 1)
    x = torch.randn(shape, requires_grad=True)
    with monkeypatch.context() as m:
        m.setattr(winograd, "MIN_CHANNELS", 1)
        assert conv._winograd(x)
        got = conv(x)
    want = F.conv2d(x, conv.weight, conv.bias, 1, 1)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    grad = torch.randn_like(want)
    params = (x, conv.weight, conv.bias)
    for a, b in zip(torch.autograd.grad(got, params, grad),
                    torch.autograd.grad(want, params, grad), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)


def test_kernels_are_reused_inside_one_block_only(monkeypatch):
    """Inside ``reuse_kernels`` a layer transforms its kernel once, and the backward
    passes of its calls derive the input gradient's transform once; outside, an optimiser
    step's new weight is used by the next call, forward and backward; the flipped
    transform of the input gradient equals the transform of the flipped kernel."""
    monkeypatch.setattr(winograd, "MIN_CHANNELS", 1)
    torch.manual_seed(1)
    conv = WinogradConv2d(4, 6, 3, 1, 1, bias=False)
    x = torch.randn(1, 4, 6, 6, requires_grad=True)
    calls, flips = [], []
    flipped = winograd.flipped_transform
    monkeypatch.setattr(winograd, "kernel_transform",
                        lambda w: calls.append(1) or kernel_transform(w))
    monkeypatch.setattr(winograd, "flipped_transform", lambda u: flips.append(1) or flipped(u))
    with winograd.reuse_kernels():
        torch.autograd.grad(conv(x).sum() + conv(x).square().sum(), x)  # two backwards
        conv(x).sum().backward()
    assert len(calls) == 1 and len(flips) == 1
    torch.optim.SGD(conv.parameters(), lr=0.5).step()
    got = conv(x)
    want = F.conv2d(x, conv.weight, None, 1, 1)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(torch.autograd.grad(got.square().sum(), x)[0],
                               torch.autograd.grad(want.square().sum(), x)[0],
                               rtol=1e-4, atol=1e-4)
    w = conv.weight.detach()
    torch.testing.assert_close(winograd.flipped_transform(kernel_transform(w)),
                               kernel_transform(w.flip(2, 3).transpose(0, 1)))


def test_direct_convolution_where_winograd_does_not_apply(monkeypatch):
    """Odd sizes, strides, fewer channels than MIN_CHANNELS, autocast and plain_kernels
    take nn.Conv2d."""
    conv = WinogradConv2d(winograd.MIN_CHANNELS, winograd.MIN_CHANNELS, 3, 1, 1)
    even = torch.zeros(1, conv.in_channels, 4, 6)
    assert conv._winograd(even)
    assert not conv._winograd(torch.zeros(1, conv.in_channels, 5, 6))
    assert not WinogradConv2d(conv.in_channels, conv.out_channels, 3, 2, 1)._winograd(even)
    assert not WinogradConv2d(8, 8, 3, 1, 1)._winograd(torch.zeros(1, 8, 4, 6))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert not conv._winograd(even)
    with plain_kernels():
        assert not conv._winograd(even)


def test_kernel_transform_reproduces_a_single_tile_by_hand():
    """One 4x4 tile: the 2x2 outputs of B^T d B times G g G^T, through A^T . A, are the
    four 3x3 dot products of the kernel with the tile's windows."""
    torch.manual_seed(2)
    d, g = torch.randn(1, 1, 2, 2), torch.randn(1, 1, 3, 3)
    y = winograd_conv3x3(d, kernel_transform(g))
    padded = F.pad(d, (1, 1, 1, 1))[0, 0]
    by_hand = torch.tensor([[(padded[i:i + 3, j:j + 3] * g[0, 0]).sum() for j in range(2)]
                            for i in range(2)])
    torch.testing.assert_close(y[0, 0], by_hand)
