"""make demo: the AutoMesh operators on a scene of Blender primitives, headless.

Builds the scene, runs every operator the extension has on it (quality
analysis, validity check, every planar method, the icosphere's tetrahedra by
the octree and the Delaunay mesher shown cut open), saves demo/out/demo.blend, renders one
PNG per result with its quality colours (Cycles, a few samples, mesh edges
drawn by a wireframe shader), and prints a summary table.
"""

import math
import sys
import time
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "demo" / "out"
sys.path.insert(0, str(ROOT / "scripts"))

import devext  # noqa: E402

METRICS = ("radius_ratio", "scaled_jacobian")


def build_scene():
    """Primitives an artist meets every day, plus one damaged mesh for the validity check."""
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    for obj in list(bpy.data.objects):
        if obj.type == "MESH":
            bpy.data.objects.remove(obj)
    made = []

    def add(kind, name, **kw):
        getattr(bpy.ops.mesh, f"primitive_{kind}_add")(**kw)
        obj = bpy.context.active_object
        obj.name = name
        made.append(obj)
        return obj

    add("uv_sphere", "UV sphere", segments=24, ring_count=12)
    add("ico_sphere", "Icosphere", subdivisions=3)
    add("monkey", "Suzanne")
    add("torus", "Torus", major_segments=32, minor_segments=12)
    add("cone", "Cone", vertices=16)
    damaged = add("grid", "Damaged grid", x_subdivisions=8, y_subdivisions=8, size=2)
    # damage: one face flipped, one vertex dragged across its neighbours (folded faces)
    me = damaged.data
    me.polygons[20].flip()
    me.vertices[40].co.x += 0.6
    me.update()
    return made


def summarise(objects):
    rows = []
    for obj in objects:
        r = obj.automesh
        rows.append((obj.name, len(obj.data.polygons), r.metric, r.mean, r.harmonic_mean, r.worst, "valid" if r.valid else "INVALID"))
    return rows


def quality_material():
    """Surface colour = the active quality colours (the AutoMesh Quality attribute)."""
    mat = bpy.data.materials.new("AutoMesh quality preview")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = "AutoMesh Quality"
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(attr.outputs["Color"], diffuse.inputs["Color"])
    nt.links.new(diffuse.outputs["BSDF"], out.inputs["Surface"])
    return mat


def edge_overlay(obj, thickness):
    """The mesh's real edges (quads stay quads) as thin dark tubes: a linked copy with a Wireframe modifier."""
    wire = bpy.data.objects.new(f"{obj.name} edges", obj.data)
    for coll in obj.users_collection:
        coll.objects.link(wire)
    wire.matrix_world = obj.matrix_world
    mod = wire.modifiers.new("edges", "WIREFRAME")
    mod.thickness = thickness
    mod.use_even_offset = False
    mat = bpy.data.materials.get("AutoMesh edges")
    if mat is None:
        mat = bpy.data.materials.new("AutoMesh edges")
        mat.use_nodes = True
        nt = mat.node_tree
        nt.nodes.clear()
        dark = nt.nodes.new("ShaderNodeBsdfDiffuse")
        dark.inputs["Color"].default_value = (0.01, 0.01, 0.01, 1.0)
        nt.links.new(dark.outputs["BSDF"], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    wire.material_slots[0].link = "OBJECT"
    wire.material_slots[0].material = mat
    return wire


def frame(camera, obj):
    """Point the camera at obj from the front-right, far enough to see all of it."""
    corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
    centre = corners.mean(axis=0)
    radius = np.linalg.norm(corners - centre, axis=1).max()
    direction = np.array([0.8, -1.6, 0.6]) if obj.dimensions.z > 1e-6 else np.array([0.4, -0.8, 1.6])
    direction /= np.linalg.norm(direction)
    distance = radius / math.sin(camera.data.angle / 2) * 1.05
    camera.location = centre + direction * distance
    look = centre - np.array(camera.location)
    camera.rotation_euler = Vector(look).to_track_quat("-Z", "Y").to_euler()


def render(objects, overlay_of, scene, tag):
    """One PNG per object, everything else in the scene hidden."""
    cam = scene.camera
    for obj in objects:
        shown = {obj.name, overlay_of[obj.name].name}
        for other in scene.objects:
            if other.type != "CAMERA" and other.type != "LIGHT":
                other.hide_render = other.name not in shown
        frame(cam, obj)
        path = OUT / f"{obj.name.lower().replace(' ', '_')}_{tag}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        yield path


def build_planar_sources():
    """A plate with round holes (a filled 2D curve) and a text: the planar meshers' inputs."""
    cu = bpy.data.curves.new("Plate", "CURVE")
    cu.dimensions = "2D"
    cu.fill_mode = "BOTH"

    def loop(xy):
        sp = cu.splines.new("POLY")
        sp.points.add(len(xy) - 1)
        for pt, (x, y) in zip(sp.points, xy):
            pt.co = (x, y, 0.0, 1.0)
        sp.use_cyclic_u = True

    loop([(-2, -1), (2, -1), (2, 1), (-2, 1)])
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    for cx, r in ((-1.1, 0.45), (0.2, 0.3), (1.2, 0.55)):
        loop(list(zip(cx + r * np.cos(t), r * np.sin(t))))
    plate = bpy.data.objects.new("Plate", cu)
    bpy.context.scene.collection.objects.link(plate)
    bpy.ops.object.text_add(location=(0, 3, 0))
    text = bpy.context.active_object
    text.name = "Text"
    text.data.body = "Mesh"
    return [plate, text]


def generate(sources, methods, mat):
    """Run automesh.generate with each method on each source; the new objects, named by method."""
    made = []
    for method in methods:
        for src in sources:
            for o in bpy.context.view_layer.objects:
                o.select_set(o is src)
            bpy.context.view_layer.objects.active = src
            t = time.perf_counter()
            bpy.ops.automesh.generate(method=method, min_angle=30.0)
            seconds = time.perf_counter() - t
            new = bpy.context.active_object
            new.data.materials.clear()
            new.data.materials.append(mat)
            made.append((method, src.name, new, seconds))
    return made


def tetrahedralise(src, mat, method="OCTREE", size=0.12):
    """Fill a closed primitive with tetrahedra and show them cut open (the view coloured by min dihedral angle)."""
    for o in bpy.context.view_layer.objects:
        o.select_set(o is src)
    bpy.context.view_layer.objects.active = src
    t = time.perf_counter()
    bpy.ops.automesh.generate(element_type="TET", method=method, size=size)
    seconds = time.perf_counter() - t
    vol = bpy.context.active_object
    vol.data.materials.clear()
    vol.data.materials.append(mat)
    view = vol.automesh_volume
    view.axis, view.offset, view.flip = "Y", 0.5, True  # keep the far half: the camera looks at the cut
    view.mode = "CUT"
    return vol, seconds


def ext_properties():
    return sys.modules[devext.module().__name__ + ".addon.properties"]


def min_angle_of(obj):
    """The smallest corner angle of obj's triangles in world space, in degrees."""
    m = np.array(obj.matrix_world)
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    tri = np.empty(len(obj.data.polygons) * 3, dtype=np.int32)
    obj.data.polygons.foreach_get("vertices", tri)
    p = co[tri.reshape(-1, 3)]
    worst = 180.0
    for i in range(3):
        u, v = p[:, (i + 1) % 3] - p[:, i], p[:, (i + 2) % 3] - p[:, i]
        c = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        worst = min(worst, float(np.degrees(np.arccos(np.clip(c, -1, 1))).min()))
    return worst


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    devext.enable()
    objects = build_scene()
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 8
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = 480, 360
    scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.75, 0.75, 0.78, 1.0)
    mat = quality_material()
    for obj in objects:
        obj.data.materials.clear()
        obj.data.materials.append(mat)
    overlay_of = {obj.name: edge_overlay(obj, 0.004 * max(obj.dimensions)) for obj in objects}
    for obj in scene.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0]

    timings, images, tables = {}, [], {}
    t = time.perf_counter()
    bpy.ops.automesh.check()
    timings["check"] = time.perf_counter() - t
    bpy.ops.object.mode_set(mode="OBJECT")
    for metric in METRICS:
        for obj in objects:
            obj.select_set(True)
        t = time.perf_counter()
        bpy.ops.automesh.quality(metric=metric)
        timings[metric] = time.perf_counter() - t
        tables[metric] = summarise(objects)
        images += list(render(objects, overlay_of, scene, metric))

    sources = build_planar_sources()
    methods = list(ext_properties().TRI_METHODS)
    made = generate(sources, methods, mat)
    for _, _, new, _ in made:
        overlay_of[new.name] = edge_overlay(new, 0.002 * max(new.dimensions))
    images += list(render([new for _, _, new, _ in made], overlay_of, scene, "mesh"))

    ico = next(o for o in objects if o.name == "Icosphere")
    cuts = [tetrahedralise(ico, mat, "OCTREE", 0.12), tetrahedralise(ico, mat, "DELAUNAY", 0.2)]
    for cut, _ in cuts:
        overlay_of[cut.name] = edge_overlay(cut, 0.002 * max(cut.dimensions))
    images += list(render([cut for cut, _ in cuts], overlay_of, scene, "cut"))
    for obj in scene.objects:
        obj.hide_render = False
    bpy.ops.wm.save_as_mainfile(filepath=str(OUT / "demo.blend"))

    for metric, rows in tables.items():
        print(f"\n{metric} (operator time {timings[metric]:.2f} s for {len(rows)} objects)")
        print(f"{'object':<14} {'faces':>6} {'mean':>8} {'harmonic':>9} {'worst':>8}  validity")
        for name, faces, _, mean, hmean, worst, valid in rows:
            print(f"{name:<14} {faces:>6} {mean:>8.4f} {hmean:>9.4f} {worst:>8.4f}  {valid}")
    print(f"\nvalidity check: {timings['check']:.2f} s")
    for obj in objects:
        if not obj.automesh.valid:
            for line in obj.automesh.report:
                print(f"  {obj.name}: {line.text}")
    print(f"\n{'planar input':<14} {'method':<16} {'triangles':>9} {'min angle':>9} {'mean RR':>8} {'worst RR':>8} {'seconds':>8}")
    for method, src, new, seconds in made:
        r = new.automesh
        angle = min_angle_of(new)
        print(f"{src:<14} {method.lower():<16} {r.count:>9} {angle:>9.2f} {r.mean:>8.4f} {r.worst:>8.4f} {seconds:>8.2f}")
    for cut, tet_seconds in cuts:
        r = cut.automesh
        print(f"\ntetrahedra: {cut.name}: {r.count} tetrahedra, min dihedral {r.worst:.2f} degrees, mean "
              f"{r.mean:.2f}, {tet_seconds:.2f} s; shown cut across Y")
    print(f"\nsaved {OUT / 'demo.blend'}")
    for p in images:
        print(f"rendered {p}")


if __name__ == "__main__":
    main()
