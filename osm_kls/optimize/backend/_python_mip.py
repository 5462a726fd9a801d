"""CBC and HiGHS through python-mip: lazy rows by solving again, thread counts per solver."""

from __future__ import annotations

import abc
import contextlib
import math
import os
import time
from collections.abc import Iterator

import mip
import mip.cbc  # loaded here once, so every forked solver process inherits the bindings
import mip.highs  # instead of parsing their C headers again (0.6 s per solve)
import numpy as np

from ..tolerances import SOLVER_ABSOLUTE_GAP
from ._cbc_log import solver_log
from .interface import Backend, Outcome, Request

__all__ = ["Cbc", "Highs", "python_mip_model"]

_STATUS_NAMES = {
    mip.OptimizationStatus.OPTIMAL: "optimal",
    mip.OptimizationStatus.FEASIBLE: "feasible",
    mip.OptimizationStatus.INFEASIBLE: "infeasible",
    mip.OptimizationStatus.INT_INFEASIBLE: "infeasible",
    mip.OptimizationStatus.NO_SOLUTION_FOUND: "no_solution",
}

#: Bounds from here up are CBC's "no bound yet" (COIN_DBL_MAX is 1.8e308), never an objective.
_NO_BOUND = 1e30

#: The thread count of every HiGHS model in this process (and its forked children).
_HIGHS_THREADS: list[int] = []


def python_mip_model(name: str, *, seed: int, solver_name: str) -> mip.Model:
    """An empty minimisation model on python-mip's ``solver_name``, quiet and seeded."""
    model = mip.Model(name=name, sense=mip.MINIMIZE, solver_name=solver_name)
    model.verbose = 0
    model.seed = seed
    model.max_mip_gap_abs = SOLVER_ABSOLUTE_GAP
    return model


class _PythonMip(Backend):
    """Lazy rows on a solver that is never called back: solve, add the rows, solve again.

    So CBC may search on all threads and cannot crash inside a callback (with any thread count
    set, even 1, its threaded search aborted with heap corruption inside a cut generator).
    """

    name = ""
    solver_name = ""

    def new_model(self, name: str, *, seed: int, threads: int) -> mip.Model:
        model = python_mip_model(name, seed=seed, solver_name=self.solver_name)
        model.threads = self._threads(threads)
        return model

    @abc.abstractmethod
    def _threads(self, requested: int) -> int:
        """python-mip's thread count for ``requested`` cores (0: all)."""

    def _run(self, model: mip.Model, seconds: float, request: Request) -> Outcome:
        """Solve, and while ``lazy`` finds rows the solution violates, add them and solve again.

        ``separate`` is not used: python-mip's solvers are not called back.
        """
        start, lazy, resume = request.start, request.lazy, request.resume
        began = time.perf_counter()
        outcome = Outcome("no_solution", None, math.nan, -math.inf, 0)
        if request.progress is not None:
            model.verbose = 1  # CBC's table feeds the progress reports (see _cbc_log)
        rounds = 0
        while (left := seconds - (time.perf_counter() - began)) > 0:
            rounds += 1
            if start:
                model.start = [(model.vars[int(i)], value) for i, value in start]
            with solver_log(request.progress):
                status = model.optimize(max_seconds=left)
            outcome = _outcome(model, status, rounds)
            if outcome.values is None:
                break
            rows = lazy(outcome.values) if lazy is not None else []
            following = resume(outcome, rows) if resume is not None else start
            if not rows:
                break
            for row in rows:
                model.add_constr(row.on(model.vars))
            if following is None:
                break
            start = following
        return outcome


def _outcome(model: mip.Model, status: mip.OptimizationStatus, rounds: int) -> Outcome:
    """The outcome of the solve that just ended, with the bound it proved (:func:`_proven`)."""
    name = _STATUS_NAMES.get(status, "no_solution")
    if name not in ("optimal", "feasible"):
        return Outcome(name, None, math.nan, _proven(model.objective_bound, math.inf), rounds)
    objective = float(model.objective_value)
    # an LP's bound is its objective (HiGHS reports no bound for an LP)
    if model.num_int == 0:
        bound = objective
    elif name == "optimal":
        bound = float(model.objective_bound)
    else:
        bound = _proven(model.objective_bound, objective)
    values = np.array([v.x or 0.0 for v in model.vars])
    return Outcome(name, values, objective, bound, rounds)


def _proven(bound: float | None, objective: float) -> float:
    """The bound a MILP solve reports for a solution of ``objective`` not proven optimal.

    ``objective`` is ``inf`` without a solution. CBC reports ``min(best possible, incumbent)``,
    its best possible COIN_DBL_MAX until its search has bounded anything: stopped by its time
    limit before then, it reports 1.8e308 without a solution and the solution's objective with
    one (the MIP start's). Such a bound proves nothing and is ``-inf`` here: one at
    :data:`_NO_BOUND` or not below ``objective`` (a true bound that high would have ended the
    solve as optimal).
    """
    if bound is None or not bound < min(objective, _NO_BOUND):
        return -math.inf
    return float(bound)


class Cbc(_PythonMip):
    """CBC: all cores are -1; small solves may drop to one thread."""

    name, solver_name = "cbc", mip.CBC

    def _threads(self, requested: int) -> int:
        return requested if requested > 0 else -1

    @contextlib.contextmanager
    def one_thread(self, model: mip.Model) -> Iterator[None]:
        threads = model.threads
        model.threads = 1
        try:
            yield
        finally:
            model.threads = threads


class Highs(_PythonMip):
    """HiGHS: one thread count per process, the first it was given."""

    name, solver_name = "highs", mip.HIGHS

    def _threads(self, requested: int) -> int:
        """The first thread count HiGHS was given in this process, for every later model too.

        HiGHS runs one scheduler per process, made for the first count it is given; a model with
        another count then fails with "Unknown error" (seen with 2 threads for a covering tour
        and 1 for its sessions, and in forked solver processes of a parent that ran HiGHS).
        """
        if not _HIGHS_THREADS:
            _HIGHS_THREADS.append(requested if requested > 0 else os.cpu_count() or 1)
        return _HIGHS_THREADS[0]

    @contextlib.contextmanager
    def one_thread(self, model: mip.Model) -> Iterator[None]:
        yield  # HiGHS fails when one process changes its thread count
