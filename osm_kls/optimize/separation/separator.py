"""Cuts of the edge model (:mod:`..edge_model`) that a solution violates, and their pool.

With the *anchor* set A (the start node when given, else a tie node, else the end nodes of the
edges that see the hardest-to-see segment: the tour touches one of them)::

    z(δ(W)) >= 2 y_t                         t in W, W disjoint from A (cutsets),
    z(δ(W)) >= 2                             when the tour surely visits W and a node outside
    z(δ(W)) >= 2 (y_s + y_t - 1)             s in W, t outside (pieces of integer solutions)
    Σ_F (1 - c) + Σ_{δ(W) - F} c >= 1        parity: F an odd set of the copies u, d on δ(W)

Cutsets are separated

1. on fractional LP solutions, around the connected pieces of the LP's support (cheap), and by
   max-flow from A, and from the nodes of two more covering rows disjoint from A and each
   other, to every visited node and every covering row (smallest or largest minimum cuts,
   nested; among cuts of equal LP value those through dear edges), with parity cuts on every
   node and every separated set, and optionally exactly: on the T-odd fundamental cuts of a
   Gomory-Hu tree (:mod:`.oddcut`), among which is the most violated one;
2. on integer solutions, by the connected pieces of the chosen edges (with the two-node form
   where a piece touches the anchor set and every covering row, as may happen without a start
   point).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from ..backend import Row
from ..edge_model import EdgeModel
from ..problem import EdgeArray, NodeArray, NodeId, SurveyProblem, pieces
from ..tolerances import VIOLATION
from .mincut import FlowNetwork
from .oddcut import odd_cut_sets

__all__ = ["Separator", "anchor_nodes"]

_FLOW_SCALE = 100_000
#: Cuts separated per target and round (nested cuts).
_NESTED = 20
#: Cheap separation first: pieces of the LP's edges with z above these values.
_PIECE_THRESHOLDS = (0.0, 0.5, 1.0)
#: Source sets of the max-flow separation (:func:`_source_sets`).
_SOURCES = 3
#: Max-flow computations per separation round before targets inside found cuts are skipped.
_FLOWS_PER_ROUND = 2000


def anchor_nodes(problem: SurveyProblem) -> NodeArray:
    """Nodes of which every feasible tour visits at least one (see the module docstring)."""
    if problem.root is not None:
        return np.array([problem.root])
    if problem.tie_nodes:
        return np.array([problem.tie_nodes[0][0]])
    return _smallest_rows_first(problem)[0]


def _smallest_rows_first(problem: SurveyProblem) -> list[NodeArray]:
    """The nodes of every covering row, fewest first (ties by node ids, so every run alike)."""
    return sorted(problem.cover_nodes, key=lambda s: (len(s), s.tolist()))


def _source_sets(problem: SurveyProblem, anchor: NDArray[np.bool_]) -> list[NDArray[np.bool_]]:
    """The anchor set, then the smallest covering rows' nodes disjoint from the sets before.

    Every feasible tour visits each set; cuts between them are valid (:meth:`Separator.cutset`).
    """
    sets = [anchor]
    taken = anchor.copy()
    for nodes in _smallest_rows_first(problem):
        if len(sets) == _SOURCES:
            break
        if not taken[nodes].any():
            mask = np.zeros(problem.n_nodes, dtype=bool)
            mask[nodes] = True
            sets.append(mask)
            taken |= mask
    return sets


def _first(inside: NDArray[np.bool_]) -> NodeId:
    """The smallest node of a node set."""
    return NodeId(int(np.flatnonzero(inside)[0]))


class Separator:
    """The separation of the cuts of one edge model, with the pool of the cuts it found.

    Every method that returns new rows records their keys in the pool, so no cut is returned
    twice; :meth:`forget` empties it (after the model dropped some of its cuts). With
    ``exact_parity``, :meth:`separate` seeks parity cuts on every node set, not only on the
    nodes and the sets of the cutsets it found.
    """

    def __init__(self, model: EdgeModel, *, exact_parity: bool = False) -> None:
        self.exact_parity = exact_parity
        problem = self.problem = model.problem
        self.ends = model.ends
        self.incident = model.incident
        self.u_index, self.d_index, self.y_index = model.u_index, model.d_index, model.y_index
        row_edges = problem.cover_edges
        self.rows = csr_matrix(
            (
                np.ones(sum(map(len, row_edges))),
                (
                    np.repeat(np.arange(len(row_edges)), list(map(len, row_edges))),
                    np.concatenate(row_edges),
                ),
            ),
            shape=(len(row_edges), len(self.ends)),
        )
        self.row_size = np.array([len(r) for r in row_edges])
        # one unit more capacity for edges far cheaper than the dearest: among minimum cuts of
        # equal LP value the max-flow then picks those through dear edges (the VRF weighting's
        # edges that see nothing), which lift the bound most; a cut is missed only when it is
        # violated by less than 1 / _FLOW_SCALE per cheap edge crossing it
        self.cheap = (model.weight < model.weight.max() / 100).astype(np.int64)
        self.anchor = np.zeros(problem.n_nodes, dtype=bool)
        self.anchor[anchor_nodes(problem)] = True
        self.tie = np.zeros(problem.n_nodes, dtype=bool)
        self.tie[[n for n, _ in problem.tie_nodes]] = True
        self.pool: set[bytes] = set()

    @cached_property
    def networks(self) -> list[tuple[NDArray[np.bool_], FlowNetwork]]:
        """A flow network from each source set (built only where fractional cuts are sought)."""
        return [
            (mask, FlowNetwork(self.problem.n_nodes, self.ends, np.flatnonzero(mask)))
            for mask in _source_sets(self.problem, self.anchor)
        ]

    def forget(self) -> None:
        """Empty the pool: a cut the model dropped is found again if it becomes violated."""
        self.pool.clear()

    def cutset(
        self, inside: NDArray[np.bool_], target: NodeId, *, fresh: bool = True
    ) -> Row | None:
        """z(δ(W)) >= 2 y_target, or >= 2 when the tour surely visits W; ``None`` if invalid.

        Valid when the tour surely visits a node outside W: W holds no anchor, or some covering
        row has no edge inside W. With ``fresh``, known cuts give ``None`` too.
        """
        key = b"c" + np.packbits(inside).tobytes()
        if fresh and key in self.pool:
            return None
        ends_inside = inside[self.ends]
        rows_in = self.rows @ ends_inside.all(axis=1)
        outside_sure = not inside[self.anchor].any() or bool((rows_in == 0).any())
        if not outside_sure:
            return None
        self.pool.add(key)
        touching = self.rows @ ends_inside.any(axis=1)
        surely_inside = (
            inside[self.anchor].all()
            or self.tie[inside].any()
            or bool((touching == self.row_size).any())
        )
        crossing = self.crossing(inside)
        index = np.concatenate([self.u_index[crossing], self.d_index[crossing]])
        coef = np.ones(len(index))
        if surely_inside:
            return Row(index, coef, 2.0)
        return Row(np.append(index, self.y_index[target]), np.append(coef, -2.0), 0.0)

    def pair_cutset(self, inside: NDArray[np.bool_], s: NodeId, t: NodeId) -> Row:
        """z(δ(W)) >= 2 (y_s + y_t - 1) for s in W and t outside: always valid.

        A tour that visits both s and t crosses δ(W) at least twice. It closes the case that
        :meth:`cutset` cannot: without a start, a disconnected solution whose every piece
        touches the anchor set and holds an edge of every covering row.
        """
        crossing = self.crossing(inside)
        index = np.concatenate(
            [self.u_index[crossing], self.d_index[crossing], self.y_index[[s, t]]]
        )
        coef = np.concatenate([np.ones(2 * len(crossing)), [-2.0, -2.0]])
        return Row(index, coef, -2.0)

    def separate(
        self,
        values: NDArray[np.float64],
        *,
        integer: bool,
        smallest: bool = True,
        flows: bool = True,
    ) -> list[Row]:
        """Violated cuts of a solution (all variable values, by index).

        Integer solutions: one cutset around every connected piece of the chosen edges when
        they form more than one (:meth:`pair_cutset` where :meth:`cutset` is not valid).
        Fractional ones: cutsets around the connected pieces of the LP's support (cheap), and
        by max-flow from the anchors to every covering row and every visited node (smallest or,
        with ``smallest=False``, largest minimum cuts; not with ``flows=False``); then parity
        (on the odd cuts of :func:`.odd_cut_sets` too with ``exact_parity``).
        """
        z = values[self.u_index] + values[self.d_index]
        if integer:
            parts = self._pieces(z > 0.5)
            if len(parts) < 2:
                return []
            return [
                self.cutset(part, _first(part), fresh=False)
                or self.pair_cutset(part, _first(part), _first(other))
                for part, other in zip(parts, parts[1:] + parts[:1], strict=True)
            ]
        y = np.where(self.y_index >= 0, values[np.maximum(self.y_index, 0)], 0.0)
        found = self._support_cuts(values, z, y) + (
            self._flow_cuts(z, y, smallest) if flows else []
        )
        sets = [inside for inside, _ in found]
        if self.exact_parity:
            sets += odd_cut_sets(
                self.problem.n_nodes,
                self.ends,
                values[self.u_index],
                values[self.d_index],
                scale=_FLOW_SCALE,
                limit=1 - VIOLATION,
            )
        crossing = [self.crossing(inside) for inside in sets]
        singles = list(self.incident.values())
        return [row for _, row in found] + self._parity_cuts(values, singles + crossing)

    def crossing(self, inside: NDArray[np.bool_]) -> EdgeArray:
        """Edges with one end in the node set."""
        ends_inside = inside[self.ends]
        return np.flatnonzero(ends_inside[:, 0] != ends_inside[:, 1])

    def _pieces(self, chosen: NDArray[np.bool_]) -> list[NDArray[np.bool_]]:
        """Node masks of the connected pieces formed by the chosen edges (see :func:`pieces`)."""
        masks = []
        for part in pieces(self.problem, self.problem.edge_arcs[chosen, 0]):
            inside = np.zeros(self.problem.n_nodes, dtype=bool)
            inside[part] = True
            masks.append(inside)
        return masks

    def _support_cuts(
        self, values: NDArray[np.float64], z: NDArray[np.float64], y: NDArray[np.float64]
    ) -> list[tuple[NDArray[np.bool_], Row]]:
        """Cutsets around pieces of the edges above a threshold that the LP violates."""
        rows = []
        for threshold in _PIECE_THRESHOLDS:
            for inside in self._pieces(z > threshold):
                if self.anchor[inside].any():
                    continue
                target = NodeId(int(np.flatnonzero(inside)[np.argmax(y[inside])]))
                row = self.cutset(inside, target)
                if row is not None and row.violation(values) > VIOLATION:
                    rows.append((inside, row))
        return rows

    def _flow_cuts(
        self, z: NDArray[np.float64], y: NDArray[np.float64], smallest: bool
    ) -> list[tuple[NDArray[np.bool_], Row]]:
        """Nested minimum cuts from each source set to every covering row and visited node.

        After :data:`_FLOWS_PER_ROUND` max-flows, targets inside the cuts found before in the
        round are left to the next round: on large scenes that makes rounds several times
        cheaper, while separating every target keeps the bound higher on small ones (the LP
        takes other turns when cuts are left out).
        """
        capacity = np.round(np.clip(z, 0, None) / 2 * _FLOW_SCALE).astype(np.int64) + self.cheap
        visited = [int(t) for t in np.argsort(-y, kind="stable") if y[t] >= 1e-3]
        rows: list[tuple[NDArray[np.bool_], Row]] = []
        separated = np.zeros(self.problem.n_nodes, dtype=bool)
        flows = 0
        for source, network in self.networks:
            targets: list[tuple[NodeArray, float, NodeId]] = [
                (nodes, 1.0, NodeId(int(nodes[0])))
                for nodes in self.problem.cover_nodes
                if not source[nodes].any()
            ]
            targets += [(np.array([t]), float(y[t]), NodeId(t)) for t in visited if not source[t]]
            network.set_capacity(capacity)
            for nodes, need, target in targets:
                if flows > _FLOWS_PER_ROUND and separated[nodes].all():
                    continue  # inside a cut found this round: the next round tries again
                threshold = int((need - VIOLATION) * _FLOW_SCALE)
                found = network.min_cuts(nodes, threshold, _NESTED, smallest=smallest)
                flows += len(found) + 1
                for inside in found:
                    row = self.cutset(inside, target)
                    if row is None:
                        break
                    separated |= inside
                    rows.append((inside, row))
        return rows

    def _parity_cuts(self, values: NDArray[np.float64], edge_sets: list[EdgeArray]) -> list[Row]:
        """The most violated parity cut of every edge set δ(W) where one is violated.

        The tour crosses δ(W) an even number of times, so for every odd set F of the copies
        (u and d of each edge): Σ_F (1 - c) + Σ_rest c >= 1.
        """
        rows = []
        for edges in edge_sets:
            if not len(edges):
                continue
            index = np.concatenate([self.u_index[edges], self.d_index[edges]])
            value = values[index]
            odd = value > 0.5
            if odd.sum() % 2 == 0:
                flip = int(np.argmin(np.abs(value - 0.5)))
                odd[flip] = not odd[flip]
            if (1 - value[odd]).sum() + value[~odd].sum() >= 1 - VIOLATION:
                continue
            key = b"p" + index.tobytes() + np.packbits(odd).tobytes()
            if key in self.pool:
                continue
            self.pool.add(key)
            rows.append(Row(index, np.where(odd, -1.0, 1.0), 1.0 - odd.sum()))
        return rows
