"""The ``osm-kls simulate`` command: the point cloud a saved plan will give, and its quality."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["add_simulate_command", "run_simulate"]


def add_simulate_command(commands: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand (handled by :func:`run_simulate`)."""
    from .simulate.run import POINTS
    from .simulate.scanners import preset_names

    simulate = commands.add_parser(
        "simulate",
        help="simulate the laser scan of a saved plan in 3D: points.laz and façade quality",
        description="Walk every session of a saved plan with a scanner model on a 3D scene "
        "extruded from the OSM heights, cast the pulses with Embree, and write points.laz, the "
        "facade_quality layer of plan.gpkg, quality.png and a 'quality' block in summary.json.",
    )
    simulate.add_argument("plan_dir", type=Path, metavar="PLAN_DIR", help="folder written by plan")
    simulate.add_argument(
        "--scanner",
        default="vlp16",
        metavar="NAME|FILE.toml",
        help=f"a preset ({', '.join(preset_names())}) or a TOML file of the same layout "
        "(default: %(default)s)",
    )
    simulate.add_argument(
        "--mount-height",
        type=float,
        metavar="M",
        help="scanner height above ground, m (1.8 backpack, 0.5 robot; default: the scanner's)",
    )
    simulate.add_argument(
        "--points",
        choices=POINTS,
        default="facades",
        help="returns written to points.laz: on façades, all, or no file (default: %(default)s)",
    )
    simulate.add_argument(
        "--decimate",
        type=int,
        default=1,
        metavar="N",
        help="fire every N-th pulse only (densities are still given at the full rate)",
    )
    simulate.add_argument(
        "--helios",
        action="store_true",
        help="also write a HELIOS++ hand-off into PLAN_DIR/helios (scene OBJ, trajectories, "
        "survey)",
    )
    simulate.add_argument("--overwrite", action="store_true", help="replace an earlier simulation")
    simulate.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_simulate(args: argparse.Namespace) -> int:
    """Run ``osm-kls simulate``; return the exit code (errors go to the caller)."""
    from .simulate.output import simulate_plan_folder
    from .simulate.scanners import load_scanner

    scanner = load_scanner(args.scanner).with_mount_height(args.mount_height)
    simulation = simulate_plan_folder(
        args.plan_dir,
        scanner,
        points=args.points,
        decimate=args.decimate,
        overwrite=args.overwrite,
        helios=args.helios,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    q = simulation.summary
    print(
        f"simulated {q['simulated_s']:.0f} s of walk with {q['scanner']} at "
        f"{q['mount_height_m']:g} m: {q['returns']} returns ({q['points_written']} written), "
        f"façade completeness {q['completeness']:.1%} at {q['min_density']:g} pts/m², "
        f"{q['segments_without_points']} segments without points; written to {args.plan_dir}"
    )
    return 0
