"""File formats: PNG (8-bit sRGB), PFM, EXR (OpenEXR), KITTI uint16 disparity PNG, masks.

Readers sit beside the writers so that ``train`` reads exactly what ``render`` writes.
Every reader raises :class:`SpecError` with the file name on a missing or malformed file.

PFM follows Middlebury and SceneFlow: header ``Pf`` (1 channel) or ``PF`` (3 channels),
``width height``, then a scale whose sign gives the byte order (negative =
little-endian), then float32 rows stored bottom-up. ``inf`` is allowed (Middlebury's
"unknown"). Arrays in memory are top-down (row 0 = top of the image). Like Middlebury's
and SceneFlow's readers, only the sign of the scale is used (OpenCV also divides by its
magnitude, which Middlebury sets to 1/255); we write -1.0.

Every writer encodes its file in memory and stores it with :func:`write_bytes`, which
also hashes the bytes while :func:`recording_digests` is active: the manifest's file
hashes come from what was written, not from reading the files back.
"""

from __future__ import annotations

import hashlib
import io
import re
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image

from scenes.colour import linear_to_srgb
from scenes.errors import SpecError

#: The digest record of :func:`recording_digests` (path -> sha256 hex), when active.
_DIGESTS: ContextVar[dict[Path, str] | None] = ContextVar("digests", default=None)


@contextmanager
def recording_digests() -> Iterator[dict[Path, str]]:
    """Within the block, every file written through :func:`write_bytes` (every writer
    here, and :func:`write_text`) is recorded in the yielded dict, path -> sha256 hex
    of the bytes written."""
    digests: dict[Path, str] = {}
    token = _DIGESTS.set(digests)
    try:
        yield digests
    finally:
        _DIGESTS.reset(token)


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (hashing it if :func:`recording_digests` is active)."""
    Path(path).write_bytes(data)
    digests = _DIGESTS.get()
    if digests is not None:
        digests[Path(path)] = hashlib.sha256(data).hexdigest()


def write_text(path: Path, text: str) -> None:
    """Write ``text`` as UTF-8 through :func:`write_bytes`."""
    write_bytes(path, text.encode("utf-8"))


def copy_file(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` byte for byte through :func:`write_bytes`."""
    write_bytes(dst, Path(src).read_bytes())


# -------------------------------------------------------------------------------- PNG
def _save_png(path: Path, image: Image.Image) -> None:
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    write_bytes(path, buf.getvalue())


def write_png_srgb(path: Path, linear_rgb: np.ndarray) -> None:
    """Write (H, W, 3) linear RGB as an 8-bit sRGB PNG (rounded to nearest)."""
    write_png_rgb(path, np.round(linear_to_srgb(linear_rgb) * 255.0).astype(np.uint8))


def write_png_rgb(path: Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError("write_png_rgb needs an (H, W, 3) uint8 array")
    _save_png(path, Image.fromarray(rgb))


def read_png(path: Path) -> np.ndarray:
    """Read any PNG as its stored integer array: (H, W) or (H, W, C), uint8 or uint16."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: image file not found")
    return decode_png(path.read_bytes(), str(path))


def decode_png(raw: bytes, where: str) -> np.ndarray:
    """:func:`read_png` of a file's bytes (e.g. a tar shard member named ``where``)."""
    try:
        with Image.open(io.BytesIO(raw)) as im:
            if im.mode.startswith("I"):
                return np.asarray(im).astype(np.uint16)
            return np.asarray(im.convert("RGB") if im.mode in ("P", "RGBA", "LA") else im)
    except OSError as exc:
        raise SpecError(f"{where}: not a readable image ({exc})") from None


def write_png_u16(path: Path, data: np.ndarray) -> None:
    """Write a (H, W) uint16 array as a 16-bit greyscale PNG."""
    data = np.asarray(data)
    if data.dtype != np.uint16 or data.ndim != 2:
        raise ValueError("write_png_u16 needs a 2-D uint16 array")
    _save_png(path, Image.fromarray(data))


def write_png_u8(path: Path, data: np.ndarray) -> None:
    """Write a (H, W) uint8 array as an 8-bit greyscale PNG."""
    _save_png(path, Image.fromarray(np.asarray(data, dtype=np.uint8)))


# -------------------------------------------------------------------------------- PFM
def write_pfm(path: Path, data: np.ndarray) -> None:
    """Write (H, W) or (H, W, 3) float32 as little-endian PFM, rows bottom-up."""
    data = np.asarray(data, dtype=np.float32)
    if data.ndim == 2:
        header = "Pf"
    elif data.ndim == 3 and data.shape[2] == 3:
        header = "PF"
    else:
        raise ValueError(f"PFM holds (H, W) or (H, W, 3) arrays, got {data.shape}")
    h, w = data.shape[:2]
    write_bytes(path, f"{header}\n{w} {h}\n-1.0\n".encode("ascii")
                + np.ascontiguousarray(data[::-1]).astype("<f4").tobytes())


_PFM_HEADER = re.compile(rb"^(P[Ff])\s+(\d+)\s+(\d+)\s+(\S+)\s")


def read_pfm(path: Path) -> np.ndarray:
    """Read a PFM (either byte order) into a top-down float32 (H, W) or (H, W, 3) array."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: PFM file not found")
    return decode_pfm(path.read_bytes(), str(path))


def decode_pfm(raw: bytes, where: str) -> np.ndarray:
    """:func:`read_pfm` of a file's bytes (e.g. a tar shard member named ``where``)."""
    m = _PFM_HEADER.match(raw)
    if m is None:
        raise SpecError(f"{where}: not a PFM file (bad header)")
    kind, w, h = m.group(1), int(m.group(2)), int(m.group(3))
    try:
        scale = float(m.group(4))
    except ValueError:
        raise SpecError(f"{where}: not a PFM file (bad scale)") from None
    channels = 3 if kind == b"PF" else 1
    dtype = "<f4" if scale < 0 else ">f4"
    count = w * h * channels
    body = raw[m.end():]
    if len(body) < 4 * count:
        raise SpecError(f"{where}: truncated PFM ({len(body)} bytes for {w}x{h}x{channels})")
    data = np.frombuffer(body, dtype=dtype, count=count).astype(np.float32)
    shape = (h, w, 3) if channels == 3 else (h, w)
    return np.ascontiguousarray(data.reshape(shape)[::-1])


# -------------------------------------------------------------------------------- EXR
def write_exr(path: Path, channels: dict[str, np.ndarray]) -> None:
    """Write named (H, W) channels (float32 as FLOAT, uint32 as UINT), ZIP-compressed."""
    prepared = {}
    for name, arr in channels.items():
        arr = np.ascontiguousarray(arr)
        if arr.dtype not in (np.float32, np.uint32):
            arr = arr.astype(np.float32)
        prepared[name] = arr
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    buf = io.BytesIO()
    with OpenEXR.File(header, prepared) as f:
        f.write(buf)
    write_bytes(path, buf.getvalue())


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """Read every channel of every part of an EXR file as (H, W) arrays keyed by name
    (multi-part files, as Blender writes one part per pass, are merged)."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: EXR file not found")
    return decode_exr(path.read_bytes(), str(path))


def decode_exr(raw: bytes, where: str) -> dict[str, np.ndarray]:
    """:func:`read_exr` of a file's bytes (e.g. a tar shard member named ``where``)."""
    try:
        with OpenEXR.File(io.BytesIO(raw), separate_channels=True) as f:
            return {name: np.array(ch.pixels) for part in f.parts
                    for name, ch in part.channels.items()}
    except Exception as exc:  # OpenEXR raises bare RuntimeErrors on corrupt files
        raise SpecError(f"{where}: not a readable EXR file ({exc})") from None


# ------------------------------------------------------------------------------ KITTI
def write_kitti_disparity(path: Path, disparity: np.ndarray, valid: np.ndarray) -> None:
    """KITTI uint16 PNG: round(d * 256), 0 where invalid; d must lie in [0, 255.99]."""
    d = np.asarray(disparity, dtype=np.float64)
    valid = np.asarray(valid, bool) & np.isfinite(d) & (d > 0)
    enc = np.zeros(d.shape, dtype=np.uint16)
    enc[valid] = np.clip(np.round(d[valid] * 256.0), 1, 65535).astype(np.uint16)
    write_png_u16(path, enc)


def read_kitti_disparity(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a KITTI disparity PNG: (disparity float32 in px, valid bool), both (H, W)."""
    raw = read_png(path)
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise SpecError(f"{path}: not a KITTI uint16 disparity PNG")
    return raw.astype(np.float32) / 256.0, raw > 0


# -------------------------------------------------------------------------------- PLY
def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a triangle mesh as binary little-endian PLY with float64 vertices (``double
    x, y, z``) and int32 faces, so the vertices read back exactly; the reader is trimesh
    (``scenes.meshes.load_mesh``)."""
    vertices = np.ascontiguousarray(vertices, dtype="<f8").reshape(-1, 3)
    faces = np.asarray(faces).reshape(-1, 3)
    face = np.empty(len(faces), dtype=[("count", "u1"), ("index", "<i4", (3,))])
    face["count"], face["index"] = 3, faces
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
              "property double x\nproperty double y\nproperty double z\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
              "end_header\n")
    write_bytes(path, header.encode("ascii") + vertices.tobytes() + face.tobytes())
