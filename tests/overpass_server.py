"""A local HTTP server that answers osmnx's Overpass and Nominatim requests like the real ones.

Overpass ``/api/interpreter`` evaluates the query shape osmnx 2 sends (``(node|way|relation)
[key(=value)](poly:'lat lon ...');(._;>;);`` unions) against a real OSM XML extract and answers
OSM JSON; ``/api/status`` reports free slots. Nominatim ``/nominatim/search`` knows the places
given to it and answers ``[]`` otherwise. It binds 127.0.0.1 only.
"""

from __future__ import annotations

import json
import re
import threading
import xml.etree.ElementTree as ET
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

import shapely
from shapely.geometry import Polygon, mapping

_COMPONENT = re.compile(
    r"\((node|way|relation)\['([^']+)'(?:='([^']*)')?\]\(poly:'([^']+)'\);\(\._;>;\);\);"
)


class OsmStore:
    """Elements of an OSM XML file, complete ways only (as Overpass serves them)."""

    def __init__(self, path: Path) -> None:
        root = ET.parse(path).getroot()
        self.nodes: dict[int, dict[str, Any]] = {}
        for el in root.iter("node"):
            self.nodes[int(el.get("id", 0))] = {
                "type": "node",
                "id": int(el.get("id", 0)),
                "lat": float(el.get("lat", 0)),
                "lon": float(el.get("lon", 0)),
                **self._tags(el),
            }
        self.ways: dict[int, dict[str, Any]] = {}
        for el in root.iter("way"):
            refs = [int(nd.get("ref", 0)) for nd in el.iter("nd")]
            if all(r in self.nodes for r in refs):
                self.ways[int(el.get("id", 0))] = {
                    "type": "way",
                    "id": int(el.get("id", 0)),
                    "nodes": refs,
                    **self._tags(el),
                }
        self.relations: dict[int, dict[str, Any]] = {}
        for el in root.iter("relation"):
            members = [
                {"type": m.get("type"), "ref": int(m.get("ref", 0)), "role": m.get("role", "")}
                for m in el.iter("member")
            ]
            self.relations[int(el.get("id", 0))] = {
                "type": "relation",
                "id": int(el.get("id", 0)),
                "members": members,
                **self._tags(el),
            }

    @staticmethod
    def _tags(el: ET.Element) -> dict[str, Any]:
        tags = {t.get("k", ""): t.get("v", "") for t in el.iter("tag")}
        return {"tags": tags} if tags else {}

    def _inside(self, kind: str, element: dict[str, Any], polygon: Polygon) -> bool:
        if kind == "node":
            return bool(shapely.contains_xy(polygon, element["lon"], element["lat"]))
        if kind == "way":
            return any(self._inside("node", self.nodes[r], polygon) for r in element["nodes"])
        for m in element["members"]:
            table = {"node": self.nodes, "way": self.ways}.get(m["type"], {})
            if m["ref"] in table and self._inside(m["type"], table[m["ref"]], polygon):
                return True
        return False

    def _down(self, kind: str, element: dict[str, Any], out: dict[tuple[str, int], Any]) -> None:
        out[(kind, element["id"])] = element
        if kind == "way":
            for r in element["nodes"]:
                out[("node", r)] = self.nodes[r]
        elif kind == "relation":
            for m in element["members"]:
                table = {"node": self.nodes, "way": self.ways}.get(m["type"], {})
                if m["ref"] in table:
                    self._down(m["type"], table[m["ref"]], out)

    def query(self, text: str) -> dict[str, Any]:
        """Evaluate an osmnx features query."""
        found: dict[tuple[str, int], Any] = {}
        for kind, key, value, poly in _COMPONENT.findall(text):
            numbers = [float(v) for v in poly.split()]
            polygon = Polygon(list(zip(numbers[1::2], numbers[0::2], strict=True)))
            table = {"node": self.nodes, "way": self.ways, "relation": self.relations}[kind]
            for element in table.values():
                tags = element.get("tags", {})
                matches = key in tags and (not value or tags[key] == value)
                if matches and self._inside(kind, element, polygon):
                    self._down(kind, element, found)
        order = {"node": 0, "way": 1, "relation": 2}
        elements = [found[k] for k in sorted(found, key=lambda k: (order[k[0]], k[1]))]
        return {"version": 0.6, "generator": "osm_kls test Overpass", "elements": elements}


class LocalOsmServer:
    """Serve an :class:`OsmStore` and named places on 127.0.0.1 in a background thread."""

    def __init__(self, osm_file: Path, places: dict[str, Polygon]) -> None:
        store = OsmStore(osm_file)
        self.requests: list[str] = []
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                pass

            def _send(self, body: bytes, content_type: str) -> None:
                self.send_response(200)
                self.send_header("Content-Type", content_type)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:
                url = urlparse(self.path)
                owner.requests.append(url.path)
                if url.path.endswith("/status"):
                    text = (
                        "Connected as: 1\nCurrent time: 2026-01-01T00:00:00Z\n"
                        "Announced endpoint: none\nRate limit: 2\n2 slots available now.\n"
                        "Currently running queries (pid, space limit, time limit, start time):\n"
                    )
                    self._send(text.encode(), "text/plain")
                elif url.path.endswith("/search"):
                    q = parse_qs(url.query).get("q", [""])[0]
                    self._send(json.dumps(_nominatim(q, places)).encode(), "application/json")
                else:
                    self.send_error(404)

            def do_POST(self) -> None:
                owner.requests.append(self.path)
                length = int(self.headers.get("Content-Length", 0))
                form = parse_qs(self.rfile.read(length).decode())
                answer = store.query(form.get("data", [""])[0])
                self._send(json.dumps(answer).encode(), "application/json")

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self) -> LocalOsmServer:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.shutdown()
        self.server.server_close()


def _nominatim(query: str, places: dict[str, Polygon]) -> list[dict[str, Any]]:
    polygon = places.get(query)
    if polygon is None:
        return []
    west, south, east, north = polygon.bounds
    return [
        {
            "place_id": 1,
            "osm_type": "way",
            "osm_id": 1,
            "lat": str(polygon.centroid.y),
            "lon": str(polygon.centroid.x),
            "class": "leisure",
            "type": "park",
            "place_rank": 24,
            "importance": 0.5,
            "addresstype": "leisure",
            "name": query,
            "display_name": query,
            "boundingbox": [str(south), str(north), str(west), str(east)],
            "geojson": mapping(polygon),
        }
    ]
