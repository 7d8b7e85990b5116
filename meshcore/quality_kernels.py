"""numba kernels for the hot quality metrics: one pass over the elements, no temporaries.

Each kernel reads the points (n, 3) and the connectivity (m, k) directly (no
gathered (m, k, 3) block) and writes one value per element into ``out``.  They
compute what the numpy definitions in ``meshcore.quality`` compute, in the same
order of operations (dot products as numpy's einsum sums them, (x0 y0 + x2 y2)
+ x1 y1; the tet's dihedral angles on centred coordinates), so the values agree
to rounding and the NaN, degenerate, sign and collapsed-quad rules are the
same; tests/test_quality_kernels.py holds them to that.  ``meshcore.quality``
imports this module on first use, so importing it never imports numba.

``N`` is the reference normal of surface elements: an empty (0, 3) array for
none, one row for all elements, or one row per element.
"""

import math

import numpy as np
from numba import njit

# error_model="numpy": x / 0 is inf or NaN, as in the numpy definitions, not an exception.
_JIT = dict(cache=True, nogil=True, error_model="numpy")

SQRT2 = math.sqrt(2.0)
SQRT3 = math.sqrt(3.0)
_DEG = 180.0 / math.pi

# metric codes (quality._FAST maps names to them)
RADIUS_RATIO, EDGE_RATIO, SHAPE_RATIO, MIN_ANGLE, MAX_ANGLE, SCALED_JACOBIAN = 0, 1, 2, 3, 4, 5
MIN_DIHEDRAL, MAX_DIHEDRAL, DIHEDRAL_RATIO = 6, 7, 8
SIZE_MEASURE = 9  # |vector area| (triangle, quad) or |volume| (tet), of which element sizes are a root

_TRI_SHAPE_C = 12.0 * SQRT3
_QUAD_SHAPE_C = 16.0
_TET_SHAPE_C = 216.0 * SQRT3


# -- 3-vectors as tuples (LLVM keeps them in registers) ----------------------------------


@njit(**_JIT)
def _pt(P, i):
    return (P[i, 0], P[i, 1], P[i, 2])


@njit(**_JIT)
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(**_JIT)
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(**_JIT)
def _dot(a, b):
    return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]  # numpy einsum's order


@njit(**_JIT)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**_JIT)
def _norm(a):
    return math.sqrt(_dot(a, a))


@njit(**_JIT)
def _unit(a):
    n = _norm(a)
    if n > 0:
        return (a[0] / n, a[1] / n, a[2] / n)
    return (0.0, 0.0, 0.0)


@njit(**_JIT)
def _finite_or_zero(x):
    return x if math.isfinite(x) else 0.0


@njit(**_JIT)
def _acos_deg(c):
    if c < -1.0:
        c = -1.0
    elif c > 1.0:
        c = 1.0
    return math.acos(c) * _DEG  # NaN stays NaN


@njit(**_JIT)
def _normal(N, i):
    return _pt(N, i if N.shape[0] > 1 else 0)


@njit(**_JIT)
def _corner_cos(p, prev, nxt):
    """a.b / (|a||b|) at corner p, the cosine quality._corner_angles takes acos of; NaN at a zero edge.

    acos and the clip to [-1, 1] are monotone, so the smallest angle is the acos of the
    largest cosine, to the bit: one acos per element instead of one per corner."""
    a = _sub(nxt, p)
    b = _sub(prev, p)
    return _dot(a, b) / (_norm(a) * _norm(b))


# -- triangles -----------------------------------------------------------------------------


@njit(**_JIT)
def _triangle(x0, x1, x2, code, has_n, n):
    if code == RADIUS_RATIO:
        a = _sub(x1, x0)
        b = _sub(x2, x1)
        la = _norm(a)
        lb = _norm(b)
        lc = _norm(_sub(x0, x2))
        c = _cross(a, b)
        return _finite_or_zero(4.0 * _dot(c, c) / (la * lb * lc * (la + lb + lc)))
    if code == EDGE_RATIO or code == SHAPE_RATIO:
        l0 = _norm(_sub(x1, x0))
        l1 = _norm(_sub(x2, x1))
        l2 = _norm(_sub(x0, x2))
        if code == EDGE_RATIO:
            return _finite_or_zero(min(l0, l1, l2) / max(l0, l1, l2))
        A = _scale(0.5, _cross(_sub(x1, x0), _sub(x2, x0)))
        a = _norm(A)
        if has_n and _dot(A, n) < 0:
            a = -a
        P = l0 + l1 + l2
        return _finite_or_zero(_TRI_SHAPE_C * a / (P * P))
    if code == MIN_ANGLE or code == MAX_ANGLE:
        c0 = _corner_cos(x0, x2, x1)
        c1 = _corner_cos(x1, x0, x2)
        c2 = _corner_cos(x2, x1, x0)
        if c0 != c0 or c1 != c1 or c2 != c2:
            return 0.0 if code == MIN_ANGLE else 180.0
        return _acos_deg(max(c0, c1, c2) if code == MIN_ANGLE else min(c0, c1, c2))
    if code == SIZE_MEASURE:
        return _norm(_scale(0.5, _cross(_sub(x1, x0), _sub(x2, x0))))
    if code == SCALED_JACOBIAN:
        u = _sub(x1, x0)
        v = _sub(x2, x0)
        w = _sub(x2, x1)
        cr = _cross(u, v)
        lu = _norm(u)
        lv = _norm(v)
        lw = _norm(w)
        prod = max(lu * lv, max(lv * lw, lu * lw))
        sj = _finite_or_zero(2.0 / SQRT3 * _norm(cr) / prod)
        if has_n and _dot(cr, n) < 0:
            sj = -sj
        return sj
    return np.nan


@njit(**_JIT)
def triangle(P, C, code, N, out):
    """One metric (a code above) of every triangle C[e] of points P into out[e]."""
    has_n = N.shape[0] > 0
    n = (0.0, 0.0, 0.0)
    for e in range(C.shape[0]):
        if has_n:
            n = _normal(N, e)
        out[e] = _triangle(_pt(P, C[e, 0]), _pt(P, C[e, 1]), _pt(P, C[e, 2]), code, has_n, n)


# -- quads -----------------------------------------------------------------------------------


@njit(**_JIT)
def _quad(x, code, has_n, n):
    """x: the four corners.  Every code but the dihedral ones."""
    e0 = _sub(x[1], x[0])
    e1 = _sub(x[2], x[1])
    e2 = _sub(x[3], x[2])
    e3 = _sub(x[0], x[3])
    e = (e0, e1, e2, e3)
    # exactly one collapsed edge (equal coordinates): the triangle without the edge's second node
    zeros = 0
    drop = 0
    for i in range(4):
        j = (i + 1) % 4
        if x[j][0] == x[i][0] and x[j][1] == x[i][1] and x[j][2] == x[i][2]:
            if zeros == 0:
                drop = j
            zeros += 1
    if zeros == 1 and (code == SCALED_JACOBIAN or code == MIN_ANGLE or code == MAX_ANGLE):
        if drop == 0:
            return _triangle(x[1], x[2], x[3], code, has_n, n)
        if drop == 1:
            return _triangle(x[0], x[2], x[3], code, has_n, n)
        if drop == 2:
            return _triangle(x[0], x[1], x[3], code, has_n, n)
        return _triangle(x[0], x[1], x[2], code, has_n, n)
    if code == SIZE_MEASURE:
        return _norm(_scale(0.5, _cross(_sub(x[2], x[0]), _sub(x[3], x[1]))))
    if code == RADIUS_RATIO:  # Verdict's quad extension (quality._radius_ratio)
        q0 = _dot(e0, e0)
        q1 = _dot(e1, e1)
        q2 = _dot(e2, e2)
        q3 = _dot(e3, e3)
        d02 = _sub(x[2], x[0])
        d13 = _sub(x[3], x[1])
        h2 = max(max(q0, q1, q2, q3), max(_dot(d02, d02), _dot(d13, d13)))
        t0 = min(_norm(_cross(e3, e0)), _norm(_cross(e0, e1)), _norm(_cross(e1, e2)), _norm(_cross(e2, e3)))
        return _finite_or_zero(2.0 * SQRT2 * t0 / math.sqrt((((q0 + q1) + q2) + q3) * h2))
    if code == EDGE_RATIO or code == SHAPE_RATIO:
        l0 = _norm(e0)
        l1 = _norm(e1)
        l2 = _norm(e2)
        l3 = _norm(_sub(x[3], x[0]))
        if code == EDGE_RATIO:
            return _finite_or_zero(min(l0, l1, l2, l3) / max(l0, l1, l2, l3))
        A = _scale(0.5, _cross(_sub(x[2], x[0]), _sub(x[3], x[1])))
        a = _norm(A)
        if has_n and _dot(A, n) < 0:
            a = -a
        P = l0 + l1 + l2 + l3
        return _finite_or_zero(_QUAD_SHAPE_C * a / (P * P))
    centre = _cross(_sub(e0, e2), _sub(e1, e3))
    c = _unit(centre)
    if code == SCALED_JACOBIAN:
        L = (_norm(e0), _norm(e1), _norm(e2), _norm(e3))
        if L[0] == 0 or L[1] == 0 or L[2] == 0 or L[3] == 0:
            sj = 0.0
        else:
            sj = np.inf
            for i in range(4):
                r = _dot(c, _cross(e[(i + 3) % 4], e[i])) / (L[(i + 3) % 4] * L[i])
                if r != r:
                    sj = r
                    break
                sj = min(sj, r)
            sj = _finite_or_zero(sj)
        if has_n and _dot(centre, n) < 0:
            sj = -sj
        return sj
    if code == MIN_ANGLE or code == MAX_ANGLE:
        lo = np.inf  # cosines
        hi = -np.inf
        for i in range(4):
            ci = _corner_cos(x[i], x[(i + 3) % 4], x[(i + 1) % 4])
            if ci != ci:
                return 0.0 if code == MIN_ANGLE else 180.0
            lo = min(lo, ci)
            hi = max(hi, ci)
        if code == MIN_ANGLE:
            return _acos_deg(hi)
        for i in range(4):
            if _dot(c, _cross(e[(i + 3) % 4], e[i])) < 0:  # a reflex corner: Verdict's 360 - max
                return 360.0 - _acos_deg(lo)
        return _acos_deg(lo)
    return np.nan


@njit(**_JIT)
def quad(P, C, code, N, out):
    """One metric of every quad C[e] of points P into out[e]."""
    has_n = N.shape[0] > 0
    n = (0.0, 0.0, 0.0)
    for e in range(C.shape[0]):
        if has_n:
            n = _normal(N, e)
        x = (_pt(P, C[e, 0]), _pt(P, C[e, 1]), _pt(P, C[e, 2]), _pt(P, C[e, 3]))
        out[e] = _quad(x, code, has_n, n)


# -- tetrahedra --------------------------------------------------------------------------------


@njit(**_JIT)
def _tet_dihedral(x0, x1, x2, x3, code, ideal):
    """min, max or ratio of the six dihedral angles (quality._dihedral_angles on centred points)."""
    m = (
        ((x0[0] + x1[0]) + x2[0]) + x3[0],
        ((x0[1] + x1[1]) + x2[1]) + x3[1],
        ((x0[2] + x1[2]) + x2[2]) + x3[2],
    )
    m = (m[0] / 4.0, m[1] / 4.0, m[2] / 4.0)
    y = (_sub(x0, m), _sub(x1, m), _sub(x2, m), _sub(x3, m))
    # quality.FACES["tetra"]: (0, 1, 3), (1, 2, 3), (2, 0, 3), (0, 2, 1)
    S0 = _scale(0.5, _cross(_sub(y[1], y[0]), _sub(y[3], y[0])))
    S1 = _scale(0.5, _cross(_sub(y[2], y[1]), _sub(y[3], y[1])))
    S2 = _scale(0.5, _cross(_sub(y[0], y[2]), _sub(y[3], y[2])))
    S3 = _scale(0.5, _cross(_sub(y[2], y[0]), _sub(y[1], y[0])))
    if _norm(S0) == 0 or _norm(S1) == 0 or _norm(S2) == 0 or _norm(S3) == 0:  # a collapsed face: flat
        return 0.0 if code != MAX_DIHEDRAL else 180.0
    U = (_unit(S0), _unit(S1), _unit(S2), _unit(S3))
    # edges (0,1) (1,2) (2,0) (0,3) (1,3) (2,3) and their two faces (quality._EDGE_FACES)
    f = ((0, 3), (1, 3), (2, 3), (0, 2), (0, 1), (1, 2))
    lo = np.inf
    hi = -np.inf
    if code == DIHEDRAL_RATIO:  # each angle against its own ideal
        for k in range(6):
            th = _acos_deg(-_dot(U[f[k][0]], U[f[k][1]])) / ideal[k]
            lo = min(lo, th)
            hi = max(hi, th)
        return _finite_or_zero(lo / hi)
    for k in range(6):  # cosines: one acos, as for the corner angles
        ck = -_dot(U[f[k][0]], U[f[k][1]])
        lo = min(lo, ck)
        hi = max(hi, ck)
    return _acos_deg(hi if code == MIN_DIHEDRAL else lo)


@njit(**_JIT)
def _tet(x0, x1, x2, x3, code, ideal):
    if code == RADIUS_RATIO:
        s0 = _sub(x1, x0)
        s1 = _sub(x2, x1)
        s2 = _sub(x0, x2)
        s3 = _sub(x3, x0)
        s4 = _sub(x3, x1)
        c20 = _cross(s2, s0)
        c30 = _cross(s3, s0)
        c32 = _cross(s3, s2)
        d3 = _dot(s3, s3)
        d2 = _dot(s2, s2)
        d0 = _dot(s0, s0)
        num = ((d3 * c20[0] + d2 * c30[0]) + d0 * c32[0],
               (d3 * c20[1] + d2 * c30[1]) + d0 * c32[1],
               (d3 * c20[2] + d2 * c30[2]) + d0 * c32[2])
        area = 0.5 * (((_norm(c20) + _norm(c30)) + _norm(_cross(s4, s1))) + _norm(c32))
        v = _dot(_cross(s0, _sub(x2, x0)), s3) / 6.0
        return _finite_or_zero(108.0 * v * v / (_norm(num) * area))
    if code == EDGE_RATIO:
        l01 = _norm(_sub(x1, x0))
        l12 = _norm(_sub(x2, x1))
        l20 = _norm(_sub(x0, x2))
        l03 = _norm(_sub(x3, x0))
        l13 = _norm(_sub(x3, x1))
        l23 = _norm(_sub(x3, x2))
        return _finite_or_zero(min(l01, l12, l20, l03, l13, l23) / max(l01, l12, l20, l03, l13, l23))
    if code == SCALED_JACOBIAN:
        e01 = _sub(x1, x0)
        e12 = _sub(x2, x1)
        e20 = _sub(x0, x2)
        e03 = _sub(x3, x0)
        e13 = _sub(x3, x1)
        e23 = _sub(x3, x2)
        q01 = _dot(e01, e01)
        q12 = _dot(e12, e12)
        q20 = _dot(e20, e20)
        q03 = _dot(e03, e03)
        q13 = _dot(e13, e13)
        q23 = _dot(e23, e23)
        J = _dot(_cross(e01, _sub(x2, x0)), e03)
        node = max(q01 * q20 * q03, q01 * q12 * q13, q12 * q20 * q23, q03 * q13 * q23)
        lp = max(math.sqrt(node), abs(J))
        return _finite_or_zero(SQRT2 * J / lp)
    if code == SIZE_MEASURE:
        return abs(_dot(_cross(_sub(x1, x0), _sub(x2, x0)), _sub(x3, x0)) / 6.0)
    if code == SHAPE_RATIO:
        v = _dot(_cross(_sub(x1, x0), _sub(x2, x0)), _sub(x3, x0)) / 6.0
        a0 = _norm(_scale(0.5, _cross(_sub(x1, x0), _sub(x3, x0))))
        a1 = _norm(_scale(0.5, _cross(_sub(x2, x1), _sub(x3, x1))))
        a2 = _norm(_scale(0.5, _cross(_sub(x0, x2), _sub(x3, x2))))
        a3 = _norm(_scale(0.5, _cross(_sub(x2, x0), _sub(x1, x0))))
        A = ((a0 + a1) + a2) + a3
        sign = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
        return _finite_or_zero(_TET_SHAPE_C * sign * v * v / (A * A * A))
    return _tet_dihedral(x0, x1, x2, x3, code, ideal)


@njit(**_JIT)
def tetra(P, C, code, ideal, out):
    """One metric of every tetrahedron C[e] of points P into out[e]; ``ideal``: the six ideal dihedral angles."""
    for e in range(C.shape[0]):
        out[e] = _tet(_pt(P, C[e, 0]), _pt(P, C[e, 1]), _pt(P, C[e, 2]), _pt(P, C[e, 3]), code, ideal)


# -- hexahedra -----------------------------------------------------------------------------------

# quality._HEX_CORNERS: (node, a, b, c), the corner Jacobian (a - node) . ((b - node) x (c - node))
_HEX_CORNERS = ((0, 1, 3, 4), (1, 2, 0, 5), (2, 3, 1, 6), (3, 0, 2, 7),
                (4, 7, 5, 0), (5, 4, 6, 1), (6, 5, 7, 2), (7, 6, 4, 3))
_HEX_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7))


@njit(**_JIT)
def _normalised_jacobian(a, b, c):
    return _dot(a, _cross(b, c)) / math.sqrt(_dot(a, a) * _dot(b, b) * _dot(c, c))


@njit(**_JIT)
def _axis(x, p, q, r, s, t, u, v, w):
    """x_q - x_p + x_r - x_s + x_t - x_u + x_v - x_w, summed left to right as numpy does."""
    out = _sub(x[q], x[p])
    out = (out[0] + x[r][0], out[1] + x[r][1], out[2] + x[r][2])
    out = _sub(out, x[s])
    out = (out[0] + x[t][0], out[1] + x[t][1], out[2] + x[t][2])
    out = _sub(out, x[u])
    out = (out[0] + x[v][0], out[1] + x[v][1], out[2] + x[v][2])
    return _sub(out, x[w])


@njit(**_JIT)
def _edge_ratio(x, edges):
    lo = np.inf
    hi = -np.inf
    for k in range(len(edges)):
        length = _norm(_sub(x[edges[k][1]], x[edges[k][0]]))
        lo = min(lo, length)
        hi = max(hi, length)
    return _finite_or_zero(lo / hi)


@njit(**_JIT)
def _min_corner_jacobian(x, corners):
    """Smallest normalised corner Jacobian over (node, a, b, c) corners; NaN if one is NaN."""
    sj = np.inf
    for k in range(len(corners)):
        n, a, b, c = corners[k]
        j = _normalised_jacobian(_sub(x[a], x[n]), _sub(x[b], x[n]), _sub(x[c], x[n]))
        if j != j:
            return j
        sj = min(sj, j)
    return sj


@njit(**_JIT)
def _hex(x, code):
    if code == EDGE_RATIO:
        return _edge_ratio(x, _HEX_EDGES)
    if code == SCALED_JACOBIAN:
        sj = _min_corner_jacobian(x, _HEX_CORNERS)
        # the centre: the three principal axes
        x1 = _axis(x, 0, 1, 2, 3, 5, 4, 6, 7)
        x2 = _axis(x, 0, 2, 3, 1, 6, 4, 7, 5)
        x3 = _axis(x, 0, 4, 5, 1, 6, 2, 7, 3)
        j = _normalised_jacobian(x1, x2, x3)
        if sj != sj or j != j:
            return 0.0
        return min(sj, j)
    return np.nan


@njit(**_JIT)
def hexahedron(P, C, code, out):
    """One metric (edge_ratio, scaled_jacobian) of every hexahedron C[e] of points P into out[e]."""
    for e in range(C.shape[0]):
        x = (_pt(P, C[e, 0]), _pt(P, C[e, 1]), _pt(P, C[e, 2]), _pt(P, C[e, 3]),
             _pt(P, C[e, 4]), _pt(P, C[e, 5]), _pt(P, C[e, 6]), _pt(P, C[e, 7]))
        out[e] = _hex(x, code)


# -- wedges and pyramids --------------------------------------------------------------------------

_WEDGE_CORNERS = ((0, 3, 1, 2), (1, 4, 2, 0), (2, 5, 0, 1), (3, 4, 0, 5), (4, 5, 1, 3), (5, 4, 3, 2))
_WEDGE_EDGES = ((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5))
_PYRAMID_TETS = ((0, 1, 2, 4), (0, 2, 3, 4), (0, 1, 3, 4), (1, 2, 3, 4))
_PYRAMID_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (1, 4), (2, 4), (3, 4))


@njit(**_JIT)
def wedge(P, C, code, out):
    """One metric (edge_ratio, scaled_jacobian) of every wedge C[e] of points P into out[e]."""
    for e in range(C.shape[0]):
        x = (_pt(P, C[e, 0]), _pt(P, C[e, 1]), _pt(P, C[e, 2]), _pt(P, C[e, 3]), _pt(P, C[e, 4]), _pt(P, C[e, 5]))
        if code == EDGE_RATIO:
            out[e] = _edge_ratio(x, _WEDGE_EDGES)
        elif code == SCALED_JACOBIAN:
            sj = _min_corner_jacobian(x, _WEDGE_CORNERS)
            out[e] = (0.0 if sj != sj else sj) * (2.0 / SQRT3)
        else:
            out[e] = np.nan


@njit(**_JIT)
def pyramid(P, C, code, out):
    """One metric (edge_ratio, scaled_jacobian) of every pyramid C[e] of points P into out[e]."""
    ideal = np.empty(0)
    for e in range(C.shape[0]):
        x = (_pt(P, C[e, 0]), _pt(P, C[e, 1]), _pt(P, C[e, 2]), _pt(P, C[e, 3]), _pt(P, C[e, 4]))
        if code == EDGE_RATIO:
            out[e] = _edge_ratio(x, _PYRAMID_EDGES)
        elif code == SCALED_JACOBIAN:  # Verdict: sqrt2 min SJ of four tets, 0 if <= 0, folded to 2 - x above 1
            m = np.inf
            for k in range(4):
                a, b, c, d = _PYRAMID_TETS[k]
                m = min(m, _tet(x[a], x[b], x[c], x[d], SCALED_JACOBIAN, ideal))
            v = SQRT2 * m
            out[e] = 0.0 if m <= 0 else (v if v < 1.0 else 2.0 - v)
        else:
            out[e] = np.nan
