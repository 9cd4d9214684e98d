"""Benchmark: the value of a training corpus, measured on real stereo pairs.

Trains the same small MoCha-V2 (``mocha-synth demo``'s models: ``--model quick``, the
tiny test backbone, or ``full``, mobilenetv2_100) for the same ``--steps`` with the same
seed on two corpora, ``--a`` and ``--b``, and evaluates both, beside OpenCV SGBM, on the
built-in real Middlebury 2014 Motorcycle pair and on every ``--real DIR[:FORMAT]``
folder. A corpus is a dataset folder (``generate`` output), a family config to generate
``-n`` samples of at ``--size``, or a comma-separated mixture of either (``-n`` split
evenly between the generated parts, weighted by their sample counts in training). The
table gives EPE and bad-2 (pixels off by more than 2) on non-occluded pixels where the
data set knows occlusion (region ``nocc``), else on all valid pixels (the built-in pair
ships no occlusion mask).

    python bench/data_value.py --a configs/families/flying.yaml \\
        --b configs/families/flying.yaml,configs/families/indoor.yaml,configs/families/street.yaml

Defaults (8 samples of 96x64 at 4 spp, 20 steps, the quick model) run in minutes on a
CPU and show only that the pipeline works: a model this small trained this briefly
learns little. Use ``--model full``, hundreds of samples and thousands of steps (on a
GPU) for a comparison that means something.
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead
# (bench/train.py would otherwise shadow the train package).
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import json
import os
import tempfile
import time

import torch
import yaml

from render.api import generate
from render.corpus.dataset import Dataset
from scenes.errors import SpecError
from scenes.families import load_family_config
from train.config import load_train_config
from train.demo import FULL, QUICK, REAL_NAMES
from train.evaluate import ModelMethod, SGBMMethod, evaluate, load_model, parse_real
from train.loop import train

REPO = Path(__file__).resolve().parents[1]
MODELS = {"quick": QUICK.model, "full": FULL.model}


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` -> (width, height)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SpecError(f"--size {text}: expected WIDTHxHEIGHT, e.g. 96x64") from None
    if w < 32 or h < 32:
        raise SpecError(f"--size {text}: width and height must be >= 32")
    return w, h


def corpus_parts(spec: str, flag: str) -> list[tuple[str, Path]]:
    """(kind, path) of each part of a corpus spec: ``folder`` (a dataset folder) or
    ``config`` (a family config, checked here)."""
    parts = []
    for item in spec.split(","):
        path = Path(item).absolute()
        if (path / "dataset.json").is_file():
            parts.append(("folder", path))
        elif path.is_file():
            load_family_config(path)  # a bad config is one error naming it, before any work
            parts.append(("config", path))
        else:
            raise SpecError(f"{flag} {item}: neither a dataset folder (with dataset.json) "
                            f"nor a family config file")
    return parts


def build_corpus(label: str, spec: str, flag: str, args, work: Path) -> dict:
    """Generate the config parts of a corpus (resumable) and return its training sources."""
    parts = corpus_parts(spec, flag)
    generated = [p for kind, p in parts if kind == "config"]
    counts = [args.n // len(generated) + (k < args.n % len(generated))
              for k in range(len(generated))] if generated else []
    sources, t0 = [], time.perf_counter()
    for kind, path in parts:
        if kind == "folder":
            n = len(Dataset(path).finished())
            if n < 1:
                raise SpecError(f"{flag} {path}: the dataset holds no finished sample")
            sources.append({"format": "ours", "path": str(path), "weight": float(n)})
            continue
        n = counts[generated.index(path)]
        if n < 1:
            raise SpecError(f"-n {args.n}: fewer samples than generated parts of {flag}")
        out = work / label / f"{len(sources)}_{path.stem}"
        print(f"  {label}: generating {n} samples of {path.name} at {args.size[0]}x"
              f"{args.size[1]}", flush=True)
        generate(path, out, n, seed=args.seed, spp=args.spp, size=args.size)
        sources.append({"format": "ours", "path": str(out), "weight": float(n)})
    return {"spec": spec, "sources": sources, "generate_s": time.perf_counter() - t0}


def train_on(label: str, corpus: dict, args, work: Path) -> dict:
    """Train the benchmark's model on one corpus (resumable); its checkpoint and loss."""
    h, w = args.size[1], args.size[0]
    cfg = {"model": MODELS[args.model],
           "data": {"train": corpus["sources"], "crop": [h // 32 * 32, w // 32 * 32]},
           "optim": {"steps": args.steps, "batch_size": 2, "lr": 4e-4},
           "log_every": 1, "ckpt_every": args.steps, "seed": args.seed}
    run = work / label / "run"
    run.mkdir(parents=True, exist_ok=True)
    path = work / label / "train.yaml"
    path.write_text(yaml.safe_dump(cfg))
    print(f"  {label}: training {args.steps} steps", flush=True)
    t0 = time.perf_counter()
    train(load_train_config(path), run)
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    return {"checkpoint": run / "checkpoints" / "last.pt", "train_s": time.perf_counter() - t0,
            "final_loss": rows[-1]["loss"], "final_train_epe": rows[-1]["epe"]}


def headline(result: dict) -> dict:
    """EPE and bad-2 on ``nocc`` where the data set has it, else on ``all``."""
    regions = result["regions"]
    region = "nocc" if regions.get("nocc", {}).get("n") else "all"
    m = regions[region]
    return {"region": region, "pixels": m["n"], "epe": m["epe"], "bad_2": m["bad_2"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", required=True, help="corpus A: dataset folder, family config, or "
                    "a comma-separated mixture")
    ap.add_argument("--b", required=True, help="corpus B (same forms)")
    ap.add_argument("-n", type=int, default=8, help="samples generated per corpus")
    ap.add_argument("--size", default="96x64", help="WIDTHxHEIGHT of generated samples")
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="generation and training seed")
    ap.add_argument("--model", choices=sorted(MODELS), default="quick")
    ap.add_argument("--real", action="append", default=[], metavar="DIR[:FORMAT]")
    ap.add_argument("--work", type=Path, help="keep corpora and runs here (resumable); "
                    "default: a temporary folder, removed")
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "data_value.json")
    args = ap.parse_args()
    try:
        args.size = parse_size(args.size)
        if args.n < 1 or args.steps < 1 or args.spp < 1:
            raise SpecError("-n, --steps and --spp must be >= 1")
        real = [("Middlebury 2014 Motorcycle (built in)", "builtin", None)]
        for text in args.real:
            folder, fmt = parse_real(text)
            real.append((f"{REAL_NAMES.get(fmt, fmt)} ({folder.name})", fmt, folder))
        for flag in ("--a", "--b"):
            corpus_parts(getattr(args, flag[2:]), flag)
        with tempfile.TemporaryDirectory() as tmp:
            work = (args.work or Path(tmp)).absolute()
            report = run(args, real, work)
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2, default=str) + "\n")
    print(f"wrote {args.out}")
    return 0


def run(args, real: list[tuple[str, str, Path | None]], work: Path) -> dict:
    device = "cuda" if torch.cuda.is_available() else "cpu"
    corpora = {}
    for label, flag in (("A", "--a"), ("B", "--b")):
        corpus = build_corpus(label, getattr(args, flag[2:]), flag, args, work)
        corpus.update(train_on(label, corpus, args, work))
        corpora[label] = corpus
    methods = {"SGBM": SGBMMethod()}
    methods.update({label: ModelMethod(load_model(c["checkpoint"], device))
                    for label, c in corpora.items()})
    results = {}
    for name, fmt, folder in real:
        print(f"  evaluating on {name}", flush=True)
        results[name] = {m: headline(evaluate(method, folder, fmt))
                         for m, method in methods.items()}
    print_table(args, corpora, results)
    meta = {"real": {name: str(folder) for name, _, folder in real if folder is not None},
            "size": list(args.size), "n": args.n, "spp": args.spp, "steps": args.steps,
            "seed": args.seed, "model": MODELS[args.model], "device": device,
            "threads": torch.get_num_threads(), "cpus": os.cpu_count(),
            "sgbm": methods["SGBM"].describe()}
    for c in corpora.values():
        c.pop("checkpoint")
    return {"meta": meta, "corpora": corpora, "results": results}


def print_table(args, corpora: dict, results: dict) -> None:
    for label, c in corpora.items():
        print(f"{label}: {c['spec']} (generated in {c['generate_s']:.0f} s, trained in "
              f"{c['train_s']:.0f} s, final loss {c['final_loss']:.3f}, train EPE "
              f"{c['final_train_epe']:.3f})")
    methods = ["SGBM", *corpora]
    head = f"{'real set':<44} {'region':<6} " + " ".join(
        f"{m + ' EPE':>9} {m + ' bad2%':>10}" for m in methods)
    print(head)
    print("-" * len(head))
    for name, res in results.items():
        cells = " ".join(f"{res[m]['epe']:>9.2f} {100 * res[m]['bad_2']:>10.1f}"
                         for m in methods)
        print(f"{name[:44]:<44} {res['SGBM']['region']:<6} {cells}")
    print(f"{args.steps} steps, {args.n} samples of {args.size[0]}x{args.size[1]} per corpus, "
          f"model {args.model}, seed {args.seed}")


if __name__ == "__main__":
    sys.exit(main())
