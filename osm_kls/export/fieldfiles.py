"""``route.kml`` (Google Earth) and ``route.gpx`` (GPX 1.1 track for GNSS units), EPSG:4326."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..plan import Plan

__all__ = ["field_points", "write_gpx", "write_kml"]

KML_NS = "http://www.opengis.net/kml/2.2"
GPX_NS = "http://www.topografix.com/GPX/1/1"


def field_points(plan: Plan) -> list[tuple[str, float, float]]:
    """The start and the tie points as ``(name, lon, lat)``."""
    lon, lat = plan.route.lonlat[0]
    points = [("Start", float(lon), float(lat))]
    for k, (node, m_t) in enumerate(plan.tie_nodes, start=1):
        tlon, tlat = plan.graph.lonlat[node]
        points.append((f"Tie point {k} (pass {m_t}x)", float(tlon), float(tlat)))
    return points


def _description(plan: Plan) -> str:
    result = plan.result
    return (
        f"osm_kls survey tour: {plan.route.length:.1f} m, {plan.config.weighting} weighting, "
        f"status {result.status}, gap {result.gap:.4f}"
    )


def write_kml(plan: Plan, path: Path) -> None:
    """Write the tour as a KML LineString with start and tie points as placemarks."""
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
    ET.SubElement(mark, f"{{{KML_NS}}}description").text = _description(plan)
    ET.SubElement(mark, f"{{{KML_NS}}}styleUrl").text = "#route"
    line = ET.SubElement(mark, f"{{{KML_NS}}}LineString")
    ET.SubElement(line, f"{{{KML_NS}}}tessellate").text = "1"
    ET.SubElement(line, f"{{{KML_NS}}}coordinates").text = " ".join(
        f"{lon:.8f},{lat:.8f},0" for lon, lat in plan.route.lonlat
    )
    for name, lon, lat in field_points(plan):
        point_mark = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
        ET.SubElement(point_mark, f"{{{KML_NS}}}name").text = name
        point = ET.SubElement(point_mark, f"{{{KML_NS}}}Point")
        ET.SubElement(point, f"{{{KML_NS}}}coordinates").text = f"{lon:.8f},{lat:.8f},0"
    ET.ElementTree(kml).write(path, encoding="UTF-8", xml_declaration=True)


def write_gpx(plan: Plan, path: Path) -> None:
    """Write the tour as a GPX 1.1 track (points in visit order) with waypoints."""
    ET.register_namespace("", GPX_NS)
    gpx = ET.Element(f"{{{GPX_NS}}}gpx", version="1.1", creator="osm_kls")
    metadata = ET.SubElement(gpx, f"{{{GPX_NS}}}metadata")
    ET.SubElement(metadata, f"{{{GPX_NS}}}name").text = "osm_kls survey plan"
    ET.SubElement(metadata, f"{{{GPX_NS}}}desc").text = _description(plan)
    for name, lon, lat in field_points(plan):
        wpt = ET.SubElement(gpx, f"{{{GPX_NS}}}wpt", lat=f"{lat:.8f}", lon=f"{lon:.8f}")
        ET.SubElement(wpt, f"{{{GPX_NS}}}name").text = name
    trk = ET.SubElement(gpx, f"{{{GPX_NS}}}trk")
    ET.SubElement(trk, f"{{{GPX_NS}}}name").text = "Survey tour"
    ET.SubElement(trk, f"{{{GPX_NS}}}desc").text = _description(plan)
    segment = ET.SubElement(trk, f"{{{GPX_NS}}}trkseg")
    for lon, lat in plan.route.lonlat:
        ET.SubElement(segment, f"{{{GPX_NS}}}trkpt", lat=f"{lat:.8f}", lon=f"{lon:.8f}")
    ET.ElementTree(gpx).write(path, encoding="UTF-8", xml_declaration=True)
