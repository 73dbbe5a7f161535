"""``python -m camcal``: the ``camcal`` command (see :mod:`camcal.cli`)."""

if __name__ == "__main__":
    from ._entry import run

    run()
