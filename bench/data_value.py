"""Benchmark: the value of a training corpus, measured on real stereo pairs, over seeds.

Trains the demo's recipe (``train.recipe.FULL``, ``--model quick``: ``QUICK``; model,
steps, crop, batch and learning rate from :func:`train.recipe.train_config`) on two
corpora, ``--a`` and ``--b``, once per training seed of ``--seeds`` (model
initialisation, sample order, augmentation), and evaluates every run, beside OpenCV
SGBM, on a held-out synthetic set (``--held-out`` flying pairs of the shipped config,
generation seed ``--seed + 1000``, all valid pixels), the built-in real Middlebury 2014
Motorcycle pair (all valid pixels: no occlusion mask ships) and every ``--real
DIR[:FORMAT]`` folder (MiddEval3, KITTI, ETH3D layouts; non-occluded pixels where the
set has occlusion). Metrics: EPE and bad-2 (share of pixels off by more than 2 px).

A corpus is a dataset folder (``generate`` output), a family config to generate ``-n``
samples of at the plan's size, or a comma-separated mixture of either (``-n`` split
evenly between the generated parts, each source weighted by its sample count). The
corpora are generated once, from the generation seed ``--seed``. ``--set-a`` /
``--set-b KEY=VALUE`` (dotted keys, YAML values, as ``train --set``) edit every family
config of that corpus before it is generated; the edited config is validated and
written into the work folder.

For each evaluation set and corpus the report gives the mean, the sample standard
deviation and the range over seeds, and for A against B the difference of the means
with a verdict by a rough two-sigma rule on the seed spread:

    |mean_A - mean_B| > 2 * sqrt(sd_A**2 / n_A + sd_B**2 / n_B)

("A better" / "B better", lower is better for both metrics; otherwise "no difference
above noise"; no verdict with fewer than two seeds per corpus).

Every (corpus, seed) run lives in ``--work`` under a hash of what determines it (the
resolved configs with their overrides, sample counts, size, spp, generation seed, the
recipe's training config apart from paths, training seed): another invocation with the
same ``--work`` (another question sharing a corpus) reuses finished runs and their
evaluations instead of training again, and says so.

    F=configs/families
    python bench/data_value.py --a $F/flying.yaml \\
        --b $F/flying.yaml,$F/street.yaml,$F/indoor.yaml --seeds 0,1,2 --work /tmp/dv

Writes a markdown table to stdout and a JSON report to ``--out``.
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead
# (bench/train.py would otherwise shadow the train package).
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import dataclasses
import hashlib
import json
import math
import os
import tempfile
import time

import torch
import yaml
from pydantic import ValidationError

from bench.arguments import fit_crop, parse_size
from render.api import generate
from render.corpus.dataset import Dataset
from render.paths import check_output_file, replace_text
from scenes.errors import SpecError
from scenes.families import FamilyConfig, load_family_config, validate_family_config
from scenes.strict import format_validation_error, read_structured
from train.config import load_train_config, override
from train.demo import REAL_NAMES
from train.evaluate import ModelMethod, SGBMMethod, evaluate, load_model, parse_real
from train.loop import train
from train.recipe import FULL, QUICK, train_config

REPO = Path(__file__).resolve().parents[1]
PLANS = {"quick": QUICK, "full": FULL}
HELD_OUT_CONFIG = REPO / "configs" / "families" / "flying.yaml"
#: Offset of the held-out set's generation seed from ``--seed``.
HELD_OUT_SEED = 1000
BUILTIN_NAME = "Middlebury 2014 Motorcycle (built in)"
METRICS = ("epe", "bad_2")
RULE = ("|mean_A - mean_B| > 2 * sqrt(sd_A^2/n_A + sd_B^2/n_B) (a rough two-sigma rule on "
        "the seed spread; sd: sample standard deviation over seeds; lower is better)")


# ------------------------------------------------------------------------- input


def parse_seeds(text: str) -> list[int]:
    """``0,1,2`` -> [0, 1, 2] (distinct integers)."""
    try:
        seeds = [int(v) for v in text.split(",")]
    except ValueError:
        raise SpecError(f"--seeds {text}: expected comma-separated integers, e.g. 0,1,2"
                        ) from None
    if len(set(seeds)) != len(seeds):
        raise SpecError(f"--seeds {text}: a seed is given twice")
    if not all(0 <= v < 2**31 for v in seeds):
        raise SpecError(f"--seeds {text}: seeds must lie in 0 .. 2**31 - 1")
    return seeds


def digest(obj) -> str:
    """16 hex digits of the SHA-256 of ``obj``'s canonical JSON."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()
                          ).hexdigest()[:16]


def resolved_config(path: Path, overrides: list[str], flag: str) -> FamilyConfig:
    """The family config at ``path`` with ``overrides`` (``--set-a`` / ``--set-b``)
    applied and validated (errors name the file and the flag)."""
    if not overrides:
        return load_family_config(path)
    data = read_structured(path)
    if not isinstance(data, dict):
        raise SpecError(f"{path}: a family config is a mapping")
    for assignment in overrides:
        override(data, assignment, str(path), flag)
    try:
        return validate_family_config(data, path.parent)
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, f"{path} (with {flag})")) from None


def corpus_parts(spec: str, flag: str, overrides: list[str], set_flag: str) -> list[dict]:
    """The parts of a corpus spec, each checked before any work: ``{"kind": "folder",
    "path"}`` (a dataset folder) or ``{"kind": "config", "path", "config"}`` (a family
    config, overrides applied)."""
    parts = []
    for item in spec.split(","):
        path = Path(item).absolute()
        if (path / "dataset.json").is_file():
            parts.append({"kind": "folder", "path": path})
        elif path.is_file():
            parts.append({"kind": "config", "path": path,
                          "config": resolved_config(path, overrides, set_flag)})
        else:
            raise SpecError(f"{flag} {item}: neither a dataset folder (with dataset.json) "
                            f"nor a family config file")
    if overrides and not any(p["kind"] == "config" for p in parts):
        raise SpecError(f"{set_flag}: corpus {flag[2:].upper()} holds no family config to "
                        f"apply it to")
    return parts


# ------------------------------------------------------------------------ corpora
def build_corpus(label: str, parts: list[dict], args, work: Path) -> dict:
    """Generate the config parts of a corpus (resumable, shared by every corpus with the
    same part) and return its training sources and their keys."""
    generated = [k for k, p in enumerate(parts) if p["kind"] == "config"]
    counts = {k: args.n // len(generated) + (j < args.n % len(generated))
              for j, k in enumerate(generated)}
    sources, keys, t0 = [], [], time.perf_counter()
    for k, part in enumerate(parts):
        path = part["path"]
        if part["kind"] == "folder":
            n = len(Dataset(path).finished())
            if n < 1:
                raise SpecError(f"--{label.lower()} {path}: the dataset holds no finished sample")
            sources.append({"format": "ours", "path": str(path), "weight": float(n)})
            keys.append({"folder": str(path), "samples": n})
            continue
        n = counts[k]
        if n < 1:
            raise SpecError(f"-n {args.n}: fewer samples than generated parts of "
                            f"--{label.lower()}")
        key = {"config": part["config"].model_dump(mode="json"), "n": n,
               "size": list(args.plan.size), "spp": args.spp, "seed": args.seed}
        folder = work / "corpora" / f"{path.stem}-{digest(key)}"
        folder.mkdir(parents=True, exist_ok=True)
        config_file = folder / "config.yaml"  # the resolved (overridden) config
        config_file.write_text(yaml.safe_dump(key["config"], sort_keys=False))
        data = folder / "data"
        done = len(Dataset(data).finished()) if (data / "dataset.json").is_file() else 0
        size = f"{args.plan.size[0]}x{args.plan.size[1]}"
        if done >= n:
            print(f"  {label}: reused corpus {data} ({n} samples of {path.name})", flush=True)
        else:
            print(f"  {label}: generating {n} samples of {path.name} at {size} into {data}",
                  flush=True)
        made = generate(config_file, data, n, seed=args.seed, spp=args.spp,
                        size=args.plan.size)
        if made["failed"]:
            raise SpecError(f"--{label.lower()}: {made['failed']} of {n} samples of "
                            f"{path.name} failed to render (see {data}); nothing trained")
        sources.append({"format": "ours", "path": str(data), "weight": float(n)})
        keys.append(key)
    return {"sources": sources, "keys": keys, "generate_s": time.perf_counter() - t0}


def build_held_out(args, work: Path) -> tuple[Path, str, float]:
    """The held-out flying set (folder, key, seconds)."""
    cfg = load_family_config(HELD_OUT_CONFIG)
    key = digest({"config": cfg.model_dump(mode="json"), "n": args.held_out,
                  "size": list(args.plan.size), "spp": args.spp,
                  "seed": args.seed + HELD_OUT_SEED})
    folder = work / "held_out" / key
    t0 = time.perf_counter()
    done = len(Dataset(folder).finished()) if (folder / "dataset.json").is_file() else 0
    print(f"  held-out: {'reused' if done >= args.held_out else 'generating'} "
          f"{args.held_out} flying pairs (seed {args.seed + HELD_OUT_SEED}) in {folder}",
          flush=True)
    made = generate(HELD_OUT_CONFIG, folder, args.held_out, seed=args.seed + HELD_OUT_SEED,
                    spp=args.spp, size=args.plan.size)
    if made["failed"]:
        raise SpecError(f"held-out: {made['failed']} of {args.held_out} flying pairs failed "
                        f"to render (see {folder})")
    return folder, key, time.perf_counter() - t0


# --------------------------------------------------------------------- evaluation
def headline(result: dict, region: str = "auto") -> dict:
    """EPE and bad-2 on ``region``; ``auto``: ``nocc`` where the data set has it, else
    ``all``."""
    regions = result["regions"]
    if region == "auto":
        region = "nocc" if regions.get("nocc", {}).get("n") else "all"
    m = regions[region]
    return {"region": region, "pixels": m["n"], "epe": m["epe"], "bad_2": m["bad_2"]}


def read_json(path: Path, default):
    return json.loads(path.read_text()) if path.is_file() else default


def write_json(path: Path, data) -> None:
    replace_text(path, json.dumps(data, indent=2, default=str) + "\n")


def evaluate_missing(method_of, cache: Path, sets: list[dict], who: str) -> tuple[dict, float]:
    """Headlines of one method on every set, evaluated only where ``cache`` (a JSON file
    keyed by set) lacks them; ``method_of()`` builds the method when one is needed."""
    done = read_json(cache, {})
    method, t0 = None, time.perf_counter()
    for s in sets:
        if s["key"] in done:
            continue
        method = method or method_of()
        print(f"  {who}: evaluating on {s['name']}", flush=True)
        done[s["key"]] = headline(evaluate(method, s["folder"], s["format"]), s["region"])
        write_json(cache, done)
    return {s["name"]: done[s["key"]] for s in sets}, time.perf_counter() - t0


# ----------------------------------------------------------------------- training
def train_run(label: str, corpus: dict, seed: int, args, work: Path, sets: list[dict],
              device: str) -> dict:
    """Train (or reuse) one (corpus, seed) run and evaluate it on every set."""
    keyed = [{"format": s["format"], "path": digest(k), "weight": s["weight"]}
             for s, k in zip(corpus["sources"], corpus["keys"], strict=True)]
    key = digest({"sources": corpus["keys"], "train": train_config(args.plan, keyed, seed)})
    folder = work / "runs" / key
    folder.mkdir(parents=True, exist_ok=True)
    record_path = folder / "run.json"
    record = read_json(record_path, None)
    reused = record is not None
    if reused:
        print(f"  {label} seed {seed}: reused run {key} (trained earlier, "
              f"{record['train_s']:.0f} s)", flush=True)
    else:
        cfg_path = folder / "train.yaml"
        cfg_path.write_text(yaml.safe_dump(train_config(args.plan, corpus["sources"], seed)))
        print(f"  {label} seed {seed}: training {args.plan.steps} steps (run {key})", flush=True)
        t0 = time.perf_counter()
        train(load_train_config(cfg_path), folder / "run")
        rows = [json.loads(x) for x in (folder / "run" / "metrics.jsonl").read_text()
                .splitlines()]
        record = {"key": key, "seed": seed, "steps": args.plan.steps,
                  "train_s": time.perf_counter() - t0, "final_loss": rows[-1]["loss"],
                  "final_train_epe": rows[-1]["epe"]}
        write_json(record_path, record)
    ckpt = folder / "run" / "checkpoints" / "last.pt"
    results, eval_s = evaluate_missing(lambda: ModelMethod(load_model(ckpt, device)),
                                       folder / "evals.json", sets, f"{label} seed {seed}")
    return {**record, "folder": str(folder), "reused": reused,
            "eval_s": eval_s, "held_out_epe": results[sets[0]["name"]]["epe"],
            "results": results}


# ------------------------------------------------------------------------ summary
def spread(values: list[float]) -> dict:
    """Mean, sample standard deviation (None for one value), min and max."""
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else None
    return {"values": values, "n": n, "mean": mean, "sd": sd, "min": min(values),
            "max": max(values)}


def verdict(a: dict, b: dict) -> dict:
    """A against B (two :func:`spread` results of a lower-is-better metric) by
    :data:`RULE`."""
    diff = a["mean"] - b["mean"]
    if a["sd"] is None or b["sd"] is None:
        return {"difference": diff, "noise": None, "verdict": "too few seeds"}
    noise = math.sqrt(a["sd"] ** 2 / a["n"] + b["sd"] ** 2 / b["n"])
    if abs(diff) > 2 * noise:
        word = "A better" if diff < 0 else "B better"
    else:
        word = "no difference above noise"
    return {"difference": diff, "noise": noise, "verdict": word}


def aggregate(sets: list[dict], runs: dict[str, list[dict]], sgbm: dict) -> dict:
    out = {}
    for s in sets:
        name = s["name"]
        row = {"region": sgbm[name]["region"], "SGBM": sgbm[name]}
        for label, rs in runs.items():
            row[label] = {m: spread([r["results"][name][m] for r in rs]) for m in METRICS}
        row["verdict"] = {m: verdict(row["A"][m], row["B"][m]) for m in METRICS}
        out[name] = row
    return out


def print_table(args, corpora: dict, runs: dict, agg: dict) -> None:
    for label, c in corpora.items():
        sets = " ".join(args.sets[label])
        print(f"{label}: {c['spec']}{f' ({sets})' if sets else ''}")
        for r in runs[label]:
            print(f"    seed {r['seed']}: run {r['key']}{' (reused)' if r['reused'] else ''}, "
                  f"trained in {r['train_s']:.0f} s, final loss {r['final_loss']:.3f}, "
                  f"held-out EPE {r['held_out_epe']:.3f}")
    print()
    print("| eval set | region | metric | SGBM | A mean ± sd (min–max) | "
          "B mean ± sd (min–max) | A − B | verdict¹ |")
    print("|---|---|---|---|---|---|---|---|")

    def fmt(v: float | None, m: str) -> str:
        if v is None:
            return "-"
        return f"{v:.2f}" if m == "epe" else f"{100 * v:.1f}"

    for name, row in agg.items():
        for m, title in (("epe", "EPE px"), ("bad_2", "bad-2 %")):
            cells = [f"{fmt(row[c][m]['mean'], m)} ± {fmt(row[c][m]['sd'], m)} "
                     f"({fmt(row[c][m]['min'], m)}–{fmt(row[c][m]['max'], m)})"
                     for c in ("A", "B")]
            v = row["verdict"][m]
            print(f"| {name} | {row['region']} | {title} | {fmt(row['SGBM'][m], m)} | "
                  f"{cells[0]} | {cells[1]} | {fmt(v['difference'], m)} | {v['verdict']} |")
    p = args.plan
    print()
    print(f"Recipe `{args.model}` ({p.model['backbone']}), {p.steps} steps of crops "
          f"{p.crop[0]}x{p.crop[1]} (HxW), {args.n} samples "
          f"of {p.size[0]}x{p.size[1]} at {args.spp} spp per corpus (generation seed "
          f"{args.seed}), training seeds {','.join(map(str, args.seed_list))}; held-out: "
          f"{args.held_out} flying pairs (seed {args.seed + HELD_OUT_SEED}).")
    print(f"¹ A difference counts when {RULE}; otherwise 'no difference above noise'.")


# --------------------------------------------------------------------------- main
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", required=True, help="corpus A: dataset folder, family config, or "
                    "a comma-separated mixture")
    ap.add_argument("--b", required=True, help="corpus B (same forms)")
    ap.add_argument("--set-a", action="append", default=[], metavar="KEY=VALUE",
                    help="edit every family config of corpus A (dotted key, YAML value; "
                    "repeatable)")
    ap.add_argument("--set-b", action="append", default=[], metavar="KEY=VALUE",
                    help="the same for corpus B")
    ap.add_argument("--model", choices=sorted(PLANS), default="full",
                    help="the demo's recipe: full (FULL, default) or quick (QUICK)")
    ap.add_argument("-n", type=int, help="samples generated per corpus (default: the "
                    "plan's training count)")
    ap.add_argument("--size", help="WIDTHxHEIGHT of generated samples (default: the plan's)")
    ap.add_argument("--spp", type=int, help="samples per pixel (default: the plan's)")
    ap.add_argument("--steps", type=int, help="training steps (default: the plan's)")
    ap.add_argument("--seeds", default="0,1", help="training seeds, comma-separated")
    ap.add_argument("--seed", type=int, default=0, help="generation seed of the corpora "
                    "(the held-out set uses seed + 1000)")
    ap.add_argument("--held-out", type=int, help="held-out flying pairs (default: the "
                    "plan's val_count)")
    ap.add_argument("--real", action="append", default=[], metavar="DIR[:FORMAT]")
    ap.add_argument("--work", type=Path, help="keep corpora and runs here (resumable, "
                    "shared between invocations); default: a temporary folder, removed")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "data_value.json")
    args = ap.parse_args()
    try:
        plan = PLANS[args.model]
        if args.steps is not None:
            plan = dataclasses.replace(plan, steps=args.steps)
        if args.size is not None:
            size = parse_size(args.size, "96x64")
            plan = dataclasses.replace(plan, size=size, crop=fit_crop(plan.crop, size))
        args.plan = plan
        args.n = sum(plan.train_counts.values()) if args.n is None else args.n
        args.spp = plan.spp if args.spp is None else args.spp
        args.held_out = plan.val_count if args.held_out is None else args.held_out
        args.seed_list = parse_seeds(args.seeds)
        check_output_file(args.out)
        if not 0 <= args.seed < 2**31 - HELD_OUT_SEED:
            raise SpecError(f"--seed {args.seed}: must lie in 0 .. 2**31 - {HELD_OUT_SEED + 1}")
        if min(args.n, plan.steps, args.spp, args.held_out) < 1:
            raise SpecError("-n, --steps, --spp and --held-out must be >= 1")
        real = [{"name": BUILTIN_NAME, "format": "builtin", "folder": None,
                 "region": "auto", "key": "builtin"}]
        for text in args.real:
            folder, fmt = parse_real(text)
            real.append({"name": f"{REAL_NAMES.get(fmt, fmt)} ({folder.name})", "format": fmt,
                         "folder": folder, "region": "auto", "key": f"{fmt}:{folder}"})
        args.sets = {"A": args.set_a, "B": args.set_b}
        parts = {label: corpus_parts(getattr(args, label.lower()), f"--{label.lower()}",
                                     args.sets[label], f"--set-{label.lower()}")
                 for label in ("A", "B")}
        with tempfile.TemporaryDirectory() as tmp:
            work = (args.work or Path(tmp)).absolute()
            report = run(args, parts, real, work)
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, report)
    print(f"wrote {args.out}")
    return 0


def run(args, parts: dict[str, list[dict]], real: list[dict], work: Path) -> dict:
    device = "cuda" if torch.cuda.is_available() else "cpu"
    t0 = time.perf_counter()
    corpora = {}
    for label in ("A", "B"):
        built = build_corpus(label, parts[label], args, work)
        corpora[label] = {"spec": getattr(args, label.lower()), "overrides": args.sets[label],
                          **built}
    held_out, held_key, held_s = build_held_out(args, work)
    sets = [{"name": f"held-out synthetic (flying, {args.held_out} pairs)", "format": "ours",
             "folder": held_out, "region": "all", "key": f"held_out:{held_key}"}, *real]
    runs = {label: [train_run(label, corpora[label], seed, args, work, sets, device)
                    for seed in args.seed_list] for label in ("A", "B")}
    sgbm_method = SGBMMethod()
    sgbm, sgbm_s = evaluate_missing(lambda: sgbm_method, work / "sgbm.json", sets, "SGBM")
    agg = aggregate(sets, runs, sgbm)
    print_table(args, corpora, runs, agg)
    p = args.plan
    meta = {"command": sys.argv, "plan": {**dataclasses.asdict(p), "name": args.model},
            "n": args.n, "size": list(p.size), "spp": args.spp, "steps": p.steps,
            "seeds": args.seed_list, "generation_seed": args.seed,
            "held_out": {"n": args.held_out, "seed": args.seed + HELD_OUT_SEED,
                         "config": str(HELD_OUT_CONFIG), "folder": str(held_out)},
            "real": {s["name"]: str(s["folder"]) for s in real if s["folder"] is not None},
            "work": str(work), "device": device, "threads": torch.get_num_threads(),
            "cpus": os.cpu_count(), "sgbm": sgbm_method.describe(), "rule": RULE,
            "wall_s": time.perf_counter() - t0,
            "stages": {"generate_s": {**{label: c["generate_s"] for label, c in corpora.items()},
                                      "held_out": held_s},
                       "runs": {f"{label} seed {r['seed']}": {
                           "train_s": r["train_s"], "eval_s": r["eval_s"],
                           "reused": r["reused"]} for label, rs in runs.items() for r in rs},
                       "sgbm_eval_s": sgbm_s}}
    for c in corpora.values():
        c.pop("keys")
    return {"meta": meta, "corpora": corpora, "runs": runs, "sgbm": sgbm, "aggregate": agg}


if __name__ == "__main__":
    sys.exit(main())
