"""Saved plans opened in real QGIS: styled layers, every feature drawn, typed empty layers.

PyQGIS lives in the system Python (Debian's ``python3-qgis``, installed by ``make test`` when
run as root), not in the virtualenv: ``tests/qgis_check.py`` runs there in a subprocess and
reports what QGIS shows as JSON; these tests assert on the report.
"""

from __future__ import annotations

import json
import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import geopandas as gpd
import pytest

import osm_kls
from osm_kls.export.layers import LAYERS
from osm_kls.export.styles import layer_style

SYSTEM_PYTHON = "/usr/bin/python3"
CHECKER = Path(__file__).resolve().parent / "qgis_check.py"

#: QGIS stays out of the fast lane (`make test-fast`); `make test` installs and runs it.
pytestmark = pytest.mark.slow


def _has_pyqgis() -> bool:
    try:
        probe = subprocess.run(
            [SYSTEM_PYTHON, "-c", "import qgis.core, osgeo.gdal"],
            capture_output=True,
            timeout=60,
            check=False,
        )
    except OSError:
        return False
    return probe.returncode == 0


@pytest.fixture(scope="module")
def report(saved, saved_untied, saved_campaign, tmp_path_factory) -> dict:
    """The checker's report on the saved plans, keyed ``tied``, ``untied`` and ``campaign``."""
    if not _has_pyqgis():
        pytest.skip(
            f"PyQGIS is not importable by {SYSTEM_PYTHON} (apt-get install python3-qgis, or run "
            "make test as root)"
        )
    runtime = tmp_path_factory.mktemp("xdg_runtime")
    runtime.chmod(0o700)
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "XDG_RUNTIME_DIR": str(runtime)}
    folders = {"tied": saved[1], "untied": saved_untied[1], "campaign": saved_campaign[1]}
    done = subprocess.run(
        [SYSTEM_PYTHON, str(CHECKER), *map(str, folders.values())],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    plans = json.loads(done.stdout)["plans"]
    return {key: plans[str(folder)] for key, folder in folders.items()}


@pytest.mark.parametrize("key", ["tied", "untied", "campaign"])
def test_every_layer_loads_its_style_and_draws_every_feature(
    report, saved, saved_untied, saved_campaign, key
):
    layers = report[key]["layers"]
    assert set(layers) == set(LAYERS)
    gpkg = {"tied": saved, "untied": saved_untied, "campaign": saved_campaign}[key][1]
    gpkg = gpkg / "plan.gpkg"
    for name, layer in layers.items():
        assert layer["valid"], name
        assert layer["crs"] == "EPSG:32635", name
        assert layer["style_loaded"], (name, layer["style_message"])
        assert layer["styles_in_database"] == 1, name
        qml = ET.fromstring(layer_style(name, gpd.read_file(gpkg, layer=name)).split(">", 1)[1])
        assert layer["renderer"] == qml.find("renderer-v2").get("type"), name
        assert layer["without_symbol"] == 0, name


@pytest.mark.parametrize("key", ["tied", "untied"])
def test_point_layers_are_points_even_when_empty(report, key):
    layers = report[key]["layers"]
    for name, geometry_type in LAYERS.items():
        if geometry_type == "Point":
            assert layers[name]["geometry_type"] == "Point", name
    assert layers["tie_points"]["features"] == (1 if key == "tied" else 0)


@pytest.mark.parametrize("key", ["tied", "untied", "campaign"])
def test_gdal_of_qgis_reads_every_file_without_a_warning(report, key):
    assert report[key]["gdal_warnings"] == {
        "plan.gpkg": [],
        "vrf.tif": [],
        "route.gpx": [],
        "route.kml": [],
    }


def test_vrf_raster_opens_with_its_colour_ramp(report):
    assert report["tied"]["vrf"] == {
        "valid": True,
        "crs": "EPSG:32635",
        "renderer": "singlebandpseudocolor",
    }


@pytest.mark.parametrize("key", ["tied", "untied"])
def test_gpx_and_kml_open_in_wgs84_with_the_plan_features(report, saved, saved_untied, key):
    plan: osm_kls.Plan = {"tied": saved, "untied": saved_untied}[key][0]
    points = 1 + len(plan.tie_nodes)
    gpx, kml = report[key]["route.gpx"], report[key]["route.kml"]
    for sublayers in (gpx, kml):
        assert all(layer["valid"] and layer["crs"] == "EPSG:4326" for layer in sublayers.values())
    counts = {name.split(":")[0]: layer["features"] for name, layer in gpx.items()}
    assert counts["tracks"] == 1
    assert counts["track_points"] == len(plan.sessions[0].walk_xy)
    assert counts["waypoints"] == points
    by_type = {
        name.split(":")[1].removesuffix("25D"): layer["features"] for name, layer in kml.items()
    }
    assert by_type == {"LineString": 1, "Point": points}


def test_rendered_map_shows_each_style_colour_in_use(report):
    render = report["tied"]["render"]
    assert {"route", "facades covered", "buildings true", "buildings false"} <= set(render)
    for label, colour in render.items():
        if colour["features"]:
            assert colour["pixels"] > 100, (label, colour)


def test_every_session_has_its_own_visible_category(report, saved_campaign):
    plan: osm_kls.Plan = saved_campaign[0]
    layer = report["campaign"]["layers"]["sessions"]
    assert layer["renderer"] == "categorizedSymbol"
    assert layer["features"] == len(plan.sessions)
    found = layer["categories"]
    assert [c["value"] for c in found] == [str(s.id) for s in plan.sessions]
    assert [c["label"] for c in found] == [f"Session {s.id}" for s in plan.sessions]
    assert all(c["visible"] and c["features"] == 1 for c in found)
    assert len({c["colour"] for c in found}) == len(plan.sessions)


def test_campaign_gpx_and_kml_open_with_one_track_or_folder_per_session(report, saved_campaign):
    from osm_kls.export.fieldfiles import transfers

    plan: osm_kls.Plan = saved_campaign[0]
    moves = transfers(plan.to_geodataframes())  # the walks between a platform's sessions
    names = [f"Session {s.id} (platform {s.platform})" for s in plan.sessions]
    names += [name for name, _, _ in moves]
    gpx = {name.split(":")[0]: layer for name, layer in report["campaign"]["route.gpx"].items()}
    assert gpx["tracks"]["valid"] and gpx["tracks"]["crs"] == "EPSG:4326"
    assert gpx["tracks"]["features"] == len(plan.sessions) + len(moves)
    assert gpx["tracks"]["names"] == sorted(names)
    walked = sum(len(s.walk_xy) for s in plan.sessions)
    moved = sum(len(frame.geometry.iloc[0].coords) for _, _, frame in moves)
    assert gpx["track_points"]["features"] == walked + moved
    kml = report["campaign"]["route.kml"]
    lines = {name.split(":")[0] for name, layer in kml.items() if "LineString" in name}
    assert lines == set(names)
    assert all(layer["valid"] and layer["crs"] == "EPSG:4326" for layer in kml.values())
