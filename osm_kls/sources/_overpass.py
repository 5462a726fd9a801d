"""Overpass through ``osmnx.features_from_polygon``, with osmnx's response cache on.

The server is osmnx's ``settings.overpass_url``; tests point it at a local server.
"""

from __future__ import annotations

import logging

import geopandas as gpd
from shapely.geometry import Polygon

from .. import tags
from .._errors import SourceError
from ._classify import classify_osmnx, empty_features

__all__ = ["read_overpass"]

log = logging.getLogger(__name__)


def read_overpass(area: Polygon) -> gpd.GeoDataFrame:
    """Download and classify the features intersecting ``area`` from Overpass."""
    import osmnx
    import requests
    from osmnx._errors import InsufficientResponseError

    osmnx.settings.use_cache = True
    log.info("querying Overpass at %s", osmnx.settings.overpass_url)
    try:
        gdf = osmnx.features_from_polygon(area, tags=tags.osmnx_tags())
    except InsufficientResponseError:
        return empty_features()
    except (requests.RequestException, OSError, ValueError) as exc:
        raise SourceError(
            f"Overpass request to {osmnx.settings.overpass_url} failed ({exc}); "
            "check the network or give a local file with --osm"
        ) from None
    return classify_osmnx(gdf, "Overpass")
