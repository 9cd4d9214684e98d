"""Small convolution building blocks shared by the MoCha-V2 modules, and the switch
between the optimised and the plain formulation of the kernels that have both."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
import torch.nn.functional as F
from torch import nn

_FAST = [True]

#: PyTorch's CPU convolution takes its slow native kernel instead of oneDNN for a batch
#: of one input whose ``size(0) * size(1) * size(2) * size(3)`` is at most this (its
#: heuristic is written for 2D inputs; for a 3D volume it counts batch, channels, depth
#: and height).
NATIVE_CONV_LIMIT = 20480


def fast_kernels() -> bool:
    """Whether the optimised formulations are in use (the default)."""
    return _FAST[0]


@contextmanager
def plain_kernels() -> Iterator[None]:
    """Within the block, every kernel of ``mocha/`` that has an optimised formulation
    (group-wise correlation, motif-feature convolution, 3D convolutions of one volume
    on the CPU, lookup sampling, F(2x2, 3x3) gate convolutions) uses its plain one
    instead. Both give the same values
    up to float rounding; tests compare them."""
    old = _FAST[0]
    _FAST[0] = False
    try:
        yield
    finally:
        _FAST[0] = old


class Conv3d(nn.Conv3d):
    """``nn.Conv3d`` that runs a CPU batch of one volume as a batch of two halves.

    The output depth is split in two halves; each is computed from its own slice of
    the (depth-padded) input, halo included, and the two slices run as one batch of two.
    The values are the same convolution's, up to float rounding. Why: for a batch of one
    small volume (see :data:`NATIVE_CONV_LIMIT`) PyTorch's CPU convolution takes its
    slow native 3D kernel; a batch of two takes oneDNN, measured 3 to 10 times faster
    forward and backward on the hourglass' volumes. Used on the CPU for a batch of one
    when the input is that small or when gradients are needed (oneDNN's backward was
    faster at every size measured); otherwise, and under :func:`plain_kernels`, it is
    ``nn.Conv3d``.
    """

    def _split(self, x: torch.Tensor) -> bool:
        if not (fast_kernels() and x.device.type == "cpu" and x.ndim == 5 and x.shape[0] == 1
                and self.padding_mode == "zeros" and not isinstance(self.padding, str)
                and self.dilation[0] == 1):
            return False
        k, s, p = self.kernel_size[0], self.stride[0], self.padding[0]
        depth = (x.shape[2] + 2 * p - k) // s + 1
        if depth < 2 or depth % 2:
            return False
        grad = torch.is_grad_enabled() and (x.requires_grad or self.weight.requires_grad)
        return grad or x.shape[1] * x.shape[2] * x.shape[3] <= NATIVE_CONV_LIMIT

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self._split(x):
            return super().forward(x)
        k, s, p = self.kernel_size[0], self.stride[0], self.padding[0]
        half = ((x.shape[2] + 2 * p - k) // s + 1) // 2
        span = (half - 1) * s + k
        xp = F.pad(x, (0, 0, 0, 0, p, p))
        pair = torch.cat((xp[:, :, :span], xp[:, :, half * s:half * s + span]))
        y = F.conv3d(pair, self.weight, self.bias, self.stride, (0, *self.padding[1:]),
                     self.dilation, self.groups)
        return torch.cat((y[:1], y[1:]), dim=2)


def conv2d_bn_relu(cin: int, cout: int, kernel: int = 3, stride: int = 1) -> nn.Sequential:
    """``Conv2d(kernel, stride, 'same' padding, no bias) -> BatchNorm2d -> ReLU``."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride, kernel // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def conv3d_bn_lrelu(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """``Conv3d(3x3x3, stride) -> BatchNorm3d -> LeakyReLU(0.1)`` (IGEV's 3D block)."""
    return nn.Sequential(
        Conv3d(cin, cout, 3, stride, 1, bias=False),
        nn.BatchNorm3d(cout),
        nn.LeakyReLU(0.1, inplace=True),
    )


class ResidualBlock(nn.Module):
    """Two 3x3 conv-BN layers with a (projected when needed) identity shortcut.

    ``(B, cin, H, W)`` -> ``(B, cout, H/stride, W/stride)``.
    """

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.body = nn.Sequential(
            conv2d_bn_relu(cin, cout, 3, stride),
            nn.Conv2d(cout, cout, 3, 1, 1, bias=False),
            nn.BatchNorm2d(cout),
        )
        self.skip = (
            nn.Identity()
            if stride == 1 and cin == cout
            else nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))
        )
        self.act = nn.ReLU(inplace=True)

    def forward(self, x):
        return self.act(self.body(x) + self.skip(x))
