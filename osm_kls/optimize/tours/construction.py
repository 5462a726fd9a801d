"""A fast feasible tour: greedy set cover, joined by shortest paths, then balanced.

Used as the MIP start and as the fallback plan when the solver finds nothing better in time.
"""

from __future__ import annotations

import heapq
import itertools
import logging

import networkx as nx
import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import minimum_spanning_tree

from ...graphs import adjacency, components
from ..problem import (
    ArcArray,
    ArcPos,
    EdgeArray,
    SurveyProblem,
    arcs_for_passes,
    pieces,
)
from .local_search import improved_tour
from .paths import crossings, nearest_source, path_edges
from .t_join import pair_odd_nodes

log = logging.getLogger(__name__)

#: LP values from which :func:`rounded_tour` takes an arc as chosen.
_ROUNDED = 0.99


def greedy_tour(problem: SurveyProblem) -> ArcArray | None:
    """Return the positions of the arcs of a closed, connected, covering tour (or ``None``).

    Greedy set cover (repeatedly the arc with most uncovered rows per unit weight), made into
    a tour by :func:`tour_through`.
    """
    return tour_through(problem, np.array(_greedy_cover(problem), dtype=np.int64))


def tour_through(problem: SurveyProblem, chosen: ArcArray) -> ArcArray | None:
    """Turn arcs that cover every row into a closed connected tour (or ``None``).

    1. Join the arcs (and the root and tie points) by shortest paths (:func:`_joined`).
    2. Pair the odd nodes of the joint by shortest paths (:func:`.t_join.pair_odd_nodes`), then
       orient each edge walked twice there and back and the others along Euler circuits
       (:func:`arcs_for_passes`).
    3. Tie points that must be passed m_t > 1 times get extra closed loops.
    4. Shortcut and reorder by :func:`.local_search.improved_tour`.
    """
    anchors = {int(problem.tail[a]) for a in chosen} | {n for n, _ in problem.tie_nodes}
    if problem.root is not None:
        anchors.add(problem.root)
    edges = np.unique(problem.edge_of_arc[chosen])
    arcs = _balanced_arcs(problem, _joined(problem, edges, anchors))
    if arcs is None:
        return None
    tour = _with_tie_loops(problem, {int(a) for a in arcs})
    return None if tour is None else improved_tour(problem, tour)


def joined_tour(problem: SurveyProblem, balanced: ArcArray) -> ArcArray | None:
    """Join the pieces of balanced arcs into one tour by paths walked there and back.

    Each joining path uses only edges whose two arcs are both unused, so every arc is still
    used at most once and the balance is kept. ``None`` when no such path exists.
    """
    used = {int(a) for a in balanced}
    graph = problem.undirected_graph()
    arc_of = problem.arc_of
    graph.remove_edges_from(
        [(u, v) for u, v in graph.edges if arc_of[(u, v)] in used or arc_of[(v, u)] in used]
    )
    groups = [set(map(int, nodes)) for nodes in pieces(problem, balanced)]
    fixed = [n for n, _ in problem.tie_nodes] + ([problem.root] if problem.root is not None else [])
    groups += [{n} for n in fixed if not any(n in g for g in groups)]
    if not groups:
        return None
    tree, rest = groups[0], groups[1:]
    while rest:
        try:
            distance, paths = nx.multi_source_dijkstra(graph, tree, weight="weight")
        except nx.NodeNotFound:
            return None
        reachable = [
            (min((distance[n], n) for n in g if n in distance), i)
            for i, g in enumerate(rest)
            if any(n in distance for n in g)
        ]
        if not reachable:
            return None
        (_, target), nearest = min(reachable)
        path = paths[target]
        for u, v in itertools.pairwise(path):
            used |= {arc_of[(u, v)], arc_of[(v, u)]}
            graph.remove_edge(u, v)
        tree |= set(path) | rest.pop(nearest)
    return _with_tie_loops(problem, used)


def rounded_tour(problem: SurveyProblem, value: NDArray[np.float64]) -> ArcArray | None:
    """A tour through the arcs an LP chose fully, plus the best-valued arc of each row they miss.

    ``value`` holds an LP value per arc; the arcs are made into a tour by :func:`tour_through`.
    """
    chosen = value >= _ROUNDED
    for arcs in problem.cover:
        if not chosen[arcs].any():
            chosen[arcs[np.argmax(value[arcs])]] = True
    return tour_through(problem, np.flatnonzero(chosen))


def repaired_tour(problem: SurveyProblem, arcs: ArcArray) -> ArcArray | None:
    """The cheapest of :func:`joined_tour` (improved) and :func:`tour_through` for covering arcs."""
    joined = joined_tour(problem, arcs)
    improved = None if joined is None else improved_tour(problem, joined)
    return cheapest(problem, joined, improved, tour_through(problem, arcs))


def cheapest(problem: SurveyProblem, *tours: ArcArray | None) -> ArcArray | None:
    """The tour of least weight among those given (``None`` entries skipped, ``None`` if all)."""
    found = [t for t in tours if t is not None]
    return min(found, key=lambda t: float(problem.weight[t].sum()), default=None)


def _greedy_cover(problem: SurveyProblem) -> list[ArcPos]:
    """Arcs chosen greedily until every covering row holds one.

    Lazy greedy: an arc's uncovered rows per unit weight only fall as rows get covered, so a
    heap of stale scores suffices. The top arc is scored again and taken when it stays on top
    (ties go to the lowest arc position), else it goes back with its new score.
    """
    rows_of = problem.rows_of_arc
    uncovered = np.ones(len(problem.cover), dtype=bool)
    left = len(problem.cover)
    weight = problem.weight.tolist()
    heap = [(-len(rows) / weight[a], a) for a, rows in enumerate(rows_of) if len(rows)]
    heapq.heapify(heap)
    chosen: list[ArcPos] = []
    while left and heap:
        _, a = heapq.heappop(heap)
        gain = int(np.count_nonzero(uncovered[rows_of[a]]))
        if not gain:
            continue
        score = (-gain / weight[a], a)
        if heap and score > heap[0]:
            heapq.heappush(heap, score)
            continue
        uncovered[rows_of[a]] = False
        left -= gain
        chosen.append(ArcPos(a))
    return chosen


def _joined(problem: SurveyProblem, edges: EdgeArray, anchors: set[int]) -> EdgeArray:
    """The edges plus shortest paths that join them and the anchors into one piece.

    Mehlhorn's Steiner tree heuristic (at most twice the optimal joint): one multi-source
    Dijkstra from every node of the pieces splits the graph into regions by nearest piece;
    a minimum spanning tree of the pieces, over the cheapest path across each pair of
    adjacent regions, chooses which of those paths join them.
    """
    ends = problem.edge_ends[edges]
    terminals = np.union1d(ends.ravel(), np.array(sorted(anchors), dtype=np.int64)).astype(np.int64)
    if len(terminals) == 0:
        return edges
    label = components(problem.n_nodes, ends[:, 0], ends[:, 1])
    piece = np.unique(label[terminals], return_inverse=True)[1]
    n_pieces = int(piece.max()) + 1
    if n_pieces == 1:
        return edges
    distance, predecessor, source = nearest_source(problem.adjacency, terminals)
    piece_of = np.full(problem.n_nodes, -1, dtype=np.int64)
    piece_of[terminals] = piece
    region = np.where(source >= 0, piece_of[np.maximum(source, 0)], -1)
    crossing, cost = crossings(problem, distance, region)
    u, v = region[problem.edge_ends[crossing]].T
    low, high = np.minimum(u, v), np.maximum(u, v)
    # the cheapest crossing of every pair of regions (crossings come cheapest first)
    _, cheapest_of_pair = np.unique(low * n_pieces + high, return_index=True)
    pair_graph = adjacency(
        n_pieces, low[cheapest_of_pair], high[cheapest_of_pair], cost[cheapest_of_pair]
    )
    tree = minimum_spanning_tree(pair_graph).tocoo()
    by_pair = dict(
        zip(
            zip(low[cheapest_of_pair].tolist(), high[cheapest_of_pair].tolist(), strict=True),
            crossing[cheapest_of_pair].tolist(),
            strict=True,
        )
    )
    added = []
    for i, j in zip(tree.row.tolist(), tree.col.tolist(), strict=True):
        e = by_pair[(min(i, j), max(i, j))]
        tail, head = problem.edge_ends[e].tolist()
        added += [e, *path_edges(problem, predecessor, tail)]
        added += path_edges(problem, predecessor, head)
    return np.union1d(edges, np.array(added, dtype=np.int64))


def _balanced_arcs(problem: SurveyProblem, edges: EdgeArray) -> ArcArray | None:
    """Arcs of a closed walk through the edges, made even by a T-join (:func:`.pair_odd_nodes`)."""
    passes = np.zeros(len(problem.edge_arcs), dtype=np.int64)
    passes[edges] = 1
    even = pair_odd_nodes(problem, passes)
    if even is None:
        log.warning("greedy tour: could not pair the odd nodes of the joined edges")
        return None
    return arcs_for_passes(problem, even)


def _with_tie_loops(problem: SurveyProblem, arcs: set[int]) -> ArcArray | None:
    """Add closed two-arc loops at tie points until each is left m_t times."""
    for node, m_t in problem.tie_nodes:
        leaving = np.flatnonzero(problem.tail == node).tolist()
        missing = m_t - sum(a in arcs for a in leaving)
        for a in leaving:
            if missing <= 0:
                break
            returning = problem.arc_of[(int(problem.head[a]), node)]
            if a not in arcs and returning not in arcs:
                arcs |= {a, returning}
                missing -= 1
        if missing > 0:
            return None
    return np.array(sorted(arcs), dtype=np.int64)
