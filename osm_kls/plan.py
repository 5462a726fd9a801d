"""The whole pipeline and its result: ``plan(area) -> Plan``.

sources -> scene -> facades -> navgraph -> visibility -> optimize -> route (-> campaign) ->
smoothing; ``Plan.save`` writes every output through :mod:`osm_kls.export`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import geopandas as gpd
import numpy as np
import shapely
from numpy.typing import NDArray

from ._errors import InfeasiblePlanError, UnobservableFacadesError
from .access import ENCLOSED, Access, access_of
from .area import AreaLike, parse_area
from .campaign import Session, plan_sessions
from .config import PlanConfig
from .engine import PROGRESS_LOG, Engine, connect
from .facades import Facades, segment_facades
from .navgraph import NavGraph, navigation_graph
from .optimize import MilpResult, build_problem, solve
from .route import Route, euler_route
from .scene import Scene, load_scene
from .smoothing import WalkRules, smooth_sessions
from .visibility import Visibility, compute_visibility

__all__ = ["Plan", "plan"]

log = logging.getLogger(__name__)
progress_log = logging.getLogger(PROGRESS_LOG)

STEPS = ("scene", "facades", "navgraph", "visibility", "access", "solve", "route")
#: Why a segment is left out that some edge observes, but none the tour can reach.
UNREACHABLE = "seen only from unconnected space"


@dataclass(eq=False)
class Plan:
    """A survey plan: the scene, every intermediate result, the tour and its statistics.

    Attributes
    ----------
    scene, facades, graph, visibility
        The inputs of the optimisation.
    access
        Which parts of the graph a mapped way reaches, and the enclosed ones
        (:mod:`.access`).
    result
        The solver's outcome for the single tour of the whole area (through the depot in a
        campaign, whose total it bounds).
    sessions
        The closed tours to walk: one, or a campaign's sessions (:mod:`.campaign`), each with
        its smoothed walk (:attr:`.Session.walk`) unless ``config.smooth`` is off.
    segment_status
        Per façade segment: ``covered``, or ``unobservable`` (see :attr:`segment_reason`).
    segment_reason
        Why a segment is unobservable (``""`` when covered).
    times_seen
        How many traversed legs observe each segment.
    timings
        Seconds per pipeline step.
    covering_length_m
        Length of the covering tour of the whole area (m), which a campaign splits.
    """

    config: PlanConfig
    scene: Scene
    facades: Facades
    graph: NavGraph
    visibility: Visibility
    access: Access
    result: MilpResult
    sessions: tuple[Session, ...]
    segment_status: NDArray[np.str_]
    segment_reason: NDArray[np.str_]
    times_seen: NDArray[np.int64]
    tie_nodes: tuple[tuple[int, int], ...]
    heuristic_length_m: float | None
    timings: dict[str, float] = field(default_factory=dict)
    covering_length_m: float = float("nan")

    @property
    def route(self) -> Route:
        """The tour of a single-tour plan (a campaign has :attr:`sessions`)."""
        if len(self.sessions) != 1:
            raise AttributeError(
                f"this plan is a campaign of {len(self.sessions)} sessions: use plan.sessions"
            )
        return self.sessions[0].route

    @property
    def legs(self) -> NDArray[np.int64]:
        """Arcs (into ``NavGraph.arcs``) walked by every session, session after session."""
        return np.concatenate([s.route.arcs for s in self.sessions])

    @property
    def length_m(self) -> float:
        """Length of all sessions together on the navigation graph (m)."""
        return float(sum(s.length_m for s in self.sessions))

    @property
    def walked_m(self) -> float:
        """Length of the walks of all sessions together (m), after smoothing."""
        return float(sum(s.walked_m for s in self.sessions))

    @property
    def campaign_bound(self) -> float | None:
        """A proven lower bound on the sessions' total objective, or ``None`` when there is none.

        In metres (a bound on :attr:`length_m`) with ``weighting="length"``, else in the
        weighted objective's units. A single tour is bounded by its own solve; a campaign only
        when it has a depot (every session then passes it, so together they form one covering
        tour through it, which the tour of :attr:`result` bounds). ``None`` also when the
        solver proved no bound.
        """
        bounded = len(self.sessions) == 1 or self.config.depot is not None
        bound = float(self.result.bound)
        return bound if bounded and np.isfinite(bound) else None

    @property
    def selected_edges(self) -> NDArray[np.int64]:
        """Undirected edges the tours traverse (each once, even if walked both ways)."""
        return np.unique(self.graph.arc_edge[self.legs])

    @property
    def edge_vrf(self) -> NDArray[np.float64]:
        """VRF of every edge of the graph."""
        return self.visibility.vrf(self.graph.length)

    @property
    def edge_weight(self) -> NDArray[np.float64]:
        """Objective weight of every edge of the graph."""
        return self.visibility.weights(self.graph.length, self.config.weighting)

    def summary(self) -> dict[str, Any]:
        """Key figures of the plan (the content of ``summary.json``)."""
        from .export.summary import plan_summary

        return plan_summary(self)

    def to_geodataframes(self) -> dict[str, gpd.GeoDataFrame]:
        """Every GeoPackage layer as a GeoDataFrame, keyed by layer name."""
        from .export.layers import plan_layers

        return plan_layers(self)

    def simulate(
        self,
        scanner: str | Path = "vlp16",
        *,
        mount_height: float | None = None,
        laz_path: str | Path | None = None,
        points: str = "facades",
        decimate: int = 1,
    ) -> Any:
        """Simulate the laser scan of the walks in 3D (:mod:`osm_kls.simulate`).

        ``scanner`` is a preset name or a TOML file; the returns go to ``laz_path`` when given.
        Returns an :class:`osm_kls.simulate.run.Simulation` (``layer``: ``facade_quality``,
        ``summary``: the ``quality`` block).
        """
        from .simulate.run import simulate_layers
        from .simulate.scanners import load_scanner

        return simulate_layers(
            self.to_geodataframes(),
            load_scanner(scanner).with_mount_height(mount_height),
            walking_speed=self.config.walking_speed,
            points=points,  # type: ignore[arg-type]
            laz_path=None if laz_path is None else Path(laz_path),
            decimate=decimate,
        )

    def save(self, out_dir: str | Path, *, overwrite: bool = False) -> Path:
        """Write every output into ``out_dir`` (atomically: a failure leaves it untouched)."""
        from .export import save_plan

        return save_plan(self, Path(out_dir), overwrite=overwrite)

    def plot(self, ax: Any = None) -> Any:
        """Draw the plan with matplotlib and return the axes."""
        from .export.figure import plot_plan

        return plot_plan(self.to_geodataframes(), ax)

    def explore(self) -> Any:
        """Interactive web map (folium): façades coloured by coverage, and the tour.

        Raises
        ------
        ModuleNotFoundError
            Without folium and mapclassify, which ``pip install "osm_kls[notebook]"`` brings.
        """
        import importlib.util

        missing = [m for m in ("folium", "mapclassify") if importlib.util.find_spec(m) is None]
        if missing:
            raise ModuleNotFoundError(
                f'Plan.explore() needs {" and ".join(missing)}: pip install "osm_kls[notebook]"',
                name=missing[0],
            )
        layers = self.to_geodataframes()
        facades = layers["facades"].to_crs(4326)
        web_map = facades.explore(
            column="status",
            cmap=["#1a9641", "#d7191c"],
            categories=["covered", "unobservable"],
            style_kwds={"weight": 4},
            tiles="CartoDB positron",
        )
        layers["route"].to_crs(4326).explore(m=web_map, color="#2b83ba", style_kwds={"weight": 3})
        return web_map

    def _repr_html_(self) -> str:
        s = self.summary()
        keys = (
            "status",
            "length_m",
            "gap",
            "n_selected_edges",
            "mean_vrf",
            "n_covered",
            "n_unobservable",
        )
        rows = "".join(f"<tr><th>{k}</th><td>{s[k]}</td></tr>" for k in keys)
        return f"<table><caption>osm_kls Plan ({self.config.weighting})</caption>{rows}</table>"


@contextmanager
def _timed(timings: dict[str, float], step: str, bar: Any) -> Iterator[None]:
    began = time.perf_counter()
    bar.set_description(step)
    yield
    timings[step] = time.perf_counter() - began
    bar.update(1)
    if bar.disable:
        progress_log.info("%s done in %.1f s", step, timings[step])


def plan(
    area: AreaLike | Scene,
    *,
    config: PlanConfig | None = None,
    source: str | Path | None = None,
    progress: bool = True,
) -> Plan:
    """Plan the shortest (or VRF-weighted) covering survey tour of an area.

    Parameters
    ----------
    area
        ``(west, south, east, north)`` in EPSG:4326, ``"W,S,E,N"``, a polygon, a place name, or
        a :class:`Scene` loaded before.
    config
        Planning parameters (defaults: the paper's).
    source
        OSM or scene file; ``None`` queries Overpass.
    progress
        Show a progress bar (terminal or notebook) and the solver's progress in the log.

    Raises
    ------
    InvalidAreaError, SourceError, EmptySceneError
        Bad input.
    InfeasiblePlanError
        No tour meets the constraints; :class:`UnobservableFacadesError` in strict mode when
        some façade cannot be seen.
    """
    from tqdm.auto import tqdm

    config = config or PlanConfig()
    if not isinstance(area, Scene):
        area = parse_area(area, max_km2=config.max_area_km2)
    limit = config.session_limit_m
    timings: dict[str, float] = {}
    began = time.perf_counter()
    steps = STEPS + (("sessions",) if limit is not None else ()) + ("smoothing",) * config.smooth
    bar = tqdm(total=len(steps), disable=not progress, leave=False)
    # the engine first: an unreachable scheduler is reported before any work
    engine = connect(config.scheduler, workers=config.workers) if limit else nullcontext(Engine())
    try:
        with engine as workers:
            with _timed(timings, "scene", bar):
                scene = (
                    area
                    if isinstance(area, Scene)
                    else load_scene(area, source=source, config=config)
                )
            with _timed(timings, "facades", bar):
                facades = segment_facades(scene.targets, config.l_seg, scene.neighbour_walls)
            with _timed(timings, "navgraph", bar):
                graph = navigation_graph(scene, facades, config)
            with _timed(timings, "visibility", bar):
                visibility = compute_visibility(
                    scene, facades, graph.xy, graph.edges, config.scanner
                )
            with _timed(timings, "access", bar):
                access = access_of(scene, graph, visibility.observes)
                enclosed = access.enclosed_segments
                if len(enclosed):
                    _warn_enclosed(access, facades, config)
            with _timed(timings, "solve", bar):
                start = config.depot if config.depot is not None else config.start
                what = "depot" if config.depot is not None else "start"
                start_node = _snap(scene, graph, start, what) if start else None
                if start_node is not None and access.enclosed_nodes[start_node]:
                    _refuse_enclosed(graph, access, start_node, what)
                tie_nodes = tuple(
                    (_snap(scene, graph, (lon, lat), "tie point"), m_t)
                    for lon, lat, m_t in config.tie_points
                )
                weight = visibility.weights(graph.length, config.weighting)
                problem, unreachable = build_problem(
                    graph.arcs,
                    graph.arc_edge,
                    graph.n_nodes,
                    access.walkable(visibility.observes, graph.edges),
                    weight,
                    graph.length,
                    tie_nodes=tie_nodes,
                    root=start_node,
                )
                reason = visibility.reason.astype(object)
                if config.enclosed == "report":
                    reason[enclosed] = ENCLOSED
                else:  # planned as sessions of their own, like the other cut-off parts
                    unreachable = np.union1d(unreachable, enclosed)
                # a campaign without a depot gives the cut-off parts sessions of their own
                covers_cut_off = limit is not None and config.depot is None
                if not covers_cut_off:
                    reason[unreachable] = UNREACHABLE
                    if len(unreachable):
                        _warn_unreachable(facades, unreachable, config)
                reason = reason.astype(str)
                _check_strict(config, reason, enclosed)
                if not problem.cover:
                    raise InfeasiblePlanError(
                        "no façade segment can be seen from the navigation graph; lower l_grid or "
                        "l_safe, or widen the scanner range",
                        segment_ids=np.flatnonzero(reason != ""),
                    )
                say = _solver_progress(bar) if progress else None
                options: dict[str, Any] = {
                    "formulation": config.formulation,
                    "solver": config.solver,
                    "time_limit": config.time_limit,
                    "mip_gap": config.mip_gap,
                    "seed": config.seed,
                }
                result, heuristic = solve(problem, threads=config.threads, progress=say, **options)
            with _timed(timings, "route", bar):
                route = euler_route(graph, problem.arc_ids[result.arcs], start_node)
            if limit is None:
                minutes = route.length / config.walking_speed / 60.0
                setup = config.session_setup_minutes
                sessions: tuple[Session, ...] = (
                    Session(1, 1, route, result, minutes, setup_minutes=setup),
                )
            else:
                with _timed(timings, "sessions", bar):
                    sessions = plan_sessions(
                        graph,
                        visibility.observes,
                        weight,
                        route,
                        problem.required,
                        limit=limit,
                        depot=None if config.depot is None else start_node,
                        overlap=config.session_overlap,
                        speed=config.walking_speed,
                        platforms=config.platforms,
                        options={**options, "threads": 1},
                        engine=workers,
                        setup_minutes=config.session_setup_minutes,
                        cut_off=unreachable,
                        entrances=access.entrance_nodes,
                        progress=progress,
                    )
            sessions = _with_access(sessions, graph, access)
            if config.smooth:
                with _timed(timings, "smoothing", bar):
                    sessions = smooth_sessions(
                        sessions,
                        graph,
                        visibility.observes,
                        WalkRules(scene, facades, config.scanner, config.l_safe),
                        tie_nodes=[node for node, _ in tie_nodes],
                        speed=config.walking_speed,
                    )
    finally:
        bar.close()
    timings["total"] = time.perf_counter() - began
    edges = graph.arc_edge[np.concatenate([s.route.arcs for s in sessions])]
    times_seen = np.asarray(visibility.observes[edges].sum(axis=0)).ravel().astype(np.int64)
    status = np.where(times_seen > 0, "covered", "unobservable")
    missed = np.flatnonzero((times_seen == 0) & (reason == ""))
    if len(missed):
        raise InfeasiblePlanError(
            f"internal check failed: the tour misses observable segments {missed.tolist()}",
            segment_ids=missed,
        )
    return Plan(
        config=config,
        scene=scene,
        facades=facades,
        graph=graph,
        visibility=visibility,
        access=access,
        result=result,
        sessions=sessions,
        segment_status=status.astype(str),
        segment_reason=np.where(times_seen > 0, "", reason).astype(str),
        times_seen=times_seen,
        tie_nodes=tie_nodes,
        heuristic_length_m=None if heuristic is None else float(problem.length[heuristic].sum()),
        timings=timings,
        covering_length_m=route.length,
    )


def _solver_progress(bar: Any) -> Callable[[str], None]:
    """Report solver progress in the progress bar's postfix (one line) and the log."""

    def report(message: str) -> None:
        bar.set_postfix_str(message, refresh=True)
        log.info("solver: %s", message)

    return report


def _snap(scene: Scene, graph: NavGraph, lonlat: tuple[float, float], what: str) -> int:
    """The navigation node nearest a lon/lat point, in open space within one grid step."""
    x, y = scene.frame.to_local(lonlat[0], lonlat[1])
    footprints = np.concatenate(
        [scene.targets.geometry.to_numpy(), scene.buildings.geometry.to_numpy()]
    )
    if shapely.contains_xy(footprints, float(x), float(y)).any():
        raise InfeasiblePlanError(
            f"the {what} ({lonlat[0]:.6f}, {lonlat[1]:.6f}) lies inside a building; "
            "move it into open space"
        )
    node = graph.nearest_node(float(x), float(y))
    distance = float(np.hypot(graph.xy[node, 0] - x, graph.xy[node, 1] - y))
    if distance > graph.spacing * 1.5:
        raise InfeasiblePlanError(
            f"the {what} ({lonlat[0]:.6f}, {lonlat[1]:.6f}) lies {distance:.1f} m from the nearest "
            f"navigation node (inside a building, an obstacle or outside the area?); "
            "move it into open space"
        )
    return node


def _warn_unreachable(facades: Facades, segments: NDArray[np.int64], config: PlanConfig) -> None:
    """Say which façade segments the plan leaves out because the graph fell apart."""
    metres = float(facades.length[segments].sum())
    log.warning(
        "%d façade segments (%.1f m of façade) are seen only from parts of the navigation graph "
        "cut off from the part the tour walks (enclosed yards, or passages that the %g m grid "
        "with %g m clearance cannot pass); the plan leaves them out: lower --l-grid or --l-safe "
        "to reach them, or pass --strict to fail instead",
        len(segments),
        metres,
        config.finest_grid_m,
        config.l_safe,
    )


def _warn_enclosed(access: Access, facades: Facades, config: PlanConfig) -> None:
    """Say in one line what the enclosed parts hold, and what the plan does with them."""
    segments = access.enclosed_segments
    what = (
        "left out of the plan (--enclosed sessions plans them)"
        if config.enclosed == "report"
        else "planned as sessions marked access='not mapped'"
    )
    log.warning(
        "%d enclosed parts (courtyards, light wells, yards) that no mapped way reaches hold %d "
        "façade segments (%.1f m of façade): %s; they are in the layer 'enclosed'",
        len(access.enclosures),
        len(segments),
        float(facades.length[segments].sum()),
        what,
    )


def _refuse_enclosed(graph: NavGraph, access: Access, node: int, what: str) -> None:
    """A depot or start in an enclosed part: name it and the nearest point a way reaches."""
    here = graph.lonlat[node]
    near = graph.lonlat[access.nearest_reached_node(graph, node)]
    raise InfeasiblePlanError(
        f"the {what} ({here[0]:.6f}, {here[1]:.6f}) lies in an enclosed part that no mapped way "
        f"reaches (a courtyard or yard); move it to ({near[0]:.6f}, {near[1]:.6f}), the nearest "
        "point a mapped way reaches"
    )


def _with_access(
    sessions: tuple[Session, ...], graph: NavGraph, access: Access
) -> tuple[Session, ...]:
    """Mark every session with how it is reached: street, building passage, or not mapped."""
    through = graph.edge_passage
    return tuple(
        replace(
            s,
            access=access.session_access(
                s.route.nodes,
                through is not None and bool(through[graph.arc_edge[s.route.arcs]].any()),
            ),
            entrance=access.entrance_at(graph, s.route.start),
        )
        for s in sessions
    )


def _check_strict(
    config: PlanConfig, reason: NDArray[np.str_], enclosed: NDArray[np.int64]
) -> None:
    if config.strict and len(enclosed):
        raise UnobservableFacadesError(
            f"{len(enclosed)} façade segments lie in enclosed parts that no mapped way reaches "
            f"(strict mode): {', '.join(map(str, enclosed[:20]))}"
            f"{' and more' if len(enclosed) > 20 else ''}; map a way in, or leave --strict out",
            segment_ids=enclosed,
        )
    bad = np.flatnonzero(reason != "")
    if config.strict and len(bad):
        listing = "; ".join(f"{s}: {reason[s]}" for s in bad[:20])
        more = f" and {len(bad) - 20} more" if len(bad) > 20 else ""
        raise UnobservableFacadesError(
            f"{len(bad)} façade segments cannot be observed (strict mode): {listing}{more}",
            segment_ids=bad,
        )
