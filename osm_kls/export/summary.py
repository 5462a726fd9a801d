"""``summary.json``: the key figures of a plan, for people and scripts."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..plan import Plan

__all__ = ["plan_summary"]


def _number(value: float | None, digits: int = 6) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)


def _unreachable(plan: Plan) -> dict[str, float]:
    """Segments left out because only graph parts the tour cannot reach observe them."""
    from ..plan import UNREACHABLE

    left_out = plan.segment_reason == UNREACHABLE
    return {
        "n_segments": int(np.count_nonzero(left_out)),
        "facade_m": round(float(plan.facades.length[left_out].sum()), 3),
    }


def plan_summary(plan: Plan) -> dict[str, Any]:
    """Return the summary dictionary (keys of DESIGN.md, "Outputs")."""
    import mip
    import pyogrio
    import pyscipopt
    import shapely

    from .. import __version__

    result = plan.result
    selected = plan.selected_edges
    vrf = plan.edge_vrf
    n_observable = int(np.count_nonzero(plan.visibility.observable))
    start = plan.route.lonlat[0]
    return {
        "status": result.status,
        "objective": _number(result.objective),
        "bound": _number(result.bound),
        "gap": _number(result.gap),
        "length_m": round(plan.route.length, 3),
        "heuristic_length_m": _number(plan.heuristic_length_m, 3),
        "n_selected_edges": len(selected),
        "n_legs": len(plan.route.arcs),
        "mean_vrf": _number(float(vrf[selected].mean()) if len(selected) else float("nan")),
        "n_segments": len(plan.facades),
        "n_observable": n_observable,
        "n_covered": int(np.count_nonzero(plan.segment_status == "covered")),
        "n_unobservable": int(np.count_nonzero(plan.segment_status == "unobservable")),
        "unobservable_reasons": {
            str(r): int(n)
            for r, n in zip(
                *np.unique(plan.segment_reason[plan.segment_reason != ""], return_counts=True),
                strict=True,
            )
        },
        "unreachable": _unreachable(plan),
        "start": {"node": plan.route.start, "lon": float(start[0]), "lat": float(start[1])},
        "graph": {
            "n_nodes": plan.graph.n_nodes,
            "n_edges": len(plan.graph.edges),
            "angle_deg": round(plan.graph.angle_deg, 3),
        },
        "model": {
            "formulation": result.formulation,
            "solver": plan.config.solver,
            "n_vars": result.n_vars,
            "n_constraints": result.n_constraints,
            "iterations": result.iterations,
        },
        "timings_s": {k: round(v, 3) for k, v in plan.timings.items()},
        "area": list(plan.scene.area.bounds),
        "source": plan.scene.source,
        "crs": plan.scene.crs.to_string(),
        "config": plan.config.to_dict(),
        "versions": {
            "osm_kls": __version__,
            "mip": mip.__version__,
            "pyscipopt": pyscipopt.__version__,
            "shapely": shapely.__version__,
            "GDAL": pyogrio.__gdal_version_string__,
        },
    }
