"""End-to-end plans on real OSM scenes: valid tours, the paper's Table 1 relation, bad inputs."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import geopandas as gpd
import numpy as np
import pytest

import osm_kls
from osm_kls.cli import main

from .brute_force import tour_objective
from .conftest import CAMPUS, PBF

#: The main building of the botanic garden (83 façade segments): solves to optimality in seconds.
MAIN_BUILDING = (24.946048, 60.175299, 24.946148, 60.175359)


def assert_valid_tour(plan: osm_kls.Plan) -> None:
    """The route is one closed walk over graph edges that observes every observable segment."""
    route, graph = plan.route, plan.graph
    assert route.nodes[0] == route.nodes[-1]
    walked = graph.arcs[route.arcs]
    assert np.array_equal(walked[:, 0], route.nodes[:-1])
    assert np.array_equal(walked[:, 1], route.nodes[1:])
    assert len(np.unique(route.arcs)) == len(route.arcs)  # every arc at most once
    observed = np.asarray(plan.visibility.observes[graph.arc_edge[route.arcs]].sum(axis=0)).ravel()
    reachable = plan.segment_reason == ""
    assert (observed[reachable] > 0).all()
    assert np.isclose(route.length, graph.length[graph.arc_edge[route.arcs]].sum())
    for node, m_t in plan.tie_nodes:
        assert np.count_nonzero(route.nodes[:-1] == node) >= m_t


@pytest.fixture(scope="module")
def small_plans(saved_untied: tuple[osm_kls.Plan, Path]) -> dict[str, osm_kls.Plan]:
    """:data:`SMALL_BUILDING` planned with each weighting (length: the session's plan)."""
    length = saved_untied[0]
    config = osm_kls.PlanConfig(weighting="vrf", time_limit=120)
    return {"length": length, "vrf": osm_kls.plan(length.scene, config=config, progress=False)}


def test_both_weightings_give_optimal_valid_tours(small_plans):
    for weighting, plan in small_plans.items():
        result = plan.result
        assert result.status == "optimal"
        # the objective is the tour's own weight, recomputed from its legs' lengths and VRFs
        vrf = plan.visibility.vrf(plan.graph.length)
        legs = np.hypot(*np.diff(plan.route.xy, axis=0).T)
        walked = tour_objective(legs, vrf[plan.graph.arc_edge[plan.route.arcs]], vrf, weighting)
        assert result.objective == pytest.approx(walked, abs=0.01)
        assert 0 <= walked - result.bound <= 0.02  # what "optimal" means, tie-breaks aside
        assert result.gap <= 0.02 / walked
        assert_valid_tour(plan)


@pytest.mark.slow
def test_main_building_plans_optimally_around_every_open_facade():
    plan = osm_kls.plan(
        MAIN_BUILDING, source=PBF, config=osm_kls.PlanConfig(time_limit=120), progress=False
    )
    assert plan.result.status == "optimal"
    assert_valid_tour(plan)
    assert plan.summary()["n_covered"] >= 0.8 * len(plan.facades)


def test_scip_plans_the_same_proven_optimum_as_cbc(small_plans):
    for weighting, cbc in small_plans.items():
        config = osm_kls.PlanConfig(weighting=weighting, solver="scip", time_limit=120)
        plan = osm_kls.plan(cbc.scene, config=config, progress=False)
        assert plan.result.status == "optimal"
        assert_valid_tour(plan)
        assert plan.result.objective == pytest.approx(cbc.result.objective, rel=1e-6)
        assert plan.summary()["model"]["solver"] == "scip"


def test_vrf_weighting_is_longer_and_sees_more_per_metre(small_plans):
    length, vrf = (small_plans[w].summary() for w in ("length", "vrf"))
    # a theorem: the length-weighted tour is the shortest covering tour
    assert vrf["length_m"] >= length["length_m"] - 1e-6
    # the paper's Table 1 observation (not a theorem: among equally long tours the length
    # weighting may pick one with a higher mean VRF), checked on this area
    assert vrf["mean_vrf"] > length["mean_vrf"]


def test_start_and_tie_point_are_honoured(saved_untied):
    first = saved_untied[0]
    graph = first.graph
    off_route = np.setdiff1d(np.arange(graph.n_nodes), first.route.nodes)
    near = off_route[
        np.argsort(np.hypot(*(graph.xy[off_route] - graph.xy[first.route.nodes].mean(0)).T))
    ]
    tie_lonlat, start_lonlat = graph.lonlat[near[0]], graph.lonlat[near[1]]
    config = osm_kls.PlanConfig(
        tie_points=((*tie_lonlat, 2),), start=tuple(start_lonlat), time_limit=120
    )
    plan = osm_kls.plan(first.scene, config=config, progress=False)
    assert plan.route.nodes[0] == near[1] == plan.route.nodes[-1]
    assert plan.tie_nodes == ((int(near[0]), 2),)
    assert_valid_tour(plan)
    assert plan.route.length > first.route.length


def plan_cli(area: tuple[float, ...], out: Path, *options: str) -> int:
    """Exit code of ``osm-kls plan`` on an area of the bundled extract."""
    area_text = ",".join(map(str, area))
    return main(["plan", "--area", area_text, "--osm", str(PBF), "--out", str(out), *options])


def test_tie_point_inside_a_building_is_infeasible(capsys, tmp_path: Path):
    out = tmp_path / "plan"
    centre = ",".join(
        str((a + b) / 2) for a, b in zip(MAIN_BUILDING[:2], MAIN_BUILDING[2:], strict=True)
    )
    code = plan_cli(MAIN_BUILDING, out, "--tie-point", centre + ",2")
    assert code == 3
    assert "the tie point (" in (err := capsys.readouterr().err)
    assert "lies inside a building; move it into open space" in err
    assert not out.exists()


def test_strict_mode_lists_the_unobservable_facades(capsys, tmp_path: Path):
    out = tmp_path / "plan"
    code = plan_cli(CAMPUS, out, "--strict")
    err = capsys.readouterr().err
    assert code == 3
    assert "cannot be observed (strict mode)" in err
    assert "occluded" in err
    assert not out.exists()


@pytest.mark.slow
def test_default_campus_plans_end_to_end(tmp_path: Path):
    out = tmp_path / "campus"
    # the campus is not proven within minutes: any tour found in 15 s shows the whole pipeline
    code = plan_cli(CAMPUS, out, "--time-limit", "15", "--no-progress")
    assert code == 0
    assert (out / "plan.gpkg").is_file()
    summary = json.loads((out / "summary.json").read_text())
    for key in [
        "status",
        "objective",
        "bound",
        "gap",
        "length_m",
        "n_selected_edges",
        "mean_vrf",
        "n_segments",
        "n_observable",
        "n_covered",
        "n_unobservable",
        "model",
        "timings_s",
        "config",
        "versions",
        "heuristic_length_m",
    ]:
        assert key in summary
    # the status is read off the numbers: optimal within 0.01 of the bound, else feasible
    proven = summary["objective"] - summary["bound"] <= 0.01
    assert summary["status"] == ("optimal" if proven else "feasible")
    assert summary["n_covered"] == summary["n_observable"]
    # the counts are those of the façade layer the plan wrote
    facades = gpd.read_file(out / "plan.gpkg", layer="facades")
    assert summary["n_segments"] == len(facades)
    assert summary["n_covered"] == (facades.status == "covered").sum()
    assert summary["n_unobservable"] == (facades.status == "unobservable").sum()
    assert (facades.times_seen[facades.status == "covered"] > 0).all()
    assert summary["length_m"] <= summary["heuristic_length_m"] + 1e-6
    assert set(summary["timings_s"]) >= {
        "scene",
        "facades",
        "navgraph",
        "visibility",
        "solve",
        "route",
        "export",
        "total",
    }


def test_rich_display_shows_the_key_figures(small_plans, campus_scene):
    plan = small_plans["length"]
    html = plan._repr_html_()
    assert "<table" in html
    for key in ("status", "length_m", "gap", "n_selected_edges", "mean_vrf", "n_covered"):
        assert key in html
    assert f"{plan.summary()['length_m']}" in html
    scene_html = campus_scene._repr_html_()
    assert "<th>target_buildings</th><td>11</td>" in scene_html
    assert "facade_length_m" in scene_html


def test_facades_seen_only_from_a_cut_off_yard_are_reported_not_dropped_silently(caplog):
    from shapely.geometry import LineString, box

    from .scenes import make_scene

    # a fence closes a yard against the east wall: the 5 m of wall inside it are seen only from
    # the yard, which no edge joins to the open space around the building (only the fence
    # closes it: crossing the fence would reach it)
    yard = LineString([(10, 9), (20, 9), (20, 16), (10, 16)])
    scene = make_scene([box(0, 0, 10, 30)], fences=[yard], d_max=12.0)
    config = osm_kls.PlanConfig(l_grid=3.0, d_max=12.0, time_limit=5)
    plan = osm_kls.plan(scene, config=config, progress=False)
    summary = plan.summary()
    assert summary["unreachable"] == {"n_segments": 1, "facade_m": 5.0}
    assert summary["unobservable_reasons"]["reachable only through a barrier"] == 1
    assert "1 façade segments (5.0 m of façade) are seen only from parts" in caplog.text
    with pytest.raises(osm_kls.UnobservableFacadesError, match="reachable only through a barrier"):
        osm_kls.plan(scene, config=config.replace(strict=True), progress=False)


@pytest.mark.slow
def test_a_solver_killed_after_its_first_incumbent_still_writes_that_plan(tmp_path: Path, caplog):
    from .solver_kill import SolverKiller

    # the plan logs the solver's progress (logger osm_kls.progress): the killer reads it there and
    # kills the real solver process (SIGKILL) after its first tour, and every one after it
    caplog.set_level(logging.INFO, logger="osm_kls.progress")
    plan_log = logging.getLogger("osm_kls.progress")
    config = osm_kls.PlanConfig(time_limit=10, grid="uniform")
    with SolverKiller() as killer:
        plan_log.addHandler(killer)
        try:
            # the campus on the paper's grid: its root bound proves no tour, so its first
            # incumbent (the tour rounded from the root LP) is unproven
            plan = osm_kls.plan(CAMPUS, source=PBF, config=config, progress=True)
        finally:
            plan_log.removeHandler(killer)
    assert killer.killed
    out = plan.save(tmp_path / "plan")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "feasible"
    assert summary["gap"] > 0
    assert summary["model"]["found_by"] == "cuts"  # its first incumbent, not the greedy tour
    assert summary["length_m"] <= summary["heuristic_length_m"]
    cut_off = summary["unreachable"]["n_segments"]  # a fenced yard no passage reaches
    assert summary["n_covered"] == summary["n_observable"] - cut_off
