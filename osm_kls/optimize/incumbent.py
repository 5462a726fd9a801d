"""The incumbent record: the best tour of a search, who found it, and the best bound proven.

One :class:`Record` keeps the best tour wherever tours compete: the entry point
(:func:`osm_kls.optimize.solve`) over the greedy tour, the caller's start and every tour a
formulation's process reports; the ``cuts`` driver over its phases, the window search among
them. A tour replaces the incumbent only when it is cheaper by more than :data:`SAME`, so the
same tour summed in another order never counts as a better one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .problem import ArcArray
from .tolerances import ABSOLUTE_GAP

__all__ = ["SAME", "Incumbent", "IncumbentCallback", "Record"]

#: Objectives closer than this are the same (summation noise).
SAME = 1e-9

#: What a formulation calls with every better tour it finds: its arcs, its objective and the
#: best lower bound known at that moment.
IncumbentCallback = Callable[[NDArray[np.int64], float, float], None]


@dataclass(frozen=True)
class Incumbent:
    """A tour the solver found: arcs, objective and the best bound known when it was found."""

    arcs: NDArray[np.int64]
    objective: float
    bound: float


class Record:
    """The best tour so far (with who found it) and the best proven lower bound.

    Parameters
    ----------
    weight
        Objective weight of every arc of the problem (a tour's objective is their sum).
    mip_gap
        Relative gap at which the best tour counts as proven (:meth:`proven`).
    start
        A known tour, the incumbent from the start (not reported).
    incumbent
        Called with every tour that becomes the incumbent (not with ``start``).
    """

    def __init__(
        self,
        weight: NDArray[np.float64],
        *,
        mip_gap: float = 0.0,
        start: ArcArray | None = None,
        incumbent: IncumbentCallback | None = None,
    ) -> None:
        self.weight = weight
        self.mip_gap = mip_gap
        self.incumbent = incumbent
        self.best: Incumbent | None = None
        self.found_by = ""
        self.bound = -math.inf
        if start is not None:
            self.best = Incumbent(start, float(weight[start].sum()), self.bound)

    @property
    def arcs(self) -> ArcArray | None:
        """Arcs of the best tour (``None`` before the first)."""
        return None if self.best is None else self.best.arcs

    @property
    def objective(self) -> float:
        """Objective of the best tour (``inf`` before the first)."""
        return math.inf if self.best is None else self.best.objective

    def offer(self, arcs: ArcArray | None, found_by: str = "") -> bool:
        """Make the tour the incumbent if it is cheaper; return whether it was."""
        if arcs is None:
            return False
        return self.take(Incumbent(arcs, float(self.weight[arcs].sum()), self.bound), found_by)

    def take(self, incumbent: Incumbent, found_by: str = "") -> bool:
        """Take a tour reported with its objective and bound; return whether it became the best."""
        self.raise_bound(incumbent.bound)
        if incumbent.objective >= self.objective - SAME:
            return False
        self.best, self.found_by = incumbent, found_by
        if self.incumbent is not None:
            self.incumbent(incumbent.arcs, incumbent.objective, self.bound)
        return True

    def raise_bound(self, bound: float) -> None:
        """Take a proven lower bound (of the true objective) into account."""
        self.bound = max(self.bound, bound)

    def proven(self) -> bool:
        """Whether the bound proves the best tour optimal (within the requested gap)."""
        if self.best is None:
            return False
        gap = max(self.mip_gap * abs(self.best.objective), ABSOLUTE_GAP)
        return self.best.objective - self.bound <= gap
