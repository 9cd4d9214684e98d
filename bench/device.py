"""GPU check: render, train (AMP bf16 and fp16), torchrun and evaluate on one CUDA GPU.

One command that fits in ``--budget-s`` (default 480 s) on one CUDA device and runs,
each stage timed and recorded on its own (a stage that fails keeps its error and
traceback in the JSON; the other stages still run and keep their numbers):

1. ``render``: the same ``--pairs`` scenes of ``configs/families/flying.yaml`` (seed 0,
   ``--size``, the config's 16 spp and OIDN denoising) through the real ``generate``
   path, once with Mitsuba's ``llvm_ad_rgb`` and once with ``cuda_ad_rgb``, each in its
   own process (a variant is chosen once per process: ``MOCHA_SYNTH_VARIANT``,
   :mod:`render.mitsuba.env`). The first of those pairs is rendered once before, into a
   folder of its own and outside the clock, so neither pays for compiling its kernels.
   pairs/s is the whole pipeline (scene, images, exact ground truth, denoising, writing)
   and the ratio is cuda / llvm.
2. ``train``: the paper's network (``mocha.MoChaConfig()`` defaults: the
   ``tf_efficientnetv2_l`` backbone, 22 update iterations; random weights unless
   ``--weights`` gives a timm checkpoint file, which also freezes the backbone) through
   the project's ``train()`` loop, batch 2, crop the largest multiple of 32 of
   ``--size``, on the rendered corpus (the cuda one where both exist), or on random
   image pairs with a constant disparity each where no corpus was rendered, with
   ``amp: bf16`` and then ``amp: fp16``. Each run trains ``--train-steps`` steps unless
   that would overrun its share of the budget: it first trains 10 steps (half the steps
   where fewer than 20 are asked for), estimates the time per step and resumes the same
   run (from its checkpoint) up to the steps that fit. steps/s is the median, over the
   steps after the first two, of the loop's own per-step rate (``metrics.jsonl``
   ``samples_per_s`` / batch: forward, loss, backward and optimiser step; data loading
   excluded); wall steps/s is the steps over the whole time of the run (model build,
   data, checkpoints included); peak memory is ``torch.cuda.max_memory_allocated``.
3. ``torchrun``: ``torchrun --standalone --nproc_per_node 1 -m train.cli train CONFIG
   --out RUN`` for 5 steps (``python -m torch.distributed.run`` where no ``torchrun``
   sits beside this Python): its exit code and ``RUN/ranks/rank0.json``. With one
   process ``train/distributed.py`` joins no process group, so this checks the launch
   path, not DDP.
4. ``eval``: the bf16 run's checkpoint (the fp16 one where bf16 failed) and OpenCV SGBM
   on the built-in Middlebury 2014 Motorcycle pair (``evaluate(..., "builtin")``): EPE
   and bad-2 on all valid pixels.

Prints one table (stage, what, figure) and writes JSON (``--out``) with the device,
torch and CUDA versions and every stage, after each stage (a run cut short keeps the
stages done). Exit code 0 when no stage failed, 1 when one did, 2 for a bad argument
or no CUDA device (one ``error:`` line, nothing written).

    python bench/device.py [--out bench/results/device.json] [--budget-s 480]
        [--train-steps 300] [--size 320x240] [--pairs 4] [--weights FILE]
        [--skip render,train,torchrun,eval] [--work NEW_DIR]
    python bench/device.py --cpu-check     # the same stages at toy size on the CPU

``--cpu-check`` hides any GPU (``CUDA_VISIBLE_DEVICES=``) and runs the same stages at
toy size: 2 pairs of 64x48 at 4 spp with llvm alone (cuda: skipped), the demo's quick
model (``train.recipe.QUICK``) for 2 steps per run, whose bf16 and fp16 runs train in
fp32 (``amp: off``: the loop ignores AMP on the CPU), and 2 torchrun steps. Its table
names every such CPU fallback; it proves the plumbing, not the GPU (about a minute on
2 cores).

On a device machine. The script needs the repository and, beside the machine's own
CUDA build of torch (never replace it) with timm, numpy, scipy, scikit-image and
opencv-python-headless, the project's other dependencies; install them there first
(``pip install --no-index --find-links WHEELS ...`` from wheels copied along where the
machine has no network), not ``pip install -e .``, which would pin torch and numpy::

    pip install "mitsuba==3.9.*" "drjit==1.5.*" trimesh manifold3d pydantic OpenEXR \\
        pyyaml pillow rich tensorboard matplotlib pyoidn
    python bench/device.py

Each stage imports what it needs when it starts: a missing package fails that stage
with the import error recorded, not the script. ``llvm_ad_rgb`` also needs libLLVM >= 17
on the machine (``apt-get install libllvm19``); without it the llvm render fails and
the ratio is missing.
"""

from __future__ import annotations

import sys
from pathlib import Path

# Run as a script, this folder is sys.path[0]: import the project's packages instead
# (bench/train.py would otherwise shadow the train package, also in child processes).
sys.path[0] = str(Path(__file__).resolve().parents[1])

import argparse
import gc
import json
import os
import platform
import re
import statistics
import subprocess
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from bench.arguments import parse_size
from render.paths import check_output_file, check_output_folder, replace_text
from scenes.errors import SpecError

REPO = Path(__file__).resolve().parents[1]
FAMILY = REPO / "configs" / "families" / "flying.yaml"
STAGES = ("render", "train", "torchrun", "eval")
VARIANTS = ("llvm_ad_rgb", "cuda_ad_rgb")
AMPS = ("bf16", "fp16")
BATCH = 2
#: Steps of a training run before its time per step is estimated (and of the cap).
PROBE_STEPS = 10
#: Leading steps of a run left out of its steps/s (allocator and cuDNN warm-up).
SETTLE_STEPS = 2
#: Seconds kept back from training for each later stage that runs.
RESERVE_S = {"torchrun": 60.0, "eval": 30.0}
#: Wall-clock limit of one child process (render variant, torchrun), seconds; a child
#: also stops where the budget ends, but is given at least MIN_CHILD_S.
CHILD_TIMEOUT_S = 300
MIN_CHILD_S = 30
#: A Python exception line, e.g. ``ImportError: ...`` (:func:`error_line`).
EXCEPTION_LINE = re.compile(r"[\w.]*(Error|Exception|Interrupt)\b.*:")


@dataclass(frozen=True)
class Plan:
    """What one invocation runs: sizes in pixels, counts, and the model's fields."""

    cpu: bool
    size: tuple[int, int]  # (width, height) of the rendered pairs
    pairs: int
    spp: int | None  # None: the family config's
    steps: int  # per training run
    torchrun_steps: int
    workers: int  # data-loader processes
    model: dict  # MoChaConfig fields ({}: the paper's defaults)
    budget_s: float
    skip: tuple[str, ...] = field(default=())

    @property
    def crop(self) -> tuple[int, int]:
        """(height, width) training crop: the largest multiples of 32 inside the pairs."""
        return self.size[1] // 32 * 32, self.size[0] // 32 * 32


class StageError(RuntimeError):
    """A stage's failure with a one-line message and, in ``log``, a child's output."""

    def __init__(self, message: str, log: str = ""):
        super().__init__(message)
        self.log = log


def attempt(fn, *args) -> dict:
    """``{"status": "ok", **fn(*args)}``, or ``{"status": "failed", "error": <one line>,
    "traceback": ...}`` when it raises; ``seconds`` (wall) either way."""
    t0 = time.perf_counter()
    try:
        out = {"status": "ok", **fn(*args)}
    except Exception as exc:  # recorded: the next stages still run
        out = {"status": "failed", "error": one_line(exc),
               "traceback": getattr(exc, "log", "") or traceback.format_exc()}
    out["seconds"] = time.perf_counter() - t0
    return out


def one_line(exc: Exception) -> str:
    """The first line of an exception, after its type (a :class:`StageError` is ours)."""
    text = str(exc).strip().splitlines()
    message = text[0] if text else ""
    return message if isinstance(exc, StageError) else f"{type(exc).__name__}: {message}"


def tail(text: str, lines: int = 30) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])


def error_line(stderr: str) -> str:
    """The line of a child's stderr that says what went wrong: the last ``error: ...``
    line (the CLI's, or this script's child's), else the last Python exception line
    other than torchrun's own ``ChildFailedError``, else the last line."""
    lines = [x.strip() for x in stderr.splitlines() if x.strip()]
    for pick in (lambda x: x.startswith("error: "),
                 lambda x: EXCEPTION_LINE.match(x) and "ChildFailedError" not in x):
        found = [x for x in lines if pick(x)]
        if found:
            return found[-1].removeprefix("error: ")
    return lines[-1] if lines else "(no output)"


# ---------------------------------------------------------------- render


def render_corpus(variant: str, out: str, pairs: int, width: int, height: int,
                  spp: int | None) -> dict:
    """In a child process with ``MOCHA_SYNTH_VARIANT=variant``: the first pair (seed 0)
    once into a folder of its own as a warm-up (its kernels compiled, outside the clock),
    then ``pairs`` pairs (seed 0) timed, through ``render.api.generate``."""
    from render.api import generate
    from render.corpus.dataset import Dataset
    from render.mitsuba.env import choose_variant, mitsuba

    def run(folder: Path, n: int, seed: int) -> float:
        t0 = time.perf_counter()
        counts = generate(FAMILY, folder, n, seed=seed, spp=spp, size=(width, height))
        seconds = time.perf_counter() - t0
        if counts["failed"]:
            bad = [e for e in Dataset(folder).read_manifest() if e["status"] == "failed"]
            raise StageError(f"{counts['failed']} of {n} samples failed: {bad[0]['error']}")
        return seconds

    warm = run(Path(out) / "warm", 1, 0)
    wall = run(Path(out) / "corpus", pairs, 0)
    choice = choose_variant()  # made once, before drjit was first imported
    if choice.variant != variant:
        raise StageError(f"rendered with {choice.variant}, not {variant} ({choice.reason})")
    return {"variant": choice.variant, "mitsuba": mitsuba().__version__, "pairs": pairs,
            "wall_s": wall, "pairs_per_s": pairs / wall, "warm_up_pair_s": warm,
            "corpus": str(Path(out) / "corpus")}


def render_variant(plan: Plan, variant: str, out: Path, timeout: float) -> dict:
    """:func:`render_corpus` in a fresh process of this script (its variant set there),
    stopped after ``timeout`` seconds."""
    spec = {"variant": variant, "out": str(out), "pairs": plan.pairs,
            "width": plan.size[0], "height": plan.size[1], "spp": plan.spp}
    res = subprocess.run([sys.executable, __file__, "--render-child", json.dumps(spec)],
                         capture_output=True, text=True, timeout=timeout, cwd=REPO,
                         env={**os.environ, "MOCHA_SYNTH_VARIANT": variant}, check=False)
    if res.returncode != 0:
        raise StageError(f"exit code {res.returncode}: {error_line(res.stderr)}",
                         tail(res.stderr))
    return json.loads(res.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- train


def random_pairs(folder: Path, n: int, size: tuple[int, int], seed: int = 0) -> Path:
    """``n`` pairs of uniform random RGB images in the SceneFlow layout (format
    ``sceneflow``): each right image is its left one shifted by a constant disparity
    of 4 to 32 px (``x1 = x0 - d``), the disparity map that constant."""
    from render.io import write_pfm, write_png_rgb

    rng = np.random.default_rng(seed)
    width, height = size
    frames, disps = folder / "frames_finalpass" / "TRAIN" / "random", folder / "disparity"
    for view in ("left", "right"):
        (frames / view).mkdir(parents=True, exist_ok=True)
    (disps / "TRAIN" / "random" / "left").mkdir(parents=True, exist_ok=True)
    for i in range(n):
        d = int(rng.integers(4, 33))
        left = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
        write_png_rgb(frames / "left" / f"{i:04d}.png", left)
        write_png_rgb(frames / "right" / f"{i:04d}.png", np.roll(left, -d, axis=1))
        write_pfm(disps / "TRAIN" / "random" / "left" / f"{i:04d}.pfm",
                  np.full((height, width), d, np.float32))
    return folder


def train_config(plan: Plan, source: dict, amp: str, steps: int, path: Path) -> Path:
    """Write the training YAML of one run (batch 2, one epoch of ``steps`` batches, a
    metrics line every step, a checkpoint at the end) to ``path``."""
    import yaml

    cfg = {"model": plan.model,
           "data": {"train": [source], "crop": list(plan.crop),
                    "samples_per_epoch": steps * BATCH},
           "optim": {"steps": steps, "batch_size": BATCH},
           "amp": "off" if plan.cpu else amp, "seed": 0, "log_every": 1,
           "ckpt_every": steps, "workers": plan.workers}
    path.write_text(yaml.safe_dump(cfg))
    return path


def metrics(run: Path) -> list[dict]:
    return [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]


def train_run(plan: Plan, source: dict, amp: str, cap_s: float, run: Path) -> dict:
    """One run of ``train()``: :data:`PROBE_STEPS` steps, then resumed up to the steps
    that fit in ``cap_s`` seconds (at most ``plan.steps``)."""
    from train.config import load_train_config
    from train.loop import train

    cfg = load_train_config(train_config(plan, source, amp, plan.steps,
                                         run.with_suffix(".yaml")))
    if not plan.cpu:
        torch.cuda.reset_peak_memory_stats()
    try:
        t0 = time.perf_counter()
        probe = min(PROBE_STEPS, max(1, plan.steps // 2))
        train(cfg, run, stop_at=probe)
        probe_s = time.perf_counter() - t0
        step_s = [BATCH / r["samples_per_s"] for r in metrics(run)]
        per_step = statistics.median(step_s[SETTLE_STEPS:] or step_s)
        # the resumed part pays the probe's overhead (model build, data, checkpoint) again
        fit = probe + int((cap_s - 2 * probe_s + sum(step_s)) / per_step)
        stop = max(probe, min(plan.steps, fit))
        if stop > probe:
            train(cfg, run, stop_at=stop)
        wall = time.perf_counter() - t0
        rows = metrics(run)
        steady = [BATCH / r["samples_per_s"] for r in rows if r["step"] > SETTLE_STEPS]
        median = statistics.median(steady or [BATCH / r["samples_per_s"] for r in rows])
        out = {"amp": "off (CPU)" if plan.cpu else amp,
               "precision": "fp32 on CPU" if plan.cpu else
               {"bf16": "bfloat16 autocast", "fp16": "float16 autocast + GradScaler"}[amp],
               "steps": rows[-1]["step"], "requested_steps": plan.steps,
               "capped": rows[-1]["step"] < plan.steps, "cap_s": cap_s,
               "steps_per_s": 1.0 / median, "samples_per_s": BATCH / median,
               "wall_s": wall, "wall_steps_per_s": rows[-1]["step"] / wall,
               "final_loss": rows[-1]["loss"], "checkpoint": str(run / "checkpoints" / "last.pt"),
               "peak_memory_mib": None if plan.cpu else torch.cuda.max_memory_allocated() / 2**20}
    finally:  # also after an out-of-memory error, so that the next run starts clean
        gc.collect()
        if not plan.cpu:
            torch.cuda.empty_cache()
    return out


# ---------------------------------------------------------------- torchrun


def torchrun_command() -> list[str]:
    """``torchrun`` beside this Python, else ``python -m torch.distributed.run``."""
    exe = Path(sys.executable).with_name("torchrun")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "torch.distributed.run"]


def torchrun_train(plan: Plan, source: dict, work: Path, timeout: float) -> dict:
    """A short ``train.cli train`` under ``torchrun --nproc_per_node 1``, stopped after
    ``timeout`` seconds."""
    config = train_config(plan, source, AMPS[0], plan.torchrun_steps, work / "torchrun.yaml")
    run = work / "torchrun"
    cmd = [*torchrun_command(), "--standalone", "--nproc_per_node", "1", "-m", "train.cli",
           "train", str(config), "--out", str(run)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                         cwd=REPO, env=env, check=False)
    if res.returncode != 0:
        raise StageError(f"exit code {res.returncode}: {error_line(res.stderr)}",
                         tail(res.stderr))
    rank0 = run / "ranks" / "rank0.json"
    if not rank0.is_file():
        raise StageError(f"exit code 0 but no {rank0}", tail(res.stdout + res.stderr))
    info = json.loads(rank0.read_text())
    if info["step"] != plan.torchrun_steps:
        raise StageError(f"rank 0 stopped at step {info['step']}, not {plan.torchrun_steps}")
    return {"command": " ".join(cmd), "exit_code": 0, "rank0": str(rank0), "steps": info["step"],
            "parameters_sha256": info["parameters_sha256"],
            "amp": "off (CPU)" if plan.cpu else AMPS[0],
            "note": "1 process: no process group, no DDP (train/distributed.py)"}


# ---------------------------------------------------------------- eval


def builtin_scores(method) -> dict:
    """EPE and bad-2 of ``method`` on the built-in Motorcycle pair, all valid pixels."""
    from train.evaluate import evaluate

    m = evaluate(method, None, "builtin")["regions"]["all"]
    return {"pixels": m["n"], "epe": m["epe"], "bad_2": m["bad_2"]}


def eval_model(checkpoint: str, device: str) -> dict:
    from train.evaluate import ModelMethod, load_model

    model = load_model(Path(checkpoint), device)
    return {"checkpoint": checkpoint, "device": device,
            "parameters": sum(p.numel() for p in model.parameters()),
            **builtin_scores(ModelMethod(model))}


def eval_sgbm() -> dict:
    from train.evaluate import SGBMMethod

    return builtin_scores(SGBMMethod())


# ---------------------------------------------------------------- the stages


class Bench:
    """The stages of one invocation, their shared work folder and the JSON report."""

    def __init__(self, plan: Plan, work: Path, out: Path, report: dict):
        self.plan, self.work, self.out, self.report = plan, work, out, report
        self.deadline = time.perf_counter() + plan.budget_s
        self.source: dict | None = None

    def stage(self, name: str) -> None:
        """Run stage ``name`` (or record it skipped) and rewrite the JSON."""
        if name in self.plan.skip:
            result = {"status": "skipped", "reason": "--skip", "seconds": 0.0, "parts": {}}
        else:
            print(f"  {name} ...", flush=True)
            result = attempt(getattr(self, name))
            if any(p["status"] == "failed" for p in result.get("parts", {}).values()):
                result["status"] = "failed"
        self.report["stages"][name] = result
        self.report["failed"] = [
            f"{s}{'/' + p if p else ''}: {r['error']}"
            for s, stage in self.report["stages"].items()
            for p, r in [("", stage), *stage.get("parts", {}).items()] if "error" in r]
        write_json(self.out, self.report)

    def render(self) -> dict:
        parts = {}
        for variant in VARIANTS:
            if variant.startswith("cuda") and self.plan.cpu:
                parts[variant] = {"status": "skipped", "reason": "no GPU: --cpu-check"}
            else:
                parts[variant] = attempt(render_variant, self.plan, variant,
                                         self.work / variant, self.child_timeout())
        out = {"family": str(FAMILY.relative_to(REPO)), "pairs": self.plan.pairs,
               "size": list(self.plan.size), "spp": self.plan.spp or "config", "parts": parts}
        if all(p["status"] == "ok" for p in parts.values()):
            out["cuda_vs_llvm"] = (parts["cuda_ad_rgb"]["pairs_per_s"]
                                   / parts["llvm_ad_rgb"]["pairs_per_s"])
        return out

    def training_source(self) -> dict:
        """The rendered corpus (cuda's first), else random pairs written once."""
        if self.source is None:
            parts = self.report["stages"].get("render", {}).get("parts", {})
            done = [p for v in reversed(VARIANTS) if (p := parts.get(v, {})).get("status")
                    == "ok"]
            if done:
                self.source = {"format": "ours", "path": done[0]["corpus"],
                               "what": f"rendered corpus ({done[0]['variant']}, "
                                       f"{self.plan.pairs} pairs)"}
            else:
                why = self.report["stages"].get("render", {}).get("status", "skipped")
                self.source = {"format": "sceneflow",
                               "path": str(random_pairs(self.work / "random",
                                                        max(self.plan.pairs, BATCH),
                                                        self.plan.size)),
                               "what": f"random image pairs (render stage {why})"}
        return {"format": self.source["format"], "path": self.source["path"]}

    def child_timeout(self) -> float:
        """Seconds a child process may take: what is left of the budget, at least
        :data:`MIN_CHILD_S`, at most :data:`CHILD_TIMEOUT_S`."""
        return min(CHILD_TIMEOUT_S, max(MIN_CHILD_S, self.deadline - time.perf_counter()))

    def reserve_s(self) -> float:
        return sum(s for name, s in RESERVE_S.items() if name not in self.plan.skip)

    def train(self) -> dict:
        source = self.training_source()
        parts = {}
        for k, amp in enumerate(AMPS):
            cap = (self.deadline - time.perf_counter() - self.reserve_s()) / (len(AMPS) - k)
            parts[amp] = attempt(train_run, self.plan, source, amp, cap,
                                 self.work / f"train_{amp}")
        return {"data": self.source["what"], "model": model_summary(self.plan),
                "batch": BATCH, "crop": list(self.plan.crop), "parts": parts}

    def torchrun(self) -> dict:
        source = self.training_source()
        return {"data": self.source["what"],
                "parts": {"nproc 1": attempt(torchrun_train, self.plan, source, self.work,
                                             self.child_timeout())}}

    def eval(self) -> dict:
        runs = self.report["stages"].get("train", {}).get("parts", {})
        done = [(amp, runs[amp]) for amp in AMPS if runs.get(amp, {}).get("status") == "ok"]
        if done:
            amp, run = done[0]
            model = attempt(eval_model, run["checkpoint"], "cpu" if self.plan.cpu else "cuda")
            model["trained"] = f"{amp} run, {run['steps']} steps"
        else:
            model = {"status": "skipped", "reason": "no checkpoint (train stage "
                     f"{self.report['stages'].get('train', {}).get('status', 'skipped')})"}
        return {"data": "Middlebury 2014 Motorcycle (built in, 741x500)",
                "parts": {"MoCha-V2": model, "SGBM": attempt(eval_sgbm)}}


def model_summary(plan: Plan) -> dict:
    from mocha import MoChaConfig

    cfg = MoChaConfig.model_validate(plan.model)
    return {"backbone": cfg.backbone, "backbone_weights": cfg.backbone_weights or "random init",
            "train_iters": cfg.train_iters, "valid_iters": cfg.valid_iters,
            "max_disp": cfg.max_disp, "fields": plan.model}


# ---------------------------------------------------------------- table, JSON


def figure(stage: str, part: dict) -> str:
    """The figure column of one part of a stage."""
    if part["status"] == "skipped":
        return f"skipped ({part['reason']})"
    if part["status"] == "failed":
        return f"FAILED: {part['error']}"
    if stage == "render":
        return (f"{part['pairs_per_s']:.3f} pairs/s ({part['wall_s']:.1f} s; warm-up pair "
                f"{part['warm_up_pair_s']:.1f} s)")
    if stage == "train":
        peak = ("peak GPU memory n/a (CPU)" if part["peak_memory_mib"] is None
                else f"peak {part['peak_memory_mib'] / 1024:.2f} GiB")
        capped = f" (capped from {part['requested_steps']})" if part["capped"] else ""
        return (f"{part['steps']} steps{capped}: {part['steps_per_s']:.2f} steps/s, "
                f"{part['samples_per_s']:.2f} samples/s (wall {part['wall_steps_per_s']:.2f}"
                f" steps/s), {peak}, loss {part['final_loss']:.3f}")
    if stage == "torchrun":
        return f"exit 0, ranks/rank0.json at step {part['steps']}; {part['note']}"
    return f"EPE {part['epe']:.2f} px, bad-2 {100 * part['bad_2']:.1f} %"


def table(report: dict) -> str:
    """Rows (stage, what, figure) of every stage and part."""
    plan = report["plan"]
    rows = []
    for name, stage in report["stages"].items():
        if stage["status"] == "skipped":
            rows.append((name, "", f"skipped ({stage['reason']})"))
            continue
        if "parts" not in stage:  # the stage itself failed before its parts
            rows.append((name, "", f"FAILED: {stage['error']}"))
            continue
        if "data" in stage:
            rows.append((name, "data", stage["data"]))
        if "model" in stage:
            m = stage["model"]
            rows.append((name, "model", f"{m['backbone']} ({m['backbone_weights']}), "
                         f"{m['train_iters']} iterations, batch {stage['batch']}, crop "
                         f"{stage['crop'][1]}x{stage['crop'][0]}"))
        for part_name, part in stage["parts"].items():
            what = part_name
            if name == "render":
                what = (f"{part_name}: {plan['pairs']} flying pairs "
                        f"{plan['size'][0]}x{plan['size'][1]}")
            elif name == "train":
                what = f"amp {part_name}" + (": fp32 on CPU (amp off)" if plan["cpu"] else "")
            elif name == "torchrun":
                what = f"torchrun --nproc_per_node 1, {plan['torchrun_steps']} steps"
            elif name == "eval":
                what = (f"{part_name} on Motorcycle" +
                        (f" ({part['trained']})" if "trained" in part else ""))
            rows.append((name, what, figure(name, part)))
        if "cuda_vs_llvm" in stage:
            rows.append((name, "cuda_ad_rgb / llvm_ad_rgb", f"{stage['cuda_vs_llvm']:.2f}x"))
    widths = [max(len(r[i]) for r in [("stage", "what", "figure"), *rows]) for i in (0, 1)]
    lines = [f"{'stage':<{widths[0]}}  {'what':<{widths[1]}}  figure",
             f"{'-' * widths[0]}  {'-' * widths[1]}  {'-' * 6}"]
    lines += [f"{s:<{widths[0]}}  {w:<{widths[1]}}  {f}" for s, w, f in rows]
    return "\n".join(lines)


def write_json(out: Path, report: dict) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    replace_text(out, json.dumps(report, indent=2) + "\n")


def device_info(cpu: bool) -> dict:
    """The machine: the GPU (or the CPU of ``--cpu-check``) and the software versions;
    ``cuda`` is the CUDA version torch was built with."""
    info = {"torch": torch.__version__, "cuda": torch.version.cuda,
            "python": platform.python_version(), "cpus": os.cpu_count(),
            "machine": platform.machine()}
    if cpu:
        info["name"] = f"CPU ({platform.processor() or platform.machine()}; --cpu-check)"
    else:
        p = torch.cuda.get_device_properties(0)
        info.update(name=p.name, memory_gib=p.total_memory / 2**30,
                    capability=f"{p.major}.{p.minor}", cudnn=torch.backends.cudnn.version(),
                    gpus=torch.cuda.device_count())
    return info


# ---------------------------------------------------------------- arguments


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one ``error:`` line (exit code 2)."""

    def error(self, message: str):
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def make_plan(args: argparse.Namespace) -> Plan:
    """The plan of the arguments; :class:`SpecError` for a bad one. Unset sizes and
    counts take the GPU defaults, or the toy ones with ``--cpu-check``."""
    cpu = args.cpu_check
    skip = tuple(s for s in (args.skip or "").split(",") if s)
    bad = sorted(set(skip) - set(STAGES))
    if bad:
        raise SpecError(f"--skip {args.skip}: unknown stage {bad[0]} ({', '.join(STAGES)})")
    for flag, value, low in (("--train-steps", args.train_steps, 1), ("--pairs", args.pairs,
                                                                       BATCH)):
        if value is not None and value < low:
            raise SpecError(f"{flag} {value}: must be >= {low}")
    if args.budget_s <= 0:
        raise SpecError(f"--budget-s {args.budget_s}: must be > 0")
    model = {}  # MoChaConfig defaults: the paper's configuration
    if args.weights is not None:
        if cpu:
            raise SpecError("--weights: not with --cpu-check (its tiny model has no "
                            "pretrained backbone)")
        if not args.weights.is_file():
            raise SpecError(f"--weights {args.weights}: file not found")
        model = {"backbone_weights": str(args.weights.absolute())}
    size = parse_size(args.size) if args.size else None
    if cpu:
        from train.recipe import QUICK

        return Plan(cpu=True, size=size or QUICK.size, pairs=args.pairs or BATCH,
                    spp=QUICK.spp, steps=args.train_steps or 2, torchrun_steps=2, workers=0,
                    model=QUICK.model, budget_s=args.budget_s, skip=skip)
    return Plan(cpu=False, size=size or (320, 240), pairs=args.pairs or 4, spp=None,
                steps=args.train_steps or 300, torchrun_steps=5, workers=4, model=model,
                budget_s=args.budget_s, skip=skip)


def run(plan: Plan, work: Path, out: Path) -> dict:
    """Every stage in order, in folder ``work``; the report (also written to ``out``)."""
    t0 = time.perf_counter()
    report = {"mode": "cpu-check" if plan.cpu else "gpu", "device": device_info(plan.cpu),
              "plan": {**asdict(plan), "crop": list(plan.crop)}, "work": str(work),
              "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "stages": {}, "failed": []}
    bench = Bench(plan, work, out, report)
    for name in STAGES:
        bench.stage(name)
    report["total_s"] = time.perf_counter() - t0
    report["within_budget"] = report["total_s"] <= plan.budget_s
    write_json(out, report)
    return report


def main() -> int:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "device.json")
    ap.add_argument("--budget-s", type=float, default=480.0,
                    help="seconds the whole script should take (training is capped to fit)")
    ap.add_argument("--train-steps", type=int, help="steps per AMP run (default 300; "
                    "--cpu-check 2), fewer where the budget runs out")
    ap.add_argument("--size", help="WIDTHxHEIGHT of the rendered pairs (default 320x240; "
                    "--cpu-check 64x48)")
    ap.add_argument("--pairs", type=int, help="pairs rendered per variant (default 4; "
                    "--cpu-check 2)")
    ap.add_argument("--weights", type=Path, help="a timm checkpoint file of the backbone "
                    "(frozen, as the paper trains); default: random init, trainable")
    ap.add_argument("--work", type=Path, help="a new folder to keep the corpora, runs and "
                    "checkpoints in; default: a temporary folder, removed")
    ap.add_argument("--skip", help=f"comma-separated stages to leave out ({','.join(STAGES)})")
    ap.add_argument("--cpu-check", action="store_true", help="the same stages at toy size on "
                    "the CPU (plumbing only; every CPU fallback is named in the table)")
    ap.add_argument("--render-child", help=argparse.SUPPRESS)  # render_variant's child
    args = ap.parse_args()
    if args.render_child:
        try:
            print(json.dumps(render_corpus(**json.loads(args.render_child))))
        except Exception as exc:  # the parent records this last line
            traceback.print_exc()
            print(f"error: {one_line(exc)}", file=sys.stderr)
            return 1
        return 0
    try:
        plan = make_plan(args)
        check_output_file(args.out)
        if args.work is not None:
            check_output_folder(args.work, exists_hint=" (give a new folder)")
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if plan.cpu:
        os.environ["CUDA_VISIBLE_DEVICES"] = ""  # also for the child processes
    elif not torch.cuda.is_available():
        build = ("a CPU-only build" if torch.version.cuda is None
                 else f"built for CUDA {torch.version.cuda}")
        print(f"error: bench/device.py needs a CUDA GPU (torch {torch.__version__}, {build}, "
              "sees none); run it on a GPU machine, or with --cpu-check to test its plumbing "
              "on the CPU", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="mocha-device-") as tmp:
        work = Path(tmp) if args.work is None else args.work.absolute()
        work.mkdir(parents=True, exist_ok=True)
        report = run(plan, work, args.out)
    d = report["device"]
    print(f"{d['name']}; torch {d['torch']} built for CUDA {d['cuda']}; "
          f"{report['total_s']:.0f} s (budget {plan.budget_s:.0f} s)")
    print(table(report))
    print(f"wrote {args.out}")
    return 1 if report["failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
