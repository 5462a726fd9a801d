"""``make bench ARGS="--part quality"``: does the VRF weighting give a better point cloud?

The paper's open question (section 5; issue 22, item 6). Every scene is planned twice, with
``weighting="length"`` and ``"vrf"`` at the same time limit, and each plan's walk is scanned
with :meth:`osm_kls.Plan.simulate` (the default scanner preset, every :data:`DECIMATE`-th pulse;
the façade-quality figures are those of the full rate, each return standing for
:data:`DECIMATE` pulses). :func:`bench_quality` writes the table and the comparison.
"""

from __future__ import annotations

import statistics
import sys
import time
from typing import Any

import numpy as np

import osm_kls
from osm_kls.simulate.quality import CELL_M, MIN_DENSITY

from .run import AREAS, DATA, _table

__all__ = ["DECIMATE", "SCENES", "TIME_LIMIT", "bench_quality", "comparison", "quality_case"]

#: The bundled scenes of ``benchmarks/run.py`` compared (``dense``, 954 segments, is left out: the
#: part stays near 10 minutes on 2 busy cores).
SCENES = ("campus", "trees", "hedges")
#: Every how many pulses one is cast: the simulations take a tenth of the full rate's time.
DECIMATE = 10
#: Seconds per solve, both weightings alike, unless ``--time-limit`` says otherwise.
TIME_LIMIT = 60.0
#: A segment at or above this completeness counts as well scanned.
WELL_SCANNED = 0.8
#: Completeness differences (points of percent) below this are read as no difference.
NO_DIFFERENCE_PP = 1.0


def quality_case(scene: osm_kls.Scene, weighting: str, time_limit: float) -> dict[str, Any]:
    """Plan ``scene`` with one weighting, simulate its walk, and return the figures of a row."""
    config = osm_kls.PlanConfig(time_limit=time_limit, weighting=weighting)  # type: ignore[arg-type]
    plan = osm_kls.plan(scene, config=config, progress=False)
    began = time.perf_counter()
    simulation = plan.simulate(decimate=DECIMATE)
    sim_s = time.perf_counter() - began
    layer = simulation.layer
    return {
        "status": plan.result.status,
        "walked_m": plan.walked_m,
        "covered_2d": int(np.count_nonzero(plan.segment_status == "covered")),
        "segments": len(layer),
        "density_median": float(np.median(layer.density_median)),
        "density_p10": float(np.median(layer.density_p10)),
        "completeness": float(simulation.summary["completeness"]),
        "completeness_median": float(np.median(layer.completeness)),
        "well_scanned": int(np.count_nonzero(layer.completeness >= WELL_SCANNED)),
        "tops_missed": int(np.count_nonzero(~(layer.highest_m >= layer.height_m - CELL_M))),
        "incidence_median": float(np.nanmedian(layer.incidence_median)),
        "range_median": float(np.nanmedian(layer.range_median)),
        "points": int(layer.points.sum()),
        "sim_s": sim_s,
    }


def _row(scene: str, weighting: str, m: dict[str, Any]) -> list[object]:
    return [
        scene,
        weighting,
        m["status"],
        f"{m['walked_m']:.0f}",
        f"{m['covered_2d']}/{m['segments']}",
        f"{m['density_median']:.0f}",
        f"{m['density_p10']:.0f}",
        f"{100 * m['completeness']:.1f} %",
        f"{100 * m['completeness_median']:.1f} %",
        f"{m['well_scanned']}/{m['segments']}",
        f"{m['tops_missed']}/{m['segments']}",
        f"{m['incidence_median']:.1f}",
        f"{m['range_median']:.1f}",
        f"{m['points'] / 1e6:.1f} M",
        f"{m['sim_s']:.0f}",
    ]


def _percent(new: float, old: float) -> str:
    return f"{100 * (new / old - 1):+.1f} %" if old else "—"


def comparison(cases: dict[str, dict[str, dict[str, Any]]]) -> str:
    """VRF against length, per scene and over all: the sentences under the table."""
    lines, longer, gained = [], [], []
    for scene, by in cases.items():
        length, vrf = by["length"], by["vrf"]
        longer.append(100 * (vrf["walked_m"] / length["walked_m"] - 1))
        gained.append(100 * (vrf["completeness"] - length["completeness"]))
        lines.append(
            f"{scene}: VRF walks {_percent(vrf['walked_m'], length['walked_m'])}, "
            f"completeness {gained[-1]:+.1f} points, median density "
            f"{_percent(vrf['density_median'], length['density_median'])}, p10 density "
            f"{_percent(vrf['density_p10'], length['density_p10'])}, median incidence "
            f"{vrf['incidence_median']:.1f}° against {length['incidence_median']:.1f}°, median "
            f"range {vrf['range_median']:.1f} m against {length['range_median']:.1f} m."
        )
    more, gain = statistics.mean(longer), statistics.mean(gained)
    if abs(gain) < NO_DIFFERENCE_PP:
        verdict = (
            f"No difference in completeness (within {NO_DIFFERENCE_PP:g} point, mean "
            f"{gain:+.1f}) for {more:+.1f} % length on average"
        )
    else:
        verdict = (
            f"VRF gives {gain:+.1f} points of completeness for {more:+.1f} % length on average"
        )
    return " ".join(lines) + f" **{verdict}.**"


def bench_quality(time_limit: float) -> str:
    """Both weightings on every scene of :data:`SCENES`: the table and the answer, as markdown."""
    rows, cases = [], {}
    for name in SCENES:
        scene = osm_kls.load_scene(AREAS[name], source=DATA)
        cases[name] = {w: quality_case(scene, w, time_limit) for w in ("length", "vrf")}
        for weighting, figures in cases[name].items():
            print(f"quality {name} {weighting}: {figures}", file=sys.stderr, flush=True)
            rows.append(_row(name, weighting, figures))
    header = ["scene", "weighting", "solve", "walked m", "covered (2D)"]
    header += ["density median", "density p10", "completeness", "completeness median"]
    header += [f"segments ≥ {WELL_SCANNED:g}", "tops missed", "incidence median °"]
    header += ["range median m"]
    header += ["façade points", "sim s"]

    return (
        f"## Point-cloud quality: length against VRF weighting ({time_limit:g} s per solve)\n\n"
        + _table(header, rows)
        + "\n\nEach scene planned with the defaults and `weighting` as given, at the same time "
        "limit; each walk (as smoothed) scanned by `Plan.simulate` with the default `vlp16` "
        f"preset on a 1.8 m backpack, every {DECIMATE}th pulse only: densities (pts/m² over "
        f"1 m cells of the wall) and façade points are those of the full rate, each return "
        f"standing for {DECIMATE} pulses, so a cell's density moves in steps of {DECIMATE} "
        f"pts/m². Per segment: density median and p10, completeness (wall area in cells of at "
        f"least {MIN_DENSITY:g} pts/m²), incidence (90° head-on) and range medians; the table "
        "gives their medians over all façade segments, completeness also over all façade area. "
        f"*tops missed*: segments whose highest return lies more than {CELL_M:g} m below the top "
        "of their wall, or that get none. "
        "*sim s*: seconds of `Plan.simulate` (decimated), one run, 2 busy cores.\n\n"
        + comparison(cases)
        + "\n"
    )
