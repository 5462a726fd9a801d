"""Small graph algorithms on node pairs that every step shares: adjacency, pieces, paths, passes.

A graph here is ``n_nodes`` and its links as two arrays of end nodes (``tail[i]``,
``head[i]``), whatever they index: the edges of the navigation graph
(:class:`osm_kls.navgraph.NavGraph`), the arcs of a survey problem
(:class:`osm_kls.optimize.problem.SurveyProblem`) or the links of a cut graph. This module
imports only numpy and scipy, so every step of the package may use it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

__all__ = [
    "adjacency",
    "arcs_both_ways",
    "capped_passes",
    "components",
    "edge_between",
    "observing_component",
    "predecessor_path",
]


def adjacency(
    n_nodes: int,
    tail: NDArray[np.int64],
    head: NDArray[np.int64],
    weight: ArrayLike | None = None,
    *,
    both_ways: bool = False,
) -> sp.csr_matrix:
    """The links as a sparse ``(n_nodes, n_nodes)`` matrix of their weights (for csgraph).

    ``weight`` defaults to one per link; with ``both_ways`` every link is also entered from
    ``head`` to ``tail`` (a symmetric matrix). Links between the same nodes add up.
    """
    data = np.ones(len(tail)) if weight is None else np.asarray(weight)
    if both_ways:
        data = np.concatenate([data, data])
        tail, head = np.concatenate([tail, head]), np.concatenate([head, tail])
    return sp.csr_matrix((data, (tail, head)), shape=(n_nodes, n_nodes))


def arcs_both_ways(edges: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every undirected edge ``(m, 2)`` as its two arcs, and the edge of each arc.

    The arcs are ``(2m, 2)``: every edge forwards, then every edge backwards. The navigation
    graph and the candidate edges of a survey problem both lay their arcs out so, and a
    problem's arc ids therefore index the graph's arcs.
    """
    return np.concatenate([edges, edges[:, ::-1]]), np.tile(np.arange(len(edges)), 2)


def components(n_nodes: int, tail: NDArray[np.int64], head: NDArray[np.int64]) -> NDArray[np.int64]:
    """The label of the connected piece of every node, the links taken as undirected.

    Labels count from 0 in the order of each piece's smallest node; a node without links is a
    piece of its own.
    """
    labels = connected_components(adjacency(n_nodes, tail, head), directed=False)[1]
    return labels.astype(np.int64)


def observing_component(
    label: NDArray[np.int64], edges: NDArray[np.int64], observes: sp.spmatrix
) -> int:
    """The piece whose links observe the most segments: the one a tour can survey.

    Parameters
    ----------
    label
        The piece of every node (:func:`components`).
    edges
        ``(m, 2)`` the links' end nodes.
    observes
        ``(m, n_segments)`` which segments each link observes.

    Returns
    -------
    int
        The label of that piece; among pieces that observe as many, the one of most nodes,
        then the lowest label.
    """
    n_labels = int(label.max()) + 1
    links = sp.csr_matrix(
        (np.ones(len(edges)), (label[edges[:, 0]], np.arange(len(edges)))),
        shape=(n_labels, len(edges)),
    )
    seen = np.asarray(((links @ observes) > 0).sum(axis=1)).ravel()
    size = np.bincount(label, minlength=n_labels)
    return int(np.lexsort((-size, -seen))[0])


def predecessor_path(predecessors: NDArray[np.integer], node: int) -> list[int]:
    """The nodes of the path from the root of a shortest-path tree to ``node``, root first.

    ``predecessors`` is one row of scipy's ``dijkstra(..., return_predecessors=True)``:
    negative at the sources (and, with ``min_only``, at each node's nearest source) and at the
    nodes it does not reach. So the path of a node that no source reaches is ``[node]``; a
    caller that needs a given source checks the first node.
    """
    path = [int(node)]
    while predecessors[path[-1]] >= 0:
        path.append(int(predecessors[path[-1]]))
    return path[::-1]


def edge_between(
    n_nodes: int, edges: NDArray[np.int64], tail: NDArray[np.int64], head: NDArray[np.int64]
) -> NDArray[np.int64]:
    """The undirected edge (its row of ``edges``) joining ``tail[i]`` and ``head[i]``; -1: none.

    ``edges`` ``(m, 2)`` are node pairs without repeats, either way round.
    """
    numbers = np.arange(1, len(edges) + 1)
    lookup = adjacency(n_nodes, edges[:, 0], edges[:, 1], numbers, both_ways=True)
    return np.asarray(lookup[tail, head]).ravel() - 1


def capped_passes(passes: NDArray[np.int64]) -> NDArray[np.int64]:
    """Passes per edge above two dropped by two until at most two: every degree keeps its parity.

    A walk that passes an edge three or more times is no shorter than one that passes it once or
    twice (the same parity), and walks the same edges.
    """
    return np.where(passes > 2, 2 - passes % 2, passes)
