"""The input of a volume mesher: closed, consistently oriented triangle shells, and how they nest.

    surface = closed_surface(mesh)      # a ClosedSurface; surface.ok, surface.summary(), surface.message()
    surface.shells, surface.depth, surface.parent, surface.region_of_shell

A volume mesher needs the boundary of a solid: every edge shared by exactly
two triangles that run it in opposite directions (watertight and
consistently oriented), every vertex's triangles one fan (no bow-ties), no
degenerate triangle, no two triangles crossing.  ``closed_surface`` finds
each defect with its location (open edges and vertex fans here;
``meshcore.validity`` for edges of three or more faces, orientation,
degeneracy, coincident nodes and intersections) and
says so in one sentence; nothing is repaired.  Polygons are split into fans
first.

On a valid input it splits the triangles into shells (connected through
edges) and nests them by the generalised winding number: the solid angle
that shell j subtends at a vertex of shell i, over 4 pi, is +-1 when that
vertex is inside j and 0 outside (exact up to rounding for a closed shell,
and shells do not touch).  ``depth[i]`` counts the shells around shell i:
even depth bounds material, odd depth a cavity (as holes by nesting in the
plane), and ``region_of_shell[i]`` is the material region a shell bounds on
its inner side (-1 for a cavity).  ``volume[i]`` is the signed volume the
shell encloses: positive when its triangles face outwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import topology, validity
from ..errors import MeshError
from ..mesh import CellBlock, Mesh
from ..validity import _components  # the union-find kernel domain.py and planar.py use too


def triangles_of(mesh: Mesh) -> np.ndarray:
    """The surface's faces as triangles: triangles as they are, quads and polygons split into fans."""
    parts = []
    for b in mesh.cells:
        if b.dim != 2 or not len(b):
            continue
        d = b.data
        k = d.shape[1]
        for j in range(1, k - 1):
            parts.append(d[:, [0, j, j + 1]])
    if not parts:
        raise MeshError("The surface has no faces: a volume mesher needs the closed surface of a solid.")
    return np.ascontiguousarray(np.concatenate(parts), dtype=np.int64)


def nonmanifold_vertices(T: np.ndarray, n: int) -> np.ndarray:
    """Vertices whose triangles form more than one fan (edge-connected group around the vertex): bow-ties."""
    m = len(T)
    # corner c = 3 t + k at vertex T[t, k]; around that vertex the triangle has the two edges to its neighbours
    corner_v = T.ravel()
    nxt = T[:, [1, 2, 0]].ravel()
    prv = T[:, [2, 0, 1]].ravel()
    # two corners at the same vertex are in one fan when their triangles share an edge through the vertex:
    # key (vertex, other end of the edge)
    keys = np.concatenate([corner_v * n + nxt, corner_v * n + prv])
    owner = np.concatenate([np.arange(3 * m), np.arange(3 * m)])
    order = np.argsort(keys, kind="stable")
    ks = keys[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    roots = _components(owner[order[same]], owner[order[same + 1]], 3 * m)
    fans = np.unique(corner_v * (3 * m) + roots)  # one key per (vertex, fan): roots are corner ids < 3 m
    count = np.bincount(fans // (3 * m), minlength=n)
    return np.flatnonzero(count > 1)


def shells_of(T: np.ndarray, n: int) -> list:
    """Triangle index arrays of the edge-connected components."""
    m = len(T)
    e = np.sort(np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    key = e[:, 0] * n + e[:, 1]
    tri = np.tile(np.arange(m), 3)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    root = _components(tri[order[same]], tri[order[same + 1]], m)
    return [np.flatnonzero(root == r) for r in np.unique(root)]


def winding_number(P: np.ndarray, T: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Sum over the triangles of the solid angle at each query point q (k, 3), over 4 pi (Van Oosterom and
    Strackee's formula): +1 inside an outward-facing closed shell, -1 inside an inward one, 0 outside."""
    out = np.zeros(len(q))
    for s in range(0, len(T), 20000):  # in blocks, to bound memory
        A, B, C = (P[T[s:s + 20000, i]][None, :, :] - q[:, None, :] for i in range(3))
        a, b, c = (np.linalg.norm(X, axis=2) for X in (A, B, C))
        det = np.einsum("qtk,qtk->qt", A, np.cross(B, C))
        den = (a * b * c + np.einsum("qtk,qtk->qt", A, B) * c + np.einsum("qtk,qtk->qt", B, C) * a
               + np.einsum("qtk,qtk->qt", C, A) * b)
        out += (2.0 * np.arctan2(det, den)).sum(axis=1)
    return out / (4.0 * np.pi)


@dataclass
class ClosedSurface:
    """What ``closed_surface`` found; see the module docstring."""

    triangles: np.ndarray
    report: validity.ValidityReport
    open_edges: np.ndarray
    bowtie_vertices: np.ndarray
    shells: list = field(default_factory=list)
    volume: np.ndarray = None
    depth: np.ndarray = None
    parent: np.ndarray = None
    region_of_shell: np.ndarray = None

    @property
    def ok(self) -> bool:
        return self.report.valid and not len(self.open_edges) and not len(self.bowtie_vertices)

    def summary(self) -> list:
        """Sentences: the verdict and each defect with examples (validity's), then the shells."""
        lines = [] if self.report.valid else self.report.summary()
        if len(self.open_edges):
            e = self.open_edges
            shown = ", ".join(f"{a}-{b}" for a, b in e[:5].tolist()) + (f" and {len(e) - 5:,} more" if len(e) > 5 else "")
            lines.append(f"{len(e):,} open boundary edges (used by one face only): {shown}.")
        if len(self.bowtie_vertices):
            v = self.bowtie_vertices
            shown = ", ".join(str(int(x)) for x in v[:5]) + (f" and {len(v) - 5:,} more" if len(v) > 5 else "")
            lines.append(f"{len(v):,} non-manifold vertices (their faces meet only at the vertex): {shown}.")
        if self.ok:
            cav = int(np.count_nonzero(self.region_of_shell < 0))
            lines.append(f"A closed surface: {len(self.shells)} shell(s), {len(self.shells) - cav} bounding material, "
                         f"{cav} cavit{'y' if cav == 1 else 'ies'}.")
        return lines

    def message(self) -> str:
        """One sentence for the user: what is wrong first, or that the surface is closed."""
        r = self.report
        if len(self.open_edges):
            return (f"The surface is not closed: {len(self.open_edges):,} open boundary edges (it has holes); a "
                    "volume mesh needs a watertight surface.")
        for name, what in (("nonmanifold_facets", "edges shared by more than two faces"),
                           ("misoriented_facets", "edges where neighbouring faces disagree on orientation"),
                           ("degenerate_elements", "degenerate faces (zero area)"),
                           ("duplicate_nodes", "coincident vertices"),
                           ("intersecting_elements", "pairs of faces that cross each other")):
            a = getattr(r, name)
            if len(a):
                return f"The surface is not closed and clean: {len(a):,} {what}; a volume mesh needs a watertight, " \
                       "consistently oriented surface without self-intersections."
        if len(self.bowtie_vertices):
            return (f"The surface has {len(self.bowtie_vertices):,} non-manifold vertices (faces meeting only at a "
                    "vertex); separate them before meshing the volume.")
        return self.summary()[-1]


def closed_surface(mesh: Mesh, tol: float = validity.TOL) -> ClosedSurface:
    """Check that ``mesh``'s faces bound solids, and nest their shells; see the module docstring."""
    if not np.isfinite(mesh.points).all():
        raise MeshError("The surface has NaN or infinite coordinates.")
    T = triangles_of(mesh)
    P = np.asarray(mesh.points, dtype=np.float64)
    surf = Mesh(P, [CellBlock("triangle", T)])
    # the verdict first, without validity's size and shape statistics; a defective surface gets the full
    # report (its summary describes the mesh too)
    report = validity.check(surf, tol, classify=False)
    if not report.valid:
        report = validity.check(surf, tol)
    bowties = nonmanifold_vertices(T, len(P))
    # an edge of a closed surface is used by two triangles: only when some edge is used once are the open
    # edges read out (oriented, as topology gives them)
    e = np.sort(np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    _, uses = np.unique(e[:, 0] * len(P) + e[:, 1], return_counts=True)
    open_edges = topology.boundary_facets(surf)[:, :2] if (uses == 1).any() else np.zeros((0, 2), dtype=np.int64)
    out = ClosedSurface(T, report, open_edges, bowties)
    if not out.ok:
        return out
    out.shells = shells_of(T, len(P))
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))
    out.volume = np.array([vol6[s].sum() / 6.0 for s in out.shells])
    k = len(out.shells)
    # winding of every shell around one vertex of every other shell (shells do not touch: checked above)
    probe = P[np.array([T[s[0], 0] for s in out.shells])]
    inside = np.zeros((k, k), dtype=bool)  # inside[i, j]: shell i lies inside shell j
    for j, s in enumerate(out.shells):
        w = winding_number(P, T[s], probe)
        inside[:, j] = np.abs(w) > 0.5
        inside[j, j] = False
    out.depth = inside.sum(axis=1)
    # the parent is the innermost shell around: the one of largest depth among those containing it
    out.parent = np.array([int(np.flatnonzero(inside[i])[np.argmax(out.depth[inside[i]])]) if inside[i].any()
                           else -1 for i in range(k)])
    out.region_of_shell = np.where(out.depth % 2 == 0, np.arange(k) + 1, -1)
    return out
