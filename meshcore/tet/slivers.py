"""Sliver removal: face and edge flips and smoothing of interior nodes, by the smallest dihedral angle.

    T, stats = improve(P, T, region, passes=4)     # P is changed in place (interior nodes move)

Delaunay refinement bounds the radius-edge ratio but not the dihedral angles:
slivers (four nearly cocircular points) survive it.  Following Freitag and
Ollivier-Gooch (1997) and Klingner and Shewchuk (2007), each pass sweeps the
tetrahedra below ``GOOD``, worst first, making at each the best of its flips
(the one whose new tetrahedra have the largest smallest angle) until none
helps, then smooths:

- 2-3 flips: two tetrahedra (x, y, z, d), (x, y, z, e) sharing an interior face
  become three around the new edge de, when de crosses the face (all three
  new tetrahedra positive by exact ``orient3d``);
- 3-2 flips (edge removal for an edge of degree three): the three
  tetrahedra around an interior edge ab become two on the face cde of their
  other vertices, when ab crosses that triangle (exact ``orient3d``);
- smoothing: each interior node moves toward the centroid of its neighbours
  (steps 1, 1/2, 1/4), when no tetrahedron around it turns non-positive
  (exact ``orient3d``) and its worst tetrahedron gets better;

a flip or a move is made only when the smallest dihedral angle of the
tetrahedra it touches grows (by more than ``MARGIN`` degrees), so the worst
angle never drops and the passes end; it is tried only where that angle is
below ``GOOD`` (30 degrees), so the passes spend their time on the poor
tetrahedra (Klingner and Shewchuk's habit).  Faces on the boundary and between
regions are never flipped, boundary nodes never move: the boundary stays the
recovered surface exactly.  General edge removal (degree four and more),
vertex insertion and multi-face removal are not done.

The face adjacency (``nbr``: the tetrahedron across each face, -1 on the
boundary) is built once by hashing and kept up to date by each flip, which
rewrites its own rows and points its six (2-3) or six (3-2) outer neighbours
at the new tetrahedra; the ring of an edge is walked through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..flat import sort3
from ..predicates import orient3d

_JIT = dict(cache=True, nogil=True)
FACE = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)
MARGIN = 1e-3  # degrees
GOOD = 30.0  # degrees: flips and moves are tried only where the worst tetrahedron they touch is below this
BAND = 1e-9  # cosines this close to a limit's are decided in degrees (min_dihedral's rounding is far inside)


@dataclass
class SliverStats:
    flips23: int = 0
    flips32: int = 0
    moves: int = 0
    min_dihedral_before: float = 0.0
    min_dihedral_after: float = 0.0


@njit(**_JIT)
def _positive(P, a, b, c, d):
    """VTK-positive volume by the exact orient3d (orient3d < 0 is positive volume in VTK's order)."""
    return orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                    P[d, 0], P[d, 1], P[d, 2]) < 0.0


@njit(**_JIT)
def _unit_normal(P, p, q, r):
    ux, uy, uz = P[q, 0] - P[p, 0], P[q, 1] - P[p, 1], P[q, 2] - P[p, 2]
    wx, wy, wz = P[r, 0] - P[p, 0], P[r, 1] - P[p, 1], P[r, 2] - P[p, 2]
    nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    if ln == 0.0:
        return 0.0, 0.0, 0.0, False
    return nx / ln, ny / ln, nz / ln, True


@njit(**_JIT)
def _cos(f, g):
    return f[0] * g[0] + f[1] * g[1] + f[2] * g[2]


@njit(**_JIT)
def _min_cos(P, a, b, c, d):
    """(the largest cosine of a dihedral angle's supplement, clamped to [-1, 1]; False for a flat tetrahedron):
    the smallest dot product of two outward unit face normals, which ``min_dihedral`` turns into degrees."""
    n0 = _unit_normal(P, b, c, d)  # FACE's faces, opposite a, b, c, d
    n1 = _unit_normal(P, a, d, c)
    n2 = _unit_normal(P, a, b, d)
    n3 = _unit_normal(P, a, c, b)
    if not (n0[3] and n1[3] and n2[3] and n3[3]):
        return -1.0, False
    cs = min(_cos(n0, n1), _cos(n0, n2), _cos(n0, n3), _cos(n1, n2), _cos(n1, n3), _cos(n2, n3))
    return min(1.0, max(-1.0, cs)), True


@njit(**_JIT)
def _degrees(cs, ok):
    return 180.0 - np.degrees(np.arccos(cs)) if ok else 0.0


@njit(**_JIT)
def min_dihedral(P, a, b, c, d):
    """The smallest dihedral angle (degrees) of tetrahedron (a, b, c, d), 0 for a flat one.  The dihedral angle
    at an edge is 180 degrees less the angle between the outward normals of its two faces, so it grows with
    their dot product: the smallest is one arccos of the smallest dot product (this runs for every
    tetrahedron a flip or a move touches)."""
    cs, ok = _min_cos(P, a, b, c, d)
    return _degrees(cs, ok)


@njit(**_JIT)
def _beats(cs, ok, limit, climit):
    """min_dihedral > limit for the tetrahedron whose ``_min_cos`` is (cs, ok), climit = cos(180 - limit):
    decided on the cosine (the angle grows with it) unless it is within BAND of climit, where the angle is
    computed as ``min_dihedral`` does, so the answer is always min_dihedral's and the arccos (half the cost of
    an evaluation) runs only for the close calls."""
    if not ok:
        return 0.0 > limit
    if cs < climit - BAND:
        return False
    if cs > climit + BAND:
        return True
    return _degrees(cs, ok) > limit


@njit(**_JIT)
def _cos_limit(limit):
    return np.cos(np.radians(180.0 - limit))


@njit(**_JIT)
def max_dihedral(P, T):
    """The largest dihedral angle (degrees) over tetrahedra T: 180 less the angle between the outward normals
    whose dot product is largest (one arccos in all)."""
    cs = -1.0
    for t in range(T.shape[0]):
        a, b, c, d = T[t, 0], T[t, 1], T[t, 2], T[t, 3]
        n0, n1, n2, n3 = _unit_normal(P, b, c, d), _unit_normal(P, a, d, c), _unit_normal(P, a, b, d), \
            _unit_normal(P, a, c, b)
        if not (n0[3] and n1[3] and n2[3] and n3[3]):
            return 180.0
        cs = max(cs, _cos(n0, n1), _cos(n0, n2), _cos(n0, n3), _cos(n1, n2), _cos(n1, n3), _cos(n2, n3))
    return 180.0 - np.degrees(np.arccos(min(1.0, max(-1.0, cs)))) if T.shape[0] else 0.0


@njit(**_JIT)
def qualities(P, T):
    q = np.empty(T.shape[0])
    for t in range(T.shape[0]):
        q[t] = min_dihedral(P, T[t, 0], T[t, 1], T[t, 2], T[t, 3]) if T[t, 0] >= 0 else 180.0
    return q


@njit(**_JIT)
def _across(T, nbr, t, a, b, c):
    """The neighbour of t across its face {a, b, c} (-1 on the boundary)."""
    for j in range(4):
        w = T[t, j]
        if w != a and w != b and w != c:
            return nbr[t, j]
    return -1


@njit(**_JIT)
def _repoint(nbr, w, old, new):
    """w's neighbour ``old`` (across the one face they share) becomes ``new``."""
    if w < 0:
        return
    for j in range(4):
        if nbr[w, j] == old:
            nbr[w, j] = new
            return


@njit(**_JIT)
def _flip23(P, T, nbr, reg, q, t, i, s, margin, apply):
    """2-3 flip of the face opposite vertex i of t into slot s (free): the two tetrahedra (x, y, z, d),
    (x, y, z, e) become three around de when all three are positive by exact orient3d (de crosses the
    triangle xyz) and the smallest angle grows by more than ``margin``.  Returns the new smallest angle (-1
    when the flip is not allowed); made only when ``apply``."""
    u = nbr[t, i]
    if u < 0 or reg[u] != reg[t]:
        return -1.0
    x, y, z = T[t, FACE[i, 0]], T[t, FACE[i, 1]], T[t, FACE[i, 2]]
    d = T[t, i]
    e = -1
    for k in range(4):
        w = T[u, k]
        if w != x and w != y and w != z:
            e = w
    old = min(q[t], q[u])
    if not (_positive(P, x, y, d, e) and _positive(P, y, z, d, e) and _positive(P, z, x, d, e)):
        return -1.0
    c1, o1 = _min_cos(P, x, y, d, e)
    c2, o2 = _min_cos(P, y, z, d, e)
    c3, o3 = _min_cos(P, z, x, d, e)
    limit = old + margin
    climit = _cos_limit(limit)
    if not (_beats(c1, o1, limit, climit) and _beats(c2, o2, limit, climit) and _beats(c3, o3, limit, climit)):
        return -1.0
    q1, q2, q3 = _degrees(c1, o1), _degrees(c2, o2), _degrees(c3, o3)
    new = min(q1, min(q2, q3))
    if new <= old + margin:
        return -1.0
    if not apply:
        return new
    # the six outer faces, read before the rows are rewritten
    tx, ty, tz = _across(T, nbr, t, y, z, d), _across(T, nbr, t, z, x, d), _across(T, nbr, t, x, y, d)
    ux, uy, uz = _across(T, nbr, u, y, z, e), _across(T, nbr, u, z, x, e), _across(T, nbr, u, x, y, e)
    # slots: A = t (x, y, d, e), B = u (y, z, d, e), C = s (z, x, d, e); row i of nbr is across from vertex i
    # (an outer neighbour touches t or u, not both: else de would not cross xyz)
    _repoint(nbr, tx, t, u)
    _repoint(nbr, ty, t, s)
    _repoint(nbr, uy, u, s)
    _repoint(nbr, uz, u, t)
    T[t, 0], T[t, 1], T[t, 2], T[t, 3] = x, y, d, e
    T[u, 0], T[u, 1], T[u, 2], T[u, 3] = y, z, d, e
    T[s, 0], T[s, 1], T[s, 2], T[s, 3] = z, x, d, e
    nbr[t, 0], nbr[t, 1], nbr[t, 2], nbr[t, 3] = u, s, uz, tz
    nbr[u, 0], nbr[u, 1], nbr[u, 2], nbr[u, 3] = s, t, ux, tx
    nbr[s, 0], nbr[s, 1], nbr[s, 2], nbr[s, 3] = t, u, uy, ty
    q[t], q[u], q[s] = q1, q2, q3
    reg[s] = reg[t]
    return new


@njit(**_JIT)
def _ring3(T, nbr, reg, t, p, r):
    """The tetrahedra around the edge (T[t, p], T[t, r]) when it has exactly three, all of t's region, in a
    closed ring (an interior edge): (t2, t3), else (-1, -1)."""
    a, b = T[t, p], T[t, r]
    k = 0
    while k == p or k == r:
        k += 1
    prev, cur = t, nbr[t, k]
    r1 = r2 = -1
    while cur != t:
        if cur < 0 or reg[cur] != reg[t] or r2 >= 0:
            return -1, -1
        if r1 < 0:
            r1 = cur
        else:
            r2 = cur
        nxt = -1
        for j in range(4):
            w = T[cur, j]
            if w != a and w != b and nbr[cur, j] != prev:
                nxt = nbr[cur, j]
                break
        prev, cur = cur, nxt
    if r2 < 0:
        return -1, -1
    return r1, r2


@njit(**_JIT)
def _holds(T, t, x, y):
    hx = hy = False
    for j in range(4):
        hx |= T[t, j] == x
        hy |= T[t, j] == y
    return hx and hy


@njit(**_JIT)
def _flip32(P, T, nbr, q, a, b, t1, t2, t3, margin, apply):
    """3-2 flip of the edge ab of degree three (tetrahedra t1, t2, t3): they become (c, d, e, a) in slot t1 and
    (d, c, e, b) in slot t2 when ab crosses the triangle cde, both are positive by exact orient3d and the
    smallest angle grows by more than ``margin``.  Returns the new smallest angle (-1 when the flip is not
    allowed); made only when ``apply`` (t3 is then dead)."""
    c = d = e = -1
    for t in (t1, t2, t3):
        for j in range(4):
            w = T[t, j]
            if w != a and w != b and w != c and w != d and w != e:
                if c < 0:
                    c = w
                elif d < 0:
                    d = w
                else:
                    e = w
    if e < 0:
        return -1.0
    if not _positive(P, c, d, e, a):
        c, d = d, c
    if not (_positive(P, c, d, e, a) and _positive(P, d, c, e, b)):
        return -1.0
    # ab must cross the triangle cde: its three edges turn the same way around ab
    s1 = orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                  P[d, 0], P[d, 1], P[d, 2])
    s2 = orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[d, 0], P[d, 1], P[d, 2],
                  P[e, 0], P[e, 1], P[e, 2])
    s3 = orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[e, 0], P[e, 1], P[e, 2],
                  P[c, 0], P[c, 1], P[c, 2])
    if not ((s1 > 0 and s2 > 0 and s3 > 0) or (s1 < 0 and s2 < 0 and s3 < 0)):
        return -1.0
    old = min(q[t1], min(q[t2], q[t3]))
    c1, o1 = _min_cos(P, c, d, e, a)
    c2, o2 = _min_cos(P, d, c, e, b)
    limit = old + margin
    climit = _cos_limit(limit)
    if not (_beats(c1, o1, limit, climit) and _beats(c2, o2, limit, climit)):
        return -1.0
    q1, q2 = _degrees(c1, o1), _degrees(c2, o2)
    new = min(q1, q2)
    if new <= old + margin:
        return -1.0
    if not apply:
        return new
    # the old tetrahedron holding each ring edge, and the outer faces on a's side (opposite b) and b's side
    tde = t1 if _holds(T, t1, d, e) else (t2 if _holds(T, t2, d, e) else t3)
    tce = t1 if _holds(T, t1, c, e) else (t2 if _holds(T, t2, c, e) else t3)
    tcd = t1 if _holds(T, t1, c, d) else (t2 if _holds(T, t2, c, d) else t3)
    a_de, a_ce, a_cd = _across(T, nbr, tde, a, d, e), _across(T, nbr, tce, a, c, e), _across(T, nbr, tcd, a, c, d)
    b_de, b_ce, b_cd = _across(T, nbr, tde, b, d, e), _across(T, nbr, tce, b, c, e), _across(T, nbr, tcd, b, c, d)
    # each outer neighbour touches one old tetrahedron only (two would make it a new one's twin or give ab a
    # fourth tetrahedron), so it can be repointed at once
    _repoint(nbr, a_de, tde, t1)
    _repoint(nbr, a_ce, tce, t1)
    _repoint(nbr, a_cd, tcd, t1)
    _repoint(nbr, b_de, tde, t2)
    _repoint(nbr, b_ce, tce, t2)
    _repoint(nbr, b_cd, tcd, t2)
    T[t1, 0], T[t1, 1], T[t1, 2], T[t1, 3] = c, d, e, a
    T[t2, 0], T[t2, 1], T[t2, 2], T[t2, 3] = d, c, e, b
    T[t3, 0] = -1
    nbr[t1, 0], nbr[t1, 1], nbr[t1, 2], nbr[t1, 3] = a_de, a_ce, a_cd, t2
    nbr[t2, 0], nbr[t2, 1], nbr[t2, 2], nbr[t2, 3] = b_ce, b_de, b_cd, t1
    q[t1], q[t2] = q1, q2
    q[t3] = 180.0
    return new


_PAIRS = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], dtype=np.int64)


@njit(**_JIT)
def _flip_sweep(P, T, nbr, reg, q, nt, free, nfree, order, margin, good, pairs, tried):
    """One sweep of 2-3 and 3-2 flips over the tetrahedra ``order`` (those below ``good``, worst first): at
    each, of the flips of its faces and of its edges of degree three the one giving the largest smallest
    angle is made, and the tetrahedron now in its slot is tried again (every flip raises the smallest angle
    of what it replaces, so the sweep ends).  New tetrahedra take dead slots from ``free`` first, then rows
    past nt.  Every flip at t involves only t and its face neighbours (a degree-3 ring is t and two of
    them): ``tried[t]`` keeps their qualities' sum and slots' sum when no flip helped (NaN before), and t is
    not tried again while both are the same.  Returns (nt, nfree, 2-3 flips, 3-2 flips)."""
    f23 = 0
    f32 = 0
    for j in range(order.shape[0]):
        t = order[j]
        while T[t, 0] >= 0 and q[t] < good:
            sq = q[t]
            sn = 0.0
            for i in range(4):
                u = nbr[t, i]
                sn += u
                if u >= 0:
                    sq += q[u]
            if sq == tried[t, 0] and sn == tried[t, 1]:
                break
            best, bi, bk, b2, b3 = -1.0, -1, -1, -1, -1
            room = nfree > 0 or nt < T.shape[0]
            s = free[nfree - 1] if nfree > 0 else nt
            if room:
                for i in range(4):
                    v = _flip23(P, T, nbr, reg, q, t, i, s, margin, False)
                    if v > best:
                        best, bi = v, i
            for k in range(6):
                t2, t3 = _ring3(T, nbr, reg, t, pairs[k, 0], pairs[k, 1])
                if t2 < 0:
                    continue
                v = _flip32(P, T, nbr, q, T[t, pairs[k, 0]], T[t, pairs[k, 1]], t, t2, t3, margin, False)
                if v > best:
                    best, bi, bk, b2, b3 = v, -1, k, t2, t3
            if best < 0.0:
                tried[t, 0], tried[t, 1] = sq, sn
                break
            if bk < 0:
                _flip23(P, T, nbr, reg, q, t, bi, s, margin, True)
                if nfree > 0:
                    nfree -= 1
                else:
                    nt += 1
                f23 += 1
            else:
                _flip32(P, T, nbr, q, T[t, pairs[bk, 0]], T[t, pairs[bk, 1]], t, b2, b3, margin, True)
                free[nfree] = b3
                nfree += 1
                f32 += 1
    return nt, nfree, f23, f32


@njit(**_JIT)
def _smooth(P, T, q, start, items, free, margin, good, tried):
    """One Gauss-Seidel pass of guarded Laplacian moves of the free nodes; returns the moves made.  A step is
    given up at the first tetrahedron around the node that would not beat the old smallest angle or would
    not be positive.  ``tried[v]``: the sum of the qualities around v when a move of v last failed (NaN
    before): a node whose tetrahedra are all as they were fails again, so it is not tried."""
    moves = 0
    deg = 0
    for v in range(free.shape[0]):
        deg = max(deg, start[v + 1] - start[v])
    qnew = np.empty(max(deg, 1))
    for v in range(free.shape[0]):
        if not free[v] or start[v + 1] == start[v]:
            continue
        old = 180.0
        sig = 0.0
        for j in range(start[v], start[v + 1]):
            old = min(old, q[items[j]])
            sig += q[items[j]]
        if old >= good or sig == tried[v]:
            continue
        # the mean of the other vertices of the tetrahedra around v (a neighbour counts once per tetrahedron)
        cx = cy = cz = 0.0
        k = 0
        for j in range(start[v], start[v + 1]):
            t = items[j]
            for i in range(4):
                w = T[t, i]
                if w != v:
                    cx += P[w, 0]
                    cy += P[w, 1]
                    cz += P[w, 2]
                    k += 1
        cx, cy, cz = cx / k, cy / k, cz / k
        x0, y0, z0 = P[v, 0], P[v, 1], P[v, 2]
        step = 1.0
        moved = False
        limit = old + margin
        climit = _cos_limit(limit)
        for _ in range(3):
            P[v, 0] = x0 + step * (cx - x0)
            P[v, 1] = y0 + step * (cy - y0)
            P[v, 2] = z0 + step * (cz - z0)
            ok = True
            for j in range(start[v], start[v + 1]):
                t = items[j]
                a, b, c, d = T[t, 0], T[t, 1], T[t, 2], T[t, 3]
                cs, flat_ok = _min_cos(P, a, b, c, d)
                if not _beats(cs, flat_ok, limit, climit) or not _positive(P, a, b, c, d):
                    ok = False
                    break
                qnew[j - start[v]] = cs
            if ok:
                for j in range(start[v], start[v + 1]):
                    q[items[j]] = _degrees(qnew[j - start[v]], True)
                moves += 1
                moved = True
                break
            step *= 0.5
        if not moved:
            P[v, 0], P[v, 1], P[v, 2] = x0, y0, z0
            tried[v] = sig
    return moves


@njit(**_JIT)
def _hash_size(k):
    cap = 1
    while cap < 2 * k:
        cap *= 2
    return cap


@njit(**_JIT)
def _neighbours(T):
    """nbr[t, i]: the tetrahedron across the face opposite vertex i, -1 on the boundary (faces matched in an
    open-addressing hash of their sorted vertex triples)."""
    m = T.shape[0]
    nbr = np.full((m, 4), -1, dtype=np.int64)
    cap = _hash_size(4 * m)
    mask = cap - 1
    ka = np.full(cap, -1, dtype=np.int64)
    kb = np.empty(cap, dtype=np.int64)
    kc = np.empty(cap, dtype=np.int64)
    val = np.empty(cap, dtype=np.int64)
    for t in range(m):
        for i in range(4):
            x, y, z = T[t, FACE[i, 0]], T[t, FACE[i, 1]], T[t, FACE[i, 2]]
            x, y, z = sort3(x, y, z)
            h = ((x * np.int64(73856093)) ^ (y * np.int64(19349663)) ^ (z * np.int64(83492791))) & mask
            while ka[h] != -1 and not (ka[h] == x and kb[h] == y and kc[h] == z):
                h = (h + 1) & mask
            if ka[h] == -1:
                ka[h], kb[h], kc[h], val[h] = x, y, z, 4 * t + i
            else:
                o = val[h]
                nbr[t, i] = o >> 2
                nbr[o >> 2, o & 3] = t
    return nbr


@njit(**_JIT)
def _incidence(T, n):
    """CSR of the live tetrahedra (T[t, 0] >= 0) at each node (by a counting sort: each node's tetrahedra in
    increasing order)."""
    start = np.zeros(n + 1, dtype=np.int64)
    for t in range(T.shape[0]):
        if T[t, 0] < 0:
            continue
        for i in range(4):
            start[T[t, i] + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    items = np.empty(start[n], dtype=np.int64)
    for t in range(T.shape[0]):
        if T[t, 0] < 0:
            continue
        for i in range(4):
            v = T[t, i]
            items[fill[v]] = t
            fill[v] += 1
    return start, items


@njit(**_JIT)
def _fixed_nodes(T, nbr, reg, n):
    """Nodes on a face without a neighbour or between regions: no flip changes those faces, so these stay."""
    fixed = np.zeros(n, dtype=np.bool_)
    for t in range(T.shape[0]):
        for i in range(4):
            u = nbr[t, i]
            if u < 0 or reg[u] != reg[t]:
                for j in range(3):
                    fixed[T[t, FACE[i, j]]] = True
    return fixed


def improve(P, T, region, passes: int = 4, progress=None, nbr=None):
    """Flips and smoothing of the tetrahedra T (VTK-positive) of points P (moved in place); see the module
    docstring.  ``nbr``: the row across each face (-1 on the boundary) when the caller knows it, else it is
    found by hashing the faces.  Returns (T, region, SliverStats)."""
    T = np.ascontiguousarray(T, dtype=np.int64)
    reg = np.ascontiguousarray(region, dtype=np.int64)
    st = SliverStats()
    q = qualities(P, T)
    st.min_dihedral_before = float(q.min()) if len(q) else 0.0
    n, m = len(P), len(T)
    nbr = _neighbours(T) if nbr is None else np.ascontiguousarray(nbr, dtype=np.int64)
    free = ~_fixed_nodes(T, nbr, reg, n)
    # room for the tetrahedra 2-3 flips add (each adds one; 3-2 flips free slots for them)
    room = m // 2 + 16
    T = np.vstack([T, np.full((room, 4), -1, dtype=np.int64)])
    nbr = np.vstack([nbr, np.full((room, 4), -1, dtype=np.int64)])
    reg = np.concatenate([reg, np.zeros(room, dtype=np.int64)])
    q = np.concatenate([q, np.full(room, 180.0)])
    dead = np.zeros(len(T), dtype=np.int64)
    tried = np.full(n, np.nan)
    tried_flip = np.full((len(T), 2), np.nan)
    nt, nfree = m, 0
    for p in range(passes):
        if progress is not None:
            progress.update("sliver removal", p / passes)
        low = np.flatnonzero(q[:nt] < GOOD)
        order = low[np.argsort(q[low], kind="stable")]
        nt, nfree, f23, f32 = _flip_sweep(P, T, nbr, reg, q, nt, dead, nfree, order, MARGIN, GOOD, _PAIRS,
                                          tried_flip)
        st.flips23 += f23
        st.flips32 += f32
        start, items = _incidence(T[:nt], n)
        moves = _smooth(P, T, q, start, items, free, MARGIN, GOOD, tried)
        st.moves += moves
        if f23 + f32 == 0 and moves == 0:
            break
    live = np.flatnonzero(T[:nt, 0] >= 0)
    T, reg, q = T[live], reg[live], q[live]
    st.min_dihedral_after = float(q.min()) if len(q) else 0.0
    return T, reg, st
