"""Reduced-cost fixing: edges that no tour cheaper than the incumbent walks, read off an LP.

Let the relaxed edge model (:mod:`.edge_model`, with any valid cuts) have an optimal solution
of value ``z`` with reduced costs ``r``. LP duality gives, for every tour ``x`` (a feasible
point of that LP)::

    c·x >= z + Σ_{j at 0} r_j x_j + Σ_{j at 1} r_j (x_j - 1) >= z + r_j x_j   for each j at 0

since ``r_j >= 0`` at the lower bound and ``<= 0`` at the upper one. So a tour that walks an
edge whose first pass ``u_e`` is at 0 in the LP costs at least ``z + r_e`` in the model's
tie-broken weights, and more than ``z + r_e - TIE_BREAK`` in the true ones. Where that is
above the incumbent, no tour as cheap as the incumbent walks ``e``, and closing ``e`` keeps
every optimum; the same holds for a second pass ``d_e``. Edges the incumbent walks stay open,
so it remains a feasible start, and the bound of the smaller model is a bound of the whole one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .edge_model import EdgeModel
from .problem import ArcArray
from .tolerances import TIE_BREAK

__all__ = ["closable_passes"]

#: Allowance (objective units) for the LP solver's tolerances on z and r.
_MARGIN = 1e-6
#: A variable counts as at its lower bound 0 below this LP value.
_AT_ZERO = 1e-9


def closable_passes(
    lp: EdgeModel,
    values: NDArray[np.float64],
    reduced: NDArray[np.float64],
    lp_value: float,
    tour: ArcArray,
    tour_value: float,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The edges no tour cheaper than ``tour`` walks, and those it walks at most once.

    Parameters
    ----------
    lp
        The relaxed edge model, solved to optimality.
    values, reduced, lp_value
        Its solution, reduced costs (by variable index) and objective value.
    tour, tour_value
        The incumbent (directed arcs) and its true objective.

    Returns
    -------
    first, second
        Per edge: its first pass can be closed; its second pass can be closed.
    """
    passes = lp.tour_passes(tour)
    excess = lp_value - TIE_BREAK - _MARGIN - tour_value

    def closable(index: NDArray[np.int64]) -> NDArray[np.bool_]:
        return (values[index] < _AT_ZERO) & (reduced[index] + excess > 0)

    return closable(lp.u_index) & (passes == 0), closable(lp.d_index) & (passes < 2)
