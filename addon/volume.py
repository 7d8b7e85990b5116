"""Volume-mesh objects: the tetrahedra stored in the .blend, and the faces the viewport shows of them.

Storage (docs/volume_blender.md).  Blender's mesh has no domain for tetrahedra (attributes live on points,
edges, faces or corners, sized by the geometry), so the volume mesh is kept as ID properties of the object's
mesh datablock, typed arrays written and read through the buffer protocol (no per-element Python):

    _automesh_points        float64 (3 n)  node coordinates, object space, in full precision
    _automesh_tets          int32   (4 m)  tetrahedra, VTK order, positive volume in world space
    _automesh_tet_region    int32   (m)    model region of each tetrahedron
    _automesh_boundary      int32   (3 k)  boundary triangles, outward
    _automesh_boundary_tag  int32   (k)    model face (physical group) of each boundary triangle
    _automesh_tag_material  int32   (t+1)  material index of model face t (display only)
    _automesh_names         group          {"<tag>": name} of the model faces (physical group names)
    _automesh_version       int            1

They are saved and reloaded with the .blend, copied with the mesh (Shift+D), restored by undo, and hidden
from the Custom Properties panel (names starting with "_").  The mesh's vertices and faces are only a view,
rewritten by ``refresh`` from the stored arrays and the object's ``automesh_volume`` settings: the boundary,
a cut-away (the tetrahedra on one side of a plane, closed by the faces the cut exposes), or every shown
tetrahedron shrunk towards its centroid.  Each shown face carries ``automesh_tet`` (its tetrahedron),
``automesh_model_face`` (its model face, -1 inside), the tetrahedron's quality as ``automesh_<metric>`` and
as the ``AutoMesh Quality`` colours.
"""

from __future__ import annotations

import numpy as np

from . import colors, convert

KEY = "_automesh_"
VERSION = 1
QUALITY_COLOR = "AutoMesh Quality"


def is_volume(obj) -> bool:
    return obj is not None and obj.type == "MESH" and f"{KEY}tets" in obj.data


def _array(me, name, dtype, width=None):
    a = np.array(me[KEY + name], dtype=dtype)  # a copy: the ID property's buffer dies with the datablock
    return a.reshape(-1, width) if width else a


def store(me, mesh, names: dict, tag_material) -> None:
    """Keep a tetrahedral ``meshcore.Mesh`` (object space) on the mesh datablock; see the module docstring."""
    for key in [k for k in _QUALITY if k[0] == me.as_pointer()]:
        del _QUALITY[key]
    tets = mesh.cells[[b.type for b in mesh.cells].index("tetra")]
    tris = [b for b in mesh.cells if b.type == "triangle"]
    me[KEY + "version"] = VERSION
    me[KEY + "points"] = np.ascontiguousarray(mesh.points, dtype=np.float64).ravel()
    me[KEY + "tets"] = np.ascontiguousarray(tets.data, dtype=np.int32).ravel()
    me[KEY + "tet_region"] = np.ascontiguousarray(tets.entity, dtype=np.int32)
    bdata = tris[0].data if tris else np.zeros((0, 3), np.int64)
    btag = tris[0].entity if tris else np.zeros(0, np.int32)
    me[KEY + "boundary"] = np.ascontiguousarray(bdata, dtype=np.int32).ravel()
    me[KEY + "boundary_tag"] = np.ascontiguousarray(btag, dtype=np.int32)
    me[KEY + "tag_material"] = np.ascontiguousarray(tag_material, dtype=np.int32)
    me[KEY + "names"] = {str(int(t)): str(n) for t, n in names.items()}


def load(obj, world: bool = False):
    """The stored volume mesh as a ``meshcore.Mesh`` (world space with ``world``), boundary tags as
    classification and the model faces' names as field_data (the physical group names)."""
    from ..meshcore import CellBlock, Mesh
    from ..meshcore.tet.tags import tag_boundary

    me = obj.data
    P = _array(me, "points", np.float64, 3)
    if world:
        m = np.array(obj.matrix_world, dtype=np.float64)
        P = P @ m[:3, :3].T + m[:3, 3]
    T = _array(me, "tets", np.int64, 4)
    region = _array(me, "tet_region", np.int32)
    B = _array(me, "boundary", np.int64, 3)
    tag = _array(me, "boundary_tag", np.int32)
    mesh = Mesh(P, [CellBlock("tetra", T, region), CellBlock("triangle", B, tag)],
                point_entity=np.tile(np.array([3, 1], np.int32), (len(P), 1)))
    mesh = tag_boundary(mesh, tag)
    names = me.get(KEY + "names") or {}
    mesh.field_data = {str(v): np.array([int(k), 2]) for k, v in names.items()}
    return mesh


def world_points(obj) -> np.ndarray:
    m = np.array(obj.matrix_world, dtype=np.float64)
    return _array(obj.data, "points", np.float64, 3) @ m[:3, :3].T + m[:3, 3]


# (mesh pointer, metric) -> (world matrix, values, goodness): moving a view slider must not re-measure every
# tetrahedron (1.8 s for the min dihedral angle of 400k); ``store`` drops a mesh's entries
_QUALITY = {}


def tet_quality(obj, metric: str):
    """(values, goodness) of ``metric`` for every stored tetrahedron, measured in world space."""
    from ..meshcore import CellBlock, Mesh, quality

    key = (obj.data.as_pointer(), metric)
    matrix = tuple(np.array(obj.matrix_world, dtype=np.float64).ravel().tolist())
    hit = _QUALITY.get(key)
    if hit is not None and hit[0] == matrix and len(hit[1]) * 4 == len(obj.data[KEY + "tets"]):
        return hit[1], hit[2]
    mesh = Mesh(world_points(obj), [CellBlock("tetra", _array(obj.data, "tets", np.int64, 4))])
    values = quality.measure(mesh, metric)
    good = quality.goodness(mesh, metric, values)
    _QUALITY[key] = (matrix, values, good)
    return values, good


def shown_faces(obj):
    """(points, faces, owner, model face) the object's view settings show; see the module docstring."""
    from ..meshcore.tet import view

    s = obj.automesh_volume
    me = obj.data
    P = _array(me, "points", np.float64, 3)
    T = _array(me, "tets", np.int64, 4)
    B = _array(me, "boundary", np.int64, 3)
    tag = _array(me, "boundary_tag", np.int64)
    if s.mode == "BOUNDARY":
        keep = None
    else:  # the plane is placed along the world axis the user sees; centroids are compared in world space
        keep = view.side_of_plane(world_points(obj), T, view.AXES.index(s.axis), s.offset, s.flip)
    if s.mode == "EXPLODE":
        X, faces, owner = view.shrunk_faces(P, T, keep, s.shrink)
        local = faces - 4 * np.repeat(np.arange(len(faces) // 4), 4)[:, None]  # corner 0..3 of the own tet
        original = T[owner[:, None], local]  # the face in node numbers, to find the boundary's tags
        return X, faces, owner, view.face_tags(original, B, tag, len(P))
    faces, owner = view.hull_faces(T, keep)
    return P, faces, owner, view.face_tags(faces, B, tag, len(P))


def refresh(obj) -> None:
    """Rewrite the object's vertices and faces from the stored tetrahedra and its view settings, painted by
    the tetrahedra's quality; the figures of the panel are those of every tetrahedron."""
    from .operators import store_statistics
    from ..meshcore import quality

    if not is_volume(obj) or obj.mode == "EDIT":  # edit mode holds its own copy of the faces; the panel says so
        return
    s = obj.automesh_volume
    me = obj.data
    X, faces, owner, tag = shown_faces(obj)
    convert.set_geometry(me, X, np.full(len(faces), 3), faces.ravel())
    values, good = tet_quality(obj, s.metric)
    convert.write_face_int(me, "automesh_tet", owner)
    convert.write_face_int(me, "automesh_model_face", tag)
    convert.write_face_float(me, f"automesh_{s.metric}", values[owner])
    convert.write_color(me, QUALITY_COLOR, np.repeat(colors.colormap(good[owner]), 3, axis=0), "CORNER")
    convert.set_active_color(me, QUALITY_COLOR)
    tag_material = _array(me, "tag_material", np.int64)
    if len(me.materials) and len(tag_material):
        mat = np.where(tag >= 0, tag_material[np.clip(tag, 0, len(tag_material) - 1)], 0)
        me.polygons.foreach_set("material_index", np.clip(mat, 0, len(me.materials) - 1).astype(np.int32))
    me.update()
    store_statistics(obj.automesh, s.metric, quality.statistics(values, s.metric))
