"""Configuration of the MoCha-V2 network.

Every field has the paper's value (or, where the paper gives none, the value of the
IGEV-Stereo / MoCha-Stereo lineage it follows) as its default. Fields that select
between two readings of an ambiguous passage of the paper are documented in
``docs/model.md``; their defaults are the literal reading of the paper's text.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    ValidationInfo,
    field_validator,
)

MotifMode = Literal["mcg", "none"]
RempMode = Literal["off", "shift", "camera"]
CcConv = Literal["feature", "volume"]
Combine = Literal["sum", "group"]
MotifNorm = Literal["paper", "nodes"]
LfePool = Literal["global", "local"]
BackboneStop = Literal["first32", "last32"]

#: A channel count: a positive integer (a bool or a string is not taken for one).
Dim = Annotated[StrictInt, Field(ge=1)]
#: Channels at four (1/4 .. 1/32, or full .. 1/8 volume size) or three levels.
Dims4 = Annotated[tuple[Dim, ...], Field(min_length=4, max_length=4)]
Dims3 = Annotated[tuple[Dim, ...], Field(min_length=3, max_length=3)]


class MoChaConfig(BaseModel):
    """Hyper-parameters and ablation switches of :class:`mocha.MoChaV2` (immutable).

    Validated on construction, from keyword arguments or from plain data
    (``model_validate``; ``model_dump`` gives every field back): an unknown field, a
    choice outside its ``Literal``, a number out of its bound, a bool or a string for a
    number (ints are taken for floats), a NaN or infinity, or a list of the wrong length
    raises pydantic's ``ValidationError`` (a ``ValueError``) naming the field.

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

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    backbone: str = "tf_efficientnetv2_l"
    backbone_weights: str | None = None
    backbone_stop: BackboneStop = "first32"
    feature_dims: Dims4 = (96, 128, 192, 256)
    context_dims: Dims3 = (128, 128, 128)
    hidden_dims: Dims3 = (128, 128, 128)

    max_disp: StrictInt = Field(192, ge=32, multiple_of=32)
    #: (validated also when left at its default: the check against feature_dims[0])
    groups: StrictInt = Field(8, ge=1, validate_default=True)
    volume_dims: Dims4 = (8, 16, 32, 48)
    corr_levels: StrictInt = Field(2, ge=1)
    corr_radius: StrictInt = Field(4, ge=0)

    motif: MotifMode = "mcg"
    motif_norm: MotifNorm = "paper"
    tie_rtol: StrictFloat = Field(1e-6, ge=0)
    cc_conv: CcConv = "feature"
    combine: Combine = "sum"

    train_iters: StrictInt = Field(22, ge=1)
    valid_iters: StrictInt = Field(32, ge=1)
    motion_dim: StrictInt = Field(128, ge=2)
    mask_dim: StrictInt = Field(256, ge=1)

    remp: RempMode = "camera"
    remp_dim: StrictInt = Field(32, ge=1)
    lfe_pool: LfePool = "global"
    lfe_kernel: StrictInt = Field(7, ge=1)

    image_max: StrictFloat = Field(255.0, gt=0)

    @field_validator("groups")
    @classmethod
    def _groups_divide_nc(cls, groups: int, info: ValidationInfo) -> int:
        """``feature_dims[0]`` (``Nc``) splits into ``groups`` graphs of >= 2 nodes."""
        dims = info.data.get("feature_dims")  # absent when feature_dims itself failed
        if dims and (dims[0] % groups or dims[0] // groups < 2):
            raise ValueError(f"feature_dims[0] = {dims[0]} must be a multiple of groups = "
                             f"{groups} with at least 2 channels per group")
        return groups

    @field_validator("lfe_kernel")
    @classmethod
    def _odd(cls, kernel: int) -> int:
        if kernel % 2 == 0:
            raise ValueError("must be odd")
        return kernel
