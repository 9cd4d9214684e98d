"""Indoor and street variety: room layouts, furniture, windows, mirrors and glass,
facades, signs, vegetation and parking vary across seeds and follow their YAML knobs;
sampled scenes of every kind keep the depth range and exact, consistent ground truth
(ground truth only at tiny sizes, one full render per family)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
from conftest import REPO

from render.io import read_exr, read_pfm, read_png
from render.masks import Mask, has
from render.pipeline import ground_truth, render_sample
from scenes.errors import SpecError
from scenes.families import load_family_config, sample_scene, street
from scenes.families.config import Range
from scenes.materials import MaterialClass, material_class

CONFIGS = REPO / "configs" / "families"
LAYOUTS = ("box", "l_shape", "corridor", "open_plan")


def config(family: str, size: tuple[int, int] = (48, 36), **section):
    """The shipped config at a small ``size`` (width, height), clear weather, 1 spp,
    ``section`` keys of the family's own section replaced (validated)."""
    cfg = load_family_config(CONFIGS / f"{family}.yaml")
    rig = cfg.rig.model_copy(update={"width": size[0], "height": size[1]})
    clear = cfg.weather.model_copy(update=dict.fromkeys(
        ("fog", "rain", "snow", "night", "droplets"), 0.0))
    own = getattr(cfg, family)
    own = type(own).model_validate({**own.model_dump(), **section})
    return cfg.model_copy(update={"rig": rig, "weather": clear, "spp": 1, family: own})


@pytest.fixture
def no_building_meshes(monkeypatch):
    """Street buildings take seconds to mesh; their facade draws happen all the same."""
    monkeypatch.setattr(street, "building", lambda **kw: [])


def params(cfg, seeds) -> list[dict]:
    return [sample_scene(cfg, seed=7, index=i)[1] for i in seeds]


def test_indoor_layouts_furniture_windows_mirrors_and_glass_vary_across_seeds():
    ps = params(config("indoor"), range(24))
    assert {p["layout"] for p in ps} == set(LAYOUTS)
    for key in ("room_width_m", "room_depth_m", "room_height_m", "camera_height_m", "yaw"):
        assert len({round(p[key], 3) for p in ps}) >= 20, key
    assert min(p["yaw"] for p in ps) < -0.1 < 0.1 < max(p["yaw"] for p in ps)
    kinds = Counter()
    for p in ps:
        kinds.update(p["furniture"])
    assert set(kinds) == {"table", "chair", "shelf", "cabinet", "sofa", "lamp"}
    assert len({sum(p["furniture"].values()) for p in ps}) >= 4
    views = Counter(v for p in ps for v in p["windows"])
    assert views["sky"] > 0 and views["backdrop"] > 0
    assert sum(p["mirrors"] for p in ps) > 0 and sum(p["glass"] for p in ps) > 0
    assert all(p["partitions"] == 0 for p in ps if p["layout"] != "open_plan")
    assert any(p["partitions"] > 0 for p in ps)
    assert {p["walls"] for p in ps} >= {4, 6}  # rectangles and L-shapes / branches


def test_street_facades_parking_signs_and_vegetation_vary_across_seeds(no_building_meshes):
    ps = params(config("street"), range(12))
    storeys = [n for p in ps for n in p["storeys"]]
    assert len(set(storeys)) >= 5 and min(storeys) >= 2 and max(storeys) <= 7
    facades = Counter()
    for p in ps:
        facades.update(p["facades"])
    assert set(facades) == {"brick", "concrete", "plaster", "glass"}
    for key in ("balconies", "setbacks", "shopfronts", "parked", "signs", "bushes", "trees"):
        assert sum(p[key] for p in ps) > 0, key
    assert {k for p in ps for k in p["parking"]} == {"none", "parallel", "angled"}
    assert {p["lanes"] for p in ps} == {1, 2}
    assert len({round(p["lane_width_m"], 3) for p in ps}) == len(ps)


def objects_named(spec, prefix: str) -> list:
    return [o for o in spec.objects if o.name.startswith(prefix)]


@pytest.mark.parametrize("section, check", [
    ({"layout": {"box": 0, "l_shape": 0, "corridor": 1, "open_plan": 0}},
     lambda spec, p: p["layout"] == "corridor"),
    ({"layout": {"box": 0, "l_shape": 1, "corridor": 0, "open_plan": 0}, "yaw": [0, 0]},
     lambda spec, p: p["layout"] in ("l_shape", "box") and p["yaw"] == 0),
    ({"furniture": [3, 3], "furniture_kinds": {"table": 0, "chair": 0, "shelf": 0,
                                               "cabinet": 0, "sofa": 1, "lamp": 0}},
     lambda spec, p: set(p["furniture"]) <= {"sofa"}
     and len({o.name.split("_")[0] for o in objects_named(spec, "sofa")})
     == p["furniture"].get("sofa", 0)),
    ({"furniture": [0, 0], "objects": [0, 0], "mirrors": [0, 0], "glass": [0, 0],
      "windows": [0, 0], "partitions": [0, 0]},
     lambda spec, p: {o.name.rstrip("0123456789_") for o in spec.objects}
     <= {"wall", "floor", "ceiling"}),
    ({"mirrors": [2, 2], "glass": [0, 0]},
     lambda spec, p: p["glass"] == 0 and not objects_named(spec, "glass")
     and all(material_class(o.material) == MaterialClass.SPECULAR
             for o in objects_named(spec, "mirror") if "_" not in o.name)),
    ({"windows": [2, 2], "window_backdrop": 1.0, "window_glass": 1.0},
     lambda spec, p: len(p["windows"]) == 0 or any(
         material_class(o.material) == MaterialClass.TRANSPARENT
         for o in objects_named(spec, "window"))),
    ({"height": [3.5, 3.6], "camera_height": [1.5, 1.5]},
     lambda spec, p: 3.5 <= p["room_height_m"] <= 3.6 and p["camera_height_m"] == 1.5),
])
def test_indoor_yaml_knobs_change_what_is_drawn(section, check):
    cfg = config("indoor", **section)
    for i in range(6):
        spec, p = sample_scene(cfg, seed=3, index=i)
        assert check(spec, p), (section, p)


@pytest.mark.parametrize("section, check", [
    ({"parking": {"none": 0, "parallel": 0, "angled": 1}, "parked": [3, 3]},
     lambda spec, p: p["parking"] == ["angled", "angled"]
     and len({o.name.rsplit("_", 2)[0] for o in objects_named(spec, "parked")}) == p["parked"]),
    ({"parking": {"none": 1, "parallel": 0, "angled": 0}},
     lambda spec, p: p["parked"] == 0 and not objects_named(spec, "parked")),
    ({"facade": {"brick": 0, "concrete": 0, "plaster": 0, "glass": 1}},
     lambda spec, p: p["facades"] == {"glass": p["buildings"]}),
    ({"storeys": [3, 3], "balconies": 0.0, "setbacks": 0.0},
     lambda spec, p: set(p["storeys"]) == {3} and p["balconies"] == p["setbacks"] == 0),
    ({"signs": [0, 0], "trees": [0, 0], "bushes": [0, 0]},
     lambda spec, p: not any(objects_named(spec, k) for k in ("sign", "tree", "bush"))),
    ({"signs": [4, 4]}, lambda spec, p: p["signs"] == 4 and len(
        {o.name.split("_")[0] for o in objects_named(spec, "sign")}) == 4),
    ({"lanes": [2, 2], "lane_width": [3.5, 3.5]},
     lambda spec, p: p["lanes"] == 2 and p["lane_width_m"] == 3.5),
])
def test_street_yaml_knobs_change_what_is_drawn(no_building_meshes, section, check):
    cfg = config("street", **section)
    for i in range(4):
        spec, p = sample_scene(cfg, seed=3, index=i)
        assert check(spec, p), (section, p)


def check_truth(spec, t, cfg) -> float:
    """Ground-truth consistency of one view; returns the in-range share of valid pixels.

    Disparity is ``fx B / Z - doffs`` exactly where valid; THIN is set exactly on the
    pixels of thin-tagged objects; SPECULAR and TRANSPARENT exactly on those of specular
    and transparent materials; the floor's depth is the analytic ray-plane depth.
    """
    rig = spec.rig
    valid = has(t.masks, Mask.VALID)
    assert np.all(np.isfinite(t.disparity)) and np.all(np.isfinite(t.depth[valid]))
    np.testing.assert_allclose(t.disparity[valid], rig.fx * rig.baseline / t.depth[valid]
                               - rig.doffs, rtol=1e-5)
    objs = spec.objects
    inst = t.instance.astype(np.int64)
    hit = inst > 0
    thin = np.array([False] + ["thin" in o.tags for o in objs])
    cls = np.array([0] + [int(material_class(o.material)) for o in objs])
    np.testing.assert_array_equal(has(t.masks, Mask.THIN), thin[inst] & hit)
    np.testing.assert_array_equal(has(t.masks, Mask.SPECULAR),
                                  (cls[inst] == MaterialClass.SPECULAR) & hit)
    np.testing.assert_array_equal(has(t.masks, Mask.TRANSPARENT),
                                  (cls[inst] == MaterialClass.TRANSPARENT) & hit)
    names = [o.name for o in objs]
    if "floor" in names:  # level camera: the floor y = h is seen at Z = h fy / (v - cy)
        floor = inst == names.index("floor") + 1
        v = np.mgrid[0:rig.height, 0:rig.width][0] + 0.5
        h = float(np.asarray(objs[names.index("floor")].to_world)[1, 3])
        np.testing.assert_allclose(t.depth[floor], h * rig.fy / (v[floor] - rig.cy), rtol=1e-5)
    d = t.disparity[valid]
    return float(np.mean((d >= cfg.disparity.low) & (d <= cfg.disparity.high)))


@pytest.mark.parametrize("layout", LAYOUTS)
def test_rooms_of_every_kind_keep_the_depth_range_and_exact_masks(layout):
    cfg = config("indoor", layout={k: float(k == layout) for k in LAYOUTS},
                 windows=[1, 2], mirrors=[1, 2], glass=[1, 2], furniture=[3, 5])
    shares = []
    for i in range(3):
        spec, _ = sample_scene(cfg, seed=13, index=i)
        r = ground_truth(spec)
        shares += [check_truth(spec, r.truth(view), cfg) for view in (0, 1)]
    assert min(shares) >= 0.98, shares


def test_thin_specular_and_transparent_furniture_reach_the_masks():
    """Lamps (thin poles), mirrors and glass only: each class shows up in the masks (at
    the shipped field of view: fx scaled with the width)."""
    cfg = config("indoor", size=(96, 72), furniture=[4, 4], mirrors=[2, 2],
                 glass=[2, 2], windows=[0, 0], objects=[0, 0],
                 furniture_kinds={"table": 0, "chair": 0, "shelf": 0, "cabinet": 0,
                                  "sofa": 0, "lamp": 1})
    fx = cfg.rig.fx
    cfg = cfg.model_copy(update={"rig": cfg.rig.model_copy(update={"fx": Range(
        low=fx.low * 96 / 320, high=fx.high * 96 / 320)})})
    seen = Counter()
    for i in range(5):
        spec, _ = sample_scene(cfg, seed=2, index=i)
        t = ground_truth(spec).truth(0)
        assert check_truth(spec, t, cfg) >= 0.98
        for bit in (Mask.THIN, Mask.SPECULAR, Mask.TRANSPARENT):
            seen[bit] += int(has(t.masks, bit).sum())
    assert all(seen[bit] > 0 for bit in (Mask.THIN, Mask.SPECULAR, Mask.TRANSPARENT)), seen


def test_streets_keep_the_depth_range_and_exact_masks():
    cfg = config("street", balconies=1.0, signs=[3, 4], parked=[4, 6],
                 parking={"none": 0, "parallel": 1, "angled": 1})
    shares = []
    for i in range(2):
        spec, _ = sample_scene(cfg, seed=13, index=i)
        shares.append(check_truth(spec, ground_truth(spec).truth(0), cfg))
    assert min(shares) >= 0.97, shares


@pytest.mark.parametrize("family", ["indoor", "street"])
def test_a_sample_renders_at_tiny_size_with_finite_truth(family, tmp_path):
    cfg = config(family, size=(32, 24))
    spec, _ = sample_scene(cfg, seed=1, index=0)
    render_sample(spec, tmp_path / "s")
    im = read_png(tmp_path / "s" / "im0.png")
    assert im.shape == (24, 32, 3) and im.std() > 0
    d = read_pfm(tmp_path / "s" / "disp0.pfm")
    z = read_exr(tmp_path / "s" / "depth0.exr")["Z"]
    valid = has(read_png(tmp_path / "s" / "masks0.png"), Mask.VALID)
    assert valid.mean() > 0.5 and np.all(np.isfinite(d)) and np.all(np.isfinite(z[valid]))


HASH = """
import hashlib, sys
sys.path.insert(0, {repo!r})
from scenes.families import load_family_config, sample_scene
cfg = load_family_config({path!r})
cfg = cfg.model_copy(update={{"rig": cfg.rig.model_copy(update={{"width": 32, "height": 24}}),
                              "{family}": cfg.{family}.model_validate({{**cfg.{family}.model_dump(),
                                                                  **{section!r}}})}})
print(hashlib.sha256(sample_scene(cfg, 4, 1)[0].to_json().encode()).hexdigest())
"""


@pytest.mark.parametrize("family, section", [
    ("indoor", {"furniture": [4, 6], "windows": [1, 2], "mirrors": [1, 2], "glass": [1, 2]}),
    ("street", {"balconies": 1.0, "storeys": [2, 3], "signs": [2, 2]}),
])
def test_samples_do_not_depend_on_the_process_hash_seed(family, section):
    """Same seed, byte-identical scene in processes with different string hashing."""
    code = HASH.format(repo=str(REPO), path=str(CONFIGS / f"{family}.yaml"), family=family,
                       section=section)
    digests = set()
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, timeout=600, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1 and len(next(iter(digests))) == 64


@pytest.mark.parametrize("text, keys", [
    ("family: indoor\nindoor: {height: [1.5, 2.0]}\n", ("indoor.height", "indoor.camera_height")),
    ("family: indoor\nindoor: {yaw: [-1.0, 0.2]}\n", ("indoor.yaw",)),
    ("family: indoor\nindoor: {depth: [0.0, 1.0]}\n", ("indoor.depth",)),
    ("family: indoor\nindoor: {layout: {box: 0, l_shape: 0, corridor: 0, open_plan: 0}}\n",
     ("indoor.layout",)),
    ("family: indoor\nindoor: {furniture_kinds: {bed: 1}}\n",
     ("indoor.furniture_kinds.bed", "unknown key")),
    ("family: street\nstreet: {car_length: [4, 5.5], car_width: [2, 2.4]}\n",
     ("street.car_length", "street.car_width")),
    ("family: street\nstreet: {lanes: [0, 2]}\n", ("street.lanes",)),
    ("family: street\nstreet: {parking_angle_deg: [10, 60]}\n", ("street.parking_angle_deg",)),
    ("family: street\nstreet: {parking: {none: -1, parallel: 1, angled: 1}}\n",
     ("street.parking",)),
])
def test_knobs_that_cannot_be_sampled_are_one_error_naming_the_keys(tmp_path, text, keys):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_family_config(path)
    message = str(info.value)
    assert len(message.splitlines()) == 1 and message.startswith(str(path))
    assert all(k in message for k in keys), message
