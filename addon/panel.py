"""View3D > Sidebar > AutoMesh: every setting and operator, and the active object's last results."""

import bpy

from . import volume
from .properties import GenerateSettings, generate_fields


def draw_statistics(box, result):
    box.label(text=f"{result.metric.replace('_', ' ').capitalize()}: {result.count} elements")
    col = box.column(align=True)
    for name in ("mean", "harmonic_mean", "worst", "best", "n_inverted"):
        col.prop(result, name, emboss=False)
    total = max(1, sum(b.count for b in result.bins))
    col = box.column(align=True)
    for b in result.bins:
        col.progress(factor=b.count / total, text=f"{b.lo:.3g} to {b.hi:.3g}: {b.count}")


def draw_check(box, result):
    box.label(text="Valid mesh" if result.valid else "Invalid mesh", icon="CHECKMARK" if result.valid else "ERROR")
    col = box.column(align=True)
    for line in result.report:
        col.label(text=line.text)


def draw_volume(box, obj):
    """The view settings of a volume-mesh object (addon/volume.py regenerates its faces when they change)."""
    view = obj.automesh_volume
    box.label(text="Volume Mesh", icon="MESH_ICOSPHERE")
    if obj.mode == "EDIT":
        box.label(text="Leave edit mode to change the view", icon="INFO")
        box.enabled = False
    box.prop(view, "mode", expand=True)
    if view.mode in {"CUT", "EXPLODE"}:
        row = box.row(align=True)
        row.prop(view, "axis", expand=True)
        row.prop(view, "flip", toggle=True)
        box.prop(view, "offset", slider=True)
    if view.mode == "EXPLODE":
        box.prop(view, "shrink", slider=True)
    box.prop(view, "metric")


class VIEW3D_PT_automesh(bpy.types.Panel):
    bl_label = "AutoMesh"
    bl_idname = "VIEW3D_PT_automesh"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "AutoMesh"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.automesh
        box = layout.box()
        box.label(text="Generate", icon="MOD_TRIANGULATE")
        for name in generate_fields(settings):
            box.prop(settings, name)
        op = box.operator("automesh.generate", icon="MESH_GRID")
        for name in GenerateSettings.__annotations__:
            setattr(op, name, getattr(settings, name))
        box = layout.box()
        box.label(text="Quality", icon="MOD_MESHDEFORM")
        box.prop(settings, "metric")
        if settings.metric == "size_deviation":
            box.prop(settings, "target_size")
        box.prop(settings, "color_domain", expand=True)
        op = box.operator("automesh.quality", icon="COLOR")
        op.metric = settings.metric
        op.target_size = settings.target_size
        box = layout.box()
        box.operator("automesh.check", icon="CHECKMARK")
        row = box.row(align=True)
        row.operator("automesh.smooth", icon="MOD_SMOOTH")
        row.operator("automesh.swap", icon="MOD_TRIANGULATE")

        obj = context.active_object
        if obj is None or obj.type != "MESH":
            return
        if volume.is_volume(obj):
            draw_volume(layout.box(), obj)
        layout.operator("automesh.export", icon="EXPORT")
        result = obj.automesh
        if result.metric:
            draw_statistics(layout.box(), result)
        if result.checked:
            draw_check(layout.box(), result)


CLASSES = (VIEW3D_PT_automesh,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
