"""``route.kml`` (Google Earth) and ``route.gpx`` (GPX 1.1 track for GNSS units), EPSG:4326."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["field_points", "write_gpx", "write_kml"]

KML_NS = "http://www.opengis.net/kml/2.2"
GPX_NS = "http://www.topografix.com/GPX/1/1"


def field_points(layers: dict[str, gpd.GeoDataFrame]) -> gpd.GeoDataFrame:
    """The start and the tie points (``name``), at their navigation nodes, in the local CRS.

    Parameters
    ----------
    layers
        The plan's layers; the points come from ``waypoints`` (the start and every node the
        tour passes) and ``tie_points`` (the node each tie point was snapped to).
    """
    waypoints = layers["waypoints"]
    at_node = dict(zip(waypoints.node, waypoints.geometry, strict=True))
    ties = layers["tie_points"]
    return gpd.GeoDataFrame(
        {
            "name": ["Start"]
            + [f"Tie point {k} (pass {m_t}x)" for k, m_t in enumerate(ties.m_t, start=1)]
        },
        geometry=[waypoints.geometry[waypoints.role == "start"].iloc[0]]
        + [at_node[node] for node in ties.node],
        crs=waypoints.crs,
    )


def _lonlat(frame: gpd.GeoDataFrame) -> NDArray[np.float64]:
    """Coordinates ``(n, 2)`` of every vertex in EPSG:4326 (longitude first)."""
    return shapely.get_coordinates(frame.to_crs(4326).geometry.to_numpy())


def _description(layers: dict[str, gpd.GeoDataFrame]) -> str:
    route = layers["route"].iloc[0]
    return (
        f"osm_kls survey tour: {route.length_m:.1f} m, {route.weighting} weighting, "
        f"status {route.status}, gap {route.gap:.4f}"
    )


def _named_points(layers: dict[str, gpd.GeoDataFrame]) -> list[tuple[str, float, float]]:
    points = field_points(layers)
    return [
        (name, float(lon), float(lat))
        for name, (lon, lat) in zip(points.name, _lonlat(points), strict=True)
    ]


def write_kml(layers: dict[str, gpd.GeoDataFrame], path: Path) -> None:
    """Write the tour as a KML LineString with start and tie points as placemarks.

    Parameters
    ----------
    layers
        The plan's layers (``route``, ``waypoints``, ``tie_points``), in any CRS.
    path
        The KML file to write (EPSG:4326).
    """
    ET.register_namespace("", KML_NS)
    kml = ET.Element(f"{{{KML_NS}}}kml")
    doc = ET.SubElement(kml, f"{{{KML_NS}}}Document")
    ET.SubElement(doc, f"{{{KML_NS}}}name").text = "osm_kls survey plan"
    style = ET.SubElement(doc, f"{{{KML_NS}}}Style", id="route")
    line_style = ET.SubElement(style, f"{{{KML_NS}}}LineStyle")
    ET.SubElement(line_style, f"{{{KML_NS}}}color").text = "ff0000ff"
    ET.SubElement(line_style, f"{{{KML_NS}}}width").text = "4"
    mark = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
    ET.SubElement(mark, f"{{{KML_NS}}}name").text = "Survey tour"
    ET.SubElement(mark, f"{{{KML_NS}}}description").text = _description(layers)
    ET.SubElement(mark, f"{{{KML_NS}}}styleUrl").text = "#route"
    line = ET.SubElement(mark, f"{{{KML_NS}}}LineString")
    ET.SubElement(line, f"{{{KML_NS}}}tessellate").text = "1"
    ET.SubElement(line, f"{{{KML_NS}}}coordinates").text = " ".join(
        f"{lon:.8f},{lat:.8f},0" for lon, lat in _lonlat(layers["route"])
    )
    for name, lon, lat in _named_points(layers):
        point_mark = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
        ET.SubElement(point_mark, f"{{{KML_NS}}}name").text = name
        point = ET.SubElement(point_mark, f"{{{KML_NS}}}Point")
        ET.SubElement(point, f"{{{KML_NS}}}coordinates").text = f"{lon:.8f},{lat:.8f},0"
    ET.ElementTree(kml).write(path, encoding="UTF-8", xml_declaration=True)


def write_gpx(layers: dict[str, gpd.GeoDataFrame], path: Path) -> None:
    """Write the tour as a GPX 1.1 track (points in visit order) with waypoints.

    Parameters
    ----------
    layers
        The plan's layers (``route``, ``waypoints``, ``tie_points``), in any CRS.
    path
        The GPX file to write (EPSG:4326).
    """
    ET.register_namespace("", GPX_NS)
    gpx = ET.Element(f"{{{GPX_NS}}}gpx", version="1.1", creator="osm_kls")
    metadata = ET.SubElement(gpx, f"{{{GPX_NS}}}metadata")
    ET.SubElement(metadata, f"{{{GPX_NS}}}name").text = "osm_kls survey plan"
    ET.SubElement(metadata, f"{{{GPX_NS}}}desc").text = _description(layers)
    for name, lon, lat in _named_points(layers):
        wpt = ET.SubElement(gpx, f"{{{GPX_NS}}}wpt", lat=f"{lat:.8f}", lon=f"{lon:.8f}")
        ET.SubElement(wpt, f"{{{GPX_NS}}}name").text = name
    trk = ET.SubElement(gpx, f"{{{GPX_NS}}}trk")
    ET.SubElement(trk, f"{{{GPX_NS}}}name").text = "Survey tour"
    ET.SubElement(trk, f"{{{GPX_NS}}}desc").text = _description(layers)
    segment = ET.SubElement(trk, f"{{{GPX_NS}}}trkseg")
    for lon, lat in _lonlat(layers["route"]):
        ET.SubElement(segment, f"{{{GPX_NS}}}trkpt", lat=f"{lat:.8f}", lon=f"{lon:.8f}")
    ET.ElementTree(gpx).write(path, encoding="UTF-8", xml_declaration=True)
