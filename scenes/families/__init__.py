"""Scene families: seeded samplers ``(FamilyConfig, rng) -> (SceneSpec, parameters)``.

:func:`sample_scene` makes sample ``index`` of a corpus a pure function of
(config, dataset seed, index): its generator is ``default_rng([seed, index])``; a
miscalibrated rig comes from a stream of its own (:mod:`scenes.families.miscalibration`).
texture pool (``textures``) draws from ``default_rng([seed, index, POOL_STREAM])``, the
grain (``grain``) and bump maps (``bump``) from streams of their own likewise
(:mod:`scenes.families.surface_detail`).
The samplers build the typed scene directly (meshes as numpy arrays), validated once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydantic import ValidationError

from scenes.errors import SpecError
from scenes.families import flying, indoor, street
from scenes.families.config import FamilyConfig, load_family_config
from scenes.families.miscalibration import sample_miscalibration
from scenes.families.surface_detail import BUMP_STREAM, GRAIN_STREAM, draw_bumps, draw_grain
from scenes.families.texture_pool import POOL_STREAM, draw_pool_textures
from scenes.spec import SceneSpec
from scenes.strict import format_validation_error

FAMILIES: dict[str, Callable[[FamilyConfig, np.random.Generator], tuple[SceneSpec, dict]]] = {
    "flying": flying.sample, "street": street.sample, "indoor": indoor.sample,
}


def sample_scene(cfg: FamilyConfig, seed: int, index: int) -> tuple[SceneSpec, dict]:
    """Sample ``index`` of family ``cfg.family`` for dataset ``seed``: (spec, parameters).

    With a texture pool, ``parameters["textures"]`` records the photos placed
    (:func:`scenes.families.texture_pool.draw_pool_textures`), with grain and bump maps
    ``parameters["grain"]`` and ``parameters["bump"]`` how many surfaces got them. A scene the
    config makes invalid raises :class:`SpecError` ``"<family>[<index>]: <field>: <why>"``.
    """
    try:
        return _sample(cfg, seed, index)
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, f"{cfg.family}[{index}]")) from None


def _sample(cfg: FamilyConfig, seed: int, index: int) -> tuple[SceneSpec, dict]:
    rng = np.random.default_rng([seed, index])
    spec, params = FAMILIES[cfg.family](cfg, rng)
    objects = list(spec.objects)
    if cfg.textures is not None:
        pool_rng = np.random.default_rng([seed, index, POOL_STREAM])
        params["textures"] = draw_pool_textures(objects, cfg.textures, pool_rng,
                                                spec.rig.width)
    if cfg.grain is not None:
        grain_rng = np.random.default_rng([seed, index, GRAIN_STREAM])
        params["grain"] = draw_grain(objects, cfg.grain, grain_rng)
    if cfg.bump is not None:
        bump_rng = np.random.default_rng([seed, index, BUMP_STREAM])
        params["bump"] = draw_bumps(objects, cfg.bump, bump_rng)
    render = spec.render.updated(seed=int(rng.integers(0, 2**31 - 1)), denoise=cfg.denoise)
    rig = spec.rig
    if cfg.miscalibration is not None and (
            m := sample_miscalibration(cfg.miscalibration, seed, index)) is not None:
        rig = rig.updated(miscalibration=m)
        params["miscalibration"] = m
    return spec.updated(rig=rig, objects=objects, render=render), params


__all__ = ["FAMILIES", "FamilyConfig", "load_family_config", "sample_scene"]
