"""Scenes drawn by hand, for sites that are not (well) mapped in OSM.

A GeoPackage with layers ``targets``, ``blockers``, ``no_go`` and optionally ``passages``, or a
GeoJSON file whose features carry a ``role`` property with one of those names.

Lines and points among blockers and no-go features are buffered by :data:`DRAWN_HALF_WIDTH`.
A passage is drawn as the centre line of a way through a building, with an optional ``width``
attribute (m, else :data:`osm_kls.tags.PASSAGE_WIDTH_M`).
"""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import pyogrio
import shapely
from pyogrio.errors import DataLayerError, DataSourceError
from shapely.geometry import Polygon

from .. import tags
from .._errors import SourceError
from ._classify import FEATURE_COLUMNS
from ._heights import HEIGHT_COLUMNS, feature_heights

__all__ = ["DRAWN_HALF_WIDTH", "SCENE_SUFFIXES", "read_scene_file"]

SCENE_SUFFIXES = (".gpkg", ".geojson", ".json")
DRAWN_HALF_WIDTH = 0.25
_ROLES = {"targets": "building", "blockers": "blocker", "no_go": "no_go", "passages": "passage"}


def read_scene_file(path: Path, area: Polygon | None) -> gpd.GeoDataFrame:
    """Read a drawn scene; ``area`` (EPSG:4326) clips it, ``None`` keeps everything."""
    layers = _read_layers(path)
    if "targets" not in layers:
        raise SourceError(
            f"{path} holds no 'targets' layer (or role=targets features); "
            "draw the buildings to survey in a layer named 'targets'"
        )
    frames = []
    for name, role in _ROLES.items():
        if name not in layers:
            continue
        frame = layers[name].to_crs(4326)
        geom_type = shapely.get_type_id(frame.geometry.to_numpy())
        is_area = np.isin(geom_type, (3, 6))
        shape = np.where(is_area, "area", np.where(geom_type == 0, "point", "line"))
        half_width = np.where(is_area, 0.0, DRAWN_HALF_WIDTH)
        if role == "passage":
            _check_lines(path, frame, geom_type)
            width = frame["width"] if "width" in frame else pd.Series(None, index=frame.index)
            half_width = tags.parse_width(width) / 2
        kinds = (
            frame["kind"].astype(str).to_numpy() if "kind" in frame else np.full(len(frame), role)
        )
        heights = feature_heights(frame, np.full(len(frame), role, object), kinds, path.name)
        frames.append(
            gpd.GeoDataFrame(
                {
                    "osm_id": [f"{name}/{i}" for i in range(len(frame))],
                    "role": role,
                    "kind": kinds,
                    "shape": shape,
                    "half_width": half_width,
                    "cut": False,
                    "repaired": False,
                    **{c: heights[c].to_numpy() for c in HEIGHT_COLUMNS},
                },
                geometry=frame.geometry.to_numpy(),
                crs=4326,
            )
        )
    features = gpd.GeoDataFrame(pd.concat(frames, ignore_index=True), crs=4326)[FEATURE_COLUMNS]
    bad = features.geometry.isna() | features.geometry.is_empty | ~features.geometry.is_valid
    features = features[~bad]
    if area is not None:
        features = features[features.intersects(area)]
    features = features.reset_index(drop=True)
    features.attrs["n_dropped"] = int(bad.sum())
    return features


def _check_lines(path: Path, frame: gpd.GeoDataFrame, geom_type: np.ndarray) -> None:
    """Refuse passages that are not drawn as lines."""
    if not np.isin(geom_type, (1, 5)).all():
        raise SourceError(
            f"{path}: passages must be lines (the centre line of the way through the "
            "building, with an optional width in m)"
        )


def _read_layers(path: Path) -> dict[str, gpd.GeoDataFrame]:
    try:
        if path.suffix.lower() == ".gpkg":
            names = [str(row[0]) for row in pyogrio.list_layers(path)]
            return {n: gpd.read_file(path, layer=n) for n in names if n in _ROLES}
        frame = gpd.read_file(path)
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise SourceError(f"{path} is not a readable vector file: {exc}") from None
    if "role" not in frame.columns:
        raise SourceError(
            f"{path}: GeoJSON scenes need a 'role' property (targets, blockers, no_go or passages)"
        )
    return {str(role): group for role, group in frame.groupby("role")}
