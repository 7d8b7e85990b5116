"""bpy.ops.automesh.generate(element_type="TET"): a volume-mesh object stored in the .blend, its cut and
exploded views coloured by tetrahedron quality, its export with boundary groups, bad surfaces refused."""

import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def select_only(*objs):
    for o in bpy.context.view_layer.objects:
        o.select_set(o in objs)
    bpy.context.view_layer.objects.active = objs[0] if objs else None


def module(automesh, name):
    return sys.modules[f"{automesh.__name__}.{name}"]


def two_material_cube():
    """The default cube, moved, rotated and scaled, its top face (local +z) in a second material."""
    cube = bpy.data.objects["Cube"]
    cube.location = (1.0, -2.0, 0.5)
    cube.rotation_euler = (0.2, 0.0, 0.4)
    cube.scale = (1.0, 1.5, 0.75)
    me = cube.data
    me.materials.clear()
    for name in ("Wall", "Lid"):
        me.materials.append(bpy.data.materials.new(name))
    for p in me.polygons:
        p.material_index = 1 if p.normal.z > 0.5 else 0
    return cube


def tets_of(automesh, obj, world=True):
    mesh = module(automesh, "addon.volume").load(obj, world=world)
    return mesh


def volumes(P, T):
    a, b, c, d = (P[T[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0


def canonical(P, T):
    """Tetrahedra by their corners' coordinates, in an order independent of node numbering."""
    X = np.round(P[T], 9)  # (m, 4, 3)
    key = X[..., 0] * 1e6 + X[..., 1] * 1e3 + X[..., 2]
    X = np.take_along_axis(X, np.argsort(key, axis=1)[:, :, None], axis=1).reshape(len(T), 12)
    return X[np.lexsort(X.T[::-1])]


@pytest.fixture
def volume_cube(scene, automesh):
    cube = two_material_cube()
    select_only(cube)
    assert bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=0.4) == {"FINISHED"}
    return cube, bpy.context.active_object


def test_a_closed_cube_becomes_tetrahedra_in_its_transform_with_tagged_boundary(volume_cube, automesh):
    cube, new = volume_cube
    assert new is not cube and new.name == "Cube octree" and new.select_get() and not cube.select_get()
    assert np.allclose(np.array(new.matrix_world), np.array(cube.matrix_world), atol=1e-6)
    mesh = tets_of(automesh, new)
    P, T = mesh.points, mesh.cells_of("tetra")
    v = volumes(P, T)
    assert len(T) > 100 and (v > 0).all()
    # meshed in world space: what meshcore makes of the world-space surface, the same tetrahedra in the same places
    m = np.array(cube.matrix_world)
    co = np.array([v.co[:] for v in cube.data.vertices]) @ m[:3, :3].T + m[:3, 3]
    quads = np.array([list(p.vertices) for p in cube.data.polygons])
    direct, _ = automesh.meshcore.api.volume_mesh(automesh.meshcore.Mesh(co, [("quad", quads)]), "octree", size=0.4)
    assert np.array_equal(T, direct.cells_of("tetra")) and np.allclose(P, direct.points, atol=1e-5)
    # the cube's world volume is 2 * 3 * 1.5 = 9, less what stuffing rounds off its edges at h = 0.4
    assert v.sum() == pytest.approx(9.0, rel=0.06)
    q = automesh.meshcore.quality.measure(mesh, "min_dihedral")
    assert q.min() > 10.7 and new.automesh.metric == "min_dihedral" and new.automesh.worst == pytest.approx(q.min(), abs=1e-3)
    # the boundary: two groups (Wall, Lid) named by their materials; the Lid is the top face in the object's frame
    B = mesh.cells_of("triangle")
    tag = mesh.cells[1].entity
    assert sorted(mesh.field_data) == ["Lid", "Wall"]
    lid = int(mesh.field_data["Lid"][0])
    local = tets_of(automesh, new, world=False).points
    c = local[B].mean(axis=1)
    # world distance from each centroid to the cube's six sides (local +-1, scaled by 1, 1.5, 0.75)
    s = np.array(cube.scale)
    gap = np.column_stack([(1 - c) * s, (1 + c) * s])
    assert np.array_equal(tag == lid, gap.argmin(axis=1) == 2)
    # displayed: the boundary triangles, in object space, painted
    me = new.data
    assert len(me.polygons) == len(B) and "AutoMesh Quality" in me.color_attributes
    assert [m.name for m in me.materials] == ["Wall", "Lid"]


def boundary_groups(automesh):
    bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=0.5)
    mesh = tets_of(automesh, bpy.context.active_object)
    return mesh, sorted(mesh.field_data)


def test_sharp_edges_and_face_sets_make_boundary_groups(scene, automesh):
    cube = bpy.data.objects["Cube"]
    select_only(cube)
    me = cube.data
    me.edges.foreach_set("use_edge_sharp", np.ones(len(me.edges), bool))
    mesh, names = boundary_groups(automesh)
    assert names == [f"Material {i}" for i in range(1, 7)]  # the default cube's one material, six groups
    # every boundary triangle of a group lies on one side of the cube
    B, tag = mesh.cells_of("triangle"), mesh.cells[1].entity
    c = mesh.points[B].mean(axis=1)
    side = np.column_stack([1 - c, 1 + c]).argmin(axis=1)
    assert all(len(np.unique(side[tag == t])) == 1 for t in range(1, 7))
    # face sets: top and bottom in one set, the sides in another: three groups (the ring of sides, top, bottom)
    me.edges.foreach_set("use_edge_sharp", np.zeros(len(me.edges), bool))
    sets = me.attributes.new(".sculpt_face_set", "INT", "FACE")
    sets.data.foreach_set("value", np.array([2 if abs(p.normal.z) > 0.5 else 1 for p in me.polygons], np.int32))
    select_only(cube)
    mesh, names = boundary_groups(automesh)
    assert names == ["Material 1", "Material 2", "Material 3"]
    tag = mesh.cells[1].entity
    c = mesh.points[mesh.cells_of("triangle")].mean(axis=1)
    side = np.column_stack([1 - c, 1 + c]).argmin(axis=1)  # the nearest side: 2 is +z, 5 is -z
    groups = [set(tag[side == k].tolist()) for k in range(6)]
    assert all(len(g) == 1 for g in groups)
    assert groups[0] == groups[1] == groups[3] == groups[4] and len({*groups[0], *groups[2], *groups[5]}) == 3


def test_saving_and_reopening_the_blend_gives_back_the_same_tetrahedra(volume_cube, automesh, tmp_path):
    _, new = volume_cube
    before = tets_of(automesh, new, world=False)
    path = str(tmp_path / "volume.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    after = tets_of(automesh, bpy.data.objects["Cube octree"], world=False)
    assert np.array_equal(after.points, before.points)  # float64 kept, not the float32 vertices
    for a, b in zip(after.cells, before.cells):
        assert a.type == b.type and np.array_equal(a.data, b.data) and np.array_equal(a.entity, b.entity)
    assert after.field_data.keys() == before.field_data.keys()


def test_an_open_surface_is_refused_with_its_defect_selected(scene, automesh):
    import bmesh

    cube = bpy.data.objects["Cube"]
    bm = bmesh.new()
    bm.from_mesh(cube.data)
    bmesh.ops.delete(bm, geom=[f for f in bm.faces if f.normal.z > 0.5], context="FACES_ONLY")
    bm.to_mesh(cube.data)
    bm.free()
    select_only(cube)
    before = np.array([v.co[:] for v in cube.data.vertices])
    n = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match=r"not closed: 4 open boundary edges"):
        bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=0.5)
    assert len(bpy.data.objects) == n and len(cube.data.polygons) == 5
    assert np.array_equal(np.array([v.co[:] for v in cube.data.vertices]), before)
    bpy.ops.object.mode_set(mode="OBJECT")
    selected = {v.index for v in cube.data.vertices if v.select}
    assert selected == {v.index for v in cube.data.vertices if v.co.z > 0}  # the hole's rim
    assert cube.automesh.checked and not cube.automesh.valid
    assert any("open boundary edges" in line.text for line in cube.automesh.report)


def test_a_self_intersecting_surface_is_refused_with_the_crossing_faces_selected(scene):
    import bmesh

    cube = bpy.data.objects["Cube"]
    bm = bmesh.new()
    bm.from_mesh(cube.data)
    copy = bmesh.ops.duplicate(bm, geom=list(bm.verts) + list(bm.edges) + list(bm.faces))
    bmesh.ops.translate(bm, verts=[g for g in copy["geom"] if isinstance(g, bmesh.types.BMVert)], vec=(0.5, 0.3, 0.2))
    bm.to_mesh(cube.data)
    bm.free()
    select_only(cube)
    n = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match=r"not closed and clean: \d+ pairs of faces that cross each other"):
        bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=0.5)
    assert len(bpy.data.objects) == n and len(cube.data.polygons) == 12
    bpy.ops.object.mode_set(mode="OBJECT")
    chosen = {p.index for p in cube.data.polygons if p.select}
    # the faces the other cube passes through: three of each (the corner of one inside the other)
    assert len(chosen) == 6 and len({i // 6 for i in chosen}) == 2


def test_a_triangle_method_cannot_make_tetrahedra_and_back(scene):
    select_only(bpy.data.objects["Cube"])
    with pytest.raises(RuntimeError, match="makes tetrahedra, not triangles"):
        bpy.ops.automesh.generate(element_type="TRI", method="OCTREE")
    with pytest.raises(RuntimeError, match="makes no tetrahedra yet"):
        bpy.ops.automesh.generate(element_type="TET", method="FRONTAL")


def face_arrays(obj):
    me = obj.data
    co = np.empty(3 * len(me.vertices), np.float32)
    me.vertices.foreach_get("co", co)
    corners = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", corners)
    owner = np.empty(len(me.polygons), np.int32)
    me.attributes["automesh_tet"].data.foreach_get("value", owner)
    color = np.empty(4 * len(me.loops), np.float32)
    me.color_attributes["AutoMesh Quality"].data.foreach_get("color", color)
    return co.reshape(-1, 3), corners.reshape(-1, 3), owner, color.reshape(-1, 4)


def test_cut_and_exploded_views_follow_their_settings_and_the_tet_quality(volume_cube, automesh):
    from importlib import import_module

    view = import_module(f"{automesh.__name__}.meshcore.tet.view")
    colors = module(automesh, "addon.colors")
    quality = automesh.meshcore.quality
    _, new = volume_cube
    mesh = tets_of(automesh, new)
    local = tets_of(automesh, new, world=False).points
    P, T = mesh.points, mesh.cells_of("tetra")
    settings = new.automesh_volume
    settings.axis, settings.offset = "Y", 0.4
    settings.mode = "CUT"
    X, F, owner, rgba = face_arrays(new)
    keep = view.side_of_plane(P, T, 1, 0.4)
    expect, expect_owner = view.hull_faces(T, keep)
    assert len(F) == len(expect) and np.array_equal(owner, expect_owner)
    assert np.allclose(X[F], local[expect], atol=1e-5)
    plane = P[:, 1].min() + 0.4 * np.ptp(P[:, 1])
    assert (P[T[owner]].mean(axis=1)[:, 1] <= plane).all() and len(np.unique(owner)) < len(T)
    # colours: each face the colour of its tetrahedron's min dihedral angle, measured independently
    q = quality.measure(mesh, "min_dihedral")
    good = quality.goodness(mesh, "min_dihedral", q)
    assert np.allclose(rgba.reshape(-1, 3, 4)[:, 0], colors.colormap(good[owner]))
    assert not np.allclose(rgba[0], rgba)  # a range of qualities, not one colour
    settings.flip = True
    _, F2, owner2, _ = face_arrays(new)
    assert (P[T[owner2]].mean(axis=1)[:, 1] >= plane).all()
    # exploded: 4 faces per kept tetrahedron, shrunk by the factor, coloured by radius ratio now
    settings.flip, settings.offset, settings.shrink = False, 1.0, 0.5
    settings.metric = "radius_ratio"
    settings.mode = "EXPLODE"
    X, F, owner, rgba = face_arrays(new)
    assert len(F) == 4 * len(T) and np.array_equal(owner, np.repeat(np.arange(len(T)), 4))
    c = local[T].mean(axis=1)
    assert np.allclose(X.reshape(-1, 4, 3), c[:, None] + 0.5 * (local[T] - c[:, None]), atol=1e-5)
    rr = quality.goodness(mesh, "radius_ratio", quality.measure(mesh, "radius_ratio"))
    assert np.allclose(rgba.reshape(-1, 3, 4)[:, 0], colors.colormap(rr[owner]))
    settings.mode = "BOUNDARY"
    assert len(new.data.polygons) == len(mesh.cells_of("triangle"))


def test_quality_of_a_volume_object_measures_its_tetrahedra_and_smoothing_leaves_it(volume_cube, automesh):
    _, new = volume_cube
    select_only(new)
    mesh = tets_of(automesh, new)
    assert bpy.ops.automesh.quality(metric="radius_ratio") == {"FINISHED"}
    q = automesh.meshcore.quality.measure(mesh, "radius_ratio")
    assert new.automesh_volume.metric == "radius_ratio" and new.automesh.count == len(q)
    assert new.automesh.worst == pytest.approx(q.min(), abs=1e-4)
    faces = len(new.data.polygons)
    with pytest.raises(RuntimeError, match="Select at least one mesh object to smooth"):
        bpy.ops.automesh.smooth()
    assert len(new.data.polygons) == faces


@pytest.mark.parametrize("ext", [".msh", ".vtu", ".inp", ".mesh"])
def test_export_reads_back_with_the_same_tetrahedra_and_groups(volume_cube, automesh, tmp_path, ext):
    _, new = volume_cube
    mesh = tets_of(automesh, new)
    path = str(tmp_path / f"cube{ext}")
    assert bpy.ops.automesh.export(filepath=path) == {"FINISHED"}
    back = automesh.meshcore.read(path)
    T = back.cells_of("tetra")
    assert np.allclose(canonical(back.points, T), canonical(mesh.points, mesh.cells_of("tetra")), atol=1e-6)
    # the boundary triangles keep their groups: the same triangles carry each tag
    tris = [b for b in back.cells if b.type == "triangle"]  # Gmsh's: one block per model face
    data = np.concatenate([b.data for b in tris])
    entity = np.concatenate([b.entity for b in tris])
    assert sorted(np.unique(entity)) == sorted(np.unique(mesh.cells[1].entity))
    for t in np.unique(mesh.cells[1].entity):
        mine = canonical(mesh.points, mesh.cells_of("triangle")[mesh.cells[1].entity == t][:, [0, 1, 2, 2]])
        theirs = canonical(back.points, data[entity == t][:, [0, 1, 2, 2]])
        assert mine.shape == theirs.shape and np.allclose(mine, theirs, atol=1e-6)


def test_export_of_a_planar_result_and_of_a_bad_name(scene, automesh, tmp_path):
    cube = bpy.data.objects["Cube"]
    select_only(cube)
    path = str(tmp_path / "cube.vtu")
    assert bpy.ops.automesh.export(filepath=path) == {"FINISHED"}
    back = automesh.meshcore.read(path)
    assert len(back.cells_of("quad")) == 6
    with pytest.raises(RuntimeError, match="choose a file ending in"):
        bpy.ops.automesh.export(filepath=str(tmp_path / "cube.obj"))


# -- progress and cancel: the modal path, driven by hand (see test_jobs.py) -------------------------------


class FakeWM:
    def __init__(self):
        self.calls = []

    def event_timer_add(self, step, window=None):
        return object()

    def event_timer_remove(self, timer):
        self.calls.append("timer-")

    def progress_begin(self, a, b):
        pass

    def progress_update(self, v):
        self.calls.append(("update", v))

    def progress_end(self):
        self.calls.append("end")

    def modal_handler_add(self, op):
        pass


class Context:
    """bpy.context with a window, a window manager and a workspace that record what the job shows."""

    def __init__(self):
        self.window, self.window_manager, self.screen = object(), FakeWM(), None
        self.workspace = SimpleNamespace(texts=[])
        self.workspace.status_text_set = self.workspace.texts.append

    def __getattr__(self, name):
        return getattr(bpy.context, name)


def generate_job(automesh, **settings):
    """A stand-in for the generate operator (a registered operator cannot be instantiated) with its methods."""
    ops = module(automesh, "addon.operators")
    jobs = module(automesh, "addon.jobs")
    gen = ops.AUTOMESH_OT_generate
    names = [n for n, v in vars(gen).items() if callable(v) and not n.startswith("__") and n not in ("invoke", "execute")]
    cls = type("Job", (jobs.BackgroundJob,), {n: vars(gen)[n] for n in names})
    op = cls()
    op.reports = []
    op.report = lambda kind, text: op.reports.append((kind, text))
    for k, v in dict(element_type="TET", method="OCTREE", size=0.4, radius_edge=2.0, graded=False).items():
        setattr(op, k, settings.get(k, v))
    return op


def drive(op, ctx, timeout=120.0):
    end = time.time() + timeout
    while time.time() < end:
        status = op.modal(ctx, SimpleNamespace(type="TIMER"))
        if status != {"RUNNING_MODAL"}:
            return status
        time.sleep(0.05)
    raise AssertionError("the job never ended")


def test_volume_generation_runs_in_the_background_and_finishes(scene, automesh):
    select_only(bpy.data.objects["Cube"])
    op, ctx = generate_job(automesh), Context()
    n = len(bpy.data.objects)
    assert op.invoke(ctx, SimpleNamespace(type="LEFTMOUSE")) == {"RUNNING_MODAL"}
    assert drive(op, ctx) == {"FINISHED"}
    assert len(bpy.data.objects) == n + 1 and bpy.context.active_object.name == "Cube octree"
    assert ctx.workspace.texts[0].startswith("AutoMesh:") and ctx.workspace.texts[-1] is None


def test_esc_cancels_volume_generation_with_nothing_changed(scene, automesh):
    select_only(bpy.data.objects["Cube"])
    op, ctx = generate_job(automesh, size=0.05), Context()  # long enough to be cancelled
    n = len(bpy.data.objects)
    assert op.invoke(ctx, SimpleNamespace(type="LEFTMOUSE")) == {"RUNNING_MODAL"}
    assert op.modal(ctx, SimpleNamespace(type="ESC")) == {"CANCELLED"}
    assert "timer-" in ctx.window_manager.calls and ctx.workspace.texts[-1] is None
    op._job.wait(120)
    assert len(bpy.data.objects) == n and ("INFO", "Cancelled: nothing was changed.") in [(k.pop(), t) for k, t in op.reports]


# -- the panel -------------------------------------------------------------------------------------


class RecordingLayout:
    def __init__(self, log):
        self.log = log

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, name
        self.log.append(("prop", name))

    def operator(self, idname, **kw):
        group, op = idname.split(".")
        assert op in dir(getattr(bpy.ops, group)), idname
        self.log.append(("operator", idname))
        return SimpleNamespace()

    def progress(self, **kw):
        pass

    def label(self, **kw):
        pass

    def box(self):
        return self

    column = row = lambda self, **kw: self


def drawn(automesh):
    log = []
    panel = SimpleNamespace(layout=RecordingLayout(log))
    module(automesh, "addon.panel").VIEW3D_PT_automesh.draw(panel, bpy.context)
    return [n for k, n in log if k == "prop"], [n for k, n in log if k == "operator"]


def test_delaunay_tetrahedra_can_keep_the_surface_triangles(scene, automesh):
    """keep_boundary for DELAUNAY tetrahedra (TetGen's -Y): the boundary triangles are the cube's own (its 12
    triangles, no node added on the surface), the volume exact."""
    cube = two_material_cube()
    select_only(cube)
    assert bpy.ops.automesh.generate(element_type="TET", method="DELAUNAY", size=0, keep_boundary=True) == {"FINISHED"}
    mesh = tets_of(automesh, bpy.context.active_object, world=False)
    P, T, B = mesh.points, mesh.cells_of("tetra"), mesh.cells_of("triangle")
    assert len(B) == 12 and len(np.unique(B)) == 8
    assert np.allclose(np.abs(P[np.unique(B)]), 1.0)  # the cube's corners only
    assert volumes(P, T).sum() == pytest.approx(8.0, rel=1e-9) and (volumes(P, T) > 0).all()


def test_the_panel_shows_tet_settings_view_controls_and_export(volume_cube, automesh):
    settings = bpy.context.scene.automesh
    settings.method = "FRONTAL"
    settings.element_type = "TET"
    assert settings.method == "DELAUNAY"  # picking tetrahedra picks a method that makes them
    settings.method = "OCTREE"
    props, ops = drawn(automesh)
    assert {"element_type", "method", "size", "graded"} <= set(props)
    assert not {"min_angle", "radius_edge", "merge_coplanar"} & set(props)
    assert {"automesh.generate", "automesh.export"} <= set(ops)
    assert "mode" in props and "metric" in props and "offset" not in props
    settings.method = "DELAUNAY"  # makes tetrahedra too, bounded by the radius-edge ratio
    assert {"radius_edge", "keep_boundary", "merge_coplanar"} <= set(drawn(automesh)[0])
    assert not {"min_angle", "graded"} & set(drawn(automesh)[0])
    _, new = volume_cube
    new.automesh_volume.mode = "CUT"
    props = drawn(automesh)[0]
    assert {"axis", "offset", "flip"} <= set(props) and "shrink" not in props
    new.automesh_volume.mode = "EXPLODE"
    assert "shrink" in drawn(automesh)[0]
    settings.element_type = "TRI"
    props = drawn(automesh)[0]
    assert settings.method == "DELAUNAY" and "min_angle" in props and "radius_edge" not in props



def test_graded_octree_tetrahedra_are_fewer_and_fill_the_same_solid(scene, automesh):
    """OCTREE with Graded: the same solid (volume), the angle bounds, fewer tetrahedra than the uniform
    lattice at the same size."""
    sphere = bpy.data.objects.new("Ball", bpy.data.meshes.new("Ball"))
    bpy.context.scene.collection.objects.link(sphere)
    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=3, radius=1.0)
    bm.to_mesh(sphere.data)
    bm.free()
    counts = {}
    for graded in (False, True):
        select_only(sphere)
        assert bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=0.08, graded=graded) == {"FINISHED"}
        mesh = tets_of(automesh, bpy.context.active_object, world=False)
        P, T = mesh.points, mesh.cells_of("tetra")
        v = volumes(P, T)
        assert (v > 0).all() and v.sum() == pytest.approx(4.0 / 3.0 * np.pi, rel=0.05)
        counts[graded] = len(T)
    assert counts[True] < 0.9 * counts[False]


def test_a_closed_cube_becomes_advancing_front_tetrahedra_on_its_own_triangles(scene, automesh):
    """method ADVANCING_FRONT for TET: the tetrahedra fill the cube exactly, the boundary is the cube's own
    (triangulated) faces with no point added, and the panel offers only the size for it."""
    generate_fields = module(automesh, "addon.properties").generate_fields
    cube = two_material_cube()
    select_only(cube)
    assert bpy.ops.automesh.generate(element_type="TET", method="ADVANCING_FRONT", size=0) == {"FINISHED"}
    new = bpy.context.active_object
    assert new.name == "Cube aft"
    mesh = tets_of(automesh, new, world=False)
    P, T = mesh.points, mesh.cells_of("tetra")
    v = volumes(P, T)
    assert (v > 0).all() and v.sum() == pytest.approx(8.0, rel=1e-9)
    B = mesh.cells_of("triangle")
    assert len(np.unique(B)) == len(cube.data.vertices)  # the boundary nodes are the cube's eight corners
    settings = bpy.context.scene.automesh
    settings.element_type = "TET"
    settings.method = "ADVANCING_FRONT"
    assert generate_fields(settings) == ("element_type", "method", "size")


def test_a_closed_cube_becomes_delaunay_tetrahedra_that_keep_its_surface(scene, automesh):
    """method DELAUNAY for TET: the tetrahedra fill the cube exactly (volume), every boundary node lies on the
    cube's faces, the radius-edge setting reaches the mesher, and the materials still group the boundary."""
    cube = two_material_cube()
    select_only(cube)
    assert bpy.ops.automesh.generate(element_type="TET", method="DELAUNAY", size=0, radius_edge=1.6) == {"FINISHED"}
    new = bpy.context.active_object
    assert new.name == "Cube delaunay"
    mesh = tets_of(automesh, new, world=False)
    P, T = mesh.points, mesh.cells_of("tetra")
    v = volumes(P, T)
    assert len(T) >= 6 and (v > 0).all()
    assert v.sum() == pytest.approx(8.0, rel=1e-9)  # the default cube, in its own frame: 2 x 2 x 2
    B = mesh.cells_of("triangle")
    assert np.all(np.isclose(np.abs(P[np.unique(B)]).max(axis=1), 1.0))  # boundary nodes on the faces
    tag = next(b.entity for b in mesh.cells if b.type == "triangle")
    lid = np.isclose(P[B].mean(axis=1)[:, 2], 1.0)
    assert len(np.unique(tag[lid])) == 1 and not set(tag[lid]) & set(tag[~lid])


def test_delaunay_tetrahedra_merge_coplanar_faces_unless_told_not_to(scene, automesh):
    """Merge Coplanar (on by default) lets a flat quad's two triangles follow either diagonal: on a subdivided
    cube no point goes on its surface, so its boundary has as many triangles as the cube's faces make; off, the
    recovery adds points where the tetrahedralisation took the other diagonals. Both fill the cube exactly."""
    bpy.ops.object.select_all(action="SELECT")
    bpy.ops.object.delete()
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.subdivide(number_cuts=2)
    bpy.ops.object.mode_set(mode="OBJECT")
    quads = len(cube.data.polygons)
    counts = {}
    for merge in (True, False):
        select_only(cube)
        assert bpy.ops.automesh.generate(element_type="TET", method="DELAUNAY", size=0,
                                         merge_coplanar=merge) == {"FINISHED"}
        mesh = tets_of(automesh, bpy.context.active_object, world=False)
        P, T = mesh.points, mesh.cells_of("tetra")
        assert volumes(P, T).sum() == pytest.approx(8.0, rel=1e-9) and (volumes(P, T) > 0).all()
        counts[merge] = len(mesh.cells_of("triangle"))
    assert counts[True] == 2 * quads < counts[False]
