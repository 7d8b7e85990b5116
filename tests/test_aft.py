"""Advancing front meshing (meshcore.tri.aft): properties that would catch a wrong mesh.

Checked on every result (``check_mesh``): ``validity.check`` passes; every triangle is counter-clockwise
(exact orient2d); the triangles' area equals the domain's (exact Fractions of the float coordinates, to
1e-12 relative: the boundary cut points are rounded); every segment of the discretised domain is a line of
the mesh and every one of its nodes is a mesh node with the very same coordinates (the boundary is kept as
given); no centroid lies in a hole; region attributes match a point-in-polygon test.  Quality: on the unit
square at h = 0.05 the mean radius ratio is at least 0.99 (measured 0.9912) and the smallest angle above 35
degrees (measured 39.3); a point source grades the elements.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planar_checks import check_planar_mesh, edge_lengths, square, star_polygon_with_holes
from rings import circle, in_polygon

from meshcore import MeshError, quality
from meshcore.domain import PlanarDomain
from meshcore.predicates import orient2d
from meshcore.sizing import PointSource, Uniform, default_size
from meshcore.tri.aft import aft, aft_arrays
from meshcore.tri.boundary import discretise
from meshcore.tri.regions import area_size


def discretised(domain, size, keep_boundary=False):
    return domain if keep_boundary else discretise(domain, default_size(domain.points, domain.segments, size))


def check_mesh(domain, mesh, outers, holes=(), region_rings=None, size=None, keep_boundary=False, meshed=None):
    """Assert the properties of an aft mesh of ``domain`` (outer rings, hole rings, [(ring, attribute)]):
    those of every planar mesh (``planar_checks``, on ``meshed``: the domain without segments in holes), and
    the discretised boundary kept node for node and segment for segment."""
    check_planar_mesh(domain if meshed is None else meshed, mesh, outers, holes, region_rings)
    P = mesh.points[:, :2]
    tris = mesh.cells_of("triangle")
    dom = discretised(domain, size, keep_boundary)
    node = {tuple(p): i for i, p in enumerate(P)}
    edges = {frozenset(e) for t in tris for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    line_set = {frozenset(e) for e in mesh.cells_of("line")}
    for s0, s1 in dom.segments:
        a, b = tuple(dom.points[s0]), tuple(dom.points[s1])
        mid = 0.5 * (dom.points[s0] + dom.points[s1])
        if any(in_polygon(mid[None], h)[0] for h in holes):
            continue  # a segment inside a hole is not meshed
        assert a in node and b in node, "a boundary node moved or is missing"
        assert frozenset((node[a], node[b])) in edges, "a segment is not an edge of the mesh"
        assert frozenset((node[a], node[b])) in line_set, "a segment is not a line of the mesh"


def gear(teeth, r0, r1):
    t = np.arange(4 * teeth) * 2 * np.pi / (4 * teeth)
    r = np.where((np.arange(4 * teeth) // 2) % 2 == 0, r1, r0)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def star(n, r0, r1, c=(0.0, 0.0)):
    t = np.arange(2 * n) * np.pi / n
    r = np.where(np.arange(2 * n) % 2 == 0, r1, r0)
    return np.column_stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)])


# -- the checker itself ---------------------------------------------------------------------


def test_checker_rejects_a_wrong_mesh():
    from meshcore import CellBlock, Mesh

    d = PlanarDomain.from_loops([square()])
    m, _ = aft(d, size=0.25)
    check_mesh(d, m, [square()], size=0.25)
    tris, lines = m.cells_of("triangle"), m.cells_of("line")
    with pytest.raises(AssertionError):
        check_mesh(d, Mesh(m.points, [CellBlock("triangle", tris[1:]), CellBlock("line", lines)]), [square()],
                   size=0.25)
    with pytest.raises(AssertionError):
        check_mesh(d, Mesh(m.points, [CellBlock("triangle", tris[:, ::-1]), CellBlock("line", lines)]), [square()],
                   size=0.25)
    moved = m.points.copy()
    moved[m.cells_of("line")[0, 0], 0] += 1e-9
    with pytest.raises(AssertionError):
        check_mesh(d, Mesh(moved, [CellBlock("triangle", tris), CellBlock("line", lines)]), [square()], size=0.25)


# -- quality and size ------------------------------------------------------------------------


def test_unit_square_uniform_quality():
    """h = 0.05: measured 902 triangles, mean radius ratio 0.9912, smallest angle 39.3 degrees, no pocket;
    the front alone (smooth=False): 0.9843, 31.5 degrees."""
    d = PlanarDomain.from_loops([square()])
    m, r = aft(d, size=0.05)
    check_mesh(d, m, [square()], size=0.05)
    rr = quality.measure(m, "radius_ratio")
    assert rr.mean() >= 0.99
    assert quality.measure(m, "min_angle").min() >= 35.0
    assert r.pockets == 0 and not r.budget_hit and r.abandoned == 0
    assert abs(r.mean_radius_ratio - rr.mean()) < 1e-12
    _, L = edge_lengths(m)
    assert abs(L.mean() / 0.05 - 1.0) <= 0.15
    assert 0.85 <= len(rr) / (1.0 / (np.sqrt(3) / 4 * 0.05 ** 2)) <= 1.15
    m0, _r0 = aft(d, size=0.05, smooth=False)  # the front alone, before swaps and smoothing
    check_mesh(d, m0, [square()], size=0.05)
    assert quality.measure(m0, "radius_ratio").mean() >= 0.97


def test_raw_arrays_keep_the_boundary_and_are_counter_clockwise():
    d = discretise(PlanarDomain.from_loops([square()]), default_size(square(), None, 0.1))
    P, T, front, st_ = aft_arrays(d, default_size(square(), None, 0.1))
    assert np.array_equal(P[:len(d.points)], d.points)
    assert len(front) == len(d.segments)
    for a, b, c in T:
        assert orient2d(*P[a], *P[b], *P[c]) > 0
    assert st_["by_front"] == len(T) and st_["pockets"] == 0


def test_graded_point_source():
    """PointSource((0.2, 0.3), 0.01, 0.08, 0.6): short edges near the centre, long far from it."""
    d = PlanarDomain.from_loops([square()])
    f = PointSource((0.2, 0.3), 0.01, 0.08, 0.6)
    m, _r = aft(d, size=f)
    check_mesh(d, m, [square()], size=f)
    e, L = edge_lengths(m)
    P = m.points[:, :2]
    mid = 0.5 * (P[e[:, 0]] + P[e[:, 1]])
    ratio = L / f(mid)
    assert 0.8 <= np.median(ratio) <= 1.2
    dist = np.linalg.norm(mid - [0.2, 0.3], axis=1)
    assert L[dist < 0.05].mean() < 0.025 and L[dist > 0.7].mean() > 0.055
    assert quality.measure(m, "radius_ratio").mean() >= 0.97


def triangle_areas(mesh):
    T = mesh.cells_of("triangle")
    P = mesh.points[:, :2]
    u, v = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    return 0.5 * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


def test_max_area_and_min_angle_report():
    """max_area = 0.002 meshes at 0.8 times the side of that equilateral triangle (regions.area_size)."""
    d = PlanarDomain.from_loops([square()])
    m, r = aft(d, size=0.2, max_area=0.002, min_angle=30)
    check_mesh(d, m, [square()], size=area_size(d, Uniform(0.2), 0.002))
    area = triangle_areas(m)
    assert area.mean() <= 0.002 and r.above_area == np.count_nonzero(area > 0.002)
    assert r.violations == 0 and "at least the requested 30" in " ".join(r.summary())
    m, r = aft(d, size=0.1, min_angle=55)
    assert r.violations > 0 and "below the requested 55" in " ".join(r.summary())


def test_region_area_bound():
    """The right half of a square cut by an internal segment has its own area bound 0.001."""
    P = np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]], float)
    S = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]])
    d = PlanarDomain(P, S, regions=[[0.25, 0.5, 1.0, 0.0], [0.75, 0.5, 2.0, 0.001]])
    m, r = aft(d, size=0.1)
    left = np.array([[0, 0], [0.5, 0], [0.5, 1], [0, 1]], float)
    right = np.array([[0.5, 0], [1, 0], [1, 1], [0.5, 1]], float)
    check_mesh(d, m, [square()], region_rings=[(left, 1.0), (right, 2.0)], size=area_size(d, Uniform(0.1)))
    area = triangle_areas(m)
    reg = m.element_data("region")[:len(area)]
    assert area[reg == 2.0].mean() <= 0.001 < area[reg == 1.0].mean()
    assert r.above_area == np.count_nonzero(area[reg == 2.0] > 0.001)


# -- domains -------------------------------------------------------------------------------


def test_square_with_two_holes():
    outer = square(2.0)
    holes = [circle((0.6, 0.6), 0.3, 24), np.array([[1.2, 1.1], [1.7, 1.1], [1.7, 1.7], [1.2, 1.7]])]
    d = PlanarDomain.from_loops([outer] + holes)
    m, _r = aft(d, size=0.08)
    check_mesh(d, m, [outer], holes, size=0.08)
    assert quality.measure(m, "radius_ratio").mean() >= 0.98


def test_l_shape_keep_boundary():
    outer = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    d = PlanarDomain.from_loops([outer])
    d = discretise(d, default_size(d.points, d.segments, 0.1))  # given already divided: used as is
    m, r = aft(d, size=0.1, keep_boundary=True)
    check_mesh(d, m, [outer], keep_boundary=True)
    assert r.boundary_points == len(d.points) and r.front_edges == len(d.segments)


def test_gear_with_hole():
    outer = gear(16, 0.8, 1.0)
    hole = circle((0, 0), 0.3, 31, 0.05)
    d = PlanarDomain.from_loops([outer, hole])
    m, _r = aft(d, size=0.05)
    check_mesh(d, m, [outer], [hole], size=0.05)
    assert quality.measure(m, "radius_ratio").mean() >= 0.97


def test_star_with_hole_default_size():
    outer = star(7, 0.4, 1.0)
    hole = circle((0, 0), 0.15, 12)
    d = PlanarDomain.from_loops([outer, hole])
    m, _r = aft(d)
    check_mesh(d, m, [outer], [hole])
    assert quality.measure(m, "min_angle").min() > 10.0


def test_internal_segment_two_regions():
    """A square cut by an internal segment into two regions: the segment enters the front twice."""
    P = np.array([[0, 0], [0.6, 0], [1, 0], [1, 1], [0.6, 1], [0, 1]], float)
    S = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]])
    d = PlanarDomain(P, S, regions=[[0.3, 0.5, 1.0], [0.8, 0.5, 2.0]])
    m, r = aft(d, size=0.07)
    left = np.array([[0, 0], [0.6, 0], [0.6, 1], [0, 1]], float)
    right = np.array([[0.6, 0], [1, 0], [1, 1], [0.6, 1]], float)
    check_mesh(d, m, [square()], region_rings=[(left, 1.0), (right, 2.0)], size=0.07)
    dd = discretised(d, 0.07)
    internal = np.isclose(dd.points[dd.segments].mean(axis=1)[:, 0], 0.6)
    assert r.front_edges == len(dd.segments) + internal.sum()
    assert set(np.unique(m.cells[0].entity)) == {1, 2}


def test_crack_and_free_point():
    """A dangling segment (both sides in the domain) and a free point inside: both are in the mesh."""
    P = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.0], [0.5, 0.4], [0.25, 0.75]], float)
    S = np.array([[0, 4], [4, 1], [1, 2], [2, 3], [3, 0], [4, 5]])
    d = PlanarDomain(P, S)
    m, _r = aft(d, size=0.1)
    check_mesh(d, m, [square()], size=0.1)
    assert (0.25, 0.75) in {tuple(p) for p in m.points[:, :2]}


def test_segments_and_points_in_a_hole_are_left_out():
    P = np.array([[0, 0], [3, 0], [3, 3], [0, 3], [1, 1], [2, 1], [2, 2], [1, 2], [1.2, 1.5], [1.8, 1.5], [1.5, 1.2]])
    S = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [8, 9]])
    d = PlanarDomain(P, S, holes=[[1.5, 1.7]])
    m, _ = aft(d, size=0.3)
    check_mesh(d, m, [square(3.0)], [P[4:8]], size=0.3, meshed=PlanarDomain(P, S[:8], holes=[[1.5, 1.7]]))
    assert not any(np.allclose(p, q) for p in m.points[:, :2] for q in P[8:])


def test_narrow_slit_closes():
    """A slot 0.01 wide and 0.8 deep in a unit square at size 0.1: the front must close inside it."""
    outer = np.array([[0, 0], [0.495, 0], [0.495, 0.8], [0.505, 0.8], [0.505, 0], [1, 0], [1, 1], [0, 1]], float)
    d = PlanarDomain.from_loops([outer])
    m, r = aft(d, size=0.1)
    check_mesh(d, m, [outer], size=0.1)
    assert r.triangles == r.by_front + r.pocket_triangles == len(m.cells_of("triangle"))
    assert (r.pockets > 0) == any("fallback" in s for s in r.summary())


@pytest.mark.parametrize("angle", [3.0, 15.0])
def test_small_input_angles(angle):
    a = np.radians(angle)
    wedge = np.array([[0, 0], [1, 0], [np.cos(a), np.sin(a)]])
    d = PlanarDomain.from_loops([wedge])
    m, _r = aft(d, size=0.05)
    check_mesh(d, m, [wedge], size=0.05)


def test_budget_forces_the_fallback():
    """With a budget of 40 front triangles the rest must be closed by the constrained Delaunay fallback."""
    outer = square(1.0)
    hole = circle((0.5, 0.5), 0.2, 20)
    d = PlanarDomain.from_loops([outer, hole])
    m, r = aft(d, size=0.1, budget=40)
    check_mesh(d, m, [outer], [hole], size=0.1)
    assert r.budget_hit and r.pockets >= 1 and r.pocket_triangles > 0 and r.by_front == 40
    assert "fallback" in " ".join(r.summary())
    m, r = aft(d, size=0.1, budget=0)  # all of it by the fallback
    check_mesh(d, m, [outer], [hole], size=0.1)
    assert r.by_front == 0 and r.pockets == 1
    m, r = aft(d, size=0.1, budget=10 ** 12)  # arrays grow as needed, not to the budget
    check_mesh(d, m, [outer], [hole], size=0.1)
    assert r.pockets == 0 and not r.budget_hit


def test_rejects_bad_input():
    d = PlanarDomain.from_loops([square()])
    with pytest.raises(MeshError):
        aft("not a domain")
    with pytest.raises(MeshError):
        aft(d, size=0.1, max_area=-1)
    with pytest.raises(MeshError):
        aft(d, size=0.1, min_angle=70)
    with pytest.raises(MeshError):
        aft(d, size=-0.1)
    for budget in (-5, 2.5, "many"):
        with pytest.raises(MeshError):
            aft(d, size=0.1, budget=budget)
    bow = PlanarDomain(np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float), np.array([[0, 1], [1, 2], [2, 3], [3, 0]]))
    with pytest.raises(MeshError):
        aft(bow, size=0.1)  # segments cross


# -- hypothesis: random star-shaped polygons with holes ------------------------------------


@st.composite
def polygons_with_holes(draw):
    """A star-shaped outer polygon and up to 3 star-shaped holes inside it (``planar_checks``), and a size."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    outer, holes = star_polygon_with_holes(rng, draw(st.integers(8, 40)), draw(st.integers(0, 3)))
    return outer, holes, draw(st.sampled_from([0.04, 0.08, 0.15, None]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(polygons_with_holes())
def test_hypothesis_polygons_with_holes_close(case):
    outer, holes, h = case
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = aft(d, size=h)
    check_mesh(d, m, [outer], holes, size=h)
    assert not r.budget_hit
    assert r.triangles == r.by_front + r.pocket_triangles == len(m.cells_of("triangle"))


def test_the_kernels_half_edges_are_the_triangles_twins():
    """The kernel records each triangle's half-edge twins as the front closes over them: they must be exactly
    the twins a sort of the edges finds (-1 on the boundary), and the vertex handles half-edges out of each
    point, on a domain with a hole and an internal segment (which enters the front twice)."""
    from meshcore.progress import Progress
    from meshcore.tri.aft import _front_mesh

    outer = np.array([(0, 0), (2, 0), (2, 1), (0, 1)], float)
    d0 = PlanarDomain.from_loops([outer, circle((0.5, 0.5), 0.2, 16)])
    d = PlanarDomain(np.vstack([d0.points, [(1.2, 0.2), (1.2, 0.8)]]),
                     np.vstack([d0.segments, [(len(d0.points), len(d0.points) + 1)]]),
                     np.concatenate([d0.segment_markers, [7]]), holes=np.array([(0.5, 0.5)]))
    dom = discretised(d, 0.1)
    P, T, front, st_, halves = _front_mesh(dom, default_size(d.points, d.segments, 0.1), None, Progress())
    assert st_["pockets"] == 0 and halves is not None
    half, vh = halves
    a, b = T.ravel(), T[:, [1, 2, 0]].ravel()
    index = {(int(u), int(v)): e for e, (u, v) in enumerate(zip(a, b))}
    inner = {frozenset(map(int, s)) for s in dom.segments}
    for e, (u, v) in enumerate(zip(a, b)):
        twin = index.get((int(v), int(u)), -1)
        if frozenset((int(u), int(v))) in inner:
            twin = -1  # a segment: the front met it from each side, never closed over it
        assert half[e] == twin
    used = np.unique(T)
    assert (a[vh[used]] == used).all()


def test_a_crowded_neighbourhood_grows_the_kernels_buffers():
    """More front vertices near a facet than the kernel's first buffers hold (256): the facet goes back on the
    heap, the buffers grow, and the mesh is as valid as any (area exact), every free point of the domain a
    node where it was given (the final polish once moved a few of them: they are domain nodes, fixed)."""
    sq = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    g = np.linspace(0.3, 0.7, 20)
    free = np.array([(x, y) for x in g for y in g])  # 400 free points within one facet's reach at h = 0.5
    d0 = PlanarDomain.from_loops([sq])
    d = PlanarDomain(np.vstack([d0.points, free]), d0.segments, d0.segment_markers)
    mesh, rep = aft(d, size=0.5, keep_boundary=True)
    assert rep.pockets == 0
    check_planar_mesh(d, mesh, [sq])
    node = {tuple(p) for p in mesh.points[:, :2]}
    assert all(tuple(p) in node for p in free)


def _front_domains():
    """Domains whose fronts differ in kind: holes, an internal segment, a crack and a free point, segments and
    points in a hole, and random stars with holes."""
    yield PlanarDomain.from_loops([np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float), circle((0.5, 0.5), 0.2, 16),
                                   circle((1.5, 0.5), 0.3, 24)]), 0.05
    P = np.array([[0, 0], [0.6, 0], [1, 0], [1, 1], [0.6, 1], [0, 1]], float)
    yield PlanarDomain(P, np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]]),
                       regions=[[0.3, 0.5, 1.0], [0.8, 0.5, 2.0]]), 0.07
    P = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.0], [0.5, 0.4], [0.25, 0.75]], float)
    yield PlanarDomain(P, np.array([[0, 4], [4, 1], [1, 2], [2, 3], [3, 0], [4, 5]])), 0.1
    P = np.array([[0, 0], [3, 0], [3, 3], [0, 3], [1, 1], [2, 1], [2, 2], [1, 2], [1.2, 1.5], [1.8, 1.5], [1.5, 1.2]])
    yield PlanarDomain(P, np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [8, 9]]),
                       holes=[[1.5, 1.7]]), 0.3
    for seed in range(4):
        outer, holes = star_polygon_with_holes(np.random.default_rng(seed), 20, 2)
        yield PlanarDomain.from_loops([outer] + holes), 0.08


def test_the_front_from_the_coarse_domain_is_the_discretised_domains_front():
    # aft orients the front by the CDT of the domain as given and hands each edge's orientation to its
    # segment's pieces; that must be exactly the front the CDT of the discretised domain gives
    from meshcore.tri.aft import _discretised_front, _initial_front

    for d, h in _front_domains():
        dom, parent = discretise(d, default_size(d.points, d.segments, h), parents=True)
        assert len(dom.segments) > len(d.segments)
        want = _initial_front(dom)
        got = _discretised_front(d, dom, parent)
        assert sorted(map(tuple, got[0].tolist())) == sorted(map(tuple, want[0].tolist()))
        assert np.array_equal(got[1], want[1]) and np.array_equal(got[2], want[2])
        assert (np.sort(dom.segments[got[3]], axis=1) == np.sort(got[0], axis=1)).all()  # each edge's piece


def test_a_boundary_finer_than_the_size_grades_up_from_its_spacing():
    # a unit square whose sides come in pieces of 0.01, meshed at h = 0.04 (keep_boundary): the sizes grow
    # from the boundary's spacing, so the first layer is near-equilateral, not 0.01-based spikes of 0.04
    # (before: smallest angle 18 degrees, 17% of the triangles under 35)
    d = discretise(PlanarDomain.from_loops([square()]), lambda p: np.full(len(p), 0.01))
    m, r = aft(d, size=0.04, keep_boundary=True)
    check_mesh(d, m, [square()], keep_boundary=True)
    ang = quality.measure(m, "min_angle")
    assert ang.min() > 25.0 and np.mean(ang < 35.0) < 0.01
    e, length = edge_lengths(m)
    c = m.points[e, :2].mean(axis=1)
    wall = np.minimum(np.minimum(c[:, 0], 1 - c[:, 0]), np.minimum(c[:, 1], 1 - c[:, 1]))
    assert np.median(length[wall < 0.01]) < 0.015  # fine at the boundary
    assert np.median(length[wall > 0.3]) > 0.035  # h in the middle
