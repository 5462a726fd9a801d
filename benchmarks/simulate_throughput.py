"""Rays per second: the simulation pipeline against raw ``embreex`` on the same rays, one run.

``python -m benchmarks.simulate_throughput PLAN_DIR [--scanner NAME] [--seconds S]`` casts the
first ``S`` simulated seconds of session 1 of a saved plan twice: once through
:meth:`osm_kls.simulate.rays.RayEngine.returns` with the pulses, façade-quality sums and a LAZ
file (the pipeline), once as bare ``EmbreeScene.run`` calls on the same rays, and prints both
rates as JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyproj
import shapely

from osm_kls.simulate.cloud import CloudWriter
from osm_kls.simulate.output import NEEDED_LAYERS
from osm_kls.simulate.quality import FacadeQuality
from osm_kls.simulate.rays import CHUNK_S, RayEngine, pulses
from osm_kls.simulate.scanners import load_scanner
from osm_kls.simulate.scene3d import build_scene3d


def main() -> None:
    """Parse the arguments, time both, print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("plan_dir", type=Path)
    parser.add_argument("--scanner", default="vlp16")
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    layers = {n: gpd.read_file(args.plan_dir / "plan.gpkg", layer=n) for n in NEEDED_LAYERS}
    speed = json.loads((args.plan_dir / "summary.json").read_text())["config"]["walking_speed"]
    scanner = load_scanner(args.scanner)
    scene = build_scene3d(layers)
    engine = RayEngine(scene)
    walk = shapely.get_coordinates(layers["route"].geometry.iloc[0]) - scene.origin[:2]
    windows = [(t, t + CHUNK_S) for t in np.arange(0.0, args.seconds, CHUNK_S)]
    rays = [pulses(scanner, walk, speed, w) for w in windows]
    n_rays = sum(len(r.time) for r in rays)

    began = time.perf_counter()
    for r in rays:
        engine.first_hits(r.origin, r.direction)
    raw_s = time.perf_counter() - began

    quality = FacadeQuality.of_scene(layers["facades"], scene, scanner.range_max_m)
    rng = np.random.default_rng(0)
    crs = pyproj.CRS(layers["boundary"].crs)
    with tempfile.TemporaryDirectory() as tmp:
        began = time.perf_counter()
        with CloudWriter(Path(tmp) / "points.laz", crs, scene.origin) as writer:
            for w in windows:
                returns = engine.returns(pulses(scanner, walk, speed, w), scanner, rng)
                quality.add(returns, 0.0)
                writer.write(returns.select(returns.segment >= 0), 1, 0.0)
        pipeline_s = time.perf_counter() - began
    print(
        json.dumps(
            {
                "rays": n_rays,
                "triangles": len(scene.triangles),
                "raw_embreex_rays_per_s": round(n_rays / raw_s),
                "pipeline_rays_per_s": round(n_rays / pipeline_s),
                "ratio": round(raw_s / pipeline_s, 3),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
