"""Leaving a command's process without the interpreter's teardown."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable
from typing import NoReturn


def run_and_leave(main: Callable[[], int]) -> NoReturn:
    """Run a console command's ``main`` and leave with its code, skipping the teardown.

    Every command closes what it wrote (logs, JSON, sockets) in ``with`` blocks before it
    returns, so what the interpreter would still do is free its modules: 0.04 s in a
    companion, 0.08 s once matplotlib is loaded, which ``qball-ftc run`` pays once per
    flight and once at its end (docs/BENCHMARKS.md, issue 13). An exception still leaves
    the usual way (its traceback, the teardown)."""
    code = main()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe loses nothing of ours
            stream.flush()
    os._exit(code)
