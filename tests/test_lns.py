"""The window search (large-neighbourhood search) of the cuts formulation improves tours."""

from __future__ import annotations

import math

import numpy as np
import pytest

import osm_kls
from osm_kls.optimize import Levers, SolveOptions, greedy_tour, solve
from osm_kls.optimize.edge_model import EdgeModel
from osm_kls.optimize.incumbent import Record
from osm_kls.optimize.problem import ArcArray, SurveyProblem, arcs_for_passes
from osm_kls.optimize.root_lp import root_loop
from osm_kls.optimize.separation import Separator
from osm_kls.optimize.tours import lns

from .conftest import HEDGES, PBF
from .scenes import real_problem
from .test_optimize import assert_closed_covering_tour, raw_optimum, tiny, tiny_problem

__all__ = ["tiny"]  # the ring scenes of test_optimize, used here as a fixture

#: The optimum of the hedges scene at 10 m (length), proven in test_optimize.
HEDGES_OPTIMUM = 420.4163


@pytest.fixture(scope="module")
def hedges() -> SurveyProblem:
    return real_problem(osm_kls.load_scene(HEDGES, source=PBF), 10.0)


def cut_model(problem: SurveyProblem) -> tuple[EdgeModel, Separator]:
    """The MILP that ``solve_cuts`` hands to the window search: the edge model with the cuts
    of the root LP loop (run until no cut is violated or the bound stalls)."""
    lp = EdgeModel(problem, seed=0, threads=1, solver="highs", relaxed=True)
    root_loop(lp, Separator(lp), math.inf, lambda message: None)
    milp = EdgeModel(problem, seed=0, threads=1)
    milp.add(lp.cut_rows)
    return milp, Separator(milp)


def searched(
    problem: SurveyProblem, start: ArcArray, *, radius: float | None, windows: int
) -> tuple[ArcArray, list[str], list[float]]:
    """The window search from ``start``, stopped after ``windows`` windows: the tour, the
    progress lines and the objective of every tour offered."""
    milp, separator = cut_model(problem)
    lines: list[str] = []
    offered: list[float] = []
    record = Record(
        problem.weight,
        start=start,
        incumbent=lambda arcs, objective, bound: offered.append(objective),
    )
    stop = lns.Windows(until=math.inf, radius=radius, done=lambda: len(lines) >= windows)
    lns.window_search(milp, separator, record, stop, progress=lines.append)
    assert record.arcs is not None
    return record.arcs, lines, offered


@pytest.fixture(autouse=True)
def _windows_never_cut_short(monkeypatch: pytest.MonkeyPatch) -> None:
    # the search is deterministic while no time limit cuts a window short; on a loaded machine
    # the default of a few seconds might
    monkeypatch.setattr(lns, "WINDOW_SECONDS", 300.0)


def test_windows_improve_the_greedy_tour_to_the_optimum_of_a_real_scene(hedges):
    start = greedy_tour(hedges)
    before = float(hedges.weight[start].sum())
    tour, lines, offered = searched(hedges, start, radius=30.0, windows=25)
    assert_closed_covering_tour(hedges, tour)
    assert np.array_equal(
        tour, arcs_for_passes(hedges, np.isin(hedges.edge_arcs, tour).sum(axis=1))
    )
    # small windows along the tour reach the optimum, which the greedy tour misses by 14 %
    assert before > 1.1 * HEDGES_OPTIMUM
    assert hedges.weight[tour].sum() == pytest.approx(HEDGES_OPTIMUM, abs=1e-3)
    assert len(lines) == 25
    assert lines[0].startswith("LNS: window 1, radius 30 m, ")
    # every better tour was offered, each cheaper than the one before
    assert len(offered) >= 2
    assert offered == sorted(offered, reverse=True)
    assert offered[0] < before
    assert offered[-1] == pytest.approx(hedges.weight[tour].sum())


def test_the_window_search_gives_the_same_tour_every_run(hedges):
    start = greedy_tour(hedges)
    first, first_lines, _ = searched(hedges, start, radius=20.0, windows=12)
    second, second_lines, _ = searched(hedges, start, radius=20.0, windows=12)
    assert np.array_equal(first, second)
    assert first_lines == second_lines
    assert hedges.weight[first].sum() <= hedges.weight[start].sum()


def test_the_windows_grow_after_each_sweep_without_improvement_up_to_a_quarter_of_the_graph(hedges):
    from osm_kls.optimize.tours.lns import LARGEST_WINDOW

    start = greedy_tour(hedges)
    optimum, _, _ = searched(hedges, start, radius=30.0, windows=25)
    # from the optimum no window improves: every sweep is wider than the one before, until a
    # window frees a quarter of the edges, which ends the search (the MILP over all of them is next)
    tour, lines, offered = searched(hedges, optimum, radius=30.0, windows=1000)
    assert offered == []
    assert np.array_equal(tour, optimum)
    radii = [float(line.split("radius ")[1].split(" m")[0]) for line in lines]
    assert radii == sorted(radii)
    assert sorted(set(radii)) == [round(30.0 * 1.5**k) for k in range(len(set(radii)))]
    assert len(set(radii)) >= 3
    free = [int(line.split(", ")[2].split(" free")[0]) for line in lines]
    assert free[-1] >= LARGEST_WINDOW * len(hedges.edge_arcs)
    assert all(n < LARGEST_WINDOW * len(hedges.edge_arcs) for n in free[:-1])


def test_a_window_over_the_whole_graph_gives_the_brute_force_optimum(tiny):
    graph, vis = tiny
    problem = tiny_problem(graph, vis, "length")
    every_edge_both_ways = np.arange(problem.n_arcs)
    tour, lines, _ = searched(problem, every_edge_both_ways, radius=1e6, windows=10)
    assert len(lines) == 1  # the first window held every edge: the search ended there
    assert f"{len(problem.edge_arcs)} free edges" in lines[0]
    assert_closed_covering_tour(problem, tour)
    assert problem.weight[tour].sum() == pytest.approx(raw_optimum(graph, vis, "length"))
    assert problem.weight[tour].sum() < problem.weight[every_edge_both_ways].sum()


@pytest.mark.slow
def test_solve_runs_the_window_search_with_the_lns_lever(campus_scene):
    problem = real_problem(campus_scene, 10.0)
    messages: list[str] = []
    result, greedy = solve(
        problem, SolveOptions(time_limit=20, levers=Levers(lns=True)), progress=messages.append
    )
    windows = [m for m in messages if m.startswith("LNS: window")]
    assert windows and windows[0].startswith("LNS: window 1, radius 40 m, ")
    assert any(m.startswith("LNS: done, objective") for m in messages)
    assert_closed_covering_tour(problem, result.arcs)
    assert result.objective <= problem.weight[greedy].sum()
    assert result.objective == pytest.approx(problem.weight[result.arcs].sum())
