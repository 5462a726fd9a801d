"""Simulate the scan of a plan's walks: the cloud (optional ``points.laz``) and its quality.

Reads only a plan's layers (:func:`osm_kls.export.layers.plan_layers`, or ``plan.gpkg``), the
scanner model and the walking speed; never changes the plan. Sessions are scanned one after
the other along their ``route`` (the smoothed walk); transfers scan nothing.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

import geopandas as gpd
import numpy as np
import pyproj
import shapely

from .cloud import CloudWriter, gps_seconds
from .compare import foot_misses
from .quality import CELL_M, MIN_DENSITY, FacadeQuality
from .rays import RayEngine, cast_walk
from .scanners import ScannerModel
from .scene3d import build_scene3d

__all__ = ["POINTS", "Simulation", "simulate_layers"]

log = logging.getLogger(__name__)

#: Which returns ``points.laz`` keeps.
POINTS = ("facades", "all", "none")
Points = Literal["facades", "all", "none"]


@dataclass(frozen=True)
class Simulation:
    """What a simulated scan gave: the ``facade_quality`` layer and the ``quality`` summary."""

    layer: gpd.GeoDataFrame
    summary: dict[str, Any]


def _walks(layers: dict[str, gpd.GeoDataFrame]) -> list[tuple[int, np.ndarray, float]]:
    """Per session: its id, its walk's vertices and the GPS time its walk begins."""
    route = layers["route"]
    return [
        (
            int(row.session),
            shapely.get_coordinates(row.geometry),
            gps_seconds(datetime.fromisoformat(str(row.start_time))),
        )
        for row in route.itertuples()
    ]


def simulate_layers(
    layers: dict[str, gpd.GeoDataFrame],
    scanner: ScannerModel,
    *,
    walking_speed: float,
    points: Points = "facades",
    laz_path: Path | None = None,
    decimate: int = 1,
    min_density: float = MIN_DENSITY,
    progress: bool = False,
) -> Simulation:
    """Scan every session's walk of a plan and sum the returns per façade segment.

    Parameters
    ----------
    layers
        The plan's layers (``route``, ``buildings``, ``obstacles``, ``facades``, ``boundary``).
    scanner
        The scanner model and its mount.
    walking_speed
        Platform speed (m/s): the plan's.
    points, laz_path
        Which returns to write (:data:`POINTS`) to ``laz_path``; nothing without a path.
    decimate
        Fire every ``decimate``-th pulse only (densities stay those of the full rate).
    min_density
        Density (pts/m²) at which a cell of a façade counts as complete.
    progress
        Show a progress bar over the simulated seconds.
    """
    from tqdm.auto import tqdm

    began = time.perf_counter()
    scene = build_scene3d(layers)
    engine = RayEngine(scene)
    quality = FacadeQuality.of_scene(layers["facades"], scene, scanner.range_max_m)
    walks = [(s, xy - scene.origin[:2], t) for s, xy, t in _walks(layers)]
    seconds = sum(float(np.hypot(*np.diff(xy, axis=0).T).sum()) for _, xy, _ in walks)
    seconds /= walking_speed
    writer = None
    if laz_path is not None and points != "none":
        writer = CloudWriter(laz_path, pyproj.CRS(layers["boundary"].crs), scene.origin)
    n_returns = n_pulses = 0
    bar = tqdm(
        total=round(seconds), desc="simulate (s)", unit="s", disable=not progress, leave=False
    )
    try:
        for session, walk, gps_start in walks:
            done = 0.0
            for t1, returns in cast_walk(
                engine, scanner, walk, walking_speed, decimate=decimate, seed=session
            ):
                quality.add(returns, gps_start, weight=float(decimate))
                n_returns += len(returns.time)
                if writer is not None:
                    writer.write(
                        returns if points == "all" else returns.select(returns.segment >= 0),
                        session,
                        gps_start,
                    )
                bar.update(round(t1) - round(done))
                done = t1
    finally:
        bar.close()
        if writer is not None:
            writer.__exit__(None, None, None)
    layer = quality.layer(min_density)
    complete, total = quality.complete_area(min_density)
    wall_s = time.perf_counter() - began
    n_pulses = round(seconds * scanner.pulse_rate_hz / decimate)
    summary: dict[str, Any] = {
        "scanner": scanner.name,
        "mount_height_m": scanner.mount_height_m,
        "decimate": decimate,
        "simulated_s": round(seconds, 1),
        "pulses": n_pulses,
        "returns": n_returns,
        "points_written": 0 if writer is None else writer.count,
        "cell_m": CELL_M,
        "min_density": min_density,
        "facade_area_m2": round(total, 1),
        "completeness": round(complete / total, 4) if total else 0.0,
        "density_median": float(np.nanmedian(layer.density_median)) if len(layer) else 0.0,
        "incidence_median": float(np.nanmedian(layer.incidence_median))
        if layer.points.any()
        else None,
        "segments_without_points": int((layer.points == 0).sum()),
        "covered_2d_without_foot_points": foot_misses(layers, layer, engine, scanner),
        "wall_s": round(wall_s, 2),
    }
    log.info(
        "simulated %.0f s of walk (%s, every %d-th pulse): %d returns, façade completeness %.1f %% "
        "at %g pts/m², in %.1f s",
        seconds,
        scanner.name,
        decimate,
        n_returns,
        100 * float(summary["completeness"]),
        min_density,
        wall_s,
    )
    return Simulation(layer=layer, summary=summary)
