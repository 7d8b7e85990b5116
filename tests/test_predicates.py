"""Exact predicates: the sign must equal the sign of the exact rational determinant.

The reference evaluates the same determinants with fractions.Fraction (every
float64 is a rational, so this is exact).  Inputs are chosen to break naive
floating point: ulp-perturbed near-collinear grids (Kettner et al.'s classic
test), exactly collinear / cocircular / cospherical points, duplicates,
coordinates far from the origin, and hypothesis-built near-degenerate inputs
nudged by a few ulps with np.nextafter.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meshcore.predicates import incircle, insphere, orient2d, orient3d

# -- exact references ----------------------------------------------------------------


def _det(m):
    """Determinant of a small square matrix of Fractions (cofactor expansion)."""
    if len(m) == 1:
        return m[0][0]
    total = Fraction(0)
    for j, v in enumerate(m[0]):
        if v:
            minor = [row[:j] + row[j + 1:] for row in m[1:]]
            total += (-1) ** j * v * _det(minor)
    return total


def _sign(x):
    return (x > 0) - (x < 0)


def ref_orient2d(a, b, c):
    rows = [[Fraction(p[0]), Fraction(p[1]), Fraction(1)] for p in (a, b, c)]
    return _sign(_det(rows))


def ref_incircle(a, b, c, d):
    rows = []
    for p in (a, b, c, d):
        x, y = Fraction(p[0]), Fraction(p[1])
        rows.append([x, y, x * x + y * y, Fraction(1)])
    return _sign(_det(rows))


def ref_orient3d(a, b, c, d):
    # Shewchuk's convention: det |a-d; b-d; c-d|
    rows = [[Fraction(p[i]) - Fraction(d[i]) for i in range(3)] for p in (a, b, c)]
    return _sign(_det(rows))


def ref_insphere(a, b, c, d, e):
    rows = []
    for p in (a, b, c, d):
        v = [Fraction(p[i]) - Fraction(e[i]) for i in range(3)]
        rows.append(v + [v[0] * v[0] + v[1] * v[1] + v[2] * v[2]])
    return _sign(_det(rows))


def s_orient2d(a, b, c):
    return _sign(orient2d(a[0], a[1], b[0], b[1], c[0], c[1]))


def s_incircle(a, b, c, d):
    return _sign(incircle(a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]))


def s_orient3d(a, b, c, d):
    return _sign(orient3d(*a, *b, *c, *d))


def s_insphere(a, b, c, d, e):
    return _sign(insphere(*a, *b, *c, *d, *e))


def naive_orient2d(a, b, c):
    return _sign((a[0] - c[0]) * (b[1] - c[1]) - (a[1] - c[1]) * (b[0] - c[0]))


# -- classic adversarial inputs ------------------------------------------------------


def test_kettner_near_collinear_grid():
    """Points (0.5 + i u, 0.5 + j u), u = 2^-53, against the line through (12, 12) and (24, 24).

    Naive arithmetic gets a scrambled sign pattern (Kettner, Mehlhorn, Pion,
    Schirra, Yap: "Classroom examples of robustness problems"); the exact
    answer is the sign of j - i.
    """
    u = 2.0 ** -53
    q, r = (12.0, 12.0), (24.0, 24.0)
    naive_wrong = 0
    for i in range(128):
        for j in range(128):
            p = (0.5 + i * u, 0.5 + j * u)
            expected = ref_orient2d(p, q, r)
            assert s_orient2d(p, q, r) == expected
            assert s_orient2d(q, r, p) == expected
            naive_wrong += naive_orient2d(p, q, r) != expected
    assert naive_wrong > 1000  # the test really is adversarial


def test_near_collinear_with_nextafter_offsets():
    """A point nudged k ulps off the segment ab, for segments in every direction."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        a = rng.uniform(-10, 10, 2)
        b = rng.uniform(-10, 10, 2)
        t = rng.uniform(0, 1)
        c = a + t * (b - a)
        for k in range(-3, 4):
            cc = c.copy()
            for _ in range(abs(k)):
                cc = np.nextafter(cc, cc + np.sign(k) * np.array([1.0, -1.0]))
            assert s_orient2d(a, b, cc) == ref_orient2d(a, b, cc)


def test_integer_grid_collinear_is_exactly_zero():
    pts = [(float(x), float(y)) for x in range(-3, 4) for y in range(-3, 4)]
    for a in pts[::3]:
        for b in pts[1::4]:
            for c in pts[::2]:
                assert s_orient2d(a, b, c) == ref_orient2d(a, b, c)
    # a long collinear run, exactly representable: y = 2x + 1 with dyadic steps
    xs = np.arange(-50, 50) * 2.0 ** -7 + 1024.0
    line = [(x, 2 * x + 1) for x in xs]
    for i in range(0, 100, 7):
        for j in range(3, 100, 11):
            for k in range(5, 100, 13):
                assert orient2d(*line[i], *line[j], *line[k]) == 0.0


def _circle_points(r):
    return [(float(x), float(y)) for x in range(-r, r + 1) for y in range(-r, r + 1) if x * x + y * y == r * r]


def test_cocircular_is_exactly_zero():
    """Integer points on x^2 + y^2 = 65^2 (36 of them), also shifted and scaled exactly."""
    base = _circle_points(65)
    assert len(base) == 36
    for scale, shift in ((1.0, 0.0), (2.0 ** -20, 0.0), (1.0, 2.0 ** 20), (2.0 ** -10, 3.0 * 2 ** 15)):
        pts = [(x * scale + shift, y * scale - shift) for x, y in base]
        for i in range(0, 36, 5):
            for j in range(1, 36, 7):
                for k in range(2, 36, 3):
                    for m in range(3, 36, 8):
                        a, b, c, d = pts[i], pts[j], pts[k], pts[m]
                        assert incircle(*a, *b, *c, *d) == 0.0
        # one ulp inside / outside the circle
        a, b, c = pts[0], pts[9], pts[18]
        for d in pts[20:30]:
            for direction in (0.0, 1e300, -1e300):
                dd = (np.nextafter(d[0], direction), d[1])
                assert s_incircle(a, b, c, dd) == ref_incircle(a, b, c, dd)


def test_duplicates_and_degenerate_triples():
    a, b, c = (0.1, 0.2), (0.3, 0.7), (-0.5, 0.25)
    assert orient2d(*a, *a, *b) == 0.0
    assert orient2d(*a, *b, *a) == 0.0
    assert incircle(*a, *b, *c, *a) == 0.0
    assert incircle(*a, *a, *b, *c) == 0.0
    a3, b3, c3 = (0.1, 0.2, 0.3), (1.0, -2.0, 0.5), (0.7, 0.7, 0.1)
    assert orient3d(*a3, *a3, *b3, *c3) == 0.0
    d3 = (0.2, 0.4, 0.9)
    assert insphere(*a3, *b3, *c3, *d3, *a3) == 0.0


def test_far_from_origin():
    """A 1e6 offset with 1e-3 spacing: differences lose their low bits, predicates must not."""
    rng = np.random.default_rng(3)
    base = 1e6
    for _ in range(500):
        i = rng.integers(0, 8, (4, 2))
        pts = [(base + 1e-3 * p[0], base + 1e-3 * p[1]) for p in i]
        a, b, c, d = pts
        assert s_orient2d(a, b, c) == ref_orient2d(a, b, c)
        assert s_incircle(a, b, c, d) == ref_incircle(a, b, c, d)


def test_orient3d_coplanar_and_near_coplanar():
    rng = np.random.default_rng(11)
    # integer points on the plane x + 2y - z = 3: exactly coplanar
    plane = [(float(x), float(y), float(x + 2 * y - 3)) for x in range(-3, 4) for y in range(-3, 4)]
    for _ in range(200):
        a, b, c, d = (plane[k] for k in rng.integers(0, len(plane), 4))
        assert orient3d(*a, *b, *c, *d) == 0.0
    # near coplanar: a point on a random plane, nudged by ulps
    for _ in range(300):
        a, b, c = (rng.uniform(-1, 1, 3) + 100 for _ in range(3))
        s, t = rng.uniform(0, 1, 2)
        d = a + s * (b - a) + t * (c - a)
        d = np.nextafter(d, d + rng.integers(-1, 2, 3))
        assert s_orient3d(a, b, c, d) == ref_orient3d(a, b, c, d)


def test_insphere_cospherical_and_near():
    # integer points on x^2 + y^2 + z^2 = 9: (3,0,0) perms and (2,2,1) perms with signs
    sph = sorted({(x, y, z) for x in range(-3, 4) for y in range(-3, 4) for z in range(-3, 4)
                  if x * x + y * y + z * z == 9})
    sph = [tuple(float(v) for v in p) for p in sph]
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(200):
        idx = rng.choice(len(sph), 5, replace=False)
        a, b, c, d, e = (sph[k] for k in idx)
        if orient3d(*a, *b, *c, *d) == 0.0:
            continue
        assert insphere(*a, *b, *c, *d, *e) == 0.0
        ee = tuple(np.nextafter(np.array(e), 0.0))  # one ulp towards the centre
        assert s_insphere(a, b, c, d, ee) == ref_insphere(a, b, c, d, ee) == _sign(orient3d(*a, *b, *c, *d))
        checked += 1
    assert checked > 50


# -- hypothesis: random and near-degenerate inputs ------------------------------------

# The guarantee excludes underflow, so values below 1e-30 in magnitude are
# snapped to zero (the smallest nonzero difference is then about 1e-46 and the
# degree-4 incircle terms stay far above the subnormal range).


def _no_tiny(v):
    return 0.0 if abs(v) < 1e-30 else v


unit = st.floats(min_value=-1, max_value=1).map(_no_tiny)
coord = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False).map(_no_tiny)
small_int = st.integers(min_value=-4, max_value=4)


def _nudge(x, k):
    """x moved k ulps (zero stays zero: one ulp from zero is subnormal)."""
    if x == 0.0:
        return 0.0
    for _ in range(abs(k)):
        x = np.nextafter(x, np.inf if k > 0 else -np.inf)
    return float(x)


@st.composite
def near_degenerate_2d(draw):
    """Four points: a, b, c random; d on a "circle-ish" or line position, each coordinate nudged by ulps."""
    base = draw(st.sampled_from([0.0, 1.0, 1e6, -3.5e4]))
    span = draw(st.sampled_from([1.0, 1e-3, 1e-9]))
    pts = []
    for _ in range(3):
        pts.append((base + span * draw(unit), base + span * draw(unit)))
    a, b, c = pts
    t = draw(st.one_of(st.sampled_from([0.5, 0.25, 2.0, -1.0, 0.375]), st.floats(-2, 2)))
    kind = draw(st.sampled_from(["line", "copy", "circle"]))
    if kind == "line":
        d = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
    elif kind == "copy":
        d = draw(st.sampled_from(pts))
    else:  # reflect c through the perpendicular bisector of ab: cocircular in exact arithmetic
        mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
        ux, uy = b[0] - a[0], b[1] - a[1]
        n2 = ux * ux + uy * uy or 1.0
        s = ((c[0] - mx) * ux + (c[1] - my) * uy) / n2
        d = (c[0] - 2 * s * ux, c[1] - 2 * s * uy)
    d = (_nudge(d[0], draw(small_int)), _nudge(d[1], draw(small_int)))
    # a subnormal t (st.floats draws them) puts d in the underflow range, which the guarantee excludes
    return a, b, c, (_no_tiny(d[0]), _no_tiny(d[1]))


@settings(max_examples=300, deadline=None)
@given(near_degenerate_2d())
def test_orient2d_and_incircle_match_exact_reference(pts):
    a, b, c, d = pts
    assert s_orient2d(a, b, d) == ref_orient2d(a, b, d)
    assert s_orient2d(a, b, c) == ref_orient2d(a, b, c)
    assert s_incircle(a, b, c, d) == ref_incircle(a, b, c, d)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coord, coord), min_size=4, max_size=4))
def test_random_2d_match_exact_reference(pts):
    a, b, c, d = pts
    assert s_orient2d(a, b, c) == ref_orient2d(a, b, c)
    assert s_incircle(a, b, c, d) == ref_incircle(a, b, c, d)


@st.composite
def near_degenerate_3d(draw):
    base = draw(st.sampled_from([0.0, 1.0, 1e5]))
    pts = [tuple(base + draw(unit) for _ in range(3)) for _ in range(4)]
    a, b, c, d = (np.array(p) for p in pts)
    s, t = _no_tiny(draw(st.floats(-1, 2))), _no_tiny(draw(st.floats(-1, 2)))
    kind = draw(st.sampled_from(["plane", "free", "copy"]))
    if kind == "plane":
        d = a + s * (b - a) + t * (c - a)
    elif kind == "copy":
        d = b.copy()
    # a tiny s or t on tiny points can make d's coordinates underflow insphere's degree-5 terms, which the
    # guarantee excludes: snap them as the strategies do
    d = np.array([_no_tiny(_nudge(v, draw(small_int))) for v in d])
    e = np.array([base + draw(unit) for _ in range(3)])
    return a, b, c, d, e


@settings(max_examples=150, deadline=None)
@given(near_degenerate_3d())
def test_orient3d_and_insphere_match_exact_reference(pts):
    a, b, c, d, e = pts
    assert s_orient3d(a, b, c, d) == ref_orient3d(a, b, c, d)
    assert s_insphere(a, b, c, d, e) == ref_insphere(a, b, c, d, e)
    # e on the sphere is hard to make in floats; a copy of a vertex is exactly on it
    assert insphere(*a, *b, *c, *d, *b) == 0.0


# -- permutation properties -----------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(near_degenerate_2d())
def test_2d_antisymmetry(pts):
    a, b, c, d = pts
    o = s_orient2d(a, b, c)
    assert s_orient2d(b, c, a) == o and s_orient2d(c, a, b) == o
    assert s_orient2d(b, a, c) == -o and s_orient2d(a, c, b) == -o
    ic = s_incircle(a, b, c, d)
    assert s_incircle(b, c, a, d) == ic and s_incircle(c, a, b, d) == ic
    assert s_incircle(b, a, c, d) == -ic
    # d inside abc's circle <=> a inside bcd's circle, with orientation taken into account
    assert s_incircle(d, b, c, a) == -ic


@settings(max_examples=100, deadline=None)
@given(near_degenerate_3d())
def test_3d_antisymmetry(pts):
    a, b, c, d, e = pts
    o = s_orient3d(a, b, c, d)
    assert s_orient3d(b, c, a, d) == o
    assert s_orient3d(b, a, c, d) == -o
    assert s_orient3d(a, b, d, c) == -o
    i = s_insphere(a, b, c, d, e)
    assert s_insphere(b, a, c, d, e) == -i
    assert s_insphere(a, b, c, e, d) == -i


def test_values_approximate_the_determinant():
    """Away from degeneracy the value is the determinant itself, not just its sign."""
    rng = np.random.default_rng(2)
    for _ in range(100):
        a, b, c, d = (tuple(rng.uniform(-1, 1, 2)) for _ in range(4))
        exact = float(_det([[Fraction(p[0]), Fraction(p[1]), Fraction(1)] for p in (a, b, c)]))
        assert orient2d(*a, *b, *c) == pytest.approx(exact, rel=1e-12, abs=1e-15)
        rows = [[Fraction(p[0]), Fraction(p[1]), Fraction(p[0]) ** 2 + Fraction(p[1]) ** 2, Fraction(1)]
                for p in (a, b, c, d)]
        assert incircle(*a, *b, *c, *d) == pytest.approx(float(_det(rows)), rel=1e-10, abs=1e-14)


# -- each adaptive stage on its own ---------------------------------------------------
# Random inputs rarely reach the later stages, so call them directly with an
# infinite error bound, which no estimate clears: the adaptive routine then
# runs to its exact stage (or stops where the differences were exact), and
# must give the exact sign on any input.


def test_later_stages_directly():
    from meshcore import predicates as P

    rng = np.random.default_rng(17)
    for _ in range(300):
        base = rng.choice([0.0, 1.0, 1e6])
        a, b, c, d, e = (base + rng.uniform(-1, 1, 3) * rng.choice([1.0, 1e-8]) for _ in range(5))
        if rng.random() < 0.3:
            d = a + 0.5 * (b - a)  # often exactly collinear / coplanar
        r2 = ref_orient2d(a, b, d)
        assert _sign(P._orient2d_adapt(a[0], a[1], b[0], b[1], d[0], d[1], np.inf)) == r2
        ric = ref_incircle(a, b, c, d)
        assert _sign(P._incircle_adapt(a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1], np.inf)) == ric
        assert _sign(P._incircle_exact(a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1])) == ric
        r3 = ref_orient3d(a, b, c, d)
        assert _sign(P._orient3d_adapt(*a, *b, *c, *d, np.inf)) == r3
        assert _sign(P._insphere_exact(*a, *b, *c, *d, *e)) == ref_insphere(a, b, c, d, e)
        assert _sign(P._insphere_adapt(*a, *b, *c, *d, *e, np.inf)) == ref_insphere(a, b, c, d, e)


def _incircle_value(a, b, c, d):
    """The exact incircle determinant (a Fraction), in stage B's form over the differences to d."""
    ax, ay, bx, by, cx, cy, dx, dy = (Fraction(v) for v in (*a, *b, *c, *d))
    A, B, C, D, E, G = ax - dx, bx - dx, cx - dx, ay - dy, by - dy, cy - dy
    return (A * A + D * D) * (B * G - C * E) + (B * B + E * E) * (C * D - A * G) + (C * C + G * G) * (A * E - B * D)


def _incircle_permanent(a, b, c, d):
    """Stage A's permanent, in the same floating-point operations."""
    adx, bdx, cdx = a[0] - d[0], b[0] - d[0], c[0] - d[0]
    ady, bdy, cdy = a[1] - d[1], b[1] - d[1], c[1] - d[1]
    alift, blift, clift = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    return ((abs(bdx * cdy) + abs(cdx * bdy)) * alift + (abs(cdx * ady) + abs(adx * cdy)) * blift
            + (abs(adx * bdy) + abs(bdx * ady)) * clift)


def _check_second_order(a, b, c, d):
    """incircle's second-order stage against the exact determinant: within the error its docstring derives
    (111 u^2 of the permanent, plus the last rounding), and of the exact sign whenever it says it is certain."""
    from meshcore import predicates as P

    perm = _incircle_permanent(a, b, c, d)
    value, certain = P._incircle_second_order(a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1], perm)
    exact = _incircle_value(a, b, c, d)
    u = Fraction(1, 2 ** 53)
    assert abs(Fraction(value) - exact) <= 112 * u * u * Fraction(perm) + 2 * u * abs(Fraction(value))
    if certain:
        assert _sign(value) == _sign(exact)
        assert abs(value) > P.ICCERRBOUND_S * perm
    assert s_incircle(a, b, c, d) == _sign(exact)
    return certain


@st.composite
def near_cocircular(draw):
    """Four points on one circle as floating point makes them (cos and sin rounded, then scaled and moved), the
    last nudged by a few ulps: what holes and gears give the CDT.  Stage A decides none of these; the
    differences are exact near the circle's own scale and inexact where it crosses an axis or lies far out."""
    centre = draw(st.sampled_from([(0.0, 0.0), (0.5, 0.5), (1.5, -0.5), (1e3, 1e3), (-3.5e4, 2e4)]))
    radius = draw(st.sampled_from([1.0, 0.2, 1e-3, 37.5]))
    pts = []
    for _ in range(4):
        t = draw(st.floats(0.0, 2 * np.pi))  # (tiny cosines snapped to zero: the guarantee excludes underflow)
        pts.append((centre[0] + radius * _no_tiny(np.cos(t)), centre[1] + radius * _no_tiny(np.sin(t))))
    d = (_nudge(pts[3][0], draw(small_int)), _nudge(pts[3][1], draw(small_int)))
    return pts[0], pts[1], pts[2], d


@settings(max_examples=500, deadline=None)
@given(near_cocircular())
def test_incircle_second_order_stage_on_near_cocircular_points(pts):
    _check_second_order(*pts)


def test_incircle_second_order_stage_decides_polygon_points():
    """The points of a circle's inscribed polygon (a hole, a gear), four at a time as the CDT meets them: the
    second-order stage decides nearly all (stage B took 2 us each, it takes about 50 ns), with the exact
    sign; exactly cocircular ones (a zero determinant) it never claims."""
    decided = total = 0
    for centre, r, k in (((0.5, 0.5), 0.2, 16), ((1.5, 0.5), 0.3, 24), ((0.0, 0.0), 0.2, 20), ((0.05, 0.0), 0.25, 10)):
        th = np.linspace(0, 2 * np.pi, k + 1)[:-1]
        ring = [(centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)) for t in th]
        for i in range(k):
            for j in (1, 2, 3):
                decided += _check_second_order(ring[i], ring[(i + j) % k], ring[(i + j + 1) % k],
                                               ring[(i + j + 3) % k])
                total += 1
    assert decided >= 0.95 * total
    for a, b, c, d in (((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)), ((0, 0), (2, 0), (2, 2), (0, 2)),
                       ((0.1, 0.1), (0.3, 0.1), (0.3, 0.3), (0.1, 0.3))):
        if _incircle_value(a, b, c, d) == 0:
            assert not _check_second_order(a, b, c, d)


@st.composite
def near_cospherical(draw):
    """Five points on one sphere as floating point makes them (unit vectors rounded, then scaled and moved),
    the last one nudged by a few ulps: insphere's filter cannot decide these, its stages B and C must."""
    centre = draw(st.sampled_from([(0.0, 0.0, 0.0), (1.0, -2.0, 0.5), (1e4, 1e4, -1e4)]))
    radius = draw(st.sampled_from([1.0, 1e-3, 37.5]))
    pts = []
    for _ in range(5):
        v = np.array([_no_tiny(draw(st.floats(-1, 1))) for _ in range(3)])  # (the guarantee excludes underflow)
        n = np.linalg.norm(v)
        v = v / n if n > 1e-3 else np.array([1.0, 0.0, 0.0])
        pts.append(np.asarray(centre) + radius * v)
    e = np.array([_nudge(x, draw(small_int)) for x in pts[4]])
    return pts[0], pts[1], pts[2], pts[3], e


@settings(max_examples=400, deadline=None)
@given(near_cospherical())
def test_insphere_on_near_cospherical_points_matches_the_exact_reference(pts):
    a, b, c, d, e = pts
    assert s_insphere(a, b, c, d, e) == ref_insphere(a, b, c, d, e)



def _insphere_value(a, b, c, d, e):
    """The exact insphere determinant (a Fraction), in stage A's cofactor form over the differences to e."""
    A, B, C, D = ([Fraction(p[i]) - Fraction(e[i]) for i in range(3)] for p in (a, b, c, d))

    def det3(p, q, r):
        return (p[0] * (q[1] * r[2] - q[2] * r[1]) - p[1] * (q[0] * r[2] - q[2] * r[0])
                + p[2] * (q[0] * r[1] - q[1] * r[0]))

    def lift(p):
        return p[0] * p[0] + p[1] * p[1] + p[2] * p[2]

    return lift(D) * det3(A, B, C) - lift(C) * det3(D, A, B) + lift(B) * det3(C, D, A) - lift(A) * det3(B, C, D)


def _insphere_permanent(a, b, c, d, e):
    """Stage A's permanent, in the same floating-point operations."""
    (aex, aey, aez), (bex, bey, bez), (cex, cey, cez), (dex, dey, dez) = (
        tuple(float(p[i]) - float(e[i]) for i in range(3)) for p in (a, b, c, d))
    p_ab = abs(aex * bey) + abs(bex * aey)
    p_bc = abs(bex * cey) + abs(cex * bey)
    p_cd = abs(cex * dey) + abs(dex * cey)
    p_da = abs(dex * aey) + abs(aex * dey)
    p_ac = abs(aex * cey) + abs(cex * aey)
    p_bd = abs(bex * dey) + abs(dex * bey)
    alift, blift = aex * aex + aey * aey + aez * aez, bex * bex + bey * bey + bez * bez
    clift, dlift = cex * cex + cey * cey + cez * cez, dex * dex + dey * dey + dez * dez
    az_, bz_, cz_, dz_ = abs(aez), abs(bez), abs(cez), abs(dez)
    return ((p_cd * bz_ + p_bd * cz_ + p_bc * dz_) * alift + (p_da * cz_ + p_ac * dz_ + p_cd * az_) * blift
            + (p_ab * dz_ + p_bd * az_ + p_da * bz_) * clift + (p_bc * az_ + p_ac * bz_ + p_ab * cz_) * dlift)


def _check_insphere_second_order(a, b, c, d, e):
    """insphere's second-order stage against the exact determinant: within the error its docstring derives
    (202 u^2 of the permanent, plus the last rounding), of the exact sign whenever it says it is certain, and
    the determinant itself when it says it is exact.  Returns whether it decided."""
    from meshcore import predicates as P

    perm = _insphere_permanent(a, b, c, d, e)
    value, certain, exact = P._insphere_second_order(*a, *b, *c, *d, *e, perm)
    truth = _insphere_value(a, b, c, d, e)
    u = Fraction(1, 2 ** 53)
    assert abs(Fraction(value) - truth) <= 203 * u * u * Fraction(perm) + 2 * u * abs(Fraction(value))
    if exact:
        assert Fraction(value) == truth
    if certain and not exact:
        assert _sign(value) == _sign(truth)
        assert abs(value) > P.ISPERRBOUND_S * perm
    assert s_insphere(a, b, c, d, e) == _sign(truth)
    return certain or exact


@settings(max_examples=400, deadline=None)
@given(near_cospherical())
def test_insphere_second_order_stage_on_near_cospherical_points(pts):
    _check_insphere_second_order(*pts)


@st.composite
def lattice_quintuples(draw):
    """Five points of a small dyadic lattice, often on one sphere (a cube's grid points, a refinement's
    midpoints), moved by a dyadic offset or far out, where the differences still are exact or no longer."""
    base = draw(st.sampled_from([0.0, 0.5, -3.0, 1e3, 2.0 ** 40 + 0.25]))
    step = draw(st.sampled_from([1.0, 0.25, 0.1, 2.0 ** -20]))
    pts = [tuple(base + step * draw(st.integers(-3, 3)) for _ in range(3)) for _ in range(5)]
    return tuple(pts)


@settings(max_examples=400, deadline=None)
@given(lattice_quintuples())
def test_insphere_second_order_stage_on_lattice_points(pts):
    _check_insphere_second_order(*pts)


def test_insphere_second_order_stage_decides_sphere_and_torus_vertices():
    """The vertices of an icosphere (all on one sphere up to rounding) and of a torus (on common circles), five
    at a time: the second-order stage decides nearly all (stage B and the exact stage took several us each),
    with the exact sign; the integer points of a sphere (exactly cospherical) it decides as exact zeros."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_stuffing import icosphere, torus

    rng = np.random.default_rng(3)
    for surface in (icosphere(), torus(nu=16, nv=8)):
        P = np.asarray(surface.points, dtype=np.float64)
        decided = 0
        for _ in range(300):
            a, b, c, d, e = (tuple(P[k]) for k in rng.choice(len(P), 5, replace=False))
            decided += _check_insphere_second_order(a, b, c, d, e)
        assert decided >= 0.95 * 300
    sph = [tuple(float(v) for v in p) for p in sorted(
        {(x, y, z) for x in range(-3, 4) for y in range(-3, 4) for z in range(-3, 4) if x * x + y * y + z * z == 9})]
    for _ in range(100):
        pts = [sph[k] for k in rng.choice(len(sph), 5, replace=False)]
        assert _check_insphere_second_order(*pts)
        assert insphere(*pts[0], *pts[1], *pts[2], *pts[3], *pts[4]) == 0.0
