"""Stereo rig and calibration: K0, K1, R, T, ``calib.json`` and Middlebury ``calib.txt``.

Conventions (docs/architecture.md): metres, pixels, OpenCV camera axes (x right, y down, z forward).
Pixel (u, v) has its centre at continuous coordinates (u + 0.5, v + 0.5), and ``K`` maps
camera rays to those continuous coordinates. ``X1 = R @ X0 + T`` maps a point from the
left (reference) camera frame into the right camera frame; for our rectified rigs
``R = I`` and ``T = (-B, 0, 0)``. ``doffs = cx1 - cx0``.

A rig may be miscalibrated (``RigMiscalibration``): its true right camera is rotated,
has another focal length and principal point than the nominal (believed) one. A
:class:`StereoRig`'s ``K1``, ``R``, ``T`` are then the true ones, which render the images;
:meth:`StereoRig.nominal` is the rectified rig that the calibration believes in, and
``calib.json`` holds that one in its usual keys and the true one under ``true``.

Middlebury's ``calib.txt`` uses 0-based pixel-centre coordinates (the centre of the first
pixel is at 0) and a baseline in millimetres; the reader and writer convert, so that
``cx`` here is always in our continuous convention and ``baseline`` in metres.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from render.io import write_text
from scenes.errors import SpecError
from scenes.spec import RigMiscalibration, RigSpec
from scenes.strict import format_validation_error

#: Offset between Middlebury/OpenCV 0-based pixel-centre coordinates and ours.
PIXEL_CENTRE_OFFSET = 0.5


@dataclass(frozen=True)
class StereoRig:
    """A pinhole stereo pair: rectified, or a rectified one whose right camera is off.

    Attributes:
        width, height: image size in pixels.
        fx, fy: nominal focal lengths in pixels (the left camera's, and the nominal right's).
        cx, cy: principal point of the left view, continuous pixel coordinates.
        baseline: distance between the optical centres in metres (> 0); the right
            camera sits at +baseline along the left camera's x axis.
        doffs: cx1 - cx0 in pixels (the nominal right principal point is cx + doffs).
        to_world: (4, 4) camera-to-world transform of the left camera, OpenCV axes.
        miscalibration: how the true right camera departs from the nominal one (None or
            all zero: a perfect, rectified rig).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    baseline: float
    doffs: float = 0.0
    to_world: np.ndarray = None  # type: ignore[assignment]
    miscalibration: RigMiscalibration | None = None

    def __post_init__(self) -> None:
        m = np.eye(4) if self.to_world is None else np.asarray(self.to_world, float)
        object.__setattr__(self, "to_world", m)
        if self.miscalibration is not None and self.miscalibration.is_zero:
            object.__setattr__(self, "miscalibration", None)

    @classmethod
    def from_spec(cls, spec: RigSpec) -> StereoRig:
        """Build from the validated scene-description rig (its miscalibration included)."""
        return cls(spec.width, spec.height, spec.fx, spec.fy, spec.cx, spec.cy,
                   spec.baseline, spec.doffs, np.asarray(spec.to_world, float),
                   spec.miscalibration)

    def nominal(self) -> StereoRig:
        """The rig as its calibration believes it: rectified, no miscalibration."""
        return self if self.miscalibration is None else replace(self, miscalibration=None)

    # ----------------------------------------------------------------- matrices
    @property
    def K0(self) -> np.ndarray:
        """(3, 3) left intrinsics."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def K1(self) -> np.ndarray:
        """(3, 3) right intrinsics: principal point shifted by doffs; when miscalibrated,
        focal lengths times (1 + focal_scale) and cy + cy_offset."""
        m = self.miscalibration
        s, dy = (0.0, 0.0) if m is None else (m.focal_scale, m.cy_offset)
        return np.array([[self.fx * (1 + s), 0, self.cx + self.doffs],
                         [0, self.fy * (1 + s), self.cy + dy], [0, 0, 1.0]])

    @property
    def right_rotation(self) -> np.ndarray:
        """(3, 3) axes of the true right camera in the nominal right frame:
        Rz(roll) @ Ry(yaw) @ Rx(pitch) (identity for a perfect rig)."""
        m = self.miscalibration
        if m is None:
            return np.eye(3)
        return Rotation.from_euler("ZYX", [m.roll, m.yaw, m.pitch], degrees=True).as_matrix()

    @property
    def R(self) -> np.ndarray:
        """(3, 3) rotation left -> right camera frame (identity when rectified)."""
        return self.right_rotation.T

    @property
    def T(self) -> np.ndarray:
        """(3,) translation left -> right camera frame in metres: R @ (-B, 0, 0), so the
        right optical centre stays at (B, 0, 0) in the left frame."""
        nominal = np.array([-self.baseline, 0.0, 0.0])
        return nominal if self.miscalibration is None else self.R @ nominal

    def camera_to_world(self, view: int) -> np.ndarray:
        """(4, 4) camera-to-world transform (OpenCV axes) of view 0 (left) or 1 (right)."""
        if view == 0:
            return self.to_world.copy()
        offset = np.eye(4)
        offset[:3, 3] = -self.R.T @ self.T  # right centre in the left frame: (B, 0, 0)
        offset[:3, :3] = self.R.T
        return self.to_world @ offset

    def K(self, view: int) -> np.ndarray:
        """(3, 3) intrinsics of view 0 or 1."""
        return self.K0 if view == 0 else self.K1

    def disparity_from_depth(self, z: np.ndarray) -> np.ndarray:
        """Disparity in pixels from camera-z depth in metres: d = f * B / Z - doffs.

        Infinite depth (no hit) maps to disparity 0, never to -doffs.
        """
        z = np.asarray(z, dtype=np.float64)
        with np.errstate(divide="ignore"):
            d = self.fx * self.baseline / z - self.doffs
        return np.where(np.isfinite(z), d, 0.0)

    def depth_from_disparity(self, d: np.ndarray) -> np.ndarray:
        """Camera-z depth in metres from disparity in pixels: Z = f * B / (d + doffs)."""
        with np.errstate(divide="ignore"):
            return self.fx * self.baseline / (np.asarray(d, np.float64) + self.doffs)

    # ------------------------------------------------------------------ files
    def to_calib_dict(self) -> dict:
        """Everything ``calib.json`` holds (JSON-ready lists, metres and pixels).

        The usual keys hold the nominal (believed) calibration; a miscalibrated rig adds
        ``true``: the true ``K0``, ``K1``, ``R``, ``T`` and the ``miscalibration`` itself.
        """
        n = self.nominal()
        out = {
            "width": self.width, "height": self.height,
            "K0": n.K0.tolist(), "K1": n.K1.tolist(),
            "R": n.R.tolist(), "T": n.T.tolist(),
            "baseline": self.baseline, "doffs": self.doffs,
            "dist0": [0.0] * 5, "dist1": [0.0] * 5,
            "to_world": self.to_world.tolist(),
            "conventions": {
                "frame": "OpenCV: x right, y down, z forward",
                "pixel_centre": "u + 0.5, v + 0.5",
                "extrinsics": "X1 = R @ X0 + T",
                "disparity": "x1 = x0 - d, d = fx * baseline / Z - doffs",
                "units": "metres, pixels",
            },
        }
        if self.miscalibration is not None:
            out["conventions"]["true"] = ("the true cameras, which rendered the images; the "
                                          "keys above are the nominal calibration")
            out["true"] = {"K0": self.K0.tolist(), "K1": self.K1.tolist(),
                           "R": self.R.tolist(), "T": self.T.tolist(),
                           "miscalibration": self.miscalibration.model_dump(mode="json")}
        return out

    @classmethod
    def from_calib_dict(cls, data: dict) -> StereoRig:
        """Inverse of :meth:`to_calib_dict`: the nominal keys must be rectified; a
        ``true`` block's ``miscalibration`` comes back too."""
        k0, k1 = np.asarray(data["K0"], float), np.asarray(data["K1"], float)
        if not np.allclose(np.asarray(data["R"], float), np.eye(3)):
            raise SpecError("calib.json: R is not the identity; StereoRig is rectified only")
        true = data.get("true", {}).get("miscalibration")
        try:
            miscalibration = None if true is None else RigMiscalibration.model_validate(true)
        except ValidationError as exc:
            raise SpecError(format_validation_error(exc, "calib.json: true.miscalibration")
                            ) from None
        return cls(int(data["width"]), int(data["height"]), k0[0, 0], k0[1, 1], k0[0, 2],
                   k0[1, 2], float(data["baseline"]), float(k1[0, 2] - k0[0, 2]),
                   np.asarray(data.get("to_world", np.eye(4)), float), miscalibration)

    def write_calib_json(self, path: Path) -> None:
        write_text(path, json.dumps(self.to_calib_dict(), indent=2) + "\n")

    @classmethod
    def read_calib_json(cls, path: Path) -> StereoRig:
        """The rig of a ``calib.json`` (:func:`read_calib_json`; rectified nominal keys,
        ``width``, ``height``, ``baseline``); a :class:`SpecError` naming the file
        otherwise."""
        data = read_calib_json(path)
        try:
            return cls.from_calib_dict(data)
        except KeyError as exc:
            raise SpecError(f"{path}: not a readable calib.json (no key {exc})") from None
        except (ValueError, TypeError) as exc:
            raise SpecError(f"{path}: not a readable calib.json ({exc})") from None

    def to_calib_txt(self, ndisp: int | None = None) -> str:
        """Middlebury ``calib.txt`` text of the nominal calibration: 0-based principal
        points, baseline in mm."""
        def cam(k: np.ndarray) -> str:
            cx, cy = k[0, 2] - PIXEL_CENTRE_OFFSET, k[1, 2] - PIXEL_CENTRE_OFFSET
            return f"[{k[0, 0]:.6f} 0 {cx:.6f}; 0 {k[1, 1]:.6f} {cy:.6f}; 0 0 1]"

        n = self.nominal()
        lines = [f"cam0={cam(n.K0)}", f"cam1={cam(n.K1)}", f"doffs={self.doffs:.6f}",
                 f"baseline={self.baseline * 1000.0:.6f}", f"width={self.width}",
                 f"height={self.height}"]
        if ndisp is not None:
            lines.append(f"ndisp={ndisp}")
        return "\n".join(lines) + "\n"

    def write_calib_txt(self, path: Path, ndisp: int | None = None) -> None:
        write_text(path, self.to_calib_txt(ndisp))


def _parse_matrix(text: str, key: str, path: Path) -> np.ndarray:
    rows = [r.split() for r in text.strip().strip("[]").split(";")]
    try:
        m = np.array([[float(x) for x in r] for r in rows])
    except ValueError as exc:
        raise SpecError(f"{path}: {key} is not a 3x3 matrix") from exc
    if m.shape != (3, 3):
        raise SpecError(f"{path}: {key} is not a 3x3 matrix")
    return m


#: The matrices every ``calib.json`` holds and their shapes (the camera model of
#: DESIGN.md: ``X1 = R @ X0 + T``, pixels and metres).
CALIB_MATRICES = {"K0": (3, 3), "K1": (3, 3), "R": (3, 3), "T": (3,)}


def parse_calib_json(text: str | bytes, path: Path | str) -> dict:
    """The mapping of a ``calib.json``'s text (``path`` names it in errors), with the
    :data:`CALIB_MATRICES` as float64 arrays (any rig, rectified or not). Raises
    :class:`SpecError` naming the file when the text is not JSON, not an object, or a
    matrix is missing, not numeric or of another shape. The one ``calib.json`` parser:
    :meth:`StereoRig.read_calib_json`, the data loaders and ``check`` read through it."""
    try:
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        for key, shape in CALIB_MATRICES.items():
            if key not in data:
                raise ValueError(f"no key {key!r}")
            value = np.asarray(data[key], dtype=np.float64)
            if value.shape != shape:
                raise ValueError(f"{key} has shape {value.shape}, not {shape}")
            data[key] = value
    except (ValueError, TypeError) as exc:  # json's decode error is a ValueError
        raise SpecError(f"{path}: not a readable calib.json ({exc})") from None
    return data


def read_calib_json(path: Path | str) -> dict:
    """:func:`parse_calib_json` of a file; a missing or unreadable file is a
    :class:`SpecError` naming it."""
    try:
        text = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(f"{path}: not a readable calib.json "
                        f"({exc.strerror or exc})") from None
    return parse_calib_json(text, path)


def read_calib_txt(path: Path) -> tuple[StereoRig, dict[str, float]]:
    """Read a Middlebury ``calib.txt`` (MiddEval3 / 2014 layout).

    Returns the rig (our conventions: continuous principal point, baseline in metres)
    and every other numeric key of the file (ndisp, vmin, vmax, isint, dyavg, ...).
    Raises :class:`SpecError` naming the file and key when one is missing or malformed.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: calibration file not found")
    return parse_calib_txt(path.read_text(), path)


def parse_calib_txt(text: str, path: Path | str) -> tuple[StereoRig, dict[str, float]]:
    """:func:`read_calib_txt` of a file's text (``path`` names it in errors)."""
    values: dict[str, str] = {}
    for line in text.splitlines():
        m = re.match(r"\s*(\w+)\s*=\s*(.*?)\s*$", line)
        if m:
            values[m.group(1)] = m.group(2)
    for key in ("cam0", "cam1", "baseline", "width", "height"):
        if key not in values:
            raise SpecError(f"{path}: missing key '{key}'")
    k0 = _parse_matrix(values["cam0"], "cam0", path)
    k1 = _parse_matrix(values["cam1"], "cam1", path)
    extras = {}
    for key, text in values.items():
        if key not in ("cam0", "cam1"):
            try:
                extras[key] = float(text)
            except ValueError as exc:
                raise SpecError(f"{path}: '{key}' is not a number: {text!r}") from exc
    doffs = extras.get("doffs", k1[0, 2] - k0[0, 2])
    rig = StereoRig(
        width=int(extras["width"]), height=int(extras["height"]),
        fx=k0[0, 0], fy=k0[1, 1],
        cx=k0[0, 2] + PIXEL_CENTRE_OFFSET, cy=k0[1, 2] + PIXEL_CENTRE_OFFSET,
        baseline=extras["baseline"] / 1000.0, doffs=float(doffs),
    )
    return rig, extras
