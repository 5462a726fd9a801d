"""The navigation graph G: an 8-connected grid inside the routable space.

The grid has spacing ``l_grid``, is rotated to the longest façade and every edge stands for
both directions. Two kinds:

``uniform``
    The paper's graph: one grid of spacing ``l_grid`` everywhere.
``seeing``
    Candidate positions where viewing happens: a grid ``refine`` times finer inside the
    *seeing band* (:func:`seeing_band`, the places from which the scanner model can see some
    façade end point at all) and the ``l_grid`` grid elsewhere, as connectors. The fine grid
    has the same origin and axes, so every ``l_grid`` node is a fine node. A fine edge is kept
    where it touches the band, a coarse edge where its fine pieces are not all kept, and the
    fine edges outside the band that join pieces of the graph the others leave apart (narrow
    passages, :func:`_bridges`). Hence (both by construction, and tested): every segment that
    the uniform grid of the fine spacing observes, and reaches from the tour's part, the seeing
    graph observes and reaches (an edge that sees something touches the band), and every walk
    of the uniform ``l_grid`` grid is a walk of the seeing graph, so its optimum is no longer.

An edge exists only when it stays inside the boundary, crosses no building or obstacle and
keeps ``l_safe`` from all of them. Gates and entrances open a gap of
:data:`osm_kls.tags.OPENING_WIDTH_M` in barriers for travel (the clearance is waived inside the
gap). A passage (:attr:`osm_kls.scene.Scene.passages`) opens its corridor through a footprint
the same way (:func:`osm_kls.passages.open_corridors`): the graph gets a chain of nodes along
its centre line, joined to the graph within ``l_grid`` on both sides by straight edges that keep
the clearance outside the corridor, so a 3 m gateway is passable with ``l_safe`` = 1 m. Sight
through a passage stays blocked (the building still blocks sight); edges that run inside a
footprint through a corridor are flagged in :attr:`NavGraph.edge_passage`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property, lru_cache
from itertools import pairwise

import geopandas as gpd
import numpy as np
import pyproj
import scipy.sparse as sp
import shapely
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from . import tags
from .config import PlanConfig
from .facades import Facades, ring_edges
from .graphs import adjacency, components, predecessor_path
from .passages import centre_lines, chain_points, open_corridors, through_corridors
from .scene import Scene
from .sight import seeing_band

__all__ = [
    "NavGraph",
    "build_navgraph",
    "grid_angle",
    "navigation_graph",
    "passable_edges",
]

log = logging.getLogger(__name__)

_NEIGHBOURS = np.array([(1, 0), (0, 1), (1, 1), (1, -1)])
#: ``grid_ij`` of the extra nodes placed at gates and entrances.
OPENING_INDEX = -(10**9)
#: ``grid_ij`` of the extra nodes placed along passages.
PASSAGE_INDEX = -(10**9) + 1


@dataclass(frozen=True)
class NavGraph:
    """Grid nodes and undirected edges; every edge stands for both directed arcs.

    Attributes
    ----------
    xy
        Node coordinates ``(n, 2)`` in the local CRS.
    lonlat
        Node coordinates ``(n, 2)`` in EPSG:4326.
    grid_ij
        Grid indices of each node.
    edges
        Undirected edges ``(m, 2)`` as node index pairs ``u < v``.
    angle_deg
        Grid orientation, degrees counter-clockwise from the local x axis (east).
    crs
        The local CRS.
    edge_passage
        Per edge: it runs through a building inside a passage's corridor. ``None``: no edge
        does.
    """

    xy: NDArray[np.float64]
    lonlat: NDArray[np.float64]
    grid_ij: NDArray[np.int64]
    edges: NDArray[np.int64]
    angle_deg: float
    spacing: float
    crs: pyproj.CRS
    edge_passage: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        if self.edge_passage is None:
            object.__setattr__(self, "edge_passage", np.zeros(len(self.edges), dtype=bool))

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.xy)

    @property
    def length(self) -> NDArray[np.float64]:
        """Edge lengths (m)."""
        return np.hypot(*(self.xy[self.edges[:, 1]] - self.xy[self.edges[:, 0]]).T)

    @property
    def arcs(self) -> NDArray[np.int64]:
        """Directed arcs ``(2m, 2)``: every edge forwards, then every edge backwards."""
        return np.concatenate([self.edges, self.edges[:, ::-1]])

    @property
    def arc_edge(self) -> NDArray[np.int64]:
        """Undirected edge of every arc of :attr:`arcs`."""
        return np.tile(np.arange(len(self.edges)), 2)

    @cached_property
    def adjacency(self) -> sp.csr_matrix:
        """Symmetric ``(n_nodes, n_nodes)`` matrix of edge lengths (m), for shortest paths."""
        return adjacency(
            self.n_nodes, self.edges[:, 0], self.edges[:, 1], self.length, both_ways=True
        )

    def lines(self) -> NDArray[np.object_]:
        """Undirected edges as shapely LineStrings."""
        return shapely.linestrings(
            np.stack([self.xy[self.edges[:, 0]], self.xy[self.edges[:, 1]]], 1)
        )

    def nearest_node(self, x: float, y: float) -> int:
        """Index of the node nearest a local point."""
        return int(np.argmin(np.hypot(self.xy[:, 0] - x, self.xy[:, 1] - y)))

    def to_geodataframe(self) -> gpd.GeoDataFrame:
        """Undirected edges as a GeoDataFrame (``edge_id, from_node, to_node, length_m``)."""
        return gpd.GeoDataFrame(
            {
                "edge_id": np.arange(len(self.edges)),
                "from_node": self.edges[:, 0],
                "to_node": self.edges[:, 1],
                "length_m": self.length,
            },
            geometry=self.lines(),
            crs=self.crs,
        )


def grid_angle(scene: Scene, alignment: str | float) -> float:
    """Grid orientation in degrees in [0, 90): of the longest façade wall, 0 for north, or given."""
    if alignment == "north":
        return 0.0
    if alignment != "longest-facade":
        return float(alignment) % 90.0
    walls = ring_edges(scene.targets)
    longest = int(np.argmax(walls.length))
    dx, dy = walls.end[longest] - walls.start[longest]
    return math.degrees(math.atan2(dy, dx)) % 90.0


def build_navgraph(
    scene: Scene,
    l_grid: float,
    l_safe: float,
    alignment: str | float = "longest-facade",
    *,
    band: shapely.Geometry | None = None,
    refine: int = 2,
) -> NavGraph:
    """Build the navigation graph of a scene.

    Parameters
    ----------
    scene
        The scene (local metric CRS).
    l_grid
        Grid spacing (m); of the connectors, in a seeing graph.
    l_safe
        Clearance of every edge from buildings and obstacles (m).
    alignment
        ``"longest-facade"``, ``"north"`` or an angle in degrees.
    band
        The seeing band (:func:`seeing_band`): a seeing graph, ``refine`` times finer near
        the band. ``None``: the uniform grid.
    refine
        How many times finer the grid is near the band.
    """
    angle = grid_angle(scene, alignment)
    origin = np.array(scene.boundary.centroid.coords[0])
    step = l_grid / refine if band is not None else l_grid
    grid_ij, xy = _grid_points(scene, origin, angle, step)
    if band is None:
        edges = _candidate_edges(grid_ij)
        edges = edges[passable_edges(scene, xy, edges, l_safe)]
    else:
        edges = _seeing_edges(scene, grid_ij, xy, band, refine, l_safe)
    gates = _opening_points(scene)
    if len(gates):
        gate_edges = _opening_edges(xy, gates, l_grid)
        xy = np.concatenate([xy, gates])
        grid_ij = np.concatenate([grid_ij, np.full((len(gates), 2), OPENING_INDEX)])
        edges = np.concatenate([edges, gate_edges[passable_edges(scene, xy, gate_edges, l_safe)]])
    refined = refine if band is not None else 1
    xy, grid_ij, edges = _with_passages(scene, xy, grid_ij, edges, (l_grid, refined, l_safe))
    used, edges = np.unique(edges, return_inverse=True)
    edges = edges.reshape(-1, 2)
    xy, grid_ij = xy[used], grid_ij[used]
    lon, lat = scene.frame.to_lonlat(xy[:, 0], xy[:, 1])
    lines = shapely.linestrings(np.stack([xy[edges[:, 0]], xy[edges[:, 1]]], axis=1))
    kind = "uniform" if band is None else f"seeing ({step:g} m in the band)"
    log.info("navigation graph, %s: %d nodes, %d edges at %.1f°", kind, len(xy), len(edges), angle)
    return NavGraph(
        xy=xy,
        lonlat=np.column_stack([lon, lat]),
        grid_ij=grid_ij,
        edges=edges.astype(np.int64),
        angle_deg=angle,
        spacing=l_grid,
        crs=scene.crs,
        edge_passage=through_corridors(
            scene.passages.geometry.to_numpy(), scene.buildings.geometry.to_numpy(), lines
        ),
    )


def _with_passages(
    scene: Scene,
    xy: NDArray[np.float64],
    grid_ij: NDArray[np.int64],
    edges: NDArray[np.int64],
    spacing: tuple[float, int, float],
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Add a chain of nodes along every passage, joined to the nodes of ``edges`` around it.

    ``spacing`` is ``(l_grid, refine, l_safe)``: chain nodes at most ``l_grid / refine`` apart
    (those of the ``l_grid`` grid among them), joins to the nodes within ``l_grid``, every new
    edge passable with clearance ``l_safe``.
    """
    l_grid, refine, l_safe = spacing
    centre = centre_lines(scene.passages, scene.ways)
    chain_xy, chain = chain_points(centre, l_grid, refine)
    if not len(chain_xy):
        return xy, grid_ij, edges
    joins = _opening_edges(xy, chain_xy, l_grid)
    joins = joins[np.isin(joins[:, 0], edges)]
    xy = np.concatenate([xy, chain_xy])
    new = np.concatenate([len(xy) - len(chain_xy) + chain, joins])
    grid_ij = np.concatenate([grid_ij, np.full((len(chain_xy), 2), PASSAGE_INDEX)])
    return xy, grid_ij, np.concatenate([edges, new[passable_edges(scene, xy, new, l_safe)]])


def navigation_graph(scene: Scene, facades: Facades, config: PlanConfig) -> NavGraph:
    """The navigation graph a plan with ``config`` uses (its ``grid`` kind, see the module)."""
    band = None
    if config.grid == "seeing":
        band = seeing_band(facades, config.scanner)
    return build_navgraph(
        scene,
        config.l_grid,
        config.l_safe,
        config.grid_alignment,
        band=band,
        refine=config.grid_refine,
    )


def _seeing_edges(
    scene: Scene,
    grid_ij: NDArray[np.int64],
    xy: NDArray[np.float64],
    band: shapely.Geometry,
    refine: int,
    l_safe: float,
) -> NDArray[np.int64]:
    """Passable edges of a seeing graph on the fine grid points (see the module docstring)."""
    fine = _candidate_edges(grid_ij)
    fine = fine[passable_edges(scene, xy, fine, l_safe)]
    lines = shapely.linestrings(np.stack([xy[fine[:, 0]], xy[fine[:, 1]]], axis=1))
    shapely.prepare(band)
    in_band = shapely.intersects(lines, band)
    coarse_node = np.flatnonzero((grid_ij % refine == 0).all(axis=1))
    coarse = coarse_node[_candidate_edges(grid_ij[coarse_node] // refine)]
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
    length = np.hypot(*(xy[every[:, 1]] - xy[every[:, 0]]).T)
    graph = adjacency(n, every[:, 0], every[:, 1], length, both_ways=True)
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
    for other in others:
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
    node_at = _node_lookup(grid_ij)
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


def _node_lookup(grid_ij: NDArray[np.int64]) -> Callable[[NDArray[np.int64]], NDArray[np.int64]]:
    """The function from grid indices to node index (-1 where there is no node)."""
    low = grid_ij.min(axis=0)
    cell = grid_ij - low
    table = np.full(cell.max(axis=0) + 1, -1, dtype=np.int64)
    table[cell[:, 0], cell[:, 1]] = np.arange(len(cell))

    def node_at(ij: NDArray[np.int64]) -> NDArray[np.int64]:
        at = ij - low
        inside = (at >= 0).all(axis=1) & (at < np.array(table.shape)).all(axis=1)
        found = np.full(len(ij), -1, dtype=np.int64)
        found[inside] = table[at[inside, 0], at[inside, 1]]
        return found

    return node_at


def _grid_points(
    scene: Scene, origin: NDArray[np.float64], angle: float, l_grid: float
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Grid points inside the boundary, with their integer grid indices."""
    theta = math.radians(angle)
    rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    corners = np.array(scene.boundary.exterior.coords) - origin
    local = corners @ rotation  # into grid axes
    lo = np.floor(local.min(axis=0) / l_grid).astype(int)
    hi = np.ceil(local.max(axis=0) / l_grid).astype(int)
    i, j = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    grid_ij = np.column_stack([i.ravel(), j.ravel()])
    xy = origin + (grid_ij * l_grid) @ rotation.T
    inside = shapely.contains_xy(scene.boundary, xy[:, 0], xy[:, 1])
    return grid_ij[inside], xy[inside]


def _opening_points(scene: Scene) -> NDArray[np.float64]:
    """Gates and entrances inside the boundary: extra nodes, so tours can pass them."""
    points = scene.openings.geometry.to_numpy()
    points = points[shapely.contains(scene.boundary, points)]
    return shapely.get_coordinates(points)


def _opening_edges(
    grid_xy: NDArray[np.float64], gates: NDArray[np.float64], l_grid: float
) -> NDArray[np.int64]:
    """Edges from every opening node to the grid nodes within ``l_grid``."""
    near = cKDTree(grid_xy).query_ball_point(gates, r=l_grid)
    pairs = [(j, len(grid_xy) + i) for i, nodes in enumerate(near) for j in sorted(nodes)]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def _candidate_edges(grid_ij: NDArray[np.int64]) -> NDArray[np.int64]:
    """8-connected neighbour pairs ``u < v`` among the grid points."""
    node_at = _node_lookup(grid_ij)
    pairs = []
    for offset in _NEIGHBOURS:
        other = node_at(grid_ij + offset)
        found = other >= 0
        pairs.append(np.column_stack([np.flatnonzero(found), other[found]]))
    return np.sort(np.concatenate(pairs), axis=1)


@lru_cache(maxsize=4)
def _open_footprints(
    scene: Scene, l_safe: float
) -> tuple[NDArray[np.object_], NDArray[np.object_]]:
    """:func:`osm_kls.passages.open_corridors` of the scene's footprints, once per scene."""
    return open_corridors(
        np.concatenate([scene.targets.geometry.to_numpy(), scene.buildings.geometry.to_numpy()]),
        scene.passages.geometry.to_numpy(),
        l_safe,
    )


def passable_edges(
    scene: Scene, xy: NDArray[np.float64], edges: NDArray[np.int64], l_safe: float
) -> NDArray[np.bool_]:
    """Edges inside the boundary that cross no obstacle and keep ``l_safe`` from all.

    Inside a passage's corridor, buildings neither block nor need clearance (see the module).
    """
    lines = shapely.linestrings(np.stack([xy[edges[:, 0]], xy[edges[:, 1]]], axis=1))
    shapely.prepare(scene.boundary)
    ok = shapely.covered_by(lines, scene.boundary)
    barriers = scene.obstacles.geometry.to_numpy()
    buildings_gap, buildings_clear = _open_footprints(scene, l_safe)
    gate = scene.openings.geometry.to_numpy()
    half = tags.OPENING_WIDTH_M / 2
    if len(gate):
        barriers_gap = shapely.difference(barriers, shapely.union_all(shapely.buffer(gate, half)))
        barriers_clear = shapely.difference(
            barriers, shapely.union_all(shapely.buffer(gate, half + l_safe))
        )
    else:
        barriers_gap = barriers_clear = barriers
    crossing = np.concatenate([buildings_gap, barriers_gap])
    near = np.concatenate([buildings_clear, barriers_clear])
    crossing = crossing[~shapely.is_empty(crossing)]
    near = near[~shapely.is_empty(near)]
    blocked = shapely.STRtree(crossing).query(lines, predicate="intersects")[0]
    ok[blocked] = False
    if l_safe > 0:
        close = shapely.STRtree(near).query(lines, predicate="dwithin", distance=l_safe)[0]
        ok[close] = False
    return ok
