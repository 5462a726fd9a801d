"""Exact parity separation: the most violated parity cut of brute force, valid, never cutting
off an optimum."""

from __future__ import annotations

import functools
import time
from itertools import combinations, product

import numpy as np
import pytest
import scipy.sparse as sp

from osm_kls.optimize import CandidateEdges, SolveOptions, build_problem, solve
from osm_kls.optimize.backend import Row
from osm_kls.optimize.edge_model import EdgeModel
from osm_kls.optimize.levers import Levers
from osm_kls.optimize.separation import Separator
from osm_kls.optimize.separation.oddcut import odd_cut_sets
from osm_kls.optimize.tolerances import VIOLATION

from .brute_force import brute_force_optimum
from .scenes import grid_problem

SCALE = 100_000
LIMIT = 1 - VIOLATION


def parity_sides(ends: np.ndarray, u: np.ndarray, d: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The smallest left-hand side of a parity cut on δ(W) for every node set W (rows of
    ``inside``): min over odd sets F of the copies of Σ_F (1 - c) + Σ_rest c, by a dynamic
    program over the copies on the parity of F (``inf`` where δ(W) is empty)."""
    crossing = inside[:, ends[:, 0]] != inside[:, ends[:, 1]]
    even, odd = np.zeros(len(inside)), np.full(len(inside), np.inf)
    for e, c in [*enumerate(u), *enumerate(d)]:
        taken = crossing[:, e]
        even[taken], odd[taken] = (
            np.minimum(even[taken] + c, odd[taken] + 1 - c),
            np.minimum(odd[taken] + c, even[taken] + 1 - c),
        )
    return odd


def every_node_set(n: int) -> np.ndarray:
    """Every node set but the empty one and the whole graph, as rows of node masks."""
    return (np.arange(1, 2**n - 1)[:, None] >> np.arange(n) & 1).astype(bool)


def random_values(rng: np.random.Generator, n_edges: int) -> tuple[np.ndarray, np.ndarray]:
    """Copies u >= d, many at 0, 1/2 and 1 as in LP solutions, some with u = d or u + d = 1."""
    u = rng.choice([0.0, 0.5, 1.0, np.nan], n_edges, p=[0.25, 0.2, 0.25, 0.3])
    u = np.where(np.isnan(u), rng.random(n_edges), u)
    d = np.where(rng.random(n_edges) < 0.4, 0.0, u * rng.choice([0.5, 1.0, np.nan], n_edges))
    d = np.where(np.isnan(d), u * rng.random(n_edges), d)
    d = np.where(rng.random(n_edges) < 0.15, np.minimum(u, 1 - u), d)
    return u, d


@pytest.mark.parametrize("seed", range(300))
def test_odd_cut_sets_hold_the_most_violated_parity_cut_of_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 10))
    ends = np.array([e for e in combinations(range(n), 2) if rng.random() < 0.45], dtype=np.int64)
    ends = ends.reshape(-1, 2)
    ends = np.where(rng.random((len(ends), 1)) < 0.5, ends, ends[:, ::-1])  # either end first
    u, d = random_values(rng, len(ends))
    least = parity_sides(ends, u, d, every_node_set(n)).min()
    sets = odd_cut_sets(n, ends, u, d, scale=SCALE, limit=LIMIT)
    found = parity_sides(ends, u, d, np.array(sets).reshape(-1, n))
    assert (found < LIMIT + 1e-4).all()  # each set carries a violated cut
    if least < LIMIT - 1e-4:
        assert found.min() == pytest.approx(least, abs=1e-4)


def even_tours(model: EdgeModel) -> np.ndarray:
    """Every integer choice of the copies (z_e in 0..2, u >= d) with even degrees, as values."""
    times = np.array(list(product(range(3), repeat=len(model.ends))))
    degree = np.zeros((len(times), model.problem.n_nodes), dtype=np.int64)
    for e, (i, j) in enumerate(model.ends):
        degree[:, i] += times[:, e]
        degree[:, j] += times[:, e]
    times = times[(degree % 2 == 0).all(axis=1)]
    values = np.zeros((len(times), model.model.num_cols))
    values[:, model.u_index] = times >= 1
    values[:, model.d_index] = times == 2
    return values


def is_parity_cut(row: Row, model: EdgeModel) -> bool:
    """Whether a row is Σ_F (1 - c) + Σ_rest c >= 1 over copies u, d (a parity cut)."""
    copies = np.isin(row.index, np.concatenate([model.u_index, model.d_index])).all()
    return bool(copies and row.rhs == 1 - np.count_nonzero(row.coef == -1))


@pytest.fixture(scope="module")
def grid() -> tuple[EdgeModel, np.ndarray]:
    """The edge model of a 3 x 3 grid and every even integer solution of its copies."""
    model = EdgeModel(grid_problem(3), seed=0, threads=1, relaxed=True)
    return model, even_tours(model)


@pytest.mark.parametrize("seed", range(20))
def test_exact_parity_cuts_are_violated_valid_and_as_deep_as_brute_force(grid, seed):
    model, tours = grid
    rng = np.random.default_rng(seed)
    u, d = random_values(rng, len(model.ends))
    values = np.zeros(model.model.num_cols)
    values[model.u_index], values[model.d_index] = u, d
    for node, edges in model.incident.items():
        values[model.y_index[node]] = u[edges].max()
    rows = [
        row
        for row in Separator(model, exact_parity=True).separate(values, integer=False)
        if is_parity_cut(row, model)
    ]
    assert all(row.violation(values) > VIOLATION for row in rows)
    for row in rows:  # no even integer solution violates a parity cut
        assert (tours[:, row.index] @ row.coef >= row.rhs - 1e-9).all()
    n = model.problem.n_nodes
    least = parity_sides(model.ends, u, d, every_node_set(n)).min()
    deepest = max((row.violation(values) for row in rows), default=0.0)
    assert deepest == pytest.approx(max(1 - least, 0.0), abs=1e-4)


def random_survey(seed: int) -> tuple[CandidateEdges, sp.csr_matrix]:
    """A ring of 7 nodes with 3 or 4 random chords; 4 segments, each seen from 1 to 3 edges."""
    rng = np.random.default_rng(seed)
    ring = [(v, (v + 1) % 7) for v in range(7)]
    chords = [e for e in combinations(range(7), 2) if e not in ring and (e[1] - e[0]) % 7 != 6]
    pick = rng.choice(len(chords), int(rng.integers(3, 5)), replace=False)
    edges = np.array(ring + [chords[k] for k in pick])
    weight = rng.integers(1, 6, len(edges)).astype(float)
    seen = [(int(e), s) for s in range(4) for e in rng.choice(len(edges), rng.integers(1, 4))]
    rows, cols = np.array(seen).T
    observes = sp.csr_matrix((np.ones(len(seen)), (rows, cols)), shape=(len(edges), 4))
    observes.data[:] = 1.0
    return CandidateEdges(7, edges, weight, weight), observes


@functools.cache
def survey_optimum(seed: int) -> float:
    """The brute-force optimum of a random survey (millions of arc sets: once per seed)."""
    candidates, observes = random_survey(seed)
    return brute_force_optimum(candidates.arcs, candidates.arc_edge, observes, candidates.weight)


@pytest.mark.parametrize("solver", ["cbc", "scip"])
@pytest.mark.parametrize(
    "seed", [0, *(pytest.param(seed, marks=pytest.mark.slow) for seed in range(1, 8))]
)
def test_the_milp_with_exact_parity_reaches_the_brute_force_optimum(seed, solver):
    candidates, observes = random_survey(seed)
    problem, _ = build_problem(candidates, observes)
    expected = survey_optimum(seed)
    result, _ = solve(
        problem, SolveOptions(solver=solver, time_limit=30, levers=Levers(exact_parity=True))
    )
    assert result.status == "optimal"
    assert result.objective == pytest.approx(expected, rel=1e-6)


def test_exact_parity_lifts_the_root_bound_where_stars_and_cutsets_miss_a_parity_cut():
    from osm_kls.optimize.root_lp import root_loop

    candidates, observes = random_survey(6)
    problem, _ = build_problem(candidates, observes)
    bounds = []
    for exact in (False, True):
        lp = EdgeModel(problem, seed=0, threads=1, solver="highs", relaxed=True)
        until = time.perf_counter() + 30
        bounds.append(root_loop(lp, Separator(lp, exact_parity=exact), until, lambda _: None))
    optimum = survey_optimum(6)
    assert bounds[0] + 1 < bounds[1] <= optimum + 1e-6
