"""Every share as a survey problem of its own, solved exactly; adjacent shares merged.

A share's problem holds its segments on the graph's corridor around its walk, from the depot
(or its first node), passing the nodes it shares with its neighbours (loop closure across
sessions). These are independent tasks (:mod:`osm_kls.engine`), each solved exactly
(:func:`solve_share`). The share's walk, with every edge walked at most twice, is a tour of
that problem, so the solved tour is no longer than the share's walk; when the solver's tour is
longer (a time-limited search, or the VRF weighting) the walk is the session.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..engine import Engine
from ..graphs import capped_passes, components, edge_between
from ..navgraph import NavGraph
from ..optimize import MilpResult, SurveyProblem, build_problem, solve
from ..optimize.problem import arcs_for_passes
from ..route import Route, euler_route
from .types import Share

__all__ = [
    "ShareTask",
    "cut_off_tasks",
    "merged_sessions",
    "session_tour",
    "share_problem",
    "solve_share",
    "spliced",
]

log = logging.getLogger(__name__)

#: A share's problem holds the nodes within this many grid steps (graph distance) of its walk.
CORRIDOR_STEPS = 3
#: Adjacent sessions whose lengths add up to at most this many limits are tried as one.
MERGE_REACH = 1.5


@dataclass(frozen=True)
class ShareTask:
    """A share's survey problem, ready to solve on any worker."""

    problem: SurveyProblem
    start: NDArray[np.int64] | None
    graph_arc: NDArray[np.int64]
    options: dict[str, Any]


def share_problem(
    graph: NavGraph,
    observes: sp.csr_matrix,
    weight: NDArray[np.float64],
    share: Share,
    options: dict[str, Any],
) -> ShareTask:
    """The survey problem of one share, on the corridor of the graph around its walk.

    The corridor holds the nodes within :data:`CORRIDOR_STEPS` grid steps of the walk (graph
    distance) and the edges between them; the walk lies inside it, so its reduction to edges
    walked at most twice is a feasible start (:attr:`ShareTask.start`).
    """
    near = dijkstra(
        graph.adjacency,
        indices=np.unique(share.walk),
        min_only=True,
        limit=CORRIDOR_STEPS * graph.spacing,
    )
    inside = np.isfinite(near)
    edges = np.flatnonzero(inside[graph.edges].all(axis=1))
    n_edges = len(graph.edges)
    pairs = graph.edges[edges]
    problem, _ = build_problem(
        np.concatenate([pairs, pairs[:, ::-1]]),
        np.tile(np.arange(len(edges)), 2),
        graph.n_nodes,
        observes[edges][:, share.segments],
        weight[edges],
        graph.length[edges],
        tie_nodes=tuple((t, 1) for t in share.ties),
        root=share.start,
    )
    local = np.concatenate([edges, edges + n_edges])  # arc of the corridor -> arc of the graph
    graph_arc = local[problem.arc_ids]
    return ShareTask(problem, _walk_arcs(problem, graph, graph_arc, share.walk), graph_arc, options)


def cut_off_tasks(
    graph: NavGraph,
    observes: sp.csr_matrix,
    weight: NDArray[np.float64],
    segments: NDArray[np.int64],
    options: dict[str, Any],
) -> list[tuple[ShareTask, NDArray[np.int64]]]:
    """Covering tour problems of the graph's parts cut off from the one the main tour walks.

    ``segments`` are those only such parts observe; each goes to the first part (by node
    order) that observes it. Returns each part's task and the segment ids it must observe.
    """
    label = components(graph.n_nodes, graph.edges[:, 0], graph.edges[:, 1])
    seen = sp.csc_matrix(observes)[:, segments].tocoo()
    owner = np.full(len(segments), graph.n_nodes, dtype=np.int64)
    np.minimum.at(owner, seen.col, label[graph.edges[seen.row, 0]])
    tasks = []
    for part in np.unique(owner):
        mine = segments[owner == part]
        edges = np.flatnonzero(label[graph.edges[:, 0]] == part)
        pairs = graph.edges[edges]
        problem, _ = build_problem(
            np.concatenate([pairs, pairs[:, ::-1]]),
            np.tile(np.arange(len(edges)), 2),
            graph.n_nodes,
            observes[edges][:, mine],
            weight[edges],
            graph.length[edges],
        )
        graph_arc = np.concatenate([edges, edges + len(graph.edges)])[problem.arc_ids]
        tasks.append((ShareTask(problem, None, graph_arc, options), mine))
    return tasks


def _walk_arcs(
    problem: SurveyProblem, graph: NavGraph, graph_arc: NDArray[np.int64], walk: NDArray[np.int64]
) -> NDArray[np.int64]:
    """A closed walk as arcs of ``problem``, every edge walked at most twice, parity kept."""
    walked = edge_between(graph.n_nodes, graph.edges, walk[:-1], walk[1:])
    row = np.full(len(graph.edges), -1)
    row[graph.arc_edge[graph_arc[problem.edge_arcs[:, 0]]]] = np.arange(len(problem.edge_arcs))
    passes = np.bincount(row[walked], minlength=len(problem.edge_arcs))
    return arcs_for_passes(problem, capped_passes(passes))


def solve_share(task: ShareTask) -> tuple[MilpResult, NDArray[np.int64]]:
    """Solve one share exactly (runs on a worker); returns the result and its graph arcs."""
    result, _ = solve(task.problem, start=task.start, **task.options)
    return result, task.graph_arc[result.arcs]


def session_tour(
    graph: NavGraph,
    share: Share,
    task: ShareTask,
    solved: tuple[MilpResult, NDArray[np.int64]],
    limit: float,
) -> tuple[Route, MilpResult]:
    """The session's tour and result.

    The solved tour when it fits the limit, else the share's own walk (status ``feasible``,
    the walk's objective, the solve's bound).
    """
    result, arcs = solved
    route = euler_route(graph, arcs, share.start)
    if route.length <= limit * (1 + 1e-9) or task.start is None:
        return route, result
    log.info("session tour of %.1f m is over the limit: the share's walk instead", route.length)
    objective = float(task.problem.weight[task.start].sum())
    walk = replace(result, status="feasible", arcs=task.start, objective=objective)
    return euler_route(graph, task.graph_arc[task.start], share.start), walk


def spliced(first: Share, second: Share) -> Share | None:
    """One share for two: the second's closed walk inserted where the first's passes its start.

    ``None`` when the first walk never passes the second's start (the two do not meet).
    """
    where = np.flatnonzero(first.walk == second.start)
    if len(where) == 0:
        return None
    k = int(where[0])
    walk = np.concatenate([first.walk[:k], second.walk, first.walk[k + 1 :]])
    ties = tuple(dict.fromkeys(first.ties + second.ties))
    return Share(np.union1d(first.segments, second.segments), walk, first.start, ties)


def merged_sessions(
    graph: NavGraph,
    observes: sp.csr_matrix,
    weight: NDArray[np.float64],
    shares: list[Share],
    tours: list[tuple[Route, MilpResult]],
    *,
    limit: float,
    options: dict[str, Any],
    engine: Engine,
    progress: bool = False,
) -> tuple[list[Share], list[tuple[Route, MilpResult]]]:
    """Improvement across sessions: adjacent sessions that fit in one are solved as one.

    Two passes, over the pairs (1, 2), (3, 4), … then (2, 3), (4, 5), …: every pair whose
    lengths add up to at most :data:`MERGE_REACH` limits and whose walks meet is solved as one
    share; the merged session replaces the pair when it fits the limit and is shorter than the
    two together. Each pass solves its pairs side by side on the engine.
    """
    for offset in (0, 1):
        trials = []
        for k in range(offset, len(shares) - 1, 2):
            together = tours[k][0].length + tours[k + 1][0].length
            merged = spliced(shares[k], shares[k + 1])
            if merged is not None and together <= MERGE_REACH * limit:
                trials.append((k, merged, together))
        tasks = [share_problem(graph, observes, weight, merged, options) for _, merged, _ in trials]
        solved = engine.map(solve_share, tasks, progress=progress, what="merging sessions")
        gone = set()
        for (k, merged, together), task, outcome in zip(trials, tasks, solved, strict=True):
            route, result = session_tour(graph, merged, task, outcome, limit)
            if route.length <= limit * (1 + 1e-9) and route.length < together - 1e-6:
                shares[k], tours[k] = merged, (route, result)
                gone.add(k + 1)
        if gone:
            log.info("%d pairs of sessions merged", len(gone))
        shares = [share for i, share in enumerate(shares) if i not in gone]
        tours = [tour for i, tour in enumerate(tours) if i not in gone]
    return shares, tours
