"""Every bad input ends with one clear line, exit code 2 (3 for infeasible) and no output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import geopandas as gpd
import pytest

from osm_kls.cli import main

from .brute_force import tour_objective
from .conftest import CAMPUS, PBF

CAMPUS_TEXT = ",".join(map(str, CAMPUS))


def run(capsys, *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("area", "message"),
    [
        ("24.94,60.17,24.95", "malformed bbox"),
        ("24.95,60.17,24.94,60.18", "west (24.95) must be smaller than east"),
        ("24.94,60.18,24.95,60.17", "south (60.18) must be smaller than north"),
        ("24.94,95,24.95,96", "within ±90"),
        ("24.0,60.0,25.0,61.0", "larger than the limit"),
    ],
)
def test_bad_bbox_exits_2_with_message(capsys, tmp_path: Path, area: str, message: str):
    out = tmp_path / "plan"
    code, err = run(capsys, "plan", "--area", area, "--osm", str(PBF), "--out", str(out))
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_area_without_buildings_is_reported(capsys, tmp_path: Path):
    out = tmp_path / "plan"
    # open lawn of the botanic garden
    code, err = run(
        capsys,
        "plan",
        "--area",
        "24.9470,60.1760,24.9474,60.1762",
        "--osm",
        str(PBF),
        "--out",
        str(out),
    )
    assert code == 2
    assert "no target building" in err
    assert not out.exists()


def test_missing_file_is_reported(capsys, tmp_path: Path):
    code, err = run(capsys, "info", "--area", CAMPUS_TEXT, "--osm", str(tmp_path / "nope.pbf"))
    assert code == 2
    assert "input file not found" in err


@pytest.mark.parametrize("suffix", [".pbf", ".osm"])
def test_file_that_is_not_osm_is_reported(capsys, tmp_path: Path, suffix: str):
    bogus = tmp_path / f"notes{suffix}"
    bogus.write_text("this is not OpenStreetMap data\n")
    code, err = run(capsys, "info", "--area", CAMPUS_TEXT, "--osm", str(bogus))
    assert code == 2
    assert "not readable as" in err


def test_unknown_place_is_reported(capsys, local_osm_server):
    code, err = run(capsys, "info", "--area", "Atlantis Old Town", "--osm", str(PBF))
    assert code == 2
    assert "unknown place 'Atlantis Old Town'" in err


def test_zero_time_limit_is_reported(capsys, tmp_path: Path):
    out = tmp_path / "plan"
    code, err = run(
        capsys,
        "plan",
        "--area",
        CAMPUS_TEXT,
        "--osm",
        str(PBF),
        "--out",
        str(out),
        "--time-limit",
        "0",
    )
    assert code == 2
    assert "time_limit must be > 0" in err
    assert not out.exists()


def test_existing_output_folder_is_refused(capsys, tmp_path: Path):
    out = tmp_path / "plan"
    out.mkdir()
    code, err = run(capsys, "plan", "--area", CAMPUS_TEXT, "--osm", str(PBF), "--out", str(out))
    assert code == 2
    assert "--overwrite" in err


def test_info_prints_scene_statistics(capsys):
    assert main(["info", "--area", CAMPUS_TEXT, "--osm", str(PBF)]) == 0
    out = capsys.readouterr().out
    assert "target_buildings: 11" in out
    assert "EPSG:32635" in out
    # why the segments the completed graph cannot observe are left, counted by reason
    assert "unobservable_segments:" in out
    assert "occluded by fence: " in out


def test_info_json_counts_unobservable_segments_by_reason(capsys):
    assert main(["info", "--area", CAMPUS_TEXT, "--osm", str(PBF), "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    counts = stats["unobservable_segments"]
    assert counts and all(n > 0 for n in counts.values())
    assert sum(counts.values()) < stats["facade_segments"]


def test_console_script_help_teaches_units_and_defaults():
    result = subprocess.run(
        [sys.executable, "-m", "osm_kls.cli", "plan", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    text = " ".join(result.stdout.split())
    for expected in (
        "--l-grid",
        "grid spacing of the navigation graph, m (default: 10.0)",
        "--tie-point",
        "--strict",
    ):
        assert expected in text


@pytest.mark.slow
def test_a_plan_stopped_at_its_mip_gap_says_within_gap_with_its_real_gap(capsys, tmp_path: Path):
    import json

    from .conftest import HEDGES

    out = tmp_path / "plan"
    area = ",".join(map(str, HEDGES))
    argv = ["plan", "--area", area, "--osm", str(PBF), "--out", str(out), "--l-grid", "7.5"]
    code = main([*argv, "--weighting", "vrf", "--mip-gap", "0.05", "--time-limit", "60"])
    printed = capsys.readouterr().out
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    objective, bound, gap = summary["objective"], summary["bound"], summary["gap"]
    # the objective, recomputed from the legs and edges the plan wrote, is the tour's weight,
    # and the gap is that tour's distance to the bound
    legs = gpd.read_file(out / "plan.gpkg", layer="route_legs")
    edges = gpd.read_file(out / "plan.gpkg", layer="nav_edges")
    walked = tour_objective(
        legs.length_m.to_numpy(), legs.vrf.to_numpy(), edges.vrf.to_numpy(), "vrf"
    )
    assert objective == pytest.approx(walked, rel=1e-6)
    assert gap == pytest.approx((walked - bound) / walked, abs=1e-5)
    # the root bound closes this scene within 5 % but not to 0.01: not "optimal"
    assert summary["status"] == "within_gap"
    assert walked - bound > 0.01
    assert 0 < gap <= 0.05
    assert printed.startswith("within gap tour of ")
    assert f"objective length/VRF {objective:.2f}, bound {bound:.2f}, gap {gap:.2%}" in printed
