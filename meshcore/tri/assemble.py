"""From a method's triangles to the classified planar Mesh every planar method returns.

    assemble(domain, points, triangles) -> Mesh
    classified_mesh(points, triangles, lines, line_entity, attribute) -> Mesh

A planar method ends with points and counter-clockwise triangles; what the
user gets is the same layout whichever method made them (the layout of
``cdt``):

- a "triangle" block whose entity id is the region attribute (its rank among
  the distinct values when not whole), with the attribute itself as cell
  data "region";
- a "line" block, one line per segment piece, whose entity id is the
  segment's marker (the model edge), with NaN "region";
- nodes classified (1, marker) when on a segment (the smallest marker where
  segments meet), else (2, region entity).

``assemble`` takes a domain whose segments are already edges of the mesh
(the discretised boundary: the first ``len(domain.points)`` points are the
domain's, in order) and finds each triangle's region as Triangle does: the
triangles reachable from a region's seed without crossing a segment take
its attribute, later rows winning, the rest attribute 0.  A segment in a hole
or outside the domain (no triangle at its midpoint) gets no line, as in the
CDT; one inside the meshed part that is not an edge of the triangles is an
error of the method, raised, never silently dropped.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..domain import PlanarDomain
from ..errors import MeshError
from ..mesh import CellBlock, Mesh


def entity_ids(attr: np.ndarray) -> np.ndarray:
    """Region attributes as entity ids: the attribute itself when whole, else its rank among the distinct values."""
    if len(attr) == 0:
        return np.zeros(0, dtype=np.int32)
    if np.all(attr == np.round(attr)) and np.abs(attr).max() < 2 ** 31:
        return attr.astype(np.int32)
    return np.unique(attr, return_inverse=True)[1].reshape(-1).astype(np.int32)


def classified_mesh(points, triangles, lines, line_entity, attribute) -> Mesh:
    """The planar Mesh layout (see the module docstring) from its arrays; points (n, 2) or (n, 3)."""
    P = np.asarray(points, dtype=np.float64)
    T = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    L = np.asarray(lines, dtype=np.int64).reshape(-1, 2)
    le = np.asarray(line_entity, dtype=np.int32)
    attr = np.asarray(attribute, dtype=np.float64)
    tri_entity = entity_ids(attr)
    N = len(P)
    pe = np.full((N, 2), -1, dtype=np.int32)
    pe[T.ravel(), 0] = 2
    pe[T.ravel(), 1] = np.repeat(tri_entity, 3)
    if len(L):
        big = np.iinfo(np.int32).max
        mk = np.full(N, big, dtype=np.int64)
        np.minimum.at(mk, L.ravel(), np.repeat(le.astype(np.int64), 2))
        on = mk < big
        pe[on, 0] = 1
        pe[on, 1] = mk[on]
    return Mesh(P, [CellBlock("triangle", T, tri_entity), CellBlock("line", L, le)],
                cell_data={"region": [attr, np.full(len(L), np.nan)]}, point_entity=pe)


@njit(cache=True, nogil=True)
def _flood(nbr, blocked, start, label, value):
    """Give ``value`` to every triangle reachable from ``start`` through edges that are not blocked."""
    stack = np.empty(len(label) + 1, dtype=np.int64)
    seen = np.zeros(len(label), dtype=np.bool_)
    stack[0] = start
    top = 1
    seen[start] = True
    while top > 0:
        top -= 1
        t = stack[top]
        label[t] = value
        for k in range(3):
            e = 3 * t + k
            u = nbr[e]
            if u >= 0 and not blocked[e] and not seen[u]:
                seen[u] = True
                stack[top] = u
                top += 1


@njit(cache=True, nogil=True, inline="always")
def _probe(table, key, mask):
    """The slot of ``key`` in the open-addressing ``table`` (-1 for empty), or the empty slot it would take."""
    i = (key * 0x9E3779B1) & mask
    while table[i] != -1 and table[i] != key:
        i = (i + 1) & mask
    return i


@njit(cache=True, nogil=True)
def _edge_links(T, seg, n):
    """(nbr, blocked, found): for each edge e = 3 t + k (corner k to k + 1) the triangle across it (-1 on
    the border), whether it lies on a segment, and for each segment whether it is an edge at all.

    Edges are matched by their undirected key lo n + hi in an open-addressing table that keeps the latest
    edge of each key: each edge is linked with the one before it of the same key, in edge order (two for an
    inner edge; a chain if more than two triangles share one).  Linear in the mesh."""
    m = T.shape[0]
    size = 16
    while size < 2 * (3 * m + seg.shape[0]):
        size *= 2
    mask = size - 1
    keys = np.full(size, -1, dtype=np.int64)
    last = np.empty(size, dtype=np.int64)
    nbr = np.full(3 * m, -1, dtype=np.int64)
    for e in range(3 * m):
        a, b = T[e // 3, e % 3], T[e // 3, (e % 3 + 1) % 3]
        key = min(a, b) * n + max(a, b)
        i = _probe(keys, key, mask)
        if keys[i] == key:
            f = last[i]
            nbr[f] = e // 3
            nbr[e] = f // 3
        keys[i] = key
        last[i] = e
    found = np.zeros(seg.shape[0], dtype=np.bool_)
    skeys = np.full(size, -1, dtype=np.int64)
    for s in range(seg.shape[0]):
        key = min(seg[s, 0], seg[s, 1]) * n + max(seg[s, 0], seg[s, 1])
        found[s] = keys[_probe(keys, key, mask)] == key
        if found[s]:
            skeys[_probe(skeys, key, mask)] = key
    blocked = np.zeros(3 * m, dtype=np.bool_)
    for e in range(3 * m):
        a, b = T[e // 3, e % 3], T[e // 3, (e % 3 + 1) % 3]
        key = min(a, b) * n + max(a, b)
        blocked[e] = skeys[_probe(skeys, key, mask)] == key
    return nbr, blocked, found


def _locate(P, T, x, y):
    """Index of a triangle containing (x, y) (closed), or -1."""
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]

    def side(p, q):
        return (q[:, 0] - p[:, 0]) * (y - p[:, 1]) - (q[:, 1] - p[:, 1]) * (x - p[:, 0])

    hit = np.flatnonzero((side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0))
    return int(hit[0]) if len(hit) else -1


def assemble(domain: PlanarDomain, points, triangles) -> Mesh:
    """The classified Mesh of ``triangles`` over ``points`` meshing ``domain``; see the module docstring.

    Points no triangle uses are dropped (the rest keep their order).
    """
    P = np.ascontiguousarray(np.asarray(points, dtype=np.float64)[:, :2])
    T = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)
    n = len(P)
    if len(T) == 0:
        raise MeshError("The method produced no triangle.")
    seg = np.ascontiguousarray(domain.segments, dtype=np.int64)
    nbr, blocked, found = _edge_links(T, seg, np.int64(n))
    for i in np.flatnonzero(~found):
        # a segment in a hole or outside has no triangle at its midpoint and no line; one inside is an error
        mx, my = P[seg[i]].mean(axis=0)
        if _locate(P, T, mx, my) >= 0:
            raise MeshError(f"Internal error: segment {i} ({seg[i, 0]}-{seg[i, 1]}) is not an edge of the mesh; "
                            "please report the domain that caused it.")
    seg, markers = seg[found], domain.segment_markers[found]

    regions = np.asarray(domain.regions, dtype=np.float64).reshape(-1, 4)
    label = np.full(len(T), -1, dtype=np.int64)
    for r, (x, y, _, _) in enumerate(regions):
        t = _locate(P, T, x, y)
        if t >= 0:
            _flood(nbr, blocked, np.int64(t), label, np.int64(r))
    attr = np.where(label >= 0, regions[np.maximum(label, 0), 2] if len(regions) else 0.0, 0.0)

    used = np.zeros(n, dtype=bool)
    used[T.ravel()] = True
    node = np.cumsum(used) - 1
    return classified_mesh(P[used], node[T], node[seg], markers, attr)
