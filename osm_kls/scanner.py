"""The scanner model: one frozen, validated object passed whole wherever sight is computed.

A :class:`Scanner` holds what the 2D sight model of :mod:`osm_kls.visibility` needs: the range
``d_min .. d_max``, the smallest incidence angle on a wall, and the spacing of the sample points
on an edge. :attr:`osm_kls.PlanConfig.scanner` builds it from a plan's parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._errors import InvalidConfigError

__all__ = ["Scanner"]


@dataclass(frozen=True, kw_only=True)
class Scanner:
    """A 360° scanner seen from above: range, incidence and sampling.

    Parameters
    ----------
    d_min, d_max
        Range (m): a wall point is seen from ``d_min`` to ``d_max`` away; ``0 <= d_min < d_max``.
    min_incidence
        Smallest angle between beam and wall (degrees), in ``[0, 90)``.
    l_eval
        Largest spacing of the sample points on an edge (m), > 0.

    Raises
    ------
    InvalidConfigError
        A value out of its range, named in the message.
    """

    d_min: float
    d_max: float
    min_incidence: float
    l_eval: float

    def __post_init__(self) -> None:
        checks = (
            (self.l_eval > 0, f"l_eval must be > 0, got {self.l_eval}"),
            (self.d_max > 0, f"d_max must be > 0, got {self.d_max}"),
            (self.d_min >= 0, f"d_min must be >= 0, got {self.d_min}"),
            (
                self.d_min < self.d_max,
                f"d_min ({self.d_min}) must be smaller than d_max ({self.d_max})",
            ),
            (
                0 <= self.min_incidence < 90,
                f"min_incidence must be in [0, 90) degrees, got {self.min_incidence}",
            ),
        )
        failed = [message for ok, message in checks if not ok]
        if failed:
            raise InvalidConfigError(failed[0])
