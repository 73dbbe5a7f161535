"""``python -m camcal``: the ``camcal`` command (see :mod:`camcal.cli`)."""

import sys

from .cli import main

sys.exit(main())
