"""Named material presets for the families and stress suites (each a MaterialSpec).

Every preset takes an explicit ``rng`` for its colour/texture variation, so a family
sampler stays a pure function of its seed. Mask classes follow scenes/materials.py:
mirrors, polished metal and car paint are SPECULAR, glass is TRANSPARENT, untextured
presets are TEXTURELESS.
"""

from __future__ import annotations

import numpy as np

from scenes.spec import TEXTURE_TYPES, MaterialSpec


def _colour(rng: np.random.Generator, lo: float = 0.1, hi: float = 0.9) -> list[float]:
    return [float(x) for x in rng.uniform(lo, hi, 3)]


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1))


def random_texture(rng: np.random.Generator, kind: str | None = None) -> dict:
    """A random procedural texture dict (noise, checker, stripes, wood, marble, tiles,
    dead_leaves, color_noise, voronoi, warped), each with its own seed where seeded."""
    kind = kind or str(rng.choice(list(TEXTURE_TYPES)))
    scale = float(rng.uniform(0.02, 0.15))
    color2 = _colour(rng, 0.0, 1.0)
    return {
        "noise": {"type": "noise", "scale": scale, "seed": _seed(rng),
                  "octaves": int(rng.integers(2, 6)), "amplitude": float(rng.uniform(0.4, 0.9))},
        "checker": {"type": "checker", "scale": scale, "color2": color2},
        "stripes": {"type": "stripes", "scale": scale, "angle": float(rng.uniform(0, 180)),
                    "color2": color2},
        "wood": {"type": "wood", "scale": scale / 2, "seed": _seed(rng)},
        "marble": {"type": "marble", "scale": scale, "seed": _seed(rng)},
        "tiles": {"type": "tiles", "scale": scale, "aspect": float(rng.choice([1.0, 2.0])),
                  "offset": float(rng.choice([0.0, 0.5])), "color2": color2},
        "dead_leaves": {"type": "dead_leaves", "seed": _seed(rng),
                        "max_radius": float(rng.uniform(0.05, 0.25)),
                        "jitter": float(rng.uniform(0.4, 0.9))},
        "color_noise": {"type": "color_noise", "scale": scale * 2, "seed": _seed(rng),
                        "octaves": int(rng.integers(3, 7)),
                        "amplitude": float(rng.uniform(0.4, 0.9))},
        "voronoi": {"type": "voronoi", "scale": scale, "seed": _seed(rng),
                    "jitter": float(rng.uniform(0.3, 0.9)),
                    "edge": float(rng.uniform(0.0, 0.01)), "color2": color2},
        "warped": {"type": "warped", "pattern": str(rng.choice(["stripes", "grid"])),
                   "scale": scale, "angle": float(rng.uniform(0, 180)),
                   "warp": float(rng.uniform(0.01, 0.1)), "seed": _seed(rng), "color2": color2},
    }[kind]


def matte_plastic(rng, textured=True):
    return MaterialSpec(base_color=_colour(rng), roughness=float(rng.uniform(0.6, 1.0)),
                        texture=random_texture(rng) if textured else None)


def glossy_plastic(rng, textured=True):
    return MaterialSpec(base_color=_colour(rng), roughness=float(rng.uniform(0.15, 0.35)),
                        specular=0.6, texture=random_texture(rng) if textured else None)


def brushed_metal(rng, textured=False):
    return MaterialSpec(base_color=_colour(rng, 0.5, 0.95), metallic=1.0,
                        roughness=float(rng.uniform(0.25, 0.45)),
                        texture=random_texture(rng, "stripes") if textured else None)


def polished_metal(rng, textured=False):
    return MaterialSpec(base_color=_colour(rng, 0.6, 0.95), metallic=1.0,
                        roughness=float(rng.uniform(0.02, 0.08)))


def mirror(rng=None, textured=False):
    return MaterialSpec(base_color=[0.95, 0.95, 0.95], metallic=1.0, roughness=0.0)


def car_paint(rng, textured=False):
    return MaterialSpec(base_color=_colour(rng, 0.05, 0.8), roughness=0.05, specular=0.8)


def glass(rng=None, textured=False):
    """Solid dielectric (refracts)."""
    return MaterialSpec(base_color=[1.0, 1.0, 1.0], transmission=1.0, roughness=0.0, ior=1.5)


def glass_pane(rng=None, textured=False):
    """Thin window pane (reflects and transmits without deflection)."""
    return MaterialSpec(base_color=[1.0, 1.0, 1.0], transmission=1.0, roughness=0.0, ior=1.5,
                        thin=True)


def asphalt(rng, wet=False, textured=True):
    """Road surface; ``wet`` lowers roughness and darkens it (still textured)."""
    grey = float(rng.uniform(0.08, 0.16)) * (0.6 if wet else 1.0)
    return MaterialSpec(base_color=[grey] * 3, roughness=0.12 if wet else 0.85, specular=0.5,
                        texture={"type": "noise", "scale": 0.02, "seed": _seed(rng),
                                 "octaves": 5, "amplitude": 0.7})


def puddle(rng=None, textured=False):
    """Standing water: a near-mirror dark dielectric."""
    return MaterialSpec(base_color=[0.02, 0.02, 0.025], roughness=0.01, specular=0.5)


def textureless(rng, textured=False):
    """A uniform matte colour (TEXTURELESS)."""
    return MaterialSpec(base_color=[float(rng.uniform(0.3, 0.9))] * 3, roughness=0.9)


def snow(rng=None, textured=True):
    return MaterialSpec(base_color=[0.9, 0.92, 0.95], roughness=0.7,
                        texture={"type": "noise", "scale": 0.03, "seed": 7, "amplitude": 0.15})

