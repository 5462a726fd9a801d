"""The tolerances of every solve: when a tour counts as optimal, and when a row as violated."""

from __future__ import annotations

__all__ = ["ABSOLUTE_GAP", "SOLVER_ABSOLUTE_GAP", "TIE_BREAK", "VIOLATION"]

#: Absolute gap (objective units) at which a tour counts as optimal: distinct grid tours differ
#: by at least about 0.05 m, so this never hides a shorter tour.
ABSOLUTE_GAP = 0.01
#: Most that the tie-breaking perturbation of the edge model's weights adds to any tour.
TIE_BREAK = ABSOLUTE_GAP / 2
#: Absolute gap at which the solvers stop: with the perturbation taken off the bound, the true
#: gap is then at most :data:`ABSOLUTE_GAP`.
SOLVER_ABSOLUTE_GAP = ABSOLUTE_GAP - TIE_BREAK
#: How far a solution may fall short of a row and still satisfy it (and how far it must stay
#: inside a cut for the cut to count as slack).
VIOLATION = 1e-4
