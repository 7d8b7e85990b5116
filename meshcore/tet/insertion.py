"""Bowyer-Watson insertion into a living Delaunay tetrahedralisation, with faces that may be protected.

    tz = Tetrahedralisation(points)          # the Delaunay tetrahedralisation of the first points
    tz.insert(ids)                           # more points (rows of tz.P), each one Bowyer-Watson step
    done, faces, ... = tz.insert_centres(c)  # refinement: circumcentres, protected; a refused one names the
                                             # face (or subsegment) it encroaches
    status = tz.insert_surface(ids, hosts)   # surface points into a constrained mesh, each through its facets

The kernel is ``meshcore.tet.delaunay``'s (the same conflict test, ghosts on
the hull, exact ``orient3d``/``insphere``), kept alive between calls so the
recovery and refinement phases can insert point by point:

- ``tet[4t + i]``, ``adj[4t + i] = 4u + j`` as in ``tet.delaunay``; the ghost
  vertex is ``GHOST`` (a fixed index, so the point array can grow); dead
  slots have ``tet[4t] = -1`` and sit on a free list;
- ``cons[4t + i]``: the input facet the face opposite vertex i lies in, or -1
  (kept through insertions: a face on the cavity's border keeps its mark);
- ``region[t]``: the region label of tetrahedron t (new tetrahedra inherit the
  cavity's in protected insertion, -9 "unknown" otherwise);
- ``fresh[t]``: set for every tetrahedron insertion makes (all at first), so
  the recovery marks only those (``tet.recover``) and clears the flag.

Free insertion (``insert``) is plain Bowyer-Watson: the result stays the
Delaunay tetrahedralisation of all points.  Protected insertion grows the
cavity from a given tetrahedron that conflicts with the point (its own
circumcentre, in refinement); what a face marked in ``cons`` does to it is
``walls``:

- CONFORMING (the mesh is Delaunay): a marked face that would end inside the
  cavity (both sides in conflict) refuses the point, its subfacet being
  encroached (the point lies in the intersection of the two balls, inside
  the subfacet's equatorial ball); an accepted cavity is the whole Delaunay
  cavity, so the result is still Delaunay;
- CONSTRAINED (refinement of the default mode, ``tet.refine``): a marked
  face bounds the cavity, which therefore stays in one region, and the point
  is refused (ENCROACHED) when it does not see a marked border face strictly
  (it lies beyond that subfacet, outside the region).  On a constrained
  Delaunay tetrahedralisation (locally Delaunay across every unmarked face)
  the cavity of conflicts reachable without crossing a marked face is
  star-shaped from the point and the result is again constrained Delaunay;
  the shrink below guards the rest;
- KEPT (after ``tet.constrained``'s recovery, keep_surface): the cavity grows
  from the tetrahedron holding the point instead (the surface cannot be
  split, so refusing would stop refinement at the first layer) and a point
  in another region than the given tetrahedron is refused (``NOT_STAR``).

With walls the cavity is shrunk until it is star-shaped from the point (a
tetrahedron with a border face the point does not see strictly leaves it; a
point whose own tetrahedron would is refused, ``NOT_STAR``).  In every
protected mode a point inside the equatorial ball of a subfacet on the
cavity's border, or the diametral ball of a subsegment, is refused too
(Shewchuk's encroachment).

Surface insertion (``insert_surface``, a constrained mesh's Steiner points on
its surface) takes each point's host facets: the cavity grows from the
point's tetrahedron, crosses the marked faces of its hosts that are in
conflict (the subfacets whose circumcircle holds it, on both sides) and
stops at every other marked face; the new faces of the point on the border
of the crossed subfacets get their facet's mark.  A cavity that wraps
around another facet's face or is not star-shaped is taken again crossing
every marked face (``UNHOSTED``: shrunk until star-shaped, or else free
Bowyer-Watson, whose faces coplanar with the point up to rounding the
recovery's labels keep out of every region; the recovery restores the faces
it cut).  Every new tetrahedron of a protected or hosted insertion is
positive (checked by exact ``orient3d``).
"""

import threading

import numpy as np
from numba import njit

from ..brio import brio_order_3d
from ..errors import MeshError
from ..predicates import insphere, orient3d
from .delaunay import FACE, MAX_COORDINATE, _beyond, _conflict, _ghost_slot, _tetrahedralise

GHOST = 1 << 30
UNKNOWN = -9

# statuses of one insertion
INSERTED = 0
DUPLICATE = 1
ENCROACHED = 2
FULL = 4
LOST = 5
TOO_BIG = 6
NOT_STAR = 7  # protected insertion: the cavity is not star-shaped from the point (a non-Delaunay mesh)
UNHOSTED = 8  # surface insertion: inserted with every marked face crossable (the hosted cavity was not star-shaped)

# what marked faces do to a protected insertion's cavity (``walls``)
CONFORMING = 0  # one inside the cavity refuses the point: the mesh stays Delaunay
KEPT = 1  # keep_surface: they bound it, grown from the point's own tetrahedron and shrunk until star-shaped
CONSTRAINED = 2  # refinement of a constrained mesh: they bound it, grown from the given tetrahedron; the point is
#                  refused when it lies beyond one of them, or shrunk until star-shaped
ALL = -2  # surface insertion's host list (ALL,): every marked face may be crossed

WALL_BALL = 1.0  # with walls (keep_surface), the fraction of a subfacet's equatorial ball a point may not enter

_JIT = dict(cache=True, nogil=True)
_SHARED = threading.local()  # the insertion workspace of each thread
_WORK = 1 << 16


@njit(**_JIT)
def _in_diametral_ball(P, a, b, p, f2=1.0):
    r2 = 0.0
    d2 = 0.0
    for k in range(3):
        m = 0.5 * (P[a, k] + P[b, k])
        r2 += (P[b, k] - P[a, k]) ** 2
        d2 += (P[p, k] - m) ** 2
    return d2 < 0.25 * f2 * r2 * (1.0 - 1e-12)


@njit(**_JIT)
def _in_equatorial_ball(P, a, b, c, p, f2=1.0):
    """p strictly inside the smallest ball through triangle (a, b, c) (its radius scaled by sqrt(f2)), in
    floating point."""
    ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    wx, wy, wz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    ww = wx * wx + wy * wy + wz * wz
    if ww == 0.0:
        return False
    uu, vv = ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz
    # centre - a = ((w x u) |v|^2 + (v x w) |u|^2) / (2 |w|^2)
    ox = ((wy * uz - wz * uy) * vv + (vy * wz - vz * wy) * uu) / (2.0 * ww)
    oy = ((wz * ux - wx * uz) * vv + (vz * wx - vx * wz) * uu) / (2.0 * ww)
    oz = ((wx * uy - wy * ux) * vv + (vx * wy - vy * wx) * uu) / (2.0 * ww)
    r2 = ox * ox + oy * oy + oz * oz
    dx, dy, dz = P[p, 0] - P[a, 0] - ox, P[p, 1] - P[a, 1] - oy, P[p, 2] - P[a, 2] - oz
    return dx * dx + dy * dy + dz * dz < f2 * r2 * (1.0 - 1e-12)


@njit(**_JIT)
def _hosted(c, host):
    """Surface insertion may cross a face marked c: c is one of the host facets, or host is (ALL,)."""
    if host[0] == ALL:
        return True
    for j in range(host.shape[0]):
        if host[j] == c:
            return True
    return False


@njit(**_JIT)
def _insert_point(P, p, hint, protect, tet, adj, cons, region, fresh, ctr, free, mark, cavity, bface, fverts, newt,
                  hkey, hval, hused, face, inf, out_face, segs, walls, host):
    """Insert point p.  protect: grow from tetrahedron ``hint`` (which must conflict) and refuse on a marked face;
    else locate p by a visibility walk from ``hint`` (or the last tetrahedron made).  Returns the status;
    ``out_face`` gets the refusing face's three vertices and its mark (or a subsegment's two ends, -1 and the
    mark), or the duplicate vertex.  ``segs``: sorted keys min * (inf + 1) + max of the subsegments.  ``walls``
    (protected insertion): CONFORMING refuses on a marked face inside the cavity; KEPT (into the constrained
    tetrahedralisation of keep_surface) grows the cavity from the tetrahedron holding p (located by the walk
    from ``hint``; refused unless it is in hint's region), a marked face in conflict bounds it instead of
    refusing the point, and it is shrunk until p sees every border face strictly; CONSTRAINED grows it from
    ``hint`` the same way and refuses p (ENCROACHED) when p does not see a marked border face strictly.
    ``host`` (free insertion of a surface point, when not empty): the facets p lies in; a marked face of one of
    them in conflict is crossed (the subfacets whose circumcircle holds p go), every other marked face bounds
    the cavity, which is shrunk until star-shaped (NOT_STAR when p's own tetrahedron would leave it), and the
    new faces of p in a host facet get its mark (``(ALL,)``: every marked face is crossed and no new face
    is marked; the recovery marks them)."""
    nt = ctr[0]
    start = -1
    surface = host.shape[0] > 0
    if protect and walls != KEPT:
        start = hint
    else:
        t = hint
        if t < 0 or t >= nt or tet[4 * t] < 0 or _ghost_slot(tet, t, inf) >= 0:
            t = ctr[3]
            if t < 0 or t >= nt or tet[4 * t] < 0 or _ghost_slot(tet, t, inf) >= 0:
                t = 0
                while tet[4 * t] < 0 or _ghost_slot(tet, t, inf) >= 0:
                    t += 1
        rng = np.uint64(p) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(12345)
        steps = 0
        while True:
            steps += 1
            if steps > 4 * nt + 100:
                return LOST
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
            for i in range(4):
                q = tet[4 * t + i]
                if P[q, 0] == P[p, 0] and P[q, 1] == P[p, 1] and P[q, 2] == P[p, 2]:
                    out_face[0] = q
                    return DUPLICATE
        if protect and (_ghost_slot(tet, start, inf) >= 0 or region[start] != region[hint]):
            return NOT_STAR  # with walls: the point lies outside its tetrahedron's region
        if protect:
            # a shrunk cavity leaves tetrahedra the point conflicts with: their circumcentres, equal to it up to
            # rounding, would come back as near-duplicate nodes
            e2 = 0.0
            for i in range(4):
                for j in range(i + 1, 4):
                    a, b = tet[4 * start + i], tet[4 * start + j]
                    e2 = max(e2, (P[a, 0] - P[b, 0]) ** 2 + (P[a, 1] - P[b, 1]) ** 2 + (P[a, 2] - P[b, 2]) ** 2)
            for i in range(4):
                q = tet[4 * start + i]
                d2 = (P[q, 0] - P[p, 0]) ** 2 + (P[q, 1] - P[p, 1]) ** 2 + (P[q, 2] - P[p, 2]) ** 2
                if d2 <= 1e-12 * e2:
                    out_face[0] = q
                    return DUPLICATE
    # -- cavity
    stamp = ctr[2] + 1
    ctr[2] = stamp
    cavity[0] = start
    mark[start] = stamp
    nc = 1
    nb_ = 0
    top = 0
    while top < nc:
        t = cavity[top]
        top += 1
        for i in range(4):
            e = 4 * t + i
            u = adj[e] >> 2
            if mark[u] == stamp:
                if surface and cons[e] >= 0 and not _hosted(cons[e], host):
                    return NOT_STAR  # the cavity wraps around another facet's face
                if protect and cons[e] >= 0:
                    out_face[0] = tet[4 * t + face[i, 0]]
                    out_face[1] = tet[4 * t + face[i, 1]]
                    out_face[2] = tet[4 * t + face[i, 2]]
                    out_face[3] = cons[e]
                    return ENCROACHED
                continue
            # u in conflict (``tet.delaunay._conflict``, written out as in ``tet.delaunay._insert_run``: a
            # function taking the arrays costs reference counts on every call)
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
                hit = o > 0.0
                x = adj[4 * u + g] >> 2 if o == 0.0 else -1
            if x >= 0:
                a, b, c, d = tet[4 * x], tet[4 * x + 1], tet[4 * x + 2], tet[4 * x + 3]
                hit = insphere(P[b, 0], P[b, 1], P[b, 2], P[a, 0], P[a, 1], P[a, 2], P[c, 0], P[c, 1], P[c, 2],
                               P[d, 0], P[d, 1], P[d, 2], P[p, 0], P[p, 1], P[p, 2]) > 0.0
            if hit:
                if cons[e] >= 0 and ((protect and walls != CONFORMING) or (surface and not _hosted(cons[e], host))):
                    # constrained insertion: the cavity stops at the marked face (a border face, never crossed)
                    if nb_ >= bface.shape[0]:
                        return TOO_BIG
                    bface[nb_] = e
                    nb_ += 1
                    continue
                if protect and cons[e] >= 0:
                    out_face[0] = tet[4 * t + face[i, 0]]
                    out_face[1] = tet[4 * t + face[i, 1]]
                    out_face[2] = tet[4 * t + face[i, 2]]
                    out_face[3] = cons[e]
                    return ENCROACHED
                if nc >= cavity.shape[0]:
                    return TOO_BIG
                mark[u] = stamp
                cavity[nc] = u
                nc += 1
            else:
                if nb_ >= bface.shape[0]:
                    return TOO_BIG
                bface[nb_] = e
                nb_ += 1
    if (protect and walls != CONFORMING) or surface:
        # the cavity of conflicts in a constrained (non-Delaunay) tetrahedralisation need not be star-shaped
        # from p: a cavity tetrahedron with a border face p does not see strictly leaves the cavity (the one
        # holding p never does: then the point is refused), and what stays connected to p's is the cavity
        while True:
            nb_ = 0
            cut = False
            for j in range(nc):
                t = cavity[j]
                for i in range(4):
                    e = 4 * t + i
                    u = adj[e] >> 2
                    if mark[u] == stamp:
                        if cons[e] < 0 or (surface and _hosted(cons[e], host)):
                            continue
                        if surface:
                            return NOT_STAR
                        out_face[0] = tet[4 * t + face[i, 0]]
                        out_face[1] = tet[4 * t + face[i, 1]]
                        out_face[2] = tet[4 * t + face[i, 2]]
                        out_face[3] = cons[e]
                        return ENCROACHED
                    a, b, c = tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]]
                    if not _beyond(P, a, b, c, p) < 0.0:
                        if protect and walls == CONSTRAINED and cons[e] >= 0:
                            # Shewchuk's rule in a constrained mesh: a point beyond (or on) a subfacet bounding
                            # its cavity lies outside the region the cavity grew in; it encroaches that subfacet,
                            # which is split instead
                            out_face[0], out_face[1], out_face[2], out_face[3] = a, b, c, cons[e]
                            return ENCROACHED
                        if t == start:
                            return NOT_STAR
                        cut = True
                    if nb_ >= bface.shape[0]:
                        return TOO_BIG
                    bface[nb_] = e
                    nb_ += 1
            if not cut:
                break
            for j in range(nb_):  # take out every tetrahedron with a face p does not see
                f = bface[j]
                t, i = f >> 2, f & 3
                if not _beyond(P, tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]], p) < 0.0:
                    mark[t] = 0
            old = stamp
            stamp = ctr[2] + 1
            ctr[2] = stamp
            cavity[0] = start
            mark[start] = stamp
            nc = 1
            top = 0
            while top < nc:
                t = cavity[top]
                top += 1
                for i in range(4):
                    u = adj[4 * t + i] >> 2
                    c = cons[4 * t + i]
                    if mark[u] == old and (c < 0 or (surface and _hosted(c, host))):
                        mark[u] = stamp
                        cavity[nc] = u
                        nc += 1
    if protect:
        # Shewchuk's encroachment: a point inside the equatorial ball of a subfacet on the cavity's border
        # is refused too (inserting it would leave an edge much shorter than the subfacet next to it); with
        # walls the surface is kept, no subfacet would be split instead, so only points in the inner part of
        # the ball (radius WALL_BALL times) are refused: the interior refines, the layer at the surface stays
        f2 = WALL_BALL ** 2 if walls == KEPT else 1.0
        for j in range(nb_):
            f = bface[j]
            if cons[f] < 0:
                continue
            t, i = f >> 2, f & 3
            a, b, c = tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]]
            for q in range(3):
                x, y = (a, b, c)[q], (b, c, a)[q]
                key = np.int64(min(x, y)) * np.int64(inf + 1) + np.int64(max(x, y))
                pos = np.searchsorted(segs, key)
                if pos < segs.shape[0] and segs[pos] == key and _in_diametral_ball(P, x, y, p, f2):
                    out_face[0], out_face[1], out_face[2], out_face[3] = x, y, -1, cons[f]
                    return ENCROACHED
            if _in_equatorial_ball(P, a, b, c, p, f2):
                out_face[0], out_face[1], out_face[2], out_face[3] = a, b, c, cons[f]
                return ENCROACHED
    if protect or surface:
        # a safeguard: every new tetrahedron positive (on a Delaunay tetrahedralisation this always holds)
        for j in range(nb_):
            f = bface[j]
            t, i = f >> 2, f & 3
            if not _beyond(P, tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]], p) < 0.0:
                return NOT_STAR
    if 4 * (nt + nb_ + 1) > tet.shape[0] or 4 * nb_ > hkey.shape[0]:
        return FULL
    # surface insertion: the host subfacets inside the cavity go; each edge of one that no other shares is on
    # the border of their union (the point's cavity in the facet), and p's new face on it lies in that facet
    nrem = 0
    rem = fverts[:0]  # a view, no allocation on the other insertions
    if surface and host[0] != ALL:
        for j in range(nc):
            t = cavity[j]
            for i in range(4):
                u = adj[4 * t + i] >> 2
                if cons[4 * t + i] >= 0 and mark[u] == stamp and t < u and _hosted(cons[4 * t + i], host):
                    nrem += 1
        rem = np.empty((3 * nrem, 3), dtype=np.int64)
        nrem = 0
        for j in range(nc):
            t = cavity[j]
            for i in range(4):
                u = adj[4 * t + i] >> 2
                if cons[4 * t + i] >= 0 and mark[u] == stamp and t < u and _hosted(cons[4 * t + i], host):
                    a, b, c = tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]]
                    for q in range(3):
                        x, y = (a, b, c)[q], (b, c, a)[q]
                        rem[nrem, 0], rem[nrem, 1], rem[nrem, 2] = min(x, y), max(x, y), cons[4 * t + i]
                        nrem += 1
    # -- fill: one tetrahedron (p, a, b, c) per border face (a, b, c); border faces read before slots are reused
    for j in range(nb_):
        f = bface[j]
        t, i = f >> 2, f & 3
        fverts[j, 0] = tet[4 * t + face[i, 0]]
        fverts[j, 1] = tet[4 * t + face[i, 1]]
        fverts[j, 2] = tet[4 * t + face[i, 2]]
        fverts[j, 3] = adj[f]
        fverts[j, 4] = cons[f]
    reg = region[start] if protect else -9
    nfree = ctr[1]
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
        cons[4 * s] = fverts[j, 4]
        cons[4 * s + 1] = -1
        cons[4 * s + 2] = -1
        cons[4 * s + 3] = -1
        region[s] = reg if _ghost_slot(tet, s, inf) < 0 else 0
        fresh[s] = True
    hmask = hkey.shape[0] - 1
    nused = 0
    for j in range(nb_):
        s = newt[j]
        for i in range(1, 4):
            x, y = tet[4 * s + face[i, 1]], tet[4 * s + face[i, 2]]
            want = np.int64(y) * np.int64(inf + 1) + np.int64(x)
            h = (want * np.int64(0x9E3779B1)) & hmask
            while hkey[h] != -1 and hkey[h] != want:
                h = (h + 1) & hmask
            if hkey[h] == want:
                o = hval[h]
                adj[4 * s + i] = o
                adj[o] = 4 * s + i
                hkey[h] = -2
            else:
                key = np.int64(x) * np.int64(inf + 1) + np.int64(y)
                h = (key * np.int64(0x9E3779B1)) & hmask
                while hkey[h] >= 0:
                    h = (h + 1) & hmask
                hkey[h] = key
                hval[h] = 4 * s + i
                hused[nused] = h
                nused += 1
    for j in range(nused):
        hkey[hused[j]] = -1
    if nrem:
        for j in range(nb_):
            s = newt[j]
            for i in range(1, 4):
                x, y = tet[4 * s + face[i, 1]], tet[4 * s + face[i, 2]]
                lo, hi = min(x, y), max(x, y)
                seen, mk = 0, -1
                for r in range(nrem):
                    if rem[r, 0] == lo and rem[r, 1] == hi:
                        seen += 1
                        mk = rem[r, 2]
                if seen == 1:
                    cons[4 * s + i] = mk
    for j in range(nfree):
        tet[4 * free[j]] = -1
    for j in range(nb_):
        if _ghost_slot(tet, newt[j], inf) < 0:
            ctr[3] = newt[j]
    ctr[0] = nt
    ctr[1] = nfree
    return INSERTED


@njit(**_JIT)
def _workspace():
    return (np.empty(_WORK, dtype=np.int64), np.empty(2 * _WORK, dtype=np.int64),
            np.empty((2 * _WORK, 5), dtype=np.int64), np.empty(2 * _WORK, dtype=np.int64),
            np.full(8 * _WORK, -1, dtype=np.int64), np.empty(8 * _WORK, dtype=np.int64),
            np.empty(8 * _WORK, dtype=np.int64))


@njit(**_JIT)
def _insert_many(P, ids, hints, tet, adj, cons, region, fresh, ctr, free, mark, face, inf, status, out, ws):
    """Free insertion of the points ``ids`` in order; stops at the first FULL (returns how many were done).
    ``ws``: ``_workspace()``'s arrays (the hash is left all -1 after each insertion, so they are reused)."""
    cavity, bface, fverts, newt, hkey, hval, hused = ws
    of = np.empty(4, dtype=np.int64)
    nosegs = np.zeros(0, dtype=np.int64)
    for k in range(ids.shape[0]):
        s = _insert_point(P, ids[k], hints[k], False, tet, adj, cons, region, fresh, ctr, free, mark, cavity, bface,
                          fverts, newt, hkey, hval, hused, face, inf, of, nosegs, CONFORMING, nosegs)
        if s == FULL:
            return k
        status[k] = s
        out[k, :] = of
    return ids.shape[0]


@njit(**_JIT)
def _insert_surface(P, ids, hosts, tet, adj, cons, region, fresh, ctr, free, mark, face, inf, status, ws):
    """Surface insertion of the points ``ids`` in order, each with its host facets (a row of ``hosts``, -1
    padded): the hosted cavity, or, when that is not star-shaped, the cavity crossing every marked face shrunk
    until it is, or else plain Bowyer-Watson (both UNHOSTED).  Stops at the first FULL (returns how many were
    done)."""
    cavity, bface, fverts, newt, hkey, hval, hused = ws
    of = np.empty(4, dtype=np.int64)
    nosegs = np.zeros(0, dtype=np.int64)
    every = np.array([ALL], dtype=np.int64)
    for k in range(ids.shape[0]):
        s = _insert_point(P, ids[k], -1, False, tet, adj, cons, region, fresh, ctr, free, mark, cavity, bface,
                          fverts, newt, hkey, hval, hused, face, inf, of, nosegs, CONFORMING, hosts[k])
        if s == NOT_STAR:
            s = _insert_point(P, ids[k], -1, False, tet, adj, cons, region, fresh, ctr, free, mark, cavity, bface,
                              fverts, newt, hkey, hval, hused, face, inf, of, nosegs, CONFORMING, every)
            if s == NOT_STAR:  # what free insertion always did: faces coplanar with p up to rounding stay
                s = _insert_point(P, ids[k], -1, False, tet, adj, cons, region, fresh, ctr, free, mark, cavity,
                                  bface, fverts, newt, hkey, hval, hused, face, inf, of, nosegs, CONFORMING, nosegs)
            if s == INSERTED:
                s = UNHOSTED
        if s == FULL:
            return k
        status[k] = s
    return ids.shape[0]


@njit(inline="always", **_JIT)
def circumsphere_terms(P, a, b, c, d):
    """(x, y, z, det, e2): the circumcentre of tetrahedron (a, b, c, d) is a + (x, y, z) / det, with
    (x, y, z) = |b'|^2 (c' x d') + |c'|^2 (d' x b') + |d'|^2 (b' x c') (v' = v - a) and det = 2 b' . (c' x d');
    e2 is its shortest squared edge.  Floating point; the callers divide (and decide what det = 0 means)."""
    bx, by, bz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    cx, cy, cz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    dx, dy, dz = P[d, 0] - P[a, 0], P[d, 1] - P[a, 1], P[d, 2] - P[a, 2]
    lb, lc, ld = bx * bx + by * by + bz * bz, cx * cx + cy * cy + cz * cz, dx * dx + dy * dy + dz * dz
    # c x d, d x b, b x c
    cdx, cdy, cdz = cy * dz - cz * dy, cz * dx - cx * dz, cx * dy - cy * dx
    dbx, dby, dbz = dy * bz - dz * by, dz * bx - dx * bz, dx * by - dy * bx
    bcx, bcy, bcz = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
    det = 2.0 * (bx * cdx + by * cdy + bz * cdz)
    e2 = min(lb, lc, ld, (cx - bx) ** 2 + (cy - by) ** 2 + (cz - bz) ** 2,
             (dx - bx) ** 2 + (dy - by) ** 2 + (dz - bz) ** 2, (dx - cx) ** 2 + (dy - cy) ** 2 + (dz - cz) ** 2)
    return (lb * cdx + lc * dbx + ld * bcx, lb * cdy + lc * dby + ld * bcy, lb * cdz + lc * dbz + ld * bcz, det,
            e2)


@njit(**_JIT)
def _circumcentre(P, a, b, c, d):
    """The circumcentre of tetrahedron (a, b, c, d), in floating point (NaN for a flat one)."""
    x, y, z, det, _ = circumsphere_terms(P, a, b, c, d)
    if det == 0.0:
        return np.nan, np.nan, np.nan
    return P[a, 0] + x / det, P[a, 1] + y / det, P[a, 2] + z / det


@njit(**_JIT)
def _insert_centres(P, npts, cand, k0, ne, tet, adj, cons, region, fresh, ctr, free, mark, face, inf, enc, enc_l,
                    enc_k, segs, ws, walls):
    """Protected insertion of the circumcentres of the candidate tetrahedra cand[k0:] (rows: slot, four
    vertices), skipping those that died or changed.  Returns (points now, inserted, encroached count, the row
    it stopped at: cand's length, or the first row that found the tetrahedron arrays full); ``enc`` gets each
    refusing face from row ``ne`` on (three vertices and its facet), ``enc_l`` the refused tetrahedron's
    shortest edge, ``enc_k`` its row in cand."""
    cavity, bface, fverts, newt, hkey, hval, hused = ws
    of = np.empty(4, dtype=np.int64)
    nohost = np.zeros(0, dtype=np.int64)
    done = 0
    for k in range(k0, cand.shape[0]):
        t = cand[k, 0]
        if tet[4 * t] != cand[k, 1] or tet[4 * t + 1] != cand[k, 2] or tet[4 * t + 2] != cand[k, 3] \
                or tet[4 * t + 3] != cand[k, 4] or region[t] <= 0:
            continue
        if npts >= P.shape[0]:
            return npts, done, ne, k
        x, y, z = _circumcentre(P, cand[k, 1], cand[k, 2], cand[k, 3], cand[k, 4])
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            continue
        P[npts, 0], P[npts, 1], P[npts, 2] = x, y, z
        if not _conflict(P, tet, adj, t, npts, inf, face):
            continue
        s = _insert_point(P, npts, t, True, tet, adj, cons, region, fresh, ctr, free, mark, cavity, bface, fverts,
                          newt, hkey, hval, hused, face, inf, of, segs, walls, nohost)
        if s == FULL:
            return npts, done, ne, k
        if s == INSERTED:
            npts += 1
            done += 1
        elif s == ENCROACHED:
            if ne < enc.shape[0]:
                enc[ne, :] = of
                lmin = np.inf
                for i in range(4):
                    for j in range(i + 1, 4):
                        u, v = cand[k, 1 + i], cand[k, 1 + j]
                        d2 = (P[u, 0] - P[v, 0]) ** 2 + (P[u, 1] - P[v, 1]) ** 2 + (P[u, 2] - P[v, 2]) ** 2
                        lmin = min(lmin, d2)
                enc_l[ne] = np.sqrt(lmin)
                enc_k[ne] = k
                ne += 1
    return npts, done, ne, cand.shape[0]


class Tetrahedralisation:
    """A Delaunay tetrahedralisation kept alive for insertion; see the module docstring.

    ``P`` holds the points (rows up to ``n`` are used; more rows are room to grow), the flat arrays hold the
    tetrahedra; ``tetrahedra()`` returns the live finite ones as an (m, 4) array with their slots.
    """

    def __init__(self, points, seed: int = 0, room: int = 0):
        P = np.asarray(points, dtype=np.float64)
        n = len(P)
        if n < 4:
            raise MeshError(f"A tetrahedralisation needs at least 4 points; there are {n}.")
        if not np.isfinite(P).all() or np.abs(P).max() > MAX_COORDINATE:
            raise MeshError(f"Coordinates must be finite and below {MAX_COORDINATE:.0e} in magnitude.")
        Pk = np.vstack([P, np.zeros((1, 3))])
        order = brio_order_3d(P, seed)
        dup = np.full(n + 1, -1, dtype=np.int64)
        tet, adj, nt, status = _tetrahedralise(Pk, order, dup, FACE, seed)
        if status != 0:
            raise MeshError("The points span no volume (fewer than four distinct, or all in one plane).")
        self.duplicate_of = dup[:n]
        tet = tet[: 4 * nt].astype(np.int64)
        tet[tet == n] = GHOST
        self.inf = GHOST
        cap = max(4 * nt * 2, 4096)
        self.tet = np.full(cap, -1, dtype=np.int64)
        self.tet[: 4 * nt] = tet
        self.adj = np.zeros(cap, dtype=np.int64)
        self.adj[: 4 * nt] = adj[: 4 * nt]
        self.cons = np.full(cap, -1, dtype=np.int64)
        self.region = np.full(cap // 4, UNKNOWN, dtype=np.int64)
        self.mark = np.zeros(cap // 4, dtype=np.int64)
        self.fresh = np.ones(cap // 4, dtype=np.bool_)
        dead = np.flatnonzero(tet[0::4] < 0)
        self.free = np.zeros(cap // 4, dtype=np.int64)
        self.free[: len(dead)] = dead
        self.ctr = np.array([nt, len(dead), 0, 0, 0, 0, 0, 0], dtype=np.int64)
        self.P = np.zeros((max(n + room, 2 * n), 3))
        self.P[:n] = P
        self.n = n
        self._ws = None
        # what marked faces do to protected insertion: CONFORMING while the mesh is Delaunay, KEPT once
        # tet.constrained recovered the surface, CONSTRAINED once refinement inserts into a constrained mesh
        self.walls = CONFORMING

    def _workspace(self):
        # allocated once per thread, not per mesh: clearing the 4 MB hash cost more than a small mesh's batch of
        # insertions (every insertion leaves the hash all -1 again, so the arrays carry nothing over)
        if self._ws is None:
            ws = getattr(_SHARED, "ws", None)
            if ws is None:
                ws = _SHARED.ws = _workspace()
            self._ws = ws
        return self._ws

    # -- room ------------------------------------------------------------------------------
    def reserve_points(self, k: int) -> None:
        if self.n + k > len(self.P):
            Q = np.zeros((max(self.n + k, 2 * len(self.P)), 3))
            Q[: self.n] = self.P[: self.n]
            self.P = Q

    def _grow_tets(self) -> None:
        cap = 2 * len(self.tet)
        for name, fill in (("tet", -1), ("adj", 0), ("cons", -1)):
            a = getattr(self, name)
            b = np.full(cap, fill, dtype=np.int64)
            b[: len(a)] = a
            setattr(self, name, b)
        for name, fill in (("region", UNKNOWN), ("mark", 0), ("free", 0), ("fresh", True)):
            a = getattr(self, name)
            b = np.full(cap // 4, fill, dtype=a.dtype)
            b[: len(a)] = a
            setattr(self, name, b)

    def add_points(self, X) -> np.ndarray:
        """Append coordinates (k, 3) to P (not inserted yet); returns their ids."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        self.reserve_points(len(X))
        ids = np.arange(self.n, self.n + len(X))
        self.P[ids] = X
        self.n += len(X)
        return ids

    # -- insertion -------------------------------------------------------------------------
    def insert(self, ids, seed: int = 0):
        """Free Bowyer-Watson insertion of points ``ids`` (already in P), in BRIO order.  Returns (status,
        duplicate-of) per point in the given order (status INSERTED or DUPLICATE)."""
        ids = np.asarray(ids, dtype=np.int64)
        status = np.zeros(len(ids), dtype=np.int64)
        out = np.full((len(ids), 4), -1, dtype=np.int64)
        if not len(ids):
            return status, out[:, 0]
        order = brio_order_3d(self.P[ids], seed) if len(ids) > 1 else np.zeros(1, dtype=np.int64)
        todo = ids[order]
        hints = np.full(len(todo), -1, dtype=np.int64)
        st = np.zeros(len(todo), dtype=np.int64)
        ot = np.full((len(todo), 4), -1, dtype=np.int64)
        k = 0
        while k < len(todo):
            done = _insert_many(self.P, todo[k:], hints[k:], self.tet, self.adj, self.cons, self.region, self.fresh,
                                self.ctr, self.free, self.mark, FACE, self.inf, st[k:], ot[k:], self._workspace())
            k += done
            if k < len(todo):
                self._grow_tets()
        if ((st == LOST) | (st == TOO_BIG)).any():
            raise MeshError("Internal error: a point could not be located in the tetrahedralisation.")
        status[order] = st
        out[order] = ot
        return status, out[:, 0]

    def insert_surface(self, ids, hosts):
        """Insertion of surface points ``ids`` (already in P) into a constrained tetrahedralisation, in BRIO order,
        each crossing only the marked faces of its facets (``hosts`` (k, 2): a row per point, -1 padded; see
        ``_insert_point``).  Returns the status per point in the given order (INSERTED, UNHOSTED or
        DUPLICATE)."""
        ids = np.asarray(ids, dtype=np.int64)
        status = np.zeros(len(ids), dtype=np.int64)
        if not len(ids):
            return status
        order = brio_order_3d(self.P[ids], 0) if len(ids) > 1 else np.zeros(1, dtype=np.int64)
        todo, hs = ids[order], np.ascontiguousarray(np.asarray(hosts, dtype=np.int64)[order])
        st = np.zeros(len(todo), dtype=np.int64)
        k = 0
        while k < len(todo):
            k += _insert_surface(self.P, todo[k:], hs[k:], self.tet, self.adj, self.cons, self.region, self.fresh,
                                 self.ctr, self.free, self.mark, FACE, self.inf, st[k:], self._workspace())
            if k < len(todo):
                self._grow_tets()
        if ((st == LOST) | (st == TOO_BIG) | (st == NOT_STAR)).any():
            raise MeshError("Internal error: a surface point could not be inserted into the tetrahedralisation.")
        status[order] = st
        return status

    def insert_centres(self, cand, segs=None):
        """Protected insertion of the circumcentres of tetrahedra cand (k, 5): (inserted, refusing faces (j, 4),
        the shortest edge of the tetrahedron each refused, its row in cand)."""
        cand = np.ascontiguousarray(cand, dtype=np.int64)
        enc = np.empty((len(cand), 4), dtype=np.int64)
        enc_l = np.empty(len(cand))
        enc_k = np.empty(len(cand), dtype=np.int64)
        self.reserve_points(len(cand) + 1)
        segs = np.zeros(0, dtype=np.int64) if segs is None else segs
        # room is made when the kernel finds the arrays full, and it goes on from that row: the same result as
        # unbounded room, without reserving (and paging in) room for the worst case up front
        k, ne, done = 0, 0, 0
        while True:
            npts, d, ne, k = _insert_centres(self.P, self.n, cand, k, ne, self.tet, self.adj, self.cons, self.region,
                                             self.fresh, self.ctr, self.free, self.mark, FACE, self.inf, enc, enc_l,
                                             enc_k, segs, self._workspace(), self.walls)
            self.n = npts
            done += d
            if k >= len(cand):
                break
            self.reserve_points(len(cand) - k + 1)
            self._grow_tets()
        return done, enc[:ne].copy(), enc_l[:ne].copy(), enc_k[:ne].copy()

    # -- reading ---------------------------------------------------------------------------
    def slots(self) -> np.ndarray:
        """Slots of the live finite tetrahedra."""
        nt = self.ctr[0]
        T = self.tet[: 4 * nt].reshape(nt, 4)
        return np.flatnonzero((T[:, 0] >= 0) & (T != self.inf).all(axis=1))

    def tetrahedra(self):
        s = self.slots()
        return self.tet.reshape(-1, 4)[s], s
