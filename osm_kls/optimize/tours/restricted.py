"""The MILP of the edge model solved as its variable bounds stand, until its tour is connected.

Both the MILP restricted to the root LP's support (:mod:`..cuts_driver`) and the windows of the
large-neighbourhood search (:mod:`.lns`) fix or close edges by their bounds and then call
:func:`restricted_tour`, which runs the MILP on its backend (:mod:`..backend`).
"""

from __future__ import annotations

from ..backend import Outcome, Row, Start
from ..edge_model import EdgeModel
from ..problem import ArcArray
from ..separation import Separator
from .construction import cheapest, repaired_tour
from .local_search import improved_tour

__all__ = ["restricted_tour"]


def restricted_tour(
    milp: EdgeModel, separator: Separator, seconds: float, tour: ArcArray | None
) -> ArcArray | None:
    """The cheapest of ``tour`` and the MILP's tour with the model's bounds as they stand.

    ``tour`` (feasible under those bounds) is the MILP's start: CBC rarely finds a first
    solution of a restricted model on its own. The backend enforces connectivity (the
    cutsets of disconnected solutions, :meth:`.Separator.separate`) within ``seconds``; each
    disconnected solution on the way is repaired into a tour, the next start when cheaper. A
    connected solution is improved by :func:`.local_search.improved_tour`.
    """
    problem = milp.problem
    kept, connected = tour, None

    def resume(outcome: Outcome, rows: list[Row]) -> Start:
        nonlocal kept, connected
        assert outcome.values is not None  # resume is called with solutions only
        chosen = milp.solution_arcs(outcome.values)
        if rows:
            kept = cheapest(problem, repaired_tour(problem, chosen), kept)
        else:
            connected = chosen
        return milp.start_values(kept)

    milp.backend.run(
        milp.model,
        seconds,
        start=milp.start_values(tour),
        lazy=lambda values: separator.separate(values, integer=True),
        separate=lambda values: separator.separate(values, integer=False, flows=False),
        resume=resume,
    )
    if connected is None:
        return kept
    return cheapest(problem, improved_tour(problem, connected), kept)
