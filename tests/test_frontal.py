"""Frontal-Delaunay meshing: properties that would catch a wrong mesh.

Checked on every result (``check_mesh``): ``validity.check`` passes; every
triangle is counter-clockwise (exact orient2d); every input segment is a
union of mesh lines running end to end along it (within rounding of its
line); the triangles' area equals the domain's (exact Fractions of the float
coordinates, to 1e-12 relative: the boundary cut points are rounded); no
centroid lies in a hole; region attributes match a point-in-polygon test; no
node lies outside the domain.  Quality and size: on a unit square at
h = 0.02 the mean radius ratio and the smallest angle stay above the
measured values (0.9975, 42.0 degrees) less a margin, and the mean edge
length is within 20% of h; a graded field is followed.
"""


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshcore import MeshError, quality
from meshcore.domain import PlanarDomain
from meshcore.sizing import PointSource
from meshcore.tri.frontal import frontal
from planar_checks import check_planar_mesh as check_mesh
from planar_checks import edge_lengths, square, star_polygon_with_holes
from rings import circle


# -- the checker itself ---------------------------------------------------------------------


def test_checker_rejects_a_wrong_mesh():
    from meshcore import CellBlock, Mesh

    d = PlanarDomain.from_loops([square()])
    m, _ = frontal(d, size=0.25)
    check_mesh(d, m, [square()])
    tris, lines = m.cells_of("triangle"), m.cells_of("line")
    short = Mesh(m.points, [CellBlock("triangle", tris[1:]), CellBlock("line", lines)])
    with pytest.raises(AssertionError):
        check_mesh(d, short, [square()])
    rev = Mesh(m.points, [CellBlock("triangle", tris[:, ::-1]), CellBlock("line", lines)])
    with pytest.raises(AssertionError):
        check_mesh(d, rev, [square()])


# -- quality and size on the unit square ---------------------------------------------------


def test_unit_square_uniform_quality_and_size():
    """Measured at h = 0.02: mean radius ratio 0.99745, harmonic 0.99736, smallest angle 44.7 degrees (42.0
    before the polish).

    (Gmsh's Frontal-Delaunay: 0.99713, 43.8 degrees; bench/frontal.py.)
    """
    d = PlanarDomain.from_loops([square()])
    h = 0.02
    m, r = frontal(d, size=h)
    check_mesh(d, m, [square()])
    rr = quality.measure(m, "radius_ratio")
    assert rr.mean() >= 0.997
    assert len(rr) / np.sum(1.0 / rr) >= 0.996
    assert r.smallest_angle >= 44.0
    assert quality.measure(m, "min_angle").min() >= 44.0
    _, L = edge_lengths(m)
    assert abs(L.mean() / h - 1.0) <= 0.2
    # about the count of equilateral triangles of side h that fill the square
    assert 0.85 <= len(rr) / (1.0 / (np.sqrt(3) / 4 * h * h)) <= 1.15
    assert not r.budget_hit


@pytest.mark.parametrize("case", ["square", "plate"])
def test_polish_lifts_the_smallest_angle_and_keeps_the_mesh_constrained_delaunay(case):
    from meshcore.optimize.swap import flip_sequence

    plate = np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float)
    outers, holes = ([square()], []) if case == "square" else ([plate], [circle((1, 1), 0.5, 64),
                                                                        circle((3, 1), 0.3, 48)])
    d = PlanarDomain.from_loops(outers + holes)
    raw, _ = frontal(d, size=0.05, polish_below=0)
    m, r = frontal(d, size=0.05)
    check_mesh(d, m, outers, holes)
    assert r.smallest_angle > quality.measure(raw, "min_angle").min() + 0.5
    assert quality.measure(m, "radius_ratio").mean() >= quality.measure(raw, "radius_ratio").mean() - 1e-3
    assert len(flip_sequence(m, mode="delaunay")[1]) == 0  # exact incircle: no edge would flip


def test_min_angle_is_checked_and_reported():
    d = PlanarDomain.from_loops([square()])
    m, r = frontal(d, size=0.05, min_angle=30)
    assert r.violations == 0 and "at least the requested 30" in " ".join(r.summary())
    m, r = frontal(d, size=0.05, min_angle=55)
    assert r.violations > 0 and "below the requested 55" in " ".join(r.summary())
    with pytest.raises(MeshError):
        frontal(d, size=0.05, min_angle=70)


def test_max_area_caps_the_size():
    d = PlanarDomain.from_loops([square()])
    m, _ = frontal(d, size=0.2, max_area=0.002)
    check_mesh(d, m, [square()])
    T = m.cells_of("triangle")
    P = m.points[:, :2]
    u, v = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    assert area.mean() <= 0.002
    assert area.max() <= 1.6 * 0.002


def test_graded_point_source_followed():
    """PointSource(centre, 0.01, 0.08, 0.6): edges near the centre are short, far ones long, each near h(x)."""
    d = PlanarDomain.from_loops([square()])
    f = PointSource((0.2, 0.3), 0.01, 0.08, 0.6)
    m, r = frontal(d, size=f)
    check_mesh(d, m, [square()])
    e, L = edge_lengths(m)
    P = m.points[:, :2]
    mid = 0.5 * (P[e[:, 0]] + P[e[:, 1]])
    ratio = L / f(mid)
    assert 0.85 <= np.median(ratio) <= 1.15
    near = np.linalg.norm(mid - [0.2, 0.3], axis=1) < 0.05
    far = np.linalg.norm(mid - [0.2, 0.3], axis=1) > 0.7
    assert L[near].mean() < 0.025 and L[far].mean() > 0.055
    assert quality.measure(m, "min_angle").min() >= 25.0
    assert quality.measure(m, "radius_ratio").mean() >= 0.98


# -- holes, regions, small angles ------------------------------------------------------------


def test_plate_with_holes():
    outer = np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float)
    holes = [circle((1, 1), 0.5, 40), circle((3, 1), 0.3, 24, 0.1), np.array([[1.9, 0.3], [2.1, 0.3], [2.1, 1.7],
                                                                              [1.9, 1.7]])]
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = frontal(d, size=0.05)
    check_mesh(d, m, [outer], holes)
    assert quality.measure(m, "radius_ratio").mean() >= 0.98
    assert not r.budget_hit


def test_two_regions_keep_their_attributes():
    sq = square(2.0)
    inner = np.array([[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]])
    d = PlanarDomain.from_loops([sq, inner], regions=[[0.1, 0.1, 1.0], [1.0, 1.0, 2.0]])
    d.holes = np.zeros((0, 2))  # the inner loop is an interface, not a hole
    m, r = frontal(d, size=0.1)
    check_mesh(d, m, [sq], (), region_rings=[(sq, 1.0), (inner, 2.0)])
    assert set(np.unique(m.cells[0].entity)) == {1, 2}


@pytest.mark.parametrize("angle", [2.0, 10.0, 30.0])
def test_small_input_angles_terminate(angle):
    a = np.radians(angle)
    wedge = np.array([[0, 0], [1, 0], [np.cos(a), np.sin(a)]])
    d = PlanarDomain.from_loops([wedge])
    m, r = frontal(d, size=0.03)
    check_mesh(d, m, [wedge])
    assert not r.budget_hit


def test_comb_with_narrow_slots_and_hole():
    outer = np.array([[0, 0], [3, 0], [3, 1], [2.2, 1], [2.2, 0.2], [2.18, 0.2], [2.18, 1], [1, 1], [1, 0.05],
                      [0.99, 0.05], [0.99, 1], [0, 1]])
    hole = circle((0.5, 0.5), 0.2, 17)
    d = PlanarDomain.from_loops([outer, hole])
    m, r = frontal(d, size=0.04)
    check_mesh(d, m, [outer], [hole])
    assert not r.budget_hit


@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e4])
def test_default_feature_size_at_any_scale(scale):
    """size=None: the graded local feature size; the same mesh shape whatever the units."""
    outer = np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float) * scale
    holes = [circle((1, 1), 0.5, 40) * scale, circle((3, 1), 0.3, 24, 0.1) * scale]
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = frontal(d, min_angle=20)
    check_mesh(d, m, [outer], holes)
    assert r.violations == 0 and not r.budget_hit
    assert 800 <= len(m.cells_of("triangle")) <= 2000


def test_rejects_bad_input():
    with pytest.raises(MeshError):
        frontal("not a domain")
    with pytest.raises(MeshError):
        frontal(PlanarDomain.from_loops([square()]), size=0.1, max_area=-1)


# -- hypothesis: random star-shaped polygons with holes ------------------------------------


@st.composite
def polygons_with_holes(draw):
    """A star-shaped outer polygon and up to 3 star-shaped holes inside it, apart (as in test_cdt)."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    outer, holes = star_polygon_with_holes(rng, draw(st.integers(8, 40)), draw(st.integers(0, 3)))
    h = draw(st.sampled_from([0.03, 0.06, 0.12]))
    return outer, holes, h


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(polygons_with_holes())
def test_hypothesis_star_polygons_with_holes(case):
    outer, holes, h = case
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = frontal(d, size=h)
    check_mesh(d, m, [outer], holes)
    assert not r.budget_hit
    assert quality.measure(m, "min_angle").min() > 1.0
