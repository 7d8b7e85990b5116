"""Boundary tags of a volume mesh: the model faces of its input surface, carried to its boundary triangles.

    label = model_faces(sizes, corners, n_points, barriers, keys)   # (f,) model face 1..k of each input face
    tag = transfer(mesh_points, boundary, surface_points, surface_triangles, triangle_tag)

A model face is a maximal set of input faces connected through edges that are not barriers: an edge is a
barrier when it is listed in ``barriers`` (sharp edges) or when the faces on its two sides differ in any of
the per-face ``keys`` (material index, face set).  Model faces are numbered 1..k in the order of their first
face, so an untagged closed surface is one model face, 1.

A volume mesher (``tet.stuffing``) places every boundary node on the input surface, so each boundary triangle
lies within its longest edge g of the surface: its centroid is within g of a node.  ``transfer`` gives each
boundary triangle the tag of the input triangle nearest its centroid, found among the input triangles binned
within g of the centroid's grid cell (the exact closest-point distance; any input triangle is tried when the
cell holds none).  A boundary triangle that spans a sharp model edge takes the side its centroid is nearer.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..validity import _components  # the union-find kernel surface.py uses
from .stuffing import _bin_triangles, _closest_sq  # the triangle grid and closest-point kernels


def model_faces(sizes, corners, n_points: int, barriers=None, keys=()) -> np.ndarray:
    """(f,) int64 model face id (1..k) of each face (``sizes[f]`` corners in ``corners``); see the module."""
    sizes = np.asarray(sizes, dtype=np.int64)
    corners = np.asarray(corners, dtype=np.int64)
    f = len(sizes)
    if f == 0:
        return np.zeros(0, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    nxt = np.arange(len(corners)) + 1
    nxt[starts + sizes - 1] = starts
    a, b = corners, corners[nxt]
    face = np.repeat(np.arange(f), sizes)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    edge_key = lo * n_points + hi
    blocked = np.zeros(len(edge_key), dtype=bool)
    if barriers is not None and len(barriers):
        B = np.sort(np.asarray(barriers, dtype=np.int64).reshape(-1, 2), axis=1)
        blocked = np.isin(edge_key, B[:, 0] * n_points + B[:, 1])
    order = np.argsort(edge_key, kind="stable")
    ks = edge_key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])  # consecutive corners on one edge: its two (or more) faces
    u, v = face[order[pair]], face[order[pair + 1]]
    join = ~blocked[order[pair]]
    for k in keys:
        k = np.asarray(k)
        join &= k[u] == k[v]
    root = _components(u[join], v[join], f)
    _, first, inverse = np.unique(root, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(1, len(first) + 1)  # numbered by first face
    return rank[inverse.ravel()]


@njit(cache=True, nogil=True)
def _nearest(Q, P, T, origin, g, n, start, items):
    out = np.full(Q.shape[0], -1, dtype=np.int64)
    for q in range(Q.shape[0]):
        i = min(max(int(np.floor((Q[q, 0] - origin[0]) / g)), 0), n[0] - 1)
        j = min(max(int(np.floor((Q[q, 1] - origin[1]) / g)), 0), n[1] - 1)
        k = min(max(int(np.floor((Q[q, 2] - origin[2]) / g)), 0), n[2] - 1)
        cell = (i * n[1] + j) * n[2] + k
        best = np.inf
        for s in range(start[cell], start[cell + 1]):
            t = items[s]
            d, _ = _closest_sq(Q[q, 0], Q[q, 1], Q[q, 2], P, T[t, 0], T[t, 1], T[t, 2])
            if d < best:
                best = d
                out[q] = t
        if out[q] < 0:
            for t in range(T.shape[0]):
                d, _ = _closest_sq(Q[q, 0], Q[q, 1], Q[q, 2], P, T[t, 0], T[t, 1], T[t, 2])
                if d < best:
                    best = d
                    out[q] = t
    return out


def nearest_triangle(query, points, triangles, reach: float) -> np.ndarray:
    """(q,) index of the triangle nearest each query point, exact when it lies within ``reach``."""
    Q = np.ascontiguousarray(query, dtype=np.float64).reshape(-1, 3)
    P = np.ascontiguousarray(points, dtype=np.float64)
    T = np.ascontiguousarray(triangles, dtype=np.int64)
    if not len(Q):
        return np.zeros(0, dtype=np.int64)
    lo = np.minimum(P[np.unique(T)].min(axis=0), Q.min(axis=0))
    hi = np.maximum(P[np.unique(T)].max(axis=0), Q.max(axis=0))
    g = max(float(reach), float((hi - lo).max()) / 200.0, 1e-12)  # at most 200 cells along an axis
    n = (np.floor((hi - lo) / g).astype(np.int64) + 1)
    start, items = _bin_triangles(P, T, lo, g, n)
    return _nearest(Q, P, T, lo, g, n, start, items)


def transfer(mesh_points, boundary, surface_points, surface_triangles, triangle_tag) -> np.ndarray:
    """(k,) the tag of the input triangle nearest each boundary triangle's centroid; see the module docstring."""
    X = np.asarray(mesh_points, dtype=np.float64)
    B = np.asarray(boundary, dtype=np.int64)
    if not len(B):
        return np.zeros(0, dtype=np.int64)
    corners = X[B]
    g = float(np.linalg.norm(corners - corners[:, [1, 2, 0]], axis=2).max())
    near = nearest_triangle(corners.mean(axis=1), surface_points, surface_triangles, g)
    return np.asarray(triangle_tag, dtype=np.int64)[near]


def tag_boundary(mesh, tag):
    """The volume mesh with its boundary triangles on model faces ``tag`` (k,) and their nodes classified on
    them (a node on several model faces takes the least id; nodes inside stay on the volume)."""
    from ..mesh import CellBlock, Mesh

    tag = np.asarray(tag, dtype=np.int32)
    blocks, pe = [], np.array(mesh.point_entity, copy=True)
    for b in mesh.cells:
        if b.type == "triangle":
            b = CellBlock("triangle", b.data, tag)
            least = np.full(mesh.n_points, np.iinfo(np.int32).max, dtype=np.int64)
            np.minimum.at(least, b.data.ravel(), np.repeat(tag, 3))
            on = least < np.iinfo(np.int32).max
            pe[on] = np.column_stack([np.full(int(on.sum()), 2), least[on]])
        blocks.append(b)
    return Mesh(mesh.points, blocks, dict(mesh.point_data), dict(mesh.cell_data), pe, dict(mesh.field_data))


def material_regions(mesh, surface, surface_points):
    """The volume mesh with each tetrahedron in its material region and each boundary triangle on its shell.

    ``surface`` is the input's ``tet.surface.ClosedSurface``, ``surface_points`` the input's points.  The tetrahedra split into parts connected
    through shared faces; a part lies inside the shells whose winding number about one of its centroids is
    +-1, and takes the region of the innermost of them (``surface.region_of_shell``: shell i of even depth
    bounds region i + 1 on its inner side, so a solid inside a cavity is a region of its own).  The tetra
    block's entity and the cell data "region" become that id.  Boundary triangles keep their tags unless
    all share one (a mesher's default): then each takes the shell nearest its centroid, 1-based, so cavity
    walls and separate solids are groups of their own.
    """
    from ..mesh import CellBlock, Mesh
    from .surface import winding_number

    tets = mesh.cells_of("tetra")
    if not len(tets) or not len(surface.shells):
        return mesh
    m = len(tets)
    faces = np.sort(tets[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3), axis=1)
    _, key = np.unique(faces, axis=0, return_inverse=True)
    key = key.ravel()
    order = np.argsort(key, kind="stable")
    ks = key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    root = _components(order[pair] // 4, order[pair + 1] // 4, m)
    parts, first = np.unique(root, return_index=True)
    probe = mesh.points[tets[first]].mean(axis=1)
    P = np.asarray(surface_points, dtype=np.float64)
    inside = np.stack([np.abs(winding_number(P, surface.triangles[s], probe)) > 0.5 for s in surface.shells], axis=1)
    depth = np.where(inside, surface.depth[None, :], -1)
    innermost = np.argmax(depth, axis=1)
    region_of_part = np.where(inside.any(axis=1), surface.region_of_shell[innermost], -1)
    region = region_of_part[np.searchsorted(parts, root)].astype(np.int32)
    shell_of_triangle = np.zeros(len(surface.triangles), dtype=np.int64)
    for i, s in enumerate(surface.shells):
        shell_of_triangle[s] = i + 1
    blocks, cell_data = [], {}
    for b in mesh.cells:
        if b.type == "tetra":
            b = CellBlock("tetra", b.data, region)
        blocks.append(b)
    data = [np.asarray(region if b.type == "tetra" else np.full(len(b), np.nan), dtype=np.float64) for b in blocks]
    cell_data = {k: v for k, v in mesh.cell_data.items() if k != "region"}
    cell_data["region"] = data
    pe = np.array(mesh.point_entity, copy=True)
    volume_node = pe[:, 0] == 3
    node_region = np.zeros(mesh.n_points, dtype=np.int32)
    node_region[tets.ravel()] = np.repeat(region, 4)  # any tetrahedron's: a node inside is in one region
    pe[volume_node, 1] = node_region[volume_node]
    out = Mesh(mesh.points, blocks, dict(mesh.point_data), cell_data, pe, dict(mesh.field_data))
    tri = next((b for b in mesh.cells if b.type == "triangle"), None)
    if tri is not None and len(tri) and (tri.entity is None or len(np.unique(tri.entity)) == 1):
        out = tag_boundary(out, transfer(mesh.points, tri.data, P, surface.triangles, shell_of_triangle))
    return out

