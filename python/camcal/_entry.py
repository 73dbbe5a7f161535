"""The ``camcal`` executable's entry point (and ``python -m camcal``'s).

A signal in the first tens of milliseconds, while :mod:`camcal.cli` and
its imports load, would print Python's traceback of a KeyboardInterrupt:
until :func:`camcal.cli.run` installs the command's own handlers, SIGINT,
SIGTERM and SIGHUP end the process at once with the command's exit code
(128 + the signal number) and one line, as they do later. Nothing has
been written yet. (What runs before this module, the interpreter's start
and the launcher's own first import, still answers a signal with Python's
traceback.) Signals the parent ignores stay ignored (``nohup``,
``camcal ... &`` in a script). Only the executable does this: a program
importing :mod:`camcal.cli` keeps its own handlers.
"""

import os
import signal


def _before_start(signum, frame):  # pragma: no cover - timing-dependent
    what = "interrupted" if signum == signal.SIGINT else f"terminated by signal {signum}"
    os.write(2, f"camcal: error: {what} before the command started (nothing was written)\n".encode())
    os._exit(128 + signum)


for _name in ("SIGINT", "SIGTERM", "SIGHUP"):
    _sig = getattr(signal, _name, None)
    if _sig is not None and signal.getsignal(_sig) is not signal.SIG_IGN:
        signal.signal(_sig, _before_start)

from .cli import run  # noqa: E402  (after the handlers: its imports are the window)

__all__ = ["run"]
