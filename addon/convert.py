"""Blender mesh data <-> meshcore arrays, through foreach_get/foreach_set on flat arrays only.

No per-element Python loop: a mesh crosses as a handful of buffer copies
(vertex coordinates, face sizes and starts, corner vertices), so a
million-face mesh converts in a fraction of a second (bench/convert.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..meshcore import CellBlock, Mesh


@dataclass
class FaceArrays:
    """The faces of a Blender mesh as flat arrays, in Blender's own face order."""

    points: np.ndarray  # (n, 3) float64, world space if asked
    sizes: np.ndarray  # (f,) corners per face
    starts: np.ndarray  # (f,) first corner of each face
    corners: np.ndarray  # (sum sizes,) vertex index of each corner

    def same_topology(self, other: "FaceArrays") -> bool:
        return (
            len(self.points) == len(other.points)
            and np.array_equal(self.sizes, other.sizes)
            and np.array_equal(self.corners, other.corners)
        )


def read_faces(me, matrix=None) -> FaceArrays:
    """Flat arrays of a ``bpy.types.Mesh``; ``matrix`` (4x4) maps the points to world space."""
    n = len(me.vertices)
    co = np.empty(n * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    pts = co.reshape(n, 3).astype(np.float64)
    if matrix is not None:
        m = np.array(matrix, dtype=np.float64)
        pts = pts @ m[:3, :3].T + m[:3, 3]
    f = len(me.polygons)
    sizes = np.empty(f, dtype=np.int32)
    starts = np.empty(f, dtype=np.int32)
    me.polygons.foreach_get("loop_total", sizes)
    me.polygons.foreach_get("loop_start", starts)
    corners = np.empty(len(me.loops), dtype=np.int32)
    me.loops.foreach_get("vertex_index", corners)
    return FaceArrays(pts, sizes.astype(np.int64), starts.astype(np.int64), corners.astype(np.int64))


def read_evaluated(obj, depsgraph, world=True) -> FaceArrays:
    """The faces of ``obj`` as the viewport shows it: modifiers applied, in world space."""
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        return read_faces(me, ev.matrix_world if world else None)
    finally:
        ev.to_mesh_clear()


def faces_to_mesh(fa: FaceArrays) -> tuple[Mesh, np.ndarray]:
    """A meshcore Mesh from Blender faces, and ``order``: element e is Blender face ``order[e]``.

    Faces are grouped by size into triangle, quad and polygon blocks (meshcore's
    element order is block order), so ``order`` maps results back to faces.
    """
    blocks, order = [], []
    for k in np.unique(fa.sizes):
        idx = np.flatnonzero(fa.sizes == k)
        conn = fa.corners[fa.starts[idx, None] + np.arange(k)]
        kind = {3: "triangle", 4: "quad"}.get(int(k), "polygon")
        if k < 3:
            continue
        blocks.append(CellBlock(kind, conn))
        order.append(idx)
    order = np.concatenate(order) if order else np.zeros(0, np.int64)
    return Mesh(fa.points, blocks), order


def mesh_to_blender(name: str, mesh: Mesh):
    """A new ``bpy.types.Mesh`` holding the mesh's surface elements, in element order.

    Face e of the result is element e of ``mesh`` (triangles, quads, polygons).
    """
    import bpy

    blocks = [mesh.cells[i] for i in mesh.element_blocks() if mesh.cells[i].dim == 2]
    sizes = np.concatenate([np.full(len(b), b.data.shape[1], np.int64) for b in blocks]) if blocks else np.zeros(0, np.int64)
    corners = np.concatenate([b.data.ravel() for b in blocks]) if blocks else np.zeros(0, np.int64)
    me = bpy.data.meshes.new(name)
    set_geometry(me, mesh.points, sizes, corners)
    return me


def set_geometry(me, points: np.ndarray, sizes: np.ndarray, corners: np.ndarray) -> None:
    """Replace the geometry of ``me`` (an empty or existing mesh) by these vertices and faces, in this order.

    Every attribute on the old geometry goes with it (ID properties and materials stay).
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]) if len(sizes) else sizes
    me.clear_geometry()
    me.vertices.add(len(points))
    me.vertices.foreach_set("co", np.asarray(points, dtype=np.float32).ravel())
    me.loops.add(len(corners))
    me.loops.foreach_set("vertex_index", np.asarray(corners, dtype=np.int32))
    me.polygons.add(len(sizes))
    me.polygons.foreach_set("loop_start", starts.astype(np.int32))
    me.update(calc_edges=True)


def write_face_int(me, name: str, values: np.ndarray) -> None:
    """An INT attribute on the FACE domain (replaced if it exists with another type)."""
    attr = me.attributes.get(name)
    if attr is not None and (attr.domain != "FACE" or attr.data_type != "INT"):
        me.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = me.attributes.new(name, "INT", "FACE")
    attr.data.foreach_set("value", np.ascontiguousarray(values, dtype=np.int32))


def write_face_float(me, name: str, values: np.ndarray) -> None:
    """A FLOAT attribute on the FACE domain (replaced if it exists with another type)."""
    attr = me.attributes.get(name)
    if attr is not None and (attr.domain != "FACE" or attr.data_type != "FLOAT"):
        me.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = me.attributes.new(name, "FLOAT", "FACE")
    attr.data.foreach_set("value", np.ascontiguousarray(values, dtype=np.float32))


def write_color(me, name: str, rgba: np.ndarray, domain: str) -> None:
    """A FLOAT_COLOR attribute on ``domain`` ('CORNER' or 'POINT'), made active for display."""
    attr = me.color_attributes.get(name)
    if attr is not None and (attr.domain != domain or attr.data_type != "FLOAT_COLOR"):
        me.color_attributes.remove(attr)
        attr = None
    if attr is None:
        attr = me.color_attributes.new(name, "FLOAT_COLOR", domain)
    attr.data.foreach_set("color", np.ascontiguousarray(rgba, dtype=np.float32).ravel())


def set_active_color(me, name: str) -> None:
    """Make ``name`` the active and rendered colour attribute (what Attribute shading shows)."""
    attrs = me.color_attributes
    attrs.active_color = attrs[name]
    idx = list(attrs).index(attrs[name])
    attrs.render_color_index = idx


def select_elements(me, faces=None, verts=None) -> None:
    """Set the selection to the given face and vertex indices (edges follow the selected faces)."""
    nf, nv, ne = len(me.polygons), len(me.vertices), len(me.edges)
    fsel = np.zeros(nf, dtype=bool)
    vsel = np.zeros(nv, dtype=bool)
    if faces is not None and len(faces):
        fsel[np.asarray(faces)] = True
        fa = read_faces(me)
        chosen = np.repeat(fsel, fa.sizes)
        vsel[fa.corners[chosen]] = True
    if verts is not None and len(verts):
        vsel[np.asarray(verts)] = True
    ev = np.empty(ne * 2, dtype=np.int32)
    me.edges.foreach_get("vertices", ev)
    esel = vsel[ev.reshape(-1, 2)].all(axis=1) if ne else np.zeros(0, bool)
    me.polygons.foreach_set("select", fsel)
    me.edges.foreach_set("select", esel)
    me.vertices.foreach_set("select", vsel)
    me.update()


@dataclass
class PlanarArrays:
    """What the planar meshers need from an object."""

    points: np.ndarray  # (n, 3) float64, world space
    sizes: np.ndarray  # (f,) corners per face
    corners: np.ndarray  # (sum sizes,) vertex of each corner
    edges: np.ndarray  # (e, 2) every edge, loose ones included
    seams: np.ndarray  # (e,) bool: edges marked as seams (internal constraints)
    materials: np.ndarray  # (f,) material index per face


def read_planar(obj, depsgraph) -> PlanarArrays:
    """The evaluated mesh of a mesh, curve or text object, in world space (what the user sees).

    Curves and texts are evaluated to their filled outline (a Bezier shape or
    the letter "A" arrives as faces); modifiers are applied.
    """
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        fa = read_faces(me, ev.matrix_world)
        ne = len(me.edges)
        ev_ = np.empty(ne * 2, dtype=np.int32)
        me.edges.foreach_get("vertices", ev_)
        seams = np.zeros(ne, dtype=bool)
        if ne:
            me.edges.foreach_get("use_seam", seams)
        mats = np.zeros(len(fa.sizes), dtype=np.int32)
        if len(mats):
            me.polygons.foreach_get("material_index", mats)
        return PlanarArrays(fa.points, fa.sizes, fa.corners, ev_.reshape(-1, 2).astype(np.int64), seams, mats.astype(np.int64))
    finally:
        ev.to_mesh_clear()


@dataclass
class SolidArrays:
    """What the volume meshers need from an object: its closed surface and what groups it into model faces."""

    faces: FaceArrays  # world space
    materials: np.ndarray  # (f,) material index per face
    face_sets: np.ndarray  # (f,) sculpt face set per face (0 when there are none)
    sharp: np.ndarray  # (e, 2) vertex pairs of the edges marked sharp


def read_solid(obj, depsgraph) -> SolidArrays:
    """The evaluated mesh of a mesh object in world space, with its face materials, face sets and sharp edges."""
    ev = obj.evaluated_get(depsgraph)
    me = ev.to_mesh()
    try:
        fa = read_faces(me, ev.matrix_world)
        nf, ne = len(fa.sizes), len(me.edges)
        mats = np.zeros(nf, dtype=np.int32)
        if nf:
            me.polygons.foreach_get("material_index", mats)
        sets = np.zeros(nf, dtype=np.int32)
        attr = me.attributes.get(".sculpt_face_set")
        if attr is not None and attr.domain == "FACE" and attr.data_type == "INT" and nf:
            attr.data.foreach_get("value", sets)
        ev_ = np.empty(ne * 2, dtype=np.int32)
        me.edges.foreach_get("vertices", ev_)
        sharp = np.zeros(ne, dtype=bool)
        if ne:
            me.edges.foreach_get("use_edge_sharp", sharp)
        edges = ev_.reshape(-1, 2).astype(np.int64)
        return SolidArrays(fa, mats.astype(np.int64), sets.astype(np.int64), edges[sharp])
    finally:
        ev.to_mesh_clear()


def to_local(matrix_world, points: np.ndarray) -> np.ndarray:
    """World-space points in the local coordinates of an object with this world matrix (its inverse)."""
    inv = np.linalg.inv(np.array(matrix_world, dtype=np.float64))
    return points @ inv[:3, :3].T + inv[:3, 3]


# -- what an edge flip must not cross, and replaying flips ---------------------------------------

# attribute data type -> (foreach property, values per element)
_ATTRIBUTE_LAYOUT = {
    "FLOAT": ("value", 1), "INT": ("value", 1), "INT8": ("value", 1), "BOOLEAN": ("value", 1),
    "FLOAT2": ("vector", 2), "INT32_2D": ("value", 2), "FLOAT_VECTOR": ("vector", 3),
    "FLOAT_COLOR": ("color", 4), "BYTE_COLOR": ("color", 4), "QUATERNION": ("value", 4),
}


def read_attribute(attr, count: int):
    """The values of a generic attribute as a (count, width) array, or None for a type we do not read."""
    layout = _ATTRIBUTE_LAYOUT.get(attr.data_type)
    if layout is None:
        return None
    prop, width = layout
    kind = {"BOOLEAN": bool, "INT": np.int32, "INT8": np.int32, "INT32_2D": np.int32}.get(attr.data_type, np.float32)
    buf = np.empty(count * width, dtype=kind)
    attr.data.foreach_get(prop, buf)
    return buf.reshape(count, width)


def flip_barriers(me, skip=(), selected_only=False) -> np.ndarray:
    """Vertex pairs (k, 2) of the edges an edge flip must keep: seams, sharp or creased edges, edges across
    which any corner attribute (UV maps, corner colours...) is discontinuous, and with ``selected_only`` every
    edge of an unselected face.  Attributes named in ``skip`` (ours, repainted afterwards) do not count."""
    ne, nl, nf = len(me.edges), len(me.loops), len(me.polygons)
    ev = np.empty(2 * ne, dtype=np.int32)
    me.edges.foreach_get("vertices", ev)
    ev = ev.reshape(ne, 2).astype(np.int64)
    keep = np.zeros(ne, dtype=bool)
    for prop in ("use_seam", "use_edge_sharp"):
        flags = np.zeros(ne, dtype=bool)
        try:
            me.edges.foreach_get(prop, flags)
        except (AttributeError, TypeError, RuntimeError):
            continue
        keep |= flags
    crease = me.attributes.get("crease_edge")
    if crease is not None and crease.domain == "EDGE":
        keep |= read_attribute(crease, ne)[:, 0] > 0
    starts = np.empty(nf, dtype=np.int32)
    sizes = np.empty(nf, dtype=np.int32)
    me.polygons.foreach_get("loop_start", starts)
    me.polygons.foreach_get("loop_total", sizes)
    edge_of = np.empty(nl, dtype=np.int32)
    me.loops.foreach_get("edge_index", edge_of)
    face_of = np.repeat(np.arange(nf), sizes)
    nxt = np.arange(nl) + 1
    last = (starts + sizes - 1).astype(np.int64)
    nxt[last] = starts
    # the two corners of each edge with exactly two faces, l1 in one face and l2 in the other
    order = np.argsort(edge_of, kind="stable")
    se = edge_of[order]
    first = np.flatnonzero(np.r_[True, se[1:] != se[:-1]])
    count = np.diff(np.r_[first, nl])
    two = first[count == 2]
    l1, l2 = order[two], order[two + 1]
    e2 = se[two]
    for attr in me.attributes:
        if attr.domain != "CORNER" or attr.name.startswith(".") or attr.name in skip:
            continue
        v = read_attribute(attr, nl)
        if v is None:
            continue
        # opposite faces run the edge opposite ways: l1 meets nxt[l2], nxt[l1] meets l2
        jump = (v[l1] != v[nxt[l2]]).any(axis=1) | (v[nxt[l1]] != v[l2]).any(axis=1)
        keep[e2[jump]] = True
    if selected_only:
        fsel = np.zeros(nf, dtype=bool)
        me.polygons.foreach_get("select", fsel)
        keep[edge_of[~fsel[face_of]]] = True
    return ev[keep]


def replay_flips(me, pairs) -> int:
    """Flip the edge of each vertex pair in order with Blender's own edge rotation (bmesh), which carries
    every attribute, UV map, vertex group and shape key along; the mesh is written back only if every flip
    applied.  Returns the number of flips, or -1 (and the mesh untouched) when one could not be applied."""
    import bmesh

    bm = bmesh.new()
    try:
        bm.from_mesh(me)
        bm.verts.ensure_lookup_table()
        verts = bm.verts
        for u, v in np.asarray(pairs, dtype=np.int64).tolist():
            e = bm.edges.get((verts[u], verts[v]))
            if e is None or len(e.link_faces) != 2:
                return -1
            done = bmesh.ops.rotate_edges(bm, edges=[e], use_ccw=False)
            if not done["edges"]:
                return -1
        bm.to_mesh(me)
    finally:
        bm.free()
    me.update()
    return len(pairs)
