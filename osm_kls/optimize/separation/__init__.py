"""Separation: the cuts of the edge model that a solution violates.

:class:`~.separator.Separator` finds cutsets (around the pieces of a solution and by max-flow)
and parity cuts, and keeps the pool of those it found; :mod:`.mincut` holds the max-flows and
the Gomory-Hu tree it runs on, :mod:`.oddcut` the exact separation of parity cuts on that tree.
"""

from __future__ import annotations

from .separator import Separator, anchor_nodes

__all__ = ["Separator", "anchor_nodes"]
