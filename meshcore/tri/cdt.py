"""Constrained Delaunay triangulation (CDT) of a planar domain.

    cdt(domain)       -> Mesh
    cdt_full(domain)  -> (Mesh, CDTReport)

The mesh of a ``PlanarDomain`` (``meshcore.domain``) that contains every
point and every segment (split where segments cross or pass through a
vertex), is counter-clockwise, and is constrained Delaunay: no triangle's
circumcircle contains a vertex visible from the triangle's interior (seen
without crossing a segment), which is the same as every edge that is not a
segment being locally Delaunay.  Only the exact predicates decide topology.

Phases (as Triangle's ``-p``):

1. insert: the points into the Delaunay kernel (``meshcore.tri.delaunay``,
   ghost-closed half-edges); coincident points are merged.
2. recover: each segment in turn.  A walk from one endpoint lists the edges
   the segment crosses (``orient2d`` against the segment's line, exact).  The
   walk stops at a vertex lying on the segment: the segment is split there
   and the rest queued.  It stops at an already-recovered segment it crosses:
   the intersection point is computed, inserted (constrained Lawson flips
   around it), and both segments continue as four pieces.  Otherwise the
   crossed edges are flipped away, in passes along the segment: a pass flips
   every crossed edge whose quadrilateral is strictly convex and whose other
   diagonal does not cross (each such flip removes a crossing); when no edge
   qualifies, the next pass flips every strictly convex one (Sloan 1993), and
   the walk is repeated until the segment is an edge.  A budget of passes
   (4 k^2 + 64 for at most k crossings) turns a cycle into an error, never a
   hang.  Collinear runs of vertices make many quadrilaterals non-convex;
   there a segment can take O(k) passes.
3. restore: Lawson flips of every edge that is not a segment and not locally
   Delaunay (``incircle``), starting from the triangles the recovery flips
   changed, until none is left: the CDT.
4. classify: triangles reachable from outside the convex hull without crossing
   a segment are removed, then those reachable from each hole seed; each
   region seed floods its part with its attribute (later seeds win).

The result: a ``Mesh`` with a triangle block (entity = region attribute, cell
data "region" = the attribute, 0 where no region applies) and a line block
with one line per piece of segment (entity = segment marker), nodes
classified (1, marker) on segments (the least marker at junctions) and
(2, region entity) elsewhere.  Points in holes or outside are left out; the
report maps input points to mesh nodes and says what was split, merged and
dropped.  Not done here: conforming Delaunay (splitting segments until they
are Delaunay edges), boundary discretisation, refinement.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..brio import _HILBERT_DIGIT, _HILBERT_NEXT, _order
from ..domain import PlanarDomain
from ..errors import MeshError
from ..flat import hold as _hold
from ..mesh import Mesh
from ..predicates import orient2d
from .assemble import classified_mesh
from .assemble import entity_ids as _entity_ids  # noqa: F401  (refine imports it from here)
from .delaunay import (_COLLINEAR, _FEW_DISTINCT, MAX_COORDINATE, _gather, _locate, _nxt, _prv, _should_flip,
                       _split_edge, _split_triangle, _triangulate)

_JIT = dict(cache=True, nogil=True)

# Computed intersection points are rounded: a vertex within SNAP * (largest coordinate), about 32 units in
# the last place, of a segment piece that has a computed end (or of a computed point) counts as on it.
SNAP = 2.0 ** -47

# walk outcomes
_EXISTS = 0  # the segment is an edge: value = its half-edge
_CROSSINGS = 1  # the edges crossed are listed
_THROUGH_VERTEX = 2  # a vertex lies on the segment: value = that vertex
_CROSSES_SEGMENT = 3  # a recovered segment is crossed: value = its half-edge
_LOST = 4  # no way found (a bug, reported rather than looped on)

# recovery status
_OK = 0
_STUCK = 1
_TOO_MANY_POINTS = 2

# report events (kind, segment, other, vertex)
_EV_SPLIT = 1  # segment passes through vertex
_EV_CROSS = 2  # segment crosses segment other at new vertex
_EV_OVERLAP = 3  # segment runs along an edge of segment other


@njit(**_JIT)
def _reserve(a, need):
    """a when it holds ``need`` items, else a copy at least twice as long."""
    if need <= a.shape[0]:
        return a
    b = np.zeros(max(need, 2 * a.shape[0]), dtype=a.dtype)
    for i in range(a.shape[0]):
        b[i] = a[i]
    return b


@njit(**_JIT)
def _flip(tri, half, cons, vh, a):
    """Flip edge a (v1 -> v2, apex p; twin apex d) to p-d, carrying segment marks and vertex handles.

    Slot a becomes d -> v2, its next v2 -> p, its previous p -> d; slot
    half[a] becomes p -> v1, then v1 -> d, d -> p (the kernel's flip).
    """
    b = half[a]
    ap = _prv(a)
    bp = _prv(b)
    p = tri[ap]
    d = tri[bp]
    hap = half[ap]
    hbp = half[bp]
    ca = cons[bp]
    cb = cons[ap]
    tri[a] = d
    tri[b] = p
    half[a] = hbp
    half[hbp] = a
    half[b] = hap
    half[hap] = b
    half[ap] = bp
    half[bp] = ap
    cons[a] = ca
    cons[b] = cb
    cons[ap] = 0
    cons[bp] = 0
    ta = a - a % 3
    tb = b - b % 3
    for j in range(3):
        v = tri[ta + j]
        if v >= 0:
            vh[v] = ta + j
        v = tri[tb + j]
        if v >= 0:
            vh[v] = tb + j


@njit(**_JIT)
def _restore(xy, tri, half, cons, vh, stack, top):
    """Constrained Lawson flips from the half-edges on the stack until each is a segment or locally Delaunay.

    Ghost triangles follow the kernel's rule (a hull edge is flipped only when
    the new point lies beyond it), so the hull stays convex.  Returns
    (stack, flips).
    """
    flips = 0
    while top > 0:
        top -= 1
        e = stack[top]
        if cons[e] != 0:
            continue
        if tri[_prv(e)] < 0:  # look from the side whose apex is a real vertex
            e = half[e]
            if tri[_prv(e)] < 0:
                continue
        if not _should_flip(xy, tri, half, np.int32(e)):  # int32, as the kernel compiled it
            continue
        b = half[e]
        _flip(tri, half, cons, vh, e)
        flips += 1
        stack = _reserve(stack, top + 4)
        stack[top] = e
        stack[top + 1] = _nxt(e)
        stack[top + 2] = b
        stack[top + 3] = _nxt(b)
        top += 4
    return stack, flips


@njit(**_JIT)
def _find_edge(tri, half, vh, u, v):
    """The half-edge u -> v, or -1."""
    e0 = vh[u]
    e = e0
    found = -1
    while True:
        if tri[_nxt(e)] == v:
            found = e
            break
        e = half[_prv(e)]
        if e == e0:
            break
    _hold(tri, half, vh)  # one exit: no reference counts per call (docs/refine.md, "What made it slow")
    return found


@njit(**_JIT)
def _on_segment(ux, uy, vx, vy, px, py, o, lim):
    """Is p, at orient2d(u, v, p) = o from the line, within ``lim`` (twice-area units) of segment uv's interior?"""
    if abs(o) > lim:
        return False
    t = (px - ux) * (vx - ux) + (py - uy) * (vy - uy)
    return 0.0 < t < (vx - ux) ** 2 + (vy - uy) ** 2


@njit(**_JIT)
def _walk(xy, tri, half, cons, vh, u, v, cross, n0, snap):
    """Follow segment u -> v through the triangulation.

    Returns (outcome, value, k, cross): the edges crossed so far are
    ``cross[:k]``, each as its half-edge in the triangle beyond it (a slot that
    flips of earlier crossings leave in place).  Every side test is
    ``orient2d(u, v, .)``, so the decisions are exact and consistent.  A
    vertex exactly on the segment splits it; so does one within ``snap`` of
    it when the vertex or an end of the piece is a computed intersection
    (ids >= n0), whose rounding must not make two nodes of one crossing.
    """
    ux = xy[u, 0]
    uy = xy[u, 1]
    vx = xy[v, 0]
    vy = xy[v, 1]
    e = _find_edge(tri, half, vh, u, v)  # most segments are edges already: no predicate needed
    if e >= 0:
        return _EXISTS, e, 0, cross
    bent = u >= n0 or v >= n0
    lim = snap * np.sqrt((vx - ux) ** 2 + (vy - uy) ** 2)
    # turn around u to the triangle the segment leaves u through
    e0 = vh[u]
    e = e0
    c = -1
    while True:
        w = tri[_nxt(e)]
        if w == v:
            return _EXISTS, e, 0, cross
        x = tri[_prv(e)]
        if w >= 0:
            wx = xy[w, 0]
            wy = xy[w, 1]
            ow = orient2d(ux, uy, vx, vy, wx, wy)
            if ow == 0.0:
                # collinear: on the segment when on the ray u -> v (exact sign comparisons)
                if ((wx > ux) == (vx > ux) and (wx < ux) == (vx < ux)
                        and (wy > uy) == (vy > uy) and (wy < uy) == (vy < uy)):
                    return _THROUGH_VERTEX, w, 0, cross
            elif (bent or w >= n0) and _on_segment(ux, uy, vx, vy, wx, wy, ow, lim):
                return _THROUGH_VERTEX, w, 0, cross
            elif ow < 0.0 and x >= 0:
                ox = orient2d(ux, uy, vx, vy, xy[x, 0], xy[x, 1])
                if ox > 0.0:
                    if (bent or x >= n0) and _on_segment(ux, uy, vx, vy, xy[x, 0], xy[x, 1], ox, lim):
                        return _THROUGH_VERTEX, x, 0, cross
                    c = _nxt(e)  # w right of the segment, x left: it leaves through w -> x
                    break
        e = half[_prv(e)]
        if e == e0:
            return _LOST, -1, 0, cross
    # cross edges; c always runs from the right side to the left side
    k = 0
    while True:
        if cons[c] != 0:
            return _CROSSES_SEGMENT, c, k, cross
        f = half[c]
        cross = _reserve(cross, k + 1)
        cross[k] = f
        k += 1
        y = tri[_prv(f)]
        if y == v:
            return _CROSSINGS, 0, k, cross
        if y < 0:
            return _LOST, -1, k, cross
        oy = orient2d(ux, uy, vx, vy, xy[y, 0], xy[y, 1])
        if oy == 0.0 or ((bent or y >= n0) and _on_segment(ux, uy, vx, vy, xy[y, 0], xy[y, 1], oy, lim)):
            return _THROUGH_VERTEX, y, k, cross
        c = _nxt(f) if oy > 0.0 else _prv(f)


@njit(**_JIT)
def _insert(xy, tri, half, cons, vh, npts, nt, px, py, start, seed, stack, tmp, snap):
    """Insert point (px, py), located from triangle ``start``; constrained Lawson flips around it.

    A point on an edge splits it (a segment stays marked on both halves); a
    point equal to a vertex, or within ``snap`` of one on each axis, returns
    that vertex.  Arrays grow as needed.
    Returns (vertex, xy, tri, half, cons, vh, npts, nt, seed, stack, flips).
    """
    t, kind, k, seed = _locate(xy, tri, half, start, px, py, seed)
    if kind == 2:
        return tri[3 * t + k], xy, tri, half, cons, vh, npts, nt, seed, stack, 0
    if kind != 3:  # within rounding of a vertex: that vertex
        for j in range(3):
            q = tri[3 * t + j]
            if abs(xy[q, 0] - px) <= snap and abs(xy[q, 1] - py) <= snap:
                return q, xy, tri, half, cons, vh, npts, nt, seed, stack, 0
    if npts >= xy.shape[0]:
        m = 2 * xy.shape[0]
        nxy = np.empty((m, 2), dtype=np.float64)
        nvh = np.full(m, -1, dtype=vh.dtype)
        for i in range(npts):
            nxy[i, 0] = xy[i, 0]
            nxy[i, 1] = xy[i, 1]
            nvh[i] = vh[i]
        xy = nxy
        vh = nvh
    if 3 * (nt + 2) > tri.shape[0]:
        tri = _reserve(tri, 3 * (nt + 2))
        half = _reserve(half, 3 * (nt + 2))
        cons = _reserve(cons, 3 * (nt + 2))
    p = npts
    xy[p, 0] = px
    xy[p, 1] = py
    npts += 1
    if kind == 1:
        e = 3 * t + k
        f = half[e]
        s = f // 3
        c_e = cons[e]
        c_a = cons[_nxt(e)]
        c_b = cons[_prv(e)]
        c_c = cons[_nxt(f)]
        c_d = cons[_prv(f)]
        _split_edge(tri, half, e, p, nt, tmp)
        n1 = nt
        n2 = nt + 1
        # slots per the kernel's split: t = (p, v1, v2), s = (p, v0, w), n1 = (v0, p, v2), n2 = (v1, p, w)
        cons[3 * t] = c_e
        cons[3 * t + 1] = c_a
        cons[3 * t + 2] = 0
        cons[3 * s] = c_e
        cons[3 * s + 1] = c_c
        cons[3 * s + 2] = 0
        cons[3 * n1] = c_e
        cons[3 * n1 + 1] = 0
        cons[3 * n1 + 2] = c_b
        cons[3 * n2] = c_e
        cons[3 * n2 + 1] = 0
        cons[3 * n2 + 2] = c_d
        tris = (np.int64(t), np.int64(s), np.int64(n1), np.int64(n2))
    else:
        e0 = 3 * t
        c_1 = cons[e0 + 1]
        c_2 = cons[e0 + 2]
        _split_triangle(tri, half, t, p, nt, tmp)
        # t = (v0, v1, p), nt = (v1, v2, p), nt + 1 = (v2, v0, p)
        cons[e0 + 1] = 0
        cons[e0 + 2] = 0
        cons[3 * nt] = c_1
        cons[3 * nt + 1] = 0
        cons[3 * nt + 2] = 0
        cons[3 * nt + 3] = c_2
        cons[3 * nt + 4] = 0
        cons[3 * nt + 5] = 0
        tris = (np.int64(t), np.int64(nt), np.int64(nt + 1), np.int64(-1))
    nt += 2
    stack = _reserve(stack, np.int64(12))
    top = 0
    for r in tris:
        if r < 0:
            continue
        for j in range(3):
            sl = 3 * r + j
            v = tri[sl]
            if v >= 0:
                vh[v] = sl
            stack[top] = sl
            top += 1
    stack, flips = _restore(xy, tri, half, cons, vh, stack, np.int64(top))
    return p, xy, tri, half, cons, vh, npts, nt, seed, stack, flips


@njit(**_JIT)
def _log(events, nev, kind, sid, other, vertex):
    """Append the report event (kind, segment, other segment, vertex); returns (events, count)."""
    events = _reserve(events, 4 * nev + 4)
    events[4 * nev] = kind
    events[4 * nev + 1] = sid
    events[4 * nev + 2] = other
    events[4 * nev + 3] = vertex
    return events, nev + 1


@njit(**_JIT)
def _flip_pass(xy, tri, half, cons, vh, cross, k, u, v, any_convex, touched, ntouched, is_touched):
    """One pass of flips over the crossed edges ``cross[:k]`` of segment u -> v.

    Flips each edge whose quadrilateral is strictly convex and, unless
    ``any_convex``, whose new diagonal does not cross the segment.  The slots
    of every changed triangle go on ``touched`` once.  Returns (flips,
    touched, ntouched, is_touched).
    """
    ux = xy[u, 0]
    uy = xy[u, 1]
    vx = xy[v, 0]
    vy = xy[v, 1]
    done = 0
    for j in range(k):
        f = cross[j]
        e = np.int64(half[f])
        v1 = tri[e]
        v2 = tri[_nxt(e)]
        p = tri[_prv(e)]
        d = tri[_prv(f)]
        if orient2d(xy[p, 0], xy[p, 1], xy[v1, 0], xy[v1, 1], xy[d, 0], xy[d, 1]) <= 0.0:
            continue
        if orient2d(xy[d, 0], xy[d, 1], xy[v2, 0], xy[v2, 1], xy[p, 0], xy[p, 1]) <= 0.0:
            continue
        if not any_convex:
            sp = orient2d(ux, uy, vx, vy, xy[p, 0], xy[p, 1])
            sd = orient2d(ux, uy, vx, vy, xy[d, 0], xy[d, 1])
            if (sp > 0.0 and sd < 0.0) or (sp < 0.0 and sd > 0.0):
                continue  # the new diagonal would still cross
        b = half[e]
        _flip(tri, half, cons, vh, e)
        done += 1
        if tri.shape[0] // 3 > is_touched.shape[0]:
            is_touched = _reserve(is_touched, tri.shape[0] // 3)
        touched = _reserve(touched, ntouched + 6)
        for g in (e // 3, b // 3):
            if is_touched[g] == 0:
                is_touched[g] = 1
                touched[ntouched] = 3 * g
                touched[ntouched + 1] = 3 * g + 1
                touched[ntouched + 2] = 3 * g + 2
                ntouched += 3
    return done, touched, ntouched, is_touched


@njit(**_JIT)
def _mark_edges(tri, half, cons, vh, todo, top):
    """Pop the pieces on top of ``todo`` that are edges already (most segments of most domains), marking them,
    until one needs more (not an edge, or an edge of another segment); returns the new top.  What the
    recovery loop would do with them, in a helper that carries no array from one iteration to the next:
    the loop's own iterations cost reference counts on every array it may reassign."""
    while top > 0:
        u = todo[top - 3]
        v = todo[top - 2]
        sid = todo[top - 1]
        if u != v:
            e = _find_edge(tri, half, vh, u, v)
            if e < 0 or (cons[e] != 0 and cons[e] != sid + 1):
                break
            cons[e] = sid + 1
            cons[half[e]] = sid + 1
        top -= 3
    _hold(tri, half, cons, vh, todo)
    return top


@njit(**_JIT)
def _recover(xy0, tri, half, nt, segs, max_new, snap):
    """Recover every segment of ``segs`` (kernel vertex ids) in the Delaunay triangulation (tri, half, nt).

    Returns (xy, tri, half, cons, nt, npts, events, status, flips): the
    vertices (input then new), the triangulation with ``cons[e]`` = 1 + the
    input segment that half-edge e lies on (0 when none), and the report
    events as rows (kind, segment, other, vertex).
    """
    n0 = xy0.shape[0]
    cap = n0 + 16
    xy = np.empty((cap, 2), dtype=np.float64)
    for i in range(n0):
        xy[i, 0] = xy0[i, 0]
        xy[i, 1] = xy0[i, 1]
    cons = np.zeros(tri.shape[0], dtype=np.int32)
    vh = np.full(cap, -1, dtype=np.int32)
    for e in range(3 * nt):
        if tri[e] >= 0:
            vh[tri[e]] = e
    npts = n0
    ns = segs.shape[0]
    todo = np.empty(3 * ns + 12, dtype=np.int64)  # segment pieces still to recover: (u, v, segment)
    top = 0
    for i in range(ns - 1, -1, -1):
        todo[top] = segs[i, 0]
        todo[top + 1] = segs[i, 1]
        todo[top + 2] = i
        top += 3
    cross = np.empty(64, dtype=np.int64)
    stack = np.empty(64, dtype=np.int64)
    touched = np.empty(64, dtype=np.int64)  # the slots of every triangle a recovery flip changed, once
    ntouched = np.int64(0)
    is_touched = np.zeros(tri.shape[0] // 3, dtype=np.int32)  # int32: shares _reserve's compiled copy
    tmp = np.empty(4, dtype=np.int32)
    events = np.empty(64, dtype=np.int64)
    nev = np.int64(0)
    flips = np.int64(0)
    seed = np.int64(54321)
    status = _OK
    while top > 0 and status == _OK:
        top = _mark_edges(tri, half, cons, vh, todo, top)
        if top == 0:
            break
        top -= 3
        u = todo[top]
        v = todo[top + 1]
        sid = todo[top + 2]
        if u == v:
            continue
        e = _find_edge(tri, half, vh, u, v)  # most segments are edges already (what _walk would say first)
        if e >= 0:
            if cons[e] == 0:
                cons[e] = sid + 1
                cons[half[e]] = sid + 1
            elif cons[e] != sid + 1:
                events, nev = _log(events, nev, np.int64(_EV_OVERLAP), sid, np.int64(cons[e] - 1), np.int64(-1))
            continue
        any_convex = sid < 0  # False, typed as a run-time bool (one compiled _flip_pass)
        passes = 0
        kmax = 0
        while True:
            kind, val, k, cross = _walk(xy, tri, half, cons, vh, u, v, cross, n0, snap)
            if kind == _EXISTS:
                if cons[val] == 0:
                    cons[val] = sid + 1
                    cons[half[val]] = sid + 1
                elif cons[val] != sid + 1:
                    events, nev = _log(events, nev, np.int64(_EV_OVERLAP), sid, np.int64(cons[val] - 1), np.int64(-1))
                break
            if kind == _THROUGH_VERTEX:
                events, nev = _log(events, nev, np.int64(_EV_SPLIT), sid, np.int64(-1), np.int64(val))
                todo = _reserve(todo, top + 3)
                todo[top] = val
                todo[top + 1] = v
                todo[top + 2] = sid
                top += 3
                v = val
                any_convex = sid < 0
                passes = 0
                kmax = 0
                continue
            if kind == _CROSSES_SEGMENT:
                if npts - n0 >= max_new:
                    status = _TOO_MANY_POINTS
                    break
                c = val
                other = cons[c] - 1
                c0 = tri[c]
                c1 = tri[_nxt(c)]
                ax = xy[c0, 0]
                ay = xy[c0, 1]
                bx = xy[c1, 0]
                by = xy[c1, 1]
                ux = xy[u, 0]
                uy = xy[u, 1]
                vx = xy[v, 0]
                vy = xy[v, 1]
                ou = orient2d(ax, ay, bx, by, ux, uy)
                ov = orient2d(ax, ay, bx, by, vx, vy)
                tt = ou / (ou - ov)
                # rounding must not carry the point out of both segments' boxes
                px = min(max(ux + tt * (vx - ux), max(min(ux, vx), min(ax, bx))), min(max(ux, vx), max(ax, bx)))
                py = min(max(uy + tt * (vy - uy), max(min(uy, vy), min(ay, by))), min(max(uy, vy), max(ay, by)))
                w, xy, tri, half, cons, vh, npts, nt, seed, stack, fl = _insert(
                    xy, tri, half, cons, vh, npts, nt, px, py, c // 3, seed, stack, tmp, snap)
                flips += fl
                events, nev = _log(events, nev, np.int64(_EV_CROSS), sid, np.int64(other), np.int64(w))
                todo = _reserve(todo, top + 12)
                if w != c0 and w != c1:
                    # the crossed segment now bends through w (it may not lie exactly on its old line)
                    e = _find_edge(tri, half, vh, c0, c1)
                    if e >= 0:
                        cons[e] = 0
                        cons[half[e]] = 0
                    todo[top] = w
                    todo[top + 1] = c1
                    todo[top + 2] = other
                    todo[top + 3] = c0
                    todo[top + 4] = w
                    todo[top + 5] = other
                    top += 6
                todo[top] = w
                todo[top + 1] = v
                todo[top + 2] = sid
                todo[top + 3] = u
                todo[top + 4] = w
                todo[top + 5] = sid
                top += 6
                break
            passes += 1
            kmax = max(kmax, k)
            if kind == _LOST or passes > 4 * kmax * kmax + 64:
                status = _STUCK
                break
            done, touched, ntouched, is_touched = _flip_pass(xy, tri, half, cons, vh, cross, k, u, v, any_convex,
                                                             touched, ntouched, is_touched)
            flips += done
            if done == 0 and any_convex:
                status = _STUCK
                break
            any_convex = done == 0
    # restore the constrained Delaunay property: every edge a recovery flip may have spoiled is
    # on a triangle it changed (insertions restored their own surroundings)
    touched, fl = _restore(xy, tri, half, cons, vh, touched, np.int64(ntouched))
    flips += fl
    return xy, tri, half, cons, nt, npts, events[:4 * nev], status, flips


@njit(**_JIT)
def _classify(xy, tri, half, cons, nt, holes, regions):
    """Flood the triangles: outside (from the ghosts), holes, then regions, never across a segment.

    Returns (alive, region, hole_state, region_state): alive[t] for a real
    triangle of the domain; region[t] the region row whose seed reached it
    (-1 none); the states: 0 outside the hull, 1 used, 2 in a part already
    removed.
    """
    alive = np.ones(nt, dtype=np.bool_)
    stack = np.empty(nt + 1, dtype=np.int64)
    top = 0
    for t in range(nt):
        if tri[3 * t] < 0 or tri[3 * t + 1] < 0 or tri[3 * t + 2] < 0:
            alive[t] = False
    for t in range(nt):
        if alive[t]:
            continue
        for j in range(3):
            e = 3 * t + j
            if tri[e] >= 0 and tri[_nxt(e)] >= 0 and cons[e] == 0:
                s = half[e] // 3
                if alive[s]:
                    alive[s] = False
                    stack[top] = s
                    top += 1
    seed = np.int64(777)
    start = np.int64(0)  # a variable, not a literal: the kernel's compiled _locate is reused
    hole_state = np.zeros(holes.shape[0], dtype=np.int64)
    for h in range(-1, holes.shape[0]):
        if h >= 0:
            t, kind, k, seed = _locate(xy, tri, half, start, holes[h, 0], holes[h, 1], seed)
            if kind == 3:
                continue
            if not alive[t]:
                hole_state[h] = 2
                continue
            hole_state[h] = 1
            alive[t] = False
            stack[top] = t
            top += 1
        while top > 0:
            top -= 1
            t = stack[top]
            for j in range(3):
                e = 3 * t + j
                if cons[e] == 0:
                    s = half[e] // 3
                    if alive[s]:
                        alive[s] = False
                        stack[top] = s
                        top += 1
    region = np.full(nt, -1, dtype=np.int64)
    mark = np.full(nt, -1, dtype=np.int64)
    region_state = np.zeros(regions.shape[0], dtype=np.int64)
    for r in range(regions.shape[0]):
        t, kind, k, seed = _locate(xy, tri, half, start, regions[r, 0], regions[r, 1], seed)
        if kind == 3:
            continue
        if not alive[t]:
            region_state[r] = 2
            continue
        region_state[r] = 1
        mark[t] = r
        region[t] = r
        stack[0] = t
        top = 1
        while top > 0:
            top -= 1
            t = stack[top]
            for j in range(3):
                e = 3 * t + j
                if cons[e] == 0:
                    s = half[e] // 3
                    if alive[s] and mark[s] != r:
                        mark[s] = r
                        region[s] = r
                        stack[top] = s
                        top += 1
    return alive, region, hole_state, region_state


@njit(**_JIT)
def _segment_lines(xy, tri, half, cons, alive, nt, ends):
    """The segment pieces bordering a kept triangle, each once: (a, b, segment), by segment and along it.

    Each piece runs the way its input segment does (``ends`` holds the
    segments' end coordinates x0, y0, x1, y1) and the pieces of one segment
    follow each other from its start (a counting sort by segment, then an
    insertion sort of each segment's few pieces by their projection).
    """
    ns = ends.shape[0]
    count = np.zeros(ns + 1, dtype=np.int64)
    for e in range(3 * nt):
        if cons[e] > 0 and e < half[e] and (alive[e // 3] or alive[half[e] // 3]):
            count[cons[e]] += 1
    for i in range(ns):
        count[i + 1] += count[i]
    m = count[ns]
    start = count.copy()  # segment s's pieces go to start[s]:start[s + 1]
    a = np.empty(m, dtype=np.int64)
    b = np.empty(m, dtype=np.int64)
    sid = np.empty(m, dtype=np.int64)
    pos = np.empty(m, dtype=np.float64)
    for e in range(3 * nt):
        if cons[e] > 0 and e < half[e] and (alive[e // 3] or alive[half[e] // 3]):
            s = cons[e] - 1
            p = tri[e]
            q = tri[_nxt(e)]
            dx = ends[s, 2] - ends[s, 0]
            dy = ends[s, 3] - ends[s, 1]
            tp = (xy[p, 0] - ends[s, 0]) * dx + (xy[p, 1] - ends[s, 1]) * dy
            tq = (xy[q, 0] - ends[s, 0]) * dx + (xy[q, 1] - ends[s, 1]) * dy
            if tq < tp:
                p, q = q, p
                tp = tq
            j = count[s]
            count[s] += 1
            while j > start[s] and pos[j - 1] > tp:
                a[j] = a[j - 1]
                b[j] = b[j - 1]
                sid[j] = s
                pos[j] = pos[j - 1]
                j -= 1
            a[j] = p
            b[j] = q
            sid[j] = s
            pos[j] = tp
    return a, b, sid


# -- the report ------------------------------------------------------------------------------


@dataclass
class CDTReport:
    """What ``cdt`` did to the domain, in input indices (segments, points) and mesh node ids.

    - ``point_index[i]``: the mesh node of input point i (-1: in a hole or outside);
      coincident points share their node;
    - ``merged_points``: (k, 2) rows (point, the point it coincides with);
    - ``intersections``: (k, 3) rows (segment, segment, node): crossing segments
      were split at a node there (new, or a vertex within rounding of it);
    - ``vertex_splits``: (k, 2) rows (segment, node): a segment passing through a
      vertex was split at it;
    - ``overlaps``: (k, 2) rows (segment, segment): collinear segments sharing
      edges (those edges keep the first segment's marker);
    - ``dropped_segments``: segments with no edge left in the mesh (in holes or outside);
    - ``unused_holes``, ``unused_regions``: seeds outside the convex hull or in
      a part already removed;
    - ``triangle_region``: per mesh triangle, the region row that set its attribute (-1 none);
    - ``line_segment``: per mesh line, the input segment it is a piece of;
    - ``flips``: edge flips done (recovery and restoration);
    - ``new_points``: (k, 2) coordinates of the points the crossings added (those
      in the mesh: its last k nodes, in creation order).
    """

    point_index: np.ndarray
    merged_points: np.ndarray
    intersections: np.ndarray
    vertex_splits: np.ndarray
    overlaps: np.ndarray
    dropped_segments: np.ndarray
    unused_holes: np.ndarray
    unused_regions: np.ndarray
    triangle_region: np.ndarray
    line_segment: np.ndarray
    flips: int = 0
    new_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def summary(self) -> list:
        """One sentence per thing done to the input, or a single sentence when nothing was."""
        out = []

        def say(n, one, several, tail=""):
            if n:
                out.append(f"{n:,} {one if n == 1 else several}{tail}.")

        say(len(self.merged_points), "point coincided with another and was merged",
            "points coincided with others and were merged")
        say(len(self.intersections), "crossing of two segments was split at a node there",
            "crossings of two segments were split at nodes there")
        say(len(self.vertex_splits), "time a segment passed through a vertex and was split there",
            "times a segment passed through a vertex and was split there")
        say(len(self.overlaps), "pair of collinear segments overlapped", "pairs of collinear segments overlapped",
            " (shared edges keep the first segment's marker)")
        say(len(self.dropped_segments), "segment lies in a hole or outside the domain and was dropped",
            "segments lie in holes or outside the domain and were dropped")
        say(int((self.point_index < 0).sum()), "point lies in a hole or outside the domain and was left out",
            "points lie in holes or outside the domain and were left out")
        say(len(self.unused_holes), "hole seed lies outside the domain (or in a part already removed) and was ignored",
            "hole seeds lie outside the domain (or in parts already removed) and were ignored")
        say(len(self.unused_regions), "region seed lies outside the domain and was ignored",
            "region seeds lie outside the domain and were ignored")
        return out or ["Every point and segment went into the mesh unchanged."]


@njit(**_JIT)
def _vertex_handles(tri, nt, n):
    """A half-edge leaving each vertex (the last one in storage order), -1 for a vertex on no triangle."""
    vh = np.full(n, -1, dtype=np.int32)
    for e in range(3 * nt):
        if tri[e] >= 0:
            vh[tri[e]] = e
    return vh


# -- the Python layer ----------------------------------------------------------------------


@dataclass
class CDTArrays:
    """The CDT as the kernels hold it (phases 1-4), for the methods that continue on it.

    ``xy`` kernel points (input points in ``rank`` order, then new ones; ``npts``
    used), ``tri``/``half``/``cons`` the flat triangle, half-edge and constraint
    arrays (``nt`` triangles), ``kv`` the input segments as kernel vertex ids,
    ``alive`` the triangles inside the domain and ``region`` their region row,
    and what recovery and classification reported.
    """

    xy: np.ndarray
    tri: np.ndarray
    half: np.ndarray
    cons: np.ndarray
    nt: int
    npts: int
    rank: np.ndarray
    order: np.ndarray
    dup: np.ndarray
    kv: np.ndarray
    alive: np.ndarray
    region: np.ndarray
    hole_state: np.ndarray
    region_state: np.ndarray
    events: np.ndarray
    flips: int
    snap: float

    def vertex_handles(self) -> np.ndarray:
        """A half-edge leaving each kernel vertex (-1 for none), as the insertion kernels want it."""
        return _vertex_handles(self.tri, np.int64(self.nt), np.int64(max(self.xy.shape[0], self.npts)))


# _cdt status, beyond _OK
_NO_AREA = 1  # all points on one line, or coincident
_RECOVERY_POINTS = 2  # intersections kept making points
_RECOVERY_STUCK = 3
_NO_INTERIOR = 4


@njit(**_JIT)
def _graph_fault(pts, segs):
    """Is anything wrong that ``PlanarDomain.validate_graph`` refuses (a non-finite coordinate, a segment index
    out of range, a zero-length segment)?  And the largest |coordinate|.  One pass, no temporaries."""
    n = pts.shape[0]
    big = 0.0
    fault = False
    for i in range(n):
        for j in range(2):
            v = pts[i, j]
            if not np.isfinite(v):
                fault = True
            big = max(big, abs(v))
    for i in range(segs.shape[0]):
        a = segs[i, 0]
        b = segs[i, 1]
        if a < 0 or a >= n or b < 0 or b >= n:
            fault = True
        elif pts[a, 0] == pts[b, 0] and pts[a, 1] == pts[b, 1]:
            fault = True
    return fault, big


@njit(**_JIT)
def _cdt(pts, segs, holes, regions, seed, snap, digit, nxt):
    """Phases 1-4 in one kernel, from the domain's arrays: BRIO order, insertion, recovery and restoration,
    classification.  Returns (status, then the fields of ``CDTArrays`` in order); status is _OK or one of
    the _NO_AREA ... _NO_INTERIOR codes (the arrays are then unusable)."""
    n = pts.shape[0]
    ns = segs.shape[0]
    # 1. insert
    order = _order(pts, seed, digit, nxt)
    xy0 = _gather(pts, order)
    rank = np.empty(n, dtype=np.int64)
    for i in range(n):
        rank[order[i]] = i
    size = 3 * (2 * n + 2)
    tri = np.empty(size + 96, dtype=np.int32)
    half = np.empty(size + 96, dtype=np.int32)
    dup = np.full(n, -1, dtype=np.int64)
    nt, status = _triangulate(xy0, tri, half, dup)
    kv = np.empty((ns, 2), dtype=np.int64)
    for i in range(ns):
        for j in range(2):
            v = rank[segs[i, j]]
            kv[i, j] = dup[v] if dup[v] >= 0 else v
    if status == _FEW_DISTINCT or status == _COLLINEAR:
        none = np.zeros(0, dtype=np.int64)
        return (_NO_AREA, xy0, tri, half, tri, np.int64(0), np.int64(n), rank, order, dup, kv, np.zeros(0, np.bool_),
                none, none, none, none, np.int64(0))
    # 2-3. recover the segments, restore the CDT
    max_new = ns * (ns - 1) // 2 + 4 * ns + 64
    xy, tri, half, cons, nt, npts, events, status, flips = _recover(xy0, tri, half, np.int64(nt), kv,
                                                                    np.int64(max_new), snap)
    if status != _OK:
        none = np.zeros(0, dtype=np.int64)
        return (_RECOVERY_POINTS if status == _TOO_MANY_POINTS else _RECOVERY_STUCK, xy, tri, half, cons, nt, npts,
                rank, order, dup, kv, np.zeros(0, np.bool_), none, none, none, events, flips)
    # 4. classify
    alive, region, hole_state, region_state = _classify(xy[:npts], tri, half, cons, nt, holes, regions)
    status = _NO_INTERIOR
    for t in range(nt):
        if alive[t]:
            status = _OK
            break
    return (status, xy, tri, half, cons, nt, npts, rank, order, dup, kv, alive, region, hole_state, region_state,
            events, flips)


def _kernel_inputs(domain: PlanarDomain, seed: int):
    """The domain's arrays as ``_cdt`` takes them, after the checks it relies on (MeshError with a sentence)."""
    if not isinstance(domain, PlanarDomain):
        raise MeshError("cdt needs a PlanarDomain (meshcore.domain); build one from points and segments, "
                        "PlanarDomain.from_loops or meshcore.poly.read_poly.")
    # the kernels trust indices and a domain may have been edited since it was built: check the graph again
    # (one kernel pass; validate_graph's numpy pass only runs to say what is wrong)
    pts = np.ascontiguousarray(domain.points, dtype=np.float64)
    segs = np.ascontiguousarray(domain.segments, dtype=np.int64)
    if pts.ndim != 2 or pts.shape[1] != 2 or segs.ndim != 2 or segs.shape[1] != 2:
        domain.validate_graph()
        raise MeshError("The domain's points must be an (n, 2) array and its segments an (s, 2) array.")
    fault, big = _graph_fault(pts, segs)
    if fault:
        domain.validate_graph()
        raise MeshError("The domain's points or segments are invalid.")  # validate_graph says which
    if len(domain.segment_markers) != len(segs):
        raise MeshError(f"There are {len(domain.segment_markers)} segment markers for {len(segs)} segments.")
    n = len(pts)
    if n < 3:
        raise MeshError(f"A triangulation needs at least 3 points; the domain has {n}.")
    if big > MAX_COORDINATE:
        raise MeshError(f"Coordinates must stay below {MAX_COORDINATE:.0e} in magnitude, so that the exact "
                        "predicates cannot overflow; scale the domain down first.")
    if 3 * (2 * n + 2) > (2 ** 31 - 1) // 2:
        raise MeshError(f"{n} points are more than this triangulator's int32 arrays can index.")
    holes = np.ascontiguousarray(domain.holes, dtype=np.float64).reshape(-1, 2)
    regions = np.ascontiguousarray(domain.regions, dtype=np.float64).reshape(-1, 4)
    return pts, segs, holes, regions, int(seed) & 0xFFFFFFFF, SNAP * big, _HILBERT_DIGIT, _HILBERT_NEXT


def _raise_for(status):
    """The MeshError sentence for a failed ``_cdt`` status."""
    if status == _NO_AREA:
        raise MeshError("All the domain's points lie on one line (or coincide), so it encloses no area.")
    if status == _RECOVERY_POINTS:
        raise MeshError("Segment intersections kept creating new points (more than every pair of segments "
                        "crossing would); the segments cross at angles too small for floating point.")
    if status == _RECOVERY_STUCK:
        raise MeshError("Segment recovery failed (an internal error): please report the domain that caused it.")
    if status == _NO_INTERIOR:
        raise MeshError("Every triangle lies outside the boundary or in a hole, so the domain has no interior: "
                        "check that its outer boundary is a closed loop and that no hole seed lies inside the "
                        "part to be meshed.")


def triangulate_domain(domain: PlanarDomain, seed: int = 0) -> CDTArrays:
    """Phases 1-4 of the CDT (insert, recover, restore, classify) on the kernel's arrays; MeshError for bad domains."""
    args = _kernel_inputs(domain, seed)
    status, xy, tri, half, cons, nt, npts, rank, order, dup, kv, alive, region, hole_state, region_state, events, \
        flips = _cdt(*args)
    _raise_for(status)
    return CDTArrays(xy, tri, half, cons, int(nt), int(npts), rank, order, dup, kv, alive, region, hole_state,
                     region_state, events, int(flips), args[5])


def cdt_full(domain: PlanarDomain, seed: int = 0):
    """The constrained Delaunay triangulation of ``domain`` and a ``CDTReport``; see the module docstring.

    ``seed`` fixes the kernel's randomized insertion order, and so the choice
    among cocircular ties.  Raises MeshError for an unusable domain.
    """
    c = triangulate_domain(domain, seed)
    pts, seg_in = domain.points, domain.segments
    n, ns = len(pts), len(seg_in)
    xy, tri, half, cons, nt, npts, rank = c.xy[: c.npts], c.tri, c.half, c.cons, c.nt, c.npts, c.rank
    alive, region, hole_state, region_state, events, flips = (
        c.alive, c.region, c.hole_state, c.region_state, c.events, c.flips)
    order, dup = c.order, c.dup
    regions = np.ascontiguousarray(domain.regions, dtype=np.float64).reshape(-1, 4)

    # 5. extract: nodes (input order, then new points), triangles, lines
    tris_k = tri[:3 * nt].reshape(nt, 3)[alive]
    used = np.zeros(npts, dtype=bool)
    used[tris_k.ravel()] = True
    kept = np.concatenate([rank[np.flatnonzero(used[rank])], n + np.flatnonzero(used[n:])])
    node = np.full(npts, -1, dtype=np.int64)
    node[kept] = np.arange(len(kept))
    points_out = xy[kept]
    tris_out = node[tris_k]
    ends = np.ascontiguousarray(pts[seg_in].reshape(-1, 4))
    a_k, b_k, line_seg = _segment_lines(xy, tri, half, cons, alive, nt, ends)
    lines_out = np.column_stack([node[a_k], node[b_k]])
    line_entity = domain.segment_markers[line_seg].astype(np.int32)

    reg = region[alive]
    attr = np.where(reg >= 0, regions[np.maximum(reg, 0), 2] if len(regions) else 0.0, 0.0)
    mesh = classified_mesh(points_out, tris_out, lines_out, line_entity, attr)

    # the report, in input indices and mesh nodes
    ev = events.reshape(-1, 4)
    kernel_of_point = np.where(dup[rank] >= 0, dup[rank], rank)
    point_index = node[kernel_of_point]
    merged = np.flatnonzero(dup[rank] >= 0)
    merged_points = np.column_stack([merged, order[dup[rank[merged]]]]).astype(np.int64)
    cross_ev = ev[ev[:, 0] == _EV_CROSS]
    intersections = np.column_stack([cross_ev[:, 1], cross_ev[:, 2], node[cross_ev[:, 3]]]).astype(np.int64)
    split_ev = ev[ev[:, 0] == _EV_SPLIT]
    vertex_splits = np.column_stack([split_ev[:, 1], node[split_ev[:, 3]]]).astype(np.int64)
    over = ev[ev[:, 0] == _EV_OVERLAP][:, 1:3]
    overlaps = np.unique(np.sort(over, axis=1), axis=0) if len(over) else np.zeros((0, 2), np.int64)
    absorbed = np.zeros(ns, dtype=bool)
    absorbed[over[:, 0]] = True
    has_line = np.zeros(ns, dtype=bool)
    has_line[line_seg] = True
    dropped = np.flatnonzero(~has_line & ~absorbed)
    report = CDTReport(
        point_index=point_index,
        merged_points=merged_points,
        intersections=intersections,
        vertex_splits=vertex_splits,
        overlaps=overlaps.astype(np.int64),
        dropped_segments=dropped,
        unused_holes=np.flatnonzero(hole_state != 1),
        unused_regions=np.flatnonzero(region_state != 1),
        triangle_region=reg,
        line_segment=line_seg,
        flips=int(flips),
        new_points=points_out[np.count_nonzero(kept < n):].copy(),
    )
    return mesh, report


def cdt(domain: PlanarDomain, seed: int = 0) -> Mesh:
    """The constrained Delaunay triangulation of ``domain`` as a Mesh (``cdt_full`` also gives the report)."""
    return cdt_full(domain, seed)[0]
