"""Buildings cut at the extract's edge: what is left of them, as blockers that are not targets.

A clipped extract keeps the ways and relations that cross its edge but not the nodes outside
it. GDAL builds a building way from the nodes it finds (a ring that skips the missing ones,
often self-intersecting) and silently leaves out a way whose first or last node is missing and
a relation with a missing member; osmnx fails on them. Either way the plan would walk where the
building stands. So the readers find these buildings themselves and give each the footprint of
its nodes in the file: a way's ring of the nodes left, a relation's convex hull of the nodes of
its member ways. :func:`osm_kls.sources._classify.classify` repairs what is invalid; the scene
keeps them as blockers, never as targets.
"""

from __future__ import annotations

from collections.abc import Sequence

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["CutBuilding", "cut_building_frame"]

#: ``(osm_id, building value, the lon/lat (k, 2) of its nodes in the file, is a relation)``.
CutBuilding = tuple[str, str, NDArray[np.float64], bool]


def cut_building_frame(buildings: Sequence[CutBuilding]) -> gpd.GeoDataFrame:
    """Raw features (``osm_id``, ``building``, ``cut``, geometry) of the cut buildings.

    A way becomes the polygon of its remaining nodes in order, a relation the convex hull of
    its members' remaining nodes; those with fewer than three nodes left get no geometry (the
    classifier drops and counts them).
    """
    geometry = np.array(
        [_footprint(coords, is_relation) for _, _, coords, is_relation in buildings], dtype=object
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


def _footprint(coords: NDArray[np.float64], is_relation: bool) -> shapely.Geometry | None:
    unique = np.unique(coords, axis=0) if len(coords) else coords
    if len(unique) < 3:
        return None
    if is_relation:
        return shapely.convex_hull(shapely.multipoints(unique))
    return shapely.Polygon(coords)
