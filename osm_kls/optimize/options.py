"""How a survey problem is solved: one frozen, validated object that travels with every solve.

:class:`SolveOptions` holds what a solve is asked to do (formulation, solver, time limit, gap,
threads, seed and the levers of the ``cuts`` search); :attr:`osm_kls.PlanConfig.solve_options`
builds it from a plan's parameters, and validates them through it. What belongs to one call,
not to the options, stays an argument: the problem, a known tour to start from, the progress
callback (a campaign's sessions share one :class:`SolveOptions` and are solved on other
processes, where a callback of the caller does not travel).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal, get_args

from .._errors import InvalidConfigError
from .levers import DEFAULT_LEVERS, Levers

__all__ = ["DEFAULT_OPTIONS", "Formulation", "SolveOptions", "Solver"]

#: The connectivity models of the MILP (:data:`osm_kls.optimize.FORMULATIONS`).
Formulation = Literal["cuts", "flow"]
#: The MILP solvers (:mod:`osm_kls.optimize.backend`).
Solver = Literal["cbc", "highs", "scip"]


@dataclass(frozen=True, kw_only=True)
class SolveOptions:
    """How to solve a survey problem (:func:`osm_kls.optimize.solve`).

    Parameters
    ----------
    formulation
        ``"cuts"`` (the edge model with cuts added as the solve goes) or ``"flow"`` (the
        paper's single-commodity flow); the other is tried with the time left when it fails.
    solver
        ``"cbc"`` or ``"highs"`` (through python-mip), or ``"scip"`` (pyscipopt).
    time_limit
        Seconds for the whole solve, greedy tour included, > 0.
    mip_gap
        Relative gap at which the search stops, >= 0 (0: prove optimality).
    threads
        Solver threads, >= 0 (0: all cores).
    seed
        Solver random seed (a solve is deterministic for a given seed).
    levers
        Optional parts of the ``cuts`` search (:class:`.Levers`).

    Raises
    ------
    InvalidConfigError
        A value out of its range or an unknown name, named in the message.
    """

    formulation: Formulation = "cuts"
    solver: Solver = "cbc"
    time_limit: float = 600.0
    mip_gap: float = 0.0
    threads: int = 0
    seed: int = 0
    levers: Levers = DEFAULT_LEVERS

    def __post_init__(self) -> None:
        checks = (
            (
                self.formulation in get_args(Formulation),
                f"unknown formulation {self.formulation!r}",
            ),
            (self.solver in get_args(Solver), f"unknown solver {self.solver!r}"),
            (self.time_limit > 0, f"time_limit must be > 0, got {self.time_limit}"),
            (self.mip_gap >= 0, f"mip_gap must be >= 0, got {self.mip_gap}"),
            (self.threads >= 0, f"threads must be >= 0, got {self.threads}"),
        )
        failed = [message for ok, message in checks if not ok]
        if failed:
            raise InvalidConfigError(failed[0])

    def replace(self, **changes: Any) -> SolveOptions:
        """A copy with some options changed (validated again)."""
        return dataclasses.replace(self, **changes)


#: The options of a plain :func:`osm_kls.optimize.solve` call.
DEFAULT_OPTIONS = SolveOptions()
