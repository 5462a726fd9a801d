"""Read CBC's own log while it solves, to report incumbent and bound every few seconds.

CBC prints its branch-and-bound table to file descriptor 1 from C. While a solve runs, that
descriptor is pointed at a pipe; a thread reads the pipe, keeps the latest table row and hands
it to the progress callback at most every :data:`INTERVAL` seconds; everything else CBC prints is
dropped. C's stdout buffer is flushed as often, so rows arrive while CBC is still working.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import sys
import threading
import time
from collections.abc import Iterator

from .interface import Progress

__all__ = ["INTERVAL", "quiet_stdout", "solver_log"]

#: Seconds between two progress reports.
INTERVAL = 3.0

# "  Nodes  OnTree  Depth  BestSol  Method  BestBound  Gap%  Time(s)"
_ROW = re.compile(
    r"^\s*(?:[^\d\s]\s*)?(?P<nodes>\d+)\s+\d+\s+\d+\s+(?P<best>[-\d.e+]+)\s+(?:\S+(?:\s\S+)*\s+)?"
    r"(?P<bound>[-\d.e+]+)\s+(?P<gap>[-\d.e+]+|inf)%\s+(?P<time>[\d.]+)\s*$"
)
# "  Pass  Rows  Tight  Frac  Suminf  Objective  Time(s)" of CBC's root cut loop
_CUT_PASS = re.compile(
    r"^\s*(?P<pass>\d+)\s+\d+\s+\d+\s+\d+\s+[-\d.e+]+\s+(?P<objective>[-\d.e+]+)\s+"
    r"(?P<time>[\d.]+)\s*$"
)


def _describe(line: str) -> str | None:
    """A one-line report of a CBC table row, or ``None`` for other lines."""
    if match := _ROW.match(line):
        return (
            f"branch and bound: incumbent {match['best']}, bound {match['bound']}, "
            f"gap {match['gap']}%, {match['nodes']} nodes, {match['time']} s"
        )
    if match := _CUT_PASS.match(line):
        return f"CBC root cuts: pass {match['pass']}, bound {match['objective']}"
    return None


def _flush_c_stdout() -> None:
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence whatever C code prints to file descriptor 1 meanwhile."""
    with solver_log(None):
        yield


@contextlib.contextmanager
def solver_log(progress: Progress | None) -> Iterator[None]:
    """Redirect file descriptor 1 into a pipe; report CBC's table rows to ``progress``."""
    sys.stdout.flush()
    _flush_c_stdout()
    saved = os.dup(1)
    read_end, write_end = os.pipe()
    os.dup2(write_end, 1)
    os.close(write_end)
    done = threading.Event()

    def reader() -> None:
        last = 0.0
        with os.fdopen(read_end, "r", errors="replace") as pipe:
            for line in pipe:
                now = time.monotonic()
                if progress is None or now - last < INTERVAL:
                    continue
                message = _describe(line)
                if message is not None:
                    last = now
                    progress(message)

    def flusher() -> None:
        while not done.wait(INTERVAL / 2):
            _flush_c_stdout()

    threads = [threading.Thread(target=reader, daemon=True)]
    if progress is not None:
        threads.append(threading.Thread(target=flusher, daemon=True))
    for thread in threads:
        thread.start()
    try:
        yield
    finally:
        done.set()
        _flush_c_stdout()
        os.dup2(saved, 1)  # closes the pipe's last write end: the reader sees EOF
        os.close(saved)
        for thread in threads:
            thread.join(timeout=5)
