"""What every formulation shares: the arc variables, objective and eqs. 3, 6, 7, 8."""

from __future__ import annotations

import logging
import os
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import mip
import mip.cbc  # loaded here once, so every forked solver process inherits the bindings
import mip.highs  # instead of parsing their C headers again (0.6 s per solve)
import numpy as np
from numpy.typing import NDArray

from .problem import SurveyProblem

log = logging.getLogger(__name__)

STATUS_NAMES = {
    mip.OptimizationStatus.OPTIMAL: "optimal",
    mip.OptimizationStatus.FEASIBLE: "feasible",
    mip.OptimizationStatus.INFEASIBLE: "infeasible",
    mip.OptimizationStatus.INT_INFEASIBLE: "infeasible",
    mip.OptimizationStatus.NO_SOLUTION_FOUND: "no_solution",
}

#: Absolute gap (objective units) at which a tour counts as optimal: distinct grid tours differ
#: by at least ~0.05 m, so this never hides a shorter tour.
ABSOLUTE_GAP = 0.01
#: Most that the tie-breaking perturbation of the edge model's weights adds to any tour.
TIE_BREAK = ABSOLUTE_GAP / 2
#: Absolute gap at which the solvers stop: with the perturbation taken off the bound, the true
#: gap is then at most :data:`ABSOLUTE_GAP`.
SOLVER_ABSOLUTE_GAP = ABSOLUTE_GAP - TIE_BREAK
#: How far a solution may fall short of a row and still satisfy it (and how far it must stay
#: inside a cut for the cut to count as slack).
VIOLATION = 1e-4


@dataclass(frozen=True)
class Row:
    """A linear inequality Σ coef · var >= rhs over the model's variable indices."""

    index: NDArray[np.int64]
    coef: NDArray[np.float64]
    rhs: float

    def on(self, variables: Sequence[mip.Var]) -> mip.LinExpr:
        """The inequality over ``variables`` (the solver's own or a callback's copy)."""
        return mip.LinExpr(
            [variables[int(j)] for j in self.index],
            self.coef.tolist(),
            const=-self.rhs,
            sense=mip.GREATER_OR_EQUAL,
        )

    def violation(self, values: NDArray[np.float64]) -> float:
        """How far a solution falls short of the inequality (positive: violated)."""
        return self.rhs - float(self.coef @ values[self.index])


@dataclass
class ArcModel:
    """A python-mip model with one binary per candidate arc and the shared constraints."""

    model: mip.Model
    x: list[mip.Var]
    out_arcs: dict[int, list[int]] = field(default_factory=dict)
    in_arcs: dict[int, list[int]] = field(default_factory=dict)

    def selected(self) -> NDArray[np.int64]:
        """Positions of the arcs chosen in the model's current solution."""
        return np.flatnonzero(np.array([(v.x or 0.0) > 0.5 for v in self.x]))


#: python-mip's solver per solver name; a SCIP model is built on CBC and solved as a copy in
#: SCIP (:mod:`._scip`), python-mip having no SCIP interface.
SOLVERS = {"cbc": mip.CBC, "highs": mip.HIGHS, "scip": mip.CBC}


#: The thread count of every HiGHS model in this process (and its forked children).
_HIGHS_THREADS: list[int] = []


def _highs_threads(requested: int) -> int:
    """The first thread count HiGHS was given in this process, for every later model too.

    HiGHS runs one scheduler per process, made for the first count it is given; a model with
    another count then fails with "Unknown error" (seen with 2 threads for a covering tour and
    1 for its sessions, and in forked solver processes of a parent that ran HiGHS itself).
    """
    if not _HIGHS_THREADS:
        _HIGHS_THREADS.append(requested)
    return _HIGHS_THREADS[0]


def new_model(name: str, *, seed: int, threads: int | None, solver: str) -> mip.Model:
    """An empty minimisation model, quiet, seeded, on ``threads`` cores (0: all).

    ``threads=None`` leaves the solver's default: CBC then searches without threads, the one
    mode in which its constraint callbacks are safe (with `threads` set, even to 1, CBC switches
    to its threaded search, which aborted with heap corruption and then hung).
    """
    model = mip.Model(name=name, sense=mip.MINIMIZE, solver_name=SOLVERS[solver])
    model.verbose = 0
    model.seed = seed
    # 0 means all cores: CBC takes -1 for that, HiGHS a count
    if threads is not None:
        model.threads = threads if threads > 0 else (-1 if solver == "cbc" else os.cpu_count() or 1)
    if solver == "highs":
        model.threads = _highs_threads(model.threads)
    model.max_mip_gap_abs = SOLVER_ABSOLUTE_GAP
    return model


def arc_model(
    problem: SurveyProblem, *, seed: int, threads: int, name: str, solver: str = "cbc"
) -> ArcModel:
    """Build x (eq. 2), the objective (eq. 3), coverage (6), balance (7) and tie points (8).

    With ``problem.root`` set, at least one arc must leave the root.
    """
    model = new_model(name, seed=seed, threads=threads, solver=solver)
    x = [model.add_var(var_type=mip.BINARY, name=f"x_{a}") for a in range(problem.n_arcs)]
    model.objective = mip.xsum(float(w) * v for w, v in zip(problem.weight, x, strict=True))
    out_arcs: dict[int, list[int]] = defaultdict(list)
    in_arcs: dict[int, list[int]] = defaultdict(list)
    for a, (u, v) in enumerate(zip(problem.tail, problem.head, strict=True)):
        out_arcs[int(u)].append(a)
        in_arcs[int(v)].append(a)
    for row, arcs in zip(problem.cover_segments, problem.cover, strict=True):
        model.add_constr(mip.xsum(x[int(a)] for a in arcs) >= 1, name=f"cover_{row}")
    for node, leaving in out_arcs.items():
        model.add_constr(
            mip.xsum(x[a] for a in in_arcs[node]) == mip.xsum(x[a] for a in leaving),
            name=f"balance_{node}",
        )
    for node, m_t in problem.tie_nodes:
        model.add_constr(mip.xsum(x[a] for a in out_arcs[node]) >= m_t, name=f"tie_{node}")
    if problem.root is not None:
        model.add_constr(mip.xsum(x[a] for a in out_arcs[problem.root]) >= 1, name="root")
    return ArcModel(model=model, x=x, out_arcs=dict(out_arcs), in_arcs=dict(in_arcs))


def set_start(arc_model: ArcModel, arcs: NDArray[np.int64] | None) -> None:
    """Give the solver a feasible tour as its MIP start."""
    if arcs is not None and len(arcs):
        arc_model.model.start = [(arc_model.x[int(a)], 1.0) for a in arcs]
