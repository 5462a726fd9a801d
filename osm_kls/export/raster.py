"""``vrf.tif``: the VRF heat map of the candidate edges (the paper's Figure 4) as a GeoTIFF.

Beside it, ``vrf.qml``: the colour ramp QGIS applies when it opens the raster.
"""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import numpy as np
import rasterio
from rasterio.features import rasterize
from rasterio.transform import from_origin

from .styles import raster_style

__all__ = ["NODATA", "write_vrf_raster"]

NODATA = -9999.0


def write_vrf_raster(layers: dict[str, gpd.GeoDataFrame], path: Path, *, cell: float = 1.0) -> None:
    """Write a float32 raster in the local CRS: per cell, the highest VRF of the edges through it.

    Parameters
    ----------
    layers
        The plan's layers: ``nav_edges`` (with ``vrf``) is drawn over the extent of
        ``boundary``.
    path
        The GeoTIFF to write; its QGIS style goes to the same name with suffix ``.qml``.
    cell
        Cell size (m).

    Notes
    -----
    Cells no edge passes through hold :data:`NODATA`.
    """
    west, south, east, north = layers["boundary"].total_bounds
    width = int(np.ceil((east - west) / cell))
    height = int(np.ceil((north - south) / cell))
    transform = from_origin(west, north, cell, cell)
    edges = layers["nav_edges"]
    vrf = edges.vrf.to_numpy(np.float64)
    order = np.argsort(vrf, kind="stable")  # later shapes overwrite earlier: the maximum wins
    lines = edges.geometry.to_numpy()
    image = rasterize(
        ((lines[i], float(vrf[i])) for i in order),
        out_shape=(height, width),
        transform=transform,
        fill=NODATA,
        all_touched=True,
        dtype="float32",
    )
    profile = {
        "driver": "GTiff",
        "width": width,
        "height": height,
        "count": 1,
        "dtype": "float32",
        "crs": edges.crs.to_wkt(),
        "transform": transform,
        "nodata": NODATA,
        "compress": "deflate",
    }
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(image, 1)
        dst.set_band_description(1, "VRF (façade segments observed per metre)")
    path.with_suffix(".qml").write_text(
        raster_style(float(vrf.max()) if len(vrf) else 0.0), encoding="utf-8"
    )
