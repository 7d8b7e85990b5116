"""Delaunay refinement of a planar domain (Ruppert / Shewchuk, with Üngör's off-centres).

    refine(domain, min_angle=20.0, max_area=None, size=None, max_points=None, seed=0,
           split_boundary=True, conforming=False) -> (Mesh, RefineReport)

Starting from the constrained Delaunay triangulation (``meshcore.tri.cdt``),
points are inserted until every triangle is good:

- quality: circumradius / shortest edge <= 1 / (2 sin(min_angle)), i.e. the
  smallest angle >= min_angle;
- area: area <= the triangle's region max_area (domain regions column 3) and
  <= ``max_area``;
- size: longest edge <= sqrt(2) h(centroid) for the size field h (``size`` as
  in ``sizing.default_size``; None -> the graded local feature size).

Rules (Shewchuk 2002):

1. A segment is *encroached* when a vertex lies in its diametral lens: the
   angle the segment subtends there is obtuse and at least 180 - 2 theta
   degrees for the bound theta (Triangle's default; Ruppert's whole
   diametral circle, 90 degrees, is kept for conforming Delaunay, where every
   segment must be a Delaunay edge).  Lenses split fewer segments for the
   same angle bound (Shewchuk 2002 shows the termination argument holds with
   them).  Triangle apices next to segments are checked.  Encroached segments are split first.
2. A bad triangle's new point is its off-centre (Üngör 2004; Triangle's
   constant 0.475 cot(theta/2) along the shortest edge's bisector) when that
   is nearer the shortest edge than the circumcentre, else the circumcentre.
   The point is located by a straight walk from the triangle that stops at
   segments: a point across a segment (or outside the domain) splits that
   segment instead.  A point that would encroach a segment on its cavity's
   boundary is rejected and that segment split instead.
3. Segments are split at the midpoint, or, when exactly one end is an input
   vertex shared with another segment (Triangle's rule: any angle), at a
   power of two from it between 1/3 and 2/3 of the piece (concentric shells,
   Ruppert/Shewchuk), so small input angles do not make splits cascade
   forever.  (Keeping shells to corners below 90 degrees let a 102 degree
   corner cycle at 34 degrees.)
4. A bad-quality triangle whose shortest edge joins two points on different
   segments at equal shell distance from their common small-angle apex, or
   whose small angle is that apex itself, is left (Shewchuk's unavoidable
   small angles).

Options:

- ``split_boundary=False`` (Triangle's -YY): no point is ever added on a
  segment.  Encroached segments stay whole; a bad triangle whose new point
  would cross a segment or encroach one on its cavity's boundary is left as it
  is (``report.work["left_unsplit"]``).  Neither the angle bound nor the area
  bound is then guaranteed near segments (the left triangles can be a few
  layers in, where a cavity reaches a long segment); ``report.below_bound``
  and ``report.over_area`` list them.  Away from segments both bounds hold.
- ``conforming=True`` (Triangle's -D): the result is truly Delaunay, every
  triangle's circumcircle is empty of every node, not only of the visible
  ones.  Encroachment is tested from both sides of each segment (a vertex
  across a hole counts), the mesh outside the domain is kept Delaunay for
  that, and at the end every segment piece that is not an edge of the
  Delaunay triangulation of the nodes (``meshcore.tri.delaunay``) is split
  and refinement resumed, until none is left.  With every piece a Delaunay
  edge the constrained Delaunay mesh is the Delaunay one.

Termination: proven for min_angle <= 20.7 (Ruppert) and, with off-centres and
shells, in practice to 33-34 degrees on inputs without small angles; values
above 34 are refused.  Quality-bad triangles are processed first, worst
first (a heap keyed by the radius-edge ratio), then size-bad ones newest
first (a stack: the work stays next to the last point, in cache; Triangle's
element counts), in a numba kernel per round; between rounds Python evaluates the size field at the centroids of
new triangles (a callable cannot run inside numba) and seeds the next round
with the ones too large.  Without a size field there is one round.  The
kernel never reallocates: when an array is full it returns, Python grows the
arrays (times 4; an area bound sizes them up front) and calls it again.

Speed (see docs/refine.md): O(1) work per inserted point (about 1 walk step,
3 cavity triangles, 2 flips, 6 heap pushes); numba's reference counting is
kept out of the hot loop (see ``_hold``).  Without a size field, without
conforming Delaunay and with no ``progress`` to tell, the whole run (CDT,
set-up, refinement, extraction) is one kernel call, ``_refine_whole``: a
mesh of a hundred or two triangles takes 0.7-1.4 times Triangle's time, where
the Python between the kernels made it 2.4-3.8 times.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..domain import PlanarDomain
from ..errors import MeshError
from ..flat import hold as _hold
from ..mesh import CellBlock, Mesh
from ..predicates import incircle, orient2d
from ..sizing import default_size
from .cdt import _cdt, _find_edge, _kernel_inputs, _raise_for
from .delaunay import _nxt, _prv, _split_edge, _split_triangle, delaunay

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}  # no ZeroDivisionError paths: see _hold

MAX_MIN_ANGLE = 34.0
_SIZE_KEY = 1e100  # badness keys from here up are size-bad (area or edge over the bound)
DEFAULT_MAX_POINTS = 50_000_000
OFF_CENTRE = 0.475  # Triangle's off-centre constant

# kernel status
_DONE = 0
_TOO_MANY = 1
_STUCK = 2
_ROOM = 3  # an array is too small: grow it and call again
_PAUSE = 4  # st[_PAUSE_AT] points reached: report progress, take a cancel, call again
PAUSE_EVERY = 100_000  # points between two pauses (about a tenth of a second of work)


# -- the queue ---------------------------------------------------------------------------
# numba drops an array's reference at its last use; when those last uses are spread over nested
# branches its refcount pruning gives up and every call of a helper pays atomic increments on each
# array it takes (70% of the kernel's time when helpers returned arrays and grew them as they went).
# So capacity is checked once per insertion in the kernel, helpers take arrays and return scalars,
# and arrays are reassigned only where they grow.


@njit(**_JIT)
def _stack_push(lrow, nl, t, a, b, c):
    """Add (t, a, b, c) to the stack of size-bad triangles (room checked by the caller); returns the count."""
    lrow[nl, 0] = t
    lrow[nl, 1] = a
    lrow[nl, 2] = b
    lrow[nl, 3] = c
    _hold(lrow)
    return nl + 1


@njit(**_JIT)
def _heap_push(hkey, hrow, nh, key, t, a, b, c):
    """Add (key; t, a, b, c) to the max-heap of bad triangles (room checked by the caller); returns the count."""
    i = nh
    while i > 0:
        p = (i - 1) // 2
        if hkey[p] >= key:
            break
        hkey[i] = hkey[p]
        for j in range(4):
            hrow[i, j] = hrow[p, j]
        i = p
    hkey[i] = key
    hrow[i, 0] = t
    hrow[i, 1] = a
    hrow[i, 2] = b
    hrow[i, 3] = c
    _hold(hkey, hrow)
    return nh + 1


@njit(**_JIT)
def _heap_pop(hkey, hrow, nh):
    """Remove the top row (the caller read it); returns the new count."""
    nh -= 1
    key = hkey[nh]
    r0 = hrow[nh, 0]
    r1 = hrow[nh, 1]
    r2 = hrow[nh, 2]
    r3 = hrow[nh, 3]
    i = 0
    while True:
        lc = 2 * i + 1
        if lc >= nh:
            break
        c = lc + 1 if lc + 1 < nh and hkey[lc + 1] > hkey[lc] else lc
        if hkey[c] <= key:
            break
        hkey[i] = hkey[c]
        for j in range(4):
            hrow[i, j] = hrow[c, j]
        i = c
    hkey[i] = key
    hrow[i, 0] = r0
    hrow[i, 1] = r1
    hrow[i, 2] = r2
    hrow[i, 3] = r3
    _hold(hkey, hrow)
    return nh


# -- geometry ---------------------------------------------------------------------------------------


@njit(**_JIT)
def _badness(xy, tri, reg, hv, marea, t, b2, vseg, apex, segu, segv, n0):
    """Priority of triangle t when it must be split (> 0), else 0.

    Size-bad triangles (area over the region's bound, longest edge over
    sqrt(2) h) get keys above every quality key; quality keys are the squared
    radius-edge ratio.
    """
    r = reg[t]
    a = tri[3 * t]
    b = tri[3 * t + 1]
    c = tri[3 * t + 2]
    ax = xy[a, 0]
    ay = xy[a, 1]
    bx = xy[b, 0]
    by = xy[b, 1]
    cx = xy[c, 0]
    cy = xy[c, 1]
    ma = marea[max(r, 0)]
    h = hv[t]
    la = (bx - cx) ** 2 + (by - cy) ** 2  # opposite a
    lb = (cx - ax) ** 2 + (cy - ay) ** 2
    lc = (ax - bx) ** 2 + (ay - by) ** 2
    area = 0.5 * ((bx - ax) * (cy - ay) - (cx - ax) * (by - ay))
    lmax = max(la, lb, lc)
    lmin = min(la, lb, lc)
    key = 0.0
    if r < 0:
        key = 0.0
    elif (ma > 0.0 and area > ma) or lmax > 2.0 * h * h:
        key = 1e150 * max(area, 1e-140)
    elif area > 0.0:
        ratio = la * lb * lc / (16.0 * area * area * lmin)  # (R / lmin)^2
        if ratio > b2:
            # the shortest edge (u, v) and its opposite vertex w
            if lmin == la:
                u, v, w = b, c, a
            elif lmin == lb:
                u, v, w = c, a, b
            else:
                u, v, w = a, b, c
            key = ratio
            # Shewchuk's unavoidable small angle: u and v on two segments from a small-angle apex z,
            # and w = z or u, v at equal distance (one shell) from it
            su = vseg[u]
            sv = vseg[v]
            if su >= 0 and sv >= 0 and su != sv:
                z = _apex_of(segu[su], segv[su], segu[sv], segv[sv])
                if z >= 0 and apex[z]:
                    if w == z:
                        key = 0.0
                    else:
                        # |du - dv| <= 1e-3 max(du, dv), on squares (no sqrt call in this hot helper)
                        du = (xy[u, 0] - xy[z, 0]) ** 2 + (xy[u, 1] - xy[z, 1]) ** 2
                        dv = (xy[v, 0] - xy[z, 0]) ** 2 + (xy[v, 1] - xy[z, 1]) ** 2
                        if abs(du - dv) <= 2e-3 * max(du, dv):
                            key = 0.0
    _hold(xy, tri, reg, hv, marea, vseg, apex, segu, segv)
    return key


@njit(**_JIT)
def _apex_of(u1, v1, u2, v2):
    """The shared end of segments u1-v1 and u2-v2, or -1."""
    z = -1
    if u1 == u2 or u1 == v2:
        z = u1
    elif v1 == u2 or v1 == v2:
        z = v1
    return z


@njit(**_JIT)
def _new_point(xy, tri, t, offk):
    """The off-centre of triangle t when nearer its shortest edge than the circumcentre, else the circumcentre."""
    a = tri[3 * t]
    b = tri[3 * t + 1]
    c = tri[3 * t + 2]
    la = (xy[b, 0] - xy[c, 0]) ** 2 + (xy[b, 1] - xy[c, 1]) ** 2
    lb = (xy[c, 0] - xy[a, 0]) ** 2 + (xy[c, 1] - xy[a, 1]) ** 2
    lc = (xy[a, 0] - xy[b, 0]) ** 2 + (xy[a, 1] - xy[b, 1]) ** 2
    if la <= lb and la <= lc:
        o, p, q = b, c, a
    elif lb <= lc:
        o, p, q = c, a, b
    else:
        o, p, q = a, b, c
    # circumcentre relative to o (shortest edge o -> p, apex q)
    dx = xy[p, 0] - xy[o, 0]
    dy = xy[p, 1] - xy[o, 1]
    ex = xy[q, 0] - xy[o, 0]
    ey = xy[q, 1] - xy[o, 1]
    d = 2.0 * (dx * ey - dy * ex)
    dd = dx * dx + dy * dy
    ee = ex * ex + ey * ey
    ccx = (ey * dd - dy * ee) / d
    ccy = (dx * ee - ex * dd) / d
    if offk > 0.0:
        # off-centre: on the bisector of o -> p, height offk |op| (toward the apex side)
        ox = 0.5 * dx - offk * dy
        oy = 0.5 * dy + offk * dx
        if ox * ox + oy * oy < ccx * ccx + ccy * ccy:
            ccx = ox
            ccy = oy
    _hold(xy, tri)
    return xy[o, 0] + ccx, xy[o, 1] + ccy


@njit(**_JIT)
def _in_lens(ux, uy, vx, vy, wx, wy, lens2):
    """Does w lie in the diametral lens of u-v: angle u-w-v obtuse and, when lens2 = cos^2(2 theta) > 0, at
    least 180 - 2 theta degrees (lens2 = 0: the whole diametral circle)?"""
    dot = (ux - wx) * (vx - wx) + (uy - wy) * (vy - wy)
    return dot < 0.0 and dot * dot >= lens2 * ((ux - wx) ** 2 + (uy - wy) ** 2) * ((vx - wx) ** 2 + (vy - wy) ** 2)


@njit(**_JIT)
def _encroached(xy, tri, half, reg, e, both, lens2):
    """Does the apex of a triangle beside segment edge e lie in its diametral lens (``_in_lens``)?

    Only in-domain triangles count unless ``both`` (conforming Delaunay: a vertex in a hole or outside
    encroaches as well).
    """
    u = tri[e]
    v = tri[_nxt(e)]
    out = False
    for f in (np.int64(e), np.int64(half[e])):
        w = tri[_prv(f)]
        if (w >= 0 and (both or reg[f // 3] >= 0)
                and _in_lens(xy[u, 0], xy[u, 1], xy[v, 0], xy[v, 1], xy[w, 0], xy[w, 1], lens2)):
            out = True
    _hold(xy, tri, half, reg)
    return out


# -- insertion at a known place ------------------------------------------------------------------


@njit(**_JIT)
def _split_point(xy, u, v, s, shell, segu, segv, n0):
    """Where to split the piece u-v of input segment s: a power of two from a small-angle end, else the middle."""
    A = segu[s]
    B = segv[s]
    ax = xy[A, 0]
    ay = xy[A, 1]
    bx = xy[B, 0] - ax
    by = xy[B, 1] - ay
    L2 = bx * bx + by * by
    tu = ((xy[u, 0] - ax) * bx + (xy[u, 1] - ay) * by) / L2
    tv = ((xy[v, 0] - ax) * bx + (xy[v, 1] - ay) * by) / L2
    au = u < n0 and shell[u]
    av = v < n0 and shell[v]
    t = 0.5 * (tu + tv)
    if au != av:
        L = abs(tv - tu) * math.sqrt(L2)
        f = 2.0 ** math.floor(math.log2(2.0 * L / 3.0)) / math.sqrt(L2)
        if au:
            t = tu + (f if tv > tu else -f)
        else:
            t = tv + (f if tu > tv else -f)
    _hold(xy, shell, segu, segv)
    return ax + t * bx, ay + t * by


# -- the kernel -----------------------------------------------------------------------------------

# counters in RefineReport.work
WORK = ("pops", "stale_pops", "walk_steps", "cavity_triangles", "flips", "rejected_crossing",
        "rejected_encroaching", "segment_splits", "triangle_splits", "heap_peak", "kernel_calls", "left_unsplit")
# the kernel's state between calls: queue counts, mesh counts, the point whose star is pending, and,
# when it stops for room, the sizes it needs
(_NH, _NQ, _NPTS, _NT, _STAMP, _PENDING, _FAILS, _ITERS, _NEED_PTS, _NEED_TRI, _NEED_HEAP, _NEED_SEGQ, _NL,
 _NEED_STACK, _PAUSE_AT) = range(15)
_NWORK = len(WORK)


@njit(**_JIT)
def _seed(xy, tri, half, cons, reg, hv, vseg, seeds, marea, b2, apex, segu, segv, n0, hkey, hrow, lrow, segq, st,
          split, both, lens2):
    """Queue the encroached segments (when ``split``) and the bad triangles among ``seeds`` (room: one row per
    edge / seed)."""
    nh = st[_NH]
    nq = st[_NQ]
    nl = st[_NL]
    nt = st[_NT]
    for e in range(3 * nt if split else 0):
        if (cons[e] != 0 and e < half[e] and (both or reg[e // 3] >= 0 or reg[half[e] // 3] >= 0)
                and _encroached(xy, tri, half, reg, e, both, lens2)):
            segq[nq, 0] = tri[e]
            segq[nq, 1] = tri[_nxt(e)]
            nq += 1
    for i in range(seeds.shape[0]):
        t = seeds[i]
        k = _badness(xy, tri, reg, hv, marea, t, b2, vseg, apex, segu, segv, n0)
        if k >= _SIZE_KEY:
            nl = _stack_push(lrow, nl, t, tri[3 * t], tri[3 * t + 1], tri[3 * t + 2])
        elif k > 0.0:
            nh = _heap_push(hkey, hrow, nh, k, t, tri[3 * t], tri[3 * t + 1], tri[3 * t + 2])
    st[_NH] = nh
    st[_NQ] = nq
    st[_NL] = nl


@njit(**_JIT)
def _refine_loop(xy, tri, half, cons, vh, reg, hv, vseg, mark, stk, hkey, hrow, lrow, segq, found, st, work, marea, b2,
                 offk, apex, segu, segv, n0, max_points, shell, split, both, lens2):
    """Split encroached segments and bad triangles until none is left (sizes known so far).

    ``split`` False (no Steiner points on segments): a bad triangle whose new point would cross or
    encroach a segment is left as it is.  ``both``: conforming Delaunay (encroachment from either side,
    the mesh outside kept Delaunay too).

    No array is reassigned here (numba would pay reference counts on every iteration for it): when one
    is too small the kernel stops with _ROOM and the sizes it needs in st, the caller grows the arrays
    and calls again; the state (queues, counts, a pending star) lives in st and the arrays.
    """
    nh = st[_NH]
    nq = st[_NQ]
    nl = st[_NL]
    npts = st[_NPTS]
    nt = st[_NT]
    stamp = st[_STAMP]
    pending = st[_PENDING]
    fails = st[_FAILS]
    iters = st[_ITERS]
    status = _DONE
    work[10] += 1
    while True:
        if pending < 0:
            if nq == 0 and nh == 0 and nl == 0:
                break
            iters += 1
            if iters > 64 * npts + 100000:
                status = _STUCK
                break
            if npts >= max_points:
                status = _TOO_MANY
                break
            if npts >= st[_PAUSE_AT]:
                status = _PAUSE
                break
            # room for one more point, two more triangles, a requeue and the segments of a rejection
            if (npts + 1 > xy.shape[0] or 3 * (nt + 2) > tri.shape[0] or nt + 2 > reg.shape[0]
                    or nh + 1 > hkey.shape[0] or nl + 1 > lrow.shape[0] or nq + found.shape[0] > segq.shape[0]):
                st[_NEED_PTS] = npts + 1
                st[_NEED_TRI] = nt + 2
                st[_NEED_HEAP] = nh + 1
                st[_NEED_STACK] = nl + 1
                st[_NEED_SEGQ] = nq + found.shape[0]
                status = _ROOM
                break
            p = npts
            if nq > 0:
                nq -= 1
                u = segq[nq, 0]
                v = segq[nq, 1]
                e = _find_edge(tri, half, vh, u, v)
                if e < 0 or cons[e] == 0:
                    continue
                s = cons[e] - 1
                px, py = _split_point(xy, u, v, s, shell, segu, segv, n0)
                if (px == xy[u, 0] and py == xy[u, 1]) or (px == xy[v, 0] and py == xy[v, 1]):
                    fails += 1  # a piece too short for floating point to split
                    if fails > 1000:
                        status = _STUCK
                        break
                    continue
                if reg[e // 3] < 0:
                    e = half[e]
                i_where = e
                i_on_edge = True
                i_seg = s
                work[7] += 1
            else:
                if nh > 0:  # quality-bad ones first, worst first
                    t = hrow[0, 0]
                    a = hrow[0, 1]
                    b = hrow[0, 2]
                    c = hrow[0, 3]
                    nh = _heap_pop(hkey, hrow, nh)
                else:  # then size-bad ones, newest first: next to the last point, in cache
                    nl -= 1
                    t = lrow[nl, 0]
                    a = lrow[nl, 1]
                    b = lrow[nl, 2]
                    c = lrow[nl, 3]
                work[0] += 1
                if tri[3 * t] != a or tri[3 * t + 1] != b or tri[3 * t + 2] != c:
                    work[1] += 1
                    continue  # gone since it was queued
                key = _badness(xy, tri, reg, hv, marea, t, b2, vseg, apex, segu, segv, n0)
                if key <= 0.0:
                    continue
                px, py = _new_point(xy, tri, t, offk)
                # locate p: a straight walk from t's centroid that stops at segments (written out here for
                # the reason the cavity search is).  kind 0 = strictly inside triangle where; 1 = on the
                # non-segment edge where; 2 = equal to a vertex; 3 = across (or on) the segment edge where;
                # 4 = lost (step limit)
                tw = t
                gx = (xy[a, 0] + xy[b, 0] + xy[c, 0]) / 3.0
                gy = (xy[a, 1] + xy[b, 1] + xy[c, 1]) / 3.0
                kind = 4
                where = -1
                steps = 0
                while steps < 100000:
                    steps += 1
                    e0 = 3 * tw
                    exit_e = -1
                    fallback = -1
                    zero = -1
                    nzero = 0
                    for j in range(3):
                        ew = e0 + j
                        aw = tri[ew]
                        bw = tri[_nxt(ew)]
                        o = orient2d(xy[aw, 0], xy[aw, 1], xy[bw, 0], xy[bw, 1], px, py)
                        if o < 0.0:
                            if fallback < 0:
                                fallback = ew
                            oa = orient2d(gx, gy, px, py, xy[aw, 0], xy[aw, 1])
                            ob = orient2d(gx, gy, px, py, xy[bw, 0], xy[bw, 1])
                            if exit_e < 0 and ((oa >= 0.0 and ob <= 0.0) or (oa <= 0.0 and ob >= 0.0)):
                                exit_e = ew
                        elif o == 0.0:
                            zero = ew
                            nzero += 1
                    if exit_e < 0:
                        exit_e = fallback
                    if exit_e >= 0:
                        if cons[exit_e] != 0:
                            kind = 3
                            where = exit_e
                            break
                        tw = half[exit_e] // 3
                        if tri[3 * tw] < 0 or tri[3 * tw + 1] < 0 or tri[3 * tw + 2] < 0:
                            break
                        continue
                    if nzero >= 2:
                        for j in range(3):
                            q = tri[e0 + j]
                            if xy[q, 0] == px and xy[q, 1] == py:
                                kind = 2
                                where = q
                        break
                    if nzero == 1:
                        kind = 3 if cons[zero] != 0 else 1
                        where = zero
                        break
                    kind = 0
                    where = tw
                    break
                work[2] += steps
                if kind == 2 or kind == 4:
                    # on a vertex already, or the walk found no way: the triangle is left (report.below_bound)
                    continue
                k = 0
                if kind == 3:  # across (or on) a segment: split it instead
                    found[0] = where
                    k = 1
                    work[5] += 1
                else:
                    stamp += 1
                    t2 = -1 if kind == 0 else half[where] // 3
                    # the cavity (triangles whose circumcircle holds p, depth first from the one or two that
                    # contain it): the segments on its boundary that p encroaches go to found (at most its
                    # length; more are found when the triangle is tried again).  Written out here, not as a
                    # helper: a helper calling incircle pays reference counts on its arrays (12% of the time).
                    t1 = where if kind == 0 else where // 3
                    top = 0
                    mark[t1] = stamp
                    stk[top] = t1
                    top += 1
                    if t2 >= 0 and mark[t2] != stamp:
                        mark[t2] = stamp
                        stk[top] = t2
                        top += 1
                    visited = 0
                    while top > 0:
                        top -= 1
                        tc = stk[top]
                        visited += 1
                        for j in range(3):
                            ec = 3 * tc + j
                            uc = tri[ec]
                            vc = tri[_nxt(ec)]
                            if cons[ec] != 0:
                                if k < found.shape[0] and _in_lens(xy[uc, 0], xy[uc, 1], xy[vc, 0], xy[vc, 1],
                                                                   px, py, lens2):
                                    found[k] = ec
                                    k += 1
                                continue
                            sc = half[ec] // 3
                            if mark[sc] == stamp or reg[sc] < 0:
                                continue
                            ac = tri[3 * sc]
                            bc = tri[3 * sc + 1]
                            cc = tri[3 * sc + 2]
                            if incircle(xy[ac, 0], xy[ac, 1], xy[bc, 0], xy[bc, 1], xy[cc, 0], xy[cc, 1], px, py) > 0.0:
                                mark[sc] = stamp
                                stk[top] = sc  # each triangle once: stk holds one entry per triangle
                                top += 1
                    work[3] += visited
                    if k > 0:
                        work[6] += 1
                if k > 0 and not split:  # no Steiner points on segments: the triangle stays as it is
                    work[11] += 1
                    continue
                if k > 0:  # rejected: split the segments, try the triangle again after them
                    for i in range(k):
                        segq[nq, 0] = tri[found[i]]
                        segq[nq, 1] = tri[_nxt(found[i])]
                        nq += 1
                    if key >= _SIZE_KEY:
                        nl = _stack_push(lrow, nl, t, a, b, c)
                    else:
                        nh = _heap_push(hkey, hrow, nh, key, t, a, b, c)
                    continue
                i_where = where
                i_on_edge = kind == 1
                i_seg = -1
                work[8] += 1
            # insert p strictly inside triangle i_where or on edge i_where (i_on_edge), then Lawson flips from
            # the edges opposite p, never across a segment nor, unless conforming, outside the domain (the
            # mesh there is read only for conforming Delaunay).  New triangles take the region of the one
            # they split.  (Written out for the reason the cavity search is.)
            xy[p, 0] = px
            xy[p, 1] = py
            vseg[p] = i_seg
            if i_on_edge:
                i_e = i_where
                i_t = i_e // 3
                i_f = half[i_e]
                i_s = i_f // 3
                i_c_e = cons[i_e]
                i_c_a = cons[_nxt(i_e)]
                i_c_b = cons[_prv(i_e)]
                i_c_c = cons[_nxt(i_f)]
                i_c_d = cons[_prv(i_f)]
                i_top = _split_edge(tri, half, i_e, p, nt, stk)
                i_n1 = nt
                i_n2 = nt + 1
                cons[3 * i_t] = i_c_e
                cons[3 * i_t + 1] = i_c_a
                cons[3 * i_t + 2] = 0
                cons[3 * i_s] = i_c_e
                cons[3 * i_s + 1] = i_c_c
                cons[3 * i_s + 2] = 0
                cons[3 * i_n1] = i_c_e
                cons[3 * i_n1 + 1] = 0
                cons[3 * i_n1 + 2] = i_c_b
                cons[3 * i_n2] = i_c_e
                cons[3 * i_n2 + 1] = 0
                cons[3 * i_n2 + 2] = i_c_d
                reg[i_n1] = reg[i_t]
                reg[i_n2] = reg[i_s]
                i_r3 = i_s
            else:
                i_t = i_where
                i_e0 = 3 * i_t
                i_c_1 = cons[i_e0 + 1]
                i_c_2 = cons[i_e0 + 2]
                i_top = _split_triangle(tri, half, i_t, p, nt, stk)
                cons[i_e0 + 1] = 0
                cons[i_e0 + 2] = 0
                cons[3 * nt] = i_c_1
                cons[3 * nt + 1] = 0
                cons[3 * nt + 2] = 0
                cons[3 * nt + 3] = i_c_2
                cons[3 * nt + 4] = 0
                cons[3 * nt + 5] = 0
                reg[nt] = reg[i_t]
                reg[nt + 1] = reg[i_t]
                i_r3 = -1
            for i_r in (i_t, nt, nt + 1, i_r3):
                if i_r < 0:
                    continue
                for i_j in range(3):
                    i_v = tri[3 * i_r + i_j]
                    if i_v >= 0:
                        vh[i_v] = 3 * i_r + i_j
            i_flips = 0
            while i_top > 0:
                i_top -= 1
                i_a = stk[i_top]  # i_v1 -> i_v2, apex p
                if cons[i_a] != 0 or (reg[i_a // 3] < 0 and not both):
                    continue
                i_b = half[i_a]  # i_v2 -> i_v1, apex i_d
                i_v1 = tri[i_a]
                i_v2 = tri[_nxt(i_a)]
                i_d = tri[_prv(i_b)]
                if i_v1 < 0 or i_v2 < 0 or i_d < 0:
                    continue
                if incircle(xy[i_v2, 0], xy[i_v2, 1], xy[i_v1, 0], xy[i_v1, 1], xy[i_d, 0], xy[i_d, 1], px, py) <= 0.0:
                    continue
                # the flip: triangle of i_a becomes (i_d, i_v2, p), that of i_b (p, i_v1, i_d)
                i_an = _nxt(i_a)
                i_ap = _prv(i_a)
                i_bn = _nxt(i_b)
                i_bp = _prv(i_b)
                i_hap = half[i_ap]
                i_hbp = half[i_bp]
                i_ca = cons[i_bp]
                i_cb = cons[i_ap]
                tri[i_a] = i_d
                tri[i_b] = p
                half[i_a] = i_hbp
                half[i_hbp] = i_a
                half[i_b] = i_hap
                half[i_hap] = i_b
                half[i_ap] = i_bp
                half[i_bp] = i_ap
                cons[i_a] = i_ca
                cons[i_b] = i_cb
                cons[i_ap] = 0
                cons[i_bp] = 0
                vh[i_v1] = i_bn
                vh[i_v2] = i_an
                vh[p] = i_ap
                vh[i_d] = i_bp
                stk[i_top] = i_a  # i_d -> i_v2 and i_v1 -> i_d are now opposite p
                stk[i_top + 1] = i_bn
                i_top += 2
                i_flips += 1
            work[4] += i_flips
            npts += 1
            nt += 2
            pending = p
        # the star of the new point: queue its bad triangles, check the segments it faces
        e0 = vh[pending]
        e = e0
        ns = 0
        while True:
            stk[ns] = e
            ns += 1
            e = half[_prv(e)]
            if e == e0:
                break
        if nh + ns > hkey.shape[0] or nl + ns > lrow.shape[0] or nq + 3 * ns > segq.shape[0]:
            st[_NEED_PTS] = npts
            st[_NEED_TRI] = nt
            st[_NEED_HEAP] = nh + ns
            st[_NEED_STACK] = nl + ns
            st[_NEED_SEGQ] = nq + 3 * ns
            status = _ROOM
            break
        for i in range(ns):
            e = stk[i]
            t = e // 3
            if reg[t] >= 0:
                hv[t] = np.inf  # changed (split or flipped): its size is evaluated again between rounds
                k = _badness(xy, tri, reg, hv, marea, t, b2, vseg, apex, segu, segv, n0)
                if k >= _SIZE_KEY:
                    nl = _stack_push(lrow, nl, t, tri[3 * t], tri[3 * t + 1], tri[3 * t + 2])
                elif k > 0.0:
                    nh = _heap_push(hkey, hrow, nh, k, t, tri[3 * t], tri[3 * t + 1], tri[3 * t + 2])
            elif not both:
                continue
            for f in (e, _nxt(e), _prv(e)):
                if split and cons[f] != 0 and _encroached(xy, tri, half, reg, f, both, lens2):
                    segq[nq, 0] = tri[f]
                    segq[nq, 1] = tri[_nxt(f)]
                    nq += 1
        pending = -1
        work[9] = max(work[9], nh + nl)
    st[_NH] = nh
    st[_NQ] = nq
    st[_NL] = nl
    st[_NPTS] = npts
    st[_NT] = nt
    st[_STAMP] = stamp
    st[_PENDING] = pending
    st[_FAILS] = fails
    st[_ITERS] = iters
    return status


@njit(**_JIT)
def _grown(size, need):
    """A new capacity for ``need`` rows: times 4, since each growth costs a kernel call."""
    return size if need <= size else max(need, 4 * size)


@njit(**_JIT)
def _rows(a, rows):
    """1D a with exactly ``rows`` entries (a copy; new entries left as they come: the kernel writes a new
    triangle's or point's entries before it reads them)."""
    if rows == a.shape[0]:
        return a
    b = np.empty(rows, dtype=a.dtype)
    for i in range(min(rows, a.shape[0])):
        b[i] = a[i]
    return b


@njit(**_JIT)
def _rows_filled(a, rows, fill):
    """``_rows`` with the new entries set to ``fill``."""
    if rows == a.shape[0]:
        return a
    b = np.full(rows, fill, dtype=a.dtype)
    for i in range(min(rows, a.shape[0])):
        b[i] = a[i]
    return b


@njit(**_JIT)
def _rows2(a, rows):
    """``_rows`` for a 2D array."""
    if rows == a.shape[0]:
        return a
    b = np.empty((rows, a.shape[1]), dtype=a.dtype)
    for i in range(min(rows, a.shape[0])):
        for j in range(a.shape[1]):
            b[i, j] = a[i, j]
    return b


@njit(**_JIT)
def _grow_queues(hkey, hrow, lrow, segq, nseeds, nt, nq, nfound):
    """The queues with room for a round's seeds: a heap and a stack row each, a segment per edge."""
    hkey = _rows(hkey, _grown(hkey.shape[0], nseeds + 1))
    hrow = _rows2(hrow, hkey.shape[0])
    lrow = _rows2(lrow, _grown(lrow.shape[0], nseeds + 1))
    segq = _rows2(segq, _grown(segq.shape[0], 3 * nt + nq + nfound))
    return hkey, hrow, lrow, segq


@njit(**_JIT)
def _grow_state(xy, vh, vseg, tri, half, cons, reg, hv, mark, stk, hkey, hrow, lrow, segq, st):
    """The kernel's arrays grown to the sizes it asked for when it stopped with _ROOM (``st``)."""
    cp = _grown(xy.shape[0], st[_NEED_PTS])
    xy = _rows2(xy, cp)
    vh = _rows_filled(vh, cp, -1)
    vseg = _rows_filled(vseg, cp, -1)
    ct = _grown(reg.shape[0], st[_NEED_TRI])
    tri = _rows(tri, 3 * ct)
    half = _rows(half, 3 * ct)
    cons = _rows(cons, 3 * ct)
    reg = _rows_filled(reg, ct, -1)
    hv = _rows_filled(hv, ct, np.inf)
    mark = _rows_filled(mark, ct, 0)
    if stk.shape[0] < ct + 16:
        stk = np.empty(ct + 16, dtype=np.int64)
    hkey = _rows(hkey, _grown(hkey.shape[0], st[_NEED_HEAP]))
    hrow = _rows2(hrow, hkey.shape[0])
    lrow = _rows2(lrow, _grown(lrow.shape[0], st[_NEED_STACK]))
    segq = _rows2(segq, _grown(segq.shape[0], st[_NEED_SEGQ]))
    return xy, vh, vseg, tri, half, cons, reg, hv, mark, stk, hkey, hrow, lrow, segq


# -- the report -----------------------------------------------------------------------------------


@dataclass
class RefineReport:
    """What ``refine`` did: counts, the bounds used, and the triangles left with an angle below the bound.

    - ``input_points``, ``added_points``: mesh nodes from the input / inserted;
    - ``rounds``: kernel rounds (size field evaluated between them);
    - ``rejected``: candidate points rejected for encroaching or crossing a segment;
    - ``min_angle``: the smallest angle in the mesh (degrees);
    - ``small_angle_vertices``: mesh nodes of input vertices where segments meet below 90 degrees;
    - ``below_bound``: triangles whose smallest angle is below the bound (those next to small input angles);
    - ``seconds``: wall time;
    - ``over_area``: triangles over their area bound (only with ``split_boundary=False``, next to segments);
    - ``conforming_splits``: segment pieces split because they were not Delaunay edges (``conforming``);
    - ``work``: the kernel's counters (``WORK``: heap pops, stale ones, walk steps, cavity triangles
      visited, flips, rejections, splits, the heap's peak size).
    """

    input_points: int
    added_points: int
    rounds: int
    rejected: int
    min_angle: float
    small_angle_vertices: np.ndarray
    below_bound: np.ndarray
    seconds: float
    work: dict = None
    over_area: np.ndarray = None
    conforming_splits: int = 0

    def summary(self) -> list:
        out = [(f"{self.added_points:,} points added to {self.input_points:,} in {self.rounds} rounds "
                f"({self.seconds:.2f} s); smallest angle {self.min_angle:.2f} degrees.")]
        left = self.work.get("left_unsplit", 0) if self.work else 0
        if len(self.below_bound) and left:
            out.append(f"{len(self.below_bound):,} triangles keep an angle below the bound: next to small input "
                       "angles, or next to segments that split_boundary=False keeps whole.")
        elif len(self.below_bound):
            out.append(f"{len(self.below_bound):,} triangles keep an angle below the bound next to small input "
                       "angles, which no refinement can remove.")
        if self.over_area is not None and len(self.over_area):
            out.append(f"{len(self.over_area):,} triangles stay over the area bound next to segments that "
                       "split_boundary=False keeps whole.")
        return out


# -- the Python layer -----------------------------------------------------------------------------


@njit(**_JIT)
def _angles(P, T):
    """Cosine of the smallest angle (the one opposite the shortest edge) and area of each triangle."""
    cos = np.empty(T.shape[0])
    area = np.empty(T.shape[0])
    for i in range(T.shape[0]):
        a = T[i, 0]
        b = T[i, 1]
        c = T[i, 2]
        la = (P[b, 0] - P[c, 0]) ** 2 + (P[b, 1] - P[c, 1]) ** 2
        lb = (P[c, 0] - P[a, 0]) ** 2 + (P[c, 1] - P[a, 1]) ** 2
        lc = (P[a, 0] - P[b, 0]) ** 2 + (P[a, 1] - P[b, 1]) ** 2
        if la <= lb and la <= lc:
            p, q, r = a, b, c
        elif lb <= lc:
            p, q, r = b, c, a
        else:
            p, q, r = c, a, b
        ux = P[q, 0] - P[p, 0]
        uy = P[q, 1] - P[p, 1]
        vx = P[r, 0] - P[p, 0]
        vy = P[r, 1] - P[p, 1]
        cos[i] = (ux * vx + uy * vy) / math.sqrt((ux * ux + uy * uy) * (vx * vx + vy * vy))
        area[i] = 0.5 * (ux * vy - uy * vx)
    return cos, area


@njit(**_JIT)
def _extract(tri, reg, nt, npts, rank, n):
    """The kept triangles (region >= 0) renumbered: input nodes first in input order, then new points.

    Returns (kept kernel vertices in output order, kernel vertex -> node (-1 if unused), triangles, their
    region rows).
    """
    m = 0
    for t in range(nt):
        if reg[t] >= 0:
            m += 1
    used = np.zeros(npts, dtype=np.bool_)
    for t in range(nt):
        if reg[t] >= 0:
            for j in range(3):
                used[tri[3 * t + j]] = True
    node = np.full(npts, -1, dtype=np.int64)
    kept = np.empty(npts, dtype=np.int64)
    k = 0
    for i in range(n):
        v = rank[i]
        if used[v] and node[v] < 0:
            node[v] = k
            kept[k] = v
            k += 1
    for v in range(n, npts):
        if used[v]:
            node[v] = k
            kept[k] = v
            k += 1
    tris = np.empty((m, 3), dtype=np.int64)
    rg = np.empty(m, dtype=np.int64)
    m = 0
    for t in range(nt):
        if reg[t] >= 0:
            for j in range(3):
                tris[m, j] = node[tri[3 * t + j]]
            rg[m] = reg[t]
            m += 1
    return kept[:k], node, tris, rg


@njit(**_JIT)
def _segment_pieces(xy, tri, half, cons, reg, nt, ends):
    """The segment pieces bordering a kept triangle, each once, running the way their segment does:
    (a, b, segment, position of the piece along its segment)."""
    m = 0
    for e in range(3 * nt):
        if cons[e] > 0 and e < half[e] and (reg[e // 3] >= 0 or reg[half[e] // 3] >= 0):
            m += 1
    a = np.empty(m, dtype=np.int64)
    b = np.empty(m, dtype=np.int64)
    s = np.empty(m, dtype=np.int64)
    pos = np.empty(m)
    m = 0
    for e in range(3 * nt):
        if cons[e] > 0 and e < half[e] and (reg[e // 3] >= 0 or reg[half[e] // 3] >= 0):
            k = cons[e] - 1
            u = tri[e]
            v = tri[_nxt(e)]
            dx = ends[k, 2] - ends[k, 0]
            dy = ends[k, 3] - ends[k, 1]
            tu = (xy[u, 0] - ends[k, 0]) * dx + (xy[u, 1] - ends[k, 1]) * dy
            tv = (xy[v, 0] - ends[k, 0]) * dx + (xy[v, 1] - ends[k, 1]) * dy
            if tv < tu:
                u, v = v, u
                tu = tv
            a[m] = u
            b[m] = v
            s[m] = k
            pos[m] = tu
            m += 1
    return a, b, s, pos


@njit(**_JIT)
def _point_entities(N, tris, tri_entity, lines, line_entity):
    """(dim, entity) per node: (1, least marker of its lines) on segments, else (2, its triangles' entity)."""
    pe = np.full((N, 2), -1, dtype=np.int32)
    for i in range(tris.shape[0]):
        for j in range(3):
            pe[tris[i, j], 0] = 2
            pe[tris[i, j], 1] = tri_entity[i]
    for i in range(lines.shape[0]):
        for j in range(2):
            v = lines[i, j]
            if pe[v, 0] != 1 or line_entity[i] < pe[v, 1]:
                pe[v, 0] = 1
                pe[v, 1] = line_entity[i]
    return pe


@njit(**_JIT)
def _apices_and_shells(pts, segs, kv, nk):
    """Input points where two segments meet at less than 90 degrees (``apex_in``, input ids), the same as kernel
    vertex flags (``apex``), and the kernel vertices that end two or more segments (``shell``: concentric shell
    splitting starts from them).  One pass over the segment ends, sorted by direction around each point."""
    n = pts.shape[0]
    ns = segs.shape[0]
    deg = np.zeros(n + 1, dtype=np.int64)
    for i in range(ns):
        deg[segs[i, 0] + 1] += 1
        deg[segs[i, 1] + 1] += 1
    for v in range(n):
        deg[v + 1] += deg[v]
    fill = deg[:n].copy()
    ang = np.empty(2 * ns)
    for i in range(ns):
        for j in range(2):
            v = segs[i, j]
            w = segs[i, 1 - j]
            ang[fill[v]] = math.atan2(pts[w, 1] - pts[v, 1], pts[w, 0] - pts[v, 0])
            fill[v] += 1
    apex_in = np.zeros(n, dtype=np.bool_)
    right = math.pi / 2 - 1e-12
    for v in range(n):
        lo = deg[v]
        hi = deg[v + 1]
        if hi - lo < 2:
            continue
        if hi - lo == 2:  # the usual boundary vertex: two gaps, no sort
            g = abs(ang[lo + 1] - ang[lo])
            apex_in[v] = g < right or 2 * math.pi - g < right
            continue
        a = np.sort(ang[lo:hi])
        small = a[0] + 2 * math.pi - a[-1] < right  # the wrap-around gap
        for k in range(1, hi - lo):
            if a[k] - a[k - 1] < right:
                small = True
        apex_in[v] = small
    apex = np.zeros(nk, dtype=np.bool_)
    shell = np.zeros(nk, dtype=np.bool_)
    for i in range(ns):
        for j in range(2):
            v = segs[i, j]
            apex[kv[i, j]] = apex_in[v]
            shell[kv[i, j]] = deg[v + 1] - deg[v] >= 2
    return apex_in, apex, shell


@njit(**_JIT)
def _prepare(xy, tri, half, cons, nt, npts, kv, alive, region, pts, segs, regions, max_area, max_points):
    """The refinement kernel's state from the CDT's arrays: regions per triangle (R for none, -1 outside),
    area bounds per region (``max_area`` <= 0: none), vertex handles, small-angle apices and shell flags,
    and every array sized with room (from the area bound when there is one: about 1.7 triangles per
    bound's worth of area).  Returns the arrays ``_seed`` and ``_refine_loop`` take, the in-domain
    triangles (the first round's seeds), whether an area bound applies and the points it asks for."""
    n = pts.shape[0]
    R = regions.shape[0]
    marea = np.zeros(R + 1)
    for r in range(R):
        if regions[r, 3] > 0.0:
            marea[r] = regions[r, 3]
    bounded = False
    for r in range(R + 1):
        if max_area > 0.0:
            marea[r] = min(marea[r], max_area) if marea[r] > 0.0 else max_area
        bounded = bounded or marea[r] > 0.0
    cap_t = 2 * nt + 16
    if bounded:
        est = 0.0
        for t in range(nt):
            ma = marea[region[t] if region[t] >= 0 else R]
            if alive[t] and ma > 0.0:
                a = tri[3 * t]
                b = tri[3 * t + 1]
                c = tri[3 * t + 2]
                area = 0.5 * abs((xy[b, 0] - xy[a, 0]) * (xy[c, 1] - xy[a, 1])
                                 - (xy[c, 0] - xy[a, 0]) * (xy[b, 1] - xy[a, 1]))
                est += area / ma
        cap_t = int(min(max(cap_t, 1.7 * est), 2 * max_points + 16))
    cap_p = max(2 * xy.shape[0] + 16, cap_t // 2 + n + 16)
    reg = np.full(cap_t, -1, dtype=np.int64)
    nseeds = 0
    for t in range(nt):
        if alive[t]:
            reg[t] = region[t] if region[t] >= 0 else R
            nseeds += 1
    seeds = np.empty(nseeds, dtype=np.int64)
    nseeds = 0
    for t in range(nt):
        if alive[t]:
            seeds[nseeds] = t
            nseeds += 1
    vh = np.full(cap_p, -1, dtype=np.int32)
    for e in range(3 * nt):
        if tri[e] >= 0:
            vh[tri[e]] = e
    apex_in, apex, shell = _apices_and_shells(pts, segs, kv, np.int64(n))
    segu = kv[:, 0].copy()
    segv = kv[:, 1].copy()
    st = np.zeros(15, dtype=np.int64)
    st[_NPTS] = npts
    st[_PAUSE_AT] = np.int64(1) << 62  # no pause unless the caller sets one
    st[_NT] = nt
    st[_PENDING] = -1
    return (_rows2(xy, cap_p), _rows(tri, 3 * cap_t), _rows(half, 3 * cap_t), _rows(cons, 3 * cap_t), vh, reg,
            np.full(cap_t, np.inf), np.full(cap_p, -1, dtype=np.int64), np.zeros(cap_t, dtype=np.int64),
            np.empty(cap_t + 16, dtype=np.int64), np.zeros(cap_t), np.zeros((cap_t, 4), dtype=np.int64),
            np.zeros((cap_t, 4), dtype=np.int64), np.zeros((3 * cap_t, 2), dtype=np.int64),
            np.empty(16, dtype=np.int64), st, np.zeros(_NWORK, dtype=np.int64), marea, apex_in, apex, shell,
            segu, segv, seeds, bounded, max(cap_t // 2, 1))


@njit(**_JIT)
def _entity_ids(attr):
    """``tri.assemble.entity_ids`` in a kernel: the attribute itself when every one is whole (and below 2^31
    in magnitude), else its rank among the distinct values."""
    m = attr.shape[0]
    out = np.empty(m, dtype=np.int32)
    whole = True
    for i in range(m):
        if not (np.floor(attr[i]) == attr[i] and abs(attr[i]) < 2.0 ** 31):
            whole = False
    if whole:
        for i in range(m):
            out[i] = np.int32(attr[i])
        return out
    values = np.sort(attr)
    k = 0
    for i in range(m):  # the distinct values, in order
        if i == 0 or values[i] != values[k - 1]:
            values[k] = values[i]
            k += 1
    distinct = values[:k]
    for i in range(m):
        out[i] = np.searchsorted(distinct, attr[i])
    return out


@njit(**_JIT)
def _finish(xy, tri, half, cons, reg, nt, npts, rank, pts, segs, markers, regions, marea, apex_in, cos_bound):
    """The result's arrays from the kernel's: nodes (input order, then new points, as (k, 3)), triangles and
    their entity and region attribute, lines ordered by segment and along it with their markers, node
    classification, and for the report the input nodes kept, the largest cosine of a smallest angle, the
    triangles whose smallest angle's cosine exceeds ``cos_bound``, those over their area bound, and the
    nodes of small-angle apices."""
    n = pts.shape[0]
    kept, node, tris, rg = _extract(tri, reg, np.int64(nt), np.int64(npts), rank, np.int64(n))
    k = kept.shape[0]
    points = np.zeros((k, 3))
    n_in = 0
    for i in range(k):
        points[i, 0] = xy[kept[i], 0]
        points[i, 1] = xy[kept[i], 1]
        if kept[i] < n:
            n_in += 1
    ns = segs.shape[0]
    ends = np.empty((ns, 4))
    for s in range(ns):
        for j in range(2):
            ends[s, 2 * j] = pts[segs[s, j], 0]
            ends[s, 2 * j + 1] = pts[segs[s, j], 1]
    a, b, sid, pos = _segment_pieces(xy, tri, half, cons, reg, np.int64(nt), ends)
    # by segment, then along it: a stable sort by position, then a stable counting sort by segment
    by_pos = np.argsort(pos, kind="mergesort")
    count = np.zeros(ns + 1, dtype=np.int64)
    for i in range(sid.shape[0]):
        count[sid[i] + 1] += 1
    for s in range(ns):
        count[s + 1] += count[s]
    m = sid.shape[0]
    lines = np.empty((m, 2), dtype=np.int64)
    line_entity = np.empty(m, dtype=np.int32)
    for i in range(m):
        j = by_pos[i]
        r = count[sid[j]]
        count[sid[j]] += 1
        lines[r, 0] = node[a[j]]
        lines[r, 1] = node[b[j]]
        line_entity[r] = markers[sid[j]]
    R = regions.shape[0]
    attr = np.zeros(tris.shape[0])
    for i in range(tris.shape[0]):
        if rg[i] < R:
            attr[i] = regions[rg[i], 2]
    tri_entity = _entity_ids(attr)
    pe = _point_entities(k, tris, tri_entity, lines, line_entity)
    cos, area = _angles(points, tris)
    cos_max = -1.0
    nb = 0
    no = 0
    for i in range(tris.shape[0]):
        cos_max = max(cos_max, cos[i])
        if cos[i] > cos_bound:
            nb += 1
        if marea[rg[i]] > 0.0 and area[i] > marea[rg[i]]:
            no += 1
    below = np.empty(nb, dtype=np.int64)
    over = np.empty(no, dtype=np.int64)
    nb = 0
    no = 0
    for i in range(tris.shape[0]):
        if cos[i] > cos_bound:
            below[nb] = i
            nb += 1
        if marea[rg[i]] > 0.0 and area[i] > marea[rg[i]]:
            over[no] = i
            no += 1
    napex = 0
    for i in range(n):
        if apex_in[i]:
            napex += 1
    apices = np.empty(napex, dtype=np.int64)
    napex = 0
    for i in range(n):
        if apex_in[i]:
            apices[napex] = node[rank[i]]
            napex += 1
    return (points, tris, tri_entity, attr, lines, line_entity, np.full(m, np.nan), pe, n_in, cos_max, below, over,
            apices)


def _non_delaunay_pieces(xy, tri, half, cons, reg, nt, npts, rank, n, pts, seg_in):
    """Segment pieces (kernel vertex pairs) that are not edges of the Delaunay triangulation of the mesh's nodes."""
    kept, node, _, _ = _extract(tri, reg, np.int64(nt), np.int64(npts), rank, np.int64(n))
    D = delaunay(xy[kept])
    N = np.int64(len(kept))
    e = np.sort(np.concatenate([D[:, [0, 1]], D[:, [1, 2]], D[:, [2, 0]]]), axis=1)
    codes = np.unique(e[:, 0] * N + e[:, 1])
    ends = np.ascontiguousarray(pts[seg_in].reshape(-1, 4))
    a, b, _, _ = _segment_pieces(xy, tri, half, cons, reg, np.int64(nt), ends)
    u = np.minimum(node[a], node[b])
    v = np.maximum(node[a], node[b])
    bad = ~np.isin(u * N + v, codes)
    return np.column_stack([a[bad], b[bad]])


@njit(**_JIT)
def _no_result():
    """``_finish``'s outputs, empty (what ``_refine_whole`` returns when it stops early)."""
    e = np.zeros(0, dtype=np.int64)
    return (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int32), np.zeros(0),
            np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int32), np.zeros(0),
            np.zeros((0, 2), dtype=np.int32), 0, 1.0, e, e, e)


@njit(**_JIT)
def _refine_whole(pts, segs, holes, regions, seed, snap, digit, nxt, markers, max_area, max_points, b2, offk, lens2,
                  split, cos_bound):
    """The whole refinement without a size field, nobody listening for progress: ``refine``'s sequence of
    kernels (``_cdt``, ``_prepare``, ``_seed``, ``_refine_loop`` grown by ``_grow_state`` until done,
    ``_finish``) with no Python in between, the same arrays and so the same mesh.  (On a mesh of a hundred
    triangles the Python between the kernels cost more than the kernels.)  Returns (CDT status, refinement
    status, ``_finish``'s outputs, the work counters)."""
    n = pts.shape[0]
    (cstat, xy, tri, half, cons, nt, npts, rank, order, dup, kv, alive, region, hole_state, region_state, events,
     flips) = _cdt(pts, segs, holes, regions, seed, snap, digit, nxt)
    if cstat != 0:
        return cstat, _DONE, _no_result(), np.zeros(_NWORK, dtype=np.int64)
    (xy, tri, half, cons, vh, reg, hv, vseg, mark, stk, hkey, hrow, lrow, segq, found, st, work, marea, apex_in,
     apex, shell, segu, segv, seeds, bounded, expected) = _prepare(xy, tri, half, cons, nt, npts, kv, alive,
                                                                   region, pts, segs, regions, max_area, max_points)
    both = max_points < 0  # False, as a run-time value: the kernels compiled for refine's calls are reused
    hkey, hrow, lrow, segq = _grow_queues(hkey, hrow, lrow, segq, seeds.shape[0], nt, st[_NQ], found.shape[0])
    _seed(xy, tri, half, cons, reg, hv, vseg, seeds, marea, b2, apex, segu, segv, n, hkey, hrow, lrow, segq, st,
          split, both, lens2)
    while True:
        status = _refine_loop(xy, tri, half, cons, vh, reg, hv, vseg, mark, stk, hkey, hrow, lrow, segq, found, st,
                              work, marea, b2, offk, apex, segu, segv, n, max_points, shell, split, both, lens2)
        if status != _ROOM:
            break
        xy, vh, vseg, tri, half, cons, reg, hv, mark, stk, hkey, hrow, lrow, segq = _grow_state(
            xy, vh, vseg, tri, half, cons, reg, hv, mark, stk, hkey, hrow, lrow, segq, st)
    if status != _DONE:
        return cstat, status, _no_result(), work
    return cstat, status, _finish(xy, tri, half, cons, reg, st[_NT], st[_NPTS], rank, pts, segs, markers, regions,
                                  marea, apex_in, cos_bound), work


def _raise_for_status(status, max_points):
    """The MeshError sentence for a refinement kernel that stopped without finishing."""
    if status == _STUCK:
        raise MeshError("Refinement stopped making progress (segments too short for floating point to split, "
                        "or an internal error): please report the domain that caused it.")
    if status == _TOO_MANY:
        raise MeshError(f"Refinement needed more than max_points = {max_points:,} points; raise max_points, "
                        "relax the size or area bound, or lower min_angle.")


def refine(domain: PlanarDomain, min_angle: float = 20.0, max_area=None, size=None, max_points=None, seed: int = 0,
           split_boundary: bool = True, conforming: bool = False, progress=None):
    """A quality mesh of ``domain`` by Delaunay refinement, and a ``RefineReport``; see the module docstring.

    ``min_angle`` in degrees, (0, 34]; ``max_area`` a global area bound (the
    regions' column 3 bounds apply too); ``size`` anything
    ``sizing.default_size`` takes (None: the graded local feature size;
    ``math.inf``: no size bound, quality and area only, as Triangle's -q);
    ``max_points`` a MeshError guard (default 50 million).
    ``split_boundary=False`` (Triangle's -YY): no point is added on a segment;
    triangles whose new point would cross or encroach one stay as they are
    (so next to segments neither the angle nor the area bound is guaranteed;
    the report lists them).  ``conforming=True`` (Triangle's -D): segments are
    split until every piece is an edge of the Delaunay triangulation of the
    mesh's nodes, so every triangle's circumcircle is empty of all nodes.
    ``progress`` (``meshcore.progress.Progress``) hears of every ``PAUSE_EVERY`` points inserted, and a
    cancel stops the kernel there (``Cancelled``).
    """
    t0 = time.perf_counter()
    if conforming and not split_boundary:
        raise MeshError("conforming=True splits segments until they are Delaunay edges, so it cannot be combined "
                        "with split_boundary=False.")
    if not isinstance(domain, PlanarDomain):
        raise MeshError("refine needs a PlanarDomain (meshcore.domain).")
    try:
        min_angle = float(min_angle)
    except (TypeError, ValueError):
        raise MeshError(f"The minimum angle must be a number of degrees, not {min_angle!r}.") from None
    if not (0.0 < min_angle <= MAX_MIN_ANGLE):
        raise MeshError(f"The minimum angle must lie in (0, {MAX_MIN_ANGLE:g}] degrees, not {min_angle:g}: "
                        "termination is proven up to about 20.7 degrees (Ruppert) and 30 (Shewchuk, with "
                        "off-centres and concentric shells), works in practice to 33-34, and is refused above 34.")
    try:
        max_area = None if max_area is None else float(max_area)
    except (TypeError, ValueError):
        raise MeshError(f"max_area must be a positive number of square units, not {max_area!r}.") from None
    if max_area is not None and not (math.isfinite(max_area) and max_area > 0):
        raise MeshError(f"max_area must be a positive number of square units, not {max_area!r}.")
    max_points = DEFAULT_MAX_POINTS if max_points is None else int(max_points)
    args = _kernel_inputs(domain, seed)  # MeshError for an unusable domain
    pts, segs = args[0], args[1]
    no_size = isinstance(size, (int, float)) and not isinstance(size, bool) and size == math.inf
    field = None if no_size else default_size(pts, segs, size)
    markers = np.ascontiguousarray(domain.segment_markers, dtype=np.int32)

    b2 = (1.0 / (2.0 * math.sin(math.radians(min_angle)))) ** 2
    c = math.cos(math.radians(min_angle))
    offk = OFF_CENTRE * math.sqrt((1.0 + c) / (1.0 - c))
    # Triangle's diametral lenses: a point encroaches a segment when it sees it at 180 - 2 min_angle degrees or
    # more, not just 90 (fewer segment splits, same angle bound); conforming Delaunay needs the whole circle
    lens2 = 0.0 if conforming else math.cos(math.radians(2.0 * min_angle)) ** 2
    cos_bound = math.cos(math.radians(min_angle - 1e-9))
    bound_area = -1.0 if max_area is None else max_area
    split = bool(split_boundary)
    if field is None and not conforming and progress is None:
        # one round and no one to report to: the whole sequence of kernels in one call
        cstat, status, out, work = _refine_whole(*args, markers, bound_area, np.int64(max_points), b2, offk, lens2,
                                                 split, cos_bound)
        _raise_for(cstat)
        _raise_for_status(status, max_points)
        rounds = 1
        conforming_splits = 0
    else:
        out, work, rounds, conforming_splits = _refine_rounds(
            args, field, progress, conforming, split, markers, bound_area, max_points, b2, offk, lens2, cos_bound)
    points, tris, tri_entity, attr, lines, line_entity, line_region, pe, n_in, cos_max, below, over, apices = out
    mesh = Mesh(points, [CellBlock("triangle", tris, tri_entity), CellBlock("line", lines, line_entity)],
                cell_data={"region": [attr, line_region]}, point_entity=pe)
    report = RefineReport(
        input_points=int(n_in),
        added_points=len(points) - int(n_in),
        rounds=rounds,
        rejected=int(work[5] + work[6]),
        work=dict(zip(WORK, work.tolist())),
        min_angle=math.degrees(math.acos(min(1.0, float(cos_max)))),
        small_angle_vertices=apices,
        below_bound=below,
        seconds=time.perf_counter() - t0,
        over_area=over,
        conforming_splits=int(conforming_splits),
    )
    return mesh, report


def _refine_rounds(args, field, progress, conforming, split, markers, bound_area, max_points, b2, offk, lens2,
                   cos_bound):
    """``refine`` in rounds, with Python between the kernels: a size field evaluated between rounds, progress
    told at every pause (a cancel taken there), conforming Delaunay's extra splits.  The same kernels as
    ``_refine_whole``, in the same order.  Returns (``_finish``'s outputs, work counters, rounds, conforming
    splits)."""
    from ..progress import Progress

    progress = progress or Progress()
    pts, segs, regions = args[0], args[1], args[3]
    n = len(pts)
    progress.update("constrained triangulation", 0.0)
    (cstat, xy, tri, half, cons, nt, npts, rank, order, dup, kv, alive, region, hole_state, region_state, events,
     flips) = _cdt(*args)
    _raise_for(cstat)
    progress.update("refinement", 0.1)
    (xy, tri, half, cons, vh, reg, hv, vseg, mark, stk, hkey, hrow, lrow, segq, found, st, work, marea, apex_in,
     apex, shell, segu, segv, seeds, bounded, expected) = _prepare(xy, tri, half, cons, nt, npts, kv, alive,
                                                                   region, pts, segs, regions, bound_area,
                                                                   np.int64(max_points))
    nt = int(nt)
    npts = int(npts)
    st[_PAUSE_AT] = npts + PAUSE_EVERY  # read here, not in a kernel: tests lower it
    rounds = 0
    conforming_splits = 0
    both = bool(conforming)
    while True:
        if field is not None and len(seeds):
            tt = tri[:3 * nt].reshape(nt, 3)[seeds]
            hv[seeds] = field(xy[tt].mean(axis=1))
            if rounds:  # after the first round only triangles too large for their size need a look
                tt_xy = xy[tt]
                l2 = ((tt_xy - np.roll(tt_xy, 1, axis=1)) ** 2).sum(axis=2).max(axis=1)
                seeds = seeds[l2 > 2.0 * hv[seeds] ** 2]
        if rounds and len(seeds) == 0:
            if not conforming:
                break
            # conforming Delaunay: split the segment pieces that are not edges of the nodes' Delaunay triangulation
            bad = _non_delaunay_pieces(xy, tri, half, cons, reg, nt, npts, rank, n, pts, segs)
            if not len(bad):
                break
            conforming_splits += len(bad)
            segq = _rows2(segq, _grown(segq.shape[0], len(bad) + found.shape[0]))
            segq[:len(bad)] = bad
            st[_NQ] = len(bad)
        rounds += 1
        hkey, hrow, lrow, segq = _grow_queues(hkey, hrow, lrow, segq, np.int64(len(seeds)), np.int64(nt), st[_NQ],
                                              np.int64(found.shape[0]))
        _seed(xy, tri, half, cons, reg, hv, vseg, seeds.astype(np.int64), marea, b2, apex, segu, segv, np.int64(n),
              hkey, hrow, lrow, segq, st, split, both, lens2)
        while True:
            status = _refine_loop(xy, tri, half, cons, vh, reg, hv, vseg, mark, stk, hkey, hrow, lrow, segq, found, st,
                                  work, marea, b2, offk, apex, segu, segv, np.int64(n), np.int64(max_points), shell,
                                  split, both, lens2)
            if status == _PAUSE:
                done = int(st[_NPTS])
                frac = min(0.95, done / expected) if bounded else done / (done + expected)
                progress.update(f"refinement ({done:,} points)", 0.1 + 0.9 * frac)
                st[_PAUSE_AT] = done + PAUSE_EVERY
                continue
            if status != _ROOM:
                break
            xy, vh, vseg, tri, half, cons, reg, hv, mark, stk, hkey, hrow, lrow, segq = _grow_state(
                xy, vh, vseg, tri, half, cons, reg, hv, mark, stk, hkey, hrow, lrow, segq, st)
        _raise_for_status(status, max_points)
        npts = int(st[_NPTS])
        nt = int(st[_NT])
        # the triangles the round changed need their size (none without a size field)
        seeds = np.flatnonzero((reg[:nt] >= 0) & ~np.isfinite(hv[:nt])) if field is not None else seeds[:0]
    out = _finish(xy, tri, half, cons, reg, np.int64(nt), np.int64(npts), rank, pts, segs, markers, regions, marea,
                  apex_in, cos_bound)
    return out, work, rounds, conforming_splits
