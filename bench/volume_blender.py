"""Tetrahedra in Blender: generation, storage, the view modes, .blend round trip and export, on an icosphere.

    make bench            (all benchmarks)
    scripts/run_isolated.sh .venv/bin/python bench/volume_blender.py [--size H]

Fills a unit icosphere (subdivision 4) with tetrahedra at lattice spacing H
(default 0.05: about 400k tetrahedra) through bpy.ops.automesh.generate, then
times the add-on's own parts: storing the tetrahedra on the mesh, each view
mode's refresh (hull or shrunk faces, quality, colours), saving and reopening
the .blend and reading the arrays back, and writing each export format.  The
first generate call's time includes numba's compile when the cache is cold
(and devext's extension lives in a fresh HOME each run, so it is); the second
is the warm time.
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def run(size):
    import bpy

    import devext

    devext.enable()
    ext = devext.module()
    volume = sys.modules[ext.__name__ + ".addon.volume"]
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=4)
    r = {}
    src = bpy.context.active_object
    r["generate_first_s"], _ = timed(lambda: bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=size))
    bpy.data.objects.remove(bpy.context.active_object)
    bpy.context.view_layer.objects.active = src
    src.select_set(True)
    r["generate_s"], _ = timed(lambda: bpy.ops.automesh.generate(element_type="TET", method="OCTREE", size=size))
    obj = bpy.context.active_object
    mesh = volume.load(obj)
    r["tetrahedra"], r["nodes"] = len(mesh.cells_of("tetra")), mesh.n_points
    r["store_s"], _ = timed(lambda: volume.store(obj.data, mesh, {1: "surface 1"}, [0, 0]))
    view = obj.automesh_volume
    view.axis, view.offset = "X", 0.5
    for mode in ("BOUNDARY", "CUT", "EXPLODE"):
        r[f"view_{mode.lower()}_s"], _ = timed(lambda: setattr(view, "mode", mode))
        r[f"view_{mode.lower()}_faces"] = len(obj.data.polygons)
    view.mode = "CUT"
    r["view_cut_move_s"], _ = timed(lambda: setattr(view, "offset", 0.3))  # a slider step
    r["view_recolour_s"], _ = timed(lambda: setattr(view, "metric", "radius_ratio"))  # a new metric: measured
    view.mode = "BOUNDARY"
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "volume.blend")
        r["save_s"], _ = timed(lambda: bpy.ops.wm.save_as_mainfile(filepath=path))
        r["blend_mb"] = os.path.getsize(path) / 1e6
        r["open_s"], _ = timed(lambda: bpy.ops.wm.open_mainfile(filepath=path))
        obj = bpy.data.objects["Icosphere octree"]
        r["load_s"], back = timed(lambda: volume.load(obj, world=True))
        assert len(back.cells_of("tetra")) == r["tetrahedra"]
        for ext_ in (".msh", ".vtu", ".inp", ".mesh"):
            bpy.context.view_layer.objects.active = obj
            out = os.path.join(tmp, "volume" + ext_)
            r[f"export{ext_}_s"], _ = timed(lambda: bpy.ops.automesh.export(filepath=out))
            r[f"export{ext_}_mb"] = os.path.getsize(out) / 1e6
    return r


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--size", type=float, default=0.05, help="lattice spacing of the tetrahedra")
    args = p.parse_args()
    r = run(args.size)
    print(f"icosphere, h = {args.size}: {r['tetrahedra']:,} tetrahedra, {r['nodes']:,} nodes")
    for k, v in r.items():
        if k.endswith("_s"):
            print(f"  {k[:-2]:<16} {v:8.3f} s")
    print(f"  .blend {r['blend_mb']:.1f} MB; faces shown: boundary {r['view_boundary_faces']:,}, cut "
          f"{r['view_cut_faces']:,}, exploded {r['view_explode_faces']:,}")
    out = Path(__file__).resolve().parent / "out"
    out.mkdir(exist_ok=True)
    (out / "volume_blender.json").write_text(json.dumps(r, indent=2))


if __name__ == "__main__":
    main()
