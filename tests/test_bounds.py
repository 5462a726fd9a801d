"""A bound is a proof: no solve claims one above the optimum, however short its time limit.

The hedges scene on the 10 m grid has the proven optimum :data:`OPTIMUM` (``test_optimize``).
CBC stopped by its time limit before its search bounds anything reports COIN_DBL_MAX (1.8e308)
as its bound; taken as a proof, it made a 3 s solve of that scene "optimal" at 432.13 m.
"""

from __future__ import annotations

import contextlib
import multiprocessing
from multiprocessing.connection import Connection

import pytest

import osm_kls
from osm_kls.optimize import SolveOptions, SurveyProblem, greedy_tour, solve
from osm_kls.optimize.edge_model import EdgeModel
from osm_kls.optimize.tolerances import TIE_BREAK

from .conftest import HEDGES, PBF
from .scenes import real_problem

#: The shortest covering tour of the hedges scene on the 10 m grid (m), proven by the solver.
OPTIMUM = 420.4163


@pytest.fixture(scope="module")
def hedges_problem() -> SurveyProblem:
    return real_problem(osm_kls.load_scene(HEDGES, source=PBF), 10.0)


def _cut_short_bound(problem: SurveyProblem, seconds: float, reply: Connection) -> None:
    """In a child process: the bound of the edge model's CBC solve stopped after ``seconds``."""
    milp = EdgeModel(problem, seed=0, threads=1, solver="cbc")
    start = milp.start_values(greedy_tour(problem))
    reply.send(milp.backend.run(milp.model, seconds, start=start).bound)


@pytest.mark.parametrize("seconds", [1e-3, 0.05, 0.5])
def test_a_cbc_solve_cut_short_claims_no_bound_above_the_optimum(hedges_problem, seconds):
    # the edge model without cuts is a relaxation: its bound (of the tie-broken weights, which
    # add less than TIE_BREAK to a tour) is at most the optimum, whenever the solve stops.
    # CBC stopped this early has been seen to corrupt its heap and hang in its crash handler,
    # so each solve runs in a process of its own, as a plan's do (osm_kls.optimize._isolated):
    # a solve that dies claims no bound at all
    context = multiprocessing.get_context("fork")
    receive, reply = context.Pipe(duplex=False)
    child = context.Process(target=_cut_short_bound, args=(hedges_problem, seconds, reply))
    child.start()
    reply.close()
    bound = None
    if receive.poll(120):  # an answer, or the end of the pipe: the child died
        with contextlib.suppress(EOFError):
            bound = receive.recv()
    child.kill()
    child.join()
    if bound is None:
        pytest.xfail(f"CBC stopped after {seconds} s died (exit code {child.exitcode}): no bound")
    assert bound <= OPTIMUM + TIE_BREAK


@pytest.mark.slow
@pytest.mark.parametrize("time_limit", [2.0, 3.0, 4.0, 5.0])
def test_a_short_solve_is_optimal_only_at_the_optimum(hedges_problem, time_limit):
    # the final MILP of these solves gets a second or less, and how far CBC gets in it depends
    # on the machine's load: before the fix, the 3 s and 4 s solves stopped before CBC's root
    # in one run of this test (the tour of 432.13 m called optimal) and passed in the next
    result, _ = solve(hedges_problem, SolveOptions(time_limit=time_limit))
    assert result.bound <= OPTIMUM + 1e-6
    if result.status == "optimal":
        assert result.objective == pytest.approx(OPTIMUM, abs=1e-3)
