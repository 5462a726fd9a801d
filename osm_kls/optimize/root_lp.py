"""The root cut loop: the LP of the edge model, cut until its bound stalls, and its tour.

On fractional LP solutions the separation (:mod:`.separation`) finds cutsets by max-flow
(smallest minimum cuts until the bound stalls, then the largest) and parity cuts. The LP runs
on HiGHS whatever the MILP's solver: its warm-started dual simplex re-solves after new cuts far
faster than CBC's.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from .backend import Progress
from .edge_model import EdgeModel, true_bound
from .problem import ArcArray
from .separation import Separator
from .tours.construction import rounded_tour

__all__ = ["drop_slack_cuts", "lp_tour", "root_loop"]

_MAX_LP_ROUNDS = 200
#: The root loop removes slack cuts every this many rounds, keeping the LP small.
_PURGE_EVERY = 5
#: The root loop stops when the bound rose by less than this share over the last rounds.
_TAIL_ROUNDS, _TAIL_GAIN = 8, 0.005


def root_loop(lp: EdgeModel, separator: Separator, until: float, progress: Progress) -> float:
    """Separate cuts on the LP until none is violated, the bound stalls or time runs out.

    Smallest minimum cuts first; once they stall, largest ones until those stall too.
    Returns the LP bound reached.
    """
    bound = -math.inf
    history: list[float] = []
    smallest = True
    for round_ in range(1, _MAX_LP_ROUNDS + 1):
        if time.perf_counter() >= until:
            break
        outcome = lp.backend.run(lp.model, max(until - time.perf_counter(), 1e-3))
        if outcome.status != "optimal" or outcome.values is None:
            break
        bound = max(bound, true_bound(outcome.objective))
        history.append(bound)
        values = outcome.values
        if round_ % _PURGE_EVERY == 0:
            drop_slack_cuts(lp, separator, values)
        added = 0
        if not _stalled(history):
            added = lp.add(separator.separate(values, integer=False, smallest=smallest))
        if round_ % 5 == 1 or not added:
            progress(f"root LP round {round_}: bound {bound:.2f}, {lp.n_cuts} cuts")
        if not added and smallest:
            smallest, history = False, history[-1:]
            added = lp.add(separator.separate(values, integer=False, smallest=smallest))
        if not added:
            break
    return bound


def _stalled(history: list[float]) -> bool:
    """Whether the bound rose by less than :data:`_TAIL_GAIN` over :data:`_TAIL_ROUNDS` rounds."""
    return len(history) > _TAIL_ROUNDS and history[-1] - history[-_TAIL_ROUNDS] < _TAIL_GAIN * abs(
        history[-1]
    )


def drop_slack_cuts(model: EdgeModel, separator: Separator, values: NDArray[np.float64]) -> None:
    """Remove the cuts ``values`` does not touch; the pool forgets them, so they can return."""
    if model.drop_slack_cuts(values):
        separator.forget()


def lp_tour(lp: EdgeModel, values: NDArray[np.float64]) -> ArcArray | None:
    """A tour rounded from an LP solution of the edge model.

    See :func:`.tours.construction.rounded_tour`.
    """
    arc_value = np.zeros(lp.problem.n_arcs)
    arc_value[lp.arcs[:, 0]] = values[lp.u_index]
    return rounded_tour(lp.problem, arc_value)
