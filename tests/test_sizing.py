"""Properties that would catch a wrong size field.

Uniform is constant; sources take h_near at the feature, h_far beyond the
radius and are monotone between; multilinear grids reproduce linear fields;
graded fields never exceed their input, satisfy the gradation limit (exactly
for the closed forms, within the stated grid bound otherwise, against the
analytic regularisation), and leave a field that already satisfies it
unchanged; the local feature size agrees with Ruppert's definition evaluated
by brute force over every pair of features; the default size refuses absurd
requests with the estimate in its sentence.
"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from meshcore import MeshError
from meshcore import sizing as sz

FAST = settings(max_examples=12, deadline=None)
SEEDS = st.integers(0, 2**32 - 1)


def norm(v):
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def square():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return p, np.array([[0, 1], [1, 2], [2, 3], [3, 0]])


def polygon(p):
    n = len(p)
    return np.asarray(p, dtype=float), np.column_stack([np.arange(n), (np.arange(n) + 1) % n])


def comb(teeth=4, w=0.1, u=0.05, base=0.5, height=1.0):
    """A comb polygon: teeth of width w, gaps of width u, on a base of thickness ``base``."""
    W = teeth * w + (teeth - 1) * u
    pts = [(0.0, 0.0), (W, 0.0)]
    x = W
    for k in range(teeth):
        pts += [(x, base + height), (x - w, base + height)]
        x -= w
        if k < teeth - 1:
            pts += [(x, base), (x - u, base)]
            x -= u
    return polygon(pts)


def segdist(q, a, b):
    """(m, s) distances from points q (m, 2) to segments [a_j, b_j]."""
    ab = b - a
    w = q[:, None, :] - a[None]
    t = np.clip((w * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    return np.linalg.norm(w - t[..., None] * ab[None], axis=-1)


def brute_vertex_lfs(p, s):
    n = len(p)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    if len(s):
        ds = segdist(p, p[s[:, 0]], p[s[:, 1]])
        ds[(s[None, :, 0] == np.arange(n)[:, None]) | (s[None, :, 1] == np.arange(n)[:, None])] = np.inf
        d = np.hstack([d, ds])
    return d.min(axis=1)


def brute_lfs(p, s, q):
    """Ruppert's definition at points q: the least max(d(q, F1), d(q, F2)) over features that do not touch."""
    n = len(p)
    ends = [{i} for i in range(n)] + [set(e) for e in s.tolist()]
    kinds = [0] * n + [1] * len(s)
    F = len(ends)
    touch = np.zeros((F, F), dtype=bool)
    for i in range(F):
        for j in range(F):
            if kinds[i] == 0 and kinds[j] == 0:
                touch[i, j] = i == j
            else:  # a vertex touches the segments ending at it; two segments touch when they share an end
                touch[i, j] = bool(ends[i] & ends[j])
    d = np.hstack([np.linalg.norm(q[:, None] - p[None], axis=-1), segdist(q, p[s[:, 0]], p[s[:, 1]])])
    pair = np.maximum(d[:, :, None], d[:, None, :])
    pair[:, touch] = np.inf
    return pair.reshape(len(q), -1).min(axis=1)


def random_pslg(seed):
    """Random points with a random subset of their Delaunay edges: segments that never cross."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 22))
    p = rng.random((n, 2))
    edges = set()
    for t in Delaunay(p).simplices:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            edges.add((min(a, b), max(a, b)))
    edges = np.array(sorted(edges))
    keep = rng.random(len(edges)) < 0.5
    keep[0] = True
    return p, edges[keep]


def brute_cones(sites, values, g, x):
    return (values[None] + g * np.linalg.norm(x[:, None] - sites[None], axis=-1)).min(axis=1)


# -- import cost, validation of points -----------------------------------------------


def test_import_compiles_nothing():
    code = "import sys, meshcore.sizing as s; s.Uniform(1)([[0, 0]]); print('numba' in sys.modules)"
    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert out.stdout.strip() == "False"


def test_points_are_checked():
    u = sz.Uniform(0.5)
    assert u([0.0, 1.0]).shape == (1,)  # one point
    assert u(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(MeshError, match="NaN"):
        u([[0.0, np.nan]])
    with pytest.raises(MeshError, match=r"\(m, 2\) or \(m, 3\)"):
        u(np.zeros((3, 4)))
    planar = sz.PointSource([0, 0], 0.1, 1.0, 1.0)
    assert planar([[0.0, 0.0, 0.0]])[0] == 0.1  # z = 0 is the plane
    with pytest.raises(MeshError, match="planar"):
        planar([[0.0, 0.0, 1.0]])
    with pytest.raises(MeshError, match=r"planar \(2D\) size field with a 3D"):
        sz.minimum(planar, sz.PointSource([0, 0, 0], 0.1, 1.0, 1.0))


# -- the simple fields ------------------------------------------------------------------


@pytest.mark.parametrize("d", [2, 3])
def test_uniform_is_constant(d):
    x = np.random.default_rng(0).normal(size=(100, d)) * 1e3
    h = sz.Uniform(0.25)(x)
    assert h.shape == (100,) and (h == 0.25).all()
    assert sz.Uniform(0.25).min_size == sz.Uniform(0.25).max_size == 0.25


@pytest.mark.parametrize("bad", [0, -1, np.nan, np.inf, "1", True, None])
def test_uniform_refuses_absurd_sizes(bad):
    with pytest.raises(MeshError, match="positive"):
        sz.Uniform(bad)


def test_callable_accepts_good_functions():
    x = np.random.default_rng(1).random((50, 2))
    assert np.allclose(sz.Callable(lambda p: 1 + p[:, 0])(x), 1 + x[:, 0])
    assert (sz.Callable(lambda p: 0.3)(x) == 0.3).all()  # one number for all points
    assert np.allclose(sz.Callable(lambda p: 1 + p[:, :1])(x), 1 + x[:, 0])  # a column
    assert np.allclose(sz.Callable(lambda q: 1 + q[1], vectorized=False)(x), 1 + x[:, 1])


def test_callable_cannot_change_the_callers_points():
    x = np.random.default_rng(1).random((5, 2))

    def mutate(p):
        p[:] = 0
        return np.ones(len(p))

    with pytest.raises(MeshError, match="raised ValueError"):
        sz.Callable(mutate)(x)
    assert (x != 0).any()


@pytest.mark.parametrize(
    "f, message",
    [
        (lambda p: np.ones(len(p) + 1), r"one value per point, shape \(7,\) for 7 points, not shape \(8,\)"),
        (lambda p: p[0], r"vectorized=False"),
        (lambda p: np.where(p[:, 0] > 0.5, np.nan, 1.0), r"returned nan at \(.*\): sizes must be finite"),
        (lambda p: 1 - 2 * p[:, 0], r"sizes must be positive"),
        (lambda p: np.zeros(len(p)), r"returned 0 at"),
        (lambda p: ["a"] * len(p), r"must return numbers"),
        (lambda p: 1 / 0, r"raised ZeroDivisionError"),
    ],
)
def test_callable_refuses_bad_output_with_a_sentence(f, message):
    x = np.linspace(0, 1, 14).reshape(7, 2)
    with pytest.raises(MeshError, match=message):
        sz.Callable(f)(x)


def test_callable_must_be_callable():
    with pytest.raises(MeshError, match="callable"):
        sz.Callable(3.0)


@given(SEEDS)
@FAST
def test_sources_take_their_values_and_are_monotone(seed):
    rng = np.random.default_rng(seed)
    for d in (2, 3):
        h_near, h_far = rng.uniform(0.01, 1, 2)
        radius = rng.uniform(0.1, 2)
        c = rng.normal(size=d)
        a, b = rng.normal(size=(2, d))
        for src, foot in ((sz.PointSource(c, h_near, h_far, radius), lambda: c),
                          (sz.LineSource(a, b, h_near, h_far, radius), lambda: a + rng.random() * (b - a))):
            assert src.dim == d
            # along rays leaving the feature the size moves monotonically from h_near to h_far
            for _ in range(4):
                o = foot()
                v = rng.normal(size=d)
                if isinstance(src, sz.LineSource):
                    v -= (v @ (b - a)) / ((b - a) @ (b - a)) * (b - a)  # perpendicular: the distance grows as t
                v /= np.linalg.norm(v)
                t = np.linspace(0, 2 * radius, 41)
                h = src(o + t[:, None] * v)
                assert h[0] == pytest.approx(h_near, rel=1e-12)
                assert np.allclose(h[t >= radius], h_far, rtol=1e-12)
                step = np.diff(h) * np.sign(h_far - h_near)
                assert (step >= -1e-12).all()
                assert np.allclose(h, h_near + (h_far - h_near) * np.minimum(t / radius, 1))


@pytest.mark.parametrize("d", [2, 3])
def test_background_grid_reproduces_linear_fields(d):
    rng = np.random.default_rng(d)
    origin, spacing = rng.normal(size=d), rng.uniform(0.1, 0.5, d)
    shape = (5, 4, 3)[:d]
    coef = rng.uniform(0.1, 1, d)
    nodes = np.stack(np.meshgrid(*[origin[a] + spacing[a] * np.arange(shape[a]) for a in range(d)], indexing="ij"), -1)
    field = sz.BackgroundGrid(origin, spacing, 5 + nodes @ coef)
    lo, hi = field.bounds
    x = lo + rng.random((200, d)) * (hi - lo)
    assert np.allclose(field(x), 5 + x @ coef, rtol=1e-12)
    assert np.allclose(field(nodes.reshape(-1, d)), 5 + nodes.reshape(-1, d) @ coef, rtol=1e-12)
    outside = hi + 1.0  # the box's corner value extends
    assert field(outside)[0] == pytest.approx(5 + hi @ coef)


def test_background_grid_refuses_bad_values():
    with pytest.raises(MeshError, match="positive"):
        sz.BackgroundGrid([0, 0], 1.0, [[1, 2], [0, 1]])
    with pytest.raises(MeshError, match="at least 2 nodes"):
        sz.BackgroundGrid([0, 0], 1.0, [[1, 2]])
    with pytest.raises(MeshError, match="spacing"):
        sz.BackgroundGrid([0, 0], -1.0, np.ones((2, 2)))


def test_composition():
    x = np.random.default_rng(3).random((100, 2))
    a, b = sz.Uniform(0.3), sz.PointSource([0.5, 0.5], 0.05, 1.0, 0.5)
    m = sz.minimum(a, b)
    assert np.array_equal(m(x), np.minimum(0.3, b(x)))
    assert m.min_size == 0.05 and m.max_size == 0.3
    assert np.allclose(sz.scaled(b, 2)(x), 2 * b(x))
    c = sz.clamped(b, 0.1, 0.5)
    assert np.array_equal(c(x), np.clip(b(x), 0.1, 0.5))
    assert (c.min_size, c.max_size) == (0.1, 0.5)
    assert sz.minimum(a) is a and sz.clamped(a) is a
    with pytest.raises(MeshError, match="must not exceed"):
        sz.clamped(a, 2, 1)
    with pytest.raises(MeshError, match="SizeField"):
        sz.minimum(a, 0.3)


# -- gradation in closed form --------------------------------------------------------------


@given(SEEDS)
@FAST
def test_graded_sources_are_the_exact_regularisation(seed):
    rng = np.random.default_rng(seed)
    g = rng.uniform(0.1, 1.0)
    h_near, h_far = rng.uniform(0.01, 1, 2)
    radius = rng.uniform(0.05, 0.5)
    slope = abs(h_far - h_near) / radius
    srcs = [
        sz.PointSource([0.5, 0.5], h_near, h_far, radius),
        sz.LineSource([0.3, 0.5], [0.7, 0.5], h_near, h_far, radius),
    ]
    # every minimiser y of f(y) + g|x - y| for x in the unit square lies within radius of it: sample y there
    side = np.linspace(-0.5, 1.5, 301)
    ys = np.stack(np.meshgrid(side, side, indexing="ij"), -1).reshape(-1, 2)
    x, y, z = rng.random((20, 2)), rng.random((40, 2)), rng.random((40, 2))
    for src in srcs:
        H = sz.graded(src, g)
        assert type(H) is type(src)
        if slope <= g:
            assert H is src
        hx = H(x)
        assert (hx <= src(x) + 1e-12).all()
        # the inf over the sampled y, spaced 1/150, can only overestimate the true inf, by <= (slope + g) / 150 / sqrt2
        brute = (src(ys)[None] + g * np.linalg.norm(x[:, None] - ys[None], axis=-1)).min(axis=1)
        assert (hx <= brute + 1e-12).all() and (brute - hx <= (slope + g) / 150 / math.sqrt(2) + 1e-12).all()
        # and it is g-Lipschitz exactly
        assert (np.abs(H(z) - H(y)) <= g * norm(z - y) + 1e-12).all()


def test_graded_uniform_and_composites():
    u = sz.Uniform(1.0)
    assert sz.graded(u, 0.2) is u
    src = sz.PointSource([0, 0], 0.01, 1.0, 0.1)
    m = sz.graded(sz.minimum(u, sz.scaled(src, 2)), 0.2)
    x = np.random.default_rng(0).random((50, 2))
    exact = np.minimum(1.0, 2 * np.minimum(1.0, 0.01 + 0.1 * norm(x)))  # 2 * (source graded at 0.2 / 2)
    assert np.allclose(m(x), exact)
    assert sz.graded(sz.clamped(src, hmax=0.5), 0.2)(x) == pytest.approx(np.minimum(0.5, 0.01 + 0.2 * norm(x)))


def test_graded_needs_bounds_for_a_function():
    with pytest.raises(MeshError, match="needs bounds"):
        sz.graded(sz.Callable(lambda p: 1.0), 0.3)


# -- gradation on a grid --------------------------------------------------------------------


def test_kappa_is_the_stencils_worst_ratio():
    for d, n in ((2, 61), (3, 21)):
        dip = sz.Callable(lambda p: np.where(norm(p) < 1e-9, 1e-6, 1e3))  # one node low, the rest high
        g = sz.Graded(dip, 1.0, ([-1] * d, [1] * d), spacing=2 / (n - 1))
        nodes = np.stack(np.meshgrid(*[np.linspace(-1, 1, n)] * d, indexing="ij"), -1).reshape(-1, d)[:, ::-1]
        r = norm(nodes)
        ratio = (g.H - 1e-6)[r > 0] / r[r > 0]
        assert ratio.min() >= 1 - 1e-9
        assert ratio.max() <= sz.KAPPA[d] + 1e-9 and ratio.max() > sz.KAPPA[d] - 2e-3


def cone_field(rng, d, k, L):
    """f = min_i (a_i + L |x - c_i|), L >= g: its regularisation is min_i (a_i + g |x - c_i|)."""
    c = rng.uniform(0.1, 0.9, (k, d))
    a = rng.uniform(0.005, 0.2, k)
    f = sz.Callable(lambda p: (a[None] + L * np.linalg.norm(p[:, None] - c[None], axis=-1)).min(axis=1))
    return f, (lambda p, g: (a[None] + g * np.linalg.norm(p[:, None] - c[None], axis=-1)).min(axis=1))


@pytest.mark.parametrize("d", [2, 3])
@given(seed=SEEDS)
@settings(max_examples=6, deadline=None)
def test_graded_grid_meets_its_bounds(d, seed):
    rng = np.random.default_rng(seed)
    g, L = rng.uniform(0.1, 0.5), rng.uniform(0.5, 3)
    f, exact = cone_field(rng, d, int(rng.integers(1, 5)), L)
    s = 1 / 128 if d == 2 else 1 / 24
    G = sz.graded(f, g, ([0] * d, [1] * d), spacing=s)
    assert isinstance(G, sz.Graded)
    kappa = sz.KAPPA[d]
    R = (L + (2 * kappa + 1) * g) * s * math.sqrt(d) / 2
    x, y = rng.random((400, d)), rng.random((400, d))
    hx, hy, Hx = G(x), G(y), exact(x, g)
    assert (hx <= f(x)).all()  # never exceeds the input
    assert (hx >= Hx - 1e-12).all()  # never below the exact regularisation
    assert (hx <= kappa * Hx + R).all()
    assert (np.abs(hx - hy) <= kappa * g * norm(x - y) + R).all()


@pytest.mark.parametrize("d", [2, 3])
def test_graded_grid_is_close_when_the_dips_are_on_nodes(d):
    # the L s term of the bound is the grid missing the bottom of a dip; with every dip on a node it vanishes
    rng = np.random.default_rng(d)
    s, g = (1 / 64, 0.3) if d == 2 else (1 / 16, 0.3)
    c = np.round(rng.uniform(0.1, 0.9, (3, d)) / s) * s
    a = np.array([0.002, 0.01, 0.05])
    f = sz.Callable(lambda p: (a[None] + 5.0 * np.linalg.norm(p[:, None] - c[None], axis=-1)).min(axis=1))
    G = sz.graded(f, g, ([0] * d, [1] * d), spacing=s)
    x = rng.random((2000, d))
    H = (a[None] + g * np.linalg.norm(x[:, None] - c[None], axis=-1)).min(axis=1)
    kappa = sz.KAPPA[d]
    h = G(x)
    assert (h >= H - 1e-12).all() and (h <= kappa * H + (2 * kappa + 1) * g * s * math.sqrt(d) / 2).all()
    assert np.median(h / H) < (1.03 if d == 2 else 1.05)


@given(SEEDS)
@FAST
def test_graded_grid_keeps_a_field_that_meets_the_limit(seed):
    rng = np.random.default_rng(seed)
    g = rng.uniform(0.1, 0.5)
    k = rng.uniform(1, 4, 2)
    amp = 0.9 * g / np.linalg.norm(k)  # |grad f| <= amp * |k| < g
    f = sz.Callable(lambda p: 0.5 + amp * np.sin(k[0] * p[:, 0]) * np.cos(k[1] * p[:, 1]))
    G = sz.graded(f, g, ([0, 0], [2, 1]), spacing=1 / 64)
    x = rng.uniform([-0.5, -0.5], [2.5, 1.5], (500, 2))  # outside the box as well
    assert np.allclose(G(x), f(x), rtol=1e-12, atol=0)
    assert np.allclose(G.H, G.h0, rtol=1e-12, atol=0)


def test_graded_background_grid_uses_its_own_grid():
    v = np.ones((11, 11))
    v[5, 5] = 0.01
    bg = sz.BackgroundGrid([0, 0], 0.1, v)
    G = sz.graded(bg, 0.2)
    assert G.spacing == pytest.approx(0.1) and G.shape == (11, 11)
    assert G([0.5, 0.5])[0] == pytest.approx(0.01)
    assert G([0.0, 0.0])[0] == pytest.approx(0.01 + 0.2 * math.sqrt(0.5), rel=0.03)


def test_graded_minimum_grades_closed_forms_exactly():
    src = sz.PointSource([0.5, 0.5], 1e-4, 1.0, 0.01)  # far finer than the grid
    f = sz.Callable(lambda p: 0.5 + 0 * p[:, 0])
    G = sz.graded(sz.minimum(f, src), 0.3, ([0, 0], [1, 1]), spacing=1 / 16)
    x = np.random.default_rng(0).random((100, 2))
    assert np.allclose(G(x), np.minimum(0.5, 1e-4 + 0.3 * norm(x - 0.5)))


def test_graded_grid_refuses_huge_grids():
    with pytest.raises(MeshError, match="nodes"):
        sz.graded(sz.Callable(lambda p: 1.0), 0.3, ([0, 0], [1, 1]), spacing=1e-5)


# -- sizes at points ---------------------------------------------------------------------------


@pytest.mark.parametrize("d", [2, 3])
def test_point_sizes_against_brute_force(d):
    rng = np.random.default_rng(d)
    sites = rng.random((300, d))
    values = rng.uniform(0.001, 0.1, 300)
    x = rng.uniform(-0.5, 1.5, (2000, d))
    ref = brute_cones(sites, values, 0.3, x)
    assert np.allclose(sz.PointSizes(sites, values, 0.3, tolerance=0)(x), ref, rtol=1e-12)
    h = sz.PointSizes(sites, values, 0.3)(x)
    assert (h >= ref * (1 - 1e-12)).all() and (h <= ref * 1.02 * (1 + 1e-12)).all()
    coarse = sz.graded(sz.PointSizes(sites, values, 0.3, tolerance=0), 0.1)
    assert np.allclose(coarse(x), brute_cones(sites, values, 0.1, x), rtol=1e-12)


def test_point_sizes_drop_only_points_that_change_nothing():
    rng = np.random.default_rng(7)
    sites = rng.random((500, 2))
    values = rng.uniform(0.001, 0.5, 500)
    ps = sz.PointSizes(sites, values, 0.3, tolerance=0)
    x = rng.random((3000, 2))
    assert np.allclose(ps(x), brute_cones(sites, values, 0.3, x), rtol=1e-12)
    assert ps.active < 500


# -- local feature size ----------------------------------------------------------------------


def test_lfs_of_a_square_and_a_slot():
    assert np.allclose(sz.local_feature_size(*square()), 1.0)
    d, L = 0.01, 3.0
    p = np.array([[0, 0], [L, 0], [0, d], [L, d]])
    assert np.allclose(sz.local_feature_size(p, [[0, 1], [2, 3]]), d)


def test_lfs_of_a_comb():
    w, u, base = 0.1, 0.05, 0.5
    p, s = comb(4, w, u, base)
    lfs = sz.local_feature_size(p, s)
    assert np.allclose(lfs, brute_vertex_lfs(p, s), rtol=1e-12)
    inner = (p[:, 0] > 1e-9) & (p[:, 0] < p[:, 0].max() - 1e-9)
    assert np.allclose(lfs[inner & (p[:, 1] > 0)], u)  # every vertex beside a gap: across the gap
    assert np.allclose(lfs[[2, len(p) - 1]], w)  # the outer top corners: across their own tooth
    assert np.allclose(lfs[[0, 1]], math.hypot(w, base))


@given(SEEDS)
@settings(max_examples=25, deadline=None)
def test_lfs_against_brute_force_on_random_graphs(seed):
    p, s = random_pslg(seed)
    assert np.allclose(sz.local_feature_size(p, s), brute_vertex_lfs(p, s), rtol=1e-12)
    assert np.allclose(sz.local_feature_size(p, s), brute_lfs(p, s, p), rtol=1e-12)
    # the samples along the segments carry Ruppert's lfs too
    fs = sz.FeatureSize(p, s)
    assert np.allclose(fs.site_lfs, brute_lfs(p, s, fs.sites), rtol=1e-12)


def test_lfs_at_scale_uses_no_quadratic_search():
    rng = np.random.default_rng(0)
    p = rng.random((100_000, 2))
    lfs = sz.local_feature_size(p, None)
    sub = rng.choice(len(p), 200, replace=False)
    ref = np.array([np.partition(np.linalg.norm(p - p[i], axis=1), 1)[1] for i in sub])
    assert np.allclose(lfs[sub], ref, rtol=1e-12)


@pytest.mark.parametrize(
    "points, segments, message",
    [
        ([[0, 0], [1, 0], [1, 0]], [[0, 1]], r"Vertex 1 .* lies on vertex 2"),
        ([[0, 0], [1, 0], [0.5, 0]], [[0, 1]], r"Vertex 2 .* lies on segment 0 \(0, 1\)"),
        ([[0, 0], [1, 1], [0, 1], [1, 0]], [[0, 1], [2, 3]], r"Segment 0 meets segment 1 \(2, 3\) near \(0.5, 0.5\)"),
        ([[0, 0], [1, 0.3], [0.37, -1], [0.41, 2]], [[0, 1], [2, 3]], r"meets segment .* segments must not cross"),
        ([[0, 0], [1, 0]], [[0, 1], [1, 0]], r"more than once"),
        ([[0, 0], [1, 0]], [[0, 2]], r"does not exist"),
        ([[0, 0], [1, 0]], [[1, 1]], r"to itself"),
        ([[0, 0]], None, r"at least two vertices"),
    ],
)
def test_lfs_refuses_broken_graphs(points, segments, message):
    with pytest.raises(MeshError, match=message):
        sz.FeatureSize(points, segments)


# -- the feature size field ---------------------------------------------------------------------


def test_feature_size_follows_a_slot_along_its_length():
    d, L = 0.02, 4.0
    p = np.array([[0, 0], [L, 0], [0, d], [L, d]])
    fs = sz.FeatureSize(p, [[0, 1], [2, 3]], gradation=0.3)
    x = np.column_stack([np.linspace(0, L, 50), np.full(50, d / 2)])
    h = fs(x)
    # at the midline every wall point is d/2 away and carries lfs d: h = d + g d/2 (vertices alone would give
    # d + g L/2 in the middle)
    assert np.allclose(h, d * (1 + 0.3 / 2), rtol=0.03)


def test_feature_size_samples_a_lone_long_segment_sparsely():
    p = np.array([[0, 0], [100.0, 0], [0, 0.01]])
    fs = sz.FeatureSize(p, [[0, 1], [0, 2]])
    assert len(fs.sites) < 300  # bisection by lfs: logarithmic in 100 / 0.01, not 100 / 0.01
    assert fs([50.0, 0])[0] > 10  # far from the short segment the size is large


@given(SEEDS)
@settings(max_examples=10, deadline=None)
def test_feature_size_is_graded_and_below_the_lfs(seed):
    p, s = random_pslg(seed)
    g, factor = 0.3, 0.7
    fs = sz.FeatureSize(p, s, gradation=g, factor=factor)
    rng = np.random.default_rng(seed)
    assert (fs(fs.sites) <= factor * fs.site_lfs * 1.02 + 1e-12).all()
    x, y = rng.random((300, 2)), rng.random((300, 2))
    ref = brute_cones(fs.sites, factor * fs.site_lfs, g, x)
    hx = fs(x)
    assert (hx >= ref * (1 - 1e-12)).all() and (hx <= 1.02 * ref + 1e-12).all()
    assert (np.abs(hx - fs(y)) <= g * norm(x - y) + 0.02 * np.maximum(hx, fs(y)) + 1e-12).all()


def test_boundary_size():
    p, s = polygon([[0, 0], [1, 0], [1, 2], [0, 2]])
    assert sz.boundary_size(p, s) == 1.5
    assert sz.boundary_size(p, s, "mean") == 1.5
    assert sz.boundary_size(p, s[:3]) == 1.0


# -- the default size --------------------------------------------------------------------------


def test_default_size_by_kind():
    p, s = square()
    assert isinstance(sz.default_size(p, s), sz.FeatureSize)
    assert isinstance(sz.default_size(p, s, 0.1), sz.Uniform)
    assert isinstance(sz.default_size(p, s, lambda x: 0.1 + x[:, 0]), sz.Callable)
    u = sz.Uniform(0.2)
    assert sz.default_size(p, s, u) is u
    b = sz.default_size(p, s, None, hmin=0.3, hmax=0.4)
    hb = b(np.random.default_rng(0).random((100, 2)))
    assert ((hb >= 0.3) & (hb <= 0.4)).all()
    h = sz.default_size(p, s)(np.array([[0.5, 0.5], [0.5, 0.0]]))
    # a side's midpoint has lfs 1/2 (the disc touching both corners); the centre is graded from there
    assert h[1] == pytest.approx(0.5, rel=0.02) and h[0] == pytest.approx(0.5 + 0.3 * 0.5, rel=0.02)


@pytest.mark.parametrize("bad", [0, -0.1, float("nan"), float("inf"), True, "0.1", [0.1]])
def test_default_size_refuses_absurd_values(bad):
    p, s = square()
    with pytest.raises(MeshError, match="size"):
        sz.default_size(p, s, bad)


def test_default_size_refuses_too_many_elements_with_the_estimate():
    p, s = square()
    with pytest.raises(MeshError, match=r"A size of 1e-06 would need about 2.3e\+12 elements .* limit of 1e\+09"):
        sz.default_size(p, s, 1e-6)
    with pytest.raises(MeshError, match=r"This size field would need about 2.3e\+12"):
        sz.default_size(p, s, lambda x: 1e-6)
    assert isinstance(sz.default_size(p, s, 1e-4), sz.Uniform)  # 2.3e8: allowed


def test_estimate_elements():
    assert sz.estimate_elements(sz.Uniform(0.1), ([0, 0], [1, 2])) == pytest.approx(2 * 4 / math.sqrt(3) / 0.01)
    assert sz.estimate_elements(sz.Uniform(0.1), ([0, 0, 0], [1, 1, 1])) == pytest.approx(6 * math.sqrt(2) / 1e-3)
    assert sz.estimate_elements(sz.Uniform(0.1), ([0, 0, 0], [1, 1, 0])) == pytest.approx(4 / math.sqrt(3) / 0.01)
    assert sz.estimate_elements(sz.Uniform(0.1), ([0, 0], [1, 0])) == 0.0
    # a uniform field is integrated in closed form; the sampled integral of the same constant agrees
    for box in (([0, 0], [1, 2]), ([0, 0, 0], [1, 1, 1]), ([0, 0, 0], [1, 1, 0]), ([-3, 1], [2, 1.5])):
        assert sz.estimate_elements(sz.Uniform(0.07), box) == pytest.approx(
            sz.estimate_elements(sz.Callable(lambda p: np.full(len(p), 0.07)), box), rel=1e-12)


def test_three_dimensional_sizes():
    rng = np.random.default_rng(5)
    cube = rng.random((20, 3))
    f = sz.default_size(cube, None, sz.minimum(sz.Uniform(0.2), sz.PointSource([0.5, 0.5, 0.5], 0.01, 0.2, 0.3)))
    x = rng.random((100, 3))
    assert np.allclose(f(x), np.minimum(0.2, 0.01 + 0.19 * np.minimum(norm(x - 0.5) / 0.3, 1)))
    with pytest.raises(MeshError, match="planar"):
        sz.default_size(cube)
    with pytest.raises(MeshError, match="would need about"):
        sz.default_size(cube, None, 1e-4)
