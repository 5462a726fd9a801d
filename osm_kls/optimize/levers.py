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
        nodes and the sets the connectivity separation finds. On by default: on the 16 bench
        instances at 30 s (one run each) SCIP proved 9 with it and 7 without (trees 7.5 m
        length and dense 10 m vrf besides), CBC 7 both ways; it costs 6 to 20 ms per round on
        campus 5 to 10 m.
    reduced_cost_fixing
        Close the edges whose root-LP reduced cost proves them absent from every tour cheaper
        than the incumbent (:mod:`.fixing`). Off by default: an edge closes only when its
        reduced cost exceeds the gap; on the bench's open instances at 30 s it closed no edge
        under the length weighting (gaps of metres to hundreds of metres, reduced costs below
        an edge's length) and 104 of 1264 on dense 7.5 m vrf (blind edges), where neither the
        tour nor the bound changed.
    lns
        Improve the incumbent by large-neighbourhood search: re-optimise windows of the tour
        exactly with the rest fixed (:mod:`.lns`). On by default: at 120 s it shortened the
        campus tour at 10, 7.5 and 5 m by 2.2, 5.1 and 1.5 %, and at 30 s it was better or
        equal on every bench instance left unproven; instances proven in the final MILP take
        up to 30 % of the time limit longer.
    """

    exact_parity: bool = True
    reduced_cost_fixing: bool = False
    lns: bool = True


#: The levers of a plain :func:`osm_kls.optimize.solve` call.
DEFAULT_LEVERS = Levers()
