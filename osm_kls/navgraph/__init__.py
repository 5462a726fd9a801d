"""The navigation graph G: an 8-connected grid inside the routable space, and its openings.

The grid has spacing ``l_grid``, is rotated to the longest façade (:func:`grid_angle`) and
every edge stands for both directions. Two kinds, a builder each:

``uniform`` (:func:`uniform_graph`, :mod:`.grid`)
    The paper's graph: one grid of spacing ``l_grid`` everywhere.
``seeing`` (:func:`seeing_graph`, :mod:`.seeing`)
    A grid ``refine`` times finer inside the seeing band (:func:`osm_kls.sight.seeing_band`)
    and the ``l_grid`` grid elsewhere, as connectors; its optimum is no longer than the
    uniform grid's.

An edge exists only when it is passable (:func:`passable_edges`, :mod:`.clearance`): inside the
boundary, across no building or obstacle, ``l_safe`` from all of them. Both builders add the
openings (:mod:`.openings`): a node at every gate and entrance, a chain of nodes through every
passage (flagged in :attr:`NavGraph.edge_passage`). :func:`build_navgraph` builds the kind it is
given by name, :func:`navigation_graph` the kind a plan's configuration names.
"""

from __future__ import annotations

import shapely

from ..config import Grid, PlanConfig
from ..facades import Facades
from ..scene import Scene
from ..sight import seeing_band
from .clearance import passable_edges
from .graph import COMPLETION_INDEX, OPENING_INDEX, PASSAGE_INDEX, NavGraph
from .grid import grid_angle, uniform_graph
from .seeing import seeing_graph

__all__ = [
    "COMPLETION_INDEX",
    "OPENING_INDEX",
    "PASSAGE_INDEX",
    "NavGraph",
    "build_navgraph",
    "grid_angle",
    "navigation_graph",
    "passable_edges",
    "seeing_graph",
    "uniform_graph",
]


def navigation_graph(scene: Scene, facades: Facades, config: PlanConfig) -> NavGraph:
    """The navigation graph a plan with ``config`` uses (its ``grid`` kind, see the module)."""
    band = seeing_band(facades, config.scanner) if config.grid == "seeing" else None
    return build_navgraph(
        scene,
        config.l_grid,
        config.l_safe,
        config.grid_alignment,
        grid=config.grid,
        band=band,
        refine=config.grid_refine,
    )


def build_navgraph(
    scene: Scene,
    l_grid: float,
    l_safe: float,
    alignment: str | float = "longest-facade",
    *,
    grid: Grid = "uniform",
    band: shapely.Geometry | None = None,
    refine: int = 2,
) -> NavGraph:
    """Build the navigation graph of a scene, of the kind ``grid`` names.

    ``"uniform"``: :func:`uniform_graph` of the first four arguments; ``"seeing"``:
    :func:`seeing_graph`, ``refine`` times finer near ``band`` (the seeing band,
    :func:`osm_kls.sight.seeing_band`), ``l_grid`` the spacing of its connectors.

    Raises
    ------
    ValueError
        When a seeing graph comes without its band, or a uniform grid with one.
    """
    if grid == "uniform":
        if band is not None:
            raise ValueError("a seeing band is for grid='seeing'; the uniform grid takes none")
        return uniform_graph(scene, l_grid, l_safe, alignment)
    if band is None:
        raise ValueError(
            "grid='seeing' needs its band: osm_kls.sight.seeing_band(facades, scanner)"
        )
    return seeing_graph(scene, band, l_grid, l_safe, alignment, refine=refine)
