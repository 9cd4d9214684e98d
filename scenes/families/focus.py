"""Failure-driven generation: a family config reweighted toward the mask classes where a
model's error is highest (``mocha-synth generate CONFIG --focus METRICS.json``;
docs/focus.md).

The rule, from a metrics file of ``mocha-synth evaluate`` (per-class EPE in its
``regions``):

1. ``e_c``: the EPE of each class ``c`` of :data:`KNOBS` that has pixels (``n > 0``).
2. ``mean``: the mean of those ``e_c`` (unweighted: every class counts once).
3. ``f_c = clip((e_c / mean) ** ALPHA, 1 / CLAMP, CLAMP)``; a class without pixels keeps
   ``f_c = 1``.
4. Each knob of class ``c`` (:data:`KNOBS`) gets ``f_c``:

   * a probability ``p`` of an event (a mirror, a wire, rain, a thin rod, a textureless
     wall) has its odds multiplied: ``p' = p f / (p f + 1 - p)`` (0 and 1 stay put);
   * the material mix (transparent ``T``, specular ``S``, the rest ``1 - T - S``) has
     each share multiplied by its class's factor (the rest by 1) and renormalised, and
     the untextured share ``1 - textured`` of the plastics gets the odds rule with
     ``f_textureless``;
   * a count range (objects per scene) is multiplied and rounded;
   * ``disparity.high`` (occluded: occlusions widen with the disparity range) only
     grows, ``high' = low + (high - low) * max(f, 1)``, and stays as it was where the
     widened config would not validate (too little room for the sampler).

Only the knobs that the config's family uses are touched (the shared ``materials``,
``weather`` and ``disparity``, and its own section). The result is a pure function of
the config and the metrics file.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from scenes.errors import SpecError
from scenes.families import validate_family_config
from scenes.families.config import FamilyConfigBase

#: Exponent of the error ratio.
ALPHA = 1.0
#: Factors are clipped to [1 / CLAMP, CLAMP].
CLAMP = 4.0
#: The error measure read per class (``regions.<class>.<METRIC>``).
METRIC = "epe"
#: class (a region of train.metrics) -> the config knobs it reweights, by kind:
#: ``odds`` (a probability), ``mix`` (a material share), ``untextured`` (1 - textured),
#: ``count`` (a [low, high] count), ``widen`` (disparity.high).
KNOBS: dict[str, tuple[tuple[str, str], ...]] = {
    "specular": (("materials.specular", "mix"), ("indoor.mirrors", "count")),
    "transparent": (("materials.transparent", "mix"), ("indoor.glass", "count")),
    "thin": (("flying.thin_fraction", "odds"), ("street.wires", "odds"),
             ("street.fence", "odds")),
    "textureless": (("materials.textured", "untextured"),
                    ("indoor.textureless_walls", "odds")),
    "particle": (("weather.rain", "odds"), ("weather.snow", "odds"),
                 ("weather.droplets", "odds")),
    "low_visibility": (("weather.fog", "odds"),),
    "edge": (("flying.objects", "count"), ("indoor.objects", "count")),
    "occluded": (("disparity.high", "widen"),),
}
SHARED = ("materials", "weather", "disparity")


def read_focus_metrics(path: Path | str) -> tuple[dict[str, float], str]:
    """(class -> EPE for the classes of :data:`KNOBS` with pixels, sha256 of the file).

    ``path`` is ``metrics.json`` of ``mocha-synth evaluate`` (one method's result) or a
    single result (an object with ``regions``). Anything else raises :class:`SpecError`
    naming the file and what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: metrics file not found")
    raw = path.read_bytes()
    try:
        data = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SpecError(f"{path}: not a JSON metrics file ({str(exc).splitlines()[0]})") from None
    if isinstance(data, dict) and "regions" not in data:
        results = [k for k, v in data.items() if isinstance(v, dict) and "regions" in v]
        if len(results) != 1 or len(data) != 1:
            raise SpecError(f"{path}: expected the metrics.json of one `mocha-synth evaluate` "
                            f"run (one method with 'regions'), found "
                            f"{', '.join(map(repr, data)) or 'nothing'}")
        data = data[results[0]]
    regions = data.get("regions") if isinstance(data, dict) else None
    if not isinstance(regions, dict):
        raise SpecError(f"{path}: no 'regions' object (per-class metrics of `evaluate`)")
    errors = {}
    for name in KNOBS:
        m = regions.get(name)
        if m is None:
            continue
        n, value = (m.get("n"), m.get(METRIC)) if isinstance(m, dict) else (None, None)
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise SpecError(f"{path}: regions.{name}.n is not a pixel count (got {n!r})")
        if n and not (isinstance(value, int | float) and not isinstance(value, bool)
                      and math.isfinite(value) and value >= 0):
            raise SpecError(f"{path}: regions.{name}.{METRIC} is not a non-negative number "
                            f"(got {value!r})")
        if n:
            errors[name] = float(value)
    if not errors:
        raise SpecError(f"{path}: no class of {', '.join(KNOBS)} has pixels; nothing to focus on")
    return errors, hashlib.sha256(raw).hexdigest()


def class_factors(errors: dict[str, float]) -> tuple[float, dict[str, float]]:
    """(mean error, class -> factor) by steps 2 and 3 of the module's rule."""
    mean = sum(errors.values()) / len(errors)
    factors = {}
    for name in KNOBS:
        if name not in errors or mean == 0:
            factors[name] = 1.0
        else:
            factors[name] = min(max((errors[name] / mean) ** ALPHA, 1 / CLAMP), CLAMP)
    return mean, factors


def _odds(p: float, f: float) -> float:
    return p * f / (p * f + 1.0 - p) if 0.0 < p < 1.0 else p


def _get(data: dict, key: str) -> Any:
    section, name = key.split(".")
    return data[section][name]


def _set(data: dict, key: str, value: Any) -> None:
    section, name = key.split(".")
    data[section][name] = value


def focused_values(cfg: FamilyConfigBase, factors: dict[str, float]) -> dict[str, dict]:
    """knob -> ``{"class", "factor", "before", "after"}`` for the knobs ``cfg`` uses
    (``after`` of ``disparity.high`` before the validity check)."""
    data = cfg.model_dump(mode="json")
    mix = data["materials"]
    t = min(mix["transparent"], 1.0)
    shares = {"materials.transparent": t, "materials.specular": min(mix["specular"], 1.0 - t)}
    rest = 1.0 - sum(shares.values())
    # the two shares' knob names are their classes' names
    scaled = {k: v * factors[k.split(".")[1]] for k, v in shares.items()}
    total = rest + sum(scaled.values())
    out = {}
    for name, knobs in KNOBS.items():
        f = factors[name]
        for key, kind in knobs:
            if key.split(".")[0] not in (*SHARED, cfg.family):
                continue
            before = _get(data, key)
            if kind == "mix":  # both factors 1: exactly unchanged, without rounding
                same = factors["transparent"] == factors["specular"] == 1.0
                after = before if same or total <= 0 else scaled[key] / total
            elif f == 1.0:
                after = before
            elif kind == "odds":
                after = _odds(before, f)
            elif kind == "untextured":
                after = 1.0 - _odds(1.0 - before, f)
            elif kind == "count":
                low = max(0, round(before["low"] * f))
                after = {"low": low, "high": max(low, round(before["high"] * f))}
            else:  # widen
                low = data["disparity"]["low"]
                after = low + (before - low) * max(f, 1.0)
            out[key] = {"class": name, "factor": f, "before": before, "after": after}
    return out


def focus_config(cfg: FamilyConfigBase, metrics: Path | str) -> tuple[FamilyConfigBase, dict]:
    """``cfg`` reweighted by the metrics file (module rule) and the record of what was
    done, for ``dataset.json``'s ``focus``: the file's name and sha256, the rule's
    constants, the class errors, their mean, the factors and every knob before / after."""
    errors, digest = read_focus_metrics(metrics)
    mean, factors = class_factors(errors)
    knobs = focused_values(cfg, factors)
    data = cfg.model_dump(mode="json")
    for key, k in knobs.items():
        _set(data, key, k["after"])
    try:
        focused = validate_family_config(data)
    except ValidationError:  # only the widened disparity range can fail: keep it
        knobs["disparity.high"].update(after=knobs["disparity.high"]["before"],
                                       note="kept: the widened range would not validate")
        _set(data, "disparity.high", knobs["disparity.high"]["before"])
        focused = validate_family_config(data)
    record = {"metrics": Path(metrics).name, "metrics_sha256": digest, "metric": METRIC,
              "alpha": ALPHA, "clamp": [1 / CLAMP, CLAMP], "errors": errors,
              "mean_error": mean, "factors": factors, "knobs": knobs}
    return focused, record
