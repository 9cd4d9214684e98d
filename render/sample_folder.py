"""Writing one sample folder (docs/architecture.md, "Sample folder"), atomically.

Everything is written into a hidden temporary folder beside the target and renamed
into place at the end, so an interrupted or failing job never leaves a half-written
sample: the folder either holds every file or does not exist.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from render.io import (
    copy_file,
    write_exr,
    write_pfm,
    write_ply,
    write_png_rgb,
    write_png_u8,
    write_png_u16,
    write_text,
)
from render.masks import nocc_from_masks
from render.paths import temporary
from render.truth.layers import write_second_layer
from render.truth.views import ViewTruth
from scenes.errors import SpecError
from scenes.photos import copy_name, file_sha256
from scenes.spec import EnvmapLight, ObjectSpec, SceneSpec, ShapeSpec
from scenes.strict import resolve_path
from scenes.texture_spec import ImageTexture

if TYPE_CHECKING:
    from render.sample_assets import SampleAssets

#: The files every sample folder has. Samples rendered since layered ground truth also
#: have :data:`render.truth.layers.LAYER_FILES` (readers accept samples without them); fog adds
#: ``transmittance*.exr``, ``--linear-exr`` ``im*.exr``, the clean pass
#: :data:`CLEAN_FILES`, inline meshes ``meshes/``.
SAMPLE_FILES = ("im0.png", "im1.png", "disp0.pfm", "disp1.pfm", "depth0.exr", "depth1.exr",
                "masks0.png", "masks1.png", "mask0nocc.png", "calib.json", "calib.txt",
                "scene.json")
#: The clean pass of both views (``render --clean-pass``, ``sensor: {clean_pass: true}``).
CLEAN_FILES = ("im0_clean.png", "im1_clean.png")


def depth_channels(t: ViewTruth) -> dict[str, np.ndarray]:
    """EXR channels of ``depth*.exr``: Z, N.X, N.Y, N.Z (float32), instance, material."""
    return {"Z": t.depth, "N.X": t.normal[..., 0], "N.Y": t.normal[..., 1],
            "N.Z": t.normal[..., 2], "instance": t.instance.astype(np.uint32),
            "material": t.material.astype(np.uint32)}


def write_sample_files(folder: Path, spec: SceneSpec, assets: SampleAssets,
                       images: tuple[np.ndarray, np.ndarray],
                       truths: tuple[ViewTruth, ViewTruth],
                       linear: tuple[np.ndarray, np.ndarray] | None = None,
                       flow: np.ndarray | None = None,
                       clean: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Write every file of one sample into an existing, empty ``folder``.

    Args:
        assets: the sample's :class:`~render.sample_assets.SampleAssets`: its ``rig``,
            which rendered the images (``calib.json`` gets its nominal calibration, and
            its true one when it is miscalibrated), and its ``base_dir``, where the
            scene's relative image texture paths are resolved.
        images: the two (H, W, 3) uint8 sRGB images (after the sensor model).
        truths: the two views' ground truth of the nominal rig (with layer 2, its files
            too).
        linear: optional (H, W, 3) float32 linear radiance per view for im*.exr.
        flow: optional (H, W, 3) float32 left-to-right correspondence (dx, dy, valid)
            under the true geometry, for ``flow0.pfm`` (miscalibrated rigs only).
        clean: optional (H, W, 3) uint8 sRGB clean pass per view for :data:`CLEAN_FILES`.
    """
    for view in (0, 1):
        write_png_rgb(folder / f"im{view}.png", images[view])
        if clean is not None:
            write_png_rgb(folder / CLEAN_FILES[view], clean[view])
        if linear is not None:
            write_exr(folder / f"im{view}.exr", {c: linear[view][..., k]
                                                  for k, c in enumerate("RGB")})
        write_pfm(folder / f"disp{view}.pfm", truths[view].disparity)
        write_exr(folder / f"depth{view}.exr", depth_channels(truths[view]))
        write_png_u16(folder / f"masks{view}.png", truths[view].masks)
        if truths[view].transmittance is not None:
            write_exr(folder / f"transmittance{view}.exr", {"T": truths[view].transmittance})
        if truths[view].layer2 is not None:
            write_second_layer(folder, view, truths[view].layer2)
    if flow is not None:
        write_pfm(folder / "flow0.pfm", flow)
    write_png_u8(folder / "mask0nocc.png", nocc_from_masks(truths[0].masks))
    assets.rig.write_calib_json(folder / "calib.json")
    valid = np.isfinite(truths[0].depth)
    ndisp = int(np.ceil(truths[0].disparity[valid].max())) + 1 if valid.any() else None
    assets.rig.write_calib_txt(folder / "calib.txt", ndisp=ndisp)
    write_text(folder / "scene.json", externalised(spec, folder, assets.base_dir).to_json())


def texture_copied(obj: ObjectSpec, folder: Path, base_dir: Path | None, field: str
                   ) -> ObjectSpec:
    """``obj`` with its image texture (if any) copied byte for byte to
    ``folder/textures/<sha256[:16]><suffix>`` and referenced by that relative path and
    the file's full ``sha256``, so the sample re-renders from its own folder alone."""
    tex = obj.material.texture
    if not isinstance(tex, ImageTexture):
        return obj
    src = resolve_path(tex.path, base_dir)
    digest = file_sha256(src)
    if tex.sha256 not in (None, digest):
        raise SpecError(f"{field}.material.texture.sha256: {src} changed while the sample "
                        f"was rendered")
    rel = copy_name(src, digest)
    if not (folder / rel).exists():
        (folder / "textures").mkdir(exist_ok=True)
        copy_file(src, folder / rel)
    tex = tex.model_copy(update={"path": rel, "sha256": digest})
    return obj.model_copy(update={"material": obj.material.model_copy(update={"texture": tex})})


def envmap_copied(light: EnvmapLight, folder: Path, base_dir: Path | None, field: str
                  ) -> EnvmapLight:
    """``light`` with its environment map (built-in or a file, checked by
    :func:`scenes.environments.environment_path`) copied byte for byte to
    ``folder/textures/<sha256[:16]>.exr`` and referenced by that relative ``path`` and the
    file's full ``sha256``, as :func:`texture_copied` does for photographs."""
    from scenes.environments import environment_path

    src = environment_path(light, base_dir, field)
    digest = file_sha256(src)
    rel = copy_name(src, digest)
    if not (folder / rel).exists():
        (folder / "textures").mkdir(exist_ok=True)
        copy_file(src, folder / rel)
    return light.model_copy(update={"builtin": None, "path": rel, "sha256": digest})


def externalised(spec: SceneSpec, folder: Path, base_dir: Path | None = None) -> SceneSpec:
    """``spec`` with every mesh in ``folder/meshes/NNN.<ext>`` (NNN the object index):
    inline meshes written as float64 PLY (exact), mesh files (resolved from ``base_dir``) copied
    byte for byte; and every image texture and environment map copied to
    ``folder/textures/`` (:func:`texture_copied`, :func:`envmap_copied`). All are
    referenced by paths relative to ``folder``, so scene.json stays small and the folder
    re-renders on its own."""
    objects = []
    for i, obj in enumerate(spec.objects):
        obj = texture_copied(obj, folder, base_dir, f"objects[{i}]")
        if obj.shape.type == "mesh":
            (folder / "meshes").mkdir(exist_ok=True)
            if obj.shape.vertices is not None:
                rel = f"meshes/{i:03d}.ply"
                write_ply(folder / rel, np.asarray(obj.shape.vertices, np.float64),
                          np.asarray(obj.shape.faces, np.int64))
            else:
                src = resolve_path(obj.shape.path, base_dir)
                rel = f"meshes/{i:03d}{src.suffix.lower()}"
                copy_file(src, folder / rel)
            obj = obj.model_copy(update={"shape": ShapeSpec(type="mesh", path=rel)})
        objects.append(obj)
    lights = [envmap_copied(lt, folder, base_dir, f"lights[{j}]")
              if isinstance(lt, EnvmapLight) else lt for j, lt in enumerate(spec.lights)]
    return spec.model_copy(update={"objects": objects, "lights": lights})


def atomic_folder(target: Path, fill: Callable[[Path], None], overwrite: bool = False) -> None:
    """Create ``target`` by running ``fill(tmp)`` on a temporary sibling, then renaming
    (an existing ``target`` is replaced only with ``overwrite``: it is then moved aside
    and removed after the rename).

    ``target`` is the caller's, checked before any work (:func:`render.paths.
    check_output_folder`: writable, and new unless ``overwrite``). On any exception the
    temporary folder is removed and ``target`` is left as it was.
    """
    if target.exists() and not overwrite:
        raise SpecError(f"{target}: already exists")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary(target)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        fill(tmp)
        if target.exists():
            old = temporary(target, ".old-")
            os.rename(target, old)
            os.rename(tmp, target)
            shutil.rmtree(old)
        else:
            os.rename(tmp, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
