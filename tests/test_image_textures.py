"""``image`` textures (photographs): sRGB decoding, scale / rotation / repeat, both
backends, exact ground truth unchanged, self-contained sample folders that re-render
byte for byte, and bad files as one ``error:`` line.

The photographs are scikit-image's bundled sample images, written as PNG / JPEG into a
temporary folder by the tests (no image is committed)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import skimage.data
import trimesh
from conftest import rig_dict
from PIL import Image
from test_bad_input import assert_one_error, files_of
from test_cli import cli

from render.api import render_file, render_sample
from render.io import read_png
from render.options import RenderOptions
from scenes.colour import srgb_to_linear
from scenes.errors import SpecError
from scenes.photos import file_sha256
from scenes.spec import MaterialSpec, SceneSpec
from scenes.textures import texture_image

#: file name -> scikit-image sample image
PHOTOS = {"astronaut.png": "astronaut", "coffee.jpg": "coffee", "chelsea.png": "chelsea"}
TRUTH_FILES = ("disp0.pfm", "disp1.pfm", "depth0.exr", "depth1.exr", "masks0.png",
               "masks1.png", "mask0nocc.png")


def write_photos(folder: Path) -> Path:
    """scikit-image's astronaut, coffee and chelsea as PNG / JPEG files in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, image in PHOTOS.items():
        Image.fromarray(getattr(skimage.data, image)()).save(folder / name, quality=90)
    return folder


def photo_texture(k: int, **extra) -> dict:
    name = sorted(PHOTOS)[k % len(PHOTOS)]
    return {"type": "image", "path": f"photos/{name}", "resolution": 128,
            "scale": 0.6 + 0.3 * k, "rotation": 25.0 * k, **extra}


def procedural_texture(k: int) -> dict:
    return {"type": "voronoi", "scale": 0.05, "seed": k, "resolution": 128}


def ball_mesh() -> dict:
    """An inline icosphere (no texture coordinates: both backends box-project them)."""
    m = trimesh.creation.icosphere(subdivisions=2)
    return {"type": "mesh", "vertices": m.vertices.tolist(), "faces": m.faces.tolist()}


def scene(texture) -> dict:
    """A textured wall, box, sphere and mesh ball; ``texture(k)`` gives object k's
    texture dict (or None)."""
    shapes = [({"type": "rectangle"}, [[3, 0, 0, 0], [0, 3, 0, 0], [0, 0, 1, 6], [0, 0, 0, 1]]),
              ({"type": "cube"}, [[0.4, 0.2, 0, -0.8], [-0.2, 0.4, 0, 0.2], [0, 0, 0.4, 3.5],
                                  [0, 0, 0, 1]]),
              ({"type": "sphere"}, [[0.5, 0, 0, 0.7], [0, 0.5, 0, -0.3], [0, 0, 0.5, 4.0],
                                    [0, 0, 0, 1]]),
              (ball_mesh(), [[0.4, 0, 0, 0.1], [0, 0.4, 0, 0.7], [0, 0, 0.4, 3.0],
                             [0, 0, 0, 1]])]
    objects = [{"name": f"o{k}", "shape": shape, "to_world": m,
                "material": {"base_color": [0.9, 0.9, 0.9], "texture": texture(k)}}
               for k, (shape, m) in enumerate(shapes)]
    return {"rig": rig_dict(width=64, height=48, f=55.0, baseline=0.2), "objects": objects,
            "lights": [{"type": "constant", "radiance": 1.0}], "render": {"spp": 2}}


def write_scene(folder: Path, data: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.json").write_text(json.dumps(data))
    return folder / "scene.json"


def test_photo_is_decoded_to_linear_and_mapped_with_scale_and_rotation(tmp_path):
    rng = np.random.default_rng(0)
    photo = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    Image.fromarray(photo).save(tmp_path / "p.png")
    linear = srgb_to_linear(photo / 255.0)

    def bitmap(base=(1.0, 1.0, 1.0), **tex):
        return texture_image(MaterialSpec(base_color=list(base), texture={
            "type": "image", "path": "p.png", "resolution": 64, **tex}), tmp_path)

    np.testing.assert_allclose(bitmap(), linear, atol=1e-6)
    np.testing.assert_allclose(bitmap(base=(0.5, 1.0, 0.25)), linear * [0.5, 1.0, 0.25],
                               atol=1e-6)
    # a quarter turn moves texel centres onto texel centres: an exact permutation
    np.testing.assert_allclose(bitmap(rotation=90.0), np.rot90(linear, -1), atol=1e-6)
    half = bitmap(scale=0.5)  # two copies across u and (square photo) across v
    np.testing.assert_array_equal(half[:, :32], half[:, 32:])
    np.testing.assert_array_equal(half[:32], half[32:])
    assert not np.allclose(half[:, :16], half[:, 16:32])
    # 16-bit grey PNG: three equal channels of value / 65535, decoded
    Image.fromarray(np.full((8, 8), 32768, np.uint16)).save(tmp_path / "g.png")
    grey = texture_image(MaterialSpec(base_color=[1, 1, 1], texture={
        "type": "image", "path": "g.png", "resolution": 8}), tmp_path)
    np.testing.assert_allclose(grey, srgb_to_linear(32768 / 65535), atol=1e-6)


def test_image_textures_keep_the_exact_ground_truth_and_rerender_identically(
        tmp_path, monkeypatch):
    write_photos(tmp_path / "scene" / "photos")
    photo_scene = write_scene(tmp_path / "scene", scene(photo_texture))
    other = tmp_path / "elsewhere"  # relative paths resolve from the scene file's folder
    other.mkdir()
    monkeypatch.chdir(other)
    render_file(photo_scene, tmp_path / "photo")
    render_sample(SceneSpec.from_dict(scene(procedural_texture)), tmp_path / "procedural")
    render_sample(SceneSpec.from_dict(scene(lambda k: None)), tmp_path / "flat")
    for name in TRUTH_FILES:
        a = (tmp_path / "photo" / name).read_bytes()
        assert a == (tmp_path / "procedural" / name).read_bytes(), name
        if name.startswith(("disp", "mask0nocc")):  # depth/masks also hold the material class
            assert a == (tmp_path / "flat" / name).read_bytes(), name
    im = read_png(tmp_path / "photo" / "im0.png").astype(float)
    assert np.abs(im - read_png(tmp_path / "procedural" / "im0.png")).mean() > 5.0

    # each photo is copied byte for byte into the sample, named by its content
    written = json.loads((tmp_path / "photo" / "scene.json").read_text())
    sources = {p.read_bytes(): p.suffix for p in (tmp_path / "scene" / "photos").iterdir()}
    for obj in written["objects"]:
        tex = obj["material"]["texture"]
        copy = (tmp_path / "photo" / tex["path"]).read_bytes()
        assert tex["sha256"] == file_sha256(tmp_path / "photo" / tex["path"])
        assert tex["path"] == f"textures/{tex['sha256'][:16]}{sources[copy]}"

    # the sample folder alone re-renders it, byte for byte (photos moved away)
    (tmp_path / "scene" / "photos").rename(tmp_path / "gone")
    render_file(tmp_path / "photo" / "scene.json", tmp_path / "again")
    assert files_of(tmp_path / "again") == files_of(tmp_path / "photo")


@pytest.mark.bpy
def test_cycles_renders_image_textures_like_mitsuba(tmp_path):
    """Both backends put the photos the same way up on every shape (the box-projected
    mesh included): blurred Cycles and Mitsuba images agree, their ground truth is the
    exact truth of the procedural scene."""
    from scipy import ndimage

    write_photos(tmp_path / "scene" / "photos")
    data = scene(photo_texture)
    data["render"]["spp"] = 32
    spec = SceneSpec.from_dict(data, base_dir=tmp_path / "scene")
    base = tmp_path / "scene"
    render_sample(spec, tmp_path / "cycles", RenderOptions(backend="cycles"), base)
    render_sample(spec, tmp_path / "mitsuba", base_dir=base)
    render_sample(SceneSpec.from_dict(scene(procedural_texture)), tmp_path / "procedural")
    for name in TRUTH_FILES:
        assert ((tmp_path / "cycles" / name).read_bytes()
                == (tmp_path / "procedural" / name).read_bytes()), name
    a, b = (ndimage.gaussian_filter(read_png(tmp_path / d / "im0.png").astype(float).mean(-1),
                                    1.0) for d in ("cycles", "mitsuba"))
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] > 0.97  # a photo turned 180 deg: 0.62


def test_missing_texture_file_is_an_error_before_rendering(tmp_path):
    data = scene(lambda k: {"type": "image", "path": "photos/none.png"} if k == 2 else None)
    with pytest.raises(SpecError, match=r"objects\[2\]\.material\.texture: texture image "
                                        r"not found: photos/none\.png"):
        SceneSpec.from_dict(data, base_dir=tmp_path)
    with pytest.raises(SpecError, match=r"objects\[2\]\.material\.texture\.path: texture "
                                        r"image not found: .*none\.png"):
        render_sample(SceneSpec.from_dict(data), tmp_path / "out", base_dir=tmp_path)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("content,needle", [
    (b"", "cannot read image"),
    (b"GIF89a not a photo at all", "cannot read image"),
    ("half", "cannot read image"),  # a JPEG cut in half
])
def test_bad_texture_file_is_one_error_line(tmp_path, content, needle):
    folder = write_photos(tmp_path / "photos")
    if content == "half":
        raw = (folder / "coffee.jpg").read_bytes()
        content = raw[: len(raw) // 2]
    (folder / "bad.jpg").write_bytes(content)
    path = write_scene(tmp_path, scene(
        lambda k: {"type": "image", "path": "photos/bad.jpg"} if k == 1 else None))
    res = cli("render", str(path), "--out", str(tmp_path / "out"))
    assert_one_error(res, "objects[1].material.texture.path", "bad.jpg", needle)
    assert not (tmp_path / "out").exists()


def test_changed_texture_file_is_one_error_line(tmp_path):
    folder = write_photos(tmp_path / "photos")
    recorded = file_sha256(folder / "chelsea.png")
    (folder / "chelsea.png").write_bytes((folder / "astronaut.png").read_bytes())
    path = write_scene(tmp_path, scene(lambda k: {"type": "image", "path": "photos/chelsea.png",
                                                  "sha256": recorded} if k == 0 else None))
    res = cli("render", str(path), "--out", str(tmp_path / "out"))
    assert_one_error(res, "objects[0].material.texture.sha256", "chelsea.png")
    assert not (tmp_path / "out").exists()
