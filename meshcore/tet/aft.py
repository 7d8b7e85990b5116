"""The 3D advancing-front tetrahedral mesher: tetrahedra grown inwards from the input surface's triangles.

    mesh, report = advancing_front(surface_mesh, size=None, progress=None, improve=True)

Method (R. Löhner and P. Parikh 1988, J. Peraire et al. 1987; docs/tet_aft.md):

1. front: the input triangles, each oriented with the material on its
   positive side (``ClosedSurface``'s nesting decides which side that is, so
   cavities and nested solids work whichever way their shells face), in a
   hash of faces and a background grid of faces and points (``tet.front``);
2. advance (the numba kernel ``front.advance``): the smallest face first,
   the optimal point at distance h from its corners, front points near it as
   candidates, each tetrahedron accepted only when it is positive and meets
   every front face near it in exactly their shared vertices (exact
   ``orient3d``; see ``tet.front``), heights reduced when nothing fits;
3. close: when faces are left that no candidate fits (Schönhardt-like
   pockets), each pocket (the remaining front split into connected parts,
   nested parts kept together) is closed by the Delaunay tetrahedralisation
   of its vertices when that has all its faces (``tet.delaunay``; the
   tetrahedra on the pocket's side), else by the cone from one of its
   vertices or from a new node that sees every other face strictly (exact
   ``orient3d``: the cone tiles the pocket); a small pocket the front left
   is tried again after cutting off its ears (tetrahedra on three of its
   faces, inside it by the exact contact test) and grown by the ball of
   one of its vertices (a node the front made is then placed anew: one on
   a plane of its neighbours leaves a fold no tetrahedron fills); a pocket with two
   faces folded nearly flat onto each other takes back the tetrahedra behind the fold
   (after ``FOLD_ROUND`` reopenings); a pocket none closes grows by
   the tetrahedra at its vertices, is tried again, then the front runs again
   on it, up to ``GROW_ROUNDS`` times, then a MeshError;
4. improve: ``tet.slivers.improve`` (flips and smoothing by the smallest
   dihedral angle), ``tet.improve.improve_cavities`` (small cavities around
   the worst tetrahedra re-coned from a vertex, a max-min moved node or a
   new interior node: this splits slivers whose four nodes are on the
   surface), ``tet.slivers.improve`` again; input nodes never move.

Size: ``size=None`` grades from the surface: at each input vertex the mean
length of its edges, growing away from the surface by ``GRADE`` per unit of
distance; a number is a uniform target edge length.  The front keeps each
face's own scale within a factor (0.7 to 1.6 of its mean edge), so the first
layers follow the input's discretisation.

Guarantee: the boundary is the input surface exactly (the input triangles
are the boundary triangles, no Steiner point on the surface), every
tetrahedron is positive by exact ``orient3d``, each interior face is shared
by exactly two tetrahedra and the faces used once are exactly the input
triangles, facing out of the material; so the volume is the input's.  The
result is certified before it is returned (a failed certificate is a
MeshError, never a wrong mesh).  The layout is ``tet.mesher``'s: a tetra
block whose entity is the material region, a triangle block whose entity is
the input triangle's entity (else its shell's number plus one), nodes
classified (2, face entity) on the boundary and (3, region) inside.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..errors import MeshError
from ..mesh import CellBlock, Mesh
from ..progress import Progress
from . import front as fr
from .surface import ClosedSurface, closed_surface

GRADE = 0.25          # growth of the automatic size per unit distance from the surface
FOLD_ROUND = 10       # reopenings after which a pocket's flat folds take back the tetrahedra behind them (a last resort)
GROW_ROUNDS = 10      # times a pocket may grow by a layer of tetrahedra before the mesher gives up
BALL_ETA = 0.1        # the flattest tetrahedron (mean ratio) of a pocket closed after growing by a vertex's ball,
#                       below which reopening (the front redoing the region) is preferred; ETA_FLAT as a last resort
BALL_FACES = 24       # pockets of more faces are not grown by a vertex's ball (reopened and redone by the front)
COARSEN_KEEP = 20.0   # degrees: with the graded size, inner nodes are removed while every tetrahedron keeps this
BUDGET = 20_000       # front steps between progress reports
MAX_POINTS = 2_000_000  # nodes in all: the int64 keys (x n + y) n + z of the face hash and certificate need fewer
FACE = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)  # each with its tet on the + side


@dataclass
class AFTReport:
    """What ``advancing_front`` did."""

    input_vertices: int
    input_triangles: int
    tetrahedra: int
    boundary_triangles: int
    nodes: int
    interior_points: int
    front_tetrahedra: int       # made by the advancing front
    stuck_faces: int            # front faces left when the front first stopped (0: it closed by itself)
    star_pockets: int           # pockets closed by one inner node
    vertex_pockets: int         # pockets closed by the cone from one of their vertices
    flat_folds: int             # flat folds of a pocket reopened by the two tetrahedra behind them
    delaunay_pockets: int       # pockets closed by the Delaunay tetrahedralisation of their vertices
    grown_layers: int           # layers of tetrahedra taken back to reopen pockets
    size: str
    min_dihedral_before: float
    min_dihedral: float
    max_dihedral: float
    flips23: int
    flips32: int
    moves: int
    recones: int = 0            # cavities re-coned from one of their vertices (tet.improve)
    max_min_moves: int = 0      # nodes moved to maximise their ball's smallest dihedral angle (tet.improve)
    inserted: int = 0           # interior nodes added to split slivers (tet.improve)
    removed: int = 0            # interior nodes removed by tet.improve.coarsen (graded size only)
    ball_pockets: int = 0       # pockets closed after growing by the tetrahedra at one of their vertices
    ear_pockets: int = 0        # pockets closed after cutting off their ears (tetrahedra on three pocket faces)
    times: dict = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        return float(sum(self.times.values()))

    def summary(self) -> list:
        closed = ("the front closed by itself" if not self.stuck_faces else
                  f"{self.stuck_faces:,} faces were left to close: {self.star_pockets} pocket(s) by one inner node, "
                  f"{self.vertex_pockets} by the cone from one of their vertices, "
                  f"{self.ear_pockets} after cutting ears, {self.ball_pockets} once grown by a vertex's ball, "
                  f"{self.delaunay_pockets} by Delaunay, after {self.grown_layers} layer(s) taken back")
        return [
            f"Advancing front: {self.tetrahedra:,} tetrahedra, {self.nodes:,} nodes, {self.boundary_triangles:,} "
            f"boundary triangles in {self.seconds:.2f} s.",
            f"Input {self.input_vertices:,} vertices and {self.input_triangles:,} triangles (kept as the boundary); "
            f"{self.interior_points:,} points inside; size {self.size}.",
            f"{self.front_tetrahedra:,} tetrahedra from the front; {closed}.",
            f"Dihedral angles {self.min_dihedral:.2f} to {self.max_dihedral:.2f} degrees (smallest "
            f"{self.min_dihedral_before:.2f} before {self.flips23:,} 2-3 flips, {self.flips32:,} 3-2 flips and "
            f"{self.moves:,} node moves; {self.recones:,} cavities re-coned, {self.max_min_moves:,} max-min moves, "
            f"{self.inserted:,} nodes inserted, {self.removed:,} removed).",
        ]


# -- the state of the front: flat arrays the kernel works on ---------------------------------------------

class _Front:
    def __init__(self, P0, faces, hsz, origin, g, dims, max_points):
        n0, m = len(P0), len(faces)
        self.origin, self.g, self.dims, self.hsz = origin, g, dims, hsz
        self.max_points = max_points
        cap = max(4 * m, 4096)
        self.P = np.zeros((max(2 * n0, 4096), 3))
        self.P[:n0] = P0
        self.npts = n0
        self.F = np.zeros((cap, 3), dtype=np.int64)
        self.F[:m] = faces
        self.nf = m
        self.falive = np.zeros(cap, dtype=np.bool_)
        self.falive[:m] = True
        self.fails = np.zeros(cap, dtype=np.int64)
        self.T = np.zeros((cap, 4), dtype=np.int64)
        self.nt = 0
        ncell = int(np.prod(dims))
        self.head = np.zeros(ncell, dtype=np.int64)
        self.phead = np.zeros(ncell, dtype=np.int64)
        self.eitem = np.zeros(8 * cap, dtype=np.int64)
        self.enext = np.zeros(8 * cap, dtype=np.int64)
        self.pnext = np.zeros(len(self.P), dtype=np.int64)
        self.fcount = np.zeros(len(self.P), dtype=np.int64)
        np.add.at(self.fcount, faces.ravel(), 1)
        self.stats = np.zeros(4, dtype=np.int64)

    def _grow(self, name, fill=0, cap=None):
        a = getattr(self, name)
        n = 2 * len(a) if cap is None else max(len(a) + 1, min(2 * len(a), cap))
        b = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
        b[: len(a)] = a
        setattr(self, name, b)

    def grow(self):
        if self.npts + 2 >= len(self.P):
            # the face hash keys (x n + y) n + z need n = rows of P below about two million
            for name in ("P", "pnext", "fcount"):
                self._grow(name, cap=self.max_points + 1024)
        if self.nf + 4 >= len(self.F):
            for name in ("F", "falive", "fails"):
                self._grow(name)
        if self.nt + 2 >= len(self.T):
            self._grow("T")
        self.eitem = np.zeros(2 * len(self.eitem), dtype=np.int64)  # rebuilt by the kernel at each call
        self.enext = np.zeros(len(self.eitem), dtype=np.int64)

    def run(self, progress, lo, hi, expected):
        made = 0
        while True:
            status, self.npts, self.nf, self.nt, mt, _ = fr.advance(
                self.P, self.npts, self.F, self.nf, self.falive, self.fails, self.T, self.nt, self.hsz,
                self.origin, self.g, self.dims, self.head, self.enext, self.eitem, self.phead, self.pnext,
                self.fcount, BUDGET, self.max_points, self.stats)
            made += mt
            if status == fr.ROOM:
                self.grow()
            elif status == fr.PAUSE:
                progress.update("advancing front", lo + (hi - lo) * min(0.99, self.nt / max(expected, 1)))
            else:
                return status, made

    def faces(self):
        return self.F[: self.nf][self.falive[: self.nf]]

    def reset(self, faces, T):
        """The front becomes ``faces`` and the tetrahedra ``T`` (after pockets were closed or reopened)."""
        while len(faces) + 4 >= len(self.F):
            for name in ("F", "falive", "fails"):
                self._grow(name)
        while len(T) + 2 >= len(self.T):
            self._grow("T")
        self.F[: len(faces)] = faces
        self.nf = len(faces)
        self.falive[:] = False
        self.falive[: len(faces)] = True
        self.fails[:] = 0
        self.T[: len(T)] = T
        self.nt = len(T)
        self.fcount[:] = 0
        np.add.at(self.fcount, faces.ravel(), 1)


# -- closing the pockets the front leaves ------------------------------------------------------------------

def _edge_components(faces):
    """Face groups connected through shared edges."""
    from ..validity import _components

    m = len(faces)
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, key = np.unique(e, axis=0, return_inverse=True)
    key = key.ravel()
    owner = np.tile(np.arange(m), 3)
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    root = _components(owner[order[same]], owner[order[same + 1]], m)
    return [np.flatnonzero(root == r) for r in np.unique(root)]


def _pockets(P, faces):
    """The remaining front in pockets: edge-connected parts, joined when one lies inside another."""
    from ..validity import _components
    from .surface import winding_number

    parts = _edge_components(faces)
    k = len(parts)
    if k == 1:
        return parts
    probe = P[np.array([faces[p[0], 0] for p in parts])]
    u, v = [], []
    for j, p in enumerate(parts):
        w = winding_number(P, faces[p], probe)
        for i in np.flatnonzero(np.abs(w) > 0.5):
            if i != j:
                u.append(i)
                v.append(j)
    root = _components(np.array(u, dtype=np.int64), np.array(v, dtype=np.int64), k)
    return [np.concatenate([parts[i] for i in np.flatnonzero(root == r)]) for r in np.unique(root)]


@njit(cache=True, nogil=True)
def _climb(N, off, x0, h, rounds):
    """``_star_point``'s climb: from x0, steps along the soft-minimum-weighted mean of the unit normals N (the
    faces' planes N.x = off), the temperature and the step falling geometrically; returns (the point with the
    largest smallest signed distance met, that distance)."""
    x = x0.copy()
    best = x0.copy()
    best_m = -np.inf
    d = np.empty(N.shape[0])
    for it in range(rounds):
        m = np.inf
        for i in range(N.shape[0]):
            d[i] = N[i, 0] * x[0] + N[i, 1] * x[1] + N[i, 2] * x[2] - off[i]
            m = min(m, d[i])
        if m > best_m:
            best[:] = x
            best_m = m
        tau = h * 0.1 * 0.98 ** it
        gx, gy, gz, ws = 0.0, 0.0, 0.0, 0.0
        for i in range(N.shape[0]):
            w = np.exp(-(d[i] - m) / tau)
            ws += w
            gx += w * N[i, 0]
            gy += w * N[i, 1]
            gz += w * N[i, 2]
        s = 0.2 * h * 0.99 ** it / ws
        x[0] += s * gx
        x[1] += s * gy
        x[2] += s * gz
    return best, best_m


def _star_point(P, faces):
    """A point strictly on the positive side of every face (found in floats, checked exactly), or None.

    It climbs the smallest distance to the faces' planes, smoothed (a soft minimum whose temperature falls),
    from the vertices' centroid: the centre of the pocket's kernel when it has one."""
    A, B, C = P[faces[:, 0]], P[faces[:, 1]], P[faces[:, 2]]
    N = -np.cross(B - A, C - A)  # orient3d(a, b, c, x) > 0 on the side of -N
    N /= np.linalg.norm(N, axis=1)[:, None]
    off = np.einsum("ij,ij->i", N, A)
    x = P[np.unique(faces)].mean(axis=0)
    h = float(np.linalg.norm(B - A, axis=1).mean())
    best, best_m = _climb(np.ascontiguousarray(N), off, x, h, 300)
    if best_m <= 0.0:
        return None
    Q = np.vstack([P, best[None]])
    return best if fr.sees_all(Q, faces, len(P)) else None


def _vertex_cone(P, faces):
    """Tetrahedra (VTK order) of the cone from the pocket vertex that sees every pocket face not through it
    strictly (exact orient3d), the one whose cone's smallest dihedral angle is largest; else None.  The cone
    tiles the pocket: its coverage at any point is the faces' winding number there, the faces through the
    vertex giving flat cones."""
    from .improve import cone_min

    best, apex = 0.0, -1
    for v in np.unique(faces):
        q = cone_min(P, faces, v)
        if q > best:
            best, apex = q, v
    if apex < 0:
        return None
    f = faces[~(faces == apex).any(axis=1)]
    T = np.column_stack([f[:, 1], f[:, 0], f[:, 2], np.full(len(f), apex)])
    return T if _mean_ratio(P, T).min() >= fr.ETA_FLAT else None


def _open_flat_fold(P, faces, T, dead):
    """Two pocket faces (x, y, u), (y, x, w) folded nearly flat onto each other (the sliver xyuw on the pocket's
    side, mean ratio below 0.05: only a flat tetrahedron would fill it) reopen by the tetrahedra behind them:
    the pocket becomes its union with those two.  Returns (faces, their rows in T) or None."""
    o3 = fr._o3
    at = {}
    for i, (a, b, c) in enumerate(faces.tolist()):
        for x, y, z in ((a, b, c), (b, c, a), (c, a, b)):
            at[(x, y)] = (i, z)
    for (x, y), (i, u) in at.items():
        if (y, x) not in at:
            continue
        j, w = at[(y, x)]
        if j <= i or not o3(P, x, y, u, w) > 0.0 or _mean_ratio(P, np.array([[x, y, u, w]]))[0] >= 0.05:
            continue
        rows = []
        for a, b, c in ((x, y, u), (y, x, w)):
            hit = np.flatnonzero((T == a).any(axis=1) & (T == b).any(axis=1) & (T == c).any(axis=1) & ~dead)
            if len(hit) == 1 and int(hit[0]) not in rows:
                rows.append(int(hit[0]))
        if not rows:
            continue
        return _grown(P, faces, T[rows]), rows
    return None


def _grown(P, faces, tets):
    """The faces of the region ``faces`` bound (a closed front, the region on their positive side) joined with the
    tetrahedra ``tets`` (VTK order) behind some of them: the faces used once of both, each as it was oriented."""
    allf = np.concatenate([faces, tets[:, FACE].reshape(-1, 3)])
    key = np.sort(allf, axis=1)
    n = np.int64(len(P) + 1)
    k = (key[:, 0] * n + key[:, 1]) * n + key[:, 2]
    _, inv, cnt = np.unique(k, return_inverse=True, return_counts=True)
    return allf[cnt[inv.ravel()] == 1]


def _ball_pocket(P, faces, T, dead, floor, n0, inputs=True):
    """A pocket none closes as it is, closed once grown by the ball of one of its vertices v (the tetrahedra at v
    not yet taken back, rows of T): the grown cavity is closed by the cone from one of its vertices or from a point
    that sees each of its faces strictly.  Both tile it (the winding-number argument of ``_vertex_cone``).  When v
    is a node the front made, its faces through v cancel and the point is v placed anew: a node the front put on a
    plane of nearby nodes (a fold only a flat tetrahedron fills) moves off it; an input vertex stays, its ball
    giving the cavity room (with ``inputs`` False by a vertex cone only: a kernel search at each input vertex
    costs more than a first reopening saves).  The vertices are tried newest first (the front's nodes, index n0
    or more, before the input's), a vertex cone before a kernel point; the first whose flattest tetrahedron has
    a mean ratio above ``floor`` is returned as (tetrahedra, new point or None, rows of T taken back); else None."""
    for v in np.unique(faces)[::-1]:
        rows = np.flatnonzero((T == v).any(axis=1) & ~dead)
        if not len(rows):
            continue
        cav = _grown(P, faces, T[rows])
        V = _vertex_cone(P, cav)
        if V is not None and _mean_ratio(P, V).min() > floor:
            return V, None, rows
        x = _star_point(P, cav) if v >= n0 or inputs else None
        if x is not None:
            cone = np.column_stack([cav[:, 1], cav[:, 0], cav[:, 2], np.full(len(cav), len(P))])
            if _mean_ratio(np.vstack([P, x[None]]), cone).min() > floor:
                return cone, x, rows
    return None


def _ear_pocket(P, faces, floor):
    """A pocket closed after cutting off its ears: a vertex v on exactly three pocket faces, whose tetrahedron K
    with its three neighbours is positive (exact orient3d), not flatter than ``floor`` (mean ratio) and meets
    every other pocket face properly (``front.proper``: exactly in their shared vertices), lies in the pocket;
    cutting it leaves the pocket minus K.  Ears are cut while there are any, then what is left is closed by the
    cone from one of its vertices or from a point that sees each face strictly.  Returns (tetrahedra, new point
    or None) or None."""
    buf = (np.empty(7, np.int64), np.empty(7, np.bool_), np.empty(7, np.bool_), np.empty(3, np.int64),
           np.empty(7, np.int64))
    ears = []
    cut = True
    while cut and len(faces) > 4:
        cut = False
        deg = np.bincount(faces.ravel())
        for v in np.flatnonzero(deg == 3):
            at = (faces == v).any(axis=1)
            f = faces[np.flatnonzero(at)[0]]
            ring = np.unique(faces[at])
            ring = ring[ring != v]
            if len(ring) != 3:
                continue
            w = ring[~np.isin(ring, f)][0]
            K = np.array([[f[1], f[0], f[2], w]])  # f's tetrahedron on its positive side, VTK order
            if fr.all_positive(P, K) or _mean_ratio(P, K)[0] < floor:
                continue
            opp = K[0, FACE[[i for i in range(4) if K[0, i] == v][0]]]  # K's face away from v, K on its + side
            rest = faces[~at]
            if any(set(g.tolist()) == set(opp.tolist()) or not fr.proper(P, K[0], g, *buf, fr.TRIPLES)
                   for g in rest):
                continue
            ears.append(K)
            faces = np.concatenate([rest, opp[None, ::-1]])  # the rest of the pocket is on its other side
            cut = True
            break
    if not ears:
        return None
    V = _vertex_cone(P, faces)
    if V is not None and _mean_ratio(P, V).min() >= floor:
        return np.concatenate(ears + [V]), None
    x = _star_point(P, faces)
    if x is not None:
        cone = np.column_stack([faces[:, 1], faces[:, 0], faces[:, 2], np.full(len(faces), len(P))])
        if _mean_ratio(np.vstack([P, x[None]]), cone).min() >= floor:
            return np.concatenate(ears + [cone]), x
    return None


def _delaunay_pocket(P, faces):
    """Tetrahedra (VTK order, ids into P) of the Delaunay tetrahedralisation of the pocket's vertices on the
    pocket's side of its faces, when every pocket face is a face of it; else None.  (The cavity fill of
    ``tet.constrained``, on the pocket's own vertices.)"""
    from .constrained import _delaunay_fill

    return _delaunay_fill(P, faces, np.unique(faces))[0]


def _mean_ratio(P, T):
    """12 (3 V)^(2/3) / (sum of squared edge lengths) of each tetrahedron: 1 regular, 0 flat."""
    a, b, c, d = (P[T[:, i]] for i in range(4))
    v = np.abs(np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)) / 6.0
    s = sum(np.einsum("ij,ij->i", x - y, x - y) for x, y in ((a, b), (a, c), (a, d), (b, c), (b, d), (c, d)))
    return 12.0 * (3.0 * v) ** (2.0 / 3.0) / np.maximum(s, 1e-300)


def _oriented_keys(tris, n):
    """A key of each oriented triangle: its rotation starting at the smallest vertex."""
    r = np.argmin(tris, axis=1)
    rot = np.stack([tris[np.arange(len(tris)), (r + k) % 3] for k in range(3)], axis=1)
    return (rot[:, 0] * n + rot[:, 1]) * n + rot[:, 2]


def _reopen(fs, P, faces, T, vertices):
    """Take back the tetrahedra at ``vertices``: the front becomes the boundary of the pockets and those."""
    hit = np.isin(T, vertices).any(axis=1)
    return _grown(P, faces, T[hit]), T[~hit], int(hit.sum())


# -- the mesher ------------------------------------------------------------------------------------------------

def _size_field(P0, T, E_len, size, lo, hi):
    """The background grid (origin, cell, dims) and the target size at each cell."""
    med = float(np.median(E_len))
    if size is not None:
        size = float(size)
        if not (np.isfinite(size) and size > 0):
            raise MeshError("The size must be a positive number.")
    g = med if size is None else min(size, med)
    ext = (hi - lo) + 2 * g
    g = max(g, float((np.prod(ext) / 2.0e6) ** (1.0 / 3.0)))  # at most about two million cells
    origin = lo - g
    dims = (np.floor((hi - lo + 2 * g) / g).astype(np.int64) + 1)
    if size is not None:
        return origin, g, dims, np.full(int(np.prod(dims)), size), f"{size:.4g} (uniform)"
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    L = np.linalg.norm(P0[e[:, 0]] - P0[e[:, 1]], axis=1)
    hv = np.bincount(e.ravel(), np.repeat(L, 2), minlength=len(P0)) / np.maximum(
        np.bincount(e.ravel(), minlength=len(P0)), 1)
    hsz = fr.size_grid(origin, g, dims, P0, hv, GRADE, float(np.linalg.norm(hi - lo)))
    return origin, g, dims, hsz, f"graded from the surface ({hv.min():.4g} to {hv.max():.4g} on it, growth {GRADE})"


def _compact(P, T, n0):
    """Drop the nodes past the input's that no tetrahedron uses (the input's come first, in their order)."""
    keep = np.zeros(len(P), dtype=np.bool_)
    keep[T.ravel()] = True
    keep[:n0] = True
    ren = np.cumsum(keep) - 1
    return np.ascontiguousarray(P[keep]), ren[T]


def _entities(mesh):
    parts = []
    for b in mesh.cells:
        if b.dim != 2 or not len(b):
            continue
        parts += [b.entity] * (b.data.shape[1] - 2)
    return np.concatenate(parts).astype(np.int64)


def certify(P, T, boundary):
    """MeshError unless T (VTK order) is positive by exact orient3d, conforming, and its faces used once are
    exactly ``boundary`` as oriented (material on their positive side)."""
    if fr.all_positive(P, T):
        raise MeshError("Internal error: the advancing front made a tetrahedron that is not positive.")
    faces = T[:, FACE].reshape(-1, 3)
    n = np.int64(len(P) + 1)
    s = np.sort(faces, axis=1)
    k = (s[:, 0] * n + s[:, 1]) * n + s[:, 2]
    u, inv, cnt = np.unique(k, return_inverse=True, return_counts=True)
    if cnt.max(initial=0) > 2:
        raise MeshError("Internal error: the advancing front left a face shared by three tetrahedra.")
    once = faces[cnt[inv.ravel()] == 1]
    if len(once) != len(boundary) or not np.array_equal(np.sort(_oriented_keys(once, n)),
                                                        np.sort(_oriented_keys(boundary, n))):
        raise MeshError("Internal error: the advancing front's boundary is not the input surface.")


def advancing_front(surface_mesh: Mesh, size=None, progress=None, improve: bool = True,
                    surface: ClosedSurface | None = None, max_points: int = 5_000_000):
    """Tetrahedral mesh of the solid a closed triangle surface bounds, grown from its triangles; see the module.

    - ``size``: None (graded from the surface's edge lengths) or a positive number (a uniform edge length);
    - ``progress``: a ``meshcore.progress.Progress`` told each phase (cancel raises Cancelled);
    - ``improve``: sliver removal (``tet.slivers``, then ``tet.improve``'s cavities), boundary untouched;
    - ``surface``: ``closed_surface(surface_mesh)`` when the caller has it already;
    - ``max_points``: no new node past this many in all (at most ``MAX_POINTS``); the front then closes by pockets.
    Returns (Mesh, AFTReport).
    """
    progress = progress or Progress()
    max_points = min(int(max_points), MAX_POINTS)
    times = {}
    t = time.perf_counter()
    progress.update("surface check", 0.0)
    surf = surface if surface is not None else closed_surface(surface_mesh)
    if not surf.ok:
        raise MeshError(surf.message())
    T0 = np.asarray(surf.triangles, dtype=np.int64)
    used = np.unique(T0)
    if len(used) >= MAX_POINTS:
        raise MeshError("The surface has two million vertices or more; the advancing front's face hash holds less.")
    renumber = np.full(len(surface_mesh.points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    T = renumber[T0]
    P0 = np.ascontiguousarray(surface_mesh.points[used], dtype=np.float64)
    n0, m = len(P0), len(T)
    shell_of = np.zeros(m, dtype=np.int64)
    for i, s in enumerate(surf.shells):
        shell_of[s] = i
    ent = _entities(surface_mesh)
    entity = np.where(ent >= 0, ent, shell_of + 1).astype(np.int32)
    # each input triangle faces the material: orient3d(corners, x) > 0 on the material side
    mat_pos = (surf.volume[shell_of] > 0) == (surf.region_of_shell[shell_of] > 0)
    boundary = np.where(mat_pos[:, None], T, T[:, ::-1])
    lo, hi = P0.min(axis=0), P0.max(axis=0)
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    origin, g, dims, hsz, size_text = _size_field(P0, T, np.linalg.norm(P0[e[:, 0]] - P0[e[:, 1]], axis=1), size,
                                                  lo, hi)
    vol = abs(float(np.dot(np.where(mat_pos, 1.0, -1.0),
                           np.einsum("ij,ij->i", P0[T[:, 0]], np.cross(P0[T[:, 1]], P0[T[:, 2]]))))) / 6.0
    h_mean = float(np.mean(hsz)) if size is not None else float(np.median(hsz))
    expected = vol / (h_mean ** 3 / 8.48) + m
    times["prepare"] = time.perf_counter() - t

    t = time.perf_counter()
    fs = _Front(P0, boundary, hsz, origin, g, dims, max_points)
    status, front_made = fs.run(progress, 0.05, 0.8, expected)
    stuck = 0 if status == fr.DONE else len(fs.faces())
    times["advance"] = time.perf_counter() - t

    t = time.perf_counter()
    star = dela = vcone = folds = layers = balls = ears = 0
    rounds = 0
    run_next = False
    while status != fr.DONE:
        progress.update("closing pockets", 0.8)
        faces = fs.faces()
        P = fs.P[: fs.npts]
        new_T, new_P, left = [], [], []
        dead = np.zeros(fs.nt, dtype=np.bool_)
        for grp in _pockets(P, faces):
            pf = faces[grp]
            D = _delaunay_pocket(P, pf)
            if D is not None and _mean_ratio(P, D).min() >= fr.ETA_FLAT:
                new_T.append(D)
                dela += 1
                continue
            V = _vertex_cone(P, pf)
            if V is not None:
                new_T.append(V)
                vcone += 1
                continue
            x = _star_point(P, pf)
            cone = np.column_stack([pf[:, 1], pf[:, 0], pf[:, 2], np.full(len(pf), len(P))])
            if x is not None and _mean_ratio(np.vstack([P, x[None]]), cone).min() >= fr.ETA_FLAT:
                cone[:, 3] = fs.npts + len(new_P)
                new_P.append(x)
                new_T.append(cone)
                star += 1
                continue
            # ears (a vertex on three pocket faces, its tetrahedron inside) the front left may hide a convex rest
            E = None if run_next or len(pf) > BALL_FACES else _ear_pocket(P, pf, fr.ETA_FLAT)
            if E is not None:
                V, x = E
                if x is not None:
                    V = V.copy()
                    V[V == len(P)] = fs.npts + len(new_P)
                    new_P.append(x)
                new_T.append(V)
                ears += 1
                continue
            # the tetrahedra at one vertex may be what blocks a small pocket the front left (a node it put on a
            # plane of its neighbours, say): the pocket takes them back and closes with the room they leave.  The
            # pockets just reopened and the large ones are left to the front (each vertex costs a kernel search),
            # and the input vertices' balls wait for a pocket that came back after a reopening
            R = None if run_next or len(pf) > BALL_FACES else _ball_pocket(
                P, pf, fs.T[: fs.nt], dead[: fs.nt], BALL_ETA if rounds < FOLD_ROUND else fr.ETA_FLAT, n0, rounds > 0)
            if R is not None:
                V, x, rows = R
                if x is not None:
                    V = V.copy()
                    V[:, 3] = fs.npts + len(new_P)
                    new_P.append(x)
                dead[rows] = True
                new_T.append(V)
                balls += 1
                continue
            # pocket faces folded flat onto each other (a near-flat quad whose other diagonal is a pocket edge
            # too) close only with the tetrahedra behind them: the pocket takes them back, and is tried again
            closed = False
            for _ in range(4 if rounds >= FOLD_ROUND else 0):
                fl = _open_flat_fold(P, pf, fs.T[: fs.nt], dead[: fs.nt])
                if fl is None:
                    break
                pf, rows = fl
                dead[rows] = True
                folds += 1
                V = _vertex_cone(P, pf)
                if V is not None:
                    vcone += 1
                else:
                    V = _delaunay_pocket(P, pf)
                    if V is not None and _mean_ratio(P, V).min() >= fr.ETA_FLAT:
                        dela += 1
                    else:
                        V = None
                if V is not None:
                    new_T.append(V)
                    closed = True
                    break
            if not closed:
                left.append(pf)
        Tk = fs.T[: fs.nt][~dead[: fs.nt]]
        if new_P:
            while fs.npts + len(new_P) + 2 >= len(fs.P):
                for name in ("P", "pnext", "fcount"):
                    fs._grow(name)
            fs.P[fs.npts: fs.npts + len(new_P)] = np.array(new_P)
            fs.npts += len(new_P)
        if new_T:
            Tk = np.concatenate([Tk] + new_T)
        if not left:
            fs.reset(np.zeros((0, 3), dtype=np.int64), Tk)
            break
        if run_next:
            # the reopened pockets did not close at once: the front runs on them, then they are tried again
            fs.reset(np.concatenate(left), Tk)
            status, made = fs.run(progress, 0.8, 0.85, expected)
            front_made += made
            run_next = False
            continue
        rounds += 1
        if rounds > GROW_ROUNDS:
            raise MeshError(f"The advancing front could not close {sum(len(x) for x in left):,} front faces: neither "
                            f"an inner node nor the Delaunay tetrahedralisation fills the pocket, even after "
                            f"{GROW_ROUNDS} layers of tetrahedra were taken back around it.")
        lf = np.concatenate(left)
        # the pockets left reopen by the tetrahedra at their vertices (never past the input surface); the bigger
        # pockets are tried at once, then by the front
        rest, Tk, _ = _reopen(fs, fs.P[: fs.npts], lf, Tk, np.unique(lf))
        layers += 1
        fs.reset(rest, Tk)
        run_next = True
    times["close"] = time.perf_counter() - t

    t = time.perf_counter()
    progress.update("certificate", 0.85)
    P = fs.P[: fs.npts].copy()
    Tt = np.ascontiguousarray(fs.T[: fs.nt])
    certify(P, Tt, boundary)
    reg = _regions(Tt, boundary, len(P), surf, shell_of)
    P, Tt = _compact(P, Tt, n0)
    times["certify"] = time.perf_counter() - t

    t = time.perf_counter()
    from . import slivers

    cs = None
    removed = 0
    if improve:
        from .improve import coarsen, improve_cavities

        Tt, reg, sv = slivers.improve(P, Tt, reg, progress=progress.span(0.86, 0.9, "improvement"))
        progress.update("cavity improvement", 0.9)
        fixed = np.zeros(len(P), dtype=np.bool_)
        fixed[:n0] = True  # the input's nodes: the boundary, never moved
        P, Tt, reg, cs = improve_cavities(P, Tt, reg, fixed)
        if size is None:
            # the graded size is a floor: inner nodes whose removal keeps COARSEN_KEEP degrees go
            Tt, reg, removed = coarsen(P, Tt, reg, np.r_[fixed, np.zeros(len(P) - len(fixed), dtype=np.bool_)],
                                       keep=COARSEN_KEEP)
        Tt, reg, sv2 = slivers.improve(P, Tt, reg, progress=progress.span(0.96, 0.98, "improvement"))
        sv.flips23 += sv2.flips23
        sv.flips32 += sv2.flips32
        sv.moves += sv2.moves
        sv.min_dihedral_after = sv2.min_dihedral_after
        P, Tt = _compact(P, Tt, n0)
        certify(P, Tt, boundary)
    else:
        q = slivers.qualities(P, Tt)
        sv = slivers.SliverStats(min_dihedral_before=float(q.min()), min_dihedral_after=float(q.min()))
    times["improve"] = time.perf_counter() - t

    point_entity = np.empty((len(P), 2), dtype=np.int32)
    point_entity[:, 0] = 3
    region_at = np.zeros(len(P), dtype=np.int64)
    region_at[Tt.ravel()] = np.repeat(reg, 4)
    point_entity[:, 1] = region_at
    point_entity[boundary.ravel(), 0] = 2
    point_entity[boundary.ravel(), 1] = np.repeat(entity, 3)
    mesh = Mesh(P, [CellBlock("tetra", Tt, reg.astype(np.int32)), CellBlock("triangle", boundary, entity)],
                point_entity=point_entity)
    from .stuffing import _dihedral_range

    dmax = float(_dihedral_range(P, Tt)[1]) if len(Tt) else 0.0
    progress.update("done", 1.0)
    report = AFTReport(
        input_vertices=n0, input_triangles=m, tetrahedra=len(Tt), boundary_triangles=m, nodes=len(P),
        interior_points=len(P) - n0, front_tetrahedra=int(front_made), stuck_faces=int(stuck),
        star_pockets=star, vertex_pockets=vcone, flat_folds=folds, delaunay_pockets=dela, grown_layers=layers,
        size=size_text,
        min_dihedral_before=sv.min_dihedral_before, min_dihedral=sv.min_dihedral_after, max_dihedral=dmax,
        flips23=sv.flips23, flips32=sv.flips32, moves=sv.moves,
        recones=cs.recones if cs else 0, max_min_moves=cs.moves if cs else 0, inserted=cs.inserted if cs else 0,
        removed=removed, ball_pockets=balls, ear_pockets=ears, times=times)
    return mesh, report


def _regions(T, boundary, n, surf, shell_of):
    """The material region of each tetrahedron: its face-connected part's, from an input triangle on it (inside a
    material shell, that shell's region; outside a cavity shell, the region around it)."""
    from ..validity import _components

    faces = T[:, FACE].reshape(-1, 3)
    s = np.sort(faces, axis=1)
    nn = np.int64(n + 1)
    k = (s[:, 0] * nn + s[:, 1]) * nn + s[:, 2]
    order = np.argsort(k, kind="stable")
    ks = k[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    root = _components(order[pair] // 4, order[pair + 1] // 4, len(T))
    bs = np.sort(boundary, axis=1)
    bk = (bs[:, 0] * nn + bs[:, 1]) * nn + bs[:, 2]
    bo = np.argsort(bk)
    pos = np.searchsorted(bk[bo], k)
    pos = np.minimum(pos, len(bk) - 1)
    hit = bk[bo][pos] == k
    tri = bo[pos]
    shell = shell_of[tri[hit]]
    r = surf.region_of_shell[shell]
    par = surf.parent[shell]
    r = np.where(r > 0, r, surf.region_of_shell[np.maximum(par, 0)])
    part_region = np.zeros(len(T), dtype=np.int64)
    part_region[root[np.flatnonzero(hit) // 4]] = r
    return part_region[root]


