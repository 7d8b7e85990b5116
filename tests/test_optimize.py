"""Mesh optimisation: properties that would catch a wrong smoother, flipper or collapser.

After every operation: the mesh is valid (``validity.check``), the input is
untouched, a planar mesh covers the same area, boundary and classified nodes
stay on their entities (exactly), and where an operation promises it the worst
quality never drops.  Beyond that: unconstrained Laplacian smoothing equals a
Gauss-Seidel reference, the constrained one refuses the move that inverts a
star; delaunay_flips turns a sweep triangulation into the Delaunay one (scipy's)
and leaves every free edge locally Delaunay (exact incircle) with constraints
kept; quality_flips leaves no improving flip; on a creased surface nothing
crosses the crease; merge_short_edges leaves only short edges whose collapse a
brute-force check also refuses.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from meshcore import CellBlock, Mesh, MeshError, quality, topology, validity
from meshcore.optimize import element_quality, smooth, swap
from meshcore.predicates import incircle, orient2d
from meshes import quad_grid, tri_grid

FAST = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# -- meshes -----------------------------------------------------------------------------------------


def mixed_grid(nx, ny, jitter=0.0, seed=0):
    """The quad grid with its left half cut into triangles: a conforming tri/quad mesh."""
    q = quad_grid(nx, ny, jitter, seed)
    quads = q.cells[0].data
    left = np.arange(len(quads)) % nx < nx // 2
    tris = np.concatenate([quads[left][:, [0, 1, 2]], quads[left][:, [0, 2, 3]]])
    return Mesh(q.points, [CellBlock("triangle", tris), CellBlock("quad", quads[~left])])


GRIDS = {"triangle": tri_grid, "quad": quad_grid, "mixed": mixed_grid}


def classify_square(mesh, regions=None):
    """The unit-square mesh classified: corners on model vertices 1-4, sides on model edges 1-4 (bottom, right,
    top, left) with a line cell per boundary edge, the rest in region 1 (or the given element entities)."""
    p = mesh.points
    side = np.full(mesh.n_points, -1)
    for i, on in enumerate([p[:, 1] == 0, p[:, 0] == 1, p[:, 1] == 1, p[:, 0] == 0]):
        side[on & (side < 0)] = i + 1
    corner = ((p[:, 0] == 0) | (p[:, 0] == 1)) & ((p[:, 1] == 0) | (p[:, 1] == 1))
    pe = np.column_stack([np.full(mesh.n_points, 2), np.ones(mesh.n_points)]).astype(np.int32)
    pe[side > 0] = np.column_stack([np.ones((side > 0).sum()), side[side > 0]])
    pe[corner, 0] = 0
    pe[corner, 1] = np.arange(1, corner.sum() + 1)
    bf = topology.boundary_facets(mesh)[:, :2]
    mid = 0.5 * (p[bf[:, 0]] + p[bf[:, 1]])
    line_ent = np.select([mid[:, 1] == 0, mid[:, 0] == 1, mid[:, 1] == 1], [1, 2, 3], 4)
    cells = []
    for b in mesh.cells:
        ent = np.ones(len(b)) if regions is None else regions[: len(b)]
        if regions is not None:
            regions = regions[len(b):]
        cells.append(CellBlock(b.type, b.data, ent))
    cells.append(CellBlock("line", bf, line_ent))
    return Mesh(p, cells, point_entity=pe)


def slide_boundary(mesh, amount, seed):
    """Move the nodes on the sides of the unit square along their side by up to ``amount`` of the spacing."""
    p = mesh.points.copy()
    rng = np.random.default_rng(seed)
    h = np.diff(np.unique(p[p[:, 1] == 0, 0])).min()
    for axis in (0, 1):
        on = ((p[:, 1 - axis] == 0) | (p[:, 1 - axis] == 1)) & (p[:, axis] > 0) & (p[:, axis] < 1)
        p[on, axis] += rng.uniform(-amount * h, amount * h, on.sum())
    return Mesh(p, mesh.cells, mesh.point_data, mesh.cell_data, mesh.point_entity)


def lifted(mesh, f):
    p = mesh.points.copy()
    p[:, 2] = f(p[:, 0], p[:, 1])
    return Mesh(p, mesh.cells, point_entity=mesh.point_entity)


def roof(nx, ny, jitter, seed):
    """A jittered tri grid folded along x = 1/2 (a 53-degree crease): z = |x - 1/2| / 2."""
    m = tri_grid(nx, ny, jitter, seed)
    g = tri_grid(nx, ny)
    p = m.points.copy()
    crease = g.points[:, 0] == 0.5
    p[crease, 0] = 0.5
    p[:, 2] = 0.5 * np.abs(p[:, 0] - 0.5)
    return Mesh(p, m.cells), crease


def diagonal_roof(n, jitter, seed):
    """A jittered n-by-n tri grid folded along its diagonal y = x (a 70.5-degree crease): z = |x - y| / 2.
    The crease edges are the grid's diagonals, so flips across them are tempting."""
    m = tri_grid(n, n, jitter, seed)
    p = m.points.copy()
    i = np.arange(n + 1)
    crease = i * (n + 1) + i
    p[crease, 0] = p[crease, 1] = i / n
    p[:, 2] = 0.5 * np.abs(p[:, 0] - p[:, 1])
    mask = np.zeros(len(p), bool)
    mask[crease] = True
    return Mesh(p, m.cells), mask


def star_mesh():
    """One free node at the origin in a star-shaped hexagon whose ring centroid lies outside the kernel."""
    ring = np.array([[0.2, 0.0], [0.9, 0.4], [-2.9, 0.8], [-0.2, 0.0], [-0.6, -0.8], [1.8, -2.4]])
    pts = np.vstack([[0.0, 0.0], ring])
    tris = np.array([[0, 1 + i, 1 + (i + 1) % 6] for i in range(6)])
    return Mesh(pts, [("triangle", tris)])


# -- measures -----------------------------------------------------------------------------------------


def worst(mesh, metric="radius_ratio"):
    """The quality the operations protect, from meshcore.quality: metric on triangles, scaled Jacobian on quads."""
    q = np.concatenate([quality.measure(mesh, metric if mesh.cells[i].type == "triangle" else "scaled_jacobian")[
        mesh.element_offsets()[k]:mesh.element_offsets()[k + 1]] for k, i in enumerate(mesh.element_blocks())])
    return q.min(), q.mean()


def area(mesh, entity=None):
    total = 0.0
    for b in mesh.cells:
        if b.type not in ("triangle", "quad"):
            continue
        rows = slice(None) if entity is None else b.entity == entity
        X = mesh.points[b.data[rows]]
        k = X.shape[1]
        total += 0.5 * sum(X[:, i, 0] * X[:, (i + 1) % k, 1] - X[:, (i + 1) % k, 0] * X[:, i, 1]
                           for i in range(k)).sum()
    return total


def planar_valid_input(mesh):
    for b in mesh.cells:
        X = mesh.points[b.data]
        k = X.shape[1]
        for i in range(k):
            a, c, d = X[:, i], X[:, (i + 1) % k], X[:, (i - 1) % k]
            if (np.cross(c - a, d - a)[:, 2] <= 1e-6).any():
                return False
    return True


def snapshot(mesh):
    return mesh.points.copy(), [b.data.copy() for b in mesh.cells], mesh.point_entity.copy()


def assert_untouched(mesh, snap):
    pts, cells, pe = snap
    assert np.array_equal(mesh.points, pts)
    assert all(np.array_equal(b.data, c) for b, c in zip(mesh.cells, cells))
    assert np.array_equal(mesh.point_entity, pe)


def edge_set(mesh):
    return {tuple(e) for e in topology.edges(mesh).tolist()}


def assert_common(before, after, same_nodes=True):
    """Valid, same area, boundary nodes of an unclassified mesh exactly where they were."""
    r = validity.check(after)
    assert r.valid, r.summary()
    if np.all(before.points[:, 2] == 0):
        assert area(after) == pytest.approx(area(before), rel=1e-12, abs=1e-14)
    if same_nodes:
        bn = topology.boundary_nodes(before)
        assert np.array_equal(after.points[bn], before.points[bn])


# -- Laplacian smoothing ------------------------------------------------------------------------------


@given(kind=st.sampled_from(sorted(GRIDS)), nx=st.integers(3, 8), ny=st.integers(3, 8),
       jitter=st.floats(0.0, 0.4), seed=st.integers(0, 2 ** 16))
@FAST
def test_constrained_laplacian_on_random_grids(kind, nx, ny, jitter, seed):
    m = GRIDS[kind](nx, ny, jitter, seed)
    assume(planar_valid_input(m))
    snap = snapshot(m)
    out = smooth.laplacian(m)
    assert_untouched(m, snap)
    assert_common(m, out)
    assert all(np.array_equal(a.data, b.data) for a, b in zip(m.cells, out.cells))
    q0, mean0 = worst(m)
    q1, mean1 = worst(out)
    assert q1 >= q0
    if jitter >= 0.1:
        assert mean1 > mean0


@pytest.mark.parametrize("kind", sorted(GRIDS))
def test_laplacian_restores_a_jittered_grid(kind):
    m = GRIDS[kind](12, 10, 0.35, 7)
    out = smooth.laplacian(m, sweeps=30)
    assert_common(m, out)
    q0, mean0 = worst(m)
    q1, mean1 = worst(out)
    assert q1 > q0 and mean1 > mean0
    # the fixed point of Laplacian smoothing on a structured grid is the regular grid (mixed: a node between
    # the halves has an odd number of neighbours, so its centroid is elsewhere)
    if kind != "mixed":
        assert np.abs(out.points - GRIDS[kind](12, 10).points).max() < 0.05 * (1 / 12)


def test_unconstrained_laplacian_is_gauss_seidel():
    m = tri_grid(6, 5, 0.3, 1)
    P = m.points.copy()
    nb = {i: set() for i in range(len(P))}
    for a, b in topology.edges(m):
        nb[a].add(b)
        nb[b].add(a)
    bn = topology.boundary_nodes(m)
    for _ in range(2):
        for v in range(len(P)):
            if not bn[v]:
                c = P[sorted(nb[v])].mean(axis=0)
                P[v] = P[v] + 0.7 * (c - P[v])
    out = smooth.laplacian(m, sweeps=2, constrained=False, relax=0.7)
    assert np.allclose(out.points, P, rtol=0, atol=1e-14)


def test_constrained_laplacian_refuses_an_inverting_move():
    m = star_mesh()
    bad = smooth.laplacian(m, sweeps=1, constrained=False)
    assert not validity.check(bad).valid  # the centroid of the ring lies outside the star's kernel
    out = smooth.laplacian(m, sweeps=5)
    assert validity.check(out).valid
    assert worst(out)[0] >= worst(m)[0]
    opt = smooth.optimize(m)
    assert validity.check(opt).valid and worst(opt)[0] > worst(m)[0]


def test_fixed_nodes_stay():
    m = tri_grid(8, 8, 0.3, 2)
    fixed = np.arange(0, m.n_points, 3)
    out = smooth.laplacian(m, fixed=fixed)
    assert np.array_equal(out.points[fixed], m.points[fixed])
    mask = np.zeros(m.n_points, bool)
    mask[fixed] = True
    assert np.array_equal(smooth.optimize(m, fixed=mask).points[mask], m.points[mask])
    assert not np.array_equal(out.points[~mask], m.points[~mask])


def test_data_is_carried_over():
    m = tri_grid(6, 6, 0.3, 4)
    m = Mesh(m.points, m.cells, point_data={"id": np.arange(m.n_points)},
             cell_data={"tag": [np.arange(len(m.cells[0]), dtype=float)]})
    for out in (smooth.laplacian(m), smooth.optimize(m), swap.delaunay_flips(m), swap.quality_flips(m)):
        assert np.array_equal(out.point_data["id"], m.point_data["id"])
        assert np.array_equal(out.cell_data["tag"][0], m.cell_data["tag"][0])
        assert out.point_data["id"] is not m.point_data["id"]


@pytest.mark.parametrize("kind", ["triangle", "quad"])
def test_classified_nodes_slide_along_straight_model_edges(kind):
    m = classify_square(GRIDS[kind](8, 7, 0.3, 4))
    m = slide_boundary(m, 0.35, 5)
    assert validity.check(m).valid
    for out in (smooth.laplacian(m), smooth.optimize(m)):
        assert_common(m, out, same_nodes=False)
        pe = m.point_entity
        corner = pe[:, 0] == 0
        assert np.array_equal(out.points[corner], m.points[corner])
        # each side node is still exactly on its side, and the sides moved
        for side, (axis, value) in enumerate([(1, 0.0), (0, 1.0), (1, 1.0), (0, 0.0)], start=1):
            on = (pe[:, 0] == 1) & (pe[:, 1] == side)
            assert np.all(out.points[on, axis] == value)
            assert np.all((out.points[on, 1 - axis] > 0) & (out.points[on, 1 - axis] < 1))
        assert not np.array_equal(out.points[pe[:, 0] == 1], m.points[pe[:, 0] == 1])
        assert worst(out)[0] >= worst(m)[0]
    # with slide=False they are fixed like unclassified boundary nodes
    still = smooth.laplacian(m, slide=False)
    bn = topology.boundary_nodes(m)
    assert np.array_equal(still.points[bn], m.points[bn])


def test_model_edge_node_at_a_kink_does_not_move():
    m = classify_square(tri_grid(6, 6, 0.2, 3))
    p = m.points.copy()
    kink = np.flatnonzero((p[:, 1] == 0) & (np.abs(p[:, 0] - 0.5) < 1e-12))[0]
    p[kink, 1] = -0.05  # the bottom side bends at this node, which stays classified on model edge 1
    m = Mesh(p, m.cells, point_entity=m.point_entity)
    out = smooth.laplacian(m, sweeps=10)
    assert np.array_equal(out.points[kink], p[kink])
    assert_common(m, out, same_nodes=False)


@pytest.mark.parametrize("kind", sorted(GRIDS))
def test_surface_laplacian_stays_close_to_the_surface(kind):
    f = lambda x, y: 0.3 * (x * x + y * y)  # noqa: E731
    m = lifted(GRIDS[kind](12, 12, 0.35, 3), f)
    out = smooth.laplacian(m)
    assert_common(m, out)
    assert worst(smooth.optimize(m))[0] >= worst(m)[0]
    q0, mean0 = worst(m)
    q1, mean1 = worst(out)
    assert q1 >= q0 and mean1 > mean0
    h = 1 / 12
    off = np.abs(out.points[:, 2] - f(out.points[:, 0], out.points[:, 1]))
    assert off.max() < 0.02 * h  # tangent-plane moves: off the surface by O(step^2 curvature)


def test_roof_crease_is_kept_by_smoothing():
    m, crease = roof(10, 8, 0.3, 1)
    d, dcrease = diagonal_roof(10, 0.3, 1)
    for out in (smooth.laplacian(m), smooth.optimize(m)):
        assert validity.check(out).valid
        assert np.array_equal(out.points[crease], m.points[crease])
        assert np.abs(out.points[:, 2] - 0.5 * np.abs(out.points[:, 0] - 0.5)).max() < 1e-12
        assert worst(out)[0] >= worst(m)[0]
    for out in (smooth.laplacian(d), smooth.optimize(d)):
        assert np.array_equal(out.points[dcrease], d.points[dcrease])
        assert np.abs(out.points[:, 2] - 0.5 * np.abs(out.points[:, 0] - out.points[:, 1])).max() < 1e-12


# -- optimisation-based smoothing ---------------------------------------------------------------------


@given(kind=st.sampled_from(sorted(GRIDS)), nx=st.integers(3, 7), ny=st.integers(3, 7),
       jitter=st.floats(0.0, 0.4), seed=st.integers(0, 2 ** 16), metric=st.sampled_from(sorted(
           ["radius_ratio", "scaled_jacobian", "shape_ratio"])))
@FAST
def test_optimize_never_lowers_the_worst_quality(kind, nx, ny, jitter, seed, metric):
    m = GRIDS[kind](nx, ny, jitter, seed)
    assume(planar_valid_input(m))
    snap = snapshot(m)
    out = smooth.optimize(m, metric=metric)
    assert_untouched(m, snap)
    assert_common(m, out)
    assert worst(out, metric)[0] >= worst(m, metric)[0]



@given(nx=st.integers(3, 7), ny=st.integers(3, 7), jitter=st.floats(0.1, 0.4), seed=st.integers(0, 2 ** 16),
       below=st.floats(20.0, 50.0))
@FAST
def test_polish_moves_only_the_nodes_of_bad_triangles_and_never_lowers_the_worst(nx, ny, jitter, seed, below):
    m = tri_grid(nx, ny, jitter, seed)
    assume(planar_valid_input(m))
    snap = snapshot(m)
    out = smooth.polish(m, below=below)
    assert_untouched(m, snap)
    assert_common(m, out)
    T = m.cells_of("triangle")
    bad = quality.measure(m, "min_angle") < below
    may_move = np.zeros(m.n_points, dtype=bool)
    may_move[T[bad].ravel()] = True
    moved = np.any(out.points != m.points, axis=1)
    assert not np.any(moved & ~may_move)
    assert worst(out, "shape_ratio")[0] >= worst(m, "shape_ratio")[0]

@given(nx=st.integers(3, 8), ny=st.integers(3, 8), jitter=st.floats(0.0, 0.4), seed=st.integers(0, 2 ** 16),
       classified=st.booleans(), share=st.floats(0.05, 1.0))
@FAST
def test_polish_planar_path_moves_nodes_as_the_submesh_path(nx, ny, jitter, seed, classified, share):
    # polish's planar path (no sliding) builds the stars' arrays from the whole mesh in one kernel; it must
    # give, bit for bit, what optimize on the submesh of the stars gives (boundary, classified and corner
    # nodes fixed by the same rules, the same node order, floor and orientation)
    m = tri_grid(nx, ny, jitter, seed)
    if classified:
        m = classify_square(m)
    assume(planar_valid_input(m))
    free = np.random.default_rng(seed).random(m.n_points) < share
    T = m.cells_of("triangle")
    a = smooth._polish_planar(m, T, free, 3, "shape_ratio")
    b = smooth._polish_submesh(m, T, free, 3, "shape_ratio", False)
    assert np.array_equal(a.points, b.points)
    moved = np.any(a.points != m.points, axis=1)
    assert not np.any(moved & ~free)


def test_polish_planar_path_is_not_comparing_still_meshes():
    # the comparison above means something only if the paths move nodes: on a jittered grid they do
    m = classify_square(tri_grid(6, 6, 0.3, 7))
    free = np.ones(m.n_points, dtype=bool)
    T = m.cells_of("triangle")
    a = smooth._polish_planar(m, T, free, 3, "shape_ratio")
    assert np.count_nonzero(np.any(a.points != m.points, axis=1)) >= 5
    assert np.array_equal(a.points, smooth._polish_submesh(m, T, free, 3, "shape_ratio", False).points)


def test_optimize_finds_the_best_position_of_a_lone_node():
    m = star_mesh()
    out = smooth.optimize(m, sweeps=1)
    # brute force: the best worst-triangle over a fine grid of positions for the free node
    ring = m.points[1:, :2]
    g = np.linspace(-1.0, 1.0, 801)
    X, Y = np.meshgrid(g, g)
    c = np.column_stack([X.ravel(), Y.ravel()])
    a, b = ring[None, :, :], np.roll(ring, -1, axis=0)[None, :, :]
    p = c[:, None, :]
    la, lb, lc = (np.linalg.norm(u, axis=2) for u in (a - p, b - a, p - b))
    cr = (a - p)[..., 0] * (b - p)[..., 1] - (a - p)[..., 1] * (b - p)[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        rr = np.where(cr > 0, 4 * cr ** 2 / (la * lb * lc * (la + lb + lc)), -1).min(axis=1)
    assert worst(out)[0] >= rr.max() - 1e-3


def test_exact_kernels():
    # float arithmetic calls this triangle counter-clockwise; it is clockwise (Shewchuk's example)
    u = np.spacing(0.5)
    P = np.array([[0.5 - 47 * u, 0.5 - 55 * u, 0], [12, 12, 0], [24, 24, 0]])
    assert np.cross(P[1] - P[0], P[2] - P[0])[2] > 0
    E, refn = np.array([[0, 1, 2, -1]]), np.array([[0.0, 0.0, 1.0]])
    assert not smooth.element_valid(P, E, 0, refn, True)
    assert smooth.element_valid(P[[2, 1, 0]], E, 0, refn, True)
    # on_segment: exactly on the line and strictly between its ends
    Q = np.array([[0.0, 0.0, 0.0], [3.0, 1.0, 0.0]])
    assert smooth.on_segment(Q, 0, 1, 1.5, 0.5, 0.0, True)
    assert not smooth.on_segment(Q, 0, 1, 4.5, 1.5, 0.0, True)  # on the line, beyond the end
    assert not smooth.on_segment(Q, 0, 1, 0.0, 0.0, 0.0, True)  # an end
    assert not smooth.on_segment(Q, 0, 1, 1.5, 0.5 + np.spacing(0.5), 0.0, True)
    Q3 = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]])
    assert smooth.on_segment(Q3, 0, 1, 1.0, 1.0, 1.0, False)
    assert not smooth.on_segment(Q3, 0, 1, 1.0, 1.0, 1.0 + np.spacing(1.0), False)


def sweep_triangulation(points):
    """A triangulation of the convex hull of points in general position, far from Delaunay: points in x order,
    each joined to the hull edges it sees (exact orient2d).  Counter-clockwise triangles."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    a, b, c = (int(i) for i in order[:3])
    if orient2d(*points[a], *points[b], *points[c]) < 0:
        b, c = c, b
    tris = [(a, b, c)]
    hull = [a, b, c]  # counter-clockwise
    for p in (int(i) for i in order[3:]):
        k = len(hull)
        vis = [orient2d(*points[hull[i]], *points[hull[(i + 1) % k]], *points[p]) < 0 for i in range(k)]
        start = next(i for i in range(k) if vis[i] and not vis[i - 1])
        i = start
        while vis[i % k]:
            tris.append((hull[(i + 1) % k], hull[i % k], p))
            i += 1
        # hull: ... hull[start], p, hull[i], ...
        keep = [hull[(i + j) % k] for j in range(k - (i - start) + 1)]
        hull = keep + [p]
    return np.array(tris, dtype=np.int64)


def reference_delaunay(points):
    try:
        from scipy.spatial import Delaunay
    except ImportError:  # the numpy 1.26 environment has no scipy
        from meshcore.tri.delaunay import delaunay

        return delaunay(points)
    return Delaunay(points).simplices


def random_disk(n=400, ring=40, seed=0):
    """Random points in a disk inside a ring of points on the unit circle, Delaunay-triangulated by flips."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, ring, endpoint=False)
    r = 0.93 * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    pts = np.vstack([np.c_[np.cos(t), np.sin(t)], np.c_[r * np.cos(a), r * np.sin(a)]])
    return swap.delaunay_flips(Mesh(pts, [("triangle", sweep_triangulation(pts))]))


def test_optimize_beats_laplacian_on_the_worst_element():
    m = random_disk()
    lap, opt = smooth.laplacian(m), smooth.optimize(m)
    for out in (lap, opt):
        assert_common(m, out)
    assert worst(opt)[0] > worst(lap)[0] > worst(m)[0]
    assert worst(opt)[1] > worst(m)[1]


# -- flips --------------------------------------------------------------------------------------------


def halfedge_dict(T):
    return {(int(t[k]), int(t[(k + 1) % 3])): (i, k) for i, t in enumerate(T) for k in range(3)}


def canonical(T):
    t = np.sort(np.asarray(T), axis=1)
    return {tuple(r) for r in t.tolist()}


def constrained_edges(mesh):
    """Boundary edges, line cells and region interfaces: the edges flips must keep."""
    f = topology.facets(mesh)
    ent = np.concatenate([mesh.cells[i].entity for i in mesh.element_blocks()])
    o = f.owners
    keep = (f.count != 2) | (ent[o[:, 0]] != ent[np.maximum(o[:, 1], 0)])
    out = {tuple(sorted(e)) for e in f.nodes[keep][:, :2].tolist()}
    for b in mesh.cells:
        if b.type == "line":
            out |= {tuple(sorted(e)) for e in b.data.tolist()}
    return out


def assert_locally_delaunay(mesh):
    T = mesh.cells_of("triangle")
    P = mesh.points[:, :2]
    cons = constrained_edges(mesh)
    he = halfedge_dict(T)
    for (u, v), (i, k) in he.items():
        if (v, u) not in he or tuple(sorted((u, v))) in cons:
            continue
        j, l_ = he[(v, u)]
        c, d = T[i, (k + 2) % 3], T[j, (l_ + 2) % 3]
        assert incircle(*P[u], *P[v], *P[c], *P[d]) <= 0, (u, v)


@given(n=st.integers(3, 150), seed=st.integers(0, 2 ** 16))
@FAST
def test_delaunay_flips_give_the_delaunay_triangulation(n, seed):
    pts = np.random.default_rng(seed).uniform(-1, 1, (n, 2))  # general position with probability one
    m = Mesh(pts, [("triangle", sweep_triangulation(pts))])
    snap = snapshot(m)
    out = swap.delaunay_flips(m)
    assert_untouched(m, snap)
    assert_common(m, out)
    assert canonical(out.cells[0].data) == canonical(reference_delaunay(pts))
    assert_locally_delaunay(out)


@given(nx=st.integers(3, 8), ny=st.integers(3, 8), jitter=st.floats(0.0, 0.4), seed=st.integers(0, 2 ** 16),
       classified=st.booleans())
@FAST
def test_delaunay_flips_keep_constraints(nx, ny, jitter, seed, classified):
    base = tri_grid(nx, ny, jitter, seed)
    assume(planar_valid_input(base))
    T = base.cells[0].data
    regions = np.where(base.points[T].mean(axis=1)[:, 0] < 0.5, 1, 2)
    if classified:  # boundary, interface and a few interior edges as line cells
        m = classify_square(base, regions)
        rng = np.random.default_rng(seed)
        interface = np.array(sorted(constrained_edges(m) - {tuple(sorted(e)) for e in m.cells[1].data.tolist()}))
        interior = np.array(sorted(edge_set(base) - constrained_edges(m)))
        lines = np.vstack([interface, interior[rng.choice(len(interior), min(3, len(interior)), replace=False)]])
        cells = m.cells + [CellBlock("line", lines, np.full(len(lines), 9))]
        data = [regions.astype(float), np.zeros(len(m.cells[1])), np.zeros(len(lines))]
    else:  # two regions, no line cells: the interface is constrained by the element entities alone
        m = base
        cells = [CellBlock("triangle", T, regions)]
        data = [regions.astype(float)]
    m = Mesh(m.points, cells, point_entity=m.point_entity, cell_data={"region": data})
    out = swap.delaunay_flips(m)
    assert_common(m, out)
    assert constrained_edges(m) <= edge_set(out)
    assert_locally_delaunay(out)
    for r in (1, 2):
        assert area(out, r) == pytest.approx(area(m, r), rel=1e-12)
    tri = out.cells[0]
    assert np.array_equal(out.cell_data["region"][0], tri.entity.astype(float))  # data stays with the slots
    assert np.array_equal(tri.entity, m.cells[0].entity)


def test_delaunay_flips_refuse_a_surface():
    with pytest.raises(MeshError):
        swap.delaunay_flips(lifted(tri_grid(3, 3), lambda x, y: x * y))


def improving_flip_exists(mesh, metric="radius_ratio"):
    """Brute force: a free edge of a strictly convex quadrilateral whose flip raises the pair's minimum."""
    T = mesh.cells_of("triangle")
    P = mesh.points
    cons = constrained_edges(mesh)
    he = halfedge_dict(T)
    edges = edge_set(mesh)

    def q(*tris):
        return quality.measure(Mesh(P, [("triangle", np.array(tris))]), metric).min()

    for (u, v), (i, k) in he.items():
        if u > v or (v, u) not in he or (u, v) in cons:
            continue
        j, l_ = he[(v, u)]
        c, d = int(T[i, (k + 2) % 3]), int(T[j, (l_ + 2) % 3])
        if tuple(sorted((c, d))) in edges:
            continue
        if orient2d(*P[u, :2], *P[d, :2], *P[c, :2]) <= 0 or orient2d(*P[d, :2], *P[v, :2], *P[c, :2]) <= 0:
            continue
        if q((u, d, c), (d, v, c)) > q((u, v, c), (v, u, d)) + 1e-9:
            return True
    return False


@given(nx=st.integers(3, 7), ny=st.integers(3, 7), jitter=st.floats(0.0, 0.4), seed=st.integers(0, 2 ** 16),
       metric=st.sampled_from(["radius_ratio", "scaled_jacobian", "shape_ratio"]))
@FAST
def test_quality_flips_raise_the_worst_and_leave_no_improving_flip(nx, ny, jitter, seed, metric):
    m = tri_grid(nx, ny, jitter, seed)
    assume(planar_valid_input(m))
    snap = snapshot(m)
    out = swap.quality_flips(m, metric=metric)
    assert_untouched(m, snap)
    assert_common(m, out)
    assert worst(out, metric)[0] >= worst(m, metric)[0]
    assert worst(out, metric)[1] >= worst(m, metric)[1] - 1e-12 or jitter == 0
    assert not improving_flip_exists(out, metric)


@pytest.mark.parametrize("seed", [2, 3])
def test_quality_flips_on_a_surface_keep_the_crease(seed):
    m, crease = diagonal_roof(10, 0.3, seed)
    out = swap.quality_flips(m)
    assert validity.check(out).valid
    assert np.array_equal(out.points, m.points)
    g = topology.edges(m)
    along = {tuple(e) for e in g[crease[g].all(axis=1)].tolist()}
    assert along <= edge_set(out)
    # no triangle spans the crease: each lies on one side of it
    d = out.points[out.cells[0].data][:, :, 0] - out.points[out.cells[0].data][:, :, 1]
    assert np.all((d <= 0).all(axis=1) | (d >= 0).all(axis=1))
    assert worst(out)[0] >= worst(m)[0] and worst(out)[1] > worst(m)[1]
    # without the guard (a feature angle past the crease's) some flip would cross it
    loose = swap.quality_flips(m, feature_angle=80.0)
    assert not along <= edge_set(loose)
    # on a curved surface too: the worst never drops
    s = lifted(tri_grid(8, 8, 0.3, 5), lambda x, y: 0.4 * np.sin(2 * x) * y)
    so = swap.quality_flips(s)
    assert validity.check(so).valid and worst(so)[0] >= worst(s)[0]


def test_smoothing_and_flipping_together_after_delaunay():
    m = random_disk(300, 30, 1)
    out = swap.quality_flips(smooth.laplacian(swap.delaunay_flips(m)))
    assert_common(m, out)
    assert worst(out)[0] > worst(m)[0] and worst(out)[1] > worst(m)[1]


# -- edge collapse ------------------------------------------------------------------------------------


def collapse_legal(mesh, a, b, min_quality=0.25, metric="radius_ratio"):
    """Brute force, for an unclassified planar triangle mesh: can some allowed collapse of edge ab be done?"""
    T = mesh.cells_of("triangle")
    P = mesh.points
    bn = topology.boundary_nodes(mesh)
    if bn[a] and bn[b]:
        return False
    options = []
    if not bn[a] and not bn[b]:
        options.append((a, b, 0.5 * (P[a] + P[b])))
    if not bn[b]:
        options.append((a, b, P[a]))
    if not bn[a]:
        options.append((b, a, P[b]))
    for keep, gone, x in options:
        star = np.flatnonzero((T == keep).any(axis=1) | (T == gone).any(axis=1))
        nk = set(T[(T == keep).any(axis=1)].ravel()) - {keep}
        ng = set(T[(T == gone).any(axis=1)].ravel()) - {gone, keep}
        at = [t for t in star if keep in T[t] and gone in T[t]]
        if len(nk & ng) != len(at):
            continue  # link condition
        rest = np.array([t for t in star if t not in at])
        P2 = P.copy()
        P2[keep] = x
        T2 = np.where(T[rest] == gone, keep, T[rest])
        X = P2[T2]
        if (np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])[:, 2] <= 0).any():
            continue
        q_old = quality.measure(Mesh(P, [("triangle", T[star])]), metric).min()
        q_new = quality.measure(Mesh(P2, [("triangle", T2)]), metric).min()
        if q_new >= min(q_old, min_quality) + 1e-9:
            return True
    return False


def short_edges(mesh, h):
    e = topology.edges(mesh)
    L = np.linalg.norm(mesh.points[e[:, 1]] - mesh.points[e[:, 0]], axis=1)
    return e[L < h]


@given(nx=st.integers(3, 9), ny=st.integers(3, 9), jitter=st.floats(0.1, 0.45), seed=st.integers(0, 2 ** 16),
       frac=st.floats(0.3, 0.9))
@FAST
def test_merge_short_edges_on_random_grids(nx, ny, jitter, seed, frac):
    m = tri_grid(nx, ny, jitter, seed)
    assume(planar_valid_input(m))
    m.point_data["id"] = np.arange(m.n_points)
    m.cell_data["tag"] = [np.arange(len(m.cells[0]), dtype=float)]
    h = frac / max(nx, ny)
    snap = snapshot(m)
    out = swap.merge_short_edges(m, h)
    assert_untouched(m, snap)
    assert_common(m, out, same_nodes=False)
    # boundary nodes are unclassified, so all are fixed and kept
    bn = topology.boundary_nodes(m)
    ids = out.point_data["id"]
    assert set(np.flatnonzero(bn)) <= set(ids.tolist())
    assert np.array_equal(out.points[np.isin(ids, np.flatnonzero(bn))], m.points[bn])
    assert worst(out)[0] >= min(worst(m)[0], 0.25) - 1e-12
    # surviving triangles keep their data row: the same nodes as before, but for nodes merged away
    gone = np.setdiff1d(np.arange(m.n_points), ids)
    orig = m.cells[0].data[out.cell_data["tag"][0].astype(int)]
    assert np.all((ids[out.cells[0].data] == orig) | np.isin(orig, gone))
    for e in short_edges(out, h):
        assert not collapse_legal(out, *e)
    assert out.n_points < m.n_points or len(short_edges(m, h)) == 0 or not any(
        collapse_legal(m, *e) for e in short_edges(m, h))


def test_merge_short_edges_removes_a_cluster_and_keeps_data():
    m = tri_grid(8, 8, 0.0)
    p = m.points.copy()
    # squeeze one interior node toward its neighbour: one very short edge
    v = 4 * 9 + 4
    p[v] = p[v + 1] + np.array([-0.01, 0.0, 0.0])
    m = Mesh(p, m.cells, point_data={"id": np.arange(m.n_points)},
             cell_data={"tag": [np.arange(len(m.cells[0]), dtype=float)]})
    out = swap.merge_short_edges(m, 0.05)
    assert_common(m, out, same_nodes=False)
    assert out.n_points == m.n_points - 1 and len(out.cells[0]) == len(m.cells[0]) - 2
    assert len(short_edges(out, 0.05)) == 0
    # each surviving triangle's tag names its original row; its nodes are the original ones (v merged away)
    ids = out.point_data["id"]
    tags = out.cell_data["tag"][0].astype(int)
    orig = m.cells[0].data[tags]
    now = ids[out.cells[0].data]
    merged = np.flatnonzero(~np.isin(np.arange(m.n_points), ids))
    assert len(merged) == 1
    assert np.all((now == orig) | np.isin(orig, merged))


def test_merge_short_edges_on_classified_boundary():
    m = classify_square(tri_grid(8, 8, 0.2, 6))
    p = m.points.copy()
    bottom = np.flatnonzero((p[:, 1] == 0) & (p[:, 0] > 0) & (p[:, 0] < 1))
    p[bottom[2], 0] = p[bottom[3], 0] - 0.01  # a short edge along model edge 1
    kink = bottom[5]
    p[kink, 1] = -0.02  # a bent spot of model edge 1: its node cannot leave
    p[kink, 0] = p[bottom[6], 0] - 0.01
    m = Mesh(p, m.cells, point_entity=m.point_entity, point_data={"id": np.arange(m.n_points)})
    assert validity.check(m).valid
    out = swap.merge_short_edges(m, 0.03)
    r = validity.check(out)
    assert r.valid, r.summary()  # lines still cover the boundary exactly
    ids = out.point_data["id"]
    assert kink in ids
    assert bottom[2] not in ids or bottom[3] not in ids
    corners = np.flatnonzero(m.point_entity[:, 0] == 0)
    assert set(corners) <= set(ids.tolist())
    keep_pe = out.point_entity
    assert np.array_equal(keep_pe, m.point_entity[ids])
    # every node on model edge 1 is still on the bottom side (or is the kink it was)
    on1 = (keep_pe[:, 0] == 1) & (keep_pe[:, 1] == 1)
    assert np.all((out.points[on1, 1] == 0) | (ids[on1] == kink))
    assert area(out) == pytest.approx(area(m), rel=1e-12)


def test_merge_short_edges_never_merges_two_fixed_nodes():
    m = tri_grid(6, 6, 0.2, 1)
    p = m.points.copy()
    p[1, 0] = 0.01  # a short boundary edge (0, 1) between unclassified, hence fixed, boundary nodes
    m = Mesh(p, m.cells)
    out = swap.merge_short_edges(m, 0.05)
    assert out.n_points == m.n_points and edge_set(out) == edge_set(m)
    assert swap.merge_short_edges(m, 0.05, fixed=[7, 8]).n_points == m.n_points  # fixed interior nodes too


def closed_surface():
    """A closed triangulated surface with a separating triangle (a, e, f): a triangular prism whose top face is
    a cone to an extra vertex t, so merging a with e would pinch the cone off."""
    a, e, f, b, g, h, t = range(7)
    P = np.array([[1, 0, 1], [-0.5, 0.87, 1], [-0.5, -0.87, 1], [1, 0, 0], [-0.5, 0.87, 0], [-0.5, -0.87, 0],
                  [0, 0, 1.2]], float)
    T = [(a, e, t), (e, f, t), (f, a, t), (b, h, g), (a, g, e), (a, b, g), (e, g, h), (e, h, f), (f, h, b),
         (f, b, a)]
    return Mesh(P, [("triangle", np.array(T))])


def test_merge_short_edges_keeps_a_closed_surface_manifold():
    m = closed_surface()
    f = topology.facets(m)
    assert (f.count == 2).all() and validity.check(m).valid
    # only edge (a, e) short: its ends share a third neighbour f, so the link condition refuses it
    mid = 0.5 * (m.points[0] + m.points[1])
    only_ae = lambda x: np.where(np.linalg.norm(x - mid, axis=1) < 1e-9, 10.0, 0.0)  # noqa: E731
    same = swap.merge_short_edges(m, only_ae, min_quality=0.0, feature_angle=180.0)
    assert same.n_points == m.n_points
    out = swap.merge_short_edges(m, 10.0, min_quality=0.0, feature_angle=180.0)  # anything, if topology allows
    T = out.cells[0].data
    f = topology.facets(out)
    assert (f.count == 2).all()  # closed and manifold
    assert len(np.unique(np.sort(T, axis=1), axis=0)) == len(T)  # no duplicate triangle
    assert not validity.check(out).misoriented_facets.size
    assert out.n_points - len(f.count) + len(T) == 2  # still a sphere
    assert out.n_points == 4  # collapsed down to the smallest one, a tetrahedron


def test_merge_short_edges_with_a_size_field():
    m = tri_grid(10, 10, 0.3, 8)
    h = lambda x: np.where(x[:, 0] < 0.5, 0.09, 0.0)  # noqa: E731
    out = swap.merge_short_edges(m, h, min_quality=0.0)
    assert_common(m, out, same_nodes=False)
    right = m.points[:, 0] > 0.5
    ids = {tuple(r) for r in np.round(out.points, 15).tolist()}
    assert all(tuple(r) in ids for r in np.round(m.points[right], 15).tolist())
    assert out.n_points < m.n_points


def test_merge_short_edges_on_a_surface_keeps_the_crease():
    m, crease = roof(10, 8, 0.35, 3)
    out = swap.merge_short_edges(m, 0.06)
    assert validity.check(out).valid
    assert out.n_points < m.n_points
    assert np.abs(out.points[:, 2] - 0.5 * np.abs(out.points[:, 0] - 0.5)).max() < 1e-12
    kept = {tuple(r) for r in out.points.tolist()}
    assert all(tuple(r) in kept for r in m.points[crease].tolist())


# -- input handling -----------------------------------------------------------------------------------


def test_bad_input_is_refused():
    from meshes import tet_grid

    with pytest.raises(MeshError, match="triangle and quad"):
        smooth.laplacian(tet_grid(2))
    with pytest.raises(MeshError, match="min_angle"):
        smooth.optimize(tri_grid(3, 3), metric="min_angle")
    with pytest.raises(MeshError, match="quads"):
        swap.merge_short_edges(quad_grid(3, 3), 0.1)
    with pytest.raises(MeshError, match="out of range"):
        smooth.laplacian(tri_grid(3, 3), fixed=[100])
    with pytest.raises(MeshError, match="size function"):
        swap.merge_short_edges(tri_grid(3, 3), lambda x: np.ones(2))


def test_element_quality_is_the_measured_one():
    m = mixed_grid(8, 4, 0.3, 1)
    m = Mesh(m.points, [CellBlock("triangle", m.cells[0].data[::4]), m.cells[1]])  # fewer triangles than quads
    q = element_quality(m)
    tri = m.cells[0]
    assert np.allclose(q[:len(tri)], quality.measure(m, "radius_ratio")[:len(tri)])
    assert np.allclose(q[len(tri):], quality.measure(m, "scaled_jacobian")[len(tri):])
    flipped = Mesh(m.points, [CellBlock("triangle", tri.data[:, ::-1]), m.cells[1]])
    assert (element_quality(flipped)[:len(tri)] < 0).all()  # the quads' orientation wins the majority


def replay(T, pairs):
    """The triangles after flipping each node pair's edge in order, done naively on a list."""
    T = [list(t) for t in T]
    for u, v in pairs.tolist():
        two = [i for i, t in enumerate(T) if u in t and v in t]
        assert len(two) == 2, "a logged flip is not an interior edge at its turn"
        c = [w for w in T[two[0]] if w not in (u, v)][0]
        d = [w for w in T[two[1]] if w not in (u, v)][0]
        # keep the orientation of the first triangle: (u, v, c) -> (u, d, c) and (d, v, c)
        t0 = T[two[0]]
        k = t0.index(c)
        a, b = t0[(k + 1) % 3], t0[(k + 2) % 3]
        T[two[0]], T[two[1]] = [a, d, c], [d, b, c]
    return T


@pytest.mark.parametrize("mode", ["quality", "delaunay"])
def test_flip_sequence_replays_to_the_same_triangles(mode):
    mesh = tri_grid(8, 6, jitter=0.35, seed=4)
    out, pairs = swap.flip_sequence(mesh, mode)
    assert len(pairs) > 5
    same = out.cells_of("triangle")
    mine = replay(mesh.cells_of("triangle"), pairs)
    assert {frozenset(t) for t in mine} == {frozenset(t.tolist()) for t in same}
    reference = swap.quality_flips(mesh) if mode == "quality" else swap.delaunay_flips(mesh)
    assert np.array_equal(reference.cells_of("triangle"), same)
