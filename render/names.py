"""The name lists of the render side's choices, one table each, light to import.

The CLI offers exactly these (``--backend``, ``--engine``, ``--layout``), and the code
that takes a name checks it against the same table. (The training side's data formats
are in :mod:`train.formats`, the stress suites in :mod:`scenes.suite_names`.)
"""

#: Image backends (:func:`render.backends.image_backend`); the first is the default.
BACKENDS = ("mitsuba", "cycles")
DEFAULT_BACKEND = BACKENDS[0]
#: Corpus engines (:func:`render.corpus.engines.run_corpus`); the first is the default.
ENGINES = ("local", "ray")
#: Export layouts (:func:`render.corpus.export.export_dataset`).
LAYOUTS = ("sceneflow", "middlebury", "kitti", "webdataset")
