"""The add-on's operators: bpy.ops.automesh.*.

Each operator converts the selected objects to meshcore arrays, calls one
meshcore function, and presents the result (attributes, colours, selection,
panel figures, a report).  The source geometry is never changed; every
operator is undoable.
"""

from __future__ import annotations

import math

import bpy
import numpy as np
from bpy_extras.io_utils import ExportHelper

from . import colors, convert
from .jobs import BackgroundJob, live
from .properties import PLANAR_METHOD, VOLUME_METHOD, GenerateSettings, QualitySettings, tet_metric_items

QUALITY_COLOR = "AutoMesh Quality"
QUALITY_COLOR_VERTEX = "AutoMesh Quality (vertex)"


class Progress:
    """Blender's progress indicator over a loop of objects (the cursor shows the count)."""

    def __init__(self, context, items):
        self.wm = context.window_manager
        self.items = list(items)

    def __iter__(self):
        self.wm.progress_begin(0, max(1, len(self.items)))
        try:
            for i, item in enumerate(self.items):
                self.wm.progress_update(i)
                yield item
        finally:
            self.wm.progress_end()


class ObjectMode:
    """Leave edit mode for the duration of a block (mesh data is only current in object mode)."""

    def __init__(self, context):
        self.context = context
        self.was_edit = context.mode == "EDIT_MESH"

    def __enter__(self):
        if self.was_edit:
            bpy.ops.object.mode_set(mode="OBJECT")
        return self

    def __exit__(self, *exc):
        if self.was_edit:
            bpy.ops.object.mode_set(mode="EDIT")


def split_selection(op, context, types=frozenset({"MESH"}), kinds="meshes"):
    """The selected objects of the given types; others are skipped, and the user is told which."""
    selected = list(context.selected_objects)
    if not selected and context.active_object is not None:
        selected = [context.active_object]
    chosen = [o for o in selected if o.type in types]
    skipped = [o.name for o in selected if o.type not in types]
    if skipped:
        op.report({"WARNING"}, f"Skipped {len(skipped)} object(s) that are not {kinds}: {', '.join(skipped[:5])}.")
    return chosen


def skip_volumes(op, objects, what):
    """Volume-mesh objects leave the selection: their faces are a view of the stored tetrahedra."""
    from . import volume

    kept = [o for o in objects if not volume.is_volume(o)]
    if len(kept) < len(objects):
        op.report({"WARNING"}, f"Skipped the volume mesh object(s) {', '.join(o.name for o in objects if o not in kept)}: "
                  f"{what} would change only the faces on show, not the tetrahedra.")
    return kept


def read_object(obj, context):
    """(FaceArrays of the evaluated object, meshcore Mesh, element -> face order, topology unchanged by modifiers)."""
    depsgraph = context.evaluated_depsgraph_get()
    fa = convert.read_evaluated(obj, depsgraph)
    own = convert.read_faces(obj.data, obj.matrix_world)
    mesh, order = convert.faces_to_mesh(fa)
    return fa, mesh, order, fa.same_topology(own)


def show_attribute_colors(context):
    """Switch solid-mode 3D views to Attribute colours so the quality colours are visible."""
    screen = context.screen
    if screen is None:
        return
    for area in screen.areas:
        if area.type == "VIEW_3D":
            for space in area.spaces:
                if space.type == "VIEW_3D" and space.shading.type == "SOLID":
                    space.shading.color_type = "VERTEX"


def store_statistics(result, name, stats):
    result.metric = name
    result.count = stats.count
    result.mean = stats.mean
    result.harmonic_mean = stats.harmonic_mean
    result.worst = stats.worst
    result.best = stats.best
    result.n_inverted = stats.n_inverted
    result.bins.clear()
    for lo, hi, n in zip(stats.edges[:-1], stats.edges[1:], stats.counts):
        b = result.bins.add()
        b.lo, b.hi, b.count = float(lo), float(hi), int(n)


def repaint(context, obj):
    """Refresh the colours and figures of an object analysed before, after its geometry changed."""
    from ..meshcore import quality

    name = obj.automesh.metric
    if not name:
        return
    fa, mesh, order, same = read_object(obj, context)
    if not same or mesh.n_elements == 0:
        return
    settings = context.scene.automesh
    values = quality.measure(mesh, name, size=settings.target_size or None)
    good = quality.goodness(mesh, name, values)
    AUTOMESH_OT_quality.paint(obj.data, fa, order, name, values, good, settings.color_domain)
    store_statistics(obj.automesh, name, quality.statistics(values, name))


class AUTOMESH_OT_quality(QualitySettings, bpy.types.Operator):
    """Measure the quality of every element of the selected meshes and paint it as colours"""

    bl_idname = "automesh.quality"
    bl_label = "Analyse Quality"
    bl_options = {"REGISTER", "UNDO"}


    def invoke(self, context, event):
        settings = context.scene.automesh
        self.metric = settings.metric
        self.target_size = settings.target_size
        return self.execute(context)

    def execute(self, context):
        from ..meshcore import MeshError, quality

        objects = split_selection(self, context)
        if not objects:
            self.report({"ERROR"}, "Select at least one mesh object to analyse.")
            return {"CANCELLED"}
        from . import volume

        domain = context.scene.automesh.color_domain
        lines = []
        with ObjectMode(context):
            for obj in Progress(context, objects):
                if volume.is_volume(obj):  # its tetrahedra are measured, not the faces on show
                    if self.metric not in {item[0] for item in tet_metric_items(None, context)}:
                        self.report({"WARNING"}, f"'{obj.name}': {self.metric} does not apply to tetrahedra; skipped.")
                        continue
                    obj.automesh_volume.metric = self.metric
                    r = obj.automesh
                    lines.append(f"{obj.name}: {self.metric} mean {r.mean:.4g}, worst {r.worst:.4g} over {r.count} tetrahedra")
                    continue
                fa, mesh, order, same = read_object(obj, context)
                if mesh.n_elements == 0:
                    self.report({"WARNING"}, f"'{obj.name}' has no faces to measure; skipped.")
                    continue
                try:
                    values = quality.measure(mesh, self.metric, size=self.target_size or None)
                except MeshError as e:
                    self.report({"ERROR"}, f"'{obj.name}': {e}")
                    return {"CANCELLED"}
                good = quality.goodness(mesh, self.metric, values)
                stats = quality.statistics(values, self.metric)
                target = obj
                if not same:
                    # Modifiers changed the faces: paint a new object holding what the viewport shows.
                    target = self.evaluated_copy(context, obj, mesh)
                    order = np.arange(mesh.n_elements)
                    fa = convert.read_faces(target.data)
                self.paint(target.data, fa, order, self.metric, values, good, domain)
                store_statistics(target.automesh, self.metric, stats)
                lines.append(
                    f"{target.name}: {self.metric} mean {stats.mean:.4g}, harmonic mean {stats.harmonic_mean:.4g}, "
                    f"worst {stats.worst:.4g} over {stats.count} elements"
                    + (f", {stats.n_inverted} inverted" if stats.n_inverted else "")
                )
        show_attribute_colors(context)
        if lines:
            self.report({"INFO"}, "; ".join(lines))
        return {"FINISHED"}

    @staticmethod
    def evaluated_copy(context, obj, mesh):
        """A new object with the evaluated (world-space) faces, beside the source; the source is untouched."""
        me = convert.mesh_to_blender(f"{obj.name} quality", mesh)
        new = bpy.data.objects.new(f"{obj.name} quality", me)
        for coll in obj.users_collection:
            coll.objects.link(new)
        return new

    @staticmethod
    def paint(me, fa, order, name, values, good, domain):
        """Raw values as a FACE float attribute; goodness colours per face (CORNER) and per vertex (POINT)."""
        nf = len(fa.sizes)
        if len(values) == len(order):  # per-element metric
            face_values = np.full(nf, np.nan)
            face_values[order] = values
            face_good = np.full(nf, np.nan)
            face_good[order] = good
            vert_good = colors.vertex_goodness(face_good, fa.sizes, fa.corners, len(fa.points))
        else:  # per-node metric (valence): faces show their worst node
            vert_good = good
            corner_good = vert_good[fa.corners]
            face_good = np.minimum.reduceat(corner_good, fa.starts) if nf else np.zeros(0)
            face_values = np.minimum.reduceat(values[fa.corners], fa.starts) if nf else np.zeros(0)
        convert.write_face_float(me, f"automesh_{name}", face_values)
        convert.write_color(me, QUALITY_COLOR, np.repeat(colors.colormap(face_good), fa.sizes, axis=0), "CORNER")
        convert.write_color(me, QUALITY_COLOR_VERTEX, colors.colormap(vert_good), "POINT")
        convert.set_active_color(me, QUALITY_COLOR if domain == "FACE" else QUALITY_COLOR_VERTEX)
        me.update()


class AUTOMESH_OT_check(bpy.types.Operator):
    """Check the validity of the selected meshes and select the offending elements"""

    bl_idname = "automesh.check"
    bl_label = "Check Validity"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from ..meshcore import validity

        objects = split_selection(self, context)
        if not objects:
            self.report({"ERROR"}, "Select at least one mesh object to check.")
            return {"CANCELLED"}
        totals = []
        any_bad = False
        with ObjectMode(context):
            for obj in Progress(context, objects):
                fa, mesh, order, same = read_object(obj, context)
                if mesh.n_elements == 0:
                    self.report({"WARNING"}, f"'{obj.name}' has no faces to check; skipped.")
                    continue
                report = validity.check(mesh)
                result = obj.automesh
                result.checked = True
                result.valid = report.valid
                result.report.clear()
                for line in report.summary():
                    result.report.add().text = line
                bad_elems = order[report.bad_elements(mesh)]
                bad_nodes = report.bad_nodes()
                if same:
                    convert.select_elements(obj.data, faces=bad_elems, verts=bad_nodes)
                elif not report.valid:
                    self.report({"WARNING"}, f"'{obj.name}': modifiers change its faces, so problems are reported but not selected.")
                any_bad |= not report.valid
                totals.append(
                    f"{obj.name}: valid" if report.valid else f"{obj.name}: {len(bad_elems)} bad elements, {len(bad_nodes)} bad nodes"
                )
        if any_bad and len(objects) == 1 and context.view_layer.objects.active in objects:
            bpy.ops.object.mode_set(mode="EDIT")
        if totals:
            self.report({"WARNING"} if any_bad else {"INFO"}, "; ".join(totals))
        return {"FINISHED"}


PLANAR_TYPES = {"MESH", "CURVE", "FONT"}


def volume_options(op) -> dict:
    """The method-specific arguments of api.volume_mesh."""
    if op.method == "DELAUNAY":
        return {"radius_edge": op.radius_edge, "keep_surface": op.keep_boundary, "merge_coplanar": op.merge_coplanar}
    if op.method == "OCTREE":
        return {"graded": op.graded}
    return {}


class Refusal:
    """A surface a volume mesher refused: the sentence, and what to select on the source."""

    def __init__(self, index, message, lines, faces, verts):
        self.index, self.message, self.lines, self.faces, self.verts = index, message, lines, faces, verts


def _triangle_faces(surface, order):
    """Source face of each triangle ``tet.surface.triangles_of`` makes of ``faces_to_mesh``'s blocks."""
    parts, lo = [], 0
    for b in surface.cells:
        k = b.data.shape[1]
        for _ in range(1, k - 1):
            parts.append(order[lo:lo + len(b)])
        lo += len(b)
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


class AUTOMESH_OT_generate(BackgroundJob, GenerateSettings, bpy.types.Operator):
    """Mesh the selected flat objects (meshes, curves, texts) into new objects, painted with their quality"""

    bl_idname = "automesh.generate"
    bl_label = "Generate Mesh"
    bl_options = {"REGISTER", "UNDO"}
    job_kind = "planar"

    def invoke(self, context, event):
        settings = context.scene.automesh
        for name in GenerateSettings.__annotations__:
            setattr(self, name, getattr(settings, name))
        return BackgroundJob.invoke(self, context, event)

    def prepare(self, context):
        if self.element_type == "TET":
            if self.method not in VOLUME_METHOD:
                self.report({"ERROR"}, f"The {self._label()} method makes no tetrahedra yet; choose "
                            f"{' or '.join(m.title() for m in VOLUME_METHOD)}.")
                return None
            return self.prepare_volume(context)
        if self.method not in PLANAR_METHOD:
            self.report({"ERROR"}, f"The {self._label()} method makes tetrahedra, not triangles; choose Tetrahedra "
                        "as the element type or a triangle method.")
            return None
        return self.prepare_planar(context)

    def work(self, inputs, progress):
        return (self.work_volume if self.element_type == "TET" else self.work_planar)(inputs, progress)

    def finish(self, context, inputs, results):
        return (self.finish_volume if self.element_type == "TET" else self.finish_planar)(context, inputs, results)

    def _label(self):
        return self.bl_rna.properties["method"].enum_items[self.method].name

    def prepare_planar(self, context):
        """(object, domain, plane) per selected object, read on the main thread; None after an error."""
        from ..meshcore import MeshError, planar

        objects = split_selection(self, context, PLANAR_TYPES, "meshes, curves or texts")
        if not objects:
            self.report({"ERROR"}, "Select at least one flat mesh, curve or text object to mesh.")
            return None
        inputs = []
        with ObjectMode(context):
            depsgraph = context.evaluated_depsgraph_get()
            for obj in objects:
                try:
                    pa = convert.read_planar(obj, depsgraph)
                    domain, plane = planar.domain_from_faces(
                        pa.points, pa.sizes, pa.corners, pa.edges, pa.seams, pa.materials, what=f"'{obj.name}'"
                    )
                except MeshError as e:
                    self.report({"ERROR"}, str(e))
                    return None
                inputs.append((obj, obj.name, obj.matrix_world.copy(), domain, plane))
        return inputs

    def work_planar(self, inputs, progress):
        """Mesh every domain (meshcore only: this may run in a worker thread)."""
        from ..meshcore import api, quality

        results = []
        for i, (_, name, matrix, domain, plane) in enumerate(inputs):
            mesh, report = api.planar_mesh(
                domain,
                PLANAR_METHOD[self.method],
                min_angle=self.min_angle,
                max_area=self.max_area or None,
                size=self.size or None,
                keep_boundary=self.keep_boundary,
                smooth=self.smooth,
                progress=progress.part(i, len(inputs), f"'{name}'"),
            )
            # meshed in world space, where the user judges the triangles; stored in the source's frame
            mesh.points = plane.to_3d(mesh.points[:, :2])
            values = quality.measure(mesh, "radius_ratio")
            mesh.points = convert.to_local(matrix, mesh.points)
            results.append((mesh, report, values))
        return results

    def finish_planar(self, context, inputs, results):
        from ..meshcore import quality

        made, lines = [], []
        with ObjectMode(context):
            for (obj, name, _, _, _), (mesh, report, values) in zip(inputs, results):
                if not live(obj):
                    self.report({"WARNING"}, f"'{name}' was deleted while it was being meshed; skipped.")
                    continue
                new = self.make_object(obj, mesh)
                made.append(new)
                fa = convert.read_faces(new.data)
                AUTOMESH_OT_quality.paint(
                    new.data, fa, np.arange(mesh.n_elements), "radius_ratio", values,
                    quality.goodness(mesh, "radius_ratio", values), context.scene.automesh.color_domain,
                )
                store_statistics(new.automesh, "radius_ratio", quality.statistics(values, "radius_ratio"))
                lines.append(f"{new.name}: {report['triangles']:,} triangles, worst radius ratio {new.automesh.worst:.3f}")
        return self.present(context, made, lines)

    def present(self, context, made, lines):
        if not made:
            return {"CANCELLED"}
        for o in context.selected_objects:
            o.select_set(False)
        for new in made:
            new.select_set(True)
        context.view_layer.objects.active = made[-1]
        show_attribute_colors(context)
        self.report({"INFO"}, "; ".join(lines))
        return {"FINISHED"}

    # -- tetrahedra -------------------------------------------------------------------------

    def prepare_volume(self, context):
        """(object, name, matrix, SolidArrays, same topology as its own mesh, material names) per object."""
        objects = split_selection(self, context, {"MESH"}, "meshes")
        if not objects:
            self.report({"ERROR"}, "Select at least one closed mesh object to fill with tetrahedra.")
            return None
        inputs = []
        with ObjectMode(context):
            depsgraph = context.evaluated_depsgraph_get()
            for obj in objects:
                solid = convert.read_solid(obj, depsgraph)
                if not len(solid.faces.sizes):
                    self.report({"ERROR"}, f"'{obj.name}' has no faces: a volume mesh needs a closed surface.")
                    return None
                same = solid.faces.same_topology(convert.read_faces(obj.data))
                mats = [m.name if m is not None else "" for m in obj.data.materials]
                inputs.append((obj, obj.name, obj.matrix_world.copy(), solid, same, mats))
        return inputs

    def work_volume(self, inputs, progress):
        """Tetrahedralise every solid in world space and tag its boundary (meshcore only: worker thread)."""
        from ..meshcore import Mesh, MeshError, api
        from ..meshcore.progress import Cancelled
        from ..meshcore.tet import surface as closed, tags

        results = []
        for i, (_, name, matrix, solid, _, _) in enumerate(inputs):
            fa = solid.faces
            surface, order = convert.faces_to_mesh(fa)
            try:
                mesh, report = api.volume_mesh(surface, VOLUME_METHOD[self.method], size=self.size or None,
                                               progress=progress.part(i, len(inputs), f"'{name}'"), **volume_options(self))
            except Cancelled:
                raise
            except MeshError as e:
                found = closed.closed_surface(surface)
                if found.ok:
                    raise MeshError(f"'{name}': {e}") from None
                tri_face = _triangle_faces(surface, order)
                tri_mesh = Mesh(surface.points, [("triangle", found.triangles)])
                faces = np.unique(tri_face[found.report.bad_elements(tri_mesh)])
                verts = np.unique(np.concatenate([found.report.bad_nodes(), found.open_edges.ravel(),
                                                  found.bowtie_vertices]).astype(np.int64))
                return [Refusal(i, f"'{name}': {found.message()}", found.summary(), faces, verts)]
            label = tags.model_faces(fa.sizes, fa.corners, len(fa.points), solid.sharp,
                                     keys=[solid.materials, solid.face_sets])
            triangles = closed.triangles_of(surface)
            tag = tags.transfer(mesh.points, mesh.cells_of("triangle"), surface.points, triangles,
                                label[_triangle_faces(surface, order)])
            mesh = tags.tag_boundary(mesh, tag)
            mesh.points = convert.to_local(matrix, mesh.points)
            results.append((mesh, report, label))
        return results

    def finish_volume(self, context, inputs, results):
        from . import volume

        if results and isinstance(results[0], Refusal):
            bad = results[0]
            obj, _, _, _, same, _ = inputs[bad.index]
            if live(obj):
                result = obj.automesh
                result.checked, result.valid = True, False
                result.report.clear()
                for line in bad.lines:
                    result.report.add().text = line
                if same:
                    with ObjectMode(context):
                        convert.select_elements(obj.data, faces=bad.faces, verts=bad.verts)
            shown = " (the offending faces and vertices are selected)" if same else ""
            self.report({"ERROR"}, bad.message + shown)
            return {"CANCELLED"}
        made, lines = [], []
        with ObjectMode(context):
            for (obj, name, _, solid, _, mats), (mesh, report, label) in zip(inputs, results):
                if not live(obj):
                    self.report({"WARNING"}, f"'{name}' was deleted while it was being meshed; skipped.")
                    continue
                new = self.make_volume_object(obj, mesh, label, solid.materials, mats)
                volume.refresh(new)
                made.append(new)
                n_faces = len(np.unique(mesh.cells[1].entity))
                lines.append(f"{new.name}: {report['tetrahedra']:,} tetrahedra, {report['points']:,} nodes, "
                             f"{n_faces} boundary group(s), worst {new.automesh.metric.replace('_', ' ')} "
                             f"{new.automesh.worst:.3g}")
        return self.present(context, made, lines)

    def make_volume_object(self, source, mesh, label, face_material, material_names):
        """A new object beside the source, in its transform, holding the tetrahedra (addon/volume.py)."""
        from . import volume

        name = f"{source.name} {VOLUME_METHOD[self.method]}"
        me = bpy.data.meshes.new(name)
        for mat in source.data.materials:
            me.materials.append(mat)
        tags, first = np.unique(label, return_index=True)
        tag_material = np.zeros(int(tags.max()) + 1 if len(tags) else 1, dtype=np.int32)
        tag_material[tags] = face_material[first]
        # group names: the material's when it names one model face, else "<material or surface> <tag>"
        base = [material_names[m] if 0 <= m < len(material_names) and material_names[m] else "surface"
                for m in face_material[first].tolist()]
        names = {t: b if base.count(b) == 1 and b != "surface" else f"{b} {t}" for t, b in zip(tags.tolist(), base)}
        volume.store(me, mesh, names, tag_material)
        new = bpy.data.objects.new(name, me)
        for coll in source.users_collection:
            coll.objects.link(new)
        new.matrix_world = source.matrix_world.copy()
        return new

    def make_object(self, source, mesh):
        """A new object beside the source, in its transform, with its materials by region."""
        name = f"{source.name} {PLANAR_METHOD[self.method]}"
        me = convert.mesh_to_blender(name, mesh)
        for mat in getattr(source.data, "materials", []):
            me.materials.append(mat)
        region = mesh.element_data("region") if "region" in mesh.cell_data else None
        if region is not None and len(me.materials):
            idx = np.clip(region.astype(np.int64), 0, len(me.materials) - 1).astype(np.int32)
            me.polygons.foreach_set("material_index", idx)
        new = bpy.data.objects.new(name, me)
        for coll in source.users_collection:
            coll.objects.link(new)
        new.matrix_world = source.matrix_world.copy()
        return new


class AUTOMESH_OT_smooth(bpy.types.Operator):
    """Smooth the selected meshes (in edit mode: the selected vertices); never inverts a face nor lowers the worst quality"""

    bl_idname = "automesh.smooth"
    bl_label = "Smooth"
    bl_options = {"REGISTER", "UNDO"}

    sweeps: bpy.props.IntProperty(name="Sweeps", description="Smoothing sweeps", default=5, min=1, max=100)

    def execute(self, context):
        from ..meshcore import MeshError
        from ..meshcore.optimize import smooth

        objects = skip_volumes(self, split_selection(self, context), "smoothing")
        if not objects:
            self.report({"ERROR"}, "Select at least one mesh object to smooth.")
            return {"CANCELLED"}
        edit = context.mode == "EDIT_MESH"
        moved = []
        with ObjectMode(context):
            for obj in Progress(context, objects):
                me = obj.data
                fa = convert.read_faces(me)  # the object's own mesh, local coordinates: this is what changes
                mesh, _ = convert.faces_to_mesh(fa)
                fixed = None
                if edit:
                    sel = np.zeros(len(me.vertices), dtype=bool)
                    me.vertices.foreach_get("select", sel)
                    fixed = ~sel
                try:
                    out = smooth.laplacian(mesh, sweeps=self.sweeps, fixed=fixed)
                except MeshError as e:
                    self.report({"ERROR"}, f"'{obj.name}': {e}")
                    return {"CANCELLED"}
                me.vertices.foreach_set("co", out.points.astype(np.float32).ravel())
                me.update()
                repaint(context, obj)
                moved.append(f"{obj.name}: {int(np.count_nonzero((out.points != mesh.points).any(axis=1)))} vertices moved")
        self.report({"INFO"}, "; ".join(moved))
        return {"FINISHED"}


class AUTOMESH_OT_swap(bpy.types.Operator):
    """Swap diagonals of the selected meshes' triangles (in edit mode: between selected faces) to better triangles; UVs and attributes follow"""

    bl_idname = "automesh.swap"
    bl_label = "Swap Edges"
    bl_options = {"REGISTER", "UNDO"}

    mode: bpy.props.EnumProperty(
        name="Criterion",
        items=[
            ("QUALITY", "Quality", "Flip while a flip raises the worse of the two triangles (any surface)"),
            ("DELAUNAY", "Delaunay", "Flip until every free edge is locally Delaunay (flat meshes only)"),
        ],
        default="QUALITY",
    )
    feature_angle: bpy.props.FloatProperty(
        name="Feature Angle", description="Never flip between faces whose normals differ by more than this",
        default=math.radians(30.0), min=0.0, max=math.radians(90.0), subtype="ANGLE",
    )

    def execute(self, context):
        from ..meshcore import CellBlock, MeshError
        from ..meshcore.optimize import swap

        objects = skip_volumes(self, split_selection(self, context), "swapping edges")
        if not objects:
            self.report({"ERROR"}, "Select at least one mesh object whose edges to swap.")
            return {"CANCELLED"}
        edit = context.mode == "EDIT_MESH"
        ours = {QUALITY_COLOR, QUALITY_COLOR_VERTEX}
        done = []
        with ObjectMode(context):
            for obj in Progress(context, objects):
                me = obj.data
                fa = convert.read_faces(me, obj.matrix_world)  # decide in world space, where shapes are judged
                mesh, order = convert.faces_to_mesh(fa)
                # edges that must stay: seams, sharp, UV and other corner-attribute jumps, material borders
                skip = ours | {a.name for a in me.attributes if a.name.startswith("automesh_")}
                barriers = convert.flip_barriers(me, skip, selected_only=edit)
                material = np.zeros(len(me.polygons), dtype=np.int32)
                me.polygons.foreach_get("material_index", material)
                for k, b in enumerate(mesh.element_blocks()):
                    lo = mesh.element_offsets()[k]
                    mesh.cells[b].entity = material[order[lo:lo + len(mesh.cells[b])]]
                mesh.cells.append(CellBlock("line", barriers))
                try:
                    _, pairs = swap.flip_sequence(mesh, self.mode.lower(), feature_angle=math.degrees(self.feature_angle))
                except MeshError as e:
                    self.report({"ERROR"}, f"'{obj.name}': {e}")
                    return {"CANCELLED"}
                if convert.replay_flips(me, pairs) < 0:
                    self.report({"ERROR"}, f"'{obj.name}': Blender refused one of the edge flips; the mesh is unchanged.")
                    return {"CANCELLED"}
                repaint(context, obj)
                done.append(f"{obj.name}: {len(pairs)} edges swapped")
        self.report({"INFO"}, "; ".join(done))
        return {"FINISHED"}


# file extension -> meshcore.io's format (through meshio; .msh as Gmsh 4.1 by meshcore.msh41)
EXPORT_FORMATS = {".msh": "Gmsh 4.1", ".vtu": "VTK XML", ".inp": "Abaqus", ".mesh": "Medit"}


class AUTOMESH_OT_export(bpy.types.Operator, ExportHelper):
    """Write the active object's mesh to a solver file (Gmsh .msh 4.1, VTK .vtu, Abaqus .inp, Medit .mesh), with its boundary groups"""

    bl_idname = "automesh.export"
    bl_label = "Export Mesh"
    bl_options = {"REGISTER"}

    filename_ext = ".msh"
    check_extension = None  # the extension chooses the format: keep the one the user typed
    filter_glob: bpy.props.StringProperty(default="*.msh;*.vtu;*.inp;*.mesh", options={"HIDDEN"})

    def execute(self, context):
        import os

        from ..meshcore import MeshError, io
        from . import volume

        obj = context.active_object
        if obj is None or obj.type != "MESH":
            self.report({"ERROR"}, "Make a mesh object active to export it.")
            return {"CANCELLED"}
        ext = os.path.splitext(self.filepath)[1].lower()
        if ext not in EXPORT_FORMATS:
            self.report({"ERROR"}, f"Cannot export to '{ext or self.filepath}': choose a file ending in "
                        f"{', '.join(EXPORT_FORMATS)}.")
            return {"CANCELLED"}
        with ObjectMode(context):
            mesh = volume.load(obj, world=True) if volume.is_volume(obj) else self.surface_mesh(context, obj)
        if mesh.n_elements == 0:
            self.report({"ERROR"}, f"'{obj.name}' has no faces to export.")
            return {"CANCELLED"}
        try:
            io.write(mesh, self.filepath)
        except MeshError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        counts = ", ".join(f"{len(b):,} {b.type}" for b in mesh.cells)
        groups = sum(len(np.unique(b.entity[b.entity >= 0])) for b in mesh.cells)
        self.report({"INFO"}, f"Wrote '{self.filepath}' ({EXPORT_FORMATS[ext]}): {counts}; {groups} physical group(s).")
        return {"FINISHED"}

    @staticmethod
    def surface_mesh(context, obj):
        """A surface or planar result as the viewport shows it (world space), each face on the model face of its
        material (material index + 1), named by the material."""
        fa = convert.read_evaluated(obj, context.evaluated_depsgraph_get())
        mesh, order = convert.faces_to_mesh(fa)
        material = np.zeros(len(fa.sizes), dtype=np.int32)
        ev = obj.data
        if len(ev.polygons) == len(fa.sizes):
            ev.polygons.foreach_get("material_index", material)
        lo = 0
        for b in mesh.cells:
            b.entity = material[order[lo:lo + len(b)]] + 1
            lo += len(b)
        mesh.field_data = {m.name: np.array([i + 1, 2]) for i, m in enumerate(ev.materials) if m is not None}
        return mesh


CLASSES = (AUTOMESH_OT_quality, AUTOMESH_OT_check, AUTOMESH_OT_generate, AUTOMESH_OT_smooth, AUTOMESH_OT_swap,
           AUTOMESH_OT_export)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
