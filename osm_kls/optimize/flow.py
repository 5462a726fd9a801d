"""The paper's formulation: connectivity by Shirabe's single-commodity flow (eqs. 9-13)."""

from __future__ import annotations

import time

import mip
import numpy as np
from numpy.typing import NDArray

from .arc_model import arc_model
from .backend import Progress
from .incumbent import IncumbentCallback
from .options import SolveOptions
from .problem import SurveyProblem
from .result import TOUR_STATUSES, MilpResult, tour_status


def solve_flow(
    problem: SurveyProblem,
    options: SolveOptions,
    *,
    start: NDArray[np.int64] | None = None,
    progress: Progress | None = None,
    incumbent: IncumbentCallback | None = None,
) -> MilpResult:
    """Solve the covering tour with the flow connectivity model.

    Every selected node injects one unit of flow that reaches the single sink over selected
    arcs. With a root (the start point) the sink is fixed there. ``options`` gives the time
    limit, gap, solver, threads and seed (the levers are the ``cuts`` search's). ``incumbent``
    is called with the solver's tour when it has one, before the result is built.
    """
    began = time.perf_counter()
    base = arc_model(
        problem,
        seed=options.seed,
        threads=options.threads,
        name="osm_kls_flow",
        solver=options.solver,
    )
    model, x = base.model, base.x
    nodes = [int(n) for n in problem.nodes if int(n) in base.out_arcs]
    big = len(nodes)
    f = [model.add_var(lb=0.0, name=f"f_{a}") for a in range(problem.n_arcs)]
    y = {n: model.add_var(var_type=mip.BINARY, name=f"y_{n}") for n in nodes}
    s = {n: model.add_var(var_type=mip.BINARY, name=f"s_{n}") for n in nodes}
    for a in range(problem.n_arcs):
        model.add_constr(f[a] <= (big - 1) * x[a])  # eq. 9
        model.add_constr(y[int(problem.head[a])] >= x[a])  # eq. 10
    model.add_constr(mip.xsum(s.values()) == 1)  # eq. 11
    for n in nodes:
        model.add_constr(s[n] <= y[n])  # eq. 12
        model.add_constr(  # eq. 13
            mip.xsum(f[a] for a in base.out_arcs[n]) - mip.xsum(f[a] for a in base.in_arcs[n])
            >= y[n] - big * s[n]
        )
    if problem.root is not None:
        model.add_constr(s[problem.root] == 1)
    model.max_mip_gap = options.mip_gap
    outcome = base.backend.run(
        model, options.time_limit, start=base.start_values(start), progress=progress
    )
    name, objective, bound = outcome.status, outcome.objective, outcome.bound
    arcs = None if outcome.values is None else base.chosen_arcs(outcome.values)
    if arcs is not None and name in TOUR_STATUSES:
        name = tour_status(objective, bound, options.mip_gap)
    if arcs is not None and incumbent is not None:
        incumbent(arcs, float(problem.weight[arcs].sum()), bound)
    return MilpResult(
        status=name,
        arcs=arcs if arcs is not None else np.zeros(0, np.int64),
        objective=objective,
        bound=bound,
        seconds=time.perf_counter() - began,
        formulation="flow",
        found_by="flow",
        n_vars=model.num_cols,
        n_constraints=model.num_rows,
    )
