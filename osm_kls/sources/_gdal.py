"""``.osm.pbf`` and ``.osm`` files through GDAL's OSM driver (pyogrio)."""

from __future__ import annotations

import logging
import re
import warnings
from pathlib import Path

import geopandas as gpd
import pandas as pd
import pyogrio
from pyogrio.errors import DataLayerError, DataSourceError
from shapely.geometry import Polygon

from .. import tags
from .._errors import SourceError
from ._classify import classify
from ._cut import cut_building_frame
from ._pbf import cut_buildings_pbf

log = logging.getLogger(__name__)

_LAYERS = ("points", "lines", "multipolygons")


def read_gdal(path: Path, area: Polygon) -> gpd.GeoDataFrame:
    """Read and classify the features of an OSM file that intersect ``area``.

    GDAL builds a way that lost nodes at the extract's edge from the nodes it finds and leaves
    out those whose ring cannot close; the buildings among them are read again from the file
    (:mod:`osm_kls.sources._pbf`, ``.pbf`` only) and marked ``cut``.
    """
    pyogrio.set_gdal_config_options({"OGR_GEOMETRY_ACCEPT_UNCLOSED_RING": "YES"})
    frames = []
    n_gdal_warnings = 0
    for layer in _LAYERS:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                frame = pyogrio.read_dataframe(
                    path, layer=layer, bbox=area.bounds, on_invalid="ignore"
                )
            except (DataSourceError, DataLayerError) as exc:
                raise SourceError(
                    f"{path} is not readable as OpenStreetMap data by GDAL: {exc}"
                ) from None
        n_gdal_warnings += sum(issubclass(w.category, RuntimeWarning) for w in caught)
        frames.append(_with_tag_columns(frame, layer))
    if n_gdal_warnings:
        log.warning("%s: GDAL skipped %d broken rings or polygons", path.name, n_gdal_warnings)
    raw = gpd.GeoDataFrame(pd.concat(frames, ignore_index=True), geometry="geometry", crs=4326)
    if path.suffix.lower() == ".pbf":
        cut = cut_building_frame(cut_buildings_pbf(path))
        raw = raw[~raw.osm_id.isin(cut.osm_id)]
        raw = gpd.GeoDataFrame(pd.concat([raw, cut], ignore_index=True), crs=4326)
    raw = raw[raw.geometry.isna() | raw.intersects(area)]
    return classify(raw, path.name)


def _with_tag_columns(frame: gpd.GeoDataFrame, layer: str) -> gpd.GeoDataFrame:
    """Return ``osm_id`` plus one column per key of :data:`tags.TAG_KEYS`, and geometry."""
    if layer == "multipolygons":
        way = frame["osm_way_id"].dropna().astype("int64").astype(str)
        osm_id = ("relation/" + frame["osm_id"].dropna().astype("int64").astype(str)).combine_first(
            "way/" + way
        )
    else:
        osm_id = ("node/" if layer == "points" else "way/") + frame["osm_id"].astype(str)
    other = frame["other_tags"].fillna("") if "other_tags" in frame else None
    columns = {"osm_id": osm_id}
    for key in tags.TAG_KEYS:
        if key in frame.columns:
            columns[key] = frame[key]
        elif other is not None:
            pattern = r'(?:^|,)"' + re.escape(key) + r'"=>"((?:[^"\\]|\\.)*)"'
            columns[key] = other.str.extract(pattern, expand=False)
    return gpd.GeoDataFrame(columns, geometry=frame.geometry, crs=4326)
