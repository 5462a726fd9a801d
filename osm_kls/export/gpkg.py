"""``plan.gpkg``: every layer, plus QGIS's ``layer_styles`` table so layers open styled.

The file is a GeoPackage 1.3 (:data:`GPKG_VERSION`): GDAL before 3.7 reads 1.4 with a warning
on every open ("may only be partially supported"), and 1.4 adds nothing these layers use.
"""

from __future__ import annotations

import sqlite3
from contextlib import closing
from datetime import UTC, datetime
from pathlib import Path

import geopandas as gpd

from .layers import LAYERS
from .styles import layer_style

__all__ = ["GPKG_VERSION", "append_layer", "write_geopackage"]

GPKG_VERSION = "1.3"

_STYLE_TABLE = """
CREATE TABLE IF NOT EXISTS layer_styles (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    f_table_catalog TEXT, f_table_schema TEXT, f_table_name TEXT, f_geometry_column TEXT,
    styleName TEXT, styleQML TEXT, styleSLD TEXT, useAsDefault BOOLEAN, description TEXT,
    owner TEXT, ui TEXT, update_time DATETIME DEFAULT CURRENT_TIMESTAMP
)
"""


def write_geopackage(layers: dict[str, gpd.GeoDataFrame], path: Path) -> None:
    """Write the layers (each with its CRS) and a default QGIS style for each.

    Parameters
    ----------
    layers
        GeoDataFrames keyed by layer name (:meth:`osm_kls.Plan.to_geodataframes`); a layer
        without features gets its geometry type from :data:`~osm_kls.export.layers.LAYERS`.
    path
        The GeoPackage to create.
    """
    for i, (name, frame) in enumerate(layers.items()):
        frame.to_file(
            path,
            layer=name,
            driver="GPKG",
            engine="pyogrio",
            geometry_type=None if len(frame) else LAYERS[name],
            **({"dataset_options": {"VERSION": GPKG_VERSION}} if i == 0 else {}),
        )
    # GeoPackage DATETIME: ISO 8601 UTC with milliseconds (GDAL warns about other forms)
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"
    with closing(sqlite3.connect(path)) as db, db:
        geometry_column = dict(
            db.execute("SELECT table_name, column_name FROM gpkg_geometry_columns").fetchall()
        )
        db.execute(_STYLE_TABLE)
        db.execute(
            "INSERT OR REPLACE INTO gpkg_contents (table_name, data_type, identifier, last_change)"
            " VALUES ('layer_styles', 'attributes', 'layer_styles', ?)",
            (now,),
        )
        for name, frame in layers.items():
            db.execute(
                "INSERT INTO layer_styles (f_table_catalog, f_table_schema, f_table_name,"
                " f_geometry_column, styleName, styleQML, styleSLD, useAsDefault, description,"
                " owner, ui, update_time) VALUES ('', '', ?, ?, ?, ?, '', 1, ?, '', '', ?)",
                (
                    name,
                    geometry_column[name],
                    name,
                    layer_style(name, frame),
                    f"osm_kls {name}",
                    now,
                ),
            )


def append_layer(path: Path, name: str, frame: gpd.GeoDataFrame, geometry_type: str) -> None:
    """Add (or replace) one layer of an existing ``plan.gpkg``, with its default QGIS style.

    ``geometry_type`` is declared when the layer has no feature (e.g. ``"LineString"``).
    """
    frame.to_file(
        path,
        layer=name,
        driver="GPKG",
        engine="pyogrio",
        geometry_type=None if len(frame) else geometry_type,
        layer_options={"OVERWRITE": "YES"},
    )
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"
    with closing(sqlite3.connect(path)) as db, db:
        (column,) = db.execute(
            "SELECT column_name FROM gpkg_geometry_columns WHERE table_name = ?", (name,)
        ).fetchone()
        db.execute("DELETE FROM layer_styles WHERE f_table_name = ?", (name,))
        db.execute(
            "INSERT INTO layer_styles (f_table_catalog, f_table_schema, f_table_name,"
            " f_geometry_column, styleName, styleQML, styleSLD, useAsDefault, description,"
            " owner, ui, update_time) VALUES ('', '', ?, ?, ?, ?, '', 1, ?, '', '', ?)",
            (name, column, name, layer_style(name, frame), f"osm_kls {name}", now),
        )
