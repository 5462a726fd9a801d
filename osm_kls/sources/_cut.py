"""Buildings cut at the extract's edge: what is left of them, as blockers that are not targets.

A clipped extract keeps the ways and relations that cross its edge but not the nodes outside
it. GDAL builds a building way from the nodes it finds (a ring that skips the missing ones,
often self-intersecting) and silently leaves out a way whose first or last node is missing and
a relation with a missing member; osmnx fails on them. Either way the plan would walk where the
building stands. So the readers find these buildings themselves and give each the footprint of
its nodes in the file: a way's ring of the nodes left, a relation's convex hull of the nodes of
its member ways, and in both the walls between consecutive nodes that remain, widened to
:data:`WALL_HALF_WIDTH` on each side (so a building with one or two nodes left still blocks
where it stands). :func:`osm_kls.sources._classify.classify` repairs what is invalid; the scene
keeps them as blockers, never as targets.
"""

from __future__ import annotations

from collections.abc import Sequence

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["WALL_HALF_WIDTH", "CutBuilding", "cut_building_frame", "runs_of"]

#: ``(osm_id, building value, runs, is a relation)``; a run is the lon/lat ``(k, 2)`` of
#: consecutive nodes of one way that remain in the file.
CutBuilding = tuple[str, str, list[NDArray[np.float64]], bool]
#: Half width (m) of the walls kept of a cut building, as for ``barrier=wall``.
WALL_HALF_WIDTH = 0.25
_DEGREES_PER_M = 1.0 / 111_320.0  # of latitude; lon/lat buffers are only this small


def runs_of(xy: NDArray[np.float64], found: NDArray[np.bool_]) -> list[NDArray[np.float64]]:
    """The runs of consecutive ``found`` points of ``xy`` (the nodes of one way in order)."""
    if not found.any():
        return []
    breaks = np.flatnonzero(np.diff(found.astype(np.int8)) != 0) + 1
    pieces = np.split(np.arange(len(found)), breaks)
    return [xy[p] for p in pieces if found[p[0]]]


def cut_building_frame(buildings: Sequence[CutBuilding]) -> gpd.GeoDataFrame:
    """Raw features (``osm_id``, ``building``, ``cut``, geometry) of the cut buildings.

    A way becomes the polygon of its remaining nodes in order, a relation the convex hull of
    its members' remaining nodes, each with its remaining walls (see the module); those with
    no node left get no geometry (the classifier drops and counts them).
    """
    geometry = np.array(
        [_footprint(runs, is_relation) for _, _, runs, is_relation in buildings], dtype=object
    )
    return gpd.GeoDataFrame(
        {
            "osm_id": [b[0] for b in buildings],
            "building": [b[1] for b in buildings],
            "cut": np.ones(len(buildings), dtype=bool),
        },
        geometry=gpd.GeoSeries(geometry, crs=4326),
        crs=4326,
    )


def _footprint(runs: list[NDArray[np.float64]], is_relation: bool) -> shapely.Geometry | None:
    if not runs:
        return None
    coords = np.concatenate(runs)
    # the widened walls, in degrees: a local scale is enough at a quarter metre
    scale = _DEGREES_PER_M / np.cos(np.radians(coords[:, 1].mean()))
    walls = shapely.union_all(
        [
            shapely.buffer(
                shapely.linestrings(run) if len(run) > 1 else shapely.points(run[0]),
                WALL_HALF_WIDTH * scale,
                quad_segs=2,
            )
            for run in runs
        ]
    )
    if len(np.unique(coords, axis=0)) < 3:
        return walls
    if is_relation:
        area = shapely.convex_hull(shapely.multipoints(coords))
    else:
        area = shapely.make_valid(shapely.Polygon(coords))
    return shapely.union_all([area, walls])
