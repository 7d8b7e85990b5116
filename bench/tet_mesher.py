"""The Delaunay tetrahedral mesher against TetGen on the same closed surfaces and the same radius-edge bound.

    python bench/tet_mesher.py [--bound 1.4] [--repeat 1] [--shapes cube,sphere,torus,lshape,cavity,uvsphere,star]
                               [--gabriel] [--keep-surface] [--cpu] [--profile N]

meshcore: ``meshcore.tet.mesher.delaunay_mesh(surface, radius_edge=B, size=h)`` after a warm-up call (numba
compiled or loaded from its cache).  TetGen: the ``tetgen`` package (TetGen 1.6 through pyvista's wrapper),
``tetrahedralize(switches="pq{B}Q")`` plus ``a{V}`` with V = h^3 / (6 sqrt 2), the regular tetrahedron's volume,
when a size is given (TetGen bounds volumes, meshcore circumradii: the sizes are comparable, not equal).  Both
measured in this process, best of ``--repeat``.  Reported per mesher: tetrahedra, tetrahedra whose smallest
dihedral angle is below 10 degrees, the smallest dihedral angle, seconds; and meshcore over TetGen for the
count below 10 degrees and the seconds, and meshcore's seconds per phase (``DelaunayReport.times``: tetrahedralise,
recover, refine, improve).  ``--cpu`` measures process time instead of wall time (both meshers run in this
process on one thread, so on a shared machine that is the steadier figure); ``--profile N`` prints cProfile's N
most expensive functions (own time) per shape.  ``--keep-surface`` runs both with the surface kept (meshcore's
``keep_surface=True``, TetGen's ``Y``; the shapes then include Schönhardt's polyhedron, ``schoenhardt``).  Writes
bench/out/tet_mesher.json (``_gabriel``, ``_keep`` variants).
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

import solids  # noqa: E402
from test_stuffing import cube, icosphere, torus  # noqa: E402
from test_tet_mesher import l_shape, nested, schoenhardt  # noqa: E402

from meshcore.tet.mesher import delaunay_mesh  # noqa: E402
from meshcore.tet.slivers import qualities  # noqa: E402

SHAPES = {
    "cube": (lambda: cube(n=4), 0.15),
    "sphere": (lambda: icosphere(3), None),
    "torus": (lambda: torus(nu=32, nv=16), None),
    "lshape": (l_shape, 0.3),
    "cavity": (nested, 0.4),
    # small input angles: Blender's default UV sphere (float32, 11.25 degrees at the poles) and a star solid (a
    # spike of 18 degree face angles)
    "uvsphere": (solids.uv_sphere, None),
    "star": (lambda: solids.star_solid(np.random.default_rng(0).uniform(0.6, 1.4, solids.icosphere_vertices(2))),
             None),
    "schoenhardt": (schoenhardt, None),
}


def stats(P, T):
    q = qualities(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(T, dtype=np.int64))
    return len(T), int(np.count_nonzero(q < 10.0)), float(q.min())


CLOCK = time.perf_counter


def run_tetgen(s, B, h, keep=False):
    import tetgen

    sw = f"pq{B}{'Y' if keep else ''}Q" + (f"a{h ** 3 / (6 * 2 ** 0.5):.6g}" if h else "")
    t = CLOCK()
    g = tetgen.TetGen(np.asarray(s.points, dtype=np.float64), np.asarray(s.cells[0].data, dtype=np.int32))
    out = g.tetrahedralize(switches=sw)
    sec = CLOCK() - t
    return out[0], out[1], sec, sw


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bound", type=float, default=1.4)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--shapes", default=None, help="default: all but schoenhardt (all with --keep-surface)")
    ap.add_argument("--gabriel", action="store_true", help="meshcore splits every encroached boundary piece")
    ap.add_argument("--keep-surface", action="store_true", help="both keep the input surface (TetGen's Y)")
    ap.add_argument("--cpu", action="store_true", help="process time instead of wall time")
    ap.add_argument("--profile", type=int, default=0, help="print cProfile's N most expensive functions per shape")
    args = ap.parse_args()
    global CLOCK
    if args.cpu:
        CLOCK = time.process_time
    # warm-up: numba compiles (or loads) every kernel the timed runs take, keep_surface's walls-mode ones too
    for warm in (cube(n=1), schoenhardt()) if args.keep_surface else (cube(n=1),):
        delaunay_mesh(warm, args.bound, gabriel=args.gabriel, keep_surface=args.keep_surface)
    rows = []
    names = args.shapes.split(",") if args.shapes else [k for k in SHAPES if args.keep_surface or k != "schoenhardt"]
    for name in names:
        make, h = SHAPES[name]
        s = make()
        best, best_tg = np.inf, np.inf
        phases = None
        for _ in range(args.repeat):
            t = CLOCK()
            mesh, rep = delaunay_mesh(s, args.bound, size=h, gabriel=args.gabriel, keep_surface=args.keep_surface)
            sec = CLOCK() - t
            if sec < best:
                best, phases = sec, rep.times
            X, T, sec, sw = run_tetgen(s, args.bound, h, args.keep_surface)
            best_tg = min(best_tg, sec)
        n, bad, dmin = stats(mesh.points, mesh.cells_of("tetra"))
        n2, bad2, dmin2 = stats(X, T)
        row = dict(shape=name, triangles=len(s.cells[0]), size=h, bound=args.bound, switches=sw, gabriel=args.gabriel,
                   meshcore=dict(tetrahedra=n, below_10=bad, min_dihedral=round(dmin, 2), seconds=round(best, 3),
                                 surface_steiner=rep.surface_steiner, above_bound=rep.above_bound,
                                 recovery_steiner=rep.recovery_steiner,
                                 phases={k: round(v, 3) for k, v in phases.items()}),
                   tetgen=dict(tetrahedra=n2, below_10=bad2, min_dihedral=round(dmin2, 2), seconds=round(best_tg, 3)),
                   below_10_ratio=round(bad / bad2, 3) if bad2 else None, time_ratio=round(best / best_tg, 2))
        row["clock"] = "process" if args.cpu else "wall"
        rows.append(row)
        print(f"{name:8s} meshcore {n:>8,} tets {bad:>5} <10deg min {dmin:6.2f} {best:7.2f} s | "
              f"TetGen {n2:>8,} tets {bad2:>5} <10deg min {dmin2:6.2f} {best_tg:7.2f} s | time x{best / best_tg:.1f}")
        print("        phases (wall s): " + ", ".join(f"{k} {v:.3f}" for k, v in phases.items()))
        if args.profile:
            import cProfile
            import pstats

            pr = cProfile.Profile()
            pr.enable()
            delaunay_mesh(s, args.bound, size=h, gabriel=args.gabriel, keep_surface=args.keep_surface)
            pr.disable()
            pstats.Stats(pr).sort_stats("tottime").print_stats(args.profile)
    out = ROOT / "bench" / "out"
    out.mkdir(exist_ok=True)
    name = "tet_mesher" + ("_gabriel" if args.gabriel else "") + ("_keep" if args.keep_surface else "")
    (out / (name + ".json")).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
