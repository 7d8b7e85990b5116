"""The 3D advancing front's kernel: a front of oriented triangles, a hash of its faces, a background grid.

    status, npts, nf, nt, made_t, made_p = advance(P, npts, F, nf, falive, fails, T, nt, hsz, origin, g, dims,
                                                   head, enext, eitem, phead, pnext, fcount, budget, max_points,
                                                   stats)
    # flat arrays prepared, grown and read by tet.aft; this file only works on them

The front is a set of triangles (a, b, c) oriented so that the unmeshed
region R lies on their positive side: ``orient3d(a, b, c, x) > 0`` for x in
R near the face (Shewchuk's sign; it is the input surface's outward
orientation seen from the material).  One step takes the front face f of
smallest key, places the apex of the regular tetrahedron on it at the local
size h (the "optimal point", at distance h from a, b, c), gathers the front
points near it from the grid, and tries the candidates in order (front points
close to the optimal point, the optimal point itself, the other front
points, the optimal point at reduced heights).  A candidate p is accepted
when the tetrahedron K = (a, b, c, p) is positive (exact ``orient3d``), not
too flat (mean ratio at least ``ETA``, lowered at each retry of the face), a
new point is not too near an existing one, no new face leaves a gap thinner
than ``WEDGE`` against a front face at a shared edge, and K meets every
front face G near it properly: K and G intersect exactly in the convex hull
of their shared vertices.  That is certified by a plane through three of
their vertices with K's other vertices strictly on one side and G's strictly
on the other (exact ``orient3d``); vertices in the plane are allowed when a
line through two of them separates the two hulls in the plane (exact
``orient2d`` along the plane's dominant axes), else the plane is
disqualified, so no degenerate contact is ever accepted.  A face of K that
equals a front face must face K.

Why that suffices: K's interior is connected and meets no front face, and
next to f it lies in R, so it lies in R: the new tetrahedron overlaps no
tetrahedron made before, and the front stays a proper surface.  A face that
no candidate fits is put back behind the others (``MAX_FAILS`` times); when
none is left to try the kernel stops, and ``tet.aft`` closes what is left.
"""

from __future__ import annotations

import heapq

import numpy as np
from numba import njit
from numba import types
from numba.typed import Dict

from ..flat import sort3
from ..predicates import orient2d, orient3d

_JIT = dict(cache=True, nogil=True)

DONE, STUCK, ROOM, PAUSE = 0, 1, 2, 3
MAX_FAILS = 3  # tries per face (len(ETA))
ETA_FLAT = 1e-3  # flatter than this is degenerate to a checker's tolerance: never made, even to close a pocket
ETA = (0.3, 0.1, 0.02)  # the flattest tetrahedron the front makes at a face's 1st, 2nd, 3rd try (mean ratio;
#                         1 for the regular one): quality first, then closing
NEAR = 0.5              # front points closer than NEAR h to the optimal point are tried before it
REACH = 1.6             # front points farther than REACH h from the optimal point are not candidates
SPACING = 0.45          # a new point keeps this fraction of its distance to the face from every other point
MAX_CAND = 48
WEDGE = (20.0, 10.0, 2.0)  # the least empty dihedral (degrees) a new face may leave against a front face at an
#                            edge, by try: a thinner gap would be a pocket only a sliver closes


# the 35 triples of 7 vertices, the four faces of K = (0, 1, 2, 3) first
def _triples():
    first = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    rest = [(i, j, k) for i in range(7) for j in range(i + 1, 7) for k in range(j + 1, 7) if (i, j, k) not in first]
    return np.array(first + rest, dtype=np.int64)


TRIPLES = _triples()


@njit(**_JIT)
def _o3(P, a, b, c, d):
    return orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                    P[d, 0], P[d, 1], P[d, 2])


@njit(**_JIT)
def _key(a, b, c, n):
    """A hash key of the unordered triple (fits int64 below two million points)."""
    x, y, z = sort3(a, b, c)
    return (x * n + y) * n + z


@njit(**_JIT)
def _line_separates(P, U, inA, inB, W, on, x, y, i, j):
    """In the plane (coordinates x, y of an exactly coplanar set): the line through W[i], W[j] has the
    other A points strictly on one side and the other B points strictly on the other."""
    sA = 0
    sB = 0
    p, q = U[W[i]], U[W[j]]
    for r in range(on):
        if r == i or r == j:
            continue
        v = W[r]
        o = orient2d(P[p, x], P[p, y], P[q, x], P[q, y], P[U[v], x], P[U[v], y])
        if o == 0.0:
            return False
        s = 1 if o > 0.0 else -1
        if inA[v]:
            if sA == 0:
                sA = s
            elif sA != s:
                return False
        if inB[v]:
            if sB == 0:
                sB = s
            elif sB != s:
                return False
    return sA == 0 or sB == 0 or sA != sB


@njit(**_JIT)
def _plane_separates(P, U, inA, inB, m, i, j, k, W):
    """The plane through U[i], U[j], U[k] has A's vertices off it on one side and B's on the other, and in the
    plane the hulls of A's and B's vertices on it meet only in their shared ones (a separating line)."""
    sA = 0
    sB = 0
    on = 0
    k_on = 0
    for v in range(m):
        o = 0.0
        if v != i and v != j and v != k:
            o = _o3(P, U[i], U[j], U[k], U[v])
        if o == 0.0:
            W[on] = v
            on += 1
            if inA[v]:
                k_on += 1
            continue
        s = 1 if o > 0.0 else -1
        if inA[v]:
            if sA == 0:
                sA = s
            elif sA != s:
                return False
        if inB[v]:
            if sB == 0:
                sB = s
            elif sB != s:
                return False
    if k_on >= 4:  # the three points are collinear: no plane
        return False
    if not (sA == 0 or sB == 0 or sA != sB):
        return False
    a_only = False
    b_only = False
    for r in range(on):
        v = W[r]
        if inA[v] and not inB[v]:
            a_only = True
        if inB[v] and not inA[v]:
            b_only = True
    if not (a_only and b_only):
        return True  # one side's hull on the plane is a face of the shared vertices' hull
    # project along the plane's dominant normal axis: orientations of exactly coplanar points are exact there
    a, b, c = U[i], U[j], U[k]
    ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    nx, ny, nz = abs(uy * vz - uz * vy), abs(uz * vx - ux * vz), abs(ux * vy - uy * vx)
    if nx >= ny and nx >= nz:
        x, y = 1, 2
    elif ny >= nz:
        x, y = 2, 0
    else:
        x, y = 0, 1
    for r in range(on):
        for t in range(r + 1, on):
            if _line_separates(P, U, inA, inB, W, on, x, y, r, t):
                return True
    return False


@njit(**_JIT)
def proper(P, k4, g3, U, inA, inB, gi, W, triples):
    """True when tetrahedron k4 and triangle g3 meet exactly in the hull of their shared vertices (fewer than
    three shared), certified by a separating plane through three of their vertices (see the module)."""
    m = 4
    for q in range(4):
        U[q] = k4[q]
        inA[q] = True
        inB[q] = False
    for r in range(3):
        v = g3[r]
        at = -1
        for q in range(4):
            if k4[q] == v:
                at = q
        if at < 0:
            U[m] = v
            inA[m] = False
            inB[m] = True
            at = m
            m += 1
        else:
            inB[at] = True
        gi[r] = at
    if _plane_separates(P, U, inA, inB, m, gi[0], gi[1], gi[2], W):
        return True
    for t in range(triples.shape[0]):
        i, j, k = triples[t, 0], triples[t, 1], triples[t, 2]
        if k >= m:
            continue
        if _plane_separates(P, U, inA, inB, m, i, j, k, W):
            return True
    return False


@njit(**_JIT)
def _cell(x, y, z, origin, g, dims):
    i = min(max(int(np.floor((x - origin[0]) / g)), 0), dims[0] - 1)
    j = min(max(int(np.floor((y - origin[1]) / g)), 0), dims[1] - 1)
    k = min(max(int(np.floor((z - origin[2]) / g)), 0), dims[2] - 1)
    return i, j, k


@njit(**_JIT)
def _bin_face(P, F, f, origin, g, dims, head, enext, eitem, ne):
    a, b, c = F[f, 0], F[f, 1], F[f, 2]
    i0, j0, k0 = _cell(min(P[a, 0], P[b, 0], P[c, 0]), min(P[a, 1], P[b, 1], P[c, 1]),
                       min(P[a, 2], P[b, 2], P[c, 2]), origin, g, dims)
    i1, j1, k1 = _cell(max(P[a, 0], P[b, 0], P[c, 0]), max(P[a, 1], P[b, 1], P[c, 1]),
                       max(P[a, 2], P[b, 2], P[c, 2]), origin, g, dims)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            for k in range(k0, k1 + 1):
                if ne >= eitem.shape[0]:
                    return -1
                cell = (i * dims[1] + j) * dims[2] + k
                eitem[ne] = f
                enext[ne] = head[cell]
                head[cell] = ne
                ne += 1
    return ne


@njit(**_JIT)
def _mean_ratio(P, a, b, c, d):
    """12 (3 V)^(2/3) / (sum of squared edge lengths): 1 for the regular tetrahedron, 0 for a flat one."""
    ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    wx, wy, wz = P[d, 0] - P[a, 0], P[d, 1] - P[a, 1], P[d, 2] - P[a, 2]
    vol = abs(ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx)) / 6.0
    s = 0.0
    ids = (a, b, c, d)
    for p in range(4):
        for q in range(p + 1, 4):
            x, y = ids[p], ids[q]
            s += (P[x, 0] - P[y, 0]) ** 2 + (P[x, 1] - P[y, 1]) ** 2 + (P[x, 2] - P[y, 2]) ** 2
    if s == 0.0:
        return 0.0
    return 12.0 * (3.0 * vol) ** (2.0 / 3.0) / s


@njit(**_JIT)
def _face_key(P, F, f, hsz, origin, g, dims):
    """Heap key: the longest edge over the local size, so small faces (and tight spots) go first."""
    a, b, c = F[f, 0], F[f, 1], F[f, 2]
    lmax = 0.0
    for x, y in ((a, b), (b, c), (c, a)):
        lmax = max(lmax, (P[x, 0] - P[y, 0]) ** 2 + (P[x, 1] - P[y, 1]) ** 2 + (P[x, 2] - P[y, 2]) ** 2)
    return np.sqrt(lmax)


@njit(**_JIT)
def _wedge(P, x, y, z, q, w):
    """The empty dihedral angle (degrees) at edge xy from the face (x, y, z) of a tetrahedron whose other face
    at xy has third vertex q, turning away from the tetrahedron, to the front face (x, y, w)."""
    ex, ey, ez = P[y, 0] - P[x, 0], P[y, 1] - P[x, 1], P[y, 2] - P[x, 2]
    le = np.sqrt(ex * ex + ey * ey + ez * ez)
    ex, ey, ez = ex / le, ey / le, ez / le
    zx, zy, zz = P[z, 0] - P[x, 0], P[z, 1] - P[x, 1], P[z, 2] - P[x, 2]
    d = zx * ex + zy * ey + zz * ez
    zx, zy, zz = zx - d * ex, zy - d * ey, zz - d * ez
    lz = np.sqrt(zx * zx + zy * zy + zz * zz)
    zx, zy, zz = zx / lz, zy / lz, zz / lz
    yx, yy, yz = ey * zz - ez * zy, ez * zx - ex * zz, ex * zy - ey * zx
    qx, qy, qz = P[q, 0] - P[x, 0], P[q, 1] - P[x, 1], P[q, 2] - P[x, 2]
    if qx * yx + qy * yy + qz * yz < 0.0:
        yx, yy, yz = -yx, -yy, -yz
    wx, wy, wz = P[w, 0] - P[x, 0], P[w, 1] - P[x, 1], P[w, 2] - P[x, 2]
    phi = np.arctan2(wx * yx + wy * yy + wz * yz, wx * zx + wy * zy + wz * zz)
    if phi < 0.0:
        phi += 2.0 * np.pi
    return np.degrees(2.0 * np.pi - phi) if phi > 0.0 else 0.0


@njit(**_JIT)
def advance(P, npts, F, nf, falive, fails, T, nt, hsz, origin, g, dims, head, enext, eitem, phead, pnext,
            fcount, budget, max_points, stats):
    """Run the front for at most ``budget`` steps.  Returns (status, npts, nf, nt, tets made, points made);
    status DONE (no front left), STUCK (faces left that no candidate fits), ROOM (an array is full: grow it
    and call again) or PAUSE (the budget is spent).  ``stats`` (4,) counts steps, candidates tried, candidates
    checked against the front and front faces checked."""
    n_hash = np.int64(P.shape[0] + 1)
    table = Dict.empty(key_type=types.int64, value_type=types.int64)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for c in range(head.shape[0]):
        head[c] = -1
        phead[c] = -1
    ne = 0
    for f in range(nf):
        if falive[f]:
            table[_key(F[f, 0], F[f, 1], F[f, 2], n_hash)] = f
            ne = _bin_face(P, F, f, origin, g, dims, head, enext, eitem, ne)
            if ne < 0:
                return ROOM, npts, nf, nt, 0, 0
            if fails[f] < MAX_FAILS:
                heap.append((_face_key(P, F, f, hsz, origin, g, dims) + 1e30 * fails[f], np.int64(f)))
    heapq.heapify(heap)
    for p in range(npts):
        i, j, k = _cell(P[p, 0], P[p, 1], P[p, 2], origin, g, dims)
        cell = (i * dims[1] + j) * dims[2] + k
        pnext[p] = phead[cell]
        phead[cell] = p
    mark = np.zeros(F.shape[0], dtype=np.int64)
    stamp = 0
    near = np.empty(4096, dtype=np.int64)
    cand = np.empty(MAX_CAND + 4, dtype=np.int64)
    cscore = np.empty(MAX_CAND + 4)
    cx = np.empty((MAX_CAND + 4, 3))
    U = np.empty(7, dtype=np.int64)
    inA = np.empty(7, dtype=np.bool_)
    inB = np.empty(7, dtype=np.bool_)
    gi = np.empty(3, dtype=np.int64)
    W = np.empty(7, dtype=np.int64)
    k4 = np.empty(4, dtype=np.int64)
    g3 = np.empty(3, dtype=np.int64)
    made_t = 0
    made_p = 0
    steps = 0
    while len(heap):
        if steps >= budget:
            return PAUSE, npts, nf, nt, made_t, made_p
        if npts + 1 >= P.shape[0] or nt + 1 >= T.shape[0] or nf + 3 >= F.shape[0] or ne + 64 >= eitem.shape[0]:
            return ROOM, npts, nf, nt, made_t, made_p
        _, f = heapq.heappop(heap)
        if not falive[f]:
            continue
        steps += 1
        stats[0] += 1
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        eta_min = ETA[min(fails[f], MAX_FAILS - 1)]
        wedge_min = WEDGE[min(fails[f], MAX_FAILS - 1)]
        # the optimal point: at distance h from a, b and c on the face's inner side
        mx = (P[a, 0] + P[b, 0] + P[c, 0]) / 3.0
        my = (P[a, 1] + P[b, 1] + P[c, 1]) / 3.0
        mz = (P[a, 2] + P[b, 2] + P[c, 2]) / 3.0
        ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
        vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        # orient3d(a, b, c, a + t N) < 0 for t > 0: the region lies along -N
        nx, ny, nz = -nx / ln, -ny / ln, -nz / ln
        le = 0.0
        r2 = 0.0
        for x, y in ((a, b), (b, c), (c, a)):
            le += np.sqrt((P[x, 0] - P[y, 0]) ** 2 + (P[x, 1] - P[y, 1]) ** 2 + (P[x, 2] - P[y, 2]) ** 2) / 3.0
        for x in (a, b, c):
            r2 += ((P[x, 0] - mx) ** 2 + (P[x, 1] - my) ** 2 + (P[x, 2] - mz) ** 2) / 3.0
        ci, cj, ck = _cell(mx, my, mz, origin, g, dims)
        h = hsz[(ci * dims[1] + cj) * dims[2] + ck]
        h = min(max(h, 0.7 * le), 1.6 * le)
        H = np.sqrt(max(h * h - r2, 0.25 * h * h))
        ox, oy, oz = mx + H * nx, my + H * ny, mz + H * nz
        # candidates: front points within REACH h of the optimal point, on the inner side
        nc = 0
        i0, j0, k0 = _cell(ox - REACH * h, oy - REACH * h, oz - REACH * h, origin, g, dims)
        i1, j1, k1 = _cell(ox + REACH * h, oy + REACH * h, oz + REACH * h, origin, g, dims)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    p = phead[(i * dims[1] + j) * dims[2] + k]
                    while p >= 0:
                        if fcount[p] > 0 and p != a and p != b and p != c and nc < MAX_CAND:
                            d = np.sqrt((P[p, 0] - ox) ** 2 + (P[p, 1] - oy) ** 2 + (P[p, 2] - oz) ** 2)
                            if d < REACH * h and _o3(P, a, b, c, p) > 0.0:
                                cand[nc] = p
                                cscore[nc] = d / h
                                nc += 1
                        p = pnext[p]
        # new points: the optimal one, then lower ones (size reduction)
        for s, sc in ((1.0, NEAR), (0.6, REACH + 0.1), (0.35, REACH + 0.2)):
            cand[nc] = -1
            cscore[nc] = sc
            cx[nc, 0], cx[nc, 1], cx[nc, 2] = mx + s * H * nx, my + s * H * ny, mz + s * H * nz
            nc += 1
        order = np.argsort(cscore[:nc])
        ok = False
        for oi in range(nc):
            q = order[oi]
            p = cand[q]
            if p < 0:
                # a new point, placed in P's next row; it must keep its distance from every point
                p = npts
                P[p, 0], P[p, 1], P[p, 2] = cx[q, 0], cx[q, 1], cx[q, 2]
                if npts >= max_points:
                    continue
                dface = np.sqrt((cx[q, 0] - mx) ** 2 + (cx[q, 1] - my) ** 2 + (cx[q, 2] - mz) ** 2)
                lim = SPACING * max(dface, 0.5 * le)
                close = False
                i0, j0, k0 = _cell(cx[q, 0] - lim, cx[q, 1] - lim, cx[q, 2] - lim, origin, g, dims)
                i1, j1, k1 = _cell(cx[q, 0] + lim, cx[q, 1] + lim, cx[q, 2] + lim, origin, g, dims)
                for i in range(i0, i1 + 1):
                    for j in range(j0, j1 + 1):
                        for k in range(k0, k1 + 1):
                            x = phead[(i * dims[1] + j) * dims[2] + k]
                            while x >= 0 and not close:
                                if (P[x, 0] - cx[q, 0]) ** 2 + (P[x, 1] - cx[q, 1]) ** 2 + \
                                        (P[x, 2] - cx[q, 2]) ** 2 < lim * lim:
                                    close = True
                                x = pnext[x]
                if close:
                    continue
            if not _o3(P, a, b, c, p) > 0.0:
                continue
            stats[1] += 1
            if _mean_ratio(P, a, b, c, p) < eta_min:
                # a tetrahedron that closes a pocket (its three other faces on the front) is taken unless degenerate
                if not (p < npts and _key(a, b, p, n_hash) in table and _key(b, c, p, n_hash) in table
                        and _key(c, a, p, n_hash) in table and _mean_ratio(P, a, b, c, p) >= ETA_FLAT):
                    continue
            # the front faces near K: binned in the cells K's box overlaps
            lox = min(P[a, 0], P[b, 0], P[c, 0], P[p, 0])
            loy = min(P[a, 1], P[b, 1], P[c, 1], P[p, 1])
            loz = min(P[a, 2], P[b, 2], P[c, 2], P[p, 2])
            hix = max(P[a, 0], P[b, 0], P[c, 0], P[p, 0])
            hiy = max(P[a, 1], P[b, 1], P[c, 1], P[p, 1])
            hiz = max(P[a, 2], P[b, 2], P[c, 2], P[p, 2])
            stamp += 1
            nn = 0
            i0, j0, k0 = _cell(lox, loy, loz, origin, g, dims)
            i1, j1, k1 = _cell(hix, hiy, hiz, origin, g, dims)
            full = False
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    for k in range(k0, k1 + 1):
                        e = head[(i * dims[1] + j) * dims[2] + k]
                        while e >= 0:
                            G = eitem[e]
                            if falive[G] and mark[G] != stamp and G != f:
                                mark[G] = stamp
                                x, y, z = F[G, 0], F[G, 1], F[G, 2]
                                if not (max(P[x, 0], P[y, 0], P[z, 0]) < lox or min(P[x, 0], P[y, 0], P[z, 0]) > hix
                                        or max(P[x, 1], P[y, 1], P[z, 1]) < loy
                                        or min(P[x, 1], P[y, 1], P[z, 1]) > hiy
                                        or max(P[x, 2], P[y, 2], P[z, 2]) < loz
                                        or min(P[x, 2], P[y, 2], P[z, 2]) > hiz):
                                    if nn < near.shape[0]:
                                        near[nn] = G
                                        nn += 1
                                    else:
                                        full = True
                            e = enext[e]
            if full:
                continue
            k4[0], k4[1], k4[2], k4[3] = a, b, c, p
            good = True
            stats[2] += 1
            stats[3] += nn
            for sweep in range(2):
                for r in range(nn):
                    G = near[r]
                    g3[0], g3[1], g3[2] = F[G, 0], F[G, 1], F[G, 2]
                    s = 0
                    for t in range(3):
                        if g3[t] == a or g3[t] == b or g3[t] == c or g3[t] == p:
                            s += 1
                    if (s > 0) != (sweep == 0):
                        continue  # faces touching K first: the likely blockers, checked cheaply
                    if s == 3:
                        # a face of K already on the front must face K: K's fourth vertex on its positive side
                        for t in range(4):
                            v = k4[t]
                            if v != g3[0] and v != g3[1] and v != g3[2]:
                                if not _o3(P, g3[0], g3[1], g3[2], v) > 0.0:
                                    good = False
                        if not good:
                            break
                        continue
                    if not proper(P, k4, g3, U, inA, inB, gi, W, TRIPLES):
                        good = False
                        break
                    if s == 2 and wedge_min > 0.0:
                        # G shares an edge xy with K: each new face of K at xy must leave room against G
                        x = -1
                        y = -1
                        w = -1
                        for t in range(3):
                            v = g3[t]
                            if v == a or v == b or v == c or v == p:
                                if x < 0:
                                    x = v
                                else:
                                    y = v
                            else:
                                w = v
                        for t in range(4):
                            z = k4[t]
                            if z == x or z == y:
                                continue
                            # the face (x, y, z) of K; q is K's fourth vertex off it and the edge
                            q = -1
                            for u in range(4):
                                if k4[u] != x and k4[u] != y and k4[u] != z:
                                    q = k4[u]
                            is_base = (x == a or x == b or x == c) and (y == a or y == b or y == c) and \
                                (z == a or z == b or z == c)
                            if is_base or _key(x, y, z, n_hash) in table:
                                continue  # the base face goes, a matched face closes
                            if _wedge(P, x, y, z, q, w) < wedge_min:
                                good = False
                        if not good:
                            break
                if not good:
                    break
            if not good:
                continue
            # accept K = (a, b, c, p)
            if p == npts:
                npts += 1
                made_p += 1
                i, j, k = _cell(P[p, 0], P[p, 1], P[p, 2], origin, g, dims)
                cell = (i * dims[1] + j) * dims[2] + k
                pnext[p] = phead[cell]
                phead[cell] = p
            T[nt, 0], T[nt, 1], T[nt, 2], T[nt, 3] = b, a, c, p  # orient3d(a, b, c, p) > 0: VTK-positive swapped
            nt += 1
            made_t += 1
            falive[f] = False
            del table[_key(a, b, c, n_hash)]
            fcount[a] -= 1
            fcount[b] -= 1
            fcount[c] -= 1
            for x, y in ((a, b), (b, c), (c, a)):
                kk = _key(x, y, p, n_hash)
                if kk in table:
                    G = table[kk]
                    del table[kk]
                    falive[G] = False
                    fcount[F[G, 0]] -= 1
                    fcount[F[G, 1]] -= 1
                    fcount[F[G, 2]] -= 1
                else:
                    F[nf, 0], F[nf, 1], F[nf, 2] = x, y, p
                    falive[nf] = True
                    fails[nf] = 0
                    table[kk] = nf
                    fcount[x] += 1
                    fcount[y] += 1
                    fcount[p] += 1
                    ne = _bin_face(P, F, nf, origin, g, dims, head, enext, eitem, ne)
                    if ne < 0:
                        return ROOM, npts, nf + 1, nt, made_t, made_p
                    heapq.heappush(heap, (_face_key(P, F, nf, hsz, origin, g, dims), np.int64(nf)))
                    nf += 1
            ok = True
            break
        if not ok:
            fails[f] += 1
            if fails[f] < MAX_FAILS:
                heapq.heappush(heap, (_face_key(P, F, f, hsz, origin, g, dims) + 1e30 * fails[f], np.int64(f)))
    for f in range(nf):
        if falive[f]:
            return STUCK, npts, nf, nt, made_t, made_p
    return DONE, npts, nf, nt, made_t, made_p


@njit(**_JIT)
def all_positive(P, T):
    """How many tetrahedra (VTK order) are not positive by exact orient3d."""
    bad = 0
    for t in range(T.shape[0]):
        if not _o3(P, T[t, 0], T[t, 1], T[t, 2], T[t, 3]) < 0.0:
            bad += 1
    return bad


@njit(**_JIT)
def sees_all(P, F, x):
    """True when point x lies strictly on the positive side of every face of F (exact orient3d)."""
    for f in range(F.shape[0]):
        if not _o3(P, F[f, 0], F[f, 1], F[f, 2], x) > 0.0:
            return False
    return True


@njit(**_JIT)
def size_grid(origin, g, dims, V, hv, grade, hmax):
    """h at each cell: min over seeds v of hv + grade * distance, by Dijkstra over the 26-neighbour cells."""
    n = dims[0] * dims[1] * dims[2]
    h = np.full(n, hmax)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for v in range(V.shape[0]):
        i, j, k = _cell(V[v, 0], V[v, 1], V[v, 2], origin, g, dims)
        c = (i * dims[1] + j) * dims[2] + k
        if hv[v] < h[c]:
            h[c] = hv[v]
            heap.append((hv[v], np.int64(c)))
    heapq.heapify(heap)
    while len(heap):
        d, c = heapq.heappop(heap)
        if d > h[c]:
            continue
        i = c // (dims[1] * dims[2])
        j = (c // dims[2]) % dims[1]
        k = c % dims[2]
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for dk in (-1, 0, 1):
                    a, b, e = i + di, j + dj, k + dk
                    if a < 0 or b < 0 or e < 0 or a >= dims[0] or b >= dims[1] or e >= dims[2]:
                        continue
                    nb = (a * dims[1] + b) * dims[2] + e
                    w = d + grade * g * np.sqrt(di * di + dj * dj + dk * dk)
                    if w < h[nb]:
                        h[nb] = w
                        heapq.heappush(heap, (w, np.int64(nb)))
    return h
