"""The MILP of the edge model solved as its variable bounds stand, until its tour is connected.

Both the MILP restricted to the root LP's support (:mod:`..cuts_driver`) and the windows of the
large-neighbourhood search (:mod:`.lns`) fix or close edges by their bounds and then call
:func:`restricted_tour`; on SCIP connectivity is enforced inside its search (:func:`on_scip`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from ..backend import STATUS_NAMES, quiet_stdout
from ..backend._scip import ScipOutcome, solve_scip
from ..edge_model import EdgeModel
from ..problem import ArcArray, pieces
from ..separation import Separator
from .construction import cheapest, repaired_tour
from .local_search import improved_tour

__all__ = ["on_scip", "restricted_tour"]


def on_scip(
    milp: EdgeModel,
    separator: Separator,
    seconds: float,
    arcs: ArcArray | None,
    progress: Callable[[str], None] | None = None,
) -> ScipOutcome:
    """Solve on SCIP, connectivity enforced in its tree; ``arcs`` is the start tour."""
    return solve_scip(
        milp.model,
        time_limit=seconds,
        mip_gap=milp.model.max_mip_gap,
        seed=milp.model.seed,
        start=milp.start_values(arcs) if arcs is not None and len(arcs) else (),
        lazy=lambda values: separator.separate(values, integer=True),
        separate=lambda values: separator.separate(values, integer=False, flows=False),
        progress=progress,
    )


def restricted_tour(
    milp: EdgeModel, separator: Separator, seconds: float, tour: ArcArray | None
) -> ArcArray | None:
    """The cheapest of ``tour`` and the MILP's tour with the model's bounds as they stand.

    ``tour`` (feasible under those bounds) is the MILP's start: CBC rarely finds a first
    solution of a restricted model on its own. On CBC and HiGHS the MILP is solved again with
    the cutsets of its disconnected solutions (each repaired into a tour on the way) until one
    is connected or ``seconds`` run out; on SCIP once, with connectivity in its search. A
    connected solution is improved by :func:`.local_search.improved_tour`.
    """
    problem = milp.problem
    if milp.solver == "scip":
        solution = on_scip(milp, separator, seconds, tour).values
        if solution is None:
            return tour
        return cheapest(problem, improved_tour(problem, milp.walk(solution)), tour)
    began = time.perf_counter()
    while (left := seconds - (time.perf_counter() - began)) > 0:
        milp.set_start(tour)
        with quiet_stdout():
            status = STATUS_NAMES.get(milp.model.optimize(max_seconds=left), "no_solution")
        if status not in ("optimal", "feasible"):
            break
        chosen = milp.selected()
        if len(pieces(problem, chosen)) == 1:
            return cheapest(problem, improved_tour(problem, chosen), tour)
        tour = cheapest(problem, repaired_tour(problem, chosen), tour)
        if not milp.add(separator.separate(milp.values(), integer=True)):
            break
    return tour
