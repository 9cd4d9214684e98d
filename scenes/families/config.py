"""Typed family configurations (YAML files under configs/families/).

Every key is validated; an unknown key or an out-of-range value raises
:class:`SpecError` naming the file and the key, e.g.
``configs/families/flying.yaml: flying.objects: ...``. Ranges are ``[low, high]``;
``rig.fx``, ``rig.baseline`` and ``flying.size`` have ``low > 0``, counts ``low >= 0``.

A config that validates always samples: the depth interval ``[fx B / (d_max + doffs),
fx B / (d_min + doffs)]`` of the ``disparity`` range must leave each sampler the room its
draws need (:data:`MIN_DEPTH_SPAN`, checked at the smallest ``fx * B``), else the error
names ``disparity``, ``rig.doffs``, ``rig.fx`` and ``rig.baseline``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from scenes.errors import SpecError
from scenes.photos import pool_images
from scenes.spec import Strict, format_validation_error, read_structured, resolve_path

Prob = Annotated[float, Field(ge=0.0, le=1.0)]


class Range(Strict):
    """A closed interval given in YAML as ``[low, high]``."""

    low: float
    high: float

    @model_validator(mode="before")
    @classmethod
    def _from_list(cls, value):
        if isinstance(value, list | tuple):
            if len(value) != 2:
                raise ValueError("a range is [low, high]")
            return {"low": value[0], "high": value[1]}
        return value

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if self.low > self.high:
            raise ValueError(f"low {self.low} is above high {self.high}")
        return self


def _positive(r: Range) -> Range:
    if r.low <= 0:
        raise ValueError(f"low {r.low} must be > 0")
    return r


def _count(r: Range) -> Range:
    if r.low < 0:
        raise ValueError(f"low {r.low} must be >= 0 (a count)")
    return r


PositiveRange = Annotated[Range, AfterValidator(_positive)]
Count = Annotated[Range, AfterValidator(_count)]

#: The samplers put the far surface (backdrop, back wall, end building) at this fraction
#: of the far depth, so that it stays inside the requested disparity range.
FAR_FRACTION = 0.995
#: Least camera-z span (m) between the near depth and ``FAR_FRACTION`` * far depth that
#: each sampler's draws need: street places cars 3 m inside both ends (trees 2 m / 3 m,
#: poles 1 m / 2 m, puddles < 1 m); indoor boxes are 10-35 % of the span, so 1 cm keeps
#: them >= 1 mm (smaller scales are not invertible transforms for ``SceneSpec``); flying
#: only needs a non-empty interval, its objects are bounded by MIN_OBJECT_SIZE.
MIN_DEPTH_SPAN = {"flying": 0.0, "street": 6.0, "indoor": 0.01}
#: Smallest flying object (m): its thin rods are 2 % of that thick.
MIN_OBJECT_SIZE = 0.002


class RigRanges(Strict):
    width: int = Field(default=320, gt=0, le=8192)
    height: int = Field(default=240, gt=0, le=8192)
    fx: PositiveRange = Field(default_factory=lambda: Range(low=250.0, high=320.0))
    baseline: PositiveRange = Field(default_factory=lambda: Range(low=0.08, high=0.2))
    doffs: float = 0.0


class WeatherProbs(Strict):
    """Probability of each condition per sample (independent draws; night excludes sun)."""

    fog: Prob = 0.0
    fog_density: Range = Field(default_factory=lambda: Range(low=0.01, high=0.1))
    rain: Prob = 0.0
    snow: Prob = 0.0
    night: Prob = 0.0
    droplets: Prob = 0.0


class SensorRanges(Strict):
    """Sensor draws per sample (docs/realism.md has the calibration against real pairs).

    ``metering: auto`` meters each pair (render/exposure.py) at a key drawn from
    ``key`` (``night_key`` at night), ``exposure_ev`` jitters around it within the
    highlight cap; ``deliberate_exposure`` is the share of samples over- or under-exposed
    on purpose by ``deliberate_ev`` stops (sign drawn), tagged ``exposure_bias_ev``.
    ``noise`` is the share with shot and read noise at ``full_well`` / ``read_noise``
    (calibrated to real cameras); ``heavy_noise`` the share drawn from the
    ``heavy_full_well`` / ``heavy_read_noise`` tail instead (tagged ``heavy_noise``).
    """

    metering: Literal["auto", "off"] = "auto"
    key: Range = Field(default_factory=lambda: Range(low=0.12, high=0.22))
    night_key: Range = Field(default_factory=lambda: Range(low=0.04, high=0.08))
    metering_clip: float = Field(default=0.005, ge=0, le=0.5)
    exposure_ev: Range = Field(default_factory=lambda: Range(low=-0.3, high=0.3))
    deliberate_exposure: Prob = 0.04
    deliberate_ev: Range = Field(default_factory=lambda: Range(low=1.0, high=2.5))
    white_balance_jitter: float = Field(default=0.05, ge=0, le=0.5)
    noise: Prob = 1.0
    full_well: Range = Field(default_factory=lambda: Range(low=8000.0, high=30000.0))
    read_noise: Range = Field(default_factory=lambda: Range(low=0.0005, high=0.002))
    heavy_noise: Prob = 0.05
    heavy_full_well: Range = Field(default_factory=lambda: Range(low=500.0, high=5000.0))
    heavy_read_noise: Range = Field(default_factory=lambda: Range(low=0.002, high=0.01))
    vignetting: Range = Field(default_factory=lambda: Range(low=0.0, high=0.3))
    left_right_asymmetry: Prob = 0.3
    jpeg: Prob = 0.0


class MaterialMix(Strict):
    """Probabilities of the material kinds (the rest is matte or glossy plastic)."""

    textured: Prob = 0.85
    specular: Prob = 0.15
    transparent: Prob = 0.1


class FlyingParams(Strict):
    """``flying`` draws (FlyingThings3D-like; docs/scenes.md).

    ``objects``: count per scene (default 12-30). ``size``: each object's extent as a
    fraction of the view width at its own depth, drawn log-uniform (default 0.06-1.0, so
    projected sizes spread from small to most of the frame; capped at 45 % of the depth
    span). ``depth``: object depths log-uniform over the depth interval of ``disparity``
    (``log``) or uniform in disparity (``disparity``). ``outside``: object centres may lie
    this fraction of the width / height beyond each image edge. ``thin_fraction``: share
    of thin rods (the other shapes include thin shells and perforated plates).
    """

    objects: Count = Field(default_factory=lambda: Range(low=12, high=30))
    size: PositiveRange = Field(default_factory=lambda: Range(low=0.06, high=1.0))
    depth: Literal["log", "disparity"] = "log"
    outside: float = Field(default=0.15, ge=0.0, le=1.0)
    thin_fraction: Prob = 0.1


class StreetParams(Strict):
    cars: Count = Field(default_factory=lambda: Range(low=1, high=4))
    poles: Count = Field(default_factory=lambda: Range(low=2, high=5))
    trees: Count = Field(default_factory=lambda: Range(low=0, high=3))
    wires: Prob = 0.7
    fence: Prob = 0.3


class IndoorParams(Strict):
    shelves: Count = Field(default_factory=lambda: Range(low=1, high=3))
    objects: Count = Field(default_factory=lambda: Range(low=3, high=8))
    mirror: Prob = 0.5
    glass: Prob = 0.5
    textureless_walls: Prob = 0.5


class TexturePool(Strict):
    """``textures``: photographs from a folder on the families' textured surfaces
    (docs/scenes.md, "Texture pools").

    ``pool``: a folder searched recursively for PNG and JPEG files; a relative path is
    taken from the config file's folder (the working directory for a config built in
    Python) and stored absolute. ``probability``: the chance that each textured diffuse
    or glossy surface of a sample shows a photo of the pool, none twice in a sample,
    instead of its procedural texture.
    """

    pool: str = Field(min_length=1)
    probability: Prob = 0.5

    @field_validator("pool")
    @classmethod
    def _folder_of_photos(cls, value: str, info: ValidationInfo) -> str:
        path = resolve_path(value, (info.context or {}).get("base_dir")).resolve()
        if not path.is_dir():
            raise ValueError(f"texture pool folder not found: {value}")
        if not pool_images(str(path)):
            raise ValueError(f"texture pool folder {value} holds no PNG or JPEG file")
        return str(path)


class FamilyConfig(Strict):
    """One family's sampling ranges (see docs/scenes.md)."""

    family: Literal["flying", "street", "indoor"]
    rig: RigRanges = Field(default_factory=RigRanges)
    disparity: Range = Field(default_factory=lambda: Range(low=2.0, high=64.0))
    spp: int = Field(default=32, ge=1, le=65536)
    #: ``render.denoise`` of every sampled scene (docs/realism.md, "Denoising").
    denoise: Literal["off", "oidn"] = "off"
    max_depth: int = Field(default=8, ge=1, le=64)
    materials: MaterialMix = Field(default_factory=MaterialMix)
    weather: WeatherProbs = Field(default_factory=WeatherProbs)
    sensor: SensorRanges = Field(default_factory=SensorRanges)
    flying: FlyingParams = Field(default_factory=FlyingParams)
    street: StreetParams = Field(default_factory=StreetParams)
    indoor: IndoorParams = Field(default_factory=IndoorParams)
    textures: TexturePool | None = None

    @model_validator(mode="after")
    def _reachable_depths(self) -> FamilyConfig:
        if self.disparity.low + self.rig.doffs <= 0:
            raise ValueError("disparity.low + rig.doffs must be > 0 (finite far depth)")
        need, span, near, far = depth_span(self)
        if span < need + 1e-9 * (1.0 + far):
            raise ValueError(
                f"{self.family} needs {FAR_FRACTION} * far depth - near depth >= {need:g} m, "
                f"but disparity [{self.disparity.low:g}, {self.disparity.high:g}] with "
                f"rig.doffs {self.rig.doffs:g} at the smallest rig.fx * rig.baseline "
                f"({self.rig.fx.low:g} * {self.rig.baseline.low:g}) gives near {near:.4g} m, "
                f"{FAR_FRACTION} * far {far:.4g} m; raise disparity.high, rig.fx or "
                f"rig.baseline, or lower disparity.low or rig.doffs")
        if self.family == "flying" and (size := smallest_flying_object(self)) < MIN_OBJECT_SIZE:
            raise ValueError(
                f"flying objects can be {size:.3g} m across, below {MIN_OBJECT_SIZE} m: raise "
                f"flying.size.low, rig.width, rig.baseline, rig.fx or disparity.high, or "
                f"lower disparity.low or rig.doffs")
        return self


def depth_span(cfg: FamilyConfig) -> tuple[float, float, float, float]:
    """``(needed, worst span, near, usable far)`` in metres for ``cfg``'s sampler.

    Depths are ``fx B / (d + doffs)``; the span ``FAR_FRACTION * far - near`` grows with
    ``fx B``, so its worst case is at ``rig.fx.low * rig.baseline.low``. Needs
    ``disparity.low + rig.doffs > 0``.
    """
    fb = cfg.rig.fx.low * cfg.rig.baseline.low
    near = fb / (cfg.disparity.high + cfg.rig.doffs)
    far = FAR_FRACTION * fb / (cfg.disparity.low + cfg.rig.doffs)
    return MIN_DEPTH_SPAN[cfg.family], far - near, near, far


def smallest_flying_object(cfg: FamilyConfig) -> float:
    """Least object size (m) flying.py can draw: ``flying.size`` times the view width at
    the object's depth, least at the near depth, ``width / fx * near = width * B /
    (d_max + doffs)``, capped at 45 % of the depth span; smallest at the low ``fx``, ``B``."""
    _, _, near, far = depth_span(cfg)
    view = cfg.rig.width * cfg.rig.baseline.low / (cfg.disparity.high + cfg.rig.doffs)
    return min(cfg.flying.size.low * view, 0.45 * (far / FAR_FRACTION - near))


def load_family_config(path: Path | str) -> FamilyConfig:
    """Read and validate a family YAML file (errors name the file and key); relative
    paths in it (``textures.pool``) are taken from the file's folder."""
    path = Path(path)
    data = read_structured(path)
    try:
        return FamilyConfig.model_validate(data, context={"base_dir": path.parent.resolve()})
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, str(path))) from None
