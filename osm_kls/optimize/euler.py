"""Euler circuits through links given by their end nodes, whatever they index.

The links are two arrays of end nodes (``tail[i]``, ``head[i]``): the arcs of a
:class:`~.problem.SurveyProblem`, its undirected edges, or the arcs of the navigation graph
(:func:`osm_kls.route.euler_route`). The other small graph algorithms (adjacency, connected
pieces, paths, passes) are in :mod:`osm_kls.graphs`.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from numpy.typing import NDArray

__all__ = ["euler_circuit"]


def euler_circuit(
    tail: NDArray[np.int64],
    head: NDArray[np.int64],
    start: int | None = None,
    *,
    directed: bool = True,
) -> list[tuple[int, bool]]:
    """The steps of Euler circuits through every link: its position and whether tail to head.

    Directed links (balanced, connected) are walked tail to head in one circuit from ``start``
    (default: the first link's tail). Undirected links (even degrees) are walked in one circuit
    per connected piece, piece after piece, each from a node networkx chooses.
    """
    graph = nx.MultiDiGraph() if directed else nx.MultiGraph()
    for i, (u, v) in enumerate(zip(tail.tolist(), head.tolist(), strict=True)):
        graph.add_edge(u, v, link=i)
    if directed:
        if len(tail) == 0:
            return []
        source = int(tail[0]) if start is None else start
        circuits = [nx.eulerian_circuit(graph, source=source, keys=True)]
    else:
        circuits = [
            nx.eulerian_circuit(graph.subgraph(piece), keys=True)
            for piece in nx.connected_components(graph)
        ]
    steps = []
    for circuit in circuits:
        for u, v, key in circuit:
            link = graph.edges[u, v, key]["link"]
            steps.append((link, u == int(tail[link])))
    return steps
