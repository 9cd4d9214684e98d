"""The strict validation machinery of every model in the project: scene files, family
configs, camera files and training configs.

:class:`Strict` (unknown keys are errors, floats finite, no bool or string coerced to a
number), :class:`OmitsNone` (optional blocks left out of the dump while unset),
:class:`Rows` ((N, 3) numpy array fields), :func:`read_structured` (JSON or YAML files,
YAML 1.2's floats and booleans), :func:`format_validation_error` (one line naming the
field), the shared field types (``RGB``, ``Unit``, ``Seed``) and :func:`resolve_path` (an
asset path from its file's folder). Nothing here knows a scene: the discriminator tags of
the models' unions, left out of error paths, are registered by the modules that define
them (:func:`register_tags`).
"""

from __future__ import annotations

import json
import re
import types
from collections.abc import Callable
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import Annotated, Any, ClassVar, Self, Union, get_args, get_origin

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    PlainValidator,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
    model_validator,
)
from pydantic.fields import FieldInfo
from pydantic_core import PydanticCustomError

from scenes.errors import SpecError

#: Field types shared by the models: an RGB triple (linear, never negative), a value in
#: [0, 1], and a seed of numpy generators and of the integrators (Mitsuba takes
#: 2 * seed + view as a uint32, Blender an int32).
RGB = Annotated[list[Annotated[float, Field(ge=0.0)]], Field(min_length=3, max_length=3)]
Unit = Annotated[float, Field(ge=0.0, le=1.0)]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1)]

#: Values of discriminated-union tags (``rectangle``, ``noise``, ...): parts of a
#: pydantic error location that are not fields (:func:`register_tags`); those of a union
#: at the top of a file (``flying``, ...) only as a location's first part.
_TAGS: set[str] = set()
_LEADING_TAGS: set[str] = set()


def register_tags(*tags: str, leading: bool = False) -> None:
    """Declare the tag values of a discriminated union, so that error paths leave them
    out (``objects[0].shape.x``, not ``objects[0].shape.mesh.x``). ``leading``: the
    union is a whole file's model (the family configs), its tag only an error
    location's first part (``flying.flying.size`` -> ``flying.size``: a tag may also
    name a field)."""
    (_LEADING_TAGS if leading else _TAGS).update(tags)


def type_tags(model: type[BaseModel]) -> tuple[str, ...]:
    """The values of ``model``'s ``type`` field (a ``Literal``): its discriminator tags
    (``NoiseTexture`` -> ``("noise",)``)."""
    return get_args(model.model_fields["type"].annotation)


def tagged_union(*models: type[BaseModel]):
    """The union of ``models`` discriminated by their ``type`` field, in their order,
    with every tag registered (:func:`register_tags`)."""
    register_tags(*chain.from_iterable(type_tags(m) for m in models))
    return Annotated[Union[models], Field(discriminator="type")]  # noqa: UP007


def _numeric_check(ann: Any) -> Callable[[Any], str | None] | None:
    """A check of raw input against the ``int`` / ``float`` parts of annotation ``ann``
    (returning why it fails, or None), or None where ``ann`` holds no number.

    Pydantic's lax mode would turn ``true`` or ``"32"`` into 1 or 32; here a bool or a
    string where a number is expected is an error. Numbers of any kind (numpy scalars,
    ints for floats) and tuples for lists pass on to pydantic as before.
    """
    origin = get_origin(ann)
    if origin is Annotated:
        return _numeric_check(get_args(ann)[0])
    if ann in (int, float):
        what = "an integer" if ann is int else "a number"

        def leaf(value: Any) -> str | None:
            if isinstance(value, bool | np.bool_ | str | bytes):
                return f"must be {what}, not {type(value).__name__}"
            return None
        return leaf
    if origin in (list, tuple):
        checks = [_numeric_check(a) for a in get_args(ann) if a is not Ellipsis]
        if not any(checks):
            return None

        def items(value: Any) -> str | None:
            if not isinstance(value, list | tuple) or set(map(type, value)) <= {int, float}:
                return None  # (plain ints and floats: nothing to refuse, the common case)
            for i, x in enumerate(value):
                check = checks[min(i, len(checks) - 1)]
                why = check(x) if check else None
                if why:
                    return f"[{i}]{'' if why.startswith('[') else ' '}{why}"
            return None
        return items
    if origin in (Union, types.UnionType):
        members = [a for a in get_args(ann) if a is not type(None)]
        pairs = [(a, c) for a in members if (c := _numeric_check(a))]
        if not pairs or any(_admits_text(a) for a in members):
            return None

        def union(value: Any) -> str | None:
            # only the members of the value's kind (list or scalar) can take it: a list
            # member's item check alone would pass a scalar on, and a scalar's a list
            listed = isinstance(value, list | tuple)
            whys = [c(value) for a, c in pairs if _is_sequence(a) == listed]
            return None if not whys or None in whys else whys[0]
        return union
    return None


def _is_sequence(ann: Any) -> bool:
    """Whether annotation ``ann`` is a list or tuple (under ``Annotated``)."""
    while get_origin(ann) is Annotated:
        ann = get_args(ann)[0]
    return get_origin(ann) in (list, tuple)


def _admits_text(ann: Any) -> bool:
    """Whether annotation ``ann`` may take a bool or a string (no bool/str check then)."""
    origin = get_origin(ann)
    if origin is Annotated:
        return _admits_text(get_args(ann)[0])
    if origin in (Union, types.UnionType):
        return any(_admits_text(a) for a in get_args(ann))
    if ann in (int, float, type(None)) or origin in (list, tuple, dict):
        return False
    return not (isinstance(ann, type) and issubclass(ann, BaseModel))


@dataclass(frozen=True)
class Rows:
    """An (N, 3) numpy array field of ``dtype`` (float64 or int64), or None.

    Input: an array, or (from JSON / YAML) a list of 3-element rows. Numbers of any
    numpy or Python kind pass; bools and strings are refused like everywhere else in the
    spec (:meth:`first_bool_or_text`, run by :class:`Strict` on list input), bool,
    string and object arrays too; floats must be finite, integers given as floats
    whole. The model holds a read-only C-contiguous copy. Dumped (Python or JSON mode)
    as nested lists of Python floats or ints: the lists a scene file holds.
    """

    dtype: type

    @property
    def _what(self) -> str:
        return "a number" if self.dtype is np.float64 else "an integer"

    def first_bool_or_text(self, value: Any) -> str | None:
        """Why list input ``value`` fails the no-coercion rule (``[i][j] must be a
        number, not bool``), or None; one pass over the rows' types in the common case."""
        if not isinstance(value, list | tuple):
            return None
        if (set(map(type, value)) <= {list, tuple}
                and set(map(type, chain.from_iterable(value))) <= {int, float}):
            return None
        for i, row in enumerate(value):
            for j, x in enumerate(row if isinstance(row, list | tuple) else ()):
                if isinstance(x, bool | np.bool_ | str | bytes):
                    return f"[{i}][{j}] must be {self._what}, not {type(x).__name__}"
        return None

    def validate(self, value: Any) -> np.ndarray | None:
        if value is None:
            return None
        rows = "a list of 3-element rows of numbers"
        if not isinstance(value, np.ndarray | list | tuple):
            raise ValueError(f"must be {rows}")
        try:
            a = np.asarray(value)
        except (ValueError, TypeError, OverflowError):
            raise ValueError(f"must be {rows}") from None
        if a.ndim == 1 and a.size == 0:
            a = a.reshape(0, 3)
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f"must be {rows} (got shape {a.shape})")
        if a.dtype.kind not in "fiu":
            raise ValueError(f"must hold numbers, not {a.dtype}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise ValueError("must hold finite numbers (no NaN or infinity)")
        if self.dtype is np.int64 and a.size:
            if a.dtype.kind == "f" and not np.array_equal(a, np.round(a)):
                raise ValueError("must hold integers")
            big = (np.abs(a).max() >= 2.0**63 if a.dtype.kind == "f"
                   else a.dtype.kind == "u" and a.max() > np.iinfo(np.int64).max)
            if big:
                raise ValueError("must hold integers in the int64 range")
        out = np.array(a, dtype=self.dtype, order="C")
        out.flags.writeable = False
        return out

    @staticmethod
    def dump(value: np.ndarray | None) -> list | None:
        return None if value is None else value.tolist()

    def annotation(self) -> Any:
        """The field type: an optional array validated and dumped by this."""
        return Annotated[np.ndarray | None, self, PlainValidator(self.validate),
                         PlainSerializer(self.dump)]


def _field_check(field: FieldInfo) -> Callable[[Any], str | None] | None:
    """The no-coercion check of a model field (``FieldInfo``), or None: an array field's
    (:class:`Rows`) or :func:`_numeric_check` of its annotation."""
    rows = next((m for m in field.metadata if isinstance(m, Rows)), None)
    return rows.first_bool_or_text if rows else _numeric_check(field.annotation)


_NUMERIC_CHECKS: dict[type, dict[str, Callable[[Any], str | None]]] = {}


class Strict(BaseModel):
    """Base for all spec models: unknown keys are errors, values re-validated on copy.

    Numbers are strict: floats must be finite (NaN and infinity, which Python's json
    module accepts, are rejected), and a bool or a string is never coerced to a number
    (``strict_number`` errors name the field in ``ctx``).
    """

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_coercion_to_numbers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        if cls not in _NUMERIC_CHECKS:
            _NUMERIC_CHECKS[cls] = {name: check for name, field in cls.model_fields.items()
                                    if (check := _field_check(field))}
        for name, check in _NUMERIC_CHECKS[cls].items():
            if name in data and (why := check(data[name])):
                raise PydanticCustomError("strict_number", "{why}",
                                          {"field": name, "why": why, "value": data[name]})
        return data

    def updated(self, **changes: Any) -> Self:
        """A copy with ``changes``, validated (``model_copy(update=...)`` is not); the
        fields left as they are are not validated again."""
        return self.model_validate({**dict(self), **changes})


class OmitsNone(Strict):
    """A :class:`Strict` model whose fields named in ``OMIT_NONE`` are left out of its
    dump while they are None: an optional block added later leaves the files of
    everything that does not use it exactly as they were."""

    OMIT_NONE: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _omit_none(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data = handler(self)
        for name in self.OMIT_NONE:
            if getattr(self, name) is None:
                data.pop(name, None)
        return data


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's core scalars: ``1e-3`` and ``2E5`` are
    numbers (YAML 1.1, PyYAML's default, wants ``1.0e-3`` and reads ``1e-3`` as a
    string), and only ``true`` / ``false`` are booleans (YAML 1.1 also reads ``on``,
    ``off``, ``yes``, ``no``, ``y`` and ``n`` as booleans, so ``denoise: off`` would be
    ``False``, not the value ``off``)."""


_BOOL = "tag:yaml.org,2002:bool"
_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != _BOOL]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(_BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def load_yaml(text: str) -> Any:
    """Parse YAML text (safe: plain data only) with YAML 1.2's floats and booleans
    (:class:`_Loader`); config files and ``--set`` values read through this one parser."""
    return yaml.load(text, Loader=_Loader)


def read_structured(path: Path) -> Any:
    """Parse a JSON (``.json``) or YAML file, raising :class:`SpecError` on any problem:
    unreadable, not UTF-8, not valid JSON/YAML, or nested too deeply to parse."""
    if not path.is_file():
        raise SpecError(f"{path}: file not found")
    kind = "JSON" if path.suffix.lower() == ".json" else "YAML"
    try:
        text = path.read_bytes().decode("utf-8")
        return json.loads(text) if kind == "JSON" else load_yaml(text)
    except OSError as exc:
        raise SpecError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not a UTF-8 text file (byte {exc.start}: "
                        f"{exc.reason})") from None
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        line = str(exc).splitlines()[0]
        raise SpecError(f"{path}: not valid {kind}: {line}") from None
    except RecursionError:
        raise SpecError(f"{path}: not valid {kind}: nested too deeply") from None


def _field_path(error: Any) -> str:
    """``objects[0].material.x`` of one pydantic error (tags and union members left out)."""
    parts = list(error["loc"][1:] if error["loc"][:1] and error["loc"][0] in _LEADING_TAGS
                 else error["loc"])
    kept = []
    for i, part in enumerate(parts):
        if isinstance(part, str) and part in _TAGS and (
                i < len(parts) - 1 or isinstance(error.get("input"), dict)):
            continue  # a discriminator tag, not a field (a last part with a value is a field
            # of the same name, e.g. sensor.noise: a tagged member's own errors have a dict)
        if isinstance(part, str) and (part in ("int", "float", "str", "bool", "list", "tuple")
                                      or "[" in part or "-" in part):
            continue  # union member, e.g. 'constrained-float' or 'list[constrained-float]'
        kept.append(part)
    if error["type"] == "strict_number":
        kept.append(error["ctx"]["field"])
    elif error["type"] in ("union_tag_invalid", "union_tag_not_found"):
        kept.append(error["ctx"]["discriminator"].strip("'"))  # the tag's own key
    loc = ""
    for part in kept:
        loc += f"[{part}]" if isinstance(part, int) else f".{part}" if loc else str(part)
    return loc


def _short_repr(value: Any) -> str:
    try:
        got = repr(value)
    except RecursionError:
        return "a value nested too deeply"
    return got if len(got) <= 60 else got[:57] + "..."


def format_validation_error(exc: ValidationError, source: str) -> str:
    """One line: the first error's field path (``objects[0].material.x``) and reason.

    Of a union's per-member errors at that path (``radiance``: a number or an RGB list),
    the first that is not a type mismatch is the one shown.
    """
    errors = exc.errors()
    paths = [_field_path(e) for e in errors]
    first = next((e for e, p in zip(errors, paths, strict=True)
                  if p == paths[0] and not e["type"].endswith("_type")), errors[0])
    kind = first["type"]
    if kind == "extra_forbidden":
        why = "unknown key"
    elif kind in ("missing", "union_tag_not_found"):
        why = "required key missing"
    elif kind == "union_tag_invalid":
        why = (f"must be one of {first['ctx']['expected_tags']} "
               f"(got {_short_repr(first['ctx']['tag'])})")
    elif kind == "strict_number":
        why = f"{first['ctx']['why']} (got {_short_repr(first['ctx']['value'])})"
    else:
        why = first["msg"].removeprefix("Value error, ")
        if "input" in first:
            why += f" (got {_short_repr(first['input'])})"
    others = len(set(paths) - {paths[0]})
    more = f" (and {others} more)" if others else ""
    return f"{source}: {paths[0] or '<root>'}: {why}{more}"


def resolve_path(path: str, base_dir: Path | str | None) -> Path:
    """Absolute path of a (possibly relative) asset path: from ``base_dir`` (a scene
    or config file's folder), as given when it is absolute or ``base_dir`` is None."""
    p = Path(path).expanduser()
    return p if p.is_absolute() or base_dir is None else Path(base_dir) / p
