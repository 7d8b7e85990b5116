"""Frontal-Delaunay triangulation: Rebay's (1993) point placement inside a constrained Delaunay mesh.

    frontal(domain, size=None, min_angle=None, max_area=None, seed=0, tol=TOL, budget=None, smooth=SMOOTH)
        -> (Mesh, FrontalReport)

Phases:

1. discretise: the domain's segments are divided by the size field h
   (``boundary.discretise``), and their constrained Delaunay triangulation
   is built with ``cdt``'s kernels (insert, recover, classify).
2. advance: a triangle of circumradius R is *accepted* when
   R <= (1 + tol) h(c) / sqrt(3) at its centroid c (an equilateral triangle of
   side h has R = h / sqrt(3)), else *active*.  The front is the set of edges
   between an accepted triangle (or a segment) and an active one.  The active
   front triangle of largest R / h is taken from a heap (each triangle on it
   at most once per change); on its front edge (the shortest of its front
   edges; midpoint M, half-length p, circumcentre at signed distance q from M
   towards the triangle) the new point goes on the perpendicular bisector at
   distance d = r + sqrt(r^2 - p^2) from M, with
   r = min(max(h(M) / sqrt(3), p), (p^2 + q^2) / (2 q)), so that the new
   triangle on that edge has circumradius r (equilateral of side h when the
   edge has length h) and the point stays inside the triangle's circumcircle
   (Rebay's clamp).  It is inserted by constrained Lawson flips
   (``cdt._insert``); the triangles changed are exactly those around the new
   point, whose status is recomputed.  A point outside the domain, on a
   segment or on a vertex falls back to the circumcentre; when that fails too
   the triangle is accepted as it is.  Sizes inside the kernel come from a
   background grid of h values sampled once (bilinear), since a Python
   callable cannot run inside numba.  The kernel returns every
   ``PAUSE_EVERY`` (100,000) points so that progress is told and a cancel
   taken, and starts again from the triangles' status.
3. smooth: ``smooth`` rounds of one Laplacian sweep over the placed points
   (a move is kept only when every triangle around the point stays strictly
   counter-clockwise, exact orient2d, so no point leaves the domain), each
   followed by constrained Lawson flips back to the CDT (``cdt._restore``).
4. extract: the boundary points plus the placed points are triangulated
   again by ``cdt_full`` (the same constrained Delaunay triangulation, up to
   cocircular ties), which gives the Mesh layout of ``cdt``: a triangle block
   with "region" cell data and entity ids, a line block with segment markers,
   classified nodes.
5. polish: the nodes of triangles whose smallest angle is under
   ``polish_below`` (46 degrees) are moved by max-min optimisation of their
   stars (``optimize.polish``), where fronts met; if that makes an edge
   non-Delaunay (exact test on the stars and a ring around them) the moved
   points are triangulated again.  It lifts the smallest angle by 1.5 to 5
   degrees for a mean radius-ratio change of about 1e-5 (docs/frontal.md).

Guarantee: the mesh is a valid, counter-clockwise constrained Delaunay
triangulation of the domain with every segment present as a union of edges.
No angle bound is proven (Rebay's method is a heuristic; on uniform sizes it
gives near-equilateral triangles away from small input angles).  With
``min_angle`` the result is checked and the report says how many triangles
violate it; nothing is silently ignored.  Termination: every insertion lies
inside the circumcircle of an active triangle and the count is capped by
``budget`` (twice the points that fill the bounding box at the sampled
sizes, plus 1000), reported when hit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..domain import PlanarDomain
from ..flat import heap_pop, heap_push
from ..mesh import CellBlock, Mesh
from ..predicates import orient2d
from ..progress import Progress
from .boundary import discretise
from .cdt import _insert, _reserve, _restore, cdt_full, triangulate_domain
from .delaunay import _locate, _nxt, _prv
from .regions import area_excess, bound_lines, method_field

_JIT = dict(cache=True, nogil=True)

TOL = 0.3  # accept R <= (1 + TOL) h / sqrt(3); Gmsh's frontal uses R / h < sqrt(2) / 2, about TOL = 0.22
SMOOTH = 4  # Laplacian sweeps over the placed points before the final triangulation (0: none)
PAUSE_EVERY = 100_000  # points between two pauses of the front (progress, cancel)
POLISH_BELOW = 46.0  # degrees: triangles under this get their nodes polished (optimize.polish)
GRID = 256  # background size grid: at most GRID x GRID cells over the bounding box
SQ3 = np.sqrt(3.0)

# triangle status
_DEAD = 0  # ghost, outside, in a hole
_ACTIVE = 1
_ACCEPTED = 2


# -- the background size grid ------------------------------------------------------------------


@njit(**_JIT)
def _size_at(g, gx0, gy0, gdx, gdy, x, y):
    """Bilinear interpolation of the grid g (nx+1, ny+1 nodes) at (x, y), clamped to the grid."""
    nx = g.shape[0] - 1
    ny = g.shape[1] - 1
    u = (x - gx0) / gdx
    v = (y - gy0) / gdy
    u = min(max(u, 0.0), float(nx))
    v = min(max(v, 0.0), float(ny))
    i = min(int(u), nx - 1)
    j = min(int(v), ny - 1)
    fu = u - i
    fv = v - j
    return ((1 - fu) * (1 - fv) * g[i, j] + fu * (1 - fv) * g[i + 1, j]
            + (1 - fu) * fv * g[i, j + 1] + fu * fv * g[i + 1, j + 1])


@njit(**_JIT)
def _circum(xy, tri, t):
    """Circumcentre (x, y) and circumradius of real triangle t (relative to its first vertex)."""
    a = tri[3 * t]
    b = tri[3 * t + 1]
    c = tri[3 * t + 2]
    ax = xy[a, 0]
    ay = xy[a, 1]
    bx = xy[b, 0] - ax
    by = xy[b, 1] - ay
    cx = xy[c, 0] - ax
    cy = xy[c, 1] - ay
    d = 2.0 * (bx * cy - by * cx)
    b2 = bx * bx + by * by
    c2 = cx * cx + cy * cy
    if d == 0.0:
        return ax, ay, np.inf
    ux = (cy * b2 - by * c2) / d
    uy = (bx * c2 - cx * b2) / d
    return ax + ux, ay + uy, np.sqrt(ux * ux + uy * uy)


@njit(**_JIT)
def _quality(xy, tri, t, g, gx0, gy0, gdx, gdy):
    """R / (h(centroid) / sqrt(3)): 1 for an equilateral triangle of the local size."""
    cx, cy, r = _circum(xy, tri, t)
    a = tri[3 * t]
    b = tri[3 * t + 1]
    c = tri[3 * t + 2]
    mx = (xy[a, 0] + xy[b, 0] + xy[c, 0]) / 3.0
    my = (xy[a, 1] + xy[b, 1] + xy[c, 1]) / 3.0
    return r * SQ3 / _size_at(g, gx0, gy0, gdx, gdy, mx, my)


@njit(**_JIT)
def _on_front(tri, half, cons, status, t):
    """The first slot of t facing an accepted triangle or a segment (a front edge), or -1."""
    for j in range(3):
        e = 3 * t + j
        if cons[e] != 0 or status[half[e] // 3] == _ACCEPTED:
            return e
    return -1


@njit(**_JIT)
def _grow(a, need, fill):
    """a when it holds ``need`` items, else a copy at least twice as long, padded with ``fill``."""
    if need <= a.shape[0]:
        return a
    b = np.full(max(need, 2 * a.shape[0]), fill, dtype=a.dtype)
    b[:a.shape[0]] = a
    return b


@njit(**_JIT)
def _try_point(xy, tri, half, cons, status, px, py, t, seed):
    """Can (px, py) be inserted?  It must lie strictly inside, or on a non-segment edge of, a live triangle.

    Returns (ok, located triangle, seed).
    """
    s, kind, k, seed = _locate(xy, tri, half, t, px, py, seed)
    if kind == 3 or kind == 2:
        return False, s, seed
    if status[s] == _DEAD:
        return False, s, seed
    if kind == 1 and cons[3 * s + k] != 0:
        return False, s, seed
    return True, s, seed


@njit(**_JIT)
def _advance(xy, tri, half, cons, vh, npts, nt, status, g, gx0, gy0, gdx, gdy, tol, budget, snap):
    """Rebay's frontal insertion until no active triangle touches the front, or ``budget`` points.

    Returns (xy, tri, half, cons, vh, npts, nt, status, inserted, fallbacks, given_up).
    """
    lim = 1.0 + tol
    stamp = np.zeros(status.shape[0], np.int64)
    qual = np.zeros(status.shape[0], np.float64)  # R / (h / sqrt(3)), kept while the triangle is unchanged
    queued = np.zeros(status.shape[0], np.bool_)  # a heap entry with the current stamp exists
    hk = np.empty(1024, np.float64)
    ht = np.empty(1024, np.int64)
    hs = np.empty(1024, np.int64)
    nh = 0
    for t in range(nt):
        if status[t] != _DEAD:
            qual[t] = _quality(xy, tri, t, g, gx0, gy0, gdx, gdy)
            if qual[t] <= lim:
                status[t] = _ACCEPTED
    for t in range(nt):
        if status[t] == _ACTIVE and _on_front(tri, half, cons, status, t) >= 0:
            hk, ht, hs, nh = heap_push(hk, ht, hs, nh, -qual[t], t, stamp[t], False)  # largest first
            queued[t] = True
    stack = np.empty(64, np.int64)
    tmp = np.empty(4, np.int32)
    seed = np.int64(9876)
    inserted = 0
    fallbacks = 0
    given_up = 0
    star = np.empty(64, np.int64)
    while nh > 0 and inserted < budget:
        _, t, s, nh = heap_pop(hk, ht, hs, nh, False)
        if s != stamp[t] or status[t] != _ACTIVE:
            continue
        queued[t] = False
        e = -1
        best = np.inf
        for j in range(3):  # the front edge: the shortest facing the front (measured: better than the longest)
            f = 3 * t + j
            if cons[f] != 0 or status[half[f] // 3] == _ACCEPTED:
                a = tri[f]
                b = tri[_nxt(f)]
                ln = (xy[b, 0] - xy[a, 0]) ** 2 + (xy[b, 1] - xy[a, 1]) ** 2
                if ln < best:
                    best = ln
                    e = f
        if e < 0:
            continue  # no longer on the front; it is pushed again when a neighbour is accepted
        a = tri[e]
        b = tri[_nxt(e)]
        ax = xy[a, 0]
        ay = xy[a, 1]
        bx = xy[b, 0]
        by = xy[b, 1]
        mx = 0.5 * (ax + bx)
        my = 0.5 * (ay + by)
        ex = bx - ax
        ey = by - ay
        ln = np.sqrt(ex * ex + ey * ey)
        nx = -ey / ln  # left of a -> b: into t (counter-clockwise)
        ny = ex / ln
        p = 0.5 * ln
        ccx, ccy, rr = _circum(xy, tri, t)
        q = (ccx - mx) * nx + (ccy - my) * ny
        r = max(_size_at(g, gx0, gy0, gdx, gdy, mx, my) / SQ3, p)
        if q > 0.0:
            r = min(r, (p * p + q * q) / (2.0 * q))
        d = r + np.sqrt(max(r * r - p * p, 0.0))
        px = mx + d * nx
        py = my + d * ny
        ok, loc, seed = _try_point(xy, tri, half, cons, status, px, py, t, seed)
        if not ok:
            fallbacks += 1
            px = ccx
            py = ccy
            ok, loc, seed = _try_point(xy, tri, half, cons, status, px, py, t, seed)
        if not ok:
            given_up += 1
            status[t] = _ACCEPTED
            stamp[t] += 1
            for j in range(3):
                u = half[3 * t + j] // 3
                if status[u] == _ACTIVE and not queued[u]:
                    hk, ht, hs, nh = heap_push(hk, ht, hs, nh, -qual[u], u, stamp[u], False)
                    queued[u] = True
            continue
        v, xy, tri, half, cons, vh, npts, nt, seed, stack, fl = _insert(
            xy, tri, half, cons, vh, npts, nt, px, py, loc, seed, stack, tmp, snap)
        inserted += 1
        status = _grow(status, nt, _ACTIVE)
        stamp = _grow(stamp, nt, 0)
        qual = _grow(qual, nt, 0.0)
        queued = _grow(queued, nt, False)
        # the triangles around v are exactly those the insertion changed
        ns = 0
        e0 = vh[v]
        f = e0
        while True:
            star = _grow(star, ns + 1, 0)
            star[ns] = f // 3
            ns += 1
            f = half[_prv(f)]
            if f == e0:
                break
        for i in range(ns):
            u = star[i]
            stamp[u] += 1
            queued[u] = False
            qual[u] = _quality(xy, tri, u, g, gx0, gy0, gdx, gdy)
            status[u] = _ACCEPTED if qual[u] <= lim else _ACTIVE
        for i in range(ns):  # the star and its neighbours: active ones now on the front go on the heap once
            u = star[i]
            for j in range(4):
                w = u if j == 3 else half[3 * u + j] // 3
                if status[w] == _ACTIVE and not queued[w] and _on_front(tri, half, cons, status, w) >= 0:
                    hk, ht, hs, nh = heap_push(hk, ht, hs, nh, -qual[w], w, stamp[w], False)
                    queued[w] = True
    return xy, tri, half, cons, vh, npts, nt, status, inserted, fallbacks, given_up


@njit(**_JIT)
def _smooth(xy, tri, half, vh, n0, npts, sweeps):
    """Laplacian smoothing of the placed points (ids n0..npts-1): each moves to its neighbours' mean.

    A move is kept only when every triangle around the point stays strictly
    counter-clockwise (exact orient2d), so no point leaves its star, hence
    none leaves the domain.  The caller re-triangulates afterwards (the
    moves break the Delaunay property).  Returns the moves kept.
    """
    kept = 0
    for _ in range(sweeps):
        for v in range(n0, npts):
            e0 = vh[v]
            if e0 < 0:
                continue
            sx = 0.0
            sy = 0.0
            k = 0
            f = e0
            ghost = False
            while True:
                w = tri[_nxt(f)]
                if w < 0:
                    ghost = True
                    break
                sx += xy[w, 0]
                sy += xy[w, 1]
                k += 1
                f = half[_prv(f)]
                if f == e0:
                    break
            if ghost or k == 0:
                continue
            px = sx / k
            py = sy / k
            good = True
            f = e0
            while True:
                w = tri[_nxt(f)]
                x = tri[_prv(f)]
                if orient2d(px, py, xy[w, 0], xy[w, 1], xy[x, 0], xy[x, 1]) <= 0.0:
                    good = False
                    break
                f = half[_prv(f)]
                if f == e0:
                    break
            if good:
                xy[v, 0] = px
                xy[v, 1] = py
                kept += 1
    return kept


# -- the report ------------------------------------------------------------------------------


@dataclass
class FrontalReport:
    """What ``frontal`` did.

    - ``boundary_points``: nodes after discretising the segments (before the front);
    - ``inserted``: points the front placed; ``fallbacks``: of those, at a
      circumcentre because Rebay's point left the domain or hit a segment or vertex;
    - ``given_up``: triangles accepted as they were because neither point could go in;
    - ``budget_hit``: the insertion budget ran out (the mesh is valid but unfinished);
    - ``min_angle``: the requested bound (or None), ``smallest_angle`` the mesh's,
      ``violations`` the triangles below the bound;
    - ``above_area``: triangles above their area bound (global or their region's);
    - ``cdt``: the report of the final constrained Delaunay triangulation.
    """

    boundary_points: int
    inserted: int
    fallbacks: int
    given_up: int
    budget_hit: bool
    smallest_angle: float
    min_angle: float | None = None
    violations: int = 0
    above_area: int = 0
    cdt: object = None
    notes: list = field(default_factory=list)

    def summary(self) -> list:
        out = [f"{self.inserted:,} points placed by the front ({self.fallbacks:,} at circumcentres, "
               f"{self.given_up:,} triangles left as they were); smallest angle {self.smallest_angle:.1f} degrees."]
        if self.budget_hit:
            out.append("The insertion budget ran out before the front closed: the mesh is valid but not finished.")
        out += bound_lines(self.min_angle, self.violations, self.above_area, "frontal placement")
        return out + self.notes


# -- the Python layer ----------------------------------------------------------------------


def _size_grid(field, lo, hi, hmin):
    """The field sampled on a grid over [lo, hi]: (values (nx+1, ny+1), x0, y0, dx, dy)."""
    ext = np.maximum(hi - lo, 1e-300)
    n = np.clip(np.ceil(ext / max(hmin, 1e-300)), 1, GRID).astype(int)
    xs = np.linspace(lo[0], hi[0], n[0] + 1)
    ys = np.linspace(lo[1], hi[1], n[1] + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    h = np.asarray(field(np.column_stack([X.ravel(), Y.ravel()])), dtype=np.float64).reshape(X.shape)
    return np.ascontiguousarray(h), float(lo[0]), float(lo[1]), float(ext[0] / n[0]), float(ext[1] / n[1])


def _triangulate_domain(dom: PlanarDomain, seed: int):
    """``cdt``'s phases 1-4 on the kernel's arrays: (xy, tri, half, cons, vh, npts, nt, alive, snap)."""
    c = triangulate_domain(dom, seed)
    return c.xy, c.tri, c.half, c.cons, c.vertex_handles(), c.npts, c.nt, c.alive, c.snap


def frontal(domain: PlanarDomain, size=None, min_angle=None, max_area=None, seed=0, tol=TOL, budget=None,
            smooth=SMOOTH, keep_boundary=False, progress=None, polish_below=POLISH_BELOW):
    """A frontal-Delaunay mesh of ``domain`` and a ``FrontalReport``; see the module docstring.

    ``size``: as ``sizing.default_size`` (None: the local feature size; a
    number; a function; a SizeField).  ``max_area`` and the regions' own
    bounds become sizes (``regions.area_size``); the report counts the
    triangles left above them.  ``min_angle`` (degrees) is
    checked, not enforced: the report counts the triangles below it.
    ``tol``: a triangle is accepted when its circumradius is within 1 + tol of
    the equilateral one at the local size.  ``budget``: at most this many
    points (default: twice the points that would fill the bounding box at the
    sampled sizes, plus 1000).  ``keep_boundary``: use the segments as given
    instead of dividing them by the size field.  ``progress``: a ``meshcore.progress.Progress`` told
    each phase (cancel stops there).  ``polish_below``: the smallest angle under which a triangle's nodes
    are polished (0: no polish).
    """
    progress = progress or Progress()
    field_ = method_field(domain, size, min_angle, max_area, "frontal")
    dom = domain if keep_boundary else discretise(domain, field_)
    lo, hi = dom.points.min(axis=0), dom.points.max(axis=0)
    probe = np.asarray(field_(dom.points), dtype=np.float64)
    g, gx0, gy0, gdx, gdy = _size_grid(field_, lo, hi, float(probe.min()))

    progress.update("triangulate", 0.05)
    xy, tri, half, cons, vh, npts, nt, alive, snap = _triangulate_domain(dom, seed)
    progress.update("advance", 0.15)
    status = np.where(alive, _ACTIVE, _DEAD).astype(np.int8)
    status = np.concatenate([status, np.full(max(0, tri.shape[0] // 3 - nt), _ACTIVE, np.int8)])
    box = float(np.prod(np.maximum(hi - lo, 0.0)))
    expected = box * float(np.mean(1.0 / g ** 2)) * 2.0 / SQ3  # the points that fill the bounding box
    if budget is None:  # twice those (about 2 / (sqrt 3 h^2) per unit area)
        budget = int(2 * expected + 1000)
    n0 = npts
    # the kernel stops every PAUSE_EVERY points so that progress is told and a cancel taken; it starts again
    # from the triangles' status (the heap is rebuilt, so a paused run may differ from one in a single call
    # by the order of ties, never in its guarantees)
    inserted = fallbacks = given_up = 0
    while True:
        chunk = int(min(PAUSE_EVERY, budget - inserted))
        xy, tri, half, cons, vh, npts, nt, status, k, fb, gu = _advance(
            xy, tri, half, cons, vh, np.int64(npts), np.int64(nt), status, g, gx0, gy0, gdx, gdy, float(tol),
            np.int64(chunk), snap)
        inserted, fallbacks, given_up = inserted + k, fallbacks + fb, given_up + gu
        if k < chunk or inserted >= budget:
            break
        progress.update(f"advance ({inserted:,} points)", 0.15 + 0.55 * inserted / (inserted + expected))

    progress.update("smooth", 0.7)
    stack = np.empty(64, dtype=np.int64)
    for _ in range(smooth):  # a sweep, then constrained Lawson flips back to the CDT
        _smooth(xy, tri, half, vh, np.int64(n0), np.int64(npts), np.int64(1))
        stack = _reserve(stack, 3 * nt)
        stack[:3 * nt] = np.arange(3 * nt)
        stack, _ = _restore(xy, tri, half, cons, vh, stack, np.int64(3 * nt))
    new = xy[n0:npts]
    pm = dom.point_markers
    if pm is not None:
        pm = np.concatenate([pm, np.zeros(len(new), dtype=pm.dtype)])
    final = PlanarDomain(np.vstack([dom.points, new]), dom.segments, dom.segment_markers, dom.holes, dom.regions,
                         pm)
    progress.update("extract", 0.85)
    mesh, crep = cdt_full(final, seed)
    if polish_below:
        progress.update("polish", 0.9)
        inputs = crep.point_index[:len(domain.points)]
        mesh, crep = _polish(mesh, crep, final, float(polish_below), seed, inputs[inputs >= 0], not keep_boundary)
    ang = _angles(mesh)
    smallest = float(ang.min()) if len(ang) else 0.0
    violations = 0 if min_angle is None else int(np.count_nonzero(ang < float(min_angle)))
    report = FrontalReport(boundary_points=len(dom.points), inserted=int(inserted), fallbacks=int(fallbacks),
                           given_up=int(given_up), budget_hit=bool(inserted >= budget), smallest_angle=smallest,
                           min_angle=None if min_angle is None else float(min_angle), violations=violations,
                           above_area=len(area_excess(mesh, domain, max_area)), cdt=crep)
    return mesh, report


def _polish(mesh, crep, final, below, seed, fixed, slide):
    """``optimize.polish`` of the triangles under ``below`` degrees, keeping the mesh constrained Delaunay.

    Moving a node can make an edge of its star non-Delaunay; the stars and one ring of triangles around
    them are checked by exact incircle tests (``swap.flip_sequence``), and if any edge would flip, the
    polished points are triangulated again by ``cdt_full`` (the same domain: boundary nodes only slide
    along their straight segments).  On the benchmark cases no edge needed it.
    """
    from ..optimize import polish
    from ..optimize.swap import flip_sequence

    polished = polish(mesh, below, fixed=fixed, slide=slide)
    moved = np.any(polished.points != mesh.points, axis=1)
    if not moved.any():
        return mesh, crep
    T = mesh.cells_of("triangle")
    near = np.zeros(mesh.n_points, dtype=bool)
    near[T[moved[T].any(axis=1)].ravel()] = True
    ring = near[T].any(axis=1)
    nodes, local = np.unique(T[ring], return_inverse=True)
    inside = np.zeros(mesh.n_points, dtype=bool)
    inside[nodes] = True
    renum = np.full(mesh.n_points, -1, dtype=np.int64)
    renum[nodes] = np.arange(len(nodes))
    L = mesh.cells_of("line")
    keep = inside[L].all(axis=1)
    # segments (and so region borders) are lines of the submesh: they never flip
    sub = Mesh(polished.points[nodes], [CellBlock("triangle", local.reshape(-1, 3)), CellBlock("line", renum[L[keep]])])
    if len(flip_sequence(sub, mode="delaunay")[1]):
        P = final.points.copy()
        ok = crep.point_index >= 0
        P[ok] = polished.points[crep.point_index[ok], :2]
        again = PlanarDomain(P, final.segments, final.segment_markers, final.holes, final.regions, final.point_markers)
        return cdt_full(again, seed)
    return polished, crep


def _angles(mesh: Mesh) -> np.ndarray:
    """The smallest angle of each triangle, degrees."""
    T = mesh.cells_of("triangle")
    P = mesh.points[:, :2]
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    la = np.linalg.norm(b - c, axis=1)
    lb = np.linalg.norm(c - a, axis=1)
    lc = np.linalg.norm(a - b, axis=1)
    A = np.arccos(np.clip((lb ** 2 + lc ** 2 - la ** 2) / (2 * lb * lc), -1, 1))
    B = np.arccos(np.clip((la ** 2 + lc ** 2 - lb ** 2) / (2 * la * lc), -1, 1))
    C = np.pi - A - B
    return np.degrees(np.minimum(np.minimum(A, B), C))

