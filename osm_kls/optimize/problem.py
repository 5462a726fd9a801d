"""The survey problem handed to the MILP: arcs, weights, covering sets, tie points, root.

Built from the navigation graph and the observability matrix, restricted to the connected part
of the graph from which the tour can see the most, with dominated covering rows removed.

The problem has five index spaces, named apart by the types below: graph nodes
(:data:`NodeId`), candidate arcs (:data:`ArcPos`, positions in ``tail``/``head``), undirected
edges (:data:`EdgePos`, rows of :attr:`SurveyProblem.edge_arcs`), covering rows
(:data:`RowPos`, positions in ``cover``) and façade segments (:data:`SegmentId`, columns of the
observability matrix). numpy arrays carry no ``NewType``: the ``...Array`` aliases name the
space of their elements for the reader and mean ``NDArray[np.int64]`` to mypy.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from typing import NewType, TypeAlias

import networkx as nx
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .._errors import InfeasiblePlanError
from ..graphs import adjacency, arcs_both_ways, components, observing_component
from .euler import euler_circuit

__all__ = [
    "ArcArray",
    "ArcPos",
    "CandidateEdges",
    "EdgeArray",
    "EdgePos",
    "NodeArray",
    "NodeId",
    "RowArray",
    "RowPos",
    "SegmentArray",
    "SegmentId",
    "SurveyProblem",
    "arcs_for_passes",
    "build_problem",
    "pieces",
]

log = logging.getLogger(__name__)

#: A node of the navigation graph, ``0 .. n_nodes - 1``.
NodeId = NewType("NodeId", int)
#: A candidate arc: a position in :attr:`SurveyProblem.tail`, ``head``, ``weight``, ...
ArcPos = NewType("ArcPos", int)
#: An undirected edge: a row of :attr:`SurveyProblem.edge_arcs`.
EdgePos = NewType("EdgePos", int)
#: A covering row: a position in :attr:`SurveyProblem.cover`.
RowPos = NewType("RowPos", int)
#: A façade segment: a column of the observability matrix.
SegmentId = NewType("SegmentId", int)
NodeArray: TypeAlias = NDArray[np.int64]
ArcArray: TypeAlias = NDArray[np.int64]
EdgeArray: TypeAlias = NDArray[np.int64]
RowArray: TypeAlias = NDArray[np.int64]
SegmentArray: TypeAlias = NDArray[np.int64]


@dataclass(frozen=True)
class SurveyProblem:
    """A covering tour problem on a directed graph.

    Attributes
    ----------
    n_nodes
        Nodes of the whole graph (only those of :attr:`nodes` take part).
    nodes
        Nodes (:data:`NodeId`) of the connected part the tour lives in.
    tail, head
        End nodes of the candidate arcs, by :data:`ArcPos` (the arcs are a subset of the
        graph's: :attr:`arc_ids`).
    arc_ids
        Index of each candidate arc in ``NavGraph.arcs``.
    weight, length
        Objective weight and geometric length of each candidate arc.
    cover
        The arcs (:data:`ArcPos`) of each covering row (:data:`RowPos`; paper eq. 6).
    cover_segments
        Segment (:data:`SegmentId`) of each covering row.
    required
        Every segment the tour must observe (rows implied by others included).
    tie_nodes
        ``(node, m_t)``: leave node at least m_t times (paper eq. 8).
    root
        Node the tour must pass (the start), or ``None``.
    """

    n_nodes: int
    nodes: NodeArray
    tail: NodeArray
    head: NodeArray
    arc_ids: NDArray[np.int64]
    weight: NDArray[np.float64]
    length: NDArray[np.float64]
    cover: tuple[ArcArray, ...]
    cover_segments: SegmentArray
    required: SegmentArray
    tie_nodes: tuple[tuple[NodeId, int], ...]
    root: NodeId | None

    @property
    def n_arcs(self) -> int:
        """Number of candidate arcs."""
        return len(self.tail)

    @cached_property
    def cover_nodes(self) -> tuple[NodeArray, ...]:
        """End nodes of the arcs of each covering row (where the tour must pass to see it)."""
        return tuple(np.unique(np.concatenate([self.tail[a], self.head[a]])) for a in self.cover)

    @cached_property
    def cover_edges(self) -> tuple[EdgeArray, ...]:
        """The undirected edges (rows of :attr:`edge_arcs`) of each covering row, sorted."""
        return tuple(np.unique(self.edge_of_arc[arcs]) for arcs in self.cover)

    @cached_property
    def edge_arcs(self) -> ArcArray:
        """The two arcs of every undirected edge, ``(n_edges, 2)``: forwards, backwards."""
        low, high = np.minimum(self.tail, self.head), np.maximum(self.tail, self.head)
        order = np.lexsort((self.tail > self.head, high, low))
        return order.reshape(-1, 2)

    @cached_property
    def edge_ends(self) -> NodeArray:
        """End nodes of every undirected edge, ``(n_edges, 2)``: its forward arc's tail, head."""
        forwards = self.edge_arcs[:, 0]
        return np.column_stack([self.tail[forwards], self.head[forwards]])

    @cached_property
    def incident_edges(self) -> dict[NodeId, EdgeArray]:
        """The edges at every node that has any, by node."""
        order = np.argsort(self.edge_ends.ravel(), kind="stable")
        nodes, first = np.unique(self.edge_ends.ravel()[order], return_index=True)
        return {
            NodeId(int(node)): group
            for node, group in zip(nodes, np.split(order // 2, first[1:]), strict=True)
        }

    @cached_property
    def adjacency(self) -> sp.csr_matrix:
        """The arcs as a sparse ``(n_nodes, n_nodes)`` matrix of their weights (for csgraph)."""
        return adjacency(self.n_nodes, self.tail, self.head, self.weight)

    def undirected_graph(self) -> nx.Graph:
        """A new networkx graph of the edges, each with its weight and forward ``arc``."""
        graph = nx.Graph()
        for a, (u, v, w) in enumerate(zip(self.tail, self.head, self.weight, strict=True)):
            if int(u) < int(v):
                graph.add_edge(int(u), int(v), weight=float(w), arc=a)
        return graph

    @cached_property
    def edge_of_arc(self) -> EdgeArray:
        """Undirected edge (row of :attr:`edge_arcs`) of every arc."""
        edge = np.empty(self.n_arcs, dtype=np.int64)
        edge[self.edge_arcs.ravel()] = np.repeat(np.arange(len(self.edge_arcs)), 2)
        return edge

    @cached_property
    def arc_of(self) -> dict[tuple[int, int], ArcPos]:
        """Arc position by its ``(tail, head)`` nodes."""
        return {
            (int(u), int(v)): ArcPos(a)
            for a, (u, v) in enumerate(zip(self.tail, self.head, strict=True))
        }

    @cached_property
    def rows_of_arc(self) -> tuple[RowArray, ...]:
        """Covering rows that hold each arc."""
        rows = np.repeat(np.arange(len(self.cover)), [len(c) for c in self.cover])
        arcs = np.concatenate(self.cover) if self.cover else np.zeros(0, np.int64)
        order = np.argsort(arcs, kind="stable")
        split = np.searchsorted(arcs[order], np.arange(1, self.n_arcs))
        return tuple(np.split(rows[order], split))


def arcs_for_passes(problem: SurveyProblem, passes: NDArray[np.int64]) -> ArcArray:
    """Arcs walking every edge ``passes[e]`` times (0, 1 or 2; by :data:`EdgePos`), balanced.

    A doubled edge is walked there and back; the single edges are oriented along an Euler
    circuit of each connected piece they form (their degrees are even).
    """
    single = np.flatnonzero(passes == 1)
    ends = problem.edge_ends[single]
    steps = euler_circuit(ends[:, 0], ends[:, 1], directed=False)
    walked = [problem.edge_arcs[single[i], 0 if forwards else 1] for i, forwards in steps]
    chosen = np.concatenate([problem.edge_arcs[passes == 2].ravel(), np.array(walked, np.int64)])
    return np.sort(chosen).astype(np.int64)


def pieces(problem: SurveyProblem, arcs: ArcArray) -> list[NodeArray]:
    """Node sets of the weakly connected pieces formed by some arcs, by smallest node."""
    if len(arcs) == 0:
        return []
    label = components(problem.n_nodes, problem.tail[arcs], problem.head[arcs])
    used = np.unique(np.concatenate([problem.tail[arcs], problem.head[arcs]]))
    return [used[label[used] == k] for k in np.unique(label[used])]


@dataclass(frozen=True, eq=False)
class CandidateEdges:
    """The undirected edges a tour may walk, each with its objective weight and length.

    Every edge stands for its two arcs, laid out as :attr:`arcs`
    (:func:`osm_kls.graphs.arcs_both_ways`, as ``NavGraph.arcs`` are): the arc ids of a problem
    built on a graph's edges index its arcs.

    Attributes
    ----------
    n_nodes
        Nodes of the graph; the edges' ends are ``0 .. n_nodes - 1``.
    ends
        End nodes of every edge, ``(n_edges, 2)``.
    weight, length
        Objective weight and geometric length of every edge.
    """

    n_nodes: int
    ends: NDArray[np.int64]
    weight: NDArray[np.float64]
    length: NDArray[np.float64]

    @property
    def arcs(self) -> NDArray[np.int64]:
        """Directed arcs ``(2 n_edges, 2)``: every edge forwards, then every edge backwards."""
        return arcs_both_ways(self.ends)[0]

    @property
    def arc_edge(self) -> NDArray[np.int64]:
        """Undirected edge of every arc of :attr:`arcs`."""
        return arcs_both_ways(self.ends)[1]


def build_problem(
    candidates: CandidateEdges,
    observes: sp.csr_matrix,
    *,
    tie_nodes: tuple[tuple[int, int], ...] = (),
    root: int | None = None,
) -> tuple[SurveyProblem, SegmentArray]:
    """Assemble the problem and report the segments the tour cannot reach.

    Parameters
    ----------
    candidates
        The edges the tour may walk, with their weights and lengths.
    observes
        Observability matrix over those edges ``(n_edges, n_segments)``.
    tie_nodes
        ``(node, m_t)`` pairs.
    root
        Start node, or ``None``.

    Returns
    -------
    problem
        The problem on the chosen component.
    unreachable
        Observable segments seen only from other components of the graph.

    Raises
    ------
    InfeasiblePlanError
        If the start and tie points lie in different, unconnected parts of the graph.
    """
    n_nodes, edges = candidates.n_nodes, candidates.ends
    arcs, arc_edge = arcs_both_ways(edges)
    label = components(n_nodes, edges[:, 0], edges[:, 1])
    edge_label = label[edges[:, 0]]
    component = _chosen_component(label, edges, observes, tie_nodes, root)
    _check_tie_degrees(n_nodes, edges, tie_nodes)

    observable = np.asarray(observes.sum(axis=0)).ravel() > 0
    in_part = sp.diags_array((edge_label == component).astype(np.float64)) @ observes
    reachable = np.asarray(in_part.sum(axis=0)).ravel() > 0
    unreachable = np.flatnonzero(observable & ~reachable)
    required = np.flatnonzero(reachable)

    arc_keep = np.flatnonzero(edge_label[arc_edge] == component)
    position = np.full(len(arcs), -1)
    position[arc_keep] = np.arange(len(arc_keep))
    csc = in_part.tocsc()
    rows = _undominated(csc, required)
    by_edge = np.argsort(arc_edge, kind="stable")  # arcs grouped by their edge
    first = np.searchsorted(arc_edge[by_edge], np.arange(observes.shape[0] + 1))
    cover = []
    for segment in rows:
        seeing_edges = csc.indices[csc.indptr[segment] : csc.indptr[segment + 1]]
        seeing_arcs = np.sort(
            np.concatenate([by_edge[first[e] : first[e + 1]] for e in seeing_edges])
        )
        cover.append(position[seeing_arcs])
    problem = SurveyProblem(
        n_nodes=n_nodes,
        nodes=np.flatnonzero(label == component),
        tail=arcs[arc_keep, 0],
        head=arcs[arc_keep, 1],
        arc_ids=arc_keep,
        weight=candidates.weight[arc_edge[arc_keep]],
        length=candidates.length[arc_edge[arc_keep]],
        cover=tuple(cover),
        cover_segments=rows,
        required=required,
        tie_nodes=tuple((NodeId(node), m_t) for node, m_t in tie_nodes),
        root=None if root is None else NodeId(root),
    )
    log.info(
        "problem: %d arcs, %d nodes, %d covering rows (%d segments, %d implied)",
        problem.n_arcs,
        len(problem.nodes),
        len(rows),
        len(required),
        len(required) - len(rows),
    )
    return problem, unreachable


def _chosen_component(
    label: NDArray[np.int64],
    edges: NDArray[np.int64],
    observes: sp.csr_matrix,
    tie_nodes: tuple[tuple[int, int], ...],
    root: int | None,
) -> int:
    """The component that observes the most segments; start and tie nodes must lie in it."""
    component = observing_component(label, edges, observes)
    fixed = [n for n, _ in tie_nodes] + ([root] if root is not None else [])
    cut_off = [int(n) for n in fixed if label[n] != component]
    if cut_off:
        raise InfeasiblePlanError(
            f"navigation node(s) {cut_off} of the start or tie points cannot be reached from "
            "the open space around the façades; move those points or lower l_grid",
            segment_ids=(),
        )
    return component


def _check_tie_degrees(
    n_nodes: int, edges: NDArray[np.int64], tie_nodes: tuple[tuple[int, int], ...]
) -> None:
    """A tour leaves a node at most once per edge there (it walks an edge once each way)."""
    edges_at = np.bincount(edges.ravel(), minlength=n_nodes)
    short = [(int(n), m_t, int(edges_at[n])) for n, m_t in tie_nodes if edges_at[n] < m_t]
    if short:
        described = "; ".join(
            f"node {n} must be left {m} times but has {k} edges" for n, m, k in short
        )
        raise InfeasiblePlanError(
            f"tie points that no tour can pass often enough ({described}); lower M or move "
            "the tie point into more open space",
            segment_ids=(),
        )


def _undominated(csc: sp.csc_matrix, segments: SegmentArray) -> SegmentArray:
    """Drop covering rows implied by others: if edges(s1) ⊆ edges(s2), covering s1 covers s2."""
    columns = csc[:, segments].astype(bool).astype(np.int32)
    sizes = np.asarray(columns.sum(axis=0)).ravel()
    # edges shared by each pair of segments, only for pairs that share one (sparse)
    overlap = (columns.T @ columns).tocoo()
    s1, s2, shared = overlap.row, overlap.col, overlap.data
    # s1 dominates s2 when every edge seeing s1 also sees s2
    implies = (shared == sizes[s1]) & (s1 != s2)
    # among identical sets keep the first one
    identical = implies & (shared == sizes[s2])
    implies &= ~(identical & (s1 > s2))
    dominated = np.zeros(len(segments), dtype=bool)
    dominated[s2[implies]] = True
    return segments[~dominated]
