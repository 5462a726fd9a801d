"""Large-neighbourhood search: windows of the tour re-optimised exactly, the rest held fixed.

On fine graphs the MILP over the whole graph barely moves its warm start within minutes,
while the same MILP with all but a few hundred edges fixed solves in a second. A *window* is
the set of nodes within graph distance R (metres) of a centre node; every edge with both ends
in it is free, every other edge is fixed to how often the incumbent walks it (0, 1 or 2). The
edge model (:class:`.EdgeModel`, with the cuts already in it) is solved with those bounds by
:func:`.restricted.restricted_tour`, which adds the cutsets of disconnected solutions as it
goes (they are valid for the whole model, and stay in it); a cheaper tour becomes the
incumbent.

The centres follow the tour (its nodes in circuit order, about R apart). A sweep along the
whole tour that finds nothing cheaper makes the windows :data:`_GROWTH` times wider; the search
ends after a window that frees :data:`LARGEST_WINDOW` of the edges (the whole graph is the
final MILP's), when its time is up, or when the bound proves the incumbent. Every step is a
function of the tour alone (the circuit, the centres, the windows, the solver's seed), so two
runs give the same tour as long as no time limit cuts a window short.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ... import graphs
from ..backend import Progress
from ..edge_model import EdgeModel
from ..euler import euler_circuit
from ..incumbent import Record
from ..problem import ArcArray, NodeArray, NodeId, SurveyProblem
from ..separation import Separator
from .restricted import restricted_tour

__all__ = ["LARGEST_WINDOW", "WINDOW_SECONDS", "Windows", "first_radius", "window_search"]

#: Seconds one window's MILP may take at most.
WINDOW_SECONDS = 5.0
#: The radius of the first windows, in median edge lengths of the graph (campus at 5 m, 120 s:
#: 1398 m with 4, 1414 m with 6; one run each; 4 holds about 50 nodes and 100 edges).
_FIRST_RADIUS_EDGES = 4.0
#: How much wider the windows get after a sweep that found nothing cheaper.
_GROWTH = 1.5
#: The search ends after a window that frees this share of the edges: wider ones cost about
#: what the MILP over the whole graph does, which runs next (on a 400-edge graph the windows
#: past a quarter of it took 1 to 5 s each and found nothing, where that MILP proved it in 5 s).
LARGEST_WINDOW = 0.25


def first_radius(problem: SurveyProblem) -> float:
    """The radius (metres) of the first windows: :data:`_FIRST_RADIUS_EDGES` median edges."""
    return _FIRST_RADIUS_EDGES * float(np.median(problem.length))


@dataclass(frozen=True)
class Windows:
    """How wide the first windows of a search are, and when the search stops.

    Attributes
    ----------
    until
        ``time.perf_counter()`` value at which the search stops; each window gets at most
        :data:`WINDOW_SECONDS` of it.
    radius
        Radius (metres, along the graph's edge lengths) of the first windows; ``None``:
        :func:`first_radius`.
    done
        Checked before every window besides the record: the search stops once it is true.
    """

    until: float
    radius: float | None = None
    done: Callable[[], bool] | None = None


def window_search(
    milp: EdgeModel,
    separator: Separator,
    record: Record,
    windows: Windows,
    *,
    progress: Progress | None = None,
) -> None:
    """Improve the record's tour window by window (see the module docstring).

    Parameters
    ----------
    milp
        The edge model (integer), its variables at their full bounds; they are restored on
        return. Cuts found on the way stay in it.
    separator
        The separation of ``milp``, for the cutsets of disconnected solutions.
    record
        Holds the start (a closed, connected, covering tour); every cheaper tour is offered to
        it. The search stops once the record's bound proves its tour.
    windows
        The first radius and when the search stops (:class:`Windows`).
    progress
        Called with a progress line after every window.
    """
    # the windows are small: CBC's threads cost more than they gain there (0.5 s instead of
    # 1 s per window at 5 m on the campus), and one thread searches the same way every run
    with milp.backend.one_thread(milp.model):
        _sweeps(milp, separator, record, windows, progress or (lambda line: None))


def _sweeps(
    milp: EdgeModel, separator: Separator, record: Record, windows: Windows, progress: Progress
) -> None:
    """The sweeps of :func:`window_search`, wider after each that found nothing cheaper."""
    problem = milp.problem
    adjacency = graphs.adjacency(problem.n_nodes, problem.tail, problem.head, problem.length)
    radius = first_radius(problem) if windows.radius is None else windows.radius
    done = windows.done
    window = 0
    while record.arcs is not None:
        improved = False
        for centre in _centres(problem, record.arcs, radius):
            seconds = min(WINDOW_SECONDS, windows.until - time.perf_counter())
            if seconds <= 0 or record.proven() or (done is not None and done()):
                return
            free = _free_edges(milp.ends, adjacency, centre, radius)
            improved |= record.offer(_window_tour(milp, separator, record.arcs, free, seconds))
            window += 1
            progress(
                f"LNS: window {window}, radius {radius:.0f} m, {int(free.sum())} free "
                f"edges, objective {record.objective:.2f}"
            )
            if free.mean() >= LARGEST_WINDOW:
                return
        if not improved:
            radius *= _GROWTH


def _centres(problem: SurveyProblem, tour: ArcArray, radius: float) -> NodeArray:
    """Nodes of the tour in the order of its circuit, about ``radius`` metres apart along it.

    The first node of every stretch of ``radius`` metres, each node once.
    """
    order = tour[[i for i, _ in euler_circuit(problem.tail[tour], problem.head[tour])]]
    along = np.concatenate([[0.0], np.cumsum(problem.length[order])[:-1]])
    stretch = np.floor(along / radius).astype(np.int64)
    nodes = problem.tail[order[np.flatnonzero(np.diff(stretch, prepend=-1) > 0)]]
    _, first = np.unique(nodes, return_index=True)
    return nodes[np.sort(first)]


def _free_edges(
    ends: NDArray[np.int64], adjacency: sp.csr_matrix, centre: NodeId, radius: float
) -> NDArray[np.bool_]:
    """The edges with both ends within graph distance ``radius`` of ``centre`` (a mask)."""
    inside = np.isfinite(dijkstra(adjacency, indices=int(centre), limit=radius))
    return inside[ends].all(axis=1)


def _window_tour(
    milp: EdgeModel,
    separator: Separator,
    tour: ArcArray,
    free: NDArray[np.bool_],
    seconds: float,
) -> ArcArray:
    """The best tour that walks the edges outside ``free`` as often as ``tour`` does."""
    restore = milp.fix_edges(milp.tour_passes(tour), ~free)
    try:
        better = restricted_tour(milp, separator, seconds, tour)
    finally:
        restore()
    return tour if better is None else better
