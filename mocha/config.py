"""Configuration of the MoCha-V2 network.

Every field has the paper's value (or, where the paper gives none, the value of the
IGEV-Stereo / MoCha-Stereo lineage it follows) as its default. Fields that select
between two readings of an ambiguous passage of the paper are documented in
``docs/model.md``; their defaults are the literal reading of the paper's text.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

MotifMode = Literal["mcg", "none"]
RempMode = Literal["off", "shift", "camera"]
CcConv = Literal["feature", "volume"]
Combine = Literal["sum", "group"]
MotifNorm = Literal["paper", "nodes"]
LfePool = Literal["global", "local"]
BackboneStop = Literal["first32", "last32"]


@dataclass
class MoChaConfig:
    """Hyper-parameters and ablation switches of :class:`mocha.MoChaV2`.

    Feature network
        backbone: timm model name, optionally with timm's weight tag (default
            ``tf_efficientnetv2_l``, the authors' choice; ``tf_efficientnetv2_l.in1k``
            names the ImageNet-1k weights MoCha-Stereo V1 loads; ``efficientnetv2_s``,
            ``mobilenetv2_100`` or ``test_efficientnet`` are smaller).
        backbone_weights: ``None`` (default): random initialisation and a trainable
            backbone. ``"hub"``: timm's pretrained weights for ``backbone``, through
            timm's own mechanism and cache (``timm.create_model(backbone,
            pretrained=True)``: the Hugging Face hub cache ``HF_HUB_CACHE``, or
            ``TORCH_HOME`` for weights timm fetches by URL; ``docs/model.md`` says how
            to pre-fetch them for offline machines). Any other value: the path of a
            local checkpoint of the full timm classification model, loaded by the same
            timm loader (``pretrained_cfg_overlay=dict(file=path)``), never downloaded.
            With weights the backbone is frozen (``requires_grad=False``, batch-norm
            statistics fixed), as the paper does with its ImageNet-pretrained backbone.
        backbone_stop: which backbone stage gives the 1/32 feature. ``"first32"``
            (default): the first stage at stride 32, as MoCha-Stereo V1 (the 384-channel
            ``blocks[5]`` of ``tf_efficientnetv2_l``; the later stages are pruned, for
            that backbone the 640-channel ``blocks[6]``, 40 M parameters).
            ``"last32"``: the last one (timm's ``features_only`` default). Only
            backbones built of block stages (EfficientNet, MobileNet) have a choice;
            for other families both are timm's ``features_only`` features.
        feature_dims: channels of the U-Net decoder outputs at 1/4, 1/8, 1/16, 1/32.
            ``feature_dims[0]`` is ``Nc`` of the paper and must be a multiple of
            ``groups`` with at least two channels per group (a graph needs two nodes).
        context_dims: channels of the context network at 1/4, 1/8, 1/16.
        hidden_dims: LSTM hidden/cell channels at 1/4, 1/8, 1/16.

    Volumes
        max_disp: largest disparity of the cost volume, full-resolution pixels
            (default 192); a multiple of 32 (the volume lives at 1/4 and the 3D
            hourglass halves the disparity axis three times).
        groups: ``Ng``, groups of the group-wise correlation and of the MCG (8).
        volume_dims: channels of the 3D aggregation at full, 1/2, 1/4, 1/8 volume size.
        corr_levels, corr_radius: pyramid levels and radius (in 1/4-resolution pixels)
            of the lookup in the geometry encoding volume and the all-pairs correlation.

    Motif Correlation Graph Attention
        motif: ``"mcg"`` (paper) or ``"none"`` (ablation: no motif volume; the
            group-wise volume enters the 3D aggregation alone).
        motif_norm: ``"paper"`` divides Eq. 2's node weights by ``Nc`` as written (so a
            motif is ``1/Ng`` times a weighted mean of the group's windows);
            ``"nodes"`` divides by ``Nc/Ng`` (a weighted mean).
        tie_rtol: a node's candidate neighbours tie when their Euclidean distances
            exceed the minimum by at most ``tie_rtol`` times the minimum (0: exact
            equality; the default 1e-6 only absorbs float32 rounding).
        cc_conv: where Eq. 4's ``3DConv`` acts. ``"feature"`` (literal reading): a 3D
            convolution over (channel, row, column) of each group of motif features of
            each view, before the inner product. ``"volume"``: on the group-wise
            correlation volume of the motif features.
        combine: Eq. 5. ``"sum"`` (literal): ``C = sum_g Cg * Cc``, one channel.
            ``"group"``: keep the ``Ng`` products ``Cg * Cc`` as channels.

    Update operator
        train_iters, valid_iters: update iterations when ``forward`` gets
            ``iters=None`` in training and evaluation mode (paper: 22 for training;
            32 iterations for its inference tables).
        motion_dim: channels of the motion encoder that feeds the 1/4 LSTM.
        mask_dim: hidden channels of the convex-upsampling mask head (256: the
            RAFT / IGEV-Stereo head MoCha-V2 inherits; the paper gives no width).

    REMP
        remp: ``"camera"`` (paper: reconstruction error with K0, K1, R, T; falls back to
            the rectified identity model when no calibration is given), ``"shift"``
            (always the pure horizontal shift ``x1 = x0 - d``) or ``"off"``.
        remp_dim: channels of the REMP UNet output ``o``.
        lfe_pool: the ``Pool`` of the LFE branch. ``"global"``: global average pooling
            (squeeze-and-excitation form, the only form in which Eq. 9's
            ``sigma(Conv(ReLU(Conv(Pool(o)))))`` needs no upsampling);
            ``"local"``: a stride-1 ``lfe_kernel`` average pool (a local low-pass).
        lfe_kernel: window of the ``"local"`` pool, full-resolution pixels (odd).

    Input
        image_max: value of a white pixel in the input images: 255.0 (default, images
            in [0, 255]) or 1.0 (images in [0, 1]). Images are mapped to [-1, 1].
    """

    backbone: str = "tf_efficientnetv2_l"
    backbone_weights: str | None = None
    backbone_stop: BackboneStop = "first32"
    feature_dims: tuple[int, int, int, int] = (96, 128, 192, 256)
    context_dims: tuple[int, int, int] = (128, 128, 128)
    hidden_dims: tuple[int, int, int] = (128, 128, 128)

    max_disp: int = 192
    groups: int = 8
    volume_dims: tuple[int, int, int, int] = (8, 16, 32, 48)
    corr_levels: int = 2
    corr_radius: int = 4

    motif: MotifMode = "mcg"
    motif_norm: MotifNorm = "paper"
    tie_rtol: float = 1e-6
    cc_conv: CcConv = "feature"
    combine: Combine = "sum"

    train_iters: int = 22
    valid_iters: int = 32
    motion_dim: int = 128
    mask_dim: int = 256

    remp: RempMode = "camera"
    remp_dim: int = 32
    lfe_pool: LfePool = "global"
    lfe_kernel: int = 7

    image_max: float = 255.0

    def __post_init__(self) -> None:
        self.feature_dims = tuple(self.feature_dims)
        self.context_dims = tuple(self.context_dims)
        self.hidden_dims = tuple(self.hidden_dims)
        self.volume_dims = tuple(self.volume_dims)
        choices = {
            "motif": MotifMode, "remp": RempMode, "cc_conv": CcConv,
            "combine": Combine, "motif_norm": MotifNorm, "lfe_pool": LfePool,
            "backbone_stop": BackboneStop,
        }
        for name, kind in choices.items():
            allowed = kind.__args__
            if getattr(self, name) not in allowed:
                raise ValueError(f"MoChaConfig.{name}: {getattr(self, name)!r} is not one of "
                                 f"{', '.join(allowed)}")
        lengths = {"feature_dims": 4, "context_dims": 3, "hidden_dims": 3, "volume_dims": 4}
        for name, n in lengths.items():
            if len(getattr(self, name)) != n:
                raise ValueError(f"MoChaConfig.{name}: needs {n} entries, got "
                                 f"{getattr(self, name)!r}")
        nc = self.feature_dims[0]
        if self.groups < 1 or nc % self.groups or nc // self.groups < 2:
            raise ValueError(f"MoChaConfig.feature_dims[0] = {nc} must be a multiple of "
                             f"groups = {self.groups} with at least 2 channels per group")
        if self.max_disp < 32 or self.max_disp % 32:
            raise ValueError(f"MoChaConfig.max_disp: {self.max_disp} is not a positive "
                             "multiple of 32")
        if self.image_max <= 0:
            raise ValueError(f"MoChaConfig.image_max: {self.image_max} must be > 0")
        if self.lfe_kernel < 1 or self.lfe_kernel % 2 == 0:
            raise ValueError(f"MoChaConfig.lfe_kernel: {self.lfe_kernel} must be odd")
        if self.tie_rtol < 0:
            raise ValueError(f"MoChaConfig.tie_rtol: {self.tie_rtol} must be >= 0")
        for name, low in (("train_iters", 1), ("valid_iters", 1), ("corr_levels", 1),
                          ("corr_radius", 0), ("motion_dim", 2), ("mask_dim", 1),
                          ("remp_dim", 1)):
            if getattr(self, name) < low:
                raise ValueError(f"MoChaConfig.{name}: {getattr(self, name)} must be >= {low}")

    def to_dict(self) -> dict[str, Any]:
        """Plain-data view (JSON-serialisable) of the configuration."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MoChaConfig:
        """Build from a mapping; an unknown key raises ``ValueError`` naming it."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"MoChaConfig: unknown field(s) {', '.join(unknown)}")
        return cls(**data)
