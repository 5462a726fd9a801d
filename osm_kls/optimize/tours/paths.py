"""Shortest paths on the problem's graph that tour construction and the T-join share."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ...graphs import predecessor_path
from ..problem import EdgeArray, EdgePos, NodeArray, NodeId, SurveyProblem

__all__ = ["crossings", "nearest_source", "path_edges"]


def nearest_source(
    graph: csr_matrix, sources: NodeArray
) -> tuple[NDArray[np.float64], NDArray[np.int32], NDArray[np.int32]]:
    """Distance to the nearest source, predecessor towards it, and that source, for every node.

    One multi-source Dijkstra; unreachable nodes get distance ``inf`` and source -9999.
    """
    return dijkstra(graph, indices=sources, min_only=True, return_predecessors=True)


def path_edges(
    problem: SurveyProblem, predecessor: NDArray[np.int32], node: NodeId
) -> list[EdgePos]:
    """Edges of the shortest path from ``node`` back to its nearest source."""
    steps = pairwise(predecessor_path(predecessor, node))
    return [EdgePos(int(problem.edge_of_arc[problem.arc_of[step]])) for step in steps]


def crossings(
    problem: SurveyProblem, distance: NDArray[np.float64], region: NDArray[np.int64]
) -> tuple[EdgeArray, NDArray[np.float64]]:
    """Edges between two regions and the length of the path through each, cheapest first.

    A region is the set of nodes nearest to one source (its label in ``region``, -1 where
    unreachable); the path runs from one region's source over the edge to the other's.
    """
    u, v = problem.edge_ends.T
    crossing = np.flatnonzero((region[u] != region[v]) & (region[u] >= 0) & (region[v] >= 0))
    cost = distance[u[crossing]] + problem.weight[problem.edge_arcs[crossing, 0]]
    cost += distance[v[crossing]]
    order = np.lexsort((crossing, cost))
    return crossing[order], cost[order]
