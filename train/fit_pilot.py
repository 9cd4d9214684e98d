"""Pilot renders of a family for ``mocha-synth fit-camera --family CONFIG``.

A corpus's median gradient, saturation and L/R residual are set by its scenes as much as by
its camera, so they cannot be fitted on the real images alone. With ``--family``, the fit
renders a few pilot samples of that family through the camera fitted so far (the family
config with the camera's ``rig``, ``sensor`` and ``disparity`` where it says ``camera``,
no miscalibration; dataset seed :data:`PILOT_SEED`, so not the samples of a corpus
generated at another seed) as ``generate`` renders them, and then searches on the pilots'
linear radiance, with each sample's own drawn cameras (metered exposure, white balance,
vignetting, twin gain) and only the searched settings replaced:

1. the sharpness ``s`` (``SensorSpec.sharpen`` in ``[-1, FIT_SHARPEN]``: a softer lens
   below 0, the processor's unsharp mask above) so that the pilots' median
   ``gradient_median`` equals the real median. :data:`FIT_SHARPEN` is what a camera's
   processor gives; beyond it the gradient would come from halos at edges (which also
   clip highlights), that is the family's scenes lacking the real pairs' detail, so the
   fit stops there and says so;
2. the noise factor ``k`` (``full_well / k**2``, ``read_noise * k``, as the proxy search
   of :mod:`train.fit_camera`) for the median ``noise_sigma`` (sharpening sharpens the
   noise, so 1 and 2 alternate, :data:`ROUNDS` times);
3. the ``metering_clip`` for the median ``saturated`` share (:class:`Saturation`), in
   the same rounds: for a clipping camera (the real pairs clip, so the key is the highest
   and the highlight cap sets the exposure) the real median; for one that does not clip,
   within its highlight allowance (the largest real share, the search's upper bound), the
   middle of the real range: the pilots' noise and highlights add saturated pixels of
   their own, and the real median, often 0, no metering reaches without letting the one
   brightest pixel set the exposure;
4. then the L/R residual's median ``lr_residual``, over the pilot's own ground truth
   (valid, non-occluded pixels whose match is inside the right image): the rectification
   error ``e`` (px; the camera's ``cy_offset`` is drawn in ``[-e, e]``; the right view's
   radiance moved down by the median draw ``e / 2``, bilinear). Where the pilots' residual
   without any rectification error already exceeds the real one, the fit lowers the
   twins' gain mismatch instead (a factor ``m`` in ``[0, 1]`` on each right camera's
   departure ``gain - 1``, so on ``camera_mismatch_gain``): the mismatch measured on the
   real pairs is a ratio of linear levels, and a family whose scenes are brighter than
   the real pairs turns the same ratio into larger level differences.

Each is a bounded scalar search (Brent) of ``|log(simulated / real)|``; each column grows
monotonically with its parameter. A pilot's noise comes from the same generator for every
candidate, so a score is a deterministic function of its parameter.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy import ndimage, optimize

from render.imaging.exposure import pair_exposure
from render.imaging.sensor import apply_sensor
from render.io import read_exr
from render.options import RenderOptions
from render.pipeline import render_sample
from render.rig import StereoRig
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene
from scenes.families.camera import CameraFile
from scenes.spec import SensorPair
from scenes.strict import read_structured
from train.datasets.ours import DECODED_FILES, decode_ours
from train.fit_camera import image_columns, median_of, residual_region
from train.stats import gradient_statistics, noise_sigma, photometric_residual, saturated_share

#: The strongest sharpening the fit gives (the scene format allows up to MAX_SHARPEN).
FIT_SHARPEN = 1.5
#: Dataset seed of the pilot samples.
PILOT_SEED = 1
#: Alternations of the sharpness, noise (and clip) searches.
ROUNDS = 2
#: Bounds of the noise factor ``k`` (as :data:`train.fit_camera.NOISE_FACTORS`), of a
#: clipping camera's ``metering_clip`` and of the rectification error (px, as
#: :data:`train.fit_camera.RECTIFICATION_ERRORS_PX`).
NOISE_FACTOR_BOUNDS = (1 / 8, 8.0)
CLIP_BOUNDS = (0.0, 0.5)
RECTIFICATION_BOUNDS_PX = (0.0, 2.0)


@dataclass(frozen=True)
class Pilot:
    """One pilot pair: ``linear`` the two views' (H, W, 3) radiance after fog, ``sensors``
    the sample's cameras, ``k`` their (3, 3) intrinsics, ``disparity`` the left view's
    ground truth (H, W) px and ``region`` (H, W) bool the pixels of the L/R residual (None:
    the pilot is used for the left-view columns only)."""

    linear: tuple[np.ndarray, np.ndarray]
    sensors: SensorPair
    k: tuple[np.ndarray, np.ndarray]
    disparity: np.ndarray | None = None
    region: np.ndarray | None = None


@dataclass(frozen=True)
class Setting:
    """The searched settings: sharpness, noise factor, metering clip (None: the cameras'
    own), rectification error (px) and the factor on the twins' gain mismatch."""

    sharpen: float = 0.0
    noise_factor: float = 1.0
    metering_clip: float | None = None
    rectification: float = 0.0
    mismatch: float = 1.0


@dataclass(frozen=True)
class Saturation:
    """The metering clip's search: the ``target`` median saturated share in the metering
    clip's ``bounds`` (shares)."""

    target: float
    bounds: tuple[float, float]


@dataclass(frozen=True)
class PilotFit:
    """The searched :class:`Setting` and the pilots' median columns there."""

    setting: Setting
    columns: dict[str, float]


def check_family(config: Path) -> None:
    """Fail before any fitting (one-line :class:`SpecError`) when the family config
    ``config`` is missing or not a YAML / JSON mapping; its keys are validated with the
    fitted camera applied (:func:`render_pilots`), as their bounds depend on it."""
    if not isinstance(read_structured(Path(config)), dict):
        raise SpecError(f"{config}: a family config is a mapping of keys")


def render_pilots(config: Path, camera: CameraFile, count: int, spp: int | None,
                  say=lambda _text: None) -> list[Pilot]:
    """``count`` pilot samples of the family config ``config`` through ``camera`` (its
    miscalibration dropped), rendered as ``generate`` does (``spp`` overrides the
    config's) into a temporary folder that is removed afterwards."""
    cfg = load_family_config(config, camera).model_copy(update={"miscalibration": None})
    pilots = []
    with tempfile.TemporaryDirectory(prefix="mocha-pilot-") as tmp:
        for i in range(count):
            spec, _ = sample_scene(cfg, PILOT_SEED, i)
            spec = spec.with_spp(spp)
            folder = Path(tmp) / f"{i:06d}"
            render_sample(spec, folder, RenderOptions(linear_exr=True))
            views = []
            for v in (0, 1):
                exr = read_exr(folder / f"im{v}.exr")
                views.append(np.stack([exr[c] for c in "RGB"], axis=-1).astype(np.float64))
            truth = decode_ours(folder.name, {f: (folder / f).read_bytes() for f in DECODED_FILES},
                                str(folder))
            rig = StereoRig.from_spec(spec.rig)
            pilots.append(Pilot(tuple(views), spec.sensor, (rig.K(0), rig.K(1)),
                                truth["disparity"][0].numpy().astype(np.float64),
                                residual_region(truth)))
            say(f"pilot {i + 1}/{count} rendered ({cfg.family}, {spec.rig.width}x"
                f"{spec.rig.height}, {spec.render.spp} spp)")
    return pilots


def _cameras(p: Pilot, at: Setting) -> SensorPair:
    def one(view: int):
        s = p.sensors.view(view)
        update = {"full_well": s.full_well / at.noise_factor**2,
                  "read_noise": s.read_noise * at.noise_factor, "sharpen": at.sharpen}
        if at.metering_clip is not None:
            update["metering_clip"] = at.metering_clip
        if view == 1:
            update["gain"] = 1.0 + (s.gain - 1.0) * at.mismatch
        return s.model_copy(update=update)

    return SensorPair(left=one(0), right=one(1))


def develop_left(i: int, p: Pilot, at: Setting) -> np.ndarray:
    """Pilot ``i``'s (H, W, 3) left image (levels, float) at setting ``at`` (its
    rectification error aside, which moves the right view only)."""
    cams = _cameras(p, at)
    return apply_sensor(p.linear[0], cams.view(0), p.k[0], np.random.default_rng([i, 0]),
                        pair_exposure(p.linear[0], cams)[0]).astype(np.float64)


def develop_right(i: int, p: Pilot, at: Setting) -> np.ndarray:
    """Pilot ``i``'s (H, W, 3) right image (levels, float) at ``at``: the radiance moved
    down by ``at.rectification / 2`` px."""
    cams = _cameras(p, at)
    moved = ndimage.shift(p.linear[1], (at.rectification / 2, 0, 0), order=1, mode="nearest")
    return apply_sensor(moved, cams.view(1), p.k[1], np.random.default_rng([i, 1]),
                        pair_exposure(p.linear[0], cams)[1]).astype(np.float64)


def _lefts(pilots: list[Pilot], at: Setting) -> list[np.ndarray]:
    return [develop_left(i, p, at) for i, p in enumerate(pilots)]


def lr_residual(pilots: list[Pilot], at: Setting, lefts: list[np.ndarray]) -> float:
    """Median L/R residual (levels) of the pilots with ground truth at ``at``, against
    their left images ``lefts`` at ``at`` (:func:`develop_left`)."""
    return median_of(photometric_residual(left, develop_right(i, p, at), p.disparity, p.region)
                     for i, (p, left) in enumerate(zip(pilots, lefts, strict=True))
                     if p.region is not None)


def pilot_columns(pilots: list[Pilot], at: Setting) -> dict[str, float]:
    """Median ``noise_sigma``, ``saturated`` (share), ``gradient_median`` and (where the
    pilots have ground truth) ``lr_residual`` of the pilots at ``at``."""
    lefts = _lefts(pilots, at)
    out = image_columns(lefts)
    if any(p.region is not None for p in pilots):
        out["lr_residual"] = lr_residual(pilots, at, lefts)
    return out


def _match(column, target: float, bounds: tuple[float, float]) -> float:
    """The parameter in ``bounds`` whose ``column(parameter)`` is nearest ``target``."""
    score = lambda x: abs(np.log(max(column(x), 1e-6) / max(target, 1e-6)))  # noqa: E731
    return float(optimize.minimize_scalar(score, bounds=bounds, method="bounded",
                                          options={"xatol": 1e-2}).x)


def _left_median(pilots: list[Pilot], at: Setting, statistic) -> float:
    return median_of(statistic(img) for img in _lefts(pilots, at))


def _gradient(image: np.ndarray) -> float:
    return gradient_statistics(image)[0]


def fit_on_pilots(pilots: list[Pilot], real: dict[str, float],
                  saturation: Saturation | None) -> PilotFit:
    """The :class:`Setting` (module docstring) that brings the pilots' median columns to
    ``real`` (``gradient_median``, ``noise_sigma``, where given ``lr_residual``) and, unless
    ``saturation`` is None (the cameras' metering clip kept), the saturated share to its
    target."""
    at = Setting(metering_clip=None if saturation is None
                 else pilots[0].sensors.view(0).metering_clip)
    for _ in range(ROUNDS):
        at = replace(at, sharpen=_match(
            lambda x, at=at: _left_median(pilots, replace(at, sharpen=x), _gradient),
            real["gradient_median"], (-1.0, FIT_SHARPEN)))
        at = replace(at, noise_factor=float(np.exp(_match(
            lambda x, at=at: _left_median(pilots, replace(at, noise_factor=float(np.exp(x))),
                                          noise_sigma),
            real["noise_sigma"], tuple(np.log(NOISE_FACTOR_BOUNDS))))))
        if saturation is not None:
            at = replace(at, metering_clip=_match(
                lambda x, at=at: _left_median(pilots, replace(at, metering_clip=x),
                                              saturated_share),
                saturation.target, saturation.bounds))
    target = real.get("lr_residual")
    if target and any(p.region is not None for p in pilots):
        lefts = _lefts(pilots, at)  # both move the right view only
        if lr_residual(pilots, at, lefts) > target:
            at = replace(at, mismatch=_match(
                lambda x, at=at: lr_residual(pilots, replace(at, mismatch=x), lefts),
                target, (0.0, 1.0)))
        else:
            at = replace(at, rectification=_match(
                lambda x, at=at: lr_residual(pilots, replace(at, rectification=x), lefts),
                target, RECTIFICATION_BOUNDS_PX))
    return PilotFit(at, pilot_columns(pilots, at))
