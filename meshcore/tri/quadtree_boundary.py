"""The quadtree's boundary cells: cut by the boundary, filtered, meshed (Yerry and Shephard 1983, 1984).

    cut_cells(tree, dom, seg, cells, ukeys, lc, cdt, keep_boundary) -> CutCells

The cells that are not templates (the boundary cells, and the inside cells
``quadtree.NEAR`` keeps back) are meshed here, in named steps:

1. sides: every side of these cells, halved where the neighbour across is
   finer (the hanging midside nodes), once, with the cells that own it.  Its
   nodes are lattice points; template nodes among them never move.
2. filter (snap): a node q closer than ``SNAP`` s(q) to the boundary, s(q)
   its shortest side, moves onto its nearest boundary point (onto a sharp
   input corner within ``CORNER`` s(q) first, the nearest node per corner;
   the others that close are in its wedge and may snap from that far): the
   boundary node there when one lies within ``MERGE`` s(q) of that point (with
   ``keep_boundary``, only a boundary node within ``SNAP`` s(q) of q, since
   no boundary point may be added), else a new boundary point splitting the
   piece.  Nearest first; a target taken by another node is refused, and the
   node is then *dropped* (with its sides, the cells around it fall back).
   Input vertices never move: only lattice nodes do.  Nodes left are
   re-classified: inside (located exactly in the domain's CDT), or outside.
3. intersect: each side (between the possibly moved nodes) against the
   boundary pieces near it.  Exact orient2d decides: a proper crossing
   (opposite signs both ways) gives a point computed in floating point on the
   piece, a + s (b - a); a piece end exactly on the side gives that boundary
   vertex; a side along a piece (collinear) or through an unsnapped node on
   a piece is dropped.  Crossings within ``MERGE`` times the side of a piece
   end become that end, and crossings of one piece within that distance of
   each other become one point (merging close intersection points).  With
   ``keep_boundary`` a crossing that does not merge into a boundary node is
   not allowed to split the piece: the cells of that side fall back (step 5).
4. clip: the side is cut at its crossings; the parts whose midpoint is inside
   the domain (exact location) are kept, except a part between two boundary
   points whose midpoint lies within ``CHORD`` times its length of the
   boundary (it would cut off a sliver; the cells on both sides are meshed
   as one, ``merged_cells``).  The kept parts, the boundary pieces (split at
   the new points) and the nodes are a planar straight line graph whose
   faces are the cells' interior parts: each cell clipped by the boundary
   (maybe into several pieces, with the hanging nodes of finer neighbours and
   the boundary vertices inside it).  One run of the CDT kernels triangulates
   every face at once without a new point: each face's triangles are a
   constrained Delaunay triangulation of that polygon, so no triangle
   inverts and every side is an edge, conforming with the neighbours
   (templates included) and the boundary.
5. fallback: a cell the clipping cannot handle (a refused snap, a side along
   a piece, a crossing missed, a crossing ``keep_boundary`` may not add) loses
   its sides and its corners within ``quadtree.CLEAR`` sides of the boundary,
   so it is meshed with its neighbours as the old gap was (``fallback_cells``;
   ``unsplit_cells`` for keep_boundary's).  Whatever the CDT then reports (a
   constraint crossing another or through a vertex, coincident points)
   drops the constraints and points involved, and the kernels run again, at
   most ``ROUNDS`` times; the templates' outline is never dropped: if it
   would be, ``ClipFailed`` tells the caller to mesh the whole gap the old way.

Smoothing of the cut cells' free nodes and the gap refinement follow in
``quadtree``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..domain import PlanarDomain
from ..predicates import orient2d
from .cdt import _EV_SPLIT, triangulate_domain
from .quadtree import CLEAR, LEVELS, _finer_across, _locate_all, _nearest

_JIT = {"cache": True, "nogil": True}

SNAP = 0.3  # nodes closer than this many of their shortest side to the boundary move onto it
CORNER = 0.75  # before that, a node this close (times its shortest side) to a sharp input corner moves onto it
MERGE = 0.5  # crossings closer than this many sides to a boundary node (or to each other) merge into it
CHORD = 0.1  # a side between two boundary points whose midpoint is this close (times its length) is dropped
ROUNDS = 4  # CDT runs dropping the constraint sides it reports, before the whole gap falls back


# -- step 1: the sides ----------------------------------------------------------------------------


@njit(**_JIT)
def _cell_sides(lev, ix, iy, child, tk, tv, cells, lc):
    """Every side of ``cells`` (halves where the neighbour is finer) as lattice key pairs counter-clockwise
    around the cell, and the cell (index into ``cells``) each belongs to."""
    M = (np.int64(1) << lc) + 1
    out = np.empty((8 * cells.shape[0], 2), dtype=np.int64)
    own = np.empty(8 * cells.shape[0], dtype=np.int64)
    m = 0
    for q in range(cells.shape[0]):
        c = cells[q]
        sh = lc - lev[c]
        w = np.int64(1) << sh
        X = ix[c] << sh
        Y = iy[c] << sh
        for d in range(4):
            ax = X + (w if d == 1 or d == 2 else 0)
            ay = Y + (w if d >= 2 else 0)
            bx = X + (w if d == 0 or d == 1 else 0)
            by = Y + (w if d == 1 or d == 2 else 0)
            if _finer_across(lev, ix, iy, child, tk, tv, c, d):
                mx = (ax + bx) // 2
                my = (ay + by) // 2
                out[m, 0] = ax * M + ay
                out[m, 1] = mx * M + my
                own[m] = q
                out[m + 1, 0] = mx * M + my
                out[m + 1, 1] = bx * M + by
                own[m + 1] = q
                m += 2
            else:
                out[m, 0] = ax * M + ay
                out[m, 1] = bx * M + by
                own[m] = q
                m += 1
    return out[:m], own[:m]


# -- step 2: nearest boundary points (quadtree._nearest, the tree's query) ----------------------------


@njit(**_JIT)
def _strictly_between(ux, uy, vx, vy, px, py):
    """For p on the line uv: does it lie strictly between u and v?"""
    if abs(vx - ux) >= abs(vy - uy):
        return min(ux, vx) < px < max(ux, vx)
    return min(uy, vy) < py < max(uy, vy)


@njit(**_JIT)
def _on_closed(ax, ay, bx, by, px, py):
    """For p on the line ab: does it lie on the closed segment ab?"""
    if abs(bx - ax) >= abs(by - ay):
        return min(ax, bx) <= px <= max(ax, bx)
    return min(ay, by) <= py <= max(ay, by)


@njit(**_JIT)
def _param(ux, uy, vx, vy, px, py):
    dx = vx - ux
    dy = vy - uy
    return ((px - ux) * dx + (py - uy) * dy) / (dx * dx + dy * dy)


@njit(**_JIT)
def _grow6(a, b, c, d, e, f):
    n = a.shape[0]
    a2 = np.empty(2 * n, dtype=a.dtype)
    b2 = np.empty(2 * n, dtype=b.dtype)
    c2 = np.empty(2 * n, dtype=c.dtype)
    d2 = np.empty(2 * n, dtype=d.dtype)
    e2 = np.empty(2 * n, dtype=e.dtype)
    f2 = np.empty(2 * n, dtype=f.dtype)
    a2[:n] = a
    b2[:n] = b
    c2[:n] = c
    d2[:n] = d
    e2[:n] = e
    f2[:n] = f
    return a2, b2, c2, d2, e2, f2


# -- step 3: the sides against the boundary -----------------------------------------------------------


@njit(**_JIT)
def _crossings(X, sides, at, atp, P, seg, X0, Y0, S, lev, ix, iy, child, pptr, plist):
    """Where each side (node indices into X) meets the boundary pieces near it.

    ``at[v]``: the boundary vertex node v was snapped to, ``atp[v]`` the piece of the new point it was
    snapped to (-1: none); the sides from v touch those pieces by construction and skip them.  Returns
    rows (side, piece, kind, vertex, s, t): kind 0 a proper crossing at parameter s on the piece and t on the side; kind 1 the piece's end
    ``vertex`` strictly inside the side (t on it); and per side a flag: dropped (collinear with a piece,
    or an unsnapped end exactly on a piece).  Every decision is an exact orient2d sign."""
    ns = sides.shape[0]
    cap = 4 * ns + 16
    rs = np.empty(cap, dtype=np.int64)
    re = np.empty(cap, dtype=np.int64)
    rk = np.empty(cap, dtype=np.int64)
    rv = np.empty(cap, dtype=np.int64)
    rsp = np.empty(cap)
    rt = np.empty(cap)
    bad = np.zeros(ns, dtype=np.bool_)
    n = 0
    stack = np.empty(4 * LEVELS + 8, dtype=np.int64)
    for k in range(ns):
        u = sides[k, 0]
        v = sides[k, 1]
        ux = X[u, 0]
        uy = X[u, 1]
        vx = X[v, 0]
        vy = X[v, 1]
        lx = min(ux, vx)
        hx = max(ux, vx)
        ly = min(uy, vy)
        hy = max(uy, vy)
        stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            c = stack[top]
            side = S / float(np.int64(1) << lev[c])
            x0 = X0 + ix[c] * side
            y0 = Y0 + iy[c] * side
            if hx < x0 or lx > x0 + side or hy < y0 or ly > y0 + side:
                continue
            if child[c] >= 0:
                for q in range(4):
                    stack[top] = child[c] + q
                    top += 1
                continue
            for m in range(pptr[c], pptr[c + 1]):
                e = plist[m]
                a = seg[e, 0]
                b = seg[e, 1]
                if at[u] >= 0 and (at[u] == a or at[u] == b):
                    continue
                if at[v] >= 0 and (at[v] == a or at[v] == b):
                    continue
                if atp[u] == e or atp[v] == e:
                    continue
                ax = P[a, 0]
                ay = P[a, 1]
                bx = P[b, 0]
                by = P[b, 1]
                if max(ax, bx) < lx or min(ax, bx) > hx or max(ay, by) < ly or min(ay, by) > hy:
                    continue
                o1 = orient2d(ux, uy, vx, vy, ax, ay)
                o2 = orient2d(ux, uy, vx, vy, bx, by)
                if a == b:  # a free point: a vertex when on the side
                    if o1 == 0.0 and _strictly_between(ux, uy, vx, vy, ax, ay):
                        if n >= rs.shape[0]:
                            rs, re, rk, rv, rsp, rt = _grow6(rs, re, rk, rv, rsp, rt)
                        rs[n] = k
                        re[n] = e
                        rk[n] = 1
                        rv[n] = a
                        rsp[n] = 0.0
                        rt[n] = _param(ux, uy, vx, vy, ax, ay)
                        n += 1
                    continue
                o3 = orient2d(ax, ay, bx, by, ux, uy)
                o4 = orient2d(ax, ay, bx, by, vx, vy)
                if o1 == 0.0 and o2 == 0.0:
                    # collinear: dropped when they overlap in more than a point
                    if (_strictly_between(ux, uy, vx, vy, ax, ay) or _strictly_between(ux, uy, vx, vy, bx, by)
                            or _strictly_between(ax, ay, bx, by, ux, uy)
                            or _strictly_between(ax, ay, bx, by, vx, vy)
                            or (ux == ax and uy == ay and vx == bx and vy == by)
                            or (ux == bx and uy == by and vx == ax and vy == ay)):
                        bad[k] = True
                    continue
                if (o3 == 0.0 and at[u] < 0 and atp[u] < 0 and _on_closed(ax, ay, bx, by, ux, uy)) or (
                        o4 == 0.0 and at[v] < 0 and atp[v] < 0 and _on_closed(ax, ay, bx, by, vx, vy)):
                    bad[k] = True  # an unsnapped node on the boundary (its snap was refused)
                    continue
                for w in range(2):  # a piece end strictly inside the side: the boundary passes a vertex
                    o = o1 if w == 0 else o2
                    px = ax if w == 0 else bx
                    py = ay if w == 0 else by
                    if o == 0.0 and _strictly_between(ux, uy, vx, vy, px, py):
                        if n >= rs.shape[0]:
                            rs, re, rk, rv, rsp, rt = _grow6(rs, re, rk, rv, rsp, rt)
                        rs[n] = k
                        re[n] = e
                        rk[n] = 1
                        rv[n] = a if w == 0 else b
                        rsp[n] = 0.0 if w == 0 else 1.0
                        rt[n] = _param(ux, uy, vx, vy, px, py)
                        n += 1
                if o1 * o2 < 0.0 and o3 * o4 < 0.0:
                    dx = vx - ux
                    dy = vy - uy
                    fx = bx - ax
                    fy = by - ay
                    den = dx * fy - dy * fx
                    s = ((ux - ax) * dy - (uy - ay) * dx) / -den
                    t = ((ax - ux) * fy - (ay - uy) * fx) / den
                    if n >= rs.shape[0]:
                        rs, re, rk, rv, rsp, rt = _grow6(rs, re, rk, rv, rsp, rt)
                    rs[n] = k
                    re[n] = e
                    rk[n] = 0
                    rv[n] = -1
                    rsp[n] = min(max(s, 1e-15), 1.0 - 1e-15)
                    rt[n] = min(max(t, 1e-15), 1.0 - 1e-15)
                    n += 1
    return rs[:n], re[:n], rk[:n], rv[:n], rsp[:n], rt[:n], bad


# -- the Python layer ------------------------------------------------------------------------------


class ClipFailed(Exception):
    """The cut cells could not be made into a planar graph (the caller falls back to the old gap)."""


@dataclass
class CutCells:
    """The planar straight line graph of the cut cells and its CDT.

    ``boundary``: the discretised domain with its pieces split at the new boundary points (snaps and
    crossings; none with ``keep_boundary``); ``pslg``: its points then the lattice nodes kept (``tidx``:
    each one's index among the template nodes, -1 for the others), its segments then the kept sides;
    ``cdt``: the CDT arrays of ``pslg``.  The counts say what the steps did."""

    boundary: PlanarDomain
    pslg: PlanarDomain
    cdt: object
    tidx: np.ndarray
    cells: int = 0
    snapped: int = 0
    dropped_nodes: int = 0
    crossings: int = 0
    merged_points: int = 0
    new_points: int = 0
    merged_cells: int = 0
    fallback_cells: int = 0
    unsplit_cells: int = 0
    rounds: int = 0
    debug: dict = None  # the intermediate arrays (sides, nodes, snaps, crossings, constraints), for inspection


def _piece_lists(tree, P, seg, touch):
    pc, ps = tree.touch(P, seg, touch)
    o = np.argsort(pc, kind="stable")
    pptr = np.concatenate([[0], np.cumsum(np.bincount(pc, minlength=len(tree.lev)))]).astype(np.int64)
    return pptr, np.ascontiguousarray(ps[o], dtype=np.int64)


def cut_cells(tree, dom: PlanarDomain, seg, cells, ukeys, lc, cdt, keep_boundary: bool, touch: float,
              corners=None) -> CutCells:
    """Steps 1-5 of the module docstring for the leaves ``cells`` (not templates, not exterior)."""
    P = dom.points
    n0 = len(P)
    nseg = len(dom.segments)
    M = (1 << lc) + 1
    unit = tree.S / float(1 << lc)
    tk, tv = tree.hash()

    # 1. sides, once each, with their one or two cells
    sk, own = _cell_sides(tree.lev, tree.ix, tree.iy, tree.child, tk, tv, np.asarray(cells, np.int64), lc)
    if not len(sk):
        raise ClipFailed("no cells")
    lo, hi = np.minimum(sk[:, 0], sk[:, 1]), np.maximum(sk[:, 0], sk[:, 1])
    o = np.lexsort((hi, lo))
    lo_s, hi_s = lo[o], hi[o]
    first = np.r_[True, (lo_s[1:] != lo_s[:-1]) | (hi_s[1:] != hi_s[:-1])]
    sid = np.cumsum(first) - 1
    nside = int(sid[-1]) + 1
    owner = np.full((nside, 2), -1, dtype=np.int64)
    owner[sid[first], 0] = own[o][first]
    second = ~first
    owner[sid[second], 1] = own[o][second]
    skeys = sk[o][first]
    keys, inv = np.unique(skeys.ravel(), return_inverse=True)
    sides = inv.reshape(-1, 2).astype(np.int64)
    X = np.column_stack([tree.X0 + (keys // M) * unit, tree.Y0 + (keys % M) * unit])
    nn = len(keys)
    fixed = np.isin(keys, ukeys)
    ll = unit * (np.abs(skeys[:, 0] // M - skeys[:, 1] // M) + np.abs(skeys[:, 0] % M - skeys[:, 1] % M))
    smin = np.full(nn, np.inf)
    np.minimum.at(smin, sides[:, 0], ll)
    np.minimum.at(smin, sides[:, 1], ll)

    # 2. filter: snap the nodes close to the boundary, nearest first
    pptr, plist = _piece_lists(tree, P, seg, touch)
    R = np.where(fixed, 0.0, SNAP * smin)
    best, bt, bd = _nearest(P, seg, tree.X0, tree.Y0, tree.S, tree.lev, tree.ix, tree.iy, tree.child, pptr, plist,
                            X, R)
    at = np.full(nn, -1, dtype=np.int64)  # the boundary point a node sits on
    atp = np.full(nn, -1, dtype=np.int64)  # the piece of a new snap point
    dropped = np.zeros(nn, dtype=bool)
    forbidden = np.zeros(nn, dtype=bool)  # dropped because keep_boundary adds no boundary point
    taken = set()
    cb_near = np.zeros(nn, dtype=bool)
    if corners is not None and len(corners):
        # corners first: the nearest node within CORNER s(q) of a sharp input vertex moves onto it
        cp = np.column_stack([corners, corners]).astype(np.int64)
        cptr, clist = _piece_lists(tree, P, cp, touch)
        cb, _, cd = _nearest(P, cp, tree.X0, tree.Y0, tree.S, tree.lev, tree.ix, tree.iy, tree.child, cptr, clist, X,
                             np.where(fixed, 0.0, CORNER * smin))
        for q in np.flatnonzero(cb >= 0)[np.argsort(cd[cb >= 0], kind="stable")]:
            v = int(corners[cb[q]])
            if v not in taken:
                taken.add(v)
                at[q] = v
                X[q] = P[v]
                best[q] = -1
        # a node that close to a corner taken by a nearer one is in the corner's wedge: it snaps onto the
        # boundary from as far (else it would split the corner's angle)
        wedge = np.flatnonzero((cb >= 0) & (at < 0))
        if len(wedge):
            wb, wt, wd = _nearest(P, seg, tree.X0, tree.Y0, tree.S, tree.lev, tree.ix, tree.iy, tree.child, pptr,
                                  plist, X[wedge], CORNER * smin[wedge])
            best[wedge], bt[wedge], bd[wedge] = wb, wt, wd
            cb_near[wedge] = True
    on_piece = {}  # piece -> [(parameter, point id)] of its new points
    newpts, newpiece, newpar = [], [], []
    for q in np.flatnonzero(best >= 0)[np.argsort(bd[best >= 0], kind="stable")]:
        e = int(best[q])
        a, b = int(seg[e, 0]), int(seg[e, 1])
        L = smin[q]
        optional = bool(cb_near[q]) and bd[q] >= SNAP * smin[q]  # a wedge node that may also stay
        pa, pb = P[a], P[b]
        if keep_boundary or a == b:
            da, db = np.hypot(*(X[q] - pa)), np.hypot(*(X[q] - pb))
            node = a if da <= db else b
            target = node if min(da, db) < SNAP * L else -1
            new = None
        else:
            t = float(bt[q])
            p = pa + t * (pb - pa)
            da, db = np.hypot(*(p - pa)), np.hypot(*(p - pb))
            if min(da, db) <= MERGE * L:
                target, new = (a if da <= db else b), None
            else:
                target, new = -1, (t, p)
        if target >= 0:
            if target in taken:
                dropped[q] = not optional
                continue
            taken.add(target)
            at[q] = target
            X[q] = P[target]
            continue
        if new is None:  # keep_boundary: no boundary node within reach, and no point may be added
            dropped[q] = forbidden[q] = not optional
            continue
        t, p = new
        elen = float(np.hypot(*(pb - pa)))
        if any(abs(t - t2) * elen < MERGE * L for t2, _ in on_piece.get(e, ())):
            dropped[q] = not optional
            continue
        pid = n0 + len(newpts)
        newpts.append(p)
        newpiece.append(e)
        newpar.append(t)
        on_piece.setdefault(e, []).append((t, pid))
        at[q] = pid
        atp[q] = e
        X[q] = p
    snapped = int(np.count_nonzero(at >= 0))
    # re-classify the nodes that did not move: inside the domain or not (exact location)
    free = (at < 0) & ~dropped & ~fixed
    inside = fixed.copy()
    if free.any():
        inside[free] = _locate_all(cdt.xy[:cdt.npts], cdt.tri, cdt.half, cdt.alive, cdt.region, X[free])[0]

    # 3. the sides against the boundary
    rs, re, rk, rv, rsp, rt, bad = _crossings(X, sides, np.where(atp >= 0, -1, at), atp, P, seg, tree.X0, tree.Y0,
                                              tree.S, tree.lev, tree.ix, tree.iy, tree.child, pptr, plist)
    # one row per (side, vertex) and per (side, piece)
    key = np.where(rk == 1, rv, n0 + re) + (n0 + len(seg)) * rs
    _, u = np.unique(key, return_index=True)
    rs, re, rk, rv, rsp, rt = rs[u], re[u], rk[u], rv[u], rsp[u], rt[u]
    crossings = int(np.count_nonzero(rk == 0))
    pid = np.where(rk == 1, rv, -1)  # the boundary point of each row; -2: a crossing keep_boundary refuses
    Lside = ll[rs]
    elen = np.hypot(*(P[seg[re, 1]] - P[seg[re, 0]]).T)
    cross = rk == 0
    to_a = cross & (rsp * elen <= MERGE * Lside)
    to_b = cross & ~to_a & ((1.0 - rsp) * elen <= MERGE * Lside)
    pid[to_a] = seg[re[to_a], 0]
    pid[to_b] = seg[re[to_b], 1]
    merged = int(np.count_nonzero(to_a | to_b))
    if keep_boundary:
        pid[cross & ~to_a & ~to_b] = -2
    if not keep_boundary:
        todo = np.flatnonzero(pid == -1)
        for e in np.unique(re[todo]):
            rows = todo[re[todo] == e]
            rows = rows[np.argsort(rsp[rows], kind="stable")]
            anchors = sorted(on_piece.get(int(e), []))
            for r in rows:
                s_ = rsp[r]
                near = [(abs(s_ - t2) * elen[r], p2) for t2, p2 in anchors if abs(s_ - t2) * elen[r] < MERGE * Lside[r]]
                if near:
                    pid[r] = min(near)[1]
                    merged += 1
                    continue
                p = P[seg[e, 0]] + s_ * (P[seg[e, 1]] - P[seg[e, 0]])
                pnew = n0 + len(newpts)
                newpts.append(p)
                newpiece.append(int(e))
                newpar.append(float(s_))
                anchors.append((float(s_), pnew))
                on_piece.setdefault(int(e), []).append((float(s_), pnew))
                pid[r] = pnew
    B = np.vstack([P, np.asarray(newpts, dtype=np.float64).reshape(-1, 2)])
    nb = len(B)

    # the boundary pieces split at the new points
    newpiece = np.asarray(newpiece, dtype=np.int64)
    newpar = np.asarray(newpar, dtype=np.float64)
    split = np.zeros(nseg, dtype=bool)
    split[newpiece] = True
    bseg = [dom.segments[~split]]
    bmark = [dom.segment_markers[~split]]
    for e in np.flatnonzero(split):
        k = np.flatnonzero(newpiece == e)
        k = k[np.argsort(newpar[k], kind="stable")]
        chain = np.concatenate([[dom.segments[e, 0]], n0 + k, [dom.segments[e, 1]]])
        bseg.append(np.column_stack([chain[:-1], chain[1:]]))
        bmark.append(np.full(len(chain) - 1, dom.segment_markers[e]))
    # keep the pieces' order where nothing was split (the line block follows the segments)
    bseg_all = np.vstack(bseg)
    bmark_all = np.concatenate(bmark).astype(np.int32)
    pm = None
    if dom.point_markers is not None:
        pm = np.concatenate([dom.point_markers, dom.segment_markers[newpiece]]).astype(dom.point_markers.dtype)
    if len(newpiece):
        boundary = PlanarDomain(B, bseg_all, bmark_all, dom.holes, dom.regions, pm)
    else:
        boundary = dom

    # 4. clip: the parts of each side between its crossings, kept when inside
    BIG = nb + 1
    ok_node = ~dropped & ((at >= 0) | inside)

    def node_id(v):
        return np.where(at[v] >= 0, at[v], BIG + v)

    has = np.zeros(nside, dtype=bool)
    has[rs] = True
    part_a, part_b, part_side, mids, need = [], [], [], [], []
    # sides with no crossing: one part
    plain = np.flatnonzero(~has & ~bad)
    u, v = sides[plain, 0], sides[plain, 1]
    good = ok_node[u] & ok_node[v]
    plain, u, v = plain[good], u[good], v[good]
    both_in = (at[u] < 0) & (at[v] < 0)
    part_a.append(node_id(u))
    part_b.append(node_id(v))
    part_side.append(plain)
    mids.append(0.5 * (X[u] + X[v]))
    need.append(~both_in)  # a part from a boundary point is located; inside nodes with no crossing between are in
    # sides with crossings: the chain of points along the side
    order = np.lexsort((rt, rs))
    rs_o, pid_o, rt_o = rs[order], pid[order], rt[order]
    ok_row = ~bad[rs_o]
    rs_o, pid_o, rt_o = rs_o[ok_row], pid_o[ok_row], rt_o[ok_row]
    if len(rs_o):
        first = np.r_[True, rs_o[1:] != rs_o[:-1]]
        last = np.r_[rs_o[1:] != rs_o[:-1], True]
        su, sv = sides[rs_o, 0], sides[rs_o, 1]
        # the part ending at each row's point (from the side's start or the previous row's point), and the
        # part from each side's last point to its end
        prev_id = np.where(first, node_id(su), np.roll(pid_o, 1))
        prev_t = np.where(first, 0.0, np.roll(rt_o, 1))
        ka = np.concatenate([prev_id, pid_o[last]])
        kb = np.concatenate([pid_o, node_id(sv[last])])
        ta = np.concatenate([prev_t, rt_o[last]])
        tb = np.concatenate([rt_o, np.ones(int(np.count_nonzero(last)))])
        ks = np.concatenate([rs_o, rs_o[last]])
        xu, xv = X[sides[ks, 0]], X[sides[ks, 1]]
        part_a.append(ka)
        part_b.append(kb)
        part_side.append(ks)
        mids.append(xu + (0.5 * (ta + tb))[:, None] * (xv - xu))
        need.append(np.ones(len(ka), dtype=bool))
    part_a = np.concatenate(part_a)
    part_b = np.concatenate(part_b)
    part_side = np.concatenate(part_side)
    mids = np.concatenate(mids)
    need = np.concatenate(need)
    keep = np.ones(len(part_a), dtype=bool)
    if need.any():
        keep[need] = _locate_all(cdt.xy[:cdt.npts], cdt.tri, cdt.half, cdt.alive, cdt.region, mids[need])[0]
    # a part ending at an outside node, at a refused crossing, or of no length is not a constraint
    lattice_a = part_a >= BIG
    lattice_b = part_b >= BIG
    out_a = lattice_a & ~ok_node[np.where(lattice_a, part_a - BIG, 0)]
    out_b = lattice_b & ~ok_node[np.where(lattice_b, part_b - BIG, 0)]
    refused = (part_a == -2) | (part_b == -2)
    located = keep.copy()
    inconsistent = keep & (out_a | out_b)  # inside, yet from an outside node: a crossing was missed
    keep &= ~(out_a | out_b) & ~refused & (part_a != part_b)
    # a part between two boundary points on one original piece runs along the boundary: not a constraint
    both_b = keep & ~lattice_a & ~lattice_b
    lost_chord = np.zeros(0, dtype=np.int64)
    if both_b.any():
        i = np.flatnonzero(both_b)
        pa_, pb_ = part_a[i], part_b[i]
        S0, S1 = dom.segments[:, 0], dom.segments[:, 1]
        own_piece = np.concatenate([np.full(n0, -1, dtype=np.int64), newpiece])  # the piece of a new point
        ea, eb = own_piece[pa_], own_piece[pb_]
        ea0, eb0 = np.maximum(ea, 0), np.maximum(eb, 0)
        W = np.int64(nb + 1)
        okey = np.minimum(S0, S1).astype(np.int64) * W + np.maximum(S0, S1)
        shared = (((ea >= 0) & (eb >= 0) & (ea == eb))
                  | ((ea >= 0) & ((pb_ == S0[ea0]) | (pb_ == S1[ea0])))
                  | ((eb >= 0) & ((pa_ == S0[eb0]) | (pa_ == S1[eb0])))
                  | ((ea < 0) & (eb < 0) & np.isin(np.minimum(pa_, pb_) * W + np.maximum(pa_, pb_), okey)))
        keep[i[shared]] = False
        # a chord whose midpoint is within CHORD times its length of the boundary cuts off a sliver
        both_b &= keep
        ch = np.flatnonzero(both_b)
        if len(ch):
            Q = 0.5 * (B[part_a[ch]] + B[part_b[ch]])
            Lc = np.hypot(*(B[part_a[ch]] - B[part_b[ch]]).T)
            near_b = _nearest(P, seg, tree.X0, tree.Y0, tree.S, tree.lev, tree.ix, tree.iy, tree.child, pptr, plist,
                              Q, CHORD * Lc)[0]
            keep[ch[near_b >= 0]] = False
            lost_chord = ch[near_b >= 0]
    # the cells the clipping cannot handle (a crossing keep_boundary refuses, a refused snap, a side along
    # the boundary, a missed crossing) fall back to the old gap: none of their sides is a constraint, and
    # of their nodes only those at least CLEAR times their shortest side from the boundary stay (as points)
    lost_side = np.zeros(nside, dtype=bool)
    lost_side[part_side[lost_chord]] = True
    refused_side = np.zeros(nside, dtype=bool)
    refused_side[part_side[refused & located]] = True
    refused_side[forbidden[sides[:, 0]] | forbidden[sides[:, 1]]] = True
    fallback_side = np.zeros(nside, dtype=bool)
    fallback_side[part_side[inconsistent]] = True
    fallback_side[bad] = True
    conflict = dropped & ~forbidden
    fallback_side[conflict[sides[:, 0]] | conflict[sides[:, 1]]] = True
    unsplit = np.zeros(len(cells), dtype=bool)  # keep_boundary's cost: a crossing it may not add
    ow = owner[refused_side].ravel()
    unsplit[ow[ow >= 0]] = True
    fbc = np.zeros(len(cells), dtype=bool)
    ow = owner[fallback_side].ravel()
    fbc[ow[ow >= 0]] = True
    fbc_first = fbc.copy()
    fbc |= unsplit
    # the sides of a template cell (one cut cell, both nodes template nodes) always stay: the templates'
    # outline is what separates their triangles from the rest
    outline = (owner[:, 1] < 0) & fixed[sides].all(axis=1)
    side_fb = (fbc[owner[:, 0]] | ((owner[:, 1] >= 0) & fbc[np.maximum(owner[:, 1], 0)])) & ~outline
    keep &= ~side_fb[part_side]
    cand = np.unique(sides[side_fb].ravel())
    cand = cand[(at[cand] < 0) & ~fixed[cand] & ok_node[cand]]
    if len(cand):
        close = _nearest(P, seg, tree.X0, tree.Y0, tree.S, tree.lev, tree.ix, tree.iy, tree.child, pptr, plist,
                         X[cand], CLEAR * smin[cand])[0] >= 0
        ok_node[cand[close]] = False
        # the parts from the nodes left out go too
        la = (part_a >= BIG) & ~ok_node[np.where(part_a >= BIG, part_a - BIG, 0)]
        lb = (part_b >= BIG) & ~ok_node[np.where(part_b >= BIG, part_b - BIG, 0)]
        gone = keep & (la | lb)
        keep &= ~gone

    ca, cb, cside = part_a[keep], part_b[keep], part_side[keep]
    # lattice nodes kept as points: the inside ones that did not move (template nodes included)
    lat = np.flatnonzero(ok_node & (at < 0))
    lat_index = np.full(nn, -1, dtype=np.int64)
    lat_index[lat] = nb + np.arange(len(lat))

    def final(ids):
        return np.where(ids >= BIG, lat_index[np.maximum(ids - BIG, 0)], ids)

    ca, cb = final(ca), final(cb)
    cons = np.column_stack([np.minimum(ca, cb), np.maximum(ca, cb)])
    cons, first_i = np.unique(cons, axis=0, return_index=True)
    cside = cside[first_i]
    W = np.int64(nb + nn + 1)
    bs = np.sort(boundary.segments, axis=1).astype(np.int64)
    notb = ~np.isin(cons[:, 0].astype(np.int64) * W + cons[:, 1], bs[:, 0] * W + bs[:, 1])
    cons, cside = cons[notb], cside[notb]
    tkey = np.searchsorted(ukeys, keys[lat])
    tidx = np.where(fixed[lat], tkey, -1)
    XY = np.vstack([B, X[lat]])

    # 5. the CDT of the graph; what it reports drops constraints (fallback), a few rounds
    live_pt = np.ones(len(XY), dtype=bool)
    live_c = np.ones(len(cons), dtype=bool)
    nbs = len(boundary.segments)
    rounds = 0
    while True:
        rounds += 1
        use_pt = np.flatnonzero(live_pt)
        remap = np.full(len(XY), -1, dtype=np.int64)
        remap[use_pt] = np.arange(len(use_pt))
        cc = cons[live_c]
        ccm = remap[cc]
        okc = (ccm >= 0).all(axis=1)
        live_idx = np.flatnonzero(live_c)
        live_c[live_idx[~okc]] = False
        cc, ccm = cons[live_c], remap[cons[live_c]]
        pslg = PlanarDomain(XY[use_pt], np.vstack([remap[boundary.segments], ccm]),
                            np.concatenate([boundary.segment_markers, np.zeros(len(ccm), np.int32)]),
                            dom.holes, None)
        g = triangulate_domain(pslg)
        ev = np.asarray(g.events[:4 * (len(g.events) // 4)], dtype=np.int64).reshape(-1, 4)
        ev = ev[ev[:, 0] > 0] if len(ev) else ev
        dupk = np.flatnonzero(g.dup[:len(use_pt)] >= 0)
        clean = g.npts == len(use_pt) and not len(dupk) and not len(ev)
        if clean:
            break
        if rounds >= ROUNDS:
            raise ClipFailed("the cut cells' graph kept crossing itself")
        live_idx = np.flatnonzero(live_c)
        drop_c = set()
        progress = False
        for kind, s1, s2, vert in ev:
            for s_ in (s1, s2):
                if s_ >= nbs:
                    drop_c.add(int(s_ - nbs))
            if kind == _EV_SPLIT and s1 < nbs:
                # a boundary piece through a lattice node: drop the node
                p_in = int(g.order[vert]) if 0 <= vert < len(g.order) else -1
                if p_in >= 0 and use_pt[p_in] >= nb:
                    if tidx[use_pt[p_in] - nb] >= 0:
                        raise ClipFailed("a boundary piece passes through a template node")
                    live_pt[use_pt[p_in]] = False
                    progress = True
        for k in dupk:
            for p_in in (int(g.order[k]), int(g.order[g.dup[k]])):
                if use_pt[p_in] >= nb:
                    if tidx[use_pt[p_in] - nb] >= 0:
                        raise ClipFailed("a point coincides with a template node")
                    live_pt[use_pt[p_in]] = False
                    progress = True
        if drop_c:
            gone_c = live_idx[np.array(sorted(drop_c), dtype=np.int64)]
            if outline[cside[gone_c]].any():
                raise ClipFailed("the templates' outline was crossed")
            live_c[gone_c] = False
            progress = True
        if not progress:
            raise ClipFailed("the CDT reports a problem of the boundary itself")
    # fallback cells: those the clipping could not handle, and those of a side the CDT rounds dropped
    late = np.zeros(nside, dtype=bool)
    late[cside[~live_c]] = True
    ow = owner[late].ravel()
    fbc_first[ow[ow >= 0]] = True
    fb_cells = np.flatnonzero(fbc_first & ~unsplit)
    mg_cells = np.unique(owner[lost_side].ravel())
    mg_cells = np.setdiff1d(mg_cells[mg_cells >= 0], np.flatnonzero(fbc_first | unsplit))
    return CutCells(boundary=boundary, pslg=pslg, cdt=g, tidx=tidx[live_pt[nb:]] if len(tidx) else tidx,
                    cells=len(cells), snapped=snapped, dropped_nodes=int(np.count_nonzero(dropped)),
                    crossings=crossings, merged_points=merged, new_points=nb - n0, merged_cells=len(mg_cells),
                    fallback_cells=len(fb_cells), unsplit_cells=int(np.count_nonzero(unsplit)), rounds=rounds,
                    debug=dict(cons=cons, cside=cside, sides=sides, X=X, at=at, atp=atp, keys=keys, rs=rs, pid=pid,
                               rt=rt, rk=rk, re=re, inside=inside, ok=ok_node))

