"""Quadtree meshing: properties that would catch a wrong mesh or a wrong tree.

On every mesh (``check_mesh``): ``validity.check`` passes; every triangle is
counter-clockwise (exact orient2d); the edges used by one triangle only are
exactly the discretised segments on the domain's boundary (no hanging node,
no gap, no overlap) and every discretised segment is an edge; the triangles'
area equals the domain's (exact Fractions, to 1e-12 relative: the boundary
cut points are rounded); no centroid in a hole or outside; the boundary nodes
are the discretised ones, unmoved by smoothing; free points are nodes.  On
the tree: the 2:1 rule across every shared edge, found by brute force over
pairs of leaves; the hashed O(1) neighbours against point location; every
template cell inside the domain with its corners NEAR sides off the
boundary; a narrow slot split.  Templates: each of the 16 patterns of
midside nodes tiles its cell with right isosceles triangles (45 degrees) and
shows exactly the midside nodes its neighbours need; the outer sides of the
templates' union against a brute-force count.  Sizes: uniform, graded,
max_area and region bounds; smoothing never lowers the worst radius ratio.
Hypothesis: random star polygons with holes, with and without keep_boundary.
"""


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planar_checks import check_planar_mesh, square
from rings import circle, in_polygon

from meshcore import MeshError, quality
from meshcore.domain import PlanarDomain
from meshcore.sizing import PointSource, Uniform
from meshcore.tri import quadtree as qt
from meshcore.tri.quadtree import quadtree
from meshcore.tri.regions import method_field

# -- shapes ----------------------------------------------------------------------------------------


def l_shape():
    return np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)


def gear(teeth=12, r0=1.0, r1=1.25, per=4):
    """A gear outline: ``teeth`` trapezoidal teeth, alternately at radius r1 and r0."""
    t = np.arange(teeth * per) * 2 * np.pi / (teeth * per)
    r = np.where((np.arange(teeth * per) % per) < per // 2, r1, r0)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def star(n=7, r0=0.45, r1=1.0):
    t = np.arange(2 * n) * np.pi / n
    r = np.where(np.arange(2 * n) % 2 == 0, r1, r0)
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def plate():
    outer = np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float)
    holes = [circle((1, 1), 0.5, 64), circle((3, 1), 0.3, 48, 0.1),
             np.array([[1.9, 0.3], [2.1, 0.3], [2.1, 1.7], [1.9, 1.7]])]
    return outer, holes


def square_with_holes():
    return square(), [circle((0.3, 0.3), 0.12, 24), circle((0.7, 0.65), 0.18, 32, 0.2)]


CASES = {
    "square": (square(), [], 0.05),
    "square with holes": (*square_with_holes(), 0.04),
    "L-shape": (l_shape(), [], 0.1),
    "gear": (gear(), [], 0.05),
    "star with a hole": (star(), [circle((0.0, 0.0), 0.2, 20)], 0.04),
    "plate": (*plate(), 0.05),
}


# -- the checker ----------------------------------------------------------------------------------


def edge_count(tris):
    e = np.sort(np.vstack([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    return u, c


def check_mesh(domain, mesh, outers, holes=()):
    """Assert the properties of a quadtree mesh of ``domain`` (outer rings, hole rings): every planar mesh's
    (``check_planar_mesh``), then no hanging node or gap, and every centroid inside."""
    check_planar_mesh(domain, mesh, outers, holes)
    P = mesh.points[:, :2]
    tris = mesh.cells_of("triangle")
    lines = mesh.cells_of("line")
    u, c = edge_count(tris)
    assert c.max() <= 2, "an edge has more than two triangles"
    once = {tuple(e) for e in u[c == 1]}
    seg = {tuple(e) for e in np.sort(lines, axis=1)}
    assert once <= seg, "an edge with one triangle is not a segment: a hanging node or a gap"
    assert seg <= {tuple(e) for e in u}, "a segment is not an edge"
    cen = P[tris].mean(axis=1)
    inside = np.zeros(len(cen), bool)
    for o in outers:
        inside |= in_polygon(cen, o)
    assert inside.all(), "a triangle lies outside"


def leaves(tree):
    leaf = np.flatnonzero(tree.child < 0)
    s = tree.side()[leaf]
    x0 = tree.X0 + tree.ix[leaf] * s
    y0 = tree.Y0 + tree.iy[leaf] * s
    return leaf, x0, y0, s


def edge_neighbour_levels(tree):
    """(level, level) of every pair of leaves sharing a piece of edge of positive length (brute force)."""
    leaf, x0, y0, s = leaves(tree)
    x1, y1 = x0 + s, y0 + s
    tol = 1e-12 * tree.S
    lev = tree.lev[leaf]
    out = []
    for k in range(len(leaf)):
        touch_x = (np.abs(x1 - x0[k]) < tol) | (np.abs(x0 - x1[k]) < tol)
        overlap_y = np.minimum(y1, y1[k]) - np.maximum(y0, y0[k]) > tol
        touch_y = (np.abs(y1 - y0[k]) < tol) | (np.abs(y0 - y1[k]) < tol)
        overlap_x = np.minimum(x1, x1[k]) - np.maximum(x0, x0[k]) > tol
        nb = np.flatnonzero((touch_x & overlap_y) | (touch_y & overlap_x))
        out.extend((lev[k], lev[j]) for j in nb)
    return np.array(out)


# -- every shape: valid, exact, conforming ----------------------------------------------------------


@pytest.mark.parametrize("mode", ["gap", "clip"])
@pytest.mark.parametrize("name", list(CASES))
def test_shapes_mesh_validly_with_exact_area(name, mode):
    outer, holes, h = CASES[name]
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = quadtree(d, size=h, boundary_cells=mode)
    check_mesh(d, m, [outer], holes)
    assert r.template_cells > 0 and r.template_min_angle >= 45.0 - 1e-9
    assert r.interior + r.boundary + r.exterior == sum(r.cells_per_level)
    assert r.smallest_angle > 15.0


def test_segments_and_boundary_nodes_are_the_discretised_ones():
    """The line block is the discretised domain's segments; smoothing moved no boundary node."""
    outer, holes = square_with_holes()
    d = PlanarDomain.from_loops([outer] + holes)
    f = Uniform(0.04)
    res = qt._mesh_arrays(d, f, False, None)
    m, _ = quadtree(d, size=f)
    dom = res.domain
    assert np.array_equal(m.points[:len(dom.points), :2], dom.points)
    L = np.sort(m.cells_of("line"), axis=1)
    assert np.array_equal(np.unique(L, axis=0), np.unique(np.sort(dom.segments, axis=1), axis=0))
    assert np.array_equal(m.cells[1].entity, dom.segment_markers)


def test_free_points_are_nodes():
    """Points on no segment must be mesh nodes: the tree treats them as point pieces of the boundary."""
    free = np.array([[0.5, 0.5], [0.123, 0.77], [0.9, 0.1001], [0.5, 0.52]])
    d = PlanarDomain.from_loops([square()], points=free)
    m, _ = quadtree(d, size=0.1)
    check_mesh(d, m, [square()])
    P = m.points[:, :2]
    for p in free:
        assert (P == p).all(axis=1).any(), "a free point is not a node"


def test_smoothing_never_lowers_the_worst_quality():
    outer, holes, h = CASES["plate"]
    d = PlanarDomain.from_loops([outer] + holes)
    m0, r0 = quadtree(d, size=h, smooth=False)
    m1, r1 = quadtree(d, size=h)
    q0, q1 = quality.measure(m0, "radius_ratio"), quality.measure(m1, "radius_ratio")
    assert np.array_equal(m0.cells_of("triangle"), m1.cells_of("triangle"))
    assert q1.min() >= q0.min() and q1.mean() >= q0.mean()
    assert r1.smallest_angle > r0.smallest_angle
    check_mesh(d, m1, [outer], holes)


def test_keep_boundary_uses_the_segments_as_given():
    d = PlanarDomain.from_loops([square()])
    m, r = quadtree(d, size=0.1, keep_boundary=True)
    check_mesh(d, m, [square()])
    assert len(m.cells_of("line")) == 4 and r.boundary_points == 4


# -- the tree ----------------------------------------------------------------------------------------


def test_two_to_one_balance_on_a_graded_tree():
    """A size jumping from 0.004 to 0.25 grades the tree over several levels only through the 2:1 splits;
    across every shared edge of the result levels differ by at most one."""
    d = PlanarDomain.from_loops([square()])

    def jump(p):
        return np.where(np.linalg.norm(p - [0.4, 0.3], axis=1) < 0.1, 0.004, 0.25)

    res = qt._mesh_arrays(d, method_field(d, jump, None, None, "quadtree"), False, None)
    tree = res.tree
    used = np.flatnonzero(res.report.cells_per_level)
    assert used[-1] - used[0] >= 4
    pairs = edge_neighbour_levels(tree)
    assert len(pairs) and np.abs(pairs[:, 0] - pairs[:, 1]).max() <= 1
    assert res.report.balance_splits > 0


def test_hashed_neighbours_agree_with_geometry():
    """The O(1) neighbour (hash of (level, i, j), else the first existing ancestor) is the leaf holding the
    point just across the middle of each side, whenever that leaf is not finer."""
    d = PlanarDomain.from_loops([l_shape()])
    res = qt._mesh_arrays(d, PointSource((0.9, 1.1), 0.01, 0.3, 1.0), False, None)
    t = res.tree
    tk, tv = t.hash()
    leaf, x0, y0, s = leaves(t)
    for d_ in range(4):
        q = np.column_stack([x0 + s * (0.5 + 0.5 * qt._DX[d_] * (1 + 1e-6)),
                             y0 + s * (0.5 + 0.5 * qt._DY[d_] * (1 + 1e-6))])
        inside_root = ((q >= [t.X0, t.Y0]) & (q < [t.X0 + t.S, t.Y0 + t.S])).all(axis=1)
        across = np.full(len(leaf), -1)
        across[inside_root] = qt._leaf_at(t.X0, t.Y0, t.S, t.child, q[inside_root])
        got = np.array([qt._neighbour(t.lev, t.ix, t.iy, t.child, tk, tv, c, d_) for c in leaf])
        coarse = across >= 0
        coarse[coarse] = t.lev[across[coarse]] <= t.lev[leaf[coarse]]
        assert np.array_equal(got[coarse], across[coarse])
        assert (got[~coarse] == -1).all()


def test_template_cells_lie_inside_and_away_from_the_boundary():
    """Classification by flooding: every template cell inside the domain (not in a hole), NEAR sides off it."""
    outer, holes, h = CASES["star with a hole"]
    d = PlanarDomain.from_loops([outer] + holes)
    res = qt._mesh_arrays(d, Uniform(h), False, None)
    tree = res.tree
    P = res.points
    T = res.triangles[res.template]
    cen = P[T].mean(axis=1)
    assert in_polygon(cen, outer).all() and not in_polygon(cen, holes[0]).any()
    # the corners of every template cell are at least NEAR times its side from every segment piece
    c = res.template_cells
    side = tree.side()[c]
    x0, y0 = tree.X0 + tree.ix[c] * side, tree.Y0 + tree.iy[c] * side
    q = np.concatenate([np.column_stack([x0 + dx * side, y0 + dy * side]) for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))])
    need = np.tile(side, 4)
    dom = res.domain
    a, b = dom.points[dom.segments[:, 0]], dom.points[dom.segments[:, 1]]
    ab = b - a
    t = np.clip(((q[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    dist = np.linalg.norm(q[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1).min(axis=1)
    assert (dist >= qt.NEAR * need * (1 - 1e-9)).all()
    r = res.report
    assert r.exterior > 0 and r.boundary > 0 and r.interior >= r.template_cells > 0


def test_narrow_gap_is_resolved():
    """A slot 0.01 wide in cells of size 0.1: the cells across it are split until no cell holds both sides."""
    outer = np.array([[0, 0], [1, 0], [1, 1], [0.31, 1], [0.31, 0.3], [0.3, 0.3], [0.3, 1], [0, 1]], float)
    d = PlanarDomain.from_loops([outer])
    m, r = quadtree(d, size=0.1, keep_boundary=True)
    check_mesh(d, m, [outer])
    assert r.gap_splits > 0


def test_min_level_refines_everywhere():
    d = PlanarDomain.from_loops([square()])
    _, r = quadtree(d, size=0.5, min_level=4)
    used = np.flatnonzero(r.cells_per_level)
    assert used[0] >= 4


# -- templates ---------------------------------------------------------------------------------------


def tree_with_finer_sides(mask):
    """A 4 x 4 level-2 grid whose cell (1, 1) has its side d neighbour split when bit d of mask is set."""
    t = qt._Tree(0.0, 0.0, 1.0, np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1, np.int64),
                 np.full(1, -1, np.int64), np.ones(1))
    t.split(np.array([0]), lambda p: np.ones(len(p)))
    t.split(np.arange(1, 5), lambda p: np.ones(len(p)))
    def cell(i, j):
        return int(np.flatnonzero((t.lev == 2) & (t.ix == i) & (t.iy == j))[0])
    for d in range(4):
        if mask & (1 << d):
            t.split(np.array([cell(1 + qt._DX[d], 1 + qt._DY[d])]), lambda p: np.ones(len(p)))
    return t, cell(1, 1)


@pytest.mark.parametrize("mask", range(16))
def test_each_of_the_16_templates(mask):
    """Right isosceles triangles tiling the cell, CCW, with a midside node exactly on the finer sides."""
    t, c = tree_with_finer_sides(mask)
    tk, tv = t.hash()
    lc = int(t.lev.max()) + 1
    M = (1 << lc) + 1
    keys, fan = qt._templates(t.lev, t.ix, t.iy, t.child, tk, tv, np.array([c]), lc)
    assert fan.all() == (mask != 0) and fan.any() == (mask != 0)
    X = np.stack([keys // M, keys % M], axis=-1).astype(np.int64)  # lattice coordinates, exact
    a, b, cc = X[:, 0], X[:, 1], X[:, 2]
    twice = (b[:, 0] - a[:, 0]) * (cc[:, 1] - a[:, 1]) - (cc[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    w = 1 << (lc - 2)
    assert (twice > 0).all() and twice.sum() == 2 * w * w
    assert len(keys) == (2 if mask == 0 else 4 + mask.bit_count())
    ang = qt._angles(X.reshape(-1, 2).astype(float), np.arange(3 * len(X)).reshape(-1, 3))
    assert np.allclose(ang, 45.0)
    # nodes on the cell's sides: the corners, plus the midpoint of side d exactly when d is finer
    x0 = y0 = w
    mids = {(x0 + w // 2, y0), (x0 + w, y0 + w // 2), (x0 + w // 2, y0 + w), (x0, y0 + w // 2)}
    nodes = {tuple(p) for p in X.reshape(-1, 2)}
    want = {tuple(m) for d, m in enumerate([(x0 + w // 2, y0), (x0 + w, y0 + w // 2), (x0 + w // 2, y0 + w),
                                            (x0, y0 + w // 2)]) if mask & (1 << d)}
    assert nodes & mids == want


def test_outer_edges_of_the_template_union():
    """The kernel's outer sides are exactly the template edges with one template triangle (brute force)."""
    outer, holes, _ = CASES["square with holes"]
    d = PlanarDomain.from_loops([outer] + holes)
    res = qt._mesh_arrays(d, PointSource((0.5, 0.5), 0.01, 0.08, 0.5), False, None)
    tree = res.tree
    tk, tv = tree.hash()
    template = np.zeros(len(tree.lev), bool)
    template[res.template_cells] = True
    lc = int(tree.lev.max()) + 1
    keys, _ = qt._templates(tree.lev, tree.ix, tree.iy, tree.child, tk, tv, res.template_cells, lc)
    okeys = qt._outer_edges(tree.lev, tree.ix, tree.iy, tree.child, tk, tv, res.template_cells, template, lc)
    directed = np.concatenate([keys[:, [0, 1]], keys[:, [1, 2]], keys[:, [2, 0]]])
    fwd = {tuple(e) for e in directed}
    once = {e for e in fwd if (e[1], e[0]) not in fwd}
    assert len(okeys) == len(once) and {tuple(e) for e in okeys} == once
    assert any(res.fan)  # the graded field makes transition cells


def test_template_triangles_have_45_degrees_before_smoothing():
    """The interior quality floor: every template triangle is right isosceles (45-45-90, radius ratio 0.828)."""
    d = PlanarDomain.from_loops([square()])
    res = qt._mesh_arrays(d, PointSource((0.3, 0.6), 0.01, 0.15, 0.7), False, None)
    T = res.triangles[res.template]
    ang = qt._angles(res.points, T)
    assert len(T) > 100 and ang.min() >= 45.0 - 1e-9
    from meshcore import CellBlock, Mesh

    rr = quality.measure(Mesh(res.points, [CellBlock("triangle", T)]), "radius_ratio")
    assert rr.min() >= 2 * (np.sqrt(2) - 1) - 1e-9


# -- sizes ------------------------------------------------------------------------------------------


def test_uniform_size_on_the_unit_square():
    """h = 0.05: the measured figures (528 triangles, smallest angle 38.4, mean radius ratio 0.853), less a margin."""
    d = PlanarDomain.from_loops([square()])
    m, _ = quadtree(d, size=0.05)
    check_mesh(d, m, [square()])
    rr = quality.measure(m, "radius_ratio")
    assert rr.mean() >= 0.84
    assert quality.measure(m, "min_angle").min() >= 35.0
    # cells of side within sqrt(2) of h, two triangles each
    assert 0.5 / 0.05 ** 2 <= len(rr) <= 4 / 0.05 ** 2


def test_graded_size_gives_graded_elements():
    d = PlanarDomain.from_loops([square()])
    f = PointSource((0.2, 0.3), 0.01, 0.1, 0.6)
    m, _ = quadtree(d, size=f)
    check_mesh(d, m, [square()])
    T = m.cells_of("triangle")
    P = m.points[:, :2]
    cen = P[T].mean(axis=1)
    u, v = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    size = np.sqrt(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))  # sqrt(2 area): the leg of a template
    dist = np.linalg.norm(cen - [0.2, 0.3], axis=1)
    near, far = dist < 0.05, dist > 0.7
    assert size[near].mean() < 0.02 and size[far].mean() > 0.05
    ratio = size / f(cen)
    assert 0.4 <= np.median(ratio) <= 1.2


def test_max_area_caps_the_size():
    d = PlanarDomain.from_loops([square()])
    m0, _ = quadtree(d, size=0.2)
    m, _ = quadtree(d, size=0.2, max_area=0.002)
    check_mesh(d, m, [square()])
    T = m.cells_of("triangle")
    P = m.points[:, :2]
    u, v = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    assert len(T) > 4 * len(m0.cells_of("triangle"))
    assert np.median(area) <= 0.002
    res = qt._mesh_arrays(d, method_field(d, 0.2, None, 0.002, "quadtree"), False, None, max_area=0.002)
    T = res.triangles[res.template]
    u, v = res.points[T[:, 1]] - res.points[T[:, 0]], res.points[T[:, 2]] - res.points[T[:, 0]]
    assert (0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])).max() <= 0.002


def test_default_size_and_regions():
    """size=None (the feature size); an inner interface loop keeps its region attributes."""
    sq = square(2.0)
    inner = np.array([[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]])
    d = PlanarDomain.from_loops([sq, inner], regions=[[0.1, 0.1, 1.0], [1.0, 1.0, 2.0]])
    d.holes = np.zeros((0, 2))
    m, _ = quadtree(d)
    check_mesh(d, m, [sq])
    T = m.cells_of("triangle")
    cen = m.points[T][:, :, :2].mean(axis=1)
    expect = np.where(in_polygon(cen, inner), 2.0, 1.0)
    assert np.array_equal(m.element_data("region")[:len(T)], expect)


def test_region_area_bounds():
    """A region's own max_area refines its part: its template triangles are no larger than the bound."""
    sq = square(2.0)
    inner = np.array([[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]])
    d = PlanarDomain.from_loops([sq, inner], regions=[[0.1, 0.1, 1.0, 0.0], [1.0, 1.0, 2.0, 0.001]])
    d.holes = np.zeros((0, 2))
    m, _ = quadtree(d, size=0.2)
    check_mesh(d, m, [sq])
    res = qt._mesh_arrays(d, method_field(d, 0.2, None, None, "quadtree"), False, None)
    T = res.triangles[res.template]
    P = res.points
    u, v = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    inside = in_polygon(P[T].mean(axis=1), inner)
    assert area[inside].max() <= 0.001 and area[~inside].max() > 0.005
    T = m.cells_of("triangle")
    attr = m.element_data("region")[:len(T)]
    assert (attr == 2.0).sum() / 1.0 > 2 * (attr == 1.0).sum() / 3.0  # triangles per unit area


def test_min_angle_is_checked_and_reported():
    d = PlanarDomain.from_loops([square()])
    _, r = quadtree(d, size=0.1, min_angle=30)
    assert r.violations == 0 and "at least the requested 30" in " ".join(r.summary())
    _, r = quadtree(d, size=0.1, min_angle=50)
    assert r.violations > 0 and "below the requested 50" in " ".join(r.summary())


def test_report_counts_and_times():
    outer, holes = square_with_holes()
    _, r = quadtree(PlanarDomain.from_loops([outer] + holes), size=0.05)
    assert {"discretise", "tree", "templates", "gap", "assemble", "smooth"} <= set(r.times)
    text = " ".join(r.summary())
    assert "interior" in text and "templates" in text and "Seconds" in text


# -- bad input --------------------------------------------------------------------------------------


def test_rejects_bad_input():
    good = PlanarDomain.from_loops([square()])
    with pytest.raises(MeshError):
        quadtree("not a domain")
    with pytest.raises(MeshError):
        PlanarDomain.from_loops([np.array([[0, 0], [1, np.nan], [1, 1]])])
    bad = PlanarDomain.from_loops([square()])
    bad.points[1, 0] = np.nan
    with pytest.raises(MeshError):
        quadtree(bad, size=0.1)
    open_chain = PlanarDomain.from_loops([square()])
    open_chain.segments = open_chain.segments[:3]
    open_chain.segment_markers = open_chain.segment_markers[:3]
    with pytest.raises(MeshError):
        quadtree(open_chain, size=0.1)
    with pytest.raises(MeshError):
        quadtree(good, size=0.1, max_area=-1)
    with pytest.raises(MeshError):
        quadtree(good, size=0.1, min_angle=70)
    with pytest.raises(MeshError):
        quadtree(good, size=0.1, max_level=99)
    with pytest.raises(MeshError):
        quadtree(good, size=-1.0)


# -- hypothesis: random star-shaped polygons with holes ----------------------------------------------


@st.composite
def polygons_with_holes(draw):
    """A star-shaped outer polygon and up to 3 star-shaped holes inside it, apart."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    n = draw(st.integers(8, 30))  # fewer vertices cut chords through the holes
    c = rng.normal(0, 10, 2)
    ang = (np.arange(n) + 0.1 + 0.8 * rng.random(n)) * 2 * np.pi / n
    rad = 0.6 + 0.4 * rng.random(n)
    outer = c + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    k = draw(st.integers(0, 3))
    holes = []
    for j in range(k):
        phi = 2 * np.pi * j / max(k, 1) + 0.3 * rng.random()
        hc = c + (0.3 * np.array([np.cos(phi), np.sin(phi)]) if k > 1 else np.clip(0.1 * rng.normal(size=2), -.2, .2))
        m = int(rng.integers(4, 12))
        ha = (np.arange(m) + 0.1 + 0.8 * rng.random(m)) * 2 * np.pi / m
        hr = 0.05 + 0.07 * rng.random(m)
        holes.append(hc + hr[:, None] * np.column_stack([np.cos(ha), np.sin(ha)]))
    h = draw(st.sampled_from([0.04, 0.08, 0.15]))
    keep = draw(st.booleans())
    return outer, holes, h, keep


@pytest.mark.parametrize("mode", ["gap", "clip"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(polygons_with_holes())
def test_hypothesis_star_polygons_with_holes(mode, case):
    outer, holes, h, keep = case
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = quadtree(d, size=h, keep_boundary=keep, boundary_cells=mode)
    check_mesh(d, m, [outer], holes)
    assert r.template_min_angle >= 45.0 - 1e-9 or r.template_cells == 0
    # with the segments as given, a long segment next to small cells makes thin triangles: only > 0 then
    assert quality.measure(m, "min_angle").min() > (0.0 if keep else 0.5)
    # the boundary cells are clipped, the fallback to the gap treatment is rare
    assert not r.whole_fallback and r.fallback_cells <= max(8, 0.1 * r.cut_cells)


# -- boundary cells: cut by the boundary, filtered, clipped ---------------------------------------------


def spiral(turns=1.6, w=0.12, n=90):
    """A thick spiral arm: the centre line r = 0.3 + 0.25 t / (2 pi), offset by w / 2 to both sides."""
    t = np.linspace(0.0, 2 * np.pi * turns, n)
    r = 0.3 + 0.25 * t / (2 * np.pi)
    c, s = np.cos(t), np.sin(t)
    outer = np.column_stack([(r + w / 2) * c, (r + w / 2) * s])
    inner = np.column_stack([(r - w / 2) * c, (r - w / 2) * s])
    return np.vstack([outer, inner[::-1]])


def letter_e():
    return np.array([[0, 0], [1, 0], [1, 0.2], [0.25, 0.2], [0.25, 0.4], [0.8, 0.4], [0.8, 0.6], [0.25, 0.6],
                     [0.25, 0.8], [1, 0.8], [1, 1], [0, 1]], float)


def letter_a():
    """An "A": a triangle with a notch at the base and a triangular hole."""
    outer = np.array([[0, 0], [0.3, 0], [0.4, 0.25], [0.6, 0.25], [0.7, 0], [1, 0], [0.55, 1.2], [0.45, 1.2]])
    hole = np.array([[0.43, 0.45], [0.57, 0.45], [0.5, 0.75]])
    return outer, [hole]


def thin_slots():
    """A plate with two slots 0.02 wide cut in from its top side."""
    return np.array([[0, 0], [1, 0], [1, 1], [0.71, 1], [0.71, 0.3], [0.69, 0.3], [0.69, 1], [0.31, 1],
                     [0.31, 0.4], [0.29, 0.4], [0.29, 1], [0, 1]], float)


CUT_CASES = {
    "spiral": (spiral(), [], 0.03),
    "letter E": (letter_e(), [], 0.05),
    "letter A": (*letter_a(), 0.04),
    "thin slots": (thin_slots(), [], 0.05),
    "ring": (circle((0, 0), 1.0, 60), [circle((0.1, 0.0), 0.5, 40, 0.3)], 0.08),
}


def cut_points_on_lines(res):
    """{pslg point index: mesh point index} by coordinates (the graph's points are the mesh's before smoothing)."""
    at = {tuple(p): i for i, p in enumerate(res.points.tolist())}
    return np.array([at[tuple(p)] for p in res.cut.pslg.points.tolist()])


@pytest.mark.parametrize("name", list(CASES) + list(CUT_CASES))
@pytest.mark.parametrize("keep", [False, True])
def test_boundary_cells_are_clipped_and_conforming(name, keep):
    """Every shape: the cut cells' graph is meshed without a new point; each kept side and boundary piece is an
    edge of the triangles before smoothing; those triangles are counter-clockwise (exact); the input vertices
    are nodes, unmoved; keep_boundary adds no boundary point; the fallback is rare."""
    from meshcore.predicates import orient2d

    outer, holes, h = {**CASES, **CUT_CASES}[name]
    d = PlanarDomain.from_loops([outer] + holes)
    res = qt._mesh_arrays(d, method_field(d, h, None, None, "quadtree"), keep, None, clip=True)
    r = res.report
    assert res.cut is not None and not r.whole_fallback
    idx = cut_points_on_lines(res)
    edges = {tuple(e) for e in np.sort(np.vstack([res.triangles[:, [0, 1]], res.triangles[:, [1, 2]],
                                                  res.triangles[:, [2, 0]]]), axis=1).tolist()}
    S = np.sort(idx[res.cut.pslg.segments], axis=1)
    assert all(tuple(e) in edges for e in S.tolist()), "a side or boundary piece is not an edge"
    P = res.points
    for a, b, c in res.triangles[~res.template]:
        assert orient2d(*P[a], *P[b], *P[c]) > 0, "a boundary cell's triangle inverts"
    assert np.array_equal(P[:len(d.points)], d.points), "an input vertex moved"
    if keep:
        # no boundary point may be added: the cells a piece crosses between its ends are meshed by the gap
        # treatment (counted apart, as keep_boundary's cost), the others are clipped
        assert r.new_boundary_points == 0 and len(res.domain.points) == len(d.points)
        assert r.unsplit_cells <= r.cut_cells
    else:
        assert r.unsplit_cells == 0
    assert r.snapped > 0 and r.cut_cells > 0
    assert r.fallback_cells <= max(8, 0.15 * r.cut_cells), f"{r.fallback_cells} of {r.cut_cells} cells fell back"
    m, r2 = quadtree(d, size=h, keep_boundary=keep, boundary_cells="clip")
    check_mesh(d, m, [outer], holes)
    assert r2.template_min_angle >= 45.0 - 1e-9 or r2.template_cells == 0
    if not keep:
        assert r2.smallest_angle > 10.0


def test_snapping_moves_lattice_nodes_onto_the_boundary():
    """A node closer than SNAP of its shortest side to the boundary is moved onto it: no node of the graph (other
    than boundary points) is that close; the boundary points added lie on their input segments."""
    from meshcore.tri import quadtree_boundary as qb

    outer, holes, h = CASES["plate"]
    d = PlanarDomain.from_loops([outer] + holes)
    res = qt._mesh_arrays(d, Uniform(h), False, None, clip=True)
    cut = res.cut
    nb = len(res.domain.points)
    assert cut.snapped > 0 and cut.new_points > 0 and cut.merged_points > 0 and cut.crossings > 0
    Q = cut.pslg.points[nb:]
    dom = res.domain
    a, b = dom.points[dom.segments[:, 0]], dom.points[dom.segments[:, 1]]
    ab = b - a
    t = np.clip(((Q[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    dist = np.linalg.norm(Q[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1).min(axis=1)
    side = res.tree.side()[res.tree.child < 0].min()
    assert dist.min() >= qb.SNAP * side / 2 * (1 - 1e-9)


@pytest.mark.parametrize("mode", ["gap", "clip"])
@pytest.mark.parametrize("scale, shift", [(1e-6, 0.0), (1e5, 3e5)])
def test_tiny_and_huge_coordinates(scale, shift, mode):
    outer, holes, h = CASES["square with holes"]
    outer = outer * scale + shift
    holes = [hh * scale + shift for hh in holes]
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = quadtree(d, size=h * scale, boundary_cells=mode)
    check_mesh(d, m, [outer], holes)
    assert not r.whole_fallback and r.smallest_angle > 15.0


def test_curvature_splits_cells_where_the_boundary_bends():
    """A 12-gon (30 degrees per vertex, a smooth bend by CURVE_ANGLE's measure) kept as given: cells holding two
    of its vertices turn 60 degrees and are split; a square's corners are features, not curvature."""
    ring = circle((0, 0), 1.0, 12)
    _, r = quadtree(PlanarDomain.from_loops([ring]), size=1.0, keep_boundary=True)
    assert r.curvature_splits > 0
    _, r = quadtree(PlanarDomain.from_loops([square()]), size=0.1)
    assert r.curvature_splits == 0


def test_whole_gap_fallback_still_meshes(monkeypatch):
    """When the cut cells cannot be made a planar graph (forced here), the old gap treatment meshes the gap:
    valid, exact, conforming, and the report says so."""
    from meshcore.tri import quadtree_boundary as qb

    def fail(*args, **kwargs):
        raise qb.ClipFailed("forced")

    monkeypatch.setattr(qb, "cut_cells", fail)
    outer, holes, h = CASES["plate"]
    d = PlanarDomain.from_loops([outer] + holes)
    m, r = quadtree(d, size=h, boundary_cells="clip")
    check_mesh(d, m, [outer], holes)
    assert r.whole_fallback and r.gap_steiner > 0 and r.fallback_cells > 0
    assert "could not be clipped" in " ".join(r.summary())



def test_boundary_cells_setting_is_checked_and_the_report_names_the_treatment():
    d = PlanarDomain.from_loops([square()])
    with pytest.raises(MeshError):
        quadtree(d, size=0.1, boundary_cells="cut")
    _, gap = quadtree(d, size=0.1)
    _, clip = quadtree(d, size=0.1, boundary_cells="clip")
    assert gap.cut_cells == 0 and "meshed as one" in " ".join(gap.summary())
    assert clip.cut_cells > 0 and "boundary cells clipped" in " ".join(clip.summary())
