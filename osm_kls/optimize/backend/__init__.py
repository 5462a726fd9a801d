"""One interface to the MILP solvers: python-mip (CBC, HiGHS) and SCIP."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import mip
import mip.cbc  # loaded here once, so every forked solver process inherits the bindings
import mip.highs  # instead of parsing their C headers again (0.6 s per solve)
import numpy as np
from numpy.typing import NDArray

from ..tolerances import SOLVER_ABSOLUTE_GAP
from ._cbc_log import quiet_stdout, solver_log

__all__ = ["SOLVERS", "STATUS_NAMES", "Row", "new_model", "quiet_stdout", "solver_log"]

STATUS_NAMES = {
    mip.OptimizationStatus.OPTIMAL: "optimal",
    mip.OptimizationStatus.FEASIBLE: "feasible",
    mip.OptimizationStatus.INFEASIBLE: "infeasible",
    mip.OptimizationStatus.INT_INFEASIBLE: "infeasible",
    mip.OptimizationStatus.NO_SOLUTION_FOUND: "no_solution",
}


@dataclass(frozen=True)
class Row:
    """A linear inequality Σ coef · var >= rhs over the model's variable indices."""

    index: NDArray[np.int64]
    coef: NDArray[np.float64]
    rhs: float

    def on(self, variables: Sequence[mip.Var]) -> mip.LinExpr:
        """The inequality over ``variables`` (the solver's own or a callback's copy)."""
        return mip.LinExpr(
            [variables[int(j)] for j in self.index],
            self.coef.tolist(),
            const=-self.rhs,
            sense=mip.GREATER_OR_EQUAL,
        )

    def violation(self, values: NDArray[np.float64]) -> float:
        """How far a solution falls short of the inequality (positive: violated)."""
        return self.rhs - float(self.coef @ values[self.index])


#: python-mip's solver per solver name; a SCIP model is built on CBC and solved as a copy in
#: SCIP (:mod:`._scip`), python-mip having no SCIP interface.
SOLVERS = {"cbc": mip.CBC, "highs": mip.HIGHS, "scip": mip.CBC}


#: The thread count of every HiGHS model in this process (and its forked children).
_HIGHS_THREADS: list[int] = []


def _highs_threads(requested: int) -> int:
    """The first thread count HiGHS was given in this process, for every later model too.

    HiGHS runs one scheduler per process, made for the first count it is given; a model with
    another count then fails with "Unknown error" (seen with 2 threads for a covering tour and
    1 for its sessions, and in forked solver processes of a parent that ran HiGHS itself).
    """
    if not _HIGHS_THREADS:
        _HIGHS_THREADS.append(requested)
    return _HIGHS_THREADS[0]


def new_model(name: str, *, seed: int, threads: int | None, solver: str) -> mip.Model:
    """An empty minimisation model, quiet, seeded, on ``threads`` cores (0: all).

    ``threads=None`` leaves the solver's default: CBC then searches without threads, the one
    mode in which its constraint callbacks are safe (with any thread count set, even 1, CBC's
    threaded search aborted with heap corruption inside a cut generator).
    """
    model = mip.Model(name=name, sense=mip.MINIMIZE, solver_name=SOLVERS[solver])
    model.verbose = 0
    model.seed = seed
    # 0 means all cores: CBC takes -1 for that, HiGHS a count
    if threads is not None:
        model.threads = threads if threads > 0 else (-1 if solver == "cbc" else os.cpu_count() or 1)
    if solver == "highs":
        model.threads = _highs_threads(model.threads)
    model.max_mip_gap_abs = SOLVER_ABSOLUTE_GAP
    return model
