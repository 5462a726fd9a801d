"""osm_kls: optimal survey tours for kinematic laser scanning of buildings.

The public surface is what this module names; everything else may change.
"""

from importlib.metadata import PackageNotFoundError, version

from ._errors import (
    EmptySceneError,
    InfeasiblePlanError,
    InvalidAreaError,
    InvalidConfigError,
    OsmKlsError,
    OutputExistsError,
    SolverError,
    SourceError,
    UnobservableFacadesError,
)
from .config import PlanConfig
from .plan import Plan, plan
from .scene import Scene, build_scene, load_scene

try:
    __version__ = version("osm_kls")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "EmptySceneError",
    "InfeasiblePlanError",
    "InvalidAreaError",
    "InvalidConfigError",
    "OsmKlsError",
    "OutputExistsError",
    "Plan",
    "PlanConfig",
    "Scene",
    "SolverError",
    "SourceError",
    "UnobservableFacadesError",
    "__version__",
    "build_scene",
    "load_scene",
    "plan",
]
