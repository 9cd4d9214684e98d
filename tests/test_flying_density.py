"""``flying`` density and range (FlyingThings-like defaults): the new shape kinds are
closed and thin-tagged where thin, and sampled scenes hold 12-30 objects spread over the
depth range, covering most of the image (ground truth only, 64x48)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from render.pipeline import ground_truth
from scenes.builders import FLYING_KINDS, flying_shape
from scenes.builders.flying import THIN_KINDS
from scenes.families import load_family_config, sample_scene
from scenes.families.common import target_depths

NEW_KINDS = ("superquadric", "blob", "spline_extrusion", "lathe", "cut", *THIN_KINDS)


@pytest.mark.parametrize("kind", NEW_KINDS)
def test_new_shape_kinds_are_closed_and_thin_tagged(kind):
    assert kind in FLYING_KINDS
    for seed in range(4):
        part = flying_shape(rng=np.random.default_rng(seed), kind=kind)[0]
        m = part.mesh
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0, (kind, seed)
        assert np.all(m.area_faces > 0) and len(m.faces) <= 8192
        assert ("thin" in part.tags) == (kind in THIN_KINDS)
        if kind in THIN_KINDS:  # a wall a few percent of the size
            assert m.volume < 0.05 * m.extents.max() ** 3


def test_cut_shapes_are_really_cut():
    """manifold3d booleans work here: most cut shapes lose volume against their box."""
    cut = [flying_shape(rng=np.random.default_rng(s), kind="cut", strain=0.0)[0].mesh
           for s in range(6)]
    assert sum(m.euler_number < 2 or m.volume < 0.95 * m.convex_hull.volume for m in cut) >= 3


def small_flying():
    cfg = load_family_config(REPO / "configs" / "families" / "flying.yaml")
    rig = cfg.rig.model_copy(update={"width": 64, "height": 48})
    weather = cfg.weather.model_copy(update=dict.fromkeys(
        ("fog", "rain", "snow", "night", "droplets"), 0.0))
    return cfg.model_copy(update={"rig": rig, "weather": weather, "spp": 1})


def test_defaults_are_flyingthings_like():
    cfg = small_flying()
    assert (cfg.flying.objects.low, cfg.flying.objects.high) == (12, 30)
    assert cfg.disparity.high >= 96 and cfg.flying.depth == "log"
    rel = []  # object depth as a fraction of [log near, log far]
    for index in range(4):
        spec, params = sample_scene(cfg, seed=5, index=index)
        shapes = [o for o in spec.objects if o.name != "backdrop"]
        assert 12 <= params["objects"] == len(shapes) <= 30
        depths = target_depths(cfg, spec.rig)
        for o in shapes:
            z = float(np.asarray(o.to_world)[2, 3])
            if not o.name.startswith("rod"):  # a rod's origin is its end, not its centre
                assert depths.near < z < depths.far
            rel.append(np.log(z / depths.near) / np.log(depths.far / depths.near))
    rel = np.asarray(rel)
    # log-uniform depths: every third of the log range is used
    assert all(np.mean((rel >= a) & (rel < a + 1 / 3)) > 0.12 for a in (0.0, 1 / 3, 2 / 3))


def test_objects_cover_most_of_the_image():
    cfg = small_flying()
    coverage, wide = [], []
    for index in range(3):
        spec, _ = sample_scene(cfg, seed=11, index=index)
        t = ground_truth(spec).truth(0)
        names = [o.name for o in spec.objects]
        objects = np.asarray([n.startswith(("shape", "rod")) for n in names])
        inst = t.instance.astype(np.int64)
        coverage.append(np.mean((inst > 0) & objects[np.maximum(inst - 1, 0)]))
        wide.append(np.percentile(t.disparity[np.isfinite(t.disparity)], 95))
    assert np.median(coverage) >= 0.4, coverage
    # disparities are in pixels of the configured range: p95 >= 0.12 of the shipped width
    assert np.median(wide) >= 0.12 * 320, wide
