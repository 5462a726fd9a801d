"""Shared fixtures: the bundled real OSM data, its areas, and a local Overpass server."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import box

import osm_kls

DATA = Path(__file__).resolve().parent.parent / "data"
PBF = DATA / "helsinki.osm.pbf"
XML = DATA / "kaisaniemi.osm"

CAMPUS = (24.94459, 60.17498, 24.94991, 60.17641)
TREES = (24.94721, 60.17358, 24.94982, 60.17497)
HEDGES = (24.94054, 60.17635, 24.94316, 60.17774)
# the dense block: shared-wall blocks with courtyards (24.93736,60.17540,24.93989,60.17814, the
# first choice, holds only 8 detached buildings in the bundled extract)
DENSE = (24.93600, 60.16700, 24.93950, 60.16900)
CAMPUS_PLACE = "Kaisaniemi botanic garden test campus"


#: Fixtures that plan or solve a real area (seconds to minutes each): their tests are slow
#: (``make test`` runs them, ``make test-fast`` does not).
PLANNING_FIXTURES = frozenset(
    {
        "saved",
        "saved_untied",
        "saved_campaign",
        "saved_depot_campaign",
        "small_plans",
        "campaign",
        "hedges",
        "hedges_problem",
    }
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``slow`` every test that uses a fixture of :data:`PLANNING_FIXTURES`."""
    for item in items:
        if PLANNING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def campus_scene() -> osm_kls.Scene:
    return osm_kls.load_scene(CAMPUS, source=PBF)


# one small building of the campus: a plan in about a second
SMALL_BUILDING = (24.944882, 60.175795, 24.944982, 60.175855)


@pytest.fixture(scope="session")
def saved_untied(tmp_path_factory: pytest.TempPathFactory) -> tuple[osm_kls.Plan, Path]:
    """A plan of :data:`SMALL_BUILDING` without tie points (empty ``tie_points``), saved."""
    plan = osm_kls.plan(SMALL_BUILDING, source=PBF, progress=False)
    return plan, plan.save(tmp_path_factory.mktemp("out") / "plan")


@pytest.fixture(scope="session")
def saved(
    saved_untied: tuple[osm_kls.Plan, Path], tmp_path_factory: pytest.TempPathFactory
) -> tuple[osm_kls.Plan, Path]:
    """The same scene with a tie point (passed twice) next to the start, saved.

    Stopped within 5 % of its bound: the tour (122.4 m) comes from the root LP in under a second,
    its proof took CBC 10-30 s more, and what reads this plan checks the outputs, not the proof.
    """
    first = saved_untied[0]
    graph = first.graph
    spare = np.setdiff1d(np.arange(graph.n_nodes), first.route.nodes)
    tie = graph.lonlat[
        spare[np.argmin(np.hypot(*(graph.xy[spare] - graph.xy[first.route.start]).T))]
    ]
    plan = osm_kls.plan(
        first.scene,
        config=osm_kls.PlanConfig(tie_points=((*tie, 2),), time_limit=60, mip_gap=0.05),
        progress=False,
    )
    return plan, plan.save(tmp_path_factory.mktemp("out") / "plan")


@pytest.fixture(scope="session")
def local_osm_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A local Overpass + Nominatim on 127.0.0.1 serving the bundled XML extract."""
    import osmnx

    from .overpass_server import LocalOsmServer

    saved = {
        name: getattr(osmnx.settings, name)
        for name in (
            "overpass_url",
            "nominatim_url",
            "cache_folder",
            "use_cache",
            "requests_timeout",
        )
    }
    with LocalOsmServer(XML, {CAMPUS_PLACE: box(*CAMPUS)}) as server:
        osmnx.settings.overpass_url = server.url + "/api"
        osmnx.settings.nominatim_url = server.url + "/nominatim"
        osmnx.settings.cache_folder = str(tmp_path_factory.mktemp("osmnx_cache"))
        osmnx.settings.requests_timeout = 30
        try:
            yield server.url
        finally:
            for name, value in saved.items():
                setattr(osmnx.settings, name, value)


@pytest.fixture(scope="session")
def saved_campaign(
    saved_untied: tuple[osm_kls.Plan, Path], tmp_path_factory: pytest.TempPathFactory
) -> tuple[osm_kls.Plan, Path]:
    """:data:`SMALL_BUILDING` as a campaign of sessions of at most half its tour on 2
    platforms (4 sessions, no depot), solved in process, saved.

    Every solve stops within 5 % of its bound (the single tour's proof took the whole 20 s, one
    session's too): the outputs of a campaign are checked, not the proofs.
    """
    first = saved_untied[0]
    config = osm_kls.PlanConfig(
        time_limit=20,
        mip_gap=0.05,
        max_session_length=first.length_m / 2,
        platforms=2,
        scheduler="in-process",
    )
    plan = osm_kls.plan(first.scene, config=config, progress=False)
    return plan, plan.save(tmp_path_factory.mktemp("out") / "campaign")
