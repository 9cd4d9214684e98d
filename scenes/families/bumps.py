"""Bump maps (a family config's ``bump``) on a sampled scene's textured surfaces.

:func:`draw_bumps` runs after the family's sampler and its texture pool, on a generator
of its own (``sample_scene`` seeds it with ``[seed, index, BUMP_STREAM]``), so bump maps
change the shading of a sample and nothing else: geometry, textures, lights, the sensor
and the ground truth are the same with or without them.

A bump's ``MaterialSpec.bump`` is in metres; the draw sets it from a strength in texels
(:class:`scenes.families.config.BumpDraw`): metres = strength x the world size of one
texel of the surface's texture bitmap (:func:`texel_size`), so that small objects with
fine photographs and 40 m roads get the same slopes.
"""

from __future__ import annotations

import math

import numpy as np

from scenes.families.config import BumpDraw
from scenes.spec import ObjectSpec

#: Third seed word of the bump maps' generator (the texture pool's is 1).
BUMP_STREAM = 2
#: ``MaterialSpec.bump``'s upper bound (m).
MAX_RELIEF = 1.0


def takes_bump(obj: ObjectSpec) -> bool:
    """Whether an object's surface may get a bump map: textured, not a thin pane, not a
    particle (raindrops and flakes have no relief worth drawing)."""
    m = obj.material
    return m.texture is not None and not m.thin and "particle" not in obj.tags


def uv_length(obj: ObjectSpec) -> float:
    """Metres one UV unit spans on ``obj``, roughly (the largest axis scale of its
    ``to_world`` times the unit's length in the shape's own frame): a mesh's
    box-projected UV unit is its largest extent, a sphere's or cylinder's u goes once
    round (2 pi radii), the other primitives' UV [0, 1] spans their [-1, 1] frame."""
    scale = float(np.linalg.norm(np.asarray(obj.to_world)[:3, :3], axis=0).max())
    shape = obj.shape
    if shape.type == "mesh":
        if shape.vertices is None:
            return scale  # a mesh file: its extent is not read here
        v = np.asarray(shape.vertices)
        return scale * float((v.max(axis=0) - v.min(axis=0)).max())
    return scale * (2.0 * math.pi if shape.type in ("sphere", "cylinder") else 2.0)


def texel_size(obj: ObjectSpec) -> float:
    """World size (m) of one texel of ``obj``'s texture bitmap (``resolution`` texels
    per UV unit, ``texture_repeat`` copies of it), the mean of u and v."""
    m = obj.material
    repeat = sum(m.repeat_uv) / 2.0
    return uv_length(obj) / (m.texture.resolution * repeat)


def draw_bumps(objects: list[ObjectSpec], draw: BumpDraw, rng: np.random.Generator) -> int:
    """Give each surface that :func:`takes_bump`, with probability ``draw.probability``,
    a bump map of a log-uniform strength in ``draw.strength`` (texels per unit of
    luminance). Replaces those objects of ``objects`` (the list is edited in place);
    returns how many got one."""
    low, high = np.log(draw.strength.low), np.log(draw.strength.high)
    count = 0
    for k, obj in enumerate(objects):
        if not takes_bump(obj) or rng.random() >= draw.probability:
            continue
        strength = float(np.exp(rng.uniform(low, high)))
        relief = min(strength * texel_size(obj), MAX_RELIEF)
        objects[k] = obj.updated(material=obj.material.updated(bump=relief))
        count += 1
    return count
