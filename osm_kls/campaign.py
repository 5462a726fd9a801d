"""Survey campaigns: the survey split into closed sessions that battery and SLAM drift allow.

Route first, cluster second, then exact per session:

1. The single covering tour of the whole area is solved as usual, through the depot when one is
   given (:func:`osm_kls.plan.plan` does this step); its proven bound bounds the campaign.
   Without a depot, every part of the graph cut off from that tour that observes segments only
   it sees gets a covering tour of its own (:func:`cut_off_tasks`), split in the same way.
2. :func:`split_tour` walks that tour and cuts it into consecutive shares, each closed by
   shortest paths from and back to the depot (without a depot: back to the share's own first
   node, which is where the share before it ended) and no longer than the session limit. A
   share ends at the last leg that sees a segment no earlier share saw.
3. Every share becomes a survey problem of its own (:func:`share_problem`): the segments first
   seen in it, on the graph's corridor around its walk, from the depot (or its first node),
   passing the nodes it shares with its neighbours (loop closure across sessions). These are
   independent tasks (:mod:`.engine`), each solved exactly (:func:`solve_share`). The share's
   walk, with every edge walked at most twice, is a tour of that problem, so the solved tour is
   no longer than the share's walk; when the solver's tour is longer (a time-limited search, or
   the VRF weighting) the walk is the session.
4. Adjacent sessions that fit in one are solved as one (:func:`merged_sessions`), in two
   passes, while that shortens the total.
5. Sessions go to platforms longest first, each to the least loaded one (LPT): the makespan is
   at most 4/3 of the best assignment of these sessions.

Bound: with a depot every session is a closed walk through it, so their union is one connected
closed walk through the depot that observes every required segment; the total weight of the
sessions is therefore at least the optimum of the single tour through the depot, and so at least
the bound proven for it (step 1). Without a depot sessions need not meet and no bound is given.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components, dijkstra

from ._errors import InfeasiblePlanError
from .engine import Engine
from .navgraph import NavGraph
from .optimize import MilpResult, SurveyProblem, build_problem, solve
from .optimize.problem import arcs_for_passes as oriented
from .route import Route, euler_route

__all__ = [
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

#: A share's problem holds the nodes within this many grid steps (graph distance) of its walk.
CORRIDOR_STEPS = 3
#: Adjacent sessions whose lengths add up to at most this many limits are tried as one.
MERGE_REACH = 1.5
_NONE = np.zeros(0, dtype=np.int64)


@dataclass(frozen=True)
class Share:
    """One session's part of the survey before it is solved.

    Attributes
    ----------
    segments
        Segment ids the session must observe (those no earlier share observes).
    walk
        Nodes of a closed walk that observes them (first node = last node = :attr:`start`).
    start
        The depot, or the share's first node.
    ties
        Nodes the session must pass, shared with its neighbours (with overlap): where the
        share before it ended and where it ends itself.
    """

    segments: NDArray[np.int64]
    walk: NDArray[np.int64]
    start: int
    ties: tuple[int, ...] = ()


@dataclass(frozen=True)
class Session:
    """A closed tour of the campaign.

    Attributes
    ----------
    id, platform
        Session number and the platform that walks it (both from 1).
    route
        The tour, from its start (the depot, or its own first node) back to it.
    result
        The solve of its share (``arcs`` index the share's problem).
    minutes
        Duration of its walk (:attr:`walked_m`) at the plan's walking speed.
    ties
        Nodes it shares with its neighbouring sessions.
    walk
        The smoothed walk (:mod:`osm_kls.smoothing`): the positions in ``route.nodes`` it keeps,
        joined by straight legs; ``None`` when the tour is walked as it is.
    access
        How the surveyor gets to it (:mod:`osm_kls.access`): ``"street"``, ``"passage"`` (it
        walks a building passage) or ``"not mapped"`` (an enclosed part no mapped way reaches).
    """

    id: int
    platform: int
    route: Route
    result: MilpResult
    minutes: float
    ties: tuple[int, ...] = field(default_factory=tuple)
    walk: NDArray[np.int64] | None = None
    access: str = "street"

    @property
    def length_m(self) -> float:
        """Length of the tour on the navigation graph (m)."""
        return self.route.length

    @property
    def walk_positions(self) -> NDArray[np.int64]:
        """Positions in ``route.nodes`` of the vertices of the walk (all without smoothing)."""
        return np.arange(len(self.route.nodes)) if self.walk is None else self.walk

    @property
    def walk_xy(self) -> NDArray[np.float64]:
        """Local coordinates of the walk's vertices, from the start back to it."""
        return self.route.xy[self.walk_positions]

    @property
    def walked_m(self) -> float:
        """Length of the walk (m): at most :attr:`length_m`."""
        return float(np.hypot(*np.diff(self.walk_xy, axis=0).T).sum())


def _path(predecessors: NDArray[np.int64], source: int, target: int) -> list[int]:
    """Nodes of the shortest path source → target from a Dijkstra predecessor row."""
    nodes = [target]
    while nodes[-1] != source:
        nodes.append(int(predecessors[nodes[-1]]))
    return nodes[::-1]


def first_sightings(
    route: Route, graph: NavGraph, observes: sp.csr_matrix, required: NDArray[np.int64]
) -> NDArray[np.int64]:
    """For every required segment, the first leg of the route that observes it (-1: none)."""
    legs = observes[graph.arc_edge[route.arcs]][:, required].tocoo()
    first = np.full(len(required), len(route.arcs), dtype=np.int64)
    np.minimum.at(first, legs.col, legs.row)
    first[first == len(route.arcs)] = -1
    return first


def nearest_loops(
    graph: NavGraph, observes: sp.csc_matrix, segments: NDArray[np.int64], depot: int | None
) -> NDArray[np.float64]:
    """Length of the shortest closed walk that observes each segment (from the depot if any)."""
    seen_by = sp.csc_matrix(observes)[:, segments].tocoo()
    u, v = graph.edges[seen_by.row].T
    length = graph.length[seen_by.row]
    if depot is None:
        loop = 2 * length  # the edge there and back
    else:  # to one end, along the edge, back from the other end
        distance = dijkstra(graph.adjacency, indices=depot)
        loop = distance[u] + length + distance[v]
    best = np.full(len(segments), np.inf)
    np.minimum.at(best, seen_by.col, loop)
    return best


def split_tour(
    route: Route,
    graph: NavGraph,
    observes: sp.csr_matrix,
    required: NDArray[np.int64],
    limit: float,
    *,
    depot: int | None,
    overlap: bool = True,
) -> list[Share]:
    """Cut a covering tour into shares whose closed walks are at most ``limit`` metres.

    Raises
    ------
    InfeasiblePlanError
        When some segment needs a longer loop than ``limit`` (it names the segment and the
        length it needs).
    """
    need = nearest_loops(graph, observes, required, depot)
    too_long = np.flatnonzero(need > limit * (1 + 1e-9))
    if len(too_long):
        worst = too_long[np.argsort(-need[too_long])][:10]
        listing = "; ".join(f"segment {required[i]} needs {need[i]:.1f} m" for i in worst)
        more = f" and {len(too_long) - len(worst)} more" if len(too_long) > len(worst) else ""
        raise InfeasiblePlanError(
            f"{len(too_long)} façade segments cannot be covered by a session of at most "
            f"{limit:.1f} m{' from the depot' if depot is not None else ''}: {listing}{more}; "
            "raise the session limit or move the depot",
            segment_ids=required[too_long],
        )
    first = first_sightings(route, graph, observes, required)
    tails, heads = route.nodes[:-1], route.nodes[1:]
    walked = np.concatenate([[0.0], np.cumsum(route.leg_length)])
    seeing = np.unique(first[first >= 0])
    adjacency = graph.adjacency
    if depot is not None:
        home, home_pred = dijkstra(adjacency, indices=depot, return_predecessors=True)
    shares: list[Share] = []
    begin = int(seeing[0]) if len(seeing) else 0
    link: int | None = None  # where the share before ended, if the next one continues there
    position = 0
    while position < len(seeing):
        ends = seeing[position:]
        # with overlap the share walks on from where the one before ended; when the transit to
        # its first new segment makes that too long, it starts at that segment instead
        candidates = [begin if link is not None else int(ends[0]), int(ends[0])]
        for begin in dict.fromkeys(candidates):  # the begin that fits is kept
            entry = int(tails[begin])
            if depot is not None:
                lead, back, back_pred = home[entry], home, home_pred
            else:
                lead = 0.0
                back, back_pred = dijkstra(adjacency, indices=entry, return_predecessors=True)
            cost = lead + walked[ends + 1] - walked[begin] + back[heads[ends]]
            fits = np.flatnonzero(cost <= limit)
            if len(fits):
                break
            link = None
        if len(fits) == 0:
            shares += _single_segment_shares(graph, observes, required[first == ends[0]], depot)
            position += 1
            begin = int(ends[0]) + 1
            continue
        end = int(ends[fits[-1]])
        nodes = route.nodes[begin : end + 2].tolist()
        start = entry if depot is None else depot
        if depot is not None:
            nodes = _path(home_pred, depot, entry)[:-1] + nodes
        nodes = nodes + _path(back_pred, start, int(heads[end]))[::-1][1:]
        segments = required[(first >= begin) & (first <= end)]
        ties: tuple[int, ...] = ()
        if link is not None:  # both pass the node where the share before ended
            shares[-1] = replace(shares[-1], ties=(*shares[-1].ties, link))
            ties = (link,) if depot is not None else ()  # else it is this share's start
        shares.append(Share(segments, np.array(nodes, dtype=np.int64), start, ties))
        position += int(fits[-1]) + 1
        begin = end + 1
        link = int(heads[end]) if overlap else None
    return shares


def _single_segment_shares(
    graph: NavGraph,
    observes: sp.csr_matrix,
    segments: NDArray[np.int64],
    depot: int | None,
) -> list[Share]:
    """Shares for the segments of a leg too far to walk within the limit.

    Each segment goes to its nearest loop (:func:`nearest_loops`); one share per observing edge
    that those loops walk.
    """
    csc = sp.csc_matrix(observes)
    if depot is not None:
        distance, pred = dijkstra(graph.adjacency, indices=depot, return_predecessors=True)
    by_edge: dict[int, list[int]] = {}
    for segment in segments:
        edges = csc.indices[csc.indptr[segment] : csc.indptr[segment + 1]]
        u, v = graph.edges[edges].T
        loop = 2 * graph.length[edges]
        if depot is not None:
            loop = distance[u] + graph.length[edges] + distance[v]
        by_edge.setdefault(int(edges[np.argmin(loop)]), []).append(int(segment))
    shares = []
    for e, group in by_edge.items():
        u, v = map(int, graph.edges[e])
        if depot is None:
            shares.append(Share(np.array(group), np.array([u, v, u]), u))
            continue
        walk = _path(pred, depot, u) + _path(pred, depot, v)[::-1]
        shares.append(Share(np.array(group), np.array(walk, dtype=np.int64), depot))
    return shares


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
    _, label = connected_components(graph.adjacency, directed=False)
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
    n = graph.n_nodes
    low, high = np.sort(graph.edges, axis=1).T
    edge_at = sp.csr_matrix((np.arange(1, len(low) + 1), (low, high)), shape=(n, n))
    steps = np.sort(np.column_stack([walk[:-1], walk[1:]]), axis=1)
    walked = np.asarray(edge_at[steps[:, 0], steps[:, 1]]).ravel() - 1
    row = np.full(len(graph.edges), -1)
    row[graph.arc_edge[graph_arc[problem.edge_arcs[:, 0]]]] = np.arange(len(problem.edge_arcs))
    times = np.bincount(row[walked], minlength=len(problem.edge_arcs))
    times = np.where(times <= 2, times, np.where(times % 2 == 0, 2, 1))
    return oriented(problem, times)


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


def assign_platforms(lengths: NDArray[np.float64], platforms: int) -> NDArray[np.int64]:
    """Platform (from 1) of each session: longest first, each to the least loaded platform."""
    load = np.zeros(platforms)
    platform = np.zeros(len(lengths), dtype=np.int64)
    for i in np.argsort(-np.asarray(lengths), kind="stable"):
        k = int(np.argmin(load))
        platform[i] = k + 1
        load[k] += lengths[i]
    return platform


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
    cut_off: NDArray[np.int64] = _NONE,
    progress: bool = False,
) -> tuple[Session, ...]:
    """Split covering tours into sessions of at most ``limit`` metres and solve each share.

    ``tour`` covers the ``required`` segments; ``cut_off`` are segments that only parts of the
    graph cut off from that tour observe (without a depot each such part gets covering tours
    of its own, solved on the engine, and is split in the same way). ``options`` are the
    keyword arguments of :func:`osm_kls.optimize.solve` for every task (one thread each: the
    tasks run side by side on the engine's workers).
    """
    tours = [(tour, required)]
    if len(cut_off) and depot is None:
        parts = cut_off_tasks(graph, observes, weight, cut_off, options)
        log.info("%d parts of the graph cut off from the main one get tours", len(parts))
        solved_parts = engine.map(solve_share, [t for t, _ in parts], progress=progress)
        tours += [
            (euler_route(graph, arcs), mine)
            for (_, mine), (_, arcs) in zip(parts, solved_parts, strict=True)
        ]
    shares = [
        share
        for route, segments in tours
        for share in split_tour(
            route, graph, observes, segments, limit, depot=depot, overlap=overlap
        )
    ]
    log.info("%d sessions of at most %.0f m", len(shares), limit)
    tasks = [share_problem(graph, observes, weight, share, options) for share in shares]
    solved = engine.map(solve_share, tasks, progress=progress, what="sessions")
    sessions = [
        session_tour(graph, share, task, outcome, limit)
        for share, task, outcome in zip(shares, tasks, solved, strict=True)
    ]
    shares, sessions = merged_sessions(
        graph,
        observes,
        weight,
        shares,
        sessions,
        limit=limit,
        options=options,
        engine=engine,
        progress=progress,
    )
    platform = assign_platforms(np.array([route.length for route, _ in sessions]), platforms)
    return tuple(
        Session(
            id=k + 1,
            platform=int(platform[k]),
            route=route,
            result=result,
            minutes=route.length / speed / 60.0,
            ties=share.ties,
        )
        for k, (share, (route, result)) in enumerate(zip(shares, sessions, strict=True))
    )
