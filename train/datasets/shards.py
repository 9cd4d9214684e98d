"""Streaming our corpora from tar shards (``format: shards``; the shard set is what
``mocha-synth export --layout webdataset`` and ``generate --shards`` write,
:mod:`render.corpus.shards`; docs/training-data.md, "Shards").

``root`` is a shard-set folder, or a URL of one that the ``webdataset`` package opens
(``https://``, ``gs://``, ``hf://``, ``ais://``, ``file://``, ...), or the path / URL of its
``index.json``; the shards are found beside the index under the names it lists.

**Split rule.** With ``world`` ranks and ``W = max(workers, 1)`` loader processes per
rank there are ``G = world * W`` global workers; worker ``w`` of rank ``r`` is global
worker ``g = r * W + w`` and reads the shards ``k`` with ``k mod G == g``, in every
epoch (so each sample is read by exactly one worker per epoch). A set needs at least
``G`` shards.

**Order.** In epoch ``e`` global worker ``g`` reads its shards in the order of
``numpy.random.default_rng((seed, e, g)).permutation`` and passes the samples through a
shuffle buffer of ``buffer`` samples drawn from the same generator. The DataLoader of a
rank takes batches from its workers in turn (worker 0, 1, ..., skipping a worker once it
has no full batch left). Each sample's augmentation gets
``default_rng((seed, e, position))``, ``position`` being its place in the index (the
folder loader's index for a set exported from a complete corpus), as in
:class:`train.datasets.base.StereoDataset`.

**What is exact.** The batches of an epoch are a pure function of (index, seed, epoch,
world, workers, batch size). Resuming at batch ``k`` of an epoch
(:meth:`ShardStream.epoch_loader`) gives exactly the batches ``k, k+1, ...`` of the
uninterrupted epoch: each worker skips the samples of the batches it had delivered
(read from the shards, not decoded) and the workers are rotated so that the turn
order continues where it stopped. Changing ``workers``, the number of ranks or the
batch size changes the order.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from itertools import islice
from pathlib import Path

import numpy as np
import torch.distributed as dist
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from render.corpus.shards import INDEX, parse_index
from scenes.errors import SpecError
from train.datasets.base import Transform
from train.datasets.ours import DECODED_FILES, LAYER_DECODED, decode_ours
from train.formats import is_url

#: Samples held by each worker's shuffle buffer (raw bytes of DECODED_FILES only).
DEFAULT_BUFFER = 64


def _join(base: str, name: str) -> str:
    return f"{base.rstrip('/')}/{name}" if is_url(base) else str(Path(base) / name)


def _read(url: str) -> bytes:
    try:
        if is_url(url):
            from webdataset.gopen import gopen

            with gopen(url) as f:
                return f.read()
        return Path(url).read_bytes()
    except Exception as exc:  # gopen raises IOError / ValueError / pipe errors
        raise SpecError(f"{url}: cannot read the shard index ({exc})") from None


def shuffled(items: Iterable, size: int, rng: np.random.Generator) -> Iterator:
    """A shuffle buffer of ``size`` items: once full, each new item replaces (and
    yields) a random one of the buffer; the rest is yielded in a random order."""
    buf: list = []
    for item in items:
        if len(buf) < size:
            buf.append(item)
            continue
        j = int(rng.integers(len(buf)))
        yield buf[j]
        buf[j] = item
    for j in rng.permutation(len(buf)):
        yield buf[j]


def round_robin(counts: list[int], k: int) -> tuple[list[int], int]:
    """After ``k`` batches taken in turn from workers holding ``counts`` batches
    (skipping exhausted ones): the batches taken from each and the worker next in turn."""
    if k > sum(counts):
        raise ValueError(f"{k} batches asked of workers holding {sum(counts)}")
    taken, pos = [0] * len(counts), 0
    while k > 0:
        if taken[pos] < counts[pos]:
            taken[pos] += 1
            k -= 1
        pos = (pos + 1) % len(counts)
    return taken, pos


class ShardStream(IterableDataset):
    """The samples of a shard set as a stream (module docstring), in the sample format
    of :mod:`train.datasets.sample`, with the folder loader's decoding
    (:func:`train.datasets.ours.decode_ours`; ``layers`` also decodes layer 2) and names
    ``"ours/<dataset>/<id>"``.

    The rank and world size come from ``torch.distributed`` when it is initialised
    (else 0 and 1); :meth:`configure` sets them, the workers and the batch size
    explicitly (the training loop does).
    """

    def __init__(self, root: str | Path, transform: Transform | None = None, seed: int = 0,
                 buffer: int = DEFAULT_BUFFER, layers: bool = False) -> None:
        root = str(root)
        if root.endswith(".json"):
            index_url, base = root, root.rpartition("/")[0] or "."
        else:
            index_url, base = _join(root, INDEX), root
        index = parse_index(_read(index_url), index_url)
        if not index["shards"]:
            raise SpecError(f"{index_url}: the index lists no shards")
        if buffer < 1:
            raise ValueError(f"buffer: must be >= 1, got {buffer}")
        self.root, self.name = root, index["name"]
        self.urls = [_join(base, s["name"]) for s in index["shards"]]
        self.counts = [s["count"] for s in index["shards"]]
        self.position = {key: i for i, key in
                         enumerate(k for s in index["shards"] for k in s["keys"])}
        self.transform, self.seed, self.buffer = transform, seed, buffer
        self.layers = layers
        self.epoch, self.skip, self.rotate = 0, {}, 0
        ddp = dist.is_available() and dist.is_initialized()
        self.rank = dist.get_rank() if ddp else 0
        self.world = dist.get_world_size() if ddp else 1
        self.workers, self.batch_size = 0, 1

    def __len__(self) -> int:
        return len(self.position)

    def set_epoch(self, epoch: int) -> None:
        self.epoch, self.skip, self.rotate = epoch, {}, 0

    def configure(self, rank: int, world: int, workers: int, batch_size: int) -> None:
        """Rank, world size, loader processes per rank and batch size (:meth:`epoch_loader`)."""
        if len(self.urls) < world * max(workers, 1):
            raise SpecError(f"{self.root}: {len(self.urls)} shards for {world} ranks x "
                            f"{max(workers, 1)} workers; every worker needs a shard "
                            "(export with a smaller --shard-size, or fewer workers)")
        self.rank, self.world, self.workers, self.batch_size = rank, world, workers, batch_size

    def shards_of(self, g: int, workers: int | None = None) -> list[int]:
        """The shards of global worker ``g`` (``k mod G == g``)."""
        per_rank = max(self.workers if workers is None else workers, 1)
        return list(range(g, len(self.urls), self.world * per_rank))

    def worker_batches(self, rank: int) -> list[int]:
        """Full batches per epoch of each worker of ``rank``."""
        per_rank = max(self.workers, 1)
        return [sum(self.counts[k] for k in self.shards_of(rank * per_rank + w))
                // self.batch_size for w in range(per_rank)]

    def batches_per_epoch(self) -> int:
        """Batches every rank takes per epoch: the fewest that any rank holds."""
        return min(sum(self.worker_batches(r)) for r in range(self.world))

    def epoch_loader(self, epoch: int, skip: int, collate_fn: Callable) -> Iterator[dict]:
        """Batches ``skip, skip + 1, ...`` of this rank's epoch ``epoch``, up to
        :meth:`batches_per_epoch` (module docstring, "What is exact")."""
        self.set_epoch(epoch)
        taken, self.rotate = round_robin(self.worker_batches(self.rank), skip)
        self.skip = {w: n * self.batch_size for w, n in enumerate(taken)}
        loader = DataLoader(self, batch_size=self.batch_size, drop_last=True,
                            collate_fn=collate_fn, num_workers=self.workers)
        return islice(loader, self.batches_per_epoch() - skip)

    def _raw(self, shards: list[int]) -> Iterator[tuple[int, dict]]:
        """(position, webdataset sample with the decoded fields as bytes) in shard order."""
        from webdataset.tariterators import tarfile_samples

        keep = set(DECODED_FILES) | (set(LAYER_DECODED) if self.layers else set())
        for sample in tarfile_samples([{"url": self.urls[k]} for k in shards],
                                      select_files=lambda f: f.partition(".")[2] in keep):
            pos = self.position.get(sample["__key__"])
            if pos is None:
                raise SpecError(f"{sample['__url__']}: sample {sample['__key__']!r} is not "
                                "in the index")
            yield pos, sample

    def __iter__(self) -> Iterator[dict]:
        info = get_worker_info()
        wid, per_rank = (info.id, info.num_workers) if info is not None else (0, 1)
        w = (wid + self.rotate) % per_rank
        g = self.rank * per_rank + w
        rng = np.random.default_rng((self.seed, self.epoch, g))
        mine = self.shards_of(g, per_rank)
        order = [mine[i] for i in rng.permutation(len(mine))]
        stream = shuffled(self._raw(order), self.buffer, rng)
        for pos, raw in islice(stream, self.skip.get(w, 0), None):
            sample = decode_ours(f"ours/{self.name}/{raw['__key__']}", raw,
                                 f"{raw['__url__']}:{raw['__key__']}", self.layers)
            if self.transform is not None:
                sample = self.transform(sample, np.random.default_rng((self.seed, self.epoch,
                                                                       pos)))
            yield sample
