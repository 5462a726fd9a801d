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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = [
    "NON_TARGET_BUILDINGS",
    "OPENING_WIDTH_M",
    "RULES",
    "TAG_KEYS",
    "FeatureRule",
    "osmnx_tags",
]

Role = Literal["building", "blocker", "no_go", "opening"]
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

#: Every OSM key the rules read.
TAG_KEYS: tuple[str, ...] = tuple(dict.fromkeys(rule.key for rule in RULES))


def osmnx_tags() -> dict[str, bool | str | list[str]]:
    """Return the ``tags`` argument for osmnx's ``features_from_*`` matching :data:`RULES`."""
    tags: dict[str, bool | str | list[str]] = {}
    for rule in RULES:
        if rule.values is None:
            tags[rule.key] = True
        elif tags.get(rule.key) is not True:
            current = tags.get(rule.key, [])
            assert isinstance(current, list)
            tags[rule.key] = [*current, *rule.values]
    return tags
