"""The names of the data layouts the loaders read: one list that ``--format`` choices and
training configs take (:data:`train.datasets.LOADERS` maps each to its loader; kept in a
module of its own so that the CLI lists them without importing torch)."""

#: ``builtin`` is the real Middlebury pair inside scikit-image (no folder).
FORMATS = ("ours", "sceneflow", "kitti", "middlebury", "eth3d", "builtin")
