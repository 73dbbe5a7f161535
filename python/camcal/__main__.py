"""``python -m camcal``: the ``camcal`` command (see :mod:`camcal.cli`)."""

from .cli import run

if __name__ == "__main__":
    run()
