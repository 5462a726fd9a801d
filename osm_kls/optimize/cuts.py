"""Connectivity by cutset inequalities, separated in our own loop (no solver callbacks).

Every tour must visit the *anchor* set A: the start node when given, else a tie node, else the
end nodes of the arcs that see the hardest-to-see segment (the tour uses one of them). With
node variables ``y_v`` (1 when the tour visits v), the cutset inequalities

    x(δ⁻(W)) >= y_t        for every node set W disjoint from A and every t in W,
    x(δ⁻(W)) >= 1          when the tour surely visits W (a segment seen only from inside W),

say that a tour reaching t must enter W from outside. They are separated

1. on fractional LP solutions at the root, by max-flow from A to every visited node
   (repeated until no cut is violated), which lifts the LP bound close to the optimum;
2. on integer solutions, by the connected pieces of the chosen arcs; the MILP is solved again
   until the chosen arcs form one piece.

The loop never calls back into CBC, so CBC may use all threads and cannot take the process
down with a crash inside a callback.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import mip
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

from ._model import ABSOLUTE_GAP, STATUS_NAMES, ArcModel, arc_model, set_start
from ._solverlog import quiet_stdout, solver_log
from .heuristic import repaired_tour
from .problem import SurveyProblem, pieces
from .result import MilpResult

__all__ = ["anchor_nodes", "solve_cuts"]

log = logging.getLogger(__name__)

Progress = Callable[[str], None]

_FLOW_SCALE = 100_000
_VIOLATION = 1e-4
_MAX_LP_ROUNDS = 200
#: Cuts separated per target and round (nested cuts).
_NESTED = 4
#: Share of the time limit the root cut loop may use at most.
_ROOT_SHARE = 0.4
#: Share of the time limit for the MILP restricted to the root LP's support.
_SUPPORT_SHARE = 0.1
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
    return min(problem.cover_nodes, key=lambda s: (len(s), s.tolist()))


class _CutModel:
    """The arc model plus node variables and the cut pool."""

    def __init__(
        self, problem: SurveyProblem, *, seed: int, threads: int, solver: str = "cbc"
    ) -> None:
        self.problem = problem
        self.base: ArcModel = arc_model(
            problem, seed=seed, threads=threads, name="osm_kls_cuts", solver=solver
        )
        model, x = self.base.model, self.base.x
        self.y: dict[int, mip.Var] = {}
        for node in self.base.out_arcs:
            self.y[node] = model.add_var(lb=0.0, ub=1.0, name=f"y_{node}")
            model.add_constr(self.y[node] <= mip.xsum(x[a] for a in self.base.in_arcs[node]))
            for a in self.base.in_arcs[node]:
                model.add_constr(self.y[node] >= x[a])
        self.anchor = np.zeros(problem.n_nodes, dtype=bool)
        self.anchor[anchor_nodes(problem)] = True
        self.arc_inside_rows = [(problem.tail[r], problem.head[r]) for r in problem.cover]
        self.tie = np.zeros(problem.n_nodes, dtype=bool)
        self.tie[[n for n, _ in problem.tie_nodes]] = True
        self.pool: set[bytes] = set()
        self.cuts: list[tuple[mip.Constr, bytes]] = []
        self.n_cuts = 0

    def add_cut(self, inside: NDArray[np.bool_], target: int) -> bool:
        """Add x(δ⁻(W)) >= y_target, or >= 1 when the tour surely visits W.

        Valid when the tour surely visits a node outside W: W holds no anchor, or some segment
        has no viewing arc inside W. Returns False for invalid or known cuts.
        """
        key = np.packbits(inside).tobytes()
        if key in self.pool:
            return False
        arc_inside = [inside[t] & inside[h] for t, h in self.arc_inside_rows]
        outside_sure = not inside[self.anchor].any() or any(not a.any() for a in arc_inside)
        if not outside_sure:
            return False
        self.pool.add(key)
        surely_inside = (
            inside[self.anchor].all() or self.tie[inside].any() or any(a.all() for a in arc_inside)
        )
        entering = np.flatnonzero(~inside[self.problem.tail] & inside[self.problem.head])
        lhs = mip.xsum(self.base.x[int(a)] for a in entering)
        constr = self.base.model.add_constr(lhs >= (1 if surely_inside else self.y[target]))
        self.cuts.append((constr, key))
        self.n_cuts += 1
        return True

    def separate_fractional(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> int:
        """Separate cuts by max-flow from the anchors.

        Targets are the viewing nodes of every segment (rhs 1) and every node the LP visits.
        Cuts are nested: after each cut its arcs are saturated and the flow recomputed, so one
        target yields up to :data:`_NESTED` cuts per round.
        """
        targets: list[tuple[NDArray[np.int64], float, int]] = []
        for nodes in self.problem.cover_nodes:
            if not self.anchor[nodes].any():
                targets.append((nodes, 1.0, int(nodes[0])))
        targets += [
            (np.array([t]), float(y[t]), int(t))
            for t in np.argsort(-y)
            if y[t] >= 1e-3 and not self.anchor[t]
        ]
        capacity = np.round(np.clip(x, 0, None) * _FLOW_SCALE).astype(np.int64)
        return sum(self._nested_cuts(capacity, nodes, need, t) for nodes, need, t in targets)

    def _nested_cuts(
        self, capacity: NDArray[np.int64], nodes: NDArray[np.int64], need: float, target: int
    ) -> int:
        """Add up to ``_NESTED`` violated cuts separating the anchors from ``nodes``."""
        p = self.problem
        n = p.n_nodes
        source, sink = n, n + 1
        anchors = np.flatnonzero(self.anchor)
        capacity = capacity.copy()
        big = int(capacity.sum()) + _FLOW_SCALE
        tails = np.concatenate([p.tail, np.full(len(anchors), source), nodes])
        heads = np.concatenate([p.head, anchors, np.full(len(nodes), sink)])
        fixed = np.full(len(anchors) + len(nodes), big)
        added = 0
        for _ in range(_NESTED):
            graph = csr_matrix(
                (np.concatenate([capacity, fixed]).astype(np.int32), (tails, heads)),
                shape=(n + 2, n + 2),
            )
            flow = maximum_flow(graph, source, sink)
            if flow.flow_value >= (need - _VIOLATION) * _FLOW_SCALE:
                break
            residual = graph - flow.flow
            residual.data = np.maximum(residual.data, 0)
            residual.eliminate_zeros()
            reached = breadth_first_order(
                residual, source, directed=True, return_predecessors=False
            )
            inside = np.ones(n + 2, dtype=bool)
            inside[reached] = False
            inside = inside[:n]
            if not self.add_cut(inside, target):
                break
            added += 1
            entering = ~inside[p.tail] & inside[p.head]
            capacity[entering] = np.maximum(capacity[entering], int(need * _FLOW_SCALE))
        return added

    def separate_integer(self, chosen: NDArray[np.int64]) -> int:
        """Cuts around the pieces of the chosen arcs."""
        added = 0
        for part in pieces(self.problem, chosen):
            inside = np.zeros(self.problem.n_nodes, dtype=bool)
            inside[part] = True
            if self.add_cut(inside, int(part[0])):
                added += 1
        return added

    def drop_slack_cuts(self) -> int:
        """Remove the cuts the current LP solution does not touch; return how many.

        Their keys leave the pool, so a dropped cut is added again if it becomes violated.
        """
        slack = [(c, k) for c, k in self.cuts if (c.slack or 0.0) > _VIOLATION]
        if slack:
            self.base.model.remove([c for c, _ in slack])
            self.pool -= {k for _, k in slack}
            gone = {id(c) for c, _ in slack}
            self.cuts = [(c, k) for c, k in self.cuts if id(c) not in gone]
        return len(slack)

    def values(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        x = np.array([v.x or 0.0 for v in self.base.x])
        y = np.zeros(self.problem.n_nodes)
        for node, var in self.y.items():
            y[node] = var.x or 0.0
        return x, y


def _support_tour(
    cm: _CutModel, support: NDArray[np.bool_], seconds: float
) -> NDArray[np.int64] | None:
    """Best tour using only the arcs of the root LP's support (a small MILP), or ``None``."""
    if seconds <= 0:
        return None
    model, x = cm.base.model, cm.base.x
    closed = [x[a] for a in np.flatnonzero(~support)]
    for var in closed:
        var.ub = 0.0
    began = time.perf_counter()
    tour = None
    try:
        while (left := seconds - (time.perf_counter() - began)) > 0:
            with quiet_stdout():
                status = STATUS_NAMES.get(model.optimize(max_seconds=left), "no_solution")
            if status not in ("optimal", "feasible"):
                break
            chosen = cm.base.selected()
            if len(pieces(cm.problem, chosen)) == 1:
                tour = chosen
                break
            tour = repaired_tour(cm.problem, chosen)
            if not cm.separate_integer(chosen):
                break
    finally:
        for var in closed:
            var.ub = 1.0
    return tour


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
) -> MilpResult:
    """Solve the covering tour by cutset separation with CBC.

    Returns the best connected tour found: the MILP's when it is connected, else the best
    repaired or warm-start tour, with the best proven bound.
    """
    began = time.perf_counter()
    say = progress or (lambda message: None)
    cm = _CutModel(problem, seed=seed, threads=threads, solver=solver)
    model = cm.base.model
    model.max_mip_gap = mip_gap
    best = start
    best_value = float(problem.weight[start].sum()) if start is not None else float("inf")

    def remaining() -> float:
        return time_limit - (time.perf_counter() - began)

    bound = -float("inf")
    history: list[float] = []
    for round_ in range(1, _MAX_LP_ROUNDS + 1):
        if remaining() <= time_limit * (1 - _ROOT_SHARE):
            break
        if len(history) > _TAIL_ROUNDS and history[-1] - history[-_TAIL_ROUNDS] < _TAIL_GAIN * abs(
            history[-1]
        ):
            break
        with quiet_stdout():
            status = model.optimize(relax=True, max_seconds=max(remaining(), 1e-3))
        if status != mip.OptimizationStatus.OPTIMAL:
            break
        bound = max(bound, float(model.objective_value))
        history.append(bound)
        x_lp, y_lp = cm.values()
        if round_ % _PURGE_EVERY == 0:
            cm.drop_slack_cuts()
        added = cm.separate_fractional(x_lp, y_lp)
        if round_ % 5 == 1 or not added:
            say(f"root LP round {round_}: bound {bound:.2f}, {cm.n_cuts} cuts")
        if not added:
            break

    if cm.cuts:
        with quiet_stdout():
            model.optimize(relax=True, max_seconds=max(remaining(), 1e-3))
        support = cm.values()[0] > 1e-6
        dropped = cm.drop_slack_cuts()
        say(f"root LP: bound {bound:.2f}, kept {len(cm.cuts)} tight cuts of {cm.n_cuts}")
        log.debug("dropped %d slack cuts", dropped)
        tour = _support_tour(cm, support, min(remaining(), time_limit * _SUPPORT_SHARE))
        if tour is not None and problem.weight[tour].sum() < best_value - 1e-9:
            best, best_value = tour, float(problem.weight[tour].sum())
            say(f"tour on the root LP support: objective {best_value:.2f}")
    status_name = "no_solution"
    iteration = 0
    model.verbose = 1  # CBC's table feeds the progress reports (see _solverlog)
    while remaining() > 0:
        iteration += 1
        set_start(cm.base, best)
        with solver_log(progress):
            status = model.optimize(max_seconds=remaining())
        status_name = STATUS_NAMES.get(status, "no_solution")
        if status_name in ("infeasible", "no_solution"):
            break
        bound = max(bound, float(model.objective_bound))
        chosen = cm.base.selected()
        parts = pieces(problem, chosen)
        repaired = chosen if len(parts) == 1 else repaired_tour(problem, chosen)
        if repaired is not None and problem.weight[repaired].sum() < best_value - 1e-9:
            best, best_value = repaired, float(problem.weight[repaired].sum())
        say(
            f"MILP round {iteration}: {len(parts)} piece(s), incumbent {best_value:.2f}, "
            f"bound {bound:.2f}"
        )
        if len(parts) == 1:
            break
        if not cm.separate_integer(chosen):
            log.warning("no violated cut for a disconnected solution; stopping")
            status_name = "feasible"
            break
    if status_name == "infeasible" and best is None:
        final = "infeasible"
    elif best is None:
        final = "no_solution"
    elif best_value - bound <= max(mip_gap * abs(best_value), ABSOLUTE_GAP) or (
        status_name == "optimal" and len(pieces(problem, cm.base.selected())) == 1
    ):
        final = "optimal"
    else:
        final = "feasible"
    return MilpResult(
        status=final,
        arcs=best if best is not None else np.zeros(0, np.int64),
        objective=best_value if best is not None else float("nan"),
        bound=bound,
        seconds=time.perf_counter() - began,
        formulation="cuts",
        n_vars=model.num_cols,
        n_constraints=model.num_rows,
        iterations=iteration,
    )
