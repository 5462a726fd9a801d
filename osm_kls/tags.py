"""Which OpenStreetMap features play which role in a scene: the one table to edit.

Roles
-----
``building``
    Every ``building=*`` polygon. Targets are the buildings intersecting the area whose value is
    not in :data:`NON_TARGET_BUILDINGS`; every building blocks sight and travel.
``blocker``
    Obstacles that block sight and travel (A_v): walls, fences, hedges, trees.
``no_go``
    Areas that block travel only (A_n): water, pools, retaining walls.
``opening``
    Gates and entrances: a gap of :data:`OPENING_WIDTH_M` in a barrier for travel.
``way``, ``passage``
    ``highway=*`` ways people can walk along (:func:`way_roles`); a ``passage`` is one that may
    run through a building (``tunnel=building_passage``, ``covered=yes``, or ``tunnel=yes`` at
    ground level). Its ``half_width`` is half its ``width`` tag (:func:`parse_width`), else
    half of :data:`PASSAGE_WIDTH_M`.
``entrance``
    ``entrance=*`` nodes: building entrances, usually on walls.

A feature that matches a rule of :data:`RULES` is not read as a way or an entrance too (the
first role wins); ``building:part=*`` is not read at all, so a building never counts twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

__all__ = [
    "NON_TARGET_BUILDINGS",
    "OPENING_WIDTH_M",
    "PASSAGE_WIDTH_M",
    "RULES",
    "TAG_KEYS",
    "FeatureRule",
    "osmnx_tags",
    "parse_width",
    "way_roles",
]
# Heights (building, barrier and tree) are parsed in :mod:`osm_kls.sources._heights`.

Role = Literal["building", "blocker", "no_go", "opening", "way", "passage", "entrance"]
Shape = Literal["area", "line", "point"]


@dataclass(frozen=True)
class FeatureRule:
    """How one kind of OSM feature enters the scene.

    Parameters
    ----------
    key, values
        The OSM tag; ``values=None`` matches any value.
    role
        See the module docstring.
    shape
        ``"area"`` features keep their polygon; ``"line"`` features are buffered by
        ``half_width`` (closed ways included, as GDAL and osmnx disagree on those);
        ``"point"`` features become disks of radius ``half_width``.
    half_width
        Buffer distance in metres for lines and points.
    """

    key: str
    values: tuple[str, ...] | None
    role: Role
    shape: Shape
    half_width: float = 0.0

    @property
    def kind(self) -> str:
        """Short name of the feature kind, e.g. ``"fence"`` or ``"building"``."""
        return self.values[0] if self.values and len(self.values) == 1 else self.key


# First matching rule wins.
RULES: tuple[FeatureRule, ...] = (
    FeatureRule("building", None, "building", "area"),
    FeatureRule("barrier", ("wall",), "blocker", "line", 0.25),
    FeatureRule("barrier", ("city_wall",), "blocker", "line", 0.25),
    FeatureRule("barrier", ("fence",), "blocker", "line", 0.25),
    FeatureRule("barrier", ("hedge",), "blocker", "line", 0.5),
    FeatureRule("barrier", ("retaining_wall",), "no_go", "line", 0.25),
    FeatureRule("barrier", ("gate",), "opening", "point"),
    FeatureRule("barrier", ("entrance",), "opening", "point"),
    FeatureRule("natural", ("tree",), "blocker", "point", 0.5),
    FeatureRule("natural", ("tree_row",), "blocker", "line", 0.5),
    FeatureRule("natural", ("water",), "no_go", "area"),
    FeatureRule("waterway", ("riverbank",), "no_go", "area"),
    FeatureRule("landuse", ("basin",), "no_go", "area"),
    FeatureRule("landuse", ("reservoir",), "no_go", "area"),
    FeatureRule("leisure", ("swimming_pool",), "no_go", "area"),
)

#: ``building=*`` values that are never survey targets (they still block sight and travel).
NON_TARGET_BUILDINGS: frozenset[str] = frozenset({"roof"})

#: Width of the travel gap a gate or entrance opens in a barrier (m).
OPENING_WIDTH_M = 1.5

#: Width of a passage whose ``width`` tag is missing or unreadable (m): a common gateway.
PASSAGE_WIDTH_M = 3.0

#: ``highway=*`` values nobody walks along: not built (yet, or any more).
UNWALKABLE_HIGHWAYS: frozenset[str] = frozenset({"proposed", "construction", "abandoned", "razed"})
#: Prefixes of ``highway=*`` values for motor roads only (``motorway_link``, ``trunk``, ...).
MOTOR_ROAD_PREFIXES: tuple[str, ...] = ("motorway", "trunk")

#: The OSM keys :func:`way_roles` reads.
WAY_KEYS: tuple[str, ...] = (
    "highway",
    "tunnel",
    "covered",
    "layer",
    "level",
    "width",
    "entrance",
)

#: The OSM keys that give features their height (:mod:`osm_kls.sources._heights`).
HEIGHT_KEYS: tuple[str, ...] = (
    "height",
    "min_height",
    "building:levels",
    "roof:levels",
    "building:min_level",
    "diameter_crown",
)

#: Every OSM key the rules read.
TAG_KEYS: tuple[str, ...] = tuple(
    dict.fromkeys([*(rule.key for rule in RULES), *WAY_KEYS, *HEIGHT_KEYS])
)

#: Height of one storey (m), for ``building:levels``, ``roof:levels`` and
#: ``building:min_level``: 3 m is the figure of the OSM wiki's "Simple 3D buildings" page.
LEVEL_HEIGHT_M = 3.0
#: Height (m) of a building without ``height`` or ``building:levels``, by its ``building=*``
#: value: typical storeys of the type times :data:`LEVEL_HEIGHT_M`.
BUILDING_HEIGHT_M: dict[str, float] = {
    "house": 6.0,
    "detached": 6.0,
    "semidetached_house": 6.0,
    "terrace": 9.0,
    "residential": 15.0,
    "apartments": 15.0,
    "commercial": 12.0,
    "office": 15.0,
    "retail": 6.0,
    "industrial": 9.0,
    "warehouse": 9.0,
    "church": 15.0,
    "public": 12.0,
    "university": 15.0,
    "school": 9.0,
    "greenhouse": 4.0,
    "glasshouse": 4.0,
    "garage": 3.0,
    "garages": 3.0,
    "shed": 3.0,
    "hut": 3.0,
    "kiosk": 3.0,
    "roof": 4.0,
}
#: Height (m) of a building whose type :data:`BUILDING_HEIGHT_M` does not list.
DEFAULT_BUILDING_HEIGHT_M = 9.0
#: Height (m) of a blocker without a ``height`` tag, by kind.
BLOCKER_HEIGHT_M: dict[str, float] = {
    "wall": 2.0,
    "city_wall": 4.0,
    "fence": 1.5,
    "hedge": 1.5,
    "tree": 10.0,
    "tree_row": 10.0,
    "retaining_wall": 1.0,
}
#: Crown diameter (m) of a tree without ``diameter_crown``.
CROWN_DIAMETER_M = 6.0

_WIDTH = r"^\s*(\d+(?:[.,]\d+)?)\s*(?:m|metres?|meters?)?\s*$"


def parse_width(width: pd.Series) -> NDArray[np.float64]:
    """Widths in metres from ``width`` tags (``"3"``, ``"3 m"``, ``"3.5"``, ``"2,5"``).

    Missing, unreadable (``"narrow"``, feet) and non-positive values become
    :data:`PASSAGE_WIDTH_M`.
    """
    number = width.astype("string").str.extract(_WIDTH, expand=False).str.replace(",", ".")
    value = pd.to_numeric(number, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    return np.where(np.isfinite(value) & (value > 0), value, PASSAGE_WIDTH_M)


def way_roles(raw: pd.DataFrame) -> tuple[NDArray[np.object_], NDArray[np.float64]]:
    """The ``way``/``passage``/``entrance`` role of each raw feature, and its half width (m).

    Parameters
    ----------
    raw
        One row per feature, a column per key of :data:`WAY_KEYS` (missing columns: absent
        tags).

    Returns
    -------
    role, half_width
        ``None`` where the feature is none of these. A ``highway=*`` feature is a ``way``
        unless its value is in :data:`UNWALKABLE_HIGHWAYS` or starts with a
        :data:`MOTOR_ROAD_PREFIXES`, or it lies below ground (a negative ``layer``, or a
        ``tunnel=yes`` on a negative ``level``, e.g. ``-1`` or ``-2;-1``); it is a ``passage``
        with ``tunnel=building_passage``, ``covered=yes``, or ``tunnel=yes`` at ground level (no
        ``layer`` or ``layer=0``). ``entrance=*`` features without ``highway`` are entrances.
    """

    def column(key: str) -> pd.Series:
        if key in raw.columns:
            return raw[key].astype("string").str.strip().str.lower()
        return pd.Series(pd.NA, index=raw.index, dtype="string")

    highway, tunnel = column("highway"), column("tunnel")
    layer = _leading_number(column("layer"))
    is_tunnel = (tunnel == "yes").to_numpy(dtype=bool, na_value=False)
    walkable = (
        highway.notna()
        & ~highway.isin(UNWALKABLE_HIGHWAYS)
        & ~highway.fillna("").str.startswith(MOTOR_ROAD_PREFIXES)
    ).to_numpy(dtype=bool)
    walkable &= ~((layer < 0) | (is_tunnel & (_leading_number(column("level")) < 0)))
    through = ((tunnel == "building_passage") | (column("covered") == "yes")).to_numpy(
        dtype=bool, na_value=False
    ) | (is_tunnel & (layer == 0))
    role = np.full(len(raw), None, dtype=object)
    role[walkable] = "way"
    role[walkable & through] = "passage"
    role[column("entrance").notna().to_numpy(dtype=bool) & highway.isna().to_numpy(dtype=bool)] = (
        "entrance"
    )
    half_width = np.where(role == "passage", parse_width(column("width")) / 2, 0.0)
    return role, half_width


def _leading_number(values: pd.Series) -> NDArray[np.float64]:
    """The first number of each tag value (``"-1"``, ``"-2;-1"``), 0 where there is none."""
    number = values.str.extract(r"^\s*(-?\d+(?:\.\d+)?)", expand=False)
    return pd.to_numeric(number, errors="coerce").fillna(0.0).to_numpy(dtype=float)


def osmnx_tags() -> dict[str, bool | str | list[str]]:
    """Return the ``tags`` argument for osmnx's ``features_from_*`` matching :data:`RULES`."""
    tags: dict[str, bool | str | list[str]] = {"highway": True, "entrance": True}
    for rule in RULES:
        if rule.values is None:
            tags[rule.key] = True
        elif tags.get(rule.key) is not True:
            current = tags.get(rule.key, [])
            assert isinstance(current, list)
            tags[rule.key] = [*current, *rule.values]
    return tags
