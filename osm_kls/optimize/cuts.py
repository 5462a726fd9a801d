"""Connectivity by cutset inequalities, separated by iterative row generation.

Solve the covering model without connectivity; if the chosen arcs fall apart into several
pieces, add for each piece W a cut "a tour that enters W must also leave it" and solve again.
The cuts are separated on integer solutions in our own loop (no solver callbacks), which keeps
CBC's threads usable and cannot crash the process. Static cuts from coverage are added up
front: the edges that can see a segment must be entered from outside when the tour surely has
a node elsewhere.

A cut for node set W with arcs leaving W, delta+(W), reads

    sum(x[a] for a in delta+(W)) >= 1          when the tour surely touches W and its outside,
    sum(x[a] for a in delta+(W)) >= x[b]       for a chosen arc b inside W otherwise,

where "surely touches W" holds when some segment can only be seen from arcs inside W, and
"surely touches the outside" when the root lies outside W or some segment has no viewing arc
inside W.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import mip
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ._model import STATUS_NAMES, ArcModel, arc_model, set_start
from .heuristic import joined_tour
from .problem import SurveyProblem
from .result import MilpResult

log = logging.getLogger(__name__)

Progress = Callable[[str], None]


def pieces(problem: SurveyProblem, arcs: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """Node sets of the weakly connected pieces formed by some arcs."""
    if len(arcs) == 0:
        return []
    matrix = coo_matrix(
        (np.ones(len(arcs)), (problem.tail[arcs], problem.head[arcs])),
        shape=(problem.n_nodes, problem.n_nodes),
    )
    _, label = connected_components(matrix, directed=False)
    used = np.unique(np.concatenate([problem.tail[arcs], problem.head[arcs]]))
    return [used[label[used] == k] for k in np.unique(label[used])]


class _CutSeparator:
    """Finds valid cutset inequalities for node sets of the problem."""

    def __init__(self, problem: SurveyProblem) -> None:
        self.problem = problem
        self.seen = set()  # type: set[bytes]

    def cut(
        self, inside: NDArray[np.bool_], chosen: NDArray[np.int64]
    ) -> tuple[NDArray[np.int64], int | None] | None:
        """Return ``(leaving arcs, rhs arc or None for rhs 1)`` for W = ``inside``, if valid."""
        p = self.problem
        arc_inside = inside[p.tail] & inside[p.head]
        touches_outside = (p.root is not None and not inside[p.root]) or any(
            not arc_inside[rows].any() for rows in p.cover
        )
        if not touches_outside:
            return None
        key = np.packbits(inside).tobytes()
        if key in self.seen:
            return None
        self.seen.add(key)
        leaving = np.flatnonzero(inside[p.tail] & ~inside[p.head])
        touches_inside = any(arc_inside[rows].all() for rows in p.cover) or any(
            inside[n] for n, _ in p.tie_nodes
        )
        if touches_inside:
            return leaving, None
        inner = chosen[arc_inside[chosen]]
        return (leaving, int(inner[0])) if len(inner) else None


def _add_cut(base: ArcModel, leaving: NDArray[np.int64], rhs_arc: int | None) -> None:
    lhs = mip.xsum(base.x[int(a)] for a in leaving)
    base.model.add_constr(lhs >= (1 if rhs_arc is None else base.x[rhs_arc]))


def static_cuts(
    problem: SurveyProblem, separator: _CutSeparator
) -> list[tuple[NDArray[np.int64], int | None]]:
    """Cuts around the nodes that can see each segment (rhs 1 where valid)."""
    cuts = []
    for rows in problem.cover:
        inside = np.zeros(problem.n_nodes, dtype=bool)
        inside[problem.tail[rows]] = True
        inside[problem.head[rows]] = True
        found = separator.cut(inside, np.zeros(0, np.int64))
        if found is not None and found[1] is None:
            cuts.append(found)
    return cuts


def solve_cuts(
    problem: SurveyProblem,
    *,
    time_limit: float,
    mip_gap: float,
    threads: int,
    seed: int,
    start: NDArray[np.int64] | None = None,
    progress: Progress | None = None,
) -> MilpResult:
    """Solve the covering tour by cutset row generation with CBC.

    Returns the best connected tour: the MILP's when it is connected, else ``start``.
    """
    began = time.perf_counter()
    base = arc_model(problem, seed=seed, threads=threads or -1, name="osm_kls_cuts")
    base.model.max_mip_gap = mip_gap
    separator = _CutSeparator(problem)
    for leaving, rhs in static_cuts(problem, separator):
        _add_cut(base, leaving, rhs)
    best = start
    best_value = float(problem.weight[start].sum()) if start is not None else float("inf")
    bound = -float("inf")
    status = "no_solution"
    iteration = 0
    while True:
        iteration += 1
        remaining = time_limit - (time.perf_counter() - began)
        if remaining <= 0:
            status = "feasible" if best is not None else "no_solution"
            break
        set_start(base, best)
        result = base.model.optimize(max_seconds=remaining)
        name = STATUS_NAMES.get(result, "no_solution")
        if name == "infeasible":
            status = "infeasible"
            best = None
            break
        if name == "no_solution":
            status = "feasible" if best is not None else "no_solution"
            break
        bound = max(bound, float(base.model.objective_bound))
        chosen = base.selected()
        parts = pieces(problem, chosen)
        value = float(base.model.objective_value)
        if progress:
            progress(
                f"round {iteration}: {len(parts)} piece(s), objective {value:.2f}, bound {bound:.2f}"
            )
        repaired = joined_tour(problem, chosen)
        if repaired is not None and problem.weight[repaired].sum() < best_value - 1e-9:
            best, best_value = repaired, float(problem.weight[repaired].sum())
        if len(parts) <= 1:
            if value <= best_value:
                best, best_value = chosen, value
            status = "optimal" if name == "optimal" else "feasible"
            break
        added = 0
        for part in parts:
            inside = np.zeros(problem.n_nodes, dtype=bool)
            inside[part] = True
            for mask in (inside, ~inside):
                found = separator.cut(mask, chosen)
                if found is not None:
                    _add_cut(base, *found)
                    added += 1
        if added == 0:
            log.warning("cut separation found no violated cut; stopping with the best tour")
            status = "feasible" if best is not None else "no_solution"
            break
    return MilpResult(
        status=status,
        arcs=best if best is not None else np.zeros(0, np.int64),
        objective=best_value if best is not None else float("nan"),
        bound=bound,
        seconds=time.perf_counter() - began,
        formulation="cuts",
        n_vars=base.model.num_cols,
        n_constraints=base.model.num_rows,
        iterations=iteration,
    )
