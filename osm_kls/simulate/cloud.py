"""``points.laz``: the simulated returns as LAS 1.4 (point format 6), written chunk by chunk.

Coordinates are in the plan's CRS (given as WKT), at millimetre scale with the scene's local
origin as offset. GPS time is adjusted standard GPS time (GPS seconds minus 10⁹, leap seconds
ignored), from the session's start in the plan. The tags of every return are extra bytes
(:data:`EXTRA_DIMENSIONS`); the LAS classification says what was hit
(:data:`CLASSIFICATION`).
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType

import laspy
import numpy as np
import pyproj
from numpy.typing import NDArray

from .rays import Returns
from .scene3d import KINDS

__all__ = ["CLASSIFICATION", "EXTRA_DIMENSIONS", "CloudWriter", "gps_seconds"]

#: Extra bytes of every point: name -> type.
EXTRA_DIMENSIONS: dict[str, type] = {
    "facade_segment": np.int32,
    "building": np.int32,
    "range_m": np.float32,
    "incidence_deg": np.float32,
    "session": np.uint16,
    "channel": np.uint8,
}
#: LAS classification of a return by the kind of triangle hit (ASPRS: 2 ground, 5 high
#: vegetation, 6 building, 1 unclassified).
CLASSIFICATION = {
    KINDS["ground"]: 2,
    KINDS["wall"]: 6,
    KINDS["roof"]: 6,
    KINDS["barrier"]: 1,
    KINDS["trunk"]: 5,
    KINDS["crown"]: 5,
}
#: Millimetres.
SCALE = 0.001
_GPS_EPOCH = datetime(1980, 1, 6, tzinfo=UTC)


def gps_seconds(when: datetime) -> float:
    """Adjusted standard GPS time of a moment (s since the GPS epoch minus 10⁹, no leap s)."""
    return (when - _GPS_EPOCH).total_seconds() - 1e9


class CloudWriter:
    """Write returns to a LAZ file as they come; a context manager.

    Parameters
    ----------
    path
        The ``.laz`` file to create.
    crs
        The plan's CRS, stored as WKT.
    origin
        ``(3,)`` the scene's local origin (m): the returns' ``xyz`` are relative to it.
    """

    def __init__(self, path: Path, crs: pyproj.CRS, origin: NDArray[np.float64]) -> None:
        header = laspy.LasHeader(point_format=6, version="1.4")
        header.add_extra_dims([laspy.ExtraBytesParams(n, t) for n, t in EXTRA_DIMENSIONS.items()])
        header.offsets = np.asarray(origin, float)
        header.scales = np.full(3, SCALE)
        header.add_crs(crs)
        header.global_encoding.gps_time_type = laspy.header.GpsTimeType.STANDARD
        self.header = header
        self.origin = np.asarray(origin, float)
        self.count = 0
        self._writer = laspy.open(
            path,
            mode="w",
            header=header,
            do_compress=True,
            laz_backend=laspy.LazBackend.LazrsParallel,
        )

    def write(self, returns: Returns, session: int, gps_start: float) -> None:
        """Append the returns of one chunk of session ``session`` that began at ``gps_start``."""
        n = len(returns.time)
        if not n:
            return
        points = laspy.ScaleAwarePointRecord.zeros(n, header=self.header)
        xyz = returns.xyz + self.origin
        points.x, points.y, points.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        points.gps_time = gps_start + returns.time
        lookup = np.zeros(max(KINDS.values()) + 1, np.uint8)
        lookup[list(CLASSIFICATION)] = list(CLASSIFICATION.values())
        points.classification = lookup[returns.kind]
        points.return_number = np.ones(n, np.uint8)
        points.number_of_returns = np.ones(n, np.uint8)
        points.facade_segment = returns.segment
        points.building = returns.building
        points.range_m = returns.range_m
        points.incidence_deg = returns.incidence_deg
        points.session = np.full(n, session, np.uint16)
        points.channel = returns.channel
        self._writer.write_points(points)
        self.count += n

    def __enter__(self) -> CloudWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._writer.close()
