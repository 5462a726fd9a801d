"""The survey context: what every step after the visibility works on, built once.

A :class:`Survey` holds the scene, its façade segments, the navigation graph, the visibility
between them, the parts a mapped way reaches, the objective weight of every edge and the
scanner model; it is built once (:func:`osm_kls.steps.survey_of`) and passed whole to the
steps that follow (problem, tour, sessions, walk). :class:`SessionRules` are the campaign
options that travel together: the session limit and the depot, the overlap, walking speed,
setup time, platforms, and the solve options of every session.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .access import Access
from .facades import Facades
from .navgraph import NavGraph
from .optimize.options import DEFAULT_OPTIONS, SolveOptions
from .scanner import Scanner
from .scene import Scene
from .visibility import Visibility

__all__ = ["SessionRules", "Survey"]


@dataclass(frozen=True, eq=False)
class Survey:
    """One survey: the scene and everything derived from it that the tour is planned on.

    Attributes
    ----------
    scene, facades
        The scene and its façade segments.
    graph
        The navigation graph.
    visibility
        Which edges observe which segments, and why a segment is unobservable.
    access
        Which parts of the graph a mapped way reaches, and the enclosed ones
        (:mod:`osm_kls.access`).
    weight
        Objective weight of every edge (:meth:`.Visibility.weights` of the plan's weighting).
    scanner
        The scanner model that :attr:`visibility` was computed with.
    """

    scene: Scene
    facades: Facades
    graph: NavGraph
    visibility: Visibility
    access: Access
    weight: NDArray[np.float64]
    scanner: Scanner

    @property
    def observes(self) -> sp.csr_matrix:
        """Boolean ``(n_edges, n_segments)``: which segments each edge observes."""
        return self.visibility.observes


@dataclass(frozen=True)
class SessionRules:
    """How a campaign cuts the covering tour into sessions and solves each.

    Attributes
    ----------
    limit
        Longest session tour (m).
    depot
        Node every session starts and ends at, or ``None`` (each starts at its own node).
    overlap
        Neighbouring sessions share a node (loop closure across sessions).
    speed
        Walking speed (m/s).
    setup_minutes
        Setting up before every session.
    platforms
        Platforms walking the sessions side by side.
    solve
        How every session's problem is solved (:class:`osm_kls.optimize.SolveOptions`).
    """

    limit: float
    depot: int | None = None
    overlap: bool = True
    speed: float = 1.0
    setup_minutes: float = 0.0
    platforms: int = 1
    solve: SolveOptions = DEFAULT_OPTIONS

    @property
    def setup_m(self) -> float:
        """The setup time as the distance walked in it (m): what a session costs beyond its walk."""
        return self.setup_minutes * 60.0 * self.speed

    def minutes(self, metres: float) -> float:
        """Minutes it takes to walk ``metres`` at :attr:`speed`."""
        return metres / self.speed / 60.0
