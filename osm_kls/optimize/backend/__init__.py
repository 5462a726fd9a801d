"""One interface to the MILP solvers: python-mip (CBC, HiGHS) and SCIP.

Every model is built with python-mip, whatever the solver; :func:`backend` gives the solver's
:class:`~.interface.Backend`, and is the one place that tells the solvers apart:

- ``new_model(name, seed=, threads=)``: an empty model, with the solver's thread count;
- ``run(model, seconds, start=, lazy=, ...) -> Outcome``: a solve in which a solution counts only
  when ``lazy`` finds no row it violates. CBC and HiGHS (:mod:`._python_mip`) are never called
  back: the rows are added and the model solved again until none is violated. SCIP
  (:mod:`._scip`) solves a copy whose constraint handler asks ``lazy`` inside its tree;
- ``one_thread(model)``: small solves on one thread, where the solver can change its count.
"""

from __future__ import annotations

from ._python_mip import Cbc, Highs
from ._scip import Scip
from .interface import Backend, Lazy, Outcome, Progress, Resume, Row, Start

__all__ = [
    "SOLVERS",
    "Backend",
    "Lazy",
    "Outcome",
    "Progress",
    "Resume",
    "Row",
    "Start",
    "backend",
]

#: The backend of every solver name.
SOLVERS: dict[str, Backend] = {"cbc": Cbc(), "highs": Highs(), "scip": Scip()}


def backend(solver: str) -> Backend:
    """The backend of a solver: ``"cbc"``, ``"highs"`` or ``"scip"``."""
    return SOLVERS[solver]
