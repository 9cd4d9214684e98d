"""Fitted cameras (``camera.yaml``, written by ``mocha-synth fit-camera``) and their use
in family configs (``camera: camera.yaml``; docs/realism.md, "Fitting your camera").

A camera file holds a family config's ``rig``, ``sensor`` and (optional)
``miscalibration`` blocks (the same typed models, validated as strictly), the
``disparity`` range the real pairs showed (pixels), and a ``fit`` record of what the fit
measured. A family config that names one gets its ``rig`` and ``sensor`` (and
``miscalibration``, where the camera has one) replaced by the camera's; everything else
is the family's own, its ``disparity`` included unless it says ``disparity: camera``.
The resolved config keeps ``camera: {file, sha256}``, so ``dataset.json`` says which
camera made the corpus.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Annotated

from pydantic import Field, ValidationError

from scenes.errors import SpecError
from scenes.families.config import MiscalibrationRanges, Range, RigRanges, SensorRanges
from scenes.strict import (
    OmitsNone,
    Strict,
    format_validation_error,
    read_structured,
    resolve_path,
)

#: The statistics (``train.stats`` keys) the fit scores and records.
Columns = dict[str, float]


class CameraFit(OmitsNone):
    """What the fit measured on the real pairs (informational; docs/realism.md).

    ``source`` / ``format`` / ``pairs``: the real data set. ``real``: its median of each
    scored ``train.stats`` column; ``simulated``: the same columns of the sensor model
    applied to the clean proxies at the fitted setting. ``lr_gain``: median linear
    right / left level of matched pixels; ``colour_balance``: mean linear R, G, B over
    the pairs relative to G; ``blockiness``: the 8x8 JPEG block-edge ratio (1 = none);
    ``mismatch_gain``: the range of the twins' gain departure measured on matched pixels
    (the sensor's ``camera_mismatch_gain_min`` to ``camera_mismatch_gain`` unless the
    pilots lowered them; None in files fitted before it was recorded). ``family`` /
    ``pilot`` (a fit with ``--family``): the family config whose pilot renders set the
    sharpness, the noise level, the metering clip and the rectification error or the
    twin gain mismatch, and those renders' columns (noise sigma, saturation, median
    gradient, L/R residual) through the fitted camera (train/fit_pilot.py).
    """

    OMIT_NONE = ("mismatch_gain", "family", "pilot")

    source: str
    format: str
    pairs: int = Field(ge=1)
    real: Columns
    simulated: Columns
    lr_gain: float = Field(gt=0)
    colour_balance: Annotated[list[float], Field(min_length=3, max_length=3)]
    blockiness: float = Field(ge=0)
    mismatch_gain: Range | None = None
    family: str | None = None
    pilot: Columns | None = None


class CameraFile(Strict):
    """``camera.yaml``: a family's ``rig`` and ``sensor`` blocks for one real camera, and
    optionally its ``miscalibration`` (the real rig's rectification error)."""

    rig: RigRanges
    disparity: Range
    sensor: SensorRanges
    miscalibration: MiscalibrationRanges | None = None
    fit: CameraFit | None = None


def load_camera(path: Path | str) -> CameraFile:
    """Read and validate a camera file; errors name the file and the field."""
    path = Path(path)
    data = read_structured(path)
    try:
        return CameraFile.model_validate(data)
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, str(path))) from None


def with_camera(data: dict, config: Path, camera: CameraFile | None = None) -> dict:
    """Family config ``data`` (read from file ``config``) with its ``camera`` applied
    (:func:`apply_camera`, ``camera`` by :class:`~scenes.families.config.CameraSource`).
    A config without ``camera`` is returned unchanged (``disparity: camera`` is then an
    error). ``camera`` given (a camera being fitted, ``fit-camera --family``): applied
    instead of the file the config names, or of none."""
    if camera is not None and isinstance(data, dict):
        return apply_camera(data, camera, None)
    if not isinstance(data, dict) or "camera" not in data:
        if isinstance(data, dict) and data.get("disparity") == "camera":
            raise SpecError(f"{config}: disparity: 'camera' needs a camera file "
                            f"(camera: camera.yaml)")
        return data
    name = data["camera"]
    if not isinstance(name, str) or not name:
        raise SpecError(f"{config}: camera: a path to a camera file (mocha-synth fit-camera), "
                        f"got {name!r}")
    path = resolve_path(name, config.parent.resolve()).resolve()
    return apply_camera(data, load_camera(path), {
        "file": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()})


def apply_camera(data: dict, camera: CameraFile, source: dict | None) -> dict:
    """``data`` with ``rig`` and ``sensor`` replaced by ``camera``'s, ``miscalibration``
    where the camera has one, ``disparity: camera`` by the camera's range, and ``camera``
    by ``source`` (left out when None)."""
    out = {**data, "rig": camera.rig.model_dump(mode="json"),
           "sensor": camera.sensor.model_dump(mode="json"), "camera": source}
    if source is None:
        out.pop("camera")
    if camera.miscalibration is not None:
        out["miscalibration"] = camera.miscalibration.model_dump(mode="json")
    if data.get("disparity") == "camera":
        out["disparity"] = [camera.disparity.low, camera.disparity.high]
    return out
