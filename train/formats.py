"""The names of the data layouts the loaders read: one list that ``--format`` choices and
training configs take (:data:`train.datasets.LOADERS` maps each map-style one to its
loader, :data:`train.datasets.STREAMS` each streamed one; kept in a module of its own so
that the CLI lists them without importing torch)."""

#: Formats read as a stream (``torch.utils.data.IterableDataset``, training only: no
#: random access, so neither ``evaluate`` nor a mixture with other sources takes them).
STREAMED = ("shards",)

#: ``builtin`` is the real Middlebury pair inside scikit-image (no folder); ``shards``
#: our corpora as tar shards (``export --layout webdataset``, ``generate --shards``).
FORMATS = ("ours", "sceneflow", "kitti", "middlebury", "eth3d", "builtin", *STREAMED)


def is_url(path: str) -> bool:
    """A URL (``scheme://...``), which is read as it is, not as a local path."""
    return "://" in str(path)
