"""What a formulation hands back, and what its status means."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .tolerances import ABSOLUTE_GAP

__all__ = ["TOUR_STATUSES", "MilpResult", "relative_gap", "tour_status"]

#: Statuses of a result that holds a tour.
TOUR_STATUSES = ("optimal", "within_gap", "feasible")


def relative_gap(objective: float, bound: float) -> float:
    """``(objective - bound) / |objective|``, at least 0; NaN when either is not finite."""
    if not math.isfinite(objective) or not math.isfinite(bound):
        return float("nan")
    return max(objective - bound, 0.0) / max(abs(objective), 1e-9)


def tour_status(objective: float, bound: float, mip_gap: float) -> str:
    """What a tour of ``objective`` with a proven ``bound`` is, from the numbers alone.

    ``optimal`` when the bound is within :data:`~.tolerances.ABSOLUTE_GAP` of the objective,
    ``within_gap`` when the relative gap is at most a positive ``mip_gap`` (the solve stopped
    there by request), else ``feasible``. A solver's own word is not taken: a solve that stops
    at its relative gap tolerance calls itself optimal.
    """
    if math.isfinite(bound) and objective - bound <= ABSOLUTE_GAP * (1 + 1e-9):
        return "optimal"
    if mip_gap > 0 and relative_gap(objective, bound) <= mip_gap:
        return "within_gap"
    return "feasible"


@dataclass(frozen=True)
class MilpResult:
    """Outcome of one solve.

    Attributes
    ----------
    status
        ``optimal`` (the bound is within the absolute tolerance of the objective),
        ``within_gap`` (within the requested relative ``mip_gap``), ``feasible`` (a tour, with
        the gap :attr:`gap`), ``infeasible`` or ``no_solution`` (no tour within the time limit);
        see :func:`tour_status`.
    arcs
        Positions (into the problem's arcs) of the selected arcs.
    objective, bound
        Objective of the tour and the best proven lower bound.
    formulation
        The formulation whose solve this is (``cuts`` or ``flow``; when every formulation
        failed, the one asked for): ``n_vars`` and ``n_constraints`` are the size of its model
        (0 when no solve returned).
    found_by
        Who found the tour: a formulation, ``greedy`` (the greedy warm start) or ``start`` (the
        caller's tour), the first to find it or one as cheap.
    iterations
        MILP solves run (``cuts`` re-solves until the chosen edges connect; 0 when the root LP
        already proved the tour optimal).
    """

    status: str
    arcs: NDArray[np.int64]
    objective: float
    bound: float
    seconds: float
    formulation: str
    found_by: str
    n_vars: int
    n_constraints: int
    iterations: int = 1

    @property
    def gap(self) -> float:
        """Relative gap between objective and bound, whatever the status (NaN if unknown)."""
        return relative_gap(self.objective, self.bound)

    @property
    def has_tour(self) -> bool:
        """Whether a tour was found."""
        return self.status in TOUR_STATUSES
