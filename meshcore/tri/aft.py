"""Advancing front triangulation (Lo 1985; Peraire et al. 1987; Löhner and Parikh 1988).

    aft(domain, size=None, min_angle=None, max_area=None, keep_boundary=False, smooth=True, budget=None)
        -> (Mesh, AFTReport)

Phases:

1. front: the domain's segments are divided by the size field h
   (``boundary.discretise``, unless ``keep_boundary``).  Their constrained
   Delaunay triangulation (``cdt.triangulate_domain``) says which side of each
   segment is inside: every segment half-edge with a kept triangle on its
   left becomes a front edge a -> b, the unmeshed region on its left.  A
   segment with the domain on both sides (an internal segment, a slit) enters
   the front twice, once per orientation.  The front lives in flat arrays: a
   hash table maps (a, b) to the edge's slot, each vertex counts its front
   edges, and a uniform bucket grid holds the front vertices and (by bounding
   box) the front edges.
2. advance: the facet is the front edge of the shortest length class (a
   min-heap keyed by the bin, ``BIN`` = 20% wide, of the length, then by the
   order of creation: within a class the oldest, so the front advances in
   layers).  With L its length, M its midpoint and n its left normal, the
   ideal point is P = M + n sqrt(delta^2 - L^2 / 4), where
   delta = h(centroid of the ideal triangle) clamped to [0.55 L, 2 L]
   (an equilateral triangle when delta = L).  Candidates: the live front
   vertices w left of a -> b within ``SEARCH`` delta of P, by distance; those
   within ``CLOSE`` delta come before P (closing the front), P itself only if
   no front vertex lies within ``NEAR_VERTEX`` delta and no front edge within
   ``NEAR_EDGE`` delta of it, then the other vertices, then P at reduced
   heights (``REDUCED``).  The triangle (a, b, c) is formed with the first
   candidate c such that orient2d(a, b, c) > 0, no front edge near it crosses
   or touches its new edges a-c, c-b other than at shared vertices, and no
   front vertex lies in the closed triangle (all exact ``orient2d``).  Then
   the triangle lies in the unmeshed region: its interior is connected, meets
   no front edge and touches the facet's left side.  The front is updated:
   a -> b leaves, and for each new edge either its reverse leaves (the front
   closes there) or it enters.  Every test of a facet reads one list of the
   front vertices and edges in the grid cells over the box of half-side
   ``SEARCH`` delta about P (``_gather``: each triangle tried and each disc
   tested lies in that box).  The kernel also records each triangle's
   half-edge twins as the front closes over them, for the smoothing, and
   returns every ``PAUSE_EVERY`` triangles (progress, cancel); it goes on from
   the live front edges in slot order with their postponements, so a paused
   run gives the same mesh.
3. close: a facet with no valid candidate is postponed (re-queued, up to
   ``TRIES`` times, after the others of its length).  When the heap is empty,
   or the budget of triangles is spent, the front edges left bound pockets;
   those are triangulated by the constrained Delaunay kernel (``cdt`` on the
   pocket loops as a ``PlanarDomain``, triangles kept by flooding from the
   front edges' inner sides), so the mesh always closes on a valid domain.
   The report counts pockets and their triangles.
4. improve: ``SWEEPS`` Laplacian sweeps of the placed points
   (``frontal._smooth`` on the triangles' half-edges: each moves to its
   neighbours' mean only when every triangle around it stays strictly
   counter-clockwise by exact orient2d, so nothing inverts or leaves the
   domain); every node of the domain stays.  Measured on the unit square at
   h = 0.005: mean radius ratio 0.99924 and smallest angle 41.1 degrees in
   0.04 s, against 0.99919 and 38.8 in 0.35 s with optimize's constrained
   smoothing and quality swaps.
5. polish: the stars of the worst triangles (under ``POLISH_BELOW``
   degrees, at most 1% of them) are smoothed by max-min optimisation
   (``optimize.polish``); every node of the domain stays (the boundary's, as the front had them, and
   the free points).

Sizes inside the kernel come from a bilinear background grid of h
(``frontal._size_grid``), graded from the boundary's own spacing where it
differs much from h: a segment longer than ``OVERSIZED`` h raises the grid
to max(h, L - ``GRADE`` d) around it (d the distance to it): a front cannot
shrink its facets much faster, and small triangles would otherwise crowd the
long facets (taken last) into slivers; a segment shorter than
``UNDERSIZED`` h lowers it to min(h, L + ``GRADE_UP`` d), so the first
layer on a fine boundary is near-equilateral instead of spikes of apex
2 asin(L / 2h), and the sizes grow from the boundary as Gmsh's
extend-from-boundary sizes do.

The output is built by ``tri.assemble`` and has the layout of ``cdt_full``: a
triangle block with entity ids and "region" cell data (flooded from the
region seeds across non-segment edges), a line block with one line per
segment piece (entity = marker), and nodes classified (1, marker) on
segments, (2, region entity) elsewhere.  Free points of the domain that lie
inside it enter the front as isolated vertices (candidates that no triangle
may cover), so they are mesh nodes (unless a pocket the fallback closes
holds one); the smoothing keeps every domain point fixed.

Guarantee: on a valid domain (segments that neither cross nor touch, no
coincident points) the mesh is valid, counter-clockwise, covers the domain
exactly and contains every (discretised) segment and boundary node unchanged.
No angle bound is proven (the front is a heuristic; pockets closed by the
fallback can hold poor triangles); ``min_angle`` is checked and reported.
Termination: each pop forms a triangle (at most ``budget``) or postpones an
edge (at most ``TRIES`` times per edge ever created).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..domain import PlanarDomain
from ..errors import MeshError
from ..flat import grow, grow_rows, heap_pop, heap_push, hold as _hold
from ..predicates import orient2d
from ..progress import Progress
from .assemble import assemble
from .boundary import discretise
from .cdt import triangulate_domain
from .frontal import _size_at, _size_grid, _smooth
from .regions import area_excess, bound_lines, method_field

_JIT = {"cache": True, "nogil": True}
# small helpers the kernel calls per facet or per front item, inlined: a call with array arguments costs two
# atomic reference counts per array unless numba can prune them (measured: they were most of the kernel's time)
_INLINE = {"cache": True, "nogil": True, "inline": "always"}

SQ3 = np.sqrt(3.0)
CLOSE = 0.7  # front vertices within CLOSE * delta of the ideal point are tried before it
SEARCH = 1.3  # front vertices within SEARCH * delta of the ideal point are candidates at all
NEAR_VERTEX = 0.5  # the ideal point is refused within NEAR_VERTEX * delta of a front vertex
NEAR_EDGE = 0.3  # ... or within NEAR_EDGE * delta of a front edge
SHRINK, STRETCH = 0.55, 2.0  # delta is clamped to [SHRINK L, STRETCH L]
REDUCED = (0.7, 0.45, 0.25)  # heights (of the ideal one) tried when every candidate failed
BIN = 0.2  # facets are taken shortest first; with BIN > 0 by length bins of that relative width, oldest first
SWEEPS = 5  # Laplacian sweeps of the final smoothing
POLISH_BELOW = 46.0  # degrees: the worst triangles under this get their stars polished (optimize.polish)
OVERSIZED = 1.5  # a segment longer than this times h grades the sizes around it (``_boundary_grading``)
GRADE = 0.7  # ... by this slope, about the fastest a front shrinks
UNDERSIZED = 0.8  # a segment shorter than this times h grades the sizes around it, up from its length,
GRADE_UP = 0.2  # ... by this slope
PAUSE_EVERY = 100_000  # triangles between two pauses of the kernel (progress, cancel)
TRIES = 3  # a facet is postponed at most this many times before it is left to the pocket fallback
CELLS = 1 << 21  # at most this many bucket-grid cells
CELL = 2.0  # bucket side over the side of the box's share per expected triangle (about 1.3 h)


# -- the heap key of a facet (the heap itself: meshcore.flat) -------------------------------------


@njit(**_INLINE)
def _key(length, later, lbin):
    """The heap key of a facet (least first): its length times ``later`` (>= 1 once postponed), or with
    ``lbin`` = log(1 + BIN) > 0 the bin of relative width BIN that holds it, so that within a bin the slot (the
    order of creation) decides and the front advances in layers."""
    v = length * later
    if lbin > 0.0:
        v = np.floor(np.log(v) / lbin)
    return v


# -- the hash table of front edges: (a, b) -> slot --------------------------------------------------
# (array helpers end in one return with every array held to it, ``_hold``: no reference counts per call)

_EMPTY = -1
_GONE = -2


@njit(**_INLINE)
def _hash(a, b, mask):
    return ((a * 73856093) ^ (b * 19349663)) & mask


@njit(**_JIT)
def _where(tab, ea, eb, a, b):
    """The table position holding edge a -> b, or -1 (``tab[pos]`` is its slot; ``_GONE`` there drops it)."""
    mask = tab.shape[0] - 1
    i = _hash(a, b, mask)
    pos = -1
    while True:
        s = tab[i]
        if s == _EMPTY:
            break
        if s >= 0 and ea[s] == a and eb[s] == b:
            pos = i
            break
        i = (i + 1) & mask
    _hold(tab, ea, eb)
    return pos


@njit(**_JIT)
def _put(tab, ea, eb, s):
    mask = tab.shape[0] - 1
    i = _hash(ea[s], eb[s], mask)
    while tab[i] >= 0:
        i = (i + 1) & mask
    tab[i] = s
    _hold(tab, ea, eb)


@njit(**_JIT)
def _rehash(tab, ea, eb, live):
    """A fresh table, at least 4 times the live edges (a power of two), holding the live slots of ``tab``."""
    m = 64
    while m < 4 * live:
        m *= 2
    out = np.full(m, _EMPTY, dtype=np.int64)
    for i in range(tab.shape[0]):
        if tab[i] >= 0:
            _put(out, ea, eb, tab[i])
    return out


# -- the bucket grid -------------------------------------------------------------------------------


@njit(**_INLINE)
def _cell_range(x0, y0, x1, y1, ox, oy, cs, nx, ny):
    """Cells (i0, i1, j0, j1) covering the box [x0, x1] x [y0, y1], clamped to the grid."""
    i0 = int(min(max((x0 - ox) / cs, 0.0), nx - 1.0))
    i1 = int(min(max((x1 - ox) / cs, 0.0), nx - 1.0))
    j0 = int(min(max((y0 - oy) / cs, 0.0), ny - 1.0))
    j1 = int(min(max((y1 - oy) / cs, 0.0), ny - 1.0))
    return i0, i1, j0, j1


@njit(**_INLINE)
def _cell_of(x, y, ox, oy, cs, nx, ny):
    i = int(min(max((x - ox) / cs, 0.0), nx - 1.0))
    j = int(min(max((y - oy) / cs, 0.0), ny - 1.0))
    return i * ny + j


@njit(**_JIT)
def _link(head, item, nxt, n, c, it):
    """Entry n (the caller made room) holds ``it`` at the head of cell c's list."""
    item[n] = it
    nxt[n] = head[c]
    head[c] = n
    _hold(head, item, nxt)


@njit(**_INLINE)
def _edge_box(ax, ay, bx, by, ox, oy, cs, nx, ny):
    """The cells (i0, i1, j0, j1) of the bounding box of the edge (ax, ay)-(bx, by): it is listed in each."""
    return _cell_range(min(ax, bx), min(ay, by), max(ax, bx), max(ay, by), ox, oy, cs, nx, ny)


@njit(**_JIT)
def _gather(head, item, nxt, live, mark, stamp, i0, i1, j0, j1, ny, out):
    """Write to ``out`` each live item of the cells i0..i1 x j0..j1 once (``mark`` set to ``stamp``: an edge is
    listed in every cell its box meets), unlinking the dead entries met; returns their count, which may exceed
    what ``out`` holds (the caller then grows it and gathers again with a new stamp).  Front vertices and
    front edges share it: ``live`` is their own flag array."""
    k = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            c = i * ny + j
            prev = -1
            e = head[c]
            while e >= 0:
                w = item[e]
                ne_ = nxt[e]
                if not live[w]:
                    if prev < 0:
                        head[c] = ne_
                    else:
                        nxt[prev] = ne_
                else:
                    if mark[w] != stamp:
                        mark[w] = stamp
                        if k < out.shape[0]:
                            out[k] = w
                        k += 1
                    prev = e
                e = ne_
    _hold(head, item, nxt, live, mark, out)
    return k


# -- exact tests -------------------------------------------------------------------------------------


@njit(**_JIT)
def _same_ray(sx, sy, xx, xy_, yx, yy):
    """For y collinear with s -> x: does y lie on the open ray from s through x?  (exact comparisons)"""
    return ((xx > sx) == (yx > sx) and (xx < sx) == (yx < sx)
            and (xy_ > sy) == (yy > sy) and (xy_ < sy) == (yy < sy)
            and not (yx == sx and yy == sy))


@njit(**_JIT)
def _conflict(u, v, p, q, ux, uy, vx, vy, px, py, qx, qy):
    """Do the new edge u-v and the front edge p-q (vertex ids, -1 for the new point, and their coordinates)
    meet other than at a shared vertex?  Exact orient2d; touching counts as meeting.  Scalars only: it runs
    for every front edge near every triangle tried, and an array argument would cost reference counts."""
    if (u == p and v == q) or (u == q and v == p):
        return False
    # disjoint bounding boxes (exact comparisons): they cannot meet
    if (max(ux, vx) < min(px, qx) or max(px, qx) < min(ux, vx) or max(uy, vy) < min(py, qy)
            or max(py, qy) < min(uy, vy)):
        return False
    if u == p or u == q or v == p or v == q:
        # one shared end s: they meet elsewhere only when collinear and pointing the same way
        if u == p or u == q:
            sx, sy, xx, x_y = ux, uy, vx, vy
        else:
            sx, sy, xx, x_y = vx, vy, ux, uy
        if p == u or p == v:
            yx, yy = qx, qy
        else:
            yx, yy = px, py
        if orient2d(sx, sy, xx, x_y, yx, yy) != 0.0:
            return False
        return _same_ray(sx, sy, xx, x_y, yx, yy)
    o1 = orient2d(ux, uy, vx, vy, px, py)
    o2 = orient2d(ux, uy, vx, vy, qx, qy)
    if (o1 > 0.0 and o2 > 0.0) or (o1 < 0.0 and o2 < 0.0):
        return False
    o3 = orient2d(px, py, qx, qy, ux, uy)
    o4 = orient2d(px, py, qx, qy, vx, vy)
    if (o3 > 0.0 and o4 > 0.0) or (o3 < 0.0 and o4 < 0.0):
        return False
    if o1 == 0.0 and o2 == 0.0:  # collinear: do the intervals overlap (along the longer axis)?
        if abs(vx - ux) >= abs(vy - uy):
            return max(min(ux, vx), min(px, qx)) <= min(max(ux, vx), max(px, qx))
        return max(min(uy, vy), min(py, qy)) <= min(max(uy, vy), max(py, qy))
    return True


@njit(**_JIT)
def _seg_dist2(x, y, ax, ay, bx, by):
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else ((x - ax) * dx + (y - ay) * dy) / ll
    t = min(max(t, 0.0), 1.0)
    ex = ax + t * dx - x
    ey = ay + t * dy - y
    return ex * ex + ey * ey


# -- the advancing kernel ------------------------------------------------------------------------------


@njit(**_JIT)
def _advance(xy, npts, vfree, ea0, eb0, et0, eh0, tris, half, vh, ntri, g, gx0, gy0, gdx, gdy, ox, oy, cs, nx, ny,
             stop, prm, tries):
    """The advancing front from the oriented edges (ea0[i] -> eb0[i], postponed et0[i] times, eh0[i] the
    half-edge of the triangle on their right or -1) until the heap is empty or ``stop`` triangles exist.
    ``prm``: CLOSE, SEARCH, NEAR_VERTEX, NEAR_EDGE, SHRINK, STRETCH, BIN, then the REDUCED heights.

    Triangles are appended to ``tris`` from ``ntri`` on, with their half-edge twins (``half``, -1 on the
    boundary) and a half-edge out of each vertex (``vh``), as the front closes over them.  Called again with
    the live edges it returns (in slot order, with their postponements and half-edges) it goes on as if it
    had not stopped: the heap's order is the key, then the slot.

    Returns (xy, npts, vfree, tris, half, vh, ntri, ea, eb, ealive, etry, eh, nslots, nheap, stats) with
    stats = (closures, placed, reduced, postponed, abandoned).
    """
    close_f = prm[0]
    search_f = prm[1]
    nv_f = prm[2]
    ne_f = prm[3]
    lo_f = prm[4]
    hi_f = prm[5]
    lbin = np.log1p(prm[6]) if prm[6] > 0.0 else 0.0
    nred = prm.shape[0] - 7
    m0 = ea0.shape[0]
    cap = 4 * m0 + 2 * min(stop - ntri, xy.shape[0]) + 16  # grown as needed
    ea = np.empty(cap, np.int64)
    eb = np.empty(cap, np.int64)
    ealive = np.zeros(cap, np.bool_)
    etry = np.zeros(cap, np.int64)
    eh = np.empty(cap, np.int64)
    emark = np.zeros(cap, np.int64)
    nv = xy.shape[0]
    vdeg = np.zeros(nv, np.int64)
    vlive = np.zeros(nv, np.bool_)  # a front vertex: on a front edge, or a free point not yet used
    vmark = np.zeros(nv, np.int64)
    tab = np.full(64, _EMPTY, dtype=np.int64)
    tab_used = 0
    live = 0
    ncell = nx * ny
    vhead = np.full(ncell, -1, np.int64)
    vitem = np.empty(max(16, 2 * npts), np.int64)
    vnxt = np.empty(max(16, 2 * npts), np.int64)
    nvent = 0
    ehead = np.full(ncell, -1, np.int64)
    eitem = np.empty(max(16, 4 * m0), np.int64)
    enxt = np.empty(max(16, 4 * m0), np.int64)
    neent = 0
    hk = np.empty(max(16, 2 * m0), np.float64)
    hs = np.empty(max(16, 2 * m0), np.int64)
    ht = np.empty(max(16, 2 * m0), np.int64)
    nh = 0
    stats = np.zeros(5, np.int64)
    vbuf = np.empty(256, np.int64)  # the front vertices and edges near the facet's ideal point
    ebuf = np.empty(256, np.int64)
    cand = np.empty(256, np.int64)  # candidates: some of vbuf
    cdist = np.empty(256, np.float64)
    it = 0  # the facet's stamp in vmark / emark

    # the initial front
    tab = _rehash(tab, ea, eb, m0)
    for i in range(m0):
        a = ea0[i]
        b = eb0[i]
        ea[i] = a
        eb[i] = b
        ealive[i] = True
        etry[i] = et0[i]
        eh[i] = eh0[i]
        _put(tab, ea, eb, i)
        tab_used += 1
        vdeg[a] += 1
        vdeg[b] += 1
        i0, i1, j0, j1 = _edge_box(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], ox, oy, cs, nx, ny)
        if neent + (i1 - i0 + 1) * (j1 - j0 + 1) > eitem.shape[0]:
            eitem = grow(eitem, neent + (i1 - i0 + 1) * (j1 - j0 + 1))
            enxt = grow(enxt, eitem.shape[0])
        for gi in range(i0, i1 + 1):
            for gj in range(j0, j1 + 1):
                _link(ehead, eitem, enxt, neent, gi * ny + gj, i)
                neent += 1
        if etry[i] <= tries:
            key = _key(np.hypot(xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]), 1.0 + etry[i], lbin)
            hk, hs, ht, nh = heap_push(hk, hs, ht, nh, key, i, etry[i], True)
    live = m0
    nslots = m0
    for v in range(npts):
        vlive[v] = vdeg[v] > 0 or vfree[v]
        if vlive[v]:
            if nvent + 1 > vitem.shape[0]:
                vitem = grow(vitem, nvent + 1)
                vnxt = grow(vnxt, vitem.shape[0])
            _link(vhead, vitem, vnxt, nvent, _cell_of(xy[v, 0], xy[v, 1], ox, oy, cs, nx, ny), v)
            nvent += 1

    need = 0  # front items a facet's neighbourhood held beyond the buffers, or grid entries beyond eitem
    while nh > 0 and ntri < stop:
        # room for at least one more facet, made out here: no array is rebound in the loop below, because
        # numba reference-counts every array rebound in a loop at each of its iterations (that was most of
        # the kernel's time)
        if npts + 1 > xy.shape[0]:
            xy = grow_rows(xy, npts + 1)
            vdeg = grow(vdeg, xy.shape[0])
            vfree = grow(vfree, xy.shape[0])
            vlive = grow(vlive, xy.shape[0])
            vmark = grow(vmark, xy.shape[0])
            vh = grow(vh, xy.shape[0])
        if nslots + 2 > ea.shape[0]:
            ea = grow(ea, nslots + 2)
            eb = grow(eb, ea.shape[0])
            ealive = grow(ealive, ea.shape[0])
            etry = grow(etry, ea.shape[0])
            eh = grow(eh, ea.shape[0])
            emark = grow(emark, ea.shape[0])
        if 3 * ntri + 3 > tris.shape[0]:
            tris = grow(tris, 3 * ntri + 3)
            half = grow(half, tris.shape[0])
        if nh + 2 > hk.shape[0]:
            hk = grow(hk, nh + 2)
            hs = grow(hs, hk.shape[0])
            ht = grow(ht, hk.shape[0])
        if nvent + 1 > vitem.shape[0]:
            vitem = grow(vitem, nvent + 1)
            vnxt = grow(vnxt, vitem.shape[0])
        if neent + need > eitem.shape[0]:
            eitem = grow(eitem, neent + need)
            enxt = grow(enxt, eitem.shape[0])
        if 2 * (tab_used + 2) > tab.shape[0]:
            tab = _rehash(tab, ea, eb, live + 2)
            tab_used = live
        if need > vbuf.shape[0]:  # (need: the larger of the two wants; room for both is harmless)
            vbuf = np.empty(2 * need, np.int64)
            ebuf = np.empty(2 * need, np.int64)
            cand = np.empty(2 * need, np.int64)
            cdist = np.empty(2 * need, np.float64)
        need = 0
        while nh > 0 and ntri < stop:
            if (npts + 1 > xy.shape[0] or nslots + 2 > ea.shape[0] or 3 * ntri + 3 > tris.shape[0]
                    or nh + 2 > hk.shape[0] or nvent + 1 > vitem.shape[0] or 2 * (tab_used + 2) > tab.shape[0]):
                break
            _, s, stamp, nh = heap_pop(hk, hs, ht, nh, True)
            if not ealive[s] or stamp != etry[s]:
                continue
            a = ea[s]
            b = eb[s]
            ax = xy[a, 0]
            ay = xy[a, 1]
            bx = xy[b, 0]
            by = xy[b, 1]
            dx = bx - ax
            dy = by - ay
            L = np.hypot(dx, dy)
            nxv = -dy / L
            nyv = dx / L
            mx = 0.5 * (ax + bx)
            my = 0.5 * (ay + by)
            # delta: h at the centroid of the ideal triangle, clamped to [lo_f L, hi_f L]
            delta = _size_at(g, gx0, gy0, gdx, gdy, mx, my)
            for _ in range(2):
                delta = min(max(delta, lo_f * L), hi_f * L)
                hgt = np.sqrt(delta * delta - 0.25 * L * L)
                delta = _size_at(g, gx0, gy0, gdx, gdy, mx + nxv * hgt / 3.0, my + nyv * hgt / 3.0)
            delta = min(max(delta, lo_f * L), hi_f * L)
            hgt = np.sqrt(delta * delta - 0.25 * L * L)
            px = mx + nxv * hgt
            py = my + nyv * hgt

            # one walk of the grid per facet: the front vertices and edges in the cells over the box of half-side
            # r = SEARCH delta about P.  Every triangle tried lies in that box (a and b are delta from P, candidates
            # within r, reduced points between M and P), and so does every disc ``_clear`` tests, so each test
            # sees every front item that can decide it (and some more, which its exact test dismisses).
            r = search_f * delta
            i0, i1, j0, j1 = _cell_range(px - r, py - r, px + r, py + r, ox, oy, cs, nx, ny)
            it += 1
            kv = _gather(vhead, vitem, vnxt, vlive, vmark, it, i0, i1, j0, j1, ny, vbuf)
            ke = _gather(ehead, eitem, enxt, ealive, emark, it, i0, i1, j0, j1, ny, ebuf)
            if kv > vbuf.shape[0] or ke > ebuf.shape[0]:
                # (rare) the buffers need room: the facet goes back as it was, the loop out there makes room,
                # and it is taken again first (the same key and slot), so nothing changes
                need = max(kv, ke)
                _, _, _, nh = heap_push(hk, hs, ht, nh, _key(L, 1.0 + etry[s], lbin), s, etry[s], True)
                break

            # candidate front vertices left of a -> b, by distance to P
            nc = 0
            near_v = np.inf  # distance from P to the nearest live front vertex other than a, b
            for i in range(kv):
                w = vbuf[i]
                if w == a or w == b:
                    continue
                dd = np.hypot(xy[w, 0] - px, xy[w, 1] - py)
                near_v = min(near_v, dd)
                if dd > r or orient2d(ax, ay, bx, by, xy[w, 0], xy[w, 1]) <= 0.0:
                    continue
                j = nc
                while j > 0 and cdist[j - 1] > dd:
                    cand[j] = cand[j - 1]
                    cdist[j] = cdist[j - 1]
                    j -= 1
                cand[j] = w
                cdist[j] = dd
                nc += 1

            # the order: close vertices, P, far vertices, P at reduced heights
            chosen = -2  # -2 none, -1 the new point (qx, qy), else a vertex
            qx = 0.0
            qy = 0.0
            ci = 0
            phase = 0
            red = 0
            while chosen == -2:
                w = -1
                tx = 0.0
                ty = 0.0
                rad = 0.0
                if phase == 0:
                    if ci < nc and cdist[ci] < close_f * delta:
                        w = cand[ci]
                        ci += 1
                    else:
                        phase = 1
                        continue
                elif phase == 1:
                    phase = 2
                    if near_v < nv_f * delta:
                        continue
                    tx = px
                    ty = py
                    rad = ne_f * delta
                elif phase == 2:
                    if ci < nc:
                        w = cand[ci]
                        ci += 1
                    else:
                        phase = 3
                        continue
                else:
                    if red >= nred:
                        break
                    f = prm[7 + red]
                    red += 1
                    tx = mx + nxv * hgt * f
                    ty = my + nyv * hgt * f
                    rad = ne_f * f * hgt
                if w < 0 and not _clear(xy, ea, eb, tx, ty, rad, s, ebuf, ke):
                    continue
                # can (a, b, w) be formed (w = -1: the new point (tx, ty))?  It must be counter-clockwise, its new
                # edges a-w, w-b must meet no front edge other than at shared vertices, and no front vertex other
                # than a, b, w may lie in the closed triangle (exact orient2d throughout).  Here in the kernel's
                # body, not in a helper: a helper taking these arrays and calling orient2d pays reference counts
                # on every call (numba cannot prune them around a call that may allocate).
                cx = tx if w < 0 else xy[w, 0]
                cy = ty if w < 0 else xy[w, 1]
                ok = orient2d(ax, ay, bx, by, cx, cy) > 0.0
                if ok:
                    for i in range(ke):
                        e = ebuf[i]
                        if e == s:
                            continue
                        p = ea[e]
                        q = eb[e]
                        if (_conflict(a, w, p, q, ax, ay, cx, cy, xy[p, 0], xy[p, 1], xy[q, 0], xy[q, 1])
                                or _conflict(w, b, p, q, cx, cy, bx, by, xy[p, 0], xy[p, 1], xy[q, 0], xy[q, 1])):
                            ok = False
                            break
                if ok:
                    x0 = min(ax, bx, cx)
                    x1 = max(ax, bx, cx)
                    y0 = min(ay, by, cy)
                    y1 = max(ay, by, cy)
                    for i in range(kv):
                        u = vbuf[i]
                        if u == a or u == b or u == w:
                            continue
                        ux = xy[u, 0]
                        uy = xy[u, 1]
                        if ux < x0 or ux > x1 or uy < y0 or uy > y1:
                            continue
                        if (orient2d(ax, ay, bx, by, ux, uy) >= 0.0 and orient2d(bx, by, cx, cy, ux, uy) >= 0.0
                                and orient2d(cx, cy, ax, ay, ux, uy) >= 0.0):
                            ok = False
                            break
                if ok:
                    chosen = w
                    qx = tx
                    qy = ty
                    if phase == 3:
                        stats[2] += 1

            if chosen == -2:
                etry[s] += 1
                stats[3] += 1
                if etry[s] <= tries:  # (heap_push has room: its arrays come back unchanged)
                    _, _, _, nh = heap_push(hk, hs, ht, nh, _key(L, 1.0 + etry[s], lbin), s, etry[s], True)
                else:
                    stats[4] += 1
                continue
            cx = qx if chosen < 0 else xy[chosen, 0]
            cy = qy if chosen < 0 else xy[chosen, 1]
            i0, i1, j0, j1 = _edge_box(ax, ay, cx, cy, ox, oy, cs, nx, ny)
            cells = (i1 - i0 + 1) * (j1 - j0 + 1)
            i0, i1, j0, j1 = _edge_box(cx, cy, bx, by, ox, oy, cs, nx, ny)
            cells += (i1 - i0 + 1) * (j1 - j0 + 1)
            if neent + cells > eitem.shape[0]:  # (rare) the grid needs room: as above
                need = cells
                _, _, _, nh = heap_push(hk, hs, ht, nh, _key(L, 1.0 + etry[s], lbin), s, etry[s], True)
                break

            # form (a, b, c) and update the front
            if chosen == -1:
                c = npts
                xy[c, 0] = qx
                xy[c, 1] = qy
                vdeg[c] = 0
                vfree[c] = False
                vmark[c] = 0
                vh[c] = -1
                npts += 1
                _link(vhead, vitem, vnxt, nvent, _cell_of(qx, qy, ox, oy, cs, nx, ny), c)
                nvent += 1
                stats[1] += 1
            else:
                c = chosen
                vfree[c] = False
                stats[0] += 1
            t3 = 3 * ntri
            tris[t3] = a
            tris[t3 + 1] = b
            tris[t3 + 2] = c
            vh[a] = t3
            vh[b] = t3 + 1
            vh[c] = t3 + 2
            # half-edge t3 + k runs from corner k to corner k + 1: a -> b faces the triangle that made the facet
            half[t3] = eh[s]
            if eh[s] >= 0:
                half[eh[s]] = t3
            ntri += 1
            ealive[s] = False
            tab[_where(tab, ea, eb, a, b)] = _GONE
            live -= 1
            vdeg[a] -= 1
            vdeg[b] -= 1
            for side in range(2):
                u = a if side == 0 else c
                v = c if side == 0 else b
                mine = t3 + 2 if side == 0 else t3 + 1  # the triangle's half-edge v -> u
                pos = _where(tab, ea, eb, v, u)
                if pos >= 0:  # the front closes along u-v
                    t = tab[pos]
                    tab[pos] = _GONE
                    half[mine] = eh[t]
                    if eh[t] >= 0:
                        half[eh[t]] = mine
                    ealive[t] = False
                    live -= 1
                    vdeg[u] -= 1
                    vdeg[v] -= 1
                    continue
                half[mine] = -1  # until the front closes over u -> v
                t = nslots
                nslots += 1
                ea[t] = u
                eb[t] = v
                ealive[t] = True
                etry[t] = 0
                eh[t] = mine
                emark[t] = 0
                _put(tab, ea, eb, t)
                tab_used += 1
                live += 1
                vdeg[u] += 1
                vdeg[v] += 1
                i0, i1, j0, j1 = _edge_box(xy[u, 0], xy[u, 1], xy[v, 0], xy[v, 1], ox, oy, cs, nx, ny)
                for gi in range(i0, i1 + 1):
                    for gj in range(j0, j1 + 1):
                        _link(ehead, eitem, enxt, neent, gi * ny + gj, t)
                        neent += 1
                key = _key(np.hypot(xy[v, 0] - xy[u, 0], xy[v, 1] - xy[u, 1]), 1.0, lbin)
                _, _, _, nh = heap_push(hk, hs, ht, nh, key, t, 0, True)
            vlive[a] = vdeg[a] > 0 or vfree[a]
            vlive[b] = vdeg[b] > 0 or vfree[b]
            vlive[c] = vdeg[c] > 0 or vfree[c]
    return xy, npts, vfree, tris, half, vh, ntri, ea, eb, ealive, etry, eh, nslots, nh, stats


@njit(**_JIT)
def _clear(xy, ea, eb, px, py, rad, s, ebuf, ke):
    """Is (px, py) farther than ``rad`` from every front edge of ``ebuf[:ke]`` but the facet s?"""
    ok = True
    r2 = rad * rad
    for i in range(ke):
        t = ebuf[i]
        if t == s:
            continue
        p = ea[t]
        q = eb[t]
        if _seg_dist2(px, py, xy[p, 0], xy[p, 1], xy[q, 0], xy[q, 1]) < r2:
            ok = False
            break
    _hold(xy, ea, eb, ebuf)
    return ok


# -- the Python layer ----------------------------------------------------------------------------------


def _nxt(e):
    return e - e % 3 + (e + 1) % 3


def _initial_front(dom: PlanarDomain):
    """(front edges (m, 2) oriented with the domain on their left, free interior points (n,) bool, the
    segments that border the domain (k,) bool: those with a front edge, and each front edge's segment).

    From the constrained Delaunay triangulation of the discretised domain: each segment half-edge whose
    triangle is kept is a front edge.  Crossing segments, segments through vertices and coincident points are
    a MeshError (the front needs the boundary exactly as given).
    """
    c = triangulate_domain(dom)
    n = len(dom.points)
    if c.npts != n:
        raise MeshError(f"Segments of the domain cross each other ({c.npts - n} crossing points): the advancing "
                        "front needs a boundary whose segments meet only at their ends.")
    if (c.dup >= 0).any():
        k = int(np.flatnonzero(c.dup[c.rank] >= 0)[0])
        raise MeshError(f"Point {k} coincides with another point; merge coincident points first.")
    if len(c.events):
        raise MeshError("A segment of the domain passes through a vertex or overlaps another segment: the "
                        "advancing front needs segments that meet only at their ends.")
    T = c.tri[:3 * c.nt]
    slots = np.flatnonzero((c.cons[:3 * c.nt] > 0) & np.repeat(c.alive, 3))
    order = c.order
    front = np.column_stack([order[T[slots]], order[T[_nxt(slots)]]]).astype(np.int64)
    used = np.zeros(n, dtype=bool)
    used[order[T.reshape(-1, 3)[c.alive].ravel()]] = True
    on_seg = np.zeros(n, dtype=bool)
    on_seg[dom.segments.ravel()] = True
    sid = c.cons[slots].astype(np.int64) - 1  # cons: the segment's index + 1
    kept = np.zeros(len(dom.segments), dtype=bool)
    kept[sid] = True
    return front, used & ~on_seg, kept, sid


def _discretised_front(domain: PlanarDomain, dom: PlanarDomain, parent):
    """``_initial_front(dom)`` for ``dom = discretise(domain, ...)`` from the (much smaller) CDT of
    ``domain``: each front edge along segment i becomes i's pieces (``parent``: each piece's segment), in
    order along the edge's direction.  The new points all lie on segments, so none is free; a domain that
    ``_initial_front`` refuses is refused here, since discretising adds no crossing or coincidence."""
    front0, free0, kept0, sid0 = _initial_front(domain)
    S = domain.segments
    first = np.searchsorted(parent, np.arange(len(S)))
    count = np.bincount(parent, minlength=len(S))
    forward = front0[:, 0] == S[sid0, 0]
    # piece j of front edge i: the j-th piece of its segment, counted from the edge's start
    k = count[sid0]
    edge = np.repeat(np.arange(len(front0)), k)
    j = np.arange(len(edge)) - np.repeat(np.cumsum(k) - k, k)
    piece = first[sid0[edge]] + np.where(forward[edge], j, k[edge] - 1 - j)
    P = dom.segments[piece]
    front = np.where(forward[edge, None], P, P[:, ::-1])
    free = np.zeros(len(dom.points), dtype=bool)
    free[:len(free0)] = free0
    return np.ascontiguousarray(front, dtype=np.int64), free, kept0[parent], piece


def _pocket_triangles(xy, edges):
    """(triangles (k, 3), pockets): the region left of the closed front ``edges`` (m, 2), filled by the
    constrained Delaunay triangulation of the edges as segments, triangles kept by flooding from each edge's
    left side (so meshed islands inside a pocket, and holes, stay out); pockets are the flooded parts."""
    V, local = np.unique(edges, return_inverse=True)
    local = local.reshape(-1, 2)
    und = np.unique(np.sort(local, axis=1), axis=0)
    dom = PlanarDomain(xy[V], und, np.ones(len(und), dtype=np.int32))
    c = triangulate_domain(dom)
    if c.npts != len(V) or (c.dup >= 0).any():
        raise MeshError("The advancing front left a pocket whose edges cross (an internal error): please report "
                        "the domain.")
    nt = c.nt
    T = c.tri[:3 * nt]
    order = c.order
    keyset = set(map(tuple, local.tolist()))
    half = c.half[:3 * nt]
    cons = c.cons[:3 * nt]
    keep = np.zeros(nt, dtype=bool)
    pockets = 0
    for e in np.flatnonzero((cons > 0) & np.repeat(c.alive, 3)):
        if keep[e // 3] or (int(order[T[e]]), int(order[T[_nxt(e)]])) not in keyset:
            continue
        pockets += 1
        keep[e // 3] = True
        stack = [e // 3]
        while stack:
            t = stack.pop()
            for j in range(3):
                f = 3 * t + j
                if cons[f] == 0:
                    u = half[f] // 3
                    if c.alive[u] and not keep[u]:
                        keep[u] = True
                        stack.append(u)
    tri = order[T.reshape(-1, 3)[keep]]
    return V[tri], pockets


@dataclass
class AFTReport:
    """What ``aft`` did.

    - ``boundary_points``: nodes after discretising the segments; ``front_edges``: the initial front;
    - ``triangles``: the mesh's; ``by_front``: formed by the front, ``closures`` of those on an existing
      front vertex, ``placed`` on a new point (``reduced`` of them at a reduced height);
    - ``postponed``: times a facet had no valid candidate and was re-queued; ``abandoned``: facets left to
      the fallback after ``TRIES`` postponements;
    - ``pockets``: regions the constrained Delaunay fallback closed, ``pocket_triangles`` their triangles;
    - ``budget_hit``: the triangle budget ran out (the rest was closed by the fallback);
    - ``smallest_angle`` (degrees), ``mean_radius_ratio``; ``min_angle`` the requested bound (or None) and
      ``violations`` the triangles below it; ``above_area`` the triangles above their area bound (global or their region's);
      ``seconds`` per phase.
    """

    boundary_points: int
    front_edges: int
    triangles: int
    by_front: int
    closures: int
    placed: int
    reduced: int
    postponed: int
    abandoned: int
    pockets: int
    pocket_triangles: int
    budget_hit: bool
    smallest_angle: float
    mean_radius_ratio: float
    min_angle: float | None = None
    violations: int = 0
    above_area: int = 0
    seconds: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def summary(self) -> list:
        first = (f"{self.triangles:,} triangles: {self.by_front:,} formed by the front ({self.closures:,} closing "
                 f"on front vertices, {self.placed:,} on new points); smallest angle {self.smallest_angle:.1f} "
                 f"degrees, mean radius ratio {self.mean_radius_ratio:.4f}.")
        out = [first]
        if self.pockets:
            out.append(f"{self.pockets:,} pockets the front could not close were triangulated by the constrained "
                       f"Delaunay fallback ({self.pocket_triangles:,} triangles).")
        if self.budget_hit:
            out.append("The triangle budget ran out: the rest of the domain was closed by the fallback.")
        out += bound_lines(self.min_angle, self.violations, self.above_area, "the advancing front")
        return out + self.notes


def _grid_for(lo, hi, expected):
    """Bucket grid over [lo, hi] with about four expected triangles per cell: (ox, oy, cs, nx, ny)."""
    ext = np.maximum(hi - lo, 1e-300)
    cs = CELL * np.sqrt(float(ext[0] * ext[1]) / max(expected, 1.0))
    cs = max(cs, float(ext.max()) / 4096.0, np.sqrt(float(ext[0] * ext[1]) / CELLS))
    nx = int(min(np.ceil(ext[0] / cs) + 1, 4097))
    ny = int(min(np.ceil(ext[1] / cs) + 1, 4097))
    return float(lo[0] - 0.5 * cs), float(lo[1] - 0.5 * cs), float(cs), nx, ny


@njit(**_JIT)
def _grade_near(g, gx0, gy0, gdx, gdy, ax, ay, bx, by, L, slope, up):
    """g raised to max(g, L - slope d) (``up``) or lowered to min(g, L + slope d) at the grid nodes near
    each segment a-b of length L, d a node's distance to the segment; only the nodes where the bound can
    change g are visited: within (L - g_min) / slope (up) or (g_max - L) / slope (down) of the segment."""
    nx, ny = g.shape
    lo, hi = g.min(), g.max()
    for s in range(ax.shape[0]):
        reach = (L[s] - lo) / slope if up else (hi - L[s]) / slope
        if reach <= 0.0:
            continue
        i0 = max(0, int(math.floor((min(ax[s], bx[s]) - reach - gx0) / gdx)))
        i1 = min(nx - 1, int(math.ceil((max(ax[s], bx[s]) + reach - gx0) / gdx)))
        j0 = max(0, int(math.floor((min(ay[s], by[s]) - reach - gy0) / gdy)))
        j1 = min(ny - 1, int(math.ceil((max(ay[s], by[s]) + reach - gy0) / gdy)))
        dx, dy = bx[s] - ax[s], by[s] - ay[s]
        dd = dx * dx + dy * dy
        for i in range(i0, i1 + 1):
            x = gx0 + gdx * i
            for j in range(j0, j1 + 1):
                y = gy0 + gdy * j
                t = min(1.0, max(0.0, ((x - ax[s]) * dx + (y - ay[s]) * dy) / dd))
                d = math.hypot(x - ax[s] - t * dx, y - ay[s] - t * dy)
                if up:
                    g[i, j] = max(g[i, j], L[s] - slope * d)
                else:
                    g[i, j] = min(g[i, j], L[s] + slope * d)


def _boundary_grading(g, gx0, gy0, gdx, gdy, dom, field_, L):
    """The size grid graded from the boundary's own spacing where it differs much from h: raised to
    max(h, L - GRADE d) near each segment of length L above OVERSIZED h(midpoint), lowered to
    min(h, L + GRADE_UP d) near each one below UNDERSIZED h (d the distance to the segment).

    A front can shrink its facets only so fast (a layer of height about delta shrinks them to no less than
    SHRINK delta); a kept boundary much coarser than h would otherwise be crowded by small triangles before
    its long facets are taken, leaving slivers on them.  A boundary much finer than h would start the front
    with triangles of apex angle 2 asin(L / 2h), as thin as 36 degrees at L = 0.6 h, so the sizes grow from L
    as Gmsh's extend-from-boundary sizes do.
    """
    P, S = dom.points, dom.segments
    a, b = P[S[:, 0]], P[S[:, 1]]  # L: the segments' lengths
    h = np.asarray(field_(0.5 * (a + b)), dtype=np.float64)
    big = L > OVERSIZED * h
    small = L < UNDERSIZED * h
    if not big.any() and not small.any():
        return g
    g = g.copy()
    for sel, slope, up in ((big, GRADE, True), (small, GRADE_UP, False)):
        if sel.any():
            _grade_near(g, gx0, gy0, gdx, gdy, np.ascontiguousarray(a[sel, 0]), np.ascontiguousarray(a[sel, 1]),
                        np.ascontiguousarray(b[sel, 0]), np.ascontiguousarray(b[sel, 1]), L[sel], slope, up)
    return g


def aft_arrays(dom: PlanarDomain, field_, budget=None, progress=None):
    """The advancing front on a discretised domain: (points (N, 2), triangles (m, 3) CCW, the initial front
    (k, 2), stats dict).  ``points[:len(dom.points)]`` are the domain's points, unchanged."""
    points, tris, front, stats, _ = _front_mesh(dom, field_, budget, progress or Progress())
    return points, tris, front, stats


def _front_mesh(dom: PlanarDomain, field_, budget, progress, initial=None):
    """``aft_arrays``' results and (half, vh), the triangles' half-edge twins and a half-edge out of each point
    from the kernel (None when the fallback closed pockets: their triangles have none).  ``initial``: what
    ``_initial_front(dom)`` gives, if the caller has it."""
    front, free = (_initial_front(dom) if initial is None else initial)[:2]
    if len(front) == 0:
        raise MeshError("No segment borders the domain's interior, so there is nothing to mesh.")
    P = dom.points
    lo, hi = P.min(axis=0), P.max(axis=0)
    probe = np.asarray(field_(P), dtype=np.float64)
    seg_len = np.linalg.norm(P[dom.segments[:, 1]] - P[dom.segments[:, 0]], axis=1)
    # the grid resolves the sizes and, down to a quarter of them, the spacing of a boundary finer than them
    # (``_boundary_grading``; one tiny segment must not make a huge grid)
    hmin = float(probe.min())
    g, gx0, gy0, gdx, gdy = _size_grid(field_, lo, hi, min(hmin, max(float(seg_len.min()), 0.25 * hmin)))
    g = _boundary_grading(g, gx0, gy0, gdx, gdy, dom, field_, seg_len)
    box = float(np.prod(np.maximum(hi - lo, 0.0)))
    expected = box * float(np.mean(1.0 / g ** 2)) * 4.0 / SQ3  # equilateral triangles of side h fill the box
    if budget is None:
        budget = int(4 * expected + 2 * len(front) + 1000)
    if isinstance(budget, (bool, np.bool_)) or not isinstance(budget, (int, np.integer)) or budget < 0:
        raise MeshError(f"The budget must be a whole number >= 0, not {budget!r}.")
    budget = int(budget)
    ox, oy, cs, nx, ny = _grid_for(lo, hi, expected)
    est = min(budget, int(2 * expected) + 1024)  # the kernel grows its arrays when needed
    cap = len(P) + est // 2 + 16
    xy = np.empty((cap, 2), dtype=np.float64)
    xy[:len(P)] = P
    vfree = np.zeros(cap, dtype=np.bool_)
    vfree[:len(P)] = free
    vh = np.full(cap, -1, dtype=np.int64)
    tris = np.empty(3 * est + 48, dtype=np.int64)
    half = np.empty(3 * est + 48, dtype=np.int64)
    prm = np.array([CLOSE, SEARCH, NEAR_VERTEX, NEAR_EDGE, SHRINK, STRETCH, BIN, *REDUCED], dtype=np.float64)
    ea = np.ascontiguousarray(front[:, 0])
    eb = np.ascontiguousarray(front[:, 1])
    et = np.zeros(len(front), dtype=np.int64)
    eh = np.full(len(front), -1, dtype=np.int64)
    npts, ntri = len(P), 0
    st = np.zeros(5, dtype=np.int64)
    # the kernel stops every PAUSE_EVERY triangles so that progress is told and a cancel taken, and goes on
    # from the live front edges it returns (in slot order, with their postponements: the same mesh)
    while True:
        stop = min(budget, ntri + PAUSE_EVERY)
        (xy, npts, vfree, tris, half, vh, ntri, ea, eb, alive, et, eh, nslots, nheap, s_) = _advance(
            xy, np.int64(npts), vfree, ea, eb, et, eh, tris, half, vh, np.int64(ntri), g, gx0, gy0, gdx, gdy, ox,
            oy, cs, np.int64(nx), np.int64(ny), np.int64(stop), prm, np.int64(TRIES))
        st += s_
        left = np.flatnonzero(alive[:nslots])
        ea, eb, et, eh = ea[left], eb[left], et[left], eh[left]
        if nheap == 0 or ntri >= budget:
            break
        progress.update(f"advance ({ntri:,} triangles)", 0.05 + 0.55 * min(1.0, ntri / max(expected, 1.0)))
    points = xy[:npts].copy()
    tris = tris[:3 * ntri].reshape(-1, 3)
    pockets = pocket_tris = 0
    halves = (half[:3 * ntri], vh[:npts])
    if len(ea):
        filled, pockets = _pocket_triangles(points, np.column_stack([ea, eb]))
        pocket_tris = len(filled)
        tris = np.vstack([tris, filled])
        halves = None
    stats = {"by_front": int(ntri), "closures": int(st[0]), "placed": int(st[1]), "reduced": int(st[2]),
             "postponed": int(st[3]), "abandoned": int(st[4]), "pockets": int(pockets),
             "pocket_triangles": int(pocket_tris), "budget_hit": bool(ntri >= budget and len(ea) > 0)}
    return points, tris, front, stats, halves


def _meshed_part(dom: PlanarDomain, keep) -> PlanarDomain:
    """``dom`` without the segments no triangle borders (in holes or outside; ``keep`` marks the others), as
    ``assemble`` wants it."""
    if keep.all():
        return dom
    S = dom.segments
    return PlanarDomain(dom.points, S[keep], dom.segment_markers[keep], dom.holes, dom.regions, dom.point_markers)


def _improve(points, tris, fixed: int, halves=None):
    """The points after ``SWEEPS`` orientation-safe Laplacian sweeps of those from ``fixed`` on (the placed
    ones: the domain's come first and stay); see the module docstring.  ``halves``: (half, vh) as the kernel
    made them, else they are found here."""
    n, m = len(points), len(tris)
    tri = np.ascontiguousarray(tris.ravel())
    if halves is None:
        # half-edge 3 t + k runs from corner k to corner k + 1; its twin runs the other way in the neighbour
        a = tri.astype(np.int64)
        b = tris[:, [1, 2, 0]].ravel().astype(np.int64)
        key, twin = a * n + b, b * n + a
        order = np.argsort(key)
        pos = np.minimum(np.searchsorted(key[order], twin), 3 * m - 1)
        half = np.where(key[order][pos] == twin, order[pos], -1)
        vh = np.full(n, -1, dtype=np.int64)
        vh[tri] = np.arange(3 * m, dtype=np.int64)
    else:
        half, vh = halves
    xy = np.ascontiguousarray(points, dtype=np.float64).copy()
    _smooth(xy, tri.astype(np.int64, copy=False), half.astype(np.int64, copy=False), vh.astype(np.int64, copy=False),
            np.int64(fixed), np.int64(n), np.int64(SWEEPS))
    return xy


def aft(domain: PlanarDomain, size=None, min_angle=None, max_area=None, keep_boundary=False, smooth=True,
        budget=None, progress=None):
    """An advancing front mesh of ``domain`` and an ``AFTReport``; see the module docstring.

    ``size``: as ``sizing.default_size`` (None: the local feature size; a number; a function; a SizeField).
    ``max_area`` and the regions' own bounds become sizes (``regions.area_size``: 0.8 times the side of the
    equilateral triangle of that area); the report counts the triangles left above them.
    ``keep_boundary``: use the segments as given instead of dividing them by the size field.  ``smooth``:
    the final swaps and smoothing (no node of the domain moves).  ``min_angle`` (degrees) is checked, not
    enforced.  ``budget``: at most this many triangles formed by the front (default: four times the
    equilateral triangles that fill the bounding box at the sampled sizes, plus 1000); the rest is closed
    by the fallback.  ``progress``: a ``meshcore.progress.Progress`` told each phase (cancel stops there).
    """
    progress = progress or Progress()
    t0 = time.perf_counter()
    field_ = method_field(domain, size, min_angle, max_area, "aft")
    if keep_boundary:
        dom = domain
        initial = _initial_front(dom)
    else:
        dom, parent = discretise(domain, field_, parents=True)
        initial = _discretised_front(domain, dom, parent)
    t1 = time.perf_counter()
    progress.update("front", 0.05)
    points, tris, front, st, halves = _front_mesh(dom, field_, budget, progress, initial)
    t2 = time.perf_counter()
    if smooth:
        progress.update("smooth", 0.6)
        points = _improve(points, tris, len(dom.points), halves)
    progress.update("assemble", 0.8)
    mesh = assemble(_meshed_part(dom, initial[2]), points, tris)
    if smooth:  # where fronts met: max-min smoothing of the worst triangles' stars (optimize.polish)
        progress.update("polish", 0.9)
        from ..optimize import polish

        # every node of the domain stays: the boundary's, as the front had them, and its free points (assemble
        # drops the points no triangle uses and keeps the order of the rest, the domain's first)
        used = np.zeros(len(points), dtype=bool)
        used[tris.ravel()] = True
        mine = np.flatnonzero(used[:len(dom.points)])
        new_index = np.cumsum(used) - 1
        mesh = polish(mesh, POLISH_BELOW, slide=False, fixed=new_index[mine])
    t3 = time.perf_counter()
    from .. import quality

    T = mesh.cells_of("triangle")
    ang = quality.measure_cells("min_angle", "triangle", mesh.points, T)
    rr = quality.measure_cells("radius_ratio", "triangle", mesh.points, T)
    smallest = float(ang.min()) if len(ang) else 0.0
    violations = 0 if min_angle is None else int(np.count_nonzero(ang < float(min_angle)))
    above = len(area_excess(mesh, domain, max_area))
    report = AFTReport(boundary_points=len(dom.points), front_edges=len(front), triangles=len(tris),
                       smallest_angle=smallest, mean_radius_ratio=float(rr.mean()) if len(rr) else 0.0,
                       min_angle=None if min_angle is None else float(min_angle), violations=violations,
                       above_area=above, seconds={"boundary": t1 - t0, "front": t2 - t1, "improve": t3 - t2}, **st)
    return mesh, report
