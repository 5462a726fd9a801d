"""What a formulation hands back."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class MilpResult:
    """Outcome of one solve.

    Attributes
    ----------
    status
        ``optimal``, ``feasible`` (a tour, optimality not proven), ``infeasible`` or
        ``no_solution`` (no tour within the time limit).
    arcs
        Positions (into the problem's arcs) of the selected arcs.
    objective, bound
        Objective of the tour and the best proven lower bound.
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
    n_vars: int
    n_constraints: int
    iterations: int = 1

    @property
    def gap(self) -> float:
        """Relative gap between objective and bound (0 when optimal)."""
        if self.status == "optimal":
            return 0.0
        if not math.isfinite(self.objective) or not math.isfinite(self.bound):
            return float("nan")
        return max(self.objective - self.bound, 0.0) / max(abs(self.objective), 1e-9)

    @property
    def has_tour(self) -> bool:
        """Whether a tour was found."""
        return self.status in ("optimal", "feasible")
