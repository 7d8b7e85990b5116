"""The add-on's settings (per scene) and the results it keeps (per object, saved in the .blend)."""

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)


def metric_items(self, context):
    """Enum items from meshcore's own metric table (imported on first draw, never at enable)."""
    return _metric_items()


_ITEMS = []


def _metric_items():
    if not _ITEMS:
        from ..meshcore import quality

        for name, info in quality.METRICS.items():
            _ITEMS.append((name, name.replace("_", " ").capitalize(), info.description))
    return _ITEMS


class QualitySettings:
    """The quality settings: the scene's (drawn by the panel) and the quality operator's arguments alike."""

    metric: EnumProperty(name="Metric", description="Quality measure to compute and paint", items=metric_items)
    target_size: FloatProperty(
        name="Target Size",
        description="Desired element size for the size deviation metric (0: the mean size of the mesh)",
        default=0.0,
        min=0.0,
        subtype="DISTANCE",
    )


METHODS = [
    ("DELAUNAY", "Delaunay", "Constrained Delaunay refined to the bounds: triangles (Ruppert, Chew, off-centres) or tetrahedra (boundary recovery, radius-edge refinement, sliver removal)"),
    ("FRONTAL", "Frontal-Delaunay", "Triangles: points placed on the advancing front (Rebay), near-equilateral triangles"),
    ("QUADTREE", "Quadtree", "Triangles: a balanced quadtree cut by the boundary, cells split by templates (Yerry-Shephard)"),
    ("ADVANCING_FRONT", "Advancing Front", "Triangles or tetrahedra grown inwards from the boundary edges or faces, which stay the boundary (Lohner, Lo, Peraire)"),
    ("OCTREE", "Octree", "Tetrahedra: isosurface stuffing on a body-centred cubic lattice (Labelle-Shewchuk), dihedral angles 10.7 to 164.8 degrees"),
]
ELEMENT_TYPES = [
    ("TRI", "Triangles", "Triangles filling flat objects (meshes, curves, texts)"),
    ("TET", "Tetrahedra", "Tetrahedra filling the solid a closed mesh bounds"),
]
# the methods each element type offers: the panel's name -> meshcore.api's
PLANAR_METHOD = {"DELAUNAY": "delaunay", "FRONTAL": "frontal", "QUADTREE": "quadtree", "ADVANCING_FRONT": "aft"}
# tetrahedra (api.volume_mesh); the operator passes radius_edge, keep_boundary (as keep_surface) and merge_coplanar
# to "delaunay"
# (operators.volume_options)
VOLUME_METHOD = {"DELAUNAY": "delaunay", "OCTREE": "octree", "ADVANCING_FRONT": "aft"}
TRI_METHODS = tuple(PLANAR_METHOD)
TET_METHODS = tuple(VOLUME_METHOD)


class GenerateSettings:
    """The meshing settings: the scene's and the generate operator's arguments alike."""

    method: EnumProperty(name="Method", description="Meshing method", items=METHODS, default="DELAUNAY")
    element_type: EnumProperty(name="Elements", description="Element type", items=ELEMENT_TYPES, default="TRI")
    size: FloatProperty(
        name="Size",
        description="Element size (0: automatic, from the shape's own feature size)",
        default=0.0,
        min=0.0,
        subtype="DISTANCE",
    )
    min_angle: FloatProperty(
        name="Minimum Angle",
        description="Smallest angle of any triangle in degrees (termination is proven up to 30; works to 34)",
        default=20.0,
        min=1.0,
        max=34.0,
    )
    max_area: FloatProperty(name="Maximum Area", description="Largest triangle area (0: no bound)", default=0.0, min=0.0)
    keep_boundary: BoolProperty(
        name="Keep Boundary",
        description="Keep the boundary edges as they are instead of dividing them by the size (Delaunay tetrahedra: "
                    "keep the surface's triangles as they are, points added inside only, like TetGen's -Y)",
        default=False,
    )
    smooth: BoolProperty(name="Smooth", description="Smooth and swap edges after meshing (never inverts a triangle)", default=False)
    graded: BoolProperty(
        name="Graded",
        description="Octree tetrahedra: the size near the surface only, cubes growing coarser inside (2:1 balanced octree)",
        default=False,
    )
    merge_coplanar: BoolProperty(
        name="Merge Coplanar",
        description="Delaunay tetrahedra: a flat quad of two surface triangles is one face, split along either "
                    "diagonal, which saves points on the surface (TetGen's default); off keeps every triangle",
        default=True,
    )
    radius_edge: FloatProperty(
        name="Radius-Edge Ratio",
        description="Largest circumradius over shortest edge of a tetrahedron (Delaunay refinement of tetrahedra)",
        default=1.4,
        min=1.0,
        max=10.0,
    )


# the settings each element type uses (the panel draws these; method and element type always)
TRI_SETTINGS = ("size", "min_angle", "max_area", "keep_boundary", "smooth")
TET_SETTINGS = {
    "OCTREE": ("size", "graded"),
    "DELAUNAY": ("size", "radius_edge", "keep_boundary", "merge_coplanar"),
    "ADVANCING_FRONT": ("size",),
}


def generate_fields(settings) -> tuple:
    """The generate settings that apply to the chosen element type and method, in drawing order."""
    if settings.element_type == "TET":
        return ("element_type", "method") + TET_SETTINGS.get(settings.method, ("size",))
    return ("element_type", "method") + TRI_SETTINGS


def _method_for_elements(self, context):
    """Picking an element type in the panel picks a method that makes it."""
    allowed = TET_METHODS if self.element_type == "TET" else TRI_METHODS
    if self.method not in allowed:
        self.method = allowed[0]


class AutoMeshSettings(QualitySettings, GenerateSettings, bpy.types.PropertyGroup):
    element_type: EnumProperty(name="Elements", description="Element type", items=ELEMENT_TYPES, default="TRI",
                               update=_method_for_elements)
    color_domain: EnumProperty(
        name="Colours",
        description="Which quality colours the viewport shows",
        items=[
            ("FACE", "Per Face", "Flat colour per element (corner colours)"),
            ("VERTEX", "Per Vertex", "Colour per node: the worst element around it"),
        ],
        default="FACE",
    )


class AutoMeshBin(bpy.types.PropertyGroup):
    lo: FloatProperty(name="From")
    hi: FloatProperty(name="To")
    count: IntProperty(name="Elements")


class AutoMeshLine(bpy.types.PropertyGroup):
    text: StringProperty(name="Text")


class AutoMeshResult(bpy.types.PropertyGroup):
    """The last quality analysis and validity check of an object."""

    metric: StringProperty(name="Metric")
    count: IntProperty(name="Elements")
    mean: FloatProperty(name="Mean", precision=4)
    harmonic_mean: FloatProperty(name="Harmonic Mean", precision=4)
    worst: FloatProperty(name="Worst", precision=4)
    best: FloatProperty(name="Best", precision=4)
    n_inverted: IntProperty(name="Inverted")
    bins: CollectionProperty(type=AutoMeshBin)
    checked: BoolProperty(name="Checked", default=False)
    valid: BoolProperty(name="Valid", default=False)
    report: CollectionProperty(type=AutoMeshLine)


def tet_metric_items(self, context):
    """The metrics defined for tetrahedra (from meshcore's table, on first draw)."""
    if not _TET_ITEMS:
        from ..meshcore import quality

        names = [n for n, m in quality.METRICS.items() if "tetra" in m.types and m.location == "element"
                 and n != "size_deviation"]
        names.sort(key=lambda n: n != "min_dihedral")  # the first is the default: what stuffing bounds
        for name in names:
            _TET_ITEMS.append((name, name.replace("_", " ").capitalize(), quality.METRICS[name].description))
    return _TET_ITEMS


_TET_ITEMS = []


def _refresh_view(self, context):
    from . import volume

    volume.refresh(self.id_data)


class AutoMeshVolume(bpy.types.PropertyGroup):
    """How the viewport shows a volume-mesh object (its tetrahedra are stored on its mesh: addon/volume.py)."""

    mode: EnumProperty(
        name="Show",
        description="What the viewport shows of the tetrahedra",
        items=[
            ("BOUNDARY", "Boundary", "The boundary triangles"),
            ("CUT", "Cut", "The tetrahedra on one side of a plane, closed by the faces the cut exposes"),
            ("EXPLODE", "Exploded", "The tetrahedra on one side of the plane, each shrunk towards its centroid"),
        ],
        default="BOUNDARY",
        update=_refresh_view,
    )
    axis: EnumProperty(name="Axis", description="The world axis the cut plane is normal to",
                       items=[(a, a, f"Cut across the world {a} axis") for a in "XYZ"], default="X",
                       update=_refresh_view)
    offset: FloatProperty(name="Offset", description="Where the plane lies along the mesh's extent on the axis (0 to 1)",
                          default=0.5, min=0.0, max=1.0, subtype="FACTOR", update=_refresh_view)
    flip: BoolProperty(name="Flip", description="Keep the other side of the plane", default=False, update=_refresh_view)
    shrink: FloatProperty(name="Shrink", description="Each tetrahedron's size in the exploded view (1: touching)",
                          default=0.7, min=0.05, max=1.0, subtype="FACTOR", update=_refresh_view)
    metric: EnumProperty(name="Colour By", description="Tetrahedron quality painted on the shown faces",
                         items=tet_metric_items, update=_refresh_view)


CLASSES = (AutoMeshSettings, AutoMeshBin, AutoMeshLine, AutoMeshResult, AutoMeshVolume)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register():
    _register_classes()
    bpy.types.Scene.automesh = PointerProperty(type=AutoMeshSettings)
    bpy.types.Object.automesh = PointerProperty(type=AutoMeshResult)
    bpy.types.Object.automesh_volume = PointerProperty(type=AutoMeshVolume)


def unregister():
    del bpy.types.Object.automesh_volume
    del bpy.types.Object.automesh
    del bpy.types.Scene.automesh
    _unregister_classes()
