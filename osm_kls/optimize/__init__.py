"""The MILP step (paper section 3.5): choose the arcs of the cheapest covering closed tour.

Formulations: ``"cuts"`` (cutset row generation, the default) and ``"flow"`` (the paper's
single-commodity flow). Both start from the greedy tour of :mod:`.tours.construction`. No tour
found is lost: the solver process reports every better tour as it finds it, and when the process
dies, hangs, or Ctrl-C stops it, the plan is the best tour so far (or the greedy one).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import InfeasiblePlanError, SolverError
from ._isolated import Incumbent, SolverInterruptedError, SolverProcessError, run_isolated
from .cuts_driver import solve_cuts
from .flow import solve_flow
from .levers import DEFAULT_LEVERS, Levers
from .problem import SurveyProblem, build_problem
from .result import MilpResult, tour_status
from .tours.construction import greedy_tour

__all__ = [
    "FORMULATIONS",
    "Levers",
    "MilpResult",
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
    *,
    formulation: str = "cuts",
    solver: str = "cbc",
    time_limit: float = 600.0,
    mip_gap: float = 0.0,
    threads: int = 0,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    start: NDArray[np.int64] | None = None,
    levers: Levers = DEFAULT_LEVERS,
) -> tuple[MilpResult, NDArray[np.int64] | None]:
    """Solve a survey problem within ``time_limit`` seconds, the greedy warm start included.

    ``start`` is a known tour (arc positions, closed, connected, covering); the solver then
    starts from the cheaper of it and the greedy tour. ``levers`` switches optional parts of
    the ``cuts`` search (:class:`.Levers`).

    Returns
    -------
    result
        The solver's outcome. When every formulation failed (or Ctrl-C stopped the search), a
        ``feasible`` result with the best tour any of them reported, else the greedy tour;
        its bound is the best one reported (``-inf`` if none) and its model size 0. When the
        solver found no tour in time, the best tour so far with the solver's bound (its
        ``formulation`` names who found that tour: a formulation or ``"greedy"``).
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
        within the time limit. Every solve runs in a
        child process (:mod:`._isolated`), so a solver crash or hang ends there, not in the
        caller.
    """
    began = time.perf_counter()
    greedy = greedy_tour(problem)
    best = None
    if greedy is not None:
        best = Incumbent(greedy, float(problem.weight[greedy].sum()), -math.inf)
        if progress:
            progress(
                f"greedy tour: objective {best.objective:.2f} ({time.perf_counter() - began:.1f} s)"
            )
    found_by, bound = "greedy", -math.inf
    if start is not None and (best is None or problem.weight[start].sum() < best.objective):
        best, found_by = Incumbent(start, float(problem.weight[start].sum()), -math.inf), "start"
    options: dict[str, Any] = {"mip_gap": mip_gap, "threads": threads, "seed": seed}
    order = [formulation] + [f for f in FORMULATIONS if f != formulation]
    failures = []
    result = None
    for name in order:
        left = time_limit - (time.perf_counter() - began)
        if left <= 0 and best is not None:
            failures.append(f"{name}: no time left")
            break
        try:
            result = run_isolated(
                FORMULATIONS[name],
                problem=problem,
                start=None if best is None else best.arcs,
                progress=progress,
                solver=solver,
                time_limit=max(left, 1.0),
                **options,
                **({"levers": levers} if name == "cuts" else {}),
            )
            break
        except SolverProcessError as exc:
            if exc.best is not None:
                bound = max(bound, exc.best.bound)
                if best is None or exc.best.objective < best.objective:
                    best, found_by = exc.best, name
            failures.append(f"{name}: {exc}")
            if isinstance(exc, SolverInterruptedError):
                break
            then = "trying the next" if name != order[-1] else "no formulation left"
            log.warning("the %s formulation failed (%s); %s", name, exc, then)
    if result is None:
        if best is None:
            raise SolverError(
                f"the MILP solver {solver} failed and no covering tour was found: "
                + "; ".join(failures)
            )
        log.warning(
            "%s; the plan is the best tour found so far (%s, objective %.2f, bound %.2f)",
            "; ".join(failures),
            found_by,
            best.objective,
            bound,
        )
        return MilpResult(
            status=tour_status(best.objective, bound, mip_gap),
            arcs=best.arcs,
            objective=best.objective,
            bound=bound,
            seconds=time.perf_counter() - began,
            formulation=found_by,
            n_vars=0,
            n_constraints=0,
            iterations=0,
        ), greedy
    if result.status == "infeasible":
        raise InfeasiblePlanError(
            "no closed tour satisfies the coverage, start and tie point constraints; "
            "check that every tie point lies in open space reachable from the façades"
        )
    if not result.has_tour:
        if best is None:
            raise SolverError(
                f"no covering tour was found within the time limit ({time_limit:g} s) and the "
                "greedy tour failed too (often: a tie point at a node with few edges); raise "
                "the time limit, lower the tie point's M or move it into more open space"
            )
        log.warning("the solver found no tour in time; returning the best tour found so far")
        result = dataclasses.replace(
            result, arcs=best.arcs, objective=best.objective, formulation=found_by
        )
    bound = max(bound, result.bound)
    status = tour_status(result.objective, bound, mip_gap)
    return dataclasses.replace(result, bound=bound, status=status), greedy
