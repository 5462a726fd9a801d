"""What every solver backend takes and gives: rows, starts, callbacks and the outcome of a run."""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass

import mip
import numpy as np
from numpy.typing import NDArray

__all__ = ["Backend", "Lazy", "Outcome", "Progress", "Request", "Resume", "Row", "Start"]

#: What a solve calls with a line of progress (the one callback name across the package).
Progress = Callable[[str], None]
#: A MIP start: (variable index, value) pairs; a solver completes the values left out.
Start = Sequence[tuple[int, float]]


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


#: The rows of a model too many to state, found for a solution (every variable by index): the
#: violated ones, none when the solution satisfies them all.
Lazy = Callable[[NDArray[np.float64]], list[Row]]


@dataclass(frozen=True)
class Outcome:
    """How a run ended.

    Attributes
    ----------
    status
        ``optimal``, ``feasible``, ``infeasible`` or ``no_solution``: the solver's word (a
        solver stopped at its gap tolerance says optimal; :func:`..result.tour_status` reads
        a tour's status off the numbers instead).
    values
        The last solution, every variable by index (``None`` without one).
    objective
        Its objective (NaN without one).
    bound
        The solver's lower bound on the objective at the end of its last solve (for an LP, its
        objective).
    rounds
        Solves run: one per batch of lazy rows on python-mip, 1 on SCIP.
    """

    status: str
    values: NDArray[np.float64] | None
    objective: float
    bound: float
    rounds: int = 1


#: Called with the solution each solve ends with and the rows ``lazy`` found it violates (none:
#: the solution is accepted); returns the start of the next solve (empty: the model's start
#: stays), or ``None`` to stop after adding the rows.
Resume = Callable[[Outcome, list[Row]], Start | None]


@dataclass(frozen=True)
class Request:
    """What a run is asked besides the model and its time: see :meth:`Backend.run`."""

    start: Start = ()
    lazy: Lazy | None = None
    separate: Lazy | None = None
    progress: Progress | None = None
    resume: Resume | None = None


class Backend(abc.ABC):
    """A solver's way of building and running a python-mip model."""

    name: str

    @abc.abstractmethod
    def new_model(self, name: str, *, seed: int, threads: int) -> mip.Model:
        """An empty minimisation model, quiet, seeded, on ``threads`` cores (0: all)."""

    def run(
        self,
        model: mip.Model,
        seconds: float,
        *,
        start: Start = (),
        lazy: Lazy | None = None,
        separate: Lazy | None = None,
        progress: Progress | None = None,
        resume: Resume | None = None,
    ) -> Outcome:
        """Solve ``model`` within ``seconds``, a solution accepted only when ``lazy`` has no row.

        Parameters
        ----------
        start
            A feasible solution to start from.
        lazy
            The violated rows of an integer solution.
        separate
            The violated rows of a fractional LP solution, added as cuts where the solver
            calls back inside its tree (SCIP; python-mip's solvers do not).
        progress
            Where the solver's own progress goes (its log on CBC).
        resume
            Called with every solution a solve ends with (:data:`Resume`).
        """
        return self._run(model, seconds, Request(start, lazy, separate, progress, resume))

    @abc.abstractmethod
    def _run(self, model: mip.Model, seconds: float, request: Request) -> Outcome:
        """:meth:`run` on this solver."""

    @abc.abstractmethod
    def one_thread(self, model: mip.Model) -> AbstractContextManager[None]:
        """Solve on one thread meanwhile, where the solver can change its thread count."""
