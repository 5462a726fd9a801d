"""Exception tree of osm_kls.

Every error a user can cause derives from :class:`OsmKlsError` and from the builtin it means,
so ``except ValueError`` keeps working for callers that do not know osm_kls.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_ERROR",
    "EXIT_INFEASIBLE",
    "EXIT_OK",
    "EmptySceneError",
    "InfeasiblePlanError",
    "InvalidAreaError",
    "InvalidConfigError",
    "OsmKlsError",
    "OutputExistsError",
    "SolverError",
    "SourceError",
    "UnobservableFacadesError",
]


#: The exit codes of ``osm-kls``: done, an internal error, bad input, no plan meets the demands.
EXIT_OK, EXIT_ERROR, EXIT_BAD_INPUT, EXIT_INFEASIBLE = 0, 1, 2, 3


class OsmKlsError(Exception):
    """Base class of every error raised by osm_kls."""


class InvalidAreaError(OsmKlsError, ValueError):
    """The survey area is malformed, too large or cannot be found."""


class InvalidConfigError(OsmKlsError, ValueError):
    """A planning parameter is out of its valid range."""


class SourceError(OsmKlsError, OSError):
    """An input file or service cannot be read or holds no OSM data."""


class EmptySceneError(OsmKlsError, ValueError):
    """The area holds no building to survey."""


class SolverError(OsmKlsError, RuntimeError):
    """The MILP solver failed or crashed."""


class InfeasiblePlanError(OsmKlsError, RuntimeError):
    """No tour satisfies the constraints.

    Parameters
    ----------
    message
        What is infeasible and how to fix it.
    segment_ids
        Façade segments that cause the infeasibility, if known.
    """

    def __init__(self, message: str, segment_ids: Iterable[int] = ()) -> None:
        super().__init__(message)
        self.segment_ids = tuple(int(s) for s in segment_ids)


class UnobservableFacadesError(InfeasiblePlanError):
    """Some façade segments cannot be seen from any edge (raised in strict mode)."""


class OutputExistsError(OsmKlsError, FileExistsError):
    """The output folder exists and overwriting was not asked for."""
