"""``.osm`` / ``.osm.bz2`` XML through ``osmnx.features_from_xml``.

Clipped extracts hold ways whose nodes lie outside the file, and relations whose member ways
are missing; osmnx fails on those (``EmptyPartError``), so a first pass drops them and counts
them.
"""

from __future__ import annotations

import bz2
import logging
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import geopandas as gpd
from shapely.geometry import Polygon

from .. import tags
from .._errors import SourceError
from ._classify import classify_osmnx, empty_features

__all__ = ["read_osm_xml"]

log = logging.getLogger(__name__)


def read_osm_xml(path: Path, area: Polygon) -> gpd.GeoDataFrame:
    """Read and classify the features of an OSM XML file that intersect ``area``."""
    import osmnx
    from osmnx._errors import InsufficientResponseError

    root = _parse(path)
    n_ways, n_relations = _drop_incomplete(root)
    if n_ways or n_relations:
        log.warning(
            "%s: dropped %d ways with missing nodes and %d relations with missing members",
            path.name,
            n_ways,
            n_relations,
        )
    with tempfile.TemporaryDirectory() as tmp:
        complete = Path(tmp) / "complete.osm"
        ET.ElementTree(root).write(complete, encoding="utf-8", xml_declaration=True)
        try:
            gdf = osmnx.features_from_xml(complete, polygon=area, tags=tags.osmnx_tags())
        except InsufficientResponseError:
            return empty_features()
    features = classify_osmnx(gdf, path.name)
    features.attrs["n_dropped"] += n_ways + n_relations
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


def _drop_incomplete(root: ET.Element) -> tuple[int, int]:
    """Remove ways with missing nodes and relations with missing members; return the counts."""
    nodes = {el.get("id") for el in root.iter("node")}
    broken_ways = [
        way
        for way in root.findall("way")
        if any(nd.get("ref") not in nodes for nd in way.iter("nd"))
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
        root.remove(rel)
    return len(broken_ways), len(broken_relations)
