"""Validity checks: valid meshes report nothing; each injected defect is found with exactly its indices and nothing else."""

import itertools
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshcore import CellBlock, Mesh, spatial, topology
from meshcore.validity import DEFECTS, check, classify

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- meshes -------------------------------------------------------------------------------


def grid(nx, ny, jitter=0.0, seed=0):
    """Points of an (nx+1) x (ny+1) lattice, interior nodes moved by up to ``jitter``, and its counterclockwise quads."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), indexing="ij")
    p = np.column_stack([x.ravel(), y.ravel()])
    inner = (p[:, 0] > 0) & (p[:, 0] < nx) & (p[:, 1] > 0) & (p[:, 1] < ny)
    p[inner] += rng.uniform(-jitter, jitter, (int(inner.sum()), 2))
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    a = (i * (ny + 1) + j).ravel()
    return p, np.column_stack([a, a + ny + 1, a + ny + 2, a + 1])


def delaunay_split(p, quads):
    """Each quad cut on the diagonal the empty-circle test picks: a Delaunay-like triangulation of a perturbed grid."""
    a, b, c, d = (p[quads[:, i]] for i in range(4))
    rows = np.stack([a - d, b - d, c - d], axis=1)
    incircle = np.linalg.det(np.concatenate([rows, (rows ** 2).sum(2, keepdims=True)], axis=2))
    flip = incircle > 0  # d inside circle(a, b, c): cut on b-d instead
    t1 = np.where(flip[:, None], quads[:, [0, 1, 3]], quads[:, [0, 1, 2]])
    t2 = np.where(flip[:, None], quads[:, [1, 2, 3]], quads[:, [0, 2, 3]])
    return np.stack([t1, t2], axis=1).reshape(-1, 3)


def tri_mesh(nx=6, ny=5, jitter=0.0, seed=0, classified=False):
    p, q = grid(nx, ny, jitter, seed)
    return finish(p, "triangle", delaunay_split(p, q), classified)


def quad_mesh(nx=6, ny=5, jitter=0.0, seed=0, classified=False):
    p, q = grid(nx, ny, jitter, seed)
    return finish(p, "quad", q, classified)


def finish(points, cell_type, elems, classified):
    """A planar mesh; classified: elements in region 1, boundary edges as lines on model edge 1."""
    m = Mesh(points, [(cell_type, elems)])
    if not classified:
        return m
    bf = topology.boundary_facets(m)
    return Mesh(points, [CellBlock(cell_type, elems, np.ones(len(elems))), CellBlock("line", bf[:, :2], np.ones(len(bf)))])


def lift(mesh, scale=0.05):
    """The planar mesh on the convex paraboloid z = scale (x^2 + y^2): a surface in 3D."""
    p = mesh.points.copy()
    p[:, 2] = scale * (p[:, 0] ** 2 + p[:, 1] ** 2)
    return Mesh(p, mesh.cells)


def tet_mesh(n=3, jitter=0.0, seed=0):
    """Freudenthal (Kuhn) split of an n^3 cube grid: 6 positive tets per cube, conforming."""
    rng = np.random.default_rng(seed)
    x = np.arange(n + 1.0)
    p = np.array(list(itertools.product(x, x, x)))
    inner = ((p > 0) & (p < n)).all(axis=1)
    p[inner] += rng.uniform(-jitter, jitter, (int(inner.sum()), 3))
    idx = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k
    step = np.eye(3, dtype=int)
    tets = []
    for i, j, k in itertools.product(range(n), repeat=3):
        for perm in itertools.permutations(range(3)):
            v = [np.array([i, j, k])]
            for ax in perm:
                v.append(v[-1] + step[ax])
            t = [idx(*w) for w in v]
            a, b, c, d = p[t]
            if np.dot(np.cross(b - a, c - a), d - a) < 0:
                t[1], t[2] = t[2], t[1]
            tets.append(t)
    return Mesh(p, [("tetra", np.array(tets))])


def hex_mesh(n=3, nz=None):
    nz = n if nz is None else nz
    p = np.array(list(itertools.product(np.arange(n + 1.0), np.arange(n + 1.0), np.arange(nz + 1.0))))
    idx = lambda i, j, k: (i * (n + 1) + j) * (nz + 1) + k
    h = [[idx(i, j, k), idx(i + 1, j, k), idx(i + 1, j + 1, k), idx(i, j + 1, k),
          idx(i, j, k + 1), idx(i + 1, j, k + 1), idx(i + 1, j + 1, k + 1), idx(i, j + 1, k + 1)]
         for i, j, k in itertools.product(range(n), range(n), range(nz))]
    return Mesh(p, [("hexahedron", np.array(h))])


def with_elements(mesh, elems, points=None):
    """The mesh with its (single) element block replaced; other blocks kept."""
    points = mesh.points if points is None else points
    cells = []
    for b in mesh.cells:
        if b.dim == mesh.dim:
            ent = np.full(len(elems), b.entity[0] if len(b.entity) else -1)
            b = CellBlock(b.type, elems, ent)
        cells.append(b)
    return Mesh(points, cells)


def elements(mesh):
    return next(b.data for b in mesh.cells if b.dim == mesh.dim)


def interior_elements(mesh):
    """Elements all of whose facets are shared by two elements."""
    nb = topology.neighbors(mesh)
    return np.flatnonzero((nb >= 0).all(axis=1))


def cycle_edges(e):
    return {frozenset((int(e[i]), int(e[(i + 1) % len(e)]))) for i in range(len(e))}


# -- comparing reports ----------------------------------------------------------------------


def canon(name, a):
    a = np.asarray(a)
    if name.endswith("_facets"):
        return {frozenset(int(x) for x in r if x >= 0) for r in a}
    if a.ndim == 2:
        return {tuple(int(x) for x in r) for r in a}
    return {int(x) for x in a}


def assert_report(r, **expected):
    """Exactly the expected defects, with exactly the expected indices; every other defect field is empty."""
    for name, *_ in DEFECTS:
        got = canon(name, getattr(r, name))
        want = canon(name, expected.get(name, []))
        assert got == want, f"{name}: got {sorted(map(sorted, got)) if name.endswith('facets') else sorted(got)}, want {want}"
        assert len(getattr(r, name)) == len(want), f"{name} lists an item twice"
    assert r.valid == (not expected)
    json.dumps(r.to_dict())  # the report is JSON-ready
    assert all(isinstance(s, str) and "\n" not in s for s in r.summary())


# -- valid meshes ---------------------------------------------------------------------------


@pytest.mark.parametrize("make", [quad_mesh, tri_mesh, lambda: tri_mesh(8, 7, 0.12, 3), lambda: lift(tri_mesh(5, 5, 0.1, 1)),
                                  lambda: lift(quad_mesh(5, 4)), lambda: quad_mesh(classified=True), tet_mesh,
                                  lambda: tet_mesh(3, 0.08, 2), hex_mesh])
def test_valid_meshes_report_nothing(make):
    assert_report(check(make()))


@FAST
@given(st.integers(1, 9), st.integers(1, 9), st.floats(0, 0.12), st.integers(0, 2 ** 16), st.sampled_from(["tri", "quad"]),
       st.booleans(), st.booleans())
def test_random_valid_grids(nx, ny, jitter, seed, kind, lifted, classified):
    nx = max(nx, 2) if lifted else nx  # the four corners of a 1 x n grid lie on one plane of the paraboloid
    m = (tri_mesh if kind == "tri" else quad_mesh)(nx, ny, jitter, seed, classified)
    m = lift(m, 0.03) if lifted else m
    r = check(m)
    assert_report(r)
    c = r.classification
    assert c["embedding"] == ("surface" if lifted else "planar")
    assert c["components"] == 1 and c["euler_characteristic"] == 1
    if lifted:
        assert r.loop_kinds == ["loop"] and c["genus"] == 0
    else:
        assert r.loop_kinds == ["outer"] and c["holes"] == 0
        assert np.isclose(c["measure"], nx * ny)
    assert len(r.boundary_loops[0]) == 2 * (nx + ny)


def test_clockwise_planar_mesh_is_valid_and_its_flipped_element_is_the_odd_one():
    m = tri_mesh(6, 5, 0.1, 3)
    e = elements(m)[:, ::-1]
    r = check(with_elements(m, e))
    assert_report(r)
    assert r.classification["normal"] == [0.0, 0.0, -1.0] and r.loop_kinds == ["outer"]
    k = int(interior_elements(m)[4])
    f = e.copy()
    f[k] = e[k][::-1]
    assert_report(check(with_elements(m, f)), inverted_elements=[k], misoriented_facets=list(cycle_edges(e[k])))


def test_non_convex_quad_is_inverted_and_overlaps_nothing():
    """A node pushed into a quad makes it a dart (reflex corner at its node 1): a negative corner, cut on diagonal 1-3."""
    m = quad_mesh(4, 4)
    q = elements(m)
    p = m.points.copy()
    v = int(np.flatnonzero((p[:, :2] == [2, 2]).all(axis=1))[0])
    p[v, :2] = [1.4, 2.6]
    dart = int(np.flatnonzero((q[:, 1] == v) & np.isclose(m.points[q].mean(axis=1)[:, :2], [1.5, 2.5]).all(axis=1))[0])
    assert_report(check(Mesh(p, m.cells)), inverted_elements=[dart])


def test_mixed_3d_cells_are_valid_and_fill_the_box():
    """Wedges (extruded triangles) and pyramids (a cube cut from its centre) check the corner and split tables."""
    base = tri_mesh(3, 2, 0.1, 5)
    n = base.n_points
    p = np.vstack([base.points, base.points + [0, 0, 1.0]])
    t = elements(base)
    wedge = Mesh(p, [("wedge", np.column_stack([t[:, [0, 2, 1]], t[:, [0, 2, 1]] + n]))])
    r = check(wedge)
    assert_report(r)
    assert np.isclose(r.classification["measure"], 6.0) and r.classification["type"] == "prism"

    cube = hex_mesh(1)
    centre = cube.n_points
    pts = np.vstack([cube.points, [[0.5, 0.5, 0.5]]])
    faces = [list(f) for f in topology.LOCAL_FACETS["hexahedron"]]
    pyr = np.array([[elements(cube)[0][i] for i in f[::-1]] + [centre] for f in faces])
    r = check(Mesh(pts, [("pyramid", pyr)]))
    assert_report(r)
    assert np.isclose(r.classification["measure"], 1.0)
    mirrored = Mesh(pts * [1, 1, -1], [("pyramid", pyr)])
    assert_report(check(mirrored), inverted_elements=range(6))


# -- injected defects -----------------------------------------------------------------------


def inject(mesh, kind, pick):
    """The mesh with one defect of ``kind`` at a chosen element; returns (mesh, expected defects)."""
    e = elements(mesh)
    n, npts = len(e), mesh.n_points
    inner = interior_elements(mesh)
    k = int(inner[pick % len(inner)])
    if kind == "duplicate":
        return with_elements(mesh, np.vstack([e, e[k]])), {"duplicate_elements": [(k, n)]}
    if kind == "flip":
        f = e.copy()
        f[k] = e[k][::-1]
        return with_elements(mesh, f), {"inverted_elements": [k], "misoriented_facets": list(cycle_edges(e[k]))}
    if kind == "delete":
        return with_elements(mesh, np.delete(e, k, axis=0)), {"hole_facets": list(cycle_edges(e[k]))}
    if kind == "overlap":  # a copy shrunk about its centroid, on new nodes
        c = mesh.points[e[k]].mean(axis=0)
        pts = np.vstack([mesh.points, c + 0.5 * (mesh.points[e[k]] - c)])
        return with_elements(mesh, np.vstack([e, npts + np.arange(e.shape[1])]), pts), {"intersecting_elements": [(k, n)]}
    if kind == "orphan":
        pts = np.vstack([mesh.points, mesh.points.min(axis=0) - 1.0])
        return with_elements(mesh, e, pts), {"orphan_nodes": [npts]}
    if kind == "crack":  # element k takes a coincident copy of one of its nodes
        pos = pick % e.shape[1]
        node = int(e[k][pos])
        f = e.copy()
        f[k][pos] = npts
        pts = np.vstack([mesh.points, mesh.points[node]])
        nxt, prv = int(e[k][(pos + 1) % e.shape[1]]), int(e[k][pos - 1])
        crack = [(node, nxt), (prv, node), (npts, nxt), (prv, npts)]
        return with_elements(mesh, f, pts), {"duplicate_nodes": [(node, npts)], "hole_facets": crack}
    raise ValueError(kind)


KINDS = ["duplicate", "flip", "delete", "overlap", "orphan", "crack"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("make", [tri_mesh, quad_mesh])
def test_each_defect_is_found_exactly(kind, make):
    classified = kind == "delete"  # a hole is a defect only where the classification says there is no boundary
    m, expected = inject(make(6, 5, 0.1, 7, classified), kind, 11)
    assert_report(check(m), **expected)


@FAST
@given(st.sampled_from(KINDS), st.integers(0, 10 ** 6), st.integers(3, 8), st.integers(3, 8), st.floats(0, 0.12),
       st.sampled_from(["tri", "quad"]), st.booleans())
def test_random_injected_defects(kind, pick, nx, ny, jitter, shape, lifted):
    m = (tri_mesh if shape == "tri" else quad_mesh)(nx, ny, jitter, pick, kind == "delete")
    lifted = lifted and not (kind == "overlap" and shape == "quad")  # a shrunk warped quad may miss its original
    m, expected = inject(lift(m) if lifted else m, kind, pick)
    if lifted and kind == "flip":  # a surface has no reference normal: a flip is a misorientation only
        del expected["inverted_elements"]
    assert_report(check(m), **expected)


def test_deleted_element_leaves_an_inner_loop_of_its_edges():
    m = tri_mesh(6, 5, 0.1, 2)
    k = int(interior_elements(m)[7])
    e = elements(m)
    r = check(with_elements(m, np.delete(e, k, axis=0)))
    assert_report(r)  # unclassified: a hole in the domain is not a defect, but it is reported
    assert sorted(r.loop_kinds) == ["inner", "outer"]
    inner = r.boundary_loops[r.loop_kinds.index("inner")]
    assert cycle_edges(inner) == cycle_edges(e[k]) and r.classification["holes"] == 1


def test_boundary_element_deleted_from_classified_mesh():
    m = tri_mesh(5, 4, 0.1, 4, classified=True)
    e = elements(m)
    nb = topology.neighbors(m)
    k = int(np.flatnonzero((nb < 0).sum(axis=1) == 1)[0])  # one boundary edge, no corner
    edges = cycle_edges(e[k])
    outer = {frozenset(map(int, e[k][[i, (i + 1) % 3]])) for i in range(3) if nb[k, i] < 0}
    assert_report(check(with_elements(m, np.delete(e, k, axis=0))), hole_facets=list(edges - outer), orphan_facets=list(outer))


def test_facet_shared_by_three_elements():
    m = tri_mesh(5, 4, 0.1, 1)
    e = elements(m)
    a, b = map(int, e[interior_elements(m)[3]][:2])
    tip = 0.5 * (m.points[a] + m.points[b]) + [0, 0, 1.0]  # a fin standing on an inner edge
    m2 = with_elements(m, np.vstack([e, [a, b, m.n_points]]), np.vstack([m.points, tip]))
    r = check(m2)
    assert_report(r, nonmanifold_facets=[(a, b)])
    assert r.classification["embedding"] == "surface" and "open" in r.loop_kinds


def test_folded_pair_on_a_surface():
    """A triangle folded flat onto its neighbour across their shared edge intersects it, and nothing else."""
    m = lift(tri_mesh(6, 6, 0.1, 9))
    e = elements(m)
    t1 = int(interior_elements(m)[10])
    nb = topology.neighbors(m)
    t2 = int(nb[t1, 0])  # across edge (e[t1][0], e[t1][1])
    a, b, c = m.points[e[t1]]
    f = e.copy()
    far = [v for v in e[t2] if v not in e[t1][:2]][0]
    f[t2] = np.where(e[t2] == far, m.n_points, e[t2])
    m2 = with_elements(m, f, np.vstack([m.points, 0.2 * a + 0.3 * b + 0.5 * c]))
    assert_report(check(m2), intersecting_elements=[tuple(sorted((t1, t2)))])


def test_folded_pair_in_the_plane_is_inverted_and_overlapping():
    m = tri_mesh(6, 6, 0.1, 9)
    e = elements(m)
    t1 = int(interior_elements(m)[10])
    t2 = int(topology.neighbors(m)[t1, 0])
    a, b, c = m.points[e[t1]]
    far = [v for v in e[t2] if v not in e[t1][:2]][0]
    f = e.copy()
    f[t2] = np.where(e[t2] == far, m.n_points, e[t2])
    r = check(with_elements(m, f, np.vstack([m.points, 0.2 * a + 0.3 * b + 0.5 * c])))
    assert_report(r, intersecting_elements=[tuple(sorted((t1, t2)))], inverted_elements=[t2])


def test_degenerate_sliver_in_a_conforming_mesh():
    """Split one side of an inner edge at its midpoint and close the gap with a zero-area triangle."""
    m = tri_mesh(4, 4)
    e = elements(m)
    t1 = int(interior_elements(m)[5])
    a, b, c = map(int, e[t1])
    mid = m.n_points
    pts = np.vstack([m.points, 0.5 * (m.points[a] + m.points[b])])
    f = np.vstack([e, [[mid, b, c], [mid, a, b]]])
    f[t1] = [a, mid, c]
    assert_report(check(with_elements(m, f, pts)), degenerate_elements=[len(e) + 1])


def test_hanging_node_is_a_crack():
    """One side of an inner edge split at its midpoint, the other not: a zero-area boundary loop, three crack edges."""
    m = tri_mesh(4, 4)
    e = elements(m)
    t1 = int(interior_elements(m)[5])
    a, b, c = map(int, e[t1])
    mid = m.n_points
    f = np.vstack([e, [[mid, b, c]]])
    f[t1] = [a, mid, c]
    r = check(with_elements(m, f, np.vstack([m.points, 0.5 * (m.points[a] + m.points[b])])))
    assert_report(r, hole_facets=[(a, mid), (mid, b), (a, b)])
    assert sorted(r.loop_kinds) == ["crack", "outer"]


def segment_crosses(p, q, tri):
    """Segment pq crosses the open triangle (Moller-Trumbore, strict): a reference for generic positions."""
    a, b, c = tri
    d = q - p
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.dot(e1, h)
    if abs(det) < 1e-14:
        return False
    s = p - a
    u = np.dot(s, h) / det
    qv = np.cross(s, e1)
    v = np.dot(d, qv) / det
    t = np.dot(e2, qv) / det
    return u > 0 and v > 0 and u + v < 1 and 0 < t < 1


def brute_crossings(points, tris):
    out = set()
    for i, j in itertools.combinations(range(len(tris)), 2):
        if set(tris[i]) & set(tris[j]):
            continue
        P, Q = points[tris[i]], points[tris[j]]
        if any(segment_crosses(P[s], P[(s + 1) % 3], Q) for s in range(3)) or any(
                segment_crosses(Q[s], Q[(s + 1) % 3], P) for s in range(3)):
            out.add((i, j))
    return out


@FAST
@given(st.floats(0.5, 3.5), st.floats(-0.6, 0.6), st.floats(0.5, 3.0), st.integers(0, 1000))
def test_surface_crossing_itself_agrees_with_brute_force(x0, tilt, z0, seed):
    """A curved sheet pierced by a tilted second sheet: the crossing pairs are those a brute-force reference finds."""
    a = lift(tri_mesh(4, 4, 0.1, seed), 0.1)
    pb, qb = grid(3, 2, 0.1, seed + 1)
    s, t = pb[:, 0] / 3, pb[:, 1] / 2
    b_pts = np.column_stack([x0 + tilt * (t - 0.5), 0.3 + 3.1 * s, z0 - 2.5 + 6 * t])
    pts = np.vstack([a.points, b_pts])
    tris = np.vstack([elements(a), delaunay_split(pb, qb) + a.n_points])
    want = brute_crossings(pts, tris)
    assert want  # the sheets do cross
    assert_report(check(Mesh(pts, [("triangle", tris)])), intersecting_elements=list(want))


@FAST
@given(st.floats(0.2, 4.8), st.floats(0.2, 3.8), st.floats(0.05, 1.5), st.floats(0, 6.3), st.integers(0, 100))
def test_planar_overlap_agrees_with_clipping(x, y, r, angle, seed):
    """A free triangle dropped on the mesh overlaps exactly the elements whose clipped intersection has area."""
    m = tri_mesh(5, 4, 0.1, seed)
    e = elements(m)
    ang = angle + np.array([0, 2.1, 4.0])
    tri = np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang), np.zeros(3)])
    want = {(int(k), len(e)) for k in range(len(e)) if clipped_area(m.points[e[k], :2], tri[:, :2]) > 1e-12}
    m2 = with_elements(m, np.vstack([e, m.n_points + np.arange(3)]), np.vstack([m.points, tri]))
    assert_report(check(m2), intersecting_elements=list(want))


def clipped_area(p, q):
    """Area of the intersection of two triangles (Sutherland-Hodgman), a reference independent of the checker."""
    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    def ccw(t):
        return t if cross(t[1] - t[0], t[2] - t[0]) > 0 else t[::-1]
    poly, clip = list(ccw(p)), ccw(q)
    for i in range(3):
        a, b = clip[i], clip[(i + 1) % 3]
        side = lambda v: cross(b - a, v - a)
        out = []
        for j in range(len(poly)):
            u, v = poly[j], poly[(j + 1) % len(poly)]
            su, sv = side(u), side(v)
            if su >= 0:
                out.append(u)
            if su * sv < 0:
                out.append(u + (v - u) * su / (su - sv))
        poly = out
        if not poly:
            return 0.0
    x = np.array(poly)
    return 0.5 * abs(np.sum(x[:, 0] * np.roll(x[:, 1], -1) - np.roll(x[:, 0], -1) * x[:, 1]))


def test_two_overlapping_tets_and_a_flipped_tet():
    m = tet_mesh(3, 0.08, 2)
    e = elements(m)
    k = int(interior_elements(m)[4])
    c = m.points[e[k]].mean(axis=0)
    pts = np.vstack([m.points, c + 0.3 * (m.points[e[k]] - c)])
    assert_report(check(with_elements(m, np.vstack([e, m.n_points + np.arange(4)]), pts)),
                  intersecting_elements=[(k, len(e))])
    f = e.copy()
    f[k] = e[k][[0, 2, 1, 3]]
    faces = [frozenset(map(int, e[k][list(t)])) for t in topology.LOCAL_FACETS["tetra"]]
    assert_report(check(with_elements(m, f)), inverted_elements=[k], misoriented_facets=faces)


def test_hex_pushed_into_its_neighbour():
    """An inner node of a hex grid pushed past its neighbour: only hexes at that node invert, and every overlap involves one."""
    m = hex_mesh(3)
    p = m.points.copy()
    node = int(np.flatnonzero((p == [1, 1, 1]).all(axis=1))[0])
    p[node] = [2.6, 1, 1]
    r = check(Mesh(p, m.cells))
    at_node = set(np.flatnonzero((elements(m) == node).any(axis=1)).tolist())
    assert len(r.inverted_elements) and set(r.inverted_elements.tolist()) <= at_node
    assert len(r.intersecting_elements) and all(set(pair) & at_node for pair in r.intersecting_elements.tolist())
    assert set(r.defects()) == {"inverted_elements", "intersecting_elements"}


def test_tet_cracked_off_its_neighbours():
    """A tet given a coincident copy of one node: the seam's six faces are holes, the two nodes coincide."""
    m = tet_mesh(3, 0.08, 4)
    e = elements(m)
    k = int(interior_elements(m)[9])
    node, new = int(e[k][0]), m.n_points
    f = e.copy()
    f[k][0] = new
    faces = [frozenset(map(int, e[k][list(t)])) for t in topology.LOCAL_FACETS["tetra"] if 0 in t]
    seam = faces + [(fc - {node}) | {new} for fc in faces]
    # where the seam meets the outer boundary (edges node-x on it) four boundary facets share an edge
    bf = topology.facets(m)
    outer = {frozenset(map(int, (a, b))) for t in bf.nodes[bf.count == 1] for a, b in zip(t, np.roll(t, -1))}
    meets = [tuple(sorted((node, int(x)))) for x in e[k][1:] if frozenset((node, int(x))) in outer]
    assert_report(check(with_elements(m, f, np.vstack([m.points, m.points[node]]))),
                  duplicate_nodes=[(node, new)], hole_facets=seam, nonmanifold_edges=meets)


def test_two_regions_and_their_interface():
    """The interface between two regions must be a model face; a boundary facet on that interior face is a hole."""
    m = quad_mesh(4, 3, classified=True)
    q = elements(m)
    region = np.where(m.points[q].mean(axis=1)[:, 0] < 2, 1, 2)
    interface = np.array([(a, b) for a, b in topology.edges(m) if m.points[a, 0] == 2 and m.points[b, 0] == 2])
    assert_report(check(Mesh(m.points, [CellBlock("quad", q, region), m.cells[1]])), unclassified_facets=interface)
    lines = CellBlock("line", interface, np.full(len(interface), 2))
    assert_report(check(Mesh(m.points, [CellBlock("quad", q, region), m.cells[1], lines])))
    k = int(np.flatnonzero(np.isclose(m.points[q].mean(axis=1)[:, :2], [1.5, 1.5]).all(axis=1))[0])
    keep = np.arange(len(q)) != k
    cut = Mesh(m.points, [CellBlock("quad", q[keep], region[keep]), m.cells[1], lines])
    assert_report(check(cut), hole_facets=list(cycle_edges(q[k])))


# -- classification -------------------------------------------------------------------------


def test_classify_known_meshes():
    c = classify(quad_mesh(6, 4))
    assert (c["dimension"], c["embedding"], c["type"], c["structured"]) == (2, "planar", "quad", True)
    assert (c["size"], c["shape"], c["normal"]) == ("uniform", "isotropic", [0.0, 0.0, 1.0])
    c = classify(tri_mesh(6, 4, 0.1))
    assert (c["type"], c["structured"], c["size"], c["shape"]) == ("tri", False, "uniform", "isotropic")
    assert classify(quad_mesh(6, 4, 0.1))["structured"]  # perturbed, still logically rectangular
    c = classify(tet_mesh(2))
    assert (c["dimension"], c["embedding"], c["type"], c["structured"], c["boundary_shells"]) == (3, "volume", "tet", False, 1)
    c = classify(hex_mesh(3, 2))
    assert (c["type"], c["structured"], c["euler_characteristic"]) == ("hex", True, 1)
    assert classify(lift(quad_mesh(4, 4)))["embedding"] == "surface"


def test_classify_mixed_graded_anisotropic():
    p, q = grid(8, 8)
    split = np.arange(len(q)) % 8 == 0  # 8 of 64 quads split: 56 quads, 16 triangles
    t = delaunay_split(p, q[split])
    m = Mesh(p, [("quad", q[~split]), ("triangle", t)])
    c = classify(m)
    assert c["type"] == "quad-dominant" and not c["structured"] and c["element_types"] == {"quad": 56, "triangle": 16}
    split = np.arange(len(q)) % 2 == 0
    assert classify(Mesh(p, [("quad", q[~split]), ("triangle", delaunay_split(p, q[split]))]))["type"] == "mixed"
    graded = p.copy()
    graded[:, 0] = 1.5 ** graded[:, 0]
    c = classify(Mesh(graded, [("quad", q)]))
    assert c["size"] == "graded" and c["structured"]
    c = classify(Mesh(p * [10.0, 1.0], [("quad", q)]))
    assert c["shape"] == "anisotropic" and c["size"] == "uniform"


def test_closed_surface_classification():
    """The boundary of a tet mesh is a closed genus-0 surface; a flipped face is its only misorientation."""
    t = tet_mesh(2)
    used, bf = np.unique(topology.boundary_facets(t), return_inverse=True)
    bf = bf.reshape(-1, 3)
    surface = t.points[used]
    r = check(Mesh(surface, [("triangle", bf)]))
    assert_report(r)
    c = r.classification
    assert (c["embedding"], c["boundary_loops"], c["euler_characteristic"], c["genus"]) == ("surface", 0, 2, 0)
    f = bf.copy()
    f[0] = f[0][::-1]
    assert_report(check(Mesh(surface, [("triangle", f)])), misoriented_facets=list(cycle_edges(bf[0])))


# -- the spatial grid -----------------------------------------------------------------------


@FAST
@given(st.integers(2, 120), st.integers(1, 3), st.sampled_from([0.0, 0.02, 0.2, 0.7]), st.integers(0, 10 ** 6))
def test_box_pairs_equal_brute_force(n, k, size, seed):
    rng = np.random.default_rng(seed)
    lo = rng.random((n, k))
    hi = lo + size * rng.random((n, k))
    got = np.concatenate(list(spatial.box_pairs(lo, hi, batch=7)) or [np.zeros((0, 2), np.int64)])
    overlap = np.all((lo[:, None] <= hi[None]) & (lo[None] <= hi[:, None]), axis=2)
    want = set(zip(*map(list, np.nonzero(np.triu(overlap, 1)))))
    assert len(got) == len(want) and {tuple(map(int, r)) for r in got} == {tuple(map(int, w)) for w in want}


def test_close_pairs_finds_coincident_points_only():
    rng = np.random.default_rng(1)
    p = rng.random((2000, 3))
    q = np.vstack([p, p[[5, 7]], p[[5]] + 1e-3])
    assert spatial.close_pairs(q, 1e-9).tolist() == [[5, 2000], [7, 2001]]


def test_bad_elements_and_nodes_name_both_sides_of_a_bad_facet():
    """What the add-on selects: the flipped triangle and its three neighbours, and their nodes."""
    from meshes import tri_grid

    m = tri_grid(3, 3)
    m.cells[0].data[4] = m.cells[0].data[4][[0, 2, 1]]
    report = check(m)
    nb = topology.neighbors(m)
    expected = {4} | set(nb[4][nb[4] >= 0].tolist())
    assert set(report.bad_elements(m).tolist()) == expected | set(report.inverted_elements.tolist())
    assert set(m.cells[0].data[4].tolist()) <= set(report.bad_nodes().tolist())
    assert len(check(tri_grid(3, 3)).bad_elements(tri_grid(3, 3))) == 0


def test_two_tets_touching_along_an_edge_make_a_nonmanifold_boundary_edge():
    """Two positive tetrahedra sharing only the edge 0-1: every facet is used once, nothing overlaps, but the
    boundary is not a surface there; a third tet glued on a face of the first changes nothing about it."""
    P = np.array([(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, 0.5, 1), (0.5, -1, 0), (0.5, -0.5, -1)], float)
    T = np.array([(0, 1, 2, 3), (0, 1, 4, 5)])
    vol = [np.dot(np.cross(P[b] - P[a], P[c] - P[a]), P[d] - P[a]) for a, b, c, d in T]
    assert min(vol) > 0
    r = check(Mesh(P, [CellBlock("tetra", T)]))
    assert r.nonmanifold_edges.tolist() == [[0, 1]]
    assert not r.valid and any("boundary edge" in line for line in r.summary())
    one = check(Mesh(P[:4], [CellBlock("tetra", T[:1])]))
    assert one.valid and len(one.nonmanifold_edges) == 0
