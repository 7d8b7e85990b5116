"""Smoothing: node moves that keep the connectivity.

    laplacian(mesh, sweeps=5, constrained=True, fixed=None, relax=1.0)
    optimize(mesh, sweeps=3, metric="radius_ratio")
    polish(mesh, below=46.0)          # optimize on the stars of the triangles below an angle only

Laplacian smoothing moves each free node to ``p + relax (c - p)``, c the
centroid of its edge neighbours, in Gauss-Seidel sweeps (node order, each move
seen by the next); a sliding node goes toward the midpoint of its two curve
neighbours.  Constrained (the default), a move is kept only if

- no element of the node's star that was valid becomes inverted or
  degenerate (planar: exact ``orient2d`` of every triangle and of every quad
  corner; surface: the element's normal against its input normal), and
- the worst quality of the star does not drop, and ends above the input's
  worst quality plus ``MARGIN`` (so the worst quality of the mesh, as
  ``meshcore.quality`` measures it, never drops);

otherwise half the step, then a quarter and an eighth are tried.  Unconstrained
it is the classical smoother: it can invert elements near re-entrant corners.

Optimisation-based smoothing maximises, node by node, the minimum quality of
its star (the max-min objective of Freitag and Ollivier-Gooch): from the
Laplacian position (if constrained Laplacian smoothing would take it), a
steepest ascent in the node's plane (along its segment for a sliding node)
whose direction is the least-norm convex combination of the gradients of the
nearly-worst elements of the star (finite differences), with a halving line
search; it stops when a step gains less than 1e-5.  A move is kept only if
the star's minimum does not drop, under the same validity tests, so the
worst quality never drops.  It raises the worst element more than Laplacian
smoothing does and the mean less; ``optimize(laplacian(mesh))`` gets both.

On a surface the displacement is projected on the tangent plane of the node's
star (its area-weighted normal): an approximation, the node leaves the true
surface by about the square of the step times its curvature.  For a planar
mesh z is never touched.

Point and cell data are carried over unchanged (values tied to positions, such
as a stored quality, go stale); classification is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import MeshError
from ..mesh import Mesh
from ..predicates import orient2d
from . import FEATURE_ANGLE, FIXED, FREE, MARGIN, SLIDING, floor_quality, metric_code, prepare, with_points

_JIT = dict(cache=True, nogil=True, error_model="numpy")

LAPLACE, ASCENT = 0, 1
SQRT3 = math.sqrt(3.0)
_TRIES = 4  # step, 1/2, 1/4, 1/8
_SEARCH_STEPS = 40  # ascent steps per node and sweep
_LINE_STEPS = 10  # halvings of a step before the ascent stops
_ACTIVE = 1e-3  # elements within this of the star's worst one steer the ascent
_STALL = 1e-5  # an ascent step that gains less ends the search


# -- element measures, each the formula of meshcore.quality ----------------------------------------


@njit(**_JIT)
def tri_quality(ax, ay, az, bx, by, bz, cx, cy, cz, metric):
    """Unsigned triangle quality: 0 radius ratio 4|u x w|^2 / (lu lw lv (lu + lw + lv)), 1 scaled Jacobian
    (2/sqrt3)|u x v| / max(lu lv, lv lw, lu lw), 2 shape ratio 12 sqrt3 A / P^2; u = b - a, v = c - a, w = c - b."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    wx, wy, wz = cx - bx, cy - by, cz - bz
    lu = math.sqrt(ux * ux + uy * uy + uz * uz)
    lv = math.sqrt(vx * vx + vy * vy + vz * vz)
    lw = math.sqrt(wx * wx + wy * wy + wz * wz)
    if metric == 0:
        nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        den = lu * lw * lv * (lu + lw + lv)
        return 4.0 * (nx * nx + ny * ny + nz * nz) / den if den > 0.0 else 0.0
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    area2 = math.sqrt(nx * nx + ny * ny + nz * nz)
    if metric == 1:
        prod = max(lu * lv, max(lv * lw, lu * lw))
        return 2.0 / SQRT3 * area2 / prod if prod > 0.0 else 0.0
    per = lu + lv + lw
    return 12.0 * SQRT3 * 0.5 * area2 / (per * per) if per > 0.0 else 0.0


@njit(**_JIT)
def _tri_signed(ax, ay, az, bx, by, bz, cx, cy, cz, rx, ry, rz, metric):
    """``element_quality`` of a triangle from its corners and reference normal r (scalars only, so that the
    star loops below call it without reference counting any array)."""
    q = tri_quality(ax, ay, az, bx, by, bz, cx, cy, cz, metric)
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    f = (uy * vz - uz * vy) * rx + (uz * vx - ux * vz) * ry + (ux * vy - uy * vx) * rz
    return q if f > 0.0 else -q


@njit(**_JIT)
def element_quality(P, E, e, refn, metric):
    """Signed quality of element e: triangle ``metric``, quad Verdict's scaled Jacobian; negative when the
    element's normal points against refn[e]."""
    if E[e, 3] < 0:
        a, b, c = E[e, 0], E[e, 1], E[e, 2]
        return _tri_signed(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                           refn[e, 0], refn[e, 1], refn[e, 2], metric)
    # quad: corner areas n . (e_{i-1} x e_i) against the unit centre normal (e0 - e2) x (e1 - e3)
    ex = np.empty(4)
    ey = np.empty(4)
    ez = np.empty(4)
    for i in range(4):
        p, q_ = E[e, i], E[e, (i + 1) % 4]
        ex[i] = P[q_, 0] - P[p, 0]
        ey[i] = P[q_, 1] - P[p, 1]
        ez[i] = P[q_, 2] - P[p, 2]
    ax, ay, az = ex[0] - ex[2], ey[0] - ey[2], ez[0] - ez[2]
    bx, by, bz = ex[1] - ex[3], ey[1] - ey[3], ez[1] - ez[3]
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    cl = math.sqrt(cx * cx + cy * cy + cz * cz)
    if cl == 0.0:
        return 0.0
    nx, ny, nz = cx / cl, cy / cl, cz / cl
    sj = np.inf
    for i in range(4):
        j = (i + 3) % 4
        li = math.sqrt(ex[i] * ex[i] + ey[i] * ey[i] + ez[i] * ez[i])
        lj = math.sqrt(ex[j] * ex[j] + ey[j] * ey[j] + ez[j] * ez[j])
        if li == 0.0 or lj == 0.0:
            return 0.0
        kx = ey[j] * ez[i] - ez[j] * ey[i]
        ky = ez[j] * ex[i] - ex[j] * ez[i]
        kz = ex[j] * ey[i] - ey[j] * ex[i]
        sj = min(sj, (nx * kx + ny * ky + nz * kz) / (lj * li))
    facing = cx * refn[e, 0] + cy * refn[e, 1] + cz * refn[e, 2]
    return sj if facing > 0.0 else -abs(sj)


@njit(**_JIT)
def element_valid(P, E, e, refn, planar):
    """Is element e strictly positive?  Planar: exact orient2d of the triangle or of each quad corner (i, i+1, i-1)
    times the mesh orientation; surface: each corner's normal against refn[e]."""
    k = 3 if E[e, 3] < 0 else 4
    s = refn[e, 2]
    for i in range(1 if k == 3 else 4):
        a, b, c = E[e, i], E[e, (i + 1) % k], E[e, (i + k - 1) % k]
        if planar:
            if orient2d(P[a, 0], P[a, 1], P[b, 0], P[b, 1], P[c, 0], P[c, 1]) * s <= 0.0:
                return False
        else:
            ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
            vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
            f = ((uy * vz - uz * vy) * refn[e, 0] + (uz * vx - ux * vz) * refn[e, 1]
                 + (ux * vy - uy * vx) * refn[e, 2])
            if f <= 0.0:
                return False
    return True


@njit(**_JIT)
def on_segment(P, a, b, x, y, z, planar):
    """Exactly: (x, y, z) lies on the line through P[a] and P[b] (orient2d zero on every coordinate plane)
    and strictly between them (along the axis of their largest extent)."""
    if orient2d(P[a, 0], P[a, 1], P[b, 0], P[b, 1], x, y) != 0.0:
        return False
    if not planar:
        if orient2d(P[a, 1], P[a, 2], P[b, 1], P[b, 2], y, z) != 0.0:
            return False
        if orient2d(P[a, 2], P[a, 0], P[b, 2], P[b, 0], z, x) != 0.0:
            return False
    axis = 0
    ext = abs(P[b, 0] - P[a, 0])
    for d in range(1, 3):
        if abs(P[b, d] - P[a, d]) > ext:
            ext = abs(P[b, d] - P[a, d])
            axis = d
    if ext == 0.0:
        return False
    t = x if axis == 0 else (y if axis == 1 else z)
    lo, hi = min(P[a, axis], P[b, axis]), max(P[a, axis], P[b, axis])
    return lo < t < hi


@njit(**_JIT)
def _star_min(P, E, nptr, nel, v, refn, planar, metric, was_valid):
    """Worst quality of node v's star; -inf if an element that was valid (was_valid) is not.

    Triangles are measured here, on their coordinates, with the tests and formulas of ``element_valid`` and
    ``element_quality``: calling those (array arguments, and orient2d, which may allocate) would cost
    reference counts per element, most of the time of the ascent."""
    qmin = np.inf
    for j in range(nptr[v], nptr[v + 1]):
        e = nel[j]
        if E[e, 3] < 0:
            a, b, c = E[e, 0], E[e, 1], E[e, 2]
            ax, ay, az = P[a, 0], P[a, 1], P[a, 2]
            bx, by, bz = P[b, 0], P[b, 1], P[b, 2]
            cx, cy, cz = P[c, 0], P[c, 1], P[c, 2]
            rx, ry, rz = refn[e, 0], refn[e, 1], refn[e, 2]
            if was_valid[j - nptr[v]]:
                if planar:
                    if orient2d(ax, ay, bx, by, cx, cy) * rz <= 0.0:
                        qmin = -np.inf
                        break
                else:
                    ux, uy, uz = bx - ax, by - ay, bz - az
                    vx, vy, vz = cx - ax, cy - ay, cz - az
                    if (uy * vz - uz * vy) * rx + (uz * vx - ux * vz) * ry + (ux * vy - uy * vx) * rz <= 0.0:
                        qmin = -np.inf
                        break
            qmin = min(qmin, _tri_signed(ax, ay, az, bx, by, bz, cx, cy, cz, rx, ry, rz, metric))
        else:
            if was_valid[j - nptr[v]] and not element_valid(P, E, e, refn, planar):
                qmin = -np.inf
                break
            qmin = min(qmin, element_quality(P, E, e, refn, metric))
    return qmin


@njit(**_JIT)
def _try(P, E, nptr, nel, v, x, y, z, refn, planar, metric, was_valid):
    """Star minimum with node v at (x, y, z); P[v] is left at (x, y, z)."""
    P[v, 0] = x
    P[v, 1] = y
    P[v, 2] = z
    return _star_min(P, E, nptr, nel, v, refn, planar, metric, was_valid)


@njit(**_JIT)
def _star_normal(P, E, nptr, nel, v):
    """Unit area-weighted normal of node v's star (sum of the elements' vector areas), or zero."""
    nx = ny = nz = 0.0
    for j in range(nptr[v], nptr[v + 1]):
        e = nel[j]
        if E[e, 3] >= 0:  # a quad: the cross product of its diagonals
            a, b, c, d = E[e, 0], E[e, 1], E[e, 2], E[e, 3]
        else:
            a, b, c, d = E[e, 0], E[e, 0], E[e, 1], E[e, 2]  # (b - a) x (c - a) as (c' - a) x (d - b')
        ux, uy, uz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
        wx, wy, wz = P[d, 0] - P[b, 0], P[d, 1] - P[b, 1], P[d, 2] - P[b, 2]
        nx += uy * wz - uz * wy
        ny += uz * wx - ux * wz
        nz += ux * wy - uy * wx
    nl = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nl == 0.0:
        return 0.0, 0.0, 0.0
    return nx / nl, ny / nl, nz / nl


@njit(**_JIT)
def _min_norm(g, act, na):
    """The point of least norm in the convex hull of the 2D vectors g[act[:na]] (vertices and edges tried);
    (0, 0) when the hull holds the origin."""
    bx = by = 0.0
    bn = np.inf
    for i in range(na):
        for j in range(i, na):
            ax, ay = g[act[i], 0], g[act[i], 1]
            ux, uy = g[act[j], 0] - ax, g[act[j], 1] - ay
            uu = ux * ux + uy * uy
            t = 0.0 if uu == 0.0 else min(1.0, max(0.0, -(ax * ux + ay * uy) / uu))
            cx, cy = ax + t * ux, ay + t * uy
            cn = cx * cx + cy * cy
            if cn >= bn:
                continue
            ok = True  # least norm over the hull: c . g >= |c|^2 for every vector
            for m in range(na):
                if cx * g[act[m], 0] + cy * g[act[m], 1] < cn * (1.0 - 1e-9):
                    ok = False
                    break
            if ok:
                bx, by, bn = cx, cy, cn
    return bx, by


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _quality_here(P, E, e, refn, metric):
    """``element_quality``, with triangles measured in the caller's body (inlined): see ``_star_min``."""
    if E[e, 3] < 0:
        a, b, c = E[e, 0], E[e, 1], E[e, 2]
        q = _tri_signed(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                        refn[e, 0], refn[e, 1], refn[e, 2], metric)
    else:
        q = element_quality(P, E, e, refn, metric)
    return q


@njit(**_JIT)
def _ascent(P, E, nptr, nel, v, bx, by, bz, best, nd, t1x, t1y, t1z, t2x, t2y, t2z, h, sliding, cnb, refn, planar,
            metric, was_valid, qbuf, gbuf):
    """Steepest ascent of the star's minimum quality from (bx, by, bz) in the basis t1 (, t2): each step goes
    along the least-norm combination of the gradients of the nearly-worst elements (the max-min ascent
    direction; finite differences), with a halving line search; returns the best position and value.
    Leaves P[v] anywhere."""
    m0 = nptr[v]
    deg = nptr[v + 1] - m0
    act = np.empty(deg, dtype=np.int64)
    for _ in range(_SEARCH_STEPS):
        P[v, 0], P[v, 1], P[v, 2] = bx, by, bz
        for j in range(deg):
            qbuf[j] = _quality_here(P, E, nel[m0 + j], refn, metric)
        delta = 1e-7 * h
        for d in range(2):
            if d >= nd:
                for j in range(deg):
                    gbuf[j, d] = 0.0
                continue
            tx, ty, tz = (t1x, t1y, t1z) if d == 0 else (t2x, t2y, t2z)
            P[v, 0], P[v, 1], P[v, 2] = bx + delta * tx, by + delta * ty, bz + delta * tz
            for j in range(deg):
                gbuf[j, d] = (_quality_here(P, E, nel[m0 + j], refn, metric) - qbuf[j]) / delta
        na = 0
        for j in range(deg):
            if qbuf[j] <= best + _ACTIVE:
                act[na] = j
                na += 1
        gx, gy = _min_norm(gbuf, act, na)
        gl = math.sqrt(gx * gx + gy * gy)
        if gl == 0.0:
            break
        dx = (gx * t1x + gy * t2x) / gl
        dy = (gx * t1y + gy * t2y) / gl
        dz = (gx * t1z + gy * t2z) / gl
        step = h
        gain = 0.0
        for _ in range(_LINE_STEPS):
            x, y, z = bx + step * dx, by + step * dy, (bz if planar else bz + step * dz)
            if not sliding or on_segment(P, cnb[v, 0], cnb[v, 1], x, y, z, planar):
                q = _try(P, E, nptr, nel, v, x, y, z, refn, planar, metric, was_valid)
                if q > best:
                    gain = q - best
                    bx, by, bz, best = x, y, z, q
                    break
            step *= 0.5
        if gain < _STALL:
            break
        h = 2.0 * step
    return bx, by, bz, best


@njit(**_JIT)
def _touch(dirty, aptr, adj, v):
    dirty[v] = True
    for j in range(aptr[v], aptr[v + 1]):
        dirty[adj[j]] = True


@njit(**_JIT)
def _smooth(P, E, nptr, nel, aptr, adj, kind, cnb, refn, planar, method, sweeps, relax, constrained, metric,
            floor):
    """Gauss-Seidel sweeps over the non-fixed nodes; P is moved in place.  Returns moves per sweep."""
    n = P.shape[0]
    maxdeg = 1
    for v in range(n):
        maxdeg = max(maxdeg, nptr[v + 1] - nptr[v])
    was_valid = np.zeros(maxdeg, dtype=np.bool_)
    moves = np.zeros(sweeps, dtype=np.int64)
    qbuf = np.empty(maxdeg)
    gbuf = np.empty((maxdeg, 2))
    # a node is visited only while its star may have changed: at first, and after it or a neighbour moved
    dirty = np.ones(n, dtype=np.bool_)
    for s in range(sweeps):
        for v in range(n):
            k = kind[v]
            if k == FIXED or not dirty[v]:
                continue
            dirty[v] = False
            px, py, pz = P[v, 0], P[v, 1], P[v, 2]
            nx = ny = nz = 0.0  # the star's unit normal (surface, free nodes)
            # the Laplacian displacement
            if k == SLIDING:
                a, b = cnb[v, 0], cnb[v, 1]
                if not on_segment(P, a, b, px, py, pz, planar):
                    continue
                dx = 0.5 * (P[a, 0] + P[b, 0]) - px
                dy = 0.5 * (P[a, 1] + P[b, 1]) - py
                dz = 0.5 * (P[a, 2] + P[b, 2]) - pz
            else:
                cx = cy = cz = 0.0
                deg = aptr[v + 1] - aptr[v]
                if deg == 0:
                    continue
                for j in range(aptr[v], aptr[v + 1]):
                    w = adj[j]
                    cx += P[w, 0]
                    cy += P[w, 1]
                    cz += P[w, 2]
                dx, dy, dz = cx / deg - px, cy / deg - py, cz / deg - pz
                if not planar:  # onto the tangent plane of the star
                    nx, ny, nz = _star_normal(P, E, nptr, nel, v)
                    dn = dx * nx + dy * ny + dz * nz
                    dx, dy, dz = dx - dn * nx, dy - dn * ny, dz - dn * nz
            if planar:
                dz = 0.0

            if not constrained:
                step = relax
                x, y, z = px + step * dx, py + step * dy, pz + step * dz
                if k != SLIDING or on_segment(P, cnb[v, 0], cnb[v, 1], x, y, z, planar):
                    P[v, 0], P[v, 1], P[v, 2] = x, y, z
                    if x != px or y != py or z != pz:
                        moves[s] += 1
                        _touch(dirty, aptr, adj, v)
                continue

            q0 = np.inf
            for j in range(nptr[v], nptr[v + 1]):
                was_valid[j - nptr[v]] = element_valid(P, E, nel[j], refn, planar)
                q0 = min(q0, element_quality(P, E, nel[j], refn, metric))
            need = max(q0, floor)
            bx, by, bz = px, py, pz
            best = q0
            if method == LAPLACE:
                step = relax
                for _ in range(_TRIES):
                    x, y, z = px + step * dx, py + step * dy, pz + step * dz
                    step *= 0.5
                    if k == SLIDING and not on_segment(P, cnb[v, 0], cnb[v, 1], x, y, z, planar):
                        continue
                    q = _try(P, E, nptr, nel, v, x, y, z, refn, planar, metric, was_valid)
                    if q >= need:
                        bx, by, bz, best = x, y, z, q
                        break
            else:
                # max-min ascent, from the Laplacian position if constrained Laplacian smoothing would take it
                x, y, z = px + dx, py + dy, pz + dz
                if k != SLIDING or on_segment(P, cnb[v, 0], cnb[v, 1], x, y, z, planar):
                    q = _try(P, E, nptr, nel, v, x, y, z, refn, planar, metric, was_valid)
                    if q >= need:
                        bx, by, bz, best = x, y, z, q
                # the search space: the segment, or the node's (tangent) plane
                nd = 2
                if k == SLIDING:
                    a, b = cnb[v, 0], cnb[v, 1]
                    t1x, t1y, t1z = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
                    tl = math.sqrt(t1x * t1x + t1y * t1y + t1z * t1z)
                    t1x, t1y, t1z = t1x / tl, t1y / tl, t1z / tl
                    t2x = t2y = t2z = 0.0
                    nd = 1
                    h = 0.25 * tl
                else:
                    if planar:
                        t1x, t1y, t1z, t2x, t2y, t2z = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0
                    elif nx == 0.0 and ny == 0.0 and nz == 0.0:
                        nd = 0  # a star with no normal: nowhere to go in its plane
                        t1x, t1y, t1z, t2x, t2y, t2z = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
                    else:
                        # t1: the coordinate axis least along n, made tangent; t2 = n x t1
                        if abs(nx) <= abs(ny) and abs(nx) <= abs(nz):
                            t1x, t1y, t1z = 1.0 - nx * nx, -nx * ny, -nx * nz
                        elif abs(ny) <= abs(nz):
                            t1x, t1y, t1z = -ny * nx, 1.0 - ny * ny, -ny * nz
                        else:
                            t1x, t1y, t1z = -nz * nx, -nz * ny, 1.0 - nz * nz
                        tl = math.sqrt(t1x * t1x + t1y * t1y + t1z * t1z)
                        t1x, t1y, t1z = t1x / tl, t1y / tl, t1z / tl
                        t2x, t2y, t2z = ny * t1z - nz * t1y, nz * t1x - nx * t1z, nx * t1y - ny * t1x
                    h = 0.0
                    for j in range(aptr[v], aptr[v + 1]):
                        w = adj[j]
                        h += math.sqrt((P[w, 0] - px) ** 2 + (P[w, 1] - py) ** 2 + (P[w, 2] - pz) ** 2)
                    h = 0.1 * h / max(aptr[v + 1] - aptr[v], 1)
                if nd > 0 and h > 0.0:
                    bx, by, bz, best = _ascent(P, E, nptr, nel, v, bx, by, bz, best, nd, t1x, t1y, t1z, t2x, t2y,
                                               t2z, h, k == SLIDING, cnb, refn, planar, metric, was_valid, qbuf,
                                               gbuf)
                if not best >= need:
                    bx, by, bz = px, py, pz
            P[v, 0], P[v, 1], P[v, 2] = bx, by, bz
            if bx != px or by != py or bz != pz:
                moves[s] += 1
                _touch(dirty, aptr, adj, v)
    return moves


@njit(**_JIT)
def _smallest_angle_cos(P, T):
    """Per triangle, the cosine of its smallest angle, (b^2 + c^2 - a^2) / (2 b c) with a its shortest side
    (it is opposite that side); 1 for a degenerate one (0 / 0).  One pass, no temporaries."""
    m = T.shape[0]
    out = np.empty(m)
    for t in range(m):
        i, j, k = T[t, 0], T[t, 1], T[t, 2]
        la = (P[j, 0] - P[k, 0]) ** 2 + (P[j, 1] - P[k, 1]) ** 2 + (P[j, 2] - P[k, 2]) ** 2
        lb = (P[k, 0] - P[i, 0]) ** 2 + (P[k, 1] - P[i, 1]) ** 2 + (P[k, 2] - P[i, 2]) ** 2
        lc = (P[i, 0] - P[j, 0]) ** 2 + (P[i, 1] - P[j, 1]) ** 2 + (P[i, 2] - P[j, 2]) ** 2
        if la > lb:
            la, lb = lb, la
        if lb > lc:
            lb, lc = lc, lb
        if la > lb:
            la, lb = lb, la
        c = (lb + lc - la) / (2.0 * np.sqrt(lb * lc))
        out[t] = 1.0 if np.isnan(c) else c
    return out


@njit(**_JIT)
def _planar_stars(P, E, pe, free, hard, metric):
    """``prepare``'s arrays for the stars of the ``free`` nodes of a planar triangle mesh, as ``optimize`` on
    the submesh of those stars would make them: (kind, nptr, nel, aptr, adj, refn, floor).

    A free node stays FREE only off the model's vertices and edges (``pe`` dim 0 or 1), when not ``hard``
    (nodes of line and vertex cells), and when every edge at it has one triangle on each side, running opposite ways (no boundary, non-manifold or misoriented edge);
    every other node is FIXED.  ``nel`` lists each node's triangles in ascending order; ``adj`` a FREE node's
    neighbours, those above it then those below, each ascending (the submesh's order, so the sweeps add
    the same numbers in the same order); ``refn`` the stars' majority orientation; ``floor`` their worst
    quality plus MARGIN.  Linear in the mesh, one pass each."""
    n, m = P.shape[0], E.shape[0]
    nptr = np.zeros(n + 1, dtype=np.int64)
    for t in range(m):
        for k in range(3):
            nptr[E[t, k] + 1] += 1
    for v in range(n):
        nptr[v + 1] += nptr[v]
    fill = nptr[:n].copy()
    nel = np.empty(3 * m, dtype=np.int64)
    star = np.zeros(m, dtype=np.bool_)
    pos = neg = 0
    for t in range(m):
        for k in range(3):
            v = E[t, k]
            nel[fill[v]] = t
            fill[v] += 1
            if free[v]:
                star[t] = True
        if star[t]:
            a, b, c = E[t, 0], E[t, 1], E[t, 2]
            z = (P[b, 0] - P[a, 0]) * (P[c, 1] - P[a, 1]) - (P[b, 1] - P[a, 1]) * (P[c, 0] - P[a, 0])
            if z > 0.0:
                pos += 1
            elif z < 0.0:
                neg += 1
    sign = 1.0 if pos >= neg else -1.0
    refn = np.zeros((m, 3))
    for t in range(m):
        refn[t, 2] = sign
    kind = np.full(n, FIXED, dtype=np.int8)
    aptr = np.zeros(n + 1, dtype=np.int64)
    maxdeg = 0
    for v in range(n):
        maxdeg = max(maxdeg, nptr[v + 1] - nptr[v])
    outs = np.empty(maxdeg, dtype=np.int64)
    ins = np.empty(maxdeg, dtype=np.int64)
    nb = np.empty(maxdeg + 1, dtype=np.int64)
    adj = np.empty(2 * 3 * m + 1, dtype=np.int64)
    na = 0
    for v in range(n):
        aptr[v] = na
        if not free[v] or hard[v] or pe[v, 0] == 0 or pe[v, 0] == 1:
            continue
        deg = nptr[v + 1] - nptr[v]
        for j in range(deg):
            t = nel[nptr[v] + j]
            k = 0 if E[t, 0] == v else (1 if E[t, 1] == v else 2)
            outs[j] = E[t, (k + 1) % 3]
            ins[j] = E[t, (k + 2) % 3]
        ok = deg > 0
        for j in range(deg):  # each neighbour once as an out-edge and once as an in-edge: an inner edge
            co = ci = 0
            for i in range(deg):
                co += outs[i] == outs[j]
                ci += ins[i] == outs[j]
            ok = ok and co == 1 and ci == 1
        if not ok:
            continue
        kind[v] = FREE
        # the neighbours (each is some triangle's out-neighbour exactly once), above v first, each part ascending
        k = 0
        for j in range(deg):
            nb[k] = outs[j]
            k += 1
        nb[:k].sort()
        for j in range(k):
            if nb[j] > v:
                adj[na] = nb[j]
                na += 1
        for j in range(k):
            if nb[j] < v:
                adj[na] = nb[j]
                na += 1
    aptr[n] = na
    floor = np.inf
    for t in range(m):
        if star[t]:
            floor = min(floor, element_quality(P, E, t, refn, metric))
    return kind, nptr, nel, aptr, adj[:na].copy(), refn, floor + MARGIN


# -- the Python layer ---------------------------------------------------------------------------------


def _run(mesh, method, sweeps, relax, constrained, metric, fixed, slide, feature_angle):
    code = metric_code(metric)
    sweeps = int(sweeps)
    if sweeps < 0:
        raise MeshError(f"sweeps must be a whole number >= 0, not {sweeps}.")
    p = prepare(mesh, fixed, slide, feature_angle)
    floor = floor_quality(mesh, metric, p) if constrained else -np.inf
    P = mesh.points.copy()
    if sweeps and len(p.E):
        _smooth(P, p.E, p.nptr, p.nel, p.aptr, p.adj, p.kind, p.cnb, p.refn, p.planar, method, sweeps,
                float(relax), bool(constrained), code, float(floor))
    return with_points(mesh, P)


def laplacian(mesh: Mesh, sweeps: int = 5, constrained: bool = True, fixed=None, relax: float = 1.0,
              slide: bool = True, metric: str = "radius_ratio", feature_angle: float = FEATURE_ANGLE) -> Mesh:
    """Laplacian smoothing: ``sweeps`` Gauss-Seidel sweeps moving each free node by ``relax`` times the way to
    its neighbours' centroid (see the module docstring).

    ``constrained``: keep a move only if no element inverts and the star's worst quality (``metric`` for
    triangles, scaled Jacobian for quads) does not drop; then the mesh's worst quality never drops.
    ``fixed``: a boolean mask or node indices that must not move, besides the fixed nodes of
    ``meshcore.optimize``; ``slide``: let nodes on model edges slide along straight parts of their edge.
    """
    return _run(mesh, LAPLACE, sweeps, relax, constrained, metric, fixed, slide, feature_angle)


def optimize(mesh: Mesh, sweeps: int = 3, metric: str = "radius_ratio", fixed=None, slide: bool = True,
             feature_angle: float = FEATURE_ANGLE) -> Mesh:
    """Optimisation-based smoothing: each free node moves where the worst element of its star is best
    (max-min steepest ascent); a move that lowers the star's worst quality is refused, so the mesh's worst
    quality never drops and no element inverts."""
    return _run(mesh, ASCENT, sweeps, 1.0, True, metric, fixed, slide, feature_angle)


def polish(mesh: Mesh, below: float = 46.0, sweeps: int = 3, metric: str = "shape_ratio",
           worst: float = 0.01, fixed=None, slide: bool = True) -> Mesh:
    """Optimisation-based smoothing of the worst triangles only: the nodes of triangles whose smallest angle is
    below ``below`` degrees and among the ``worst`` fraction of smallest angles move (``optimize``, max-min of
    ``metric`` over their stars); every other node stays.  (Max-min evens a star out, which lowers its mean
    quality a little: on a graded mesh, where many triangles are under any fixed angle, only the tail moves.)
    ``fixed`` (mask or indices) and ``slide`` as in ``optimize``: a mesher keeps its input points fixed, and
    with a boundary given as is (keep_boundary) nothing slides along it.

    Only the stars of those nodes are handed to the kernel, so the cost follows the number of bad triangles,
    not the mesh (about 30 ms for 90k triangles).  Nodes on model edges slide along straight parts of them as
    in ``optimize``; corners stay.  The guarantee is ``optimize``'s: no triangle inverts and no star's worst
    quality drops, so the mesh's worst quality never drops; the mean moves by about 1e-5.
    """
    if any(b.dim == 2 and b.type != "triangle" for b in mesh.cells):
        raise MeshError("polish takes triangle meshes; use optimize for quads.")
    T = mesh.cells_of("triangle")
    if not len(T):
        return mesh
    from . import _node_mask

    free = np.zeros(mesh.n_points, dtype=bool)
    cos = _smallest_angle_cos(mesh.points, np.ascontiguousarray(T, dtype=np.int64))
    k = max(1, int(math.ceil(float(worst) * len(T))))
    cut = max(math.cos(math.radians(float(below))), float(np.partition(cos, len(T) - k)[len(T) - k]))
    free[T[cos >= cut].ravel()] = True
    free &= ~_node_mask(fixed, mesh.n_points)
    if not free.any():
        return mesh
    if not slide and bool(np.all(mesh.points[:, 2] == mesh.points[0, 2])):
        return _polish_planar(mesh, T, free, sweeps, metric)
    return _polish_submesh(mesh, T, free, sweeps, metric, slide)


def _polish_planar(mesh, T, free, sweeps, metric):
    """``_polish_submesh`` for a planar mesh with nothing sliding, at a fraction of its fixed cost (what a small
    mesh's polish is made of): the stars' arrays come straight from the whole mesh in one kernel
    (``_planar_stars``), and the sweeps are the same, node for node.  Nodes of line and vertex cells stay."""
    sweeps = int(sweeps)
    if sweeps < 0:
        raise MeshError(f"sweeps must be a whole number >= 0, not {sweeps}.")
    P = mesh.points
    if not np.isfinite(P).all():
        raise MeshError("The mesh has NaN or infinite coordinates.")
    code = metric_code(metric)
    hard = np.zeros(mesh.n_points, dtype=bool)
    for b in mesh.cells:
        if b.type in ("line", "vertex"):
            hard[b.data.ravel()] = True
    E = np.full((len(T), 4), -1, dtype=np.int64)
    E[:, :3] = T
    kind, nptr, nel, aptr, adj, refn, floor = _planar_stars(P, E, mesh.point_entity, free, hard, code)
    Q = P.copy()
    if sweeps and (kind == FREE).any():
        _smooth(Q, E, nptr, nel, aptr, adj, kind, np.full((len(P), 2), -1, dtype=np.int64), refn, True, ASCENT,
                sweeps, 1.0, True, code, float(floor))
    return with_points(mesh, Q)


def _polish_submesh(mesh, T, free, sweeps, metric, slide):
    """``optimize`` on the submesh of the ``free`` nodes' stars, its other nodes fixed; the model edges
    through the stars go with it, so that boundary nodes slide and corners stay."""
    from ..mesh import CellBlock

    star = free[T].any(axis=1)
    nodes, local = np.unique(T[star], return_inverse=True)
    inside = np.zeros(mesh.n_points, dtype=bool)
    inside[nodes] = True
    renum = np.full(mesh.n_points, -1, dtype=np.int64)
    renum[nodes] = np.arange(len(nodes))
    blocks = [CellBlock("triangle", local.reshape(-1, 3))]
    for b in mesh.cells:
        if b.type == "line":
            keep = inside[b.data].all(axis=1)
            blocks.append(CellBlock("line", renum[b.data[keep]], None if b.entity is None else b.entity[keep]))
    sub = Mesh(mesh.points[nodes], blocks, point_entity=mesh.point_entity[nodes])
    moved = optimize(sub, sweeps=sweeps, metric=metric, fixed=~free[nodes], slide=slide)
    P = mesh.points.copy()
    P[nodes] = moved.points
    return with_points(mesh, P)
