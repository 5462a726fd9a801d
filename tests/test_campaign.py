"""Campaigns: closed sessions within a limit that cover the survey together, on any engine."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

import osm_kls
from osm_kls.cli import main

from .brute_force import best_makespan
from .conftest import PBF

#: The main building of the botanic garden. Its single tour from :data:`DEPOT` (568.7 m) is
#: found some 30 s into the solve on the loaded shared machine and not proven within 90 s.
MAIN_BUILDING = (24.946048, 60.175299, 24.946148, 60.175359)
#: The start node of that tour, in open space south-west of the building.
DEPOT = (24.94516953, 60.17524166)
LIMIT = 414.0


@pytest.fixture(scope="module")
def campaign() -> osm_kls.Plan:
    """The main building in sessions of at most :data:`LIMIT` from the depot, on 2 platforms."""
    # 60 s: twice the time its single tour needs to be found (the rest went to proving it)
    config = osm_kls.PlanConfig(
        time_limit=60, max_session_length=LIMIT, depot=DEPOT, platforms=2, scheduler="in-process"
    )
    return osm_kls.plan(MAIN_BUILDING, source=PBF, config=config, progress=False)


def observed(plan: osm_kls.Plan, arcs: np.ndarray) -> np.ndarray:
    edges = plan.graph.arc_edge[arcs]
    return np.asarray(plan.visibility.observes[edges].sum(axis=0)).ravel() > 0


def test_sessions_from_a_depot_are_closed_within_the_limit_and_cover_it_all(campaign):
    sessions = campaign.sessions
    assert len(sessions) == 2
    depot = campaign.graph.nearest_node(*campaign.scene.frame.to_local(*DEPOT))
    for session in sessions:
        route = session.route
        assert route.nodes[0] == route.nodes[-1] == depot
        walked = campaign.graph.arcs[route.arcs]
        assert np.array_equal(walked[:, 0], route.nodes[:-1])
        assert np.array_equal(walked[:, 1], route.nodes[1:])
        assert session.length_m <= LIMIT
        assert session.result.status == "optimal"
        assert session.scan_minutes == pytest.approx(session.walked_m / 60.0)
        assert session.minutes == pytest.approx(session.scan_minutes + 10.0)  # the setup
    together = observed(campaign, campaign.legs)
    observable = campaign.segment_reason == ""
    assert together[observable].all()
    assert not any(observed(campaign, s.route.arcs)[observable].all() for s in sessions)
    # with a depot the sessions form one connected covering walk: the single tour bounds them
    assert campaign.length_m >= campaign.result.bound - 0.01


def test_adjacent_sessions_pass_a_shared_tie_node(campaign):
    first, second = campaign.sessions
    shared = set(first.ties) & set(second.ties)
    assert shared
    for node in shared:
        assert node in first.route.nodes and node in second.route.nodes


def test_two_platforms_share_the_sessions_within_four_thirds_of_the_best_split(campaign):
    load = {1: 0.0, 2: 0.0}
    for session in campaign.sessions:
        load[session.platform] += session.length_m
    makespan = max(load.values())
    assert campaign.summary()["makespan_m"] == pytest.approx(makespan, abs=1e-3)
    # longest first to the least loaded platform is within 4/3 of the best assignment
    best = best_makespan(np.array([s.length_m for s in campaign.sessions]), 2)
    assert best - 1e-9 <= makespan <= 4 / 3 * best + 1e-9
    assert makespan < campaign.length_m  # both platforms work


#: A campaign of 5 sessions on 2 platforms around a drawn 40 x 20 m building, every solve
#: proven optimal within a second (the main building's single tour takes its whole time limit:
#: a plan of it on another engine took minutes). The default scheduler: a local Dask cluster.
BOX_CAMPAIGN = osm_kls.PlanConfig(
    l_grid=4.0, grid="uniform", d_max=12.0, time_limit=10, smooth=False,
    max_session_length=60, platforms=2,
)  # fmt: skip


def box_campaign_plan(config: osm_kls.PlanConfig) -> osm_kls.Plan:
    from shapely.geometry import box

    from .scenes import make_scene

    scene = make_scene([box(0, 0, 40, 20)], d_max=12.0)
    return osm_kls.plan(scene, config=config, progress=False)


@pytest.fixture(scope="module")
def box_campaign() -> osm_kls.Plan:
    """:data:`BOX_CAMPAIGN` planned in process."""
    plan = box_campaign_plan(BOX_CAMPAIGN.replace(scheduler="in-process"))
    assert len(plan.sessions) > 2 and {s.platform for s in plan.sessions} == {1, 2}
    return plan


@pytest.mark.slow
def test_the_same_campaign_on_a_two_worker_local_cluster_is_identical(box_campaign):
    on_cluster = box_campaign_plan(BOX_CAMPAIGN.replace(workers=2))
    assert [s.route.nodes.tolist() for s in on_cluster.sessions] == [
        s.route.nodes.tolist() for s in box_campaign.sessions
    ]
    assert [s.platform for s in on_cluster.sessions] == [s.platform for s in box_campaign.sessions]


def plan_cli(capsys, out: Path, *options: str) -> tuple[int, str]:
    area = ",".join(map(str, MAIN_BUILDING))
    argv = ["plan", "--area", area, "--osm", str(PBF), "--out", str(out), "--time-limit", "30"]
    code = main([*argv, "--scheduler", "in-process", *options])
    return code, capsys.readouterr().err


@pytest.mark.slow
def test_a_session_limit_below_what_a_facade_needs_names_it(capsys, tmp_path: Path):
    depot = ",".join(map(str, DEPOT))
    out = tmp_path / "plan"
    code, err = plan_cli(capsys, out, "--max-session-length", "300", "--depot", depot)
    assert code == 3
    assert "cannot be covered by a session of at most 300.0 m from the depot" in err
    needs = [float(m) for m in re.findall(r"segment \d+ needs (\d+\.\d) m", err)]
    assert needs and min(needs) > 300.0
    assert not out.exists()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (("--max-session-length", "0"), "max_session_length must be > 0"),
        (("--max-session-minutes", "-5"), "max_session_minutes must be > 0"),
        (("--max-session-length", "400", "--platforms", "0"), "platforms must be >= 1"),
        (("--max-session-length", "400", "--walking-speed", "0"), "walking_speed must be > 0"),
        (
            ("--max-session-length", "400", "--session-setup-minutes", "-1"),
            "session_setup_minutes must be >= 0, got -1.0",
        ),
        (("--start-time", "tomorrow 8am"), "start_time 'tomorrow 8am' is not an ISO 8601 time"),
        (("--start-time", "2026-12-18T08:00:00"), "has no UTC offset; add one"),
        (
            (
                "--platforms",
                "2",
                "--start-time",
                "2026-12-18T08:00Z,2026-12-18T09:00Z,2026-12-18T10:00Z",
            ),
            "give one start_time for all platforms or one per platform (2), got 3",
        ),
    ],
)
def test_bad_session_parameters_exit_2(capsys, tmp_path: Path, options, message):
    out = tmp_path / "plan"
    code, err = plan_cli(capsys, out, *options)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_depot_away_from_the_open_space_is_infeasible(capsys, tmp_path: Path):
    away = "24.9400,60.1752"  # some 300 m west of the area's navigation graph
    out = tmp_path / "plan"
    code, err = plan_cli(capsys, out, "--max-session-length", "400", "--depot", away)
    assert code == 3
    assert "the depot" in err and "move it into open space" in err
    assert not out.exists()


def test_an_unreachable_scheduler_exits_2_before_any_work(capsys, tmp_path: Path):
    out = tmp_path / "plan"
    missing = tmp_path / "no-such.osm.pbf"  # would fail later, when the scene is read
    area = ",".join(map(str, MAIN_BUILDING))
    argv = ["plan", "--area", area, "--osm", str(missing), "--out", str(out)]
    code = main([*argv, "--max-session-length", "400", "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err
    assert not out.exists()


@pytest.mark.slow
def test_the_cli_writes_a_campaign_and_verify_checks_every_session(capsys, tmp_path: Path):
    import json

    out = tmp_path / "plan"
    depot = ",".join(map(str, DEPOT))
    options = ("--max-session-length", str(LIMIT), "--depot", depot, "--platforms", "2")
    code, _ = plan_cli(capsys, out, *options)
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_sessions"] == 2
    assert all(s["length_m"] <= LIMIT for s in summary["sessions"])
    assert main(["verify", str(out / "plan.gpkg")]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("session 1: ") and printed[1].startswith("session 2: ")
    assert printed[0].endswith(": OK") and printed[1].endswith(": OK")
    assert printed[-2].endswith("by all sessions together") and printed[-1] == "OK"


@pytest.mark.slow
def test_without_a_depot_a_cut_off_yard_gets_a_session_of_its_own(caplog):
    import shapely
    from shapely.geometry import LineString, box

    from .scenes import at, make_scene

    # as in test_plan: the 5 m of east wall inside a fenced yard are seen only from the yard
    yard = LineString([(10, 9), (20, 9), (20, 16), (10, 16)])
    scene = make_scene([box(0, 0, 10, 30)], fences=[yard], d_max=12.0)
    # 5 s: the tour and the long session run into any limit unproven (10 s: both feasible)
    config = osm_kls.PlanConfig(
        l_grid=3.0, d_max=12.0, time_limit=5, max_session_length=400, scheduler="in-process"
    )
    plan = osm_kls.plan(scene, config=config, progress=False)
    assert plan.summary()["unreachable"] == {"n_segments": 0, "facade_m": 0.0}
    assert (plan.segment_status[plan.visibility.observable] == "covered").all()
    assert "seen only from parts" not in caplog.text
    inside = at(box(10, 9, 20, 16))
    in_yard = [s for s in plan.sessions if shapely.contains_xy(inside, *s.route.xy.T).all()]
    assert len(in_yard) == 1  # one session walks the yard alone
    for session in plan.sessions:
        assert session.route.nodes[0] == session.route.nodes[-1]
        assert session.length_m <= 400


def test_adjacent_sessions_that_fit_in_one_are_merged_into_a_shorter_one(saved_untied):
    from osm_kls import campaign
    from osm_kls.engine import Engine
    from osm_kls.optimize import SolveOptions
    from osm_kls.survey import SessionRules

    single = saved_untied[0]  # the single tour of SMALL_BUILDING: 105.4 m
    graph, observes = single.graph, single.visibility.observes
    required = np.flatnonzero(single.segment_reason == "")
    shares = campaign.split_tour(single.route, graph, observes, required, SessionRules(36.0))
    assert len(shares) >= 3
    options = SolveOptions(time_limit=20, threads=1)
    tasks = [campaign.draft_problem(single.survey, s, options) for s in shares]
    tours = [
        campaign.session_tour(graph, share, task, campaign.solve_draft(task), 36.0)
        for share, task in zip(shares, tasks, strict=True)
    ]
    before = sum(route.length for route, _ in tours)
    rules = SessionRules(limit=72.0, solve=options)
    merged, merged_tours = campaign.merged_sessions(
        single.survey, list(shares), list(tours), rules, Engine()
    )
    assert len(merged) < len(shares)
    after = [route.length for route, _ in merged_tours]
    assert max(after) <= 72.0 and sum(after) < before
    arcs = np.concatenate([route.arcs for route, _ in merged_tours])
    seen = np.asarray(observes[graph.arc_edge[arcs]].sum(axis=0)).ravel() > 0
    assert seen[required].all()


def _box_campaign_lengths(config: osm_kls.PlanConfig) -> list[float]:
    return [s.length_m for s in box_campaign_plan(config).sessions]


@pytest.mark.slow
def test_a_campaign_planned_inside_a_daemonic_worker_runs_its_tasks_there(box_campaign):
    import multiprocessing

    # a multiprocessing.Pool worker is daemonic: it may start neither a Dask cluster (the
    # default scheduler starts one) nor the solver's child processes, so both run in it
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        lengths = pool.apply(_box_campaign_lengths, (BOX_CAMPAIGN,))
    assert lengths == pytest.approx([s.length_m for s in box_campaign.sessions])


# --- walking order, transfers, setup and start times ----------------------------------------

#: Two platforms, each with its own start (Helsinki time, UTC+2).
STARTS = "2026-12-18T08:00:00+02:00,2026-12-18T09:30:00+02:00"
SETUP = 2.0


@pytest.fixture(scope="module")
def walked_campaign(tmp_path_factory) -> tuple[dict, Path]:
    """:data:`SMALL_BUILDING` as a campaign of 61 m sessions on 2 platforms, written by the CLI.

    On the uniform 10 m grid: its sessions are solved in a third of the seeing grid's time, and
    they too are reached by a transfer.
    """
    import json

    from .conftest import SMALL_BUILDING

    out = tmp_path_factory.mktemp("out") / "walked"
    argv = ["plan", "--area", ",".join(map(str, SMALL_BUILDING)), "--osm", str(PBF)]
    argv += ["--out", str(out), "--time-limit", "20", "--scheduler", "in-process"]
    argv += ["--grid", "uniform"]
    argv += ["--max-session-length", "61", "--platforms", "2", "--start-time", STARTS]
    assert main([*argv, "--session-setup-minutes", str(SETUP)]) == 0
    return json.loads((out / "summary.json").read_text()), out


def _layers(out: Path) -> dict:
    import geopandas as gpd

    names = ("sessions", "route", "route_legs", "targets", "buildings", "obstacles")
    return {name: gpd.read_file(out / "plan.gpkg", layer=name) for name in names}


@pytest.mark.slow
def test_consecutive_sessions_of_a_platform_are_joined_by_a_transfer_clear_of_buildings(
    walked_campaign,
):
    import shapely

    summary, out = walked_campaign
    layers = _layers(out)
    legs, sessions = layers["route_legs"], layers["sessions"]
    assert set(legs.kind) == {"scan", "transfer"}
    scan, moves = legs[legs.kind == "scan"], legs[legs.kind == "transfer"]
    start = scan[scan.seq == 1].set_index("session").from_node
    footprints = np.concatenate(
        [layers[n].geometry.to_numpy() for n in ("targets", "buildings", "obstacles")]
    )
    joined = 0
    for _, mine in sessions.groupby("platform"):
        ids = mine.session.sort_values().tolist()
        assert not (moves.session == ids[0]).any()  # the first session needs no transfer
        for before, after in itertools.pairwise(ids):
            walk = moves[moves.session == after].sort_values("seq")
            if start[before] == start[after]:
                assert walk.empty
                continue
            assert walk.from_node.iloc[0] == start[before]  # a session ends where it starts
            assert walk.to_node.iloc[-1] == start[after]
            assert (walk.from_node.to_numpy()[1:] == walk.to_node.to_numpy()[:-1]).all()
            line = shapely.line_merge(shapely.union_all(walk.geometry.to_numpy()))
            assert not shapely.intersects(line, footprints).any()
            joined += 1
    assert joined >= 1
    assert summary["n_transfers_not_walkable"] == 0  # one connected graph: every one walked
    # a transfer scans nothing: the scanning length is that of the sessions' tours alone
    assert summary["total_length_m"] == pytest.approx(scan.length_m.sum(), abs=1e-3)
    assert summary["total_transfer_m"] == pytest.approx(moves.length_m.sum(), abs=1e-3)


def test_the_makespan_is_scanning_plus_transfers_plus_setup(walked_campaign):
    summary, out = walked_campaign
    layers = _layers(out)
    speed = summary["config"]["walking_speed"]
    route, legs = layers["route"], layers["route_legs"]
    loads = {}
    for platform, mine in route.groupby("platform"):
        scanning = mine.walked_m.sum() / speed / 60
        moves = legs[(legs.kind == "transfer") & legs.session.isin(mine.session)]
        loads[platform] = scanning + moves.length_m.sum() / speed / 60 + SETUP * len(mine)
    assert summary["makespan_minutes"] == pytest.approx(max(loads.values()), abs=1e-2)
    for entry in summary["platform_loads"]:
        assert entry["minutes"] == pytest.approx(loads[entry["platform"]], abs=1e-2)
        assert entry["setup_minutes"] == pytest.approx(SETUP * entry["n_sessions"])


def test_gpx_times_begin_at_each_platforms_start_and_transfers_are_tracks(walked_campaign):
    import xml.etree.ElementTree as ET
    from datetime import datetime

    import geopandas as gpd
    from lxml import etree

    summary, out = walked_campaign
    gpx = "{http://www.topografix.com/GPX/1/1}"
    schema = etree.XMLSchema(etree.parse(str(Path(__file__).parent / "gpx11.xsd")))
    assert schema.validate(etree.parse(str(out / "route.gpx"))), schema.error_log
    tracks = ET.parse(out / "route.gpx").getroot().findall(f"{gpx}trk")
    names = [t.findtext(f"{gpx}name") for t in tracks]
    assert any(re.fullmatch(r"Transfer \d+ → \d+ \(platform \d\)", n) for n in names)
    first = tracks[0].find(f"{gpx}trkseg/{gpx}trkpt/{gpx}time").text
    assert first == "2026-12-18T06:00:00.000Z"  # the first start, in UTC
    by_platform: dict[int, list[datetime]] = {}
    for track in tracks:
        platform = int(re.search(r"platform (\d)", track.findtext(f"{gpx}name")).group(1))
        stamps = [t.text for t in track.iter(f"{gpx}time")]
        by_platform.setdefault(platform, []).extend(
            datetime.fromisoformat(t.replace("Z", "+00:00")) for t in stamps
        )
    assert min(by_platform[2]).isoformat() == "2026-12-18T07:30:00+00:00"
    for stamps in by_platform.values():  # each platform's clock never runs backwards
        assert stamps == sorted(stamps)
    read = gpd.read_file(out / "route.gpx", layer="tracks")
    assert (
        len(read)
        == len(tracks)
        == summary["n_sessions"] + sum(s["transfer_m"] > 0 for s in summary["sessions"])
    )
    assert main(["verify", str(out / "plan.gpkg"), "--route", str(out / "route.gpx")]) == 0
    assert main(["verify", str(out / "plan.gpkg"), "--route", str(out / "route.kml")]) == 0


@pytest.mark.parametrize("limit", [36.0, 40.0])  # 36 m: two short ones join; 40 m: none fits
def test_short_sessions_join_a_neighbour_unless_none_fits(saved_untied, limit):
    from scipy.sparse.csgraph import connected_components, dijkstra

    from osm_kls import campaign
    from osm_kls.campaign import merging
    from osm_kls.engine import Engine
    from osm_kls.optimize import SolveOptions
    from osm_kls.survey import SessionRules

    single = saved_untied[0]  # the single tour of SMALL_BUILDING: 105.4 m
    graph, observes = single.graph, single.visibility.observes
    required = np.flatnonzero(single.segment_reason == "")
    shares = campaign.split_tour(single.route, graph, observes, required, SessionRules(limit))
    options = SolveOptions(time_limit=20, threads=1)
    tasks = [campaign.draft_problem(single.survey, s, options) for s in shares]
    tours = [
        campaign.session_tour(graph, share, task, campaign.solve_draft(task), limit)
        for share, task in zip(shares, tasks, strict=True)
    ]
    rules = SessionRules(limit=limit, setup_minutes=10.0, solve=options)  # 600 m of setup
    threshold = merging.short_threshold_m(rules.setup_m, limit)  # half the limit
    assert sum(route.length < threshold for route, _ in tours) >= 2  # short sessions to join
    kept, kept_tours, reasons = merging.merged_short_sessions(
        single.survey, list(shares), list(tours), rules, Engine()
    )
    assert len(kept) < len(shares) or any(reasons)
    lengths = np.array([route.length for route, _ in kept_tours])
    assert lengths.max() <= limit * (1 + 1e-9)
    _, part = connected_components(graph.adjacency, directed=False)
    for k, (route, _) in enumerate(kept_tours):
        if route.length >= threshold:
            assert reasons[k] == ""
            continue
        # kept short only when no session it can reach on foot fits with it in the limit
        assert reasons[k] in (merging.ALONE, merging.NO_FIT)
        reach = dijkstra(graph.adjacency, indices=np.unique(route.nodes), min_only=True)
        for j, (other, _) in enumerate(kept_tours):
            if j != k and part[other.start] == part[route.start]:
                gap = reach[other.nodes].min()
                assert route.length + other.length + 2 * gap > limit
    arcs = np.concatenate([route.arcs for route, _ in kept_tours])
    seen = np.asarray(observes[graph.arc_edge[arcs]].sum(axis=0)).ravel() > 0
    assert seen[required].all()
