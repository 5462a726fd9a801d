"""Every draft as a survey problem of its own, solved exactly; adjacent drafts merged.

A draft's problem holds its segments on the graph's corridor around its walk, from the depot
(or its first node), passing the nodes it shares with its neighbours (loop closure across
sessions). These are independent tasks (:mod:`osm_kls.engine`), each solved exactly
(:func:`solve_draft`). The draft's walk, with every edge walked at most twice, is a tour of
that problem, so the solved tour is no longer than the draft's walk; when the solver's tour is
longer (a time-limited search, or the VRF weighting) the walk is the session.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..engine import Engine
from ..graphs import capped_passes, components, edge_between
from ..navgraph import NavGraph
from ..optimize import (
    CandidateEdges,
    MilpResult,
    SolveOptions,
    SurveyProblem,
    build_problem,
    solve,
)
from ..optimize.problem import arcs_for_passes
from ..route import Route, euler_route
from ..survey import SessionRules, Survey
from .types import Draft

__all__ = [
    "DraftProblem",
    "cut_off_tasks",
    "draft_problem",
    "joined_where_met",
    "merged_sessions",
    "session_tour",
    "solve_draft",
]

log = logging.getLogger(__name__)

#: A draft's problem holds the nodes within this many grid steps (graph distance) of its walk.
CORRIDOR_STEPS = 3
#: Adjacent sessions whose lengths add up to at most this many limits are tried as one.
MERGE_REACH = 1.5


@dataclass(frozen=True)
class DraftProblem:
    """A draft's survey problem, ready to solve on any worker."""

    problem: SurveyProblem
    start: NDArray[np.int64] | None
    graph_arc: NDArray[np.int64]
    options: SolveOptions


def draft_problem(survey: Survey, draft: Draft, options: SolveOptions) -> DraftProblem:
    """The survey problem of one draft, on the corridor of the graph around its walk.

    The corridor holds the nodes within :data:`CORRIDOR_STEPS` grid steps of the walk (graph
    distance) and the edges between them; the walk lies inside it, so its reduction to edges
    walked at most twice is a feasible start (:attr:`DraftProblem.start`).
    """
    graph = survey.graph
    near = dijkstra(
        graph.adjacency,
        indices=np.unique(draft.nodes),
        min_only=True,
        limit=CORRIDOR_STEPS * graph.spacing,
    )
    inside = np.isfinite(near)
    edges = np.flatnonzero(inside[graph.edges].all(axis=1))
    problem, graph_arc = _problem_on_edges(survey, edges, draft.segments, draft)
    return DraftProblem(
        problem, _walk_arcs(problem, graph, graph_arc, draft.nodes), graph_arc, options
    )


def _problem_on_edges(
    survey: Survey, edges: NDArray[np.int64], segments: NDArray[np.int64], draft: Draft | None
) -> tuple[SurveyProblem, NDArray[np.int64]]:
    """The survey problem of ``segments`` on some edges of the graph, and its arcs' graph arcs.

    With a ``draft``, the tour starts at its start and passes its ties.
    """
    graph = survey.graph
    candidates = CandidateEdges(
        graph.n_nodes, graph.edges[edges], survey.weight[edges], graph.length[edges]
    )
    problem, _ = build_problem(
        candidates,
        survey.observes[edges][:, segments],
        tie_nodes=() if draft is None else tuple((t, 1) for t in draft.ties),
        root=None if draft is None else draft.start,
    )
    local = np.concatenate([edges, edges + len(graph.edges)])  # arc on the edges -> graph arc
    return problem, local[problem.arc_ids]


def cut_off_tasks(
    survey: Survey, segments: NDArray[np.int64], options: SolveOptions
) -> list[tuple[DraftProblem, NDArray[np.int64]]]:
    """Covering tour problems of the graph's parts cut off from the one the main tour walks.

    ``segments`` are those only such parts observe; each goes to the first part (by node
    order) that observes it. Returns each part's task and the segment ids it must observe.
    """
    graph = survey.graph
    label = components(graph.n_nodes, graph.edges[:, 0], graph.edges[:, 1])
    seen = sp.csc_matrix(survey.observes)[:, segments].tocoo()
    owner = np.full(len(segments), graph.n_nodes, dtype=np.int64)
    np.minimum.at(owner, seen.col, label[graph.edges[seen.row, 0]])
    tasks = []
    for part in np.unique(owner):
        mine = segments[owner == part]
        edges = np.flatnonzero(label[graph.edges[:, 0]] == part)
        problem, graph_arc = _problem_on_edges(survey, edges, mine, None)
        tasks.append((DraftProblem(problem, None, graph_arc, options), mine))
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


def solve_draft(task: DraftProblem) -> tuple[MilpResult, NDArray[np.int64]]:
    """Solve one draft exactly (runs on a worker); returns the result and its graph arcs."""
    result, _ = solve(task.problem, task.options, start=task.start)
    return result, task.graph_arc[result.arcs]


def session_tour(
    graph: NavGraph,
    draft: Draft,
    task: DraftProblem,
    solved: tuple[MilpResult, NDArray[np.int64]],
    limit: float,
) -> tuple[Route, MilpResult]:
    """The session's tour and result.

    The solved tour when it fits the limit, else the draft's own walk (status ``feasible``,
    the walk's objective, the solve's bound).
    """
    result, arcs = solved
    route = euler_route(graph, arcs, draft.start)
    if route.length <= limit * (1 + 1e-9) or task.start is None:
        return route, result
    log.info("session tour of %.1f m is over the limit: the draft's walk instead", route.length)
    objective = float(task.problem.weight[task.start].sum())
    walk = replace(result, status="feasible", arcs=task.start, objective=objective)
    return euler_route(graph, task.graph_arc[task.start], draft.start), walk


def joined_where_met(first: Draft, second: Draft) -> Draft | None:
    """One draft for two: the second's closed walk inserted where the first's passes its start.

    ``None`` when the first walk never passes the second's start (the two do not meet).
    """
    where = np.flatnonzero(first.nodes == second.start)
    if len(where) == 0:
        return None
    k = int(where[0])
    walk = np.concatenate([first.nodes[:k], second.nodes, first.nodes[k + 1 :]])
    ties = tuple(dict.fromkeys(first.ties + second.ties))
    return Draft(np.union1d(first.segments, second.segments), walk, first.start, ties)


def merged_sessions(
    survey: Survey,
    drafts: list[Draft],
    tours: list[tuple[Route, MilpResult]],
    rules: SessionRules,
    engine: Engine,
) -> tuple[list[Draft], list[tuple[Route, MilpResult]]]:
    """Improvement across sessions: adjacent sessions that fit in one are solved as one.

    Two passes, over the pairs (1, 2), (3, 4), … then (2, 3), (4, 5), …: every pair whose
    lengths add up to at most :data:`MERGE_REACH` limits and whose walks meet is solved as one
    draft; the merged session replaces the pair when it fits the limit and is shorter than the
    two together. Each pass solves its pairs side by side on the engine.
    """
    graph, limit = survey.graph, rules.limit
    for offset in (0, 1):
        trials = []
        for k in range(offset, len(drafts) - 1, 2):
            together = tours[k][0].length + tours[k + 1][0].length
            merged = joined_where_met(drafts[k], drafts[k + 1])
            if merged is not None and together <= MERGE_REACH * limit:
                trials.append((k, merged, together))
        tasks = [draft_problem(survey, merged, rules.solve) for _, merged, _ in trials]
        solved = engine.map(solve_draft, tasks, what="merging sessions")
        gone = set()
        for (k, merged, together), task, outcome in zip(trials, tasks, solved, strict=True):
            route, result = session_tour(graph, merged, task, outcome, limit)
            if route.length <= limit * (1 + 1e-9) and route.length < together - 1e-6:
                drafts[k], tours[k] = merged, (route, result)
                gone.add(k + 1)
        if gone:
            log.info("%d pairs of sessions merged", len(gone))
        drafts = [draft for i, draft in enumerate(drafts) if i not in gone]
        tours = [tour for i, tour in enumerate(tours) if i not in gone]
    return drafts, tours
