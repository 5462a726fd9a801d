"""Run a solve in a child process, so that a solver crash or hang cannot end the caller's.

CBC has been seen to abort (SIGABRT), exit with code 12 and ignore its time limit
(SOLVER_NOTES.md). The child sends its progress reports and its result back through a pipe;
the parent relays the reports, and stops the child if it outlives its time limit by more than
:func:`grace` seconds. Any way the child ends without a result becomes a
:class:`SolverProcessError`.
"""

from __future__ import annotations

import gc
import logging
import multiprocessing
import signal
import time
import traceback
import warnings
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from .result import MilpResult

__all__ = ["SolverProcessError", "grace", "run_isolated"]

log = logging.getLogger(__name__)

#: Seconds between two checks of the child while it is silent.
_POLL = 0.2


class SolverProcessError(RuntimeError):
    """The solver process ended without a result (crash, error or overrun)."""


def grace(time_limit: float) -> float:
    """Seconds a solve may overrun its time limit before it is stopped."""
    return 30.0 + 0.1 * time_limit


def _context() -> Any:
    """Fork where the platform has it (fast, nothing to re-import), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _child(connection: Connection, function: Callable[..., MilpResult], kwargs: dict) -> None:
    # the forked child never collects the caller's garbage: destroying there a HiGHS model the
    # caller had solved aborted the child (std::system_error from HiGHS, seen in the test suite)
    gc.freeze()

    def report(message: str) -> None:
        connection.send(("progress", message))

    try:
        result = function(progress=report, **kwargs)
    except BaseException as exc:  # every failure goes back to the parent as text
        connection.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
    else:
        connection.send(("result", result))
    finally:
        connection.close()


def run_isolated(
    function: Callable[..., MilpResult],
    *,
    time_limit: float,
    progress: Callable[[str], None] | None = None,
    **kwargs: Any,
) -> MilpResult:
    """Call ``function(time_limit=..., progress=..., **kwargs)`` in a child process.

    Raises
    ------
    SolverProcessError
        When the child raises, dies, or runs past ``time_limit + grace(time_limit)``.
    """
    context = _context()
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(
        target=_child,
        args=(sender, function, {"time_limit": time_limit, **kwargs}),
        name="osm_kls-solver",
        daemon=True,
    )
    with warnings.catch_warnings():
        # Python >= 3.12 warns on fork with threads alive (Jupyter, tqdm); the child only
        # solves and writes to its pipe, and glibc's allocator is fork-safe
        warnings.filterwarnings("ignore", r".*multi-threaded.*fork", DeprecationWarning)
        child.start()
    sender.close()
    deadline = time.monotonic() + time_limit + grace(time_limit)
    try:
        while True:
            if receiver.poll(_POLL):
                try:
                    kind, payload = receiver.recv()
                except EOFError:
                    break
                if kind == "progress":
                    if progress is not None:
                        progress(payload)
                elif kind == "result":
                    return payload
                else:
                    log.debug("solver process failed: %s", payload)
                    raise SolverProcessError(payload.splitlines()[0])
            elif not child.is_alive() and not receiver.poll():
                break
            if time.monotonic() > deadline:
                raise SolverProcessError(
                    f"the solver did not stop within {time_limit:g} s + "
                    f"{grace(time_limit):g} s grace and was stopped"
                )
        child.join(timeout=5)
        raise SolverProcessError(f"the solver process died ({_describe_exit(child.exitcode)})")
    finally:
        if child.is_alive():
            child.kill()
        child.join(timeout=5)
        receiver.close()


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        return f"signal {signal.Signals(-code).name}"
    return f"exit code {code}"
