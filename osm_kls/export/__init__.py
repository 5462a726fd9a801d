"""Write a plan to disk: GeoPackage for QGIS, KML and GPX for the field, VRF GeoTIFF, map.

The writers take the plan's layers (:meth:`osm_kls.Plan.to_geodataframes`), computed once, and
never the plan itself; ``summary.json`` is :meth:`osm_kls.Plan.summary`. Everything is written
into a temporary folder beside the target and moved into place only when complete, so a failure
never leaves a half-written plan or damages an earlier one.
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
import time
from pathlib import Path

import geopandas as gpd

from .._errors import OutputExistsError
from .contract import PlanLike
from .fieldfiles import write_gpx, write_kml
from .figure import write_map
from .gpkg import write_geopackage
from .raster import write_vrf_raster

__all__ = ["OUTPUT_FILES", "save_plan"]

log = logging.getLogger(__name__)

OUTPUT_FILES = (
    "plan.gpkg",
    "route.kml",
    "route.gpx",
    "vrf.tif",
    "vrf.qml",
    "map.png",
    "summary.json",
)


def save_plan(plan: PlanLike, out_dir: Path, *, overwrite: bool = False) -> Path:
    """Write every output of ``plan`` into ``out_dir`` and return it.

    Raises
    ------
    OutputExistsError
        If ``out_dir`` exists and ``overwrite`` is false.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not overwrite:
        raise OutputExistsError(
            f"output folder {out_dir} exists; choose another --out or pass --overwrite"
        )
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    staging.chmod(0o755)
    try:
        _write_all(plan.to_geodataframes(), staging)
        plan.timings["export"] = time.perf_counter() - began
        summary = plan.summary()
        (staging / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
        if out_dir.exists():
            backup = staging.with_name(staging.name + ".old")
            out_dir.rename(backup)
            staging.rename(out_dir)
            shutil.rmtree(backup)
        else:
            staging.rename(out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    log.info("plan written to %s", out_dir)
    return out_dir


def _write_all(layers: dict[str, gpd.GeoDataFrame], folder: Path) -> None:
    write_geopackage(layers, folder / "plan.gpkg")
    write_kml(layers, folder / "route.kml")
    write_gpx(layers, folder / "route.gpx")
    write_vrf_raster(layers, folder / "vrf.tif")
    write_map(layers, folder / "map.png")
