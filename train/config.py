"""Typed training configuration (YAML under configs/train/, CLI overrides ``--set a.b=v``).

Every key is validated; mistakes raise :class:`SpecError` naming the file and key.
``model`` is a :class:`mocha.MoChaConfig` (its own pydantic model, so a bad model field
is reported like any other key: ``small.yaml: model.max_disp: ...``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    Field,
    FieldSerializationInfo,
    ValidationError,
    field_serializer,
    model_validator,
)

from mocha import MoChaConfig
from scenes.errors import SpecError
from scenes.strict import OmitsNone, Strict, format_validation_error, load_yaml, read_structured
from train.formats import FORMATS, STREAMED, is_url


class DataSource(Strict):
    """One training source: its layout, folder (relative to the config file; ``shards``
    also takes a URL) and weight."""

    format: Literal[FORMATS]
    path: str
    weight: float = Field(default=1.0, gt=0)


class DataSection(Strict):
    train: list[DataSource] = Field(min_length=1)
    crop: tuple[int, int] = (128, 256)
    augment: bool = True
    samples_per_epoch: int | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _stream_alone(self) -> DataSection:
        streamed = [s.format for s in self.train if s.format in STREAMED]
        if streamed and (len(self.train) > 1 or self.samples_per_epoch is not None):
            raise ValueError(f"format {streamed[0]} is read as a stream: it must be the only "
                             "train source, without samples_per_epoch")
        return self


class OptimSection(Strict):
    """AdamW with a OneCycle schedule over ``steps`` and gradient-norm clipping."""

    lr: float = Field(default=2e-4, gt=0)
    weight_decay: float = Field(default=1e-5, ge=0)
    steps: int = Field(default=200, ge=1)
    batch_size: int = Field(default=2, ge=1)
    grad_clip: float = Field(default=1.0, gt=0)
    pct_start: float = Field(default=0.05, gt=0, lt=1)


class LossSection(Strict):
    """The target on mirrors and glass (:mod:`train.loss`, docs/layered-truth.md):
    ``layered`` is ``layer1``, ``exclude`` or ``layer2`` on the SPECULAR / TRANSPARENT
    pixels of our corpora (``ours``, ``shards``) whose layer-2 weight is at least
    ``layer2_min_weight``."""

    layered: Literal["layer1", "exclude", "layer2"] = "layer1"
    layer2_min_weight: float = Field(default=0.5, ge=0, le=1)


class TrainConfig(OmitsNone):
    model: MoChaConfig = Field(default_factory=lambda: MoChaConfig(
        backbone="mobilenetv2_100", train_iters=4, valid_iters=8))
    data: DataSection
    optim: OptimSection = Field(default_factory=OptimSection)
    loss: LossSection = Field(default_factory=LossSection)
    #: Mixed precision on CUDA ("off" always on CPU, where it is ignored).
    amp: Literal["off", "bf16", "fp16"] = "bf16"
    seed: int = 0
    log_every: int = Field(default=10, ge=1)
    ckpt_every: int = Field(default=50, ge=1)
    workers: int = Field(default=0, ge=0, le=64)
    #: A checkpoint whose model weights the run starts from (fine-tuning: the optimiser,
    #: schedule and step start fresh); relative to the config file's folder.
    init: str | None = None
    OMIT_NONE = ("init",)

    @field_serializer("model")
    def _model_as_written(self, model: MoChaConfig, info: FieldSerializationInfo
                          ) -> dict[str, Any]:
        """The ``model`` fields the config sets, not the defaults: the dump (a run's
        ``config.yaml``, a checkpoint's ``config``) keeps the block the user wrote."""
        return model.model_dump(mode=info.mode, exclude_unset=True)


def override(data: dict, assignment: str, source: str, flag: str = "--set") -> None:
    """Apply ``a.b.c=value`` (value parsed as YAML) to nested dict ``data`` in place
    (missing sections are created); errors name ``flag`` and ``source``. Used by
    ``--set`` here and by ``bench/data_value.py``'s ``--set-a`` / ``--set-b`` on family
    configs."""
    if "=" not in assignment:
        raise SpecError(f"{flag} {assignment}: expected key.path=value")
    path, raw = assignment.split("=", 1)
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise SpecError(f"{flag} {assignment}: '{key}' is not a section of {source}")
    try:
        node[keys[-1]] = load_yaml(raw)
    except yaml.YAMLError as exc:
        raise SpecError(f"{flag} {assignment}: the value is not valid YAML: "
                        f"{str(exc).splitlines()[0]}") from None


def load_train_config(path: Path | str, overrides: list[str] = ()) -> TrainConfig:
    """Read a training YAML, apply ``--set`` overrides, validate; relative data paths
    are made absolute against the config file's folder (URLs are kept as they are)."""
    path = Path(path)
    data = read_structured(path) or {}
    for assignment in overrides:
        override(data, assignment, str(path))
    try:
        cfg = TrainConfig.model_validate(data)
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, str(path))) from None
    sources = [s if is_url(s.path) else
               s.model_copy(update={"path": str((path.parent / s.path).resolve())})
               for s in cfg.data.train]
    init = None if cfg.init is None else str((path.parent / cfg.init).resolve())
    return cfg.model_copy(update={"data": cfg.data.model_copy(update={"train": sources}),
                                  "init": init})
