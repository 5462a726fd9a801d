"""The T-join: shortest paths that pair up the odd nodes of some passes, so every degree is even."""

from __future__ import annotations

import networkx as nx
import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ...graphs import capped_passes
from ..problem import NodeArray, NodeId, SurveyProblem
from .paths import crossings, nearest_source, path_edges

__all__ = ["EXACT_T_JOIN", "pair_odd_nodes"]

#: Odd nodes up to which :func:`pair_odd_nodes` pairs them exactly (networkx's blossom
#: matching, cubic in their number: about 0.5 s for 100 here).
EXACT_T_JOIN = 120


def pair_odd_nodes(
    problem: SurveyProblem, passes: NDArray[np.int64], *, exact: bool = True
) -> NDArray[np.int64] | None:
    """``passes`` (walks per edge) plus shortest paths that pair its odd nodes up (a T-join).

    With ``exact`` and at most :data:`EXACT_T_JOIN` odd nodes, the pairs are a minimum-weight
    perfect matching of the odd nodes by shortest-path distance (the cheapest T-join), and the
    result is the cheaper of it and the greedy pairing; otherwise the greedy pairing
    (:func:`_greedy_pairs`). Walks above two drop by two (the parity stays). ``None`` when odd
    nodes are left that no path pairs.
    """
    degree = np.bincount(
        problem.edge_ends.T.ravel(), weights=np.tile(passes, 2), minlength=problem.n_nodes
    ).astype(np.int64)
    odd = np.flatnonzero(degree % 2)
    candidates = [_greedy_pairs(problem, passes, odd)]
    if exact and 0 < len(odd) <= EXACT_T_JOIN:
        candidates.append(_matched_pairs(problem, passes, odd))
    found = [capped_passes(t) for t in candidates if t is not None]
    edge_weight = problem.weight[problem.edge_arcs[:, 0]]
    return min(found, key=lambda t: float(edge_weight @ t)) if found else None


def _matched_pairs(
    problem: SurveyProblem, passes: NDArray[np.int64], odd: NodeArray
) -> NDArray[np.int64] | None:
    """``passes`` plus the shortest paths of a minimum-weight perfect matching of ``odd``."""
    distance, predecessor = dijkstra(problem.adjacency, indices=odd, return_predecessors=True)
    between = distance[:, odd]
    i, j = np.triu_indices(len(odd), 1)
    finite = np.isfinite(between[i, j])
    pairs = nx.Graph()
    pairs.add_weighted_edges_from(
        zip(i[finite].tolist(), j[finite].tolist(), between[i, j][finite].tolist(), strict=True)
    )
    matching = nx.min_weight_matching(pairs)
    if 2 * len(matching) < len(odd):
        return None
    passes = passes.copy()
    for a, b in matching:
        np.add.at(passes, path_edges(problem, predecessor[a], NodeId(int(odd[b]))), 1)
    return passes


def _greedy_pairs(
    problem: SurveyProblem, passes: NDArray[np.int64], odd: NodeArray
) -> NDArray[np.int64] | None:
    """``passes`` plus paths that pair the ``odd`` nodes greedily (near-linear in the graph).

    By rounds: one multi-source Dijkstra from the unpaired odd nodes, then the cheapest paths
    across adjacent regions pair their sources, cheapest first, each source once; the rest go
    to the next round.
    """
    passes = passes.copy()
    ends = problem.edge_ends
    while len(odd):
        distance, predecessor, source = nearest_source(problem.adjacency, odd)
        crossing, _ = crossings(problem, distance, source.astype(np.int64))
        paired = np.zeros(problem.n_nodes, dtype=bool)
        for e in crossing.tolist():
            u, v = ends[e].tolist()
            s, t = int(source[u]), int(source[v])
            if paired[s] or paired[t]:
                continue
            paired[[s, t]] = True
            path = [e, *path_edges(problem, predecessor, u), *path_edges(problem, predecessor, v)]
            np.add.at(passes, path, 1)
        if not paired.any():
            return None  # the odd nodes left lie in different pieces of the graph
        odd = odd[~paired[odd]]
    return passes
