"""The adaptive EDGE test equals its exhaustive reference (missed 0) on scenes built to
break it (scenes/edge_cases.py), on family samples at their shipped resolution, and the
reference does not see through the cracks of closed meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from render.pipeline import ground_truth
from render.truth.caster import Hits
from render.truth.edges import (
    _rays,
    compare_with_reference,
    exhaustive_edge_mask,
    subpixel_offsets,
)
from scenes.edge_cases import EDGE_CASES
from scenes.families import load_family_config, sample_scene
from scenes.spec import SceneSpec

REPO = Path(__file__).resolve().parents[1]
#: Reference EDGE pixels that the pixel-centre rules alone miss, at least (both views):
#: the scenes that need the outlines are adversarial to the centre rules.
NEEDS_OUTLINES = {"folded_step": 100, "thin_area_light": 40, "sky_wire": 150,
                  "wire_before_oblique_wall": 40, "fence": 500, "slit_sheet": 100, "specks": 4}


@pytest.mark.parametrize("name", list(EDGE_CASES))
def test_adaptive_edge_misses_nothing_on_scenes_built_to_break_it(name):
    g = ground_truth(SceneSpec.from_dict(EDGE_CASES[name]()))
    rows = [compare_with_reference(g.caster, g.rig.nominal(), v, g.risky) for v in (0, 1)]
    for view, r in enumerate(rows):
        assert r["missed"] == 0 and r["differ"] == 0, (name, view, r)
        assert r["edge"] >= 50, (name, view, r)  # the feature is there and seen
        assert r["candidates"] < r["pixels"] / 3, (name, view, r)  # still adaptive
    assert sum(r["centre_missed"] for r in rows) >= NEEDS_OUTLINES.get(name, 0), rows


@pytest.mark.slow
@pytest.mark.parametrize(("family", "index"), [("flying", 6), ("street", 0), ("indoor", 1)])
def test_adaptive_edge_misses_nothing_on_family_samples_at_their_own_size(family, index):
    """Seed 0 at the config's own resolution (320 x 240): flying sample 6 is the one
    where the old steepness rule missed 2 pixels."""
    cfg = load_family_config(REPO / "configs" / "families" / f"{family}.yaml")
    g = ground_truth(sample_scene(cfg, 0, index)[0])
    assert (g.rig.width, g.rig.height) == (cfg.rig.width, cfg.rig.height)
    for view in (0, 1):
        r = compare_with_reference(g.caster, g.rig.nominal(), view, g.risky)
        assert r["missed"] == 0 and r["differ"] == 0 and r["edge"] > 0, (view, r)


class CrackedCaster:
    """A caster whose rays along ``directions`` (K, 3) slip through the front of a
    closed box and report its back face (as a float32 ray through the crack between
    two triangles does); every other ray, nudged ones included, is traced truly."""

    def __init__(self, real, directions):
        self.real, self.directions = real, np.asarray(directions)

    def _slipped(self, directions):
        diff = np.abs(np.asarray(directions)[:, None, :] - self.directions[None])
        return np.all(diff < 1e-15, axis=2).any(axis=1)

    def cast(self, origins, directions) -> Hits:
        hits = self.real.cast(origins, directions)
        bad = self._slipped(directions)
        if bad.any():  # the back face: 0.5 m further, its normal along the ray
            t, index, normal = hits.t.copy(), hits.index.copy(), hits.normal.copy()
            t[bad] += 0.5
            normal[bad] = directions[bad]
            hits = Hits(t, index, normal)
        return hits

    def distances(self, origins, directions):
        return self.cast(origins, directions).t


def _box_truth():
    """A cube from 2 m to 2.5 m deep filling the middle of an 80 x 60 view."""
    scene = {"rig": {"width": 80, "height": 60, "fx": 80.0, "fy": 80.0, "cx": 40.0,
                     "cy": 30.0, "baseline": 0.3},
             "objects": [{"name": "box", "shape": {"type": "cube"},
                          "to_world": [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 0.25, 2.25],
                                       [0, 0, 0, 1]]}],
             "lights": [{"type": "constant"}]}
    g = ground_truth(SceneSpec.from_dict(scene))
    return g, g.rig.nominal()


def _sub_rays(rig, pixel, which):
    du, dv = subpixel_offsets()[list(which)].T
    return _rays(rig, 0, pixel[0] + du, pixel[1] + dv)[1]


def test_the_reference_casts_again_sub_rays_through_a_crack_of_a_closed_box():
    """Two neighbouring sub-rays of pixel (40, 30) report the cube's back face (front
    12 px of disparity, back 9.6 px). The closed-surface test casts them again a hair
    away, they land on the front, and the reference equals the true one; without the
    closed-surface flags the crack makes that pixel EDGE (the two see each other, so
    neither is an isolated sub-ray)."""
    g, rig = _box_truth()
    assert g.risky.closed.tolist() == [0, 1]
    cracked = CrackedCaster(g.caster, _sub_rays(rig, (40, 30), (5, 6)))
    true = exhaustive_edge_mask(g.caster, rig, 0, g.risky.closed)
    assert not true.reshape(60, 80)[30, 40]
    np.testing.assert_array_equal(exhaustive_edge_mask(cracked, rig, 0, g.risky.closed), true)
    seen = exhaustive_edge_mask(cracked, rig, 0, None).reshape(60, 80)
    assert seen[30, 40] and seen.sum() == true.sum() + 1


def test_an_isolated_sub_ray_through_a_crack_is_cast_again_without_closed_flags():
    """One sub-ray of pixel (40, 30) slips (as through an open mesh's crack): it sees
    far less than all its neighbours in the pixel, is cast again and lands; the
    reference without any closed-surface flag is the true one."""
    g, rig = _box_truth()
    cracked = CrackedCaster(g.caster, _sub_rays(rig, (40, 30), (5,)))
    np.testing.assert_array_equal(exhaustive_edge_mask(cracked, rig, 0, None),
                                  exhaustive_edge_mask(g.caster, rig, 0, None))


def test_a_real_gap_narrower_than_the_sub_rays_spacing_is_not_taken_for_a_crack():
    """A slot 0.1 px wide through one mesh sheet (columns of single sub-rays see the
    wall through it, each far below its neighbours): cast again 1e-3 px away they
    still see the wall, so the slot's pixels stay EDGE, in the adaptive test too."""
    z = 2.0
    a, b = (80.6 - 80) * z / 100, (80.7 - 80) * z / 100
    sheet = {"type": "mesh", "vertices": [[-1.5, -1, z], [a, -1, z], [a, 1, z], [-1.5, 1, z],
                                          [b, -1, z], [1.5, -1, z], [1.5, 1, z], [b, 1, z]],
             "faces": [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]}
    data = {"rig": {"width": 160, "height": 120, "fx": 100.0, "fy": 100.0, "cx": 80.0,
                    "cy": 60.0, "baseline": 0.1},
            "objects": [{"name": "wall", "shape": {"type": "rectangle"},
                         "to_world": [[8, 0, 0, 0], [0, 8, 0, 0], [0, 0, 1, 8], [0, 0, 0, 1]]},
                        {"name": "sheet", "shape": sheet}],
            "lights": [{"type": "constant"}]}
    g = ground_truth(SceneSpec.from_dict(data))
    rig = g.rig.nominal()
    ref = exhaustive_edge_mask(g.caster, rig, 0, g.risky.closed).reshape(120, 160)
    assert ref[20:100, 80].all()  # the sub-rays at u = 80.625 see the wall (d 1.25 vs 5)
    r = compare_with_reference(g.caster, rig, 0, g.risky)
    assert r["missed"] == 0 and r["differ"] == 0
