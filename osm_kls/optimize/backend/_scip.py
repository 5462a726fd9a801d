"""SCIP as the MILP solver of a python-mip model, with constraints enforced lazily in its tree.

python-mip speaks to CBC and HiGHS only, so the model is built on CBC and copied into SCIP
(pyscipopt) row by row. Inequalities that are too many to state, such as the cutsets of
:mod:`..separation`, come from a ``lazy`` function: SCIP asks it about every integer solution
of its LP relaxation and every candidate tour of its heuristics, and adds what it returns as
constraints. Because SCIP only learns of those inequalities one by one, its dual reductions
(which would assume the stated rows are all there is) are switched off.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from typing import Any

import mip
import numpy as np
import pyscipopt
from numpy.typing import NDArray

from ..tolerances import SOLVER_ABSOLUTE_GAP
from ._python_mip import python_mip_model
from .interface import Backend, Lazy, Outcome, Progress, Request, Row

__all__ = ["Scip"]

_TYPES = {mip.BINARY: "B", mip.INTEGER: "I", mip.CONTINUOUS: "C"}
#: Seconds between two progress reports during the search.
_REPORT_EVERY = 5.0


class Scip(Backend):
    """SCIP on a copy of the model, ``lazy`` and ``separate`` called back inside its tree."""

    name = "scip"

    def new_model(self, name: str, *, seed: int, threads: int) -> mip.Model:
        """The model is built on python-mip's CBC and copied at each run (threads unused)."""
        return python_mip_model(name, seed=seed, solver_name=mip.CBC)

    def _run(self, model: mip.Model, seconds: float, request: Request) -> Outcome:
        """One SCIP solve of a copy of ``model``, with the model's relative gap and seed.

        ``separate`` is used with ``lazy`` only; ``resume`` is called once, with the best
        solution (which ``lazy`` accepted).
        """
        outcome = _solve(model, seconds, request)
        if request.resume is not None and outcome.values is not None:
            request.resume(outcome, [])
        return outcome

    @contextlib.contextmanager
    def one_thread(self, model: mip.Model) -> Iterator[None]:
        yield  # SCIP solves a copy that takes no thread count from the model


def _solve(model: mip.Model, seconds: float, request: Request) -> Outcome:
    """Solve a copy of ``model`` on SCIP, as :meth:`Scip.run` is asked."""
    lazy, separate, progress = request.lazy, request.separate, request.progress
    scip, columns = _copy(model)
    handler = None
    scip.setParam("limits/time", max(seconds, 1.0))
    scip.setParam("limits/gap", model.max_mip_gap)
    scip.setParam("limits/absgap", SOLVER_ABSOLUTE_GAP)
    scip.setParam("randomization/randomseedshift", model.seed)
    # SCIP's primal heuristics at their default effort call ``lazy`` (Python) for every
    # candidate; at "fast" the bench's trees 10 m length was proven in 11 s instead of 22 s
    # (one run each), and with heuristics off hedges 7.5 m length ended 3 % worse
    scip.setHeuristics(pyscipopt.SCIP_PARAMSETTING.FAST)
    # the covering rows and cutsets become knapsack rows, whose cover separation took 6.5 s of
    # the 17 s that SCIP spent on the root of trees 10 m length, and Gomory cuts another 2.6 s;
    # without both it was proven in 2.4 s (campus 10 m vrf: 15.0 -> 12.6 s; one run each)
    scip.setParam("constraints/knapsack/sepafreq", -1)
    scip.setParam("separating/gomory/freq", -1)
    if lazy is not None:
        scip.setParam("misc/allowstrongdualreds", False)
        scip.setParam("misc/allowweakdualreds", False)
        handler = _LazyRows(columns, lazy, separate)
        scip.includeConshdlr(
            handler,
            "osm_kls_lazy",
            "rows of the model found lazily",
            chckpriority=-10,
            enfopriority=-10,
            sepapriority=-10,
            sepafreq=1 if separate is not None else -1,
        )
        scip.addPyCons(scip.createCons(handler, "lazy_rows"))
    if progress is not None:
        scip.includeEventhdlr(_Reporter(progress), "osm_kls_progress", "progress reports")
    if start := request.start:
        # a value for every variable is a solution; fewer are completed by SCIP's heuristics
        complete = len({index for index, _ in start}) == len(columns)
        solution = scip.createSol() if complete else scip.createPartialSol()
        for index, value in start:
            scip.setSolVal(solution, columns[index], value)
        scip.addSol(solution)
    try:
        scip.optimize()
    except Exception as exc:  # SCIP reports a failing callback only as "unspecified error"
        if handler is not None and handler.error is not None:
            raise handler.error from exc
        raise
    status = scip.getStatus()
    found = scip.getNSols() > 0
    values = None
    if found:
        best = scip.getBestSol()
        values = np.array([scip.getSolVal(best, x) for x in columns])
    if status in ("optimal", "gaplimit"):
        name = "optimal"
    elif status == "infeasible":
        name = "infeasible"
    else:
        name = "feasible" if found else "no_solution"
    return Outcome(
        status=name,
        values=values,
        objective=float(scip.getPrimalbound()) if found else float("nan"),
        bound=float(scip.getDualbound()),
    )


def _copy(model: mip.Model) -> tuple[pyscipopt.Model, list[Any]]:
    """The model's variables, objective and rows in a new, quiet SCIP model."""
    scip = pyscipopt.Model(model.name)
    scip.hideOutput()
    columns = [
        scip.addVar(name=v.name, vtype=_TYPES[v.var_type], lb=v.lb, ub=v.ub, obj=v.obj)
        for v in model.vars
    ]
    for constr in model.constrs:
        expr = constr.expr
        lhs = pyscipopt.quicksum(c * columns[v.idx] for v, c in expr.expr.items())
        rhs = -float(expr.const)
        if expr.sense == mip.EQUAL:
            scip.addCons(lhs == rhs)
        elif expr.sense == mip.LESS_OR_EQUAL:
            scip.addCons(lhs <= rhs)
        else:
            scip.addCons(lhs >= rhs)
    return scip, columns


class _LazyRows(pyscipopt.Conshdlr):
    """Checks solutions with ``lazy`` and adds the rows it returns."""

    def __init__(self, columns: list[Any], lazy: Lazy, separate: Lazy | None) -> None:
        self.columns = columns
        self.lazy = lazy
        self.separate = separate
        self.error: Exception | None = None

    def _values(self, solution: Any) -> NDArray[np.float64]:
        return np.array([self.model.getSolVal(solution, x) for x in self.columns])

    def _rows(self, solution: Any, function: Lazy | None = None) -> list[Row]:
        """Rows from ``lazy`` (or ``function``) for a solution (``None``: the LP's)."""
        try:
            return (function or self.lazy)(self._values(solution))
        except Exception as exc:
            self.error = exc  # re-raised after SCIP stops (see _solve)
            raise

    def conscheck(
        self, constraints, solution, checkintegrality, checklprows, printreason, completely
    ):
        return {
            "result": pyscipopt.SCIP_RESULT.INFEASIBLE
            if self._rows(solution)
            else pyscipopt.SCIP_RESULT.FEASIBLE
        }

    def consenfolp(self, constraints, nusefulconss, solinfeasible):
        return {"result": self._enforce()}

    def consenfops(self, constraints, nusefulconss, solinfeasible, objinfeasible):
        return {"result": self._enforce()}

    def conssepalp(self, constraints, nusefulconss):
        if self.separate is None:
            return {"result": pyscipopt.SCIP_RESULT.DIDNOTRUN}
        rows = self._rows(None, self.separate)
        self._add(rows)
        return {
            "result": pyscipopt.SCIP_RESULT.CONSADDED if rows else pyscipopt.SCIP_RESULT.DIDNOTFIND
        }

    def conslock(self, constraint, locktype, nlockspos, nlocksneg):
        pass  # the rows are not known in advance; dual reductions are off instead

    def _add(self, rows: list[Row]) -> None:
        for row in rows:
            expr = pyscipopt.quicksum(
                float(c) * self.columns[int(j)] for j, c in zip(row.index, row.coef, strict=True)
            )
            self.model.addCons(expr >= row.rhs)

    def _enforce(self) -> Any:
        rows = self._rows(None)
        self._add(rows)
        return pyscipopt.SCIP_RESULT.CONSADDED if rows else pyscipopt.SCIP_RESULT.FEASIBLE


class _Reporter(pyscipopt.Eventhdlr):
    """Reports incumbent, bound and nodes on every new incumbent and every few seconds."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.reported = -float("inf")

    def eventinit(self) -> None:
        self.model.catchEvent(pyscipopt.SCIP_EVENTTYPE.BESTSOLFOUND, self)
        self.model.catchEvent(pyscipopt.SCIP_EVENTTYPE.NODESOLVED, self)

    def eventexec(self, event: Any) -> None:
        now = time.perf_counter()
        new_incumbent = event.getType() == pyscipopt.SCIP_EVENTTYPE.BESTSOLFOUND
        scip = self.model
        if scip.isInfinity(abs(scip.getPrimalbound())) or (
            not new_incumbent and now - self.reported < _REPORT_EVERY
        ):
            return
        self.reported = now
        self.progress(
            f"SCIP: incumbent {scip.getPrimalbound():.4f}, bound {scip.getDualbound():.4f}, "
            f"{scip.getNNodes()} nodes"
        )
