"""The buildings of an ``.osm.pbf`` file that reference nodes the file does not hold.

GDAL's OSM driver does not say which ways lost nodes (see :mod:`osm_kls.sources._cut`), so
this reads the file's blocks itself: node ids and coordinates, and the node references of the
ways and the members of the relations that carry a ``building`` tag. The packed fields are
decoded with numpy; only the messages of ways and relations are walked one by one.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ._cut import CutBuilding, runs_of

__all__ = ["cut_buildings_pbf"]

_Field = tuple[int, int | memoryview]


def cut_buildings_pbf(path: Path) -> list[CutBuilding]:
    """The buildings of ``path`` with missing nodes or members, with the nodes that remain."""
    ids: list[NDArray[np.int64]] = []
    coords: list[NDArray[np.float64]] = []
    ways: dict[int, tuple[str, NDArray[np.int64]]] = {}
    relations: list[tuple[int, str, NDArray[np.int64]]] = []
    way_refs: dict[int, NDArray[np.int64]] = {}
    for block in _data_blocks(path):
        _read_block(block, ids, coords, ways, relations, way_refs)
    node_id = np.concatenate(ids) if ids else np.zeros(0, np.int64)
    node_xy = np.concatenate(coords) if coords else np.zeros((0, 2))
    order = np.argsort(node_id)
    node_id, node_xy = node_id[order], node_xy[order]

    def present(refs: NDArray[np.int64]) -> tuple[list[NDArray[np.float64]], bool]:
        """The runs of nodes of a way that the file holds, and whether it holds them all."""
        at = np.clip(np.searchsorted(node_id, refs), 0, max(len(node_id) - 1, 0))
        found = node_id[at] == refs if len(node_id) else np.zeros(len(refs), bool)
        return runs_of(node_xy[at], found), bool(found.all())

    cut: list[CutBuilding] = []
    for way_id, (value, refs) in ways.items():
        runs, complete = present(refs)
        if not complete:
            cut.append((f"way/{way_id}", value, runs, False))
    for rel_id, value, members in relations:
        parts = [present(way_refs[m]) for m in members if m in way_refs]
        if len(parts) < len(members) or not all(complete for _, complete in parts):
            cut.append((f"relation/{rel_id}", value, [r for runs, _ in parts for r in runs], True))
    return cut


def _data_blocks(path: Path) -> Iterator[bytes]:
    """The uncompressed ``OSMData`` blocks of a PBF file."""
    data = memoryview(path.read_bytes())
    pos = 0
    while pos + 4 <= len(data):
        size = int.from_bytes(data[pos : pos + 4], "big")
        header = dict(_fields(data[pos + 4 : pos + 4 + size]))
        pos += 4 + size
        length = int(header[3])  # type: ignore[call-overload]
        blob = dict(_fields(data[pos : pos + length]))
        pos += length
        if bytes(header[1]) != b"OSMData":  # type: ignore[arg-type]
            continue
        yield bytes(blob[1]) if 1 in blob else zlib.decompress(blob[3])  # type: ignore[arg-type]


def _read_block(
    block: bytes,
    ids: list[NDArray[np.int64]],
    coords: list[NDArray[np.float64]],
    ways: dict[int, tuple[str, NDArray[np.int64]]],
    relations: list[tuple[int, str, NDArray[np.int64]]],
    way_refs: dict[int, NDArray[np.int64]],
) -> None:
    fields = list(_fields(memoryview(block)))
    strings = [bytes(v).decode() for f, v in _fields(_one(fields, 1)) if f == 1]  # type: ignore[arg-type]
    scalars = {f: v for f, v in fields if isinstance(v, int)}
    granularity, lat0, lon0 = scalars.get(17, 100), scalars.get(19, 0), scalars.get(20, 0)
    for group in (v for f, v in fields if f == 2):
        for kind, message in _fields(group):  # type: ignore[arg-type]
            assert isinstance(message, memoryview)
            if kind == 2:  # DenseNodes
                dense = dict(_fields(message))
                ids.append(np.cumsum(_packed(dense.get(1), signed=True)))
                lat = np.cumsum(_packed(dense.get(8), signed=True))
                lon = np.cumsum(_packed(dense.get(9), signed=True))
                coords.append(
                    1e-9 * np.column_stack([lon0 + granularity * lon, lat0 + granularity * lat])
                )
            elif kind == 1:  # Node
                node = dict(_fields(message))
                ids.append(np.array([_zigzag(int(node[1]))]))  # type: ignore[call-overload]
                lat, lon = _zigzag(int(node[8])), _zigzag(int(node[9]))  # type: ignore[call-overload]
                coords.append(
                    1e-9 * np.array([[lon0 + granularity * lon, lat0 + granularity * lat]])
                )
            elif kind in (3, 4):
                _read_element(kind, message, strings, ways, relations, way_refs)


def _read_element(
    kind: int,
    message: memoryview,
    strings: list[str],
    ways: dict[int, tuple[str, NDArray[np.int64]]],
    relations: list[tuple[int, str, NDArray[np.int64]]],
    way_refs: dict[int, NDArray[np.int64]],
) -> None:
    """Keep the node references of every way, and the members of every building."""
    element = dict(_fields(message))
    element_id = int(element[1])  # type: ignore[call-overload]
    keys = [strings[k] for k in _packed(element.get(2))]
    value = strings[_packed(element.get(3))[keys.index("building")]] if "building" in keys else None
    if kind == 3:
        refs = np.cumsum(_packed(element.get(8), signed=True))
        way_refs[element_id] = refs
        if value is not None:
            ways[element_id] = (value, refs)
    elif value is not None:
        members = np.cumsum(_packed(element.get(9), signed=True))
        types = _packed(element.get(10))
        relations.append((element_id, value, members[types == 1]))


def _fields(buf: memoryview) -> Iterator[_Field]:
    """``(field number, value)`` of a protobuf message: ints, or the bytes of a length field."""
    pos, end = 0, len(buf)
    while pos < end:
        key, pos = _varint(buf, pos)
        wire = key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
            yield key >> 3, value
            continue
        length = {1: 8, 5: 4}.get(wire)
        if length is None:
            length, pos = _varint(buf, pos)
        yield key >> 3, buf[pos : pos + length]
        pos += length


def _varint(buf: memoryview, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = buf[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if byte < 0x80:
            return value, pos
        shift += 7


def _packed(buf: int | memoryview | None, *, signed: bool = False) -> NDArray[np.int64]:
    """The varints of a packed field, zigzag-decoded if ``signed``."""
    if not isinstance(buf, memoryview) or not len(buf):
        return np.zeros(0, np.int64)
    raw = np.frombuffer(buf, np.uint8)
    last = raw < 0x80
    start = np.flatnonzero(np.r_[True, last[:-1]])
    position = np.arange(len(raw)) - np.repeat(start, np.diff(np.r_[start, len(raw)]))
    value = np.add.reduceat(
        (raw & 0x7F).astype(np.uint64) << (7 * position).astype(np.uint64), start
    )
    if not signed:
        return value.astype(np.int64)
    return (value >> np.uint64(1)).astype(np.int64) ^ -(value & np.uint64(1)).astype(np.int64)


def _zigzag(value: int) -> int:
    return (value >> 1) ^ -(value & 1)


def _one(fields: list[_Field], number: int) -> memoryview:
    return next(
        (v for f, v in fields if f == number and isinstance(v, memoryview)), memoryview(b"")
    )
