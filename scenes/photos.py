"""Photographs as textures: reading PNG / JPEG files into linear RGB and mapping them onto
UV with the ``image`` texture's scale, rotation and repeat.

PNG and JPEG files are taken to hold sRGB values (embedded ICC profiles are not applied):
8-bit values are divided by 255 (16-bit grey PNGs by 65535) and decoded with the sRGB
transfer function; the EXIF orientation is applied; grey images become three equal
channels and alpha is dropped.

A texture pool is a folder of such files (:func:`pool_images`); the built-in pools
(``builtin:<name>``) are written into one by :mod:`scenes.builtin_pools`.
"""

from __future__ import annotations

import functools
import hashlib
import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from scenes.colour import srgb_to_linear
from scenes.errors import SpecError
from scenes.strict import resolve_path
from scenes.texture_spec import ImageTexture

#: File suffixes of the photographs a texture pool offers (lower case).
PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg")
#: The formats Pillow must find in a texture file.
PHOTO_FORMATS = ("PNG", "JPEG")


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _decode(raw: bytes) -> np.ndarray:
    """(H, W, 3) float64 sRGB values in [0, 1] of PNG / JPEG bytes."""
    with Image.open(io.BytesIO(raw)) as opened:
        if opened.format not in PHOTO_FORMATS:
            raise ValueError(f"a {opened.format} file, not PNG or JPEG")
        im = ImageOps.exif_transpose(opened)
        if im.mode.startswith("I;16"):
            grey = np.asarray(im, dtype=np.float64) / 65535.0
            return np.repeat(grey[..., None], 3, -1)
        return np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0


def checked_bytes(path: Path, field: str, sha256: str | None = None, key: str = "path",
                  what: str = "texture image") -> bytes:
    """The bytes of the asset file ``path`` (a ``what``, given by ``field``.``key``).

    Raises :class:`SpecError` naming the field and the file when it is missing,
    unreadable, or (with ``sha256``) not the file that hash names (``field.sha256``)."""
    if not path.is_file():
        raise SpecError(f"{field}.{key}: {what} not found: {path}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"{field}.{key}: cannot read {path}: {exc.strerror or exc}") from None
    if sha256 is not None and hashlib.sha256(raw).hexdigest() != sha256:
        raise SpecError(f"{field}.sha256: {path} is not the file that was recorded (its "
                        f"sha256 differs)")
    return raw


def read_photo(path: Path, field: str, sha256: str | None = None) -> np.ndarray:
    """(H, W, 3) float64 linear RGB in [0, 1] of a PNG or JPEG file.

    Raises :class:`SpecError` naming ``field`` and the file when it is missing,
    unreadable, not a PNG / JPEG, corrupt, or (with ``sha256``) not the file that hash
    names.
    """
    raw = checked_bytes(path, field, sha256)
    try:
        return srgb_to_linear(_decode(raw))
    except UnidentifiedImageError:  # its message names a BytesIO object, not the file
        raise SpecError(f"{field}.path: cannot read image {path}: not an image file "
                        f"(Pillow cannot identify it; PNG or JPEG needed)") from None
    except Exception as exc:  # Pillow raises many types for malformed files
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SpecError(f"{field}.path: cannot read image {path}: {why}") from None


def photo_image(tex: ImageTexture, base: np.ndarray, base_dir: Path | None,
                field: str) -> np.ndarray:
    """(3, res, res) float64 RGB planes of an ``image`` texture over base colour ``base`` (3,).

    One copy of the photo spans ``tex.scale`` in u and ``tex.scale * H / W`` in v, turned
    by ``tex.rotation`` degrees about UV (0.5, 0.5) and repeated; photo row 0 lies towards
    v = 0. Where a texel covers more than one photo pixel the photo is first reduced by
    area averaging (OpenCV ``INTER_AREA``); sampling is bilinear with wrap-around (OpenCV
    ``remap``, float32, weights to 1/32 of a photo pixel), faster than scikit-image's
    resize and SciPy's ``map_coordinates`` (about three times, docs/realism.md; issue 25:
    photos on most surfaces of a sample).
    """
    import cv2

    photo = read_photo(resolve_path(tex.path, base_dir), field, tex.sha256)
    res = tex.resolution
    h, w = photo.shape[:2]
    texels = tex.scale * res  # texels across one copy of the photo
    if texels < w:
        k = texels / w
        photo = cv2.resize(photo, (max(1, round(w * k)), max(1, round(h * k))),
                           interpolation=cv2.INTER_AREA)
        h, w = photo.shape[:2]
    c = (np.arange(res) + 0.5) / res - 0.5
    du, dv = np.meshgrid(c, c)
    a = np.radians(tex.rotation)
    pu, pv = np.cos(a) * du + np.sin(a) * dv, np.cos(a) * dv - np.sin(a) * du
    # photo pixel coordinates, wrapped into one period (remap's maps must stay small)
    cols = np.mod((pu / tex.scale + 0.5) * w - 0.5, w).astype(np.float32)
    rows = np.mod(pv / tex.scale * w + h / 2 - 0.5, h).astype(np.float32)
    img = cv2.remap(photo.astype(np.float32), cols, rows, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_WRAP)
    return img.transpose(2, 0, 1) * base[:, None, None]


@functools.lru_cache(maxsize=8)
def pool_images(folder: str) -> tuple[Path, ...]:
    """The photographs (PNG / JPEG by suffix, any case) anywhere under ``folder``, sorted
    by their path relative to it (POSIX form), so a draw by index is the same on every
    machine. Hidden files and folders are left out. Listed once per process."""
    root = Path(folder)
    found = []
    for p in root.rglob("*"):
        rel = p.relative_to(root)
        if (p.suffix.lower() in PHOTO_SUFFIXES and p.is_file()
                and not any(part.startswith(".") for part in rel.parts)):
            found.append((rel.as_posix(), p))
    return tuple(p for _, p in sorted(found))


def pool_fingerprint(folder: str) -> dict:
    """What the texture pool in ``folder`` holds, for ``dataset.json``: the image count
    and the sha256 of the listing (relative path and size of each image, one a line).
    The folder itself is left out: a built-in pool's cache folder differs between
    machines, and the config records the pool as written."""
    images = pool_images(folder)
    listing = "".join(f"{p.relative_to(folder).as_posix()}\t{p.stat().st_size}\n"
                      for p in images)
    return {"images": len(images),
            "listing_sha256": hashlib.sha256(listing.encode()).hexdigest()}


def copy_name(path: Path, digest: str) -> str:
    """Where a sample folder keeps its copy of the texture file ``path`` whose sha256 is
    ``digest``: ``textures/<first 16 hex digits><suffix, lower case>``."""
    return f"textures/{digest[:16]}{path.suffix.lower()}"
