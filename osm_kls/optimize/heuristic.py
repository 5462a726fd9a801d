"""A fast feasible tour: greedy set cover, joined by shortest paths, then balanced.

Used as the MIP start and as the fallback plan when the solver finds nothing better in time.
"""

from __future__ import annotations

import itertools
import logging

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from .improve import improved_tour
from .problem import SurveyProblem, pieces

log = logging.getLogger(__name__)

_COST_SCALE = 1000
#: LP values from which :func:`rounded_tour` takes an arc as chosen.
_ROUNDED = 0.99


def greedy_tour(problem: SurveyProblem) -> NDArray[np.int64] | None:
    """Return the positions of the arcs of a closed, connected, covering tour (or ``None``).

    Greedy set cover (repeatedly the arc with most uncovered rows per unit weight), made into
    a tour by :func:`tour_through`.
    """
    return tour_through(problem, np.array(_greedy_cover(problem), dtype=np.int64))


def tour_through(problem: SurveyProblem, chosen: NDArray[np.int64]) -> NDArray[np.int64] | None:
    """Turn arcs that cover every row into a closed connected tour (or ``None``).

    1. Join the arcs (and the root and tie points) by shortest paths.
    2. Orient along an Euler circuit of the eulerised joint, then balance in- and out-degree
       with a min-cost flow over unused arcs.
    3. Tie points that must be passed m_t > 1 times get extra closed loops.
    4. Shortcut and reorder by :func:`.improve.improved_tour`.
    """
    graph = _undirected(problem)
    anchors = {int(problem.tail[a]) for a in chosen} | {n for n, _ in problem.tie_nodes}
    if problem.root is not None:
        anchors.add(problem.root)
    skeleton = _joined(
        graph, [(int(problem.tail[a]), int(problem.head[a])) for a in chosen], anchors
    )
    arcs = _balanced_arcs(problem, skeleton)
    if arcs is None:
        return None
    tour = _with_tie_loops(problem, arcs)
    return None if tour is None else improved_tour(problem, tour)


def joined_tour(problem: SurveyProblem, balanced: NDArray[np.int64]) -> NDArray[np.int64] | None:
    """Join the pieces of balanced arcs into one tour by paths walked there and back.

    Each joining path uses only edges whose two arcs are both unused, so every arc is still
    used at most once and the balance is kept. ``None`` when no such path exists.
    """
    used = {int(a) for a in balanced}
    graph = _undirected(problem)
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


def rounded_tour(problem: SurveyProblem, value: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """A tour through the arcs an LP chose fully, plus the best-valued arc of each row they miss.

    ``value`` holds an LP value per arc; the arcs are made into a tour by :func:`tour_through`.
    """
    chosen = value >= _ROUNDED
    for arcs in problem.cover:
        if not chosen[arcs].any():
            chosen[arcs[np.argmax(value[arcs])]] = True
    return tour_through(problem, np.flatnonzero(chosen))


def repaired_tour(problem: SurveyProblem, arcs: NDArray[np.int64]) -> NDArray[np.int64] | None:
    """The cheapest of :func:`joined_tour` (improved) and :func:`tour_through` for covering arcs."""
    joined = joined_tour(problem, arcs)
    improved = None if joined is None else improved_tour(problem, joined)
    return cheapest(problem, joined, improved, tour_through(problem, arcs))


def cheapest(problem: SurveyProblem, *tours: NDArray[np.int64] | None) -> NDArray[np.int64] | None:
    """The tour of least weight among those given (``None`` entries skipped, ``None`` if all)."""
    found = [t for t in tours if t is not None]
    return min(found, key=lambda t: float(problem.weight[t].sum()), default=None)


def _greedy_cover(problem: SurveyProblem) -> list[int]:
    """Arcs chosen greedily until every covering row holds one."""
    rows_of_arc: dict[int, list[int]] = {}
    for row, arcs in enumerate(problem.cover):
        for a in arcs:
            rows_of_arc.setdefault(int(a), []).append(row)
    uncovered = set(range(len(problem.cover)))
    chosen: list[int] = []
    while uncovered:
        best = max(
            rows_of_arc,
            key=lambda a: (len(uncovered.intersection(rows_of_arc[a])) / problem.weight[a], -a),
        )
        gained = uncovered.intersection(rows_of_arc[best])
        if not gained:
            break
        uncovered -= gained
        chosen.append(best)
    return chosen


def _undirected(problem: SurveyProblem) -> nx.Graph:
    graph = nx.Graph()
    for a, (u, v, w) in enumerate(zip(problem.tail, problem.head, problem.weight, strict=True)):
        if int(u) < int(v):
            graph.add_edge(int(u), int(v), weight=float(w), arc=a)
    return graph


def _joined(graph: nx.Graph, edges: list[tuple[int, int]], anchors: set[int]) -> nx.Graph:
    """The chosen edges plus shortest paths that join them and the anchors into one piece."""
    skeleton = nx.Graph()
    skeleton.add_nodes_from(anchors)
    skeleton.add_edges_from(edges)
    components = sorted(nx.connected_components(skeleton), key=min)
    tree = set(components[0])
    rest = [set(c) for c in components[1:]]
    while rest:
        distance, paths = nx.multi_source_dijkstra(graph, tree, weight="weight")
        nearest = min(
            range(len(rest)),
            key=lambda i: min((distance.get(n, np.inf), n) for n in rest[i]),
        )
        target = min(rest[nearest], key=lambda n: (distance.get(n, np.inf), n))
        path = paths[target]
        nx.add_path(skeleton, path)
        tree |= set(path) | rest.pop(nearest)
    return skeleton


def _balanced_arcs(problem: SurveyProblem, skeleton: nx.Graph) -> set[int] | None:
    arc_of = problem.arc_of
    weighted = nx.Graph()
    for u, v in skeleton.edges:
        weighted.add_edge(u, v, weight=float(problem.weight[arc_of[(u, v)]]))
    if weighted.number_of_edges() == 0:
        return set()
    circuit = (
        nx.eulerian_circuit(nx.eulerize(weighted))
        if not nx.is_eulerian(weighted)
        else nx.eulerian_circuit(weighted)
    )
    arcs = {arc_of[(u, v)] for u, v in circuit}
    imbalance = np.zeros(problem.n_nodes, dtype=np.int64)
    for a in arcs:
        imbalance[problem.tail[a]] += 1
        imbalance[problem.head[a]] -= 1
    if not imbalance.any():
        return arcs
    flow_graph = nx.DiGraph()
    for node in np.flatnonzero(imbalance):
        flow_graph.add_node(int(node), demand=int(imbalance[node]))
    for a, (u, v) in enumerate(zip(problem.tail, problem.head, strict=True)):
        if a not in arcs:
            flow_graph.add_edge(
                int(u), int(v), capacity=1, weight=int(problem.weight[a] * _COST_SCALE)
            )
    try:
        flow = nx.min_cost_flow(flow_graph)
    except nx.NetworkXUnfeasible:
        log.warning("greedy tour: could not balance the joined edges")
        return None
    return arcs | {arc_of[(u, v)] for u, out in flow.items() for v, f in out.items() if f > 0}


def _with_tie_loops(problem: SurveyProblem, arcs: set[int]) -> NDArray[np.int64] | None:
    """Add closed two-arc loops at tie points until each is left m_t times."""
    for node, m_t in problem.tie_nodes:
        leaving = [a for a in range(problem.n_arcs) if problem.tail[a] == node]
        missing = m_t - sum(a in arcs for a in leaving)
        for a in leaving:
            if missing <= 0:
                break
            back = np.flatnonzero((problem.tail == problem.head[a]) & (problem.head == node))
            if a not in arcs and len(back) and int(back[0]) not in arcs:
                arcs |= {a, int(back[0])}
                missing -= 1
        if missing > 0:
            return None
    return np.array(sorted(arcs), dtype=np.int64)
