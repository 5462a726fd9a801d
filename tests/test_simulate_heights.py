"""Heights from OSM tags: units, levels, defaults by type, garbage counted in one warning."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest

from osm_kls import Scene, tags
from osm_kls.sources._heights import feature_heights

# height, min_height, building:levels, roof:levels, building:min_level, kind ->
# height, min_height, height_source
TABLE = [
    ("12", None, None, None, None, "yes", 12.0, 0.0, "height"),
    ("12 m", None, "9", None, None, "yes", 12.0, 0.0, "height"),
    ("12,5", "3", None, None, None, "office", 12.5, 3.0, "height"),
    ("40'", None, None, None, None, "yes", 40 * 0.3048, 0.0, "height"),
    ("40'6\"", None, None, None, None, "yes", 40.5 * 0.3048, 0.0, "height"),
    (None, None, "4", "1", None, "apartments", 15.0, 0.0, "levels"),
    (None, None, "5", None, "2", "yes", 15.0, 6.0, "levels"),
    ("tall", None, "2", None, None, "house", 6.0, 0.0, "levels"),
    ("tall", None, None, None, None, "house", 6.0, 0.0, "type"),
    (None, None, "many", None, None, "church", 15.0, 0.0, "type"),
    ("-3", None, None, None, None, "hangar", tags.DEFAULT_BUILDING_HEIGHT_M, 0.0, "default"),
    ("6", "8", None, None, None, "yes", 6.0, 0.0, "height"),
]


def test_building_heights_from_a_table_of_real_tag_values(caplog: pytest.LogCaptureFixture):
    raw = pd.DataFrame(
        [row[:5] for row in TABLE],
        columns=["height", "min_height", "building:levels", "roof:levels", "building:min_level"],
    )
    kind = np.array([row[5] for row in TABLE], dtype=object)
    with caplog.at_level(logging.WARNING):
        got = feature_heights(raw, np.full(len(TABLE), "building", object), kind, "table")
    np.testing.assert_allclose(got.height, [row[6] for row in TABLE])
    np.testing.assert_allclose(got.min_height, [row[7] for row in TABLE])
    assert got.height_source.tolist() == [row[8] for row in TABLE]
    # "tall" twice, "many", "-3", and a min_height above the height: one warning counts 5
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "5 unreadable height tags" in warnings[0]


def test_barriers_and_trees_get_a_height_and_trees_a_crown():
    raw = pd.DataFrame({"height": ["1.2", None, None], "diameter_crown": [None, "4 m", None]})
    role = np.array(["blocker"] * 3, dtype=object)
    kind = np.array(["fence", "tree", "tree"], dtype=object)
    got = feature_heights(raw, role, kind, "table")
    np.testing.assert_allclose(
        got.height, [1.2, tags.BLOCKER_HEIGHT_M["tree"], tags.BLOCKER_HEIGHT_M["tree"]]
    )
    assert got.height_source.tolist() == ["height", "default", "default"]
    np.testing.assert_allclose(got.crown_m[1:], [4.0, tags.CROWN_DIAMETER_M])
    assert np.isnan(got.crown_m[0])


def test_the_campus_buildings_carry_heights_and_their_rule(campus_scene: Scene):
    scene = campus_scene
    buildings = scene.buildings
    assert (buildings.height > buildings.min_height).all()
    assert set(buildings.height_source) <= {"height", "levels", "type", "default"}
    assert (buildings.height_source == "levels").sum() >= 1
    trees = scene.obstacles[scene.obstacles.kind == "tree"]
    assert (trees.height > 0).all() and (trees.crown_m > 0).all()
