"""Named material presets for the families and stress suites (each a MaterialSpec).

Every preset takes an explicit ``rng`` for its colour/texture variation, so a family
sampler stays a pure function of its seed. Mask classes follow scenes/materials.py:
mirrors, polished metal and car paint are SPECULAR, glass is TRANSPARENT, untextured
presets are TEXTURELESS.
"""

from __future__ import annotations

import numpy as np

from scenes.spec import MaterialSpec
from scenes.texture_spec import PROCEDURAL_TYPES


def _colour(rng: np.random.Generator, lo: float = 0.1, hi: float = 0.9) -> list[float]:
    return [float(x) for x in rng.uniform(lo, hi, 3)]


def draw_seed(rng: np.random.Generator) -> int:
    """A texture seed drawn from ``rng`` (a non-negative 31-bit integer)."""
    return int(rng.integers(0, 2**31 - 1))


#: Share of random textures that are a mixture of two, and share given a colour jitter.
MIX_SHARE, HSV_SHARE = 0.2, 0.4


def random_hsv(rng: np.random.Generator) -> dict:
    """A random colour-space jitter (``hsv`` of a texture): hue turned by up to 40 degrees
    with a smooth variation of up to 60, saturation x0.5-1.6, value x0.8-1.2."""
    return {"hue": float(rng.uniform(-40, 40)), "hue_variation": float(rng.uniform(0, 60)),
            "saturation": float(rng.uniform(0.5, 1.6)), "value": float(rng.uniform(0.8, 1.2)),
            "scale": float(rng.uniform(0.1, 0.5)), "seed": draw_seed(rng)}


def _procedural(kind: str, rng: np.random.Generator) -> dict:
    """A random texture dict of one procedural ``kind`` (PROCEDURAL_TYPES); only that
    kind's parameters are drawn."""
    scale = float(rng.uniform(0.02, 0.15))
    draws = {
        "noise": lambda: {"scale": scale, "seed": draw_seed(rng),
                          "octaves": int(rng.integers(2, 6)),
                          "amplitude": float(rng.uniform(0.4, 0.9))},
        "checker": lambda: {"scale": scale, "color2": _colour(rng, 0.0, 1.0)},
        "stripes": lambda: {"scale": scale, "angle": float(rng.uniform(0, 180)),
                            "color2": _colour(rng, 0.0, 1.0)},
        "wood": lambda: {"scale": scale / 2, "seed": draw_seed(rng)},
        "marble": lambda: {"scale": scale, "seed": draw_seed(rng)},
        "tiles": lambda: {"scale": scale, "aspect": float(rng.choice([1.0, 2.0])),
                          "offset": float(rng.choice([0.0, 0.5])),
                          "color2": _colour(rng, 0.0, 1.0)},
        "dead_leaves": lambda: {"seed": draw_seed(rng),
                                "max_radius": float(rng.uniform(0.05, 0.25)),
                                "jitter": float(rng.uniform(0.4, 0.9))},
        "color_noise": lambda: {"scale": scale * 2, "seed": draw_seed(rng),
                                "octaves": int(rng.integers(3, 7)),
                                "amplitude": float(rng.uniform(0.4, 0.9))},
        "voronoi": lambda: {"scale": scale, "seed": draw_seed(rng),
                            "jitter": float(rng.uniform(0.3, 0.9)),
                            "edge": float(rng.uniform(0.0, 0.01)),
                            "color2": _colour(rng, 0.0, 1.0)},
        "warped": lambda: {"pattern": str(rng.choice(["stripes", "grid"])), "scale": scale,
                           "angle": float(rng.uniform(0, 180)),
                           "warp": float(rng.uniform(0.01, 0.1)), "seed": draw_seed(rng),
                           "color2": _colour(rng, 0.0, 1.0)},
        "text": lambda: {"size": scale / 3, "line_spacing": float(rng.uniform(1.2, 2.0)),
                         "columns": int(rng.integers(1, 4)), "seed": draw_seed(rng),
                         "color2": _colour(rng, 0.0, 0.4)},
        "halftone": lambda: {"scale": scale / 3, "angle": float(rng.uniform(0, 90)),
                             "tone_scale": float(rng.uniform(0.1, 0.5)), "seed": draw_seed(rng),
                             "color2": _colour(rng, 0.0, 0.5)},
    }
    return {"type": kind, **draws[kind]()}


def random_texture(rng: np.random.Generator, kind: str | None = None) -> dict:
    """A random texture dict, each with its own seeds and parameters.

    With ``kind`` (one of PROCEDURAL_TYPES): that kind, no jitter. Without: a procedural
    kind drawn uniformly, or (:data:`MIX_SHARE`) a ``mix`` of two of them over two base
    colours, then (:data:`HSV_SHARE`) a random ``hsv`` colour-space jitter.
    """
    if kind is not None:
        return _procedural(kind, rng)
    if rng.random() < MIX_SHARE:
        a, b = (_procedural(str(k), rng) for k in rng.choice(list(PROCEDURAL_TYPES), 2))
        tex = {"type": "mix", "a": a, "b": b, "color2": _colour(rng),
               "scale": float(rng.uniform(0.1, 0.5)), "threshold": float(rng.uniform(0.3, 0.7)),
               "softness": float(rng.uniform(0.0, 0.1)), "seed": draw_seed(rng)}
    else:
        tex = _procedural(str(rng.choice(list(PROCEDURAL_TYPES))), rng)
    if rng.random() < HSV_SHARE:
        tex["hsv"] = random_hsv(rng)
    return tex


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
                        texture={"type": "noise", "scale": 0.02, "seed": draw_seed(rng),
                                 "octaves": 5, "amplitude": 0.7})


def puddle(rng=None, textured=False):
    """Standing water: a near-mirror dark dielectric."""
    return MaterialSpec(base_color=[0.02, 0.02, 0.025], roughness=0.01, specular=0.5)


def textureless(rng, textured=False):
    """A uniform matte colour (TEXTURELESS)."""
    return MaterialSpec(base_color=[float(rng.uniform(0.3, 0.9))] * 3, roughness=0.9)


def snow(rng=None, textured=True):
    """Snow cover; with ``rng`` its noise has a seed of its own (else seed 7)."""
    return MaterialSpec(base_color=[0.9, 0.92, 0.95], roughness=0.7,
                        texture={"type": "noise", "scale": 0.03, "amplitude": 0.15,
                                 "seed": 7 if rng is None else draw_seed(rng)})

