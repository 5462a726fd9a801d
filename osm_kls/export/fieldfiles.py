"""``route.kml`` (Google Earth) and ``route.gpx`` (GPX 1.1 tracks for GNSS units), EPSG:4326.

Both hold one tour per session: a KML Folder, a GPX track with timestamps.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from datetime import UTC, datetime, timedelta
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray

from .styles import session_colour

__all__ = ["EPOCH", "field_points", "session_times", "write_gpx", "write_kml"]

KML_NS = "http://www.opengis.net/kml/2.2"
GPX_NS = "http://www.topografix.com/GPX/1/1"

#: Time of the first track point of each platform's first session in ``route.gpx``.
EPOCH = datetime(2000, 1, 1, tzinfo=UTC)


def _sessions(layers: dict[str, gpd.GeoDataFrame]) -> gpd.GeoDataFrame:
    """The ``route`` rows (one per session) in session order."""
    return layers["route"].sort_values("session", kind="stable")


def _session_name(row: pd.Series) -> str:
    return f"Session {row.session} (platform {row.platform})"


def field_points(layers: dict[str, gpd.GeoDataFrame]) -> gpd.GeoDataFrame:
    """The session starts and the tie points, at their navigation nodes, in the local CRS.

    Parameters
    ----------
    layers
        The plan's layers; the points come from ``waypoints`` (the start of each session and
        every node it passes) and ``tie_points`` (the node each tie point was snapped to).

    Returns
    -------
    geopandas.GeoDataFrame
        ``name``, ``kind`` (``start`` or ``tie``), ``session`` (of a start; 0 for a tie
        point) and ``node``: one start per distinct start node (``Start`` for a single tour, else
        ``Start of session 2`` or, at a depot, ``Start of sessions 1, 2, 3``), then the tie
        points.
    """
    waypoints = layers["waypoints"]
    at_node = dict(zip(waypoints.node, waypoints.geometry, strict=False))
    starts = waypoints[waypoints.role == "start"]
    single = len(starts) == 1
    rows = []
    for node, group in starts.groupby("node", sort=False):
        ids = group.session.tolist()
        label = "s " + ", ".join(map(str, ids)) if len(ids) > 1 else f" {ids[0]}"
        rows.append(("Start" if single else f"Start of session{label}", "start", ids[0], node))
    rows += [
        (f"Tie point {k} (pass {m_t}x)", "tie", 0, node)
        for k, (m_t, node) in enumerate(
            zip(layers["tie_points"].m_t, layers["tie_points"].node, strict=True), start=1
        )
    ]
    return gpd.GeoDataFrame(
        {
            "name": [r[0] for r in rows],
            "kind": [r[1] for r in rows],
            "session": [r[2] for r in rows],
            "node": [r[3] for r in rows],
        },
        geometry=[at_node[r[3]] for r in rows],
        crs=waypoints.crs,
    )


def _lonlat(frame: gpd.GeoDataFrame) -> NDArray[np.float64]:
    """Coordinates ``(n, 2)`` of every vertex in EPSG:4326 (longitude first)."""
    return shapely.get_coordinates(frame.to_crs(4326).geometry.to_numpy())


def session_times(layers: dict[str, gpd.GeoDataFrame]) -> dict[int, NDArray[np.float64]]:
    """Seconds after :data:`EPOCH` at every vertex of every session's tour.

    Each platform walks its sessions in session order, one right after the other, from
    :data:`EPOCH`, at the plan's walking speed (the ``minutes`` of each ``route`` row over its
    length), so the times do not depend on when the plan was made.

    Returns
    -------
    dict
        Session id -> seconds, one per vertex of its ``route`` line.
    """
    clock: dict[int, float] = {}
    times = {}
    for row in _sessions(layers).itertuples():
        xy = shapely.get_coordinates(row.geometry)
        walked = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        seconds = row.minutes * 60.0
        share = walked / walked[-1] if walked[-1] > 0 else np.zeros(len(walked))
        begin = clock.get(row.platform, 0.0)
        times[int(row.session)] = begin + seconds * share
        clock[row.platform] = begin + seconds
    return times


def _timestamp(seconds: float) -> str:
    """ISO 8601 UTC with milliseconds, as GPX's ``xsd:dateTime``."""
    stamp = EPOCH + timedelta(milliseconds=round(seconds * 1000))
    return stamp.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def _description(layers: dict[str, gpd.GeoDataFrame]) -> str:
    route = _sessions(layers)
    first = route.iloc[0]
    if len(route) == 1:
        return (
            f"osm_kls survey tour: {first.walked_m:.1f} m walked ({first.length_m:.1f} m on "
            f"the grid), {first.weighting} weighting, "
            f"status {first.status}, gap {first.gap:.4f}"
        )
    return (
        f"osm_kls survey campaign: {len(route)} sessions on {route.platform.nunique()} "
        f"platforms, {route.walked_m.sum():.1f} m walked in all, {first.weighting} weighting"
    )


def _session_description(row: pd.Series) -> str:
    return (
        f"{row.walked_m:.1f} m walked, {row.minutes:.1f} min, status {row.status}, "
        f"gap {row.gap:.4f}"
    )


def _named_points(points: gpd.GeoDataFrame) -> list[tuple[str, float, float]]:
    return [
        (name, float(lon), float(lat))
        for name, (lon, lat) in zip(points.name, _lonlat(points), strict=True)
    ]


def _kml_colour(session: int) -> str:
    """KML colour ``aabbggrr`` of a session (:func:`~.styles.session_colour`)."""
    r, g, b = session_colour(session)
    return f"ff{b:02x}{g:02x}{r:02x}"


def write_kml(layers: dict[str, gpd.GeoDataFrame], path: Path) -> None:
    """Write one KML Folder per session: its line, its start and the tie points it passes first.

    Parameters
    ----------
    layers
        The plan's layers (``route``, ``waypoints``, ``tie_points``), in any CRS.
    path
        The KML 2.2 file to write (EPSG:4326). Each session's Folder holds its tour as a
        LineString in its session colour, the placemark of its start and those of the tie
        points it is the first session to pass (a tie point no session passes: session 1).
    """
    ET.register_namespace("", KML_NS)
    kml = ET.Element(f"{{{KML_NS}}}kml")
    doc = ET.SubElement(kml, f"{{{KML_NS}}}Document")
    ET.SubElement(doc, f"{{{KML_NS}}}name").text = "osm_kls survey plan"
    ET.SubElement(doc, f"{{{KML_NS}}}description").text = _description(layers)
    sessions = _sessions(layers)
    for session in sessions.session:
        style = ET.SubElement(doc, f"{{{KML_NS}}}Style", id=f"session{session}")
        line_style = ET.SubElement(style, f"{{{KML_NS}}}LineStyle")
        ET.SubElement(line_style, f"{{{KML_NS}}}color").text = _kml_colour(int(session))
        ET.SubElement(line_style, f"{{{KML_NS}}}width").text = "4"
    points = field_points(layers)
    first = layers["waypoints"].groupby("node").session.min()  # the first session at a node
    points["folder"] = [
        session if kind == "start" else int(first.get(node, 1))
        for kind, session, node in zip(points.kind, points.session, points.node, strict=True)
    ]
    for (_, row), lonlat in zip(
        sessions.iterrows(),
        (_lonlat(sessions.iloc[[k]]) for k in range(len(sessions))),
        strict=True,
    ):
        folder = ET.SubElement(doc, f"{{{KML_NS}}}Folder")
        ET.SubElement(folder, f"{{{KML_NS}}}name").text = _session_name(row)
        ET.SubElement(folder, f"{{{KML_NS}}}description").text = _session_description(row)
        mark = ET.SubElement(folder, f"{{{KML_NS}}}Placemark")
        ET.SubElement(mark, f"{{{KML_NS}}}name").text = (
            "Survey tour" if len(sessions) == 1 else f"Session {row.session} tour"
        )
        ET.SubElement(mark, f"{{{KML_NS}}}description").text = (
            _description(layers) if len(sessions) == 1 else _session_description(row)
        )
        ET.SubElement(mark, f"{{{KML_NS}}}styleUrl").text = f"#session{row.session}"
        line = ET.SubElement(mark, f"{{{KML_NS}}}LineString")
        ET.SubElement(line, f"{{{KML_NS}}}tessellate").text = "1"
        ET.SubElement(line, f"{{{KML_NS}}}coordinates").text = " ".join(
            f"{lon:.8f},{lat:.8f},0" for lon, lat in lonlat
        )
        for name, lon, lat in _named_points(points[points.folder == row.session]):
            point_mark = ET.SubElement(folder, f"{{{KML_NS}}}Placemark")
            ET.SubElement(point_mark, f"{{{KML_NS}}}name").text = name
            point = ET.SubElement(point_mark, f"{{{KML_NS}}}Point")
            ET.SubElement(point, f"{{{KML_NS}}}coordinates").text = f"{lon:.8f},{lat:.8f},0"
    ET.ElementTree(kml).write(path, encoding="UTF-8", xml_declaration=True)


def write_gpx(layers: dict[str, gpd.GeoDataFrame], path: Path) -> None:
    """Write one GPX 1.1 track per session (points in visit order, timed) with waypoints.

    Parameters
    ----------
    layers
        The plan's layers (``route``, ``waypoints``, ``tie_points``), in any CRS.
    path
        The GPX file to write (EPSG:4326). Track ``Session k (platform p)`` holds session k;
        every track point has a ``<time>`` (:func:`session_times`); the session starts and the
        tie points are waypoints.
    """
    ET.register_namespace("", GPX_NS)
    gpx = ET.Element(f"{{{GPX_NS}}}gpx", version="1.1", creator="osm_kls")
    metadata = ET.SubElement(gpx, f"{{{GPX_NS}}}metadata")
    ET.SubElement(metadata, f"{{{GPX_NS}}}name").text = "osm_kls survey plan"
    ET.SubElement(metadata, f"{{{GPX_NS}}}desc").text = _description(layers)
    for name, lon, lat in _named_points(field_points(layers)):
        wpt = ET.SubElement(gpx, f"{{{GPX_NS}}}wpt", lat=f"{lat:.8f}", lon=f"{lon:.8f}")
        ET.SubElement(wpt, f"{{{GPX_NS}}}name").text = name
    sessions = _sessions(layers)
    times = session_times(layers)
    for k, (_, row) in enumerate(sessions.iterrows()):
        trk = ET.SubElement(gpx, f"{{{GPX_NS}}}trk")
        ET.SubElement(trk, f"{{{GPX_NS}}}name").text = _session_name(row)
        ET.SubElement(trk, f"{{{GPX_NS}}}desc").text = _session_description(row)
        ET.SubElement(trk, f"{{{GPX_NS}}}number").text = str(row.session)
        segment = ET.SubElement(trk, f"{{{GPX_NS}}}trkseg")
        lonlat = _lonlat(sessions.iloc[[k]])
        for (lon, lat), seconds in zip(lonlat, times[int(row.session)], strict=True):
            point = ET.SubElement(segment, f"{{{GPX_NS}}}trkpt", lat=f"{lat:.8f}", lon=f"{lon:.8f}")
            ET.SubElement(point, f"{{{GPX_NS}}}time").text = _timestamp(float(seconds))
    ET.ElementTree(gpx).write(path, encoding="UTF-8", xml_declaration=True)
