"""Delaunay triangulation of a planar point set, by incremental insertion.

    delaunay(points)            -> (m, 3) int64 counter-clockwise triangles
    delaunay_full(points)       -> (triangles, duplicate_of)
    delaunay_adjacency(points)  -> (triangles, halfedges, duplicate_of)

Method: incremental insertion with Lawson's flips (Triangle's incremental
option), on Delaunator's flat data layout:

- order: BRIO rounds along a Hilbert curve (``meshcore.brio``), so each
  insertion starts its search next to the previous one;
- locate: a remembering stochastic visibility walk from the last triangle
  made, one ``orient2d`` per edge crossed;
- insert: split the triangle containing the point into three (or, on an edge,
  the two triangles sharing it into four);
- legalize: flip every edge opposite the new point whose far vertex sees the
  point inside its circumcircle (``incircle``), until all are locally Delaunay,
  which makes the triangulation globally Delaunay.

The convex hull is closed by a ghost vertex (index -1): every hull edge u -> v
(interior on the right) carries a ghost triangle (u, v, ghost), so the mesh is
a triangulated sphere and insertion outside the hull is the same split and the
same flips.  A ghost triangle's "circumcircle" is the open half-plane left of
its hull edge; flips against it grow the hull exactly, with no enclosing
super-triangle and so no artefacts on the hull.

Only the exact predicates of ``meshcore.predicates`` decide topology, so the
result is a true Delaunay triangulation for any float64 input: every
triangle is counter-clockwise and no input point lies strictly inside any
triangle's circumcircle.  When four or more points are cocircular the
triangulation is one of the Delaunay ones (ties are never flipped); points on
the hull boundary stay vertices (collinear hull edges are kept).  A point
equal to an existing vertex is not inserted but reported as its duplicate.

The kernel works on flat int32 arrays, Delaunator-shaped: ``tri[3t + k]``
is the k-th vertex of triangle t, half-edge ``e = 3t + k`` runs from
``tri[e]`` to ``tri[next(e)]``, and ``half[e]`` is its twin in the
neighbouring triangle (ghosts included, so every half-edge has one).
"""

import numpy as np
from numba import njit

from ..brio import brio_order
from ..errors import MeshError
from ..predicates import incircle, orient2d

GHOST = -1
# incircle multiplies four coordinate differences: (2 * 1e75)^4 stays far below the float64 maximum
MAX_COORDINATE = 1e75

# kernel status codes
_OK = 0
_FEW_DISTINCT = 1  # fewer than three distinct points
_COLLINEAR = 2  # all points on one line

_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def _nxt(e):
    return e - 2 if e % 3 == 2 else e + 1


@njit(**_JIT)
def _prv(e):
    return e + 2 if e % 3 == 0 else e - 1


@njit(**_JIT)
def _link(half, a, b):
    half[a] = b
    half[b] = a


@njit(**_JIT)
def _set(tri, t, a, b, c):
    tri[3 * t] = a
    tri[3 * t + 1] = b
    tri[3 * t + 2] = c


@njit(**_JIT)
def _should_flip(xy, tri, half, a):
    """Is edge a (opposite the new point p) not locally Delaunay: p inside the far triangle's circle?

    The far triangle is (v2, v1, d).  A ghost far triangle's circle is the open
    half-plane outside its hull edge: a point on the hull edge's line (beyond
    the edge) is not inside, so collinear hull vertices stay and no flat
    triangle is ever made.  Ties (cocircular) are not flipped.
    """
    b = half[a]
    an = _nxt(a)
    p = tri[_prv(a)]
    v1 = tri[a]
    v2 = tri[an]
    d = tri[_prv(b)]
    if d < 0:  # a is a hull edge; p is inside the hull
        return False
    px = xy[p, 0]
    py = xy[p, 1]
    if v1 < 0:  # far triangle (d, v2, ghost): hull edge d -> v2
        return orient2d(xy[d, 0], xy[d, 1], xy[v2, 0], xy[v2, 1], px, py) > 0.0
    if v2 < 0:  # far triangle (v1, d, ghost): hull edge v1 -> d
        return orient2d(xy[v1, 0], xy[v1, 1], xy[d, 0], xy[d, 1], px, py) > 0.0
    return incircle(xy[v2, 0], xy[v2, 1], xy[v1, 0], xy[v1, 1], xy[d, 0], xy[d, 1], px, py) > 0.0


@njit(**_JIT)
def _legalize(xy, tri, half, stack, top):
    """Flip edges opposite the new point until all are locally Delaunay; returns a triangle at p."""
    last = stack[0] // 3
    while top > 0:
        top -= 1
        a = stack[top]
        # _should_flip, written out: a helper that calls a predicate pays reference counts on its arrays
        b = half[a]
        p = tri[_prv(a)]
        v1 = tri[a]
        v2 = tri[_nxt(a)]
        d = tri[_prv(b)]
        if d < 0:  # a is a hull edge; p is inside the hull
            flip = False
        elif v1 < 0:  # far triangle (d, v2, ghost): hull edge d -> v2
            flip = orient2d(xy[d, 0], xy[d, 1], xy[v2, 0], xy[v2, 1], xy[p, 0], xy[p, 1]) > 0.0
        elif v2 < 0:  # far triangle (v1, d, ghost): hull edge v1 -> d
            flip = orient2d(xy[v1, 0], xy[v1, 1], xy[d, 0], xy[d, 1], xy[p, 0], xy[p, 1]) > 0.0
        else:
            flip = incircle(xy[v2, 0], xy[v2, 1], xy[v1, 0], xy[v1, 1], xy[d, 0], xy[d, 1], xy[p, 0], xy[p, 1]) > 0.0
        if not flip:
            last = a // 3
            continue
        # quad v1 -> d -> v2 -> p; the diagonal v1-v2 becomes p-d
        b = half[a]
        ap = _prv(a)
        bn = _nxt(b)
        bp = _prv(b)
        p = tri[ap]
        d = tri[bp]
        hap = half[ap]
        hbp = half[bp]
        tri[a] = d  # triangle of a: (d, v2, p)
        tri[b] = p  # triangle of b: (p, v1, d)
        _link(half, a, hbp)
        _link(half, b, hap)
        _link(half, ap, bp)
        stack[top] = a
        stack[top + 1] = bn
        top += 2
        last = a // 3
    return last


@njit(**_JIT)
def _locate(xy, tri, half, start, px, py, seed):
    """Walk from triangle ``start`` to the one holding p.

    Returns (t, kind, k, seed): kind 0 = strictly inside real triangle t,
    1 = on edge 3t + k of real triangle t, 2 = duplicate of vertex tri[3t + k],
    3 = outside the hull, t being a ghost triangle whose hull edge sees p.
    The edge order is randomized (Devillers' stochastic walk) and the edge
    crossed to enter is not tested again.
    """
    t = start
    entry = -1
    while True:
        e0 = 3 * t
        a = tri[e0]
        b = tri[e0 + 1]
        c = tri[e0 + 2]
        if a < 0 or b < 0 or c < 0:
            if entry >= 0:  # stepped out across a hull edge: p is strictly outside it
                return t, 3, 0, seed
            # a ghost start: test its hull edge, else step inside
            if a < 0:
                k = 1
            elif b < 0:
                k = 2
            else:
                k = 0
            u = tri[e0 + k]
            w = tri[e0 + (k + 1) % 3]
            if orient2d(xy[u, 0], xy[u, 1], xy[w, 0], xy[w, 1], px, py) > 0.0:
                return t, 3, 0, seed
            # p may lie on the hull edge's line: the real triangle tests all three edges
            t = half[e0 + k] // 3
            continue
        seed = (seed * 1103515245 + 12345) & 0x7FFFFFFF
        r = (seed >> 16) % 3
        o0 = 1.0
        o1 = 1.0
        o2 = 1.0
        moved = False
        for j in range(3):
            k = (r + j) % 3
            e = e0 + k
            if e == entry:
                continue
            if k == 0:
                o = orient2d(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], px, py)
                o0 = o
            elif k == 1:
                o = orient2d(xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1], px, py)
                o1 = o
            else:
                o = orient2d(xy[c, 0], xy[c, 1], xy[a, 0], xy[a, 1], px, py)
                o2 = o
            if o < 0.0:
                entry = half[e]
                t = entry // 3
                moved = True
                break
        if moved:
            continue
        # p is in the closed triangle: classify by the zero orientations
        if o0 == 0.0:
            if o1 == 0.0:
                return t, 2, 1, seed
            if o2 == 0.0:
                return t, 2, 0, seed
            return t, 1, 0, seed
        if o1 == 0.0:
            if o2 == 0.0:
                return t, 2, 2, seed
            return t, 1, 1, seed
        if o2 == 0.0:
            return t, 1, 2, seed
        return t, 0, 0, seed


@njit(**_JIT)
def _split_triangle(tri, half, t, p, nt, stack):
    """Replace triangle t by three around p (t, nt, nt + 1); push the three edges opposite p."""
    e0 = 3 * t
    v0 = tri[e0]
    v1 = tri[e0 + 1]
    v2 = tri[e0 + 2]
    h1 = half[e0 + 1]
    h2 = half[e0 + 2]
    t1 = nt
    t2 = nt + 1
    _set(tri, t, v0, v1, p)
    _set(tri, t1, v1, v2, p)
    _set(tri, t2, v2, v0, p)
    _link(half, 3 * t1, h1)
    _link(half, 3 * t2, h2)
    _link(half, e0 + 1, 3 * t1 + 2)
    _link(half, 3 * t1 + 1, 3 * t2 + 2)
    _link(half, 3 * t2 + 1, e0 + 2)
    stack[0] = e0
    stack[1] = 3 * t1
    stack[2] = 3 * t2
    return 3


@njit(**_JIT)
def _split_edge(tri, half, e, p, nt, stack):
    """Split edge e (and its twin) at p: two triangles become four; push the four edges opposite p."""
    f = half[e]
    t = e // 3
    s = f // 3
    v0 = tri[e]
    v1 = tri[_nxt(e)]
    v2 = tri[_prv(e)]
    w = tri[_prv(f)]
    h_v1v2 = half[_nxt(e)]
    h_v2v0 = half[_prv(e)]
    h_v0w = half[_nxt(f)]
    h_wv1 = half[_prv(f)]
    n1 = nt
    n2 = nt + 1
    _set(tri, t, p, v1, v2)
    _set(tri, s, p, v0, w)
    _set(tri, n1, v0, p, v2)
    _set(tri, n2, v1, p, w)
    _link(half, 3 * t + 1, h_v1v2)
    _link(half, 3 * n1 + 2, h_v2v0)
    _link(half, 3 * s + 1, h_v0w)
    _link(half, 3 * n2 + 2, h_wv1)
    _link(half, 3 * t, 3 * n2)  # p -> v1 / v1 -> p
    _link(half, 3 * t + 2, 3 * n1 + 1)  # v2 -> p / p -> v2
    _link(half, 3 * s, 3 * n1)  # p -> v0 / v0 -> p
    _link(half, 3 * s + 2, 3 * n2 + 1)  # w -> p / p -> w
    stack[0] = 3 * t + 1
    stack[1] = 3 * n1 + 2
    stack[2] = 3 * s + 1
    stack[3] = 3 * n2 + 2
    return 4


@njit(**_JIT)
def _triangulate(xy, tri, half, dup):
    """Insert the points of xy in their order.  Returns (triangle count, status).

    tri, half: int32 arrays of length 3 (2n + 2) (real and ghost triangles);
    dup[i] is set to the earlier vertex that point i coincides with (else -1).
    """
    n = xy.shape[0]
    # the first triangle: point 0, the first point distinct from it, the first off their line
    i0 = 0
    i1 = -1
    for i in range(1, n):
        if xy[i, 0] != xy[0, 0] or xy[i, 1] != xy[0, 1]:
            i1 = i
            break
    if i1 < 0:
        return 0, _FEW_DISTINCT
    i2 = -1
    for i in range(i1 + 1, n):
        if orient2d(xy[i0, 0], xy[i0, 1], xy[i1, 0], xy[i1, 1], xy[i, 0], xy[i, 1]) != 0.0:
            i2 = i
            break
    if i2 < 0:
        return 0, _COLLINEAR
    if orient2d(xy[i0, 0], xy[i0, 1], xy[i1, 0], xy[i1, 1], xy[i2, 0], xy[i2, 1]) < 0.0:
        i1, i2 = i2, i1
    # triangle 0 = (a, b, c) and the ghosts of its edges, 1 = (b, a, g), 2 = (c, b, g), 3 = (a, c, g);
    # written out directly (numba would compile a helper once per literal argument)
    a, b, c = i0, i1, i2
    first_tri = (a, b, c, b, a, GHOST, c, b, GHOST, a, c, GHOST)
    first_half = (3, 6, 9, 0, 11, 7, 1, 5, 10, 2, 8, 4)
    for j in range(12):
        tri[j] = first_tri[j]
        half[j] = first_half[j]
    nt = np.int64(4)

    stack = np.empty(n + 16, dtype=np.int32)
    last = np.int64(0)
    seed = np.int64(12345)
    for i in range(1, n):
        if i == i1 or i == i2:
            continue
        px = xy[i, 0]
        py = xy[i, 1]
        t, kind, k, seed = _locate(xy, tri, half, last, px, py, seed)
        if kind == 2:
            dup[i] = tri[3 * t + k]
            last = t
            continue
        if kind == 1:
            top = _split_edge(tri, half, 3 * t + k, i, nt, stack)
        else:
            top = _split_triangle(tri, half, t, i, nt, stack)
        nt += 2
        last = _legalize(xy, tri, half, stack, top)
    return nt, _OK


@njit(**_JIT)
def _gather(points, order):
    """points[order] as a contiguous (n, 2) array."""
    n = order.shape[0]
    xy = np.empty((n, 2), dtype=np.float64)
    for i in range(n):
        j = order[i]
        xy[i, 0] = points[j, 0]
        xy[i, 1] = points[j, 1]
    return xy


@njit(**_JIT)
def _real_triangles(tri, half, nt, order, with_halfedges):
    """The non-ghost triangles, (m, 3) int64 in original point indices, and their half-edges.

    halfedges[3j + k] is the twin of edge k of output triangle j (from vertex
    k to vertex k + 1), or -1 on the convex hull; empty unless requested.
    """
    out = np.empty((nt, 3), dtype=np.int64)
    new_index = np.empty(nt if with_halfedges else 0, dtype=np.int64)
    j = 0
    for t in range(nt):
        a = tri[3 * t]
        b = tri[3 * t + 1]
        c = tri[3 * t + 2]
        if a >= 0 and b >= 0 and c >= 0:
            out[j, 0] = order[a]
            out[j, 1] = order[b]
            out[j, 2] = order[c]
            if with_halfedges:
                new_index[t] = j
            j += 1
        elif with_halfedges:
            new_index[t] = -1
    halfedges = np.empty(3 * j if with_halfedges else 0, dtype=np.int64)
    if with_halfedges:
        for t in range(nt):
            jt = new_index[t]
            if jt < 0:
                continue
            for k in range(3):
                f = half[3 * t + k]
                js = new_index[f // 3]
                halfedges[3 * jt + k] = -1 if js < 0 else 3 * js + f % 3
    return out[:j], halfedges


def _check_points(points):
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise MeshError("Delaunay triangulation needs an (n, 2) array of planar points.")
    if not np.isfinite(pts).all():
        raise MeshError("Some points have infinite or NaN coordinates; every coordinate must be a finite number.")
    if len(pts) < 3:
        raise MeshError(f"A triangulation needs at least 3 points; {len(pts)} were given.")
    if np.abs(pts).max() > MAX_COORDINATE:
        raise MeshError(f"Coordinates must stay below {MAX_COORDINATE:.0e} in magnitude, so that the exact "
                        "predicates cannot overflow; scale the points down first.")
    return np.ascontiguousarray(pts)


def _run(points, seed, with_halfedges):
    """Sort, insert, extract; returns (triangles, halfedges, duplicate_of) in input indices."""
    pts = _check_points(points)
    n = len(pts)
    order = brio_order(pts, seed)
    xy = _gather(pts, order)
    size = 3 * (2 * n + 2)  # a triangulated sphere on n + 1 vertices has 2n - 2 triangles
    if size > np.iinfo(np.int32).max:
        raise MeshError(f"{n} points are more than this triangulator's int32 arrays can index "
                        f"(at most {(np.iinfo(np.int32).max // 3 - 2) // 2}).")
    tri = np.empty(size, dtype=np.int32)
    half = np.empty(size, dtype=np.int32)
    dup = np.full(n, -1, dtype=np.int64)
    nt, status = _triangulate(xy, tri, half, dup)
    if status == _FEW_DISTINCT:
        raise MeshError("All points coincide, so there is no triangle to make; a triangulation needs "
                        "at least 3 distinct points that are not on one line.")
    if status == _COLLINEAR:
        raise MeshError("All points are collinear, so there is no triangle to make; a triangulation needs "
                        "at least 3 points that are not on one line.")
    triangles, halfedges = _real_triangles(tri, half, nt, order, with_halfedges)
    duplicate_of = np.full(n, -1, dtype=np.int64)
    is_dup = dup >= 0
    if is_dup.any():
        # in input indices, each group of coincident points is represented by its smallest index
        src = order[is_dup]
        kept = order[dup[is_dup]]
        rep = np.arange(n, dtype=np.int64)
        np.minimum.at(rep, kept, src)
        duplicate_of[src] = rep[kept]
        moved = rep[kept] != kept
        duplicate_of[kept[moved]] = rep[kept[moved]]
        duplicate_of[duplicate_of == np.arange(n)] = -1  # the representative itself
        triangles = rep[triangles]
    return triangles, halfedges, duplicate_of


def delaunay(points, seed=0):
    """The Delaunay triangulation of (n, 2) points: an (m, 3) int64 array of counter-clockwise triangles.

    Covers the convex hull; every distinct point is a vertex (coincident
    points are merged into the smallest index, see ``delaunay_full``).  Exact:
    no point lies strictly inside any triangle's circumcircle.  ``seed`` fixes
    the randomized insertion order (and so the choice among cocircular ties).
    Raises MeshError for fewer than 3 points or when all points are collinear.
    """
    return _run(points, seed, False)[0]


def delaunay_full(points, seed=0):
    """Delaunay triangulation with duplicate reporting: ``(triangles, duplicate_of)``.

    ``triangles`` as from ``delaunay``; ``duplicate_of[i]`` is -1 for a point
    that is a vertex, else the index of the vertex with the same coordinates
    (the smallest index of each group of coincident points is kept).
    """
    triangles, _, duplicate_of = _run(points, seed, False)
    return triangles, duplicate_of


def delaunay_adjacency(points, seed=0):
    """``(triangles, halfedges, duplicate_of)``: ``delaunay_full`` plus Delaunator-style adjacency.

    ``halfedges`` is an (3m,) int64 array: half-edge ``e = 3t + k`` runs from
    ``triangles[t, k]`` to ``triangles[t, (k + 1) % 3]``, and ``halfedges[e]``
    is the opposite half-edge in the neighbouring triangle, or -1 on the hull.
    """
    return _run(points, seed, True)
