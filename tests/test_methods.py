"""Every planar method on the same random domains: valid, exact area, every segment, nothing in a hole.

The methods are those ``meshcore.api`` offers (the CLI's and Blender's entry), so a new method is tested
here the moment it is added there.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshcore import api, quality
from meshcore.domain import PlanarDomain
from planar_checks import check_planar_mesh, star_polygon_with_holes
from rings import circle


@st.composite
def domains(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    outer, holes = star_polygon_with_holes(rng, draw(st.integers(8, 40)), draw(st.integers(0, 3)))
    return outer, holes, draw(st.sampled_from([0.04, 0.08, None]))


@pytest.mark.parametrize("method", api.PLANAR_METHODS)
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=domains())
def test_every_method_meshes_random_polygons_with_holes(method, case):
    outer, holes, h = case
    d = PlanarDomain.from_loops([outer] + holes)
    mesh, report = api.planar_mesh(d, method, size=h)
    check_planar_mesh(d, mesh, [outer], holes)
    assert report["triangles"] == len(mesh.cells_of("triangle"))


@pytest.mark.parametrize("method", api.PLANAR_METHODS)
def test_every_method_keeps_regions_and_the_boundary_division(method):
    square = np.array([(0, 0), (2, 0), (2, 1), (0, 1)], float)
    pts = np.vstack([square, [(1, 0), (1, 1)], circle((0.5, 0.5), 0.2, 12)])
    segs = [(0, 4), (4, 1), (1, 2), (2, 5), (5, 3), (3, 0), (4, 5)] + [(6 + i, 6 + (i + 1) % 12) for i in range(12)]
    d = PlanarDomain(pts, np.array(segs), holes=[(0.5, 0.5)], regions=[(0.1, 0.1, 3, 0), (1.5, 0.5, 7, 0)])
    mesh, _ = api.planar_mesh(d, method, size=0.08, keep_boundary=False)
    left = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    right = left + (1, 0)
    check_planar_mesh(d, mesh, [square], [circle((0.5, 0.5), 0.2, 12)], region_rings=[(left, 3), (right, 7)])
    kept, _ = api.planar_mesh(d, method, size=0.08, keep_boundary=True)
    # the boundary as given: its lines are exactly the input segments, their nodes where they were given
    assert len(kept.cells_of("line")) == len(segs)
    L = kept.cells_of("line")
    assert np.array_equal(np.unique(kept.points[L.ravel(), :2], axis=0), np.unique(pts, axis=0))
    assert quality.measure(kept, "min_angle").min() > 0


@pytest.mark.parametrize("method", api.PLANAR_METHODS)
def test_input_points_on_straight_runs_stay_where_they_are(method):
    """A boundary given with points in the middle of straight runs (an octagon of a square's corners and
    midpoints): smoothing and polishing may slide the nodes they placed along a straight run, never an input
    point (check_planar_mesh finds each segment between its exact input ends)."""
    ring = np.array([(0, 0), (0.5, 0), (1, 0), (1, 0.5), (1, 1), (0.5, 1), (0, 1), (0, 0.5)], float)
    d = PlanarDomain.from_loops([ring])
    for size in (0.05, 0.13):
        mesh, _ = api.planar_mesh(d, method, size=size)
        check_planar_mesh(d, mesh, [ring])


@pytest.mark.parametrize("method", [m for m in api.PLANAR_METHODS if m != "delaunay"])
@pytest.mark.parametrize("bound", [30.0, 33.0])
def test_a_given_angle_bound_is_honoured_by_every_method(method, bound):
    square = np.array([(0, 0), (4, 0), (4, 2), (0, 2)], float)
    holes = [circle((1, 1), 0.5, 40), circle((3, 1), 0.3, 24, 0.1)]
    d = PlanarDomain.from_loops([square] + holes)
    plain, _ = api.planar_mesh(d, method, size=0.15)
    mesh, report = api.planar_mesh(d, method, size=0.15, min_angle=bound)
    check_planar_mesh(d, mesh, [square], holes)
    assert quality.measure(mesh, "min_angle").min() >= bound - 1e-9
    if quality.measure(plain, "min_angle").min() < bound:  # the method alone missed it: refinement said so
        assert any("below the" in line for line in report["input"])
    # with keep_boundary the finishing refinement splits no boundary piece either
    kept, _ = api.planar_mesh(d, method, size=0.15, min_angle=bound, keep_boundary=True)
    assert len(kept.cells_of("line")) == len(d.segments)


@pytest.mark.parametrize("method", api.PLANAR_METHODS)
def test_crossing_segments_t_junctions_and_coincident_points(method):
    """Two crossing internal segments, a third ending on their crossing, a segment through a vertex and a
    point given twice: every method meshes the arrangement (crossings split at nodes, said in the report)."""
    sq = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    pts = np.vstack([sq, [(0.2, 0.2), (0.8, 0.8), (0.2, 0.8), (0.8, 0.2), (0.5, 0.1), (0.5, 0.5), (0.2, 0.2),
                          (0.1, 0.5), (0.35, 0.5)]])
    segs = np.array([(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (6, 7), (8, 9), (10, 1), (11, 12)])
    d = PlanarDomain(pts, segs)
    mesh, report = api.planar_mesh(d, method, size=0.1)
    check_planar_mesh(d, mesh, [sq])
    assert any("crossing" in line for line in report["input"]), report["input"]
    P = mesh.points[:, :2]
    assert np.any(np.all(P == (0.5, 0.5), axis=1))  # the crossing is a node
