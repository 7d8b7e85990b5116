"""Delaunay tetrahedralisation of a point set in space, by Bowyer-Watson insertion.

    delaunay(points)          -> (m, 4) int64 tetrahedra of positive volume
    delaunay_full(points)     -> (tetrahedra, duplicate_of)

Method (Bowyer 1981, Watson 1981), on flat arrays:

- order: BRIO rounds along a 3D Hilbert curve (``meshcore.brio``), so each
  insertion starts next to the previous one;
- locate: a stochastic visibility walk from the last tetrahedron made, one
  ``orient3d`` per face crossed;
- cavity: every tetrahedron whose circumsphere holds the new point strictly
  inside (``insphere``), grown from the one containing it across faces;
- fill: the cavity's boundary faces each make a new tetrahedron with the new
  point, whose faces are matched through a small hash of directed edges.

The convex hull is closed by a ghost vertex at infinity: each hull triangle
carries a ghost tetrahedron, so every face has two sides and a point outside
the hull is inserted the same way.  A ghost's "circumsphere" is the open half
space beyond its hull face; a point in the face's plane is inside it exactly
when it is inside the face's circumcircle, which is where the plane cuts the
sphere of the finite tetrahedron on the other side, so that test is exact
too.  With this rule the cavity is always star-shaped from the point and no
new tetrahedron is flat.

Only the exact predicates decide topology: every tetrahedron has positive
volume (VTK's order: (b - a) x (c - a) . (d - a) > 0) and no input point lies
strictly inside any circumsphere, so the result is a Delaunay
tetrahedralisation of the points, covering their convex hull (one of them
when five or more are cospherical: ties never join a cavity).  A point equal
to an earlier one is not inserted but reported as its duplicate.

Layout: ``tet[4t + i]`` is vertex i of tetrahedron t; ``adj[4t + i] = 4u + j``
when the face of t opposite vertex i is the face of u opposite vertex j; the
face opposite vertex i is ``FACE[i]``, oriented outwards.
"""

import numpy as np
from numba import njit

from ..brio import brio_order_3d
from ..errors import MeshError
from ..flat import grow
from ..predicates import insphere, orient2d, orient3d

# insphere multiplies five coordinate differences: (2 * 1e60)^5 stays below the float64 maximum
MAX_COORDINATE = 1e60

# the face opposite vertex i, oriented outwards (counter-clockwise seen from outside)
FACE = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)

_OK = 0
_FEW_DISTINCT = 1  # fewer than four distinct points
_COPLANAR = 2  # all points in one plane

_JIT = dict(cache=True, nogil=True)


@njit(inline="always", **_JIT)
def _beyond(P, a, b, c, p):
    """> 0 when p lies beyond the outward face (a, b, c); exact sign."""
    return -orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                     P[p, 0], P[p, 1], P[p, 2])


@njit(inline="always", **_JIT)
def _in_sphere(P, tet, t, p):
    """> 0 when p lies strictly inside the circumsphere of the finite tetrahedron t (positive volume)."""
    a, b, c, d = tet[4 * t], tet[4 * t + 1], tet[4 * t + 2], tet[4 * t + 3]
    # insphere is positive inside for orient3d > 0, which is negative volume: swap two vertices
    return insphere(P[b, 0], P[b, 1], P[b, 2], P[a, 0], P[a, 1], P[a, 2], P[c, 0], P[c, 1], P[c, 2],
                    P[d, 0], P[d, 1], P[d, 2], P[p, 0], P[p, 1], P[p, 2])


@njit(inline="always", **_JIT)
def _ghost_slot(tet, t, inf):
    for i in range(4):
        if tet[4 * t + i] == inf:
            return i
    return -1


@njit(inline="always", **_JIT)
def _conflict(P, tet, adj, t, p, inf, face):
    """True when p is strictly inside t's circumsphere (a ghost's: beyond its hull face, or in its plane and
    inside the face's circumcircle)."""
    g = _ghost_slot(tet, t, inf)
    if g < 0:
        return _in_sphere(P, tet, t, p) > 0.0
    a, b, c = tet[4 * t + face[g, 0]], tet[4 * t + face[g, 1]], tet[4 * t + face[g, 2]]
    # the hull face is oriented outwards of the ghost, into the hull: p beyond the hull is behind it
    s = _beyond(P, a, b, c, p)
    if s < 0.0:
        return True
    if s > 0.0:
        return False
    return _in_sphere(P, tet, adj[4 * t + g] >> 2, p) > 0.0


@njit(**_JIT)
def _edge_after_ghost(tet, t, i, inf, face):
    """The face of ghost t opposite vertex i read cyclically from the ghost vertex: its two other vertices."""
    f0, f1, f2 = tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]]
    if f0 == inf:
        return f1, f2
    if f1 == inf:
        return f2, f0
    return f0, f1


@njit(**_JIT)
def _first_tetrahedron(P, order):
    """Positions in ``order`` of four points spanning space, found greedily; -1s when there are none."""
    n = order.shape[0]
    i0 = 0
    a = order[0]
    i1 = -1
    for k in range(1, n):
        q = order[k]
        if P[q, 0] != P[a, 0] or P[q, 1] != P[a, 1] or P[q, 2] != P[a, 2]:
            i1 = k
            break
    if i1 < 0:
        return i0, -1, -1, -1, _FEW_DISTINCT
    b = order[i1]
    i2 = -1
    for k in range(i1 + 1, n):
        q = order[k]
        # not on line ab: one of the three projections of the triangle abq has non-zero area (exact)
        if (orient2d(P[a, 0], P[a, 1], P[b, 0], P[b, 1], P[q, 0], P[q, 1]) != 0.0
                or orient2d(P[a, 1], P[a, 2], P[b, 1], P[b, 2], P[q, 1], P[q, 2]) != 0.0
                or orient2d(P[a, 2], P[a, 0], P[b, 2], P[b, 0], P[q, 2], P[q, 0]) != 0.0):
            i2 = k
            break
    if i2 < 0:
        return i0, i1, -1, -1, _COPLANAR
    c = order[i2]
    for k in range(i2 + 1, n):
        q = order[k]
        if orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                    P[q, 0], P[q, 1], P[q, 2]) != 0.0:
            return i0, i1, i2, k, _OK
    return i0, i1, i2, -1, _COPLANAR


_GROW = 3  # an insertion found a work array too short: grown, then the same point again


@njit(**_JIT)
def _insert_run(P, order, k0, dup, placed, face, inf, tet, adj, mark, cavity, bface, free, newt, fverts, hkey, hval,
                hused, state):
    """Insert the points order[k0:] one Bowyer-Watson step each; returns (k, status): _OK when all are in, or
    _GROW with k the point whose step found ``tet`` (and ``adj``, ``mark``), the cavity, border, free list or
    hash too short (nothing of that step is written; the caller grows the arrays and calls again from k).

    No array is reassigned here: numba would count references at every such assignment in the loop, two atomic
    operations each, which cost more than the predicates.  ``state`` carries (tetrahedra, free slots, last
    tetrahedron made, cavity stamp, random state) between calls, and on _GROW (whether the cavity or its
    border ran out, the cavity's and the border's size so far) after them."""
    nt, nfree, last, stamp = state[0], state[1], state[2], state[3]
    rng = np.uint64(state[4])
    hmask = hkey.shape[0] - 1
    for k in range(k0, order.shape[0]):
        p = order[k]
        if placed[p]:
            continue
        # -- locate: visibility walk over finite tetrahedra
        t = last
        if tet[4 * t] < 0 or _ghost_slot(tet, t, inf) >= 0:
            t = 0
            while tet[4 * t] < 0 or _ghost_slot(tet, t, inf) >= 0:
                t += 1
        start = -1
        while True:
            rng ^= rng << np.uint64(13)
            rng ^= rng >> np.uint64(7)
            rng ^= rng << np.uint64(17)
            r = np.int64(rng & np.uint64(3))
            moved = False
            for s in range(4):
                i = (r + s) & 3
                u, v, w = tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]]
                if orient3d(P[u, 0], P[u, 1], P[u, 2], P[v, 0], P[v, 1], P[v, 2], P[w, 0], P[w, 1], P[w, 2],
                            P[p, 0], P[p, 1], P[p, 2]) < 0.0:  # p beyond the face
                    nb = adj[4 * t + i] >> 2
                    if (tet[4 * nb] == inf or tet[4 * nb + 1] == inf or tet[4 * nb + 2] == inf
                            or tet[4 * nb + 3] == inf):
                        start = nb
                    else:
                        t = nb
                        moved = True
                    break
            if start >= 0 or not moved:
                break
        if start < 0:
            start = t
            # p in the closed tetrahedron t: a duplicate when it is one of its vertices
            is_dup = -1
            for i in range(4):
                q = tet[4 * t + i]
                if P[q, 0] == P[p, 0] and P[q, 1] == P[p, 1] and P[q, 2] == P[p, 2]:
                    is_dup = q
            if is_dup >= 0:
                dup[p] = is_dup
                placed[p] = True
                continue
        # -- cavity: depth-first over conflicting neighbours
        stamp += 1
        cavity[0] = start
        mark[start] = stamp
        nc = 1
        nb_ = 0
        top = 0
        short = False
        while top < nc and not short:
            t = cavity[top]
            top += 1
            for i in range(4):
                e = adj[4 * t + i]
                u = e >> 2
                if mark[u] == stamp:
                    continue
                # u in conflict: p strictly inside its circumsphere (a ghost's: beyond its hull face, or in its
                # plane and inside the circumsphere of the finite tetrahedron across it); written out here, as a
                # function taking the arrays would cost reference counts on every call
                g = -1
                for j in range(4):
                    if tet[4 * u + j] == inf:
                        g = j
                x = u
                hit = False
                if g >= 0:
                    a, b, c = tet[4 * u + face[g, 0]], tet[4 * u + face[g, 1]], tet[4 * u + face[g, 2]]
                    o = orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                                 P[p, 0], P[p, 1], P[p, 2])
                    hit = o > 0.0  # beyond the hull face (which faces into the hull)
                    x = adj[4 * u + g] >> 2 if o == 0.0 else -1
                if x >= 0:
                    a, b, c, d = tet[4 * x], tet[4 * x + 1], tet[4 * x + 2], tet[4 * x + 3]
                    # insphere is positive inside for orient3d > 0, which is negative volume: a and b swapped
                    hit = insphere(P[b, 0], P[b, 1], P[b, 2], P[a, 0], P[a, 1], P[a, 2], P[c, 0], P[c, 1], P[c, 2],
                                   P[d, 0], P[d, 1], P[d, 2], P[p, 0], P[p, 1], P[p, 2]) > 0.0
                if hit:
                    if nc >= cavity.shape[0]:
                        short = True
                        break
                    mark[u] = stamp
                    cavity[nc] = u
                    nc += 1
                else:
                    if nb_ >= bface.shape[0]:
                        short = True
                        break
                    bface[nb_] = 4 * t + i
                    nb_ += 1
        # (a tetrahedron tested out of conflict never joins later: the test does not change)
        if (short or nb_ > newt.shape[0] or nb_ > fverts.shape[0] or nfree + nc > free.shape[0]
                or 4 * (nt + nb_) > tet.shape[0] or 4 * nb_ > hkey.shape[0]):
            state[0], state[1], state[2], state[3], state[4] = nt, nfree, last, stamp, np.int64(rng)
            state[5], state[6], state[7] = short, nc, nb_  # what the caller grows
            return k, _GROW
        placed[p] = True
        # -- fill: one new tetrahedron (p, a, b, c) per boundary face (a, b, c); slots of the cavity reused,
        # so every boundary face is read before any slot is written
        for j in range(nb_):
            f = bface[j]
            t, i = f >> 2, f & 3
            fverts[j, 0] = tet[4 * t + face[i, 0]]
            fverts[j, 1] = tet[4 * t + face[i, 1]]
            fverts[j, 2] = tet[4 * t + face[i, 2]]
            fverts[j, 3] = adj[f]
        for j in range(nc):
            free[nfree] = cavity[j]
            nfree += 1
        for j in range(nb_):
            fa, fb, fc, outer = fverts[j, 0], fverts[j, 1], fverts[j, 2], fverts[j, 3]
            if nfree > 0:
                nfree -= 1
                s = free[nfree]
            else:
                s = nt
                nt += 1
            newt[j] = s
            tet[4 * s], tet[4 * s + 1], tet[4 * s + 2], tet[4 * s + 3] = p, fa, fb, fc
            adj[4 * s] = outer
            adj[outer] = 4 * s
        # the new tetrahedra's faces through p: directed edge (x -> y) of face j meets (y -> x)
        nused = 0
        for j in range(nb_):
            s = newt[j]
            for i in range(1, 4):
                x, y = tet[4 * s + face[i, 1]], tet[4 * s + face[i, 2]]
                want = np.int64(y) * np.int64(inf + 1) + np.int64(x)
                h = (want * np.int64(0x9E3779B1)) & hmask
                while hkey[h] != -1 and hkey[h] != want:  # past tombstones (-2) too
                    h = (h + 1) & hmask
                if hkey[h] == want:
                    o = hval[h]
                    adj[4 * s + i] = o
                    adj[o] = 4 * s + i
                    hkey[h] = -2  # matched: a tombstone, the probe chain stays intact
                else:
                    key = np.int64(x) * np.int64(inf + 1) + np.int64(y)
                    h = (key * np.int64(0x9E3779B1)) & hmask
                    while hkey[h] >= 0:
                        h = (h + 1) & hmask
                    hkey[h] = key
                    hval[h] = 4 * s + i
                    hused[nused] = h
                    nused += 1
        for j in range(nused):  # clear only what this insertion used
            hkey[hused[j]] = -1
        # mark the unused slots dead; the last finite new tetrahedron starts the next walk
        for j in range(nfree):
            tet[4 * free[j]] = -1
        for j in range(nb_):
            if _ghost_slot(tet, newt[j], inf) < 0:
                last = newt[j]
    state[0], state[1], state[2], state[3], state[4] = nt, nfree, last, stamp, np.int64(rng)
    return order.shape[0], _OK


@njit(**_JIT)
def _tetrahedralise(P, order, dup, face, seed):
    """All points of ``order`` into a Delaunay tetrahedralisation with ghosts; returns (tet, adj, nt, status).

    Vertex ``n`` (one past the points) is the ghost vertex.  Dead slots have tet[4t] = -1.
    """
    n = P.shape[0] - 1  # the last row of P is a placeholder for the ghost vertex
    inf = n
    cap = 4 * (7 * n + 64)
    tet = np.empty(cap, dtype=np.int32)
    adj = np.empty(cap, dtype=np.int32)
    i0, i1, i2, i3, status = _first_tetrahedron(P, order)
    if status != _OK:
        return tet, adj, 0, status
    a, b, c, d = order[i0], order[i1], order[i2], order[i3]
    if _beyond(P, a, b, c, d) < 0.0:  # volume(a, b, c, d) = (b - a) x (c - a) . (d - a) must be positive
        a, b = b, a
    tet[0], tet[1], tet[2], tet[3] = a, b, c, d
    nt = 1
    # four ghosts, one on each face: ghost on face i = the face's vertices reversed plus the ghost vertex
    for i in range(4):
        u, v, w = tet[face[i, 0]], tet[face[i, 1]], tet[face[i, 2]]
        g = nt
        # positive with the ghost vertex read as a point far beyond the outward face (u, v, w)
        tet[4 * g], tet[4 * g + 1], tet[4 * g + 2], tet[4 * g + 3] = u, v, w, inf
        adj[4 * g + 3] = 4 * 0 + i
        adj[4 * 0 + i] = 4 * g + 3
        nt += 1
    # ghost-ghost faces (x, y, ghost), read from the ghost vertex on, meet as x -> y and y -> x
    for g in range(1, 5):
        for j in range(3):
            x, y = _edge_after_ghost(tet, g, j, inf, face)
            for h in range(1, 5):
                for k in range(3):
                    if h != g:
                        xx, yy = _edge_after_ghost(tet, h, k, inf, face)
                        if xx == y and yy == x:
                            adj[4 * g + j] = 4 * h + k
    for k in range(order.shape[0]):
        dup[order[k]] = -1
    placed = np.zeros(P.shape[0], dtype=np.bool_)
    placed[a] = placed[b] = placed[c] = placed[d] = True

    # work arrays, grown (doubled) by the loop below when an insertion finds one too short
    mark = np.zeros(cap // 4, dtype=np.int64)  # stamp of the insertion whose cavity holds the tetrahedron
    cavity = np.empty(256, dtype=np.int64)
    bface = np.empty(256, dtype=np.int64)  # boundary faces: 4 t + i of the cavity tetrahedron
    free = np.empty(1024, dtype=np.int64)
    newt = np.empty(256, dtype=np.int64)
    fverts = np.empty((256, 4), dtype=np.int64)  # per boundary face: its three vertices and the outer face
    hkey = np.full(1024, -1, dtype=np.int64)
    hval = np.empty(1024, dtype=np.int64)
    hused = np.empty(1024, dtype=np.int64)
    state = np.zeros(8, dtype=np.int64)
    state[0] = nt
    state[4] = np.int64(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(12345))
    k = 0
    while True:
        k, status = _insert_run(P, order, k, dup, placed, face, inf, tet, adj, mark, cavity, bface, free, newt,
                                fverts, hkey, hval, hused, state)
        if status == _OK:
            break
        # grow only what the step found short (a cavity of every tetrahedron, a sphere's centre, must not
        # double the tetrahedra each time its cavity array doubles)
        short, nc, nb_ = state[5], state[6], state[7]
        if short:
            cavity = grow(cavity, 2 * cavity.shape[0])
            bface = grow(bface, 2 * bface.shape[0])
        if nb_ > newt.shape[0] or nb_ > fverts.shape[0]:
            newt = grow(newt, 2 * nb_)
            fverts = np.empty((2 * nb_, 4), dtype=np.int64)
        if state[1] + nc > free.shape[0]:
            free = grow(free, 2 * (state[1] + nc))
        if 4 * (state[0] + nb_) > tet.shape[0]:
            tet = grow(tet, max(2 * tet.shape[0], 8 * (state[0] + nb_)))
            adj = grow(adj, tet.shape[0])
            mk = np.zeros(tet.shape[0] // 4, dtype=np.int64)
            mk[: mark.shape[0]] = mark
            mark = mk
        if 4 * nb_ > hkey.shape[0]:
            size = hkey.shape[0]
            while size < 8 * nb_:  # a power of two (the hash masks with size - 1)
                size *= 2
            hkey = np.full(size, -1, dtype=np.int64)  # all -1: the hash is left empty after each step
            hval = np.empty(size, dtype=np.int64)
            hused = np.empty(size, dtype=np.int64)
    return tet, adj, state[0], _OK


def delaunay_full(points, seed: int = 0):
    """(tetrahedra (m, 4) int64 of positive volume, duplicate_of (n,) int64: for a point equal to one inserted
    before it, that point (a vertex), else -1)."""
    P = np.asarray(points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise MeshError(f"delaunay needs an (n, 3) array of points in space, not one of shape {P.shape}.")
    n = len(P)
    if n < 4:
        raise MeshError(f"A tetrahedralisation needs at least 4 points; there are {n}.")
    if not np.isfinite(P).all():
        i = int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])
        raise MeshError(f"Point {i} has a NaN or infinite coordinate; every coordinate must be a finite number.")
    if np.abs(P).max() > MAX_COORDINATE:
        raise MeshError(f"Coordinates must stay below {MAX_COORDINATE:.0e} in magnitude, so that the exact "
                        "predicates cannot overflow; scale the points down first.")
    if 7 * n + 64 > np.iinfo(np.int32).max // 4:
        raise MeshError(f"{n} points are more than this tetrahedraliser's int32 arrays can index.")
    Pk = np.vstack([P, np.zeros((1, 3))])  # a placeholder row for the ghost vertex
    order = brio_order_3d(P, seed)
    dup = np.full(n + 1, -1, dtype=np.int64)
    tet, adj, nt, status = _tetrahedralise(Pk, order, dup, FACE, seed)
    if status == _FEW_DISTINCT:
        raise MeshError("Fewer than four distinct points: there is no volume to tetrahedralise.")
    if status == _COPLANAR:
        raise MeshError("All the points lie in one plane, so they span no volume: use the planar delaunay.")
    T = tet[: 4 * nt].reshape(nt, 4)
    keep = (T[:, 0] >= 0) & (T < n).all(axis=1)
    return T[keep].astype(np.int64), dup[:n]


def delaunay(points, seed: int = 0) -> np.ndarray:
    """The Delaunay tetrahedralisation of (n, 3) points: (m, 4) int64 tetrahedra of positive volume."""
    return delaunay_full(points, seed)[0]
