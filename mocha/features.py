"""Feature network (timm backbone + U-Net decoder) and context network.

Paper Sec. "Feature Network": a backbone (ImageNet-pretrained and frozen in the paper)
whose downsampling outputs are skip connections of upsampling blocks, giving features
at 1/4, 1/8, 1/16 and 1/32 (the 1/32 feature from the first backbone stage at that
stride, as MoCha-Stereo V1, which the paper follows). Sec. "Iterative Update Operator":
a context network of residual blocks and downsampling layers giving the context at 1/4,
1/8 and 1/16.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import timm
import torch
from torch import nn

from mocha.layers import ResidualBlock, conv2d_bn_relu

SCALES = (4, 8, 16, 32)
#: ``backbone_weights`` value selecting timm's own pretrained weights and cache.
HUB = "hub"


class UpBlock(nn.Module):
    """U-Net decoder step: 2x transposed conv, concatenate the skip, two 3x3 convs.

    ``x`` ``(B, cin, H, W)``, ``skip`` ``(B, cskip, 2H, 2W)`` -> ``(B, cout, 2H, 2W)``.
    """

    def __init__(self, cin: int, cskip: int, cout: int):
        super().__init__()
        self.up = nn.Sequential(
            nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )
        self.fuse = nn.Sequential(conv2d_bn_relu(cout + cskip, cout), conv2d_bn_relu(cout, cout))

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        return self.fuse(torch.cat((self.up(x), skip), dim=1))


def _weights_kwargs(weights: str | None) -> dict:
    """``timm.create_model`` arguments for ``MoChaConfig.backbone_weights``."""
    if weights is None:
        return {"pretrained": False}
    if weights == HUB:
        return {"pretrained": True}
    path = Path(weights)
    if not path.is_file():
        raise FileNotFoundError(f"backbone_weights: {weights!r} is neither {HUB!r} nor an "
                                "existing checkpoint file")
    return {"pretrained": True, "pretrained_cfg_overlay": {"file": str(path)}}


def _stage_taps(model: nn.Module, stop: str) -> list[int] | None:
    """``forward_intermediates(extra_blocks=True)`` indices of the 1/4, 1/8, 1/16 and
    1/32 features of a timm model built of block stages (EfficientNet, MobileNet), or
    ``None`` for other families. Index 0 is the stem, index ``k + 1`` the output of
    ``blocks[k]``. The 1/4..1/16 taps are the last stage at each reduction (timm's
    ``feature_info``); the 1/32 tap is the first stage at 1/32 (``stop="first32"``) or
    the last (``"last32"``)."""
    methods = [getattr(model, name, None)
               for name in ("forward_intermediates", "prune_intermediate_layers")]
    if not hasattr(model, "blocks") or not all(
            m is not None and "extra_blocks" in inspect.signature(m).parameters
            for m in methods):
        return None
    last = {}
    for info in model.feature_info:
        if info["reduction"] not in SCALES:
            continue
        head, _, tail = info["module"].partition(".")
        if head != "blocks" or not tail.isdigit():
            return None
        last[info["reduction"]] = int(tail) + 1
    if any(s not in last for s in SCALES):
        return None
    taps = [last[4], last[8], last[16], last[32]]
    if stop == "first32":
        taps[3] = last[16] + 1
    return taps


class FeatureNetwork(nn.Module):
    """timm backbone and U-Net decoder.

    Args:
        backbone: timm model name, optionally with a weight tag
            (``tf_efficientnetv2_l.in1k``); it must have features at reductions 4, 8,
            16, 32.
        dims: output channels at 1/4, 1/8, 1/16, 1/32.
        weights: ``None`` (random initialisation, trainable backbone), ``"hub"``
            (timm's pretrained weights for ``backbone``, through timm's own download
            and cache: ``timm.create_model(backbone, pretrained=True)``) or the path of
            a local checkpoint of the full timm classification model, loaded by the same
            timm loader (``pretrained_cfg_overlay=dict(file=...)``; nothing is
            downloaded). With weights, the backbone is frozen (stem and every kept block:
            no gradients, batch norm in eval mode).
        stop: ``"first32"`` (default; MoCha-Stereo V1) or ``"last32"``: which backbone
            stage gives the 1/32 feature. For backbones built of block stages
            (EfficientNet, MobileNet) the blocks after it are pruned (timm's
            ``prune_intermediate_layers``): ``tf_efficientnetv2_l`` with ``"first32"``
            keeps ``blocks[0..5]`` and ends at the 384-channel stage V1 uses, without the
            640-channel ``blocks[6]`` (40 M parameters). Other families (ResNet, ...)
            use timm's ``features_only`` model whatever ``stop`` is.

    The weights are loaded into the full classification model, strictly (a checkpoint
    for another architecture is an error, never a partial load), before pruning.

    ``forward``: images ``(B, 3, H, W)`` normalised to [-1, 1], ``H`` and ``W``
    multiples of 32 -> list of four maps ``(B, dims[i], H/s, W/s)`` for
    ``s = 4, 8, 16, 32``. The 1/4 map ends in a plain 1x1 convolution (signed
    matching features); the others end in ReLU.
    """

    def __init__(self, backbone: str, dims: tuple[int, ...], weights: str | None = None,
                 stop: str = "first32"):
        super().__init__()
        kwargs = _weights_kwargs(weights)
        model = timm.create_model(backbone, **kwargs)
        self.taps = _stage_taps(model, stop)
        if self.taps is not None:
            model.prune_intermediate_layers(self.taps, prune_norm=True, prune_head=True,
                                            extra_blocks=True)
            chans = [model.blocks[i - 1][-1].feature_info("bottleneck")["num_chs"]
                     for i in self.taps]
            self.take = None
        else:
            del model
            model = timm.create_model(backbone, features_only=True, **kwargs)
            reductions = list(model.feature_info.reduction())
            missing = [s for s in SCALES if s not in reductions]
            if missing:
                raise ValueError(f"backbone {backbone!r} has no features at reduction(s) "
                                 f"{missing} (it has {reductions})")
            self.take = [reductions.index(s) for s in SCALES]
            chans = [model.feature_info.channels()[i] for i in self.take]
        self.backbone = model
        self.frozen = weights is not None
        if self.frozen:
            self.backbone.requires_grad_(False)
        self.top = conv2d_bn_relu(chans[3], dims[3], 1)
        self.up16 = UpBlock(dims[3], chans[2], dims[2])
        self.up8 = UpBlock(dims[2], chans[1], dims[1])
        self.up4 = UpBlock(dims[1], chans[0], dims[0])
        self.out4 = nn.Conv2d(dims[0], dims[0], 1)

    def train(self, mode: bool = True) -> FeatureNetwork:
        super().train(mode)
        if self.frozen:
            self.backbone.eval()
        return self

    def _backbone(self, x: torch.Tensor) -> list[torch.Tensor]:
        if self.taps is not None:
            return self.backbone.forward_intermediates(
                x, indices=self.taps, intermediates_only=True, extra_blocks=True,
                stop_early=True)
        feats = self.backbone(x)
        return [feats[i] for i in self.take]

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        c4, c8, c16, c32 = self._backbone(x)
        f32 = self.top(c32)
        f16 = self.up16(f32, c16)
        f8 = self.up8(f16, c8)
        f4 = self.out4(self.up4(f8, c4))
        return [f4, f8, f16, f32]


class ContextNetwork(nn.Module):
    """Residual context encoder of the left image.

    ``forward``: ``(B, 3, H, W)`` in [-1, 1] -> ``(hidden, context)``, each a list for
    1/4, 1/8, 1/16: ``hidden[i]`` ``(B, hidden_dims[i], ...)`` = tanh (initial LSTM
    hidden state), ``context[i]`` ``(B, context_dims[i], ...)`` = ReLU (context ``x_t``).
    """

    def __init__(self, hidden_dims: tuple[int, ...], context_dims: tuple[int, ...]):
        super().__init__()
        w = context_dims
        self.stem = nn.Sequential(
            conv2d_bn_relu(3, w[0] // 2, 7, 2),
            ResidualBlock(w[0] // 2, w[0] // 2),
            ResidualBlock(w[0] // 2, w[0], 2),
            ResidualBlock(w[0], w[0]),
        )
        self.down8 = nn.Sequential(ResidualBlock(w[0], w[1], 2), ResidualBlock(w[1], w[1]))
        self.down16 = nn.Sequential(ResidualBlock(w[1], w[2], 2), ResidualBlock(w[2], w[2]))
        self.heads = nn.ModuleList(
            nn.Conv2d(w[i], hidden_dims[i] + context_dims[i], 3, 1, 1) for i in range(3)
        )
        self.hidden_dims = hidden_dims

    def forward(self, x: torch.Tensor) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        x4 = self.stem(x)
        x8 = self.down8(x4)
        x16 = self.down16(x8)
        hidden, context = [], []
        for head, feat, hd in zip(self.heads, (x4, x8, x16), self.hidden_dims, strict=True):
            h, c = head(feat).split([hd, head.out_channels - hd], dim=1)
            hidden.append(torch.tanh(h))
            context.append(torch.relu(c))
        return hidden, context
