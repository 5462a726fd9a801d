"""The layers of a plan (schema: DESIGN.md, "Outputs"): what every writer and ``verify`` read.

:func:`plan_layers` is the one place that turns a :class:`~osm_kls.Plan` into GeoDataFrames;
the GeoPackage, KML, GPX, raster and map writers take its result, not the plan.
:func:`scene_from_layers` and :func:`facades_from_layers` turn the saved layers back into the
objects they came from.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import geopandas as gpd
import numpy as np
import pyproj
import shapely

from ..area import area_km2
from ..facades import Facades
from ..scene import Scene

if TYPE_CHECKING:
    from ..plan import Plan

__all__ = ["LAYERS", "facades_from_layers", "plan_layers", "scene_from_layers"]

#: Layer name -> geometry type (the one declared when a layer has no feature).
LAYERS: dict[str, str] = {
    "route": "LineString",
    "route_legs": "LineString",
    "waypoints": "Point",
    "facades": "LineString",
    "nav_edges": "LineString",
    "buildings": "MultiPolygon",
    "obstacles": "Polygon",
    "boundary": "Polygon",
    "tie_points": "Point",
    "targets": "Polygon",
    "openings": "Point",
}


def plan_layers(plan: Plan) -> dict[str, gpd.GeoDataFrame]:
    """Every layer of ``plan.gpkg`` in the local CRS, keyed by layer name."""
    crs = plan.scene.crs
    route, result = plan.route, plan.result
    edge_of_leg = plan.graph.arc_edge[route.arcs]
    vrf = plan.edge_vrf
    selected = np.zeros(len(plan.graph.edges), dtype=bool)
    selected[edge_of_leg] = True
    layers = {
        "route": gpd.GeoDataFrame(
            {
                "length_m": [route.length],
                "weighting": [plan.config.weighting],
                "objective": [result.objective],
                "bound": [result.bound],
                "gap": [result.gap],
                "status": [result.status],
                "solve_s": [result.seconds],
            },
            geometry=[route.line()],
            crs=crs,
        ),
        "route_legs": gpd.GeoDataFrame(
            {
                "seq": np.arange(1, len(route.arcs) + 1),
                "from_node": route.nodes[:-1],
                "to_node": route.nodes[1:],
                "length_m": route.leg_length,
                "vrf": vrf[edge_of_leg],
            },
            geometry=shapely.linestrings(np.stack([route.xy[:-1], route.xy[1:]], axis=1)),
            crs=crs,
        ),
        "waypoints": _waypoints(plan),
        "facades": plan.facades.to_geodataframe().assign(
            status=plan.segment_status,
            reason=plan.segment_reason,
            times_seen=plan.times_seen,
        ),
        "nav_edges": plan.graph.to_geodataframe().assign(
            vrf=vrf, weight=plan.edge_weight, selected=selected
        ),
        "buildings": plan.scene.buildings.assign(building_id=_block_of_building(plan)),
        "obstacles": plan.scene.obstacles,
        "targets": plan.scene.targets,
        "openings": plan.scene.openings,
        "boundary": gpd.GeoDataFrame(
            {"area_km2": [area_km2(plan.scene.area)]},
            geometry=[plan.scene.boundary],
            crs=crs,
        ),
        "tie_points": _tie_points(plan),
    }
    return layers


def _waypoints(plan: Plan) -> gpd.GeoDataFrame:
    route = plan.route
    tie = {node for node, _ in plan.tie_nodes}
    turns = set(route.turns().tolist())
    positions = [0] + [
        i for i in range(1, len(route.nodes) - 1) if i in turns or int(route.nodes[i]) in tie
    ]
    roles = ["start"] + ["tie" if int(route.nodes[i]) in tie else "turn" for i in positions[1:]]
    return gpd.GeoDataFrame(
        {
            "seq": np.arange(1, len(positions) + 1),
            "node": route.nodes[positions],
            "role": roles,
            "lon": route.lonlat[positions, 0],
            "lat": route.lonlat[positions, 1],
        },
        geometry=shapely.points(route.xy[positions]),
        crs=plan.scene.crs,
    )


def _tie_points(plan: Plan) -> gpd.GeoDataFrame:
    config, graph = plan.config, plan.graph
    x, y = plan.scene.frame.to_local(
        [t[0] for t in config.tie_points], [t[1] for t in config.tie_points]
    )
    passes = [int(np.count_nonzero(plan.route.nodes[:-1] == node)) for node, _ in plan.tie_nodes]
    return gpd.GeoDataFrame(
        {
            "lon": [t[0] for t in config.tie_points],
            "lat": [t[1] for t in config.tie_points],
            "m_t": [t[2] for t in config.tie_points],
            "node": [node for node, _ in plan.tie_nodes],
            "passes": passes,
        },
        geometry=shapely.points(np.column_stack([x, y])) if len(x) else gpd.GeoSeries([]),
        crs=graph.crs,
    )


def _block_of_building(plan: Plan) -> np.ndarray:
    targets = plan.scene.targets
    block = np.full(len(plan.scene.buildings), -1)
    tree = shapely.STRtree(targets.geometry.to_numpy())
    b_idx, t_idx = tree.query(
        plan.scene.buildings.geometry.representative_point().to_numpy(), predicate="within"
    )
    block[b_idx] = targets.building_id.to_numpy()[t_idx]
    return block


def scene_from_layers(layers: dict[str, gpd.GeoDataFrame]) -> Scene:
    """The scene of a saved plan, from its layers (the survey area becomes the boundary).

    Reads ``boundary``, ``targets``, ``buildings``, ``obstacles`` and ``openings``.
    """
    crs = pyproj.CRS(layers["boundary"].crs)
    boundary = layers["boundary"].geometry.iloc[0]
    return Scene(
        area=gpd.GeoSeries([boundary], crs=crs).to_crs(4326).iloc[0],
        crs=crs,
        targets=layers["targets"],
        buildings=layers["buildings"],
        obstacles=layers["obstacles"],
        openings=layers["openings"],
        boundary=boundary,
        source="plan",
    )


def facades_from_layers(layers: dict[str, gpd.GeoDataFrame]) -> Facades:
    """The façade segments of a saved plan, from its ``facades`` layer.

    Free space lies on the right of each segment, so the outward normal is ``(dy, -dx)``
    normalised (as :func:`~osm_kls.facades.segment_facades` made it).
    """
    layer = layers["facades"]
    coords = shapely.get_coordinates(layer.geometry.to_numpy()).reshape(-1, 2, 2)
    start, end = coords[:, 0], coords[:, 1]
    d = end - start
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.hypot(*d.T)[:, None]
    return Facades(
        start=start,
        end=end,
        normal=normal,
        building_id=layer.building_id.to_numpy(np.int64),
        ring=layer.ring.to_numpy(np.int64),
        crs=pyproj.CRS(layer.crs),
    )
