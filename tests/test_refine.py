"""Delaunay refinement: properties that would catch a wrong mesh.

Checked on every result (``check_refined``): ``validity.check`` passes; every
triangle is counter-clockwise (exact orient2d); every input segment is covered
end to end by mesh lines that are triangle sides and lie on it; the area
equals the domain's; every edge that is not a segment is locally Delaunay
(exact incircle); every triangle's smallest angle is >= the bound unless it is
excused: its shortest edge joins nodes on two segments that meet at a small
input angle (the unavoidable angles the concentric shells leave); area and
size bounds hold.  Against Triangle: element counts within 10% of ``pq30`` /
``pq33`` on a square with holes and a gear.  Hard inputs: a Lake-Superior-like
coastline (hundreds of jagged vertices, islands as holes) and stars with 1-2
degree spikes.  Options: ``split_boundary=False`` adds no node on a segment;
``conforming=True`` gives a truly Delaunay mesh (exact incircle of every
triangle against every node near it, and agreement with ``meshcore.delaunay``
of the nodes).
"""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rings import circle

from meshcore import MeshError, validity
from meshcore.domain import PlanarDomain
from meshcore.predicates import incircle, orient2d
from meshcore.tri.refine import refine

triangle = pytest.importorskip("triangle")


# -- domains --------------------------------------------------------------------------------------


def gear(teeth=12, r0=1.0, r1=1.25):
    pts = []
    for i in range(teeth):
        a = 2 * np.pi * i / teeth
        da = 2 * np.pi / teeth
        for f, r in ((0, r0), (0.2, r1), (0.5, r1), (0.7, r0)):
            pts.append((r * np.cos(a + f * da), r * np.sin(a + f * da)))
    return np.array(pts)


def star(k, tip_deg):
    """A star with k tips of tip_deg degrees at radius 1."""
    a = np.pi / k
    h = math.radians(tip_deg) / 2
    t = math.tan(a) / (math.sin(h) + math.tan(a) * math.cos(h))
    ri = math.hypot(1 - t * math.cos(h), t * math.sin(h))
    pts = []
    for i in range(k):
        b = 2 * a * i
        pts += [(math.cos(b), math.sin(b)), (ri * math.cos(b + a), ri * math.sin(b + a))]
    return np.array(pts)


def lake(n=320, islands=4, seed=7):
    """A Lake-Superior-like domain: a long (3:1) jagged coastline of n vertices, one in four pulled in (small
    input angles everywhere), and ``islands`` jagged islands as holes.  Deterministic."""
    rng = np.random.default_rng(seed)
    th = 2 * np.pi * (np.arange(n) + 0.45 * rng.random(n)) / n
    r = 1.0 + 0.12 * np.sin(3 * th + 1.0) + 0.08 * np.sin(7 * th) + 0.05 * np.sin(17 * th + 2.0)
    r *= 1.0 + 0.18 * (rng.random(n) - 0.5)
    r[rng.random(n) < 0.25] *= 0.82
    loops = [np.column_stack([3.0 * r * np.cos(th), r * np.sin(th)])]  # star-shaped about 0: simple
    for k in range(islands):
        m = 12 + 4 * k
        t = 2 * np.pi * (np.arange(m) + 0.4 * rng.random(m)) / m
        rr = 0.12 * (1.0 + 0.5 * (rng.random(m) - 0.5))
        cx = -1.8 + 3.6 * k / max(islands - 1, 1)
        loops.append(np.column_stack([cx + rr * np.cos(t), 0.1 * (k % 2) + rr * np.sin(t)]))
    return loops


SQUARE_HOLES = [np.array([(0, 0), (2, 0), (2, 1), (0, 1)], float), circle((0.5, 0.5), 0.2, 16),
                circle((1.5, 0.5), 0.3, 24)]
GEAR = [gear(), circle((0, 0), 0.4, 20)]


def loops_area(loops):
    """The domain's area: outer loop minus holes (exact shoelace over Fractions)."""
    total = Fraction(0)
    for i, ring in enumerate(loops):
        q = [(Fraction(float(x)), Fraction(float(y))) for x, y in ring]
        a = abs(sum(q[j][0] * q[j - 1][1] - q[j - 1][0] * q[j][1] for j in range(len(q)))) / 2
        total += a if i == 0 else -a
    return total


# -- the checks -----------------------------------------------------------------------------------


def min_angles(P, T):
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    out = []
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        u, v = q - p, r - p
        out.append(np.degrees(np.arctan2(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]), (u * v).sum(axis=1))))
    return np.min(out, axis=0)


def on_segment(P, a, b, tol):
    """Mask of points within tol of segment ab (and within its span)."""
    d = b - a
    L = np.hypot(*d)
    t = ((P - a) @ d) / L ** 2
    dist = np.abs((P[:, 0] - a[0]) * d[1] - (P[:, 1] - a[1]) * d[0]) / L
    return (dist <= tol) & (t >= -1e-12) & (t <= 1 + 1e-12)


def small_apices(pts, segs, limit=90.0):
    """(apex, segment, segment) for pairs of segments meeting at an input vertex below limit degrees."""
    out = []
    for v in range(len(pts)):
        inc = [i for i, s in enumerate(segs) if v in s]
        for x in range(len(inc)):
            for y in range(x + 1, len(inc)):
                s1, s2 = segs[inc[x]], segs[inc[y]]
                u = pts[s1[1] if s1[0] == v else s1[0]] - pts[v]
                w = pts[s2[1] if s2[0] == v else s2[0]] - pts[v]
                ang = math.degrees(math.atan2(abs(u[0] * w[1] - u[1] * w[0]), u @ w))
                if ang < limit:
                    out.append((v, inc[x], inc[y]))
    return out


def check_refined(d, mesh, loops=None, min_angle=None, max_area=None, region_area=None, size=None):
    P = mesh.points[:, :2]
    T = mesh.cells_of("triangle")
    L = mesh.cells_of("line")
    assert validity.check(mesh).valid
    # counter-clockwise, exactly
    for a, b, c in T:
        assert orient2d(P[a, 0], P[a, 1], P[b, 0], P[b, 1], P[c, 0], P[c, 1]) > 0.0
    edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    eset = {tuple(e) for e in edges}
    scale = np.abs(d.points).max()
    tol = 1e-12 * scale
    # every segment: mesh lines on it, triangle sides, covering its length
    lset = {tuple(sorted(e)) for e in L}
    assert lset <= eset
    for s in d.segments:
        a, b = d.points[s[0]], d.points[s[1]]
        on = on_segment(P, a, b, tol)
        idx = np.flatnonzero(on)
        t = (P[idx] - a) @ (b - a)
        idx = idx[np.argsort(t)]
        assert np.allclose(P[idx[0]], a) and np.allclose(P[idx[-1]], b)
        for u, v in itertools.pairwise(idx):
            assert (min(u, v), max(u, v)) in lset, "a segment piece is missing from the mesh"
    # area
    if loops is not None:
        tw = P[T]
        area = 0.5 * np.sum((tw[:, 1, 0] - tw[:, 0, 0]) * (tw[:, 2, 1] - tw[:, 0, 1])
                            - (tw[:, 2, 0] - tw[:, 0, 0]) * (tw[:, 1, 1] - tw[:, 0, 1]))
        ref = float(loops_area(loops))
        assert abs(area - ref) <= 1e-11 * ref
    # constrained Delaunay: each interior non-segment edge locally Delaunay (exact incircle)
    opp = {}
    for tr in T:
        for j in range(3):
            u, v, w = tr[j], tr[(j + 1) % 3], tr[(j + 2) % 3]
            opp[(u, v)] = w
    for (u, v), w in opp.items():
        x = opp.get((v, u))
        if x is None or (min(u, v), max(u, v)) in lset:
            continue
        assert incircle(P[u, 0], P[u, 1], P[v, 0], P[v, 1], P[w, 0], P[w, 1], P[x, 0], P[x, 1]) <= 0.0
    # angles, with the unavoidable ones next to small input angles excused
    if min_angle is not None:
        ang = min_angles(P, T)
        bad = np.flatnonzero(ang < min_angle - 1e-9)
        if len(bad):
            pairs = small_apices(d.points, d.segments)
            assert pairs, f"smallest angle {ang.min():.3f} < {min_angle} without small input angles"
            masks = {i: on_segment(P, d.points[d.segments[i, 0]], d.points[d.segments[i, 1]], tol)
                     for _, s1, s2 in pairs for i in (s1, s2)}
            for t in bad:
                tw = T[t]
                ok = False
                for _, s1, s2 in pairs:
                    k1 = masks[s1][tw]
                    k2 = masks[s2][tw]
                    if k1.any() and k2.any() and (k1 | k2).sum() >= 2:
                        ok = True
                        break
                assert ok, f"triangle {t} has angle {ang[t]:.2f} away from every small input angle"
    tw = P[T]
    area = 0.5 * ((tw[:, 1, 0] - tw[:, 0, 0]) * (tw[:, 2, 1] - tw[:, 0, 1])
                  - (tw[:, 2, 0] - tw[:, 0, 0]) * (tw[:, 1, 1] - tw[:, 0, 1]))
    if max_area is not None:
        assert area.max() <= max_area * (1 + 1e-12)
    if region_area is not None:
        reg = mesh.cell_data["region"][0]
        for attr, amax in region_area.items():
            assert area[reg == attr].max() <= amax * (1 + 1e-12)
    if size is not None:
        g = tw.mean(axis=1)
        lmax = np.sqrt(((tw - np.roll(tw, 1, axis=1)) ** 2).sum(axis=2).max(axis=1))
        assert np.all(lmax <= math.sqrt(2) * size(g) * (1 + 1e-9))


def triangle_count(d, switches):
    t = triangle.triangulate({"vertices": d.points, "segments": d.segments, "holes": d.holes}
                             if len(d.holes) else {"vertices": d.points, "segments": d.segments}, switches)
    return len(t["triangles"])


# -- tests ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("loops", [SQUARE_HOLES, GEAR], ids=["square-holes", "gear"])
@pytest.mark.parametrize("q", [30.0, 33.0])
def test_quality_against_triangle(loops, q):
    d = PlanarDomain.from_loops(loops)
    mesh, rep = refine(d, q, size=math.inf)
    check_refined(d, mesh, loops, min_angle=q)
    n = len(mesh.cells_of("triangle"))
    ref = triangle_count(d, f"pq{q:g}")
    assert abs(n - ref) <= 0.1 * ref, (n, ref)
    assert rep.min_angle >= q



def random_star(seed):
    """The benchmark's random star with a hole (bench/refine.py), for another seed."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * (np.arange(40) + 0.5 * rng.random(40)) / 40
    rad = 0.6 + 0.4 * rng.random(40)
    return [np.column_stack([rad * np.cos(t), rad * np.sin(t)]), circle((0.05, 0), 0.25, 10)]


@pytest.mark.parametrize("q", [30.0, 33.0])
def test_element_count_near_triangles_over_random_stars(q):
    """Over 20 random stars (about 100 triangles each, where one point more or less is 1%), meshcore's
    count stays within 10% of Triangle's on average.  With diametral circles instead of Triangle's
    lenses this was 17% at 33 degrees."""
    ratios = []
    for seed in range(20):
        d = PlanarDomain.from_loops(random_star(seed))
        mesh, _ = refine(d, q, size=math.inf)
        ratios.append(len(mesh.cells_of("triangle")) / triangle_count(d, f"pq{q:g}Q"))
    assert np.mean(ratios) <= 1.10, ratios


@pytest.mark.parametrize("q", [20.0, 30.0, 33.0])
def test_no_segment_piece_is_left_encroached(q):
    """Refinement ends only when no vertex sees a segment piece at 180 - 2 q degrees or more (its diametral
    lens) from inside the domain: the in-domain triangle on each boundary piece has its apex angle below that."""
    loops = random_star(3)
    d = PlanarDomain.from_loops(loops)
    mesh, _ = refine(d, q, size=math.inf)
    P, T = mesh.points[:, :2], mesh.cells_of("triangle")
    apex_of = {}
    for t in T:
        for i in range(3):
            apex_of[(t[(i + 1) % 3], t[(i + 2) % 3])] = t[i]
            apex_of[(t[(i + 2) % 3], t[(i + 1) % 3])] = t[i]
    worst = 0.0
    for u, v in mesh.cells_of("line"):
        w = apex_of[(u, v)]
        a, b = P[u] - P[w], P[v] - P[w]
        worst = max(worst, math.degrees(math.acos(np.dot(a, b) / np.hypot(*a) / np.hypot(*b))))
    assert worst < 180.0 - 2.0 * q + 1e-9

def test_area_bound_and_regions():
    # two regions split by a diagonal chord, each with its own area bound
    pts = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    seg = np.array([(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)])
    d = PlanarDomain(pts, seg, regions=[(0.7, 0.2, 1, 0.002), (0.2, 0.7, 2, 0.0005)])
    mesh, _ = refine(d, 28.0, size=math.inf)
    check_refined(d, mesh, [pts], min_angle=28.0, region_area={1: 0.002, 2: 0.0005})
    assert set(np.unique(mesh.cells_of("triangle").shape and mesh.cell_data["region"][0])) == {1.0, 2.0}
    mesh, _ = refine(d, 30.0, max_area=0.001, size=math.inf)
    check_refined(d, mesh, [pts], min_angle=30.0, max_area=0.001, region_area={2: 0.0005})


def test_size_field_followed():
    d = PlanarDomain.from_loops(SQUARE_HOLES)

    def h(p):
        return 0.01 + 0.08 * np.asarray(p)[:, 0]

    mesh, rep = refine(d, 30.0, size=h)
    check_refined(d, mesh, SQUARE_HOLES, min_angle=30.0, size=h)
    assert rep.rounds > 1
    # the density follows it: small triangles on the left, large on the right
    P = mesh.points[:, :2]
    g = P[mesh.cells_of("triangle")].mean(axis=1)
    assert (g[:, 0] < 0.5).sum() > 3 * (g[:, 0] > 1.5).sum()


def test_default_size_is_feature_size():
    from meshcore.sizing import default_size

    d = PlanarDomain.from_loops(GEAR)
    mesh, _ = refine(d, 25.0)
    f = default_size(d.points, d.segments, None)
    check_refined(d, mesh, GEAR, min_angle=25.0, size=f)
    assert len(mesh.cells_of("triangle")) >= triangle_count(d, "pq25")


@pytest.mark.parametrize("tip", [5.0, 10.0])
@pytest.mark.parametrize("q", [20.0, 30.0, 33.0])
def test_small_angles_terminate(tip, q):
    loop = star(7, tip)
    d = PlanarDomain.from_loops([loop])
    mesh, rep = refine(d, q, size=math.inf, max_points=20000)
    assert mesh.n_points < 400
    check_refined(d, mesh, [loop], min_angle=q)
    assert abs(rep.min_angle - tip) < 1e-6  # the input angle stays, nothing smaller appears


@pytest.mark.parametrize("q", [20.0, 30.0, 33.0])
def test_thin_wedge_terminates(q):
    pts = np.array([(0, 0), (1, 0), (1, 0.03)])
    d = PlanarDomain(pts, np.array([(0, 1), (1, 2), (2, 0)]))
    mesh, _ = refine(d, q, size=math.inf, max_points=20000)
    assert mesh.n_points < 200
    check_refined(d, mesh, [pts], min_angle=q)


def test_mesh_layout():
    d = PlanarDomain.from_loops(SQUARE_HOLES)
    mesh, rep = refine(d, 25.0, size=math.inf)
    T = mesh.cells_of("triangle")
    L = mesh.cells_of("line")
    pe = mesh.point_entity
    on_line = np.zeros(mesh.n_points, bool)
    on_line[L.ravel()] = True
    assert np.all(pe[on_line, 0] == 1) and np.all(pe[~on_line, 0] == 2)
    assert set(np.unique(pe[on_line, 1])) <= set(np.unique(d.segment_markers))
    assert len(mesh.cell_data["region"][0]) == len(T)
    assert rep.added_points == mesh.n_points - len(d.points)
    assert np.allclose(mesh.points[:len(d.points), :2], d.points)  # input nodes first, in input order


@pytest.mark.parametrize("bad", [0.0, -5.0, 34.5, 60.0])
def test_bad_min_angle(bad):
    d = PlanarDomain.from_loops(GEAR)
    with pytest.raises(MeshError, match="34"):
        refine(d, bad)


def test_max_points_guard():
    d = PlanarDomain.from_loops(GEAR)
    with pytest.raises(MeshError, match="max_points"):
        refine(d, 30.0, max_area=1e-5, max_points=1000)


@st.composite
def star_with_hole(draw):
    k = draw(st.integers(6, 24))
    r = np.array(draw(st.lists(st.floats(0.6, 1.0), min_size=k, max_size=k)))
    th = np.sort(np.array(draw(st.lists(st.floats(0, 1), min_size=k, max_size=k, unique=True))))
    th = 2 * np.pi * (np.arange(k) + 0.8 * th) / k
    outer = np.column_stack([r * np.cos(th), r * np.sin(th)])
    hr = draw(st.floats(0.1, 0.35))
    hole = circle((draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.1, 0.1))), hr, draw(st.integers(3, 12)),
                  draw(st.floats(0, 1)))
    return [outer, hole], draw(st.floats(25.0, 30.0))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(star_with_hole())
def test_random_star_polygons(case):
    loops, q = case
    d = PlanarDomain.from_loops(loops)
    mesh, _ = refine(d, q, size=math.inf, max_points=100000)
    check_refined(d, mesh, loops, min_angle=q)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(star_with_hole(), st.floats(30.0, 34.0))
def test_random_star_polygons_to_34(case, q):
    loops, _ = case
    d = PlanarDomain.from_loops(loops)
    mesh, _ = refine(d, q, size=math.inf, max_points=100000)
    check_refined(d, mesh, loops, min_angle=q)


def test_obtuse_corner_at_34_terminates():
    # a 102 degree corner cycled at 34 degrees while shells were kept for corners below 90 degrees
    outer = np.array([[0.9822610922786404, 0.03799122192142644], [0.39125815303316286, 0.7674355431399377],
                      [-0.5239416504918514, 0.7696646868258123], [-0.748455540103578, -0.31879289822083984],
                      [0.0024872373261649447, -0.6164789226055827], [0.7876497658326056, -0.2073714722629572]])
    hole = np.array([[0.23991353607228982, 0.08671062637170418], [-0.12967754305882848, 0.3557066357983499],
                     [-0.3986735524854742, -0.013884443332768413], [-0.02908247335435591, -0.28288045275941415]])
    d = PlanarDomain.from_loops([outer, hole])
    mesh, _ = refine(d, 34.0, size=math.inf, max_points=5000)
    check_refined(d, mesh, [outer, hole], min_angle=34.0)
    assert len(mesh.cells_of("triangle")) < 3 * triangle_count(d, "pq34")


# -- hard inputs ------------------------------------------------------------------------------------


@pytest.mark.parametrize("q", [20.0, 30.0, 33.0])
def test_lake_superior_like(q):
    loops = lake()
    d = PlanarDomain.from_loops(loops)
    assert len(d.points) > 300 and len(small_apices(d.points, d.segments)) > 100
    mesh, rep = refine(d, q, size=math.inf, max_points=200000)
    check_refined(d, mesh, loops, min_angle=q)
    assert len(rep.small_angle_vertices) > 50
    # the only angles smaller than the bound are the input's own (nothing smaller than the smallest one)
    assert rep.min_angle >= min(a for a in _input_angles(d)) - 1e-9


def _input_angles(d):
    out = []
    for v, s1, s2 in small_apices(d.points, d.segments, limit=180.0):
        a, b = d.segments[s1], d.segments[s2]
        u = d.points[a[1] if a[0] == v else a[0]] - d.points[v]
        w = d.points[b[1] if b[0] == v else b[0]] - d.points[v]
        out.append(math.degrees(math.atan2(abs(u[0] * w[1] - u[1] * w[0]), u @ w)))
    return out


@pytest.mark.parametrize(("k", "tip"), [(30, 2.0), (40, 1.0)])
@pytest.mark.parametrize("q", [20.0, 33.0])
def test_star_with_sharp_spikes(k, tip, q):
    loop = star(k, tip)
    d = PlanarDomain.from_loops([loop])
    mesh, rep = refine(d, q, size=math.inf, max_points=50000)
    assert mesh.n_points < 40 * k  # terminates without a cascade of splits into the tips
    check_refined(d, mesh, [loop], min_angle=q)
    assert abs(rep.min_angle - tip) < 1e-6


def test_work_counters_and_growth():
    d = PlanarDomain.from_loops(SQUARE_HOLES)
    mesh, rep = refine(d, 30.0, size=lambda p: np.full(len(p), 0.01))  # no area estimate: arrays grow
    check_refined(d, mesh, SQUARE_HOLES, min_angle=30.0)
    w = rep.work
    assert w["kernel_calls"] > rep.rounds  # it stopped for room and resumed
    assert w["segment_splits"] + w["triangle_splits"] == rep.added_points
    assert w["pops"] >= w["triangle_splits"] and w["walk_steps"] >= w["triangle_splits"]


# -- no Steiner points on segments (Triangle's -YY) ------------------------------------------------------


@pytest.mark.parametrize("name", ["square-holes", "lake", "star"])
def test_split_boundary_false(name):
    loops = {"square-holes": SQUARE_HOLES, "lake": lake(), "star": [star(12, 5.0)]}[name]
    d = PlanarDomain.from_loops(loops)
    mesh, rep = refine(d, 30.0, size=math.inf, split_boundary=False, max_points=100000)
    check_refined(d, mesh, loops)  # valid, every segment present, exact area, constrained Delaunay
    P = mesh.points[:, :2]
    n = len(d.points)
    assert np.allclose(P[:n], d.points)
    on = np.zeros(len(P), bool)
    for s in d.segments:
        on |= on_segment(P, d.points[s[0]], d.points[s[1]], 1e-12 * np.abs(d.points).max())
    assert not on[n:].any(), "a node was added on a segment"
    assert len(mesh.cells_of("line")) == len(d.segments)  # every segment is one line
    # every triangle left below the bound was left for a segment or is an input angle's
    ang = min_angles(P, mesh.cells_of("triangle"))
    assert set(np.flatnonzero(ang < 30.0 - 1e-9)) == set(rep.below_bound)
    assert len(rep.below_bound) <= rep.work["left_unsplit"] + 3 * len(rep.small_angle_vertices)
    if name == "square-holes":
        assert rep.work["left_unsplit"] > 0 and len(rep.below_bound) > 0


def test_split_boundary_false_with_area_bound_reports_what_it_leaves():
    d = PlanarDomain.from_loops(SQUARE_HOLES)
    mesh, rep = refine(d, 25.0, max_area=1e-3, size=math.inf, split_boundary=False)
    check_refined(d, mesh, SQUARE_HOLES)
    P = mesh.points[:, :2]
    tw = P[mesh.cells_of("triangle")]
    area = 0.5 * ((tw[:, 1, 0] - tw[:, 0, 0]) * (tw[:, 2, 1] - tw[:, 0, 1])
                  - (tw[:, 2, 0] - tw[:, 0, 0]) * (tw[:, 1, 1] - tw[:, 0, 1]))
    assert set(np.flatnonzero(area > 1e-3)) == set(rep.over_area)
    assert 0 < len(rep.over_area) < 0.5 * len(area)
    # with splits allowed the same bounds hold everywhere
    mesh, rep = refine(d, 25.0, max_area=1e-3, size=math.inf)
    check_refined(d, mesh, SQUARE_HOLES, min_angle=25.0, max_area=1e-3)
    assert len(rep.over_area) == 0 and rep.work["left_unsplit"] == 0


# -- conforming Delaunay (Triangle's -D) ------------------------------------------------------------


def delaunay_violations(P, T):
    """Pairs (triangle, node) with the node strictly inside the triangle's circumcircle (exact incircle)."""
    spatial = pytest.importorskip("scipy.spatial")
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    bx, by = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    cx, cy = c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]
    dd = 2 * (bx * cy - by * cx)
    ux = (cy * (bx ** 2 + by ** 2) - by * (cx ** 2 + cy ** 2)) / dd
    uy = (bx * (cx ** 2 + cy ** 2) - cx * (bx ** 2 + by ** 2)) / dd
    centre = a + np.column_stack([ux, uy])
    radius = np.hypot(ux, uy)
    tree = spatial.cKDTree(P)
    out = []
    for t, near in enumerate(tree.query_ball_point(centre, radius * (1 + 1e-6) + 1e-12)):
        x, y, z = T[t]
        for j in near:
            if j not in (x, y, z) and incircle(P[x, 0], P[x, 1], P[y, 0], P[y, 1], P[z, 0], P[z, 1],
                                               P[j, 0], P[j, 1]) > 0.0:
                out.append((t, j))
    return out


SLOT = [np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float),
        np.array([(0.2, 0.5), (0.8, 0.5), (0.8, 0.51), (0.5, 0.51), (0.2, 0.51)])]  # a node across a thin hole


@pytest.mark.parametrize("q", [10.0, 30.0])
def test_conforming_is_truly_delaunay(q):
    from meshcore.tri.delaunay import delaunay

    d = PlanarDomain.from_loops(SLOT)
    plain, _ = refine(d, q, size=math.inf)
    assert delaunay_violations(plain.points[:, :2], plain.cells_of("triangle"))  # constrained Delaunay only
    mesh, _ = refine(d, q, size=math.inf, conforming=True)
    check_refined(d, mesh, SLOT, min_angle=q)
    P, T = mesh.points[:, :2], mesh.cells_of("triangle")
    assert delaunay_violations(P, T) == []
    # and the same triangles as the Delaunay triangulation of the nodes (no cocircular ties here)
    D = delaunay(P)
    assert {tuple(sorted(t)) for t in T} <= {tuple(sorted(t)) for t in D}


@pytest.mark.parametrize("name", ["lake", "gear", "random-star"])
def test_conforming_on_hard_domains(name):
    rng = np.random.default_rng(5)
    rs = np.column_stack([np.cos(th := np.sort(rng.random(30)) * 2 * np.pi), np.sin(th)]) * (
        0.6 + 0.4 * rng.random((30, 1)))
    loops = {"lake": lake(200, 3), "gear": GEAR, "random-star": [rs, circle((0, 0), 0.2, 8)]}[name]
    d = PlanarDomain.from_loops(loops)
    mesh, _ = refine(d, 25.0, size=math.inf, conforming=True, max_points=200000)
    check_refined(d, mesh, loops, min_angle=25.0)
    assert delaunay_violations(mesh.points[:, :2], mesh.cells_of("triangle")) == []


def test_conforming_needs_splits():
    with pytest.raises(MeshError, match="split_boundary"):
        refine(PlanarDomain.from_loops(GEAR), 20.0, conforming=True, split_boundary=False)


# -- one kernel or rounds: the same mesh ------------------------------------------------------------


def _same_result(a, b):
    (ma, ra), (mb, rb) = a, b
    np.testing.assert_array_equal(ma.points, mb.points)
    for x, y in zip(ma.cells, mb.cells):
        assert x.type == y.type
        np.testing.assert_array_equal(x.data, y.data)
        np.testing.assert_array_equal(x.entity, y.entity)
    np.testing.assert_array_equal(ma.point_entity, mb.point_entity)
    for x, y in zip(ma.cell_data["region"], mb.cell_data["region"]):
        np.testing.assert_array_equal(x, y)
    for f in ("input_points", "added_points", "rejected", "min_angle"):
        assert getattr(ra, f) == getattr(rb, f), f
    for f in ("small_angle_vertices", "below_bound", "over_area"):
        np.testing.assert_array_equal(getattr(ra, f), getattr(rb, f))
    wa = {k: v for k, v in ra.work.items() if k != "kernel_calls"}
    assert wa == {k: v for k, v in rb.work.items() if k != "kernel_calls"}


def _two_regions():
    pts = np.array([(0, 0), (2, 0), (2, 1), (0, 1), (1, 0), (1, 1)], float)
    segs = np.array([(0, 4), (4, 1), (1, 2), (2, 5), (5, 3), (3, 0), (4, 5)])
    return PlanarDomain(points=pts, segments=segs, regions=np.array([(0.5, 0.5, 3.5, 0.01), (1.5, 0.5, 7, 0)]))


@pytest.mark.parametrize(("name", "q", "kw"), [
    ("square-holes", 30.0, {}), ("square-holes", 33.0, {"max_area": 1e-3}), ("gear", 30.0, {}),
    ("lake", 30.0, {}), ("lake", 25.0, {"split_boundary": False}), ("regions", 28.0, {}),
    ("regions", 28.0, {"max_area": 0.05})])
def test_one_kernel_and_rounds_make_the_same_mesh(name, q, kw):
    """Without a size field and with no one to report progress to, ``refine`` runs its kernels in one call
    (``_refine_whole``); with a Progress it runs them from Python, pausing to report.  Same kernels, same
    order: the same mesh and report, to the last bit."""
    from meshcore.progress import Progress

    d = _two_regions() if name == "regions" else PlanarDomain.from_loops(
        {"square-holes": SQUARE_HOLES, "gear": GEAR, "lake": lake()}[name])
    whole = refine(d, q, size=math.inf, **kw)
    rounds = refine(d, q, size=math.inf, progress=Progress(), **kw)
    _same_result(whole, rounds)
    check_refined(d, whole[0], min_angle=q if kw.get("split_boundary", True) else None,
                  max_area=kw.get("max_area"))


def test_one_kernel_run_grows_its_arrays():
    """Quality only, no area bound to size the arrays from: the one-call run stops for room inside and goes on,
    with the mesh of the rounds path (which grows them from Python)."""
    from meshcore.progress import Progress

    d = PlanarDomain.from_loops(SQUARE_HOLES)
    mesh, rep = refine(d, 33.0, size=math.inf)
    assert rep.work["kernel_calls"] > 1  # it stopped for room and resumed
    _same_result((mesh, rep), refine(d, 33.0, size=math.inf, progress=Progress()))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.0, 1.0, -2.0, 3.5, 7.25, 2.0 ** 31, -1e-3, 1e300]), min_size=0, max_size=12))
def test_entity_ids_kernel_matches_assemble(values):
    """The kernel's region entity ids are ``tri.assemble.entity_ids``'s (whole attributes as they are, else
    ranks among the distinct values)."""
    from meshcore.tri.assemble import entity_ids
    from meshcore.tri.refine import _entity_ids

    attr = np.array(values, dtype=np.float64)
    np.testing.assert_array_equal(_entity_ids(attr), entity_ids(attr))
