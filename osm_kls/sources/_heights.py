r"""Heights of buildings, barriers and trees from their OSM tags (:data:`osm_kls.tags.HEIGHT_KEYS`).

A building's ``height`` comes from the first rule that gives one, named in ``height_source``:

``height``
    The ``height`` tag, in metres (``"12"``, ``"12 m"``, ``"12,5"``) or feet (``"40'"``,
    ``"40 ft"``, ``"40'6\\""``).
``levels``
    ``building:levels`` plus ``roof:levels``, times :data:`osm_kls.tags.LEVEL_HEIGHT_M`.
``type``
    :data:`osm_kls.tags.BUILDING_HEIGHT_M` of its ``building=*`` value.
``default``
    :data:`osm_kls.tags.DEFAULT_BUILDING_HEIGHT_M`.

``min_height`` is the ``min_height`` tag, else ``building:min_level`` storeys, else 0. Blockers
take their ``height`` tag (``height``) or :data:`osm_kls.tags.BLOCKER_HEIGHT_M` (``default``);
trees also their ``diameter_crown`` (``crown_m``). A value that cannot be read (``"tall"``,
``"-3"``, a ``min_height`` at or above the height) falls back to the next rule, and all of them
are counted in one warning.
"""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from .. import tags

log = logging.getLogger(__name__)

#: The height columns of the normalised feature table.
HEIGHT_COLUMNS = ["height", "min_height", "height_source", "crown_m"]
#: Those kept in :attr:`osm_kls.Scene.buildings` and in :attr:`osm_kls.Scene.obstacles`.
BUILDING_HEIGHTS = ("height", "min_height", "height_source")
OBSTACLE_HEIGHTS = ("height", "height_source", "crown_m")

_FOOT_M = 0.3048
_METRES = r"^\s*(\d+(?:[.,]\d+)?)\s*(?:m|metres?|meters?)?\s*$"
_FEET = r"^\s*(\d+(?:\.\d+)?)\s*(?:'|ft|feet)\s*(?:(\d+(?:\.\d+)?)\s*(?:\"|in))?\s*$"


def parse_length(values: pd.Series) -> NDArray[np.float64]:
    """Lengths in metres from OSM length tags; NaN where missing, unreadable or not positive."""
    text = values.astype("string")
    metres = pd.to_numeric(
        text.str.extract(_METRES, expand=False).str.replace(",", "."), errors="coerce"
    )
    feet = text.str.extract(_FEET, expand=True)
    in_feet = pd.to_numeric(feet[0], errors="coerce") * _FOOT_M + pd.to_numeric(
        feet[1], errors="coerce"
    ).fillna(0.0) * (_FOOT_M / 12)
    value = metres.fillna(in_feet).to_numpy(dtype=float, na_value=np.nan)
    return np.where(value > 0, value, np.nan)


def _levels(values: pd.Series) -> NDArray[np.float64]:
    """Storey counts (``"4"``, ``"2.5"``); NaN where missing, unreadable or negative."""
    number = pd.to_numeric(values.astype("string").str.strip(), errors="coerce")
    value = number.to_numpy(dtype=float, na_value=np.nan)
    return np.where(value >= 0, value, np.nan)


def feature_heights(
    raw: pd.DataFrame, role: NDArray[np.object_], kind: NDArray[np.object_], source_name: str
) -> pd.DataFrame:
    """The :data:`HEIGHT_COLUMNS` of each feature (NaN heights for roles without one).

    Parameters
    ----------
    raw
        One row per feature, a column per key of :data:`osm_kls.tags.HEIGHT_KEYS` (missing
        columns: absent tags).
    role, kind
        The feature's role and kind (:mod:`osm_kls.sources._classify`).
    source_name
        Named in the warning that counts unreadable values.
    """

    def column(key: str) -> pd.Series:
        if key in raw.columns:
            return raw[key].reset_index(drop=True)
        return pd.Series(pd.NA, index=range(len(raw)), dtype="string")

    def given(key: str) -> NDArray[np.bool_]:
        return column(key).notna().to_numpy(dtype=bool)

    tagged = parse_length(column("height"))
    levels = _levels(column("building:levels"))
    roof = np.nan_to_num(_levels(column("roof:levels")))
    is_building = np.asarray(role == "building", bool)
    is_blocker = np.asarray(np.isin(role, ("blocker", "no_go")), bool)
    kind_text = pd.Series(kind, dtype=object).astype(str)
    by_type = kind_text.map(tags.BUILDING_HEIGHT_M).to_numpy(dtype=float, na_value=np.nan)
    by_kind = kind_text.map(tags.BLOCKER_HEIGHT_M).to_numpy(dtype=float, na_value=np.nan)

    minimum = parse_length(column("min_height"))
    min_level = _levels(column("building:min_level")) * tags.LEVEL_HEIGHT_M
    minimum = np.where(np.isfinite(minimum), minimum, np.nan_to_num(min_level))
    top = np.select(
        [np.isfinite(tagged), np.isfinite(levels) & (levels > 0)],
        [tagged, (levels + roof) * tags.LEVEL_HEIGHT_M],
        default=np.nan,
    )
    bad_minimum = is_building & np.isfinite(top) & (minimum >= top)
    minimum = np.where(bad_minimum, 0.0, minimum)
    source = np.select(
        [np.isfinite(tagged), np.isfinite(top), np.isfinite(by_type)],
        ["height", "levels", "type"],
        default="default",
    ).astype(object)
    fallback = np.where(
        is_building,
        np.where(np.isfinite(by_type), by_type, tags.DEFAULT_BUILDING_HEIGHT_M),
        np.where(np.isfinite(by_kind), by_kind, tags.DEFAULT_BUILDING_HEIGHT_M),
    )
    height = np.where(np.isfinite(top) & (is_building | np.isfinite(tagged)), top, fallback)
    source = np.where(is_blocker & ~np.isfinite(tagged), "default", source)
    crown = parse_length(column("diameter_crown"))
    is_tree = np.isin(kind_text.to_numpy(), ("tree", "tree_row"))
    unreadable = (given("height") & ~np.isfinite(tagged)) | bad_minimum
    unreadable |= given("building:levels") & ~np.isfinite(levels) & is_building
    unreadable |= given("diameter_crown") & ~np.isfinite(crown) & is_tree
    has_height = is_building | is_blocker
    unreadable &= has_height
    if unreadable.any():
        log.warning(
            "%s: %d unreadable height tags (height, min_height, building:levels or "
            "diameter_crown) replaced by the defaults of osm_kls.tags",
            source_name,
            int(unreadable.sum()),
        )
    return pd.DataFrame(
        {
            "height": np.where(has_height, height, np.nan),
            "min_height": np.where(is_building, minimum, 0.0),
            "height_source": np.where(has_height, source, ""),
            "crown_m": np.where(
                is_tree, np.where(np.isfinite(crown), crown, tags.CROWN_DIAMETER_M), np.nan
            ),
        }
    )


def with_heights(features: pd.DataFrame, source_name: str) -> pd.DataFrame:
    """``features`` with the :data:`HEIGHT_COLUMNS` (from its tag columns) if it lacks them."""
    if "height" in features.columns:
        return features
    role, kind = features.role.to_numpy(), features.kind.to_numpy()
    heights = feature_heights(features, role, kind, source_name).set_index(features.index)
    return features.join(heights)
