"""Boundary recovery: the Delaunay tetrahedralisation of a closed surface's vertices, made to conform to it.

    conf = Conforming(surface_mesh)    # checks the surface (tet.surface.closed_surface), tetrahedralises it
    conf.recover()                     # Steiner points on the surface until every input triangle is faces
    conf.classify()                    # regions: outside 0, cavities -1, material the shell's region id

Method (conforming Delaunay recovery, after Shewchuk's and Si's): the
tetrahedralisation stays the Delaunay tetrahedralisation of all its points;
points are added on the surface until every input edge and triangle is a
union of its edges and faces.  Once refinement has made the mesh constrained
Delaunay (``tet.refine``), ``insert`` puts each new surface point in through
its own facets' faces (``Tetrahedralisation.insert_surface``), so the other
facets stay recovered and the mesh constrained Delaunay.

- subsegments: each input edge is cut by the Steiner points on it.  A
  subsegment that is no edge of the mesh is split: at its midpoint, or, when
  exactly one end is an input vertex, at the power-of-two distance from that
  vertex nearest the midpoint (Shewchuk's concentric shells, so splits near a
  small input angle do not chase each other down).  A split point is the
  input edge's own a + t (b - a).
- facets: a facet F is a convex group of coplanar input triangles of one
  entity (``planar_facets``, coplanar facet merging), or with
  ``merge_coplanar=False`` and with keep_surface each triangle alone; only
  the input edges between facets are subsegments.  F's points are its
  triangles' corners, the points on its border and the points inserted
  inside it.  F is recovered when the mesh faces made of F's points number
  its triangles plus one per border point and two per inner point (for one
  triangle 2 i + b - 2): the count of any triangulation of those points,
  and mesh faces never overlap.  Otherwise the triangles of the planar
  Delaunay triangulation of F's points that are no mesh face are missing: the
  circumcentre of each is inserted, unless it lies in the diametral ball of a
  subsegment of F's border (then that subsegment is split) or outside F (then
  the border subsegment nearest it is split).  Before the facets are made,
  a planar quadrilateral of two input triangles is re-split along the
  diagonal the tetrahedralisation has (``resplit_coplanar``).
- a face is "in F" by its vertices' labels, not by floating-point
  coplanarity: every vertex is a corner of one of F's triangles, on one of
  their edges or inside one, and not all three lie on one input edge (F is
  convex, so such a face lies in it).

Every split makes the pieces smaller; rounds are capped (``MAX_ROUNDS``), so
are the Steiner points (``max_steiner``) and the rounds one input triangle may
stay unrecovered (``STUCK_ROUNDS``): past any the recovery stops with a
MeshError saying so (very small input angles can make conforming recovery
endless; rounding on coplanar input triangles can hide one).  Batches of split
points are thinned (``_thin``) so that no two land closer than half their
pieces' radius.  ``unencroach`` (the mesher's ``gabriel`` option) also splits
every piece a surface vertex of the material encroaches.

Faces are counted from the material side only: a tetrahedron whose four
vertices lie in one plane of the input (a group of coplanar input triangles)
is flat up to the rounding of Steiner points; such tetrahedra are walls for the
flood and belong to no region, and a facet's faces are those seen from a
non-flat tetrahedron on its material side.

Each round's bookkeeping is incremental: a face's facet, a tetrahedron's
flatness and the facet faces it sees depend only on its vertices' labels,
which never change, so only the tetrahedra insertion made since the last
round (``Tetrahedralisation.fresh``) are marked; and a subsegment's presence
is looked up again only when one of its ends is a vertex of such a
tetrahedron (every point whose star changed is one).

Classification floods the tetrahedra from the ghosts (outside) without
crossing a recovered face; every other component takes its region from one
recovered face on its border (the one whose opposite vertex is farthest from
the facet's plane by exact ``orient3d``): inside that face's shell it is the
shell's region (``ClosedSurface.region_of_shell``, -1 for a cavity), outside
it the region inside the shell's parent (0 without one).

keep_surface (TetGen's -Y) adds no point on the surface: the input triangles
the Delaunay tetrahedralisation of the vertices lacks are recovered by
re-tetrahedralising the cavities around them (``tet.constrained``), with
interior Steiner points only where a cavity piece has no tetrahedralisation
of its own vertices (Schönhardt's polyhedron).  The tetrahedralisation is then
no longer Delaunay; refinement's protected insertion stays valid on it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import MeshError
from ..mesh import Mesh
from ..predicates import orient3d
from ..tri.delaunay import delaunay as delaunay_2d
from .insertion import CONSTRAINED, DUPLICATE, FACE, UNHOSTED, UNKNOWN, Tetrahedralisation
from .surface import closed_surface, triangles_of

MAX_ROUNDS = 200
STUCK_ROUNDS = 12  # rounds the same input triangles may stay unrecovered
ACUTE_ANGLE = 60.0  # degrees: an input vertex where two ridge subsegments of one triangle meet closer is acute

_JIT = dict(cache=True, nogil=True)

VERTEX, ON_EDGE, IN_FACET = 0, 1, 2
VISITING = -10  # a tetrahedron on the stack of ``_flood_unknown``


@njit(inline="always", **_JIT)
def _on_edge(x, e, kind, ident, E):
    k = kind[x]
    if k == 0:
        return E[e, 0] == x or E[e, 1] == x
    return k == 1 and ident[x] == e


@njit(inline="always", **_JIT)
def _facet_of(u, v, w, kind, ident, fid, edge_tri, E, vt_start, vt_items):
    """The facet that face (u, v, w) lies in, by the labels of its vertices, or -1: every vertex is a corner of
    one of the facet's triangles, on one of their edges or inside one, and not all three lie on one input edge
    (a facet is convex, so such a face lies in it)."""
    if kind[u] < 0 or kind[v] < 0 or kind[w] < 0:
        return -1
    # three points on one input edge: a flat face
    for x in (u, v, w):
        if kind[x] == 1:
            e = ident[x]
            if _on_edge(u, e, kind, ident, E) and _on_edge(v, e, kind, ident, E) and _on_edge(w, e, kind, ident, E):
                return -1
    # candidates from the most specific label: a point inside a facet names one triangle, one on an edge two,
    # an input vertex all of its own
    if kind[v] > kind[u] and kind[v] >= kind[w]:
        u, v = v, u
    elif kind[w] > kind[u]:
        u, w = w, u
    k = kind[u]
    if k == 2:
        lo, hi, src = 0, 1, 0
    elif k == 1:
        lo, hi, src = 0, 2, 1
    else:
        lo, hi, src = vt_start[u], vt_start[u + 1], 2
    for j in range(lo, hi):
        if src == 0:
            f = ident[u]
        elif src == 1:
            f = edge_tri[ident[u], j]
        else:
            f = vt_items[j]
        g = fid[f]
        if (_in_group(v, g, kind, ident, fid, edge_tri, vt_start, vt_items)
                and _in_group(w, g, kind, ident, fid, edge_tri, vt_start, vt_items)):
            return g
    return -1


@njit(inline="always", **_JIT)
def _in_group(x, g, kind, ident, group, edge_tri, vt_start, vt_items):
    k = kind[x]
    if k == 2:
        return group[ident[x]] == g
    if k == 1:
        return group[edge_tri[ident[x], 0]] == g or group[edge_tri[ident[x], 1]] == g
    if k == 0:
        for j in range(vt_start[x], vt_start[x + 1]):
            if group[vt_items[j]] == g:
                return True
    return False


@njit(inline="always", **_JIT)
def _is_flat(tet, t, kind, ident, group, edge_tri, vt_start, vt_items):
    """True when all four vertices of t lie in one plane of the input (a group of coplanar input triangles):
    such a tetrahedron is flat up to the rounding of Steiner points."""
    u = tet[4 * t]
    k = kind[u]
    if k < 0:
        return False
    if k == 2:
        lo, hi = 0, 1
    elif k == 1:
        lo, hi = 0, 2
    else:
        lo, hi = vt_start[u], vt_start[u + 1]
    for j in range(lo, hi):
        if k == 2:
            g = group[ident[u]]
        elif k == 1:
            g = group[edge_tri[ident[u], j]]
        else:
            g = group[vt_items[j]]
        ok = True
        for i in range(1, 4):
            if not _in_group(tet[4 * t + i], g, kind, ident, group, edge_tri, vt_start, vt_items):
                ok = False
                break
        if ok:
            return True
    return False


@njit(**_JIT)
def _side(P, T, f, d):
    a, b, c = T[f, 0], T[f, 1], T[f, 2]
    return orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                    P[d, 0], P[d, 1], P[d, 2])


@njit(**_JIT)
def _mark(P, tet, adj, cons, fresh, nt, inf, kind, ident, T, fid, edge_tri, E, vt_start, vt_items, group, mat_pos,
          face, flat, seen, dirty, at):
    """For each fresh tetrahedron t (made since the last call; the flag is cleared): cons[4t + i] = the facet of
    each face (or -1), flat[t] for a flat tetrahedron, seen[4t + i] when face i lies in a facet and t is a
    non-flat tetrahedron on that facet's material side.  All three depend on t's vertices' labels alone, which
    never change, so marking only what insertion made gives what marking everything would.  dirty[x] is set for
    the vertices of fresh tetrahedra: the points whose star changed (a Bowyer-Watson cavity's vertices all lie on
    its border, so they are all in new tetrahedra) and at[x] to one of them.  A face whose other tetrahedron is
    marked already (not fresh)
    takes that side's facet: the same three labels give the same facet, and each face is looked up once."""
    for t in range(nt):
        if not fresh[t]:
            continue
        fresh[t] = False
        flat[t] = False
        for i in range(4):
            seen[4 * t + i] = False
        if tet[4 * t] < 0:
            continue
        for i in range(4):
            x = tet[4 * t + i]
            if x != inf and x < dirty.shape[0]:
                dirty[x] = True
                at[x] = t
        ghost = False
        inner = 0
        for i in range(4):
            x = tet[4 * t + i]
            if x == inf:
                ghost = True
            elif kind[x] < 0:
                inner += 1
        if inner >= 2:  # every face has a vertex off the surface
            for i in range(4):
                cons[4 * t + i] = -1
            continue
        if not ghost and inner == 0:  # a point off the surface lies in no plane of the input
            flat[t] = _is_flat(tet, t, kind, ident, group, edge_tri, vt_start, vt_items)
        for i in range(4):
            a, b, c = tet[4 * t + face[i, 0]], tet[4 * t + face[i, 1]], tet[4 * t + face[i, 2]]
            if a == inf or b == inf or c == inf:
                cons[4 * t + i] = -1
                continue
            o = adj[4 * t + i]
            if not fresh[o >> 2]:
                f = cons[o]
            else:
                f = _facet_of(a, b, c, kind, ident, fid, edge_tri, E, vt_start, vt_items)
            cons[4 * t + i] = f
            if f < 0 or ghost or flat[t]:
                continue
            # t is on the material side when its outward normal of the face points along the facet's own
            # normal there (the face lies in the facet: the normals are parallel, so the float sign is sure)
            fa, fb, fc = T[f, 0], T[f, 1], T[f, 2]
            dot = 0.0
            for q in range(3):
                q1, q2 = (q + 1) % 3, (q + 2) % 3
                nf = ((P[fb, q1] - P[fa, q1]) * (P[fc, q2] - P[fa, q2])
                      - (P[fb, q2] - P[fa, q2]) * (P[fc, q1] - P[fa, q1]))
                nt_ = ((P[b, q1] - P[a, q1]) * (P[c, q2] - P[a, q2]) - (P[b, q2] - P[a, q2]) * (P[c, q1] - P[a, q1]))
                dot += nf * nt_
            if dot != 0.0 and (dot > 0.0) == mat_pos[f]:
                seen[4 * t + i] = True


@njit(**_JIT)
def _facet_faces(tet, cons, seen, nt, face, count):
    """The faces of each facet seen from its material side (``_mark``'s ``seen``), as rows (facet, a, b, c):
    the facet's triangulation there, under any flat tetrahedra lying on it; count[f] gets their number."""
    count[:] = 0
    k = 0
    for t in range(nt):
        if tet[4 * t] < 0:
            continue
        for i in range(4):
            if seen[4 * t + i]:
                k += 1
    out = np.empty((k, 4), dtype=np.int64)
    k = 0
    for t in range(nt):
        if tet[4 * t] < 0:
            continue
        for i in range(4):
            if seen[4 * t + i]:
                f = cons[4 * t + i]
                out[k, 0] = f
                for j in range(3):
                    out[k, 1 + j] = tet[4 * t + face[i, j]]
                count[f] += 1
                k += 1
    return out


@njit(**_JIT)
def _flood(P, tet, adj, cons, nt, inf, T, flat):
    """Components of the tetrahedra through unmarked faces (0: the one holding the ghosts; flat tetrahedra
    are walls, -2), and for each component the marked border face best seen from it: (facet, orient3d of the
    facet's corners and the component's vertex opposite the face)."""
    comp = np.full(nt, -1, dtype=np.int64)
    stack = np.empty(nt, dtype=np.int64)
    top = 0
    for t in range(nt):
        if tet[4 * t] < 0:
            continue
        if flat[t]:
            comp[t] = -2
            continue
        for i in range(4):
            if tet[4 * t + i] == inf:
                comp[t] = 0
                stack[top] = t
                top += 1
                break
    ncomp = 1
    seed = 0
    while True:
        while top:
            top -= 1
            t = stack[top]
            for i in range(4):
                if cons[4 * t + i] >= 0:
                    continue
                u = adj[4 * t + i] >> 2
                if comp[u] == -1:
                    comp[u] = comp[t]
                    stack[top] = u
                    top += 1
        while seed < nt and (tet[4 * seed] < 0 or comp[seed] != -1):
            seed += 1
        if seed >= nt:
            break
        comp[seed] = ncomp
        ncomp += 1
        stack[0] = seed
        top = 1
    best_f = np.full(ncomp, -1, dtype=np.int64)
    best_o = np.zeros(ncomp)
    for t in range(nt):
        if tet[4 * t] < 0 or comp[t] <= 0:
            continue
        for i in range(4):
            f = cons[4 * t + i]
            if f < 0:
                continue
            o = _side(P, T, f, tet[4 * t + i])
            if abs(o) > abs(best_o[comp[t]]):
                best_o[comp[t]] = o
                best_f[comp[t]] = f
    return comp, best_f, best_o


@njit(**_JIT)
def _flood_unknown(tet, adj, cons, region, flat, nt):
    """Regions of the tetrahedra free insertion left unknown (UNKNOWN): each component of them (through
    unmarked faces; flat tetrahedra are walls, region 0) takes the region of the known tetrahedra across its
    unmarked border faces, which lie in the same component of a full flood.  False when a component has none
    or two different ones (the caller then floods everything)."""
    stack = np.empty(nt, dtype=np.int64)
    members = np.empty(nt, dtype=np.int64)
    for t0 in range(nt):
        if tet[4 * t0] < 0 or region[t0] != UNKNOWN:
            continue
        if flat[t0]:
            region[t0] = 0
            continue
        region[t0] = VISITING
        stack[0] = t0
        top = 1
        nm = 0
        lab = UNKNOWN
        while top:
            top -= 1
            t = stack[top]
            members[nm] = t
            nm += 1
            for i in range(4):
                if cons[4 * t + i] >= 0:
                    continue
                u = adj[4 * t + i] >> 2
                r = region[u]
                if r == VISITING:
                    continue
                if flat[u]:
                    region[u] = 0
                    continue
                if r == UNKNOWN:
                    region[u] = VISITING
                    stack[top] = u
                    top += 1
                elif lab == UNKNOWN:
                    lab = r
                elif lab != r:
                    return False
        if lab == UNKNOWN:
            return False
        for j in range(nm):
            region[members[j]] = lab
    return True


def _coplanar_pairs(P, T, E, edge_tri, tol):
    """For each input edge: whether its two triangles lie in one plane, up to a distance of tol times the edge
    length (inputs such as a torus's trapezoids are planar only up to rounding)."""
    f, g = edge_tri[:, 0], edge_tri[:, 1]
    Tg = T[g]
    apex = np.where((Tg[:, 0] != E[:, 0]) & (Tg[:, 0] != E[:, 1]), Tg[:, 0],
                    np.where((Tg[:, 1] != E[:, 0]) & (Tg[:, 1] != E[:, 1]), Tg[:, 1], Tg[:, 2]))
    a, b, c = P[T[f, 0]], P[T[f, 1]], P[T[f, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    dist = np.abs(np.einsum("ij,ij->i", P[apex] - a, n))
    return dist <= tol * np.linalg.norm(P[E[:, 1]] - P[E[:, 0]], axis=1)


# coplanar facets: a triangle's far corner within this times the shared edge's length of its neighbour's plane
# (and a whole facet within it times its extent): Blender stores coordinates as float32, so its UV sphere's and
# torus's quads, planar in exact arithmetic, are so only to about 2e-6 of their size
RESPLIT_PLANAR = 1e-5
RESPLIT_PASSES = 8


@njit(**_JIT)
def _orient_rows(P, R):
    """orient3d of each row's four points (exact)."""
    out = np.empty(R.shape[0])
    for k in range(R.shape[0]):
        a, b, c, d = R[k, 0], R[k, 1], R[k, 2], R[k, 3]
        out[k] = orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                          P[d, 0], P[d, 1], P[d, 2])
    return out


def _keys3(F, n):
    F = np.sort(F, axis=1).astype(np.int64)
    return (F[:, 0] * n + F[:, 1]) * n + F[:, 2]


def resplit_coplanar(P, T, entity, mat_pos, tz):
    """Coplanar facet merging: input triangles (u, v, p) and (v, u, q) of one entity that form a strictly convex
    quadrilateral planar to ``RESPLIT_PLANAR`` are one facet, so the quadrilateral is split along the diagonal
    the tetrahedralisation ``tz`` of the points has when it lacks the input's: (u, q, p) and (q, v, p) when
    those two are faces and (u, v, p), (v, u, q) are not both, or when the flat tetrahedron (u, v, p, q) (a
    cocircular quadrilateral's, planar up to rounding) lies on the material side of the input pair, where it
    would hide both triangles.  Conforming recovery would put a Steiner point in each such quadrilateral; the
    boundary is the same surface (each new triangle lies in the union of the two old ones), oriented the same
    way.  Passes repeat while a quadrilateral flips (a flip makes new pairs); returns (new T, flips)."""
    T = T.copy()
    m = len(T)
    rows, _ = tz.tetrahedra()
    n = np.int64(tz.n + 1)
    have = np.unique(np.concatenate([_keys3(rows[:, FACE[i]], n) for i in range(4)]))
    R = np.sort(rows, axis=1).astype(np.int64)
    have4 = np.unique(((R[:, 0] * n + R[:, 1]) * n + R[:, 2]) * n + R[:, 3])

    def has(keys, table):
        pos = np.minimum(np.searchsorted(table, keys), len(table) - 1)
        return table[pos] == keys

    flips = 0
    for _ in range(RESPLIT_PASSES):
        e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]).astype(np.int64)
        ek = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
        edge_keys, inv = np.unique(ek, return_inverse=True)
        owner = np.tile(np.arange(m), 3)
        slot = np.repeat(np.arange(3), m)
        order = np.argsort(inv, kind="stable")
        f, g = owner[order].reshape(-1, 2).T
        sf = slot[order].reshape(-1, 2)[:, 0]  # f's edge sf runs T[f, sf] -> T[f, sf + 1]
        u, v = T[f, sf], T[f, (sf + 1) % 3]
        p = T[f, (sf + 2) % 3]
        q = T[g].sum(axis=1) - u - v
        ok = entity[f] == entity[g]
        a, b, c, d = P[u], P[v], P[p], P[q]
        nrm = np.cross(b - a, c - a)
        nn = np.linalg.norm(nrm, axis=1)
        diag = np.linalg.norm(d - c, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ok &= np.abs(np.einsum("ij,ij->i", d - a, nrm)) <= RESPLIT_PLANAR * diag * nn
            # strictly convex: u, v on either side of p-q and p, q on either side of u-v, by a margin
            s1 = np.einsum("ij,ij->i", np.cross(d - c, a - c), nrm)
            s2 = np.einsum("ij,ij->i", np.cross(d - c, b - c), nrm)
            s3 = np.einsum("ij,ij->i", np.cross(b - a, d - a), nrm)
            margin = 1e-9 * nn * nn
            ok &= (s1 * s2 < 0) & (np.minimum(np.abs(s1), np.abs(s2)) > margin) & (-s3 > margin)
        ok &= ~has(np.minimum(p, q) * n + np.maximum(p, q), edge_keys)
        cand = np.flatnonzero(ok)
        if not len(cand):
            break
        f, g, u, v, p, q = f[cand], g[cand], u[cand], v[cand], p[cand], q[cand]
        old = has(_keys3(np.column_stack([u, v, p]), n), have) & has(_keys3(np.column_stack([u, v, q]), n), have)
        new = has(_keys3(np.column_stack([u, q, p]), n), have) & has(_keys3(np.column_stack([q, v, p]), n), have)
        S = np.sort(np.column_stack([u, v, p, q]), axis=1).astype(np.int64)
        sliver = has(((S[:, 0] * n + S[:, 1]) * n + S[:, 2]) * n + S[:, 3], have4)
        side = _orient_rows(P, np.column_stack([u, v, p, q])) > 0.0
        flip = new & np.where(sliver, side == mat_pos[f], ~old)
        done = 0
        used = np.zeros(m, dtype=np.bool_)
        for j in np.flatnonzero(flip).tolist():
            if used[f[j]] or used[g[j]]:
                continue
            used[f[j]] = used[g[j]] = True
            T[f[j]] = (u[j], q[j], p[j])
            T[g[j]] = (q[j], v[j], p[j])
            done += 1
        flips += done
        if not done:
            break
    return T, flips


@njit(**_JIT)
def _convex_groups(P, T, tri_e, border, order, gstart, planar):
    """For each group of triangles (``order[gstart[g]:gstart[g + 1]]``, pairwise coplanar): whether every corner
    of the group lies within ``planar`` times the group's extent of its first triangle's plane and on the inner
    side of, or on, the line of each border edge (as its triangle runs it), to 1e-9 of the extent (floating
    point)."""
    ng = gstart.shape[0] - 1
    out = np.ones(ng, dtype=np.bool_)
    for g in range(ng):
        lo, hi = gstart[g], gstart[g + 1]
        if hi - lo < 2:
            continue
        t0 = order[lo]
        a, b, c = T[t0, 0], T[t0, 1], T[t0, 2]
        nx = (P[b, 1] - P[a, 1]) * (P[c, 2] - P[a, 2]) - (P[b, 2] - P[a, 2]) * (P[c, 1] - P[a, 1])
        ny = (P[b, 2] - P[a, 2]) * (P[c, 0] - P[a, 0]) - (P[b, 0] - P[a, 0]) * (P[c, 2] - P[a, 2])
        nz = (P[b, 0] - P[a, 0]) * (P[c, 1] - P[a, 1]) - (P[b, 1] - P[a, 1]) * (P[c, 0] - P[a, 0])
        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
        ext = 0.0
        for q in range(lo, hi):
            for j in range(3):
                x = T[order[q], j]
                for k in range(3):
                    ext = max(ext, abs(P[x, k] - P[a, k]))
        # the whole group in one plane (pairs within tol could drift along a curved surface)
        for q in range(lo, hi):
            for j in range(3):
                x = T[order[q], j]
                if abs((P[x, 0] - P[a, 0]) * nx + (P[x, 1] - P[a, 1]) * ny + (P[x, 2] - P[a, 2]) * nz) \
                        > planar * ext * nn:
                    out[g] = False
        for q in range(lo, hi):
            t = order[q]
            for j in range(3):
                if not border[tri_e[t, j]]:
                    continue
                u, v = T[t, j], T[t, (j + 1) % 3]
                ex, ey, ez = P[v, 0] - P[u, 0], P[v, 1] - P[u, 1], P[v, 2] - P[u, 2]
                el = np.sqrt(ex * ex + ey * ey + ez * ez)
                for r in range(lo, hi):
                    for i in range(3):
                        x = T[order[r], i]
                        dx, dy, dz = P[x, 0] - P[u, 0], P[x, 1] - P[u, 1], P[x, 2] - P[u, 2]
                        # (e x d) . n / (|e| |n|): the signed distance of x from the edge's line, inside positive
                        side = ((ey * dz - ez * dy) * nx + (ez * dx - ex * dz) * ny + (ex * dy - ey * dx) * nz)
                        if side < -1e-9 * ext * el * nn:
                            out[g] = False
    return out


def planar_facets(P, T, E, edge_tri, tri_e, entity, merge):
    """Each input triangle's facet: with ``merge``, the triangles joined across edges where the two lie in one
    plane (each one's far corner within ``RESPLIT_PLANAR`` of the edge's length from the other's plane) and
    share the entity, when that group is convex (every corner of it on the inner side of, or on, the line of
    each border edge, to 1e-9 of the group's size: then any triangle of the group's points lies in it); else
    and without ``merge`` the triangle alone.  Returns facet ids numbered 0.. in triangle order."""
    m = len(T)
    if not merge:
        return np.arange(m, dtype=np.int64)
    from ..validity import _components

    f, g = edge_tri[:, 0], edge_tri[:, 1]
    join = _coplanar_pairs(P, T, E, edge_tri, RESPLIT_PLANAR) & (entity[f] == entity[g])
    comp = _components(f[join], g[join], m).astype(np.int64)
    fid = comp.copy()
    border = comp[f] != comp[g]
    order = np.argsort(comp, kind="stable")
    gstart = np.concatenate([[0], np.cumsum(np.bincount(comp, minlength=m))]).astype(np.int64)
    convex = _convex_groups(P, T, tri_e, border, order, gstart, RESPLIT_PLANAR)
    fid[~convex[comp]] = -1
    alone = fid < 0
    fid[alone] = m + np.flatnonzero(alone)  # each triangle of a non-convex group on its own
    _, fid = np.unique(fid, return_inverse=True)
    return fid.ravel().astype(np.int64)


@njit(**_JIT)
def _segments(P, tet, adj, nt, inf, su, sv, kind, face, region, encroach, dirty, known, at_marked):
    """For each subsegment (su, sv): whether it is an edge of the mesh, and (when ``encroach``) a surface point of
    a material tetrahedron at that edge strictly inside its diametral ball, or -1 (walking the tetrahedra around
    su; without ``encroach`` the walk stops at the first tetrahedron holding sv, and a subsegment neither of whose
    ends is ``dirty`` keeps its ``known`` presence: the tetrahedra around its ends did not change).  Without
    ``encroach`` the walk starts from ``_mark``'s at_marked[su] (a live tetrahedron at su: every tetrahedron made
    since at su's last marking would have marked it again; the star of a vertex is connected, so any start
    finds the same edges); with it, from the last tetrahedron at su in slot order, as the encroaching point
    found depends on the walk's order."""
    n = P.shape[0]
    if encroach:
        at = np.full(n, -1, dtype=np.int64)
        for t in range(nt):
            if tet[4 * t] < 0:
                continue
            for i in range(4):
                x = tet[4 * t + i]
                if x != inf and x < n:
                    at[x] = t
    else:
        at = at_marked
    m = su.shape[0]
    present = np.zeros(m, dtype=np.bool_)
    enc = np.full(m, -1, dtype=np.int64)
    stamp = np.zeros(max(nt, 1), dtype=np.int64)
    stack = np.empty(4096, dtype=np.int64)
    for k in range(m):
        u, v = su[k], sv[k]
        if not encroach and not dirty[u] and not dirty[v]:
            present[k] = known[k]
            continue
        t0 = at[u]
        if t0 < 0:
            continue
        mx, my, mz = 0.5 * (P[u, 0] + P[v, 0]), 0.5 * (P[u, 1] + P[v, 1]), 0.5 * (P[u, 2] + P[v, 2])
        r2 = 0.25 * ((P[v, 0] - P[u, 0]) ** 2 + (P[v, 1] - P[u, 1]) ** 2 + (P[v, 2] - P[u, 2]) ** 2)
        stamp[t0] = k + 1
        stack[0] = t0
        top = 1
        while top:
            top -= 1
            t = stack[top]
            has_v = False
            for i in range(4):
                if tet[4 * t + i] == v:
                    has_v = True
            if has_v:
                present[k] = True
                if not encroach:
                    break
                for i in range(4):
                    if region[t] <= 0:
                        break  # only the material's vertices encroach (Shewchuk: the domain's)
                    x = tet[4 * t + i]
                    if x != u and x != v and x != inf and kind[x] >= 0:
                        d2 = (P[x, 0] - mx) ** 2 + (P[x, 1] - my) ** 2 + (P[x, 2] - mz) ** 2
                        if d2 < r2 * (1.0 - 1e-12):
                            enc[k] = x
            for i in range(4):
                if tet[4 * t + i] == u:
                    continue  # the face opposite u does not hold u
                w = adj[4 * t + i] >> 2
                if stamp[w] != k + 1 and top < stack.shape[0]:
                    stamp[w] = k + 1
                    stack[top] = w
                    top += 1
    return present, enc


@njit(**_JIT)
def _thin(X, r, fraction):
    """Greedy, largest r first: keep a point unless a kept one is closer than fraction * its r."""
    order = np.argsort(-r)
    keep = np.zeros(X.shape[0], dtype=np.bool_)
    kept = np.empty(X.shape[0], dtype=np.int64)
    nk = 0
    for i in order:
        ok = True
        lim = (fraction * r[i]) ** 2
        for j in range(nk):
            q = kept[j]
            d2 = (X[i, 0] - X[q, 0]) ** 2 + (X[i, 1] - X[q, 1]) ** 2 + (X[i, 2] - X[q, 2]) ** 2
            if d2 < lim:
                ok = False
                break
        if ok:
            keep[i] = True
            kept[nk] = i
            nk += 1
    return keep


@njit(cache=True, nogil=True)
def _push(a, n, x):
    """a[n] = x, doubling a when full; returns (a, n + 1)."""
    if n >= a.shape[0]:
        b = np.empty(2 * a.shape[0], dtype=a.dtype)
        b[:n] = a[:n]
        a = b
    a[n] = x
    return a, n + 1


@njit(cache=True, nogil=True, error_model="numpy")
def _split_rule(P, P0, T, tri_e, feature, ft_start, ft_items, order, start, su, sv, facets, cc, A):
    """Shewchuk's rule for the circumcentres cc of triangles lying in ``facets``: each one that lies in the
    diametral ball of subsegments of its facet's border names them (``segs``); else one strictly inside its
    facet goes in (``inner``, with the triangle's circumradius and the input triangle of the facet holding it:
    barycentric coordinates above 1e-9 towards the facet's border edges, at least -1e-12 towards its inner
    ones); else the border subsegment whose ball it is nearest to (smallest d^2 - r^2) is named.  Subsegments
    of edge e are ``order[start[e]:start[e + 1]]``; the triangles of facet g ``ft_items[ft_start[g]:ft_start[g +
    1]]``."""
    k = facets.shape[0]
    inner = np.zeros(k, dtype=np.bool_)
    holder = np.full(k, -1, dtype=np.int64)
    rad = np.zeros(k)
    segs = np.empty(16 * k + 16, dtype=np.int64)
    ns = 0
    for j in range(k):
        g = facets[j]
        x, y, z = cc[j, 0], cc[j, 1], cc[j, 2]
        hit = False
        best, best_v = -1, np.inf
        for it in range(ft_start[g], ft_start[g + 1]):
            f = ft_items[it]
            for s3 in range(3):
                e = tri_e[f, s3]
                if not feature[e]:
                    continue
                for q in range(start[e], start[e + 1]):
                    sg = order[q]
                    u, v = su[sg], sv[sg]
                    r2 = 0.25 * ((P[v, 0] - P[u, 0]) ** 2 + (P[v, 1] - P[u, 1]) ** 2 + (P[v, 2] - P[u, 2]) ** 2)
                    d2 = ((x - 0.5 * (P[u, 0] + P[v, 0])) ** 2 + (y - 0.5 * (P[u, 1] + P[v, 1])) ** 2
                          + (z - 0.5 * (P[u, 2] + P[v, 2])) ** 2)
                    if d2 < r2:
                        segs, ns = _push(segs, ns, sg)
                        hit = True
                    val = d2 - r2
                    if best < 0 or (best_v == best_v and (val != val or val < best_v)):
                        best, best_v = sg, val  # the first smallest, or the first NaN (as argmin)
        if hit:
            continue
        for it in range(ft_start[g], ft_start[g + 1]):
            f = ft_items[it]
            a, b, c = T[f, 0], T[f, 1], T[f, 2]
            v0 = (P0[b, 0] - P0[a, 0], P0[b, 1] - P0[a, 1], P0[b, 2] - P0[a, 2])
            v1 = (P0[c, 0] - P0[a, 0], P0[c, 1] - P0[a, 1], P0[c, 2] - P0[a, 2])
            v2 = (x - P0[a, 0], y - P0[a, 1], z - P0[a, 2])
            d00 = v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2]
            d01 = v0[0] * v1[0] + v0[1] * v1[1] + v0[2] * v1[2]
            d11 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
            d20 = v2[0] * v0[0] + v2[1] * v0[1] + v2[2] * v0[2]
            d21 = v2[0] * v1[0] + v2[1] * v1[1] + v2[2] * v1[2]
            den = d00 * d11 - d01 * d01
            lv = (d11 * d20 - d01 * d21) / den
            lw = (d00 * d21 - d01 * d20) / den
            lu = 1.0 - lv - lw
            if not (np.isfinite(lu) and np.isfinite(lv) and np.isfinite(lw)):
                continue
            # the coordinate of vertex i measures the distance to the edge opposite it: tri_e[f, (i + 1) % 3]
            ok = True
            for i, lam in ((0, lu), (1, lv), (2, lw)):
                lim = 1e-9 if feature[tri_e[f, (i + 1) % 3]] else -1e-12
                if not lam > lim:
                    ok = False
            if ok:
                inner[j] = True
                holder[j] = f
                rad[j] = np.sqrt((x - A[j, 0]) ** 2 + (y - A[j, 1]) ** 2 + (z - A[j, 2]) ** 2)
                break
        if not inner[j] and best >= 0:
            segs, ns = _push(segs, ns, best)
    return segs[:ns], inner, rad, holder


@njit(cache=True, nogil=True, error_model="numpy")
def _circumcentres(A, B, C):
    """Circumcentres of the triangles (A[j], B[j], C[j]) in space: a + ((w x u) |v|^2 + (v x w) |u|^2) / (2 |w|^2)
    with u = b - a, v = c - a, w = u x v (NaN or infinite for a degenerate triangle)."""
    k = A.shape[0]
    out = np.empty((k, 3))
    for j in range(k):
        ux, uy, uz = B[j, 0] - A[j, 0], B[j, 1] - A[j, 1], B[j, 2] - A[j, 2]
        vx, vy, vz = C[j, 0] - A[j, 0], C[j, 1] - A[j, 1], C[j, 2] - A[j, 2]
        wx, wy, wz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        ww2 = 2.0 * (wx * wx + wy * wy + wz * wz)
        uu, vv = ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz
        out[j, 0] = A[j, 0] + ((wy * uz - wz * uy) * vv + (vy * wz - vz * wy) * uu) / ww2
        out[j, 1] = A[j, 1] + ((wz * ux - wx * uz) * vv + (vz * wx - vx * wz) * uu) / ww2
        out[j, 2] = A[j, 2] + ((wx * uy - wy * ux) * vv + (vx * wy - vy * wx) * uu) / ww2
    return out


def _circumcentre3(a, b, c):
    """Circumcentres of triangles (k, 3) x 3 in space (``_circumcentres``; numpy's cross products cost more
    in call overhead than these few rows in arithmetic)."""
    a, b, c = (np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3) for x in (a, b, c))
    return _circumcentres(a, b, c)


def unique_rows(A):
    """(rows of A once each in lexicographic order, the index of each one's first occurrence, each row's place
    among them): np.unique(A, axis=0, return_index=True, return_inverse=True) by one stable lexsort (numpy's
    structured-row sort costs about six times as much on a round's few hundred rows)."""
    A = np.asarray(A)
    if not len(A):
        return A, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.lexsort(A.T[::-1])
    S = A[order]
    new = np.ones(len(A), dtype=np.bool_)
    new[1:] = (S[1:] != S[:-1]).any(axis=1)
    inv = np.empty(len(A), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return S[new], order[new], inv


def _cross(p, q):
    """p x q of two 3-vectors in scalars (numpy's cross, same products and differences, costs more in calls)."""
    p0, p1, p2 = float(p[0]), float(p[1]), float(p[2])
    q0, q1, q2 = float(q[0]), float(q[1]), float(q[2])
    return np.array([p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0])


class Conforming:
    """A Delaunay tetrahedralisation of a closed surface's points with its boundary recovered; see the module
    docstring.  Points 0..n0-1 of ``tz`` are the surface's (used) vertices, the next eight a far box."""

    def __init__(self, surface_mesh: Mesh, keep_surface: bool = False, max_steiner: int | None = None,
                 progress=None, merge_coplanar: bool = True):
        surf = closed_surface(surface_mesh)
        if not surf.ok:
            raise MeshError(surf.message())
        self.surface = surf
        self.keep_surface = keep_surface
        T0 = surf.triangles
        used = np.unique(T0)
        renumber = np.full(len(surface_mesh.points), -1, dtype=np.int64)
        renumber[used] = np.arange(len(used))
        self.input_ids = used
        self.T = np.ascontiguousarray(renumber[T0])
        self.P0 = np.ascontiguousarray(surface_mesh.points[used], dtype=np.float64)
        n0 = len(used)
        self.n0 = n0
        self.scale = float(np.linalg.norm(np.ptp(self.P0, axis=0)))
        m = len(self.T)
        # model face of each input triangle: the input's classification when it has one, else its shell
        self.shell_of = np.zeros(m, dtype=np.int64)
        for i, s in enumerate(surf.shells):
            self.shell_of[s] = i
        ent = _entities(surface_mesh)
        self.entity = np.where(ent >= 0, ent, self.shell_of + 1).astype(np.int32)
        # the side of each facet the material is on: orient3d(corners, d) > 0 there
        vol = surf.volume[self.shell_of]
        self.mat_pos = (vol > 0) == (surf.region_of_shell[self.shell_of] > 0)
        # eight far points around the surface, so that no input triangle lies on the hull: a Steiner point a
        # rounding off its triangle's plane then never makes a flat hull tetrahedron
        lo, hi = self.P0.min(axis=0) - self.scale, self.P0.max(axis=0) + self.scale
        box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        self.tz = Tetrahedralisation(np.vstack([self.P0, box]), room=4 * n0)
        # coplanar facets: a planar quadrilateral of two input triangles is one facet, split along the diagonal
        # the tetrahedralisation has (TetGen merges coplanar facets the same way; keep_surface keeps the input)
        self.resplit = 0
        if merge_coplanar and not keep_surface:
            self.T, self.resplit = resplit_coplanar(self.P0, self.T, self.entity, self.mat_pos, self.tz)
        # edges
        e = np.concatenate([self.T[:, [0, 1]], self.T[:, [1, 2]], self.T[:, [2, 0]]])
        key = np.sort(e, axis=1)
        E, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.ravel()
        self.E = np.ascontiguousarray(E)
        self.tri_e = np.ascontiguousarray(inv.reshape(3, m).T)
        owner = np.tile(np.arange(m), 3)
        order = np.argsort(inv, kind="stable")
        self.edge_tri = np.ascontiguousarray(owner[order].reshape(-1, 2))  # closed and manifold: two each
        vt = np.argsort(self.T.ravel(), kind="stable")
        self.vt_items = np.ascontiguousarray(vt // 3)
        self.vt_start = np.concatenate([[0], np.cumsum(np.bincount(self.T.ravel(), minlength=n0))]).astype(np.int64)
        self.edge_len = np.linalg.norm(self.P0[E[:, 1]] - self.P0[E[:, 0]], axis=1)
        self.tri_len_min = self.edge_len[self.tri_e].min(axis=1)  # each input triangle's shortest edge
        # facets: coplanar convex groups of input triangles (planar_facets), or each triangle; a face's mark is
        # its facet; the input edges inside a facet are no subsegments
        self.fid = planar_facets(self.P0, self.T, self.E, self.edge_tri, self.tri_e, self.entity,
                                 merge_coplanar and not keep_surface)
        nf = int(self.fid.max()) + 1
        self.nf = nf
        order_f = np.argsort(self.fid, kind="stable")
        self.ft_items = np.ascontiguousarray(order_f)
        self.ft_start = np.concatenate([[0], np.cumsum(np.bincount(self.fid, minlength=nf))]).astype(np.int64)
        self.frep = np.ascontiguousarray(order_f[self.ft_start[:-1]])  # a triangle of each facet
        self.T_rep = np.ascontiguousarray(self.T[self.frep])
        self.fsize = np.diff(self.ft_start)
        self.feature = self.fid[self.edge_tri[:, 0]] != self.fid[self.edge_tri[:, 1]]  # edges between facets
        self.facet_len_min = np.full(nf, np.inf)
        np.minimum.at(self.facet_len_min, self.fid, self.tri_len_min)
        self.mat_pos_f = np.ascontiguousarray(self.mat_pos[self.frep])
        # labels of the points: kind and the input vertex, edge or facet
        self.kind = np.zeros(n0, dtype=np.int64)
        self.ident = np.arange(n0, dtype=np.int64)
        # subsegments: ends, their input edge and parameters along it
        feat = np.flatnonzero(self.feature)
        ne = len(feat)
        self.su, self.sv = E[feat, 0].copy(), E[feat, 1].copy()
        self.se = feat.astype(np.int64)
        self.sa, self.sb = np.zeros(ne), np.ones(ne)
        self.inside = [[] for _ in range(m)]
        self.n_inside = np.zeros(m, dtype=np.int64)  # len(self.inside[f]), kept as an array
        self.max_steiner = 20 * n0 + 20000 if max_steiner is None else int(max_steiner)
        self.steiner_surface = 0
        self.unhosted = 0  # surface points whose cavity had to cross other facets' faces (Conforming.insert)
        self.progress = progress
        self.flat = np.zeros(len(self.tz.region), dtype=np.bool_)
        self.seen = np.zeros(len(self.tz.cons), dtype=np.bool_)
        self.dirty = np.ones(len(self.tz.P), dtype=np.bool_)  # points whose star changed since the last check
        self.at = np.full(len(self.tz.P), -1, dtype=np.int64)  # a live tetrahedron at each point, as of the last mark
        self.present = np.zeros(0, dtype=np.bool_)  # per subsegment, as of the last check
        # planes: input triangles joined across edges where they are exactly coplanar
        from ..validity import _components
        cop = _coplanar_pairs(self.P0, self.T, self.E, self.edge_tri, 1e-9) | ~self.feature  # a facet is one plane
        self.group = _components(self.edge_tri[cop, 0], self.edge_tri[cop, 1], m).astype(np.int64)
        # acute input vertices: two ridge subsegments (not between coplanar triangles) at it meet at a corner of
        # one input triangle below ACUTE_ANGLE (refinement splits no subsegment there for a tetrahedron's ratio:
        # the split would rebuild the same small angle at half the size, as TetGen refuses to)
        self.acute = np.zeros(n0, dtype=np.bool_)
        ridge = ~cop[self.tri_e]
        for k, (e1, e2) in enumerate(((0, 2), (0, 1), (1, 2))):  # corner k lies between edges 01/20, 01/12, 12/20
            z = self.P0[self.T[:, k]]
            d1 = self.P0[self.T[:, (k + 1) % 3]] - z
            d2 = self.P0[self.T[:, (k + 2) % 3]] - z
            cos = np.einsum("ij,ij->i", d1, d2) / (np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1))
            sharp = ridge[:, e1] & ridge[:, e2] & (cos > np.cos(np.radians(ACUTE_ANGLE)))
            self.acute[self.T[sharp, k]] = True
        nrm = np.cross(self.P0[self.T[:, 1]] - self.P0[self.T[:, 0]], self.P0[self.T[:, 2]] - self.P0[self.T[:, 0]])
        self.unit = nrm / np.linalg.norm(nrm, axis=1)[:, None] * np.where(self.mat_pos, -1.0, 1.0)[:, None]
        self.kind = np.concatenate([self.kind, np.full(8, -1, dtype=np.int64)])
        self.ident = np.concatenate([self.ident, np.full(8, -1, dtype=np.int64)])
        self.faces = None
        self.constrained = None  # tet.constrained's counts, once it ran (keep_surface)
        self._frame = {}
        self._by_edge = None
        self._classified = False  # classify floods everything the first time, later only what is new

    # -- labels ------------------------------------------------------------------------------
    def _label(self, ids, kind, ident):
        n = self.tz.n
        if len(self.kind) < n:
            k = np.full(n, -1, dtype=np.int64)
            k[: len(self.kind)] = self.kind
            d = np.full(n, -1, dtype=np.int64)
            d[: len(self.ident)] = self.ident
            self.kind, self.ident = k, d
        self.kind[ids] = kind
        self.ident[ids] = ident

    def mark(self):
        """Marks the faces lying in an input triangle (only those of tetrahedra made since the last call: the
        marks of the others stand); returns the faces of each facet seen from its material side as (facet, a,
        b, c) rows, once per face, and their count per facet."""
        tz = self.tz
        self._label(np.zeros(0, dtype=np.int64), 0, 0)
        if len(self.flat) < len(tz.region):
            self.flat = np.concatenate([self.flat, np.zeros(len(tz.region) - len(self.flat), dtype=np.bool_)])
            self.seen = np.concatenate([self.seen, np.zeros(len(tz.cons) - len(self.seen), dtype=np.bool_)])
        if len(self.dirty) < len(tz.P):  # new points count as changed
            self.dirty = np.concatenate([self.dirty, np.ones(len(tz.P) - len(self.dirty), dtype=np.bool_)])
            self.at = np.concatenate([self.at, np.full(len(tz.P) - len(self.at), -1, dtype=np.int64)])
        nt = tz.ctr[0]
        _mark(tz.P, tz.tet, tz.adj, tz.cons, tz.fresh, nt, tz.inf, self.kind, self.ident, self.T_rep, self.fid,
              self.edge_tri, self.E, self.vt_start, self.vt_items, self.group, self.mat_pos_f, FACE, self.flat,
              self.seen, self.dirty, self.at)
        count = np.zeros(self.nf, dtype=np.int64)
        self.faces = _facet_faces(tz.tet, tz.cons, self.seen, nt, FACE, count)
        return self.faces, count

    # -- splitting ---------------------------------------------------------------------------
    def _split_params(self, k):
        """Where subsegments k split: parameters along their input edges."""
        a, b = self.sa[k], self.sb[k]
        L = self.edge_len[self.se[k]]
        mid = 0.5 * (a + b)
        length = (b - a) * L
        from_a = (a == 0.0) & (b < 1.0)
        from_b = (b == 1.0) & (a > 0.0)
        shell = np.exp2(np.round(np.log2(np.maximum(length, 1e-300) / 2.0)))
        shell = np.clip(shell, length / 3.0, 2.0 * length / 3.0)
        t = np.where(from_a, a + shell / L, np.where(from_b, b - shell / L, mid))
        return t

    def split_subsegments(self, k):
        """Split subsegments k (unique); returns the new points' ids (not inserted yet)."""
        k = np.unique(np.asarray(k, dtype=np.int64))
        if not len(k):
            return np.zeros(0, dtype=np.int64)
        t = self._split_params(k)
        e = self.se[k]
        X = self.P0[self.E[e, 0]] + t[:, None] * (self.P0[self.E[e, 1]] - self.P0[self.E[e, 0]])
        ids = self.tz.add_points(X)
        self._label(ids, ON_EDGE, e)
        self.present[k[k < len(self.present)]] = False  # its end changes: check it again
        v_old, b_old = self.sv[k].copy(), self.sb[k].copy()
        self.sv[k], self.sb[k] = ids, t
        self.su = np.concatenate([self.su, ids])
        self.sv = np.concatenate([self.sv, v_old])
        self.se = np.concatenate([self.se, e])
        self.sa = np.concatenate([self.sa, t])
        self.sb = np.concatenate([self.sb, b_old])
        return ids

    def _subsegments_by_edge(self):
        """(order, start): subsegments of input edge e are order[start[e]:start[e + 1]].  Kept while no
        subsegment is added (a split changes an old subsegment's ends, never its edge)."""
        if self._by_edge is None or self._by_edge[0] != len(self.se):
            counts = np.bincount(self.se, minlength=len(self.E))
            # a triangulation of a facet has its input triangles plus one per point on its border (a subsegment
            # split) plus two per point inside: the base here, the points inside in ``missing``
            extra = np.where(self.feature[self.tri_e], counts[self.tri_e] - 1, 0).sum(axis=1)
            base = self.fsize + np.bincount(self.fid, weights=extra, minlength=self.nf).astype(np.int64)
            self._by_edge = (len(self.se), np.argsort(self.se, kind="stable"), np.concatenate([[0], np.cumsum(counts)]),
                             base)
        return self._by_edge[1], self._by_edge[2]

    def facet_splits(self, facets, A, B, C):
        """For triangles (A, B, C) lying in facets: the subsegments to split and the points to insert inside
        facets (by Shewchuk's rule: the circumcentre, unless it encroaches a subsegment of the facet or falls
        outside it).  Returns (subsegment ids, interior coordinates, the input triangle holding each)."""
        cc = _circumcentre3(A, B, C)
        order, start = self._subsegments_by_edge()
        facets = np.ascontiguousarray(facets, dtype=np.int64)
        segs, is_in, rad, holder = _split_rule(self.tz.P, self.P0, self.T, self.tri_e, self.feature, self.ft_start,
                                               self.ft_items, order, start, self.su, self.sv, facets,
                                               np.ascontiguousarray(cc), np.ascontiguousarray(A, dtype=np.float64))
        segs = np.unique(segs)
        inner, inner_f, inner_r = cc[is_in], holder[is_in], rad[is_in]
        if len(inner):  # circumcentres of cocircular triangles agree up to rounding: one point each
            tol = 1e-9 * self.scale
            _, first, _ = unique_rows(np.round(inner / tol))
            inner, inner_f, inner_r = inner[first], inner_f[first], inner_r[first]
        # a batch of splits made at once must not crowd: of two points closer than half the radius of the
        # piece one of them splits, the one for the larger piece goes first (the other waits a round, when
        # its piece may be gone); Shewchuk's sequential rule gives this spacing by itself
        ts = self._split_params(segs)
        e = self.se[segs]
        X = self.P0[self.E[e, 0]] + ts[:, None] * (self.P0[self.E[e, 1]] - self.P0[self.E[e, 0]])
        rs = 0.5 * (self.sb[segs] - self.sa[segs]) * self.edge_len[e]
        keep = _thin(np.vstack([X, inner.reshape(-1, 3)]), np.concatenate([rs, inner_r]), 0.5)
        k = len(segs)
        return segs[keep[:k]], inner[keep[k:]], inner_f[keep[k:]]

    def add_inside(self, X, facets):
        ids = self.tz.add_points(X)
        self._label(ids, IN_FACET, facets)
        for i, f in zip(ids.tolist(), facets.tolist()):
            self.inside[f].append(i)
        np.add.at(self.n_inside, facets, 1)
        return ids

    def insert(self, ids):
        """Insertion of new surface points, counted against ``max_steiner`` (a MeshError past it): free while the
        tetrahedralisation is Delaunay, else each point's cavity crosses only its own facets' faces
        (``Tetrahedralisation.insert_surface``)."""
        if self.keep_surface and len(ids):
            raise MeshError("Internal error: a surface point was to be added in keep-surface mode.")
        if not len(ids):
            return
        if self.tz.walls == CONSTRAINED:
            status = self.tz.insert_surface(ids, self._hosts(ids))
            self.unhosted += int(np.count_nonzero(status == UNHOSTED))
        else:
            status, _ = self.tz.insert(ids)
        self.steiner_surface += int(np.count_nonzero(status != DUPLICATE))
        if (status == DUPLICATE).any():
            raise MeshError("Internal error: a Steiner point fell on an existing point.")
        if self.steiner_surface > self.max_steiner:
            raise MeshError(f"Boundary recovery did not finish: it added more than {self.max_steiner:,} points on "
                            "the surface (very small angles between input faces can make conforming recovery "
                            "endless); coarsen or clean up the surface near its sharpest features.")

    def _hosts(self, ids):
        """The facets each surface point lies in, as rows (k, 2), -1 padded: a point inside a facet lies in it, a
        point on an input edge in the facets on its two sides."""
        kind, ident = self.kind[ids], self.ident[ids]
        out = np.full((len(ids), 2), -1, dtype=np.int64)
        inner = kind == IN_FACET
        out[inner, 0] = self.fid[ident[inner]]
        edge = kind == ON_EDGE
        out[edge] = self.fid[self.edge_tri[ident[edge]]]
        if not (inner | edge).all():
            raise MeshError("Internal error: a surface point to insert lies on no facet.")
        return out

    # -- recovery ----------------------------------------------------------------------------
    def missing(self):
        """(missing subsegments, incomplete facets) after marking."""
        _, count = self.mark()
        tz = self.tz
        known = np.concatenate([self.present, np.zeros(len(self.su) - len(self.present), dtype=np.bool_)])
        present, _ = _segments(tz.P[: tz.n], tz.tet, tz.adj, tz.ctr[0], tz.inf, self.su, self.sv, self.kind, FACE,
                               tz.region, False, self.dirty, known, self.at)
        self.present = present
        self.dirty[:] = False
        miss_seg = np.flatnonzero(~present)
        self._subsegments_by_edge()
        inside = np.bincount(self.fid, weights=self.n_inside, minlength=self.nf).astype(np.int64)
        want = self._by_edge[3] + 2 * inside
        if (count > want).any():
            raise MeshError("Internal error: more mesh faces lie in an input facet than a triangulation has.")
        return miss_seg, np.flatnonzero(count < want)

    def _frame_of(self, f):
        """An orthonormal frame (u, v) of input triangle f's plane, u along its first edge (kept: a facet stays
        incomplete for several rounds)."""
        fr = self._frame.get(f)
        if fr is None:
            a, b, c = self.P0[self.T_rep[f]]
            u = b - a
            u /= np.linalg.norm(u)
            v = _cross(_cross(b - a, c - a), u)
            v /= np.linalg.norm(v)
            fr = self._frame[f] = (u, v)
        return fr

    def _missing_triangles(self, facets):
        """Triangles of each incomplete facet's planar Delaunay triangulation that are no mesh face (and not
        flat: three points on one input edge, or a triangle of almost no area, three border points of a facet
        collinear up to rounding)."""
        faces = self.faces
        hv = np.sort(faces[np.isin(faces[:, 0], facets)][:, 1:], axis=1)
        order, start = self._subsegments_by_edge()
        P = self.tz.P
        out_f, out_t = [], []
        for f in facets.tolist():
            tris_f = self.ft_items[self.ft_start[f]:self.ft_start[f + 1]]
            es = np.unique(self.tri_e[tris_f].ravel())
            es = es[self.feature[es]]
            ks = np.concatenate([order[start[e]:start[e + 1]] for e in es]) if len(es) else np.zeros(0, np.int64)
            ids = np.unique(np.concatenate([self.T[tris_f].ravel(), self.su[ks], self.sv[ks]]
                                           + [np.array(self.inside[t], dtype=np.int64) for t in tris_f.tolist()]))
            u, v = self._frame_of(f)
            X = P[ids] - self.P0[self.T_rep[f, 0]]
            tris = ids[delaunay_2d(np.column_stack([X @ u, X @ v]))]
            out_f.append(np.full(len(tris), f, dtype=np.int64))
            out_t.append(tris)
        if not out_t:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.int64)
        fs, tris = np.concatenate(out_f), np.concatenate(out_t)
        # a triangle is a mesh face when its sorted vertex triple is one of the facet faces'
        _, _, inv = unique_rows(np.vstack([hv, np.sort(tris, axis=1)]))
        keep = ~np.isin(inv[len(hv):], inv[: len(hv)])
        # flat: every vertex on one input edge e (its end, or a point labelled on e)
        kind, ident = self.kind[tris], self.ident[tris]
        for j in range(3):
            e = np.where(kind[:, j] == ON_EDGE, ident[:, j], -1)
            ee = self.E[np.maximum(e, 0)]
            on = ((kind == VERTEX) & ((tris == ee[:, :1]) | (tris == ee[:, 1:]))) | (
                (kind == ON_EDGE) & (ident == e[:, None]))
            keep &= ~((e >= 0) & on.all(axis=1))
        A, B, C = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
        area2 = np.linalg.norm(np.cross(B - A, C - A), axis=1)
        longest = np.max([np.einsum("ij,ij->i", X, X) for X in (B - A, C - B, A - C)], axis=0)
        keep &= area2 > 1e-10 * longest
        return fs[keep], tris[keep]

    def recover(self):
        """Add Steiner points on the surface until every subsegment is an edge and every facet is faces."""
        stuck, last = 0, None
        for rnd in range(MAX_ROUNDS):
            miss_seg, incomplete = self.missing()
            if not len(miss_seg) and not len(incomplete):
                return self
            if self.keep_surface:
                # constrained recovery: cavities re-tetrahedralised, interior points only (tet.constrained)
                if self.constrained is not None:
                    raise MeshError(f"Internal error: {len(incomplete):,} input triangles are still missing after "
                                    "the constrained recovery.")
                from .constrained import recover_constrained

                # no point is added on the surface, so no tetrahedron is flat by rounding: a sliver on a quad that
                # is planar only up to rounding (a torus's) is a real one and bounds the facets like any other
                self.group = np.arange(len(self.T), dtype=np.int64)
                self.tz.fresh[: self.tz.ctr[0]] = True
                self.constrained = recover_constrained(self, self.progress)
                continue
            if self.progress is not None:
                self.progress.update("boundary recovery", min(0.9, rnd / 50))
            if len(miss_seg):
                self.insert(self.split_subsegments(miss_seg))
                continue
            stuck = stuck + 1 if np.array_equal(incomplete, last) else 0
            last = incomplete
            if stuck >= STUCK_ROUNDS:
                f = int(self.frep[incomplete[0]])
                raise MeshError(f"Boundary recovery is stuck on input triangle {int(self.input_ids[self.T[f]][0])}-"
                                f"{int(self.input_ids[self.T[f]][1])}-{int(self.input_ids[self.T[f]][2])}: "
                                f"{STUCK_ROUNDS} rounds of Steiner points did not recover it (a flat tetrahedron "
                                "left by rounding on coplanar input triangles hides it).")
            fs, tris = self._missing_triangles(incomplete)
            if not len(fs):
                raise MeshError("Internal error: an input triangle is incomplete but no triangle of it is missing.")
            P = self.tz.P
            segs, inner, inner_f = self.facet_splits(fs, P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]])
            new = [self.split_subsegments(segs)]
            if len(inner):
                new.append(self.add_inside(inner, inner_f))
            self.insert(np.concatenate(new))
        raise MeshError(f"Boundary recovery did not finish in {MAX_ROUNDS} rounds of Steiner points.")

    def encroached(self):
        """(subsegments, subfacet rows (facet, a, b, c)) whose diametral / equatorial ball holds a surface
        vertex of a material tetrahedron at it strictly (regions must be classified), but not from across a
        sharp input angle (``_sharp``).  In a Delaunay tetrahedralisation it is enough to test the vertices of
        the tetrahedra at the edge (the apexes of the face): a ball holding some vertex holds one of those."""
        self._label(np.zeros(0, dtype=np.int64), 0, 0)
        tz = self.tz
        nt = tz.ctr[0]
        T4 = tz.tet[: 4 * nt].reshape(nt, 4)
        alive = (T4[:, 0] >= 0) & (T4 != tz.inf).all(axis=1)
        P = tz.P
        _, enc = _segments(P[: tz.n], tz.tet, tz.adj, nt, tz.inf, self.su, self.sv, self.kind, FACE, tz.region,
                           True, self.dirty, self.present, self.at)
        segs = np.flatnonzero(enc >= 0)
        segs = segs[[not self._sharp(self.edge_tri[self.se[k]], enc[k]) for k in segs]] if len(segs) else segs
        s4 = np.flatnonzero(tz.cons[: 4 * nt] >= 0)
        s4 = s4[alive[s4 >> 2] & (tz.region[s4 >> 2] > 0)]
        t, i = s4 >> 2, s4 & 3
        F = T4[t[:, None], FACE[i]]
        A, B, C = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
        cc = _circumcentre3(A, B, C)
        r2 = np.einsum("ij,ij->i", A - cc, A - cc)
        apex = T4[t, i]
        q = P[apex] - cc
        # only surface points count: an interior point never destroys a subfacet (protected insertion), and
        # splitting for it would chase the circumcentres of refinement down to the boundary
        bad = (np.einsum("ij,ij->i", q, q) < r2 * (1.0 - 1e-12)) & (self.kind[apex] >= 0)
        keep = np.array([not self._sharp(self.ft_items[self.ft_start[f]:self.ft_start[f + 1]].tolist(), x)
                         for f, x in zip(tz.cons[s4[bad]].tolist(), apex[bad].tolist())], dtype=bool)
        rows = np.column_stack([tz.cons[s4[bad]], np.sort(F[bad], axis=1)])[keep]
        rows = unique_rows(rows)[0] if len(rows) else rows.reshape(0, 4)
        return segs, rows

    def segment_keys(self):
        """Sorted keys min * (GHOST + 1) + max of the subsegments' ends (for protected insertion)."""
        k = np.int64(self.tz.inf + 1)
        return np.sort(np.minimum(self.su, self.sv) * k + np.maximum(self.su, self.sv))

    def _facets_of_point(self, x):
        if self.kind[x] == IN_FACET:
            return [int(self.ident[x])]
        if self.kind[x] == ON_EDGE:
            return self.edge_tri[self.ident[x]].tolist()
        return self.vt_items[self.vt_start[x]:self.vt_start[x + 1]].tolist()

    def _sharp(self, facets, x):
        """True when surface point x lies on a facet that meets one of ``facets`` (at a shared input vertex) at
        an angle below 90 degrees (normals more than 90 degrees apart): its encroachment is not split eagerly,
        which near small input angles would never end (recovery still makes the pieces present)."""
        for g in self._facets_of_point(x):
            for f in facets:
                if f != g and np.intersect1d(self.T[f], self.T[g]).size and self.unit[f] @ self.unit[g] < -1e-9:
                    return True
        return False

    def _named(self, rows):
        """The subsegments rows (facet, a, b, c) name for splitting (``facet_splits``' rule, or the row's own
        subsegment where c = -1), and the points to insert inside facets."""
        seg_rows = rows[rows[:, 3] < 0]
        rows = rows[rows[:, 3] >= 0]
        k = np.int64(self.tz.inf + 1)
        sk = np.minimum(self.su, self.sv) * k + np.maximum(self.su, self.sv)
        want = np.minimum(seg_rows[:, 1], seg_rows[:, 2]) * k + np.maximum(seg_rows[:, 1], seg_rows[:, 2])
        direct = np.flatnonzero(np.isin(sk, want))
        P = self.tz.P
        segs, inner, inner_f = self.facet_splits(rows[:, 0], P[rows[:, 1]], P[rows[:, 2]], P[rows[:, 3]])
        return np.unique(np.concatenate([segs, direct])), inner, inner_f

    def split_faces(self, rows, spare=None):
        """Split subfacets rows (facet, a, b, c) by ``facet_splits`` (a row with c = -1 names the subsegment
        (a, b) instead: it is split); returns the new points (not inserted) and how many subsegment splits were
        spared: ``spare`` (per row) leaves out a subsegment with an end at an acute input vertex (``acute``)
        that only spared rows name."""
        segs, inner, inner_f = self._named(rows)
        spared = 0
        if spare is not None and spare.any() and len(segs):
            at = ((self.su[segs] < self.n0) & self.acute[np.minimum(self.su[segs], self.n0 - 1)]) | (
                (self.sv[segs] < self.n0) & self.acute[np.minimum(self.sv[segs], self.n0 - 1)])
            if at.any():
                if not spare.all():
                    at &= ~np.isin(segs, self._named(rows[~spare])[0])
                spared = int(np.count_nonzero(at))
                segs = segs[~at]
        new = [self.split_subsegments(segs)]
        if len(inner):
            new.append(self.add_inside(inner, inner_f))
        return np.concatenate(new), spared

    def unencroach(self, max_rounds: int = MAX_ROUNDS):
        """Split encroached subsegments, then encroached subfacets, until none is (Shewchuk's order),
        recovering the boundary after each step.  Returns the points added."""
        added = 0
        for _ in range(max_rounds):
            segs, rows = self.encroached()
            if len(segs):
                new = self.split_subsegments(segs)
            elif len(rows):
                new, _ = self.split_faces(rows)
            else:
                return added
            added += len(new)
            self.insert(new)
            self.recover()
            self.classify()
        raise MeshError(f"Splitting encroached boundary pieces did not finish in {max_rounds} rounds.")

    # -- classification ----------------------------------------------------------------------
    def classify(self):
        """Region labels of the live tetrahedra (tz.region): 0 outside, -1 cavity, > 0 material region.  After
        the first call only the tetrahedra free insertion made since (region UNKNOWN) are flooded: the others
        keep their place, hence their region, and the marked faces bound the same regions again once the
        boundary is recovered (``_flood_unknown``; everything is flooded again when that cannot decide)."""
        tz = self.tz
        nt = tz.ctr[0]
        if self._classified and _flood_unknown(tz.tet, tz.adj, tz.cons, tz.region, self.flat, nt):
            return tz.region[:nt]
        self._classified = True
        comp, best_f, best_o = _flood(tz.P, tz.tet, tz.adj, tz.cons, nt, tz.inf, self.T_rep, self.flat)
        s = self.surface
        shell = self.shell_of[self.frep[np.maximum(best_f, 0)]]
        inside = np.where(s.volume[shell] > 0, best_o > 0, best_o < 0)
        par = s.parent[shell]
        outer = np.where(par >= 0, s.region_of_shell[np.maximum(par, 0)], 0)
        label = np.where(inside, s.region_of_shell[shell], outer)
        label[best_f < 0] = 0
        label[0] = 0
        alive = tz.tet[0: 4 * nt: 4] >= 0
        tz.region[:nt] = np.where(alive, np.where(comp >= 0, label[np.maximum(comp, 0)], 0), -9)
        return tz.region[:nt]

    # -- the result ----------------------------------------------------------------------------
    def material(self):
        """(tetrahedra (m, 4), their slots, region ids) of the material."""
        T, slots = self.tz.tetrahedra()
        reg = self.tz.region[slots]
        keep = reg > 0
        return T[keep], slots[keep], reg[keep]

    def boundary(self, slots=None):
        """The marked faces with material on exactly one side, outward from it: (triangles (k, 3), an input
        triangle of the facet each lies in).  ``slots``: the material's slots when known (``material()``)."""
        tz = self.tz
        if slots is None:
            _, slots, _ = self.material()
        s4 = (4 * slots[:, None] + np.arange(4)).ravel()
        f = tz.cons[s4]
        nb = tz.adj[s4] >> 2
        out = (tz.region[nb] <= 0) & (f >= 0)
        s4 = s4[out]
        t, i = s4 >> 2, s4 & 3
        tri = tz.tet.reshape(-1, 4)[t[:, None], FACE[i]]
        return tri, self.frep[f[out]]


def _entities(mesh: Mesh) -> np.ndarray:
    """The entity id of each triangle ``triangles_of`` makes (a polygon's fan triangles share its id)."""
    parts = []
    for b in mesh.cells:
        if b.dim != 2 or not len(b):
            continue
        k = b.data.shape[1]
        for _ in range(1, k - 1):
            parts.append(b.entity)
    out = np.concatenate(parts).astype(np.int64)
    assert len(out) == len(triangles_of(mesh))
    return out
