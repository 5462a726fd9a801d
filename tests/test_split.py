"""The exact split of a covering tour: never costlier than the first-fit split it replaced."""

from __future__ import annotations

import time

import numpy as np
import pyproj
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

import osm_kls
from osm_kls._errors import InfeasiblePlanError
from osm_kls.campaign import Draft, split_tour
from osm_kls.campaign.schedule import path_route
from osm_kls.campaign.split import (
    first_sightings,
    nearest_loops,
    single_segment_drafts,
)
from osm_kls.graphs import predecessor_path
from osm_kls.navgraph import NavGraph
from osm_kls.survey import SessionRules

from .conftest import CAMPUS, PBF


def greedy_split(route, graph, observes, required, limit, *, depot, overlap=True):
    """The split the exact one replaced (osm_kls 0.x ``split_tour``): each share ends at the
    last cut that fits, with overlap beginning where the one before ended when that fits."""
    first = first_sightings(route, graph, observes, required)
    tails, heads = route.nodes[:-1], route.nodes[1:]
    walked = np.concatenate([[0.0], np.cumsum(route.leg_length)])
    seeing = np.unique(first[first >= 0])
    if depot is not None:
        home, home_pred = dijkstra(graph.adjacency, indices=depot, return_predecessors=True)
    shares = []
    begin = int(seeing[0]) if len(seeing) else 0
    link = None
    position = 0
    while position < len(seeing):
        ends = seeing[position:]
        candidates = [begin if link is not None else int(ends[0]), int(ends[0])]
        for begin in dict.fromkeys(candidates):
            entry = int(tails[begin])
            if depot is not None:
                lead, back, back_pred = home[entry], home, home_pred
            else:
                lead = 0.0
                back, back_pred = dijkstra(graph.adjacency, indices=entry, return_predecessors=True)
            cost = lead + walked[ends + 1] - walked[begin] + back[heads[ends]]
            fits = np.flatnonzero(cost <= limit)
            if len(fits):
                break
            link = None
        if len(fits) == 0:
            shares += single_segment_drafts(graph, observes, required[first == ends[0]], depot)
            position += 1
            begin = int(ends[0]) + 1
            continue
        end = int(ends[fits[-1]])
        nodes = route.nodes[begin : end + 2].tolist()
        start = entry if depot is None else depot
        if depot is not None:
            nodes = predecessor_path(home_pred, entry)[:-1] + nodes
        nodes = nodes + predecessor_path(back_pred, int(heads[end]))[::-1][1:]
        segments = required[(first >= begin) & (first <= end)]
        shares.append(Draft(segments, np.array(nodes), start))
        position += int(fits[-1]) + 1
        begin = end + 1
        link = int(heads[end]) if overlap else None
    return shares


def grid_graph(size: int, spacing: float = 10.0) -> NavGraph:
    """A ``size`` x ``size`` grid of ``spacing`` m edges, without any scene."""
    node = np.arange(size * size).reshape(size, size)
    edges = np.concatenate(
        [
            np.column_stack([node[:, :-1].ravel(), node[:, 1:].ravel()]),
            np.column_stack([node[:-1, :].ravel(), node[1:, :].ravel()]),
        ]
    )
    ij = np.column_stack(np.divmod(np.arange(size * size), size))
    return NavGraph(
        xy=ij[:, ::-1] * spacing,
        lonlat=np.zeros((size * size, 2)),
        grid_ij=ij,
        edges=edges,
        angle_deg=0.0,
        spacing=spacing,
        crs=pyproj.CRS(32635),
    )


def random_tour(graph: NavGraph, steps: int, rng: np.random.Generator):
    """A random closed walk from the grid's centre: a random walk, then the shortest way back."""
    adjacency = graph.adjacency.tolil().rows
    start = graph.n_nodes // 2 + int(np.sqrt(graph.n_nodes)) // 2
    walk = [start]
    for _ in range(steps):
        walk.append(int(rng.choice(adjacency[walk[-1]])))
    _, pred = dijkstra(graph.adjacency, indices=start, return_predecessors=True)
    walk += predecessor_path(pred, walk[-1])[::-1][1:]
    return path_route(graph, walk)


def random_sight(graph: NavGraph, n_segments: int, rng: np.random.Generator) -> sp.csr_matrix:
    """Each segment seen from one random edge and from up to two edges next to it."""
    rows, cols = [], []
    for segment in range(n_segments):
        e = int(rng.integers(len(graph.edges)))
        near = np.flatnonzero((graph.edges == graph.edges[e, 0]).any(axis=1))
        for edge in {e, *rng.choice(near, size=min(2, len(near)), replace=False).tolist()}:
            rows.append(edge)
            cols.append(segment)
    data = np.ones(len(rows), dtype=bool)
    return sp.csr_matrix((data, (rows, cols)), shape=(len(graph.edges), n_segments))


def cost(graph: NavGraph, shares: list[Draft], setup_m: float) -> float:
    """The shares' closed walks, measured on the grid, plus the setup of each (m)."""
    return sum(
        float(np.hypot(*np.diff(graph.xy[s.nodes], axis=0).T).sum()) + setup_m for s in shares
    )


def check_shares(graph, observes, required, shares, limit, depot):
    """Every required segment in exactly one share; each closed, within the limit, seeing it."""
    owned = np.concatenate([s.segments for s in shares])
    assert sorted(owned.tolist()) == sorted(required.tolist())
    steps = np.sort(graph.edges, axis=1)
    edge_of = {(int(u), int(v)): e for e, (u, v) in enumerate(steps)}
    for share in shares:
        assert share.nodes[0] == share.nodes[-1] == share.start
        if depot is not None:
            assert share.start == depot
        assert cost(graph, [share], 0.0) <= limit * (1 + 1e-9)
        pairs = np.sort(np.column_stack([share.nodes[:-1], share.nodes[1:]]), axis=1)
        edges = [edge_of[(int(u), int(v))] for u, v in pairs]
        seen = np.asarray(observes[edges].sum(axis=0)).ravel() > 0
        assert seen[share.segments].all()


@pytest.mark.parametrize("seed", range(6))
def test_the_exact_split_of_a_random_tour_is_never_costlier_than_the_greedy(seed):
    rng = np.random.default_rng(seed)
    graph = grid_graph(14)
    route = random_tour(graph, int(rng.integers(40, 160)), rng)
    observes = random_sight(graph, 60, rng)
    walked = np.unique(graph.arc_edge[route.arcs])
    required = np.flatnonzero(np.asarray(observes[walked].sum(axis=0)).ravel() > 0)
    depot = int(route.start) if seed % 2 else None
    overlap = seed % 3 != 0
    setup_m = [0.0, 60.0, 300.0][seed % 3]
    need = nearest_loops(graph, observes, required, depot).max()
    for limit in (need, 1.5 * need, 4 * need, route.length):
        rules = SessionRules(limit, depot, overlap, setup_minutes=setup_m / 60)
        exact = split_tour(route, graph, observes, required, rules)
        greedy = greedy_split(route, graph, observes, required, limit, depot=depot, overlap=overlap)
        check_shares(graph, observes, required, exact, limit, depot)
        assert cost(graph, exact, setup_m) <= cost(graph, greedy, setup_m) + 1e-6


def test_a_50_km_tour_splits_in_seconds():
    rng = np.random.default_rng(7)
    graph = grid_graph(120)  # 1.2 km square of 10 m edges
    route = random_tour(graph, 5000, rng)
    observes = random_sight(graph, 3000, rng)
    walked = np.unique(graph.arc_edge[route.arcs])
    required = np.flatnonzero(np.asarray(observes[walked].sum(axis=0)).ravel() > 0)
    assert route.length >= 50_000
    began = time.perf_counter()
    shares = split_tour(route, graph, observes, required, SessionRules(1500.0, setup_minutes=10))
    seconds = time.perf_counter() - began
    check_shares(graph, observes, required, shares, 1500.0, None)
    assert seconds < 20, f"{seconds:.1f} s"


def test_a_limit_below_a_segments_loop_names_it():
    rng = np.random.default_rng(3)
    graph = grid_graph(8)
    route = random_tour(graph, 30, rng)
    observes = random_sight(graph, 20, rng)
    walked = np.unique(graph.arc_edge[route.arcs])
    required = np.flatnonzero(np.asarray(observes[walked].sum(axis=0)).ravel() > 0)
    with pytest.raises(InfeasiblePlanError, match="cannot be covered by a session of at most 15"):
        split_tour(route, graph, observes, required, SessionRules(15.0))


@pytest.fixture(scope="module")
def campus() -> osm_kls.Plan:
    """The bundled campus's covering tour on the paper's uniform 10 m grid."""
    config = osm_kls.PlanConfig(grid="uniform", time_limit=5, smooth=False)
    return osm_kls.plan(CAMPUS, source=PBF, config=config, progress=False)


# a plan of the real campus: the fast lane has the same check on random tours of a grid above
@pytest.mark.slow
@pytest.mark.parametrize("depot", [False, True])
@pytest.mark.parametrize("limit", [400.0, 700.0, 1500.0])
def test_the_exact_split_of_the_campus_tour_is_never_costlier_than_the_greedy(campus, limit, depot):
    graph, observes = campus.graph, campus.visibility.observes
    required = np.flatnonzero(campus.segment_reason == "")
    route = campus.route
    at = int(route.start) if depot else None
    if nearest_loops(graph, observes, required, at).max() > limit:
        pytest.skip("the limit is below some segment's loop from the depot")
    greedy = greedy_split(route, graph, observes, required, limit, depot=at)
    for setup_m in (0.0, 600.0):
        rules = SessionRules(limit, at, setup_minutes=setup_m / 60)
        exact = split_tour(route, graph, observes, required, rules)
        check_shares(graph, observes, required, exact, limit, at)
        assert cost(graph, exact, setup_m) <= cost(graph, greedy, setup_m) + 1e-6
