"""The optimum of a tiny survey problem by enumerating every subset of its arcs."""

from __future__ import annotations

import networkx as nx
import numpy as np

from osm_kls.optimize import SurveyProblem


def brute_force_optimum(problem: SurveyProblem) -> float:
    """Smallest weight of an arc set that is balanced, connected, covering and meets the tie
    points and the root; ``inf`` when there is none."""
    n_arcs = problem.n_arcs
    assert n_arcs <= 22, "too many arcs to enumerate"
    masks = np.arange(1, 2**n_arcs, dtype=np.int64)
    bits = ((masks[:, None] >> np.arange(n_arcs)) & 1).astype(bool)
    ok = np.ones(len(masks), dtype=bool)
    for arcs in problem.cover:
        ok &= bits[:, arcs].any(axis=1)
    nodes = np.unique(np.concatenate([problem.tail, problem.head]))
    for v in nodes:
        out = bits[:, problem.tail == v].sum(axis=1)
        into = bits[:, problem.head == v].sum(axis=1)
        ok &= out == into
    for node, m_t in problem.tie_nodes:
        ok &= bits[:, problem.tail == node].sum(axis=1) >= m_t
    if problem.root is not None:
        ok &= bits[:, problem.tail == problem.root].any(axis=1)
    cost = bits.astype(float) @ problem.weight
    best = np.inf
    for i in np.flatnonzero(ok)[np.argsort(cost[ok])]:
        if cost[i] >= best:
            break
        graph = nx.Graph()
        chosen = np.flatnonzero(bits[i])
        graph.add_edges_from(zip(problem.tail[chosen], problem.head[chosen], strict=True))
        if nx.is_connected(graph):
            best = float(cost[i])
    return best
