"""The exact split of a covering tour into drafts (route first, cluster second).

The tour is cut only at its *cut points*: after a leg that is the first to see some required
segment (no draft need end elsewhere). A draft from cut ``i`` to cut ``j`` walks the tour from
where it begins to the end of the ``j``-th seeing leg and is closed by shortest paths (from and
back to the depot; without one, back to its own first node). :func:`split_tour` finds the
cheapest sequence of drafts by a shortest path over the cut points (a DAG whose arc ``i → j``
is that draft, allowed when its closed walk fits the limit), as in Beasley (1983) and Ulusoy
(1985) for arc routing. An arc costs its walk plus the setup time in metres at the walking
speed, so fewer, fuller sessions win.

With overlap, a draft begins where the one before it ended (both then pass that node, a tie
for loop closure) when that fits, else at its first seeing leg; the DP keeps that rule, so a
state is a cut point and whether the draft before it was a regular one. A leg too far to walk
within the limit gives each of its segments to its nearest loop (:func:`single_segment_drafts`).
Every required segment is in exactly one draft: the one whose span holds its first sighting.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from .._errors import InfeasiblePlanError
from ..graphs import predecessor_path
from ..navgraph import NavGraph
from ..route import Route
from ..survey import SessionRules
from .types import Draft

__all__ = ["drafts_cost", "first_sightings", "nearest_loops", "single_segment_drafts", "split_tour"]

#: Cut points whose distance rows are computed together (bounded Dijkstra, one batch).
_BATCH = 32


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


def walk_length(graph: NavGraph, walk: NDArray[np.int64]) -> float:
    """Length (m) of a walk given by its nodes."""
    return float(np.hypot(*np.diff(graph.xy[walk], axis=0).T).sum())


def drafts_cost(graph: NavGraph, drafts: list[Draft], setup_m: float) -> float:
    """What the split minimises: the drafts' closed walks plus ``setup_m`` per draft (m)."""
    return sum(walk_length(graph, s.nodes) for s in drafts) + setup_m * len(drafts)


def _check_limit(
    graph: NavGraph,
    observes: sp.csr_matrix,
    required: NDArray[np.int64],
    limit: float,
    depot: int | None,
) -> None:
    """Raise when some segment needs a longer loop than ``limit``, naming the worst ten."""
    need = nearest_loops(graph, observes, required, depot)
    too_long = np.flatnonzero(need > limit * (1 + 1e-9))
    if len(too_long) == 0:
        return
    worst = too_long[np.argsort(-need[too_long])][:10]
    listing = "; ".join(f"segment {required[i]} needs {need[i]:.1f} m" for i in worst)
    more = f" and {len(too_long) - len(worst)} more" if len(too_long) > len(worst) else ""
    raise InfeasiblePlanError(
        f"{len(too_long)} façade segments cannot be covered by a session of at most "
        f"{limit:.1f} m{' from the depot' if depot is not None else ''}: {listing}{more}; "
        "raise the session limit or move the depot",
        segment_ids=required[too_long],
    )


@dataclass
class _Cuts:
    """The tour seen from its cut points, and the distances that close a draft."""

    route: Route
    graph: NavGraph
    seeing: NDArray[np.int64]  # legs that first see a segment, in tour order
    walked: NDArray[np.float64]  # distance along the tour before each leg (and at the end)
    limit: float
    depot: int | None
    home: NDArray[np.float64] | None  # distances from the depot
    rows: dict[int, NDArray[np.float64]]  # node -> distances to every node (no depot)

    @property
    def tails(self) -> NDArray[np.int64]:
        return self.route.nodes[:-1]

    @property
    def heads(self) -> NDArray[np.int64]:
        return self.route.nodes[1:]

    def begins(self, i: int, linked: bool) -> int:
        """The leg where a draft from cut ``i`` begins: after the draft before, or at cut i."""
        return int(self.seeing[i - 1]) + 1 if linked else int(self.seeing[i])

    def prepare(self, cuts: range, overlap: bool) -> None:
        """Distance rows from every node a draft of these cuts may begin at (no depot)."""
        if self.depot is not None:
            return
        starts = [self.begins(i, False) for i in cuts]
        starts += [self.begins(i, True) for i in cuts if overlap and i > 0]
        nodes = np.unique(self.tails[starts])
        self.rows = dict(
            zip(
                nodes.tolist(),
                dijkstra(
                    self.graph.adjacency, indices=nodes, limit=self.limit / 2 * (1 + 1e-9)
                ).reshape(len(nodes), -1),
                strict=True,
            )
        )

    def costs(self, i: int, begin: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The cuts ``j`` a draft from cut ``i`` may end at, and its closed walk's length.

        The draft begins at leg ``begin``; lengths over the limit are inf (vectorised over j).
        """
        entry = int(self.tails[begin])
        back = self.home if self.home is not None else self.rows[entry]
        lead = 0.0 if self.home is None else float(self.home[entry])
        ends = self.seeing[i:]
        reach = np.searchsorted(
            self.walked[ends + 1], self.walked[begin] + self.limit - lead + 1e-6
        )
        ends = ends[: max(int(reach), 0)]
        cost = lead + self.walked[ends + 1] - self.walked[begin] + back[self.heads[ends]]
        return np.arange(i + 1, i + 1 + len(ends)), np.where(cost <= self.limit, cost, np.inf)


def _draft_arcs(
    cuts: _Cuts, i: int, linked: bool
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_]]:
    """Every draft from cut ``i``: its end cut, its cost and whether it begins linked.

    Linked (after the draft before, when ``linked``) wherever that fits, else at cut ``i``.
    """
    ends, cost = cuts.costs(i, cuts.begins(i, False))
    uses_link = np.zeros(len(ends), dtype=bool)
    if linked:
        linked_ends, linked_cost = cuts.costs(i, cuts.begins(i, True))
        fits = np.isfinite(linked_cost)
        if len(linked_ends) > len(ends):
            cost = np.concatenate([cost, np.full(len(linked_ends) - len(ends), np.inf)])
            ends, uses_link = linked_ends, np.zeros(len(linked_ends), dtype=bool)
        k = np.arange(len(linked_ends))
        cost[k[fits]] = linked_cost[fits]
        uses_link[k[fits]] = True
    return ends, cost, uses_link


#: How a draft of the split begins (the third item of an arc of the DP).
_UNLINKED, _LINKED, _FALLBACK = 0, 1, 2
_Arcs = dict[tuple[int, int], tuple[int, int, int]]  # (j, state) -> (i, state at i, kind)


def split_tour(
    route: Route,
    graph: NavGraph,
    observes: sp.csr_matrix,
    required: NDArray[np.int64],
    rules: SessionRules,
) -> list[Draft]:
    """Cut a covering tour into drafts whose closed walks are at most ``rules.limit`` metres.

    The cheapest split over the tour's cut points (module docstring): it minimises the
    drafts' closed walks plus the setup (:attr:`.SessionRules.setup_m`) per draft; the drafts
    start at ``rules.depot`` when there is one, and share a node with ``rules.overlap``.

    Raises
    ------
    InfeasiblePlanError
        When some segment needs a longer loop than ``limit`` (it names the segment and the
        length it needs).
    """
    limit, depot, overlap, setup_m = rules.limit, rules.depot, rules.overlap, rules.setup_m
    _check_limit(graph, observes, required, limit, depot)
    first = first_sightings(route, graph, observes, required)
    seeing = np.unique(first[first >= 0])
    m = len(seeing)
    home = None if depot is None else dijkstra(graph.adjacency, indices=depot)
    walked = np.concatenate([[0.0], np.cumsum(route.leg_length)])
    cuts = _Cuts(route, graph, seeing, walked, limit, depot, home, {})
    # state (cut, whether a regular draft ended there): best cost, and the arc that reached it
    best = np.full((m + 1, 2), np.inf)
    best[0, 0] = 0.0
    came: _Arcs = {}
    fallback: dict[int, list[Draft]] = {}
    reached = 1 if overlap else 0
    for i in range(m):
        if i % _BATCH == 0:
            cuts.prepare(range(i, min(i + _BATCH, m)), overlap)
        for state in (0, 1):
            if not np.isfinite(best[i, state]):
                continue
            ends, cost, uses_link = _draft_arcs(cuts, i, overlap and state == 1)
            fits = np.isfinite(cost)
            if not fits.any():  # the leg is too far to walk: a draft per nearest loop
                if i not in fallback:
                    fallback[i] = single_segment_drafts(
                        graph, observes, required[first == seeing[i]], depot
                    )
                total = best[i, state] + drafts_cost(graph, fallback[i], setup_m)
                if total < best[i + 1, 0]:
                    best[i + 1, 0], came[(i + 1, 0)] = total, (i, state, _FALLBACK)
                continue
            ends, total, kind = ends[fits], best[i, state] + cost[fits] + setup_m, uses_link[fits]
            better = total < best[ends, reached]
            best[ends[better], reached] = total[better]
            for j, linked in zip(ends[better].tolist(), kind[better].tolist(), strict=True):
                came[(j, reached)] = (i, state, _LINKED if linked else _UNLINKED)
    return _drafts_of_path(cuts, observes, required, first, _cheapest_path(came, best), fallback)


def _cheapest_path(came: _Arcs, best: NDArray[np.float64]) -> list[tuple[int, int, int]]:
    """The arcs ``(i, j, kind)`` of the cheapest path from the first cut to the last."""
    j = len(best) - 1
    state = int(np.argmin(best[j]))
    path = []
    while j > 0:
        i, state, kind = came[(j, state)]
        path.append((i, j, kind))
        j = i
    return path[::-1]


def _drafts_of_path(
    cuts: _Cuts,
    observes: sp.csr_matrix,
    required: NDArray[np.int64],
    first: NDArray[np.int64],
    path: list[tuple[int, int, int]],
    fallback: dict[int, list[Draft]],
) -> list[Draft]:
    """The drafts along a path of the split, in tour order, with their ties."""
    drafts: list[Draft] = []
    for i, j, kind in path:
        if kind == _FALLBACK:
            drafts += fallback[i]
            continue
        begin, end = cuts.begins(i, kind == _LINKED), int(cuts.seeing[j - 1])
        segments = required[(first >= cuts.seeing[i]) & (first <= end)]
        ties: tuple[int, ...] = ()
        if kind == _LINKED:  # both pass the node where the draft before ended
            link = int(cuts.tails[begin])
            drafts[-1] = replace(drafts[-1], ties=(*drafts[-1].ties, link))
            ties = (link,) if cuts.depot is not None else ()  # else it is this draft's start
        drafts.append(_closed_draft(cuts, begin, end, segments, ties))
    return drafts


def _closed_draft(
    cuts: _Cuts, begin: int, end: int, segments: NDArray[np.int64], ties: tuple[int, ...]
) -> Draft:
    """The draft walking the tour's legs ``begin..end``, closed by shortest paths."""
    entry, exit_ = int(cuts.tails[begin]), int(cuts.heads[end])
    nodes = cuts.route.nodes[begin : end + 2].tolist()
    start = entry if cuts.depot is None else cuts.depot
    _, pred = dijkstra(cuts.graph.adjacency, indices=start, return_predecessors=True)
    if cuts.depot is not None:
        nodes = predecessor_path(pred, entry)[:-1] + nodes
    nodes = nodes + predecessor_path(pred, exit_)[::-1][1:]
    return Draft(segments, np.array(nodes, dtype=np.int64), start, ties)


def single_segment_drafts(
    graph: NavGraph,
    observes: sp.csr_matrix,
    segments: NDArray[np.int64],
    depot: int | None,
) -> list[Draft]:
    """Drafts for the segments of a leg too far to walk within the limit.

    Each segment goes to its nearest loop (:func:`nearest_loops`); one draft per observing edge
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
    drafts = []
    for e, group in by_edge.items():
        u, v = map(int, graph.edges[e])
        if depot is None:
            drafts.append(Draft(np.array(group), np.array([u, v, u]), u))
            continue
        walk = predecessor_path(pred, u) + predecessor_path(pred, v)[::-1]
        drafts.append(Draft(np.array(group), np.array(walk, dtype=np.int64), depot))
    return drafts
