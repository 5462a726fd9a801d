"""The small graph algorithms of osm_kls.graphs, on graphs small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from osm_kls.graphs import (
    adjacency,
    capped_passes,
    components,
    edge_between,
    predecessor_path,
)

# two pieces: a square 0-1-2-3 with the diagonal 0-2, and the edge 4-5; node 6 alone
EDGES = np.array([[0, 1], [1, 2], [2, 3], [0, 3], [0, 2], [4, 5]])
LENGTH = np.array([1.0, 1.0, 1.0, 1.0, 3.0, 2.0])


def test_adjacency_holds_each_link_once_or_both_ways_and_adds_up_repeated_links() -> None:
    one_way = adjacency(7, *EDGES.T, LENGTH).toarray()
    assert one_way[0, 2] == 3.0 and one_way[2, 0] == 0.0
    both = adjacency(7, *EDGES.T, LENGTH, both_ways=True).toarray()
    assert np.array_equal(both, both.T) and both[2, 0] == 3.0
    assert adjacency(2, np.array([0, 0]), np.array([1, 1])).toarray()[0, 1] == 2.0


def test_components_label_the_pieces_by_their_smallest_node() -> None:
    assert components(7, *EDGES.T).tolist() == [0, 0, 0, 0, 1, 1, 2]
    # the links are undirected: 5 -> 4 joins them as 4 -> 5 does
    assert components(3, np.array([2]), np.array([0])).tolist() == [0, 1, 0]


def test_predecessor_path_walks_the_shortest_path_from_its_source() -> None:
    graph = adjacency(7, *EDGES.T, LENGTH, both_ways=True)
    _, before = dijkstra(graph, indices=1, return_predecessors=True)
    path = predecessor_path(before, 3)
    assert path[0] == 1 and path[-1] == 3 and len(path) == 3  # 1-0-3 or 1-2-3, not the diagonal
    assert predecessor_path(before, 1) == [1]
    assert predecessor_path(before, 5) == [5]  # unreached: no source in front


def test_predecessor_path_of_a_multi_source_search_starts_at_the_nearest_source() -> None:
    graph = adjacency(7, *EDGES.T, LENGTH, both_ways=True)
    _, before, source = dijkstra(graph, indices=[1, 4], min_only=True, return_predecessors=True)
    assert predecessor_path(before, 5) == [4, 5]
    assert predecessor_path(before, 2)[0] == source[2] == 1


def test_edge_between_finds_an_edge_either_way_round_and_minus_one_for_none() -> None:
    tail, head = np.array([0, 1, 3, 2, 1]), np.array([1, 0, 0, 0, 3])
    assert edge_between(7, EDGES, tail, head).tolist() == [0, 0, 3, 4, -1]


@pytest.mark.parametrize(("passes", "capped"), [(0, 0), (1, 1), (2, 2), (3, 1), (4, 2), (7, 1)])
def test_capped_passes_keep_the_parity_and_at_most_two(passes: int, capped: int) -> None:
    assert capped_passes(np.array([passes])).tolist() == [capped]
