"""The navigation graph G: an 8-connected grid inside the routable space.

The grid has spacing ``l_grid``, is rotated to the longest façade and every edge stands for
both directions.

An edge exists only when it stays inside the boundary, crosses no building or obstacle and
keeps ``l_safe`` from all of them. Gates and entrances open a gap of
:data:`osm_kls.tags.OPENING_WIDTH_M` in barriers for travel (the clearance is waived inside the
gap).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import cached_property

import geopandas as gpd
import numpy as np
import pyproj
import scipy.sparse as sp
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from . import tags
from .facades import ring_edges
from .scene import Scene

__all__ = ["NavGraph", "build_navgraph", "grid_angle", "passable_edges"]

log = logging.getLogger(__name__)

_NEIGHBOURS = np.array([(1, 0), (0, 1), (1, 1), (1, -1)])
#: ``grid_ij`` of the extra nodes placed at gates and entrances.
OPENING_INDEX = -(10**9)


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
    """

    xy: NDArray[np.float64]
    lonlat: NDArray[np.float64]
    grid_ij: NDArray[np.int64]
    edges: NDArray[np.int64]
    angle_deg: float
    spacing: float
    crs: pyproj.CRS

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
        u, v = self.edges.T
        n = self.n_nodes
        both = np.concatenate([self.length, self.length])
        return sp.csr_matrix((both, (np.r_[u, v], np.r_[v, u])), shape=(n, n))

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
    scene: Scene, l_grid: float, l_safe: float, alignment: str | float = "longest-facade"
) -> NavGraph:
    """Build the navigation graph of a scene.

    Parameters
    ----------
    scene
        The scene (local metric CRS).
    l_grid
        Grid spacing (m).
    l_safe
        Clearance of every edge from buildings and obstacles (m).
    alignment
        ``"longest-facade"``, ``"north"`` or an angle in degrees.
    """
    angle = grid_angle(scene, alignment)
    origin = np.array(scene.boundary.centroid.coords[0])
    grid_ij, xy = _grid_points(scene, origin, angle, l_grid)
    edges = _candidate_edges(grid_ij)
    gates = _opening_points(scene)
    if len(gates):
        edges = np.concatenate([edges, _opening_edges(xy, gates, l_grid)])
        xy = np.concatenate([xy, gates])
        grid_ij = np.concatenate([grid_ij, np.full((len(gates), 2), OPENING_INDEX)])
    edges = edges[passable_edges(scene, xy, edges, l_safe)]
    used, edges = np.unique(edges, return_inverse=True)
    edges = edges.reshape(-1, 2)
    xy, grid_ij = xy[used], grid_ij[used]
    lon, lat = scene.frame.to_lonlat(xy[:, 0], xy[:, 1])
    log.info("navigation graph: %d nodes, %d edges at %.1f°", len(xy), len(edges), angle)
    return NavGraph(
        xy=xy,
        lonlat=np.column_stack([lon, lat]),
        grid_ij=grid_ij,
        edges=edges.astype(np.int64),
        angle_deg=angle,
        spacing=l_grid,
        crs=scene.crs,
    )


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
    cell = grid_ij - grid_ij.min(axis=0)
    lookup = np.full(cell.max(axis=0) + 2, -1, dtype=np.int64)
    lookup[cell[:, 0], cell[:, 1]] = np.arange(len(cell))
    pairs = []
    for offset in _NEIGHBOURS:
        neighbour = cell + offset
        inside = (neighbour >= 0).all(axis=1)
        other = np.full(len(cell), -1)
        other[inside] = lookup[neighbour[inside, 0], neighbour[inside, 1]]
        found = other >= 0
        pairs.append(np.column_stack([np.flatnonzero(found), other[found]]))
    return np.sort(np.concatenate(pairs), axis=1)


def passable_edges(
    scene: Scene, xy: NDArray[np.float64], edges: NDArray[np.int64], l_safe: float
) -> NDArray[np.bool_]:
    """Edges inside the boundary that cross no obstacle and keep ``l_safe`` from all."""
    lines = shapely.linestrings(np.stack([xy[edges[:, 0]], xy[edges[:, 1]]], axis=1))
    shapely.prepare(scene.boundary)
    ok = shapely.covered_by(lines, scene.boundary)
    barriers = scene.obstacles.geometry.to_numpy()
    buildings = np.concatenate(
        [scene.targets.geometry.to_numpy(), scene.buildings.geometry.to_numpy()]
    )
    gate = scene.openings.geometry.to_numpy()
    half = tags.OPENING_WIDTH_M / 2
    if len(gate):
        barriers_gap = shapely.difference(barriers, shapely.union_all(shapely.buffer(gate, half)))
        barriers_clear = shapely.difference(
            barriers, shapely.union_all(shapely.buffer(gate, half + l_safe))
        )
    else:
        barriers_gap = barriers_clear = barriers
    crossing = np.concatenate([buildings, barriers_gap])
    near = np.concatenate([buildings, barriers_clear])
    crossing = crossing[~shapely.is_empty(crossing)]
    near = near[~shapely.is_empty(near)]
    blocked = shapely.STRtree(crossing).query(lines, predicate="intersects")[0]
    ok[blocked] = False
    if l_safe > 0:
        close = shapely.STRtree(near).query(lines, predicate="dwithin", distance=l_safe)[0]
        ok[close] = False
    return ok
