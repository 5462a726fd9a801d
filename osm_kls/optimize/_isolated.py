"""Run a solve in a child process, so that a solver crash or hang cannot end the caller's.

CBC has been seen to abort (SIGABRT), exit with code 12 and ignore its time limit. The child
sends its progress reports, every better tour it finds (an :class:`.Incumbent`) and its result
back through a pipe; the parent relays the reports, hands every incumbent on as it comes (so no
tour found is lost, however the child ends), and stops the child if it outlives its time limit
by more than :func:`grace` seconds. Any way the child ends without a result becomes a
:class:`SolverProcessError`.

Ctrl-C reaches the child too (the terminal signals the whole process group): the child ignores
it, and the parent, on its KeyboardInterrupt, stops the child, hands on the incumbents still in
the pipe and raises :class:`SolverInterruptedError`.
"""

from __future__ import annotations

import gc
import logging
import multiprocessing
import pickle
import signal
import time
import traceback
import warnings
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .backend import Progress
from .incumbent import Incumbent, IncumbentCallback
from .options import SolveOptions
from .problem import SurveyProblem
from .result import MilpResult

__all__ = [
    "SolverInterruptedError",
    "SolverProcessError",
    "grace",
    "run_isolated",
]

log = logging.getLogger(__name__)

#: Seconds between two checks of the child while it is silent.
_POLL = 0.2

#: What the parent calls with every incumbent the child sends.
Found = Callable[[Incumbent], None]


class Formulation(Protocol):
    """A formulation's solve (:data:`osm_kls.optimize.FORMULATIONS`)."""

    def __call__(
        self,
        problem: SurveyProblem,
        options: SolveOptions,
        *,
        start: NDArray[np.int64] | None,
        progress: Progress | None,
        incumbent: IncumbentCallback | None,
    ) -> MilpResult: ...


class SolverProcessError(RuntimeError):
    """The solver process ended without a result (crash, error or overrun)."""


class SolverInterruptedError(SolverProcessError):
    """Ctrl-C (KeyboardInterrupt) stopped the solve."""


def grace(time_limit: float) -> float:
    """Seconds a solve may overrun its time limit before it is stopped."""
    return 10.0 + 0.1 * time_limit


def _context() -> Any:
    """Fork where the platform has it (fast, nothing to re-import), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _child(
    connection: Connection,
    function: Formulation,
    problem: SurveyProblem,
    options: SolveOptions,
    start: NDArray[np.int64] | None,
) -> None:
    # the forked child never collects the caller's garbage: destroying there a HiGHS model the
    # caller had solved aborted the child (std::system_error from HiGHS, seen in the test suite)
    gc.freeze()
    # Ctrl-C in the terminal signals this process too: the parent stops it and keeps its tours
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def report(message: str) -> None:
        connection.send(("progress", message))

    def found(arcs: NDArray[np.int64], objective: float, bound: float) -> None:
        connection.send(("incumbent", Incumbent(np.asarray(arcs, np.int64), objective, bound)))

    try:
        result = function(problem, options, start=start, progress=report, incumbent=found)
    except BaseException as exc:  # every failure goes back to the parent as text
        connection.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
    else:
        connection.send(("result", result))
    finally:
        connection.close()


def run_isolated(
    function: Formulation,
    problem: SurveyProblem,
    options: SolveOptions,
    *,
    start: NDArray[np.int64] | None,
    found: Found,
    progress: Progress | None = None,
) -> MilpResult:
    """Call ``function(problem, options, start=, progress=, incumbent=)`` in a child process.

    ``incumbent`` (an :data:`.IncumbentCallback`) sends each better tour to this process, which
    hands it to ``found`` as it comes.

    Raises
    ------
    SolverInterruptedError
        On Ctrl-C (KeyboardInterrupt) while waiting: the child is stopped.
    SolverProcessError
        When the child raises, dies, or runs past ``options.time_limit`` and its
        :func:`grace`.
    """
    if multiprocessing.current_process().daemon:
        # a daemonic process (a worker of a Dask cluster started with daemonic workers) may
        # not have children: solve here, without the protection of a process of its own, and
        # on one thread, as HiGHS fails when one process runs it with another thread count
        log.info("daemonic process: the solver runs in it, on one thread, not in a child")
        return function(
            problem,
            options.replace(threads=1),
            start=start,
            progress=progress,
            incumbent=lambda arcs, objective, bound: found(Incumbent(arcs, objective, bound)),
        )
    time_limit = options.time_limit
    context = _context()
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(
        target=_child,
        args=(sender, function, problem, options, start),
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
    reading = False
    try:
        while True:
            if receiver.poll(_POLL):
                reading = True
                try:
                    kind, payload = receiver.recv()
                except EOFError:
                    break
                reading = False
                if kind == "progress":
                    if progress is not None:
                        progress(payload)
                elif kind == "incumbent":
                    found(payload)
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
    except KeyboardInterrupt:
        child.kill()
        child.join(timeout=5)
        if not reading:  # a message cut short would leave the pipe unreadable
            _hand_on_incumbents(receiver, found)
        raise SolverInterruptedError("interrupted (Ctrl-C)") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join(timeout=5)
        receiver.close()


def _hand_on_incumbents(receiver: Connection, found: Found) -> None:
    """Hand the incumbents among the messages still in the pipe to ``found``."""
    try:
        while receiver.poll():
            kind, payload = receiver.recv()
            if kind == "incumbent":
                found(payload)
    except (EOFError, OSError, pickle.UnpicklingError):
        pass  # the child was killed while it wrote: what came before is complete


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        return f"signal {signal.Signals(-code).name}"
    return f"exit code {code}"
