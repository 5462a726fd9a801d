"""A fingerprint of a fixed set of plans, to show that a restructuring changes no behaviour.

``python -m benchmarks.fingerprint record FILE`` plans every case and writes its fingerprint;
``python -m benchmarks.fingerprint check FILE`` plans them again and lists every difference
(exit 1 when there is one). The cases are small plans that the solver proves optimal, so a
fingerprint does not depend on the machine's load; each records status, objective, bound, a
hash of the tour, the model's size, segment counts and the saved outputs' layer schemas.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pyogrio

import osm_kls

DATA = Path(__file__).resolve().parent.parent / "data" / "helsinki.osm.pbf"

CASES: dict[str, tuple[tuple[float, float, float, float], dict[str, Any]]] = {
    "small building, defaults": (
        (24.944882, 60.175795, 24.944982, 60.175855),
        {"time_limit": 60},
    ),
    "trees 10 m uniform vrf": (
        (24.94721, 60.17358, 24.94982, 60.17497),
        {"grid": "uniform", "weighting": "vrf", "time_limit": 60},
    ),
    "hedges 10 m uniform vrf": (
        (24.94054, 60.17635, 24.94316, 60.17774),
        {"grid": "uniform", "weighting": "vrf", "time_limit": 60},
    ),
    "hedges 10 m uniform length": (
        (24.94054, 60.17635, 24.94316, 60.17774),
        {"grid": "uniform", "time_limit": 60},
    ),
    "hedges 10 m uniform, sessions of 250 m": (
        (24.94054, 60.17635, 24.94316, 60.17774),
        {
            "grid": "uniform",
            "weighting": "vrf",
            "time_limit": 30,
            "max_session_length": 250,
            "scheduler": "in-process",
        },
    ),
}


def _digest(values: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype=np.int64).tobytes()).hexdigest()[:16]


def fingerprint(area: tuple[float, float, float, float], fields: dict[str, Any]) -> dict:
    """The fingerprint of one plan."""
    plan = osm_kls.plan(area, source=DATA, config=osm_kls.PlanConfig(**fields), progress=False)
    summary = plan.summary()
    with tempfile.TemporaryDirectory() as tmp:
        out = plan.save(Path(tmp) / "plan")
        layers = {}
        for name, _ in pyogrio.list_layers(out / "plan.gpkg"):
            info = pyogrio.read_info(out / "plan.gpkg", layer=name)
            layers[name] = [info["geometry_type"], *map(str, info["fields"])]
        files = sorted(p.name for p in out.iterdir())
    return {
        "status": summary["status"],
        "objective": round(float(summary["objective"]), 3),
        "bound": round(float(summary["bound"]), 3),
        "model": summary["model"],
        "sessions": [
            [s.id, s.platform, s.result.status, round(s.length_m, 3), _digest(s.route.nodes)]
            for s in plan.sessions
        ],
        "segments": [summary["n_segments"], summary["n_covered"], summary["n_unobservable"]],
        "summary_keys": sorted(summary),
        "files": files,
        "layers": layers,
    }


def main() -> None:
    """Record or check the fingerprint file named on the command line."""
    mode, path = sys.argv[1], Path(sys.argv[2])
    prints = {name: fingerprint(area, fields) for name, (area, fields) in CASES.items()}
    if mode == "record":
        path.write_text(json.dumps(prints, indent=1, sort_keys=True) + "\n")
        return
    recorded = json.loads(path.read_text())
    now = json.loads(json.dumps(prints))
    differences = [
        f"{name}: {key}: {recorded[name].get(key)} -> {now[name].get(key)}"
        for name in recorded
        for key in sorted(set(recorded[name]) | set(now.get(name, {})))
        if recorded[name].get(key) != now.get(name, {}).get(key)
    ]
    print("\n".join(differences) or "fingerprint identical")
    sys.exit(1 if differences else 0)


if __name__ == "__main__":
    main()
