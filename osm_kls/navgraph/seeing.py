"""The seeing graph: a finer grid where viewing happens, the coarse grid elsewhere as connectors.

Candidate positions where viewing happens: a grid ``refine`` times finer inside the *seeing
band* (:func:`osm_kls.sight.seeing_band`, the places from which the scanner model can see some
façade end point at all) and the ``l_grid`` grid elsewhere, as connectors. The fine grid has
the same origin and axes (:func:`.grid.grid_points`), so every ``l_grid`` node is a fine node.
A fine edge is kept where it touches the band, a coarse edge where its fine pieces are not all
kept, and the fine edges outside the band that join pieces of the graph the others leave apart
(narrow passages, :func:`_bridges`). Hence (both by construction, and tested): every segment
that the uniform grid of the fine spacing observes, and reaches from the tour's part, the
seeing graph observes and reaches (an edge that sees something touches the band), and every
walk of the uniform ``l_grid`` grid is a walk of the seeing graph, so its optimum is no longer.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..graphs import adjacency, components, predecessor_path
from ..scene import Scene
from .clearance import passable_edges
from .graph import NavGraph, edge_lengths, edge_lines
from .grid import grid_angle, grid_edges, grid_points, node_lookup
from .openings import opened

__all__ = ["seeing_graph"]


def seeing_graph(
    scene: Scene,
    band: shapely.Geometry,
    l_grid: float,
    l_safe: float,
    alignment: str | float = "longest-facade",
    *,
    refine: int = 2,
) -> NavGraph:
    """The seeing navigation graph: ``refine`` times finer than ``l_grid`` near the ``band``.

    ``band`` is the seeing band (:func:`osm_kls.sight.seeing_band`) and ``l_grid`` the spacing
    of the connectors; ``scene``, ``l_safe`` and ``alignment`` as for
    :func:`osm_kls.navgraph.grid.uniform_graph`.
    """
    angle = grid_angle(scene, alignment)
    step = l_grid / refine
    grid_ij, xy = grid_points(scene, angle, step)
    edges = _seeing_edges(scene, (xy, grid_ij), band, refine, l_safe)
    kind = f"seeing ({step:g} m in the band)"
    return opened(scene, (xy, grid_ij, edges), angle, (l_grid, refine, l_safe), kind)


def _seeing_edges(
    scene: Scene,
    fine_grid: tuple[NDArray[np.float64], NDArray[np.int64]],
    band: shapely.Geometry,
    refine: int,
    l_safe: float,
) -> NDArray[np.int64]:
    """Passable edges of a seeing graph on the fine grid points (see the module docstring)."""
    xy, grid_ij = fine_grid
    fine = grid_edges(grid_ij)
    fine = fine[passable_edges(scene, xy, fine, l_safe)]
    lines = edge_lines(xy, fine)
    shapely.prepare(band)
    in_band = shapely.intersects(lines, band)
    coarse_node = np.flatnonzero((grid_ij % refine == 0).all(axis=1))
    coarse = coarse_node[grid_edges(grid_ij[coarse_node] // refine)]
    coarse = coarse[passable_edges(scene, xy, coarse, l_safe)]
    coarse = coarse[~_pieces_kept(coarse, fine[in_band], grid_ij, refine)]
    chosen = np.concatenate([fine[in_band], coarse])
    return np.concatenate([chosen, _bridges(xy, chosen, fine[~in_band])])


def _bridges(
    xy: NDArray[np.float64], chosen: NDArray[np.int64], spare: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Spare edges that join the pieces of the chosen edges as the spare ones allow.

    In every piece of the graph of both, the largest piece of the chosen edges is joined to
    each of the others by the shortest path through both; only the spare edges on those paths
    are returned. So the chosen and returned edges together have the pieces of all edges.
    """
    n = len(xy)
    every = np.concatenate([chosen, spare])
    graph = adjacency(n, every[:, 0], every[:, 1], edge_lengths(xy, every), both_ways=True)
    whole = components(n, every[:, 0], every[:, 1])
    piece = components(n, chosen[:, 0], chosen[:, 1])
    touched = np.unique(chosen)
    sizes = np.bincount(piece[touched], minlength=n)
    # the largest chosen piece within each whole piece is the main one
    order = np.lexsort((-sizes[piece[touched]], whole[touched]))
    first = np.unique(whole[touched][order], return_index=True)[1]
    main = np.isin(piece, piece[touched][order][first])
    sources = np.flatnonzero(main & np.isin(np.arange(n), touched))
    others = np.setdiff1d(np.unique(piece[touched]), piece[sources])
    if not len(others):
        return np.zeros((0, 2), dtype=np.int64)
    distance, before, _ = dijkstra(graph, indices=sources, min_only=True, return_predecessors=True)
    steps: list[tuple[int, int]] = []
    for other in others:  # from the nearest node of each other piece back to a main one
        members = touched[piece[touched] == other]
        steps += pairwise(predecessor_path(before, int(members[np.argmin(distance[members])])))
    if not steps:
        return np.zeros((0, 2), dtype=np.int64)
    path = np.unique(np.sort(np.array(steps, dtype=np.int64), axis=1), axis=0)
    spare_sorted = np.sort(spare, axis=1)
    return spare_sorted[np.isin(spare_sorted @ np.array([n, 1]), path @ np.array([n, 1]))]


def _pieces_kept(
    coarse: NDArray[np.int64], fine: NDArray[np.int64], grid_ij: NDArray[np.int64], refine: int
) -> NDArray[np.bool_]:
    """Coarse edges whose ``refine`` fine pieces are all among the ``fine`` edges."""
    node_at = node_lookup(grid_ij)
    n = len(grid_ij)
    keys = np.sort(fine, axis=1) @ np.array([n, 1])  # a pair (u < v) as one number
    a, b = grid_ij[coarse[:, 0]], grid_ij[coarse[:, 1]]
    stride = (b - a) // refine
    inside = np.ones(len(coarse), dtype=bool)
    for k in range(refine):
        piece = np.sort(
            np.column_stack([node_at(a + k * stride), node_at(a + (k + 1) * stride)]), 1
        )
        inside &= np.isin(piece @ np.array([n, 1]), keys) & (piece[:, 0] >= 0)
    return inside
