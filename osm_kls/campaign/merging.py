"""Sessions worth starting: a session shorter than its setup is worth joins a neighbour.

A session costs its setup in the field. It is *short* when its tour is shorter than
:func:`short_threshold_m`: the distance walked in the setup time, or half the session limit when
that is less (two sessions under half the limit always fit in one). A short session is joined
to the nearest session it can reach on foot (on the navigation graph; a walk that meets it
needs no path, else the shortest path there and back is walked) when the joined walk fits the
limit, and the joined draft is solved again exactly; rounds repeat while some join is made.
A short session stays only when no session it can reach on foot fits with it within the limit,
or when no other session can be reached at all (its own part of the graph): it is then the
only way to reach its façades, and its reason is kept (:attr:`.Session.short_reason`).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..engine import Engine
from ..graphs import components, predecessor_path
from ..navgraph import NavGraph
from ..optimize import MilpResult
from ..route import Route
from ..survey import SessionRules, Survey
from .drafts import draft_problem, joined_where_met, session_tour, solve_draft
from .types import Draft

__all__ = ["ALONE", "NO_FIT", "joined", "merged_short_sessions", "short_threshold_m"]

log = logging.getLogger(__name__)

#: Why a short session stays.
ALONE = "no other session can be reached on foot from it (a part of the graph of its own)"
NO_FIT = "no session it can reach on foot fits with it within the session limit"
_ROUNDS = 4


def short_threshold_m(setup_m: float, limit: float) -> float:
    """Tour length (m) below which a session is not worth its setup (module docstring)."""
    return min(setup_m, limit / 2)


def joined(graph: NavGraph, first: Draft, second: Draft) -> Draft:
    """One draft for two: the second's closed walk inserted into the first's.

    Where the first walk passes the second's start, or else, rotated to the node nearest the
    first walk, by the shortest path there and back.
    """
    merged = joined_where_met(first, second)
    if merged is not None:
        return merged
    distance, pred, source = dijkstra(
        graph.adjacency,
        indices=np.unique(second.nodes),
        min_only=True,
        return_predecessors=True,
    )
    k = int(np.argmin(distance[first.nodes]))
    a = int(first.nodes[k])
    b = int(source[a])
    path = predecessor_path(pred, a)  # b ... a
    q = int(np.flatnonzero(second.nodes == b)[0])
    rotated = np.concatenate([second.nodes[q:], second.nodes[1 : q + 1]])
    walk = np.concatenate(
        [first.nodes[:k], path[::-1], rotated[1:], path[1:], first.nodes[k + 1 :]]
    ).astype(np.int64)
    ties = tuple(dict.fromkeys(first.ties + second.ties))
    segments = np.union1d(first.segments, second.segments)
    return Draft(segments, walk, first.start, ties)


def _partner(
    k: int,
    lengths: NDArray[np.float64],
    reach: NDArray[np.float64],
    limit: float,
    free: set[int],
) -> int | None:
    """The nearest free session that fits with session ``k`` within the limit, if any."""
    fits = [
        p
        for p in free
        if p != k and np.isfinite(reach[p]) and lengths[k] + lengths[p] + 2 * reach[p] <= limit
    ]
    return min(fits, key=lambda p: (reach[p], lengths[p], p)) if fits else None


def merged_short_sessions(
    survey: Survey,
    drafts: list[Draft],
    tours: list[tuple[Route, MilpResult]],
    rules: SessionRules,
    engine: Engine,
) -> tuple[list[Draft], list[tuple[Route, MilpResult]], list[str]]:
    """Join short sessions to a neighbour they can reach on foot (module docstring).

    A joined draft walks the two solved tours (and the path between them), so it fits the
    limit when their lengths and the path there and back do, and its solve is never longer.
    Returns the drafts, their tours and, per session, why it stays short (``""`` if not).
    """
    graph, limit = survey.graph, rules.limit
    threshold = short_threshold_m(rules.setup_m, limit)
    part = components(graph.n_nodes, graph.edges[:, 0], graph.edges[:, 1])
    for _ in range(_ROUNDS):
        trials, reasons = _joins(graph, drafts, tours, part, limit=limit, threshold=threshold)
        if not trials:
            break
        tasks = [draft_problem(survey, merged, rules.solve) for *_, merged in trials]
        solved = engine.map(solve_draft, tasks, what="joining short sessions")
        gone = set()
        for (first, second, merged), task, outcome in zip(trials, tasks, solved, strict=True):
            route, result = session_tour(graph, merged, task, outcome, limit)
            if route.length <= limit * (1 + 1e-9):
                drafts[first], tours[first] = merged, (route, result)
                gone.add(second)
            else:
                reasons[first if tours[first][0].length < threshold else second] = NO_FIT
        log.info("%d short sessions joined to a neighbour", len(gone))
        if not gone:
            break
        drafts = [draft for i, draft in enumerate(drafts) if i not in gone]
        tours = [tour for i, tour in enumerate(tours) if i not in gone]
    else:
        trials, reasons = _joins(graph, drafts, tours, part, limit=limit, threshold=threshold)
        for first, second, _ in trials:
            reasons[first if tours[first][0].length < threshold else second] = NO_FIT
    _warn_kept(reasons, [route.length for route, _ in tours])
    return drafts, tours, reasons


def _warn_kept(reasons: list[str], lengths: list[float]) -> None:
    """One warning line for the short sessions kept, by reason."""
    kept = [k for k, reason in enumerate(reasons) if reason]
    if not kept:
        return
    counts = {r: sum(reasons[k] == r for k in kept) for r in (ALONE, NO_FIT)}
    log.warning(
        "%d short sessions kept (%.0f m in all): %d because %s; %d because %s",
        len(kept),
        sum(lengths[k] for k in kept),
        counts[ALONE],
        ALONE,
        counts[NO_FIT],
        NO_FIT,
    )


def _joins(
    graph: NavGraph,
    drafts: list[Draft],
    tours: list[tuple[Route, MilpResult]],
    part: NDArray[np.int64],
    *,
    limit: float,
    threshold: float,
) -> tuple[list[tuple[int, int, Draft]], list[str]]:
    """The joins to try this round (shortest sessions first) and why the others stay short."""
    lengths = np.array([route.length for route, _ in tours])
    walks = [
        replace(draft, nodes=route.nodes) for draft, (route, _) in zip(drafts, tours, strict=True)
    ]
    free = set(range(len(drafts)))
    trials = []
    reasons = [""] * len(drafts)
    for k in (int(k) for k in np.argsort(lengths, kind="stable") if lengths[k] < threshold):
        if k not in free:
            continue
        reach = _reach(graph, walks, k, part)
        partner = _partner(k, lengths, reach, limit, free)
        if partner is None:
            reasons[k] = NO_FIT if np.isfinite(np.delete(reach, k)).any() else ALONE
            continue
        first, second = sorted((k, partner))
        free -= {first, second}
        trials.append((first, second, joined(graph, walks[first], walks[second])))
    return trials, reasons


def _reach(
    graph: NavGraph, drafts: list[Draft], k: int, part: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Graph distance from draft ``k``'s walk to every draft's walk (inf: another part)."""
    mine = np.unique(drafts[k].nodes)
    distance = dijkstra(graph.adjacency, indices=mine, min_only=True)
    reach = np.array([float(distance[s.nodes].min()) for s in drafts])
    reach[[part[s.start] != part[drafts[k].start] for s in drafts]] = np.inf
    return reach
