"""Survey campaigns: the survey split into closed sessions that battery and SLAM drift allow.

Route first, cluster second, then exact per session:

1. The single covering tour of the whole area is solved as usual, through the depot when one is
   given (:func:`osm_kls.plan.plan` does this step); its proven bound bounds the campaign.
   Without a depot, every part of the graph cut off from that tour that observes segments only
   it sees gets a covering tour of its own (:func:`.shares.cut_off_tasks`), split in the same
   way.
2. :func:`.split.split_tour` cuts that tour into shares by the exact split: a shortest path over
   its cut points, each share's closed walk (from and back to the depot, or back to its own
   first node) at most the session limit, each costing its walk plus its setup in metres.
3. Every share becomes a survey problem of its own (:func:`.shares.share_problem`) and is
   solved exactly on the engine (:mod:`.shares`).
4. Adjacent sessions that fit in one are solved as one (:func:`.shares.merged_sessions`), and
   sessions too short to be worth their setup join a neighbour they can reach on foot
   (:mod:`.merging`).
5. Sessions go to platforms, each platform's in walking order with the transfer walks between
   them (:mod:`.schedule`).

Bound: with a depot every session is a closed walk through it, so their union is one connected
closed walk through the depot that observes every required segment; the total weight of the
sessions is therefore at least the optimum of the single tour through the depot, and so at least
the bound proven for it (step 1). Without a depot sessions need not meet and no bound is given.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ..engine import Engine
from ..navgraph import NavGraph
from ..optimize import MilpResult
from ..route import Route, euler_route
from .merging import merged_short_sessions, short_threshold_m
from .schedule import assign_platforms, platform_orders
from .shares import (
    cut_off_tasks,
    merged_sessions,
    session_tour,
    share_problem,
    solve_share,
)
from .split import split_tour
from .types import ACCESS, Session, Share

__all__ = [
    "ACCESS",
    "Session",
    "Share",
    "assign_platforms",
    "merged_sessions",
    "plan_sessions",
    "session_tour",
    "share_problem",
    "solve_share",
    "split_tour",
]

log = logging.getLogger(__name__)

_NONE = np.zeros(0, dtype=np.int64)


def plan_sessions(
    graph: NavGraph,
    observes: sp.csr_matrix,
    weight: NDArray[np.float64],
    tour: Route,
    required: NDArray[np.int64],
    *,
    limit: float,
    depot: int | None,
    overlap: bool,
    speed: float,
    platforms: int,
    options: dict[str, Any],
    engine: Engine,
    setup_minutes: float = 0.0,
    cut_off: NDArray[np.int64] = _NONE,
    entrances: NDArray[np.int64] = _NONE,
    progress: bool = False,
) -> tuple[Session, ...]:
    """Split covering tours into sessions of at most ``limit`` metres and solve each share.

    ``tour`` covers the ``required`` segments; ``cut_off`` are segments that only parts of the
    graph cut off from that tour observe (without a depot each such part gets covering tours
    of its own, solved on the engine, and is split in the same way). ``options`` are the
    keyword arguments of :func:`osm_kls.optimize.solve` for every task (one thread each: the
    tasks run side by side on the engine's workers). ``setup_minutes`` is the setup of every
    session, counted in its minutes and weighed in the split at ``speed`` (m/s). A cut-off
    part's tour starts at its node nearest one of the ``entrances`` (nodes next to OSM
    entrances), when one lies within two grid steps of it.
    """
    setup_m = setup_minutes * 60.0 * speed
    tours = [(tour, required)]
    if len(cut_off) and depot is None:
        parts = cut_off_tasks(graph, observes, weight, cut_off, options)
        log.info("%d parts of the graph cut off from the main one get tours", len(parts))
        solved_parts = engine.map(solve_share, [t for t, _ in parts], progress=progress)
        tours += [
            (euler_route(graph, arcs, _entry(graph, arcs, entrances)), mine)
            for (_, mine), (_, arcs) in zip(parts, solved_parts, strict=True)
        ]
    shares = [
        share
        for route, segments in tours
        for share in split_tour(
            route, graph, observes, segments, limit, depot=depot, overlap=overlap, setup_m=setup_m
        )
    ]
    log.info("%d sessions of at most %.0f m", len(shares), limit)
    tasks = [share_problem(graph, observes, weight, share, options) for share in shares]
    solved = engine.map(solve_share, tasks, progress=progress, what="sessions")
    sessions = [
        session_tour(graph, share, task, outcome, limit)
        for share, task, outcome in zip(shares, tasks, solved, strict=True)
    ]
    shared: dict[str, Any] = {
        "options": options,
        "engine": engine,
        "progress": progress,
        "limit": limit,
    }
    shares, sessions = merged_sessions(graph, observes, weight, shares, sessions, **shared)
    shares, sessions, reasons = merged_short_sessions(
        graph,
        observes,
        weight,
        shares,
        sessions,
        threshold=short_threshold_m(setup_m, limit),
        **shared,
    )
    return _scheduled(graph, shares, sessions, reasons, platforms, speed, setup_minutes)


def _scheduled(
    graph: NavGraph,
    shares: list[Share],
    tours: list[tuple[Route, MilpResult]],
    reasons: list[str],
    platforms: int,
    speed: float,
    setup_minutes: float,
) -> tuple[Session, ...]:
    """The sessions on their platforms, numbered in walking order, with their transfers."""
    lengths = np.array([route.length for route, _ in tours])
    platform = assign_platforms(lengths / speed / 60.0 + setup_minutes, platforms)
    starts = np.array([route.start for route, _ in tours], dtype=np.int64)
    order, transfers = platform_orders(graph, starts, platform)
    return tuple(
        Session(
            id=k + 1,
            platform=int(platform[i]),
            route=tours[i][0],
            result=tours[i][1],
            scan_minutes=tours[i][0].length / speed / 60.0,
            ties=shares[i].ties,
            setup_minutes=setup_minutes,
            transfer=transfers[i],
            transfer_minutes=_minutes(transfers[i], speed),
            short_reason=reasons[i],
        )
        for k, i in enumerate(order)
    )


def _entry(graph: NavGraph, arcs: NDArray[np.int64], entrances: NDArray[np.int64]) -> int | None:
    """The node of a tour nearest an entrance node, within two grid steps (``None``: none)."""
    if len(entrances) == 0:
        return None
    nodes = np.unique(graph.arcs[arcs])
    gap = np.hypot(
        *(graph.xy[nodes][:, None, :] - graph.xy[entrances][None, :, :]).transpose(2, 0, 1)
    )
    best = np.unravel_index(np.argmin(gap), gap.shape)
    return int(nodes[best[0]]) if gap[best] <= 2 * graph.spacing else None


def _minutes(route: Route | None, speed: float) -> float:
    return 0.0 if route is None else route.length / speed / 60.0
