"""The scene description: ``SceneSpec`` and its parts, pure JSON-serialisable data.

A ``SceneSpec`` holds a stereo rig, a list of objects (canonical primitives with
Mitsuba's definitions, or triangle meshes), lights and render settings. Nothing here
knows a renderer. Validation is strict: unknown keys, out-of-range values, non-rigid
camera poses and singular transforms are rejected with :class:`SpecError` naming the
field, e.g. ``scene.json: objects[0].material.shiny: unknown key``.

Canonical primitives (object space, before ``to_world``):
    rectangle  [-1, 1]^2 in the z = 0 plane, normal +z
    cube       [-1, 1]^3
    sphere     unit sphere at the origin (``to_world`` must be a similarity)
    cylinder   radius 1 around the z axis, z in [0, 1], open ends (no caps)
    disk       unit disk in the z = 0 plane, normal +z
    mesh       triangles from ``path`` (OBJ, PLY, GLB, STL, ... via trimesh) or inline
               ``vertices`` / ``faces``

``to_world`` is a 4x4 row-major affine matrix (last row 0 0 0 1). Units: metres.
See docs/scene-format.md for the complete format.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from scenes.errors import SpecError
from scenes.strict import (
    RGB,
    OmitsNone,
    Rows,
    Seed,
    Strict,
    Unit,
    format_validation_error,
    read_structured,
    register_tags,
    resolve_path,
    tagged_union,
    type_tags,
)
from scenes.tags import PARTICLE, THIN, VIEW_TAGS
from scenes.texture_spec import Texture

Matrix4 = list[list[float]]
#: Radiance or intensity: a grey value or RGB, never negative.
Power = Annotated[float, Field(ge=0.0)] | RGB
#: Pixel coordinates and offsets (principal point, doffs), in a range a float32 holds.
Pixels = Annotated[float, Field(ge=-1e6, le=1e6)]
#: Largest image (width * height) of a rig: 8192 x 8192.
MAX_PIXELS = 8192 * 8192


def _nonzero(v: list[float]) -> list[float]:
    if not np.linalg.norm(v) > 1e-9:
        raise ValueError("a direction must not be the zero vector")
    return v


Direction = Annotated[list[float], Field(min_length=3, max_length=3), AfterValidator(_nonzero)]
IDENTITY4: Matrix4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                      [0.0, 0.0, 0.0, 1.0]]


def _close(a: Any, b: Any, rtol: float = 1e-5, atol: float = 1e-8) -> bool:
    """``np.allclose(a, b, rtol, atol)`` of finite values, without its overhead (the
    transforms of a street sample are checked by the thousand)."""
    b = np.asarray(b, np.float64)
    return bool((np.abs(a - b) <= atol + rtol * np.abs(b)).all())


def _check_affine(m: Matrix4) -> Matrix4:
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (4, 4):
        raise ValueError("must be a 4x4 row-major matrix")
    if not np.isfinite(a).all():
        raise ValueError("has non-finite entries")
    if np.abs(a).max() > 1e6:
        raise ValueError("has entries above 1e6 (metres)")
    if not _close(a[3], [0, 0, 0, 1]):
        raise ValueError("last row must be [0, 0, 0, 1] (affine transform)")
    lin = a[:3, :3]
    if abs(np.linalg.det(lin)) < 1e-12:
        raise ValueError("matrix is not invertible")
    singular = np.linalg.svd(lin, compute_uv=False)  # np.linalg.cond's ratio
    if singular[0] / singular[-1] > 1e8:
        raise ValueError("matrix is not invertible")
    return [[float(x) for x in row] for row in m]


#: Largest rotation (degrees) of the true right camera away from the nominal one.
MAX_MISCALIBRATION_DEG = 10.0


class RigMiscalibration(Strict):
    """How the true right camera (camera 1) departs from the nominal, rectified one.

    Rotations are right-handed, in degrees, about the right camera's own OpenCV axes:
    ``pitch`` about x (right), ``yaw`` about y (down), ``roll`` about z (forward); the
    true camera's axes in the nominal right frame are ``Rz(roll) @ Ry(yaw) @ Rx(pitch)``,
    about the unchanged optical centre. ``focal_scale`` s gives the true right focal
    length ``fx1 = fx * (1 + s)`` (and ``fy1`` likewise: pixels stay square);
    ``cy_offset`` moves the true right principal point down by that many pixels.
    The images are rendered by the true cameras; ``calib.json`` keeps the nominal
    calibration in its usual keys and the true one in ``true`` (docs/mis-rectification.md).
    """

    roll: float = Field(default=0.0, ge=-MAX_MISCALIBRATION_DEG, le=MAX_MISCALIBRATION_DEG)
    pitch: float = Field(default=0.0, ge=-MAX_MISCALIBRATION_DEG, le=MAX_MISCALIBRATION_DEG)
    yaw: float = Field(default=0.0, ge=-MAX_MISCALIBRATION_DEG, le=MAX_MISCALIBRATION_DEG)
    focal_scale: float = Field(default=0.0, ge=-0.2, le=0.2)
    cy_offset: float = Field(default=0.0, ge=-1e3, le=1e3, description="pixels")

    @property
    def is_zero(self) -> bool:
        return not any((self.roll, self.pitch, self.yaw, self.focal_scale, self.cy_offset))


class RigSpec(OmitsNone):
    """Rectified stereo rig: intrinsics (pixels), baseline (metres), left-camera pose.

    ``miscalibration`` (default none) makes the true right camera depart from this
    nominal rig; an all-zero one is the same as none and is not written out, so a
    perfect rig's ``scene.json`` is the same with or without it.
    """

    width: int = Field(gt=0, le=16384)
    height: int = Field(gt=0, le=16384)
    fx: float = Field(gt=0, le=1e6)
    fy: float = Field(gt=0, le=1e6)
    cx: Pixels
    cy: Pixels
    baseline: float = Field(gt=0, le=1e3, description="metres, > 0")
    doffs: Pixels = 0.0
    to_world: Matrix4 = Field(default_factory=lambda: [r[:] for r in IDENTITY4])
    miscalibration: RigMiscalibration | None = None
    OMIT_NONE = ("miscalibration",)

    @field_validator("to_world")
    @classmethod
    def _rigid(cls, m: Matrix4) -> Matrix4:
        m = _check_affine(m)
        rot = np.asarray(m)[:3, :3]
        if not _close(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ValueError("camera pose must be a rigid transform (rotation + translation)")
        return m

    @field_validator("miscalibration")
    @classmethod
    def _zero_is_none(cls, m: RigMiscalibration | None) -> RigMiscalibration | None:
        return None if m is None or m.is_zero else m

    @model_validator(mode="after")
    def _image_size(self) -> RigSpec:
        if self.width * self.height > MAX_PIXELS:
            raise ValueError(f"width * height = {self.width * self.height} is above "
                             f"{MAX_PIXELS} pixels")
        return self


#: Largest ``MaterialSpec.bump`` (m of relief).
MAX_BUMP = 1.0
#: One ``texture_repeat`` factor.
Repeat = Annotated[float, Field(gt=0, le=10000)]


class MaterialSpec(OmitsNone):
    """Principled material parameters shared by every backend (all in [0, 1] but ior and
    bump)."""

    base_color: RGB = Field(default_factory=lambda: [0.8, 0.8, 0.8])
    roughness: Unit = 0.5
    metallic: Unit = 0.0
    specular: Unit = 0.5
    transmission: Unit = 0.0
    ior: float = Field(default=1.5, ge=1.0, le=3.0)
    #: A transmissive surface that is an infinitely thin pane (window glass, droplets'
    #: films): both sides refract back, so the light passes undeflected.
    thin: bool = False
    texture: Texture | None = None
    #: Times the texture repeats per UV unit, one number or ``[along u, along v]`` (the UV
    #: is scaled before the lookup and the bitmap wraps): a mesh's box-projected UV spans
    #: its largest extent, so a 40 m road with ``texture_repeat: 10`` shows one copy of
    #: the bitmap every 4 m; a 6 x 3 m wall rectangle with ``[3, 1.5]`` one every 2 m.
    texture_repeat: Repeat | Annotated[list[Repeat], Field(min_length=2, max_length=2)] = 1.0
    #: Relief (metres) of a bump map made from the texture: the surface is shaded as if
    #: displaced along its normal by ``bump`` times the texture's luminance (Rec. 709
    #: weights of its linear RGB, base colour included), so that seen from the side its
    #: normal points to, dark texels are hollows and bright ones ridges (one sheet: from
    #: behind, the other way round). Shading normals only: the geometry, and with it the
    #: ground truth, stays as it is. None: no bump. Needs a texture, and a surface that
    #: is not a thin pane (``thin`` and transmissive: it shows no texture).
    bump: Annotated[float, Field(gt=0, le=MAX_BUMP)] | None = None

    OMIT_NONE = ("bump",)

    @model_validator(mode="after")
    def _bump_on_a_texture(self) -> MaterialSpec:
        if self.bump is not None and self.texture is None:
            raise ValueError("bump needs a texture (its luminance is the height)")
        if self.bump is not None and self.thin and self.transmission > 0.0:
            raise ValueError("bump on a thin pane, which shows no texture")
        return self

    @property
    def repeat_uv(self) -> tuple[float, float]:
        """``texture_repeat`` as (along u, along v)."""
        r = self.texture_repeat
        return (float(r[0]), float(r[1])) if isinstance(r, list) else (float(r), float(r))


#: Inline mesh arrays: (V, 3) float64 vertex positions, (F, 3) int64 vertex indices.
Vertices = Rows(np.float64).annotation()
Faces = Rows(np.int64).annotation()


class ShapeSpec(Strict):
    """A canonical primitive or a triangle mesh (file ``path`` or inline arrays).

    ``vertices``: (V, 3) float64 metres, ``faces``: (F, 3) int64 vertex indices, both
    read-only numpy arrays (:class:`Rows`; lists in files). Shapes compare equal when
    their fields and arrays do.
    """

    type: Literal["rectangle", "cube", "sphere", "cylinder", "disk", "mesh"]
    path: str | None = None
    vertices: Vertices = None
    faces: Faces = None

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, name), getattr(other, name))
                   for name in type(self).model_fields)

    @model_validator(mode="after")
    def _mesh_source(self, info: ValidationInfo) -> ShapeSpec:
        inline = self.vertices is not None or self.faces is not None
        if self.type != "mesh":
            if self.path is not None or inline:
                raise ValueError(f"'{self.type}' takes no path, vertices or faces")
            return self
        if (self.path is None) == (not inline):
            raise ValueError("a mesh needs either 'path' or both 'vertices' and 'faces'")
        if inline and (self.vertices is None or self.faces is None):
            raise ValueError("a mesh needs both 'vertices' and 'faces'")
        base = (info.context or {}).get("base_dir")
        if self.path is not None and base is not None:
            if not resolve_path(self.path, base).is_file():
                raise ValueError(f"mesh file not found: {self.path}")
        return self


register_tags(*type_tags(ShapeSpec))


def _same(a: Any, b: Any) -> bool:
    """Whether two field values are equal, arrays by shape and value."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.shape == b.shape and bool(np.array_equal(a, b)))
    return a == b


class ObjectSpec(Strict):
    """One object: shape, placement, material and tags (:mod:`scenes.tags`: ``thin``,
    ``particle``, ``view0`` / ``view1``; others are kept and ignored)."""

    name: str = Field(min_length=1)
    shape: ShapeSpec
    to_world: Matrix4 = Field(default_factory=lambda: [r[:] for r in IDENTITY4])
    material: MaterialSpec = Field(default_factory=MaterialSpec)
    tags: list[str] = Field(default_factory=list)

    @field_validator("to_world")
    @classmethod
    def _affine(cls, m: Matrix4) -> Matrix4:
        return _check_affine(m)

    @model_validator(mode="after")
    def _per_view_objects_are_particles(self) -> ObjectSpec:
        if set(VIEW_TAGS) & set(self.tags) and not self.is_particle:
            raise ValueError("objects tagged view0/view1 must also be tagged particle")
        if set(VIEW_TAGS) <= set(self.tags):
            raise ValueError("an object tagged both view0 and view1 is in both views: "
                             "drop the view tags")
        return self

    def in_view(self, view: int) -> bool:
        """Whether the object exists for camera ``view`` (0 left, 1 right)."""
        return VIEW_TAGS[1 - view] not in self.tags

    @property
    def is_thin(self) -> bool:
        """Tagged ``thin``: a thin structure (wire, rod, fence bar), in the THIN mask."""
        return THIN in self.tags

    @property
    def is_particle(self) -> bool:
        """Tagged ``particle``: a raindrop, flake or droplet, not in the geometric truth."""
        return PARTICLE in self.tags

    @model_validator(mode="after")
    def _analytic_shape_transform(self) -> ObjectSpec:
        if self.shape.type not in ("sphere", "cylinder"):
            return self
        lin = np.asarray(self.to_world)[:3, :3]
        g = lin.T @ lin  # Gram matrix of the transformed axes
        if self.shape.type == "sphere" and not _close(g, g[0, 0] * np.eye(3), rtol=1e-6):
            raise ValueError("to_world of a sphere must be a rotation, uniform scale and "
                             "translation (use a mesh for ellipsoids)")
        if self.shape.type == "cylinder" and not (
                _close(g[0, 0], g[1, 1], rtol=1e-6)
                and _close(np.array([g[0, 1], g[0, 2], g[1, 2]]), 0.0, atol=1e-9 * g.max())):
            raise ValueError("to_world of a cylinder must scale x and y equally and keep the "
                             "axes orthogonal (use a mesh for elliptic cylinders)")
        return self


class ConstantLight(Strict):
    """Uniform environment radiance (scalar grey or RGB)."""

    type: Literal["constant"]
    radiance: Power = 1.0


class SunSkyLight(Strict):
    """Hosek-Wilkie sun and sky; ``sun_direction`` points towards the sun (world frame)."""

    type: Literal["sunsky"]
    sun_direction: Direction = Field(default_factory=lambda: [0.3, -1.0, 0.4])
    turbidity: float = Field(default=3.0, ge=1.0, le=10.0)
    albedo: Unit = 0.3
    sun_scale: float = Field(default=1.0, ge=0)
    sky_scale: float = Field(default=1.0, ge=0)


class PointLight(Strict):
    """Isotropic point light; ``intensity`` in W/sr (scalar or RGB)."""

    type: Literal["point"]
    position: Annotated[list[float], Field(min_length=3, max_length=3)]
    intensity: Power = 10.0


class SpotLight(Strict):
    """Spot light at ``position`` aimed at ``target``; angles in degrees."""

    type: Literal["spot"]
    position: Annotated[list[float], Field(min_length=3, max_length=3)]
    target: Annotated[list[float], Field(min_length=3, max_length=3)]
    intensity: Power = 10.0
    cutoff_angle: float = Field(default=30.0, gt=0, lt=90)
    beam_width: float = Field(default=25.0, gt=0, lt=90)

    @model_validator(mode="after")
    def _aimed(self) -> SpotLight:
        _nonzero(np.subtract(self.target, self.position))
        return self


class AreaLight(Strict):
    """Emitting rectangle (canonical rectangle placed by ``to_world``), radiance in W/m^2/sr.

    Area lights are not part of the geometric ground truth (they are not objects).
    """

    type: Literal["area"]
    to_world: Matrix4
    radiance: Power = 5.0

    @field_validator("to_world")
    @classmethod
    def _affine(cls, m: Matrix4) -> Matrix4:
        return _check_affine(m)


class EnvmapLight(Strict):
    """HDR environment map: an equirectangular OpenEXR file of linear RGB radiance
    (W/m^2/sr) times ``intensity``, all around the scene at infinity. Exactly one of
    ``builtin`` (a name of :data:`scenes.environments.BUILTIN_ENVIRONMENTS`, resolved in
    the installed bpy) and ``path`` (relative to the scene file's folder). The map's top
    row is towards ``world_up``; ``rotation`` (degrees) turns it about ``world_up``
    (right-handed). ``sha256``, when given, must be the file's hash. Light only: the
    ground truth never sees it (sky pixels stay SKY)."""

    type: Literal["envmap"]
    builtin: str | None = Field(default=None, min_length=1)
    path: str | None = Field(default=None, min_length=1)
    rotation: float = Field(default=0.0, ge=-360.0, le=360.0)
    intensity: float = Field(default=1.0, ge=0.0, le=1e6)
    sha256: Annotated[str, Field(pattern="^[0-9a-f]{64}$")] | None = None

    @model_validator(mode="after")
    def _one_source(self, info: ValidationInfo) -> EnvmapLight:
        if (self.builtin is None) == (self.path is None):
            raise ValueError("give exactly one of 'builtin' (a built-in environment name) "
                             "and 'path' (an .exr file)")
        base = (info.context or {}).get("base_dir")
        if self.path is not None and base is not None \
                and not resolve_path(self.path, base).is_file():
            raise ValueError(f"environment map not found: {self.path}")
        return self


#: The light models, listed once: the union :data:`Light` derives from it.
LIGHT_MODELS = (ConstantLight, SunSkyLight, PointLight, SpotLight, AreaLight, EnvmapLight)
Light = tagged_union(*LIGHT_MODELS)


class FogSpec(Strict):
    """Homogeneous fog in a ball around the rig.

    ``density`` is the extinction coefficient sigma_t in 1/m (meteorological visibility
    is about 3 / density); ``albedo`` the single-scattering albedo; ``radius`` (m) the
    fog ball around the left camera. ``mode``:

    * ``composite`` (default): the clear image J is rendered without the medium and
      fogged with Koschmieder's law I = J t + A (1 - t), t the exact transmittance of the
      ground truth, A the airlight (``airlight``, linear RGB, or when null measured from
      the clear left render: ``albedo`` times the mean sky radiance, or the mean image
      radiance where no sky is seen; see render/imaging/fog.py). Smooth and exact, no Monte
      Carlo noise from the medium.
    * ``volumetric``: the homogeneous participating medium path-traced (volpath), light
      from the sky entering through the ball's surface; noisier at the same spp.
    """

    density: float = Field(gt=0, le=10)
    albedo: RGB = Field(default_factory=lambda: [0.9, 0.9, 0.9])
    radius: float = Field(default=60.0, gt=0)
    mode: Literal["composite", "volumetric"] = "composite"
    airlight: RGB | None = None


#: Largest ``SensorSpec.sharpen`` (unsharp-mask amount) and the mask's Gaussian radius (px).
MAX_SHARPEN = 4.0
SHARPEN_SIGMA_PX = 2.0


class SensorSpec(OmitsNone):
    """Camera sensor model of one view, applied to linear radiance (see render/imaging/sensor.py).

    ``exposure_ev`` scales by 2**ev; ``white_balance`` multiplies R, G, B; ``full_well``
    is the photo-electron count at value 1.0 (shot noise; 0 = noiseless); ``read_noise``
    the Gaussian std in linear units; ``gain`` multiplies signal and noise after capture;
    ``vignetting`` in [0, 1] blends towards cos^4 falloff; ``sharpen`` (when set) is a
    signed sharpness (radius :data:`SHARPEN_SIGMA_PX`): above 0 the image processor's
    unsharp-mask amount on the encoded image after the noise, below 0 a softer lens (a
    blend of the radiance towards its blur before the noise, -1 the blur itself);
    ``jpeg_quality`` (1-95) applies JPEG compression artefacts when set.

    ``metering`` ``auto`` meters the pair (render/imaging/exposure.py): the left view's linear
    luminance is scaled so its geometric mean lands on ``metering_key`` times
    2**``exposure_ev``, but never so far that more than ``metering_clip`` of its pixels
    clip; ``exposure_bias_ev`` is applied after that cap (deliberate over- or
    under-exposure, which may clip). ``off``: the radiance is scaled by 2**(exposure_ev
    + exposure_bias_ev) and nothing else.
    """

    metering: Literal["off", "auto"] = "off"
    metering_key: float = Field(default=0.18, gt=0, le=1)
    metering_clip: float = Field(default=0.005, ge=0, le=0.5)
    exposure_bias_ev: float = Field(default=0.0, ge=-10, le=10)
    exposure_ev: float = Field(default=0.0, ge=-10, le=10)
    gain: float = Field(default=1.0, gt=0, le=64)
    white_balance: RGB = Field(default_factory=lambda: [1.0, 1.0, 1.0])
    full_well: float = Field(default=0.0, ge=0)
    read_noise: float = Field(default=0.0, ge=0, le=1)
    vignetting: Unit = 0.0
    sharpen: float | None = Field(default=None, ge=-1, le=MAX_SHARPEN)
    jpeg_quality: int | None = Field(default=None, ge=1, le=95)

    OMIT_NONE = ("sharpen",)


class SensorPair(Strict):
    """Sensor settings of both views; ``right`` defaults to the same as ``left``."""

    left: SensorSpec = Field(default_factory=SensorSpec)
    right: SensorSpec | None = None

    def view(self, view: int) -> SensorSpec:
        return self.left if view == 0 or self.right is None else self.right


class RenderSpec(Strict):
    """Render settings: samples per pixel, path depth, integrator seed, denoiser."""

    spp: int = Field(default=64, ge=1, le=65536)
    max_depth: int = Field(default=8, ge=1, le=64)
    seed: Seed = 0
    #: Denoiser of each view's linear radiance before the sensor model: ``off``, or
    #: ``oidn`` (Intel Open Image Denoise guided by albedo and normal; render.imaging.denoise).
    denoise: Literal["off", "oidn"] = "off"


class SceneSpec(Strict):
    """A complete stereo scene. Object ``i`` gets instance id ``i + 1`` (0 = sky)."""

    rig: RigSpec
    objects: list[ObjectSpec] = Field(default_factory=list)
    lights: list[Light] = Field(default_factory=list)
    render: RenderSpec = Field(default_factory=RenderSpec)
    fog: FogSpec | None = None
    sensor: SensorPair = Field(default_factory=SensorPair)
    #: World "up" (for the sky model); the default suits worlds in OpenCV axes (y down).
    world_up: Direction = Field(default_factory=lambda: [0.0, -1.0, 0.0])

    @model_validator(mode="after")
    def _unique_names(self) -> SceneSpec:
        seen: set[str] = set()
        for obj in self.objects:
            if obj.name in seen:
                raise ValueError(f"duplicate object name '{obj.name}'")
            seen.add(obj.name)
        return self

    @model_validator(mode="after")
    def _one_environment(self) -> SceneSpec:
        envs = [lt.type for lt in self.lights if lt.type in ("constant", "sunsky", "envmap")]
        if "envmap" in envs and len(envs) > 1:
            raise ValueError(f"an envmap light is the scene's one environment emitter "
                             f"(got {', '.join(envs)}; Mitsuba takes one)")
        return self

    def with_spp(self, spp: int | None) -> SceneSpec:
        """A copy rendering with ``spp`` samples per pixel (unchanged for None)."""
        if spp is None:
            return self
        return self.model_copy(update={"render": self.render.model_copy(update={"spp": spp})})

    # ---------------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict holding every field (defaults included)."""
        return self.model_dump(mode="json")

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"

    @classmethod
    def from_dict(cls, data: Any, source: str = "scene", base_dir: Path | None = None
                  ) -> SceneSpec:
        """Validate ``data``; errors raise :class:`SpecError` ``"<source>: <field>: <why>"``.

        ``base_dir``, when given, is where relative mesh paths are resolved and checked.
        """
        try:
            return cls.model_validate(data, context={"base_dir": base_dir})
        except ValidationError as exc:
            raise SpecError(format_validation_error(exc, source)) from None
        except RecursionError:
            raise SpecError(f"{source}: nested too deeply") from None

    @classmethod
    def load(cls, path: Path | str) -> SceneSpec:
        """Read a JSON or YAML scene file; relative mesh paths resolve from its folder."""
        path = Path(path)
        return cls.from_dict(read_structured(path), str(path), base_dir=path.parent.resolve())
