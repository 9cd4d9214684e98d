"""``mocha-synth fit-camera``: fit the rig and the sensor model to a user's real pairs.

The method (docs/realism.md, "Fitting your camera"):

Estimated directly from the real pairs (any loader's format, with or without ground truth):

* image size: the size most pairs have; ``rig.fx`` and ``rig.baseline``: the range over
  the pairs of ``K0[0, 0]`` and ``|T_x|`` of the loader's calibration; ``rig.doffs``: the
  median of ``K1[0, 2] - K0[0, 2]``;
* ``disparity``: the 1st to 99th percentile of the valid ground truth over all pairs
  (OpenCV SGBM's output where a pair has none);
* exposure: ``sensor.key`` spans the pairs' geometric mean of the linear luminance (the
  quantity the metering maps to the key), or, where the real pairs clip at least
  :data:`CLIPPING_CAMERA` of their pixels (a camera exposed for the scene that lets its
  sky burn out), the key's maximum: the metering's highlight cap then sets every pair's
  exposure, so each clips the real share whatever the scene's dynamic range, and
  ``sensor.metering_clip`` is the median saturated share. A camera that does not clip
  gets the largest share of its pairs as ``metering_clip`` (its highlight allowance: the
  cap at the median, often 0, would let the one brightest pixel of a render, a specular
  highlight or the sun, set the exposure of the whole image; with ``--family`` the pilots
  search it below that);
* noise shape: in flat patches (the quietest fifth of the blurred gradient energy, not
  clipped) the robust variance of the high-pass residual ``I - G_1px * I`` per brightness
  bin, in linear units, fitted by non-negative least squares to ``x / full_well +
  read_noise**2`` (shot and read noise, render/imaging/sensor.py);
* ``sensor.vignetting``: the strength ``v`` whose falloff ``(1 - v) + v cos^4`` best explains
  the level ratio of matched pixels (:func:`matched_vignetting`: a surface point seen
  off-axis by different amounts in the two views, so the scene cancels); without ground
  truth, the radial profile of every view (:func:`radial_vignetting`, biased by content);
* colour: the pairs' linear channel means relative to G; ``white_balance_jitter`` their
  largest relative spread between pairs;
* left/right: over matched pixels (ground truth, non-occluded) the right / left ratio of
  linear levels per pair: the median over pairs (``fit.lr_gain``); the 10th to 90th
  percentile over the pairs of a pair's departure from 1 (``camera_mismatch_gain_min``
  to ``camera_mismatch_gain``: the twin's gain departure is drawn in that range, with a
  random sign; ``fit.mismatch_gain``) and twice the median departure of a pair's
  channels from the pair's (``camera_mismatch_colour``: drawn in ``+-c``);
* JPEG: the ratio of the mean absolute step across 8-pixel block edges to the one inside
  blocks (``fit.blockiness``); above :data:`JPEG_BLOCKINESS` every sample gets JPEG.

Searched, by applying the sensor model (:func:`render.imaging.sensor.apply_sensor`) to
clean proxies of the real left images (no re-rendering) and scoring against the real data
set's median of the ``train.stats`` columns, ``|log(simulated / real)|``. A proxy is the
real image through OpenCV's coloured non-local means at a strength (``h`` = 8 x the real
noise sigma) that also removes fine texture, linearised: edges and smooth surfaces, as a
denoised render is, so that the camera's noise makes the column by itself:

1. a factor ``k`` on the noise (``full_well / k**2``, ``read_noise * k``), scored on
   ``noise_sigma`` (the wavelet estimate also counts the real pairs' fine texture, which
   the proxies lack, so the column rather than the flat-patch noise alone is matched);
2. the rectification error ``e`` (px): the camera's ``miscalibration`` block moves the
   right principal point by ``cy_offset`` drawn in ``[-e, e]`` in every sample, scored on
   ``lr_residual`` with the right view the same proxy shifted down by the median draw
   ``e / 2`` (bilinear) at the median gain departure, over the pixels the real
   residual was measured on. Real residuals hold the rectification and ground-truth error
   of the real rig (MiddEval3 states a vertical one, ``dyavg``); ours are exact, so a
   vertical misalignment stands for all of it, up to :data:`RECTIFICATION_ERRORS_PX`'s
   2 px (beyond that a rig does not count as rectified; what is left is recorded in
   ``fit.simulated``).

With a family config (``--family``), the noise factor, the sharpness, the
``metering_clip`` and the rectification error (or, where the family's scenes make a
larger residual than the real pairs even without one, a lower twin gain mismatch) are
searched on pilot renders of that family through the camera instead
(:mod:`train.fit_pilot`); the proxies' columns at the result are still recorded in
``fit.simulated``, the pilots' in ``fit.pilot``, the measured mismatch in
``fit.mismatch_gain``.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy import ndimage, optimize

from render.imaging.exposure import LUMA as LINEAR_LUMA
from render.imaging.sensor import apply_sensor, off_axis_cos4
from scenes.colour import srgb_to_linear
from scenes.errors import SpecError
from scenes.families.camera import CameraFile
from scenes.spec import SensorSpec
from train.evaluate import SGBMMethod, open_dataset
from train.metrics import regions
from train.stats import (
    gradient_statistics,
    hwc_levels,
    noise_sigma,
    pair_statistics,
    photometric_residual,
    saturated_share,
    summarise,
)

#: The ``train.stats`` columns the fit records (and the must-show of issue 27 compares).
SCORED = ("noise_sigma", "saturated", "gradient_median", "lr_residual")
#: Median saturated share from which the real camera counts as exposed to its highlight
#: cap (the key is then the highest the scene format allows).
CLIPPING_CAMERA = 0.01
#: Blockiness above which the real images count as JPEG-compressed.
JPEG_BLOCKINESS = 1.15
#: Noise factors ``k`` and rectification errors ``e`` (px, at most 2) the search tries.
NOISE_FACTORS = np.geomspace(1 / 8, 8, 61)
RECTIFICATION_ERRORS_PX = np.round(np.arange(0.0, 2.001, 0.1), 1)
#: Shot / read noise shape used when the flat patches show no noise (a mid-range camera).
FALLBACK_NOISE = (15000.0, 0.001)
#: Pilot renders of ``--family`` (train/fit_pilot.py) unless the command says otherwise:
#: a flying sample's L/R residual spreads over 4-13 levels, and the median of twelve
#: pilots missed the population's by 1.7 levels (KITTI flying) where 24 met it within 0.2
#: (docs/realism.md, tenth session).
PILOTS = 24
#: The gray level (linear) at which :func:`noise_at` states a noise level.
MID_GREY = 0.18


def srgb_slope(x: np.ndarray) -> np.ndarray:
    """d sRGB / d linear at linear ``x`` (both in [0, 1])."""
    x = np.maximum(np.asarray(x, np.float64), 1e-6)
    return np.where(x <= 0.0031308, 12.92, 1.055 / 2.4 * x ** (1 / 2.4 - 1))


def noise_at(full_well: float, read_noise: float, x: float = MID_GREY) -> float:
    """Noise sigma in 8-bit levels at linear level ``x`` of shot noise at ``full_well``
    (0: none) and read noise ``read_noise`` (linear), after sRGB encoding."""
    var = (x / full_well if full_well > 0 else 0.0) + read_noise**2
    return float(255.0 * srgb_slope(x) * np.sqrt(var))


def noise_shape(images: list[np.ndarray]) -> tuple[float, float]:
    """(full well, read noise) of ``(H, W, 3)`` level images from their flat patches
    (module docstring); :data:`FALLBACK_NOISE` when no noise shows."""
    impulse = np.zeros((9, 9))
    impulse[4, 4] = 1.0
    gain = float(np.sum((impulse - ndimage.gaussian_filter(impulse, 1.0)) ** 2))
    levels, variances = [], []
    for img in images:
        grey = img.mean(axis=-1)
        blurred = ndimage.gaussian_filter(grey, 1.0)
        gy, gx = np.gradient(blurred)
        energy = ndimage.uniform_filter(gx**2 + gy**2, 7)
        mean = ndimage.uniform_filter(img, (7, 7, 1))
        flat = ((energy <= np.quantile(energy, 0.2))[..., None]
                & (mean > 3) & (mean < 250)
                & (ndimage.minimum_filter(img, (7, 7, 1)) > 1)
                & (ndimage.maximum_filter(img, (7, 7, 1)) < 254))
        residual = img - ndimage.gaussian_filter(img, (1.0, 1.0, 0))
        levels.append(mean[flat])
        variances.append(residual[flat])
    x = srgb_to_linear(np.concatenate(levels) / 255.0)
    r = np.concatenate(variances)
    if x.size < 1000:
        return FALLBACK_NOISE
    edges = np.unique(np.quantile(x, np.linspace(0, 1, 13)))
    bins = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    rows, target = [], []
    for b in range(len(edges) - 1):
        sel = bins == b
        if sel.sum() < 100:
            continue
        mad = np.median(np.abs(r[sel] - np.median(r[sel])))
        sigma_levels = 1.4826 * mad / np.sqrt(gain)
        xb = float(np.median(x[sel]))
        rows.append([xb, 1.0])
        target.append((sigma_levels / (255.0 * srgb_slope(xb))) ** 2)
    if len(rows) < 2:
        return FALLBACK_NOISE
    (a, b), _ = optimize.nnls(np.asarray(rows), np.asarray(target))
    if a <= 0 and b <= 0:
        return FALLBACK_NOISE
    return (1.0 / a if a > 0 else 0.0), float(np.sqrt(b))


def radial_vignetting(views: list[tuple[np.ndarray, np.ndarray]], bins: int = 16) -> float:
    """Vignetting ``v`` in [0, 1] from the radial profiles of ``(image levels (H, W, 3),
    K (3, 3))`` views (module docstring; scene content biases it, so it is used only where
    no pair has matched pixels)."""
    profiles = []
    for img, k in views:
        y = srgb_to_linear(img / 255.0) @ LINEAR_LUMA
        c4 = off_axis_cos4(k, img.shape[1], img.shape[0])
        ok = (y > 0.002) & (img.max(axis=-1) < 254)
        if ok.sum() < 100 or c4.min() > 0.97:
            continue
        edges = np.quantile(c4[ok], np.linspace(0, 1, bins + 1))
        idx = np.clip(np.searchsorted(edges, c4[ok], side="right") - 1, 0, bins - 1)
        centre = np.array([np.median(c4[ok][idx == b]) for b in range(bins)])
        med = np.array([np.median(y[ok][idx == b]) for b in range(bins)])
        profiles.append((centre, np.log(med)))
    if not profiles:
        return 0.0

    def cost(v: float) -> float:
        total = 0.0
        for centre, logm in profiles:
            r = logm - np.log((1 - v) + v * centre)
            total += float(np.sum((r - r.mean()) ** 2))
        return total

    return float(optimize.minimize_scalar(cost, bounds=(0.0, 1.0), method="bounded").x)


def matched_vignetting(matches: list[dict]) -> float:
    """Vignetting ``v`` in [0, 1] from matched pixels (:func:`matches`): a surface point
    seen at off-axis ``cos^4`` values ``c0`` (left) and ``c1`` (right) has the linear level
    ratio ``g ((1 - v) + v c1) / ((1 - v) + v c0)`` whatever the scene; ``v`` (on a grid
    of 0.005) minimises the mean absolute deviation of ``log(l1 / l0)`` minus that model
    from its median (the free ``g``: the L/R gain)."""
    log_r = np.concatenate([np.log(m["l1"] / m["l0"]).mean(axis=-1) for m in matches])
    c0 = np.concatenate([m["c0"] for m in matches])
    c1 = np.concatenate([m["c1"] for m in matches])
    best = (np.inf, 0.0)
    for v in np.linspace(0.0, 1.0, 201):
        res = log_r - np.log((1 - v) + v * c1) + np.log((1 - v) + v * c0)
        cost = float(np.mean(np.abs(res - np.median(res))))
        if cost < best[0]:
            best = (cost, float(v))
    return best[1]


def blockiness(image: np.ndarray) -> float:
    """Mean absolute step across 8-pixel block edges over the one elsewhere, of the grey
    ``(H, W, 3)`` image, averaged over both directions (about 1 without JPEG)."""
    grey = image.mean(axis=-1)
    ratios = []
    for steps in (np.abs(np.diff(grey, axis=1)).mean(axis=0),
                  np.abs(np.diff(grey, axis=0)).mean(axis=1)):
        edge = (np.arange(steps.size) % 8) == 7
        inside = steps[~edge].mean()
        ratios.append(steps[edge].mean() / inside if inside > 0 else 1.0)
    return float(np.mean(ratios))


def residual_region(sample: dict) -> np.ndarray:
    """``(H, W)`` bool: the pixels of ``train.stats``' L/R residual (ground truth,
    non-occluded where the source has masks, the match inside the right image)."""
    disp = sample["disparity"][0].numpy().astype(np.float64)
    good = regions(sample["valid"], sample.get("masks"))
    good = (good["nocc"] if "nocc" in good else good["all"])[0].numpy()
    x1 = np.mgrid[0:disp.shape[0], 0:disp.shape[1]][1] - disp
    return good & (x1 >= 0) & (x1 <= disp.shape[1] - 1)


def matches(sample: dict) -> dict | None:
    """Matched pixels of a sample (ground truth, non-occluded, the match inside the right
    image, every channel's linear level in [0.02, 0.9] in both views): ``l0``, ``l1``
    ``(N, 3)`` linear levels, ``c0``, ``c1`` ``(N,)`` their ``cos^4`` off-axis values
    (K0, K1); None with fewer than 100."""
    from render.corpus.check import _sample_at

    left, right = hwc_levels(sample["left"]), hwc_levels(sample["right"])
    disp = sample["disparity"][0].numpy().astype(np.float64)
    rows, cols = np.mgrid[0:disp.shape[0], 0:disp.shape[1]]
    x1 = cols - disp
    good = residual_region(sample)
    l0 = srgb_to_linear(left / 255.0)[good]
    l1 = srgb_to_linear(_sample_at(right, x1) / 255.0)[good]
    ok = ((l0 > 0.02) & (l0 < 0.9) & (l1 > 0.02) & (l1 < 0.9)).all(axis=-1)
    if ok.sum() < 100:
        return None
    k0, k1 = (sample["calib"][k].numpy().astype(np.float64) for k in ("K0", "K1"))
    u, v = cols[good][ok] + 0.5, rows[good][ok] + 0.5
    c0 = 1.0 / (1.0 + ((u - k0[0, 2]) / k0[0, 0]) ** 2 + ((v - k0[1, 2]) / k0[1, 1]) ** 2) ** 2
    u1 = x1[good][ok] + 0.5
    c1 = 1.0 / (1.0 + ((u1 - k1[0, 2]) / k1[0, 0]) ** 2 + ((v - k1[1, 2]) / k1[1, 1]) ** 2) ** 2
    return {"l0": l0[ok], "l1": l1[ok], "c0": c0, "c1": c1}


def disparity_values(sample: dict) -> np.ndarray:
    """The valid ground-truth disparities of a sample (px), SGBM's where it has none."""
    valid = sample["valid"][0].numpy()
    if valid.any():
        return sample["disparity"][0].numpy()[valid]
    pred = SGBMMethod()(sample).numpy()
    return pred[pred > 0]


def clean_proxy(image: np.ndarray, sigma: float) -> np.ndarray:
    """Linear ``(H, W, 3)`` in [0, 1] of an 8-bit level image denoised by OpenCV's
    coloured non-local means at strength ``h = 8 sigma`` (in [8, 25])."""
    h = float(np.clip(8.0 * sigma, 8.0, 25.0))
    clean = cv2.fastNlMeansDenoisingColored(np.clip(np.rint(image), 0, 255).astype(np.uint8),
                                            None, h, h, 7, 21)
    return srgb_to_linear(clean / 255.0)


def _sensor(full_well: float, read_noise: float, jpeg: bool, gain: float = 1.0,
            colour: float = 0.0, sharpen: float | None = None) -> SensorSpec:
    return SensorSpec(full_well=full_well, read_noise=read_noise, gain=gain,
                      white_balance=[1.0 + colour / 2, 1.0, 1.0 - colour / 2],
                      sharpen=sharpen, jpeg_quality=85 if jpeg else None)


def median_of(values) -> float:
    """Median of the ``values`` that are not None (0.0 when none are)."""
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else 0.0


def image_columns(images: list[np.ndarray]) -> dict[str, float]:
    """Median ``noise_sigma``, ``saturated`` (share) and ``gradient_median`` of
    ``(H, W, 3)`` level images (the scored columns one view shows)."""
    levels = [np.asarray(x, np.float64) for x in images]
    return {"noise_sigma": median_of(noise_sigma(x) for x in levels),
            "saturated": median_of(saturated_share(x) for x in levels),
            "gradient_median": median_of(gradient_statistics(x)[0] for x in levels)}


def search_noise(proxies: list[np.ndarray], shape: tuple[float, float], target: float,
                 jpeg: bool) -> tuple[float, float]:
    """(noise factor k, median simulated noise_sigma) closest to ``target`` levels."""
    full_well, read = shape
    best = (np.inf, 1.0, 0.0)
    for k in NOISE_FACTORS:
        sims = [noise_sigma(apply_sensor(p, _sensor(full_well / k**2, read * k, jpeg),
                                         np.eye(3), np.random.default_rng([i, 0])))
                for i, p in enumerate(proxies)]
        sim = median_of(sims)
        score = abs(np.log(max(sim, 1e-6) / target))
        if score < best[0]:
            best = (score, float(k), sim)
    return best[1], best[2]


def proxy_residual(proxies: list[np.ndarray], where: list[np.ndarray],
                   noise: tuple[float, float], departure: float, colour: float, jpeg: bool,
                   sharpen: float | None, e: float) -> float:
    """Median simulated lr_residual of the proxies at rectification error ``e`` (px): the
    right view the proxy moved down by ``e / 2`` at gain ``1 + departure``, each over
    ``where`` (``(H, W)`` bool: its real pair's pixels of the real residual)."""
    sims = []
    for i, (p, region) in enumerate(zip(proxies, where, strict=True)):
        left = apply_sensor(p, _sensor(*noise, jpeg, sharpen=sharpen), np.eye(3),
                            np.random.default_rng([i, 0]))
        moved = ndimage.shift(p, (e / 2, 0, 0), order=1, mode="nearest")
        right = apply_sensor(moved, _sensor(*noise, jpeg, 1.0 + departure, colour, sharpen),
                             np.eye(3), np.random.default_rng([i, 1]))
        sims.append(photometric_residual(left.astype(np.float64), right.astype(np.float64),
                                         np.zeros(p.shape[:2]), region))
    return median_of(sims)


def search_rectification(proxies: list[np.ndarray], where: list[np.ndarray],
                         noise: tuple[float, float], departure: float, colour: float,
                         target: float,
                         jpeg: bool) -> tuple[float, float]:
    """(rectification error e in px, median simulated lr_residual) closest to ``target``
    (:func:`proxy_residual` over :data:`RECTIFICATION_ERRORS_PX`)."""
    best = (np.inf, 0.0, 0.0)
    for e in RECTIFICATION_ERRORS_PX:
        sim = proxy_residual(proxies, where, noise, departure, colour, jpeg, None, float(e))
        score = abs(np.log(max(sim, 1e-6) / target))
        if score < best[0]:
            best = (score, float(e), sim)
    return best[1], best[2]


def fit_camera(folder: Path, fmt: str, limit: int | None = None, log=None,
               family: Path | None = None, pilots: int | None = None,
               spp: int | None = None) -> CameraFile:
    """The :class:`CameraFile` of the real pairs in ``folder`` (layout ``fmt``; the first
    ``limit`` pairs): module docstring. ``family``: a family config whose ``pilots``
    (default :data:`PILOTS`) pilot renders (at ``spp``, else the config's) set the
    sharpness, the noise level, the metering clip and the rectification error or the
    twin gain mismatch (:mod:`train.fit_pilot`)."""
    if family is not None:
        from train.fit_pilot import check_family

        check_family(family)
    data = open_dataset(fmt, folder)
    count = len(data) if limit is None else min(limit, len(data))
    if count == 0:
        raise SpecError(f"{folder}: no pairs found ({fmt} layout)")
    samples = [data[i] for i in range(count)]
    say = log or (lambda _text: None)
    say(f"{count} pairs read")
    stats = [pair_statistics(s, sgbm=False) for s in samples]
    real = {k: v["median"] for k, v in summarise(stats).items() if k in SCORED}
    lefts = [hwc_levels(s["left"]) for s in samples]

    sizes = Counter(tuple(p["size"]) for p in stats)
    width, height = sizes.most_common(1)[0][0]
    fx = [float(s["calib"]["K0"][0, 0]) for s in samples]
    base = [abs(float(s["calib"]["T"][0])) for s in samples]
    doffs = float(np.median([float(s["calib"]["K1"][0, 2] - s["calib"]["K0"][0, 2])
                             for s in samples]))
    disp = np.concatenate([disparity_values(s) for s in samples])
    d_low, d_high = (float(v) for v in np.percentile(disp, [1, 99]))
    d_low = max(d_low, 0.5 - doffs)
    say(f"rig: {width}x{height}, fx {min(fx):.1f}-{max(fx):.1f} px, baseline "
        f"{min(base):.4f}-{max(base):.4f} m, doffs {doffs:.2f} px, disparity "
        f"{d_low:.1f}-{d_high:.1f} px")

    keys = []
    for img in lefts:
        y = srgb_to_linear(img / 255.0) @ LINEAR_LUMA
        keys.append(float(np.exp(np.log(y[y > 0]).mean())))
    shares = [saturated_share(img) for img in lefts]
    clip = float(np.clip(np.median(shares), 0.0, 0.5))
    clipping = clip >= CLIPPING_CAMERA
    key = [1.0, 1.0] if clipping else [min(keys), max(keys)]
    metering_clip = clip if clipping else float(np.clip(max(shares), 0.0, 0.5))
    means = np.array([srgb_to_linear(img / 255.0).reshape(-1, 3).mean(axis=0) for img in lefts])
    balance = means / means[:, 1:2]
    jitter = float(np.clip(np.abs(balance / balance.mean(axis=0) - 1).max(), 0.0, 0.5))
    matched = [m for s in samples if (m := matches(s)) is not None]
    ratios = [np.median(m["l1"] / m["l0"], axis=0) for m in matched]
    lr_gain = float(np.median([np.median(r) for r in ratios])) if ratios else 1.0
    departures = [abs(float(np.median(r)) - 1) for r in ratios]
    measured_gain = ([float(v) for v in np.clip(np.percentile(departures, [10, 90]), 0.0, 0.5)]
                     if departures else [0.0, 0.0])
    gain = measured_gain
    colour = float(np.clip(2 * median_of([np.abs(r / np.median(r) - 1).max() for r in ratios]),
                           0.0, 0.5))
    block = float(np.median([blockiness(img) for img in lefts]))
    jpeg = block > JPEG_BLOCKINESS
    if matched:
        vignetting = matched_vignetting(matched)
    else:
        vignetting = radial_vignetting(
            [(img, s["calib"][k].numpy().astype(np.float64)) for s in samples
             for img, k in ((hwc_levels(s["left"]), "K0"), (hwc_levels(s["right"]), "K1"))])
    shape = noise_shape(lefts)
    say(f"direct: key {min(keys):.3f}-{max(keys):.3f}, clip {clip:.4f} (metering clip "
        f"{metering_clip:.4f}), vignetting {vignetting:.3f}, noise shape full well "
        f"{shape[0]:.0f} e- read {shape[1]:.5f}, L/R gain {lr_gain:.3f} (mismatch "
        f"{gain[0]:.3f}-{gain[1]:.3f}), colour {colour:.3f}, blockiness {block:.3f}")

    proxies = [clean_proxy(img, real["noise_sigma"] or 1.0) for img in lefts]
    target_noise = max(real["noise_sigma"] or 0.0, 0.05)
    k, sim_noise = search_noise(proxies, shape, target_noise, jpeg)
    noise = (shape[0] / k**2, shape[1] * k)
    say(f"searched: noise factor {k:.3f} (noise sigma {sim_noise:.2f} vs real "
        f"{real['noise_sigma']:.2f})")

    def sensor_block(noise: tuple[float, float], clip: float, sharpen: float | None) -> dict:
        block = {"metering": "auto", "key": key, "metering_clip": clip,
                 "exposure_ev": [0.0, 0.0], "deliberate_exposure": 0.0,
                 "white_balance_jitter": jitter, "noise": 1.0,
                 "full_well": [noise[0], noise[0]], "read_noise": [noise[1], noise[1]],
                 "heavy_noise": 0.0, "vignetting": [vignetting, vignetting],
                 "left_right_asymmetry": 0.0, "camera_mismatch_gain": gain[1],
                 "camera_mismatch_gain_min": gain[0],
                 "camera_mismatch_colour": colour, "jpeg": 1.0 if jpeg else 0.0}
        return block if sharpen is None else {**block, "sharpen": [sharpen, sharpen]}

    rig = {"width": int(width), "height": int(height), "fx": [min(fx), max(fx)],
           "baseline": [min(base), max(base)], "doffs": doffs}
    where = [residual_region(s) for s in samples]
    sharpen, pilot = None, None
    if family is None:
        e, sim_lr = (search_rectification(proxies, where, noise, float(np.mean(gain)), colour,
                                          real["lr_residual"], jpeg)
                     if real["lr_residual"] else (0.0, 0.0))
    else:
        from train.fit_pilot import (  # imports the renderer
            CLIP_BOUNDS,
            FIT_SHARPEN,
            Saturation,
            fit_on_pilots,
            render_pilots,
        )

        draft = CameraFile.model_validate({"rig": rig, "disparity": [d_low, d_high],
                                           "sensor": sensor_block(noise, metering_clip, None)})
        saturation = (Saturation(clip, CLIP_BOUNDS) if clipping
                      else Saturation((min(shares) + max(shares)) / 2, (0.0, metering_clip))
                      if metering_clip > 0 else None)
        fitted = fit_on_pilots(render_pilots(family, draft, pilots or PILOTS, spp, say),
                               {**real, "noise_sigma": target_noise}, saturation)
        at, pilot = fitted.setting, fitted.columns
        sharpen, e = at.sharpen, at.rectification
        gain = [g * at.mismatch for g in gain]
        noise = (noise[0] / at.noise_factor**2, noise[1] * at.noise_factor)
        metering_clip = metering_clip if at.metering_clip is None else at.metering_clip
        sim_lr = (proxy_residual(proxies, where, noise, float(np.mean(gain)), colour, jpeg,
                                 sharpen, e)
                  if real["lr_residual"] else 0.0)
        say(f"pilots: sharpen {sharpen:.2f}, noise factor {at.noise_factor:.3f}, metering clip "
            f"{metering_clip:.4f}, rectification error {e:.2f} px, twin gain mismatch "
            f"{gain[0]:.3f}-{gain[1]:.3f} (measured {measured_gain[0]:.3f}-"
            f"{measured_gain[1]:.3f}): "
            + ", ".join(f"{k} {v:.4g} (real {real[k] or 0:.4g})" for k, v in pilot.items()))
        for end, lacks in ((FIT_SHARPEN, "smoother"), (-1.0, "sharper")):
            if abs(sharpen - end) < 0.02 and abs(np.log(pilot["gradient_median"]
                                                        / real["gradient_median"])) > 0.1:
                say(f"note: sharpen at its bound {end:g} and the pilots' median gradient "
                    f"{pilot['gradient_median']:.2f} against the real "
                    f"{real['gradient_median']:.2f}: the family's scenes are {lacks} than the "
                    f"real pairs at this size (its textures.scale_width sets how many pixels "
                    f"a photograph's texel covers: docs/realism.md, \"Fitting your camera\")")
    say(f"searched: rectification error {e:.2f} px (L/R residual {sim_lr:.2f} vs real "
        f"{real['lr_residual'] or 0:.2f})")
    developed = [apply_sensor(p, _sensor(*noise, jpeg, sharpen=sharpen), np.eye(3),
                              np.random.default_rng([i, 0])) for i, p in enumerate(proxies)]
    simulated = {**image_columns(developed), "lr_residual": sim_lr}

    return CameraFile.model_validate({
        "rig": rig, "disparity": [d_low, d_high],
        "sensor": sensor_block(noise, metering_clip, sharpen),
        "miscalibration": {"probability": 1.0, "roll": [0.0, 0.0], "pitch": [0.0, 0.0],
                           "yaw": [0.0, 0.0], "focal_scale": [0.0, 0.0], "cy_offset": [-e, e]},
        "fit": {"source": str(folder), "format": fmt, "pairs": count,
                "real": {k: float(v) for k, v in real.items() if v is not None},
                "simulated": simulated, "lr_gain": lr_gain,
                "colour_balance": [float(v) for v in balance.mean(axis=0)],
                "blockiness": block, "mismatch_gain": measured_gain,
                "family": None if family is None else str(family),
                "pilot": pilot}})


def write_camera(camera: CameraFile, out: Path) -> None:
    """Write ``camera`` as YAML to ``out`` (atomically: temp file + rename)."""
    from render.paths import replace_text

    head = ("# Fitted by mocha-synth fit-camera (docs/realism.md, \"Fitting your camera\"). Use\n"
            "# it from a family config: camera: <this file>; rig and sensor come from here.\n")
    replace_text(Path(out), head + yaml.safe_dump(camera.model_dump(mode="json"),
                                                  sort_keys=False))
