"""The MoCha-V2 stereo network."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mocha.config import MoChaConfig
from mocha.features import ContextNetwork, FeatureNetwork
from mocha.geometry import check_calib
from mocha.mcga import MotifCorrelationGraph, MotifGraphs
from mocha.remp import REMP
from mocha.update import ContextGates, UpdateOperator
from mocha.volumes import CorrLookup, GeometryEncoding, MotifVolume, regress_disparity
from mocha.winograd import reuse_kernels

PAD_MULTIPLE = 32


class MoChaV2(nn.Module):
    """MoCha-V2 (paper Sec. "Method"): feature network -> MCGA -> MCCV (Eqs. 4-5) ->
    geometry encoding volume and initial disparity (Eq. 10) -> LSTM update operator
    (Eqs. 6-7) -> convex upsampling -> REMP on the last iteration (Eqs. 8-9).

    Args:
        config: :class:`~mocha.config.MoChaConfig` (defaults when ``None``).

    ``forward(left, right, calib=None, iters=None)``

    - ``left``, ``right``: ``(B, 3, H, W)`` float RGB, values in ``[0, config.image_max]``
      (``image_max=255``: images in [0, 255], the default; ``image_max=1``: in [0, 1]).
      Any ``H, W``: the pair is padded on the right and bottom (edge replication) to
      multiples of 32 and the outputs are cropped back; padding only on those sides
      keeps the calibration valid for the padded images.
    - ``calib``: ``None`` or ``{"K0", "K1": (B, 3, 3), "R": (B, 3, 3), "T": (B, 3)}``
      (pixels, metres) for the full-resolution images; used by REMP when
      ``config.remp == "camera"`` (see :mod:`mocha.geometry`).
    - ``iters``: update iterations; ``None`` uses ``config.train_iters`` in training
      mode and ``config.valid_iters`` in eval mode.

    Returns, all float32 full-resolution left disparities in pixels ``(B, 1, H, W)``:
    in training mode ``(d0, [d1, ..., d_iters])`` (``d0`` the upsampled initial
    disparity of Eq. 10, ``d_k`` every iteration's upsampled disparity, REMP applied to
    the last); in eval mode the final disparity only.
    """

    def __init__(self, config: MoChaConfig | None = None):
        super().__init__()
        cfg = self.config = config or MoChaConfig()
        self.features = FeatureNetwork(cfg.backbone, cfg.feature_dims, cfg.backbone_weights,
                                       cfg.backbone_stop)
        self.context = ContextNetwork(cfg.hidden_dims, cfg.context_dims)
        self.context_gates = ContextGates(cfg.context_dims, cfg.hidden_dims)
        levels = cfg.max_disp // 4
        mcg = (MotifCorrelationGraph(cfg.groups, cfg.motif_norm, cfg.tie_rtol)
               if cfg.motif == "mcg" else None)
        self.volume = MotifVolume(cfg.groups, levels, mcg, cfg.cc_conv, cfg.combine)
        self.geometry = GeometryEncoding(self.volume.out_channels, cfg.volume_dims,
                                         cfg.feature_dims)
        corr_ch = cfg.corr_levels * (2 * cfg.corr_radius + 1) * (cfg.volume_dims[0] + 1)
        self.update = UpdateOperator(cfg.hidden_dims, corr_ch, cfg.motion_dim, cfg.mask_dim)
        self.remp = (REMP(cfg.remp_dim, cfg.max_disp, cfg.remp == "camera", cfg.lfe_pool,
                          cfg.lfe_kernel)
                     if cfg.remp != "off" else None)

    def _check(self, left: torch.Tensor, right: torch.Tensor, calib) -> None:
        if left.ndim != 4 or left.shape[1] != 3:
            raise ValueError(f"left: shape {tuple(left.shape)}, expected (B, 3, H, W)")
        if right.shape != left.shape:
            raise ValueError(f"right: shape {tuple(right.shape)} differs from left "
                             f"{tuple(left.shape)}")
        if calib is not None:
            check_calib(calib, left.shape[0])

    def _normalise(self, images: torch.Tensor) -> torch.Tensor:
        """``[0, image_max]`` -> [-1, 1], padded right/bottom to multiples of 32."""
        h, w = images.shape[-2:]
        images = images.float() * (2.0 / self.config.image_max) - 1.0
        return F.pad(images, (0, -w % PAD_MULTIPLE, 0, -h % PAD_MULTIPLE), mode="replicate")

    @torch.no_grad()
    def motif_graphs(self, image: torch.Tensor) -> MotifGraphs:
        """The Motif Correlation Graphs of the 1/4 features of ``image`` ``(B, 3, H, W)``
        (same value range as ``forward``), for inspection and plotting; see
        :class:`~mocha.mcga.MotifGraphs`. Available whatever ``config.motif`` is; the
        feature network runs in eval mode (batch-norm statistics are left untouched)."""
        cfg = self.config
        mode = self.features.training
        f4 = self.features.eval()(self._normalise(image))[0]
        self.features.train(mode)
        return MotifCorrelationGraph(cfg.groups, cfg.motif_norm, cfg.tie_rtol).graphs(f4)

    def forward(self, left: torch.Tensor, right: torch.Tensor,
                calib: dict[str, torch.Tensor] | None = None, iters: int | None = None):
        self._check(left, right, calib)
        cfg = self.config
        if iters is None:
            iters = cfg.train_iters if self.training else cfg.valid_iters
        if iters < 1:
            raise ValueError(f"iters: {iters} must be >= 1")
        h, w = left.shape[-2:]
        images = self._normalise(torch.cat((left, right), dim=0))
        left_n, right_n = images.chunk(2, dim=0)

        feats = [f.chunk(2, dim=0) for f in self.features(images)]
        feats_l = [fl for fl, _ in feats]
        f4l, f4r = feats[0]
        gev, prob = self.geometry(self.volume(f4l, f4r), feats_l)
        disp = regress_disparity(prob)
        lookup = CorrLookup(gev, f4l, f4r, cfg.corr_levels, cfg.corr_radius)

        hidden, context = self.context(left_n)
        biases = self.context_gates(context)
        state = [(hd, torch.zeros_like(hd)) for hd in hidden]
        preds = [self.update.upsample(disp, hidden[0])] if self.training else []
        with reuse_kernels():
            for k in range(iters):
                disp = disp.detach()
                state, delta = self.update(state, biases, lookup(disp), disp)
                disp = disp + delta.float()
                if self.training or k == iters - 1:
                    preds.append(self.update.upsample(disp, state[0][0]))
        if self.remp is not None:
            preds[-1] = self.remp(preds[-1], left_n, right_n, calib)
        preds = [p[..., :h, :w] for p in preds]
        return (preds[0], preds[1:]) if self.training else preds[-1]
