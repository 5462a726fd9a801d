"""What a simulation scans and writes: one frozen, validated object (:class:`SimulationOptions`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .._errors import InvalidConfigError
from .quality import MIN_DENSITY

__all__ = ["POINTS", "Points", "SimulationOptions"]

#: Which returns the cloud files keep.
POINTS = ("facades", "all", "none")
Points = Literal["facades", "all", "none"]


@dataclass(frozen=True)
class SimulationOptions:
    """The options of a simulation besides the scanner, validated on construction.

    Attributes
    ----------
    points
        Which returns the cloud files keep (:data:`POINTS`): those on façades, all, or no file.
    decimate
        Fire every ``decimate``-th pulse only (densities stay those of the full rate).
    scan_transfers
        Also scan each transfer walk to a session (into that session's cloud and sums).
    min_density
        Density (pts/m²) at which a cell of a façade counts as complete.
    helios
        Also write the HELIOS++ hand-off (a plan folder's ``helios/``).
    overwrite
        Replace an earlier simulation in a plan folder.

    Raises
    ------
    InvalidConfigError
        ``points`` not in :data:`POINTS`, ``decimate`` below 1 or ``min_density`` not positive.
    """

    points: Points = "facades"
    decimate: int = 1
    scan_transfers: bool = False
    min_density: float = MIN_DENSITY
    helios: bool = False
    overwrite: bool = False

    def __post_init__(self) -> None:
        if self.points not in POINTS:
            raise InvalidConfigError(
                f"--points must be one of {', '.join(POINTS)}, got {self.points!r}"
            )
        if self.decimate < 1:
            raise InvalidConfigError(f"--decimate must be >= 1, got {self.decimate}")
        if not self.min_density > 0:
            raise InvalidConfigError(f"min_density must be > 0 pts/m², got {self.min_density}")

    @property
    def writes_points(self) -> bool:
        """Whether cloud files are written (``points`` is not ``"none"``)."""
        return self.points != "none"
