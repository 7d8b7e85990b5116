"""The 3D advancing-front mesher against TetGen and Gmsh's 3D frontal and HXT on the same closed surfaces.

    python bench/tet_aft.py [--repeat 1] [--shapes sphere,cube,torus,plate,nested,knot] [--no-gmsh]
    python bench/tet_aft.py --robust 60      # random inputs: how many mesh, how many raise MeshError

All meshers keep the input surface as the boundary and get the same surfaces:
- meshcore: ``meshcore.tet.aft.advancing_front(surface, size=h)`` after a warm-up call (numba compiled or
  loaded from its cache), the clean-up on (``tet.slivers`` and ``tet.improve``);
- TetGen (the ``tetgen`` package, TetGen 1.6): ``tetrahedralize(switches="pq1.4YQ")`` (Y: no Steiner point on
  the surface), plus ``a{V}`` with V = h^3 / (6 sqrt 2), the regular tetrahedron's volume, when a size is given;
- Gmsh (the ``gmsh`` package): the surface as a discrete entity, a volume on its surface loops,
  ``Mesh.Algorithm3D`` = 4 (Frontal) and 10 (HXT), sizes from the surface (``MeshSizeMax`` = h when given);
  Gmsh optimises its tetrahedra by default (``Mesh.Optimize``).
Each is timed in this process, best of ``--repeat``.  Reported per mesher: tetrahedra, the smallest dihedral
angle, how many tetrahedra have one below 10 degrees, the mean radius ratio (3 r / R, 1 regular), seconds.
Writes bench/out/tet_aft.json.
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

from test_stuffing import cube, icosphere, torus  # noqa: E402
from test_tet_aft import torus_knot  # noqa: E402
from test_tet_mesher import voxels  # noqa: E402

from meshcore import CellBlock, Mesh, quality  # noqa: E402
from meshcore.tet.aft import advancing_front  # noqa: E402


def nested_spheres():
    a, b = icosphere(3, 1.0), icosphere(2, 0.5)
    return Mesh(np.vstack([a.points, b.points]),
                [CellBlock("triangle", np.vstack([a.cells[0].data, b.cells[0].data[:, ::-1] + len(a.points)]))])


def plate():
    return voxels([(i, j, 0) for i in range(8) for j in range(8)], scale=(0.25, 0.25, 0.1))


SHAPES = {
    "sphere": (lambda: icosphere(3), None),
    "cube": (lambda: cube(n=6), None),
    "torus": (lambda: torus(nu=48, nv=24), None),
    "plate": (plate, None),
    "nested": (nested_spheres, None),
    "knot": (lambda: torus_knot(nu=96, nv=10), None),
}


def stats(P, T, sec):
    m = Mesh(np.asarray(P, dtype=np.float64), [CellBlock("tetra", np.asarray(T, dtype=np.int64))])
    d = quality.measure(m, "min_dihedral")
    rr = quality.measure(m, "radius_ratio")
    return dict(tetrahedra=len(T), min_dihedral=round(float(d.min()), 2), below_10=int(np.count_nonzero(d < 10.0)),
                mean_radius_ratio=round(float(rr.mean()), 3), seconds=round(sec, 3))


def run_tetgen(s, h):
    import tetgen

    sw = "pq1.4YQ" + (f"a{h ** 3 / (6 * 2 ** 0.5):.6g}" if h else "")
    t = time.perf_counter()
    g = tetgen.TetGen(np.asarray(s.points, dtype=np.float64), np.asarray(s.cells[0].data, dtype=np.int32))
    X, T = g.tetrahedralize(switches=sw)[:2]
    return X, T, time.perf_counter() - t


def run_gmsh(s, h, algorithm):
    """Gmsh's volume mesh of the closed surface ``s`` (one discrete surface per shell, a volume on their loops)."""
    import gmsh

    from meshcore.tet.surface import closed_surface

    surf = closed_surface(s)
    P, T = np.asarray(s.points, dtype=np.float64), surf.triangles
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        loops = []
        for k, tri in enumerate(surf.shells):
            tag = k + 1
            gmsh.model.addDiscreteEntity(2, tag)
            used = np.unique(T[tri])
            gmsh.model.mesh.addNodes(2, tag, (used + 1).tolist(), P[used].ravel().tolist())
            gmsh.model.mesh.addElementsByType(tag, 2, [], (T[tri] + 1).ravel().tolist())
            loops.append(gmsh.model.geo.addSurfaceLoop([tag]))
        outer = [i for i in range(len(loops)) if surf.depth[i] == 0]
        holes = [i for i in range(len(loops)) if surf.depth[i] == 1]
        gmsh.model.geo.addVolume([loops[i] for i in outer + holes])
        gmsh.model.geo.synchronize()
        gmsh.option.setNumber("Mesh.Algorithm3D", algorithm)
        if h:
            gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        t = time.perf_counter()
        gmsh.model.mesh.generate(3)
        sec = time.perf_counter() - t
        tags, X, _ = gmsh.model.mesh.getNodes()
        _, nodes = gmsh.model.mesh.getElementsByType(4)
    finally:
        gmsh.finalize()
    idx = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    idx[tags.astype(np.int64)] = np.arange(len(tags))
    Tt = idx[nodes.astype(np.int64)].reshape(-1, 4)
    return X.reshape(-1, 3), Tt, sec


def robustness(n, seed=7):
    """Mesh random inputs and check each (tests/test_tet_mesher.check_mesh): ``n`` draws of unions of up to 11
    boxes in a 3x3x3 block (random height, every other one rotated, a third at a uniform random size; draws that
    are no clean closed surface are skipped), then n / 6 icospheres, tori and cubes under random rotations and
    shifts.  Prints how many meshed, raised MeshError, or gave a mesh that fails the check."""
    from test_tet_mesher import check_mesh, rotated

    from meshcore import MeshError
    from meshcore.tet.surface import closed_surface

    rng = np.random.default_rng(seed)
    inputs = []
    for k in range(n):
        cells = {tuple(x) for x in rng.integers(0, 3, size=(rng.integers(2, 12), 3))}
        s = voxels(sorted(cells), scale=(1.0, 1.0, rng.uniform(0.3, 1.0)))
        if k % 2:
            s = rotated(s, rng.uniform(0, 2 * np.pi, 3))
        if closed_surface(s).ok:
            inputs.append((s, None if k % 3 else rng.uniform(0.3, 0.8)))
    for _ in range(max(1, n // 6)):
        A = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        A[:, 0] *= np.sign(np.linalg.det(A))
        for base in (icosphere(2), torus(nu=24, nv=12), cube(n=3)):
            inputs.append((Mesh(base.points @ A.T + rng.normal(size=3), base.cells), None))
    ok, failed, wrong, notes = 0, 0, 0, []
    t = time.perf_counter()
    for s, h in inputs:
        try:
            mesh, _ = advancing_front(s, size=h)
            check_mesh(mesh, s)
            ok += 1
        except MeshError as e:
            failed += 1
            notes.append(str(e))
        except AssertionError as e:
            wrong += 1
            notes.append("WRONG: " + str(e)[:200])
    print(f"{len(inputs)} inputs: {ok} meshed and checked, {failed} MeshError, {wrong} wrong, "
          f"{time.perf_counter() - t:.1f} s")
    for line in notes[:10]:
        print(" ", line)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--shapes", default=",".join(SHAPES))
    ap.add_argument("--no-gmsh", action="store_true")
    ap.add_argument("--robust", type=int, default=0, help="mesh this many random inputs instead")
    args = ap.parse_args()
    advancing_front(icosphere(1))  # warm-up
    if args.robust:
        robustness(args.robust)
        return
    rows = []
    for name in args.shapes.split(","):
        make, h = SHAPES[name]
        s = make()
        row = dict(shape=name, triangles=len(s.cells[0]), size=h)
        best = {}
        for _ in range(args.repeat):
            t = time.perf_counter()
            mesh, rep = advancing_front(s, size=h)
            sec = time.perf_counter() - t
            if sec < best.get("meshcore", (np.inf,))[0]:
                best["meshcore"] = (sec, mesh.points, mesh.cells_of("tetra"))
            row["meshcore_report"] = dict(stuck_faces=rep.stuck_faces, star_pockets=rep.star_pockets,
                                          vertex_pockets=rep.vertex_pockets, ball_pockets=rep.ball_pockets,
                                          ear_pockets=rep.ear_pockets,
                                          flat_folds=rep.flat_folds,
                                          inserted=rep.inserted, removed=rep.removed,
                                          delaunay_pockets=rep.delaunay_pockets, grown_layers=rep.grown_layers,
                                          min_dihedral_before=round(rep.min_dihedral_before, 2))
            runs = [("tetgen", lambda: run_tetgen(s, h))]
            if not args.no_gmsh:
                runs += [("gmsh_frontal", lambda: run_gmsh(s, h, 4)), ("gmsh_hxt", lambda: run_gmsh(s, h, 10))]
            for key, fn in runs:
                try:
                    X, T, sec = fn()
                except Exception as e:  # a peer failing on a shape is a result too
                    row[key] = dict(error=str(e)[:200])
                    continue
                if sec < best.get(key, (np.inf,))[0]:
                    best[key] = (sec, X, T)
        for key, (sec, X, T) in best.items():
            row[key] = stats(X, T, sec)
        rows.append(row)
        line = [f"{name:7s}"]
        for key in ("meshcore", "tetgen", "gmsh_frontal", "gmsh_hxt"):
            r = row.get(key)
            if r and "error" not in r:
                line.append(f"{key} {r['tetrahedra']:>7,} min {r['min_dihedral']:5.2f} <10 {r['below_10']:>4} "
                            f"rr {r['mean_radius_ratio']:.3f} {r['seconds']:6.2f}s")
            elif r:
                line.append(f"{key} failed")
        print(" | ".join(line))
    out = ROOT / "bench" / "out"
    out.mkdir(exist_ok=True)
    (out / "tet_aft.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
