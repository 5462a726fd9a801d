"""Turn raw OSM features with tag columns into role-classified features (see ``tags.py``)."""

from __future__ import annotations

import logging

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely

from .. import tags
from ._heights import HEIGHT_COLUMNS, feature_heights

log = logging.getLogger(__name__)

#: The normalised feature table: ``cut`` marks buildings cut at the extract's edge,
#: ``repaired`` the footprints :func:`shapely.make_valid` repaired; the height columns are
#: :data:`osm_kls.sources._heights.HEIGHT_COLUMNS`.
FEATURE_COLUMNS = [
    "osm_id",
    "role",
    "kind",
    "shape",
    "half_width",
    "cut",
    "repaired",
    *HEIGHT_COLUMNS,
    "geometry",
]
_COLUMN_TYPES = {
    "cut": bool,
    "repaired": bool,
    "height": float,
    "min_height": float,
    "crown_m": float,
}


def empty_features() -> gpd.GeoDataFrame:
    """Return an empty normalised feature table."""
    return gpd.GeoDataFrame(
        {c: pd.Series(dtype=_COLUMN_TYPES.get(c, object)) for c in FEATURE_COLUMNS[:-1]},
        geometry=gpd.GeoSeries([], crs=4326),
        crs=4326,
    )


def classify(raw: gpd.GeoDataFrame, source_name: str) -> gpd.GeoDataFrame:
    """Classify raw features by :data:`osm_kls.tags.RULES`, first matching rule wins.

    Parameters
    ----------
    raw
        EPSG:4326 features with an ``osm_id`` column and a column per tag key (missing keys are
        treated as absent tags); an optional boolean ``cut`` column marks buildings whose ring
        lost nodes at the extract's edge.
    source_name
        Named in the warnings about dropped features.

    Returns
    -------
    geopandas.GeoDataFrame
        Columns of :data:`FEATURE_COLUMNS`. Geometry is normalised to the rule's shape (closed
        lines become areas for area rules, polygons become their outline for line rules); an
        invalid area is repaired (its polygonal part, ``repaired``); what is still empty or
        of the wrong shape is dropped with a warning that counts it. Ways and entrances of
        the wrong shape (``highway=*`` nodes, ``entrance=*`` ways) are not features at all.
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
    _assign_way_roles(raw, role, kind, shape, half_width)
    keep = role != None  # noqa: E711
    cut = raw["cut"].fillna(False).to_numpy(bool) if "cut" in raw.columns else np.zeros(n, bool)
    heights = feature_heights(raw[keep], role[keep], kind[keep], source_name)
    features = gpd.GeoDataFrame(
        {
            "osm_id": raw["osm_id"].astype(str).to_numpy()[keep],
            "role": role[keep],
            "kind": kind[keep],
            "shape": shape[keep],
            "half_width": half_width[keep],
            "cut": cut[keep],
            **{c: heights[c].to_numpy() for c in HEIGHT_COLUMNS},
        },
        geometry=gpd.GeoSeries(raw.geometry.to_numpy()[keep], crs=4326),
        crs=4326,
    )
    features = features[_right_shape_for_ways(features)]
    geometry, repaired, dropped = _normalised_geometry(features)
    features = features.set_geometry(gpd.GeoSeries(geometry, crs=4326, index=features.index))
    features["repaired"] = repaired
    if repaired.any():
        log.info("%s: repaired %d invalid footprints or areas", source_name, int(repaired.sum()))
    if dropped.any():
        log.warning(
            "%s: dropped %d unusable features (no area or length left, or of the wrong shape: %s)",
            source_name,
            int(dropped.sum()),
            ", ".join(sorted(set(features.osm_id[dropped].head(5)))),
        )
    features = features[~dropped].reset_index(drop=True)[FEATURE_COLUMNS]
    features.attrs["n_dropped"] = int(dropped.sum())
    return features


def _assign_way_roles(
    raw: gpd.GeoDataFrame,
    role: np.ndarray,
    kind: np.ndarray,
    shape: np.ndarray,
    half_width: np.ndarray,
) -> None:
    """Fill in the ``way``/``passage``/``entrance`` features among those no rule matched."""
    way_role, way_half_width = tags.way_roles(raw)
    hit = (role == None) & (way_role != None)  # noqa: E711
    role[hit] = way_role[hit]
    is_entrance = hit & (way_role == "entrance")
    for key, rows in (("highway", hit & ~is_entrance), ("entrance", is_entrance)):
        if rows.any():
            kind[rows] = raw[key].astype(str).to_numpy()[rows]
    shape[hit] = np.where(is_entrance[hit], "point", "line")
    half_width[hit] = way_half_width[hit]


def _right_shape_for_ways(features: gpd.GeoDataFrame) -> np.ndarray:
    """False for ways that are nodes and entrances that are not nodes (not features at all)."""
    type_id = shapely.get_type_id(features.geometry.to_numpy())
    role = features.role.to_numpy()
    is_way = np.isin(role, ("way", "passage"))
    return ~(is_way & (type_id == _POINT)) & ~((role == "entrance") & (type_id != _POINT))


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


def _normalised_geometry(
    features: gpd.GeoDataFrame,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bring each geometry to its rule's shape; flag those repaired and those unusable."""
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
    repaired = (shape == "area") & np.isin(shapely.get_type_id(geometry), _AREA_TYPE_IDS)
    repaired &= ~np.asarray(shapely.is_valid(geometry), bool)
    geometry[repaired] = _polygonal_part(shapely.make_valid(geometry[repaired]))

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
    usable[usable & (shape == "area")] = shapely.area(geometry[usable & (shape == "area")]) > 0
    return geometry, repaired & usable, ~usable


def _polygonal_part(geometry: np.ndarray) -> np.ndarray:
    """The polygons of each geometry as one (Multi)Polygon; empty where it has none."""
    parts, index = shapely.get_parts(geometry, return_index=True)
    nested = shapely.get_type_id(parts) == 7  # a GeometryCollection from make_valid
    if nested.any():
        inner, inner_index = shapely.get_parts(parts[nested], return_index=True)
        parts = np.concatenate([parts[~nested], inner])
        index = np.concatenate([index[~nested], index[nested][inner_index]])
    polygonal = np.isin(shapely.get_type_id(parts), (3, 6))
    result = np.full(len(geometry), shapely.MultiPolygon(), dtype=object)
    for i in np.unique(index[polygonal]):
        result[i] = shapely.union_all(parts[polygonal & (index == i)])
    return result


_POINT, _LINESTRING = 0, 1
_LINE_TYPE_IDS = (1, 2, 5)  # LineString, LinearRing, MultiLineString
_AREA_TYPE_IDS = (3, 6)  # Polygon, MultiPolygon
