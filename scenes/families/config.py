"""What every typed family configuration (YAML files under configs/families/) shares:
:class:`FamilyConfigBase` and its blocks, the range types the families' own blocks use,
and :class:`Family`, a family's registration (each family's module defines its block and
config class; scenes/families/__init__.py holds their union and reads configs).

Every key is validated; an unknown key or an out-of-range value raises
:class:`SpecError` naming the file and the key, e.g.
``configs/families/flying.yaml: flying.objects: ...``. Ranges are ``[low, high]``;
``rig.fx``, ``rig.baseline`` and ``flying.size`` have ``low > 0``, counts ``low >= 0``
(and at most :data:`MAX_COUNT`). A range whose draws become a scene value lies inside
that value's bounds in the scene format (:func:`_like`: ``rig.fx`` in (0, 1e6],
``rig.baseline`` in (0, 1e3], ``sensor.key`` in (0, 1], ``weather.fog_density`` in
(0, 10], ...), so every value a range can draw passes it.

A config that validates always samples: the depth interval ``[fx B / (d_max + doffs),
fx B / (d_min + doffs)]`` of the ``disparity`` range must leave each sampler the room
its draws need (its class's ``min_depth_span``, checked at the smallest ``fx * B``), else
the error names ``disparity``, ``rig.doffs``, ``rig.fx`` and ``rig.baseline``; and the far depth,
and the view's width and height there, stay within :data:`MAX_EXTENT` (samplers scale
backdrops and roads with them, and the scene format bounds transforms at 1e6 m).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal, Self, get_args

import numpy as np
from pydantic import (
    AfterValidator,
    Field,
    SerializerFunctionWrapHandler,
    StrictBool,
    ValidationError,
    ValidationInfo,
    create_model,
    field_validator,
    model_serializer,
    model_validator,
)

from scenes.builtin_pools import BUILTIN_PREFIX, pool_folder
from scenes.environments import BUILTIN_ENVIRONMENTS, builtin_environments, found_text
from scenes.errors import SpecError
from scenes.photos import pool_images
from scenes.spec import (
    MAX_MISCALIBRATION_DEG,
    EnvmapLight,
    FogSpec,
    RigSpec,
    SceneSpec,
    SensorSpec,
)
from scenes.strict import OmitsNone, Strict, format_validation_error, resolve_path
from scenes.texture_spec import Grain, ImageTexture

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


def positive(r: Range) -> Range:
    if r.low <= 0:
        raise ValueError(f"low {r.low} must be > 0")
    return r


#: Largest count a count range may reach (objects, cars, poles, ...).
MAX_COUNT = 1000


def _count(r: Range) -> Range:
    if r.low < 0:
        raise ValueError(f"low {r.low} must be >= 0 (a count)")
    if r.high > MAX_COUNT:
        raise ValueError(f"high {r.high:g} must be <= {MAX_COUNT} (a count)")
    return r


def _like(model: type, name: str, symmetric: bool = False) -> AfterValidator:
    """Validator: a range inside the bounds (``ge`` / ``gt`` / ``le`` / ``lt``) of field
    ``name`` of the scene-format ``model``, read from the field itself, so that whatever
    the range draws passes the scene format. ``symmetric``: the draw is used with
    either sign (``sensor.deliberate_ev``), so both ends must lie inside."""
    lo, lo_open, hi, hi_open = -np.inf, False, np.inf, False
    for m in model.model_fields[name].metadata:
        for attr, is_low, is_open in (("ge", True, False), ("gt", True, True),
                                      ("le", False, False), ("lt", False, True)):
            if (bound := getattr(m, attr, None)) is not None:
                if is_low:
                    lo, lo_open = float(bound), is_open
                else:
                    hi, hi_open = float(bound), is_open
    where = f"{model.__name__}.{name}"

    def check(r: Range) -> Range:
        ends = (r.low, r.high, -r.low, -r.high) if symmetric else (r.low, r.high)
        for x in ends:
            if x < lo or (lo_open and x <= lo) or x > hi or (hi_open and x >= hi):
                raise ValueError(
                    f"[{r.low:g}, {r.high:g}] must lie inside {'(' if lo_open else '['}"
                    f"{lo:g}, {hi:g}{')' if hi_open else ']'} (the scene format's "
                    f"{where}{', either sign' if symmetric else ''})")
        return r
    return AfterValidator(check)


def _bounded(model: type, name: str, symmetric: bool = False):
    """A :class:`Range` type bounded like field ``name`` of ``model`` (:func:`_like`)."""
    return Annotated[Range, _like(model, name, symmetric)]


PositiveRange = Annotated[Range, AfterValidator(positive)]
Count = Annotated[Range, AfterValidator(_count)]


def default_range(low: float, high: float):
    """A ``Field`` defaulting to ``Range(low, high)``."""
    return Field(default_factory=lambda: Range(low=low, high=high))


def inside(lo: float, hi: float):
    """Validator: a range inside ``[lo, hi]``."""
    def check(r: Range) -> Range:
        if r.low < lo or r.high > hi:
            raise ValueError(f"[{r.low:g}, {r.high:g}] must lie inside [{lo:g}, {hi:g}]")
        return r
    return check

#: The samplers put the far surface (backdrop, back wall, end building) at this fraction
#: of the far depth, so that it stays inside the requested disparity range.
FAR_FRACTION = 0.995


#: Largest far depth, and view width or height at the far depth (m), a config may ask
#: for (backdrops and roads scale with them; the scene format bounds transforms at 1e6).
MAX_EXTENT = 1e4


class RigRanges(Strict):
    width: int = Field(default=320, gt=0, le=8192)
    height: int = Field(default=240, gt=0, le=8192)
    fx: Annotated[PositiveRange, _like(RigSpec, "fx")] = Field(
        default_factory=lambda: Range(low=250.0, high=320.0))
    baseline: Annotated[PositiveRange, _like(RigSpec, "baseline")] = Field(
        default_factory=lambda: Range(low=0.08, high=0.2))
    doffs: float = Field(default=0.0, ge=-1e6, le=1e6)


class WeatherProbs(Strict):
    """Probability of each condition per sample (independent draws; night excludes sun)."""

    fog: Prob = 0.0
    fog_density: _bounded(FogSpec, "density") = Field(
        default_factory=lambda: Range(low=0.01, high=0.1))
    rain: Prob = 0.0
    snow: Prob = 0.0
    night: Prob = 0.0
    droplets: Prob = 0.0


class SensorRanges(Strict):
    """Sensor draws per sample (docs/realism.md has the calibration against real pairs).

    ``metering: auto`` meters each pair (render/imaging/exposure.py) at a key drawn from
    ``key`` (``night_key`` at night), ``exposure_ev`` jitters around it within the
    highlight cap; ``deliberate_exposure`` is the share of samples over- or under-exposed
    on purpose by ``deliberate_ev`` stops (sign drawn), tagged ``exposure_bias_ev``.
    ``noise`` is the share with shot and read noise at ``full_well`` / ``read_noise``
    (calibrated to real cameras); ``heavy_noise`` the share drawn from the
    ``heavy_full_well`` / ``heavy_read_noise`` tail instead (tagged ``heavy_noise``).
    ``left_right_asymmetry`` is the share of pairs whose right camera draws all its
    settings anew; the others' right camera is the left one's twin, its gain off by up to
    ``camera_mismatch_gain`` and each white-balance channel by up to
    ``camera_mismatch_colour`` (relative, uniform), as two units of one camera model are.
    ``camera_mismatch_gain_min`` (unset by default, and then left out of the resolved
    config): the least departure of the twin's gain, which is then drawn uniformly in
    ``[camera_mismatch_gain_min, camera_mismatch_gain]`` with a random sign (a fitted
    camera's measured range, ``mocha-synth fit-camera``).

    ``model: off`` turns the sensor model off, an ideal camera: no shot, read or heavy
    noise, no vignetting, no white-balance jitter, no left/right gain, colour or settings
    difference, no JPEG. Metering and exposure (``key``, ``exposure_ev``, the deliberate
    exposures) stay as they are. The draws are made as with ``model: on`` and then
    dropped, so a sample's scene (geometry, lights, exposure, render seed) is the same
    either way; only its ``sensor`` block differs. ``on`` (default) is left out of the
    resolved config, so corpora made before the key existed resume unchanged. YAML reads
    a bare ``on`` / ``off`` as true / false; both spellings are accepted.

    ``sharpen`` (unset by default, and then left out of the resolved config): the image
    processor's unsharp-mask amount, drawn per sample (``SensorSpec.sharpen``; a fitted
    camera's, ``mocha-synth fit-camera --family``).

    ``clean_pass: true`` also keeps each sample's clean pass (``im0_clean.png``,
    ``im1_clean.png``: the same render before noise, vignetting and JPEG; docs/training-data.md);
    ``false`` (default) is left out of the resolved config, as ``model: on`` is.
    """

    model: Literal["on", "off"] = "on"
    clean_pass: StrictBool = False
    metering: Literal["auto", "off"] = "auto"
    key: _bounded(SensorSpec, "metering_key") = Field(
        default_factory=lambda: Range(low=0.12, high=0.22))
    night_key: _bounded(SensorSpec, "metering_key") = Field(
        default_factory=lambda: Range(low=0.04, high=0.08))
    metering_clip: float = Field(default=0.005, ge=0, le=0.5)
    exposure_ev: _bounded(SensorSpec, "exposure_ev") = Field(
        default_factory=lambda: Range(low=-0.3, high=0.3))
    deliberate_exposure: Prob = 0.04
    deliberate_ev: _bounded(SensorSpec, "exposure_bias_ev", symmetric=True) = Field(
        default_factory=lambda: Range(low=1.0, high=2.5))
    white_balance_jitter: float = Field(default=0.05, ge=0, le=0.5)
    noise: Prob = 1.0
    full_well: _bounded(SensorSpec, "full_well") = Field(
        default_factory=lambda: Range(low=8000.0, high=30000.0))
    read_noise: _bounded(SensorSpec, "read_noise") = Field(
        default_factory=lambda: Range(low=0.0005, high=0.002))
    heavy_noise: Prob = 0.05
    heavy_full_well: _bounded(SensorSpec, "full_well") = Field(
        default_factory=lambda: Range(low=500.0, high=5000.0))
    heavy_read_noise: _bounded(SensorSpec, "read_noise") = Field(
        default_factory=lambda: Range(low=0.002, high=0.01))
    vignetting: _bounded(SensorSpec, "vignetting") = Field(
        default_factory=lambda: Range(low=0.0, high=0.3))
    left_right_asymmetry: Prob = 0.3
    camera_mismatch_gain: float = Field(default=0.08, ge=0, le=0.5)
    camera_mismatch_gain_min: float | None = Field(default=None, ge=0, le=0.5)
    camera_mismatch_colour: float = Field(default=0.03, ge=0, le=0.5)
    jpeg: Prob = 0.0
    sharpen: _bounded(SensorSpec, "sharpen") | None = None

    @field_validator("model", mode="before")
    @classmethod
    def _yaml_switch(cls, value):
        return {True: "on", False: "off"}.get(value, value) if isinstance(value, bool) else value

    @model_validator(mode="after")
    def _least_mismatch_below_most(self) -> SensorRanges:
        low = self.camera_mismatch_gain_min
        if low is not None and low > self.camera_mismatch_gain:
            raise ValueError(f"camera_mismatch_gain_min {low} is above camera_mismatch_gain "
                             f"{self.camera_mismatch_gain}")
        return self

    @model_serializer(mode="wrap")
    def _omit_defaults(self, handler: SerializerFunctionWrapHandler) -> dict:
        data = handler(self)
        if self.model == "on":
            data.pop("model", None)
        if not self.clean_pass:
            data.pop("clean_pass", None)
        for key in ("sharpen", "camera_mismatch_gain_min"):
            if getattr(self, key) is None:
                data.pop(key, None)
        return data


class MaterialMix(Strict):
    """Probabilities of the material kinds (the rest is matte or glossy plastic)."""

    textured: Prob = 0.85
    specular: Prob = 0.15
    transparent: Prob = 0.1


class Weights(Strict):
    """Relative weights of named kinds (each >= 0, not all 0); a kind is drawn with
    probability weight / sum (:func:`scenes.families.common.choose`)."""

    @model_validator(mode="after")
    def _some_weight(self) -> Weights:
        values = self.model_dump().values()
        if any(v < 0 for v in values) or sum(values) <= 0:
            raise ValueError("weights must be >= 0 and not all 0")
        return self


def weights_model(name: str, module: str, doc: str, **defaults: float) -> type[Weights]:
    """A :class:`Weights` model with one float field per kind, defaulting to ``defaults``,
    that belongs to ``module`` (the caller's ``__name__``, where it is bound to ``name``):
    pickle finds it there, as pool and Ray workers receive the configs that hold it."""
    return create_model(name, __base__=Weights, __doc__=doc, __module__=module,
                        **{k: (float, v) for k, v in defaults.items()})


# ------------------------------------------------------------- mis-rectification
def _within(limit: float) -> Callable[[Range], Range]:
    def check(r: Range) -> Range:
        if r.low < -limit or r.high > limit:
            raise ValueError(f"[{r.low:g}, {r.high:g}] must lie within [-{limit:g}, {limit:g}]")
        return r
    return check


class MiscalibrationRanges(Strict):
    """Right-camera miscalibration draws (docs/mis-rectification.md): with
    ``probability``, a sample's true right camera gets each of ``roll``, ``pitch``,
    ``yaw`` (degrees), ``focal_scale`` (relative) and ``cy_offset`` (pixels) drawn
    uniform in its range; otherwise it is perfect. Drawn from a stream of its own, so a
    sample's scene is the same with or without this block."""

    probability: Prob = 0.3
    roll: Annotated[Range, AfterValidator(_within(MAX_MISCALIBRATION_DEG))] = Field(
        default_factory=lambda: Range(low=-0.1, high=0.1))
    pitch: Annotated[Range, AfterValidator(_within(MAX_MISCALIBRATION_DEG))] = Field(
        default_factory=lambda: Range(low=-0.15, high=0.15))
    yaw: Annotated[Range, AfterValidator(_within(MAX_MISCALIBRATION_DEG))] = Field(
        default_factory=lambda: Range(low=-0.1, high=0.1))
    focal_scale: Annotated[Range, AfterValidator(_within(0.2))] = Field(
        default_factory=lambda: Range(low=-0.003, high=0.003))
    cy_offset: Annotated[Range, AfterValidator(_within(1e3))] = Field(
        default_factory=lambda: Range(low=-1.0, high=1.0))


#: The photo scale range of a texture pool without ``scale`` (UV units).
PHOTO_SCALE = Range(low=0.3, high=1.5)


class TexturePool(OmitsNone):
    """``textures``: photographs from a folder on the families' textured surfaces
    (docs/scenes.md, "Texture pools").

    ``pool``: a folder searched recursively for PNG and JPEG files; a relative path is
    taken from the config file's folder (the working directory for a config built in
    Python) and stored absolute. Or a built-in pool, ``builtin:<name>``
    (:data:`scenes.builtin_pools.BUILTIN_POOLS`: ``builtin:scikit-image``,
    ``builtin:environments``, ``builtin:photos``), stored as written
    and read from its cache folder (:attr:`folder`). ``probability``: the chance that
    each textured diffuse or glossy surface of a sample shows a photo of the pool, none
    twice in a sample, instead of its procedural texture; ``scale``: how much of a
    surface one copy of a photo spans.
    """

    pool: str = Field(min_length=1)
    probability: Prob = 0.5
    #: Range (UV units, drawn log-uniform) of the span of one copy of a photo: one UV
    #: unit is a primitive's full parameter range or a mesh's largest extent. None:
    #: :data:`PHOTO_SCALE` (and the resolved config, so ``dataset.json``, as before).
    scale: Annotated[PositiveRange, _like(ImageTexture, "scale")] | None = None
    #: Image width (px) at which ``scale`` holds: at another width each drawn span is
    #: multiplied by ``scale_width / width``, so that a photo's texels cover as many
    #: pixels at every resolution (for families whose objects are sized relative to the
    #: view, as flying's are). None: the span is the drawn one at every width.
    scale_width: int | None = Field(default=None, gt=0, le=8192)
    OMIT_NONE = ("scale", "scale_width")

    @property
    def folder(self) -> str:
        """The folder the photos are read from (a built-in pool's is written on first
        use, in every process that needs it)."""
        return pool_folder(self.pool)

    @field_validator("pool")
    @classmethod
    def _folder_of_photos(cls, value: str, info: ValidationInfo) -> str:
        if value.startswith(BUILTIN_PREFIX):
            try:
                pool_folder(value)
            except SpecError as exc:
                raise ValueError(str(exc)) from None
            return value
        path = resolve_path(value, (info.context or {}).get("base_dir")).resolve()
        if not path.is_dir():
            raise ValueError(f"texture pool folder not found: {value}")
        if not pool_images(str(path)):
            raise ValueError(f"texture pool folder {value} holds no PNG or JPEG file")
        return str(path)


class EnvironmentDraw(Strict):
    """``environments``: HDR environment maps as the world light of the families' samples
    (docs/scenes.md, "Environment maps").

    ``probability``: the chance that a sample's environment emitter is an ``envmap``
    (street: instead of its sun-sky or overcast sky, lighting it and seen in its glass;
    indoor: instead of its constant ambient, seen through the windows that open onto the
    sky and in mirrors; flying: instead of its constant ambient, lighting the objects and
    seen in their reflections, the backdrop hiding the sky). ``maps``: the
    built-in environments drawn from, uniformly (:data:`scenes.environments
    .BUILTIN_ENVIRONMENTS`, found in the installed bpy). ``intensity``: the map's
    radiance scale, drawn log-uniformly; the rotation about ``world_up`` is uniform in
    [0, 360) degrees.
    """

    probability: Prob = 0.5
    maps: list[str] = Field(default_factory=lambda: list(BUILTIN_ENVIRONMENTS), min_length=1,
                            max_length=64)
    intensity: Annotated[PositiveRange, _like(EnvmapLight, "intensity")] = default_range(0.5, 2.0)

    @field_validator("maps")
    @classmethod
    def _built_in(cls, value: list[str]) -> list[str]:
        found = builtin_environments()
        for name in value:
            if name not in found:
                raise ValueError(f"unknown built-in environment '{name}' (found: "
                                 f"{found_text(found)})")
        return value


class CameraSource(Strict):
    """``camera`` of a resolved family config: the camera file (``mocha-synth
    fit-camera``, scenes/families/camera.py) whose ``rig`` and ``sensor`` it holds, and
    that file's SHA-256."""

    file: str = Field(min_length=1)
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class BumpDraw(Strict):
    """``bump``: bump maps made from the texture on the families' textured surfaces
    (docs/scenes.md, "Bump maps"; ``MaterialSpec.bump``). ``probability``: the chance that
    each textured surface that is not a thin pane or a particle gets one; ``strength``:
    its relief in texels of that surface's texture bitmap per unit of luminance, drawn
    log-uniformly, so that a luminance step of 0.1 between neighbouring texels tilts the
    normal by about atan(0.1 * strength) whatever the surface's size."""

    probability: Prob = 0.5
    strength: Annotated[PositiveRange, AfterValidator(inside(0.0, 100.0))] = default_range(1.0, 4.0)


class GrainDraw(Strict):
    """``grain``: fine detail down to the texel on the families' procedural textures
    (docs/scenes.md, "Surface detail"; :class:`scenes.texture_spec.Grain`). ``probability``: the
    chance that each procedural texture of a surface that is not a thin pane or a
    particle gets it; ``amplitude`` (relative brightness swing) and ``period`` (UV units
    of its coarsest octave) are drawn log-uniformly."""

    probability: Prob = 0.5
    amplitude: Annotated[PositiveRange, _like(Grain, "amplitude")] = default_range(0.1, 0.3)
    period: Annotated[PositiveRange, _like(Grain, "period")] = default_range(0.03, 0.12)


class FamilyConfigBase(OmitsNone):
    """What every family's config holds (see docs/scenes.md): the rig, disparity, render,
    material, weather and sensor draws. Each family's class (:class:`Family`, registered in
    its own module) narrows ``family`` to its tag, adds its own block (the field named like
    the tag: ``flying``, ``street``, ``indoor``) and sets :attr:`min_depth_span`; the
    discriminated union of those classes is :data:`scenes.families.FamilyConfig`.

    ``miscalibration``, ``textures``, ``environments``, ``grain`` and ``bump`` (optional,
    left out of the resolved config when absent) sample miscalibrated rigs, photographs
    from a texture pool, HDR environment maps, fine grain and bump maps; ``camera``
    (likewise) records the fitted camera whose ``rig`` and ``sensor`` replaced the
    family's (scenes/families/camera.py)."""

    #: Least camera-z span (m) between the near depth and ``FAR_FRACTION`` * far depth
    #: that the family's sampler needs (checked at the smallest ``fx * B``).
    min_depth_span: ClassVar[float]

    family: str
    rig: RigRanges = Field(default_factory=RigRanges)
    disparity: Range = Field(default_factory=lambda: Range(low=2.0, high=64.0))
    spp: int = Field(default=32, ge=1, le=65536)
    #: ``render.denoise`` of every sampled scene (docs/realism.md, "Denoising").
    denoise: Literal["off", "oidn"] = "off"
    max_depth: int = Field(default=8, ge=1, le=64)
    materials: MaterialMix = Field(default_factory=MaterialMix)
    weather: WeatherProbs = Field(default_factory=WeatherProbs)
    sensor: SensorRanges = Field(default_factory=SensorRanges)
    miscalibration: MiscalibrationRanges | None = None
    textures: TexturePool | None = None
    environments: EnvironmentDraw | None = None
    camera: CameraSource | None = None
    grain: GrainDraw | None = None
    bump: BumpDraw | None = None
    OMIT_NONE = ("miscalibration", "textures", "environments", "camera", "grain", "bump")

    @model_validator(mode="after")
    def _reachable_depths(self) -> FamilyConfigBase:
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
        far_depth, view = largest_extent(self)
        if max(far_depth, view) > MAX_EXTENT:
            raise ValueError(
                f"the far depth (rig.fx high {self.rig.fx.high:g} * rig.baseline high "
                f"{self.rig.baseline.high:g} / (disparity.low {self.disparity.low:g} + "
                f"rig.doffs {self.rig.doffs:g}) = {far_depth:.4g} m) or the view's size "
                f"there ({view:.4g} m) is above {MAX_EXTENT:g} m: raise disparity.low or "
                f"lower rig.fx, rig.baseline or rig.width")
        return self

    def at_size(self, width: int, height: int) -> Self:
        """The same cameras and scenes rendered at ``width x height`` pixels
        (``mocha-synth generate --size``).

        Pixel quantities follow the resolution: ``rig.fx``, ``rig.doffs`` and the
        ``disparity`` range scale by ``sx = width / rig.width``, the miscalibration's
        ``cy_offset`` by ``sy = height / rig.height``. So the horizontal field of view,
        every metric quantity (baselines, depths, object sizes) and the disparity as a
        fraction of the image width are those of the config at its own size, and the
        sample of a seed shows the same kind of scene at any size. The result is
        validated again (a size no sampler can fill is a :class:`SpecError`).
        """
        sx, sy = width / self.rig.width, height / self.rig.height
        data = self.model_dump(mode="json")
        data["rig"].update(width=width, height=height, doffs=self.rig.doffs * sx,
                           fx=[self.rig.fx.low * sx, self.rig.fx.high * sx])
        data["disparity"] = [self.disparity.low * sx, self.disparity.high * sx]
        if self.miscalibration is not None:
            cy = self.miscalibration.cy_offset
            data["miscalibration"]["cy_offset"] = [cy.low * sy, cy.high * sy]
        # the package defines the union from this module, hence not a top-level import
        from scenes.families import validate_family_config

        try:  # through the union, so that error paths read as a file's
            return validate_family_config(data)
        except ValidationError as exc:
            raise SpecError(format_validation_error(exc, f"{self.family} at {width}x{height}")
                            ) from None


def depth_span(cfg: FamilyConfigBase) -> tuple[float, float, float, float]:
    """``(needed, worst span, near, usable far)`` in metres for ``cfg``'s sampler.

    Depths are ``fx B / (d + doffs)``; the span ``FAR_FRACTION * far - near`` grows with
    ``fx B``, so its worst case is at ``rig.fx.low * rig.baseline.low``. Needs
    ``disparity.low + rig.doffs > 0``.
    """
    fb = cfg.rig.fx.low * cfg.rig.baseline.low
    near = fb / (cfg.disparity.high + cfg.rig.doffs)
    far = FAR_FRACTION * fb / (cfg.disparity.low + cfg.rig.doffs)
    return cfg.min_depth_span, far - near, near, far


def largest_extent(cfg: FamilyConfigBase) -> tuple[float, float]:
    """``(far depth, view size there)`` in metres at their largest: the far depth
    ``fx B / (d_min + doffs)`` at the high ``fx``, ``B``, and the view's larger side at
    that depth, ``max(width, height) / fx * far = max(width, height) B / (d_min + doffs)``
    (whatever ``fx``). Needs ``disparity.low + rig.doffs > 0``."""
    d = cfg.disparity.low + cfg.rig.doffs
    far = cfg.rig.fx.high * cfg.rig.baseline.high / d
    return far, max(cfg.rig.width, cfg.rig.height) * cfg.rig.baseline.high / d


@dataclass(frozen=True)
class Family:
    """A family's registration (``FAMILY`` in its module, listed in
    scenes/families/__init__.py): its config class, whose ``family`` is a one-value
    ``Literal`` (its tag) and whose own block is the field of that name, and its sampler
    ``sample(cfg, rng) -> (SceneSpec, parameters)``."""

    config: type[FamilyConfigBase]
    sample: Callable[..., tuple[SceneSpec, dict]]

    @property
    def name(self) -> str:
        """The family's tag (``flying``): its config's ``family`` value."""
        (tag,) = get_args(self.config.model_fields["family"].annotation)
        return tag

    def default_block(self) -> dict:
        """The family's own block at its defaults, as ``dataset.json`` records it."""
        return self.config.model_fields[self.name].get_default(call_default_factory=True
                                                              ).model_dump(mode="json")
