"""Minimum cuts in an undirected capacitated graph: from the anchors, and between all pairs.

:class:`FlowNetwork` finds cuts between the anchors and a node set, :func:`gomory_hu_tree` the
minimum cuts between every pair of nodes. Each query builds a small graph for PyMaxflow's
Boykov-Kolmogorov max-flow (C++) from arrays and reads the minimum cut off its search trees:
0.05 to 0.3 ms per query on the bench scenes, where scipy's ``maximum_flow`` spent about 1 ms
building matrices before it even began.
"""

from __future__ import annotations

import maxflow
import numpy as np
from numpy.typing import NDArray

__all__ = ["FlowNetwork", "gomory_hu_tree"]

#: Capacity of the terminal arcs no minimum cut may cross (far above any cut of edge capacities;
#: doubles hold these integers exactly).
_UNBOUNDED = 2.0**40


class FlowNetwork:
    """Edges in both directions, a source feeding the anchors and a sink fed by a node set.

    Parameters
    ----------
    n_nodes
        Number of graph nodes.
    ends
        End nodes of the undirected edges, ``(n_edges, 2)``.
    anchors
        Nodes joined to the source.
    """

    def __init__(self, n_nodes: int, ends: NDArray[np.int64], anchors: NDArray[np.int64]) -> None:
        self.n = n_nodes
        self.ends = ends
        self.nodes = np.arange(n_nodes)
        self.from_source = np.zeros(n_nodes)
        self.from_source[anchors] = _UNBOUNDED
        self.capacity = np.zeros(len(ends))

    def set_capacity(self, capacity: NDArray[np.int64]) -> None:
        """Capacity of every edge (both directions)."""
        self.capacity = capacity.astype(np.float64)

    def min_cuts(
        self, nodes: NDArray[np.int64], need: int, nested: int, *, smallest: bool = True
    ) -> list[NDArray[np.bool_]]:
        """Up to ``nested`` node sets W holding ``nodes``, no anchor, with capacity below ``need``.

        With ``smallest``, each is the smallest minimum cut around ``nodes`` (the nodes that still
        reach the sink in the residual graph), which lifts the LP fastest at first; else the
        largest (the nodes the source no longer reaches). After each, the edges crossing it are
        raised to ``need`` and the next minimum cut is sought.
        """
        to_sink = np.zeros(self.n)
        to_sink[nodes] = _UNBOUNDED
        capacity = self.capacity.copy()
        found = []
        for _ in range(nested):
            if smallest:
                value, inside = self._max_flow(capacity, self.from_source, to_sink)
            else:  # on the reversed network the sink side is what the source reaches here
                value, reached = self._max_flow(capacity, to_sink, self.from_source)
                inside = ~reached
            if value >= need:
                break
            found.append(inside)
            ends_inside = inside[self.ends]
            crossing = ends_inside[:, 0] != ends_inside[:, 1]
            capacity[crossing] = np.maximum(capacity[crossing], need)
        return found

    def _max_flow(
        self,
        capacity: NDArray[np.float64],
        from_source: NDArray[np.float64],
        to_sink: NDArray[np.float64],
    ) -> tuple[float, NDArray[np.bool_]]:
        """The maximum flow value and the nodes that reach the sink in its residual graph.

        ``from_source`` and ``to_sink`` are the capacities of every node's arcs from the source
        and to the sink. Boykov-Kolmogorov ends with its sink tree holding exactly those nodes.
        """
        graph = maxflow.Graph[float](self.n, len(self.ends))
        graph.add_nodes(self.n)
        graph.add_edges(self.ends[:, 0], self.ends[:, 1], capacity, capacity)
        graph.add_grid_tedges(self.nodes, from_source, to_sink)
        value = graph.maxflow()
        return value, graph.get_grid_segments(self.nodes)


def gomory_hu_tree(
    n_nodes: int, ends: NDArray[np.int64], capacity: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """A Gomory-Hu cut tree by Gusfield's method (n - 1 max-flows, no contraction).

    Removing the tree link between a node and its parent splits the nodes into a minimum cut
    between the two, of the link's value (D. Gusfield, "Very simple methods for all pairs
    network flow analysis", SIAM J. Comput. 19, 1990; the cut-tree variant, as networkx's
    ``gomory_hu_tree``).

    Parameters
    ----------
    n_nodes
        Number of nodes.
    ends
        End nodes of the undirected edges, ``(n_edges, 2)``.
    capacity
        Capacity of every edge (integer values keep the max-flows exact).

    Returns
    -------
    parent
        The parent of every node in the tree rooted at node 0 (-1 for the root).
    value
        The capacity of the minimum cut between each node and its parent (0 for the root).
    """
    parent = np.zeros(n_nodes, dtype=np.int64)
    parent[0] = -1
    value = np.zeros(n_nodes)
    for s in range(1, n_nodes):
        t = parent[s]
        cut, side = _min_cut(n_nodes, ends, capacity, s, int(t))
        moved = side & (parent == t)
        moved[s] = False
        parent[moved] = s
        value[s] = cut
        if parent[t] >= 0 and side[parent[t]]:  # s takes t's place under t's parent
            parent[s], parent[t] = parent[t], s
            value[s], value[t] = value[t], cut
    return parent, value


def _min_cut(
    n_nodes: int, ends: NDArray[np.int64], capacity: NDArray[np.float64], s: int, t: int
) -> tuple[float, NDArray[np.bool_]]:
    """The minimum cut between nodes s and t: its capacity and the side of s."""
    graph = maxflow.Graph[float](n_nodes, len(ends))
    graph.add_nodes(n_nodes)
    graph.add_edges(ends[:, 0], ends[:, 1], capacity, capacity)
    graph.add_tedge(s, _UNBOUNDED, 0.0)
    graph.add_tedge(t, 0.0, _UNBOUNDED)
    value = graph.maxflow()
    return value, ~graph.get_grid_segments(np.arange(n_nodes))
