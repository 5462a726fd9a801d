"""Minimum cuts between the anchors and a node set in an undirected capacitated graph.

The network is built once per separation round; every query only rewrites capacities in place,
so thousands of max-flow calls per round cost little more than the flows themselves.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

__all__ = ["FlowNetwork"]


class FlowNetwork:
    """Edges in both directions, a source feeding the anchors and a sink fed by any node.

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
        n, m = n_nodes, len(ends)
        self.n = n
        self.ends = ends
        self.source, self.sink = n, n + 1
        nodes = np.arange(n)
        # arcs: edges forwards, backwards, source -> anchor, node -> sink, and zero reverses
        tails = np.concatenate(
            [ends[:, 0], ends[:, 1], np.full(len(anchors), n), nodes, anchors, np.full(n, n + 1)]
        )
        heads = np.concatenate(
            [ends[:, 1], ends[:, 0], anchors, np.full(n, n + 1), np.full(len(anchors), n), nodes]
        )
        order = csr_matrix(
            (np.arange(1, len(tails) + 1), (tails, heads)), shape=(n + 2, n + 2)
        ).data
        position = np.empty(len(tails), dtype=np.int64)
        position[order - 1] = np.arange(len(tails))
        self.forward, self.backward = position[:m], position[m : 2 * m]
        self.feed = position[2 * m : 2 * m + len(anchors)]
        self.drain = position[2 * m + len(anchors) : 2 * m + len(anchors) + n]
        self.graph = csr_matrix(
            (np.zeros(len(tails), dtype=np.int32), (tails, heads)), shape=(n + 2, n + 2)
        )
        self.graph.data[:] = 0

    def set_capacity(self, capacity: NDArray[np.int64]) -> None:
        """Capacity of every edge (both directions); the source arcs become unbounded."""
        data = self.graph.data
        data[self.forward] = data[self.backward] = capacity
        data[self.feed] = np.iinfo(np.int32).max // 4

    def min_cuts(
        self, nodes: NDArray[np.int64], need: int, nested: int, *, back: bool = True
    ) -> list[NDArray[np.bool_]]:
        """Up to ``nested`` node sets W holding ``nodes``, no anchor, with capacity below ``need``.

        With ``back``, each is the smallest minimum cut around ``nodes`` (the nodes that still
        reach the sink in the residual graph), which lifts the LP fastest at first; else the
        largest (the nodes the source no longer reaches). After each, the edges crossing it are
        raised to ``need`` and the next minimum cut is sought. Capacities are restored afterwards.
        """
        data = self.graph.data
        saved = data.copy()
        data[self.drain[nodes]] = np.iinfo(np.int32).max // 4
        found = []
        try:
            for _ in range(nested):
                flow = maximum_flow(self.graph, self.source, self.sink)
                if flow.flow_value >= need:
                    break
                residual = self._residual(flow.flow)
                if back:
                    inside = self._reached(residual.T.tocsr(), self.sink)
                else:
                    inside = ~self._reached(residual, self.source)
                found.append(inside)
                ends_inside = inside[self.ends]
                crossing = ends_inside[:, 0] != ends_inside[:, 1]
                for arcs in (self.forward[crossing], self.backward[crossing]):
                    data[arcs] = np.maximum(data[arcs], need)
        finally:
            data[:] = saved
        return found

    def _reached(self, graph: csr_matrix, start: int) -> NDArray[np.bool_]:
        """Graph nodes reached from ``start`` (source and sink excluded)."""
        reached = np.zeros(self.n + 2, dtype=bool)
        reached[breadth_first_order(graph, start, directed=True, return_predecessors=False)] = True
        return reached[: self.n]

    def _residual(self, flow: csr_matrix) -> csr_matrix:
        """Residual capacities of a flow, as a graph without zero entries."""
        same = np.array_equal(flow.indptr, self.graph.indptr) and np.array_equal(
            flow.indices, self.graph.indices
        )
        if same:
            residual = csr_matrix(
                (self.graph.data - flow.data, self.graph.indices.copy(), self.graph.indptr.copy()),
                shape=self.graph.shape,
            )  # copies: eliminate_zeros below rewrites the index arrays in place
        else:  # scipy laid the flow out differently: subtract the general way
            residual = self.graph - flow
        residual.eliminate_zeros()
        return residual
