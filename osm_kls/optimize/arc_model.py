"""The arc model of the ``flow`` formulation: one binary per arc, objective and eqs. 3, 6, 7, 8."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import mip
import numpy as np
from numpy.typing import NDArray

from .backend import Backend, backend
from .problem import SurveyProblem

__all__ = ["ArcModel", "arc_model"]


@dataclass
class ArcModel:
    """A python-mip model with one binary per candidate arc and the shared constraints."""

    backend: Backend
    model: mip.Model
    x: list[mip.Var]
    out_arcs: dict[int, list[int]] = field(default_factory=dict)
    in_arcs: dict[int, list[int]] = field(default_factory=dict)

    def start_values(self, arcs: NDArray[np.int64] | None) -> list[tuple[int, float]]:
        """(variable index, value) of every x for a tour (arc positions), if any."""
        if arcs is None:
            return []
        used = np.isin(np.arange(len(self.x)), arcs)
        return [(v.idx, float(u)) for v, u in zip(self.x, used, strict=True)]

    def chosen_arcs(self, values: NDArray[np.float64]) -> NDArray[np.int64]:
        """Positions of the arcs a solution (every variable by index) chooses."""
        return np.flatnonzero(values[[v.idx for v in self.x]] > 0.5)


def arc_model(
    problem: SurveyProblem, *, seed: int, threads: int, name: str, solver: str = "cbc"
) -> ArcModel:
    """Build x (eq. 2), the objective (eq. 3), coverage (6), balance (7) and tie points (8).

    With ``problem.root`` set, at least one arc must leave the root.
    """
    solver_backend = backend(solver)
    model = solver_backend.new_model(name, seed=seed, threads=threads)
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
    return ArcModel(solver_backend, model, x, out_arcs=dict(out_arcs), in_arcs=dict(in_arcs))
