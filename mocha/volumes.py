"""Cost volumes: group-wise correlation, Motif Channel Correlation Volume (Eqs. 4-5),
geometry encoding volume with 3D aggregation, initial disparity (Eq. 10) and the
multi-level lookup of the update operator.

All volumes live at 1/4 resolution; disparities here are in 1/4-resolution pixels, and
the disparity axis has ``D = max_disp // 4`` levels ``0 .. D-1``. With the project's
convention (left disparity positive, ``x1 = x0 - d``) the right feature matched with
left column ``w`` at disparity ``d`` is at column ``w - d`` (the paper writes
``w + d`` with the opposite sign convention); columns with ``w - d < 0`` are zero.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mocha.layers import Conv3d, conv3d_bn_lrelu, fast_kernels
from mocha.mcga import MotifCorrelationGraph


def groupwise_correlation(fl: torch.Tensor, fr: torch.Tensor, levels: int,
                          groups: int) -> torch.Tensor:
    """Group-wise correlation ``Cg`` (Eq. 5, first line).

    fl, fr: ``(B, Nc, H, W)``. Returns ``(B, Ng, levels, H, W)`` with
    ``Cg[b, g, d, h, w] = mean_{c in group g} fl[b, c, h, w] * fr[b, c, h, w - d]``.

    Computed as one batched matrix product per image row and group: with the right
    features mirrored along the width and zero-padded on the right by ``levels - 1``
    columns (``R[j] = fr[W - 1 - j]``), ``A = (fl / n)^T R`` ``(W, W + levels - 1)`` and
    ``Cg[d, w] = A[w, W - 1 - w + d]``, a band of ``A`` read by one strided view (zero
    where ``w - d < 0``: the padding), in the inputs' dtype also under autocast. Under
    :func:`~mocha.layers.plain_kernels` it is :func:`groupwise_correlation_plain` (one
    shifted product per disparity).
    """
    if not fast_kernels():
        return groupwise_correlation_plain(fl, fr, levels, groups)
    b, nc, h, w = fl.shape
    n = nc // groups
    length = w + levels - 1
    left = (fl / n).reshape(b, groups, n, h, w).permute(0, 1, 3, 4, 2)
    right = F.pad(fr.flip(-1), (0, levels - 1)).reshape(b, groups, n, h, length)
    with torch.autocast(device_type=fl.device.type, enabled=False):  # the inputs' dtype
        prod = torch.matmul(left, right.transpose(2, 3)).contiguous()  # (B, Ng, H, W, L)
    st = prod.stride()
    band = prod.as_strided((b, groups, h, w, levels), (st[0], st[1], st[2], st[3] - 1, 1),
                           prod.storage_offset() + w - 1)
    return band.permute(0, 1, 4, 2, 3).contiguous()


def groupwise_correlation_plain(fl: torch.Tensor, fr: torch.Tensor, levels: int,
                                groups: int) -> torch.Tensor:
    """:func:`groupwise_correlation` as written: one shifted product per disparity."""
    b, nc, h, w = fl.shape
    n = nc // groups
    slices = []
    for d in range(min(levels, w)):
        prod = (fl[..., d:] * fr[..., : w - d]).reshape(b, groups, n, h, w - d).mean(dim=2)
        slices.append(F.pad(prod, (d, 0)))
    vol = torch.stack(slices, dim=2)
    return F.pad(vol, (0, 0, 0, 0, 0, levels - vol.shape[2]))


class MotifVolume(nn.Module):
    """Motif Channel Correlation Volume ``Cc`` (Eq. 4) and the combined volume (Eq. 5).

    Args:
        groups: ``Ng``. levels: ``D``.
        mcg: the :class:`~mocha.mcga.MotifCorrelationGraph`; ``None`` disables the motif
            volume (ablation ``motif="none"``: the output is ``Cg`` with ``Ng`` channels).
        cc_conv: ``"feature"``: Eq. 4's 3DConv is one 3x3x3 convolution (shared by both
            views) over (channel, row, column) of each group of motif features,
            ``(B*Ng, 1, Nc/Ng, H, W)``, followed by the group-wise inner product.
            ``"volume"``: the group-wise inner product of the motif features, followed by
            a 3x3x3 convolution of the ``(B, Ng, D, H, W)`` volume.
        combine: ``"sum"``: ``C = sum_g Cg * Cc``, ``(B, 1, D, H, W)`` (Eq. 5 as
            written). ``"group"``: ``C = Cg * Cc``, ``(B, Ng, D, H, W)``.

    ``forward(fl, fr)`` with 1/4 features ``(B, Nc, H, W)`` -> ``C``;
    :attr:`out_channels` is its channel count. The inner products are taken in float32
    (under autocast only the 3D convolution runs in reduced precision), so products of
    large features cannot overflow fp16.
    """

    def __init__(self, groups: int, levels: int, mcg: MotifCorrelationGraph | None,
                 cc_conv: str = "feature", combine: str = "sum"):
        super().__init__()
        self.groups, self.levels, self.mcg = groups, levels, mcg
        self.cc_conv, self.combine = cc_conv, combine
        if mcg is not None:
            chans = 1 if cc_conv == "feature" else groups
            self.conv = Conv3d(chans, chans, 3, 1, 1)
        self.out_channels = 1 if mcg is not None and combine == "sum" else groups

    def _feature_conv(self, f: torch.Tensor) -> torch.Tensor:
        """Eq. 4's 3DConv of each group of ``f`` ``(B, Nc, H, W)`` over (channel, row,
        column), zero-padded.

        Computed as a 2D convolution of each group's ``n = Nc/Ng`` channels with a
        banded ``(n, n, 3, 3)`` kernel (output channel ``c`` takes input channels
        ``c - 1, c, c + 1`` with the 3D kernel's three depth slices): the same sums,
        on oneDNN instead of a one-channel 3D convolution (about 50 times faster on
        the CPU). Under :func:`~mocha.layers.plain_kernels`: the 3D convolution.
        """
        b, nc, h, w = f.shape
        n = nc // self.groups
        if not fast_kernels():
            x = f.reshape(b * self.groups, 1, n, h, w)
            return F.conv3d(x, self.conv.weight, self.conv.bias, 1, 1).reshape(b, nc, h, w)
        weight = self.conv.weight[0, 0]  # (depth, 3, 3)
        shifts = torch.stack([torch.ones(n - abs(k - 1), dtype=f.dtype, device=f.device)
                              .diag(k - 1) for k in range(3)])
        band = torch.einsum("kij,kab->ijab", shifts, weight.to(f.dtype))
        bias = self.conv.bias.to(f.dtype).expand(n)
        x = f.reshape(b * self.groups, n, h, w)
        return F.conv2d(x, band, bias, 1, 1).reshape(b, nc, h, w)

    def forward(self, fl: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        fl, fr = fl.float(), fr.float()
        cg = groupwise_correlation(fl, fr, self.levels, self.groups)
        if self.mcg is None:
            return cg
        ml, mr = self.mcg(fl), self.mcg(fr)
        if self.cc_conv == "feature":
            cc = groupwise_correlation(self._feature_conv(ml), self._feature_conv(mr),
                                       self.levels, self.groups)
        else:
            cc = self.conv(groupwise_correlation(ml, mr, self.levels, self.groups))
        c = cg * cc
        return c.sum(dim=1, keepdim=True) if self.combine == "sum" else c


class FeatureAttention(nn.Module):
    """Excite a cost volume ``(B, C, D, H, W)`` with ``sigmoid(conv(feature))``
    from an image feature ``(B, F, H, W)`` of the same resolution (IGEV)."""

    def __init__(self, vol_dim: int, feat_dim: int):
        super().__init__()
        self.att = nn.Sequential(
            nn.Conv2d(feat_dim, max(feat_dim // 2, vol_dim), 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(max(feat_dim // 2, vol_dim), vol_dim, 1),
        )

    def forward(self, vol: torch.Tensor, feat: torch.Tensor) -> torch.Tensor:
        return vol * torch.sigmoid(self.att(feat)).unsqueeze(2)


class GeometryEncoding(nn.Module):
    """IGEV-style geometry encoding volume: 3D hourglass over the combined volume ``C``.

    Args:
        cin: channels of ``C``. dims: volume channels at full, 1/2, 1/4, 1/8 size.
        feat_dims: image feature channels at 1/4, 1/8, 1/16, 1/32 (the guidance).

    ``forward(C, feats)``: ``C`` ``(B, cin, D, H, W)``, ``feats`` the four left feature
    maps -> ``(gev, prob)``: ``gev`` ``(B, dims[0], D, H, W)`` and ``prob``
    ``(B, D, H, W)``, float32, the softmax over disparity of Eq. 10.
    ``D``, ``H``, ``W`` must be multiples of 8.
    """

    def __init__(self, cin: int, dims: tuple[int, ...], feat_dims: tuple[int, ...]):
        super().__init__()
        v0, v1, v2, v3 = dims
        self.stem = nn.Sequential(conv3d_bn_lrelu(cin, v0), conv3d_bn_lrelu(v0, v0))
        self.att0 = FeatureAttention(v0, feat_dims[0])
        self.down1 = nn.Sequential(conv3d_bn_lrelu(v0, v1, 2), conv3d_bn_lrelu(v1, v1))
        self.down2 = nn.Sequential(conv3d_bn_lrelu(v1, v2, 2), conv3d_bn_lrelu(v2, v2))
        self.down3 = nn.Sequential(conv3d_bn_lrelu(v2, v3, 2), conv3d_bn_lrelu(v3, v3))
        self.att1 = FeatureAttention(v1, feat_dims[1])
        self.att2 = FeatureAttention(v2, feat_dims[2])
        self.att3 = FeatureAttention(v3, feat_dims[3])
        self.up3 = self._up(v3, v2)
        self.up2 = self._up(v2, v1)
        self.up1 = nn.ConvTranspose3d(v1, v0, 4, 2, 1)
        self.fuse2 = conv3d_bn_lrelu(2 * v2, v2)
        self.fuse1 = conv3d_bn_lrelu(2 * v1, v1)
        self.att2_up = FeatureAttention(v2, feat_dims[2])
        self.att1_up = FeatureAttention(v1, feat_dims[1])
        self.classifier = Conv3d(v0, 1, 3, 1, 1)

    @staticmethod
    def _up(cin: int, cout: int) -> nn.Sequential:
        return nn.Sequential(
            nn.ConvTranspose3d(cin, cout, 4, 2, 1, bias=False),
            nn.BatchNorm3d(cout),
            nn.LeakyReLU(0.1, inplace=True),
        )

    def forward(self, c: torch.Tensor, feats: list[torch.Tensor]):
        x0 = self.att0(self.stem(c), feats[0])
        x1 = self.att1(self.down1(x0), feats[1])
        x2 = self.att2(self.down2(x1), feats[2])
        x3 = self.att3(self.down3(x2), feats[3])
        y2 = self.att2_up(self.fuse2(torch.cat((self.up3(x3), x2), dim=1)), feats[2])
        y1 = self.att1_up(self.fuse1(torch.cat((self.up2(y2), x1), dim=1)), feats[1])
        gev = self.up1(y1)
        prob = torch.softmax(self.classifier(gev).squeeze(1).float(), dim=1)
        return gev, prob


def regress_disparity(prob: torch.Tensor) -> torch.Tensor:
    """Eq. 10's soft arg-max: ``(B, D, H, W)`` probabilities -> ``(B, 1, H, W)``
    expected disparity ``sum_d d * prob[d]`` (units of the volume's disparity axis)."""
    d = torch.arange(prob.shape[1], device=prob.device, dtype=prob.dtype)
    return (prob * d.view(1, -1, 1, 1)).sum(dim=1, keepdim=True)


def sample_1d(vol: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
    """Linear interpolation along the last axis, zero outside ``[0, L-1]``.

    vol: ``(N, C, L)``; pos: ``(N, K)`` fractional indices -> ``(N, C, K)``.
    """
    n, c, length = vol.shape
    x0 = torch.floor(pos)
    frac = (pos - x0).unsqueeze(1)
    x0 = x0.long()
    out = 0
    for idx, wgt in ((x0, 1 - frac), (x0 + 1, frac)):
        inside = ((idx >= 0) & (idx < length)).unsqueeze(1)
        gathered = vol.gather(2, idx.clamp(0, length - 1).unsqueeze(1).expand(n, c, -1))
        out = out + gathered * wgt * inside
    return out


def sample_1d_padded(vol: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
    """:func:`sample_1d` of ``vol[..., 1:-1]`` for a volume ``(N, C, L + 2)`` whose first
    and last entries are zero: every index is clamped into the padded range, so an
    outside neighbour reads a zero and no mask is needed; both neighbours come from one
    gather and are blended by one ``lerp``. The same values as :func:`sample_1d` up to
    float rounding."""
    n, c, padded = vol.shape
    k = pos.shape[1]
    x0 = torch.floor(pos)
    frac = (pos - x0).unsqueeze(1)
    i0 = x0.long() + 1
    idx = torch.cat((i0, i0 + 1), dim=1).clamp_(0, padded - 1)
    both = vol.gather(2, idx.unsqueeze(1).expand(n, c, 2 * k))
    return torch.lerp(both[..., :k], both[..., k:], frac)


class CorrLookup:
    """Multi-level lookup (IGEV's combined geometry encoding volume), float32.

    Built once per forward from the geometry encoding volume ``gev``
    ``(B, C, D, H, W)`` and the 1/4 matching features ``fl, fr`` ``(B, Nc, H, W)``:
    level ``i`` holds the GEV average-pooled ``2^i`` times along disparity and the
    all-pairs correlation ``<fl(h, w), fr(h, w')> / Nc`` pooled along ``w'``.
    ``__call__(disp)`` with ``disp`` ``(B, 1, H, W)`` (1/4-res pixels) samples, for
    ``dx`` in ``-r..r``, the GEV at ``disp / 2^i + dx`` and the correlation at
    ``(w - disp) / 2^i + dx``, and returns ``(B, levels * (2r+1) * (C+1), H, W)``.

    The levels are stored with one zero on each side of the sampled axis and sampled
    by :func:`sample_1d_padded` (one gather, no masks); under
    :func:`~mocha.layers.plain_kernels` by :func:`sample_1d` on the unpadded levels.
    """

    def __init__(self, gev: torch.Tensor, fl: torch.Tensor, fr: torch.Tensor,
                 levels: int, radius: int):
        b, c, _, h, w = gev.shape
        self.shape, self.radius = (b, h, w), radius
        self.padded = fast_kernels()
        n = b * h * w
        with torch.autocast(device_type=fl.device.type, enabled=False):
            corr = torch.einsum("bchw,bchv->bhwv", fl.float(), fr.float()) / fl.shape[1]
        self.geo = [self._store(gev.float().permute(0, 3, 4, 1, 2)).reshape(n, c, -1)]
        self.corr = [self._store(corr).reshape(n, 1, -1)]
        for _ in range(levels - 1):
            self.geo.append(self._store(F.avg_pool1d(self._level(self.geo[-1]), 2, 2)))
            self.corr.append(self._store(F.avg_pool1d(self._level(self.corr[-1]), 2, 2)))
        dev = gev.device
        self.dx = torch.arange(-radius, radius + 1, device=dev, dtype=torch.float32)
        self.x = torch.arange(w, device=dev, dtype=torch.float32).repeat(b * h).unsqueeze(1)

    def _store(self, vol: torch.Tensor) -> torch.Tensor:
        """A level as sampled (contiguous): with a zero on each side of its last axis
        on the fast path."""
        if not self.padded:
            return vol.contiguous()
        out = vol.new_zeros(*vol.shape[:-1], vol.shape[-1] + 2)
        out[..., 1:-1] = vol
        return out

    def _level(self, vol: torch.Tensor) -> torch.Tensor:
        """The stored level without its padding."""
        return vol[..., 1:-1] if self.padded else vol

    @property
    def channels(self) -> int:
        return len(self.geo) * (2 * self.radius + 1) * (self.geo[0].shape[1] + 1)

    def __call__(self, disp: torch.Tensor) -> torch.Tensor:
        b, h, w = self.shape
        sample = sample_1d_padded if self.padded else sample_1d
        d = disp.float().permute(0, 2, 3, 1).reshape(b * h * w, 1)
        out = []
        for i, (geo, corr) in enumerate(zip(self.geo, self.corr, strict=True)):
            out.append(sample(geo, d / 2**i + self.dx))
            out.append(sample(corr, (self.x - d) / 2**i + self.dx))
        out = torch.cat(out, dim=1)
        return out.reshape(b, h, w, -1).permute(0, 3, 1, 2).contiguous()
