"""Leaving without the teardown loses no output and keeps the exit code."""

from __future__ import annotations

import subprocess
import sys

PROGRAM = """
import sys
from companion.cli.leave import run_and_leave

def main():
    for k in range(20000):  # far more than a pipe's buffer: it must be flushed to get out
        print(f"line {k}")
    print("to stderr", file=sys.stderr)
    return 3

run_and_leave(main)
print("never")
"""


def test_output_is_flushed_and_the_code_kept() -> None:
    done = subprocess.run(
        [sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 3
    lines = done.stdout.splitlines()
    assert lines == [f"line {k}" for k in range(20000)]
    assert done.stderr == "to stderr\n"


def test_an_exception_leaves_the_usual_way() -> None:
    program = PROGRAM.replace("return 3", "raise RuntimeError('boom')")
    done = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 1
    assert "RuntimeError: boom" in done.stderr
