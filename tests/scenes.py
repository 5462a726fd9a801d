"""Hand-made scenes in local metres (UTM 35N near Helsinki), built through the real pipeline."""

from __future__ import annotations

from collections.abc import Sequence

import geopandas as gpd
import numpy as np
import pyproj
import shapely
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

import osm_kls
from osm_kls.navgraph import NavGraph

CRS = pyproj.CRS.from_epsg(32635)
ORIGIN = np.array([386000.0, 6672700.0])


def at(geometry: BaseGeometry) -> BaseGeometry:
    """Shift a geometry drawn around (0, 0) to the scene origin."""
    return shapely.affinity.translate(geometry, *ORIGIN)


def make_scene(
    buildings: Sequence[Polygon],
    *,
    fences: Sequence[BaseGeometry] = (),
    area: Polygon | None = None,
    d_max: float = 20.0,
) -> osm_kls.Scene:
    """A scene of target buildings and fences given in local metres around (0, 0)."""
    geoms = [at(b) for b in buildings] + [at(f) for f in fences]
    features = gpd.GeoDataFrame(
        {
            "osm_id": [f"way/{i}" for i in range(len(geoms))],
            "role": ["building"] * len(buildings) + ["blocker"] * len(fences),
            "kind": ["yes"] * len(buildings) + ["fence"] * len(fences),
            "shape": ["area"] * len(buildings) + ["line"] * len(fences),
            "half_width": [0.0] * len(buildings) + [0.25] * len(fences),
        },
        geometry=geoms,
        crs=CRS,
    ).to_crs(4326)
    extent = area if area is not None else shapely.union_all(list(buildings)).envelope
    area_lonlat = gpd.GeoSeries([at(extent)], crs=CRS).to_crs(4326).iloc[0]
    return osm_kls.build_scene(features, area_lonlat, crs=CRS, d_max=d_max, source="test")


def graph_through(scene: osm_kls.Scene, points: Sequence[tuple[float, float]]) -> NavGraph:
    """A navigation graph of short edges, one at each local point (sample points ≈ the point)."""
    xy = []
    for x, y in points:
        xy += [(x, y), (x + 1e-3, y)]
    xy_arr = np.array(xy) + ORIGIN
    n = len(points)
    lon, lat = scene.frame.to_lonlat(xy_arr[:, 0], xy_arr[:, 1])
    return NavGraph(
        xy=xy_arr,
        lonlat=np.column_stack([lon, lat]),
        grid_ij=np.zeros((2 * n, 2), dtype=np.int64),
        edges=np.array([(2 * i, 2 * i + 1) for i in range(n)], dtype=np.int64),
        angle_deg=0.0,
        spacing=1.0,
        crs=scene.crs,
    )


SQUARE = box(0, 0, 10, 10)
L_SHAPE = Polygon([(0, 0), (20, 0), (20, 10), (10, 10), (10, 20), (0, 20)])
