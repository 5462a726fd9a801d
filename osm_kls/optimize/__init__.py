"""The MILP step (paper section 3.5): choose the arcs of the cheapest covering closed tour.

Formulations: ``"cuts"`` (cutset row generation, the default) and ``"flow"`` (the paper's
single-commodity flow). Both start from the greedy tour of :mod:`.heuristic`, and the plan falls
back to that tour when the solver finds nothing better within the time limit.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import InfeasiblePlanError, SolverError
from ._isolated import SolverProcessError, run_isolated
from .cuts import solve_cuts
from .flow import solve_flow
from .heuristic import greedy_tour
from .problem import SurveyProblem, build_problem
from .result import MilpResult

__all__ = ["FORMULATIONS", "MilpResult", "SurveyProblem", "build_problem", "greedy_tour", "solve"]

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
) -> tuple[MilpResult, NDArray[np.int64] | None]:
    """Solve a survey problem.

    Returns
    -------
    result
        The solver's outcome, with the greedy tour as the plan when the solver found nothing.
    heuristic
        Arcs of the greedy warm-start tour (``None`` when it found none).

    Raises
    ------
    InfeasiblePlanError
        When no tour satisfies coverage, tie points and the start together.
    SolverError
        When the solver fails in every formulation (the requested one is tried first, then the
        others with the time left, each failure logged). Every solve runs in a child process
        (:mod:`._isolated`), so a solver crash or hang ends there, not in the caller.
    """
    start = greedy_tour(problem)
    heuristic_value = float(problem.weight[start].sum()) if start is not None else None
    if progress and heuristic_value is not None:
        progress(f"greedy tour: objective {heuristic_value:.2f}")
    options: dict[str, Any] = {
        "time_limit": time_limit,
        "mip_gap": mip_gap,
        "threads": threads,
        "seed": seed,
    }
    order = [formulation] + [f for f in FORMULATIONS if f != formulation]
    failures = []
    began = time.perf_counter()
    for name in order:
        options["time_limit"] = max(time_limit - (time.perf_counter() - began), 1.0)
        try:
            result = run_isolated(
                FORMULATIONS[name],
                problem=problem,
                start=start,
                progress=progress,
                solver=solver,
                **options,
            )
            break
        except SolverProcessError as exc:
            log.warning("the %s formulation failed (%s); trying the next", name, exc)
            failures.append(f"{name}: {exc}")
    else:
        raise SolverError(f"the MILP solver {solver} failed: {'; '.join(failures)}")
    if result.status == "infeasible":
        raise InfeasiblePlanError(
            "no closed tour satisfies the coverage, start and tie point constraints; "
            "check that every tie point lies in open space reachable from the façades"
        )
    if not result.has_tour and start is not None:
        log.warning("the solver found no tour in time; returning the greedy tour")
        result = dataclasses.replace(
            result, status="feasible", arcs=start, objective=float(heuristic_value or 0.0)
        )
    return result, start
