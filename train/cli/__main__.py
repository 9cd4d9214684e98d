"""``python -m train.cli``: the ``mocha-synth`` command."""

import sys

from train.cli import main

sys.exit(main())
