"""The Delaunay tetrahedral mesher (meshcore.tet.mesher): exact positive volumes, conformity, a boundary that is the
input surface refined (every input facet, a triangle or a planar group of them, covered exactly by boundary
triangles lying in it), the input's volume,
the radius-edge bound, the constrained Delaunay property before improvement, classification, and the error
paths."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from meshcore import CellBlock, Mesh, MeshError
from meshcore.predicates import insphere
from meshcore.progress import Cancelled, Progress
from meshcore.tet.mesher import delaunay_mesh
from meshcore.tet.refine import REGULAR_RADIUS, tet_measures
from meshcore.tet.slivers import qualities
from test_stuffing import check_volume_mesh, cube, enclosed_volume, icosphere, torus, volumes

# -- input surfaces, outward triangles ----------------------------------------------------------


def octahedron(r=1.0):
    P = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0], [0, 0, r], [0, 0, -r]], float)
    F = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    return Mesh(P, [CellBlock("triangle", np.array(F))])


def voxels(cells, scale=(1.0, 1.0, 1.0)):
    """The outward boundary of a union of unit cubes (i, j, k), each square face cut into two triangles."""
    cells = {tuple(c) for c in cells}
    ids, P, F = {}, [], []

    def node(x):
        if x not in ids:
            ids[x] = len(P)
            P.append(np.array(x, float) * scale)
        return ids[x]

    for c in cells:
        for axis in range(3):
            for side in (0, 1):
                nb = list(c)
                nb[axis] += 1 if side else -1
                if tuple(nb) in cells:
                    continue
                b, d = (axis + 1) % 3, (axis + 2) % 3
                q = []
                for db, dd in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    x = list(c)
                    x[axis] += side
                    x[b] += db
                    x[d] += dd
                    q.append(node(tuple(x)))
                if not side:
                    q = q[::-1]
                F += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    return Mesh(np.array(P), [CellBlock("triangle", np.array(F))])


def l_shape():
    return voxels([(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 2, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1)])


def thin_plate():
    return voxels([(i, j, 0) for i in range(3) for j in range(3)], scale=(1.0, 1.0, 0.5))


def nested(inner_outward=False):
    """A cube [0, 3]^3 with the cube [1, 2]^3 hollowed out (the inner shell faces into the cavity unless asked)."""
    outer = cube(0.0, 3.0, n=2)
    inner = cube(1.0, 2.0, n=1)
    T = inner.cells[0].data
    if not inner_outward:
        T = T[:, ::-1]
    n = len(outer.points)
    return Mesh(np.vstack([outer.points, inner.points]),
                [CellBlock("triangle", np.vstack([outer.cells[0].data, T + n]))])


def schoenhardt(twist=30.0):
    """Schönhardt's twisted prism, each side quadrilateral folded along its reflex diagonal: no tetrahedralisation
    of its six vertices exists."""
    ang = np.radians([90, 210, 330])
    a = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)])
    tw = ang + np.radians(twist)
    b = np.column_stack([np.cos(tw), np.sin(tw), np.ones(3) * 1.5])
    P = np.vstack([a, b])
    centre = P.mean(axis=0)
    F = [[0, 2, 1], [3, 4, 5]]
    for i in range(3):
        j = (i + 1) % 3
        ai, aj, bi, bj = i, j, 3 + i, 3 + j
        # the diagonal ai-bj is convex when bi lies on the centre's side of the plane (ai, aj, bj)
        n = np.cross(P[aj] - P[ai], P[bj] - P[ai])
        convex = np.dot(P[bi] - P[ai], n) * np.dot(centre - P[ai], n) > 0
        F += [[ai, aj, bi], [aj, bj, bi]] if convex else [[ai, aj, bj], [ai, bj, bi]]
    return Mesh(P, [CellBlock("triangle", np.array(F))])


def rotated(mesh, angles):
    a, b, c = angles
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Mesh(mesh.points @ (Rz @ Ry @ Rx).T + 0.1, [CellBlock("triangle", mesh.cells[0].data)])


# -- properties of a correct mesh -------------------------------------------------------------------


@njit(cache=False)
def _inside_circumspheres(P, T):
    """How many (tetrahedron, node) pairs have the node strictly inside the circumsphere (exact insphere)."""
    bad = 0
    for t in range(T.shape[0]):
        a, b, c, d = T[t, 0], T[t, 1], T[t, 2], T[t, 3]
        for p in range(P.shape[0]):
            # insphere is positive inside for orient3d > 0: swap a and b of the VTK-positive tetrahedron
            if insphere(P[b, 0], P[b, 1], P[b, 2], P[a, 0], P[a, 1], P[a, 2], P[c, 0], P[c, 1], P[c, 2],
                        P[d, 0], P[d, 1], P[d, 2], P[p, 0], P[p, 1], P[p, 2]) > 0.0:
                bad += 1
    return bad


@njit(cache=False)
def _apex_inside(P, T, t, apex):
    out = np.zeros(t.shape[0], dtype=np.bool_)
    for k in range(t.shape[0]):
        a, b, c, d = T[t[k], 0], T[t[k], 1], T[t[k], 2], T[t[k], 3]
        p = apex[k]
        out[k] = insphere(P[b, 0], P[b, 1], P[b, 2], P[a, 0], P[a, 1], P[a, 2], P[c, 0], P[c, 1], P[c, 2],
                          P[d, 0], P[d, 1], P[d, 2], P[p, 0], P[p, 1], P[p, 2]) > 0.0
    return out


def not_locally_delaunay(mesh, tol=1e-9):
    """How many faces shared by two tetrahedra of one region are not locally Delaunay: the apex of one strictly
    inside the other's circumsphere (exact insphere).  Zero for a constrained Delaunay tetrahedralisation of
    the recovered boundary (the constrained Delaunay lemma: locally Delaunay across every face that is no
    constraint makes it constrained Delaunay).  Excused: a face (q, x, y) whose tetrahedra stand on two boundary
    triangles (x, y, a1), (x, y, a2) of one facet with x, y, a1, a2 cocircular to ``tol`` of their size (a
    merged quadrilateral's two diagonals are both Delaunay in its plane, and which one the boundary took is
    not the tetrahedra's to decide)."""
    T = mesh.cells_of("tetra").astype(np.int64)
    reg = mesh.cells[0].entity
    F = np.concatenate([T[:, [1, 2, 3]], T[:, [0, 2, 3]], T[:, [0, 1, 3]], T[:, [0, 1, 2]]])
    owner = np.tile(np.arange(len(T)), 4)
    apex = T.T.ravel()
    _, inv = np.unique(np.sort(F, axis=1), axis=0, return_inverse=True)
    order = np.argsort(inv.ravel(), kind="stable")
    sinv = inv.ravel()[order]
    k = np.flatnonzero(sinv[:-1] == sinv[1:])  # a face of two tetrahedra: two neighbours in this order
    f1, f2 = order[k], order[k + 1]
    same = reg[owner[f1]] == reg[owner[f2]]
    f1, f2 = f1[same], f2[same]
    P = np.ascontiguousarray(mesh.points, dtype=np.float64)
    bad = _apex_inside(P, T, owner[f1], apex[f2]) | _apex_inside(P, T, owner[f2], apex[f1])
    boundary = {tuple(t) for t in np.sort(mesh.cells_of("triangle"), axis=1).tolist()}
    scale = np.ptp(P, axis=0).max()
    for j in np.flatnonzero(bad):
        a1, a2, face = apex[f1[j]], apex[f2[j]], F[f1[j]]
        for q in face:
            x, y = [v for v in face if v != q]
            if (tuple(sorted((x, y, a1))) in boundary and tuple(sorted((x, y, a2))) in boundary
                    and _cocircular(P[[x, y, a1, a2]], tol * scale)):
                bad[j] = False
                break
    return int(np.count_nonzero(bad))


def _cocircular(X, tol):
    """Four points in one plane on one circle, to tol."""
    n = np.cross(X[1] - X[0], X[2] - X[0])
    n /= np.linalg.norm(n)
    if abs((X[3] - X[0]) @ n) > tol:
        return False
    a, b = X[1] - X[0], X[2] - X[0]
    w = np.cross(a, b)
    c = X[0] + (np.cross(w, a) * (b @ b) + np.cross(b, w) * (a @ a)) / (2 * (w @ w))
    return abs(np.linalg.norm(X[3] - c) - np.linalg.norm(X[0] - c)) <= tol


def planar_groups(surface, tol=1e-9):
    """Each input triangle's planar group: triangles joined across shared edges where they lie in one plane (up
    to tol times the surface's size), the facets the mesher may merge."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    S, F = surface.points, surface.cells[0].data
    scale = np.ptp(S, axis=0).max()
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(F)), 3)
    _, inv = np.unique(e, axis=0, return_inverse=True)
    order = np.argsort(inv.ravel(), kind="stable")
    f, g = owner[order].reshape(-1, 2).T
    nrm = np.cross(S[F[:, 1]] - S[F[:, 0]], S[F[:, 2]] - S[F[:, 0]])
    unit = nrm / np.linalg.norm(nrm, axis=1)[:, None]
    apex = S[F[g]]  # g's three corners all lie in f's plane
    flat = (np.abs(np.einsum("ij,ikj->ik", unit[f], apex - S[F[f, 0]][:, None])) < tol * scale).all(axis=1)
    graph = coo_matrix((np.ones(flat.sum()), (f[flat], g[flat])), shape=(len(F), len(F)))
    return connected_components(graph, directed=False)[1]


def covers_input(mesh, surface, tol=1e-9, facing=None, merged=True):
    """Every boundary triangle lies in one input facet, facing the same way (or the opposite where ``facing`` is
    -1: a cavity shell given facing the material), and the boundary triangles in each facet sum to its area.  A
    facet is one input triangle, or with ``merged`` a planar group of them (``planar_groups``: the mesher may
    split a planar quadrilateral along its other diagonal): then the triangle's vertices and centroid each lie
    in a triangle of the group."""
    P, tris = mesh.points, mesh.cells_of("triangle")
    S, F = surface.points, surface.cells[0].data
    scale = np.ptp(S, axis=0).max()
    A, B, C = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    nrm = np.cross(B - A, C - A)
    area_in = 0.5 * np.linalg.norm(nrm, axis=1)
    unit = nrm / (2 * area_in)[:, None]
    group = planar_groups(surface, tol) if merged else np.arange(len(F))
    owner = np.full(len(tris), -1)

    def inside(f, X):  # barycentric coordinates of the points X (k, 3) in input triangle f
        M = np.column_stack([B[f] - A[f], C[f] - A[f]])
        lam, *_ = np.linalg.lstsq(M, (X - A[f]).T, rcond=None)
        return (lam >= -tol).all(axis=0) & (lam.sum(axis=0) <= 1 + tol)

    for k, t in enumerate(tris):
        X = P[t]
        X4 = np.vstack([X, X.mean(axis=0)])
        d = np.abs(np.einsum("fj,vfj->vf", unit, X[:, None, :] - A[None]))  # (3, faces) distances to planes
        ok = (d < tol * scale).all(axis=0)
        for f in np.flatnonzero(ok):
            if inside(f, X).all():
                owner[k] = group[f]
                break
            if merged:
                held = np.zeros(4, bool)
                for h in np.flatnonzero(ok & (group == group[f])):
                    held |= inside(h, X4)
                if held.all():
                    owner[k] = group[f]
                    break
    assert (owner >= 0).all(), f"{np.count_nonzero(owner < 0)} boundary triangles lie in no input facet"
    rep = np.zeros(group.max() + 1, dtype=np.int64)
    rep[group] = np.arange(len(F))
    n_out = np.cross(P[tris[:, 1]] - P[tris[:, 0]], P[tris[:, 2]] - P[tris[:, 0]])
    way = np.ones(len(F)) if facing is None else facing
    assert (np.einsum("ij,ij->i", n_out, unit[rep[owner]]) * way[rep[owner]] > 0).all(), \
        "a boundary triangle faces the wrong way"
    area_out = np.bincount(owner, 0.5 * np.linalg.norm(n_out, axis=1), minlength=len(rep))
    assert area_out == pytest.approx(np.bincount(group, area_in), rel=1e-9, abs=1e-12 * scale ** 2)


def check_mesh(mesh, surface, volume=None, facing=None, merged=False):
    """Everything a correct mesh of ``surface``'s solid satisfies, whatever the shape; ``merged``: the mesher may
    merge coplanar facets (``covers_input``)."""
    P, tets, tris, vol = check_volume_mesh(mesh)
    assert vol == pytest.approx(enclosed_volume(surface) if volume is None else volume, rel=1e-9)
    covers_input(mesh, surface, facing=facing, merged=merged)
    # classification: boundary nodes on model faces, the others in the region
    on = np.zeros(len(P), bool)
    on[tris.ravel()] = True
    assert (mesh.point_entity[on, 0] == 2).all() and (mesh.point_entity[~on, 0] == 3).all()
    assert (mesh.cells[0].entity >= 1).all() and (mesh.cells[1].entity >= 1).all()
    return vol


def check_bound(mesh, B):
    _, R, lmin = tet_measures(mesh.points, mesh.cells_of("tetra"))
    return int(np.count_nonzero(R / lmin > B * (1 + 1e-9)))


# -- the tests ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["cube", "octahedron", "icosphere", "torus", "l_shape", "thin_plate"])
def test_shapes(name):
    s = {"cube": lambda: cube(n=2), "octahedron": octahedron, "icosphere": lambda: icosphere(2),
         "torus": lambda: torus(nu=16, nv=8), "l_shape": l_shape, "thin_plate": thin_plate}[name]()
    mesh, rep = delaunay_mesh(s, improve=False)
    check_mesh(mesh, s, merged=True)
    # the radius-edge bound holds everywhere (no input angle is small here); the mesh is constrained Delaunay,
    # which in a convex solid is Delaunay
    assert rep.above_bound == 0 and check_bound(mesh, 1.4) == 0
    assert not_locally_delaunay(mesh) == 0
    if name in ("cube", "octahedron", "icosphere", "thin_plate"):
        assert _inside_circumspheres(mesh.points, mesh.cells_of("tetra")) == 0
    better, rep2 = delaunay_mesh(s)
    check_mesh(better, s, merged=True)
    assert rep2.min_dihedral >= rep.min_dihedral
    assert qualities(better.points, better.cells_of("tetra")).min() == pytest.approx(rep2.min_dihedral)


def test_gabriel_boundary():
    """Splitting every boundary piece a surface vertex encroaches (Shewchuk's eager rule) keeps all the properties."""
    for s in (cube(n=2), torus(nu=24, nv=12)):
        for merge in (True, False):
            mesh, rep = delaunay_mesh(s, gabriel=True, improve=False, merge_coplanar=merge)
            check_mesh(mesh, s, merged=merge)
            assert rep.above_bound == 0 and check_bound(mesh, 1.4) == 0
            plain, rep0 = delaunay_mesh(s, improve=False, merge_coplanar=merge)
            assert rep.surface_steiner >= rep0.surface_steiner


def test_improvement_lifts_the_smallest_angle():
    s = icosphere(2)
    raw, r0 = delaunay_mesh(s, improve=False)
    mesh, rep = delaunay_mesh(s)
    check_mesh(mesh, s, merged=True)
    # the flips leave the Delaunay tetrahedralisation: the local Delaunay check sees it
    assert not_locally_delaunay(raw) == 0 and not_locally_delaunay(mesh) > 0
    assert r0.min_dihedral < 5.0 and rep.min_dihedral > 15.0
    q0 = qualities(raw.points, raw.cells_of("tetra"))
    q1 = qualities(mesh.points, mesh.cells_of("tetra"))
    assert np.count_nonzero(q1 < 10) < np.count_nonzero(q0 < 10)
    # the boundary is the same surface: improvement moves no boundary node and flips no boundary face
    b0 = {tuple(sorted(map(tuple, raw.points[t].round(12).tolist()))) for t in raw.cells_of("triangle")}
    b1 = {tuple(sorted(map(tuple, mesh.points[t].round(12).tolist()))) for t in mesh.cells_of("triangle")}
    assert b0 == b1


def test_cavity_and_regions():
    for outward in (False, True):
        s = nested(outward)
        mesh, rep = delaunay_mesh(s)
        facing = np.ones(len(s.cells[0]))
        facing[len(cube(0.0, 3.0, n=2).cells[0]):] = -1 if outward else 1
        vol = check_mesh(mesh, s, volume=27.0 - 1.0, facing=facing, merged=True)
        assert vol == pytest.approx(26.0, rel=1e-12)
        assert (mesh.cells[0].entity == 1).all()  # the material between the shells is region 1 (shell 0 + 1)
        # boundary triangles of the outer shell carry 1, of the inner 2; the inner ones face into the cavity
        tris, ent = mesh.cells[1].data, mesh.cells[1].entity
        c = mesh.points[tris].mean(axis=1)
        inner = (np.abs(c - 1.5) <= 0.5 + 1e-12).all(axis=1)
        assert (ent[inner] == 2).all() and (ent[~inner] == 1).all()
        n = np.cross(mesh.points[tris[:, 1]] - mesh.points[tris[:, 0]], mesh.points[tris[:, 2]] - mesh.points[tris[:, 0]])
        assert (np.einsum("ij,ij->i", n[inner], c[inner] - 1.5) < 0).all()


def test_two_solids_one_inside_the_others_cavity():
    outer = nested()
    core = cube(1.25, 1.75, n=1)
    n = len(outer.points)
    s = Mesh(np.vstack([outer.points, core.points]),
             [CellBlock("triangle", np.vstack([outer.cells[0].data, core.cells[0].data + n]))])
    mesh, rep = delaunay_mesh(s)
    check_mesh(mesh, s, volume=26.0 + 0.125, merged=True)
    ent = mesh.cells[0].entity
    assert set(np.unique(ent)) == {1, 3}  # shells 0 and 2 bound material, shell 1 a cavity
    assert volumes(mesh.points, mesh.cells[0].data[ent == 3]).sum() == pytest.approx(0.125, rel=1e-12)


def test_schoenhardt_needs_steiner_points():
    s = schoenhardt()
    hull_volume = 1.5 * 3 * np.sqrt(3) / 4  # more than the polyhedron: it is not convex
    assert enclosed_volume(s) < hull_volume - 0.05
    mesh, rep = delaunay_mesh(s)
    check_mesh(mesh, s, merged=True)
    assert rep.surface_steiner > 0
    kept, rep = delaunay_mesh(s, keep_surface=True)  # a point inside instead (tests/test_tet_keep_surface.py)
    check_mesh(kept, s)
    assert rep.surface_steiner == 0 and rep.recovery_steiner >= 1


def test_keep_surface_when_the_surface_is_delaunay():
    s = icosphere(2)
    mesh, rep = delaunay_mesh(s, keep_surface=True)
    check_mesh(mesh, s, merged=True)
    assert rep.surface_steiner == 0 and len(mesh.cells[1]) == len(s.cells[0])


def test_size_field():
    s = cube(n=1)
    for size in (0.3, lambda X: 0.2 + 0.2 * np.abs(X[:, 0])):
        mesh, rep = delaunay_mesh(s, size=size, improve=False)
        check_mesh(mesh, s, merged=True)
        T = mesh.cells_of("tetra")
        _, R, _ = tet_measures(mesh.points, T)
        G = mesh.points[T].mean(axis=1)  # the size is read at the centroid
        h = size(G) if callable(size) else size
        assert (R <= h * REGULAR_RADIUS * (1 + 1e-9)).all()
        assert check_bound(mesh, 1.4) == 0


def test_input_classification_is_kept():
    s = cube(n=1)
    T = s.cells[0].data
    P = s.points
    top = np.isclose(P[T].mean(axis=1)[:, 2], 1.0)
    s = Mesh(P, [CellBlock("triangle", T, np.where(top, 7, 3))])
    mesh, _ = delaunay_mesh(s, size=0.4)
    tri, ent = mesh.cells[1].data, mesh.cells[1].entity
    on_top = np.isclose(mesh.points[tri].mean(axis=1)[:, 2], 1.0)
    assert (ent[on_top] == 7).all() and (ent[~on_top] == 3).all()
    assert set(np.unique(mesh.point_entity[:, 0])) == {2, 3}


def test_errors():
    with pytest.raises(MeshError, match="at least 1"):
        delaunay_mesh(cube(n=1), radius_edge=0.9)
    open_box = Mesh(cube(n=1).points, [CellBlock("triangle", cube(n=1).cells[0].data[:-1])])
    with pytest.raises(MeshError, match="not closed"):
        delaunay_mesh(open_box)
    p = Progress()
    p.cancel()
    with pytest.raises(Cancelled):
        delaunay_mesh(cube(n=1), progress=p)


@settings(max_examples=6, deadline=None)
@given(st.tuples(*[st.floats(0.0, 2 * np.pi)] * 3), st.sampled_from(["cube", "l_shape", "schoenhardt"]))
def test_rotated_inputs(angles, name):
    """Off the axes the coplanar input triangles and the Steiner points on them are coplanar only up to rounding."""
    base = {"cube": lambda: cube(n=1), "l_shape": l_shape, "schoenhardt": schoenhardt}[name]()
    s = rotated(base, angles)
    mesh, rep = delaunay_mesh(s, size=0.6)
    check_mesh(mesh, s, merged=True)


@pytest.mark.parametrize("name", ["l_shape", "torus"])
def test_incremental_marks_equal_a_full_marking(name):
    """Recovery marks only the tetrahedra insertion made and looks subsegments up again only at changed points:
    after recovery and refinement, marking every tetrahedron afresh and looking every subsegment up must give
    the same face marks, flat tetrahedra, facet faces and subsegment presence."""
    from meshcore.tet.recover import Conforming
    from meshcore.tet.refine import refine

    s = l_shape() if name == "l_shape" else torus(nu=16, nv=8)
    conf = Conforming(s)
    conf.recover()
    conf.classify()
    refine(conf, 1.4, 0.5 if name == "l_shape" else None)
    faces, count = conf.mark()
    _, _ = conf.missing()
    tz = conf.tz
    nt = tz.ctr[0]
    cons, flat, present = tz.cons[: 4 * nt].copy(), conf.flat[:nt].copy(), conf.present.copy()
    tz.fresh[:] = True
    conf.dirty[:] = True
    faces2, count2 = conf.mark()
    conf.missing()
    alive = np.repeat(tz.tet[0: 4 * nt: 4] >= 0, 4)
    assert np.array_equal(cons[alive], tz.cons[: 4 * nt][alive])
    assert np.array_equal(flat[alive[::4]], conf.flat[:nt][alive[::4]])
    assert np.array_equal(count, count2)
    assert np.array_equal(np.unique(faces, axis=0), np.unique(faces2, axis=0))
    assert np.array_equal(present, conf.present)
    assert present.all()  # recovered: every subsegment is a mesh edge


@pytest.mark.parametrize("name", ["l_shape", "nested", "torus"])
def test_incremental_regions_equal_a_full_flood(name):
    """After the first classification only the tetrahedra free insertion made are flooded: after recovery and
    refinement (surface splits in every round) a full flood must give every live tetrahedron the same region."""
    from meshcore.tet.recover import Conforming
    from meshcore.tet.refine import refine

    s = {"l_shape": l_shape, "nested": nested, "torus": lambda: torus(nu=16, nv=8)}[name]()
    conf = Conforming(s)
    conf.recover()
    conf.classify()
    st = refine(conf, 1.4, None if name == "torus" else 0.5)
    assert st.subfacet_splits > 0  # the incremental path ran on new surface points
    tz = conf.tz
    nt = tz.ctr[0]
    alive = tz.tet[0: 4 * nt: 4] >= 0
    region = tz.region[:nt].copy()
    assert (region[alive] != -9).all()
    conf._classified = False
    conf.classify()
    assert np.array_equal(region[alive], tz.region[:nt][alive])


@pytest.mark.parametrize("name", ["cube", "torus", "l_shape"])
def test_coplanar_facets_are_merged(name):
    """A planar quadrilateral of two input triangles is one facet: where the Delaunay tetrahedralisation splits it
    along the other diagonal, so does the boundary, and recovery needs fewer Steiner points (none here on the
    cube and the L-shape).  Without merging every input triangle is covered by boundary triangles of its own."""
    s = {"cube": lambda: cube(n=3), "torus": lambda: torus(nu=24, nv=12), "l_shape": l_shape}[name]()
    mesh, rep = delaunay_mesh(s, improve=False)
    check_mesh(mesh, s, merged=True)
    plain, rep0 = delaunay_mesh(s, improve=False, merge_coplanar=False)
    check_mesh(plain, s)
    assert rep.resplit > 0 and rep0.resplit == 0
    assert rep.surface_steiner < rep0.surface_steiner
    if name != "torus":
        assert rep.surface_steiner == 0
    with pytest.raises(AssertionError, match="lie in no input facet"):
        covers_input(mesh, s, merged=False)  # some boundary triangle spans two input triangles
    assert not_locally_delaunay(mesh) == 0


def test_coplanar_merging_keeps_model_faces_apart():
    """Triangles of different input entities are never one facet: with every triangle its own model face no
    quadrilateral is re-split and each boundary triangle keeps its triangle's entity."""
    s = cube(n=3)
    T = s.cells[0].data
    own = Mesh(s.points, [CellBlock("triangle", T, np.arange(1, len(T) + 1))])
    mesh, rep = delaunay_mesh(own, improve=False)
    assert rep.resplit == 0
    check_mesh(mesh, own)
    _, rep_merged = delaunay_mesh(s, improve=False)
    assert rep_merged.resplit > 0


@st.composite
def staircases(draw):
    """Unions of unit cubes over a 3 x 3 grid, column heights 1-3 non-increasing along both axes (so cubes meet
    along faces, never along an edge alone), rotated: squares planar only up to rounding."""
    h = np.zeros((3, 3), dtype=int)
    for i in range(3):
        for j in range(3):
            top = min(h[i - 1, j] if i else 3, h[i, j - 1] if j else 3)
            h[i, j] = draw(st.integers(0 if i or j else 1, top))
    cells = [(i, j, k) for i in range(3) for j in range(3) for k in range(h[i, j])]
    angles = draw(st.tuples(*[st.floats(0.0, 2 * np.pi)] * 3))
    return rotated(voxels(cells), angles), len(cells)


@settings(max_examples=10, deadline=None)
@given(staircases())
def test_random_staircases_merge_coplanar_facets(case):
    """Random rotated staircase solids: the boundary covers each planar group of input triangles exactly, the
    volume is the cubes', no tetrahedron is flat; before improvement the mesh is constrained Delaunay, and
    merging never adds surface points."""
    s, n = case
    mesh, rep = delaunay_mesh(s)
    check_mesh(mesh, s, volume=float(n), merged=True)
    raw, rep_raw = delaunay_mesh(s, improve=False)
    covers_input(raw, s, merged=True)
    assert not_locally_delaunay(raw) == 0
    _, rep0 = delaunay_mesh(s, improve=False, merge_coplanar=False)
    assert rep_raw.surface_steiner <= rep0.surface_steiner


def test_flat_cross_sections_are_taken_out():
    """A rotated 1 x 1 x 2 box: its Delaunay tetrahedralisation has a flat tetrahedron on the middle square (four
    cocircular surface points, coplanar up to rounding, inside the solid) and no interior point for smoothing to
    move; step 4 takes it out (``tet.constrained.take_flat``)."""
    from meshcore.tet.aft import _mean_ratio

    a = 0.12372881355932204
    s = rotated(voxels([(0, 0, 0), (1, 0, 0)]), (a, 2 * a, 0.5))
    raw, _ = delaunay_mesh(s, improve=False)
    assert _mean_ratio(raw.points, raw.cells_of("tetra")).min() < 1e-6
    mesh, rep = delaunay_mesh(s)
    check_mesh(mesh, s, volume=2.0, merged=True)
    assert rep.min_dihedral > 10.0


def test_planar_facets_are_convex_coplanar_groups_of_one_entity():
    """``tet.recover.planar_facets``: a grid cube's faces are six facets; on the L-shaped solid every facet is
    coplanar and convex (its triangles' areas sum to its corners' convex hull's), and every triangle left alone
    belongs to a planar group that is not convex (a triangle of an L's points could lie outside it); triangles
    of different entities never share a facet; without merging each triangle is one."""
    from scipy.spatial import ConvexHull

    from meshcore.tet.recover import Conforming

    conf = Conforming(cube(n=3))
    assert conf.nf == 6 and (np.bincount(conf.fid) == 18).all()
    s = l_shape()
    L = Conforming(s)
    P, T = L.P0, L.T
    groups = planar_groups(Mesh(P, [CellBlock("triangle", T)]))

    def hull_and_area(tris):
        X = P[np.unique(T[tris])]
        u, v = X[1] - X[0], None
        n = np.cross(P[T[tris[0], 1]] - P[T[tris[0], 0]], P[T[tris[0], 2]] - P[T[tris[0], 0]])
        u = u / np.linalg.norm(u)
        v = np.cross(n / np.linalg.norm(n), u)
        hull = ConvexHull(np.column_stack([(X - X[0]) @ u, (X - X[0]) @ v])).volume
        cross = np.cross(P[T[tris, 1]] - P[T[tris, 0]], P[T[tris, 2]] - P[T[tris, 0]])
        area = 0.5 * np.linalg.norm(cross, axis=1).sum()
        return hull, area

    merged = 0
    for f in range(L.nf):
        tris = np.flatnonzero(L.fid == f)
        assert len(np.unique(groups[tris])) == 1
        if len(tris) > 1:
            merged += 1
            hull, area = hull_and_area(tris)
            assert hull == pytest.approx(area, rel=1e-9)
        elif (groups == groups[tris[0]]).sum() > 1:
            hull, area = hull_and_area(np.flatnonzero(groups == groups[tris[0]]))
            assert hull > area * (1 + 1e-6)  # its planar group is not convex
    assert merged > 0
    T0 = cube(n=3).cells[0].data
    own = Conforming(Mesh(cube(n=3).points, [CellBlock("triangle", T0, np.arange(1, len(T0) + 1))]))
    assert own.nf == len(T0)
    assert Conforming(cube(n=3), merge_coplanar=False).nf == len(T0)


def ngon_cylinder(k=16, layers=2, radius=0.5, height=1.0):
    """A cylinder as Blender makes one: k-gon caps triangulated as fans from one rim vertex (skinny triangles,
    cocircular points), rectangles around cut along a diagonal."""
    th = 2 * np.pi * np.arange(k) / k
    P = np.vstack([np.column_stack([radius * np.cos(th), radius * np.sin(th), np.full(k, height * i / layers)])
                   for i in range(layers + 1)])
    T = []
    for i in range(layers):
        for j in range(k):
            a, b = i * k + j, i * k + (j + 1) % k
            T += [[a, b, b + k], [a, b + k, a + k]]
    for j in range(1, k - 1):
        T += [[0, j + 1, j], [layers * k, layers * k + j, layers * k + j + 1]]
    return Mesh(P, [CellBlock("triangle", np.array(T))])


def test_a_cylinder_of_skinny_facets_needs_few_steiner_points():
    """The caps and the side's rectangles are facets: recovery and refinement split them as wholes (their own
    circumcentres), not their skinny triangles' diagonals, which cascaded to about 2,000 surface points and
    12,000 tetrahedra without merging (TetGen: 270 tetrahedra)."""
    s = ngon_cylinder()
    assert enclosed_volume(s) > 0
    mesh, rep = delaunay_mesh(s)
    check_mesh(mesh, s, merged=True)
    assert rep.surface_steiner < 150 and rep.tetrahedra < 1000 and rep.min_dihedral > 10.0
    # before improvement: Delaunay, the solid being convex (its cospherical caps leave a flat tetrahedron there,
    # which step 4 takes out)
    raw, rep_raw = delaunay_mesh(s, improve=False)
    covers_input(raw, s, merged=True)
    assert volumes(raw.points, raw.cells_of("tetra")).sum() == pytest.approx(enclosed_volume(s), rel=1e-9)
    assert _inside_circumspheres(raw.points, raw.cells_of("tetra")) == 0


def test_float32_quads_are_merged_to_their_precision():
    """Blender stores coordinates as float32: a torus's quads are planar only to about 1e-7 of their size there.
    They are still facets (``recover.RESPLIT_PLANAR``, 1e-5), so recovery needs fewer Steiner points than
    without merging, and the mesh is the input's to that precision (volume, boundary in the facets)."""
    t = torus(nu=32, nv=16)
    s = Mesh(t.points.astype(np.float32).astype(np.float64), [CellBlock("triangle", t.cells[0].data)])
    mesh, rep = delaunay_mesh(s)
    P, tets, tris, vol = check_volume_mesh(mesh)
    assert vol == pytest.approx(enclosed_volume(s), rel=1e-6)
    covers_input(mesh, s, tol=1e-5, merged=True)
    assert rep.resplit > 0 and rep.min_dihedral > 10.0
    _, rep0 = delaunay_mesh(s, merge_coplanar=False)
    assert rep.surface_steiner < rep0.surface_steiner / 2
