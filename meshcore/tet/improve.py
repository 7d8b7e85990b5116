"""Improvement of the poorest tetrahedra by re-coning small cavities around them (max-min dihedral angle).

    P, T, region, stats = improve_cavities(P, T, region, fixed, target=25.0)
    T, region, removed = coarsen(P, T, region, fixed, keep=20.0)     # node merging, same cones

A cavity C is a face-connected set of tetrahedra of one region; its boundary
B is the set of faces of C used once, oriented with C on their positive side
(``orient3d(a, b, c, x) > 0`` for x in C near the face).  For an apex x, the
cone {(a, b, c, x) : abc in B, x not in abc} tiles C exactly when all its
tetrahedra are positive (exact ``orient3d``): the cones' coverage at any
point is the winding number of B there (1 in C, 0 outside), and the faces
through x give zero-volume cones.  Its faces used once are B again, so the
rest of the mesh, the boundary and the faces between regions are unchanged.

The apex is a vertex of C (this covers the 2-3 and 3-2 flips and the
removal of an edge of any degree by a fan), or a new point placed by a
compass search maximising the cone's smallest dihedral angle (from inside
B's kernel, reached first by maximising the smallest signed distance to
B's planes).  A new point inside the ball of a free node replaces that node
(smoothing by the max-min objective); a new point in any other cavity is a
new interior node (it splits slivers whose four nodes are on the surface,
which no move of interior nodes can).  A change is made only when the
cavity's smallest dihedral angle grows by more than ``MARGIN`` degrees, so
the mesh's smallest angle never drops and the passes end.

Cavities tried, worst tetrahedron t first (below ``target`` degrees): t and
its face neighbours; the tetrahedra around each edge of t; the ball of each
node of t.  Nodes marked ``fixed`` (the boundary's, the region interfaces')
never move.

``coarsen`` removes free nodes: the ball of node v is re-coned from one of
its neighbours w when every new tetrahedron keeps ``keep`` degrees (raised
to the mesh's smallest angle); the new edges wx are at most |wv| + |vx|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..flat import sort3
from ..predicates import orient3d
from .slivers import min_dihedral, qualities

_JIT = dict(cache=True, nogil=True)
FACE = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)
EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
MARGIN = 1e-3      # degrees: the least gain of the cavity's smallest angle for a change
GAIN = 3.0         # degrees: the least gain for a new node
MAX_CAVITY = 60    # tetrahedra: larger cavities (balls of high degree) are not tried

# 26 unit directions of the compass search: the cube's faces, edges and corners
_D = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)],
              dtype=np.float64)
_D /= np.linalg.norm(_D, axis=1)[:, None]


@dataclass
class CavityStats:
    recones: int = 0      # cavities re-coned from one of their vertices (flips, edge removals)
    moves: int = 0        # free nodes moved (max-min smoothing)
    inserted: int = 0     # new interior nodes
    min_dihedral_before: float = 0.0
    min_dihedral_after: float = 0.0


@njit(**_JIT)
def _o3(P, a, b, c, d):
    return orient3d(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                    P[d, 0], P[d, 1], P[d, 2])


@njit(**_JIT)
def cone_min(P, F, x, floor=-np.inf):
    """The smallest dihedral angle (degrees) of the cone from node x over faces F (those through x skipped),
    or -1 when one of its tetrahedra is not positive (exact orient3d).  It may stop early with any value at
    most ``floor`` once the answer is known to be at most ``floor``."""
    lo = 180.0
    for i in range(F.shape[0]):
        a, b, c = F[i, 0], F[i, 1], F[i, 2]
        if a == x or b == x or c == x:
            continue
        if not _o3(P, a, b, c, x) > 0.0:
            return -1.0
        lo = min(lo, min_dihedral(P, a, b, c, x))
        if lo <= floor:
            return lo
    return lo


@njit(**_JIT)
def _height(P, F, x):
    """The smallest signed distance of x to the planes of F, over the mean edge (positive in B's kernel)."""
    lo = np.inf
    for i in range(F.shape[0]):
        a, b, c = F[i, 0], F[i, 1], F[i, 2]
        ux, uy, uz = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
        vx, vy, vz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        if ln == 0.0:
            continue
        # orient3d(a, b, c, x) > 0 on the side of -n
        d = -((P[x, 0] - P[a, 0]) * nx + (P[x, 1] - P[a, 1]) * ny + (P[x, 2] - P[a, 2]) * nz) / ln
        lo = min(lo, d)
    return lo


@njit(**_JIT)
def _objective(P, F, x, floor):
    q = cone_min(P, F, x, floor)
    if q >= 0.0:
        return q
    return -1000.0 + min(_height(P, F, x), 0.0)


@njit(**_JIT)
def climb(P, F, x, step, iters, D):
    """Compass search from P[x] (moved in place) maximising the cone's smallest dihedral angle; outside the
    kernel of F the objective is the smallest signed distance to F's planes (minus 1000), so the search enters
    the kernel first.  Returns the cone's smallest angle at the end (-1 when not in the kernel)."""
    best = _objective(P, F, x, -np.inf)
    x0, y0, z0 = P[x, 0], P[x, 1], P[x, 2]
    for _ in range(iters):
        bx, by, bz, bv = x0, y0, z0, best
        for d in range(D.shape[0]):
            P[x, 0], P[x, 1], P[x, 2] = x0 + step * D[d, 0], y0 + step * D[d, 1], z0 + step * D[d, 2]
            v = _objective(P, F, x, bv)
            if v > bv:
                bx, by, bz, bv = P[x, 0], P[x, 1], P[x, 2], v
        if bv > best:
            x0, y0, z0, best = bx, by, bz, bv
        else:
            step *= 0.5
            if step < 1e-4:
                break
    P[x, 0], P[x, 1], P[x, 2] = x0, y0, z0
    return cone_min(P, F, x)


@njit(**_JIT)
def _cavity_faces(T, cav):
    """The faces of the tetrahedra ``cav`` (rows of T, VTK-positive) used once, with the cavity on their
    positive side."""
    k = cav.shape[0]
    F = np.empty((4 * k, 3), dtype=np.int64)
    S = np.empty((4 * k, 3), dtype=np.int64)
    for r in range(k):
        t = cav[r]
        for i in range(4):
            x, y, z = T[t, FACE[i, 0]], T[t, FACE[i, 1]], T[t, FACE[i, 2]]
            F[4 * r + i, 0], F[4 * r + i, 1], F[4 * r + i, 2] = x, y, z
            x, y, z = sort3(x, y, z)
            S[4 * r + i, 0], S[4 * r + i, 1], S[4 * r + i, 2] = x, y, z
    once = np.ones(4 * k, dtype=np.bool_)
    for i in range(4 * k):
        if not once[i]:
            continue
        for j in range(i + 1, 4 * k):
            if S[i, 0] == S[j, 0] and S[i, 1] == S[j, 1] and S[i, 2] == S[j, 2]:
                once[i] = False
                once[j] = False
                break
    return F[once]


@njit(**_JIT)
def _best(P, T, cav, free, insert, x, D, old, margin, gain):
    """The best re-coning of cavity ``cav``: (smallest angle, kind, apex, boundary faces); kind 0 none, 1 from
    a vertex of the cavity, 2 from the new point P[x] (placed by ``climb``, from the free node ``free`` when
    it is >= 0: then the cavity is its ball, else from the centroid of the cavity's vertices)."""
    F = _cavity_faces(T, cav)
    verts = np.unique(F)
    best = old + margin
    kind = 0
    apex = -1
    for v in verts:
        if v == free:
            continue
        s = cone_min(P, F, v, best)
        if s > best:
            best, kind, apex = s, 1, v
    if free >= 0 or insert:
        h = 0.0
        for i in range(F.shape[0]):
            a, b = F[i, 0], F[i, 1]
            h += np.sqrt((P[a, 0] - P[b, 0]) ** 2 + (P[a, 1] - P[b, 1]) ** 2 + (P[a, 2] - P[b, 2]) ** 2)
        h /= F.shape[0]
        if free >= 0:
            P[x, 0], P[x, 1], P[x, 2] = P[free, 0], P[free, 1], P[free, 2]
        else:
            P[x, 0] = P[x, 1] = P[x, 2] = 0.0
            for v in verts:
                P[x, 0] += P[v, 0] / verts.shape[0]
                P[x, 1] += P[v, 1] / verts.shape[0]
                P[x, 2] += P[v, 2] / verts.shape[0]
        s = climb(P, F, x, 0.15 * h, 80, D)
        if s > best + (0.0 if free >= 0 else gain):  # a new node must earn its place
            best, kind, apex = s, 2, x
    return best, kind, apex, F


def _face_keys(tet):
    """The sorted vertex triples of a tetrahedron's four faces."""
    a, b, c, d = sorted(tet)
    return (a, b, c), (a, b, d), (a, c, d), (b, c, d)


class _Mesh:
    """Tetrahedra with their faces and nodes' incidences, kept up to date through re-conings."""

    def __init__(self, P, T, reg, fixed):
        n = len(P)
        self.P = np.zeros((max(2 * n, n + 1024), 3))
        self.P[:n] = P
        self.n = n
        self.fixed = np.zeros(len(self.P), dtype=np.bool_)
        self.fixed[:n] = fixed
        self.T = [tuple(int(v) for v in t) for t in T]
        self.Ta = np.zeros((2 * len(T) + 64, 4), dtype=np.int64)  # the same rows, for the kernels
        self.Ta[: len(T)] = T
        self.reg = [int(r) for r in reg]
        self.alive = [True] * len(T)
        self.q = list(qualities(self.P, np.asarray(T, dtype=np.int64)))
        self.faces = {}
        self.at = [set() for _ in range(len(self.P))]
        # the same as _link for every tetrahedron, in bulk
        S = np.sort(T[:, FACE].reshape(-1, 3), axis=1).tolist()
        owner = np.repeat(np.arange(len(T)), 4).tolist()
        for k, t in zip(map(tuple, S), owner):
            lst = self.faces.get(k)
            if lst is None:
                self.faces[k] = [t]
            else:
                lst.append(t)
        V = T.ravel().tolist()
        for v, t in zip(V, owner):
            self.at[v].add(t)

    def _link(self, t):
        tet = self.T[t]
        for v in tet:
            self.at[v].add(t)
        for k in _face_keys(tet):
            self.faces.setdefault(k, []).append(t)

    def _unlink(self, t):
        tet = self.T[t]
        for v in tet:
            self.at[v].discard(t)
        for k in _face_keys(tet):
            lst = self.faces[k]
            lst.remove(t)
            if not lst:
                del self.faces[k]

    def neighbours(self, t):
        tet = self.T[t]
        out = []
        for k in _face_keys(tet):
            for u in self.faces[k]:
                if u != t:
                    out.append(u)
        return out

    def new_point(self):
        if self.n + 2 >= len(self.P):
            self.P = np.vstack([self.P, np.zeros((len(self.P), 3))])
            self.fixed = np.concatenate([self.fixed, np.zeros(len(self.fixed), dtype=np.bool_)])
            self.at += [set() for _ in range(len(self.P) - len(self.at))]
        return self.n

    def replace(self, cav, F, x):
        """Cavity ``cav`` becomes the cone from node x over its boundary F."""
        r = self.reg[cav[0]]
        for t in cav:
            self._unlink(t)
            self.alive[t] = False
        made = []
        for a, b, c in F:
            if x in (a, b, c):
                continue
            t = len(self.T)
            self.T.append((int(b), int(a), int(c), int(x)))  # orient3d(a, b, c, x) > 0: VTK-positive
            if t >= len(self.Ta):
                self.Ta = np.vstack([self.Ta, np.zeros_like(self.Ta)])
            self.Ta[t] = self.T[t]
            self.reg.append(r)
            self.alive.append(True)
            self.q.append(float(min_dihedral(self.P, b, a, c, x)))
            self._link(t)
            made.append(t)
        return made


def _try(m, cav, free_node, stats, insert):
    """Re-cone cavity ``cav`` when that raises its smallest angle: from its best vertex, or from a new point
    (which replaces ``free_node`` when given: its ball is the cavity).  Returns the new tetrahedra or None."""
    if len(cav) > MAX_CAVITY or len({m.reg[t] for t in cav}) > 1:
        return None
    old = min(m.q[t] for t in cav)
    x = m.new_point()
    free = -1 if free_node is None else free_node
    _, kind, v, F = _best(m.P, m.Ta, np.array(cav, dtype=np.int64), free, insert, x, _D, old, MARGIN, GAIN)
    if kind == 0:
        return None
    if kind == 2:
        if free >= 0:
            m.P[free] = m.P[x]
            v = free
            stats.moves += 1
        else:
            m.n += 1
            stats.inserted += 1
    else:
        stats.recones += 1
    return m.replace(cav, F, v)


def improve_cavities(P, T, region, fixed, target: float = 25.0, insert_below: float = 15.0, passes: int = 3):
    """Re-cone cavities around the tetrahedra below ``target`` degrees (see the module).  ``P`` (n, 3), ``T``
    VTK-positive, ``region`` per tetrahedron, ``fixed`` per node (True: never moves).  Returns
    (P, T, region, CavityStats); new nodes come after the old ones, and interior nodes a re-coning removed stay
    in P, used by no tetrahedron (the caller compacts)."""
    T = np.asarray(T, dtype=np.int64)
    m = _Mesh(np.asarray(P, dtype=np.float64), T, region, np.asarray(fixed, dtype=np.bool_))
    st = CavityStats(min_dihedral_before=float(min(m.q)) if m.q else 0.0)
    p = 0
    while p < 2 * passes:
        # first without new nodes, then with them where the tetrahedra are still below insert_below
        insert = p >= passes
        p += 1
        lim = insert_below if insert else target
        work = sorted((q, t) for t, q in enumerate(m.q) if q < lim and m.alive[t])
        changed = 0
        for _, t in work:
            if not m.alive[t]:
                continue
            tet = m.T[t]
            cavities = [([t] + m.neighbours(t), None)]
            for i, j in EDGES:
                a, b = tet[i], tet[j]
                cavities.append((sorted(m.at[a] & m.at[b]), None))
            for v in tet:
                cavities.append((sorted(m.at[v]), None if m.fixed[v] else v))
            for cav, free in cavities:
                if not m.alive[t]:
                    break
                if _try(m, cav, free, st, insert) is not None:
                    changed += 1
        if not changed:
            if insert:
                break
            p = passes
    live = np.flatnonzero(m.alive)
    T2 = np.array([m.T[t] for t in live], dtype=np.int64).reshape(-1, 4)
    reg2 = np.array([m.reg[t] for t in live], dtype=np.int64)
    q = np.array([m.q[t] for t in live])
    st.min_dihedral_after = float(q.min()) if len(q) else 0.0
    return m.P[: m.n].copy(), T2, reg2, st


def coarsen(P, T, region, fixed, keep: float = 20.0, passes: int = 2):
    """Remove free nodes by re-coning their ball from a neighbour when every new tetrahedron keeps ``keep``
    degrees (``keep`` is raised to the mesh's smallest angle, so that never drops).  Returns (T, region, removed); P is not changed
    (the removed nodes stay, used by no tetrahedron)."""
    T = np.asarray(T, dtype=np.int64)
    m = _Mesh(np.asarray(P, dtype=np.float64), T, region, np.asarray(fixed, dtype=np.bool_))
    removed = 0
    keep = max(keep, float(min(m.q)) if m.q else 0.0)
    for _ in range(passes):
        done = 0
        for v in range(len(P)):
            if m.fixed[v] or not m.at[v]:
                continue
            cav = sorted(m.at[v])
            if len(cav) > MAX_CAVITY or len({m.reg[t] for t in cav}) > 1:
                continue
            F = _cavity_faces(m.Ta, np.array(cav, dtype=np.int64))
            best = keep
            apex = -1
            for w in np.unique(F):
                s = cone_min(m.P, F, w, best)
                if s > best:
                    best, apex = s, int(w)
            if apex >= 0:
                m.replace(cav, F, apex)
                done += 1
        removed += done
        if not done:
            break
    live = np.flatnonzero(m.alive)
    return (np.array([m.T[t] for t in live], dtype=np.int64).reshape(-1, 4),
            np.array([m.reg[t] for t in live], dtype=np.int64), removed)
