"""Scene loading from every source agrees on the real Kaisaniemi campus."""

from __future__ import annotations

import bz2
import shutil
from pathlib import Path

import pytest
import shapely

import osm_kls

from .conftest import CAMPUS, CAMPUS_PLACE, DENSE, PBF, XML


def _check_campus(scene: osm_kls.Scene, reference: osm_kls.Scene) -> None:
    stats = scene.statistics()
    assert stats["target_buildings"] == 11
    assert scene.facade_length() == pytest.approx(reference.facade_length(), rel=0.01)
    assert stats["crs"] == "EPSG:32635"


def test_campus_from_pbf_has_11_targets_and_excludes_the_roof(campus_scene):
    buildings = campus_scene.buildings
    inside = buildings[buildings.intersects(_local_area(campus_scene))]
    assert len(inside) == 12  # 11 targets plus one building=roof
    assert set(inside[~inside.is_target].kind) == {"roof"}
    assert campus_scene.statistics()["target_buildings"] == 11
    assert 900 < campus_scene.facade_length() < 1100


def _local_area(scene: osm_kls.Scene) -> shapely.Geometry:
    import geopandas as gpd

    return gpd.GeoSeries([shapely.box(*CAMPUS)], crs=4326).to_crs(scene.crs).iloc[0]


def test_campus_from_xml_with_osmnx_matches_pbf(campus_scene):
    _check_campus(osm_kls.load_scene(CAMPUS, source=XML), campus_scene)


def test_campus_from_xml_with_gdal_matches_pbf(campus_scene):
    _check_campus(osm_kls.load_scene(CAMPUS, source=XML, engine="gdal"), campus_scene)


def test_campus_from_bz2_xml_matches_pbf(campus_scene, tmp_path: Path):
    packed = tmp_path / "kaisaniemi.osm.bz2"
    with XML.open("rb") as src, bz2.open(packed, "wb") as dst:
        shutil.copyfileobj(src, dst)
    _check_campus(osm_kls.load_scene(CAMPUS, source=packed), campus_scene)


def test_campus_from_local_overpass_matches_pbf(campus_scene, local_osm_server):
    _check_campus(osm_kls.load_scene(CAMPUS), campus_scene)


def test_place_name_is_geocoded_through_nominatim(campus_scene, local_osm_server):
    scene = osm_kls.load_scene(CAMPUS_PLACE, source=PBF)
    _check_campus(scene, campus_scene)


def test_dense_block_merges_shared_walls_and_keeps_courtyards():
    scene = osm_kls.load_scene(DENSE, source=PBF)
    targets = scene.buildings[scene.buildings.is_target]
    assert len(scene.targets) < len(targets)
    assert scene.facade_length() < targets.geometry.length.sum() * 0.9
    assert scene.statistics()["courtyards"] >= 1
    assert all(p.is_valid for p in scene.targets.geometry)


def test_campus_obstacles_have_the_kinds_of_the_scene_rules(campus_scene):
    stats = campus_scene.statistics()
    assert stats["blockers"].get("fence", 0) >= 5
    assert "wall" in stats["blockers"]
    assert stats["openings"] >= 1
    polygonal = campus_scene.obstacles.geometry.geom_type.isin(["Polygon", "MultiPolygon"])
    assert polygonal.all()


def test_drawn_geopackage_scene_plans_like_osm(campus_scene, tmp_path: Path):
    path = tmp_path / "scene.gpkg"
    targets = campus_scene.buildings[campus_scene.buildings.is_target]
    targets[["geometry"]].to_file(path, layer="targets")
    blockers = campus_scene.obstacles[campus_scene.obstacles.role == "blocker"]
    blockers[["kind", "geometry"]].to_file(path, layer="blockers")
    scene = osm_kls.load_scene(CAMPUS, source=path)
    assert scene.statistics()["target_buildings"] == 11
    assert scene.facade_length() == pytest.approx(campus_scene.facade_length(), rel=0.01)
