"""3D Delaunay (meshcore.tet.delaunay): positive volumes, exact empty spheres, the hull's volume, scipy's tets."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba import njit

import meshcore
from meshcore import MeshError
from meshcore.predicates import insphere, orient3d
from meshcore.tet.delaunay import delaunay, delaunay_full


@njit(cache=False)
def _violations(P, T):
    """(tetrahedra of non-positive volume, (tet, point) pairs with the point strictly inside the sphere)."""
    flat = 0
    inside = 0
    for t in range(T.shape[0]):
        a, b, c, d = T[t, 0], T[t, 1], T[t, 2], T[t, 3]
        o = orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                     P[d, 0], P[d, 1], P[d, 2])
        if o >= 0.0:  # orient3d < 0 is positive volume in VTK's order
            flat += 1
            continue
        for p in range(P.shape[0]):
            s = insphere(P[b, 0], P[b, 1], P[b, 2], P[a, 0], P[a, 1], P[a, 2], P[c, 0], P[c, 1], P[c, 2],
                         P[d, 0], P[d, 1], P[d, 2], P[p, 0], P[p, 1], P[p, 2])
            if s > 0.0:
                inside += 1
    return flat, inside


def faces_of(T):
    F = np.sort(np.vstack([T[:, [1, 2, 3]], T[:, [0, 2, 3]], T[:, [0, 1, 3]], T[:, [0, 1, 2]]]), axis=1)
    _, counts = np.unique(F, axis=0, return_counts=True)
    return counts


def volume(P, T):
    a, b, c, d = (P[T[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0


def check(P, T, hull_volume=None):
    flat, inside = _violations(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(T))
    assert flat == 0, f"{flat} tetrahedra are flat or inverted"
    assert inside == 0, f"{inside} points lie strictly inside circumspheres"
    counts = faces_of(T)
    assert counts.max() <= 2, "a face is shared by more than two tetrahedra"
    if hull_volume is not None:
        assert volume(P, T).sum() == pytest.approx(hull_volume, rel=1e-9)


def test_random_points_match_scipy_exactly():
    scipy = pytest.importorskip("scipy.spatial")
    P = np.random.default_rng(1).random((1500, 3))
    T = delaunay(P)
    check(P, T, scipy.ConvexHull(P).volume)
    # in general position the Delaunay tetrahedralisation is unique
    assert {frozenset(t) for t in T.tolist()} == {frozenset(t) for t in scipy.Delaunay(P).simplices.tolist()}
    # each hull triangle is one face used once
    assert np.count_nonzero(faces_of(T) == 1) == len(scipy.ConvexHull(P).simplices)


def test_integer_grid_with_everything_cospherical():
    g = np.arange(5.0)
    P = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T.copy()
    T = delaunay(P)
    check(P, T, 64.0)
    assert len(np.unique(T)) == len(P)


def test_points_on_a_sphere_and_its_centre():
    rng = np.random.default_rng(2)
    v = rng.normal(size=(300, 3))
    P = np.vstack([v / np.linalg.norm(v, axis=1)[:, None], [[0.0, 0.0, 0.0]]])
    T = delaunay(P)
    check(P, T)
    assert len(np.unique(T)) == len(P)


def test_work_arrays_grow_mid_insertion():
    """The centre of 2,000 points on a sphere inserted last: its cavity is every tetrahedron, past the insertion
    step's first cavity, border, hash and new-tetrahedron arrays (256 to 1,024 long), so the step stops with
    _GROW, the arrays are doubled and the same point goes in again; the result is the Delaunay one."""
    from meshcore.tet.delaunay import FACE, _tetrahedralise

    rng = np.random.default_rng(5)
    v = rng.normal(size=(2000, 3))
    P = np.vstack([v / np.linalg.norm(v, axis=1)[:, None], [[0.0, 0.0, 0.0]]])
    order = np.arange(len(P), dtype=np.int64)  # the centre last
    Pk = np.vstack([P, np.zeros((1, 3))])
    tet, adj, nt, status = _tetrahedralise(Pk, order, np.full(len(P) + 1, -1, dtype=np.int64), FACE, 0)
    assert status == 0
    T = tet[: 4 * nt].reshape(-1, 4)
    T = T[(T[:, 0] >= 0) & (T < len(P)).all(axis=1)].astype(np.int64)
    check(P, T)
    assert (T == len(P) - 1).any(axis=1).sum() > 1024  # the centre's star: as many as the hull's triangles


def test_far_from_the_origin_with_fine_spacing():
    P = 1e6 + 1e-3 * np.random.default_rng(3).random((400, 3))
    T = delaunay(P)
    check(P, T)
    assert len(np.unique(T)) == len(P)


def test_duplicates_are_merged_and_reported():
    rng = np.random.default_rng(4)
    P = rng.random((200, 3))
    P = np.vstack([P, P[:10], P[:3]])
    T, dup = delaunay_full(P)
    check(P, T)
    merged = np.flatnonzero(dup >= 0)
    assert len(merged) == 13
    assert np.array_equal(P[dup[merged]], P[merged]) and np.all(dup[dup[merged]] == -1)
    assert not np.isin(np.flatnonzero(dup >= 0), T).any()


def test_collinear_and_coplanar_runs_on_the_hull():
    # a cube's corners, edge midpoints and face centres: coplanar and collinear points on the hull
    g = np.array([0.0, 0.5, 1.0])
    P = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    P = P[(P == 0.5).sum(axis=1) < 3]  # no centre: 26 points all on the hull
    T = delaunay(P)
    check(P, T, 1.0)
    assert len(np.unique(T)) == len(P)


def test_dispatch_by_dimension():
    rng = np.random.default_rng(5)
    assert meshcore.delaunay(rng.random((50, 3))).shape[1] == 4
    assert meshcore.delaunay(rng.random((50, 2))).shape[1] == 3


@pytest.mark.parametrize("points, message", [
    (np.random.default_rng(6).random((3, 3)), "at least 4"),
    (np.c_[np.random.default_rng(7).random((40, 2)), np.zeros(40)], "one plane"),
    (np.zeros((10, 3)), "distinct"),
    (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 1]], float), "NaN"),
])
def test_bad_input_is_one_sentence(points, message):
    with pytest.raises(MeshError, match=message):
        delaunay(points)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2 ** 32 - 1), st.integers(5, 120), st.sampled_from([2, 3, 6]))
def test_hypothesis_small_integer_point_sets(seed, n, side):
    """Integer points in a small box: duplicates, collinear, coplanar and cospherical sets everywhere."""
    P = np.random.default_rng(seed).integers(0, side, (n, 3)).astype(float)
    distinct = np.unique(P, axis=0)
    if len(distinct) < 4 or np.linalg.matrix_rank(distinct - distinct[0]) < 3:
        with pytest.raises(MeshError):
            delaunay(P)
        return
    T, dup = delaunay_full(P)
    check(P, T)
    scipy = pytest.importorskip("scipy.spatial")
    assert volume(P, T).sum() == pytest.approx(scipy.ConvexHull(distinct).volume, rel=1e-9)
    assert len(np.unique(T)) == len(distinct) and np.count_nonzero(dup < 0) == len(distinct)
