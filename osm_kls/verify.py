"""Re-check a route independently of the solver: which façades it really observes.

The route is the ``route`` layer of a plan, or any route edited by hand and saved as GeoPackage,
GPX or KML. Every leg (pair of consecutive vertices) is sampled and tested against the plan's
façades, buildings and obstacles with the same visibility rules, and against the clearance.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyogrio
import pyproj
import shapely
from numpy.typing import NDArray
from pyogrio.errors import DataLayerError, DataSourceError

from ._errors import SourceError
from .config import PlanConfig
from .export.layers import facades_from_layers, scene_from_layers
from .navgraph import NavGraph, passable_edges
from .visibility import compute_visibility

__all__ = ["Verification", "verify_route"]


@dataclass(frozen=True)
class Verification:
    """Outcome of :func:`verify_route`.

    Attributes
    ----------
    required
        Segments the plan marks as observable (status ``covered``).
    covered
        Segments the route observes.
    blocked_legs
        Legs that cross a building or obstacle, leave the boundary or come closer than
        ``l_safe`` to an obstacle.
    closed
        Whether the route ends where it starts.
    """

    required: NDArray[np.int64]
    covered: NDArray[np.int64]
    blocked_legs: NDArray[np.int64]
    closed: bool

    @property
    def missed(self) -> NDArray[np.int64]:
        """Required segments the route does not observe."""
        return np.setdiff1d(self.required, self.covered)

    @property
    def ok(self) -> bool:
        """Every required segment observed, no leg blocked, the tour closed."""
        return len(self.missed) == 0 and len(self.blocked_legs) == 0 and self.closed


def verify_route(
    plan_gpkg: str | Path, route: str | Path | None = None, *, config: PlanConfig | None = None
) -> Verification:
    """Check which façade segments of a plan a route observes, and whether it is passable.

    Parameters
    ----------
    plan_gpkg
        ``plan.gpkg`` written by :meth:`osm_kls.Plan.save`.
    route
        A route file (GeoPackage, GPX track or KML line); default: the plan's ``route`` layer.
    config
        Scanner parameters; default: those in the ``summary.json`` beside the GeoPackage.
    """
    plan_gpkg = Path(plan_gpkg)
    layers = _read_layers(plan_gpkg)
    crs = pyproj.CRS(layers["facades"].crs)
    config = config or _saved_config(plan_gpkg)
    scene = scene_from_layers(layers)
    facades = facades_from_layers(layers)
    legs = _route_legs(route, layers["route"], crs)
    xy = legs.reshape(-1, 2)
    edges = np.arange(len(xy)).reshape(-1, 2)
    lon, lat = scene.frame.to_lonlat(xy[:, 0], xy[:, 1])
    graph = NavGraph(
        xy=xy,
        lonlat=np.column_stack([lon, lat]),
        grid_ij=np.zeros((len(xy), 2), dtype=np.int64),
        edges=edges,
        angle_deg=0.0,
        spacing=config.l_grid,
        crs=crs,
    )
    vis = compute_visibility(scene, facades, graph, **config.scanner)
    seen = np.asarray(vis.observes.sum(axis=0)).ravel() > 0
    ok_legs = passable_edges(scene, xy, edges, config.l_safe)
    status = layers["facades"]["status"].to_numpy()
    return Verification(
        required=np.flatnonzero(status == "covered"),
        covered=np.flatnonzero(seen),
        blocked_legs=np.flatnonzero(~ok_legs),
        closed=bool(np.allclose(legs[0, 0], legs[-1, 1], atol=0.01)),
    )


def _read_layers(path: Path) -> dict[str, gpd.GeoDataFrame]:
    names = ("facades", "targets", "buildings", "obstacles", "openings", "boundary", "route")
    try:
        return {name: gpd.read_file(path, layer=name) for name in names}
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise SourceError(
            f"{path} is not a plan GeoPackage written by osm-kls plan: {exc}"
        ) from None


def _saved_config(plan_gpkg: Path) -> PlanConfig:
    summary = plan_gpkg.with_name("summary.json")
    if not summary.is_file():
        return PlanConfig()
    saved = json.loads(summary.read_text(encoding="utf-8")).get("config", {})
    keys = ("l_grid", "l_eval", "l_safe", "d_min", "d_max", "min_incidence")
    return PlanConfig(**{k: saved[k] for k in keys if k in saved})


def _route_legs(
    route: str | Path | None, plan_route: gpd.GeoDataFrame, crs: pyproj.CRS
) -> NDArray[np.float64]:
    """Legs ``(n, 2, 2)`` (from, to) of the route in the local CRS."""
    frame = plan_route if route is None else _read_route_file(Path(route))
    lines = shapely.get_parts(frame.to_crs(crs).geometry.to_numpy())
    lines = lines[shapely.get_type_id(lines) == 1]
    if len(lines) == 0:
        raise SourceError(f"{route} holds no route line")
    legs = []
    for line in lines:
        xy = shapely.get_coordinates(line)
        legs.append(np.stack([xy[:-1], xy[1:]], axis=1))
    return np.concatenate(legs)


def _read_route_file(path: Path) -> gpd.GeoDataFrame:
    if not path.is_file():
        raise SourceError(f"route file not found: {path}")
    try:
        names = [str(row[0]) for row in pyogrio.list_layers(path)]
        if path.suffix.lower() == ".gpx":
            return gpd.read_file(path, layer="tracks")
        return gpd.read_file(path, layer="route" if "route" in names else names[0])
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise SourceError(f"cannot read route file {path}: {exc}") from None
