"""assemble: any method's triangles get the same regions, lines and classification as the CDT's."""

import numpy as np
import pytest

from meshcore.domain import PlanarDomain
from meshcore.errors import MeshError
from meshcore.tri.assemble import assemble
from meshcore.tri.cdt import cdt_full


def two_regions_with_hole():
    square = np.array([(0, 0), (2, 0), (2, 1), (0, 1)], float)
    cut = np.array([(1, 0), (1, 1)], float)
    hole = np.array([(0.5, 0.4), (0.7, 0.4), (0.6, 0.7)], float)
    pts = np.vstack([square, cut, hole])
    segs = np.array([(0, 4), (4, 1), (1, 2), (2, 5), (5, 3), (3, 0), (4, 5), (6, 7), (7, 8), (8, 6)])
    return PlanarDomain(pts, segs, holes=[(0.6, 0.5)], regions=[(0.2, 0.2, 1, 0), (1.5, 0.5, 2.5, 0)])


def test_assemble_reproduces_the_cdt_layout():
    d = two_regions_with_hole()
    m, _ = cdt_full(d)
    m2 = assemble(d, m.points, m.cells_of("triangle"))
    assert np.array_equal(m.cells_of("line"), m2.cells_of("line"))
    assert np.array_equal(m.cells[0].entity, m2.cells[0].entity)
    assert np.array_equal(m.cells[1].entity, m2.cells[1].entity)
    assert np.array_equal(m.cell_data["region"][0], m2.cell_data["region"][0])
    assert np.array_equal(m.point_entity, m2.point_entity)
    # both regions are there, split along the internal segment x = 1
    c = m2.points[m2.cells_of("triangle")].mean(axis=1)
    reg = m2.cell_data["region"][0]
    assert np.all(reg[c[:, 0] < 1] == 1) and np.all(reg[c[:, 0] > 1] == 2.5)


def test_a_missing_segment_is_an_error():
    d = two_regions_with_hole()
    m, _ = cdt_full(d)
    T = m.cells_of("triangle").copy()
    # flip the diagonal of the two triangles on segment 6 (4-5): the area is covered, the segment is not an edge
    two = np.flatnonzero(np.isin(T, [4]).any(axis=1) & np.isin(T, [5]).any(axis=1))
    assert len(two) == 2
    c, e = (int(np.setdiff1d(T[t], [4, 5])[0]) for t in two)
    T[two[0]], T[two[1]] = [4, e, c], [5, c, e]
    with pytest.raises(MeshError, match="segment 6"):
        assemble(d, m.points, T)


def test_unused_points_are_dropped():
    d = two_regions_with_hole()
    m, _ = cdt_full(d)
    P = np.vstack([m.points, [[9.0, 9.0, 0.0]]])
    m2 = assemble(d, P, m.cells_of("triangle"))
    assert m2.n_points == m.n_points


def test_a_segment_inside_a_hole_gets_no_line():
    outer = [(0, 0), (3, 0), (3, 3), (0, 3)]
    hole = [(1, 1), (2, 1), (2, 2), (1, 2)]
    ring = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4)]
    d = PlanarDomain(np.array(outer + hole, float), np.array(ring), holes=[(1.5, 1.5)])
    m, _ = cdt_full(d)
    chord = PlanarDomain(d.points, np.array(ring + [(4, 6)]), holes=d.holes)  # the hole's diagonal
    m2 = assemble(chord, m.points, m.cells_of("triangle"))
    assert len(m2.cells_of("line")) == len(ring)


def test_edge_links_match_a_dictionary_of_edges():
    # assemble's adjacency kernel against the plain definition: the triangle across each edge, whether the
    # edge is a segment, whether each segment is an edge (a segment between two non-adjacent nodes is not)
    from meshcore.tri.assemble import _edge_links

    mesh, _ = cdt_full(two_regions_with_hole())
    T = mesh.cells_of("triangle").astype(np.int64)
    n = mesh.n_points
    rng = np.random.default_rng(3)
    seg = np.vstack([mesh.cells_of("line"), rng.integers(0, n, (20, 2))])
    seg = seg[seg[:, 0] != seg[:, 1]].astype(np.int64)
    nbr, blocked, found = _edge_links(T, seg, np.int64(n))
    owners = {}
    for e in range(3 * len(T)):
        a, b = T[e // 3, e % 3], T[e // 3, (e % 3 + 1) % 3]
        owners.setdefault((min(a, b), max(a, b)), []).append(e)
    segset = {(min(a, b), max(a, b)) for a, b in seg}
    for key, es in owners.items():
        assert len(es) <= 2
        for e in es:
            other = [f // 3 for f in es if f != e]
            assert nbr[e] == (other[0] if other else -1)
            assert blocked[e] == (key in segset)
    assert list(found) == [(min(a, b), max(a, b)) in owners for a, b in seg]
    assert found[:len(mesh.cells_of("line"))].all() and not found.all()
