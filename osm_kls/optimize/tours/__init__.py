"""Tours: built, improved and searched for, in three layers that each use only those before.

- **construction** (:mod:`.construction`): a covering tour from scratch (greedy set cover
  joined by a Steiner heuristic), from an LP (rounded) or from a disconnected solution
  (repaired), each made closed and even by the T-join of :mod:`.t_join`;
- **improvement** (:mod:`.local_search`): a tour made no longer by keeping its seeing passes
  and reordering them (2-opt, or-opt) with shortest paths between; construction ends with it;
- **search** (:mod:`.restricted`, :mod:`.lns`): exact MILPs over part of the edge model, the
  MILP with its bounds as they stand and the window search that frees a window at a time.
"""

from __future__ import annotations
