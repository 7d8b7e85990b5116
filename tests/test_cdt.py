"""Constrained Delaunay triangulation: properties that would catch a wrong mesh, decided exactly.

Checked on every result (``check_cdt``): the mesh passes ``validity.check``;
every triangle is counter-clockwise (exact orient2d); every input point inside
the domain is a node at its own coordinates; every mesh line is a triangle
side; every input segment is a union of mesh lines running end to end along
it (exactly collinear unless crossings added nodes); every edge that is not a
segment is locally Delaunay (exact incircle); the triangles' total area equals
the domain's (outer loops minus holes, in exact integers from the float
coordinates); no triangle centroid lies in a hole and region attributes match
a point-in-polygon test.  Against Triangle (``triangulate(..., 'p')``): the
same triangle count and area, and in general position the same triangles.
"""

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshcore import MeshError, validity
from meshcore.domain import PlanarDomain
from meshcore.predicates import incircle, orient2d
from meshcore.tri.cdt import cdt, cdt_full
from rings import circle, in_polygon, twice_area_ring

# -- exact arithmetic and geometry, independent of meshcore ----------------------------------


def as_ints(coords):
    """Float coordinates as Python ints over one power-of-two denominator: (object array, denominator)."""
    flat = [float(v) for v in np.asarray(coords, dtype=np.float64).ravel()]
    ratios = [v.as_integer_ratio() for v in flat]
    den = max((d for _, d in ratios), default=1)
    ints = np.array([n * (den // d) for n, d in ratios], dtype=object).reshape(np.shape(coords))
    return ints, den


def twice_area_triangles(points, tris) -> Fraction:
    """Exactly twice the total signed area of the triangles."""
    X, den = as_ints(points)
    a, b, c = X[tris[:, 0]], X[tris[:, 1]], X[tris[:, 2]]
    s = ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])).sum()
    return Fraction(int(s), den * den)


def float_area(P, t):
    u, v = P[t[:, 1]] - P[t[:, 0]], P[t[:, 2]] - P[t[:, 0]]
    return 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]).sum()


def canonical_xy(points, tris):
    """Triangles as a set of frozensets of coordinate pairs (orientation- and numbering-free)."""
    P = np.asarray(points)[:, :2]
    return {frozenset(map(tuple, P[t])) for t in tris}


def segment_is_union_of_lines(P, lines, a, b, exact):
    """The mesh lines lying on segment ab tile it from a to b, node to node."""
    d = b - a
    L = np.hypot(*d)
    rel = P[lines] - a  # (m, 2, 2)
    t = (rel @ d) / (L * L)
    dist = np.abs(rel[..., 0] * d[1] - rel[..., 1] * d[0]) / L
    on = ((dist <= 1e-9 * L) & (t >= -1e-12) & (t <= 1 + 1e-12)).all(axis=1)
    sel, ts = lines[on], t[on]
    flip = ts[:, 0] > ts[:, 1]
    sel[flip] = sel[flip][:, ::-1]
    ts[flip] = ts[flip][:, ::-1]
    o = np.argsort(ts[:, 0])
    sel, ts = sel[o], ts[o]
    if not len(sel):
        return False
    if tuple(P[sel[0, 0]]) != tuple(a) or tuple(P[sel[-1, 1]]) != tuple(b):
        return False
    if not np.array_equal(sel[1:, 0], sel[:-1, 1]):
        return False
    if exact:
        return all(orient2d(*a, *b, *P[v]) == 0.0 for v in sel[:, 1])
    return True


def check_cdt(domain, mesh, report, area=None, holes=(), regions=None, exact_segments=None):
    """Assert the properties of a CDT of ``domain``.

    area: the domain's area, exactly twice (a Fraction) or None; holes: hole
    rings no centroid may lie in; regions: [(ring, attribute)] centroids in
    the ring must carry (later rings win); exact_segments: require exact
    collinearity of segment pieces (default: when nothing was intersected).
    """
    P = mesh.points[:, :2]
    tris = mesh.cells_of("triangle")
    lines = mesh.cells_of("line")
    assert mesh.points.shape[1] == 3 and (mesh.points[:, 2] == 0).all()
    v = validity.check(mesh)
    assert v.valid, v.summary()

    for a, b, c in tris:
        assert orient2d(*P[a], *P[b], *P[c]) > 0, "a triangle is not counter-clockwise"

    pi = report.point_index
    ok = pi >= 0
    assert np.array_equal(P[pi[ok]], domain.points[ok]), "a node moved"
    used = np.zeros(len(P), bool)
    used[tris.ravel()] = True
    assert used.all(), "a node is in no triangle"

    # sides and twins
    n = len(P)
    u = tris.ravel()
    w = tris[:, [1, 2, 0]].ravel()
    opp = tris[:, [2, 0, 1]].ravel()
    key = u * n + w
    assert len(np.unique(key)) == len(key), "a directed edge is used twice"
    order = np.argsort(key)
    twin_key = w * n + u
    pos = np.minimum(np.searchsorted(key[order], twin_key), len(key) - 1)
    has_twin = key[order][pos] == twin_key
    twin = order[pos]
    side = set(zip(np.minimum(u, w).tolist(), np.maximum(u, w).tolist()))
    segs = set(zip(lines.min(axis=1).tolist(), lines.max(axis=1).tolist()))
    assert segs <= side, "a line is not a triangle side"
    assert len(segs) == len(lines), "a line is repeated"

    # constrained Delaunay: every edge that is not a segment piece is locally Delaunay
    for e in np.flatnonzero(has_twin):
        if (min(u[e], w[e]), max(u[e], w[e])) in segs:
            continue
        assert incircle(*P[u[e]], *P[w[e]], *P[opp[e]], *P[opp[twin[e]]]) <= 0, "an edge is not locally Delaunay"
    # the boundary is made of segment pieces
    for e in np.flatnonzero(~has_twin):
        assert (min(u[e], w[e]), max(u[e], w[e])) in segs, "a boundary edge is not on a segment"

    # lines: grouped by input segment, each running the segment's way, marked with its marker
    ls = report.line_segment
    assert len(ls) == len(lines) and (np.diff(ls) >= 0).all()
    along = P[lines[:, 1]] - P[lines[:, 0]]
    seg_dir = domain.points[domain.segments[ls, 1]] - domain.points[domain.segments[ls, 0]]
    assert ((along * seg_dir).sum(axis=1) > 0).all(), "a line runs against its segment"
    assert np.array_equal(mesh.cells[1].entity, domain.segment_markers[ls])

    # every segment that is not dropped is a union of mesh lines
    if exact_segments is None:
        exact_segments = len(report.intersections) == 0
    dropped = set(report.dropped_segments.tolist())
    for i, (a, b) in enumerate(domain.segments):
        if i in dropped:
            continue
        assert segment_is_union_of_lines(P, lines, domain.points[a], domain.points[b], exact_segments), \
            f"segment {i} is not a union of mesh lines"

    if area is not None:
        assert twice_area_triangles(P, tris) == area, "the triangles do not cover the domain's area exactly"
    centroids = P[tris].mean(axis=1)
    for ring in holes:
        assert not in_polygon(centroids, ring).any(), "a triangle lies in a hole"
    if regions is not None:
        expect = np.zeros(len(tris))
        for ring, attr in regions:
            expect[in_polygon(centroids, ring)] = attr
        assert np.array_equal(mesh.cell_data["region"][0], expect), "a triangle carries the wrong region attribute"
        assert np.array_equal(mesh.cells[0].entity, expect.astype(np.int32))


try:
    import triangle
except ImportError:  # the comparisons are skipped, the properties are still checked
    triangle = None


def triangle_reference(domain, regions=False):
    if triangle is None:
        pytest.skip("Triangle (pip install triangle) is the reference")
    d = dict(vertices=domain.points, segments=domain.segments)
    if len(domain.holes):
        d["holes"] = domain.holes
    if regions and len(domain.regions):
        d["regions"] = domain.regions
    return triangle.triangulate(d, "pQ" + ("A" if regions else ""))


def agree_with_triangle(domain, mesh, same_triangles=True, regions=False):
    """Same count, area (and triangles, or area per region attribute) as Triangle; nothing without Triangle."""
    if triangle is None:
        return
    ref = triangle_reference(domain, regions)
    ours = mesh.cells_of("triangle")
    P = mesh.points[:, :2]
    assert len(ours) == len(ref["triangles"]), "not the same triangle count as Triangle"
    R, rt = ref["vertices"], ref["triangles"]
    assert float_area(P, ours) == pytest.approx(float_area(R, rt), rel=1e-12)
    if same_triangles:
        assert canonical_xy(P, ours) == canonical_xy(R, rt), "not the same triangles as Triangle"
    if regions:  # the area carrying each attribute
        mine, theirs = mesh.cell_data["region"][0], ref["triangle_attributes"][:, 0]
        assert set(mine) == set(theirs)
        for a in set(mine):
            assert float_area(P, ours[mine == a]) == pytest.approx(float_area(R, rt[theirs == a]), rel=1e-12)


# -- domains ----------------------------------------------------------------------------------


def gear(teeth=12, r_in=0.8, r_out=1.0, c=(0.0, 0.0)):
    pts = []
    for k in range(teeth):
        a = 2 * np.pi * k / teeth
        da = 2 * np.pi / teeth
        for f, r in ((0.0, r_in), (0.2, r_out), (0.5, r_out), (0.7, r_in)):
            pts.append((c[0] + r * np.cos(a + f * da), c[1] + r * np.sin(a + f * da)))
    return np.array(pts)


def letter_a():
    outer = np.array([[0, 0], [1, 0], [1.4, 1.2], [2.6, 1.2], [3, 0], [4, 0], [2.4, 5], [1.6, 5]], float)
    hole = np.array([[1.75, 2.0], [2.0, 3.5], [2.25, 2.0]])
    return outer, hole


def spiral(turns=3.0, n=240, width=0.25):
    t = np.linspace(0.3, 2 * np.pi * turns, n)
    r = 0.5 + t / (2 * np.pi)  # one unit between turns, band 2 * width wide
    outer = np.column_stack([(r + width) * np.cos(t), (r + width) * np.sin(t)])
    inner = np.column_stack([(r - width) * np.cos(t), (r - width) * np.sin(t)])
    return np.vstack([outer, inner[::-1]])


def ring_area(outer, holes=()):
    return twice_area_ring(outer) - sum((twice_area_ring(h) for h in holes), Fraction(0))


def mesh_and_check(outer_rings, hole_rings, regions=None, region_rings=None, **kw):
    d = PlanarDomain.from_loops(list(outer_rings) + list(hole_rings), regions=regions)
    m, r = cdt_full(d)
    area = sum((twice_area_ring(o) for o in outer_rings), Fraction(0)) - sum(
        (twice_area_ring(h) for h in hole_rings), Fraction(0))
    check_cdt(d, m, r, area=area, holes=hole_rings, regions=region_rings, **kw)
    return d, m, r


# -- the checker itself ---------------------------------------------------------------------


def test_checker_rejects_a_wrong_mesh():
    """The checks are not vacuous: a flipped edge, a missing triangle, a reversed one each fail."""
    from meshcore import CellBlock, Mesh

    sq = np.array([[0, 0], [3, 0], [3.2, 2], [0, 2.1]], float)
    d = PlanarDomain.from_loops([sq])
    m, r = cdt_full(d)
    check_cdt(d, m, r, area=twice_area_ring(sq))
    tris = m.cells_of("triangle")
    lines = m.cells_of("line")
    # the other diagonal of the quadrilateral: same area, valid, but not Delaunay
    P = m.points[:, :2]
    ring = np.argsort(np.arctan2(*(P - P.mean(axis=0)).T[::-1]))  # the four nodes counter-clockwise
    both = [ring[[0, 1, 2, 0, 2, 3]].reshape(2, 3), ring[[1, 2, 3, 1, 3, 0]].reshape(2, 3)]
    other = both[1] if canonical_xy(P, both[0]) == canonical_xy(P, tris) else both[0]
    bad = Mesh(m.points, [CellBlock("triangle", other, m.cells[0].entity), CellBlock("line", lines, m.cells[1].entity)],
               cell_data={"region": [np.zeros(2), np.full(len(lines), np.nan)]}, point_entity=m.point_entity)
    with pytest.raises(AssertionError, match="locally Delaunay"):
        check_cdt(d, bad, r, area=twice_area_ring(sq))
    one = Mesh(m.points, [CellBlock("triangle", tris[:1]), CellBlock("line", lines)])
    with pytest.raises(AssertionError):
        check_cdt(d, one, r, area=twice_area_ring(sq))
    rev = Mesh(m.points, [CellBlock("triangle", tris[:, ::-1]), CellBlock("line", lines)])
    with pytest.raises(AssertionError):
        check_cdt(d, rev, r)


# -- domains with holes ------------------------------------------------------------------------


def test_square_with_square_hole():
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    hole = np.array([[1, 1], [1, 3], [3, 3], [3, 1]], float)
    d, m, r = mesh_and_check([outer], [hole])
    assert len(m.cells_of("triangle")) == 8 and len(m.cells_of("line")) == 8
    agree_with_triangle(d, m, same_triangles=False)  # cocircular corners: the diagonals are a tie
    loops = validity.check(m).loop_kinds
    assert sorted(loops) == ["inner", "outer"]


def test_square_with_holes_and_free_points():
    rng = np.random.default_rng(1)
    outer = np.array([[0, 0], [10, 0], [10, 7], [0, 7]], float) + rng.normal(0, 0.01, (4, 2))
    holes = [circle((3, 3.5), 1.2, 17, 0.1), circle((7, 3.5), 1.0, 13, 0.3), gear(8, 0.4, 0.6, (5, 6.0))]
    free = rng.random((300, 2)) * [10, 7]
    d = PlanarDomain.from_loops([outer] + holes, points=free)
    m, r = cdt_full(d)
    area = ring_area(outer, holes)
    check_cdt(d, m, r, area=area, holes=holes)
    # free points in holes (or outside) are left out, the others are nodes
    P = d.points
    in_hole = np.zeros(len(P), bool)
    for h in holes:
        in_hole |= in_polygon(P, h)
    outside = ~in_polygon(P, outer)
    free_ids = np.arange(len(P) - len(free), len(P))
    assert np.array_equal(r.point_index[free_ids] < 0, (in_hole | outside)[free_ids])
    agree_with_triangle(d, m)


def test_letter_a_with_hole():
    outer, hole = letter_a()
    d, m, r = mesh_and_check([outer], [hole])
    assert len(d.holes) == 1 and in_polygon(d.holes, hole).all()
    agree_with_triangle(d, m, same_triangles=False)


def test_triangles_letter_a_example():
    """Triangle's own A.poly (the letter A with a hole): same triangles as Triangle."""
    if triangle is None:
        pytest.skip("Triangle's example files come with Triangle")
    from meshcore.poly import read_poly

    path = Path(triangle.__file__).parent / "data" / "A.poly"
    if not path.exists():
        pytest.skip("Triangle's example files are not installed")
    d = read_poly(path)
    m, r = cdt_full(d)
    outer = d.points[np.r_[28, 0:24, 24]]  # segments 29-1-...-25-29 (1-based), the A's outline
    hole = d.points[[25, 26, 27]]
    check_cdt(d, m, r, area=ring_area(outer, [hole]), holes=[hole])
    agree_with_triangle(d, m)


def test_gear_with_hole():
    outer = gear(24, 0.85, 1.0)
    hole = circle((0, 0), 0.3, 31, 0.05)
    d, m, r = mesh_and_check([outer], [hole])
    agree_with_triangle(d, m, same_triangles=False)  # rotational symmetry: cocircular ties
    # an asymmetric gear: general position
    rng = np.random.default_rng(2)
    outer = gear(17, 0.8, 1.0) * (1 + 0.01 * rng.random((68, 1)))
    hole = circle((0.05, -0.02), 0.3, 23, 0.05) * (1 + 0.01 * rng.random((23, 1)))
    d, m, r = mesh_and_check([outer], [hole])
    agree_with_triangle(d, m)


def test_thin_slot_crossed_by_many_edges():
    """A long slot 2e-3 wide among random points: its sides cross hundreds of Delaunay edges."""
    rng = np.random.default_rng(3)
    outer = np.array([[0, 0], [10, 0], [10, 1], [0, 1]], float)
    slot = np.array([[1, 0.499], [9, 0.4991], [9, 0.5012], [1, 0.501]])
    free = rng.random((2000, 2)) * [10, 1]
    d = PlanarDomain.from_loops([outer, slot], points=free)
    m, r = cdt_full(d)
    check_cdt(d, m, r, area=ring_area(outer, [slot]), holes=[slot])
    assert r.flips > 100
    agree_with_triangle(d, m)


def test_spiral():
    s = spiral()
    d, m, r = mesh_and_check([s], [])
    agree_with_triangle(d, m)


def test_nested_islands():
    """A square with a hole that holds an island with its own hole: nesting decides."""
    outer = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float) + [[0.01, 0], [0, 0.02], [0.03, 0], [0, 0.01]]
    hole = circle((5, 5), 4, 40, 0.01)
    island = circle((5, 5), 2.5, 30, 0.02)
    lake = circle((5.2, 5.1), 1, 20, 0.03)
    d = PlanarDomain.from_loops([outer, hole, island, lake])
    m, r = cdt_full(d)
    area = twice_area_ring(outer) - twice_area_ring(hole) + twice_area_ring(island) - twice_area_ring(lake)
    check_cdt(d, m, r, area=area, holes=[lake])
    cent = m.points[m.cells_of("triangle")][:, :, :2].mean(axis=1)
    assert not (in_polygon(cent, hole) & ~in_polygon(cent, island)).any()
    agree_with_triangle(d, m)


# -- regions ------------------------------------------------------------------------------------


def test_two_material_square():
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    inner = np.array([[1, 1], [3, 1.2], [2.8, 3], [1.1, 2.9]])
    regions = [[0.5, 0.5, 1, -1], [2, 2, 2, 0.1]]
    d = PlanarDomain.from_loops([outer, inner], holes=[], regions=regions)
    m, r = cdt_full(d)
    check_cdt(d, m, r, area=twice_area_ring(outer), regions=[(outer, 1), (inner, 2)])
    assert set(m.cells[0].entity.tolist()) == {1, 2}
    assert np.array_equal(d.regions[r.triangle_region, 2], m.cell_data["region"][0])
    # every node lies on the outer loop (marker 1) or on the interface (marker 2)
    kinds = {(int(a), int(b)) for a, b in m.point_entity}
    assert kinds == {(1, 1), (1, 2)}
    agree_with_triangle(d, m, same_triangles=False, regions=True)


def test_interface_touching_the_boundary_default_markers():
    """A square cut in two by a segment whose ends are boundary vertices: three model edges by default."""
    pts = np.array([[0, 0], [2, 0], [4, 0], [4, 4], [2, 4], [0, 4]], float)
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]])
    d = PlanarDomain(pts, seg, regions=[[1, 2, 7, -1], [3, 2, 9, -1]])
    assert len(np.unique(d.segment_markers)) == 3 and d.segment_markers[6] == 3
    m, r = cdt_full(d)
    left = pts[[0, 1, 4, 5]]
    right = pts[[1, 2, 3, 4]]
    check_cdt(d, m, r, area=twice_area_ring(pts), regions=[(left, 7), (right, 9)])
    agree_with_triangle(d, m, same_triangles=False, regions=True)


def test_later_region_seed_wins_and_unused_seeds_reported():
    outer = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float)
    d = PlanarDomain.from_loops([outer], holes=[[10.0, 10.0]], regions=[[1, 1, 3, -1], [2, 2, 5, -1], [9, 9, 1, -1]])
    m, r = cdt_full(d)
    assert (m.cell_data["region"][0] == 5).all()
    assert r.unused_holes.tolist() == [0] and r.unused_regions.tolist() == [2]


# -- intersecting, touching and overlapping segments ------------------------------------------


def test_crossing_diagonals_split_at_intersection():
    pts = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [1, 1], [3, 3], [1, 3], [3, 1]], float)
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [6, 7]])
    d = PlanarDomain(pts, seg)
    m, r = cdt_full(d)
    assert r.intersections.shape == (1, 3)
    assert sorted(r.intersections[0, :2].tolist()) == [4, 5]
    assert tuple(m.points[r.intersections[0, 2], :2]) == (2.0, 2.0)
    assert any("crossings of two segments" in s or "crossing of two segments" in s for s in r.summary())
    check_cdt(d, m, r, area=Fraction(32), exact_segments=True)  # (2, 2) is exact
    assert len(m.cells_of("line")) == 8
    agree_with_triangle(d, m, same_triangles=False)


def test_random_crossing_segments():
    rng = np.random.default_rng(4)
    outer = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    inner = 0.05 + 0.9 * rng.random((30, 2))
    pts = np.vstack([outer, inner])
    seg = np.vstack([[[0, 1], [1, 2], [2, 3], [3, 0]], 4 + np.arange(30).reshape(15, 2)])
    d = PlanarDomain(pts, seg)
    m, r = cdt_full(d)
    assert len(r.intersections) > 10
    check_cdt(d, m, r, area=Fraction(2))
    # every crossing Triangle finds is one we find (same count of new points, same triangle count)
    ref = triangle_reference(d)
    assert len(ref["vertices"]) - len(pts) == len(r.intersections)
    agree_with_triangle(d, m, same_triangles=False)


def test_grid_of_crossing_lines():
    """10 horizontal and 10 vertical segments: 100 crossings, all on exact grid coordinates."""
    k = 10
    box = np.array([[0, 0], [11, 0], [11, 11], [0, 11]], float)
    h = [[[0.5, i + 0.5], [10.5, i + 0.5]] for i in range(1, k + 1)]
    v = [[[i + 0.25, 0.5], [i + 0.25, 10.75]] for i in range(1, k + 1)]
    ends = np.array(h + v).reshape(-1, 2)
    pts = np.vstack([box, ends])
    seg = np.vstack([[[0, 1], [1, 2], [2, 3], [3, 0]], 4 + np.arange(2 * 2 * k).reshape(-1, 2)])
    d = PlanarDomain(pts, seg)
    m, r = cdt_full(d)
    assert len(r.intersections) == k * k
    check_cdt(d, m, r, area=Fraction(2 * 121), exact_segments=True)
    agree_with_triangle(d, m, same_triangles=False)


def test_segment_through_vertices_and_t_junction():
    """The bottom side passes through (2, 0), where an interface starts: split there, exactly."""
    pts = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [2, 0], [2, 4], [1, 0]], float)
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5]])
    d = PlanarDomain(pts, seg, segment_markers=[1, 2, 3, 4, 5])
    m, r = cdt_full(d)
    # (0,0)-(4,0) passes through (1,0) and (2,0); (2,4) lies on the top side
    assert len(r.vertex_splits) == 3
    assert {tuple(m.points[v, :2]) for v in r.vertex_splits[:, 1]} == {(1.0, 0.0), (2.0, 0.0), (2.0, 4.0)}
    check_cdt(d, m, r, area=Fraction(32))
    assert len(r.intersections) == 0 and len(m.cells_of("line")) == 8


def test_collinear_overlapping_segments():
    pts = np.array([[0, 0], [4, 0], [4, 3], [0, 3], [1, 0], [3, 0], [2, 0], [6, 0]], float)
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [6, 1], [0, 1], [1, 7]])
    d = PlanarDomain(pts, seg, segment_markers=[1, 2, 3, 4, 5, 6, 7, 8])
    m, r = cdt_full(d)
    assert len(r.overlaps) >= 2
    assert any("overlapped" in s for s in r.summary())
    assert r.dropped_segments.tolist() == [7]  # (4,0)-(6,0) lies outside the domain
    check_cdt(d, m, r, area=Fraction(24))
    bottom = m.cells_of("line")[m.cells[1].entity == 1]
    assert len(bottom) == 4  # 0-1-2-3-4 along y = 0: the first segment keeps its marker
    agree_with_triangle(PlanarDomain(pts, seg[:7]), m, same_triangles=False)


def test_duplicate_points_and_segments_merged():
    sq = np.array([[0, 0], [3, 0], [3, 2], [0, 2]], float)
    pts = np.vstack([sq, sq[[1, 2]], [[1.5, 1.0]]])
    seg = np.array([[0, 4], [1, 5], [2, 3], [3, 0], [6, 0]])  # points 4, 5 repeat 1, 2
    d = PlanarDomain(pts, seg)
    m, r = cdt_full(d)
    assert len(r.merged_points) == 2
    assert r.point_index[4] == r.point_index[1] and r.point_index[5] == r.point_index[2]
    check_cdt(d, m, r, area=Fraction(12))


def test_crack_and_dangling_segments():
    """A segment inside the domain ending in its interior stays a (two-sided) constraint."""
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    pts = np.vstack([outer, [[1, 2], [2.5, 2.2], [5, 5], [6, 5]]])
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [6, 7]])
    d = PlanarDomain(pts, seg)
    m, r = cdt_full(d)
    assert r.dropped_segments.tolist() == [5]
    assert (r.point_index[[6, 7]] < 0).all()
    check_cdt(d, m, r, area=Fraction(32))


# -- scale -------------------------------------------------------------------------------------


@pytest.mark.parametrize("scale, offset", [(1e-6, 0.0), (1e6, 0.0), (1.0, 1e6), (1e-3, 1e6)])
def test_tiny_huge_and_offset_coordinates(scale, offset):
    rng = np.random.default_rng(5)
    outer = gear(13, 0.8, 1.0) * (1 + 0.01 * rng.random((52, 1))) * scale + offset
    hole = circle((0.02, 0.01), 0.35, 19, 0.1) * scale + offset
    d, m, r = mesh_and_check([outer], [hole])
    agree_with_triangle(d, m)


# -- errors -------------------------------------------------------------------------------------


def test_domain_with_no_interior():
    # the only closed loop is a hole: nothing is left
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    d = PlanarDomain.from_loops([sq], holes=[[0.5, 0.5]])
    with pytest.raises(MeshError, match="no interior"):
        cdt(d)
    with pytest.raises(MeshError, match="PlanarDomain"):
        cdt(sq)
    with pytest.raises(MeshError, match="overflow"):
        cdt(PlanarDomain.from_loops([sq * 1e80]))


def test_a_domain_edited_after_construction_is_checked_again():
    """The kernels trust indices, so the CDT checks the graph again in one kernel pass; what is wrong is said
    by the domain's own validate_graph, the same sentence as at construction."""
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    for edit, words in ((lambda d: d.segments.__setitem__((2, 1), 9), "refers to point 9"),
                        (lambda d: d.points.__setitem__((1, 0), np.nan), "NaN or infinite"),
                        (lambda d: d.segments.__setitem__((0, 1), 0), "zero length")):
        d = PlanarDomain.from_loops([sq])
        edit(d)
        with pytest.raises(MeshError, match=words):
            cdt(d)


def test_brio_kernel_matches_the_python_rules():
    """The one-kernel BRIO order uses integer forms of grid_bits and the round count: equal to the float
    formulas for every n up to 2^20, and the same order as the steps run one by one."""
    from meshcore.brio import (_HILBERT_DIGIT, _HILBERT_NEXT, _brio_keys, _grid_bits, _last_round, _radix_argsort,
                               _refine_crowded_cells, _rounds_for, brio_order, grid_bits)

    for n in list(range(0, 300)) + [2 ** k + j for k in range(8, 21) for j in (-1, 0, 1)]:
        assert _grid_bits(n) == grid_bits(n), n
        assert _last_round(n) == _rounds_for(n), n
    rng = np.random.default_rng(3)
    for n in (5, 64, 65, 1000, 5000):
        xy = np.ascontiguousarray(rng.random((n, 2)) ** 3)  # crowded near a corner
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        bits, last = grid_bits(n), _rounds_for(n)
        scale = ((1 << bits) - 1) / float((hi - lo).max())
        keys = _brio_keys(xy, lo[0], lo[1], scale, bits, last, 7, _HILBERT_DIGIT, _HILBERT_NEXT)
        order, skeys = _radix_argsort(keys, 2 * bits + max(last, 1).bit_length())
        _refine_crowded_cells(xy, order, skeys, bits, last, lo[0], lo[1], scale, _HILBERT_DIGIT, _HILBERT_NEXT, 16)
        np.testing.assert_array_equal(brio_order(xy, 7), order)


# -- hypothesis: random simple polygons with holes ---------------------------------------------


@st.composite
def polygons_with_holes(draw):
    """A star-shaped outer polygon around a random centre and up to 4 star-shaped holes inside it, apart."""
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(8, 60))
    scale = draw(st.sampled_from([1.0, 1e-4, 1e4]))
    c = rng.normal(0, 10, 2)
    # stratified angles: gaps below 1.8 * 2 pi / 8, so the polygon holds the disc of radius 0.6 cos(40.5 deg) > 0.45
    ang = (np.arange(n) + 0.1 + 0.8 * rng.random(n)) * 2 * np.pi / n
    rad = 0.6 + 0.4 * rng.random(len(ang))
    outer = c + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    k = draw(st.integers(0, 4))
    holes = []
    for j in range(k):  # hole centres on a ring of radius 0.3, at least 0.26 apart; hole radius <= 0.12
        phi = 2 * np.pi * j / max(k, 1) + 0.3 * rng.random()
        if k > 1:
            hc = c + 0.3 * np.array([np.cos(phi), np.sin(phi)])
        else:
            hc = c + np.clip(0.1 * rng.normal(size=2), -0.2, 0.2)
        m = int(rng.integers(4, 12))
        ha = (np.arange(m) + 0.1 + 0.8 * rng.random(m)) * 2 * np.pi / m  # gaps below pi: a simple polygon
        hr = 0.05 + 0.07 * rng.random(len(ha))
        holes.append(hc + hr[:, None] * np.column_stack([np.cos(ha), np.sin(ha)]))
    return [outer * scale], [h * scale for h in holes]


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(polygons_with_holes())
def test_hypothesis_polygons_with_holes(case):
    outers, holes = case
    d, m, r = mesh_and_check(outers, holes)
    assert len(d.holes) == len(holes)
    agree_with_triangle(d, m)
