"""``quality.png``: each façade segment coloured by the completeness the simulated cloud gives."""

from __future__ import annotations

from pathlib import Path

import geopandas as gpd
import numpy as np

__all__ = ["write_quality_map"]

#: Margin round the walks and the façades (m).
_MARGIN_M = 15.0


def write_quality_map(
    quality: gpd.GeoDataFrame, layers: dict[str, gpd.GeoDataFrame], path: Path
) -> None:
    """Buildings in grey, the walks in red, façades from red (0) to green (complete)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(11, 8))
    layers["buildings"].plot(ax=ax, color="0.85", edgecolor="0.6", linewidth=0.3)
    layers["route"].plot(ax=ax, color="#e41a1c", linewidth=0.8, alpha=0.7)
    if len(quality):
        quality.plot(
            ax=ax,
            column="completeness",
            cmap="RdYlGn",
            vmin=0.0,
            vmax=1.0,
            linewidth=2.5,
            legend=True,
            legend_kwds={"label": "façade completeness (share of wall cells)"},
        )
    x0, y0, x1, y1 = layers["route"].total_bounds
    if len(quality):
        qx0, qy0, qx1, qy1 = quality.total_bounds
        x0, y0, x1, y1 = min(x0, qx0), min(y0, qy0), max(x1, qx1), max(y1, qy1)
    ax.set_xlim(x0 - _MARGIN_M, x1 + _MARGIN_M)
    ax.set_ylim(y0 - _MARGIN_M, y1 + _MARGIN_M)
    total = float(np.sum(quality.length)) if len(quality) else 0.0
    ax.set_title(f"Simulated façade completeness, {len(quality)} segments, {total:.0f} m")
    ax.set_axis_off()
    ax.set_aspect("equal")
    figure.savefig(path, dpi=150, bbox_inches="tight", format="png")
    plt.close(figure)
