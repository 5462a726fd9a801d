"""The MILP step (paper section 3.5): the cheapest closed tour that covers every façade segment.

:func:`solve` is the one door. It builds the greedy tour (:mod:`.tours`), then solves in a child
process (:mod:`._isolated`) by a formulation: ``"cuts"`` (the edge model with cuts added as the
solve goes, :mod:`.cuts_driver`, the default) or ``"flow"`` (the paper's single-commodity flow
on the arc model, :mod:`.flow`), the other with the time left when one fails. Every tour found
goes to one :class:`~.incumbent.Record`, so none is lost: when the process dies, hangs, or
Ctrl-C stops it, the plan is the best tour so far (or the greedy one). The solvers behind both
formulations are reached through :mod:`.backend`.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import time

import numpy as np
from numpy.typing import NDArray

from .._errors import InfeasiblePlanError, SolverError
from ._isolated import SolverInterruptedError, SolverProcessError, run_isolated
from .backend import Progress
from .cuts_driver import solve_cuts
from .flow import solve_flow
from .incumbent import SAME, Incumbent, Record
from .levers import Levers
from .options import DEFAULT_OPTIONS, SolveOptions
from .problem import CandidateEdges, SurveyProblem, build_problem
from .result import MilpResult, tour_status
from .tours.construction import greedy_tour

__all__ = [
    "FORMULATIONS",
    "CandidateEdges",
    "Levers",
    "MilpResult",
    "SolveOptions",
    "SurveyProblem",
    "build_problem",
    "greedy_tour",
    "solve",
]

#: The formulations, tried in this order after the requested one fails.
FORMULATIONS = {"cuts": solve_cuts, "flow": solve_flow}

log = logging.getLogger(__name__)


def solve(
    problem: SurveyProblem,
    options: SolveOptions = DEFAULT_OPTIONS,
    *,
    start: NDArray[np.int64] | None = None,
    progress: Progress | None = None,
) -> tuple[MilpResult, NDArray[np.int64] | None]:
    """Solve a survey problem within ``options.time_limit`` seconds, the greedy tour included.

    Parameters
    ----------
    problem
        The survey problem (:func:`.build_problem`).
    options
        How to solve it (:class:`.SolveOptions`: formulation, solver, limits, seed, levers).
    start
        A known tour (arc positions, closed, connected, covering); the solver then starts from
        the cheaper of it and the greedy tour.
    progress
        Called with a line of text at every step of the search.

    Returns
    -------
    result
        The solver's outcome. When every formulation failed (or Ctrl-C stopped the search), a
        ``feasible`` result with the best tour any of them reported, else the greedy tour;
        its bound is the best one reported (``-inf`` if none) and its model size 0. When the
        solver found no tour in time, the best tour so far with the solver's bound. Its
        ``found_by`` names who found the tour (a formulation, ``"greedy"`` or ``"start"``).
    heuristic
        Arcs of the greedy warm-start tour (``None`` when it found none).

    Raises
    ------
    InfeasiblePlanError
        When no tour satisfies coverage, tie points and the start together.
    SolverError
        When no covering tour is known at the end, not even the greedy one: the solver failed
        in every formulation (the requested one is tried first, then the others with the time
        left and the best tour so far as their start, each failure logged), or found no tour
        within the time limit. Every solve runs in a child process (:mod:`._isolated`), so a
        solver crash or hang ends there, not in the caller.
    """
    began = time.perf_counter()
    greedy = greedy_tour(problem)
    record = Record(problem.weight, mip_gap=options.mip_gap)
    if record.offer(greedy, "greedy") and progress:
        elapsed = time.perf_counter() - began
        progress(f"greedy tour: objective {record.objective:.2f} ({elapsed:.1f} s)")
    record.offer(start, "start")
    order = [options.formulation] + [f for f in FORMULATIONS if f != options.formulation]
    deadline = began + options.time_limit
    result = _first_result(problem, record, order, deadline, options, progress)
    if result is None:
        return _best_so_far(record, order[0], time.perf_counter() - began), greedy
    if result.status == "infeasible":
        raise InfeasiblePlanError(
            "no closed tour satisfies the coverage, start and tie point constraints; "
            "check that every tie point lies in open space reachable from the façades"
        )
    if not result.has_tour:
        if record.best is None:
            raise SolverError(
                "no covering tour was found within the time limit "
                f"({options.time_limit:g} s) and the greedy tour failed too (often: a tie point "
                "at a node with few edges); raise the time limit, lower the tie point's M or "
                "move it into more open space"
            )
        log.warning("the solver found no tour in time; returning the best tour found so far")
        result = dataclasses.replace(result, arcs=record.best.arcs, objective=record.objective)
    if record.objective <= result.objective + SAME:
        result = dataclasses.replace(result, found_by=record.found_by)
    bound = max(record.bound, result.bound)
    status = tour_status(result.objective, bound, options.mip_gap)
    return dataclasses.replace(result, bound=bound, status=status), greedy


def _first_result(
    problem: SurveyProblem,
    record: Record,
    order: list[str],
    deadline: float,
    options: SolveOptions,
    progress: Progress | None,
) -> MilpResult | None:
    """The result of the first formulation in ``order`` that returns one (``None``: none did).

    Each starts from the record's tour and reports its tours to the record; a failure is logged
    and the next formulation gets the time left until ``deadline`` (a ``time.perf_counter()``
    value), Ctrl-C ends the search.
    """
    failures = []
    for name in order:
        left = deadline - time.perf_counter()
        if left <= 0 and record.best is not None:
            failures.append(f"{name}: no time left")
            break
        try:
            return run_isolated(
                FORMULATIONS[name],
                problem,
                options.replace(time_limit=max(left, 1.0)),
                start=record.arcs,
                found=functools.partial(_take, record, name),
                progress=progress,
            )
        except SolverProcessError as exc:
            failures.append(f"{name}: {exc}")
            if isinstance(exc, SolverInterruptedError):
                break
            then = "trying the next" if name != order[-1] else "no formulation left"
            log.warning("the %s formulation failed (%s); %s", name, exc, then)
    if record.best is None:
        raise SolverError(
            f"the MILP solver {options.solver} failed and no covering tour was found: "
            + "; ".join(failures)
        )
    log.warning(
        "%s; the plan is the best tour found so far (%s, objective %.2f, bound %.2f)",
        "; ".join(failures),
        record.found_by,
        record.objective,
        record.bound,
    )
    return None


def _take(record: Record, name: str, incumbent: Incumbent) -> None:
    """Hand a tour the ``name`` formulation reported to the record."""
    record.take(incumbent, name)


def _best_so_far(record: Record, formulation: str, seconds: float) -> MilpResult:
    """The record's tour as the result of a search whose every formulation failed."""
    assert record.best is not None  # _first_result raised otherwise
    return MilpResult(
        status=tour_status(record.objective, record.bound, record.mip_gap),
        arcs=record.best.arcs,
        objective=record.objective,
        bound=record.bound,
        seconds=seconds,
        formulation=formulation,
        found_by=record.found_by,
        n_vars=0,
        n_constraints=0,
        iterations=0,
    )
