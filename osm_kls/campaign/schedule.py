"""Who walks which session, in which order, and the transfer walks between them.

Sessions go to platforms longest first (their walk and setup), each to the least loaded one
(LPT: the makespan of the sessions is at most 4/3 of the best assignment). Each platform then
walks its sessions in walking order: nearest neighbour from its first session in tour order,
improved by 2-opt on the graph distances between session starts (a session is closed, so it
ends where it starts). The transfer from one session to the next is the shortest path on the
navigation graph, whose edges keep their clearance from every building and obstacle: it scans
nothing and is timed at the walking speed. With a depot every session starts there, so no
transfer is walked.
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..graphs import edge_between, predecessor_path
from ..navgraph import NavGraph
from ..route import Route

__all__ = ["assign_platforms", "path_route", "platform_orders", "walking_order"]

log = logging.getLogger(__name__)

#: Stands in for "no walk joins them" when ordering (m): longer than any walk on the graph.
_FAR = 1e9
#: Session starts whose distances are computed in one Dijkstra call.
_BATCH = 32


def assign_platforms(minutes: NDArray[np.float64], platforms: int) -> NDArray[np.int64]:
    """Platform (from 1) of each session: longest first, each to the least loaded platform."""
    load = np.zeros(platforms)
    platform = np.zeros(len(minutes), dtype=np.int64)
    for i in np.argsort(-np.asarray(minutes), kind="stable"):
        k = int(np.argmin(load))
        platform[i] = k + 1
        load[k] += minutes[i]
    return platform


def _path_cost(distance: NDArray[np.float64], order: list[int]) -> float:
    return float(distance[order[:-1], order[1:]].sum())


def walking_order(distance: NDArray[np.float64]) -> list[int]:
    """An open walk through every point from point 0: nearest neighbour, then 2-opt.

    Parameters
    ----------
    distance
        Symmetric ``(n, n)`` distances, finite.

    Returns
    -------
    list of int
        The points in walking order, starting with 0.
    """
    n = len(distance)
    order, left = [0], set(range(1, n))
    while left:
        candidates = np.array(sorted(left))
        nearest = int(candidates[np.argmin(distance[order[-1], candidates])])
        order.append(nearest)
        left.discard(nearest)
    improved = True
    while improved:  # reverse order[a..b] when that shortens the walk (the first stays)
        improved = False
        for a in range(1, n - 1):
            b = np.arange(a + 1, n)
            path = np.array(order)
            after = np.where(b + 1 < n, path[np.minimum(b + 1, n - 1)], -1)
            gain = distance[path[a - 1], path[a]] - distance[path[a - 1], path[b]]
            closing = b + 1 < n
            gain[closing] += (
                distance[path[b[closing]], after[closing]] - distance[path[a], after[closing]]
            )
            k = int(np.argmax(gain))
            if gain[k] > 1e-9:
                order[a : int(b[k]) + 1] = order[a : int(b[k]) + 1][::-1]
                improved = True
    return order


def path_route(graph: NavGraph, nodes: list[int]) -> Route:
    """A walk along consecutive graph nodes as a :class:`Route` (its arcs looked up)."""
    path = np.asarray(nodes, dtype=np.int64)
    tail, head = path[:-1], path[1:]
    edge = edge_between(graph.n_nodes, graph.edges, tail, head)
    arcs = np.where(graph.edges[edge, 0] == tail, edge, edge + len(graph.edges))
    return Route(nodes=path, arcs=arcs, xy=graph.xy[path], lonlat=graph.lonlat[path])


def _transfer(graph: NavGraph, source: int, target: int, distance: float) -> Route:
    """The shortest walk on the graph from ``source`` to ``target`` (``distance`` m away)."""
    _, pred = dijkstra(
        graph.adjacency, indices=source, return_predecessors=True, limit=distance * (1 + 1e-9)
    )
    return path_route(graph, predecessor_path(pred, target))


def platform_orders(
    graph: NavGraph, starts: NDArray[np.int64], platform: NDArray[np.int64]
) -> tuple[list[int], dict[int, Route | None]]:
    """Sessions in walking order, platform after platform, and the transfer to each.

    Parameters
    ----------
    graph
        The navigation graph.
    starts
        Start node of each session (tour order).
    platform
        Platform of each session.

    Returns
    -------
    order, transfers
        Positions of the sessions in their new order; the transfer walk to each position
        (``None``: a platform's first session, the same start, or no walk joins them).
    """
    nodes, where = np.unique(starts, return_inverse=True)
    between = np.concatenate(
        [
            dijkstra(graph.adjacency, indices=nodes[k : k + _BATCH]).reshape(-1, graph.n_nodes)[
                :, nodes
            ]
            for k in range(0, len(nodes), _BATCH)
        ]
    )
    order: list[int] = []
    transfers: dict[int, Route | None] = {}
    for p in np.unique(platform):
        mine = np.flatnonzero(platform == p)
        local = between[np.ix_(where[mine], where[mine])]
        walk = mine[walking_order(np.where(np.isfinite(local), local, _FAR))]
        for before, after in itertools.pairwise(walk):
            a, b = int(where[before]), int(where[after])
            if a == b or not np.isfinite(between[a, b]):
                if a != b:
                    log.warning(
                        "no walk on the navigation graph joins the start of a session to the "
                        "next one of platform %d (a part of the graph cut off): no transfer",
                        p,
                    )
                transfers[int(after)] = None
                continue
            transfers[int(after)] = _transfer(graph, int(nodes[a]), int(nodes[b]), between[a, b])
        transfers[int(walk[0])] = None
        order += walk.tolist()
    return order, transfers
