"""``flying``: FlyingThings3D-like random objects in front of a textured backdrop.

Disparity targeting: the backdrop stands at the far depth of the requested range and
every object's bounding sphere lies between the near and far depths. Objects (12-30 by
default) are drawn at log-uniform depths over the range, with log-uniform sizes relative
to the view width at their depth; their centres may lie outside the frame
(``flying.outside``), so many are cut by the image border.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from scenes.builders import Z_UP_TO_WORLD, flying_shape
from scenes.families.common import (
    apply_weather,
    environment_light,
    family_scene,
    integer,
    log_uniform,
    material,
    part_object,
    sample_rig,
    target_depths,
    uniform,
)
from scenes.families.config import (
    FAR_FRACTION,
    Count,
    Family,
    FamilyConfigBase,
    PositiveRange,
    Prob,
    Range,
    depth_span,
)
from scenes.material_library import matte_plastic
from scenes.placement import DepthRange, frustum_point, half_extent_at, pose, random_rotation
from scenes.spec import ObjectSpec, RigSpec, SceneSpec, ShapeSpec
from scenes.strict import Strict
from scenes.tags import THIN

#: Smallest flying object (m): its thin rods are 2 % of that thick.
MIN_OBJECT_SIZE = 0.002


class FlyingParams(Strict):
    """``flying`` draws (FlyingThings3D-like; docs/scenes.md).

    ``objects``: count per scene (default 12-30). ``size``: each object's extent as a
    fraction of the view width at its own depth, drawn log-uniform (default 0.06-1.0, so
    projected sizes spread from small to most of the frame; capped at 45 % of the depth
    span). ``depth``: object depths log-uniform over the depth interval of ``disparity``
    (``log``) or uniform in disparity (``disparity``). ``outside``: object centres may lie
    this fraction of the width / height beyond each image edge. ``thin_fraction``: share
    of thin rods (the other shapes include thin shells and perforated plates).
    """

    objects: Count = Field(default_factory=lambda: Range(low=12, high=30))
    size: PositiveRange = Field(default_factory=lambda: Range(low=0.06, high=1.0))
    depth: Literal["log", "disparity"] = "log"
    outside: float = Field(default=0.15, ge=0.0, le=1.0)
    thin_fraction: Prob = 0.1


class FlyingConfig(FamilyConfigBase):
    """A ``family: flying`` config: the common blocks and ``flying``. Its depth interval
    only needs to be non-empty (:attr:`min_depth_span` 0); its objects are bounded by
    :data:`MIN_OBJECT_SIZE` instead (:func:`smallest_flying_object`)."""

    min_depth_span = 0.0

    family: Literal["flying"]
    flying: FlyingParams = Field(default_factory=FlyingParams)

    @model_validator(mode="after")
    def _objects_big_enough(self) -> FlyingConfig:
        if (size := smallest_flying_object(self)) < MIN_OBJECT_SIZE:
            raise ValueError(
                f"flying objects can be {size:.3g} m across, below {MIN_OBJECT_SIZE} m: raise "
                f"flying.size.low, rig.width, rig.baseline, rig.fx or disparity.high, or "
                f"lower disparity.low or rig.doffs")
        return self


def smallest_flying_object(cfg: FlyingConfig) -> float:
    """Least object size (m) :func:`sample` can draw: ``flying.size`` times the view width
    at the object's depth, least at the near depth, ``width / fx * near = width * B /
    (d_max + doffs)``, capped at 45 % of the depth span; smallest at the low ``fx``, ``B``."""
    _, _, near, far = depth_span(cfg)
    view = cfg.rig.width * cfg.rig.baseline.low / (cfg.disparity.high + cfg.rig.doffs)
    return min(cfg.flying.size.low * view, 0.45 * (far / FAR_FRACTION - near))


def object_depth(cfg: FlyingConfig, rig: RigSpec, depths: DepthRange,
                 rng: np.random.Generator) -> float:
    """Camera-z of an object: log-uniform over ``depths`` (``flying.depth: log``) or at a
    disparity uniform over ``cfg.disparity`` (``flying.depth: disparity``)."""
    if cfg.flying.depth == "disparity":
        return rig.fx * rig.baseline / (uniform(cfg.disparity, rng) + rig.doffs)
    return log_uniform(Range(low=depths.near, high=depths.far), rng)


def sample(cfg: FlyingConfig, rng: np.random.Generator) -> tuple[SceneSpec, dict]:
    """One scene and its manifest parameters."""
    rig = sample_rig(cfg, rng)
    depths = target_depths(cfg, rig)
    far = depths.far * FAR_FRACTION  # >= near (config validation)
    x0, x1, y0, y1 = half_extent_at(rig, far)
    objects = [ObjectSpec(name="backdrop", shape=ShapeSpec(type="rectangle"),
                          to_world=pose(None, ((x1 - x0) * 0.6, (y1 - y0) * 0.6, 1.0),
                                        ((x0 + x1) / 2, (y0 + y1) / 2, far)),
                          material=matte_plastic(rng, True))]
    n = integer(cfg.flying.objects, rng)
    for k in range(n):
        # depth log-uniform (or uniform in disparity) over the range; size a log-uniform
        # fraction of the view width at that depth, capped by the depth range
        # (smallest_flying_object keeps it >= MIN_OBJECT_SIZE); the bounding
        # sphere (radius <= size) stays inside [near, far]
        z = object_depth(cfg, rig, depths, rng)
        size = log_uniform(cfg.flying.size, rng) * (x1 - x0) / far * z
        size = min(size, 0.45 * (depths.far - depths.near))
        z = float(np.clip(z, depths.near + size, depths.far - size))
        centre = frustum_point(rig, z, rng, margin=-cfg.flying.outside)
        mat = material(cfg.materials, rng)
        if rng.random() < cfg.flying.thin_fraction:
            r, length = size * 0.02, size * 1.8
            rot = random_rotation(rng)  # the cylinder's axis is its local z, z in [0, 1]
            objects.append(ObjectSpec(name=f"rod{k}", shape=ShapeSpec(type="cylinder"),
                                      tags=[THIN], material=mat, to_world=pose(
                                          rot, (r, r, length), centre - rot[:, 2] * length / 2)))
            continue
        part = flying_shape(rng=rng, size=1.0)[0]
        placement = np.asarray(pose(random_rotation(rng), (size,) * 3, centre))
        objects.append(part_object(f"shape{k}", part, placement @ Z_UP_TO_WORLD, mat))
    lights = [environment_light(cfg, rng)  # the world light: an HDR map or a constant
              or {"type": "constant", "radiance": float(rng.uniform(0.6, 1.2))}]
    if rng.random() < 0.5:
        lights.append({"type": "point", "position": frustum_point(rig, depths.near, rng).tolist(),
                       "intensity": float(rng.uniform(2, 8)) * depths.near**2})
    lamps = [frustum_point(rig, float(rng.uniform(depths.near, far)), rng) for _ in range(3)]
    extra, params = apply_weather(cfg, rig, rng, depths, objects, lights, lamps, [])
    return family_scene(cfg, rig, objects, lights, extra), {"objects": n, **params}


#: The flying family's registration (scenes/families/__init__.py).
FAMILY = Family(FlyingConfig, sample)
