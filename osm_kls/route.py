"""The tour: an Euler circuit of the chosen arcs, as ordered legs and waypoints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import LineString

from .navgraph import NavGraph
from .optimize.euler import euler_circuit

__all__ = ["Route", "euler_route", "turns"]

#: A change of heading above this (degrees) makes a waypoint a turn.
TURN_ANGLE = 1.0


@dataclass(frozen=True)
class Route:
    """A closed walk over the navigation graph.

    Attributes
    ----------
    nodes
        Visited nodes in order; the first equals the last (the start).
    arcs
        Arc index (into ``NavGraph.arcs``) of every leg, in order.
    xy
        Local coordinates of :attr:`nodes`.
    lonlat
        EPSG:4326 coordinates of :attr:`nodes`.
    """

    nodes: NDArray[np.int64]
    arcs: NDArray[np.int64]
    xy: NDArray[np.float64]
    lonlat: NDArray[np.float64]

    @property
    def start(self) -> int:
        """The start (and end) node."""
        return int(self.nodes[0])

    @property
    def leg_length(self) -> NDArray[np.float64]:
        """Length of each leg (m)."""
        return np.hypot(*np.diff(self.xy, axis=0).T)

    @property
    def length(self) -> float:
        """Total length (m)."""
        return float(self.leg_length.sum())

    def line(self) -> LineString:
        """The tour as one closed LineString in the local CRS."""
        return LineString(self.xy)

    def turns(self) -> NDArray[np.int64]:
        """Positions in :attr:`nodes` where the heading changes."""
        return turns(self.xy)


def turns(xy: NDArray[np.float64]) -> NDArray[np.int64]:
    """Positions of the vertices of a polyline ``(n, 2)`` where its heading changes."""
    if len(xy) < 3:
        return np.zeros(0, np.int64)
    heading = np.degrees(np.arctan2(*np.diff(xy, axis=0)[:, ::-1].T))
    change = np.abs((np.diff(heading) + 180) % 360 - 180)
    return np.flatnonzero(change > TURN_ANGLE) + 1


def euler_route(graph: NavGraph, arcs: NDArray[np.int64], start: int | None = None) -> Route:
    """Order the chosen arcs into an Euler circuit from ``start``.

    Parameters
    ----------
    graph
        The navigation graph.
    arcs
        Indices into ``graph.arcs`` of the chosen arcs (balanced and connected).
    start
        Start node; default: the chosen node nearest the south-west corner of the graph.
    """
    pairs = graph.arcs[arcs]
    if start is None or start not in set(pairs.ravel().tolist()):
        start = _south_west_node(graph, np.unique(pairs))
    legs = np.array([i for i, _ in euler_circuit(pairs[:, 0], pairs[:, 1], start)], np.int64)
    nodes = np.concatenate([[start], pairs[legs, 1]]).astype(np.int64)
    leg_arcs = np.asarray(arcs, dtype=np.int64)[legs]
    return Route(nodes=nodes, arcs=leg_arcs, xy=graph.xy[nodes], lonlat=graph.lonlat[nodes])


def _south_west_node(graph: NavGraph, nodes: NDArray[np.int64]) -> int:
    lo = graph.xy.min(axis=0)
    distance = np.hypot(*(graph.xy[nodes] - lo).T)
    return int(nodes[int(np.argmin(distance))])
