"""3x3 convolution by Winograd's minimal filtering F(2x2, 3x3) (Lavin and Gray, "Fast
Algorithms for Convolutional Neural Networks", CVPR 2016), for the CPU.

A stride-1, zero-padded 3x3 convolution of ``(B, C, H, W)`` (``H``, ``W`` even) into
``O`` channels computes each 2x2 block of outputs from the 4x4 input tile around it:
``Y = A^T [ sum_c (G g G^T) * (B^T d B) ] A``. The sum over input channels is one matrix
product per tile position (16 of them, ``(O, C) @ (C, B * H/2 * W/2)``), with 16
multiplications per 2x2 block where the direct form needs 36: the products take
16/36 = 0.44 of the direct convolution's multiply-adds, and the input and output
transforms are additions only. The values are the convolution's up to float rounding
(relative error about 1e-6 in float32: the transform matrices hold 0, +-1 and +-1/2
only).

:class:`WinogradConv` is the autograd function: the forward runs F(2x2, 3x3), the
gradient with respect to the input is the same kind of convolution (of the output
gradient with the flipped, transposed kernel) and also runs F(2x2, 3x3), and the weight
and bias gradients come from PyTorch's own convolution backward.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
import torch.nn.functional as F
from torch import nn

from mocha.layers import fast_kernels

#: Fewest input and output channels for which :class:`WinogradConv2d` uses F(2x2, 3x3).
MIN_CHANNELS = 256

#: G of F(2x2, 3x3) (4x3): the kernel transform.
_G = ((1.0, 0.0, 0.0), (0.5, 0.5, 0.5), (0.5, -0.5, 0.5), (0.0, 0.0, 1.0))
#: A^T of F(2x2, 3x3) (2x4): the output transform.
_AT = ((1.0, 1.0, 1.0, 0.0), (0.0, 1.0, -1.0, -1.0))


def kernel_transform(weight: torch.Tensor) -> torch.Tensor:
    """``(O, C, 3, 3)`` kernel -> ``(16, O, C)``: ``G g G^T`` for every (O, C) pair, the
    4x4 result flattened row-major along the first axis."""
    o, c = weight.shape[:2]
    g = weight.new_tensor(_G)
    gg = torch.einsum("ai,bj->abij", g, g).reshape(16, 9)
    return (gg @ weight.reshape(o * c, 9).T).reshape(16, o, c)


def _tile_transform(src: torch.Tensor, dst: torch.Tensor, dim: int) -> None:
    """``B^T`` along ``dim`` of ``src``: the 4-sample windows at stride 2 (``n`` of them,
    ``n = dst.shape[dim + 1]``) -> ``dst[0..3]``, ``(d0 - d2, d1 + d2, d2 - d1, d1 - d3)``
    of every window."""
    n = dst.shape[dim + 1]
    pairs = src.narrow(dim, 0, 2 * n + 2).unflatten(dim, (n + 1, 2))
    even, odd = pairs.select(dim + 1, 0), pairs.select(dim + 1, 1)
    e0, e1 = even.narrow(dim, 0, n), even.narrow(dim, 1, n)
    o0, o1 = odd.narrow(dim, 0, n), odd.narrow(dim, 1, n)
    torch.sub(e0, e1, out=dst[0])
    torch.add(o0, e1, out=dst[1])
    torch.sub(e1, o0, out=dst[2])
    torch.sub(o0, o1, out=dst[3])


#: Floats in a band's largest intermediate in :func:`winograd_conv3x3` (16 x max(C, O)
#: x the band's tile positions): 16 MiB at most, below glibc's largest dynamic mmap
#: threshold (32 MiB), so a band's buffers are reused from the heap instead of being
#: mapped and faulted in at every call (measured best of 1 to 32 MiB on 2 threads).
BAND_FLOATS = 1 << 22


def winograd_conv3x3(x: torch.Tensor, u: torch.Tensor,
                     bias: torch.Tensor | None = None) -> torch.Tensor:
    """``F.conv2d(x, weight, bias, stride=1, padding=1)`` by F(2x2, 3x3), no autograd.

    x: ``(B, C, H, W)`` float, ``H`` and ``W`` even. u: :func:`kernel_transform` of the
    ``(O, C, 3, 3)`` weight, ``(16, O, C)``. bias: ``(O,)`` or ``None``.
    Returns ``(B, O, H, W)``. Runs in bands of whole tile rows (:data:`BAND_FLOATS`).
    """
    b, c, h, w = x.shape
    o = u.shape[1]
    th, tw = h // 2, w // 2
    xp = F.pad(x, (1, 1, 1, 1)).transpose(0, 1)  # (C, B, H + 2, W + 2)
    at = x.new_tensor(_AT)
    a2 = torch.einsum("ai,bj->abij", at, at).reshape(4, 16)
    y = x.new_empty(b, o, th, 2, tw, 2)
    step = max(1, BAND_FLOATS // (16 * max(c, o) * b * tw))
    for i0 in range(0, th, step):
        n = min(step, th - i0)
        rows = x.new_empty(4, c, b, n, w + 2)
        _tile_transform(xp.narrow(2, 2 * i0, 2 * n + 2), rows, 2)
        tiles = x.new_empty(4, 4, c, b, n, tw)  # B^T d B, tile position first
        _tile_transform(rows, tiles.transpose(0, 1), 4)
        m = torch.bmm(u, tiles.view(16, c, b * n * tw))  # (16, O, B * n * tw)
        z = (a2 @ m.view(16, -1)).view(2, 2, o, b, n, tw)
        y[:, :, i0:i0 + n].copy_(z.permute(3, 2, 4, 0, 5, 1))
    y = y.view(b, o, h, w)
    if bias is not None:
        y += bias.view(1, -1, 1, 1)
    return y


#: P of ``G flip(g) = P G g``: flipping a 3x3 kernel permutes the rows of its transform.
_FLIP = (3, 1, 2, 0)


def flipped_transform(u: torch.Tensor) -> torch.Tensor:
    """:func:`kernel_transform` of the flipped, transposed kernel of the input gradient,
    ``weight.flip(2, 3).transpose(0, 1)``, from ``u`` ``(16, O, C)`` of ``weight``:
    a permutation of the 16 positions and a transpose, ``(16, C, O)``."""
    o, c = u.shape[1:]
    p = list(_FLIP)
    return u.view(4, 4, o, c)[p][:, p].transpose(2, 3).reshape(16, c, o)


class KernelTransforms:
    """The transforms of one ``(O, C, 3, 3)`` weight: ``forward``, :func:`kernel_transform`
    ``(16, O, C)``, made at once (no gradient); ``backward``, :func:`flipped_transform`
    ``(16, C, O)`` of the input gradient, made on first use and kept, so the backward
    passes of every call that shares this object derive it once."""

    def __init__(self, weight: torch.Tensor):
        with torch.no_grad():
            self.forward = kernel_transform(weight)
        self._backward: torch.Tensor | None = None

    @property
    def backward(self) -> torch.Tensor:
        if self._backward is None:
            self._backward = flipped_transform(self.forward)
        return self._backward


class WinogradConv(torch.autograd.Function):
    """``F.conv2d(x, weight, bias, 1, 1)`` (3x3, stride 1, padding 1, groups 1) with a
    F(2x2, 3x3) forward and input gradient.

    ``apply(x, weight, bias, kernels)``: ``kernels`` the :class:`KernelTransforms` of
    ``weight`` (passed in so that a caller can reuse them; they receive no gradient).
    ``x`` ``(B, C, H, W)`` with even ``H``, ``W`` -> ``(B, O, H, W)``.
    """

    @staticmethod
    def forward(ctx, x, weight, bias, kernels):
        ctx.save_for_backward(x, weight)
        ctx.has_bias, ctx.kernels = bias is not None, kernels
        return winograd_conv3x3(x, kernels.forward, bias)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        x, weight = ctx.saved_tensors
        grad = grad.contiguous()
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:
            grad_x = winograd_conv3x3(grad, ctx.kernels.backward)
        want_b = ctx.has_bias and ctx.needs_input_grad[2]
        if ctx.needs_input_grad[1] or want_b:
            _, grad_w, grad_b = torch.ops.aten.convolution_backward(
                grad, x, weight, [weight.shape[0]] if ctx.has_bias else None,
                [1, 1], [1, 1], [1, 1], False, [0, 0], 1,
                [False, ctx.needs_input_grad[1], want_b])
        return grad_x, grad_w, grad_b, None


_REUSE: list[dict | None] = [None]


@contextmanager
def reuse_kernels() -> Iterator[None]:
    """Within the block every :class:`WinogradConv2d` makes its :class:`KernelTransforms`
    once and reuses them in every call and in those calls' backward passes (the weights
    cannot change inside one forward: ``MoChaV2.forward`` runs its iterations in this
    block); outside, each call transforms its kernel anew. Nested blocks share the
    outermost one's kernels."""
    if _REUSE[0] is not None:
        yield
        return
    _REUSE[0] = {}
    try:
        yield
    finally:
        _REUSE[0] = None


class WinogradConv2d(nn.Conv2d):
    """``nn.Conv2d`` that runs by F(2x2, 3x3) (:class:`WinogradConv`) where that was
    measured faster: on the CPU, float32 outside autocast, a 3x3 kernel with stride 1,
    zero padding 1, no dilation or groups, even ``H`` and ``W``, and at least
    :data:`MIN_CHANNELS` input and output channels (the LSTM gate convolutions of the
    update operator: 0.4 to 0.7 x the direct convolution's time at 1/4 and 1/8 of
    256x512 and 540x960 on 2 threads; with 128 channels or fewer F(2x2, 3x3) was
    slower, its transforms being a larger share). Otherwise, and under
    :func:`~mocha.layers.plain_kernels`, it is ``nn.Conv2d``. Same parameters and
    state dict as ``nn.Conv2d``; the kernel transform is reused within
    :func:`reuse_kernels`.
    """

    def _winograd(self, x: torch.Tensor) -> bool:
        return (fast_kernels() and x.device.type == "cpu" and x.ndim == 4
                and x.dtype == torch.float32 and self.weight.dtype == torch.float32
                and not torch.is_autocast_enabled("cpu")
                and self.kernel_size == (3, 3) and self.stride == (1, 1)
                and self.padding == (1, 1) and self.dilation == (1, 1) and self.groups == 1
                and self.padding_mode == "zeros"
                and min(self.in_channels, self.out_channels) >= MIN_CHANNELS
                and x.shape[-2] % 2 == 0 and x.shape[-1] % 2 == 0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self._winograd(x):
            return super().forward(x)
        kept = _REUSE[0]
        kernels = kept.get(self) if kept is not None else None
        if kernels is None:
            kernels = KernelTransforms(self.weight)
            if kept is not None:
                kept[self] = kernels
        return WinogradConv.apply(x, self.weight, self.bias, kernels)
