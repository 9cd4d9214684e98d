"""Iterative update operator (paper Eqs. 6 and 7) and convex upsampling.

Three convolutional LSTMs run coarse to fine at 1/16, 1/8 and 1/4 (``t = 1, 2, 3`` of
Eq. 6, at ``1/2^(5-t)``) in every iteration. Each keeps its own hidden state ``h`` and
its own, separate cell state ``C`` (``C_t = f_t * C_{t-1} + i_t * C'_t``,
``h_t = o_t * tanh(C_t)``); the cell state starts at zero, the hidden state at the
context network's tanh output.

Inputs ``x_t`` of the gates ``W * [h_{t-1}, x_t] + b``: the context features of the
level, and the neighbouring levels' hidden states (average-pooled from the finer,
bilinearly resized from the coarser level); at 1/4 (``t = 3``) also the motion features
encoded from the correlation lookup and the current disparity (``x_3 = [x_3, C]``).
Because a convolution is linear in its input, the context part ``W_ctx * context`` is
computed once per forward (:class:`ContextGates`) and added to the gates, which equals
concatenating the context into ``[h_{t-1}, x_t]``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mocha.winograd import WinogradConv2d

State = list[tuple[torch.Tensor, torch.Tensor]]


class ConvLSTMCell(nn.Module):
    """Eq. 6 with 3x3 convolutions: ``(h, C, gate bias, *inputs) -> (h', C')``.

    The four gates are one convolution (:class:`~mocha.winograd.WinogradConv2d`, which
    runs F(2x2, 3x3) on the CPU for these channel counts).

    h, C: ``(B, hidden, H, W)``; ``bias``: ``(B, 4 * hidden, H, W)`` (context part of
    the gates, order f, i, C', o); inputs: maps ``(B, *, H, W)`` whose channels sum to
    ``cin``.
    """

    def __init__(self, hidden: int, cin: int):
        super().__init__()
        self.gates = WinogradConv2d(hidden + cin, 4 * hidden, 3, 1, 1)

    def forward(self, h, c, bias, *inputs):
        z = self.gates(torch.cat((h, *inputs), dim=1)) + bias
        f, i, g, o = z.chunk(4, dim=1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, c


class ContextGates(nn.Module):
    """Context term of the LSTM gates: ``context[i]`` -> ``(B, 4 * hidden[i], ...)``."""

    def __init__(self, context_dims: tuple[int, ...], hidden_dims: tuple[int, ...]):
        super().__init__()
        self.convs = nn.ModuleList(
            nn.Conv2d(c, 4 * h, 3, 1, 1, bias=False)
            for c, h in zip(context_dims, hidden_dims, strict=True)
        )

    def forward(self, context: list[torch.Tensor]) -> list[torch.Tensor]:
        return [conv(x) for conv, x in zip(self.convs, context, strict=True)]


class MotionEncoder(nn.Module):
    """Encodes lookup features ``(B, corr_ch, H, W)`` and disparity ``(B, 1, H, W)``
    into ``(B, dim, H, W)`` (the last channel is the disparity itself)."""

    def __init__(self, corr_ch: int, dim: int):
        super().__init__()
        self.corr = nn.Sequential(
            nn.Conv2d(corr_ch, 64, 1), nn.ReLU(inplace=True),
            nn.Conv2d(64, 64, 3, 1, 1), nn.ReLU(inplace=True),
        )
        self.disp = nn.Sequential(
            nn.Conv2d(1, 64, 7, 1, 3), nn.ReLU(inplace=True),
            nn.Conv2d(64, 64, 3, 1, 1), nn.ReLU(inplace=True),
        )
        self.out = nn.Sequential(nn.Conv2d(128, dim - 1, 3, 1, 1), nn.ReLU(inplace=True))

    def forward(self, corr: torch.Tensor, disp: torch.Tensor) -> torch.Tensor:
        x = self.out(torch.cat((self.corr(corr), self.disp(disp)), dim=1))
        return torch.cat((x, disp), dim=1)


def _pool(x: torch.Tensor) -> torch.Tensor:
    return F.avg_pool2d(x, 3, stride=2, padding=1)


def _resize(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)


class UpdateOperator(nn.Module):
    """One iteration of Eqs. 6-7 over the three levels.

    Args:
        hidden_dims: hidden channels at 1/4, 1/8, 1/16. corr_ch: lookup channels.
        motion_dim: motion feature channels. mask_dim: hidden channels of the
        convex-upsampling mask head. factor: upsampling factor (4).

    ``forward(state, biases, corr, disp)``: ``state`` is ``[(h, C)]`` for 1/4, 1/8,
    1/16; ``biases`` from :class:`ContextGates`; ``corr`` ``(B, corr_ch, H, W)`` and
    ``disp`` ``(B, 1, H, W)`` at 1/4. Returns ``(state, delta)`` with ``delta``
    ``(B, 1, H, W)`` (Eq. 7: ``W_head * h_3 + b_head``, a single 3x3 convolution).
    """

    def __init__(self, hidden_dims: tuple[int, ...], corr_ch: int, motion_dim: int,
                 mask_dim: int = 256, factor: int = 4):
        super().__init__()
        h4, h8, h16 = hidden_dims
        self.motion = MotionEncoder(corr_ch, motion_dim)
        self.lstm16 = ConvLSTMCell(h16, h8)
        self.lstm8 = ConvLSTMCell(h8, h4 + h16)
        self.lstm4 = ConvLSTMCell(h4, motion_dim + h8)
        self.head = nn.Conv2d(h4, 1, 3, 1, 1)
        self.mask = nn.Sequential(
            nn.Conv2d(h4, mask_dim, 3, 1, 1), nn.ReLU(inplace=True),
            nn.Conv2d(mask_dim, 9 * factor**2, 1),
        )
        self.factor = factor

    def forward(self, state: State, biases: list[torch.Tensor], corr: torch.Tensor,
                disp: torch.Tensor) -> tuple[State, torch.Tensor]:
        (h4, c4), (h8, c8), (h16, c16) = state
        h16, c16 = self.lstm16(h16, c16, biases[2], _pool(h8))
        h8, c8 = self.lstm8(h8, c8, biases[1], _pool(h4), _resize(h16, h8))
        motion = self.motion(corr, disp)
        h4, c4 = self.lstm4(h4, c4, biases[0], motion, _resize(h8, h4))
        return [(h4, c4), (h8, c8), (h16, c16)], self.head(h4)

    def upsample(self, disp: torch.Tensor, h4: torch.Tensor) -> torch.Tensor:
        """Convex upsampling: 1/4 disparity ``(B, 1, H, W)`` (1/4-res pixels) and 1/4
        hidden state -> full-resolution disparity ``(B, 1, 4H, 4W)`` in pixels, float32.

        Each output pixel is a convex combination (softmax of the mask head) of the
        3x3 neighbourhood of its coarse pixel, times ``factor``.
        """
        b, _, h, w = disp.shape
        f = self.factor
        mask = (0.25 * self.mask(h4)).float().view(b, 1, 9, f, f, h, w).softmax(dim=2)
        patches = F.unfold(f * disp.float(), 3, padding=1).view(b, 1, 9, 1, 1, h, w)
        up = (mask * patches).sum(dim=2)
        return up.permute(0, 1, 4, 2, 5, 3).reshape(b, 1, f * h, f * w)
