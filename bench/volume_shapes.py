"""Every volume method on every test solid (tests/solids.py), beside TetGen: which shapes mesh, and how well.

    python bench/volume_shapes.py [--methods delaunay,octree] [--shapes knot,cylinder,...]

For each solid and method: ``meshcore.api.volume_mesh(surface, method)`` at its defaults (the octree at a
lattice spacing of a quarter of the solid's thinnest extent, capped at a tenth of its diagonal), after a
warm-up on a small cube so the numba compile is not counted.  TetGen: ``tetrahedralize(switches="pq1.4Q")``,
the same radius-edge bound as the Delaunay mesher's default.  Reported: input triangles, tetrahedra, the
smallest dihedral angle, how many tetrahedra have one below 10 degrees, seconds, or the one-line error a
method stopped with.  Writes bench/out/volume_shapes.json.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import solids as S  # noqa: E402
from test_stuffing import icosphere, torus  # noqa: E402

from meshcore import api  # noqa: E402
from meshcore.errors import MeshError  # noqa: E402
from meshcore.tet.slivers import qualities  # noqa: E402

SHAPES = {
    "sphere": lambda: icosphere(3),
    "torus": lambda: torus(nu=32, nv=16),
    "torus knot": S.torus_knot,
    "cylinder": S.cylinder,
    "L block": S.l_block,
    "frame": S.frame,
    "steps": S.stepped,
    "plate 3x3x0.5": lambda: S.box(3, 3, 0.5, (6, 6, 1)),
    "plate 3x3x0.3": lambda: S.box(3, 3, 0.3, (6, 6, 1)),
    "plate 3x3x0.1": lambda: S.box(3, 3, 0.1, (6, 6, 1)),
    "star solid": lambda: S.star_solid(np.random.default_rng(0).uniform(0.6, 1.4, S.icosphere_vertices(2))),
    "UV sphere": S.uv_sphere,
}


def octree_size(surface):
    ext = surface.points.max(axis=0) - surface.points.min(axis=0)
    return float(min(0.25 * ext.min(), 0.1 * np.linalg.norm(ext)))


def dihedral_stats(P, T):
    q = qualities(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(T, dtype=np.int64))
    return float(q.min()), int(np.count_nonzero(q < 10.0))


def run_ours(surface, method):
    size = octree_size(surface) if method == "octree" else None
    t = time.perf_counter()
    try:
        mesh, _ = api.volume_mesh(surface, method=method, size=size)
    except MeshError as e:
        return {"error": str(e), "seconds": time.perf_counter() - t}
    sec = time.perf_counter() - t
    tets = mesh.cells_of("tetra")
    dmin, below = dihedral_stats(mesh.points, tets)
    return {"tets": len(tets), "min_dihedral": dmin, "below_10": below, "seconds": sec}


def run_tetgen(surface):
    import tetgen

    t = time.perf_counter()
    try:
        tg = tetgen.TetGen(surface.points, surface.cells[0].data)
        P, T = tg.tetrahedralize(switches="pq1.4Q")[:2]
    except Exception as e:  # TetGen reports through RuntimeError and friends
        return {"error": str(e).splitlines()[0] if str(e) else type(e).__name__, "seconds": time.perf_counter() - t}
    sec = time.perf_counter() - t
    dmin, below = dihedral_stats(P, T)
    return {"tets": len(T), "min_dihedral": dmin, "below_10": below, "seconds": sec}


def cell(r):
    if "error" in r:
        return f"FAILS ({r['seconds']:.1f} s): {r['error'][:70]}"
    return f"{r['tets']:>8,} tets  min {r['min_dihedral']:5.1f}  <10: {r['below_10']:>4}  {r['seconds']:7.2f} s"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--methods", default="delaunay,octree")
    ap.add_argument("--shapes", default=",".join(SHAPES))
    args = ap.parse_args()
    methods = args.methods.split(",")
    for m in methods:  # warm-up: compile or load every kernel
        api.volume_mesh(S.box(1, 1, 1, (2, 2, 2)), method=m, size=0.25 if m == "octree" else None)
    rows = {}
    for name in args.shapes.split(","):
        surface = SHAPES[name]()
        row = {"input_triangles": len(surface.cells[0].data), "tetgen": run_tetgen(surface)}
        print(f"{name} ({row['input_triangles']} triangles)")
        print(f"  {'tetgen':9s} {cell(row['tetgen'])}")
        for m in methods:
            row[m] = run_ours(surface, m)
            print(f"  {m:9s} {cell(row[m])}", flush=True)
        rows[name] = row
    out = ROOT / "bench" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "volume_shapes.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
