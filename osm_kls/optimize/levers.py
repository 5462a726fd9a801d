"""Optional parts of the ``cuts`` search, switched one by one so the bench measures each alone.

``make bench ARGS="--part levers"`` solves the open bench instances with no lever, each lever
alone and all; the defaults are the levers that won there (``benchmarks/results.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_LEVERS", "Levers"]


@dataclass(frozen=True)
class Levers:
    """Which optional parts of the search run.

    Attributes
    ----------
    exact_parity
        Separate parity cuts exactly (Padberg-Rao odd cuts on a Gomory-Hu tree), not only on the
        nodes and the sets the connectivity separation finds. On by default: it proved more of
        the bench instances within the time limit, at a few milliseconds per separation round.
    reduced_cost_fixing
        Close the edges whose root-LP reduced cost proves them absent from every tour cheaper
        than the incumbent (:mod:`.fixing`). Off by default: an edge closes only when its
        reduced cost exceeds the gap, and on the bench's open instances it changed neither the
        tour nor the bound.
    lns
        Improve the incumbent by large-neighbourhood search: re-optimise windows of the tour
        exactly with the rest fixed (:mod:`.lns`). On by default: it shortened the tours left
        unproven, at the price of a longer time to proof on instances the final MILP proves.

    The measurements behind each default are in ``benchmarks/results.md`` (sections "Levers of
    the cuts search" and "Window search"), dated and with the machine's load.
    """

    exact_parity: bool = True
    reduced_cost_fixing: bool = False
    lns: bool = True


#: The levers of a plain :func:`osm_kls.optimize.solve` call.
DEFAULT_LEVERS = Levers()
