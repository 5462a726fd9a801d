"""The edge model: undirected edges walked once or twice, its variables and its cuts.

Coverage does not depend on the direction of travel, so this model chooses *edges*: ``u_e = 1``
when the tour walks edge e, ``d_e = 1`` when it walks e a second time, ``z_e = u_e + d_e``. An
optimal tour never walks an edge more than twice, and every connected multigraph with even
degrees and ``z_e <= 2`` is walked by a closed tour that uses each direction of an edge at most
once (a doubled edge there and back, the single edges along Euler circuits of their own), so
this model has the optimum of the directed one (:mod:`.flow`). Its LP is stronger: a segment
counts as covered by ``u`` only, and every second pass costs ``d``.

With node variables ``y_v`` (1 when the tour visits v) and ``w_v`` (half its degree)::

    Σ_{e sees s} u_e >= 1                    every covering row
    z(δ(v)) = 2 w_v,  w_v integer            even degrees
    y_v >= u_e  for e in δ(v)                visited nodes
    d_e <= u_e                               a second pass only after a first

Connectivity comes from cuts (:mod:`.separation`), added as the solve goes (:mod:`.cuts_driver`).
"""

from __future__ import annotations

from collections.abc import Callable

import mip
import numpy as np
from numpy.typing import NDArray

from .backend import Row, backend
from .problem import ArcArray, EdgeArray, NodeId, SurveyProblem, arcs_for_passes
from .tolerances import TIE_BREAK, VIOLATION

__all__ = ["EdgeModel", "tie_broken", "true_bound"]

_GOLDEN = (5**0.5 - 1) / 2


def tie_broken(weight: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weights raised by distinct amounts that sum to less than half of :data:`TIE_BREAK`.

    Many tours have the same length on a grid; distinct weights leave one optimum for the
    search to prove. The amounts are the same in every run. The objective charges them on both
    copies ``u`` and ``d`` of an edge, so a tour carries less than :data:`TIE_BREAK` of them,
    and :func:`true_bound` turns a bound of the perturbed model into a true one.
    """
    share = (np.arange(len(weight)) * _GOLDEN) % 1.0
    return weight + TIE_BREAK / 2 * share / max(len(weight), 1)


def true_bound(perturbed: float) -> float:
    """A lower bound on the true objective from one on the :func:`tie_broken` objective."""
    return perturbed - TIE_BREAK


class EdgeModel:
    """The edge model (see the module docstring) with the cuts added to it.

    ``relaxed`` makes every variable continuous: the LP of the root cut loop, which HiGHS then
    re-solves from its last basis (python-mip's ``relax=True`` retypes every column per solve).
    """

    def __init__(
        self,
        problem: SurveyProblem,
        *,
        seed: int,
        threads: int,
        solver: str = "cbc",
        relaxed: bool = False,
    ) -> None:
        binary, integer = (mip.CONTINUOUS, mip.CONTINUOUS) if relaxed else (mip.BINARY, mip.INTEGER)
        self.problem = problem
        self.backend = backend(solver)
        self.arcs = problem.edge_arcs
        self.ends = problem.edge_ends
        self.weight = problem.weight[self.arcs[:, 0]]
        self.model = model = self.backend.new_model("osm_kls_cuts", seed=seed, threads=threads)
        n_edges = len(self.arcs)
        self.u = [model.add_var(var_type=binary, ub=1, name=f"u_{e}") for e in range(n_edges)]
        self.d = [model.add_var(var_type=binary, ub=1, name=f"d_{e}") for e in range(n_edges)]
        model.objective = mip.xsum(
            float(w) * (u + d)
            for w, u, d in zip(tie_broken(self.weight), self.u, self.d, strict=True)
        )
        for row, edges in zip(problem.cover_segments, problem.cover_edges, strict=True):
            model.add_constr(mip.xsum(self.u[int(e)] for e in edges) >= 1, name=f"cover_{row}")
        self.incident = problem.incident_edges
        self.y_index = np.full(problem.n_nodes, -1, dtype=np.int64)
        self.w: dict[NodeId, mip.Var] = {}
        for node, edges in self.incident.items():
            self.w[node] = model.add_var(var_type=integer, lb=0, ub=len(edges), name=f"w_{node}")
            model.add_constr(self.z(edges) == 2 * self.w[node], name=f"even_{node}")
            y = model.add_var(lb=0.0, ub=1.0, name=f"y_{node}")
            self.y_index[node] = y.idx
            model.add_constr(y <= mip.xsum(self.u[int(e)] for e in edges))
            for e in edges:
                model.add_constr(y >= self.u[int(e)])
        for e in range(n_edges):
            model.add_constr(self.d[e] <= self.u[e])
        for node, m_t in problem.tie_nodes:
            model.add_constr(self.z(self.incident[node]) >= 2 * m_t, name=f"tie_{node}")
        if problem.root is not None:
            model.add_constr(self.z(self.incident[problem.root]) >= 2, name="root")
        self.u_index = np.array([v.idx for v in self.u])
        self.d_index = np.array([v.idx for v in self.d])
        self.cuts: list[tuple[mip.Constr, Row]] = []
        self.n_cuts = 0

    def z(self, edges: EdgeArray) -> mip.LinExpr:
        """How often the tour walks the given edges."""
        return mip.xsum(self.u[int(e)] + self.d[int(e)] for e in edges)

    @property
    def cut_rows(self) -> list[Row]:
        """The cuts added by :meth:`add` (a backend's lazy rows go to the model directly)."""
        return [row for _, row in self.cuts]

    def add(self, rows: list[Row]) -> int:
        """Add rows to the model as constraints; return how many."""
        self.cuts += [(self.model.add_constr(row.on(self.model.vars)), row) for row in rows]
        self.n_cuts += len(rows)
        return len(rows)

    def drop_slack_cuts(self, values: NDArray[np.float64]) -> int:
        """Remove the cuts a solution does not touch; return how many."""
        slack = [row.violation(values) < -VIOLATION for _, row in self.cuts]
        if any(slack):
            self.model.remove([c for (c, _), gone in zip(self.cuts, slack, strict=True) if gone])
            self.cuts = [cut for cut, gone in zip(self.cuts, slack, strict=True) if not gone]
        return sum(slack)

    def values(self) -> NDArray[np.float64]:
        """The model's current solution, every variable by index."""
        return np.array([v.x or 0.0 for v in self.model.vars])

    def passes(self, values: NDArray[np.float64]) -> NDArray[np.int64]:
        """How often a solution walks every edge."""
        return np.rint(values[self.u_index] + values[self.d_index]).astype(np.int64)

    def tour_passes(self, arcs: ArcArray) -> NDArray[np.int64]:
        """How often a tour (directed arcs) walks every edge: 0, 1 or 2."""
        return np.isin(self.arcs, arcs).sum(axis=1)

    def solution_arcs(self, values: NDArray[np.float64]) -> ArcArray:
        """Arcs of a closed walk through the edges a solution chooses (:func:`arcs_for_passes`)."""
        return arcs_for_passes(self.problem, self.passes(values))

    def reduced_costs(self) -> NDArray[np.float64]:
        """Reduced cost of every variable (by index) in the last LP solve of a relaxed model."""
        return np.array([v.rc or 0.0 for v in self.model.vars])

    def start_values(self, arcs: ArcArray | None) -> list[tuple[int, float]]:
        """(variable index, value) of every u, d, w and y for a tour (directed arcs), if any."""
        if arcs is None or not len(arcs):
            return []
        passes = self.tour_passes(arcs)
        start = [(int(i), float(t >= 1)) for i, t in zip(self.u_index, passes, strict=True)]
        start += [(int(i), float(t == 2)) for i, t in zip(self.d_index, passes, strict=True)]
        for node, edges in self.incident.items():
            degree = int(passes[edges].sum())
            start += [
                (self.w[node].idx, float(degree // 2)),
                (int(self.y_index[node]), float(degree > 0)),
            ]
        return start

    def fix_edges(self, passes: NDArray[np.int64], fixed: NDArray[np.bool_]) -> Callable[[], None]:
        """Fix how often the tour walks some edges; return the function that undoes it.

        Parameters
        ----------
        passes
            Passes over every edge (0, 1 or 2; by :data:`EdgePos`): ``u_e`` is fixed to
            ``passes >= 1`` and ``d_e`` to ``passes == 2`` on the fixed edges.
        fixed
            Which edges to fix (a mask over the edges).

        Returns
        -------
        Callable[[], None]
            Restores the bounds those variables had before the call.
        """
        edges = np.flatnonzero(fixed)
        variables = [self.u[e] for e in edges] + [self.d[e] for e in edges]
        values = np.concatenate([passes[edges] >= 1, passes[edges] == 2]).astype(float).tolist()
        return _bounded(variables, [(value, value) for value in values])

    def close_edges(self, closed: NDArray[np.bool_]) -> Callable[[], None]:
        """Forbid some edges; return the function that undoes it."""
        return self.close_passes(closed, closed)

    def close_passes(
        self, first: NDArray[np.bool_], second: NDArray[np.bool_]
    ) -> Callable[[], None]:
        """Forbid walking some edges at all, others twice; return the function that undoes it."""
        variables = [self.u[e] for e in np.flatnonzero(first)]
        variables += [self.d[e] for e in np.flatnonzero(second)]
        return _bounded(variables, [(var.lb, 0.0) for var in variables])


def _bounded(variables: list[mip.Var], bounds: list[tuple[float, float]]) -> Callable[[], None]:
    """Give each variable its ``(lb, ub)``; return the function that restores the old ones."""
    before = [(var.lb, var.ub) for var in variables]
    for var, (lb, ub) in zip(variables, bounds, strict=True):
        var.lb, var.ub = lb, ub

    def restore() -> None:
        for var, (lb, ub) in zip(variables, before, strict=True):
            var.lb, var.ub = lb, ub

    return restore
