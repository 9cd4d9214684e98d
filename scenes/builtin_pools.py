"""Built-in texture pools: photographs that installed wheels ship, written once as PNG
files into a cache folder, so that a ``builtin:<name>`` pool is a pool folder like any
other (:func:`pool_folder`).

Two sources, both offline and licence-clean:

* scikit-image's photographs (:data:`SKIMAGE_PHOTOS`, ``skimage.data``), pixels as the
  wheel ships them;
* crops of the CC0 HDR environment maps that the installed ``bpy`` ships
  (:data:`ENVIRONMENT_CROPS`, :mod:`scenes.environments`): four 256 x 256 crops along the
  horizon band of each outdoor and interior map (facades, trees, fences, grass,
  pavement, a furnished room), each tone-mapped to 8-bit sRGB at its own exposure.

Pools (:data:`BUILTIN_POOLS`): ``scikit-image`` (flying's and indoor's default),
``environments`` (street's) and ``photos`` (both).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from scenes.colour import LUMA, linear_to_srgb
from scenes.environments import builtin_environments, found_text
from scenes.errors import SpecError

#: A texture pool named ``builtin:<name>`` is a built-in pool (:data:`BUILTIN_POOLS`),
#: never a folder (write ``./builtin:...`` for a folder of that name).
BUILTIN_PREFIX = "builtin:"
#: The ``skimage.data`` photographs (no download): textures (brick, grass, gravel),
#: objects, people, an animal, scenes, text on paper, astronomy and microscopy. Left
#: out: the drawn or synthetic images (chessboard, logo, colour wheel, horse
#: silhouette, clock, phantom), the retina, cell and microaneurysm images, and the
#: Middlebury Motorcycle pair, which the evaluation uses as its real held-out pair.
SKIMAGE_PHOTOS = (
    "astronaut", "brick", "camera", "cat", "coffee", "coins", "grass", "gravel",
    "hubble_deep_field", "immunohistochemistry", "moon", "page", "rocket", "text")
#: The environment maps cropped (night and studio are left out: dark, or a black
#: curtain and a white floor) and the crops per map.
CROPPED_MAPS = ("city", "courtyard", "forest", "interior", "sunrise", "sunset")
CROPS_PER_MAP = 4
#: Crop side (pixels of the 1024 x 512 maps) and the first row of the crop band: rows
#: 176-431, from 80 rows above the horizon (row 256) to 176 below it (facades and
#: trees above, ground below), away from the stretched poles.
CROP_SIZE = 256
CROP_TOP = 176
#: Version of the crop recipe (size, band, exposure) in the cache folder's name: a new
#: recipe writes a new folder instead of reusing the old crops.
CROP_RECIPE = "crops1"
#: Image names of the environment crops, ``env_<map>_<k>``.
ENVIRONMENT_CROPS = tuple(f"env_{m}_{k}" for m in CROPPED_MAPS for k in range(CROPS_PER_MAP))
#: Built-in pools: name -> the images it holds (file stems of its PNGs).
BUILTIN_POOLS = {"scikit-image": SKIMAGE_PHOTOS, "environments": ENVIRONMENT_CROPS,
                 "photos": SKIMAGE_PHOTOS + ENVIRONMENT_CROPS}


def cache_root() -> Path:
    """mocha-synth's cache folder: ``$XDG_CACHE_HOME/mocha-synth``, else
    ``~/.cache/mocha-synth``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mocha-synth"


def read_exr_rgb(path: Path) -> np.ndarray:
    """(H, W, 3) float32 linear RGB of an OpenEXR file (its ``RGB`` or R, G, B channels)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        channels = f.channels()
        if "RGB" in channels:
            return np.asarray(channels["RGB"].pixels, np.float32)
        return np.stack([np.asarray(channels[c].pixels, np.float32) for c in "RGB"], -1)


def environment_crop(hdr: np.ndarray, k: int) -> np.ndarray:
    """(CROP_SIZE, CROP_SIZE, 3) uint8 sRGB crop ``k`` of an equirectangular map ``hdr``
    ((H, W, 3) linear RGB, resampled to 1024 x 512 first when it has another size): the
    ``k``-th of :data:`CROPS_PER_MAP` squares side by side along the horizon band, scaled so
    that its 99th luminance percentile is 0.9 (a photograph's exposure: highlights, the
    sun, may clip), then sRGB-encoded."""
    import cv2

    if hdr.shape[:2] != (512, 1024):
        hdr = cv2.resize(hdr, (1024, 512), interpolation=cv2.INTER_AREA)
    step = 1024 // CROPS_PER_MAP
    crop = hdr[CROP_TOP:CROP_TOP + CROP_SIZE, k * step:k * step + CROP_SIZE].astype(np.float64)
    finite = np.isfinite(crop)
    brightest = float(crop[finite].max()) if finite.any() else 0.0
    crop = np.maximum(np.where(finite, crop, brightest), 0.0)  # NaN, inf: the brightest
    p99 = float(np.percentile(crop @ LUMA, 99))
    scaled = np.clip(crop * (0.9 / p99 if p99 > 0 else 1.0), 0.0, 1.0)
    return np.round(linear_to_srgb(scaled) * 255).astype(np.uint8)


def _pool_version(name: str) -> str:
    """The version tag of a pool's cache folder: the versions of the libraries whose
    images it holds and of the crop recipe (a new scikit-image, bpy or recipe writes a
    new folder). Raises :class:`SpecError` for crops without an installed bpy."""
    parts = []
    if any(n in SKIMAGE_PHOTOS for n in BUILTIN_POOLS[name]):
        import skimage

        parts.append(skimage.__version__)
    if any(n in ENVIRONMENT_CROPS for n in BUILTIN_POOLS[name]):
        from importlib.metadata import PackageNotFoundError, version

        try:
            parts.append(f"bpy{version('bpy')}-{CROP_RECIPE}")
        except PackageNotFoundError:
            raise SpecError(f"built-in texture pool '{name}' needs the environment maps "
                            f"of bpy (found: {found_text({})})") from None
    return "-".join(parts)


def _write_images(name: str, folder: Path) -> None:
    """Write the PNGs of pool ``name`` into ``folder``."""
    images = BUILTIN_POOLS[name]
    if any(n in SKIMAGE_PHOTOS for n in images):
        import skimage.data
    maps = builtin_environments()
    hdr: dict[str, np.ndarray] = {}
    for image in images:
        if image in SKIMAGE_PHOTOS:
            pixels = getattr(skimage.data, image)()
        else:
            _, map_name, k = image.split("_")
            if map_name not in maps:
                raise SpecError(f"built-in texture pool '{name}' needs the environment map "
                                f"'{map_name}' of the installed bpy (found: "
                                f"{found_text(maps)})")
            if map_name not in hdr:
                hdr[map_name] = read_exr_rgb(maps[map_name])
            pixels = environment_crop(hdr[map_name], int(k))
        Image.fromarray(pixels).save(folder / f"{image}.png", format="PNG")


def builtin_pool(name: str) -> Path:
    """The folder of built-in texture pool ``name`` (:data:`BUILTIN_POOLS`), written on
    first use: ``<cache_root>/textures/<name>-<library versions>/<image>.png``, one 8-bit
    PNG per image (scikit-image's grey images stay grey).

    The folder is filled under a temporary name and renamed into place, so a reader
    never sees it half written; of two processes writing at once one rename wins and
    the other's copy is discarded. Raises :class:`SpecError` for an unknown name, and
    for an environment crop whose map the installed bpy does not ship."""
    if name not in BUILTIN_POOLS:
        raise SpecError(f"unknown built-in texture pool '{name}' (known: "
                        f"{', '.join(BUILTIN_PREFIX + k for k in BUILTIN_POOLS)})")
    folder = cache_root() / "textures" / f"{name}-{_pool_version(name)}"
    if folder.is_dir():
        return folder
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        tmp.chmod(0o755)  # mkdtemp's folder is private to its owner
        _write_images(name, tmp)
        try:
            os.rename(tmp, folder)
        except OSError:
            if not folder.is_dir():  # not the rename of another process: a real failure
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder


def pool_folder(pool: str) -> str:
    """The folder of a texture pool's ``pool`` value: a built-in pool's cache folder
    (:func:`builtin_pool`), else ``pool`` itself (already an absolute folder)."""
    if pool.startswith(BUILTIN_PREFIX):
        return str(builtin_pool(pool[len(BUILTIN_PREFIX):]))
    return pool
