"""Quality and validity speed on large meshes, against VTK's vtkMeshQuality where it has the metric.

    scripts/run_isolated.sh .venv/bin/python bench/quality_validity.py [--side 700] [--tet-side 40] [--hex-side 60]

A perturbed structured triangle mesh of the unit square (2 side^2 triangles,
about 1M for the default) and the same mesh lifted onto a wavy surface; a
perturbed structured tetrahedral mesh of the unit cube (6 tet_side^3 tets,
384k for the default) and hexahedral one (hex_side^3 hexes, 216k); a perturbed
quad grid (side^2 quads).
meshcore.quality.measure for the hot metrics side by side with VTK's (the
ratio is VTK's time over ours: above 1, we are faster) and with the numpy
definition measure used before the numba kernels (gather the (m, k, 3) block,
then the vectorised function), best of five after a warm-up (numba compiled);
meshcore.validity.check, best of two.
Writes bench/out/quality_validity.json.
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

from meshcore import quality, validity  # noqa: E402
from meshes import hex_grid, quad_grid, tet_grid, tri_grid  # noqa: E402

VTK_CELL = {"triangle": (5, "Triangle"), "quad": (9, "Quad"), "tetra": (10, "Tet"), "hexahedron": (12, "Hex")}

# (mesh, our metric, VTK's measure or None)
CASES = [
    ("triangles", "radius_ratio", "RadiusRatio"),
    ("triangles", "scaled_jacobian", "ScaledJacobian"),
    ("triangles", "min_angle", "MinAngle"),
    ("triangles", "edge_ratio", "EdgeRatio"),
    ("triangles", "shape_ratio", None),
    ("quads", "scaled_jacobian", "ScaledJacobian"),
    ("quads", "min_angle", "MinAngle"),
    ("tets", "radius_ratio", "RadiusRatio"),
    ("tets", "scaled_jacobian", "ScaledJacobian"),
    ("tets", "min_dihedral", "MinAngle"),
    ("tets", "edge_ratio", "EdgeRatio"),
    ("hexes", "scaled_jacobian", "ScaledJacobian"),
    ("hexes", "edge_ratio", "EdgeRatio"),  # Verdict's takes the longest of edges 0-5 only: the same work, nearly
]


def best(fn, n=5):
    fn()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def vtk_quality(mesh, measure):
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

    block = mesh.cells[mesh.element_blocks()[0]]
    code, prefix = VTK_CELL[block.type]
    conn = block.data
    k = conn.shape[1]
    grid = vtk.vtkUnstructuredGrid()
    pts = vtk.vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(mesh.points, dtype=np.float64), deep=True))
    grid.SetPoints(pts)
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, len(conn) * k + 1, k, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(conn.ravel().astype(np.int64), deep=True))
    grid.SetCells(code, cells)
    q = vtk.vtkMeshQuality()
    q.SetInputData(grid)
    getattr(q, f"Set{prefix}QualityMeasureTo{measure}")()

    def run():
        q.Modified()  # else the pipeline returns its cached output
        q.Update()

    return run


def jittered(mesh, amp, seed=1):
    """The mesh with every point moved by up to amp in each coordinate (some elements may invert)."""
    out = mesh.copy()
    out.points = out.points + np.random.default_rng(seed).uniform(-amp, amp, out.points.shape)
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--side", type=int, default=700)
    p.add_argument("--tet-side", type=int, default=40)
    p.add_argument("--hex-side", type=int, default=60)
    args = p.parse_args()
    planar = tri_grid(args.side, args.side, jitter=0.3)
    surface = planar.copy()
    x, y = surface.points[:, 0], surface.points[:, 1]
    surface.points[:, 2] = 0.1 * np.sin(6 * x) * np.cos(5 * y)
    meshes = {
        "triangles": planar,
        "quads": quad_grid(args.side, args.side, jitter=0.3),
        "tets": jittered(tet_grid(args.tet_side), 0.2 / args.tet_side),
        "hexes": jittered(hex_grid(args.hex_side), 0.2 / args.hex_side),
    }
    rows = {}
    for kind, name, vtk_name in CASES:
        mesh = meshes[kind]
        ours = best(lambda: quality.measure(mesh, name))
        block = mesh.cells[mesh.element_blocks()[0]]
        numpy_s = best(lambda: quality.METRICS[name].kernel(block.type, mesh.points[block.data], None))
        theirs = float("nan")
        if vtk_name is not None:
            try:
                theirs = best(vtk_quality(mesh, vtk_name))
            except ImportError:
                pass
        rows[f"{kind}.{name}"] = {"elements": mesh.n_elements, "meshcore_s": ours, "numpy_s": numpy_s,
                                  "vtk_s": theirs, "vtk_over_meshcore": theirs / ours}
    rows["check_planar"] = {"elements": planar.n_elements, "meshcore_s": best(lambda: validity.check(planar), 2)}
    rows["check_surface"] = {"elements": surface.n_elements, "meshcore_s": best(lambda: validity.check(surface), 2)}
    print(", ".join(f"{m.n_elements:,} {k}" for k, m in meshes.items()) + " (best of runs after warm-up, seconds)")
    print(f"  {'':<28} {'measure':>8} {'numpy':>8} {'VTK':>8} {'VTK/measure':>12} {'numpy/measure':>14}")
    for k, r in rows.items():
        if "numpy_s" not in r:
            print(f"  {k:<28} {r['meshcore_s']:8.4f}")
            continue
        vtk = f"{r['vtk_s']:8.4f} {r['vtk_over_meshcore']:12.2f}" if np.isfinite(r["vtk_s"]) else f"{'-':>8} {'-':>12}"
        print(f"  {k:<28} {r['meshcore_s']:8.4f} {r['numpy_s']:8.4f} {vtk} {r['numpy_s'] / r['meshcore_s']:14.1f}")
    out = ROOT / "bench" / "out"
    out.mkdir(exist_ok=True)
    (out / "quality_validity.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
