"""``map.png`` and ``Plan.plot``: buildings, obstacles, façade coverage and the tours.

A campaign's sessions are drawn each in its colour (:func:`~.styles.session_colour`, as in
QGIS) and labelled with their number on the map; up to :data:`LEGEND_SESSIONS` sessions also
get a legend line each (``Session k (… m)``), more get one line per platform instead, so the map
stays one page whatever the number of sessions. Transfer walks between sessions are dashed,
enclosed parts (no mapped way gets there) hatched; a single tour keeps one colour.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import geopandas as gpd
import numpy as np
import shapely

from .fieldfiles import field_points
from .styles import session_colour

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["plot_plan", "write_map"]

_COVERED, _UNOBSERVABLE, _ROUTE = "#1a9641", "#d7191c", "#2b83ba"
_ENCLOSED, _ENCLOSED_FILL, _TRANSFER = "#c80078", "#c8007840", "#555555"
#: Campaigns with more sessions than this get a legend line per platform, not per session.
LEGEND_SESSIONS = 12


def plot_plan(
    layers: dict[str, gpd.GeoDataFrame], ax: Axes | None = None, *, arrows: int = 40
) -> Axes:
    """Draw the plan on ``ax`` (a new figure when ``None``) and return the axes.

    Parameters
    ----------
    layers
        The plan's layers (:meth:`osm_kls.Plan.to_geodataframes`), in the local CRS.
    ax
        Matplotlib axes to draw on.
    arrows
        About how many direction arrows to draw along the tours (shared among the sessions).
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if ax is None:
        _, ax = plt.subplots(figsize=(11, 8))
    buildings, obstacles, facades = layers["buildings"], layers["obstacles"], layers["facades"]
    covered = facades.status == "covered"
    for frame, style in (
        (buildings[~buildings.is_target], {"color": "#bdbdbd", "linewidth": 0}),
        (layers["targets"], {"color": "#e0c89c", "edgecolor": "#8c6d31", "linewidth": 0.5}),
        (obstacles[obstacles.role == "blocker"], {"color": "#4d9221", "linewidth": 0}),
        (obstacles[obstacles.role == "no_go"], {"color": "#6baed6", "linewidth": 0}),
        (facades[covered], {"color": _COVERED, "linewidth": 2.5}),
        (facades[~covered], {"color": _UNOBSERVABLE, "linewidth": 2.5}),
    ):
        if len(frame):
            frame.plot(ax=ax, **style)
    enclosed = layers["enclosed"]
    if len(enclosed):
        enclosed.plot(
            ax=ax,
            facecolor=_ENCLOSED_FILL,
            edgecolor=_ENCLOSED,
            hatch="///",
            linewidth=0.8,
            zorder=4,
        )
    route = layers["route"].sort_values("session", kind="stable")
    several = len(route) > 1
    handles = _draw_sessions(ax, route, max(1, arrows // len(route)))
    legs = layers["route_legs"]
    for leg in legs.geometry[legs.kind == "transfer"]:
        xy = shapely.get_coordinates(leg)
        ax.plot(xy[:, 0], xy[:, 1], color=_TRANSFER, linewidth=1.2, linestyle="--", zorder=4)
    points = field_points(layers)
    for start in points.geometry[points.kind == "start"]:
        ax.plot(
            start.x, start.y, marker="*", color="black", markersize=9 if several else 16, zorder=7
        )
    for tie in points.geometry[points.kind == "tie"]:
        ax.plot(tie.x, tie.y, marker="D", color="#ff7f00", markersize=9, zorder=7)
    _scale_bar(ax)
    _north_arrow(ax)
    handles += [
        Line2D([], [], color=_COVERED, linewidth=3, label="façade covered"),
        Line2D([], [], color=_UNOBSERVABLE, linewidth=3, label="façade unobservable"),
        Line2D([], [], color="black", marker="*", linestyle="", markersize=12, label="start"),
        Line2D([], [], color="#ff7f00", marker="D", linestyle="", label="tie point"),
        Line2D([], [], color="#4d9221", linewidth=4, label="blocker"),
    ]
    if (legs.kind == "transfer").any():
        handles.append(
            Line2D([], [], color=_TRANSFER, linestyle="--", label="transfer between sessions")
        )
    if len(enclosed):
        handles.append(
            Patch(
                facecolor=_ENCLOSED_FILL,
                edgecolor=_ENCLOSED,
                hatch="///",
                label="enclosed: no mapped way",
            )
        )
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    first = route.iloc[0]
    if several:
        ax.set_title(
            f"osm_kls survey campaign: {len(route)} sessions on {route.platform.nunique()} "
            f"platforms, {route.walked_m.sum():.1f} m walked, {first.weighting} weighting"
        )
    else:
        gap = "" if first.status == "optimal" else f", gap {first.gap:.1%}"
        ax.set_title(
            f"osm_kls survey tour: {first.walked_m:.1f} m walked, {first.weighting} weighting, "
            f"{first.status}{gap}"
        )
    ax.set_aspect("equal")
    ax.set_axis_off()
    return ax


def _draw_sessions(ax: Axes, route: gpd.GeoDataFrame, arrows: int) -> list[Any]:
    """Draw every session's walk, number the sessions of a campaign; return legend handles."""
    from matplotlib.lines import Line2D

    several = len(route) > 1
    colours = {
        row.session: "#{:02x}{:02x}{:02x}".format(*session_colour(row.session))
        if several
        else _ROUTE
        for row in route.itertuples()
    }
    for row in route.itertuples():
        xy = shapely.get_coordinates(row.geometry)
        _draw_tour(ax, xy, colours[row.session], arrows)
        if several:
            at = shapely.line_interpolate_point(row.geometry, 0.5, normalized=True)
            ax.annotate(
                str(row.session),
                (at.x, at.y),
                fontsize=7,
                fontweight="bold",
                ha="center",
                color=colours[row.session],
                zorder=8,
                bbox={
                    "boxstyle": "round,pad=0.15",
                    "fc": "white",
                    "ec": colours[row.session],
                    "lw": 0.6,
                },
            )
    if not several:
        return [
            Line2D(
                [], [], color=_ROUTE, linewidth=2, label=f"tour ({route.walked_m.iloc[0]:.0f} m)"
            )
        ]
    if len(route) <= LEGEND_SESSIONS:
        return [
            Line2D(
                [],
                [],
                color=colours[row.session],
                linewidth=2,
                label=f"Session {row.session} ({row.walked_m:.0f} m)",
            )
            for row in route.itertuples()
        ]
    return [
        Line2D(
            [],
            [],
            color="black",
            linewidth=2,
            label=f"platform {p}: {len(rows)} sessions, {rows.walked_m.sum() / 1000:.1f} km walked",
        )
        for p, rows in route.groupby("platform")
    ]


def _draw_tour(ax: Axes, xy: np.ndarray, colour: str, arrows: int) -> None:
    """One closed tour as a line with about ``arrows`` direction arrows."""
    ax.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=1.8, zorder=5)
    step = max(1, len(xy) // arrows)
    mid = (xy[:-1] + xy[1:]) / 2
    d = np.diff(xy, axis=0)
    ax.quiver(
        mid[::step, 0],
        mid[::step, 1],
        d[::step, 0],
        d[::step, 1],
        color=colour,
        angles="xy",
        scale_units="xy",
        scale=None,
        width=0.004,
        zorder=6,
        headwidth=4,
        pivot="mid",
    )


def _scale_bar(ax: Axes) -> None:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    target = (x1 - x0) / 5
    length = next(v for v in (500, 200, 100, 50, 20, 10, 5, 2, 1) if v <= target)
    x, y = x0 + (x1 - x0) * 0.04, y0 + (y1 - y0) * 0.04
    ax.plot([x, x + length], [y, y], color="black", linewidth=3, solid_capstyle="butt")
    ax.text(x + length / 2, y + (y1 - y0) * 0.012, f"{length} m", ha="center", fontsize=9)


def _north_arrow(ax: Axes) -> None:
    ax.annotate(
        "N",
        xy=(0.04, 0.95),
        xytext=(0.04, 0.85),
        xycoords="axes fraction",
        ha="center",
        fontsize=12,
        fontweight="bold",
        arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5},
    )


def write_map(layers: dict[str, gpd.GeoDataFrame], path: Path, **savefig: Any) -> None:
    """Write the plan figure (:func:`plot_plan`) as a PNG (``dpi``, default 150)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(11, 8))
    plot_plan(layers, ax)
    figure.savefig(path, dpi=savefig.get("dpi", 150), bbox_inches="tight")
    plt.close(figure)
