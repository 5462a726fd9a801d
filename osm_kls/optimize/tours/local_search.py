"""Local improvement of a tour: keep the passes that see something, shortcut and reorder the rest.

A tour walks some edges because they see segments and others only to get from one to the
next. Keeping a minimal set of seeing passes, in the order the tour makes them, and joining
consecutive passes by shortest paths never lengthens the tour; 2-opt on that order (a reversed
stretch also reverses each pass in it) and or-opt (one pass moved, either way round) then
shorten it further.
"""

from __future__ import annotations

import logging
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ...graphs import capped_passes, predecessor_path
from ..euler import euler_circuit
from ..problem import ArcArray, ArcPos, SurveyProblem, arcs_for_passes

__all__ = ["improved_tour"]

log = logging.getLogger(__name__)

#: Relative improvement below which 2-opt and the rounds stop.
_EPSILON = 1e-9
_MAX_ROUNDS = 20
#: Most entries (pass ends x graph nodes, about 12 bytes each) of the shortest-path table a
#: round computes; larger tours are left as they are (the table grows with the square of the
#: area: the bundled district at 10 m needs 2.6e7 and took 16 s over three rounds).
_MAX_TABLE = 40_000_000


def improved_tour(problem: SurveyProblem, arcs: ArcArray) -> ArcArray:
    """A tour no heavier than ``arcs`` (a closed connected covering tour) that covers the same.

    Improves until a round gains nothing (the joining paths of one round may see what a pass
    was kept for, so the next round drops that pass). Tours with tie points are returned
    unchanged (their repeated passes are not modelled here), and so are tours whose table of
    shortest paths between pass ends would exceed :data:`_MAX_TABLE` entries.
    """
    if problem.tie_nodes or len(arcs) == 0:
        return arcs
    for _ in range(_MAX_ROUNDS):
        better = _improved_once(problem, arcs)
        if problem.weight[better].sum() >= problem.weight[arcs].sum() * (1 - _EPSILON):
            break
        arcs = better
    return arcs


def _improved_once(problem: SurveyProblem, arcs: ArcArray) -> ArcArray:
    """One round: minimal seeing passes in circuit order, 2-opt, shortest-path joins."""
    passes = _seeing_passes(problem, _circuit(problem, arcs))
    if problem.root is not None and not np.isin(problem.root, problem.tail[passes]).any():
        passes = np.append(passes, -1)  # -1: stand on the root (a pass of length zero)
    tail = np.where(passes >= 0, problem.tail[passes], problem.root or 0)
    head = np.where(passes >= 0, problem.head[passes], problem.root or 0)
    ends = np.unique(np.concatenate([tail, head]))
    if len(ends) * problem.n_nodes > _MAX_TABLE:
        log.info("tour not improved: %d pass ends x %d nodes", len(ends), problem.n_nodes)
        return arcs
    distance, predecessor = dijkstra(problem.adjacency, indices=ends, return_predecessors=True)
    row = np.full(problem.n_nodes, -1)
    row[ends] = np.arange(len(ends))
    order, flipped = _local_search(distance[:, ends], row[tail], row[head])
    try:
        walk = _walk(passes[order], flipped, tail[order], head[order], row, predecessor)
    except ValueError:
        return arcs
    passes = _passes(problem, walk)
    tour = arcs_for_passes(problem, passes)
    return tour if problem.weight[tour].sum() < problem.weight[arcs].sum() else arcs


def _circuit(problem: SurveyProblem, arcs: ArcArray) -> list[ArcPos]:
    """The arcs in the order of an Euler circuit."""
    return [ArcPos(int(arcs[i])) for i, _ in euler_circuit(problem.tail[arcs], problem.head[arcs])]


def _seeing_passes(problem: SurveyProblem, circuit: list[ArcPos]) -> ArcArray:
    """A minimal set of the circuit's arcs that still covers every row, in circuit order.

    The heaviest arcs are dropped first while every row they cover stays covered.
    """
    rows_of = problem.rows_of_arc
    edge = problem.edge_of_arc
    first: dict[int, int] = {}
    for arc in circuit:
        first.setdefault(int(edge[arc]), arc)
    kept = {e: a for e, a in first.items() if len(rows_of[a])}
    covered = np.zeros(len(problem.cover), dtype=np.int64)
    for a in kept.values():
        covered[rows_of[a]] += 1
    for e in sorted(kept, key=lambda e: -float(problem.weight[kept[e]])):
        rows = rows_of[kept[e]]
        if (covered[rows] >= 2).all():
            covered[rows] -= 1
            del kept[e]
    chosen = set(kept.values())
    return np.array([a for a in first.values() if a in chosen], dtype=np.int64)


class _Order:
    """A cyclic order of passes: for each position its pass, orientation, tail and head."""

    def __init__(self, tail: NDArray[np.int64], head: NDArray[np.int64]) -> None:
        self.t, self.h = tail.copy(), head.copy()
        self.order = np.arange(len(tail))
        self.flipped = np.zeros(len(tail), dtype=bool)

    def reverse(self, i: int, k: int) -> None:
        """Reverse positions i..k, and every pass in them."""
        span = slice(i, k + 1)
        self.t[span], self.h[span] = self.h[span][::-1].copy(), self.t[span][::-1].copy()
        self.order[span] = self.order[span][::-1].copy()
        self.flipped[span] = ~self.flipped[span][::-1]

    def permute(self, permutation: NDArray[np.int64], flip: int | None = None) -> None:
        """Reorder the positions; then reverse the pass now at position ``flip``."""
        for name in ("t", "h", "order", "flipped"):
            setattr(self, name, getattr(self, name)[permutation])
        if flip is not None:
            self.reverse(flip, flip)


def _local_search(
    distance: NDArray[np.float64], tail: NDArray[np.int64], head: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Order and orientation of the passes after 2-opt and or-opt moves until neither helps.

    Cost of an order: the sum of shortest distances from each pass's head to the next one's
    tail (cyclic).
    """
    state = _Order(tail, head)
    while len(tail) > 2 and (_two_opt(distance, state) | _or_opt(distance, state)):
        pass
    return state.order, state.flipped


def _two_opt(distance: NDArray[np.float64], s: _Order) -> bool:
    """Reverse stretches (and the passes in them) while that shortens the tour."""
    n, any_move = len(s.t), False
    for i in range(n):
        prev = s.h[i - 1]
        j = np.arange(i, n)
        nxt = s.t[(j + 1) % n]
        delta = distance[prev, s.h[j]] + distance[s.t[i], nxt] - distance[prev, s.t[i]]
        delta -= distance[s.h[j], nxt]
        if i == 0:
            delta[-1] = 0.0  # reversing the whole cycle changes nothing
        best = int(np.argmin(delta))
        if delta[best] < -_EPSILON * max(1.0, float(distance[prev, s.t[i]])):
            s.reverse(i, int(j[best]))
            any_move = True
    return any_move


def _or_opt(distance: NDArray[np.float64], s: _Order) -> bool:
    """Move single passes (either way round) to where they shorten the tour most."""
    n, any_move = len(s.t), False
    for i in range(n):
        rest = (np.arange(1, n) + i) % n  # the others, from the next one round to the previous
        before, after = rest[:-1], rest[1:]  # insertion points between consecutive others
        saved = distance[s.h[rest[-1]], s.t[i]] + distance[s.h[i], s.t[rest[0]]]
        saved -= distance[s.h[rest[-1]], s.t[rest[0]]]
        gap = distance[s.h[before], s.t[after]]
        ahead = distance[s.h[before], s.t[i]] + distance[s.h[i], s.t[after]] - gap
        reversed_ = distance[s.h[before], s.h[i]] + distance[s.t[i], s.t[after]] - gap
        cost = np.minimum(ahead, reversed_)
        k = int(np.argmin(cost)) if len(cost) else 0
        if len(cost) and cost[k] - saved < -_EPSILON * max(1.0, float(saved)):
            permutation = np.concatenate([rest[: k + 1], [i], rest[k + 1 :]])
            s.permute(permutation, flip=k + 1 if reversed_[k] < ahead[k] else None)
            any_move = True
    return any_move


def _walk(
    passes: NDArray[np.int64],
    flipped: NDArray[np.bool_],
    tail: NDArray[np.int64],
    head: NDArray[np.int64],
    row: NDArray[np.int64],
    predecessor: NDArray[np.int64],
) -> list[tuple[int, int]]:
    """Node pairs of the walk: each pass, then the shortest path to the next pass."""
    steps: list[tuple[int, int]] = []
    n = len(passes)
    for k in range(n):
        start, end = (head[k], tail[k]) if flipped[k] else (tail[k], head[k])
        if passes[k] >= 0:
            steps.append((int(start), int(end)))
        following = tail[(k + 1) % n] if not flipped[(k + 1) % n] else head[(k + 1) % n]
        path = predecessor_path(predecessor[row[end]], int(following))
        if path[0] != end:
            raise ValueError("the tour's parts are not connected")
        steps += pairwise(path)
    return steps


def _passes(problem: SurveyProblem, walk: list[tuple[int, int]]) -> NDArray[np.int64]:
    """How often the walk uses each edge, reduced to 1 or 2 (dropping pairs keeps it closed)."""
    arcs = [problem.arc_of[step] for step in walk]
    return capped_passes(np.bincount(problem.edge_of_arc[arcs], minlength=len(problem.edge_arcs)))
