"""The names of the stress-test suites (:data:`scenes.stress.SUITES` binds each to its
scene builder), light to import for the CLI; ``all`` stands for every one of them."""

SUITE_NAMES = ("reflective", "transparent", "thin", "textureless", "repetitive", "fog",
               "rain", "snow", "night", "noise", "exposure")
