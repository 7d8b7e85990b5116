"""Exact geometric predicates: orient2d, incircle, orient3d, insphere.

Every topological decision in meshcore goes through these four functions;
nothing else compares floats to decide how a mesh is connected.

Guarantee: for any float64 input whose intermediate products neither overflow
nor underflow, the sign of the returned value is the sign of the exact real
determinant (positive, negative or exactly zero).  The magnitude is an
approximation of the determinant, good to about machine precision once the
adaptive stages have run.

Method (J. R. Shewchuk, "Adaptive Precision Floating-Point Arithmetic and Fast
Robust Geometric Predicates", 1997):

- stage A: the determinant in plain floating point, accepted when it exceeds
  Shewchuk's a-priori error bound (a constant times the permanent, the same
  expression with absolute values).  This decides almost every call.
- stage B: the determinant of the rounded coordinate differences, computed
  exactly as a floating-point expansion.  It is the true determinant whenever
  the differences were exact (integer grids, nearby coordinates), and it is
  accepted outright when it clears a tighter bound.
- stage C (orient2d, incircle): a first-order correction with the difference
  tails, accepted when it clears a bound relative to the result.
- stage D: the exact determinant as an expansion (Shewchuk's error-free
  ``two_sum`` / ``two_product`` with Dekker's splitting, and the zero-eliminating
  ``grow`` / ``scale`` / ``fast_expansion_sum``); its largest component carries
  the exact sign.

orient2d runs A-B-C-D as Shewchuk's; incircle runs A-B-C-D with two additions
before B.  First a second-order stage: the determinant to second order in the
rounding unit u (the leading products exact, their rounding errors and the
differences' tails to first order, in floating point), whose error is at most
111 u^2 times stage A's permanent, so a value beyond 128 u^2 of it has the
exact sign.  That decides near-cocircular points that are not exactly
cocircular (a hole's or a gear's points, as cos and sin round them) in about
50 ns, where stage B took 2 us.  Then, when the differences are exact and no
operation of stage A rounded (checked with the same error-free transforms;
integer grids, where every square is cocircular), stage A's value is exact
and returned.  orient3d runs A-B-D.  insphere runs A-D with the same two
additions before B, in one function: its second-order stage is within 202 u^2
of stage A's permanent (``_insphere_second_order``), so a value beyond 256 u^2
of it has the exact sign, and when no difference and no operation rounded its
value is the determinant itself.  That decides a sphere's or a torus's
vertices (near-cospherical as floating point rounds them: every test of an
icosphere's Delaunay tetrahedralisation) in about 0.5 us on average, where
stages B-D took 7 us, and a lattice's exactly cospherical points without
expansions.

The kernels are numba functions over float64 scalars, compiled without fastmath
(reassociation or fused multiply-add would break the error-free transforms)
and cached on disk.  Sign conventions follow Shewchuk:

- ``orient2d(a, b, c) > 0``  when a, b, c turn counter-clockwise;
- ``incircle(a, b, c, d) > 0`` when d lies inside the circle through a, b, c
  (given in counter-clockwise order);
- ``orient3d(a, b, c, d) > 0`` when d lies below the plane of a, b, c, "below"
  meaning a, b, c appear counter-clockwise seen from above;
- ``insphere(a, b, c, d, e) > 0`` when e lies inside the sphere through a, b,
  c, d (with ``orient3d(a, b, c, d) > 0``).
"""

import numpy as np
from numba import njit

# Shewchuk's epsilon: the largest power of two with 1 + eps == 1 under
# round-to-nearest, i.e. half an ulp of 1.  The splitter cuts a double into two
# halves of 26 significant bits each (Dekker).
EPSILON = 2.0 ** -53
SPLITTER = 2.0 ** 27 + 1.0

RESULTERRBOUND = (3.0 + 8.0 * EPSILON) * EPSILON
CCWERRBOUND_A = (3.0 + 16.0 * EPSILON) * EPSILON
CCWERRBOUND_B = (2.0 + 12.0 * EPSILON) * EPSILON
CCWERRBOUND_C = (9.0 + 64.0 * EPSILON) * EPSILON * EPSILON
O3DERRBOUND_A = (7.0 + 56.0 * EPSILON) * EPSILON
O3DERRBOUND_B = (3.0 + 28.0 * EPSILON) * EPSILON
ICCERRBOUND_A = (10.0 + 96.0 * EPSILON) * EPSILON
ICCERRBOUND_B = (4.0 + 48.0 * EPSILON) * EPSILON
ICCERRBOUND_C = (44.0 + 576.0 * EPSILON) * EPSILON * EPSILON
# incircle's second-order stage (``_incircle_second_order``): its error is at most 111 eps^2 times the
# permanent (plus terms of order eps^3), derived in that function's docstring; 128 leaves the margin
ICCERRBOUND_S = 128.0 * EPSILON * EPSILON
O3DERRBOUND_C = (26.0 + 288.0 * EPSILON) * EPSILON * EPSILON
ISPERRBOUND_A = (16.0 + 224.0 * EPSILON) * EPSILON
ISPERRBOUND_B = (5.0 + 72.0 * EPSILON) * EPSILON
# Shewchuk's stage-C bound for insphere is (71 + 1408 eps) eps^2 for his grouping of the first-order
# correction; the correction here is the same first-order term grouped by cofactors, so the bound is taken
# twice as large (a larger bound is always safe: it only sends more cases to the exact stage)
ISPERRBOUND_C = 2.0 * (71.0 + 1408.0 * EPSILON) * EPSILON * EPSILON
# insphere's second-order stage (``_insphere_second_order``): its error is at most 202 eps^2 times the
# permanent (plus terms of order eps^3), derived in that function's docstring; 256 leaves the margin
ISPERRBOUND_S = 256.0 * EPSILON * EPSILON
ORIENT3D_WS = 152  # the workspace ``_orient3d_exact_into`` cuts its expansions from

_JIT = dict(cache=True, nogil=True, error_model="numpy")


# -- error-free transformations ---------------------------------------------------
# Each returns (x, y) with x the rounded result and y the exact rounding error,
# so that x + y is the exact value and |y| <= ulp(x) / 2.

@njit(**_JIT)
def fast_two_sum(a, b):
    """a + b exactly, given |a| >= |b|."""
    x = a + b
    bvirt = x - a
    return x, b - bvirt


@njit(**_JIT)
def two_sum(a, b):
    """a + b exactly (Knuth), for any a, b."""
    x = a + b
    bvirt = x - a
    avirt = x - bvirt
    bround = b - bvirt
    around = a - avirt
    return x, around + bround


@njit(**_JIT)
def two_diff_tail(a, b, x):
    """The rounding error of x = fl(a - b)."""
    bvirt = a - x
    avirt = x + bvirt
    bround = bvirt - b
    around = a - avirt
    return around + bround


@njit(**_JIT)
def split(a):
    """a = hi + lo with hi and lo of at most 26 significant bits (Dekker)."""
    c = SPLITTER * a
    abig = c - a
    hi = c - abig
    return hi, a - hi


@njit(**_JIT)
def two_product_presplit(a, b, bhi, blo):
    """a * b exactly, with b already split."""
    x = a * b
    ahi, alo = split(a)
    err1 = x - ahi * bhi
    err2 = err1 - alo * bhi
    err3 = err2 - ahi * blo
    return x, alo * blo - err3


@njit(**_JIT)
def two_product(a, b):
    """a * b exactly (Dekker / Veltkamp)."""
    bhi, blo = split(b)
    return two_product_presplit(a, b, bhi, blo)


@njit(**_JIT)
def _two_two_diff_scalars(a1, a0, b1, b0):
    """(a1 + a0) - (b1 + b0) exactly, as four components (x0, x1, x2, x3) of increasing magnitude.

    Two grow-expansion steps; components may be zero, which the
    zero-eliminating sums below accept.
    """
    # (a1 + a0) - b0
    i, x0 = two_sum(a0, -b0)
    j, c0 = two_sum(a1, i)
    # (j + c0) - b1
    i, x1 = two_sum(c0, -b1)
    x3, x2 = two_sum(j, i)
    return x0, x1, x2, x3


@njit(**_JIT)
def two_two_diff(a1, a0, b1, b0, h):
    """(a1 + a0) - (b1 + b0) as a 4-component expansion written to h[0:4]."""
    x0, x1, x2, x3 = _two_two_diff_scalars(a1, a0, b1, b0)
    h[0] = x0
    h[1] = x1
    h[2] = x2
    h[3] = x3


@njit(**_JIT)
def cross_exact(ax, ay, bx, by, h):
    """ax * by - bx * ay exactly, as a 4-component expansion in h[0:4]."""
    p1, p0 = two_product(ax, by)
    q1, q0 = two_product(bx, ay)
    two_two_diff(p1, p0, q1, q0, h)


# -- expansion arithmetic -----------------------------------------------------------
# An expansion is a sum of doubles e[0] + ... + e[n-1], nonoverlapping and in
# increasing order of magnitude (zeros allowed on input, eliminated on output).

@njit(**_JIT)
def fast_expansion_sum_zeroelim(elen, e, flen, f, h):
    """h = e + f (Shewchuk's Theorem 13); returns the length of h.  h must not alias e or f."""
    enow = e[0]
    fnow = f[0]
    eindex = 0
    findex = 0
    if (fnow > enow) == (fnow > -enow):
        q = enow
        eindex += 1
    else:
        q = fnow
        findex += 1
    hindex = 0
    if eindex < elen and findex < flen:
        enow = e[eindex]
        fnow = f[findex]
        if (fnow > enow) == (fnow > -enow):
            q, hh = fast_two_sum(enow, q)
            eindex += 1
        else:
            q, hh = fast_two_sum(fnow, q)
            findex += 1
        if hh != 0.0:
            h[hindex] = hh
            hindex += 1
        while eindex < elen and findex < flen:
            enow = e[eindex]
            fnow = f[findex]
            if (fnow > enow) == (fnow > -enow):
                q, hh = two_sum(q, enow)
                eindex += 1
            else:
                q, hh = two_sum(q, fnow)
                findex += 1
            if hh != 0.0:
                h[hindex] = hh
                hindex += 1
    while eindex < elen:
        q, hh = two_sum(q, e[eindex])
        eindex += 1
        if hh != 0.0:
            h[hindex] = hh
            hindex += 1
    while findex < flen:
        q, hh = two_sum(q, f[findex])
        findex += 1
        if hh != 0.0:
            h[hindex] = hh
            hindex += 1
    if q != 0.0 or hindex == 0:
        h[hindex] = q
        hindex += 1
    return hindex


@njit(**_JIT)
def scale_expansion_zeroelim(elen, e, b, h):
    """h = b * e (Shewchuk's Theorem 19); returns the length of h (at most 2 elen)."""
    bhi, blo = split(b)
    q, hh = two_product_presplit(e[0], b, bhi, blo)
    hindex = 0
    if hh != 0.0:
        h[hindex] = hh
        hindex += 1
    for i in range(1, elen):
        p1, p0 = two_product_presplit(e[i], b, bhi, blo)
        s, hh = two_sum(q, p0)
        if hh != 0.0:
            h[hindex] = hh
            hindex += 1
        q, hh = fast_two_sum(p1, s)
        if hh != 0.0:
            h[hindex] = hh
            hindex += 1
    if q != 0.0 or hindex == 0:
        h[hindex] = q
        hindex += 1
    return hindex


@njit(**_JIT)
def estimate(elen, e):
    """A one-double approximation of an expansion."""
    q = e[0]
    for i in range(1, elen):
        q += e[i]
    return q


@njit(**_JIT)
def _negate(elen, e):
    for i in range(elen):
        e[i] = -e[i]


@njit(**_JIT)
def _orient_xy_exact(px, py, qx, qy, rx, ry, out, ws):
    """|px py 1; qx qy 1; rx ry 1| exactly (up to 12 components in out); returns the length.

    The sum of the three edge cross products p x q + q x r + r x p.  ``ws``: workspace of 20 (the exact stages
    cut theirs from one allocation: one per call, not one per expansion, was a third of their time).
    """
    t1 = ws[0:4]
    t2 = ws[4:8]
    t3 = ws[8:12]
    w = ws[12:20]
    cross_exact(px, py, qx, qy, t1)
    cross_exact(qx, qy, rx, ry, t2)
    cross_exact(rx, ry, px, py, t3)
    n = fast_expansion_sum_zeroelim(t1.shape[0], t1, t2.shape[0], t2, w)
    return fast_expansion_sum_zeroelim(n, w, t3.shape[0], t3, out)


@njit(**_JIT)
def _add_into(acc, acclen, e, elen, work):
    """acc += e (through work); returns the new length of acc."""
    n = fast_expansion_sum_zeroelim(acclen, acc, elen, e, work)
    for i in range(n):  # an explicit loop: slice assignment is slow to compile
        acc[i] = work[i]
    return n


@njit(**_JIT)
def _sub_into(acc, acclen, e, elen, work):
    """acc -= e (through work; e is negated in place); returns the new length of acc."""
    _negate(elen, e)
    return _add_into(acc, acclen, e, elen, work)


# -- orient2d -------------------------------------------------------------------------

@njit(**_JIT)
def _orient2d_adapt(ax, ay, bx, by, cx, cy, detsum):
    acx = ax - cx
    bcx = bx - cx
    acy = ay - cy
    bcy = by - cy

    # stage B: the exact determinant of the rounded differences, a 4-component
    # expansion kept in scalars (no allocation unless stage D runs)
    detleft, detlefttail = two_product(acx, bcy)
    detright, detrighttail = two_product(acy, bcx)
    b0, b1, b2, b3 = _two_two_diff_scalars(detleft, detlefttail, detright, detrighttail)
    det = ((b0 + b1) + b2) + b3
    errbound = CCWERRBOUND_B * detsum
    if det >= errbound or -det >= errbound:
        return det

    acxtail = two_diff_tail(ax, cx, acx)
    bcxtail = two_diff_tail(bx, cx, bcx)
    acytail = two_diff_tail(ay, cy, acy)
    bcytail = two_diff_tail(by, cy, bcy)
    if acxtail == 0.0 and acytail == 0.0 and bcxtail == 0.0 and bcytail == 0.0:
        return det

    # stage C: first-order correction by the tails
    errbound = CCWERRBOUND_C * detsum + RESULTERRBOUND * abs(det)
    det += (acx * bcytail + bcy * acxtail) - (acy * bcxtail + bcx * acytail)
    if det >= errbound or -det >= errbound:
        return det

    # stage D: exact, adding the three remaining product pairs of the tails
    buf = np.empty(4 + 4 + 8 + 12 + 16)
    b = buf[0:4]
    u = buf[4:8]
    c1 = buf[8:16]
    c2 = buf[16:28]
    d = buf[28:44]
    b[0] = b0
    b[1] = b1
    b[2] = b2
    b[3] = b3
    s1, s0 = two_product(acxtail, bcy)
    t1, t0 = two_product(acytail, bcx)
    two_two_diff(s1, s0, t1, t0, u)
    c1len = fast_expansion_sum_zeroelim(b.shape[0], b, u.shape[0], u, c1)
    s1, s0 = two_product(acx, bcytail)
    t1, t0 = two_product(acy, bcxtail)
    two_two_diff(s1, s0, t1, t0, u)
    c2len = fast_expansion_sum_zeroelim(c1len, c1, u.shape[0], u, c2)
    s1, s0 = two_product(acxtail, bcytail)
    t1, t0 = two_product(acytail, bcxtail)
    two_two_diff(s1, s0, t1, t0, u)
    dlen = fast_expansion_sum_zeroelim(c2len, c2, u.shape[0], u, d)
    return d[dlen - 1]


@njit(**_JIT)
def orient2d(ax, ay, bx, by, cx, cy):
    """Twice the signed area of triangle abc: > 0 counter-clockwise, < 0 clockwise, 0 collinear.

    The sign is exact for any float64 input (no overflow/underflow).
    """
    detleft = (ax - cx) * (by - cy)
    detright = (ay - cy) * (bx - cx)
    det = detleft - detright
    if detleft > 0.0:
        if detright <= 0.0:
            return det
        detsum = detleft + detright
    elif detleft < 0.0:
        if detright >= 0.0:
            return det
        detsum = -detleft - detright
    else:
        return det
    if abs(det) >= CCWERRBOUND_A * detsum:
        return det
    return _orient2d_adapt(ax, ay, bx, by, cx, cy, detsum)


# -- incircle -------------------------------------------------------------------------

@njit(**_JIT)
def _lift_times(e, elen, x, y, out, scratch):
    """(x^2 + y^2) * e exactly; returns the length (at most 8 elen) written to out.

    scratch: at least 10 elen doubles of workspace.
    """
    t1 = scratch[0:2 * elen]
    t2 = scratch[2 * elen:6 * elen]
    t3 = scratch[6 * elen:10 * elen]
    n1 = scale_expansion_zeroelim(elen, e, x, t1)
    n2 = scale_expansion_zeroelim(n1, t1, x, t2)
    n1 = scale_expansion_zeroelim(elen, e, y, t1)
    n3 = scale_expansion_zeroelim(n1, t1, y, t3)
    return fast_expansion_sum_zeroelim(n2, t2, n3, t3, out)


@njit(**_JIT)
def _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy):
    """The 4x4 lifted determinant from the raw coordinates, exactly.

    incircle = la O(b,c,d) - lb O(a,c,d) + lc O(a,b,d) - ld O(a,b,c), with
    l the lift x^2 + y^2 and O the 3x3 orientation determinant.
    """
    buf = np.empty(12 + 96 + 384 + 384 + 120 + 20)
    o = buf[0:12]
    term = buf[12:108]
    acc = buf[108:492]
    work = buf[492:876]
    scratch = buf[876:996]
    xy = buf[996:1016]
    n = _orient_xy_exact(bx, by, cx, cy, dx, dy, o, xy)
    acclen = _lift_times(o, n, ax, ay, acc, scratch)
    n = _orient_xy_exact(ax, ay, cx, cy, dx, dy, o, xy)
    m = _lift_times(o, n, bx, by, term, scratch)
    acclen = _sub_into(acc, acclen, term, m, work)
    n = _orient_xy_exact(ax, ay, bx, by, dx, dy, o, xy)
    m = _lift_times(o, n, cx, cy, term, scratch)
    acclen = _add_into(acc, acclen, term, m, work)
    n = _orient_xy_exact(ax, ay, bx, by, cx, cy, o, xy)
    m = _lift_times(o, n, dx, dy, term, scratch)
    acclen = _sub_into(acc, acclen, term, m, work)
    return acc[acclen - 1]


@njit(**_JIT)
def _lift_cross_exactly(ax, ay, bx, by, cx, cy):
    """(ax^2 + ay^2) (bx cy - cx by) in floating point, and whether no operation rounded."""
    p1, e1 = two_product(ax, ax)
    p2, e2 = two_product(ay, ay)
    lift, e3 = two_sum(p1, p2)
    q1, e4 = two_product(bx, cy)
    q2, e5 = two_product(cx, by)
    cross, e6 = two_sum(q1, -q2)
    t, e7 = two_product(lift, cross)
    exact = (e1 == 0.0 and e2 == 0.0 and e3 == 0.0 and e4 == 0.0 and e5 == 0.0
             and e6 == 0.0 and e7 == 0.0)
    return t, exact


@njit(**_JIT)
def _lift_cross_second_order(x, y, tx, ty, xj, yj, txj, tyj, xk, yk, txk, tyk):
    """One cofactor (x*^2 + y*^2)(xj* yk* - xk* yj*) of incircle, x* = x + tx the exact differences.

    Returns (h, v): h + v is the cofactor to second order (see ``_incircle_second_order``), with h the
    leading product of the rounded lift and cross (their rounding errors in v).
    """
    p1, e1 = two_product(x, x)
    p2, e2 = two_product(y, y)
    ls, lse = two_sum(p1, p2)  # ls is stage A's lift
    q1, f1 = two_product(xj, yk)
    q2, f2 = two_product(xk, yj)
    xs, xse = two_sum(q1, -q2)
    h, he = two_product(ls, xs)
    # first-order terms: the lift's and the cross's rounding errors (lam, xi) and the tails' (dl, dx)
    lam = lse + (e1 + e2)
    xi = xse + (f1 - f2)
    dl = 2.0 * (x * tx + y * ty)
    dx = (xj * tyk + txj * yk) - (xk * tyj + txk * yj)
    w = ls * (xi + dx) + xs * (lam + dl)
    return h, he + w


@njit(**_JIT)
def _incircle_second_order(ax, ay, bx, by, cx, cy, dx, dy, permanent):
    """incircle to second order in the rounding unit u = 2^-53, and whether its sign is certain.

    With the exact differences adx* = adx + adxtail (etc.), the determinant is the sum over the three
    cofactors L* X* (lift times cross).  Each is written as h + he + w + R: h + he = ls xs exactly
    (the rounded lift and cross, ``two_product``), w the first-order terms (the lift's and cross's
    rounding errors and the tails, evaluated in floating point) and R the neglected second-order rest.
    With M = sum ls (|q1| + |q2|), which is stage A's ``permanent`` to within 5 u: |R| <= 18 u^2 M per
    cofactor, w is evaluated within 40 u^2 M and he + w rounded within 9 u^2 M; the three h are added
    exactly (``two_sum``) and the 5 small terms within 44 u^2 M.  So the value z before the last rounding
    is within 111 u^2 M (1 + O(u)) of the determinant, and |fl(z)| > 128 u^2 ``permanent`` (the bound
    ICCERRBOUND_S) makes its sign the exact one.  Exactly cocircular points (a zero determinant) never
    clear it; they go on to the exact stages.
    """
    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy
    adxt = two_diff_tail(ax, dx, adx)
    adyt = two_diff_tail(ay, dy, ady)
    bdxt = two_diff_tail(bx, dx, bdx)
    bdyt = two_diff_tail(by, dy, bdy)
    cdxt = two_diff_tail(cx, dx, cdx)
    cdyt = two_diff_tail(cy, dy, cdy)
    ha, va = _lift_cross_second_order(adx, ady, adxt, adyt, bdx, bdy, bdxt, bdyt, cdx, cdy, cdxt, cdyt)
    hb, vb = _lift_cross_second_order(bdx, bdy, bdxt, bdyt, cdx, cdy, cdxt, cdyt, adx, ady, adxt, adyt)
    hc, vc = _lift_cross_second_order(cdx, cdy, cdxt, cdyt, adx, ady, adxt, adyt, bdx, bdy, bdxt, bdyt)
    s1, g1 = two_sum(ha, hb)
    s2, g2 = two_sum(s1, hc)
    det = s2 + ((((g1 + g2) + va) + vb) + vc)
    errbound = ICCERRBOUND_S * permanent
    return det, det > errbound or -det > errbound


@njit(**_JIT)
def _incircle_adapt(ax, ay, bx, by, cx, cy, dx, dy, permanent):
    # the second-order stage decides every near-cocircular case that is not exactly cocircular, at
    # a tenth of stage B's cost (points on a circle as cos / sin round them: holes, gears)
    det, certain = _incircle_second_order(ax, ay, bx, by, cx, cy, dx, dy, permanent)
    if certain:
        return det

    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy

    # the differences' rounding errors (zero for nearby or integral inputs)
    adxtail = two_diff_tail(ax, dx, adx)
    adytail = two_diff_tail(ay, dy, ady)
    bdxtail = two_diff_tail(bx, dx, bdx)
    bdytail = two_diff_tail(by, dy, bdy)
    cdxtail = two_diff_tail(cx, dx, cdx)
    cdytail = two_diff_tail(cy, dy, cdy)
    exact_differences = (adxtail == 0.0 and bdxtail == 0.0 and cdxtail == 0.0
                         and adytail == 0.0 and bdytail == 0.0 and cdytail == 0.0)
    if exact_differences:
        # a certificate before stage B: if no operation of stage A rounded
        # (small integer grids, where every square is cocircular), its value is exact
        ta, ea = _lift_cross_exactly(adx, ady, bdx, bdy, cdx, cdy)
        tb, eb = _lift_cross_exactly(bdx, bdy, cdx, cdy, adx, ady)
        tc, ec = _lift_cross_exactly(cdx, cdy, adx, ady, bdx, bdy)
        if ea and eb and ec:
            s1, r1 = two_sum(ta, tb)
            s2, r2 = two_sum(s1, tc)
            if r1 == 0.0 and r2 == 0.0:
                return s2

    # stage B: the exact determinant of the rounded differences (one
    # allocation, cut into the stage's expansions)
    buf = np.empty(4 + 3 * 32 + 64 + 96 + 40)
    cr = buf[0:4]
    adet = buf[4:36]
    bdet = buf[36:68]
    cdet = buf[68:100]
    ab = buf[100:164]
    fin = buf[164:260]
    scratch = buf[260:300]
    cross_exact(bdx, bdy, cdx, cdy, cr)
    alen = _lift_times(cr, cr.shape[0], adx, ady, adet, scratch)
    cross_exact(cdx, cdy, adx, ady, cr)
    blen = _lift_times(cr, cr.shape[0], bdx, bdy, bdet, scratch)
    cross_exact(adx, ady, bdx, bdy, cr)
    clen = _lift_times(cr, cr.shape[0], cdx, cdy, cdet, scratch)
    ablen = fast_expansion_sum_zeroelim(alen, adet, blen, bdet, ab)
    finlen = fast_expansion_sum_zeroelim(ablen, ab, clen, cdet, fin)
    det = estimate(finlen, fin)
    errbound = ICCERRBOUND_B * permanent
    if det >= errbound or -det >= errbound:
        return det

    if exact_differences:
        return det

    # stage C: first-order correction by the tails (derivative of lift * cross)
    errbound = ICCERRBOUND_C * permanent + RESULTERRBOUND * abs(det)
    det += (((adx * adx + ady * ady) * ((bdx * cdytail + cdy * bdxtail) - (bdy * cdxtail + cdx * bdytail))
             + 2.0 * (adx * adxtail + ady * adytail) * (bdx * cdy - bdy * cdx))
            + ((bdx * bdx + bdy * bdy) * ((cdx * adytail + ady * cdxtail) - (cdy * adxtail + adx * cdytail))
               + 2.0 * (bdx * bdxtail + bdy * bdytail) * (cdx * ady - cdy * adx))
            + ((cdx * cdx + cdy * cdy) * ((adx * bdytail + bdy * adxtail) - (ady * bdxtail + bdx * adytail))
               + 2.0 * (cdx * cdxtail + cdy * cdytail) * (adx * bdy - ady * bdx)))
    if det >= errbound or -det >= errbound:
        return det

    # stage D
    return _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy)


@njit(**_JIT)
def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """> 0 if d is inside the circle through a, b, c (counter-clockwise), < 0 outside, 0 on it.

    The sign is exact for any float64 input (no overflow/underflow).  For
    clockwise a, b, c the sign is reversed.
    """
    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy

    bdxcdy = bdx * cdy
    cdxbdy = cdx * bdy
    alift = adx * adx + ady * ady

    cdxady = cdx * ady
    adxcdy = adx * cdy
    blift = bdx * bdx + bdy * bdy

    adxbdy = adx * bdy
    bdxady = bdx * ady
    clift = cdx * cdx + cdy * cdy

    det = alift * (bdxcdy - cdxbdy) + blift * (cdxady - adxcdy) + clift * (adxbdy - bdxady)
    permanent = ((abs(bdxcdy) + abs(cdxbdy)) * alift
                 + (abs(cdxady) + abs(adxcdy)) * blift
                 + (abs(adxbdy) + abs(bdxady)) * clift)
    errbound = ICCERRBOUND_A * permanent
    if det > errbound or -det > errbound:
        return det
    return _incircle_adapt(ax, ay, bx, by, cx, cy, dx, dy, permanent)


# -- orient3d -------------------------------------------------------------------------

@njit(**_JIT)
def _orient3d_exact_into(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, acc, ws):
    """The 4x4 determinant |x y z 1| of a, b, c, d exactly into acc (>= 96); returns its length.

    orient3d = az O(b,c,d) - bz O(a,c,d) + cz O(a,b,d) - dz O(a,b,c).  ``ws``: workspace of ORIENT3D_WS.
    """
    o = ws[0:12]
    term = ws[12:36]
    work = ws[36:132]
    xy = ws[132:152]
    n = _orient_xy_exact(bx, by, cx, cy, dx, dy, o, xy)
    acclen = scale_expansion_zeroelim(n, o, az, acc)
    n = _orient_xy_exact(ax, ay, cx, cy, dx, dy, o, xy)
    m = scale_expansion_zeroelim(n, o, bz, term)
    acclen = _sub_into(acc, acclen, term, m, work)
    n = _orient_xy_exact(ax, ay, bx, by, dx, dy, o, xy)
    m = scale_expansion_zeroelim(n, o, cz, term)
    acclen = _add_into(acc, acclen, term, m, work)
    n = _orient_xy_exact(ax, ay, bx, by, cx, cy, o, xy)
    m = scale_expansion_zeroelim(n, o, dz, term)
    acclen = _sub_into(acc, acclen, term, m, work)
    return acclen


@njit(**_JIT)
def _orient3d_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, permanent):
    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy
    adz = az - dz
    bdz = bz - dz
    cdz = cz - dz

    # stage B: the exact determinant of the rounded differences (one allocation, cut into the expansions)
    buf = np.empty(4 + 3 * 8 + 16 + 24)
    cr = buf[0:4]
    adet = buf[4:12]
    bdet = buf[12:20]
    cdet = buf[20:28]
    ab = buf[28:44]
    fin = buf[44:68]
    cross_exact(bdx, bdy, cdx, cdy, cr)
    alen = scale_expansion_zeroelim(cr.shape[0], cr, adz, adet)
    cross_exact(cdx, cdy, adx, ady, cr)
    blen = scale_expansion_zeroelim(cr.shape[0], cr, bdz, bdet)
    cross_exact(adx, ady, bdx, bdy, cr)
    clen = scale_expansion_zeroelim(cr.shape[0], cr, cdz, cdet)
    ablen = fast_expansion_sum_zeroelim(alen, adet, blen, bdet, ab)
    finlen = fast_expansion_sum_zeroelim(ablen, ab, clen, cdet, fin)
    det = estimate(finlen, fin)
    errbound = O3DERRBOUND_B * permanent
    if det >= errbound or -det >= errbound:
        return det
    adxtail = two_diff_tail(ax, dx, adx)
    bdxtail = two_diff_tail(bx, dx, bdx)
    cdxtail = two_diff_tail(cx, dx, cdx)
    adytail = two_diff_tail(ay, dy, ady)
    bdytail = two_diff_tail(by, dy, bdy)
    cdytail = two_diff_tail(cy, dy, cdy)
    adztail = two_diff_tail(az, dz, adz)
    bdztail = two_diff_tail(bz, dz, bdz)
    cdztail = two_diff_tail(cz, dz, cdz)
    if (adxtail == 0.0 and bdxtail == 0.0 and cdxtail == 0.0 and adytail == 0.0 and bdytail == 0.0
            and cdytail == 0.0 and adztail == 0.0 and bdztail == 0.0 and cdztail == 0.0):
        return det

    # stage C: first-order correction by the differences' tails (Shewchuk's)
    errbound = O3DERRBOUND_C * permanent + RESULTERRBOUND * abs(det)
    det += ((adz * ((bdx * cdytail + cdy * bdxtail) - (bdy * cdxtail + cdx * bdytail))
             + adztail * (bdx * cdy - bdy * cdx))
            + (bdz * ((cdx * adytail + ady * cdxtail) - (cdy * adxtail + adx * cdytail))
               + bdztail * (cdx * ady - cdy * adx))
            + (cdz * ((adx * bdytail + bdy * adxtail) - (ady * bdxtail + bdx * adytail))
               + cdztail * (adx * bdy - ady * bdx)))
    if det >= errbound or -det >= errbound:
        return det

    # stage D: exact from the raw coordinates
    buf = np.empty(96 + ORIENT3D_WS)
    n = _orient3d_exact_into(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, buf[:96], buf[96:])
    return buf[n - 1]


@njit(**_JIT)
def orient3d(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """Six times the signed volume of abcd, sign-exact: > 0 when d is below plane abc.

    "Below": a, b, c appear counter-clockwise seen from above (Shewchuk's
    convention, det |a-d; b-d; c-d|).  Exact sign for any float64 input (no
    overflow/underflow).
    """
    adx = ax - dx
    bdx = bx - dx
    cdx = cx - dx
    ady = ay - dy
    bdy = by - dy
    cdy = cy - dy
    adz = az - dz
    bdz = bz - dz
    cdz = cz - dz

    bdxcdy = bdx * cdy
    cdxbdy = cdx * bdy
    cdxady = cdx * ady
    adxcdy = adx * cdy
    adxbdy = adx * bdy
    bdxady = bdx * ady

    det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady)
    permanent = ((abs(bdxcdy) + abs(cdxbdy)) * abs(adz)
                 + (abs(cdxady) + abs(adxcdy)) * abs(bdz)
                 + (abs(adxbdy) + abs(bdxady)) * abs(cdz))
    errbound = O3DERRBOUND_A * permanent
    if det > errbound or -det > errbound:
        return det
    return _orient3d_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, permanent)


# -- insphere -------------------------------------------------------------------------

@njit(**_JIT)
def _lift3_times_ws(e, elen, x, y, z, out, t1, t2, t3, s):
    """(x^2 + y^2 + z^2) * e exactly into out (>= 12 elen); returns the length.  Workspace: t1 (2 elen), t2 and t3
    (4 elen), s (8 elen)."""
    n1 = scale_expansion_zeroelim(elen, e, x, t1)
    n2 = scale_expansion_zeroelim(n1, t1, x, t2)
    n1 = scale_expansion_zeroelim(elen, e, y, t1)
    n3 = scale_expansion_zeroelim(n1, t1, y, t3)
    ns = fast_expansion_sum_zeroelim(n2, t2, n3, t3, s)
    n1 = scale_expansion_zeroelim(elen, e, z, t1)
    n2 = scale_expansion_zeroelim(n1, t1, z, t2)
    return fast_expansion_sum_zeroelim(ns, s, n2, t2, out)


@njit(**_JIT)
def _insphere_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez):
    """The 5x5 lifted determinant from the raw coordinates, exactly.

    insphere = -la O(b,c,d,e) + lb O(a,c,d,e) - lc O(a,b,d,e) + ld O(a,b,c,e) - le O(a,b,c,d)
    with l = x^2 + y^2 + z^2 and O the exact orient3d determinant.
    """
    # one allocation, cut into the expansions and the workspaces of orient3d's and the lift's
    buf = np.empty(96 + 1152 + 5760 + 5760 + 12 + ORIENT3D_WS + 18 * 96)
    o = buf[0:96]
    term = buf[96:1248]
    acc = buf[1248:7008]
    work = buf[7008:12768]
    qx = buf[12768:12772]
    qy = buf[12772:12776]
    qz = buf[12776:12780]
    ows = buf[12780:12780 + ORIENT3D_WS]
    k = 12780 + ORIENT3D_WS
    t1, t2, t3, s = buf[k:k + 192], buf[k + 192:k + 576], buf[k + 576:k + 960], buf[k + 960:k + 1728]
    px = (ax, bx, cx, dx, ex)
    py = (ay, by, cy, dy, ey)
    pz = (az, bz, cz, dz, ez)
    acclen = _lift3_times_ws(o, _orient3d_exact_into(bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez, o, ows),
                             ax, ay, az, acc, t1, t2, t3, s)
    _negate(acclen, acc)
    for skip in range(1, 5):
        # the four points other than `skip`, in order
        k = 0
        for i in range(5):
            if i != skip:
                qx[k] = px[i]
                qy[k] = py[i]
                qz[k] = pz[i]
                k += 1
        n = _orient3d_exact_into(qx[0], qy[0], qz[0], qx[1], qy[1], qz[1],
                                 qx[2], qy[2], qz[2], qx[3], qy[3], qz[3], o, ows)
        m = _lift3_times_ws(o, n, px[skip], py[skip], pz[skip], term, t1, t2, t3, s)
        if skip % 2 == 1:
            acclen = _add_into(acc, acclen, term, m, work)
        else:
            acclen = _sub_into(acc, acclen, term, m, work)
    return acc[acclen - 1]


@njit(**_JIT)
def _det3(px, py, pz, qx, qy, qz, rx, ry, rz):
    """det |p; q; r| in floating point (rows p, q, r)."""
    return px * (qy * rz - qz * ry) - py * (qx * rz - qz * rx) + pz * (qx * ry - qy * rx)


@njit(**_JIT)
def _triple_exact(pz, qz, rz, qr, pr, pq, h, t1, t2, t3, w):
    """pz qr - qz pr + rz pq exactly into h (<= 24), from the 4-component expansions of the xy cross products
    qr, pr, pq; returns the length.  t1..t3 (8 each) and w (16) are workspace."""
    n1 = scale_expansion_zeroelim(4, qr, pz, t1)
    n2 = scale_expansion_zeroelim(4, pr, -qz, t2)
    n3 = scale_expansion_zeroelim(4, pq, rz, t3)
    n = fast_expansion_sum_zeroelim(n1, t1, n2, t2, w)
    return fast_expansion_sum_zeroelim(n, w, n3, t3, h)


@njit(**_JIT)
def _insphere_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez, permanent):
    """Stages B and C of insphere, then the exact stage: with the differences A = a - e, ..., D = d - e,

        insphere = |D|^2 det(A, B, C) - |C|^2 det(D, A, B) + |B|^2 det(C, D, A) - |A|^2 det(B, C, D).

    B evaluates it exactly on the rounded differences (exact when no difference rounded); C adds the
    first-order effect of the differences' rounding errors; each stops when its error bound is cleared."""
    aex = ax - ex
    bex = bx - ex
    cex = cx - ex
    dex = dx - ex
    aey = ay - ey
    bey = by - ey
    cey = cy - ey
    dey = dy - ey
    aez = az - ez
    bez = bz - ez
    cez = cz - ez
    dez = dz - ez

    # stage B: one allocation, cut into the expansions
    buf = np.empty(6 * 4 + 4 * 24 + 3 * 8 + 16 + 288 + 2 * 1152 + 48 + 96 + 96 + 192)
    ab = buf[0:4]
    bc = buf[4:8]
    cd = buf[8:12]
    da = buf[12:16]
    ac = buf[16:20]
    bd = buf[20:24]
    abc = buf[24:48]
    bcd = buf[48:72]
    cda = buf[72:96]
    dab = buf[96:120]
    t1 = buf[120:128]
    t2 = buf[128:136]
    t3 = buf[136:144]
    w = buf[144:160]
    term = buf[160:448]
    fin = buf[448:1600]
    work = buf[1600:2752]
    l1 = buf[2752:2800]
    l2 = buf[2800:2896]
    l3 = buf[2896:2992]
    ls = buf[2992:3184]
    cross_exact(aex, aey, bex, bey, ab)
    cross_exact(bex, bey, cex, cey, bc)
    cross_exact(cex, cey, dex, dey, cd)
    cross_exact(dex, dey, aex, aey, da)
    cross_exact(aex, aey, cex, cey, ac)
    cross_exact(bex, bey, dex, dey, bd)
    nabc = _triple_exact(aez, bez, cez, bc, ac, ab, abc, t1, t2, t3, w)  # det(A, B, C)
    nbcd = _triple_exact(bez, cez, dez, cd, bd, bc, bcd, t1, t2, t3, w)  # det(B, C, D)
    # det(C, D, A) = cz (D x A)z - dz (C x A)z + az (C x D)z, with (C x A)z = -ac
    n1 = scale_expansion_zeroelim(4, da, cez, t1)
    n2 = scale_expansion_zeroelim(4, ac, dez, t2)
    n3 = scale_expansion_zeroelim(4, cd, aez, t3)
    n = fast_expansion_sum_zeroelim(n1, t1, n2, t2, w)
    ncda = fast_expansion_sum_zeroelim(n, w, n3, t3, cda)
    # det(D, A, B) = dz (A x B)z - az (D x B)z + bz (D x A)z, with (D x B)z = -bd
    n1 = scale_expansion_zeroelim(4, ab, dez, t1)
    n2 = scale_expansion_zeroelim(4, bd, aez, t2)
    n3 = scale_expansion_zeroelim(4, da, bez, t3)
    n = fast_expansion_sum_zeroelim(n1, t1, n2, t2, w)
    ndab = fast_expansion_sum_zeroelim(n, w, n3, t3, dab)
    finlen = _lift3_times_ws(abc, nabc, dex, dey, dez, fin, l1, l2, l3, ls)
    m = _lift3_times_ws(dab, ndab, cex, cey, cez, term, l1, l2, l3, ls)
    finlen = _sub_into(fin, finlen, term, m, work)
    m = _lift3_times_ws(cda, ncda, bex, bey, bez, term, l1, l2, l3, ls)
    finlen = _add_into(fin, finlen, term, m, work)
    m = _lift3_times_ws(bcd, nbcd, aex, aey, aez, term, l1, l2, l3, ls)
    finlen = _sub_into(fin, finlen, term, m, work)
    det = estimate(finlen, fin) if finlen > 0 else 0.0
    errbound = ISPERRBOUND_B * permanent
    if det >= errbound or -det >= errbound:
        return det

    aext = two_diff_tail(ax, ex, aex)
    aeyt = two_diff_tail(ay, ey, aey)
    aezt = two_diff_tail(az, ez, aez)
    bext = two_diff_tail(bx, ex, bex)
    beyt = two_diff_tail(by, ey, bey)
    bezt = two_diff_tail(bz, ez, bez)
    cext = two_diff_tail(cx, ex, cex)
    ceyt = two_diff_tail(cy, ey, cey)
    cezt = two_diff_tail(cz, ez, cez)
    dext = two_diff_tail(dx, ex, dex)
    deyt = two_diff_tail(dy, ey, dey)
    dezt = two_diff_tail(dz, ez, dez)
    if (aext == 0.0 and aeyt == 0.0 and aezt == 0.0 and bext == 0.0 and beyt == 0.0 and bezt == 0.0
            and cext == 0.0 and ceyt == 0.0 and cezt == 0.0 and dext == 0.0 and deyt == 0.0 and dezt == 0.0):
        return fin[finlen - 1] if finlen > 0 else 0.0  # exact: the largest component carries the sign

    # stage C: d(|V|^2) = 2 V.Vt and d det(P, Q, R) = det(Pt, Q, R) + det(P, Qt, R) + det(P, Q, Rt)
    alift = aex * aex + aey * aey + aez * aez
    blift = bex * bex + bey * bey + bez * bez
    clift = cex * cex + cey * cey + cez * cez
    dlift = dex * dex + dey * dey + dez * dez
    dalift = 2.0 * (aex * aext + aey * aeyt + aez * aezt)
    dblift = 2.0 * (bex * bext + bey * beyt + bez * bezt)
    dclift = 2.0 * (cex * cext + cey * ceyt + cez * cezt)
    ddlift = 2.0 * (dex * dext + dey * deyt + dez * dezt)
    fabc = _det3(aex, aey, aez, bex, bey, bez, cex, cey, cez)
    fbcd = _det3(bex, bey, bez, cex, cey, cez, dex, dey, dez)
    fcda = _det3(cex, cey, cez, dex, dey, dez, aex, aey, aez)
    fdab = _det3(dex, dey, dez, aex, aey, aez, bex, bey, bez)
    dabc = (_det3(aext, aeyt, aezt, bex, bey, bez, cex, cey, cez)
            + _det3(aex, aey, aez, bext, beyt, bezt, cex, cey, cez)
            + _det3(aex, aey, aez, bex, bey, bez, cext, ceyt, cezt))
    dbcd = (_det3(bext, beyt, bezt, cex, cey, cez, dex, dey, dez)
            + _det3(bex, bey, bez, cext, ceyt, cezt, dex, dey, dez)
            + _det3(bex, bey, bez, cex, cey, cez, dext, deyt, dezt))
    dcda = (_det3(cext, ceyt, cezt, dex, dey, dez, aex, aey, aez)
            + _det3(cex, cey, cez, dext, deyt, dezt, aex, aey, aez)
            + _det3(cex, cey, cez, dex, dey, dez, aext, aeyt, aezt))
    ddab = (_det3(dext, deyt, dezt, aex, aey, aez, bex, bey, bez)
            + _det3(dex, dey, dez, aext, aeyt, aezt, bex, bey, bez)
            + _det3(dex, dey, dez, aex, aey, aez, bext, beyt, bezt))
    errbound = ISPERRBOUND_C * permanent + RESULTERRBOUND * abs(det)
    det += (((ddlift * fabc + dlift * dabc) - (dclift * fdab + clift * ddab))
            + ((dblift * fcda + blift * dcda) - (dalift * fbcd + alift * dbcd)))
    if det >= errbound or -det >= errbound:
        return det

    # stage D
    return _insphere_exact(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez)


# -- insphere's second-order stage ----------------------------------------------------------

@njit(**_JIT)
def _cross_second_order(x1, y1, x2, y2):
    """x1 y2 - x2 y1 as (xs, k, r): the exact cross is xs + xse + f1 - f2 (``two_product``, ``two_sum``) and
    k is that rest rounded, so xs + k is the cross to first order in u; r is the sum of the absolute
    rounding errors (zero exactly when no operation rounded)."""
    q1, f1 = two_product(x1, y2)
    q2, f2 = two_product(x2, y1)
    xs, xse = two_sum(q1, -q2)
    return xs, xse + (f1 - f2), (abs(f1) + abs(f2)) + abs(xse)


@njit(**_JIT)
def _triple_second_order(z1, c1, k1, z2, c2, k2, z3, c3, k3):
    """z1 c1* + z2 c2* + z3 c3* with c* = c + k (crosses from ``_cross_second_order``), as (ts, tau, r):
    ts the rounded sum of the rounded products, tau the rest to first order, r the sum of the absolute
    rounding errors met (zero exactly when no product or sum rounded and every k is zero)."""
    r1, e1 = two_product(z1, c1)
    r2, e2 = two_product(z2, c2)
    r3, e3 = two_product(z3, c3)
    s1, g1 = two_sum(r1, r2)
    ts, g2 = two_sum(s1, r3)
    tau = (g1 + g2) + (((e1 + z1 * k1) + (e2 + z2 * k2)) + (e3 + z3 * k3))
    return ts, tau, (abs(e1) + abs(e2) + abs(e3)) + (abs(g1) + abs(g2)) + (abs(k1) + abs(k2) + abs(k3))


@njit(**_JIT)
def _lift_second_order(x, y, z):
    """x^2 + y^2 + z^2 as (ls, lam, r): ls rounded, ls + lam the exact value to first order, r the sum of
    the absolute rounding errors."""
    p1, e1 = two_product(x, x)
    p2, e2 = two_product(y, y)
    p3, e3 = two_product(z, z)
    s, g1 = two_sum(p1, p2)
    ls, g2 = two_sum(s, p3)
    return ls, (g1 + g2) + ((e1 + e2) + e3), (abs(e1) + abs(e2) + abs(e3)) + (abs(g1) + abs(g2))


@njit(**_JIT)
def _insphere_second_order(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez, permanent):
    """insphere to second order in the rounding unit u = 2^-53, as (value, certain, exact).

    With the differences A = a - e, ..., D = d - e rounded and their tails t (A* = A + t exactly),

        insphere = L(D*) T(A*, B*, C*) - L(C*) T(D*, A*, B*) + L(B*) T(C*, D*, A*) - L(A*) T(B*, C*, D*),

    L the squared length and T the 3x3 determinant, each cofactor L* T* a sum of monomials of degree 5 in
    the differences.  Each is evaluated as h + he + w + v + R:

    - L = ls + lam and T = ts + tau exactly (``two_product``/``two_sum`` on every product and sum, with
      lam and tau the rests: |lam| <= 3 u L, |tau| <= 5 u pi, pi the permanent of T), and h + he = ls ts
      exactly; w = ls tau + ts lam in floating point (within 47 u^2 P_i, P_i = L pi), lam tau left out
      (<= 15 u^2 P_i);
    - v = dL T + L dT, the first-order effect of the tails (dL = 2 A.t, dT one row of tails at a time),
      in floating point with the rounded L and T (within 56 u^2 P_i);
    - R, the rest of degree 2 and more in the tails: each monomial moves by at most
      ((1 + u)^5 - 1 - 5u) of itself, so |R| <= 10 u^2 P_i.

    The four h are added exactly (``two_sum``), and the four he + w + v and the sums' rounding errors
    (within 17 u P in all, P = sum P_i) within 74 u^2 P.  So the value before its last rounding is within
    202 u^2 P (1 + O(u)) of the determinant; stage A's ``permanent`` is P to within a relative 13 u, and a value beyond
    ISPERRBOUND_S = 256 u^2 of it has the exact sign (certain).  Exactly cospherical points never clear
    it.  When no tail is nonzero and no product or sum rounded (``exact``: small integer or dyadic grids,
    where spheres through lattice points are common) the value is the determinant itself.
    """
    aex = ax - ex
    bex = bx - ex
    cex = cx - ex
    dex = dx - ex
    aey = ay - ey
    bey = by - ey
    cey = cy - ey
    dey = dy - ey
    aez = az - ez
    bez = bz - ez
    cez = cz - ez
    dez = dz - ez
    aext = two_diff_tail(ax, ex, aex)
    aeyt = two_diff_tail(ay, ey, aey)
    aezt = two_diff_tail(az, ez, aez)
    bext = two_diff_tail(bx, ex, bex)
    beyt = two_diff_tail(by, ey, bey)
    bezt = two_diff_tail(bz, ez, bez)
    cext = two_diff_tail(cx, ex, cex)
    ceyt = two_diff_tail(cy, ey, cey)
    cezt = two_diff_tail(cz, ez, cez)
    dext = two_diff_tail(dx, ex, dex)
    deyt = two_diff_tail(dy, ey, dey)
    dezt = two_diff_tail(dz, ez, dez)
    tails = ((abs(aext) + abs(aeyt) + abs(aezt)) + (abs(bext) + abs(beyt) + abs(bezt))
             + (abs(cext) + abs(ceyt) + abs(cezt)) + (abs(dext) + abs(deyt) + abs(dezt)))

    # the six xy crosses and the four determinants, as stage A groups them
    ab, kab, rab = _cross_second_order(aex, aey, bex, bey)
    bc, kbc, rbc = _cross_second_order(bex, bey, cex, cey)
    cd, kcd, rcd = _cross_second_order(cex, cey, dex, dey)
    da, kda, rda = _cross_second_order(dex, dey, aex, aey)
    ac, kac, rac = _cross_second_order(aex, aey, cex, cey)
    bd, kbd, rbd = _cross_second_order(bex, bey, dex, dey)
    tabc, uabc, r1 = _triple_second_order(aez, bc, kbc, -bez, ac, kac, cez, ab, kab)  # T(A, B, C)
    tbcd, ubcd, r2 = _triple_second_order(bez, cd, kcd, -cez, bd, kbd, dez, bc, kbc)  # T(B, C, D)
    tcda, ucda, r3 = _triple_second_order(cez, da, kda, dez, ac, kac, aez, cd, kcd)  # T(C, D, A)
    tdab, udab, r4 = _triple_second_order(dez, ab, kab, aez, bd, kbd, bez, da, kda)  # T(D, A, B)
    la, lama, r5 = _lift_second_order(aex, aey, aez)
    lb, lamb, r6 = _lift_second_order(bex, bey, bez)
    lc, lamc, r7 = _lift_second_order(cex, cey, cez)
    ld, lamd, r8 = _lift_second_order(dex, dey, dez)

    # the leading products exactly, with the signs of the expansion
    hd, hed = two_product(ld, tabc)
    hc, hec = two_product(lc, tdab)
    hb, heb = two_product(lb, tcda)
    ha, hea = two_product(la, tbcd)
    s1, g1 = two_sum(hd, -hc)
    s2, g2 = two_sum(s1, hb)
    s3, g3 = two_sum(s2, -ha)
    exact = tails == 0.0 and (((rab + rbc) + (rcd + rda)) + (rac + rbd) + ((r1 + r2) + (r3 + r4))
                              + ((r5 + r6) + (r7 + r8)) + ((abs(hed) + abs(hec)) + (abs(heb) + abs(hea)))
                              + (abs(g1) + abs(g2) + abs(g3))) == 0.0
    if exact:
        return s3, True, True

    # first order: the rests of L and T, and the tails (dL = 2 A.t; dT a row of tails at a time)
    dla = 2.0 * (aex * aext + aey * aeyt + aez * aezt)
    dlb = 2.0 * (bex * bext + bey * beyt + bez * bezt)
    dlc = 2.0 * (cex * cext + cey * ceyt + cez * cezt)
    dld = 2.0 * (dex * dext + dey * deyt + dez * dezt)
    dabc = ((_det3(aext, aeyt, aezt, bex, bey, bez, cex, cey, cez)
             + _det3(aex, aey, aez, bext, beyt, bezt, cex, cey, cez))
            + _det3(aex, aey, aez, bex, bey, bez, cext, ceyt, cezt))
    dbcd = ((_det3(bext, beyt, bezt, cex, cey, cez, dex, dey, dez)
             + _det3(bex, bey, bez, cext, ceyt, cezt, dex, dey, dez))
            + _det3(bex, bey, bez, cex, cey, cez, dext, deyt, dezt))
    dcda = ((_det3(cext, ceyt, cezt, dex, dey, dez, aex, aey, aez)
             + _det3(cex, cey, cez, dext, deyt, dezt, aex, aey, aez))
            + _det3(cex, cey, cez, dex, dey, dez, aext, aeyt, aezt))
    ddab = ((_det3(dext, deyt, dezt, aex, aey, aez, bex, bey, bez)
             + _det3(dex, dey, dez, aext, aeyt, aezt, bex, bey, bez))
            + _det3(dex, dey, dez, aex, aey, aez, bext, beyt, bezt))
    vd = (hed + (ld * uabc + tabc * lamd)) + (dld * tabc + ld * dabc)
    vc = (hec + (lc * udab + tdab * lamc)) + (dlc * tdab + lc * ddab)
    vb = (heb + (lb * ucda + tcda * lamb)) + (dlb * tcda + lb * dcda)
    va = (hea + (la * ubcd + tbcd * lama)) + (dla * tbcd + la * dbcd)
    det = s3 + (((vd - vc) + (vb - va)) + ((g1 + g2) + g3))
    errbound = ISPERRBOUND_S * permanent
    return det, det > errbound or -det > errbound, False


@njit(**_JIT)
def insphere(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez):
    """> 0 if e is inside the sphere through a, b, c, d (with orient3d(a,b,c,d) > 0), 0 on it.

    The sign is exact for any float64 input (no overflow/underflow); it is
    reversed when orient3d(a, b, c, d) < 0.
    """
    aex = ax - ex
    bex = bx - ex
    cex = cx - ex
    dex = dx - ex
    aey = ay - ey
    bey = by - ey
    cey = cy - ey
    dey = dy - ey
    aez = az - ez
    bez = bz - ez
    cez = cz - ez
    dez = dz - ez

    aexbey = aex * bey
    bexaey = bex * aey
    bexcey = bex * cey
    cexbey = cex * bey
    cexdey = cex * dey
    dexcey = dex * cey
    dexaey = dex * aey
    aexdey = aex * dey
    aexcey = aex * cey
    cexaey = cex * aey
    bexdey = bex * dey
    dexbey = dex * bey
    ab = aexbey - bexaey
    bc = bexcey - cexbey
    cd = cexdey - dexcey
    da = dexaey - aexdey
    ac = aexcey - cexaey
    bd = bexdey - dexbey

    abc = aez * bc - bez * ac + cez * ab
    bcd = bez * cd - cez * bd + dez * bc
    cda = cez * da + dez * ac + aez * cd
    dab = dez * ab + aez * bd + bez * da

    alift = aex * aex + aey * aey + aez * aez
    blift = bex * bex + bey * bey + bez * bez
    clift = cex * cex + cey * cey + cez * cez
    dlift = dex * dex + dey * dey + dez * dez

    det = (dlift * abc - clift * dab) + (blift * cda - alift * bcd)

    az_ = abs(aez)
    bz_ = abs(bez)
    cz_ = abs(cez)
    dz_ = abs(dez)
    p_ab = abs(aexbey) + abs(bexaey)
    p_bc = abs(bexcey) + abs(cexbey)
    p_cd = abs(cexdey) + abs(dexcey)
    p_da = abs(dexaey) + abs(aexdey)
    p_ac = abs(aexcey) + abs(cexaey)
    p_bd = abs(bexdey) + abs(dexbey)
    permanent = ((p_cd * bz_ + p_bd * cz_ + p_bc * dz_) * alift
                 + (p_da * cz_ + p_ac * dz_ + p_cd * az_) * blift
                 + (p_ab * dz_ + p_bd * az_ + p_da * bz_) * clift
                 + (p_bc * az_ + p_ac * bz_ + p_ab * cz_) * dlift)
    errbound = ISPERRBOUND_A * permanent
    if det > errbound or -det > errbound:
        return det
    # near-cospherical points (a sphere's or a torus's vertices as floating point rounds them) and lattice
    # points are decided here in about 0.1 us; stage B's expansions took several
    det, certain, exact = _insphere_second_order(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez,
                                                 permanent)
    if certain or exact:
        return det
    return _insphere_adapt(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, ex, ey, ez, permanent)
