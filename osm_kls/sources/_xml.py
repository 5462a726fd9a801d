"""``.osm`` / ``.osm.bz2`` XML through ``osmnx.features_from_xml``.

Clipped extracts hold ways whose nodes lie outside the file, and relations whose member ways
are missing; osmnx fails on those (``EmptyPartError``), so a first pass takes them out and
counts them; the buildings among them come back as ``cut`` footprints of the nodes that remain
(:mod:`osm_kls.sources._cut`).
"""

from __future__ import annotations

import bz2
import logging
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import geopandas as gpd
import numpy as np
import pandas as pd
from shapely.geometry import Polygon

from .. import tags
from .._errors import SourceError
from ._classify import classify, classify_osmnx, empty_features
from ._cut import CutBuilding, cut_building_frame, runs_of

__all__ = ["read_osm_xml"]

log = logging.getLogger(__name__)


def read_osm_xml(path: Path, area: Polygon) -> gpd.GeoDataFrame:
    """Read and classify the features of an OSM XML file that intersect ``area``."""
    import osmnx
    from osmnx._errors import InsufficientResponseError

    root = _parse(path)
    n_ways, n_relations, cut_buildings = _drop_incomplete(root)
    if n_ways or n_relations:
        log.warning(
            "%s: %d ways with missing nodes and %d relations with missing members; %d of them "
            "are buildings cut at the extract's edge, kept as blockers that are not targets",
            path.name,
            n_ways,
            n_relations,
            len(cut_buildings),
        )
    with tempfile.TemporaryDirectory() as tmp:
        complete = Path(tmp) / "complete.osm"
        ET.ElementTree(root).write(complete, encoding="utf-8", xml_declaration=True)
        try:
            gdf = osmnx.features_from_xml(complete, polygon=area, tags=tags.osmnx_tags())
            features = classify_osmnx(gdf, path.name)
        except InsufficientResponseError:
            features = empty_features()
    cut = cut_building_frame(cut_buildings)
    cut = classify(cut[cut.geometry.notna() & cut.intersects(area)], path.name)
    n_dropped = features.attrs["n_dropped"] + cut.attrs["n_dropped"]
    features = gpd.GeoDataFrame(pd.concat([features, cut], ignore_index=True), crs=4326)
    features.attrs["n_dropped"] = n_dropped + n_ways + n_relations - len(cut_buildings)
    return features


def _parse(path: Path) -> ET.Element:
    opener = bz2.open if path.suffix.lower() == ".bz2" else open
    try:
        with opener(path, "rb") as handle:
            root = ET.parse(handle).getroot()
    except (ET.ParseError, OSError, EOFError) as exc:
        raise SourceError(f"{path} is not readable as OSM XML: {exc}") from None
    if root.tag != "osm":
        raise SourceError(f"{path} is XML but not OpenStreetMap data (root <{root.tag}>)")
    return root


def _drop_incomplete(root: ET.Element) -> tuple[int, int, list[CutBuilding]]:
    """Remove ways with missing nodes and relations with missing members.

    Returns the counts of both and the buildings among them, with their remaining nodes.
    """
    nodes = {
        el.get("id"): (float(el.get("lon", 0)), float(el.get("lat", 0))) for el in root.iter("node")
    }
    refs = {way.get("id"): [nd.get("ref") for nd in way.iter("nd")] for way in root.iter("way")}
    broken_ways = [
        way for way in root.findall("way") if any(r not in nodes for r in refs[way.get("id")])
    ]

    def remaining(way_ids: list[str | None]) -> list[np.ndarray]:
        """The runs of nodes of these ways that the file holds."""
        runs = []
        for way in way_ids:
            way_refs = refs.get(way, [])
            xy = np.array([nodes.get(r, (np.nan, np.nan)) for r in way_refs]).reshape(-1, 2)
            runs += runs_of(xy, np.array([r in nodes for r in way_refs], dtype=bool))
        return runs

    cut: list[CutBuilding] = [
        (f"way/{way.get('id')}", value, remaining([way.get("id")]), False)
        for way in broken_ways
        if (value := _building(way)) is not None
    ]
    for way in broken_ways:
        root.remove(way)
    ways = {el.get("id") for el in root.iter("way")}
    present = {
        "node": nodes,
        "way": ways,
        "relation": {el.get("id") for el in root.iter("relation")},
    }
    broken_relations = [
        rel
        for rel in root.findall("relation")
        if any(
            m.get("ref") not in present.get(m.get("type", ""), set()) for m in rel.iter("member")
        )
    ]
    for rel in broken_relations:
        if (value := _building(rel)) is not None:
            members = [m.get("ref") for m in rel.iter("member") if m.get("type") == "way"]
            cut.append((f"relation/{rel.get('id')}", value, remaining(members), True))
        root.remove(rel)
    return len(broken_ways), len(broken_relations), cut


def _building(element: ET.Element) -> str | None:
    """The ``building`` tag of a way or relation."""
    return next((t.get("v") for t in element.iter("tag") if t.get("k") == "building"), None)
