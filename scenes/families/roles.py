"""Materials for the builders' part roles (scenes/builders/parts.py ROLES).

Ground and facade roles (:data:`TILE_M`) have textures drawn in *tile* units: one UV unit
is one tile of ``TILE_M[role]`` metres, and :func:`sized` sets a part's
``texture_repeat`` from its size, so a 60 m road and a 1 m kerb piece show the same
asphalt grain per metre (box-projected UVs span a mesh's largest extent,
scenes/meshes.py). Every tile texture is periodic over UV [0, 1] (lattice noise with an
integer cell count, bricks with an even row count), so repeats join without a seam.
"""

from __future__ import annotations

import numpy as np
import trimesh

from scenes import material_library as lib
from scenes.spec import MaterialSpec

#: World size (m) of one texture tile per ground and facade role.
TILE_M = {"asphalt": 4.0, "concrete": 2.0, "kerb": 2.0, "plaster": 6.0, "brick": 2.0}


def _weathered(rng: np.random.Generator, grain: dict, stain: list[float], patch: float,
               cover: float, resolution: int = 512) -> dict:
    """A mix texture: ``grain`` (a noise dict over the base colour) with patches of the
    same grain over the ``stain`` colour, the patch mask of period ``patch`` (tile
    units), covering about ``cover`` of the tile."""
    return {"type": "mix", "resolution": resolution, "a": {**grain, "seed": lib.draw_seed(rng)},
            "b": {**grain, "seed": lib.draw_seed(rng)}, "color2": stain, "scale": patch,
            "threshold": float(1.0 - cover), "softness": 0.04, "seed": lib.draw_seed(rng)}


def _asphalt(rng: np.random.Generator, wet: bool) -> MaterialSpec:
    """Road surface: aggregate grain (6 cm to 8 mm lattice noise) with darker or lighter
    repair patches and tar stains about 1 m across; ``wet`` is darker and glossy."""
    grey = float(rng.uniform(0.08, 0.16)) * (0.6 if wet else 1.0)
    stain = [grey * float(rng.uniform(0.55, 1.5))] * 3
    grain = {"type": "noise", "scale": 1 / 64, "octaves": 4, "amplitude": 0.6}
    return MaterialSpec(base_color=[grey] * 3, roughness=0.12 if wet else 0.85, specular=0.5,
                        texture=_weathered(rng, grain, stain, 0.25,
                                           float(rng.uniform(0.15, 0.4)), 1024))


def _concrete(rng: np.random.Generator, wet: bool) -> MaterialSpec:
    """Kerbs, pavements and concrete walls: 4 cm to 1 cm grain with damp stains."""
    grey = float(rng.uniform(0.35, 0.6))
    grain = {"type": "noise", "scale": 1 / 48, "octaves": 3, "amplitude": 0.45}
    return MaterialSpec(base_color=[grey] * 3, roughness=0.3 if wet else 0.85,
                        texture=_weathered(rng, grain, [grey * float(rng.uniform(0.7, 0.9))] * 3,
                                           0.25, float(rng.uniform(0.15, 0.4))))


def _plaster(rng: np.random.Generator) -> MaterialSpec:
    """Painted render in a pale colour: 7.5 cm to 1 cm roughness and faint grime patches
    about 1 m across (a 6 m tile, so that the patches do not line up with the windows)."""
    colour = [float(c) for c in rng.uniform(0.55, 0.9, 3)]
    grime = [c * float(rng.uniform(0.7, 0.9)) for c in colour]
    grain = {"type": "noise", "scale": 1 / 80, "octaves": 4, "amplitude": 0.35}
    return MaterialSpec(base_color=colour, roughness=0.9,
                        texture=_weathered(rng, grain, grime, 0.2,
                                           float(rng.uniform(0.15, 0.4)), 1024))


def _brick(rng: np.random.Generator) -> MaterialSpec:
    """Running-bond bricks 22 x 8.3 cm (9 per tile row, 24 rows), each its own tone
    (+-25 %), pale mortar, and soot or damp patches."""
    red = float(rng.uniform(0.4, 0.7))
    mortar = [float(rng.uniform(0.55, 0.75))] * 3
    bricks = {"type": "tiles", "scale": 1 / 9, "aspect": 24 / 9, "mortar": 0.1, "offset": 0.5,
              "color2": mortar, "jitter": 0.25}
    dark = [red * float(rng.uniform(0.5, 0.8)), 0.2, 0.15]
    tex = {"type": "mix", "resolution": 512, "a": {**bricks, "seed": lib.draw_seed(rng)},
           "b": {**bricks, "seed": lib.draw_seed(rng)}, "color2": dark, "scale": 0.3,
           "threshold": float(rng.uniform(0.6, 0.85)), "softness": 0.05, "seed": lib.draw_seed(rng)}
    return MaterialSpec(base_color=[red, 0.25, 0.18], roughness=0.8, texture=tex)


def sized(mat: MaterialSpec, role: str, mesh: trimesh.Trimesh) -> MaterialSpec:
    """``mat`` with ``texture_repeat`` = the mesh's largest extent / ``TILE_M[role]`` for
    the tiled roles (unchanged for the others and for untextured materials)."""
    if role not in TILE_M or mat.texture is None:
        return mat
    extent = max(float(np.ptp(np.asarray(mesh.vertices), axis=0).max()), 1e-6)
    return mat.updated(texture_repeat=extent / TILE_M[role])


def role_material(role: str, rng: np.random.Generator, wet: bool = False,
                  snow: bool = False) -> MaterialSpec:
    """A material for a builder part role; ``wet`` / ``snow`` change ground surfaces."""
    if role in ("asphalt", "concrete", "kerb") and snow:
        return lib.snow(rng)
    if role == "asphalt":
        return _asphalt(rng, wet)
    if role in ("concrete", "kerb"):
        return _concrete(rng, wet)
    if role == "plaster":
        return _plaster(rng)
    if role == "brick":
        return _brick(rng)
    if role in ("wood", "bark"):
        return MaterialSpec(base_color=[0.45, 0.3, 0.18], roughness=0.8,
                            texture={"type": "wood", "scale": 0.03,
                                     "seed": int(rng.integers(1e6))})
    if role == "leaf":
        return MaterialSpec(base_color=[0.15, float(rng.uniform(0.3, 0.5)), 0.1], roughness=0.7,
                            texture={"type": "noise", "scale": 0.05,
                                     "seed": int(rng.integers(1e6)), "amplitude": 0.6})
    table = {"wire": lambda: MaterialSpec(base_color=[0.08] * 3, roughness=0.4, metallic=1.0),
             "metal": lambda: lib.brushed_metal(rng), "paint": lambda: lib.car_paint(rng),
             "glass": lib.glass_pane, "plastic": lambda: lib.glossy_plastic(rng),
             "rubber": lambda: MaterialSpec(base_color=[0.03] * 3, roughness=0.9),
             "frame": lambda: MaterialSpec(base_color=[0.85] * 3, roughness=0.3),
             "fabric": lambda: lib.matte_plastic(rng, True), "mirror": lib.mirror}
    return table[role]()
