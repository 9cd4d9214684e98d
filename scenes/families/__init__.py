"""Scene families: seeded samplers ``(FamilyConfig, rng) -> (scene dict, parameters)``.

:func:`sample_scene` makes sample ``index`` of a corpus a pure function of
(config, dataset seed, index): its generator is ``default_rng([seed, index])``; a
miscalibrated rig comes from a stream of its own (:mod:`scenes.families.miscalibration`).
texture pool (``textures``) draws from ``default_rng([seed, index, POOL_STREAM])``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from scenes.families import flying, indoor, street
from scenes.families.config import FamilyConfig, load_family_config
from scenes.families.miscalibration import sample_miscalibration
from scenes.families.texture_pool import POOL_STREAM, draw_pool_textures
from scenes.spec import SceneSpec

FAMILIES: dict[str, Callable[[FamilyConfig, np.random.Generator], tuple[dict, dict]]] = {
    "flying": flying.sample, "street": street.sample, "indoor": indoor.sample,
}


def sample_scene(cfg: FamilyConfig, seed: int, index: int) -> tuple[SceneSpec, dict]:
    """Sample ``index`` of family ``cfg.family`` for dataset ``seed``: (spec, parameters).

    With a texture pool, ``parameters["textures"]`` records the photos placed
    (:func:`scenes.families.texture_pool.draw_pool_textures`).
    """
    rng = np.random.default_rng([seed, index])
    scene, params = FAMILIES[cfg.family](cfg, rng)
    if cfg.textures is not None:
        pool_rng = np.random.default_rng([seed, index, POOL_STREAM])
        params["textures"] = draw_pool_textures(scene["objects"], cfg.textures, pool_rng)
    scene["render"]["seed"] = int(rng.integers(0, 2**31 - 1))
    scene["render"]["denoise"] = cfg.denoise
    if cfg.miscalibration is not None and (
            m := sample_miscalibration(cfg.miscalibration, seed, index)) is not None:
        scene["rig"]["miscalibration"] = m
        params["miscalibration"] = m
    return SceneSpec.from_dict(scene, source=f"{cfg.family}[{index}]"), params


__all__ = ["FAMILIES", "FamilyConfig", "load_family_config", "sample_scene"]
