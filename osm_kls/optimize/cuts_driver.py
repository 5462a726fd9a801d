"""The ``cuts`` formulation: the edge model solved with cuts added as the solve goes.

The edge model (:mod:`.edge_model`) states coverage and even degrees; connectivity comes from
cuts (:mod:`.separation`), added in two phases:

1. at the root, on fractional LP solutions: cutsets by max-flow (smallest minimum cuts until
   the bound stalls, then the largest) and parity cuts. This LP runs on HiGHS whatever the
   MILP's solver: its warm-started dual simplex re-solves after new cuts far faster than CBC's.
   When the tour rounded from its last solution meets its bound, that tour is proven optimal
   and no MILP runs;
2. on integer solutions, the cutsets of the connected pieces of the chosen edges. On CBC and
   HiGHS the MILP is solved again until the chosen edges form one piece; that loop never calls
   back into the solver, so CBC may use all threads and cannot crash inside a callback. On
   SCIP a constraint handler (:mod:`._scip`) adds them inside the search, for every integer LP
   solution and heuristic candidate, and separates the cheap cutsets (LP support pieces) and
   parity cuts at the nodes of its tree.

Between the two, the MILP restricted to the root LP's support gives a tour, and with
``Levers.lns`` the window search (:mod:`.lns`) improves the best tour on the same MILP, all but
a window of edges fixed, for :data:`_LNS_SHARE` of the time limit.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import mip
import numpy as np
from numpy.typing import NDArray

from ._isolated import IncumbentCallback
from .backend import Outcome, Row, Start
from .edge_model import EdgeModel, true_bound
from .fixing import closable_passes
from .levers import DEFAULT_LEVERS, Levers
from .problem import ArcArray, SurveyProblem, pieces
from .result import MilpResult, tour_status
from .root_lp import drop_slack_cuts, lp_tour, root_loop
from .separation import Separator
from .tolerances import ABSOLUTE_GAP
from .tours.construction import repaired_tour
from .tours.lns import window_search
from .tours.local_search import improved_tour
from .tours.restricted import restricted_tour

__all__ = ["solve_cuts"]

log = logging.getLogger(__name__)

Progress = Callable[[str], None]

#: Share of the time limit the root cut loop may use at most.
_ROOT_SHARE = 0.4
#: Share of the time limit for the MILP restricted to the root LP's support.
_SUPPORT_SHARE = 0.1
#: Share of the time limit for the window search (:mod:`.lns`; with ``Levers.lns``).
_LNS_SHARE = 0.3
#: The solver of the root cut loop: HiGHS re-solves the LP after new cuts by warm-started dual
#: simplex (CBC's ``relax`` solves took 10x longer on the bench).
_LP_SOLVER = "highs"


class _Search:
    """The state of one solve: its clock, the best tour so far and the best proven bound.

    ``incumbent`` is called with every tour better than those before (not with ``start``).
    """

    def __init__(
        self,
        problem: SurveyProblem,
        *,
        time_limit: float,
        mip_gap: float,
        start: ArcArray | None,
        incumbent: IncumbentCallback | None,
    ) -> None:
        self.began = time.perf_counter()
        self.problem = problem
        self.time_limit = time_limit
        self.mip_gap = mip_gap
        self.incumbent = incumbent
        self.best = start
        self.best_value = float(problem.weight[start].sum()) if start is not None else math.inf
        self.bound = -math.inf

    def remaining(self) -> float:
        """Seconds left of the time limit."""
        return self.time_limit - (time.perf_counter() - self.began)

    def offer(self, tour: ArcArray | None) -> bool:
        """Make ``tour`` the best one if it is cheaper; return whether it was."""
        if tour is None or self.problem.weight[tour].sum() >= self.best_value - 1e-9:
            return False
        self.best, self.best_value = tour, float(self.problem.weight[tour].sum())
        if self.incumbent is not None:
            self.incumbent(tour, self.best_value, self.bound)
        return True

    def raise_bound(self, bound: float) -> None:
        """Take a proven lower bound (of the true objective) into account."""
        self.bound = max(self.bound, bound)

    def proven(self) -> bool:
        """Whether the bound proves the best tour optimal (within the requested gap)."""
        if self.best is None:
            return False
        return self.best_value - self.bound <= max(
            self.mip_gap * abs(self.best_value), ABSOLUTE_GAP
        )

    def result(self, model: mip.Model, iterations: int, status_name: str) -> MilpResult:
        """The result: the best tour, its status by its gap to the bound (:func:`tour_status`)."""
        if self.best is not None:
            status = tour_status(self.best_value, self.bound, self.mip_gap)
        else:
            status = "infeasible" if status_name == "infeasible" else "no_solution"
        return MilpResult(
            status=status,
            arcs=self.best if self.best is not None else np.zeros(0, np.int64),
            objective=self.best_value if self.best is not None else float("nan"),
            bound=self.bound,
            seconds=time.perf_counter() - self.began,
            formulation="cuts",
            n_vars=model.num_cols,
            n_constraints=model.num_rows,
            iterations=iterations,
        )


def solve_cuts(
    problem: SurveyProblem,
    *,
    time_limit: float,
    mip_gap: float,
    threads: int,
    seed: int,
    start: ArcArray | None = None,
    progress: Progress | None = None,
    solver: str = "cbc",
    incumbent: IncumbentCallback | None = None,
    levers: Levers = DEFAULT_LEVERS,
) -> MilpResult:
    """Solve the covering tour on the edge model with cutset separation.

    Returns the best connected tour found: the MILP's when it is connected, else the best
    repaired or warm-start tour, with the best proven bound. ``incumbent`` is called with every
    tour better than those before (not with ``start``).
    """
    search = _Search(
        problem, time_limit=time_limit, mip_gap=mip_gap, start=start, incumbent=incumbent
    )
    say = progress or (lambda message: None)
    lp = EdgeModel(problem, seed=seed, threads=threads, solver=_LP_SOLVER, relaxed=True)
    lp_cuts = Separator(lp, exact_parity=levers.exact_parity)
    search.raise_bound(root_loop(lp, lp_cuts, search.began + time_limit * _ROOT_SHARE, say))
    values, rounded, fixing = None, None, None
    if lp.cuts:
        outcome = lp.backend.run(lp.model, max(search.remaining(), 1e-3))
        values = lp.values() if outcome.values is None else outcome.values
        if outcome.status == "optimal":
            fixing = (values, lp.reduced_costs(), outcome.objective)
        drop_slack_cuts(lp, lp_cuts, values)
        say(f"root LP: bound {search.bound:.2f}, kept {len(lp.cuts)} tight cuts of {lp.n_cuts}")
        rounded = lp_tour(lp, values)
        if search.offer(rounded):
            say(f"tour rounded from the root LP: objective {search.best_value:.2f}")
    if search.proven():
        say(f"the bound {search.bound:.2f} proves the tour optimal: no MILP needed")
        return search.result(lp.model, 0, "no_solution")
    milp = EdgeModel(problem, seed=seed, threads=threads, solver=solver)
    milp_cuts = Separator(milp, exact_parity=levers.exact_parity)
    milp.model.max_mip_gap = mip_gap
    milp.add(lp.cut_rows)
    if values is not None:
        seconds = min(search.remaining(), time_limit * _SUPPORT_SHARE)
        if search.offer(_support_tour(milp, milp_cuts, values, seconds, rounded)):
            say(f"tour on the root LP support: objective {search.best_value:.2f}")
    if levers.lns:
        _lns_phase(search, milp, milp_cuts, say)
    if levers.reduced_cost_fixing and fixing is not None and search.best is not None:
        first, second = closable_passes(lp, *fixing, search.best, search.best_value)
        milp.close_passes(first, second)
        say(
            f"reduced-cost fixing: {first.sum()} of {len(first)} edges closed, "
            f"{(second & ~first).sum()} more walked at most once"
        )
    return _final_phase(search, milp, milp_cuts, say)


def _support_tour(
    milp: EdgeModel,
    separator: Separator,
    values: NDArray[np.float64],
    seconds: float,
    tour: ArcArray | None,
) -> ArcArray | None:
    """The LP-rounded ``tour`` improved by the MILP restricted to the LP solution's support.

    ``tour`` is the restricted MILP's start (CBC rarely finds a first solution of it on its
    own) and is returned when nothing better is found.
    """
    if seconds <= 0:
        return tour
    in_tour = np.isin(milp.arcs, tour if tour is not None else []).any(axis=1)
    reopen = milp.close_edges(~((values[milp.u_index] > 1e-6) | in_tour))
    try:
        return restricted_tour(milp, separator, seconds, tour)
    finally:
        reopen()


def _lns_phase(search: _Search, milp: EdgeModel, separator: Separator, say: Progress) -> None:
    """Improve the best tour by the window search for :data:`_LNS_SHARE` of the time limit."""
    if search.best is None or search.proven():
        return
    seconds = min(search.remaining(), search.time_limit * _LNS_SHARE)
    window_search(
        milp,
        separator,
        search.best,
        until=time.perf_counter() + seconds,
        offer=search.offer,
        say=say,
        done=search.proven,
    )
    say(f"LNS: done, objective {search.best_value:.2f}")


def _final_phase(
    search: _Search, milp: EdgeModel, separator: Separator, progress: Progress
) -> MilpResult:
    """The MILP over the whole graph with the time left, its solutions cut until connected.

    Every solution the solver ends a solve with becomes a tour (improved when connected, else
    repaired) offered to the search; the solve stops once the bound proves the best tour.
    """
    if search.proven():
        return search.result(milp.model, 0, "no_solution")
    problem = search.problem

    def resume(outcome: Outcome, rows: list[Row]) -> Start | None:
        search.raise_bound(true_bound(outcome.bound))
        assert outcome.values is not None  # resume is called with solutions only
        chosen = milp.walk(outcome.values)
        search.offer(repaired_tour(problem, chosen) if rows else improved_tour(problem, chosen))
        progress(
            f"MILP round {outcome.rounds}: {len(pieces(problem, chosen))} piece(s), incumbent "
            f"{search.best_value:.2f}, bound {search.bound:.2f}"
        )
        return None if search.proven() else milp.start_values(search.best)

    outcome = milp.backend.run(
        milp.model,
        search.remaining(),
        start=milp.start_values(search.best),
        lazy=lambda values: separator.separate(values, integer=True),
        separate=lambda values: separator.separate(values, integer=False, flows=False),
        progress=progress,
        resume=resume,
    )
    search.raise_bound(true_bound(outcome.bound))
    progress(
        f"MILP on {milp.backend.name}: {outcome.status}, incumbent {search.best_value:.2f}, "
        f"bound {search.bound:.2f}"
    )
    return search.result(milp.model, outcome.rounds, outcome.status)
