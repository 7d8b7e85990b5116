"""Mesh optimisation of triangle and quad meshes, planar or on a surface.

    smooth.laplacian(mesh)              nodes toward the centroid of their neighbours
    smooth.optimize(mesh)               nodes where the worst element of their star is best
    swap.delaunay_flips(mesh)           Lawson flips until every free edge is locally Delaunay
    swap.quality_flips(mesh)            flips that raise the worse triangle of a pair
    swap.merge_short_edges(mesh, h)     edge collapse of edges shorter than h

Every operation takes a ``Mesh`` and returns a new one; the input is never
modified.  The functions are also reachable as ``meshcore.optimize.<name>``;
the numba kernels load with their module on first use.

What a node may do is decided once, here, for every operation:

- **fixed**: nodes classified on a model vertex (``point_entity`` dim 0),
  nodes of vertex cells, nodes given in ``fixed``, and every node on a
  *curve* (see below) that is not a sliding node;
- **sliding**: a node classified on a model edge (dim 1) with exactly two
  curve edges at it, both to nodes on the same model edge or on a model
  vertex.  It may move only along the straight segment between those two
  neighbours, and only when it is exactly collinear with them and strictly
  between them (exact ``orient2d`` on the coordinate planes); its new
  position must pass the same exact test, so the curve, as a point set, is
  unchanged;
- **free**: every other node (the interior of a region).  On a surface, a free
  node moves in the tangent plane of its star.

Curve edges: boundary edges (one element), non-manifold or misoriented edges,
edges of line cells (input segments), edges between elements of different
region entities, and on surfaces edges whose two elements' normals differ by
more than ``feature_angle``.  Unclassified boundary nodes are therefore fixed:
without classification the boundary's geometry is not known.

Element quality, the one the operations protect and raise: the chosen metric
for triangles (``radius_ratio`` by default, also ``scaled_jacobian`` or
``shape_ratio``), ``scaled_jacobian`` for quads (the metric that sees a reflex
corner), both as ``meshcore.quality`` defines them; it is negative for an
element that is inverted against the mesh's orientation (planar: the majority
orientation; surface: each element's normal in the input).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module

import numpy as np

from ..errors import MeshError
from ..mesh import Mesh

FIXED, SLIDING, FREE = 0, 1, 2
METRIC_CODES = {"radius_ratio": 0, "scaled_jacobian": 1, "shape_ratio": 2}
# A change must raise a worst quality by this much to count (qualities are <= 1): it covers the
# rounding differences between the kernels and meshcore.quality, so the guarantees hold for the latter.
MARGIN = 1e-12
FEATURE_ANGLE = 20.0

_LAZY = {
    "laplacian": ".smooth",
    "optimize": ".smooth",
    "polish": ".smooth",
    "delaunay_flips": ".swap",
    "quality_flips": ".swap",
    "merge_short_edges": ".swap",
    "smooth": ".smooth",
    "swap": ".swap",
}


def __getattr__(name):
    if name in _LAZY:
        mod = import_module(_LAZY[name], __name__)
        return mod if name in ("smooth", "swap") else getattr(mod, name)
    raise AttributeError(f"module 'meshcore.optimize' has no attribute {name!r}")


__all__ = ["laplacian", "optimize", "polish", "delaunay_flips", "quality_flips", "merge_short_edges", "element_quality",
           "smooth", "swap"]


# -- the mesh as the kernels see it ---------------------------------------------------------------


def metric_code(metric: str) -> int:
    if metric not in METRIC_CODES:
        raise MeshError(f"'{metric}' cannot drive optimisation; choose one of {', '.join(METRIC_CODES)}.")
    return METRIC_CODES[metric]


def elements(mesh: Mesh):
    """(E, entity): the elements as an (m, 4) int64 array, triangles padded with -1, in global element order."""
    if not isinstance(mesh, Mesh):
        raise MeshError("Optimisation needs a meshcore.Mesh.")
    if mesh.dim != 2:
        raise MeshError(f"Optimisation works on triangle and quad meshes; this mesh's elements have dimension "
                        f"{mesh.dim}.")
    parts, ents = [], []
    for bi in mesh.element_blocks():
        b = mesh.cells[bi]
        if b.type == "triangle":
            parts.append(np.column_stack([b.data, np.full(len(b), -1, np.int64)]))
        elif b.type == "quad":
            parts.append(b.data)
        else:
            raise MeshError(f"Optimisation works on triangles and quads; the mesh has {b.type} elements.")
        ents.append(b.entity)
    if not np.isfinite(mesh.points).all():
        raise MeshError("The mesh has NaN or infinite coordinates.")
    return np.ascontiguousarray(np.concatenate(parts), dtype=np.int64), np.concatenate(ents)


@dataclass
class EdgeTable:
    """Unique undirected edges of the elements and who uses them.

    ``edges`` (F, 2) smaller node first; ``count`` sides per edge; ``owner`` (F, 2) the first two
    elements; ``side_edge``, ``side_elem``, ``side_from``, ``side_to`` one entry per element side
    (element-major, local side order), the side oriented as its element runs.
    """

    edges: np.ndarray
    count: np.ndarray
    owner: np.ndarray
    side_edge: np.ndarray
    side_elem: np.ndarray
    side_from: np.ndarray
    side_to: np.ndarray


def edge_table(E: np.ndarray, n: int) -> EdgeTable:
    """The EdgeTable of padded elements E over n nodes: one stable argsort of int64 keys."""
    m = len(E)
    quad = E[:, 3] >= 0
    nxt = np.column_stack([E[:, 1], E[:, 2], np.where(quad, E[:, 3], E[:, 0]), E[:, 0]])
    valid = np.ones((m, 4), dtype=bool)
    valid[:, 3] = quad
    sa, sb = E[valid], nxt[valid]
    selem = np.nonzero(valid)[0].astype(np.int64)
    lo, hi = np.minimum(sa, sb), np.maximum(sa, sb)
    key = lo * n + hi
    order = np.argsort(key, kind="stable")
    sk = key[order]
    new = np.ones(len(sk), dtype=bool)
    new[1:] = sk[1:] != sk[:-1]
    eid = np.empty(len(sk), dtype=np.int64)
    eid[order] = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    count = np.diff(np.append(starts, len(sk)))
    first = order[starts]
    owner = np.full((len(starts), 2), -1, dtype=np.int64)
    owner[:, 0] = selem[first]
    two = count >= 2
    owner[two, 1] = selem[order[starts[two] + 1]]
    return EdgeTable(np.column_stack([lo[first], hi[first]]), count, owner, eid, selem, sa, sb)


def _cross(u, v):
    return np.column_stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1], u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                            u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]])


def _vector_areas(P, E):
    """(m, 3) vector area of each element: half the cross product of the sides (triangle) or diagonals (quad)."""
    out = np.empty((len(E), 3))
    quad = E[:, 3] >= 0
    for rows, q in ((np.flatnonzero(~quad), False), (np.flatnonzero(quad), True)):
        if len(rows) == 0:
            continue
        F = E[rows]
        a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
        out[rows] = 0.5 * (_cross(c - a, P[F[:, 3]] - b) if q else _cross(b - a, c - a))
    return out


def _csr(keys: np.ndarray, values: np.ndarray, n: int):
    """(ptr, vals): values grouped by key 0..n-1, in stable order."""
    order = np.argsort(keys, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys, minlength=n), out=ptr[1:])
    return ptr, np.ascontiguousarray(values[order], dtype=np.int64)


@dataclass
class Prepared:
    """Everything the kernels need, as flat arrays (see the module docstring for the rules)."""

    E: np.ndarray  # (m, 4) elements, -1 padded
    entity: np.ndarray  # (m,) element entity
    planar: bool  # all z equal: exact orient2d decides orientation
    sign: float  # planar: +1 counter-clockwise about +z, -1 clockwise (majority)
    refn: np.ndarray  # (m, 3) unit reference normal of each element
    table: EdgeTable
    curve: np.ndarray  # (F,) bool: the edge is a curve edge
    kind: np.ndarray  # (n,) int8 FIXED / SLIDING / FREE
    cnb: np.ndarray  # (n, 2) the two curve neighbours of a sliding node, -1 elsewhere
    nptr: np.ndarray  # node -> elements CSR
    nel: np.ndarray
    aptr: np.ndarray  # node -> neighbours (through element edges) CSR
    adj: np.ndarray


def _node_mask(fixed, n):
    if fixed is None:
        return np.zeros(n, dtype=bool)
    f = np.asarray(fixed)
    if f.dtype == bool:
        if f.shape != (n,):
            raise MeshError(f"The fixed mask has {f.size} entries for {n} nodes.")
        return f.copy()
    f = f.astype(np.int64).ravel()
    if len(f) and (f.min() < 0 or f.max() >= n):
        raise MeshError(f"A fixed node index is out of range (the mesh has {n} nodes).")
    mask = np.zeros(n, dtype=bool)
    mask[f] = True
    return mask


def prepare(mesh: Mesh, fixed=None, slide: bool = True, feature_angle: float = FEATURE_ANGLE) -> Prepared:
    """The flat arrays of ``mesh`` and the role of each node; see the module docstring."""
    E, entity = elements(mesh)
    P = mesh.points
    n = len(P)
    planar = bool(np.all(P[:, 2] == P[0, 2])) if n else True
    va = _vector_areas(P, E)
    if planar:
        sign = 1.0 if (va[:, 2] > 0).sum() >= (va[:, 2] < 0).sum() else -1.0
        refn = np.zeros((len(E), 3))
        refn[:, 2] = sign
    else:
        sign = 1.0
        ln = np.linalg.norm(va, axis=1, keepdims=True)
        refn = np.divide(va, ln, out=np.zeros_like(va), where=ln > 0)
    t = edge_table(E, n)
    o0, o1 = t.owner[:, 0], t.owner[:, 1]
    curve = t.count != 2
    two = ~curve
    curve[two] |= entity[o0[two]] != entity[o1[two]]
    # misoriented: the two sides run the same way
    first_side = np.full(len(t.edges), -1, dtype=np.int64)
    first_side[t.side_edge[::-1]] = np.arange(len(t.side_edge))[::-1]
    other = np.full(len(t.edges), -1, dtype=np.int64)
    later = np.arange(len(t.side_edge)) != first_side[t.side_edge]
    other[t.side_edge[later]] = np.flatnonzero(later)
    ok2 = two & (other >= 0)
    curve[ok2] |= t.side_from[first_side[ok2]] == t.side_from[other[ok2]]
    if not planar and feature_angle is not None:
        cosf = np.cos(np.radians(float(feature_angle)))
        curve[two] |= (refn[o0[two]] * refn[o1[two]]).sum(axis=1) < cosf
    lines = [b.data for b in mesh.cells if b.type == "line" and len(b)]
    if lines:
        L = np.concatenate(lines)
        lkey = np.minimum(L[:, 0], L[:, 1]) * n + np.maximum(L[:, 0], L[:, 1])
        curve |= np.isin(t.edges[:, 0] * n + t.edges[:, 1], lkey)

    kind = np.full(n, FREE, dtype=np.int8)
    used = np.zeros(n, dtype=bool)
    used[E[E >= 0]] = True
    pe = mesh.point_entity
    hard = ~used | (pe[:, 0] == 0) | _node_mask(fixed, n)
    for b in mesh.cells:
        if b.type == "vertex":
            hard[b.data.ravel()] = True
    ce = t.edges[curve]
    deg = np.bincount(ce.ravel(), minlength=n)
    kind[hard | (deg > 0) | (pe[:, 0] == 1)] = FIXED
    cnb = np.full((n, 2), -1, dtype=np.int64)
    if slide and len(ce):
        both = np.concatenate([ce, ce[:, ::-1]])
        cptr, cval = _csr(both[:, 0], both[:, 1], n)
        cand = np.flatnonzero(~hard & (deg == 2) & (pe[:, 0] == 1))
        nb = np.column_stack([cval[cptr[cand]], cval[cptr[cand] + 1]])
        same = np.ones(len(cand), dtype=bool)
        for j in range(2):
            w = nb[:, j]
            same &= (pe[w, 0] == 0) | ((pe[w, 0] == 1) & (pe[w, 1] == pe[cand, 1]))
        same &= nb[:, 0] != nb[:, 1]
        kind[cand[same]] = SLIDING
        cnb[cand[same]] = nb[same]

    corner = E >= 0
    nptr, nel = _csr(E[corner], np.nonzero(corner)[0], n)
    both = np.concatenate([t.edges, t.edges[:, ::-1]])
    aptr, adj = _csr(both[:, 0], both[:, 1], n)
    return Prepared(E, entity, planar, sign, np.ascontiguousarray(refn), t, curve, kind, cnb, nptr, nel, aptr, adj)


def element_quality(mesh: Mesh, metric: str = "radius_ratio", prep: Prepared | None = None) -> np.ndarray:
    """The quality the optimisers use, per element in global order: ``metric`` for triangles,
    ``scaled_jacobian`` for quads, as ``meshcore.quality.measure`` computes them, negative for an
    element inverted against the mesh's orientation (see the module docstring)."""
    from .. import quality

    metric_code(metric)
    p = prepare(mesh) if prep is None else prep
    tri = p.E[:, 3] < 0
    q = np.where(tri, quality.measure(mesh, metric, normal=p.refn), quality.measure(mesh, "scaled_jacobian",
                                                                                     normal=p.refn))
    facing = (_vector_areas(mesh.points, p.E) * p.refn).sum(axis=1) > 0
    return np.where(tri & ~facing, -np.abs(q), q)


def floor_quality(mesh: Mesh, metric: str, prep: Prepared) -> float:
    """The input's worst quality plus MARGIN: no element an operation changes may end below it."""
    q = element_quality(mesh, metric, prep)
    return float(np.min(q)) + MARGIN if len(q) else 0.0


def with_points(mesh: Mesh, P: np.ndarray) -> Mesh:
    out = mesh.copy()
    out.points = np.ascontiguousarray(P, dtype=np.float64)
    return out
