"""Exact separation of the parity cuts: minimum odd cuts on a Gomory-Hu tree (Padberg-Rao).

For a node set W and an odd set F of the copies c (``u_e`` and ``d_e``) of the edges in δ(W),
the parity cut is Σ_F (1 - c) + Σ_rest c >= 1. Per edge, the cheapest even number of its copies
in F costs ``a = min(u + d, 2 - u - d)`` and an odd number ``b = 1 - |u - d|``; a violated cut is
a W whose edges, each on one of its two choices, an odd number of them on b, cost less than 1.

Following Letchford, Reinelt & Theis ("Odd minimum cut sets and b-matchings revisited", SIAM J.
Discrete Math. 22, 2008), every edge e = {i, j} is split by a node k: {i, k} of weight b, {k, j}
of weight a; k is labelled odd, and i changes its label once per edge. A node set of this graph
holds an odd number of odd-labelled nodes (is *T-odd*) exactly when it cuts an odd number of the
b halves, so the minimum T-odd cut is the most violated parity cut, and Padberg and Rao showed
that it is among the fundamental cuts of a Gomory-Hu tree.

As a >= |u - d|, every edge has a + b >= 1: a cut below 1 crosses no link of weight 1, so those
are contracted first. An edge with u = d (b = 1, u = d = 0 among them) thereby keeps its k on
i's side and becomes a link {i, j} of weight a that changes no label; one with u + d = 1 (a = 1)
keeps its k on j's side and becomes a link of weight b that changes both ends' labels. Links
whose weights add up to 1 after contraction merge their ends too. Every connected piece of the
links of positive weight is then T-odd itself (a cut of weight 0) or has its own tree.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import breadth_first_order

from ...graphs import adjacency, components
from .mincut import gomory_hu_tree

__all__ = ["odd_cut_sets"]


def odd_cut_sets(
    n_nodes: int,
    ends: NDArray[np.int64],
    u: NDArray[np.float64],
    d: NDArray[np.float64],
    *,
    scale: int,
    limit: float,
) -> list[NDArray[np.bool_]]:
    """The node sets W of the T-odd fundamental cuts lighter than ``limit``.

    Among them is a W of the most violated parity cut when one is violated by more than
    ``1 - limit`` (up to the rounding of the weights to multiples of ``1 / scale``).

    Parameters
    ----------
    n_nodes
        Number of graph nodes.
    ends
        End nodes of the undirected edges, ``(n_edges, 2)``; the first is the one that changes
        its label.
    u, d
        Values of the two copies of every edge.
    scale
        Weights are rounded to integer multiples of ``1 / scale`` for the max-flows.
    limit
        Cuts of at least this weight are not returned.

    Returns
    -------
    list of numpy.ndarray
        Node masks over the graph's nodes.
    """
    tail, head, weight, odd = _split_graph(n_nodes, ends, u, d)
    capacity = np.round(weight * scale)
    owner, tail, head, capacity, odd = _contracted(
        n_nodes, tail, head, capacity, odd, limit * scale
    )
    piece = components(len(odd), tail, head)
    odd_in_piece = np.bincount(piece, weights=odd)
    sets = []
    for k in np.flatnonzero(odd_in_piece):
        nodes = np.flatnonzero(piece == k)
        if odd_in_piece[k] % 2:
            sets.append(nodes)
        else:
            sets += _tree_cuts(nodes, tail, head, capacity, odd, limit * scale)
    return [np.isin(owner, nodes) for nodes in sets]


def _split_graph(
    n_nodes: int, ends: NDArray[np.int64], u: NDArray[np.float64], d: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]]:
    """The links of the split graph, their weights and the node labels (True: odd).

    Nodes 0 to ``n_nodes - 1`` are the graph's, node ``n_nodes + e`` splits edge e.
    """
    total = u + d
    even_cost = np.minimum(total, 2 - total)
    odd_cost = 1 - np.abs(u - d)
    i, j = ends[:, 0], ends[:, 1]
    k = n_nodes + np.arange(len(ends))
    tail, head = np.concatenate([i, k]), np.concatenate([k, j])  # {i, k} of odd cost, {k, j}
    # the tail of every link changes its label: i once per edge, k once (odd)
    odd = np.bincount(tail, minlength=n_nodes + len(k)) % 2 == 1
    return tail, head, np.concatenate([odd_cost, even_cost]), odd


def _contracted(
    n_nodes: int,
    tail: NDArray[np.int64],
    head: NDArray[np.int64],
    capacity: NDArray[np.float64],
    odd: NDArray[np.bool_],
    heavy: float,
) -> tuple[
    NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]
]:
    """Merge parallel links and contract those of capacity ``heavy`` or more, until none is.

    A cut lighter than ``heavy`` never crosses such a link. Returns the contracted node of every
    graph node, the links of positive capacity and the labels of the contracted nodes.
    """
    owner = np.arange(n_nodes)
    n = len(odd)
    while True:
        link = tail != head
        merged = adjacency(
            n, np.minimum(tail, head)[link], np.maximum(tail, head)[link], capacity[link]
        )
        merged.eliminate_zeros()
        links = merged.tocoo()
        tail, head, capacity = links.row.astype(np.int64), links.col.astype(np.int64), links.data
        contract = capacity >= heavy
        if not contract.any():
            return owner, tail, head, capacity, odd
        label = components(n, tail[contract], head[contract])
        n = int(label.max()) + 1
        owner, tail, head = label[owner], label[tail], label[head]
        odd = np.bincount(label, weights=odd, minlength=n) % 2 == 1


def _tree_cuts(
    nodes: NDArray[np.int64],
    tail: NDArray[np.int64],
    head: NDArray[np.int64],
    capacity: NDArray[np.float64],
    odd: NDArray[np.bool_],
    limit: float,
) -> list[NDArray[np.int64]]:
    """The T-odd fundamental cuts below ``limit`` of a Gomory-Hu tree of one connected piece."""
    local = np.full(len(odd), -1, dtype=np.int64)
    local[nodes] = np.arange(len(nodes))
    inside = local[tail] >= 0
    ends = np.column_stack([local[tail[inside]], local[head[inside]]])
    parent, value = gomory_hu_tree(len(nodes), ends, capacity[inside])
    child = np.flatnonzero(parent >= 0)
    tree = adjacency(len(nodes), parent[child], child)
    below = odd[nodes].astype(np.int64)  # odd nodes in every subtree
    for v in breadth_first_order(tree, 0, return_predecessors=False)[:0:-1]:
        below[parent[v]] += below[v]
    cuts = child[(value[child] < limit) & (below[child] % 2 == 1)]
    return [nodes[breadth_first_order(tree, int(s), return_predecessors=False)] for s in cuts]
