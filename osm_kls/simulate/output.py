"""Simulate a saved plan folder and write the results beside the plan.

Writes ``points.laz``, the ``facade_quality`` layer of ``plan.gpkg`` (with its QGIS style), a
``quality`` block in ``summary.json`` and ``quality.png``. Everything is checked before
anything is written, and each file is written to a temporary name and moved into place, so bad
input or a failure leaves the folder as it was.
"""

from __future__ import annotations

import json
import shutil
from contextlib import suppress
from pathlib import Path

import geopandas as gpd
import pyogrio

from .._errors import OsmKlsError, OutputExistsError
from ..export.gpkg import append_layer
from .figure import write_quality_map
from .helios import write_helios
from .run import POINTS, Points, Simulation, simulate_layers
from .scanners import ScannerModel
from .scene3d import build_scene3d

__all__ = ["NEEDED_LAYERS", "OUTPUTS", "simulate_plan_folder"]

#: Layers of ``plan.gpkg`` the simulation reads.
NEEDED_LAYERS = ("route", "facades", "buildings", "obstacles", "boundary")
#: Files the simulation writes into the plan folder (``plan.gpkg`` and ``summary.json`` gain).
OUTPUTS = ("points.laz", "quality.png")
#: Building columns a plan needs (plans from before heights were read lack them).
_HEIGHT_COLUMNS = ("height", "min_height")


class PlanFolderError(OsmKlsError, ValueError):
    """A plan folder that cannot be simulated: missing, incomplete, or from an older version."""


def _check_folder(folder: Path) -> dict:
    """The summary of a complete plan folder; raise :class:`PlanFolderError` otherwise."""
    if not folder.is_dir():
        raise PlanFolderError(
            f"plan folder {folder} does not exist; give a folder written by 'osm-kls plan'"
        )
    missing = [name for name in ("plan.gpkg", "summary.json") if not (folder / name).is_file()]
    if missing:
        raise PlanFolderError(
            f"plan folder {folder} is incomplete (no {', '.join(missing)}); "
            "write it again with 'osm-kls plan'"
        )
    layers = set(pyogrio.list_layers(folder / "plan.gpkg")[:, 0])
    absent = [name for name in NEEDED_LAYERS if name not in layers]
    if absent:
        raise PlanFolderError(
            f"{folder / 'plan.gpkg'} has no layer {', '.join(absent)}; "
            "write it again with 'osm-kls plan'"
        )
    columns = pyogrio.read_info(folder / "plan.gpkg", layer="buildings")["fields"]
    if not set(_HEIGHT_COLUMNS) <= set(columns):
        raise PlanFolderError(
            f"{folder / 'plan.gpkg'}: its buildings have no heights (a plan from an "
            "older osm_kls); write it again with 'osm-kls plan'"
        )
    try:
        return json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise PlanFolderError(
            f"{folder / 'summary.json'} is not valid JSON ({exc}); write the plan again"
        ) from None


def _check_outputs(folder: Path, summary: dict, overwrite: bool, helios: bool) -> None:
    layers = set(pyogrio.list_layers(folder / "plan.gpkg")[:, 0])
    there = [name for name in OUTPUTS if (folder / name).exists()]
    there += ["facade_quality layer"] if "facade_quality" in layers else []
    there += ["summary quality block"] if "quality" in summary else []
    there += ["helios/"] if helios and (folder / "helios").exists() else []
    if there and not overwrite:
        raise OutputExistsError(
            f"{folder} already holds a simulation ({', '.join(there)}); "
            "pass --overwrite to replace it"
        )


def simulate_plan_folder(
    folder: Path,
    scanner: ScannerModel,
    *,
    points: Points = "facades",
    decimate: int = 1,
    overwrite: bool = False,
    progress: bool = False,
    helios: bool = False,
) -> Simulation:
    """Simulate the plan saved in ``folder`` and write the results into it.

    With ``helios``, also the HELIOS++ hand-off in ``helios/`` (:mod:`.helios`).

    Raises
    ------
    PlanFolderError
        A missing or incomplete plan folder.
    OutputExistsError
        The folder holds a simulation already and ``overwrite`` is false.
    InvalidConfigError
        ``points`` or ``decimate`` out of range.
    """
    from .._errors import InvalidConfigError

    if points not in POINTS:
        raise InvalidConfigError(f"--points must be one of {', '.join(POINTS)}, got {points!r}")
    if decimate < 1:
        raise InvalidConfigError(f"--decimate must be >= 1, got {decimate}")
    folder = Path(folder)
    summary = _check_folder(folder)
    _check_outputs(folder, summary, overwrite, helios)
    layers = {name: gpd.read_file(folder / "plan.gpkg", layer=name) for name in NEEDED_LAYERS}
    names = (*OUTPUTS, "plan.gpkg", "summary.json")
    staged = [folder / f".{Path(name).stem}.part{Path(name).suffix}" for name in names]
    laz, png, gpkg, summary_part = staged
    try:
        simulation = simulate_layers(
            layers,
            scanner,
            walking_speed=float(summary["config"]["walking_speed"]),
            points=points,
            laz_path=laz if points != "none" else None,
            decimate=decimate,
            progress=progress,
        )
        shutil.copyfile(folder / "plan.gpkg", gpkg)
        append_layer(gpkg, "facade_quality", simulation.layer, "LineString")
        write_quality_map(simulation.layer, layers, png)
        summary["quality"] = simulation.summary
        summary_part.write_text(json.dumps(summary, indent=2), encoding="utf-8")
        if points == "none":
            with suppress(FileNotFoundError):
                (folder / "points.laz").unlink()
        if helios:
            _write_helios_folder(folder, layers, scanner, float(summary["config"]["walking_speed"]))
        for part, name in zip(staged, names, strict=True):
            if part.exists():
                part.replace(folder / name)
    finally:
        for part in staged:
            part.unlink(missing_ok=True)
    return simulation


def _write_helios_folder(
    folder: Path, layers: dict[str, gpd.GeoDataFrame], scanner: ScannerModel, speed: float
) -> None:
    """The HELIOS++ hand-off, written beside and then moved to ``folder / "helios"``."""
    staging = folder / ".helios.part"
    shutil.rmtree(staging, ignore_errors=True)
    try:
        write_helios(staging, build_scene3d(layers), layers["route"], scanner, speed)
        shutil.rmtree(folder / "helios", ignore_errors=True)
        staging.rename(folder / "helios")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
