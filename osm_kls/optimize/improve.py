"""Local improvement of a tour: keep the passes that see something, shortcut and reorder the rest.

A tour walks some edges because they see segments and others only to get from one to the
next. Keeping a minimal set of seeing passes, in the order the tour makes them, and joining
consecutive passes by shortest paths never lengthens the tour; 2-opt on that order (a reversed
stretch also reverses each pass in it) then shortens it further.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .problem import SurveyProblem, oriented

__all__ = ["improved_tour"]

#: Relative improvement below which 2-opt and the rounds stop.
_EPSILON = 1e-9
_MAX_ROUNDS = 20


def improved_tour(problem: SurveyProblem, arcs: NDArray[np.int64]) -> NDArray[np.int64]:
    """A tour no heavier than ``arcs`` (a closed connected covering tour) that covers the same.

    Improves until a round gains nothing (the joining paths of one round may see what a pass
    was kept for, so the next round drops that pass). Tours with tie points are returned
    unchanged (their repeated passes are not modelled here).
    """
    if problem.tie_nodes or len(arcs) == 0:
        return arcs
    for _ in range(_MAX_ROUNDS):
        better = _improved_once(problem, arcs)
        if problem.weight[better].sum() >= problem.weight[arcs].sum() * (1 - _EPSILON):
            break
        arcs = better
    return arcs


def _improved_once(problem: SurveyProblem, arcs: NDArray[np.int64]) -> NDArray[np.int64]:
    """One round: minimal seeing passes in circuit order, 2-opt, shortest-path joins."""
    passes = _seeing_passes(problem, _circuit(problem, arcs))
    if problem.root is not None and not np.isin(problem.root, problem.tail[passes]).any():
        passes = np.append(passes, -1)  # -1: stand on the root (a pass of length zero)
    tail = np.where(passes >= 0, problem.tail[passes], problem.root or 0)
    head = np.where(passes >= 0, problem.head[passes], problem.root or 0)
    graph = _graph(problem)
    ends = np.unique(np.concatenate([tail, head]))
    distance, predecessor = dijkstra(graph, indices=ends, return_predecessors=True)
    row = np.full(problem.n_nodes, -1)
    row[ends] = np.arange(len(ends))
    order, flipped = _two_opt(distance[:, ends], row[tail], row[head])
    try:
        walk = _walk(passes[order], flipped, tail[order], head[order], row, predecessor)
    except ValueError:
        return arcs
    times = _times(problem, walk)
    tour = oriented(problem, times)
    return tour if problem.weight[tour].sum() < problem.weight[arcs].sum() else arcs


def _circuit(problem: SurveyProblem, arcs: NDArray[np.int64]) -> list[int]:
    """The arcs in the order of an Euler circuit."""
    graph = nx.MultiDiGraph()
    for a in arcs:
        graph.add_edge(int(problem.tail[a]), int(problem.head[a]), arc=int(a))
    start = int(problem.tail[arcs[0]])
    return [graph.edges[u, v, k]["arc"] for u, v, k in nx.eulerian_circuit(graph, start, keys=True)]


def _seeing_passes(problem: SurveyProblem, circuit: list[int]) -> NDArray[np.int64]:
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


def _graph(problem: SurveyProblem) -> csr_matrix:
    return csr_matrix(
        (problem.weight, (problem.tail, problem.head)), shape=(problem.n_nodes, problem.n_nodes)
    )


def _two_opt(
    distance: NDArray[np.float64], tail: NDArray[np.int64], head: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Order and orientation of the passes that 2-opt reaches from the given ones.

    Cost of an order: the sum of shortest distances from each pass's head to the next one's
    tail (cyclic). Reversing stretch i..j also reverses every pass in it.
    """
    t, h = tail.copy(), head.copy()
    order = np.arange(len(t))
    flipped = np.zeros(len(t), dtype=bool)
    n = len(t)
    improved = n > 1
    while improved:
        improved = False
        for i in range(n):
            prev = h[i - 1]
            j = np.arange(i, n)
            nxt = t[(j + 1) % n]
            delta = distance[prev, h[j]] + distance[t[i], nxt] - distance[prev, t[i]]
            delta -= distance[h[j], nxt]
            if i == 0:
                delta[-1] = 0.0  # reversing the whole cycle changes nothing
            best = int(np.argmin(delta))
            if delta[best] < -_EPSILON * max(1.0, float(distance[prev, t[i]])):
                k = int(j[best])
                t[i : k + 1], h[i : k + 1] = h[i : k + 1][::-1].copy(), t[i : k + 1][::-1].copy()
                order[i : k + 1] = order[i : k + 1][::-1].copy()
                flipped[i : k + 1] = ~flipped[i : k + 1][::-1]
                improved = True
    return order, flipped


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
        path = [int(following)]
        while path[-1] != end:
            path.append(int(predecessor[row[end], path[-1]]))
            if path[-1] < 0:
                raise ValueError("the tour's parts are not connected")
        steps += [(path[i + 1], path[i]) for i in range(len(path) - 1)][::-1]
    return steps


def _times(problem: SurveyProblem, walk: list[tuple[int, int]]) -> NDArray[np.int64]:
    """How often the walk uses each edge, reduced to 1 or 2 (dropping pairs keeps it closed)."""
    index = {
        (int(u), int(v)): e
        for e, (u, v) in enumerate(
            zip(
                problem.tail[problem.edge_arcs[:, 0]],
                problem.head[problem.edge_arcs[:, 0]],
                strict=True,
            )
        )
    }
    times = np.zeros(len(problem.edge_arcs), dtype=np.int64)
    for u, v in walk:
        times[index[(u, v)] if (u, v) in index else index[(v, u)]] += 1
    return np.where(times > 2, 2 - times % 2, times)
