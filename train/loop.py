"""The training loop: data, MoCha-V2, Eq. 11 loss, AdamW + OneCycle, clipping, AMP,
checkpoints with exact resume, TensorBoard and ``metrics.jsonl``, DDP under torchrun.

Determinism: the model is initialised from ``torch.manual_seed(seed)``; the order of
samples is ``DistributedSampler(seed)`` (a function of seed and epoch only, one shard
per rank) and each sample's augmentation is seeded by (seed, epoch, index), so a run
resumed from a checkpoint at step k continues exactly as the uninterrupted run would.
A ``format: shards`` source streams instead (:mod:`train.datasets.shards`: its own split
of shards over ranks and workers, its own seeded order, the same exact resume).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path

import torch
import yaml
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler
from torch.utils.tensorboard import SummaryWriter

from mocha import MoChaV2
from render.paths import drop_stale_temporaries
from scenes.errors import SpecError
from train import checkpoint, distributed
from train.augment import AugmentConfig, Augmentor
from train.config import TrainConfig
from train.datasets import LOADERS, STREAMS, Mixture, ShardStream, collate
from train.loss import LayeredTarget, disparity_loss

#: Augmentation that only crops (``data.augment: false``): no scale, colour or eraser.
CROP_ONLY = {"min_scale": 0.0, "max_scale": 0.0, "stretch_prob": 0.0, "brightness": 0.0,
             "contrast": 0.0, "saturation": (1.0, 1.0), "hue": 0.0, "gamma": (1.0, 1.0),
             "eraser_prob": 0.0, "max_jitter": 0}
#: Formats with layer-2 ground truth (``loss.layered``).
LAYERED_FORMATS = ("ours", "shards")


def training_set(cfg: TrainConfig) -> Mixture | ShardStream:
    """The weighted mixture of the configured sources, augmented and cropped (a streamed
    source, always the only one, is returned as its stream); our corpora's target on
    mirrors and glass follows ``cfg.loss`` (:class:`train.loss.LayeredTarget`)."""
    sources = []
    for src in cfg.data.train:
        aug = AugmentConfig(crop=tuple(cfg.data.crop), sparse=src.format == "kitti",
                            **({} if cfg.data.augment else CROP_ONLY))
        transform, extra = Augmentor(aug), {}
        if src.format in LAYERED_FORMATS and cfg.loss.layered != "layer1":
            transform = LayeredTarget(cfg.loss.layered, cfg.loss.layer2_min_weight, transform)
            extra = {"layers": True}
        if src.format in STREAMS:  # alone (train.config.DataSection); path may be a URL
            return STREAMS[src.format](src.path, transform=transform, seed=cfg.seed, **extra)
        sources.append(LOADERS[src.format](Path(src.path), transform=transform,
                                           seed=cfg.seed, **extra))
    length = cfg.data.samples_per_epoch or sum(len(s) for s in sources)
    return Mixture(sources, [s.weight for s in cfg.data.train], length, seed=cfg.seed)


def init_weights(model: MoChaV2, path: Path, device: torch.device) -> None:
    """Load the model weights of checkpoint ``path`` (``init``) into ``model``."""
    if not path.is_file():
        raise SpecError(f"init: checkpoint not found: {path}")
    try:
        model.load_state_dict(checkpoint.load(path, map_location=device)["model"])
    except (RuntimeError, KeyError) as exc:
        raise SpecError(f"init: {path} does not fit this model config "
                        f"({str(exc).splitlines()[0]})") from None


def parameter_digest(model: torch.nn.Module) -> str:
    """sha256 over every parameter's bytes, in name order (identical weights, same hash).

    Buffers (batch-norm running statistics) are left out: under DDP each rank updates
    them from its own batches (rank 0's are broadcast at every forward and saved).
    """
    h = hashlib.sha256()
    for name, p in sorted(model.named_parameters()):
        h.update(name.encode())
        h.update(p.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def _batches(sampler: DistributedSampler, epoch: int, batch: int, skip: int) -> list[list[int]]:
    sampler.set_epoch(epoch)
    order = list(sampler)
    full = [order[i:i + batch] for i in range(0, len(order) - batch + 1, batch)]
    return full[skip:]


def _to(batch: dict, device: torch.device) -> dict:
    out = {k: v.to(device) for k, v in batch.items() if isinstance(v, torch.Tensor)}
    out["calib"] = {k: v.to(device) for k, v in batch["calib"].items()}
    return out


def one_cycle(opt: torch.optim.Optimizer, cfg: TrainConfig
              ) -> torch.optim.lr_scheduler.OneCycleLR:
    """OneCycle (cosine, no momentum cycling) over ``cfg.optim.steps`` peaking at
    ``cfg.optim.lr``.

    PyTorch's OneCycleLR divides by ``pct_start * steps - 1``: a warm-up of exactly one
    step (e.g. 20 steps at the default 0.05) is taken as 1.5 steps instead.
    """
    optim = cfg.optim
    pct = optim.pct_start
    if abs(pct * optim.steps - 1.0) < 1e-9:
        pct = 1.5 / optim.steps
    return torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=optim.lr, total_steps=optim.steps, pct_start=pct, cycle_momentum=False,
        anneal_strategy="cos")


def initial_model(cfg: TrainConfig) -> MoChaV2:
    """The network a run of ``cfg`` starts from (before ``init`` weights or a resume):
    built right after ``torch.manual_seed(cfg.seed)``, in training mode, on the CPU."""
    torch.manual_seed(cfg.seed)
    return MoChaV2(cfg.model)


@dataclass
class Optimisation:
    """What a training step updates besides the weights, and what a checkpoint restores.

    ``params``: the trainable parameters; AdamW over them with the OneCycle schedule;
    the gradient scaler (active under fp16 autocast only); ``amp_dtype``: the autocast
    dtype (``None``: float32; autocast runs only on CUDA).
    """

    params: list[torch.nn.Parameter]
    opt: torch.optim.AdamW
    sched: torch.optim.lr_scheduler.OneCycleLR
    scaler: torch.amp.GradScaler
    amp_dtype: torch.dtype | None

    @classmethod
    def of(cls, model: MoChaV2, cfg: TrainConfig, device: torch.device) -> Optimisation:
        params = [p for p in model.parameters() if p.requires_grad]
        opt = torch.optim.AdamW(params, lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
        cuda = device.type == "cuda"
        amp_dtype = {"bf16": torch.bfloat16, "fp16": torch.float16}.get(cfg.amp) if cuda else None
        scaler = torch.amp.GradScaler("cuda", enabled=amp_dtype is torch.float16)
        return cls(params, opt, one_cycle(opt, cfg), scaler, amp_dtype)

    def resume(self, path: Path, model: MoChaV2, device: torch.device) -> int:
        """Restore model, optimiser, schedule, scaler and RNG states from checkpoint
        ``path``; returns its step."""
        state = checkpoint.load(path, map_location=device)
        model.load_state_dict(state["model"])
        self.opt.load_state_dict(state["optimizer"])
        self.sched.load_state_dict(state["scheduler"])
        self.scaler.load_state_dict(state["scaler"])
        checkpoint.set_rng_states(state["rng"])
        return state["step"]

    def save(self, path: Path, step: int, model: MoChaV2, cfg: TrainConfig) -> None:
        checkpoint.save(path, step, model, self.opt, self.sched, self.scaler,
                        cfg.model_dump(mode="json"))

    def step(self, net: torch.nn.Module, batch: dict, grad_clip: float) -> tuple[float, float]:
        """One optimisation step on a batch (on the model's device); returns the loss
        (Eq. 11) and the end-point error of the last prediction on the valid pixels
        (NaN without any)."""
        device = batch["left"].device
        with torch.autocast(device.type, dtype=self.amp_dtype,
                            enabled=self.amp_dtype is not None):
            d0, preds = net(batch["left"], batch["right"], calib=batch["calib"])
        loss = disparity_loss(d0.float(), [p.float() for p in preds], batch["disparity"],
                              batch["valid"])
        self.opt.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        self.scaler.unscale_(self.opt)
        torch.nn.utils.clip_grad_norm_(self.params, grad_clip)
        self.scaler.step(self.opt)
        self.scaler.update()
        self.sched.step()
        valid = batch["valid"]
        epe = ((preds[-1].detach() - batch["disparity"]).abs()[valid].mean().item()
               if valid.any() else float("nan"))
        return loss.item(), epe


def batches_per_epoch(data: Mixture | ShardStream, cfg: TrainConfig,
                      ctx: distributed.Context) -> int:
    """Batches of one rank in one epoch (a stream is told its rank and workers first);
    none raises :class:`SpecError`."""
    if isinstance(data, ShardStream):
        data.configure(ctx.rank, ctx.world, cfg.workers, cfg.optim.batch_size)
        per_epoch = data.batches_per_epoch()
    else:
        per_epoch = len(_sampler(data, cfg, ctx)) // cfg.optim.batch_size
    if per_epoch < 1:
        raise SpecError(f"data: {len(data)} samples give no batch of {cfg.optim.batch_size} "
                        f"per rank ({ctx.world} ranks)")
    return per_epoch


def _sampler(data: Mixture, cfg: TrainConfig, ctx: distributed.Context) -> DistributedSampler:
    return DistributedSampler(data, num_replicas=ctx.world, rank=ctx.rank, shuffle=True,
                              seed=cfg.seed, drop_last=True)


def batches_from(data: Mixture | ShardStream, cfg: TrainConfig, ctx: distributed.Context,
                 per_epoch: int, step: int) -> Generator[dict, None, None]:
    """This rank's batches from ``step`` on, epoch after epoch (without end): epoch
    ``step // per_epoch``, skipping the batches of that epoch already trained."""
    sampler = None if isinstance(data, ShardStream) else _sampler(data, cfg, ctx)
    while True:
        epoch = step // per_epoch
        data.set_epoch(epoch)
        skip = step - epoch * per_epoch
        if sampler is None:
            loader = data.epoch_loader(epoch, skip, collate)
        else:
            loader = DataLoader(data, batch_sampler=_batches(sampler, epoch,
                                                             cfg.optim.batch_size, skip),
                                collate_fn=collate, num_workers=cfg.workers)
        for batch in loader:
            step += 1
            yield batch


class RunLog:
    """What rank 0 shows and keeps of a run: the progress bar, a ``metrics.jsonl`` row
    and TensorBoard scalars every ``log_every`` steps (and at the last). On other
    ranks it does nothing. A context manager (the bar and the writer close on exit)."""

    KEYS = ("loss", "epe", "lr", "samples_per_s")

    def __init__(self, run_dir: Path, cfg: TrainConfig, main: bool, step: int):
        self.run_dir, self.every, self.main = run_dir, cfg.log_every, main
        self.writer = SummaryWriter(str(run_dir / "tensorboard")) if main else None
        self.bar = Progress(TextColumn("train"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[info]}"), transient=True,
                            disable=not main)
        self.task = self.bar.add_task("train", total=cfg.optim.steps, completed=step, info="")

    def __enter__(self) -> RunLog:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.bar.__exit__(*exc)
        if self.writer is not None:
            self.writer.close()

    def step(self, step: int, last: bool, loss: float, epe: float, lr: float,
             rate: float) -> None:
        """Report step ``step`` (``last``: the run's final step)."""
        if not self.main:
            return
        self.bar.update(self.task, completed=step,
                        info=f"loss {loss:.3f} EPE {epe:.2f} {rate:.2f} samples/s")
        if step % self.every == 0 or last:
            row = {"step": step, "loss": loss, "epe": epe, "lr": lr, "samples_per_s": rate}
            with open(self.run_dir / "metrics.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
            for key in self.KEYS:
                self.writer.add_scalar(f"train/{key}", row[key], step)


@dataclass
class Run:
    """One rank's run in ``run_dir``: the model (``net``: it wrapped in DDP when there are
    several ranks), its :class:`Optimisation` and the checkpoint ``checkpoints/last.pt``
    it resumes from and saves to (rank 0 writes every ``ckpt_every`` steps and at the end).
    """

    cfg: TrainConfig
    run_dir: Path
    ctx: distributed.Context
    model: MoChaV2
    net: torch.nn.Module
    optim: Optimisation

    @classmethod
    def open(cls, cfg: TrainConfig, run_dir: Path, ctx: distributed.Context) -> Run:
        """Rank 0 writes ``config.yaml``; the model of :func:`initial_model` on this rank's
        device and its optimisation."""
        if ctx.main:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json")))
        model = initial_model(cfg).to(ctx.device)
        net = DistributedDataParallel(model) if ctx.world > 1 else model
        return cls(cfg, run_dir, ctx, model, net, Optimisation.of(model, cfg, ctx.device))

    @property
    def last(self) -> Path:
        return self.run_dir / "checkpoints" / "last.pt"

    def restore(self, resume: bool) -> int:
        """The step the run starts at: that of ``last.pt`` when ``resume`` and it exists
        (every state restored), else 0 with the ``init`` weights if any."""
        last = self.last
        if self.cfg.init is not None and not (resume and last.exists()):
            init_weights(self.model, Path(self.cfg.init), self.ctx.device)
        if self.ctx.main:
            drop_stale_temporaries(last.parent)  # a checkpoint a killed run was writing
        if resume and last.exists():
            return self.optim.resume(last, self.model, self.ctx.device)
        return 0

    def step(self, batch: dict) -> tuple[float, float, float]:
        """One optimisation step on a loader's batch (moved to this rank's device): the
        loss, the EPE (:meth:`Optimisation.step`) and the rate in samples/s of all ranks
        (the loading left out)."""
        t0 = time.perf_counter()
        loss, epe = self.optim.step(self.net, _to(batch, self.ctx.device),
                                    self.cfg.optim.grad_clip)
        rate = self.cfg.optim.batch_size * self.ctx.world / (time.perf_counter() - t0)
        return loss, epe, rate

    def steps(self, batches: Generator[dict, None, None], step: int, end: int) -> int:
        """Steps ``step + 1`` to ``end`` on ``batches`` (closed after), each logged
        (:class:`RunLog`), rank 0 checkpointing; returns the step reached (``max(step,
        end)``)."""
        self.net.train()
        with RunLog(self.run_dir, self.cfg, self.ctx.main, step) as log:
            while step < end:
                loss, epe, rate = self.step(next(batches))
                step += 1
                log.step(step, step == end, loss, epe, self.optim.sched.get_last_lr()[0], rate)
                if self.ctx.main and (step % self.cfg.ckpt_every == 0 or step == end):
                    self.optim.save(self.last, step, self.model, self.cfg)
            batches.close()  # ends the epoch's loader (and its worker processes)
        return step

    def finish(self, step: int) -> dict:
        """Write ``ranks/rank<r>.json`` (the step and :func:`parameter_digest`); returns
        them."""
        result = {"step": step, "parameters_sha256": parameter_digest(self.model)}
        (self.run_dir / "ranks").mkdir(parents=True, exist_ok=True)
        (self.run_dir / "ranks" / f"rank{self.ctx.rank}.json").write_text(
            json.dumps(result) + "\n")
        return result


def train(cfg: TrainConfig, run_dir: Path, resume: bool = True,
          stop_at: int | None = None) -> dict:
    """Train (or resume) into ``run_dir``; returns the final step and parameter digest.

    ``stop_at`` ends the run after that step (a checkpoint is written), as a scheduled
    preemption would; running again resumes from it.
    """
    ctx = distributed.setup()
    run = Run.open(cfg, Path(run_dir), ctx)
    step = run.restore(resume)
    data = training_set(cfg)
    per_epoch = batches_per_epoch(data, cfg, ctx)
    end = min(cfg.optim.steps, stop_at or cfg.optim.steps)
    step = run.steps(batches_from(data, cfg, ctx, per_epoch, step), step, end)
    result = run.finish(step)
    distributed.teardown()
    return result
