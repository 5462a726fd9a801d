"""Every output, opened again with GDAL, rasterio and XML tools, agrees with the plan."""

from __future__ import annotations

import json
import re
import sqlite3
import xml.etree.ElementTree as ET
from contextlib import closing
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import rasterio
import shapely
from lxml import etree

import osm_kls
from osm_kls import export
from osm_kls.cli import main
from osm_kls.export.layers import LAYERS

HERE = Path(__file__).resolve().parent


def test_geopackage_has_every_layer_in_the_local_crs(saved):
    _, out = saved
    layers = dict(pyogrio.list_layers(out / "plan.gpkg"))
    assert set(LAYERS) <= set(layers)
    expected_types = {
        "route": "LineString",
        "route_legs": "LineString",
        "waypoints": "Point",
        "facades": "LineString",
        "nav_edges": "LineString",
        "tie_points": "Point",
    }
    for name, geom_type in expected_types.items():
        assert layers[name] == geom_type, name
    for name in LAYERS:
        info = pyogrio.read_info(out / "plan.gpkg", layer=name)
        assert info["crs"] == "EPSG:32635", name


def test_empty_layers_keep_their_geometry_type(saved_untied):
    _, out = saved_untied
    layers = dict(pyogrio.list_layers(out / "plan.gpkg"))
    for name in ("tie_points", "openings"):
        assert pyogrio.read_info(out / "plan.gpkg", layer=name)["features"] == 0
        assert layers[name] == LAYERS[name] == "Point"


def test_layer_fields_and_counts_match_the_summary(saved):
    _, out = saved
    summary = json.loads((out / "summary.json").read_text())
    read = {name: gpd.read_file(out / "plan.gpkg", layer=name) for name in LAYERS}
    fields = {
        "route": {"length_m", "weighting", "objective", "bound", "gap", "status", "solve_s"},
        "route_legs": {"seq", "from_node", "to_node", "length_m", "vrf"},
        "waypoints": {"seq", "node", "role"},
        "facades": {"segment_id", "building_id", "length_m", "status", "reason", "times_seen"},
        "nav_edges": {"length_m", "vrf", "weight", "selected"},
        "obstacles": {"role"},
        "tie_points": {"lon", "lat", "m_t", "node", "passes"},
    }
    for name, names in fields.items():
        assert names <= set(read[name].columns), name
    assert len(read["route"]) == 1
    assert read["route"].length_m.iloc[0] == pytest.approx(summary["length_m"], abs=1e-3)
    assert len(read["route_legs"]) == summary["n_legs"]
    assert read["route_legs"].length_m.sum() == pytest.approx(summary["length_m"], abs=1e-3)
    assert len(read["facades"]) == summary["n_segments"]
    assert (read["facades"].status == "covered").sum() == summary["n_covered"]
    assert read["nav_edges"].selected.sum() == summary["n_selected_edges"]
    assert list(read["waypoints"].role[:1]) == ["start"]
    assert "tie" in set(read["waypoints"].role)
    assert read["tie_points"].passes.iloc[0] >= 2


def test_geopackage_is_version_1_3_with_millisecond_timestamps(saved_untied):
    _, out = saved_untied  # GDAL < 3.7 warns on every open of a 1.4 file, or of other times
    with closing(sqlite3.connect(out / "plan.gpkg")) as db:
        assert db.execute("PRAGMA application_id").fetchone() == (0x47504B47,)  # "GPKG"
        assert db.execute("PRAGMA user_version").fetchone() == (10300,)
        stamps = db.execute(
            "SELECT last_change FROM gpkg_contents UNION SELECT update_time FROM layer_styles"
        ).fetchall()
    for (stamp,) in stamps:
        assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", stamp), stamp


def test_every_layer_has_a_parseable_qgis_style(saved):
    _, out = saved
    with closing(sqlite3.connect(out / "plan.gpkg")) as db:
        rows = db.execute(
            "SELECT f_table_name, f_geometry_column, styleQML, useAsDefault FROM layer_styles"
        ).fetchall()
        contents = db.execute(
            "SELECT data_type FROM gpkg_contents WHERE table_name='layer_styles'"
        ).fetchone()
        geometry_columns = db.execute(
            "SELECT table_name, column_name FROM gpkg_geometry_columns"
        ).fetchall()
    assert contents == ("attributes",)
    assert {r[0] for r in rows} == set(LAYERS)
    # QGIS finds a layer's styles by table and geometry column
    assert {(r[0], r[1]) for r in rows} == set(geometry_columns)
    renderers = {}
    for name, _, qml, default in rows:
        root = ET.fromstring(qml.split(">", 1)[1])  # after the DOCTYPE
        assert root.tag == "qgis"
        renderers[name] = root.find("renderer-v2")
        assert renderers[name] is not None
        assert default == 1
    assert renderers["nav_edges"].get("type") == "graduatedSymbol"
    assert renderers["nav_edges"].get("attr") == "vrf"
    assert renderers["route"].find(".//layer[@class='MarkerLine']") is not None  # arrows
    assert renderers["facades"].get("attr") == "status"
    assert {c.get("value") for c in renderers["waypoints"].iter("category")} == {
        "start",
        "tie",
        "turn",
    }


def test_kml_parses_and_round_trips_to_the_route(saved):
    plan, out = saved
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.parse(out / "route.kml").getroot()
    text = root.find(".//k:LineString/k:coordinates", ns).text
    lonlat = np.array([[float(v) for v in c.split(",")[:2]] for c in text.split()])
    x, y = plan.scene.frame.to_local(lonlat[:, 0], lonlat[:, 1])
    assert np.hypot(x - plan.route.xy[:, 0], y - plan.route.xy[:, 1]).max() < 0.1
    names = [p.text for p in root.findall(".//k:Placemark/k:name", ns)]
    assert "Start" in names and any(n.startswith("Tie point") for n in names)
    gdal = gpd.read_file(out / "route.kml")
    assert gdal.crs.to_epsg() == 4326
    assert (gdal.geometry.geom_type == "LineString").sum() == 1


def test_gpx_validates_against_gpx_1_1_and_gdal_reads_the_track(saved):
    plan, out = saved
    schema = etree.XMLSchema(etree.parse(str(HERE / "gpx11.xsd")))
    document = etree.parse(str(out / "route.gpx"))
    assert schema.validate(document), schema.error_log
    track = gpd.read_file(out / "route.gpx", layer="tracks")
    assert track.crs.to_epsg() == 4326
    points = gpd.read_file(out / "route.gpx", layer="track_points")
    assert len(points) == len(plan.route.nodes)
    assert len(gpd.read_file(out / "route.gpx", layer="waypoints")) == 1 + len(plan.tie_nodes)


def test_vrf_raster_is_a_local_float32_heat_map(saved):
    plan, out = saved
    with rasterio.open(out / "vrf.tif") as src:
        assert src.crs.to_epsg() == 32635
        assert src.dtypes == ("float32",)
        assert src.res == (1.0, 1.0)
        band = src.read(1, masked=True)
    assert band.max() == pytest.approx(plan.edge_vrf.max(), rel=1e-5)
    assert 0 < band.count() < band.size
    style = ET.fromstring((out / "vrf.qml").read_text().split(">", 1)[1])
    renderer = style.find("pipe/rasterrenderer")
    assert renderer.get("type") == "singlebandpseudocolor"
    assert float(renderer.get("classificationMax")) == pytest.approx(band.max(), rel=1e-5)
    assert len(renderer.findall(".//colorrampshader/item")) >= 2


def test_map_png_is_written(saved):
    _, out = saved
    assert sorted(p.name for p in out.iterdir()) == sorted(export.OUTPUT_FILES)
    data = (out / "map.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000


def test_verify_accepts_the_plan_and_rejects_a_route_missing_one_leg(
    saved_untied, capsys, tmp_path: Path
):
    plan, out = saved_untied  # no tie loop: legs see distinct walls
    assert main(["verify", str(out / "plan.gpkg")]) == 0
    assert main(["verify", str(out / "plan.gpkg"), "--route", str(out / "route.gpx")]) == 0
    capsys.readouterr()
    # the leg that alone observes some segment
    seen_by = plan.visibility.observes[plan.graph.arc_edge[plan.route.arcs]].toarray()
    counts = seen_by.sum(axis=0)
    leg = int(np.flatnonzero(seen_by[:, counts == 1].any(axis=1))[0])
    lonely = set(np.flatnonzero(seen_by[leg] & (counts == 1)).tolist())
    xy = plan.route.xy
    kept = [shapely.LineString(xy[i : i + 2]) for i in range(len(xy) - 1) if i != leg]
    edited = tmp_path / "edited.gpkg"
    gpd.GeoDataFrame(geometry=[shapely.MultiLineString(kept)], crs=plan.scene.crs).to_file(
        edited, layer="route"
    )
    assert main(["verify", str(out / "plan.gpkg"), "--route", str(edited)]) == 3
    report = capsys.readouterr().out
    named = {int(s) for s in report.split("not covered: segments ")[1].split("\n")[0].split(", ")}
    assert named == lonely


def test_a_failed_save_leaves_the_earlier_plan_intact(saved, monkeypatch, tmp_path: Path):
    plan, _ = saved
    out = tmp_path / "plan"
    plan.save(out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(export, "write_map", broken)
    with pytest.raises(OSError, match="simulated"):
        plan.save(out, overwrite=True)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["plan"]
    with pytest.raises(osm_kls.OutputExistsError):
        plan.save(out)
