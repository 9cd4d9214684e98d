"""Surface detail on a sampled scene's textured surfaces: fine grain on procedural
textures (a family config's ``grain``) and bump maps (its ``bump``).

:func:`draw_grain` and :func:`draw_bumps` run after the family's sampler and its texture
pool, each on a generator of its own (``sample_scene`` seeds them with ``[seed, index,
GRAIN_STREAM]`` and ``[seed, index, BUMP_STREAM]``), so they change the textures and
shading of a sample and nothing else: geometry, lights, the sensor and the ground truth
are the same with or without them, and either draws the same with or without the other.

A bump's ``MaterialSpec.bump`` is in metres; the draw sets it from a strength in texels
(:class:`scenes.families.config.BumpDraw`): metres = strength x the world size of one
texel of the surface's texture bitmap (:func:`texel_size`), so that small objects with
fine photographs and 40 m roads get the same slopes. Grain comes first, so a bump map
shows the grain's relief too.
"""

from __future__ import annotations

import math

import numpy as np

from scenes.families.common import log_uniform
from scenes.families.config import BumpDraw, GrainDraw
from scenes.material_library import draw_seed
from scenes.spec import MAX_BUMP, ObjectSpec

#: Third seed words of the bump maps' and the grain's generators (the texture pool's is 1).
BUMP_STREAM, GRAIN_STREAM = 2, 3


def takes_bump(obj: ObjectSpec) -> bool:
    """Whether an object's surface may get a bump map: textured, not a thin pane (which
    shows no texture), not a particle (raindrops, flakes) and not a thin structure
    (wires, rods: a few pixels wide, no relief worth drawing)."""
    m = obj.material
    return (m.texture is not None and not (m.thin and m.transmission > 0.0)
            and not obj.is_particle and not obj.is_thin)


def takes_grain(obj: ObjectSpec) -> bool:
    """Whether an object's texture may get grain: procedural (a photograph has its own
    detail), on a surface that :func:`takes_bump`."""
    return takes_bump(obj) and obj.material.texture.type != "image"


def draw_grain(objects: list[ObjectSpec], draw: GrainDraw, rng: np.random.Generator) -> int:
    """Give each texture that :func:`takes_grain`, with probability ``draw.probability``,
    grain of an amplitude and a coarsest period drawn log-uniformly in ``draw``'s ranges
    (:class:`scenes.texture_spec.Grain`, default persistence). Replaces those objects of
    ``objects`` (the list is edited in place); returns how many got grain."""
    count = 0
    for k, obj in enumerate(objects):
        if not takes_grain(obj) or rng.random() >= draw.probability:
            continue
        grain = {"amplitude": log_uniform(draw.amplitude, rng),
                 "period": log_uniform(draw.period, rng), "seed": draw_seed(rng)}
        texture = obj.material.texture.updated(grain=grain)
        objects[k] = obj.updated(material=obj.material.updated(texture=texture))
        count += 1
    return count


def uv_lengths(obj: ObjectSpec) -> tuple[float, float]:
    """Metres one unit of u and of v span on ``obj``, area-weighted means where they
    vary, from the lengths ``|c0|, |c1|, |c2|`` of its ``to_world``'s axes and Mitsuba's
    parameterisations (Cycles uses the same UVs): a rectangle's UV [0, 1] spans its
    [-1, 1] frame (2 |c0|, 2 |c1|), a cube's each face likewise (2 x their mean); a
    sphere's u goes round (pi^2 / 2 r over the surface), its v from pole to pole (pi r);
    a cylinder's u goes round (2 pi r), its v along its unit axis (|c2|); a disk's u is
    the radius (|c0|), its v goes round (4 pi / 3 r over the surface); a mesh's
    box-projected UV unit is its largest extent. r is the mean of |c0| and |c1|."""
    axes = np.linalg.norm(np.asarray(obj.to_world)[:3, :3], axis=0)
    r = float(axes[:2].mean())
    kind = obj.shape.type
    if kind == "rectangle":
        return 2.0 * float(axes[0]), 2.0 * float(axes[1])
    if kind == "sphere":
        return math.pi**2 / 2.0 * r, math.pi * r
    if kind == "cylinder":
        return 2.0 * math.pi * r, float(axes[2])
    if kind == "disk":
        return float(axes[0]), 4.0 * math.pi / 3.0 * r
    if kind == "cube":
        return (2.0 * float(axes.mean()),) * 2
    v = obj.shape.vertices
    extent = 1.0 if v is None else float((np.max(v, axis=0) - np.min(v, axis=0)).max())
    return (extent * float(axes.mean()),) * 2  # a mesh file: its extent is not read here


def texel_size(obj: ObjectSpec) -> float:
    """World size (m) of one texel of ``obj``'s texture bitmap (``resolution`` texels
    per UV unit, ``texture_repeat`` copies of it per unit), the mean over u and v."""
    m = obj.material
    (lu, lv), (ru, rv) = uv_lengths(obj), m.repeat_uv
    return (lu / ru + lv / rv) / (2.0 * m.texture.resolution)


def draw_bumps(objects: list[ObjectSpec], draw: BumpDraw, rng: np.random.Generator) -> int:
    """Give each surface that :func:`takes_bump`, with probability ``draw.probability``,
    a bump map of a log-uniform strength in ``draw.strength`` (texels per unit of
    luminance). Replaces those objects of ``objects`` (the list is edited in place);
    returns how many got one."""
    count = 0
    for k, obj in enumerate(objects):
        if not takes_bump(obj) or rng.random() >= draw.probability:
            continue
        strength = log_uniform(draw.strength, rng)
        relief = min(strength * texel_size(obj), MAX_BUMP)
        objects[k] = obj.updated(material=obj.material.updated(bump=relief))
        count += 1
    return count
