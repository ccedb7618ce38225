"""``python -m conmech``: the command-line interface (:mod:`conmech.cli`)."""

import sys

from .cli import main

sys.exit(main())
