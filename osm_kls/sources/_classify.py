"""Turn raw OSM features with tag columns into role-classified features (see ``tags.py``)."""

from __future__ import annotations

import logging

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely

from .. import tags

log = logging.getLogger(__name__)

FEATURE_COLUMNS = ["osm_id", "role", "kind", "shape", "half_width", "geometry"]


def empty_features() -> gpd.GeoDataFrame:
    """Return an empty normalised feature table."""
    return gpd.GeoDataFrame(
        {c: pd.Series(dtype=object) for c in FEATURE_COLUMNS[:-1]},
        geometry=gpd.GeoSeries([], crs=4326),
        crs=4326,
    )


def classify(raw: gpd.GeoDataFrame, source_name: str) -> gpd.GeoDataFrame:
    """Classify raw features by :data:`osm_kls.tags.RULES`, first matching rule wins.

    Parameters
    ----------
    raw
        EPSG:4326 features with an ``osm_id`` column and a column per tag key (missing keys are
        treated as absent tags).
    source_name
        Named in the warnings about dropped features.

    Returns
    -------
    geopandas.GeoDataFrame
        Columns ``osm_id, role, kind, shape, half_width, geometry``. Geometry is normalised to
        the rule's shape (closed lines become areas for area rules, polygons become their
        outline for line rules); invalid, empty and unusable features are dropped with a
        warning that counts them.
    """
    n = len(raw)
    role = np.full(n, None, dtype=object)
    kind = np.full(n, None, dtype=object)
    shape = np.full(n, None, dtype=object)
    half_width = np.zeros(n)
    for rule in tags.RULES:
        if rule.key not in raw.columns:
            continue
        values = raw[rule.key]
        hit = values.notna().to_numpy() & (role == None)  # noqa: E711
        if rule.values is not None:
            hit &= values.isin(rule.values).to_numpy()
        role[hit] = rule.role
        kind[hit] = values[hit].astype(str).to_numpy() if rule.role == "building" else rule.kind
        shape[hit] = rule.shape
        half_width[hit] = rule.half_width
    keep = role != None  # noqa: E711
    features = gpd.GeoDataFrame(
        {
            "osm_id": raw["osm_id"].astype(str).to_numpy()[keep],
            "role": role[keep],
            "kind": kind[keep],
            "shape": shape[keep],
            "half_width": half_width[keep],
        },
        geometry=gpd.GeoSeries(raw.geometry.to_numpy()[keep], crs=4326),
        crs=4326,
    )
    geometry, dropped = _normalised_geometry(features)
    features = features.set_geometry(gpd.GeoSeries(geometry, crs=4326))
    if dropped.any():
        log.warning(
            "%s: dropped %d unusable features (invalid, empty, cut at the extract edge or "
            "of the wrong shape: %s)",
            source_name,
            int(dropped.sum()),
            ", ".join(sorted(set(features.osm_id[dropped].head(5)))),
        )
    features = features[~dropped].reset_index(drop=True)
    features.attrs["n_dropped"] = int(dropped.sum())
    return features


def classify_osmnx(gdf: gpd.GeoDataFrame, source_name: str) -> gpd.GeoDataFrame:
    """Classify the output of osmnx's ``features_from_*`` (index ``element, id``)."""
    gdf = gdf.reset_index()
    raw = gpd.GeoDataFrame(
        {
            "osm_id": gdf["element"].astype(str) + "/" + gdf["id"].astype(str),
            **{key: gdf[key] for key in tags.TAG_KEYS if key in gdf.columns},
        },
        geometry=gdf.geometry.to_numpy(),
        crs=4326,
    )
    return classify(raw, source_name)


def _normalised_geometry(features: gpd.GeoDataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Bring each geometry to its rule's shape; flag those that cannot be used."""
    geometry = features.geometry.to_numpy().copy()
    shape = features["shape"].to_numpy()
    type_id = shapely.get_type_id(geometry)
    is_area_type = np.isin(type_id, _AREA_TYPE_IDS)

    closed_line = (type_id == _LINESTRING) & np.asarray(shapely.is_closed(geometry), bool)
    to_polygon = (shape == "area") & closed_line
    geometry[to_polygon] = [shapely.Polygon(g.coords) for g in geometry[to_polygon]]
    outline = (shape == "line") & is_area_type
    geometry[outline] = shapely.boundary(geometry[outline])
    to_point = (shape == "point") & is_area_type
    geometry[to_point] = shapely.centroid(geometry[to_point])

    type_id = shapely.get_type_id(geometry)
    usable = np.select(
        [shape == "area", shape == "line", shape == "point"],
        [
            np.isin(type_id, _AREA_TYPE_IDS),
            np.isin(type_id, _LINE_TYPE_IDS),
            type_id == _POINT,
        ],
        default=False,
    )
    usable[usable] = ~shapely.is_empty(geometry[usable]) & shapely.is_valid(geometry[usable])
    return geometry, ~usable


_POINT, _LINESTRING = 0, 1
_LINE_TYPE_IDS = (1, 2, 5)  # LineString, LinearRing, MultiLineString
_AREA_TYPE_IDS = (3, 6)  # Polygon, MultiPolygon
