"""The driver of the ``cuts`` formulation: the edge model solved with cuts added as it goes.

The edge model (:mod:`.edge_model`) states coverage and even degrees; connectivity comes from
cuts (:mod:`.separation`). The driver runs four phases on one incumbent record
(:class:`.incumbent.Record`), each with a share of the time limit:

1. the root cut loop (:mod:`.root_lp`) on the LP, on HiGHS whatever the MILP's solver; when
   the tour rounded from its last solution meets its bound, that tour is proven optimal and no
   MILP runs;
2. the MILP restricted to the root LP's support (:func:`.tours.restricted.restricted_tour`),
   started from the rounded tour;
3. with ``Levers.lns``, the window search (:mod:`.tours.lns`), all but a window of edges fixed,
   for :data:`_LNS_SHARE` of the time limit;
4. the MILP over the whole graph with the time left, on the chosen solver's backend
   (:mod:`.backend`): on CBC and HiGHS solved again with the cutsets of the pieces of its
   disconnected solutions until one is connected (never called back, so CBC may use all
   threads); on SCIP with those cutsets, and the cheap cutsets and parity cuts at the nodes of
   its tree, added by a constraint handler inside the search.
"""

from __future__ import annotations

import time

import mip
import numpy as np
from numpy.typing import NDArray

from .backend import Outcome, Progress, Row, Start
from .edge_model import EdgeModel, true_bound
from .fixing import closable_passes
from .incumbent import IncumbentCallback, Record
from .options import SolveOptions
from .problem import ArcArray, SurveyProblem, pieces
from .result import MilpResult, tour_status
from .root_lp import drop_slack_cuts, lp_tour, root_loop
from .separation import Separator
from .tours.construction import repaired_tour
from .tours.lns import Windows, window_search
from .tours.local_search import improved_tour
from .tours.restricted import restricted_tour

__all__ = ["solve_cuts"]

#: Share of the time limit the root cut loop may use at most.
_ROOT_SHARE = 0.4
#: Share of the time limit for the MILP restricted to the root LP's support.
_SUPPORT_SHARE = 0.1
#: Share of the time limit for the window search (:mod:`.tours.lns`; with ``Levers.lns``).
_LNS_SHARE = 0.3
#: Share of the time limit kept for the final MILP over the whole graph, the phase that proves.
_FINAL_SHARE = 0.2
#: The solver of the root cut loop: HiGHS re-solves the LP after new cuts by warm-started dual
#: simplex (CBC's ``relax`` solves took 10x longer on the bench).
_LP_SOLVER = "highs"


class _Clock:
    """The time limit of one solve, counted from its start."""

    def __init__(self, time_limit: float) -> None:
        self.began = time.perf_counter()
        self.time_limit = time_limit

    def remaining(self) -> float:
        """Seconds left of the time limit."""
        return self.time_limit - (time.perf_counter() - self.began)

    def share(self, share: float) -> float:
        """Seconds for a phase that may take ``share`` of the time limit.

        At most those left once :data:`_FINAL_SHARE` of the limit is set aside for the final
        MILP (a root loop that overran its share under load would else leave it nothing).
        """
        left = self.remaining() - self.time_limit * _FINAL_SHARE
        return max(0.0, min(left, self.time_limit * share))


def _result(
    record: Record, clock: _Clock, model: mip.Model, iterations: int, status: str
) -> MilpResult:
    """The result: the best tour, its status by its gap to the bound (:func:`tour_status`)."""
    best = record.best
    if best is not None:
        status = tour_status(best.objective, record.bound, record.mip_gap)
    elif status != "infeasible":
        status = "no_solution"
    return MilpResult(
        status=status,
        arcs=best.arcs if best is not None else np.zeros(0, np.int64),
        objective=best.objective if best is not None else float("nan"),
        bound=record.bound,
        seconds=time.perf_counter() - clock.began,
        formulation="cuts",
        found_by="cuts",
        n_vars=model.num_cols,
        n_constraints=model.num_rows,
        iterations=iterations,
    )


def solve_cuts(
    problem: SurveyProblem,
    options: SolveOptions,
    *,
    start: ArcArray | None = None,
    progress: Progress | None = None,
    incumbent: IncumbentCallback | None = None,
) -> MilpResult:
    """Solve the covering tour on the edge model with cutset separation.

    Returns the best connected tour found: the MILP's when it is connected, else the best
    repaired or warm-start tour, with the best proven bound. ``options`` gives the time limit,
    gap, solver, threads, seed and the :class:`.Levers` of the phases. ``incumbent`` is called
    with every tour better than those before (not with ``start``).
    """
    clock = _Clock(options.time_limit)
    levers = options.levers
    record = Record(problem.weight, mip_gap=options.mip_gap, start=start, incumbent=incumbent)
    progress = progress or (lambda message: None)
    seed, threads = options.seed, options.threads
    lp = EdgeModel(problem, seed=seed, threads=threads, solver=_LP_SOLVER, relaxed=True)
    lp_cuts = Separator(lp, exact_parity=levers.exact_parity)
    root_until = clock.began + options.time_limit * _ROOT_SHARE
    record.raise_bound(root_loop(lp, lp_cuts, root_until, progress))
    values, rounded, fixing = None, None, None
    if lp.cuts:
        outcome = lp.backend.run(lp.model, max(clock.remaining(), 1e-3))
        values = lp.values() if outcome.values is None else outcome.values
        if outcome.status == "optimal":
            fixing = (values, lp.reduced_costs(), outcome.objective)
        drop_slack_cuts(lp, lp_cuts, values)
        progress(
            f"root LP: bound {record.bound:.2f}, kept {len(lp.cuts)} tight cuts of {lp.n_cuts}"
        )
        rounded = lp_tour(lp, values)
        if record.offer(rounded):
            progress(f"tour rounded from the root LP: objective {record.objective:.2f}")
    if record.proven():
        progress(f"the bound {record.bound:.2f} proves the tour optimal: no MILP needed")
        return _result(record, clock, lp.model, 0, "no_solution")
    milp = EdgeModel(problem, seed=seed, threads=threads, solver=options.solver)
    milp_cuts = Separator(milp, exact_parity=levers.exact_parity)
    milp.model.max_mip_gap = options.mip_gap
    milp.add(lp.cut_rows)
    if values is not None:
        seconds = clock.share(_SUPPORT_SHARE)
        if record.offer(_support_tour(milp, milp_cuts, values, seconds, rounded)):
            progress(f"tour on the root LP support: objective {record.objective:.2f}")
    if levers.lns:
        _lns_phase(record, clock, milp, milp_cuts, progress)
    if levers.reduced_cost_fixing and fixing is not None and record.best is not None:
        first, second = closable_passes(lp, *fixing, record.best.arcs, record.objective)
        milp.close_passes(first, second)
        progress(
            f"reduced-cost fixing: {first.sum()} of {len(first)} edges closed, "
            f"{(second & ~first).sum()} more walked at most once"
        )
    return _final_phase(record, clock, milp, milp_cuts, progress)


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


def _lns_phase(
    record: Record, clock: _Clock, milp: EdgeModel, separator: Separator, progress: Progress
) -> None:
    """Improve the best tour by the window search for :data:`_LNS_SHARE` of the time limit."""
    if record.best is None or record.proven():
        return
    until = time.perf_counter() + clock.share(_LNS_SHARE)
    window_search(milp, separator, record, Windows(until), progress=progress)
    progress(f"LNS: done, objective {record.objective:.2f}")


def _final_phase(
    record: Record, clock: _Clock, milp: EdgeModel, separator: Separator, progress: Progress
) -> MilpResult:
    """The MILP over the whole graph with the time left, its solutions cut until connected.

    Every solution the solver ends a solve with becomes a tour (improved when connected, else
    repaired) offered to the search; the solve stops once the bound proves the best tour.
    """
    if record.proven():
        return _result(record, clock, milp.model, 0, "no_solution")
    problem = milp.problem

    def resume(outcome: Outcome, rows: list[Row]) -> Start | None:
        record.raise_bound(true_bound(outcome.bound))
        assert outcome.values is not None  # resume is called with solutions only
        chosen = milp.solution_arcs(outcome.values)
        record.offer(repaired_tour(problem, chosen) if rows else improved_tour(problem, chosen))
        progress(
            f"MILP round {outcome.rounds}: {len(pieces(problem, chosen))} piece(s), incumbent "
            f"{record.objective:.2f}, bound {record.bound:.2f}"
        )
        return None if record.proven() else milp.start_values(record.arcs)

    outcome = milp.backend.run(
        milp.model,
        clock.remaining(),
        start=milp.start_values(record.arcs),
        lazy=lambda values: separator.separate(values, integer=True),
        separate=lambda values: separator.separate(values, integer=False, flows=False),
        progress=progress,
        resume=resume,
    )
    record.raise_bound(true_bound(outcome.bound))
    progress(
        f"MILP on {milp.backend.name}: {outcome.status}, incumbent {record.objective:.2f}, "
        f"bound {record.bound:.2f}"
    )
    return _result(record, clock, milp.model, outcome.rounds, outcome.status)
