"""The edge formulation: undirected edges walked once or twice, connectivity by cutsets.

Coverage does not depend on the direction of travel, so this model chooses *edges*: ``u_e = 1``
when the tour walks edge e, ``d_e = 1`` when it walks e a second time, ``z_e = u_e + d_e``. An
optimal tour never walks an edge more than twice, and every connected multigraph with even
degrees and ``z_e <= 2`` is walked by a closed tour that uses each direction of an edge at most
once (a doubled edge there and back, the single edges along Euler circuits of their own), so
this model has the optimum of the directed one (:mod:`.flow`). Its LP is stronger: a segment
counts as covered by ``u`` only, and every second pass costs ``d``.

With node variables ``y_v`` (1 when the tour visits v) and the *anchor* set A (the start node
when given, else a tie node, else the end nodes of the edges that see the hardest-to-see
segment: the tour touches one of them)::

    Σ_{e sees s} u_e >= 1                    every covering row
    z(δ(v)) = 2 w_v,  w_v integer            even degrees
    y_v >= u_e  for e in δ(v)                visited nodes
    z(δ(W)) >= 2 y_t                         t in W, W disjoint from A (cutsets),
    z(δ(W)) >= 2                             when the tour surely visits W and a node outside
    z(δ(W)) >= 2 (y_s + y_t - 1)             s in W, t outside (pieces of integer solutions)
    Σ_F (1 - c) + Σ_{δ(W) - F} c >= 1        parity: F an odd set of the copies u, d on δ(W)

Cutsets are separated

1. on fractional LP solutions at the root, by max-flow from A, and from the nodes of two more
   covering rows disjoint from A and each other, to every visited node and every covering row
   (smallest minimum cuts until the bound stalls, then the largest; nested; among cuts of
   equal LP value those through dear edges), with parity cuts on every node and every
   separated set. This LP runs on HiGHS whatever the MILP's solver: its warm-started dual
   simplex re-solves after new cuts far faster than CBC's. When the tour rounded from its last
   solution meets its bound, that tour is proven optimal and no MILP runs;
2. on integer solutions, by the connected pieces of the chosen edges (with the two-node form
   where a piece touches the anchor set and every covering row, as may happen without a start
   point). On CBC and HiGHS the MILP is solved again until the chosen edges form one piece;
   that loop never calls back into the solver, so CBC may use all threads and cannot crash
   inside a callback. On SCIP a constraint handler (:mod:`._scip`) adds them inside the
   search, for every integer LP solution and heuristic candidate, and separates the cheap
   cutsets (LP support pieces) and parity cuts at the nodes of its tree.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from functools import cached_property

import mip
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from ._isolated import IncumbentCallback
from ._mincut import FlowNetwork
from ._model import ABSOLUTE_GAP, STATUS_NAMES, TIE_BREAK, Row, new_model
from ._scip import ScipOutcome, solve_scip
from ._solverlog import quiet_stdout, solver_log
from .heuristic import cheapest, repaired_tour, rounded_tour
from .improve import improved_tour
from .problem import SurveyProblem, oriented, pieces
from .result import MilpResult, tour_status

__all__ = ["anchor_nodes", "solve_cuts"]

log = logging.getLogger(__name__)

Progress = Callable[[str], None]

_FLOW_SCALE = 100_000
_VIOLATION = 1e-4
_MAX_LP_ROUNDS = 200
#: Cuts separated per target and round (nested cuts).
_NESTED = 20
#: Cheap separation first: pieces of the LP's edges with z above these values.
_PIECE_THRESHOLDS = (0.0, 0.5, 1.0)
_GOLDEN = (5**0.5 - 1) / 2
#: Share of the time limit the root cut loop may use at most.
_ROOT_SHARE = 0.4
#: Share of the time limit for the MILP restricted to the root LP's support.
_SUPPORT_SHARE = 0.1
#: Source sets of the max-flow separation (:func:`_source_sets`).
_SOURCES = 3
#: Max-flow computations per separation round before targets inside found cuts are skipped.
_FLOWS_PER_ROUND = 2000
#: The solver of the root cut loop: HiGHS re-solves the LP after new cuts by warm-started dual
#: simplex (CBC's ``relax`` solves took 10x longer on the bench).
_LP_SOLVER = "highs"
#: The root loop removes slack cuts every this many rounds, keeping the LP small.
_PURGE_EVERY = 5
#: The root loop stops when the bound rose by less than this share over the last rounds.
_TAIL_ROUNDS, _TAIL_GAIN = 8, 0.005


def anchor_nodes(problem: SurveyProblem) -> NDArray[np.int64]:
    """Nodes of which every feasible tour visits at least one (see the module docstring)."""
    if problem.root is not None:
        return np.array([problem.root])
    if problem.tie_nodes:
        return np.array([problem.tie_nodes[0][0]])
    return _smallest_rows_first(problem)[0]


def _smallest_rows_first(problem: SurveyProblem) -> list[NDArray[np.int64]]:
    """The nodes of every covering row, fewest first (ties by node ids, so every run alike)."""
    return sorted(problem.cover_nodes, key=lambda s: (len(s), s.tolist()))


def _source_sets(problem: SurveyProblem, anchor: NDArray[np.bool_]) -> list[NDArray[np.bool_]]:
    """The anchor set, then the smallest covering rows' nodes disjoint from the sets before.

    Every feasible tour visits each set; cuts between them are valid (:meth:`_EdgeModel.cutset`).
    """
    sets = [anchor]
    taken = anchor.copy()
    for nodes in _smallest_rows_first(problem):
        if len(sets) == _SOURCES:
            break
        if not taken[nodes].any():
            mask = np.zeros(problem.n_nodes, dtype=bool)
            mask[nodes] = True
            sets.append(mask)
            taken |= mask
    return sets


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


class _EdgeModel:
    """The edge model (see the module docstring) and the separation of its cuts.

    ``relaxed`` makes every variable continuous: the LP of the root cut loop, which HiGHS then
    re-solves from its last basis (python-mip's ``relax=True`` retypes every column per solve).
    """

    def __init__(
        self,
        problem: SurveyProblem,
        *,
        seed: int,
        threads: int | None,
        solver: str = "cbc",
        relaxed: bool = False,
    ) -> None:
        binary, integer = (mip.CONTINUOUS, mip.CONTINUOUS) if relaxed else (mip.BINARY, mip.INTEGER)
        self.problem = problem
        self.solver = solver
        self.arcs = problem.edge_arcs
        self.ends = problem.edge_ends
        self.weight = problem.weight[self.arcs[:, 0]]
        self.model = model = new_model("osm_kls_cuts", seed=seed, threads=threads, solver=solver)
        n_edges = len(self.arcs)
        self.u = [model.add_var(var_type=binary, ub=1, name=f"u_{e}") for e in range(n_edges)]
        self.d = [model.add_var(var_type=binary, ub=1, name=f"d_{e}") for e in range(n_edges)]
        model.objective = mip.xsum(
            float(w) * (u + d)
            for w, u, d in zip(tie_broken(self.weight), self.u, self.d, strict=True)
        )
        self.row_edges = [np.unique(problem.edge_of_arc[arcs]) for arcs in problem.cover]
        for row, edges in zip(problem.cover_segments, self.row_edges, strict=True):
            model.add_constr(mip.xsum(self.u[int(e)] for e in edges) >= 1, name=f"cover_{row}")
        self.rows = csr_matrix(
            (
                np.ones(sum(map(len, self.row_edges))),
                (
                    np.repeat(np.arange(len(self.row_edges)), list(map(len, self.row_edges))),
                    np.concatenate(self.row_edges),
                ),
            ),
            shape=(len(self.row_edges), n_edges),
        )
        self.row_size = np.array([len(r) for r in self.row_edges])
        # one unit more capacity for edges far cheaper than the dearest: among minimum cuts of
        # equal LP value the max-flow then picks those through dear edges (the VRF weighting's
        # edges that see nothing), which lift the bound most; a cut is missed only when it is
        # violated by less than 1 / _FLOW_SCALE per cheap edge crossing it
        self.cheap = (self.weight < self.weight.max() / 100).astype(np.int64)
        self.incident = problem.incident_edges
        self.y_index = np.full(problem.n_nodes, -1, dtype=np.int64)
        self.w: dict[int, mip.Var] = {}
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
        self.anchor = np.zeros(problem.n_nodes, dtype=bool)
        self.anchor[anchor_nodes(problem)] = True
        self.tie = np.zeros(problem.n_nodes, dtype=bool)
        self.tie[[n for n, _ in problem.tie_nodes]] = True
        self.pool: set[bytes] = set()
        self.cuts: list[tuple[mip.Constr, Row]] = []
        self.n_cuts = 0

    @cached_property
    def networks(self) -> list[tuple[NDArray[np.bool_], FlowNetwork]]:
        """A flow network from each source set (built only where fractional cuts are sought)."""
        return [
            (mask, FlowNetwork(self.problem.n_nodes, self.ends, np.flatnonzero(mask)))
            for mask in _source_sets(self.problem, self.anchor)
        ]

    def z(self, edges: NDArray[np.int64]) -> mip.LinExpr:
        """How often the tour walks the given edges."""
        return mip.xsum(self.u[int(e)] + self.d[int(e)] for e in edges)

    # -- separation: every method returns new rows and records their keys in the pool -------

    def cutset(self, inside: NDArray[np.bool_], target: int, *, fresh: bool = True) -> Row | None:
        """z(δ(W)) >= 2 y_target, or >= 2 when the tour surely visits W; ``None`` if invalid.

        Valid when the tour surely visits a node outside W: W holds no anchor, or some covering
        row has no edge inside W. With ``fresh``, known cuts give ``None`` too.
        """
        key = b"c" + np.packbits(inside).tobytes()
        if fresh and key in self.pool:
            return None
        ends_inside = inside[self.ends]
        rows_in = self.rows @ ends_inside.all(axis=1)
        outside_sure = not inside[self.anchor].any() or bool((rows_in == 0).any())
        if not outside_sure:
            return None
        self.pool.add(key)
        touching = self.rows @ ends_inside.any(axis=1)
        surely_inside = (
            inside[self.anchor].all()
            or self.tie[inside].any()
            or bool((touching == self.row_size).any())
        )
        crossing = self.crossing(inside)
        index = np.concatenate([self.u_index[crossing], self.d_index[crossing]])
        coef = np.ones(len(index))
        if surely_inside:
            return Row(index, coef, 2.0)
        return Row(np.append(index, self.y_index[target]), np.append(coef, -2.0), 0.0)

    def pair_cutset(self, inside: NDArray[np.bool_], s: int, t: int) -> Row:
        """z(δ(W)) >= 2 (y_s + y_t - 1) for s in W and t outside: always valid.

        A tour that visits both s and t crosses δ(W) at least twice. It closes the case that
        :meth:`cutset` cannot: without a start, a disconnected solution whose every piece
        touches the anchor set and holds an edge of every covering row.
        """
        crossing = self.crossing(inside)
        index = np.concatenate(
            [self.u_index[crossing], self.d_index[crossing], self.y_index[[s, t]]]
        )
        coef = np.concatenate([np.ones(2 * len(crossing)), [-2.0, -2.0]])
        return Row(index, coef, -2.0)

    def separate(
        self, values: NDArray[np.float64], *, integer: bool, back: bool = True, flows: bool = True
    ) -> list[Row]:
        """Violated cuts of a solution (all variable values, by index).

        Integer solutions: one cutset around every connected piece of the chosen edges when
        they form more than one (:meth:`pair_cutset` where :meth:`cutset` is not valid).
        Fractional ones: cutsets around the connected pieces of the LP's support (cheap), and
        by max-flow from the anchors to every covering row and every visited node (smallest or,
        with ``back=False``, largest minimum cuts; not with ``flows=False``); then parity.
        """
        z = values[self.u_index] + values[self.d_index]
        if integer:
            parts = self._pieces(z > 0.5)
            if len(parts) < 2:
                return []
            return [
                self.cutset(part, int(np.flatnonzero(part)[0]), fresh=False)
                or self.pair_cutset(
                    part, int(np.flatnonzero(part)[0]), int(np.flatnonzero(other)[0])
                )
                for part, other in zip(parts, parts[1:] + parts[:1], strict=True)
            ]
        y = np.where(self.y_index >= 0, values[np.maximum(self.y_index, 0)], 0.0)
        found = self._support_cuts(values, z, y) + (self._flow_cuts(z, y, back) if flows else [])
        crossing = [self.crossing(inside) for inside, _ in found]
        singles = list(self.incident.values())
        return [row for _, row in found] + self._parity_cuts(values, singles + crossing)

    def crossing(self, inside: NDArray[np.bool_]) -> NDArray[np.int64]:
        """Edges with one end in the node set."""
        ends_inside = inside[self.ends]
        return np.flatnonzero(ends_inside[:, 0] != ends_inside[:, 1])

    def _pieces(self, chosen: NDArray[np.bool_]) -> list[NDArray[np.bool_]]:
        """Node masks of the connected pieces formed by the chosen edges (see :func:`pieces`)."""
        masks = []
        for part in pieces(self.problem, self.arcs[chosen, 0]):
            inside = np.zeros(self.problem.n_nodes, dtype=bool)
            inside[part] = True
            masks.append(inside)
        return masks

    def _support_cuts(
        self, values: NDArray[np.float64], z: NDArray[np.float64], y: NDArray[np.float64]
    ) -> list[tuple[NDArray[np.bool_], Row]]:
        """Cutsets around pieces of the edges above a threshold that the LP violates."""
        rows = []
        for threshold in _PIECE_THRESHOLDS:
            for inside in self._pieces(z > threshold):
                if self.anchor[inside].any():
                    continue
                target = int(np.flatnonzero(inside)[np.argmax(y[inside])])
                row = self.cutset(inside, target)
                if row is not None and row.violation(values) > _VIOLATION:
                    rows.append((inside, row))
        return rows

    def _flow_cuts(
        self, z: NDArray[np.float64], y: NDArray[np.float64], back: bool
    ) -> list[tuple[NDArray[np.bool_], Row]]:
        """Nested minimum cuts from each source set to every covering row and visited node.

        After :data:`_FLOWS_PER_ROUND` max-flows, targets inside the cuts found before in the
        round are left to the next round: on large scenes that makes rounds several times
        cheaper, while separating every target keeps the bound higher on small ones (the LP
        takes other turns when cuts are left out).
        """
        capacity = np.round(np.clip(z, 0, None) / 2 * _FLOW_SCALE).astype(np.int64) + self.cheap
        visited = [int(t) for t in np.argsort(-y, kind="stable") if y[t] >= 1e-3]
        rows: list[tuple[NDArray[np.bool_], Row]] = []
        separated = np.zeros(self.problem.n_nodes, dtype=bool)
        flows = 0
        for source, network in self.networks:
            targets: list[tuple[NDArray[np.int64], float, int]] = [
                (nodes, 1.0, int(nodes[0]))
                for nodes in self.problem.cover_nodes
                if not source[nodes].any()
            ]
            targets += [(np.array([t]), float(y[t]), t) for t in visited if not source[t]]
            network.set_capacity(capacity)
            for nodes, need, target in targets:
                if flows > _FLOWS_PER_ROUND and separated[nodes].all():
                    continue  # inside a cut found this round: the next round tries again
                threshold = int((need - _VIOLATION) * _FLOW_SCALE)
                found = network.min_cuts(nodes, threshold, _NESTED, back=back)
                flows += len(found) + 1
                for inside in found:
                    row = self.cutset(inside, target)
                    if row is None:
                        break
                    separated |= inside
                    rows.append((inside, row))
        return rows

    def _parity_cuts(
        self, values: NDArray[np.float64], edge_sets: list[NDArray[np.int64]]
    ) -> list[Row]:
        """The most violated parity cut of every edge set δ(W) where one is violated.

        The tour crosses δ(W) an even number of times, so for every odd set F of the copies
        (u and d of each edge): Σ_F (1 - c) + Σ_rest c >= 1.
        """
        rows = []
        for edges in edge_sets:
            if not len(edges):
                continue
            index = np.concatenate([self.u_index[edges], self.d_index[edges]])
            value = values[index]
            odd = value > 0.5
            if odd.sum() % 2 == 0:
                flip = int(np.argmin(np.abs(value - 0.5)))
                odd[flip] = not odd[flip]
            if (1 - value[odd]).sum() + value[~odd].sum() >= 1 - _VIOLATION:
                continue
            key = b"p" + index.tobytes() + np.packbits(odd).tobytes()
            if key in self.pool:
                continue
            self.pool.add(key)
            rows.append(Row(index, np.where(odd, -1.0, 1.0), 1.0 - odd.sum()))
        return rows

    # -- the solver's model -------------------------------------------------------------------

    @property
    def cut_rows(self) -> list[Row]:
        """The cuts in the model."""
        return [row for _, row in self.cuts]

    def add(self, rows: list[Row]) -> int:
        """Add rows to the model as constraints; return how many."""
        self.cuts += [(self.model.add_constr(row.on(self.model.vars)), row) for row in rows]
        self.n_cuts += len(rows)
        return len(rows)

    def drop_slack_cuts(self, values: NDArray[np.float64]) -> int:
        """Remove the cuts a solution does not touch; return how many.

        The pool forgets them, so a dropped cut is found again if it becomes violated.
        """
        slack = [row.violation(values) < -_VIOLATION for _, row in self.cuts]
        if any(slack):
            self.model.remove([c for (c, _), gone in zip(self.cuts, slack, strict=True) if gone])
            self.pool.clear()
            self.cuts = [cut for cut, gone in zip(self.cuts, slack, strict=True) if not gone]
        return sum(slack)

    def values(self) -> NDArray[np.float64]:
        """The model's current solution, every variable by index."""
        return np.array([v.x or 0.0 for v in self.model.vars])

    def times(self, values: NDArray[np.float64]) -> NDArray[np.int64]:
        """How often a solution walks every edge."""
        return np.rint(values[self.u_index] + values[self.d_index]).astype(np.int64)

    def walk(self, values: NDArray[np.float64]) -> NDArray[np.int64]:
        """Arcs of a closed walk through the edges a solution chooses (see :func:`oriented`)."""
        return oriented(self.problem, self.times(values))

    def selected(self) -> NDArray[np.int64]:
        """Arcs of a closed walk through the chosen edges of the model's current solution."""
        return self.walk(self.values())

    def start_values(self, arcs: NDArray[np.int64]) -> list[tuple[int, float]]:
        """(variable index, value) of every u, d, w and y for a tour (directed arcs)."""
        times = np.isin(self.arcs, arcs).sum(axis=1)
        start = [(int(i), float(t >= 1)) for i, t in zip(self.u_index, times, strict=True)]
        start += [(int(i), float(t == 2)) for i, t in zip(self.d_index, times, strict=True)]
        for node, edges in self.incident.items():
            passes = int(times[edges].sum())
            start += [
                (self.w[node].idx, float(passes // 2)),
                (int(self.y_index[node]), float(passes > 0)),
            ]
        return start

    def set_start(self, arcs: NDArray[np.int64] | None) -> None:
        """Give the solver a feasible tour (directed arcs) as its MIP start."""
        if arcs is not None and len(arcs):
            self.model.start = [(self.model.vars[i], x) for i, x in self.start_values(arcs)]

    def solve_scip(
        self, seconds: float, arcs: NDArray[np.int64] | None, progress: Progress | None = None
    ) -> ScipOutcome:
        """Solve on SCIP, connectivity enforced in its tree; ``arcs`` is the start tour."""
        return solve_scip(
            self.model,
            time_limit=seconds,
            mip_gap=self.model.max_mip_gap,
            seed=self.model.seed,
            start=self.start_values(arcs) if arcs is not None and len(arcs) else (),
            lazy=lambda values: self.separate(values, integer=True),
            separate=lambda values: self.separate(values, integer=False, flows=False),
            progress=progress,
        )

    def close_edges(self, closed: NDArray[np.bool_]) -> Callable[[], None]:
        """Forbid some edges; return the function that opens them again."""
        variables = [v for e in np.flatnonzero(closed) for v in (self.u[e], self.d[e])]
        for var in variables:
            var.ub = 0.0

        def reopen() -> None:
            for var in variables:
                var.ub = 1.0

        return reopen


def _lp_tour(em: _EdgeModel, values: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """A tour rounded from an LP solution of the edge model (:func:`.heuristic.rounded_tour`)."""
    arc_value = np.zeros(em.problem.n_arcs)
    arc_value[em.arcs[:, 0]] = values[em.u_index]
    return rounded_tour(em.problem, arc_value)


def _support_tour(
    em: _EdgeModel,
    values: NDArray[np.float64],
    seconds: float,
    tour: NDArray[np.int64] | None,
) -> NDArray[np.int64] | None:
    """The LP-rounded ``tour`` improved by the MILP restricted to the LP solution's support.

    ``tour`` is the restricted MILP's start (CBC rarely finds a first solution of it on its
    own) and is returned when nothing better is found.
    """
    if seconds <= 0:
        return tour
    support = (values[em.u_index] > 1e-6) | np.isin(em.arcs, tour if tour is not None else []).any(
        axis=1
    )
    reopen = em.close_edges(~support)
    began = time.perf_counter()
    try:
        if em.solver == "scip":
            solution = em.solve_scip(seconds, tour).values
            if solution is None:
                return tour
            return cheapest(em.problem, improved_tour(em.problem, em.walk(solution)), tour)
        while (left := seconds - (time.perf_counter() - began)) > 0:
            em.set_start(tour)
            with quiet_stdout():
                status = STATUS_NAMES.get(em.model.optimize(max_seconds=left), "no_solution")
            if status not in ("optimal", "feasible"):
                break
            chosen = em.selected()
            if len(pieces(em.problem, chosen)) == 1:
                return cheapest(em.problem, improved_tour(em.problem, chosen), tour)
            tour = cheapest(em.problem, repaired_tour(em.problem, chosen), tour)
            if not em.add(em.separate(em.values(), integer=True)):
                break
    finally:
        reopen()
    return tour


def _root_loop(em: _EdgeModel, until: float, say: Progress) -> float:
    """Separate cuts on the LP until none is violated, the bound stalls or time runs out.

    Smallest minimum cuts first; once they stall, largest ones until those stall too.
    Returns the LP bound reached.
    """
    model = em.model
    bound = -float("inf")
    history: list[float] = []
    back = True
    for round_ in range(1, _MAX_LP_ROUNDS + 1):
        if time.perf_counter() >= until:
            break
        with quiet_stdout():
            status = model.optimize(max_seconds=max(until - time.perf_counter(), 1e-3))
        if status != mip.OptimizationStatus.OPTIMAL:
            break
        bound = max(bound, true_bound(float(model.objective_value)))
        history.append(bound)
        values = em.values()
        if round_ % _PURGE_EVERY == 0:
            em.drop_slack_cuts(values)
        added = 0 if _stalled(history) else em.add(em.separate(values, integer=False, back=back))
        if round_ % 5 == 1 or not added:
            say(f"root LP round {round_}: bound {bound:.2f}, {em.n_cuts} cuts")
        if not added and back:
            back, history = False, history[-1:]
            added = em.add(em.separate(values, integer=False, back=back))
        if not added:
            break
    return bound


def _stalled(history: list[float]) -> bool:
    """Whether the bound rose by less than :data:`_TAIL_GAIN` over :data:`_TAIL_ROUNDS` rounds."""
    return len(history) > _TAIL_ROUNDS and history[-1] - history[-_TAIL_ROUNDS] < _TAIL_GAIN * abs(
        history[-1]
    )


def solve_cuts(
    problem: SurveyProblem,
    *,
    time_limit: float,
    mip_gap: float,
    threads: int,
    seed: int,
    start: NDArray[np.int64] | None = None,
    progress: Progress | None = None,
    solver: str = "cbc",
    incumbent: IncumbentCallback | None = None,
) -> MilpResult:
    """Solve the covering tour on the edge model with cutset separation.

    Returns the best connected tour found: the MILP's when it is connected, else the best
    repaired or warm-start tour, with the best proven bound. ``incumbent`` is called with every
    tour better than those before (not with ``start``).
    """
    began = time.perf_counter()
    say = progress or (lambda message: None)
    best = start
    best_value = float(problem.weight[start].sum()) if start is not None else float("inf")

    def remaining() -> float:
        return time_limit - (time.perf_counter() - began)

    def keep(tour: NDArray[np.int64] | None) -> bool:
        """Make ``tour`` the best one if it is cheaper; return whether it was."""
        nonlocal best, best_value
        if tour is None or problem.weight[tour].sum() >= best_value - 1e-9:
            return False
        best, best_value = tour, float(problem.weight[tour].sum())
        if incumbent is not None:
            incumbent(tour, best_value, bound)
        return True

    def slack(value: float) -> float:
        """How far above the bound a tour may be and still count as optimal."""
        return max(mip_gap * abs(value), ABSOLUTE_GAP)

    def closed() -> bool:
        """Whether the bound proves the best tour optimal."""
        return best is not None and best_value - bound <= slack(best_value)

    def finish(model: mip.Model, iterations: int, status_name: str) -> MilpResult:
        """The result: the best tour, its status by its gap to the bound (:func:`tour_status`)."""
        if best is not None:
            final = tour_status(best_value, bound, mip_gap)
        else:
            final = "infeasible" if status_name == "infeasible" else "no_solution"
        return MilpResult(
            status=final,
            arcs=best if best is not None else np.zeros(0, np.int64),
            objective=best_value if best is not None else float("nan"),
            bound=bound,
            seconds=time.perf_counter() - began,
            formulation="cuts",
            n_vars=model.num_cols,
            n_constraints=model.num_rows,
            iterations=iterations,
        )

    lp = _EdgeModel(problem, seed=seed, threads=threads, solver=_LP_SOLVER, relaxed=True)
    bound = _root_loop(lp, began + time_limit * _ROOT_SHARE, say)
    values, rounded = None, None
    if lp.cuts:
        with quiet_stdout():
            lp.model.optimize(max_seconds=max(remaining(), 1e-3))
        values = lp.values()
        lp.drop_slack_cuts(values)
        say(f"root LP: bound {bound:.2f}, kept {len(lp.cuts)} tight cuts of {lp.n_cuts}")
        rounded = _lp_tour(lp, values)
        if keep(rounded):
            say(f"tour rounded from the root LP: objective {best_value:.2f}")
    if closed():
        say(f"the bound {bound:.2f} proves the tour optimal: no MILP needed")
        return finish(lp.model, 0, "no_solution")
    em = _EdgeModel(problem, seed=seed, threads=threads, solver=solver)
    model = em.model
    model.max_mip_gap = mip_gap
    em.add(lp.cut_rows)
    if values is not None:
        seconds = min(remaining(), time_limit * _SUPPORT_SHARE)
        if keep(_support_tour(em, values, seconds, rounded)):
            say(f"tour on the root LP support: objective {best_value:.2f}")
    status_name = "no_solution"
    iteration = 0
    if solver == "scip" and not closed():
        iteration = 1
        outcome = em.solve_scip(remaining(), best, progress)
        status_name = outcome.status
        bound = max(bound, true_bound(outcome.bound))
        if outcome.values is not None:
            keep(improved_tour(problem, em.walk(outcome.values)))
        say(f"SCIP: {status_name}, incumbent {best_value:.2f}, bound {bound:.2f}")
    model.verbose = 1  # CBC's table feeds the progress reports (see _solverlog)
    while solver != "scip" and not closed() and remaining() > 0:
        iteration += 1
        em.set_start(best)
        with solver_log(progress):
            status = model.optimize(max_seconds=remaining())
        status_name = STATUS_NAMES.get(status, "no_solution")
        if status_name in ("infeasible", "no_solution"):
            break
        bound = max(bound, true_bound(float(model.objective_bound)))
        chosen = em.selected()
        parts = pieces(problem, chosen)
        keep(improved_tour(problem, chosen) if len(parts) == 1 else repaired_tour(problem, chosen))
        say(
            f"MILP round {iteration}: {len(parts)} piece(s), incumbent {best_value:.2f}, "
            f"bound {bound:.2f}"
        )
        if len(parts) == 1:
            break
        if not em.add(em.separate(em.values(), integer=True)):
            log.warning("no violated cut for a disconnected solution; stopping")
            status_name = "feasible"
            break
    return finish(model, iteration, status_name)
