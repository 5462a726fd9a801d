"""Scene loading from every source agrees on the real Kaisaniemi campus."""

from __future__ import annotations

import bz2
import shutil
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest
import shapely

import osm_kls
from osm_kls.sources import read_features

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
    _check_campus(osm_kls.load_scene(CAMPUS, source=XML, reader="gdal"), campus_scene)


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


# the clip of data/README.md: its edges cut buildings (ways 123586004, relation 1691380, ...)
CLIP_BBOX = (24.9352, 60.1642, 24.9420, 60.1690)
CLIPPED = PBF.parent / "clipped.osm.pbf"
NEAR_EDGE = (24.9398, 60.1668, 24.9420, 60.1690)  # the clip's north-east corner


def _full_buildings_in_clip() -> gpd.GeoDataFrame:
    """Buildings of the full extract with a node inside the clip (what the clip can hold)."""
    features = read_features(shapely.box(*CLIP_BBOX), PBF)
    buildings = features[features.role == "building"]
    coords, index = shapely.get_coordinates(buildings.geometry.to_numpy(), return_index=True)
    inside = shapely.contains_xy(shapely.box(*CLIP_BBOX), coords[:, 0], coords[:, 1])
    return buildings.iloc[np.unique(index[inside])]


def test_every_building_of_a_clipped_extract_is_a_blocker_and_cut_ones_are_no_targets():
    full = _full_buildings_in_clip()
    clipped = read_features(shapely.box(*CLIP_BBOX), CLIPPED)
    blockers = clipped[clipped.role == "building"]
    assert set(full.osm_id) <= set(blockers.osm_id)
    crossing = full[~full.within(shapely.box(*CLIP_BBOX))].osm_id
    assert len(crossing) >= 15
    assert set(crossing) <= set(blockers.osm_id[blockers.cut])
    assert {"way/123586004", "relation/1691380"} <= set(blockers.osm_id[blockers.cut])
    scene = osm_kls.load_scene(CLIP_BBOX, source=CLIPPED)
    cut = scene.buildings[scene.buildings.osm_id.isin(crossing)]
    assert len(cut) == len(set(crossing)) and not cut.is_target.any()
    stats = scene.statistics()
    assert stats["cut_buildings"] == int(scene.buildings.cut.sum()) >= len(cut)


@pytest.mark.slow  # a plan of a real area; the fast lane reads the clip (above) and checks the
# graph's clearance from every building (test_geometry)
def test_a_plan_on_a_clipped_extract_walks_through_no_building_osm_has():
    plan = osm_kls.plan(
        NEAR_EDGE, source=CLIPPED, config=osm_kls.PlanConfig(time_limit=5), progress=False
    )
    assert plan.scene.buildings.cut.any()
    footprints = _full_buildings_in_clip().to_crs(plan.scene.crs).geometry.to_numpy()
    legs = plan.graph.lines()[plan.selected_edges]
    through = plan.graph.edge_passage[plan.selected_edges]  # mapped passages may
    inside = shapely.STRtree(shapely.buffer(footprints, -0.05)).query(
        legs[~through], predicate="intersects"
    )
    assert not inside.size, f"legs {inside[0]} cross footprints {inside[1]}"


def test_osmnx_and_gdal_agree_on_cut_buildings_passages_and_entrances():
    # near the northern edge of both extracts (data/README.md): the same buildings lose nodes
    area = (24.9400, 60.1740, 24.9480, 60.1785)
    xml, pbf = (osm_kls.load_scene(area, source=path) for path in (XML, PBF))
    cut = set(xml.buildings.osm_id[xml.buildings.cut])
    assert len(cut) >= 3
    assert not xml.buildings.is_target[xml.buildings.cut].any()
    assert cut == set(pbf.buildings.osm_id[pbf.buildings.cut])
    assert set(xml.passages.osm_id) == set(pbf.passages.osm_id) == {"way/81237741"}
    assert set(xml.entrances.osm_id) == set(pbf.entrances.osm_id)
