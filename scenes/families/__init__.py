"""Scene families: seeded samplers ``(FamilyConfig, rng) -> (SceneSpec, parameters)``.

Each family's module (flying.py, street.py, indoor.py) defines its own block, its config
class (the common :class:`~scenes.families.config.FamilyConfigBase` plus that block) and
its sampler, and registers them as its ``FAMILY``; :data:`REGISTERED` lists those, and
:data:`FamilyConfig` (their discriminated union on ``family``), :data:`FAMILIES` and
every reader of a config (:func:`validate_family_config`, :func:`load_family_config`,
:func:`stored_config`) come from it. A new family is a module plus its entry there.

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
from pathlib import Path
from typing import Annotated, Any, Union

import numpy as np
from pydantic import Field, TypeAdapter, ValidationError

from scenes.errors import SpecError
from scenes.families import flying, indoor, street
from scenes.families.camera import CameraFile, with_camera
from scenes.families.config import Family, FamilyConfigBase
from scenes.families.miscalibration import sample_miscalibration
from scenes.families.surface_detail import BUMP_STREAM, GRAIN_STREAM, draw_bumps, draw_grain
from scenes.families.texture_pool import POOL_STREAM, draw_pool_textures
from scenes.spec import SceneSpec
from scenes.strict import format_validation_error, read_structured, register_tags

#: The families, in the order of their tags in error messages.
REGISTERED: tuple[Family, ...] = (flying.FAMILY, street.FAMILY, indoor.FAMILY)
#: Family name -> its sampler ``sample(cfg, rng) -> (SceneSpec, parameters)``.
FAMILIES: dict[str, Callable[[FamilyConfigBase, np.random.Generator],
                             tuple[SceneSpec, dict]]] = {f.name: f.sample for f in REGISTERED}
#: A family config: the registered config class its ``family`` names.
FamilyConfig = Annotated[Union[tuple(f.config for f in REGISTERED)],  # noqa: UP007
                         Field(discriminator="family")]
_CONFIGS = TypeAdapter(FamilyConfig)
register_tags(*FAMILIES, leading=True)  # the union's tags lead its error paths


def validate_family_config(data: Any, base_dir: Path | str | None = None) -> FamilyConfigBase:
    """``data`` (a parsed config file, or a config's ``model_dump``) validated through
    :data:`FamilyConfig`: an instance of the class its ``family`` names, whose other keys
    must be that class's (a ``street`` block in a flying config is an unknown key).
    ``base_dir``: the folder relative paths in it (``textures.pool``) are taken from.
    Raises pydantic's ``ValidationError`` (:func:`format_validation_error` makes it one
    line)."""
    base = None if base_dir is None else Path(base_dir).resolve()
    return _CONFIGS.validate_python(data, context={"base_dir": base})


def load_family_config(path: Path | str, camera: CameraFile | None = None) -> FamilyConfigBase:
    """Read and validate a family YAML file (errors name the file and key); relative
    paths in it (``textures.pool``, ``camera``) are taken from the file's folder.
    ``camera``: a :class:`~scenes.families.camera.CameraFile` applied in place of the
    one the file names (or of none)."""
    path = Path(path)
    data = with_camera(read_structured(path), path, camera)
    try:
        return validate_family_config(data, path.parent)
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, str(path))) from None


def stored_config(config: Any) -> Any:
    """A config read back from a ``dataset.json``, as this version records it: one
    written while every family config carried every family's block holds the other
    families' blocks too, and those still at their defaults are dropped (a changed one is
    kept, so the config compares unequal). Anything else (a stress corpus's config, a
    config of this version) is returned as it is."""
    if not isinstance(config, dict) or config.get("family") not in FAMILIES:
        return config
    return {k: v for k, v in config.items() if not any(
        k == f.name != config["family"] and v == f.default_block() for f in REGISTERED)}


def sample_scene(cfg: FamilyConfigBase, seed: int, index: int) -> tuple[SceneSpec, dict]:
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


def _sample(cfg: FamilyConfigBase, seed: int, index: int) -> tuple[SceneSpec, dict]:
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


__all__ = ["FAMILIES", "REGISTERED", "FamilyConfig", "load_family_config", "sample_scene",
           "stored_config", "validate_family_config"]
