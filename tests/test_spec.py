"""SceneSpec: lossless JSON round trip, YAML, validation messages that name the field."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import REPO, affine, rig_dict, scene_dict

from scenes.errors import SpecError
from scenes.meshes import load_mesh, shape_from_trimesh
from scenes.spec import SceneSpec, ShapeSpec

EXAMPLE = REPO / "docs" / "examples" / "two-objects.json"


def full_scene() -> dict:
    """A scene with every light type, both textures, tags and an inline mesh."""
    box = trimesh.creation.box(extents=(1, 1, 1))
    objects = [
        {"name": "wall", "shape": {"type": "rectangle"}, "to_world": affine((3, 2, 1), (0, 0, 6)),
         "material": {"base_color": [0.6, 0.5, 0.4], "roughness": 0.9,
                      "texture": {"type": "noise", "scale": 0.05, "seed": 3}}},
        {"name": "checker", "shape": {"type": "disk"}, "tags": ["thin", "custom"],
         "material": {"texture": {"type": "checker", "scale": 0.1, "color2": [1, 0, 0]}}},
        {"name": "glass", "shape": {"type": "cylinder"},
         "material": {"transmission": 1.0, "ior": 1.45, "roughness": 0.0}},
        {"name": "mesh", "shape": shape_from_trimesh(box).model_dump(mode="json")},
    ]
    lights = [{"type": "constant", "radiance": [0.1, 0.2, 0.3]},
              {"type": "sunsky", "sun_direction": [0.1, -1, 0.2], "turbidity": 4.0},
              {"type": "point", "position": [0, -2, 1], "intensity": 30.0},
              {"type": "spot", "position": [1, -2, 0], "target": [0, 0, 5]},
              {"type": "area", "to_world": affine((0.5, 0.5, 1), (0, -3, 3)), "radiance": 8.0}]
    return scene_dict(rig_dict(), objects, lights)


def test_round_trip_is_lossless():
    spec = SceneSpec.from_dict(full_scene())
    text = spec.to_json()
    again = SceneSpec.from_dict(json.loads(text))
    assert again == spec
    assert again.to_json() == text
    # A fully specified file comes back key for key, value for value.
    assert json.loads(SceneSpec.from_dict(json.loads(text)).to_json()) == json.loads(text)


def test_issue_example_loads_with_its_keys():
    spec = SceneSpec.load(EXAMPLE)
    raw = json.loads(EXAMPLE.read_text())
    assert spec.rig.baseline == 0.12 and spec.objects[1].shape.type == "sphere"
    np.testing.assert_array_equal(spec.objects[0].to_world, raw["objects"][0]["to_world"])
    dumped = spec.to_dict()
    for key in ("rig", "objects", "lights", "render"):
        assert key in dumped
    assert dumped["objects"][1]["to_world"] == raw["objects"][1]["to_world"]  # row-major kept


def test_yaml_scene(tmp_path):
    import yaml

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(full_scene()))
    assert SceneSpec.load(p) == SceneSpec.from_dict(full_scene())


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d["rig"].update(baseline=-0.1), r"rig\.baseline: .*greater than 0"),
    (lambda d: d["objects"][0]["material"].update(shiny=1), r"objects\[0\]\.material\.shiny: "
                                                            r"unknown key"),
    (lambda d: d["objects"][0].update(to_world=affine((1, 0, 1))),
     r"objects\[0\]\.to_world: matrix is not invertible"),
    (lambda d: d["objects"][0].update(shape={"type": "teapot"}), r"objects\[0\]\.shape\.type"),
    (lambda d: d["objects"][1].update(to_world=affine((1, 2, 1))),
     r"objects\[1\]: .*cylinder must scale x and y equally"),
    (lambda d: d["rig"].update(to_world=affine((2, 2, 2))), r"rig\.to_world: .*rigid"),
    (lambda d: d["objects"][0]["material"].update(roughness=1.5), r"roughness: .*less than or"),
    (lambda d: d["lights"].append({"type": "laser"}), r"lights\[5\]"),
    (lambda d: d["objects"][1].update(name="wall"), r"duplicate object name 'wall'"),
    (lambda d: d.pop("rig"), r"rig: required key missing"),
])
def test_validation_errors_name_the_field(mutate, message):
    data = full_scene()
    data["objects"][1]["shape"] = {"type": "cylinder"}
    mutate(data)
    with pytest.raises(SpecError, match=message) as info:
        SceneSpec.from_dict(data, source="scene.json")
    assert "\n" not in str(info.value) and str(info.value).startswith("scene.json: ")


def test_sphere_must_stay_a_sphere():
    data = scene_dict(rig_dict(), [{"name": "egg", "shape": {"type": "sphere"},
                                    "to_world": affine((1, 1, 2), (0, 0, 5))}])
    with pytest.raises(SpecError, match="sphere must be a rotation, uniform scale"):
        SceneSpec.from_dict(data)


def test_mesh_files_load_and_corrupt_ones_fail(tmp_path):
    box = trimesh.creation.box(extents=(2, 2, 2))
    for ext in ("obj", "ply", "glb", "stl"):
        box.export(tmp_path / f"box.{ext}")
        tri = load_mesh(ShapeSpec(type="mesh", path=f"box.{ext}"), tmp_path)
        assert len(tri.faces) == 12
        np.testing.assert_allclose(np.abs(tri.vertices).max(), 1.0)
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\n"
                                       b"end_header\n1 2")
    with pytest.raises(SpecError, match=r"bad\.ply"):
        load_mesh(ShapeSpec(type="mesh", path="bad.ply"), tmp_path)
    with pytest.raises(SpecError, match="index vertices that do not exist"):
        load_mesh(ShapeSpec(type="mesh", vertices=[[0, 0, 0]] * 3, faces=[[0, 1, 5]]), None)


def _mesh_scene(vertices, faces) -> dict:
    return scene_dict(rig_dict(), [{"name": "tri", "shape": {"type": "mesh", "vertices": vertices,
                                                             "faces": faces}}])


def test_inline_meshes_are_read_only_arrays_dumped_as_the_lists_they_came_from():
    vertices, faces = [[0, 0, 5], [1.5, 0, 5], [0, -1e-300, 5.25]], [[0, 1, 2], [2, 1, 0]]
    spec = SceneSpec.from_dict(_mesh_scene(vertices, faces))
    shape = spec.objects[0].shape
    assert shape.vertices.dtype == np.float64 and shape.vertices.shape == (3, 3)
    assert shape.faces.dtype == np.int64 and shape.faces.shape == (2, 3)
    with pytest.raises(ValueError, match="read-only"):
        shape.vertices[0, 0] = 1.0
    dumped = spec.to_dict()["objects"][0]["shape"]
    assert dumped["vertices"] == vertices and dumped["faces"] == faces
    assert [type(x) for row in dumped["vertices"] for x in row] == [float] * 9
    assert [type(x) for row in dumped["faces"] for x in row] == [int] * 6
    # numpy in (any float / int dtype, any layout): the same spec, the same JSON
    from_arrays = ShapeSpec(type="mesh", vertices=np.asfortranarray(vertices, np.float64),
                            faces=np.asarray(faces, np.int32))
    assert from_arrays == shape and from_arrays.model_dump(mode="json") == dumped
    assert shape.model_copy() == shape and shape.model_copy(deep=True) == shape
    moved = ShapeSpec(type="mesh", vertices=np.add(vertices, [0, 0, 1e-12]), faces=faces)
    assert moved != shape and ShapeSpec(type="mesh", vertices=vertices, faces=faces[:1]) != shape
    # the model holds its own copy: changing the input array later changes nothing
    source = np.array(vertices, np.float64)
    held = ShapeSpec(type="mesh", vertices=source, faces=faces)
    source[0, 0] = 9.0
    assert held.vertices[0, 0] == 0.0


@pytest.mark.parametrize("vertices,faces,message", [
    ([[0, 0, 5], [1, 0, 5], [0, False, 5]], [[0, 1, 2]],
     r"objects\[0\]\.shape\.vertices: \[2\]\[1\] must be a number, not bool"),
    ([[0, 0, 5], [1, 0, "5"], [0, 1, 5]], [[0, 1, 2]],
     r"objects\[0\]\.shape\.vertices: \[1\]\[2\] must be a number, not str"),
    ([[0, 0, 5], [1, 0, 5], [0, 1, 5]], [[0, 1, "2"]],
     r"objects\[0\]\.shape\.faces: \[0\]\[2\] must be an integer, not str"),
    ([[0, 0, 5], [1, 0, 5], [0, 1]], [[0, 1, 2]], r"objects\[0\]\.shape\.vertices: .*3-element"),
    ([[0, 0, 5], [1, 0, 5], [0, 1, None]], [[0, 1, 2]], r"shape\.vertices: must hold numbers"),
    ([[0, 0, 5], [1, 0, 5], [0, 1, float("nan")]], [[0, 1, 2]], r"shape\.vertices: .*finite"),
    ([[0, 0, 5], [1, 0, 5], [0, 1, 5]], [[0, 1, 2.5]], r"shape\.faces: must hold integers"),
    ([[0, 0, 5], [1, 0, 5], [0, 1, 5]], 7, r"shape\.faces: must be a list of 3-element rows"),
], ids=["bool", "string", "string-face", "short-row", "null", "nan", "fractional-face",
        "scalar"])
def test_bad_inline_meshes_name_the_field(vertices, faces, message):
    with pytest.raises(SpecError, match=message) as info:
        SceneSpec.from_dict(_mesh_scene(vertices, faces), source="scene.json")
    assert "\n" not in str(info.value)


def test_bool_and_text_arrays_are_refused():
    with pytest.raises(ValueError, match="must hold numbers, not bool"):
        ShapeSpec(type="mesh", vertices=np.ones((3, 3), bool), faces=[[0, 1, 2]])
    with pytest.raises(ValueError, match="must hold numbers"):
        ShapeSpec(type="mesh", vertices=np.full((3, 3), "1"), faces=[[0, 1, 2]])
    with pytest.raises(ValueError, match="must hold numbers"):
        ShapeSpec(type="mesh", vertices=np.zeros((3, 3)), faces=np.zeros((1, 3), object))


def test_ground_truth_tags_are_typed_properties():
    """``is_thin``, ``is_particle`` and ``in_view`` read the tags of scenes.tags."""
    from scenes.spec import ObjectSpec
    from scenes.tags import PARTICLE, THIN, VIEW_TAGS

    wire = ObjectSpec(name="w", shape={"type": "cylinder"}, tags=[THIN, "kept"])
    drop = ObjectSpec(name="d", shape={"type": "sphere"}, tags=[PARTICLE, VIEW_TAGS[1]])
    assert wire.is_thin and not wire.is_particle and wire.in_view(0) and wire.in_view(1)
    assert drop.is_particle and not drop.is_thin and drop.in_view(1) and not drop.in_view(0)
