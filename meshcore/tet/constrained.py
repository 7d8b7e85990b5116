"""Constrained boundary recovery: every input triangle made a face without a point on the surface (TetGen's -Y).

    stats = recover_constrained(conf)    # conf: a tet.recover.Conforming built with keep_surface=True

Method (boundary regeneration by cavity re-tetrahedralisation: P.-L. George, F. Hecht and E. Saltel 1991;
H. Si and K. Gärtner 2005, as in TetGen):

1. missing: the input triangles that are no face of the tetrahedralisation, in groups joined across their
   missing edges (a coplanar square split along the other diagonal is one group, so a group's border edges
   are mesh edges), recovered one group after the other;
2. cavity: every tetrahedron whose section by a triangle's plane overlaps the open triangle (separating axes in
   the plane, floating point; a tetrahedron that only touches it at a corner or along an edge is not taken),
   found by walking the faces from the tetrahedra at the triangle's corners;
3. front: the cavity's faces shared with a tetrahedron kept, oriented into the cavity, and every input
   triangle inside the cavity (the missing ones, and present ones between two cavity tetrahedra) on both of
   its sides;
4. fill, in this order: the Delaunay tetrahedralisation of the cavity's vertices, flooded from the front
   without crossing a front face, when every front face is one of its faces; else the cavity is cut into
   its pieces (around each front edge the faces are sorted by angle, and the wedge between two consecutive
   ones is one piece's; a shell nested in a piece joins it by winding number) and each piece is closed on
   its own: by the Delaunay tetrahedralisation of its vertices, by the cone from one of its vertices, or by
   the cone from a new interior point that sees every face of the piece strictly (Schönhardt's polyhedron
   needs one); a fill with a tetrahedron flatter than ``front.ETA_FLAT`` is no fill;
5. when a fill fails the cavity grows (Si's cavity expansion): by the tetrahedron behind each front face the
   Delaunay tetrahedralisation lacks, by the tetrahedra at the vertices of a piece nothing closed, else by a
   layer; at most ``GROW_ROUNDS`` times, then a MeshError;
6. the fill replaces the cavity in the living tetrahedralisation, its adjacency matched by face keys;
7. slivers flat to rounding the Delaunay tetrahedralisation has in the material (on quads planar only up to
   rounding) are taken out by the removal of their edge that is no input edge (``_remove_diagonal``, no new
   point); those left are counted, for refinement's points and ``take_flat``;
8. ``take_flat``, which the mesher calls only when flat tetrahedra are still in the material after refinement
   and its flips, takes each out through its diagonal that is no input edge.  The typical one is a quad's
   four vertices with the quad's two input triangles as two of its faces, in the material (the Delaunay
   tetrahedralisation's flat tetrahedron on a cocircular quad whose other diagonal it took, kept by the
   recovery): every one of its edges but that diagonal is an input edge, so taking it out means taking
   the diagonal out, which re-tetrahedralises the material side of the quad.  First the edge removal
   (TetGen's flipnm): the diagonal's ring refilled from its link triangulated (each triangle with both
   ends of the diagonal, strictly on either side of it), the least flat triangulation by dynamic
   programming; about half the rings on the tests' tori and rotated L-shapes admit one.  Else
   one interior point: the cavity is the ring (or the union of both diagonals' rings when neither is an
   input edge and no input triangle lies inside), star-shaped from every point of the open diagonal, whose
   border faces are the link's triangles with either end, or that with the tetrahedra behind its border
   faces that are no input triangle; the point is on the diagonal or moved off it along the quad's normal
   by a fraction of its size (``EPS_OFF``; off the surface when the diagonal lies in it), the candidate
   whose cone has the largest smallest dihedral angle, then moved by a pattern search that raises it
   (``POLISH`` rounds); the best cavity's cone, none flatter than ETA_FLAT.  The mesher refuses a mesh that
   still keeps one.

Guarantee: each fill is certified exactly before it is written: every new tetrahedron is positive by exact
``orient3d``, and its outward faces are the cavity's border faces (once, facing the same way) and interior
faces (twice, facing opposite ways); so the fill tiles the cavity (its covering number is the border's
winding number, 1) and every input triangle inside it is a face.  No point is added on the surface; the
interior points added are only those pieces with no tetrahedralisation of their own vertices need, and one
per flat tetrahedron ``take_flat`` cannot take out by an edge removal.  The result is a tetrahedralisation of
the box, no longer Delaunay: refinement's protected insertion therefore runs in walls mode (``tet.insertion``:
cavities bounded by the recovered faces and shrunk to be star-shaped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import MeshError
from .delaunay import FACE
from .front import ETA_FLAT
from .insertion import KEPT

GROW_ROUNDS = 8

# a flat tetrahedron's point: its offsets off the diagonal, over the diagonals' mean length (down to the thin
# solids whose tetrahedra are just above front.ETA_FLAT)
EPS_OFF = (0.0, 0.4, 0.3, 0.2, 0.15, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 1e-3, 3e-4, 1e-4)

POLISH = 24  # rounds of the pattern search that moves that point to a larger smallest angle of its cone
_AXES = np.vstack([np.eye(3), -np.eye(3)])

_JIT = dict(cache=True, nogil=True)


@dataclass
class ConstrainedStats:
    missing: int = 0  # input triangles missing from the Delaunay tetrahedralisation
    cavity: int = 0  # tetrahedra replaced
    grown: int = 0  # cavity expansions
    pieces: int = 0  # pieces closed one by one (when the whole cavity's Delaunay fill did not do)
    steiner: int = 0  # interior points added
    slivers: int = 0  # flat tetrahedra filled again (the sliver pass and take_flat)
    slivers_left: int = 0  # flat tetrahedra the sliver pass left (refinement's points or take_flat may take them)
    flips: int = 0  # pairs of missing triangles recovered by an edge removal (``_flip_quad``), no cavity fill


# -- the cavity ------------------------------------------------------------------------------------------

@njit(**_JIT)
def _apart(A, na, B, nb, ax, ay, tol):
    """The projections of 2D point sets A[:na] and B[:nb] on axis (ax, ay) are disjoint or touch within tol."""
    n = np.sqrt(ax * ax + ay * ay)
    if n == 0.0:
        return False
    lo_a, hi_a, lo_b, hi_b = np.inf, -np.inf, np.inf, -np.inf
    for i in range(na):
        s = (A[i, 0] * ax + A[i, 1] * ay) / n
        lo_a, hi_a = min(lo_a, s), max(hi_a, s)
    for i in range(nb):
        s = (B[i, 0] * ax + B[i, 1] * ay) / n
        lo_b, hi_b = min(lo_b, s), max(hi_b, s)
    return hi_a <= lo_b + tol or hi_b <= lo_a + tol


@njit(**_JIT)
def _cuts(X, Y, tol):
    """Tetrahedron Y (4, 3) meets the open triangle X (3, 3) in more than its border: its section by the
    triangle's plane (a polygon where it straddles the plane, else the face or edge it has in the plane)
    overlaps the triangle by more than tol in the plane (separating axes among the edges' normals).  So a
    tetrahedron that only touches the triangle at a corner or along one of its edges is not taken; floating
    point: a wrong answer only grows or shrinks the cavity, whose fill is certified exactly."""
    ux, uy, uz = X[1, 0] - X[0, 0], X[1, 1] - X[0, 1], X[1, 2] - X[0, 2]
    vx, vy, vz = X[2, 0] - X[0, 0], X[2, 1] - X[0, 1], X[2, 2] - X[0, 2]
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    if nn == 0.0:
        return False
    d = np.empty(4)
    for i in range(4):
        d[i] = ((Y[i, 0] - X[0, 0]) * nx + (Y[i, 1] - X[0, 1]) * ny + (Y[i, 2] - X[0, 2]) * nz) / nn
    S = np.empty((6, 3))
    k = 0
    for i in range(4):
        if abs(d[i]) <= tol:
            S[k, :] = Y[i]
            k += 1
    for i in range(4):
        for j in range(4):
            if d[i] > tol and d[j] < -tol:
                w = d[i] / (d[i] - d[j])
                S[k, :] = Y[i] + w * (Y[j] - Y[i])
                k += 1
    if k < 2:
        return False
    # into the plane: drop the coordinate the normal is largest along
    ax = 0
    if abs(ny) >= abs(nx) and abs(ny) >= abs(nz):
        ax = 1
    elif abs(nz) >= abs(nx) and abs(nz) >= abs(ny):
        ax = 2
    p, q = (ax + 1) % 3, (ax + 2) % 3
    A = np.empty((3, 2))
    B = np.empty((6, 2))
    for i in range(3):
        A[i, 0], A[i, 1] = X[i, p], X[i, q]
    for i in range(k):
        B[i, 0], B[i, 1] = S[i, p], S[i, q]
    for i in range(3):
        ex, ey = A[(i + 1) % 3, 0] - A[i, 0], A[(i + 1) % 3, 1] - A[i, 1]
        if _apart(A, 3, B, k, -ey, ex, tol):
            return False
    for i in range(k):
        for j in range(i + 1, k):
            ex, ey = B[j, 0] - B[i, 0], B[j, 1] - B[i, 1]
            if _apart(A, 3, B, k, -ey, ex, tol):
                return False
    return True


@njit(**_JIT)
def _cavity(P, tet, adj, nt, inf, tris, seeds, seed_start, tol, inc, first):
    """inc[t] = True for every live finite tetrahedron that a triangle of ``tris`` cuts (``_cuts``), found by
    walking faces from triangle k's seeds seeds[seed_start[k]:seed_start[k + 1]] (the tetrahedra at its
    corners: the tetrahedra a convex set cuts are face-connected to those); first[k] = one tetrahedron triangle
    k cuts (or -1)."""
    X = np.empty((3, 3))
    Y = np.empty((4, 3))
    seen = np.full(nt, -1, dtype=np.int64)
    stack = np.empty(nt, dtype=np.int64)
    for k in range(tris.shape[0]):
        for q in range(3):
            X[q, :] = P[tris[k, q]]
        top = 0
        for s in range(seed_start[k], seed_start[k + 1]):
            t = seeds[s]
            seen[t] = k
            stack[top] = t
            top += 1
        while top > 0:
            top -= 1
            t = stack[top]
            ghost = False
            for q in range(4):
                if tet[4 * t + q] == inf:
                    ghost = True
                else:
                    Y[q, :] = P[tet[4 * t + q]]
            if ghost or not _cuts(X, Y, tol):
                continue
            inc[t] = True
            if first[k] < 0:
                first[k] = t
            for i in range(4):
                u = adj[4 * t + i] >> 2
                if seen[u] != k and tet[4 * u] >= 0:
                    seen[u] = k
                    stack[top] = u
                    top += 1


# -- keys of oriented faces ---------------------------------------------------------------------------------

def _keys(F, n):
    """A key of each oriented triangle (``tet.aft``'s: its rotation starting at the smallest vertex)."""
    from .aft import _oriented_keys

    return _oriented_keys(F, n)


def _unoriented(F, n):
    S = np.sort(F, axis=1)
    return (S[:, 0] * n + S[:, 1]) * n + S[:, 2]


# -- fills -------------------------------------------------------------------------------------------------

def _delaunay_fill(P, faces, verts):
    """Tetrahedra (VTK order, ids into P) of the Delaunay tetrahedralisation of ``verts`` on the positive sides
    of the front ``faces`` (their unfilled side), flooded without crossing a front face; or (None, mask of
    the front faces it lacks)."""
    from .delaunay import delaunay

    if len(verts) < 4:
        return None, np.ones(len(faces), dtype=np.bool_)
    try:
        D = verts[delaunay(P[verts])]
    except MeshError:
        return None, np.ones(len(faces), dtype=np.bool_)
    n = np.int64(max(int(verts.max()), int(faces.max())) + 1)
    DF = D[:, FACE].reshape(-1, 3)  # each face with its tetrahedron on its positive side
    dk = _keys(DF, n)
    fk = _keys(faces, n)
    order = np.argsort(dk)
    pos = np.minimum(np.searchsorted(dk[order], fk), len(dk) - 1)
    lacks = dk[order][pos] != fk
    if lacks.any():
        return None, lacks
    wall = np.isin(_unoriented(DF, n), _unoriented(faces, n))
    uk = _unoriented(DF, n)
    o = np.argsort(uk, kind="stable")
    ks = uk[o]
    nb = np.full(len(uk), -1, dtype=np.int64)
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    nb[o[pair]] = o[pair + 1] // 4
    nb[o[pair + 1]] = o[pair] // 4
    inside = np.zeros(len(D), dtype=np.bool_)
    todo = list(np.unique(order[pos] // 4))
    inside[todo] = True
    while todo:
        t = todo.pop()
        for i in range(4):
            f = 4 * t + i
            if wall[f]:
                continue
            u = nb[f]
            if u < 0:
                return None, np.ones(len(faces), dtype=np.bool_)  # the flood leaks to the hull
            if not inside[u]:
                inside[u] = True
                todo.append(u)
    return D[inside], None


def _pieces(P, faces):
    """Labels of the cavity pieces the front faces bound (each on its positive side), or None when the faces
    around some edge do not alternate in and out of pieces.  Around an edge the faces are sorted by the angle
    of their third vertex; the wedge between a face turning its positive side forward and the next face
    turning it back is one piece's, so those two faces are joined."""
    from ..validity import _components

    m = len(faces)
    E = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    W = np.concatenate([faces[:, 2], faces[:, 0], faces[:, 1]])
    owner = np.tile(np.arange(m), 3)
    lo, hi = E.min(axis=1), E.max(axis=1)
    key = lo * np.int64(len(P) + 1) + hi
    order = np.lexsort((owner, key))
    key, lo, hi, W, owner = key[order], lo[order], hi[order], W[order], owner[order]
    A, B = P[lo], P[hi]
    d = B - A
    d /= np.linalg.norm(d, axis=1)[:, None]
    # a fixed frame around each edge: e1 perpendicular to d, e2 = d x e1
    helper = np.where((np.abs(d[:, 0]) < 0.6)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(d, e1)
    r = P[W] - A
    theta = np.arctan2(np.einsum("ij,ij->i", r, e2), np.einsum("ij,ij->i", r, e1))
    F = faces[owner]
    inward = -np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])  # the positive side (orient3d > 0)
    tangent = -np.sin(theta)[:, None] * e1 + np.cos(theta)[:, None] * e2
    forward = np.einsum("ij,ij->i", inward, tangent) > 0.0
    u, v = [], []
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], len(key)]
    for s, e in zip(starts.tolist(), ends.tolist()):
        # ties (a triangle's two sides) put the backward one first: its wedge closes before the forward's opens
        idx = np.arange(s, e)[np.lexsort((forward[s:e], theta[s:e]))]
        fw = forward[idx]
        k = len(idx)
        if k % 2:
            return None
        first = 0 if fw[0] else 1
        if not (fw[first::2].all() and not fw[(first + 1) % 2::2].any()):
            return None
        for j in range(first, first + k, 2):
            u.append(owner[idx[j]])
            v.append(owner[idx[(j + 1) % k]])
    root = _components(np.array(u, dtype=np.int64), np.array(v, dtype=np.int64), m)
    lab = np.unique(root, return_inverse=True)[1].ravel()
    return _nest(P, faces, lab)


def _nest(P, faces, lab):
    """Shells joined into pieces: a shell the piece lies outside of (negative volume: a wall shell around an
    inner solid) bounds the same piece as the smallest shell around it that the piece lies inside of."""
    from .surface import winding_number

    k = int(lab.max()) + 1
    A, B, C = P[faces[:, 0]], P[faces[:, 1]], P[faces[:, 2]]
    vol = np.bincount(lab, np.einsum("ij,ij->i", A, np.cross(B, C)) / 6.0, minlength=k)
    outer = np.flatnonzero(vol > 0)
    for h in np.flatnonzero(vol < 0):
        f = np.flatnonzero(lab == h)[0]
        # a probe just off one of its faces, on the piece's side (-normal)
        nrm = np.cross(B[f] - A[f], C[f] - A[f])
        edge = np.linalg.norm(B[f] - A[f])
        probe = (A[f] + B[f] + C[f]) / 3.0 - 1e-6 * edge * nrm / np.linalg.norm(nrm)
        around = [o for o in outer if abs(winding_number(P, faces[lab == o], probe[None])[0]) > 0.5]
        if not around:
            return None
        o = min(around, key=lambda x: vol[x])
        lab = np.where(lab == h, o, lab)
    return np.unique(lab, return_inverse=True)[1].ravel()


def _flat(P, T):
    """Some tetrahedron is flatter than ``front.ETA_FLAT`` (mean ratio): degenerate to a checker's tolerance,
    though positive by exact orient3d (four vertices of a quad that is planar only up to rounding)."""
    from .aft import _mean_ratio

    return bool(len(T)) and float(_mean_ratio(P, T).min()) < ETA_FLAT


def _close_piece(P, faces, new_index):
    """Tetrahedra (VTK order) closing one piece, and the new interior point used (or None); (None, None)."""
    from . import front as fr
    from .aft import _delaunay_pocket, _mean_ratio, _star_point, _vertex_cone

    if len(faces) < 4:
        return None, None
    D = _delaunay_pocket(P, faces)
    if D is not None and fr.all_positive(P, D) == 0 and not _flat(P, D):
        return D, None
    V = _vertex_cone(P, faces)
    if V is not None:
        return V, None
    x = _star_point(P, faces)
    if x is not None:
        cone = np.column_stack([faces[:, 1], faces[:, 0], faces[:, 2], np.full(len(faces), len(P))])
        if _mean_ratio(np.vstack([P, x[None]]), cone).min() >= fr.ETA_FLAT:
            cone[:, 3] = new_index
            return cone, x[None]
    return None, None


# -- flat tetrahedra ---------------------------------------------------------------------------------------

def _diagonals(X):
    """The pair of opposite edges (i, j), (k, l) of a flat tetrahedron X (4, 3) whose segments cross (the
    quadrilateral's diagonals), and the point halfway between their closest points; floating point."""
    best, out = -np.inf, None
    for (i, j), (k, l) in (((0, 1), (2, 3)), ((0, 2), (1, 3)), ((0, 3), (1, 2))):
        u, v, w = X[j] - X[i], X[l] - X[k], X[i] - X[k]
        a, b, c, d, e = u @ u, u @ v, v @ v, u @ w, v @ w
        den = a * c - b * b
        if den <= 1e-12 * a * c:
            continue  # parallel sides
        s, r = (b * e - c * d) / den, (a * e - b * d) / den
        inner = min(s, 1.0 - s, r, 1.0 - r)
        if inner > best:
            best, out = inner, ((i, j), (k, l), 0.5 * (X[i] + s * u + X[k] + r * v))
    return out


def _ring(tz, stars, a, b):
    """The live finite tetrahedra around edge ab."""
    around = stars.around([a])
    return around[(tz.tet.reshape(-1, 4)[around] == b).any(axis=1)]


def _removal(tz, ring, a, b, need=None):
    """Tetrahedra (VTK order) tiling the ring of edge ab without it (edge removal, TetGen's flipnm): the ring's
    link, a cycle of vertices, triangulated so that a and b lie strictly on either side of every triangle
    (exact orient3d), each triangle with a and with b; of the triangulations the one whose flattest
    tetrahedron is least flat (dynamic programming over the polygon), or None when that is flatter than
    ``front.ETA_FLAT``.  ``need``: a chord (u, v) of the link the triangulation must hold (the polygon is cut
    along it and each side triangulated so), or None when u or v is not on the link."""
    from . import front as fr
    from .aft import _mean_ratio

    nb = {}
    for r in tz.tet.reshape(-1, 4)[ring].tolist():
        u, v = [x for x in r if x != a and x != b]
        nb.setdefault(u, []).append(v)
        nb.setdefault(v, []).append(u)
    if len(nb) < 3 or any(len(w) != 2 for w in nb.values()):
        return None
    cyc = [next(iter(nb)) if need is None else need[0]]
    if cyc[0] not in nb:
        return None
    cyc.append(nb[cyc[0]][0])
    while len(cyc) < len(nb):
        w = nb[cyc[-1]]
        cyc.append(w[1] if w[0] == cyc[-2] else w[0])
    if cyc[0] not in nb[cyc[-1]]:
        return None
    P = tz.P

    def tets(x, y, z):
        sa, sb = fr._o3(P, x, y, z, a), fr._o3(P, x, y, z, b)
        if not sa * sb < 0.0:
            return None
        return [[x, y, z, a] if sa < 0.0 else [y, x, z, a], [x, y, z, b] if sb < 0.0 else [y, x, z, b]]

    def polygon(seq):
        """(least flatness, tetrahedra) of the best triangulation of the polygon seq (base edge seq[0]-seq[-1])."""
        k = len(seq)
        if k < 3:
            return np.inf, []
        best, pick = {}, {}
        for span in range(2, k):
            for i in range(k - span):
                j = i + span
                best[i, j] = -1.0
                for m in range(i + 1, j):
                    q = min(best.get((i, m), np.inf), best.get((m, j), np.inf))
                    if q <= best[i, j]:
                        continue
                    T = tets(seq[i], seq[m], seq[j])
                    if T is None:
                        continue
                    q = min(q, float(_mean_ratio(P, np.array(T)).min()))
                    if q > best[i, j]:
                        best[i, j], pick[i, j] = q, m
        if best[0, k - 1] < fr.ETA_FLAT:
            return best[0, k - 1], None
        out, todo = [], [(0, k - 1)]
        while todo:
            i, j = todo.pop()
            if j - i < 2:
                continue
            m = pick[i, j]
            out += tets(seq[i], seq[m], seq[j])
            todo += [(i, m), (m, j)]
        return best[0, k - 1], out

    if need is None:
        q, out = polygon(cyc)
    else:
        if need[1] not in cyc or need[1] in nb[need[0]]:
            return None  # v is not on the link, or u-v is a side of it, no chord
        m = cyc.index(need[1])
        q1, out1 = polygon(cyc[: m + 1])
        q2, out2 = polygon(cyc[m:] + cyc[:1])
        q, out = min(q1, q2), (None if out1 is None or out2 is None else out1 + out2)
    if out is None or q < fr.ETA_FLAT:
        return None
    return np.array(out, dtype=np.int64)


def _remove_diagonal(conf, t, stars, st, edge_keys, ne):
    """Take the flat tetrahedron t out by the removal of one of its diagonals that is no input edge
    (``_removal``), certified and written.  Returns (new slots or None, the diagonals (``_diagonals``), the free
    ones, their rings, the input triangles' keys) for ``_take_out`` to go on from."""
    tz = conf.tz
    row = tz.tet[4 * t: 4 * t + 4].copy()
    n0 = tz.n
    dg = _diagonals(tz.P[row])
    if dg is None:
        return None, None, [], [], None
    diag = [(int(row[i]), int(row[j])) for i, j in dg[:2]]
    free = [e for e in diag if min(e) * ne + max(e) not in edge_keys]
    rings = [_ring(tz, stars, *e) for e in free]
    n = np.int64(n0 + 2)
    keys = np.unique(_unoriented(conf.T, n))
    for e, ring in zip(free, rings):
        newT = _removal(tz, ring, *e)
        if newT is None:
            continue
        faces, fslot = _front(tz, ring, keys, n)
        if (fslot >= 0).all() and _certify(tz.P[:n0], newT, faces, n):
            slots = _write(tz, ring, newT, fslot)
            st.cavity += len(ring)
            return slots, dg, free, rings, keys
    return None, dg, free, rings, keys


def _take_out(conf, t, stars, st, edge_keys, ne):
    """Take the flat tetrahedron t out through one of its diagonals that is no input edge: by the removal of
    that edge when one exists (``_removal``), else by one new interior point x.  With a point the cavity is
    the ring of such a diagonal (or the union of both rings), star-shaped from every point of the open
    diagonal, or that with one more layer, and x is placed by ``_cone_point``; the cavity and point whose
    cone's smallest dihedral angle is largest are taken.  Every fill is certified; a cavity with an input
    triangle inside it is not taken (a cone would cross it).  Returns the new slots or None."""
    from . import front as fr
    from .aft import _mean_ratio

    tz = conf.tz
    n0 = tz.n
    slots, dg, free, rings, keys = _remove_diagonal(conf, t, stars, st, edge_keys, ne)
    if slots is not None or not free:
        return slots
    row = tz.tet[4 * t: 4 * t + 4].copy()
    X = tz.P[row]
    n = np.int64(n0 + 2)
    cavities = ([np.union1d(rings[0], rings[1])] if len(rings) == 2 else []) + rings
    (i, j), (k, l) = dg[:2]
    nrm = np.cross(X[j] - X[i], X[l] - X[k])  # the quadrilateral's normal: its diagonals' cross product
    nrm /= max(np.linalg.norm(nrm), 1e-300)
    h = float(np.mean([np.linalg.norm(X[i] - X[j]) for (i, j) in dg[:2]]))
    bases = [dg[2]] + [0.5 * (tz.P[a] + tz.P[b]) for a, b in free]
    rows = tz.tet.reshape(-1, 4)
    Q = np.vstack([tz.P[:n0], np.zeros((1, 3))])
    picks = []
    for cav in cavities:
        faces, fslot = _front(tz, cav, keys, n)
        if (fslot < 0).any():
            continue  # an input triangle inside
        # the ring, and the ring with the tetrahedra behind its border faces that are no input triangle
        out = tz.adj[fslot] >> 2
        out = out[~np.isin(_unoriented(faces, n), keys) & (rows[out] != tz.inf).all(axis=1)]
        for c in (cav, np.union1d(cav, out)):
            F, fs = (faces, fslot) if c is cav else _front(tz, c, keys, n)
            if (fs < 0).any():
                continue
            q, x = _cone_point(Q, F, n0, bases, nrm, h)
            if x is not None:
                picks.append((q, len(picks), c, F, fs, x))
    for _, _, cav, faces, fslot, x in sorted(picks, key=lambda r: (-r[0], r[1])):
        Q[n0] = x
        cone = np.column_stack([faces[:, 1], faces[:, 0], faces[:, 2], np.full(len(faces), n0)])
        if _mean_ratio(Q, cone).min() < fr.ETA_FLAT or not _certify(Q, cone, faces, n):
            continue
        ids = tz.add_points(x[None])
        conf._label(ids, -1, -1)
        slots = _write(tz, cav, cone, fslot)
        st.cavity += len(cav)
        st.steiner += 1
        return slots
    return None


def _cone_point(Q, faces, p, bases, nrm, h):
    """(smallest dihedral angle, position) of the best point Q[p] for the cone over ``faces``: the candidates
    base + s eps h nrm (eps in ``EPS_OFF``, s = +-1), then a pattern search along the axes from the best one
    (steps halved when none raises the angle); angle 0 and None when no candidate sees every face."""
    from .improve import cone_min

    best, best_x = 0.0, None
    for base in bases:
        for eps in EPS_OFF:
            for sgn in ((1.0,) if eps == 0.0 else (1.0, -1.0)):
                Q[p] = base + sgn * eps * h * nrm
                q = cone_min(Q, faces, p, best)
                if q > best:
                    best, best_x = q, Q[p].copy()
    if best_x is None:
        return 0.0, None
    step = 0.05 * h
    for _ in range(POLISH):
        moved = False
        for d in _AXES:
            Q[p] = best_x + step * d
            q = cone_min(Q, faces, p, best)
            if q > best:
                best, best_x, moved = q, Q[p].copy(), True
        if not moved:
            step *= 0.5
    return best, best_x


# -- the recovery ------------------------------------------------------------------------------------------

def _live(tz):
    nt = int(tz.ctr[0])
    T = tz.tet[: 4 * nt].reshape(nt, 4)
    return T, (T[:, 0] >= 0) & (T != tz.inf).all(axis=1)


def _missing(conf):
    """Rows of conf.T (input triangles, ids into tz.P) that are no face of the tetrahedralisation."""
    tz = conf.tz
    T, live = _live(tz)
    n = np.int64(tz.n + 1)
    have = np.unique(_unoriented(T[live][:, FACE].reshape(-1, 3), n))
    want = _unoriented(conf.T, n)
    pos = np.minimum(np.searchsorted(have, want), len(have) - 1)
    return np.flatnonzero(have[pos] != want)


def _front(tz, cav, input_keys, n):
    """The cavity's front: (faces (k, 3) oriented into the cavity, their slots 4t + i in tz, -1 for a wall
    between two cavity tetrahedra)."""
    s4 = (4 * cav[:, None] + np.arange(4)).ravel()
    F = tz.tet.reshape(-1, 4)[s4 >> 2][np.arange(len(s4))[:, None], FACE[s4 & 3]] if len(s4) else np.zeros((0, 3))
    F = np.ascontiguousarray(F, dtype=np.int64)
    inside = np.zeros(len(tz.tet) // 4, dtype=np.bool_)
    inside[cav] = True
    across = inside[tz.adj[s4] >> 2]
    wall = across & np.isin(_unoriented(F, n), input_keys)
    keep = ~across | wall
    return F[keep], np.where(across[keep], -1, s4[keep])


def _write(tz, cav, newT, border):
    """Replace the cavity's tetrahedra by newT (VTK order) in tz; ``border``: the front's slots 4t + i whose
    outer side is kept.  Adjacency by oriented face keys: a new face (a, b, c) meets the new face (a, c, b) or
    the kept tetrahedron across the border face (a, b, c)."""
    from .insertion import UNKNOWN

    rows = tz.tet.reshape(-1, 4)
    BF = rows[border >> 2][np.arange(len(border))[:, None], FACE[border & 3]]  # read before slots are reused
    outer = tz.adj[border].copy()  # the kept tetrahedron's face across each border face
    k = len(newT)
    nfree = int(tz.ctr[1])
    while nfree + len(cav) > len(tz.free) or int(tz.ctr[0]) + k > len(tz.region):
        tz._grow_tets()
    rows = tz.tet.reshape(-1, 4)
    tz.tet[4 * cav] = -1
    tz.free[nfree: nfree + len(cav)] = cav
    nfree += len(cav)
    take = min(nfree, k)
    slots = np.concatenate([tz.free[nfree - take: nfree][::-1],
                            np.arange(int(tz.ctr[0]), int(tz.ctr[0]) + k - take)]).astype(np.int64)
    nfree -= take
    tz.ctr[0] += k - take
    tz.ctr[1] = nfree
    rows[slots] = newT
    tz.cons.reshape(-1, 4)[slots] = -1
    tz.region[slots] = UNKNOWN
    tz.fresh[slots] = True
    tz.mark[slots] = 0
    n = np.int64(tz.n + 1)
    s4 = (4 * slots[:, None] + np.arange(4)).ravel()
    NF = newT[:, FACE].reshape(-1, 3)
    nk = _keys(NF, n)
    # the partner of a new face (a, b, c): a new face (a, c, b), else a border face (a, b, c)
    rev = _keys(NF[:, [0, 2, 1]], n)
    order = np.argsort(nk)
    pos = np.minimum(np.searchsorted(nk[order], rev), len(nk) - 1)
    inner = nk[order][pos] == rev
    tz.adj[s4[inner]] = s4[order[pos[inner]]]
    bk = _keys(BF, n)
    bo = np.argsort(bk)
    bpos = np.minimum(np.searchsorted(bk[bo], nk), len(bk) - 1)
    onb = ~inner
    if not np.array_equal(bk[bo][bpos[onb]], nk[onb]):
        raise MeshError("Internal error: a constrained fill's face matches neither a fill face nor the cavity's "
                        "border.")
    hit = bo[bpos[onb]]
    tz.adj[s4[onb]] = outer[hit]
    tz.adj[outer[hit]] = s4[onb]
    if len(slots):
        tz.ctr[3] = slots[0]
    return slots


def _certify(P, newT, faces, n):
    """The fill tiles the cavity: positive tetrahedra; outward faces = the border faces (as the front has
    them, facing into the cavity, i.e. out of the fill) once, the rest in opposite pairs; walls are faces."""
    from . import front as fr

    if fr.all_positive(P, newT):
        return False
    NF = newT[:, FACE].reshape(-1, 3)
    nk = _keys(NF, n)
    if len(np.unique(nk)) != len(nk):
        return False
    rev = _keys(NF[:, [0, 2, 1]], n)
    paired = np.isin(rev, nk)
    fk = _keys(faces, n)
    # a wall's two sides: each is a fill face paired with the other; a border face is an unpaired fill face
    walls = np.isin(_keys(faces[:, [0, 2, 1]], n), fk)
    border = fk[~walls]
    unpaired = np.sort(nk[~paired])
    return (np.array_equal(unpaired, np.sort(border)) and np.isin(fk[walls], nk).all())


def _fill(conf, cav, tris, st):
    """Fill one cavity (slots ``cav``, missing triangles ``tris`` inside it), growing it up to ``GROW_ROUNDS``
    times as the module says; returns the slots of the new tetrahedra."""
    tz = conf.tz
    for rnd in range(GROW_ROUNDS + 1):
        n = np.int64(tz.n + 1)
        nt = int(tz.ctr[0])
        T4 = tz.tet[: 4 * nt].reshape(nt, 4)
        faces, fslot = _front(tz, cav, np.unique(_unoriented(conf.T, n)), n)
        faces = np.concatenate([faces, tris, tris[:, [0, 2, 1]]])
        fslot = np.concatenate([fslot, np.full(2 * len(tris), -1, dtype=np.int64)])
        verts = np.unique(T4[cav])
        newT, lacks = _delaunay_fill(tz.P, faces, verts)
        if newT is not None and _flat(tz.P, newT):
            newT, lacks = None, np.zeros(len(faces), dtype=np.bool_)  # a sliver of a quad planar up to rounding
        newP = []
        grow = np.zeros(nt, dtype=np.bool_)
        if newT is None:
            # the cavity in pieces, each closed alone
            P = tz.P[: tz.n]
            lab = _pieces(P, faces)
            parts, ok = [], lab is not None
            if ok:
                for p in range(int(lab.max()) + 1):
                    pf = faces[lab == p]
                    D, x = _close_piece(P, pf, tz.n + len(newP))
                    if D is None:
                        ok = False
                        grow |= np.isin(T4, np.unique(pf)).any(axis=1)
                        continue
                    if x is not None:
                        newP.extend(list(x))
                    parts.append(D)
            if ok:
                newT = np.concatenate(parts)
                st.pieces += len(parts)
            else:
                # Si's expansion: the tetrahedron behind each border face the Delaunay fill lacks
                b = fslot[lacks & (fslot >= 0)]
                grow[tz.adj[b] >> 2] = True
        if newT is not None:
            Q = np.vstack([tz.P[: tz.n]] + ([np.array(newP)] if newP else []))
            if _certify(Q, newT, faces, np.int64(len(Q) + 1)):
                if newP:
                    ids = tz.add_points(np.array(newP))
                    conf._label(ids, -1, -1)
                slots = _write(tz, cav, newT, fslot[fslot >= 0])
                st.cavity += len(cav)
                st.steiner += len(newP)
                return slots
            grow |= np.isin(T4, np.unique(tris)).any(axis=1)
        alive = (T4[:, 0] >= 0) & (T4 != tz.inf).all(axis=1)
        grow &= alive
        grow[cav] = False
        if not grow.any():  # a layer: the tetrahedra at the cavity's vertices
            grow = alive & np.isin(T4, verts).any(axis=1)
            grow[cav] = False
        if not grow.any():
            break
        st.grown += 1
        cav = np.union1d(cav, np.flatnonzero(grow))
    raise MeshError(f"The surface cannot be kept as it is: {len(tris):,} input triangles are not in the Delaunay "
                    f"tetrahedralisation of its vertices and no tetrahedralisation of the cavity around them was "
                    f"found after {GROW_ROUNDS} expansions; mesh without keep_surface.")


def _groups(tz, tris):
    """The missing triangles in groups joined across their missing edges (a coplanar pair whose diagonal the
    mesh has the other way round is one group): each group's border edges are mesh edges, so a cavity
    around a whole group parts into pieces on either side of it."""
    from ..validity import _components

    T, live = _live(tz)
    n = np.int64(tz.n + 1)
    L = T[live]
    me = np.sort(np.concatenate([L[:, [a, b]] for a, b in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))]), axis=1)
    have = np.unique(me[:, 0] * n + me[:, 1])
    m = len(tris)
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    key = e[:, 0] * n + e[:, 1]
    pos = np.minimum(np.searchsorted(have, key), len(have) - 1)
    gone = have[pos] != key
    owner = np.tile(np.arange(m), 3)
    key, owner = key[gone], owner[gone]
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    same = np.flatnonzero(key[1:] == key[:-1])
    root = _components(owner[same], owner[same + 1], m)
    return [np.flatnonzero(root == r) for r in np.unique(root)]


@njit(**_JIT)
def _star(tet, adj, inf, t0, v, seen, stamp, out, k):
    """Append to out[k:] the finite tetrahedra around vertex v, walked from t0 (which holds v) across the faces
    through v; returns the new count."""
    seen[t0] = stamp
    stack = [t0]
    while stack:
        t = stack.pop()
        ghost = False
        for q in range(4):
            if tet[4 * t + q] == inf:
                ghost = True
        if not ghost:
            out[k] = t
            k += 1
        for i in range(4):
            if tet[4 * t + i] == v:
                continue
            u = adj[4 * t + i] >> 2
            if seen[u] != stamp:
                seen[u] = stamp
                stack.append(u)
    return k


@njit(**_JIT)
def _has_face(tet, star, k, a, b, c):
    """Some tetrahedron of star[:k] has a, b and c among its vertices."""
    for j in range(k):
        t = star[j]
        hit = 0
        for q in range(4):
            x = tet[4 * t + q]
            if x == a or x == b or x == c:
                hit += 1
        if hit == 3:
            return True
    return False


class _Stars:
    """The tetrahedra around a vertex, from a hint per vertex kept up to date as fills replace tetrahedra."""

    def __init__(self, tz):
        self.tz = tz
        T, live = _live(tz)
        self.hint = np.full(tz.n, -1, dtype=np.int64)
        slots = np.flatnonzero(live)
        self.hint[T[slots].ravel()] = np.repeat(slots, 4)
        self.seen = np.zeros(len(tz.tet) // 4, dtype=np.int64)
        self.stamp = 0

    def update(self, slots):
        tz = self.tz
        if len(self.hint) < tz.n:
            self.hint = np.concatenate([self.hint, np.full(tz.n - len(self.hint), -1, dtype=np.int64)])
        T = tz.tet.reshape(-1, 4)[slots]
        fin = T != tz.inf
        self.hint[T[fin]] = np.repeat(slots, 4).reshape(-1, 4)[fin]

    def around(self, vs):
        tz = self.tz
        if len(self.seen) < len(tz.tet) // 4:
            self.seen = np.zeros(len(tz.tet) // 4, dtype=np.int64)
        out = np.empty(4096, dtype=np.int64)
        k = 0
        for v in vs:
            t = self.hint[v]
            if t < 0 or tz.tet[4 * t] < 0 or v not in tz.tet[4 * t: 4 * t + 4]:
                nt = int(tz.ctr[0])
                t = int(np.flatnonzero((tz.tet[: 4 * nt].reshape(nt, 4) == v).any(axis=1))[0])
            self.stamp += 1
            if k + 2048 > len(out):
                out = np.concatenate([out, np.empty(len(out), dtype=np.int64)])
            k = _star(tz.tet, tz.adj, tz.inf, t, v, self.seen, self.stamp, out, k)
        return np.unique(out[:k])


def _flip_quad(conf, tris, stars, st):
    """Two missing input triangles (a, b, c), (a, c, d) sharing edge a-c, where the tetrahedralisation has the
    other diagonal b-d (a square's, cocircular): remove b-d by edge removal with a-c in its link's
    triangulation (``_removal``; for a ring of four this is the 4-4 flip), certified and written.  Returns the
    new slots, or None (then the cavity fill recovers them)."""
    shared = np.intersect1d(tris[0], tris[1])
    if len(shared) != 2:
        return None
    a, c = (int(x) for x in shared)
    b = int(np.setdiff1d(tris[0], shared)[0])
    d = int(np.setdiff1d(tris[1], shared)[0])
    tz = conf.tz
    ring = _ring(tz, stars, b, d)
    if not len(ring):
        return None
    newT = _removal(tz, ring, b, d, need=(a, c))
    if newT is None:
        return None
    n = np.int64(tz.n + 2)
    faces, fslot = _front(tz, ring, np.unique(_unoriented(conf.T, n)), n)
    have = _unoriented(newT[:, FACE].reshape(-1, 3), n)
    if not ((fslot >= 0).all() and np.isin(_unoriented(tris, n), have).all()
            and _certify(tz.P[: tz.n], newT, faces, n)):
        return None
    st.cavity += len(ring)
    st.flips += 1
    return _write(tz, ring, newT, fslot)


def recover_constrained(conf, progress=None) -> ConstrainedStats:
    """Make every input triangle of ``conf`` (a ``tet.recover.Conforming``) a face of its tetrahedralisation
    with no point on the surface; see the module docstring.  Returns the counts; a MeshError when a cavity
    cannot be filled after ``GROW_ROUNDS`` expansions.  The missing triangles are recovered one by one, each
    from the tetrahedralisation the earlier fills left (a fill keeps every input triangle already present: it
    is a wall or a border face of the cavity), so each cavity stays small."""
    tz = conf.tz
    tz.walls = KEPT  # from here on protected insertion stops at the marked faces (tet.insertion)
    st = ConstrainedStats()
    miss = _missing(conf)
    st.missing = len(miss)
    if not len(miss):
        return st
    stars = _Stars(tz)
    tol = 1e-12 * conf.scale
    done = 0
    for group in _groups(tz, conf.T[miss]):
        if progress is not None:
            progress.update("constrained recovery", min(0.9, done / len(miss)))
        done += len(group)
        tris = conf.T[miss[group]]
        if len(tris) == 2:
            slots = _flip_quad(conf, tris, stars, st)
            if slots is not None:
                stars.update(slots)
                continue
        nt = int(tz.ctr[0])
        inc = np.zeros(nt, dtype=np.bool_)
        left = []
        for tri in tris:
            seeds = stars.around(tri)
            if _has_face(tz.tet, seeds, len(seeds), tri[0], tri[1], tri[2]):
                continue  # an earlier fill made it
            left.append(tri)
            first = np.full(1, -1, dtype=np.int64)
            _cavity(tz.P, tz.tet, tz.adj, nt, tz.inf, tri[None].astype(np.int64), seeds,
                    np.array([0, len(seeds)], dtype=np.int64), tol, inc, first)
            if first[0] < 0:  # cut by no tetrahedron in floating point: its corners' stars hold it
                inc[seeds] = True
        if not left:
            continue
        slots = _fill(conf, np.flatnonzero(inc), np.array(left, dtype=np.int64), st)
        stars.update(slots)
    # slivers the Delaunay tetrahedralisation has on quads planar only up to rounding (their input triangles
    # present, so no cavity above took them): each one in the material is filled again with its neighbours, no
    # flat tetrahedron
    from .aft import _mean_ratio

    # only the material's matter (those outside are dropped with the outside): the regions are flooded first
    conf.mark()
    conf.classify()
    T, live = _live(tz)
    slots = np.flatnonzero(live & (tz.region[: len(T)] > 0))
    flat = slots[_mean_ratio(tz.P, T[slots]) < ETA_FLAT]
    ne = 1 << 32  # edge keys a * ne + b: room for the points fills add
    edge_keys = set((conf.E[:, 0] * ne + conf.E[:, 1]).tolist())
    for t in flat.tolist():
        row = tz.tet[4 * t: 4 * t + 4].copy()
        if row[0] < 0 or (row == tz.inf).any() or _mean_ratio(tz.P, row[None])[0] >= ETA_FLAT:
            continue  # an earlier fill took it
        # removing the quad's other diagonal takes the sliver out: by edge removal (the ring's link triangulated,
        # no new point); the cavity fills tried after it here (the ring, then the sliver's neighbours with a
        # point) took 10 ms each and almost never succeeded where the removal does not (1 of 218 on the torus
        # 32 x 16), and their points next to the surface made refinement cascade: the rest is left to
        # refinement's points, then take_flat
        done, _, _, _, _ = _remove_diagonal(conf, t, stars, st, edge_keys, ne)
        if done is not None:
            stars.update(done)
            st.slivers += 1
        else:
            st.slivers_left += 1  # refinement's points take most out; take_flat the rest, else the mesher refuses
    conf.dirty = np.ones(len(tz.P), dtype=np.bool_)
    return st


def take_flat(conf) -> int:
    """After refinement: every tetrahedron of the material still flatter than ``front.ETA_FLAT`` (a sliver on a
    quad planar only up to rounding that neither the sliver pass nor refinement's points took out) is taken out
    by an edge removal or one interior point (``_take_out``), then the new faces are marked and the regions
    flooded.  Returns how many it took out (the mesher refuses a mesh that keeps one)."""
    from .aft import _mean_ratio

    tz = conf.tz
    if conf.constrained is None:
        conf.constrained = ConstrainedStats()
    st = conf.constrained
    T, live = _live(tz)
    slots = np.flatnonzero(live & (tz.region[: len(T)] > 0))
    flat = slots[_mean_ratio(tz.P, T[slots]) < ETA_FLAT]
    if not len(flat):
        return 0
    stars = _Stars(tz)
    ne = 1 << 32
    edge_keys = set((conf.E[:, 0] * ne + conf.E[:, 1]).tolist())
    done = 0
    for t in flat.tolist():
        row = tz.tet[4 * t: 4 * t + 4]
        if row[0] < 0 or (row == tz.inf).any() or _mean_ratio(tz.P, row[None])[0] >= ETA_FLAT:
            continue  # an earlier fill took it
        slots = _take_out(conf, t, stars, st, edge_keys, ne)
        if slots is not None:
            stars.update(slots)
            done += 1
    st.slivers += done
    if done:
        tz.walls = KEPT  # no longer Delaunay (when nothing was missing, the recovery left it so)
        conf.mark()
        conf.classify()
        conf.dirty = np.ones(len(tz.P), dtype=np.bool_)
    return done
