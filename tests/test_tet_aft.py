"""The 3D advancing-front mesher (meshcore.tet.aft): exact positive volumes, conformity, a boundary that IS the input
surface (the input triangles themselves, facing out of the material), the input's volume, classification, regions
of nested shells, pockets closed, the exact contact test of the front kernel, and the error paths."""

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from meshcore import CellBlock, Mesh, MeshError
from meshcore.progress import Cancelled, Progress
from meshcore.tet import front as fr
from meshcore.tet.aft import advancing_front
from meshcore.tet.delaunay import delaunay
from meshcore.tet.improve import coarsen, cone_min, improve_cavities
from meshcore.tet.slivers import qualities
from meshcore.tet.surface import closed_surface
from test_stuffing import cube, enclosed_volume, icosphere, torus, volumes
from test_tet_mesher import check_mesh, l_shape, nested, octahedron, rotated, schoenhardt, thin_plate, voxels


def torus_knot(p=2, q=3, nu=48, nv=6, R=1.0, r=0.4, tube=0.18):
    """A tube around the (p, q) torus knot: nu rings of nv vertices along the curve, outward quads split in two."""
    t = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    c = np.column_stack([(R + r * np.cos(q * t)) * np.cos(p * t), (R + r * np.cos(q * t)) * np.sin(p * t),
                         r * np.sin(q * t)])
    d = np.roll(c, -1, axis=0) - np.roll(c, 1, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    a = np.cross(d, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a, axis=1)[:, None]
    b = np.cross(d, a)
    s = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    P = (c[:, None, :] + tube * (np.cos(s)[None, :, None] * a[:, None, :] + np.sin(s)[None, :, None] * b[:, None, :]))
    P = P.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    v00 = (i * nv + j).ravel()
    v10 = (((i + 1) % nu) * nv + j).ravel()
    v01 = (i * nv + (j + 1) % nv).ravel()
    v11 = (((i + 1) % nu) * nv + (j + 1) % nv).ravel()
    T = np.concatenate([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])])
    m = Mesh(P, [CellBlock("triangle", T)])
    return m if enclosed_volume(m) > 0 else Mesh(P, [CellBlock("triangle", T[:, ::-1])])


def _rotations(X):
    """Each triangle (k, 3, 3) as a tuple of its corners' coordinates, rotated to start at the least corner."""
    out = set()
    for t in X.tolist():
        t = [tuple(p) for p in t]
        k = t.index(min(t))
        out.add(tuple(t[k:] + t[:k]))
    return out


def is_the_input(mesh, surface, facing=None):
    """The boundary triangles are the input triangles themselves (same corners, same coordinates), each facing the
    input's way (or the opposite where ``facing`` is -1: a cavity shell given facing the material)."""
    S, F = surface.points, surface.cells[0].data
    tris = mesh.cells_of("triangle")
    assert len(tris) == len(F)
    way = np.ones(len(F)) if facing is None else np.asarray(facing)
    F = np.where(way[:, None] > 0, F, F[:, ::-1])
    assert _rotations(mesh.points[tris]) == _rotations(S[F])


SHAPES = {"cube": lambda: cube(n=3), "octahedron": octahedron, "icosphere": lambda: icosphere(2),
          "torus": lambda: torus(nu=16, nv=8), "l_shape": l_shape, "thin_plate": thin_plate,
          "schoenhardt": schoenhardt, "torus_knot": torus_knot}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_shapes(name):
    s = SHAPES[name]()
    for improve in (False, True):
        mesh, rep = advancing_front(s, improve=improve)
        check_mesh(mesh, s)
        is_the_input(mesh, s)
        assert rep.boundary_triangles == len(s.cells[0]) and rep.input_vertices == len(np.unique(s.cells[0].data))
        assert rep.tetrahedra == len(mesh.cells_of("tetra")) and rep.min_dihedral > 0.0
        assert rep.nodes == len(mesh.points) == rep.input_vertices + rep.interior_points
    assert any(name in line or "tetrahedra" in line for line in rep.summary())


def test_schoenhardt_is_closed_by_an_inner_node():
    """No tetrahedralisation of its six vertices exists: the front stops, and a node inside closes the pocket."""
    s = schoenhardt()
    mesh, rep = advancing_front(s, improve=False)
    check_mesh(mesh, s)
    assert rep.stuck_faces > 0 and rep.star_pockets >= 1 and rep.interior_points >= 1


def test_cavity_and_regions():
    for outward in (False, True):
        s = nested(outward)
        mesh, rep = advancing_front(s)
        facing = np.ones(len(s.cells[0]))
        facing[len(cube(0.0, 3.0, n=2).cells[0]):] = -1 if outward else 1
        vol = check_mesh(mesh, s, volume=27.0 - 1.0, facing=facing)
        is_the_input(mesh, s, facing)
        assert vol == pytest.approx(26.0, rel=1e-12)
        assert (mesh.cells[0].entity == 1).all()
        tris, ent = mesh.cells[1].data, mesh.cells[1].entity
        c = mesh.points[tris].mean(axis=1)
        inner = (np.abs(c - 1.5) <= 0.5 + 1e-12).all(axis=1)
        assert (ent[inner] == 2).all() and (ent[~inner] == 1).all()


def test_two_solids_one_inside_the_others_cavity_and_nested_spheres():
    outer = nested()
    core = cube(1.25, 1.75, n=1)
    n = len(outer.points)
    s = Mesh(np.vstack([outer.points, core.points]),
             [CellBlock("triangle", np.vstack([outer.cells[0].data, core.cells[0].data + n]))])
    mesh, rep = advancing_front(s)
    check_mesh(mesh, s, volume=26.0 + 0.125)
    ent = mesh.cells[0].entity
    assert set(np.unique(ent)) == {1, 3}
    assert volumes(mesh.points, mesh.cells[0].data[ent == 3]).sum() == pytest.approx(0.125, rel=1e-12)
    # two nested spheres, the inner shell facing outwards: a hollow ball
    a, b = icosphere(2, 1.0), icosphere(1, 0.5)
    s = Mesh(np.vstack([a.points, b.points]), [CellBlock("triangle", np.vstack([a.cells[0].data,
                                                                                 b.cells[0].data + len(a.points)]))])
    mesh, rep = advancing_front(s)
    facing = np.r_[np.ones(len(a.cells[0])), -np.ones(len(b.cells[0]))]
    check_mesh(mesh, s, volume=enclosed_volume(a) - enclosed_volume(b), facing=facing)
    assert np.linalg.norm(mesh.points, axis=1).min() >= 0.5 * np.cos(np.pi / 5) - 1e-9


def test_uniform_size():
    s = cube(n=2)
    coarse, r1 = advancing_front(s, size=0.5)
    fine, r2 = advancing_front(s, size=0.2)
    for m in (coarse, fine):
        check_mesh(m, s)
        is_the_input(m, s)
    assert r2.tetrahedra > 3 * r1.tetrahedra and "uniform" in r2.size
    edges = fine.points[fine.cells_of("tetra")[:, [0, 1, 2, 3, 0, 1]]] - fine.points[fine.cells_of("tetra")[:, [1, 2, 3, 0, 2, 3]]]
    assert np.median(np.linalg.norm(edges, axis=2)) == pytest.approx(0.2, rel=0.35)


def test_input_classification_is_kept():
    s = cube(n=1)
    T, P = s.cells[0].data, s.points
    top = np.isclose(P[T].mean(axis=1)[:, 2], 1.0)
    s = Mesh(P, [CellBlock("triangle", T, np.where(top, 7, 3))])
    mesh, _ = advancing_front(s, size=0.4)
    tri, ent = mesh.cells[1].data, mesh.cells[1].entity
    on_top = np.isclose(mesh.points[tri].mean(axis=1)[:, 2], 1.0)
    assert (ent[on_top] == 7).all() and (ent[~on_top] == 3).all()
    on = np.zeros(len(mesh.points), bool)
    on[tri.ravel()] = True
    assert (mesh.point_entity[on, 0] == 2).all() and (mesh.point_entity[~on, 0] == 3).all()
    assert set(mesh.point_entity[on, 1].tolist()) <= {3, 7} and (mesh.point_entity[~on, 1] == 1).all()


def test_errors_progress_and_cancel():
    open_box = Mesh(cube(n=1).points, [CellBlock("triangle", cube(n=1).cells[0].data[:-1])])
    with pytest.raises(MeshError, match="not closed"):
        advancing_front(open_box)
    with pytest.raises(MeshError, match="positive"):
        advancing_front(cube(n=1), size=-1.0)
    seen = []
    advancing_front(icosphere(1), progress=Progress(lambda p, f: seen.append((p, f))))
    phases = [p for p, _ in seen]
    assert phases[0] == "surface check" and phases[-1] == "done" and "certificate" in phases
    assert [f for _, f in seen] == sorted(f for _, f in seen)
    p = Progress()
    p.cancel()
    with pytest.raises(Cancelled):
        advancing_front(cube(n=1), progress=p)
    progress = Progress()
    progress._callback = lambda ph, f: progress.cancel() if ph == "certificate" else None
    with pytest.raises(Cancelled):
        advancing_front(icosphere(1), progress=progress)


def test_the_contact_test_is_exact():
    """``front.proper``: a tetrahedron and a triangle meet properly exactly when they touch in their shared
    vertices only; coplanar and collinear contacts are decided in the plane."""
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1],     # K
                  [-1, -1, 0], [-1, 0, 0], [0.2, 0.2, 0], [2, 2, 2], [1, 1, 0], [0, -1, 0]], float)
    buf = (np.empty(7, np.int64), np.empty(7, bool), np.empty(7, bool), np.empty(3, np.int64), np.empty(7, np.int64))
    K = np.array([0, 1, 2, 3])

    def ok(g):
        return fr.proper(P, K, np.array(g), *buf, fr.TRIPLES)

    assert ok([4, 5, 9])                      # apart, in K's base plane
    assert ok([0, 5, 9])                      # touching at vertex 0 only, coplanar with the base, beside it
    assert not ok([0, 6, 5])                  # sharing vertex 0 but overlapping the base
    assert ok([1, 2, 8])                      # sharing edge 12, folded away in the base plane
    assert not ok([1, 2, 6])                  # sharing edge 12, overlapping the base
    assert not ok([6, 7, 8])                  # piercing K
    assert ok([5, 0, 9]) and ok([9, 1, 0])    # along the edge's line (collinear points): still exact
    # a new face in the plane of a front face, sharing an edge and overlapping it, is refused
    Q = np.array([[0, 0, 0], [1, 0, 0], [0.3, 1, 0], [0, 0, 1], [0.7, 1, 0]], float)
    assert not fr.proper(Q, np.array([0, 1, 2, 3]), np.array([0, 1, 4]), *buf, fr.TRIPLES)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.integers(8, 40))
@example(236, 40)  # a pocket the front could not close before the cavity clean-up and vertex cones
def test_random_convex_hulls(seed, n):
    """Hypothesis: the hull of random points (its triangles taken from their Delaunay tetrahedralisation)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3)) * rng.uniform(0.2, 3.0, size=3)
    D = delaunay(X)
    F = D[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3)
    key = np.sort(F, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    H = F[cnt[inv.ravel()] == 1]
    used, H = np.unique(H, return_inverse=True)
    s = Mesh(X[used], [CellBlock("triangle", H.reshape(-1, 3))])
    assume(closed_surface(s).ok)
    mesh, _ = advancing_front(s)
    check_mesh(mesh, s)
    is_the_input(mesh, s)


def test_a_pocket_blocked_by_a_front_node_closes_once_the_node_is_placed_anew():
    """Hypothesis found it: five voxels, rotated.  The front put a node exactly on the plane of three others (a
    diagonal plane of a voxel), so its last pocket had two faces folded flat onto each other at an edge; no cone,
    Delaunay or inner node fills that without a flat tetrahedron, and reopening gave the same pocket back each
    time.  Grown by that node's ball, the pocket is closed by a new node in its kernel (the node placed anew)."""
    s = rotated(voxels(sorted({(1, 0, 1), (1, 1, 0), (2, 0, 1), (0, 0, 1), (1, 1, 1)}), scale=(1.0, 1.0, 0.6)),
                (0.0, 1.9609375, 1.0))
    assert closed_surface(s).ok
    for improve in (False, True):
        mesh, rep = advancing_front(s, improve=improve)
        # valid, positive by exact orient3d, conforming, the input's volume, the input triangles as the boundary
        check_mesh(mesh, s, volume=enclosed_volume(s))
        is_the_input(mesh, s)
        assert volumes(mesh.points, mesh.cells_of("tetra")).min() > 0.0
        assert rep.ball_pockets >= 1


@settings(max_examples=8, deadline=None)
@given(st.sets(st.tuples(st.integers(0, 2), st.integers(0, 2), st.integers(0, 1)), min_size=2, max_size=10),
       st.tuples(*[st.floats(0.0, 2 * np.pi)] * 3))
@example({(1, 0, 0), (2, 1, 1), (2, 0, 1), (2, 0, 0)}, (0.0, 5.078125, 0.25))  # a pocket that would not close before
@example({(1, 2, 1), (1, 1, 0), (0, 1, 0), (1, 2, 0), (2, 1, 0), (0, 0, 0), (1, 0, 0)}, (0.0, 1.0, 0.0))  # a pocket of
#        input vertices only, back after every reopening: it closes grown by one input vertex's ball
@example({(1, 2, 1), (0, 2, 1), (2, 1, 1), (1, 2, 0), (2, 1, 0), (1, 0, 0), (2, 0, 1), (2, 2, 1), (2, 0, 0), (2, 2, 0)},
         (1.4141796691175732, 0.7087149642373075, 4.443578156389513))  # a voxel whose face diagonals admit no
#        vertex cone, with an ear on it: cut the ear and the rest closes
def test_random_voxel_solids(cells, angles):
    """Hypothesis: unions of unit cubes (coplanar faces, reflex edges, several solids), rotated off the axes."""
    s = voxels(sorted(cells), scale=(1.0, 1.0, 0.6))
    assume(closed_surface(s).ok)
    s = rotated(s, angles)
    assume(closed_surface(s).ok)
    mesh, _ = advancing_front(s)
    check_mesh(mesh, s)
    is_the_input(mesh, s)


@pytest.mark.parametrize("name", ["cube", "icosphere", "torus", "torus_knot"])
def test_improvement_lifts_the_smallest_angle(name):
    """The raw front leaves slivers (some with all four nodes on the surface); the clean-up (flips, cavity
    re-coning, max-min moves) lifts the smallest dihedral angle above 12 degrees on these shapes."""
    s = SHAPES[name]()
    raw, r0 = advancing_front(s, improve=False)
    mesh, r1 = advancing_front(s)
    check_mesh(mesh, s)
    is_the_input(mesh, s)
    q = qualities(mesh.points, mesh.cells_of("tetra"))
    assert q.min() == pytest.approx(r1.min_dihedral) and r1.min_dihedral > max(12.0, r0.min_dihedral)
    assert r1.recones + r1.max_min_moves > 0
    # with the graded size, inner nodes the quality can spare are removed: fewer tetrahedra than the raw front's
    if name in ("icosphere", "torus"):
        assert r1.removed > 0 and r1.tetrahedra < r0.tetrahedra


def _hull_mesh(X):
    """The Delaunay tetrahedralisation of X as a mesh (hull triangles as its boundary) and its hull surface."""
    D = delaunay(X)
    F = D[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3)
    key = np.sort(F, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    H = F[cnt[inv.ravel()] == 1]
    used, local = np.unique(H, return_inverse=True)
    return D, H, Mesh(X[used], [CellBlock("triangle", local.reshape(-1, 3))])


def _as_mesh(P, T, H):
    """A mesh of tetrahedra T and boundary H, the nodes no tetrahedron uses any more (removed by a re-coning)
    dropped; nodes on H classified on the surface."""
    keep = np.zeros(len(P), bool)
    keep[T.ravel()] = True
    keep[H.ravel()] = True
    ren = np.cumsum(keep) - 1
    pe = np.column_stack([np.full(int(keep.sum()), 3), np.ones(int(keep.sum()))]).astype(np.int32)
    pe[ren[np.unique(H)], 0] = 2
    return Mesh(P[keep], [CellBlock("tetra", ren[T], np.ones(len(T), np.int32)),
                          CellBlock("triangle", ren[H], np.ones(len(H), np.int32))], point_entity=pe)


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.integers(12, 60))
def test_cavity_improvement_keeps_a_valid_mesh(seed, n):
    """Hypothesis: improve_cavities on the Delaunay tetrahedralisation of random points (slivers on the hull and
    inside), new nodes allowed everywhere below 30 degrees: still positive (exact), conforming, the same hull
    triangles and volume, hull nodes unmoved, and the smallest angle never lower."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3)) * rng.uniform(0.3, 2.0, size=3)
    D, H, surf = _hull_mesh(X)
    assume(len(np.unique(D)) == n)
    fixed = np.zeros(n, bool)
    fixed[np.unique(H)] = True
    q0 = qualities(X, D).min()
    P, T, reg, stats = improve_cavities(X.copy(), D, np.ones(len(D), np.int64), fixed, target=30.0,
                                        insert_below=30.0)
    assert len(P) == n + stats.inserted and np.array_equal(P[:n][fixed], X[fixed])
    check_mesh(_as_mesh(P, T, H), surf)
    q = qualities(P, T)
    assert q.min() >= q0 and q.min() == pytest.approx(stats.min_dihedral_after)
    # removing inner nodes while every new tetrahedron keeps 20 degrees (or the smallest angle, if larger)
    fx = np.zeros(len(P), bool)
    fx[:n] = fixed
    T2, _, removed = coarsen(P, T, reg, fx, keep=20.0)
    check_mesh(_as_mesh(P, T2, H), surf)
    assert qualities(P, T2).min() >= q.min() and len(np.unique(T2)) == len(np.unique(T)) - removed


def test_new_nodes_split_the_plates_surface_slivers():
    """A thin plate of 8 x 8 voxels (0.08 thick): most bad tetrahedra of the raw front have three or four
    nodes on the surface, which no move of an interior node reaches; nodes inserted in their cavities lift
    the smallest angle above 12 degrees, and the mesh keeps every property.  (At 0.1 thick the flips and
    smoothing alone now reach 12.8 degrees, with no node inserted.)"""
    s = voxels([(i, j, 0) for i in range(8) for j in range(8)], scale=(0.25, 0.25, 0.08))
    mesh, rep = advancing_front(s)
    check_mesh(mesh, s)
    is_the_input(mesh, s)
    assert rep.inserted >= 1 and rep.min_dihedral > 12.0
    assert rep.nodes == len(mesh.points) == rep.input_vertices + rep.interior_points


def test_the_cone_test_is_exact():
    """An apex exactly on a face's plane makes a flat tetrahedron: refused (exact orient3d), beside it fine."""
    F = np.array([[0, 1, 2]])
    Q = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 0.0], [0.2, 0.2, -0.5], [0.2, 0.2, 0.5]], float)
    assert cone_min(Q, F, 3) == -1.0 and cone_min(Q, F, 5) == -1.0 and cone_min(Q, F, 4) > 0.0


def test_a_pocket_folded_flat_closes():
    """Hypothesis found it: five voxels, rotated; the front's last pocket had two faces folded nearly flat onto
    each other (only a flat tetrahedron fills that), and came back the same after every reopening.  It closes
    once grown by the tetrahedra at one of its vertices (before, by the fold rule after ten reopenings)."""
    s = rotated(voxels(sorted({(1, 0, 1), (0, 1, 0), (0, 0, 0), (1, 0, 0), (2, 0, 1)}), scale=(1.0, 1.0, 0.6)),
                (0.0, 1.0, 1.0))
    mesh, rep = advancing_front(s)
    check_mesh(mesh, s)
    is_the_input(mesh, s)
    assert rep.ball_pockets + rep.flat_folds >= 1 and rep.grown_layers < 10
