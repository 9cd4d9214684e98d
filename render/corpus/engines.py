"""Corpus generation engines: in-process, a local process pool, or Ray tasks.

A job is one sample: a :class:`FamilyJob` (sample ``index`` of a validated
:data:`~scenes.families.FamilyConfig` at a dataset seed) or a :class:`SceneJob` (a
scene dict), each with the manifest keys it adds; how every job of the run is rendered
(backend, spp override, clean pass) is one :class:`~render.options.RenderOptions` that
travels with the workers. Workers build the scene (``job.build()``), render it into
``samples/NNNNNN`` (atomic folder) and return its manifest entry; only the driver
appends manifest lines, so the manifest never holds a line for an unfinished sample.
A failing job is retried once, then recorded as ``failed`` with its error (in the
manifest, and as one ``error: sample NNNNNN failed: ...`` line on stderr); the job
goes on and the counts say how many failed. A pool worker that dies hard (SIGKILL, a
segfault, the out-of-memory killer) counts as a failed attempt with the cause
("worker died: signal SIGKILL"); it is replaced by a fresh process and the other
workers carry on. Ray retries a task whose worker died itself (``max_retries``).

Memory: after every sample a worker releases what the renderer keeps (``release_memory``:
Dr.Jit's kernel and allocation caches, Python garbage, glibc's free heap). Native memory
that cannot be released (a worker's high-water mark rises in steps of 80-140 MB at its
largest samples) is bounded by replacing pool workers: after ``SAMPLES_PER_WORKER``
samples, or as soon as a worker's resident memory between samples exceeds the least any
worker of the pool had after its first sample by more than ``WORKER_GROWTH_MB``. A Ray worker is
replaced after ``SAMPLES_PER_WORKER`` tasks (``max_calls``). With ``--workers 1`` the
driver renders in-process and is never replaced (its memory is flat without). Measured
by ``bench/memory.py``: docs/decisions.md, "worker memory".
"""

from __future__ import annotations

import ctypes
import gc
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from multiprocessing import connection, get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

from render.corpus.dataset import Dataset, sample_id
from render.names import ENGINES
from render.options import DEFAULT_OPTIONS, RenderOptions
from render.paths import drop_stale_temporaries
from scenes.errors import SpecError

if TYPE_CHECKING:
    from scenes.families import FamilyConfig
    from scenes.spec import SceneSpec

#: Attempts per sample before it is recorded as failed.
ATTEMPTS = 2
#: Samples a pool (or Ray) worker renders before a fresh process replaces it.
SAMPLES_PER_WORKER = 20
#: A pool worker whose resident memory between samples exceeds the least any worker of
#: the pool had after its first sample by more than this (MB) is replaced (None: never).
WORKER_GROWTH_MB: float | None = 64.0
#: Set to 1 to keep the renderer's caches between samples (bench/memory.py's "before").
KEEP_CACHES_ENV = "MOCHA_SYNTH_KEEP_CACHES"
#: Fault-injection hook for tests only: the worker about to render the sample whose
#: index this variable holds kills its own process with SIGKILL (as the OOM killer
#: would). In-process (``--workers 1``) that process is the driver.
KILL_ENV = "MOCHA_SYNTH_TEST_KILL_SAMPLE"
#: The folder that holds the ``render`` package (put first on Ray workers' path).
PROJECT_ROOT = Path(__file__).resolve().parents[2]


class JobError(Exception):
    """A job's failure as its one-line error, sent from a worker to the driver."""


class WorkerDied(Exception):
    """The process rendering a job ended without a result."""


@dataclass(frozen=True)
class FamilyJob:
    """Sample ``index`` of the family config ``config`` (validated once by the driver) for
    dataset ``seed``; ``extra``: manifest keys."""

    index: int
    config: FamilyConfig
    seed: int
    extra: dict[str, Any] = field(default_factory=dict)

    def build(self) -> tuple[SceneSpec, dict[str, Any]]:
        """The scene and the manifest keys of its draw (``family``, ``params``)."""
        from scenes.families import sample_scene

        spec, params = sample_scene(self.config, self.seed, self.index)
        return spec, {"family": self.config.family, "params": params}


@dataclass(frozen=True)
class SceneJob:
    """One scene dict (validated by the worker, errors naming ``sample <index>``);
    ``extra``: manifest keys (a stress case's suite, name and parameters)."""

    index: int
    scene: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    def build(self) -> tuple[SceneSpec, dict[str, Any]]:
        """The scene (no manifest keys of its own)."""
        from scenes.spec import SceneSpec

        return SceneSpec.from_dict(self.scene, source=f"sample {self.index}"), {}


#: One sample to render.
Job = FamilyJob | SceneJob


def render_job(root: str, job: Job, options: RenderOptions) -> dict[str, Any]:
    """Render one job into its sample folder (worker side) with ``options``; returns the
    manifest entry. The folder is replaced if it exists (a sample a killed run finished
    without its manifest line).

    Exceptions propagate to the driver, which retries or records the failure.
    """
    from render.pipeline import render_sample

    ds = Dataset(Path(root))
    try:
        spec, extra = job.build()
        if os.environ.get(KILL_ENV) == str(job.index):
            os.kill(os.getpid(), signal.SIGKILL)
        t0 = time.perf_counter()
        stats = render_sample(spec, ds.sample_dir(job.index), replace(options, overwrite=True))
        return ds.entry_for(job.index, {"seed": spec.render.seed, **extra, **job.extra,
                                        "render_s": round(time.perf_counter() - t0, 3)},
                            stats.files)
    finally:
        release_memory()


def release_memory() -> None:
    """Give back what a finished sample leaves in this process: Python garbage (the
    scene's Mitsuba objects), Dr.Jit's compiled kernels (reloaded from its disk cache
    when needed again) and allocation cache, and glibc's free heap pages."""
    if os.environ.get(KEEP_CACHES_ENV) == "1":
        return
    gc.collect()
    dr = sys.modules.get("drjit")
    if dr is not None:
        dr.flush_kernel_cache()
        dr.flush_malloc_cache()
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


def resident_mb(pid: int) -> float | None:
    """Resident memory (VmRSS, MB) of process ``pid``, or None where ``/proc`` cannot
    tell (not Linux, or the process is gone)."""
    try:
        pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _error_line(exc: BaseException) -> str:
    if isinstance(exc, (SpecError, JobError, WorkerDied)):
        return str(exc)
    last = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return last.splitlines()[0][:500]


def clean_stale(ds: Dataset) -> None:
    """Remove the temporaries killed writers left (sample folders being filled or
    replaced, ``dataset.json`` being rewritten); no writer may be running."""
    drop_stale_temporaries(ds.root)
    drop_stale_temporaries(ds.root / "samples")


def pending(ds: Dataset, jobs: Iterable[Job]) -> tuple[list[Job], int]:
    """Jobs still to render (no ``ok`` line or no folder) and how many are skipped."""
    finished = ds.finished()
    todo = [j for j in jobs if not (j.index in finished and ds.sample_dir(j.index).is_dir())]
    return todo, len(finished.keys() & {j.index for j in jobs})


class _Driver:
    """Collects results: appends manifest lines, retries, counts, reports progress."""

    def __init__(self, ds: Dataset, total: int, skipped: int,
                 progress: Callable[[int, int], None] | None):
        self.ds, self.total, self.progress = ds, total, progress
        self.counts = {"done": 0, "skipped": skipped, "failed": 0}
        self.attempts: dict[int, int] = {}

    def finished(self, job: Job, entry: dict | None, exc: BaseException | None,
                 final: bool = False) -> bool:
        """Record one attempt; True when the job needs another attempt (never when
        ``final``: the engine has retried already)."""
        if exc is None:
            self.ds.append(entry)
            self.counts["done"] += 1
        else:
            self.attempts[job.index] = self.attempts.get(job.index, 0) + 1
            if self.attempts[job.index] < ATTEMPTS and not final:
                return True
            line = _error_line(exc)
            self.ds.append({"id": sample_id(job.index), "index": job.index, "status": "failed",
                            "error": line, **job.extra})
            self.counts["failed"] += 1
            print(f"error: sample {sample_id(job.index)} failed: {line}", file=sys.stderr,
                  flush=True)
        if self.progress is not None:
            self.progress(sum(self.counts.values()), self.total)
        return False


@contextmanager
def _spawnable_sys_path():
    """Hide Blender's script folders from ``sys.path`` while a pool starts workers.

    Importing bpy adds ``.../bpy/<version>/scripts/modules`` (which holds Blender's
    pure-Python ``bpy`` that needs the built-in ``_bpy``) to ``sys.path``; spawned
    workers inherit ``sys.path`` and would import that one instead of the real module.
    """
    saved = list(sys.path)
    sys.path[:] = [p for p in saved if f"{os.sep}bpy{os.sep}" not in p]
    try:
        yield
    finally:
        sys.path[:] = saved


def run_local(root: Path, jobs: list[Job], driver: _Driver, workers: int,
              options: RenderOptions) -> None:
    """In-process (workers = 1) or a pool of spawned worker processes (``run_pool``)."""
    if workers > 1:
        return run_pool(root, jobs, driver, workers, options)
    queue = list(jobs)
    while queue:
        job = queue.pop(0)
        try:
            entry, exc = render_job(str(root), job, options), None
        except Exception as e:
            entry, exc = None, e
        if driver.finished(job, entry, exc):
            queue.insert(0, job)


def _serve(conn, root: str, options: RenderOptions) -> None:
    """A pool worker: render each job received until ``None`` (or the driver is gone)."""
    try:
        while (job := conn.recv()) is not None:
            try:
                out = (render_job(root, job, options), None)
            except Exception as e:
                out = (None, JobError(_error_line(e)))
            conn.send(out)
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return


class _Worker:
    """One spawned process that renders the jobs sent to it, one at a time, and keeps
    its renderer imported between them. The driver knows which job each one holds, so
    a process that dies takes only its own job with it."""

    def __init__(self, ctx, root: str, options: RenderOptions):
        self.conn, child = ctx.Pipe()
        with _spawnable_sys_path():
            self.proc = ctx.Process(target=_serve, args=(child, root, options))
            self.proc.start()
        child.close()
        self.job: Job | None = None
        self.served = 0
        self.measured = False  # whether its memory after its first rendered sample is known

    def worn(self, ok: bool, firsts: list[float]) -> bool:
        """Whether it is due for replacement, asked between two samples (``ok``: the last
        one was rendered): it has rendered ``SAMPLES_PER_WORKER`` samples, or its resident
        memory exceeds the least any worker of the pool had after its first rendered
        sample (``firsts``, MB, to which it adds its own) by more than
        ``WORKER_GROWTH_MB``. A worker whose first sample was a large one is so
        replaced after that sample."""
        if self.served >= SAMPLES_PER_WORKER:
            return True
        if WORKER_GROWTH_MB is None or (rss := resident_mb(self.proc.pid)) is None:
            return False
        if ok and not self.measured:
            self.measured = True
            firsts.append(rss)
        return bool(firsts) and rss - min(firsts) > WORKER_GROWTH_MB

    def send(self, job: Job) -> None:
        self.job, self.served = job, self.served + 1
        try:
            self.conn.send(job)
        except OSError:  # died while idle: its sentinel reports it
            pass

    def result(self) -> tuple[dict | None, BaseException] | None:
        """``(entry, exc)`` of the job sent, or None when the process ended without one."""
        try:
            if self.conn.poll():
                return self.conn.recv()
        except (EOFError, OSError):
            pass
        return None

    def death(self) -> WorkerDied:
        self.proc.join()
        code = self.proc.exitcode
        if code is not None and code < 0:
            return WorkerDied(f"worker died: signal {signal.Signals(-code).name}")
        return WorkerDied(f"worker died: exit code {code}")

    def stop(self, kill: bool = False) -> None:
        if not kill:
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.proc.join(30)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


def run_pool(root: Path, jobs: list[Job], driver: _Driver, workers: int,
             options: RenderOptions) -> None:
    """Spawned worker processes, each fed one job at a time. A worker that dies is
    replaced (its job counts as a failed attempt with the cause), and so is a worn one
    (``_Worker.worn``: a bounded sample count or memory growth)."""
    ctx = get_context("spawn")
    queue = list(jobs)
    idle = [_Worker(ctx, str(root), options) for _ in range(min(workers, len(queue)))]
    busy: dict[Any, _Worker] = {}  # connection or process sentinel -> worker
    firsts: list[float] = []  # resident MB of each worker after its first rendered sample
    try:
        while queue or busy:
            while queue and idle:
                w = idle.pop()
                w.send(queue.pop(0))
                busy[w.conn] = busy[w.proc.sentinel] = w
            for w in {id(busy[r]): busy[r] for r in connection.wait(list(busy))}.values():
                del busy[w.conn], busy[w.proc.sentinel]
                job, out = w.job, w.result()
                if out is None:
                    out, renew = (None, w.death()), True
                else:
                    renew = w.worn(out[1] is None, firsts)
                if renew:
                    w.stop()
                    w = _Worker(ctx, str(root), options) if len(queue) > len(idle) else None
                if driver.finished(job, *out):
                    queue.insert(0, job)
                    if w is None:
                        w = _Worker(ctx, str(root), options)
                if w is not None:
                    idle.append(w)
    finally:
        for w in {id(w): w for w in [*idle, *busy.values()]}.values():
            w.stop(kill=bool(busy))


def run_ray(root: Path, jobs: list[Job], driver: _Driver, address: str | None,
            workers: int, options: RenderOptions) -> None:
    """One Ray task per sample on an existing cluster (``address``) or a local one."""
    import ray

    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=None if address else workers,
                 include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(
                     [str(PROJECT_ROOT),
                      os.environ.get("PYTHONPATH", "")]),
                     **{k: os.environ[k] for k in (KEEP_CACHES_ENV, KILL_ENV)
                        if k in os.environ}}})
    try:
        # Ray itself retries a task whose worker process died (system failures only);
        # the driver retries exceptions. Workers are replaced after max_calls tasks.
        task = ray.remote(max_retries=ATTEMPTS - 1, max_calls=SAMPLES_PER_WORKER)(render_job)
        running = {task.remote(str(root), j, options): j for j in jobs}
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                job = running.pop(ref)
                final = False
                try:
                    entry, exc = ray.get(ref), None
                except ray.exceptions.RayTaskError as e:
                    entry, exc = None, e.cause if e.cause is not None else e
                except ray.exceptions.RayError as e:  # worker or node died, after retries
                    first = str(e).strip().splitlines()[0] if str(e).strip() else ""
                    entry, exc, final = None, WorkerDied(
                        f"worker died: {type(e).__name__}: {first}"[:500]), True
                if driver.finished(job, entry, exc, final):
                    running[task.remote(str(root), job, options)] = job
    finally:
        if started:
            ray.shutdown()


def run_corpus(root: Path, jobs: list[Job], meta: dict,
               options: RenderOptions = DEFAULT_OPTIONS, workers: int = 1,
               engine: str = "local", ray_address: str | None = None,
               progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """Render every pending job of a dataset with ``options``; returns done / skipped /
    failed counts."""
    if engine not in ENGINES:
        raise SpecError(f"--engine: unknown engine '{engine}' ({' or '.join(ENGINES)})")
    ds = Dataset(Path(root))
    ds.create(meta)
    clean_stale(ds)
    todo, skipped = pending(ds, jobs)
    driver = _Driver(ds, len(jobs), skipped, progress)
    if engine == "ray":
        run_ray(ds.root, todo, driver, ray_address, workers, options)
    else:
        run_local(ds.root, todo, driver, workers, options)
    ds.set_counts({"samples": len(jobs), **driver.counts})
    return driver.counts
