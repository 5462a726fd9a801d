"""Read OpenStreetMap features from any source into one normalised GeoDataFrame.

Whatever the source (an ``.osm.pbf`` or ``.osm`` file through GDAL, ``.osm``/``.osm.bz2`` XML
through osmnx, Overpass through osmnx, or a GeoPackage/GeoJSON scene drawn by hand), the result
has the columns ``osm_id``, ``role``, ``kind``, ``shape``, ``half_width`` and ``geometry`` in
EPSG:4326, with roles and shapes as defined in :mod:`osm_kls.tags`.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Literal

import geopandas as gpd
from shapely.geometry import Polygon

from .._errors import SourceError
from ._classify import FEATURE_COLUMNS, classify
from ._gdal import read_gdal
from ._overpass import read_overpass
from ._scenefile import SCENE_SUFFIXES, read_scene_file
from ._xml import read_osm_xml

__all__ = ["FEATURE_COLUMNS", "Reader", "classify", "read_features"]

log = logging.getLogger(__name__)

Reader = Literal["auto", "gdal", "osmnx"]
_XML_SUFFIXES = (".osm", ".xml", ".bz2")


def read_features(
    area: Polygon, source: str | Path | None = None, *, reader: Reader = "auto"
) -> gpd.GeoDataFrame:
    """Read the classified features intersecting ``area``.

    Parameters
    ----------
    area
        Polygon in EPSG:4326 to fetch (already expanded by the caller to hold what can be seen).
    source
        ``None`` for Overpass, else an ``.osm.pbf``, ``.osm``, ``.osm.bz2``, ``.gpkg`` or
        ``.geojson`` path.
    reader
        For ``.osm`` XML: ``"osmnx"`` (default) or ``"gdal"``. ``.pbf`` always uses GDAL.

    Raises
    ------
    SourceError
        Missing, unreadable or non-OSM files, and Overpass failures.
    """
    if source is None:
        return read_overpass(area)
    path = Path(source)
    if not path.is_file():
        raise SourceError(f"input file not found: {path}; check the path given with --osm")
    suffix = path.suffix.lower()
    if suffix in SCENE_SUFFIXES:
        return read_scene_file(path, area)
    if suffix == ".pbf" or (reader == "gdal" and suffix == ".osm"):
        return read_gdal(path, area)
    if suffix in _XML_SUFFIXES:
        if reader == "gdal":
            raise SourceError(f"GDAL cannot read {path.name}; decompress it or use reader='osmnx'")
        return read_osm_xml(path, area)
    raise SourceError(
        f"unsupported input file {path.name}: expected .osm.pbf, .osm, .osm.bz2, .gpkg or .geojson"
    )
