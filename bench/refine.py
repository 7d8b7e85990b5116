"""Delaunay refinement: meshcore's refine vs Shewchuk's Triangle and Gmsh's Delaunay, side by side.

    python bench/refine.py
    python bench/refine.py --profile-small   # where a small mesh's time goes (refine's parts, Triangle)

Three domains (a square with two circular holes, a 12-tooth gear with a hole,
a 40-point random star with a hole), each meshed with Triangle's switches
pq30, pq33, pq30a0.0001 and pq33a0.0001 and with ``refine(domain, q,
max_area=a, size=math.inf)`` (no size field: quality and area only, as
Triangle's -q -a).  Gmsh (algorithm 5, Delaunay) has no angle bound: it is
given the uniform size h of equilateral triangles that would make as many
elements as Triangle made (h = sqrt(4 A / (sqrt(3) N))), so its column shows
what a comparable mesh costs there.  Each is timed after a warm-up call
(numba compiled and cached), best of three.  Reported per row: elements,
smallest angle, mean radius ratio (2 r_in / r_circ, 1 for equilateral),
seconds, and the ratios meshcore / Triangle.

Then a scaling table on the square with holes (pq30, max_area from 1e-3 down
to 1e-5): elements and seconds for meshcore, Triangle and Gmsh, and the
exponent k of the least-squares fit seconds ~ elements^k (about 1 for an
O(n) refinement: the work per inserted point is constant).

Then the element-count ratio over 20 random stars (seeds 0-19 of the star
above, about 100 triangles each, where one point is 1%): mean, min, max.

Writes bench/out/refine.json.
"""

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def circle(c, r, k):
    th = np.linspace(0, 2 * np.pi, k + 1)[:-1]
    return np.column_stack([c[0] + r * np.cos(th), c[1] + r * np.sin(th)])


def domain_loops():
    """name -> loops (outer boundary first, then holes)."""
    out = {"square with holes": [np.array([(0, 0), (2, 0), (2, 1), (0, 1)], float), circle((0.5, 0.5), 0.2, 16),
                                 circle((1.5, 0.5), 0.3, 24)]}
    pts = []
    for i in range(12):
        a, da = 2 * np.pi * i / 12, 2 * np.pi / 12
        for f, r in ((0, 1.0), (0.2, 1.25), (0.5, 1.25), (0.7, 1.0)):
            pts.append((r * np.cos(a + f * da), r * np.sin(a + f * da)))
    out["gear with hole"] = [0.5 * np.array(pts), circle((0, 0), 0.2, 20)]
    rng = np.random.default_rng(1)
    t = 2 * np.pi * (np.arange(40) + 0.5 * rng.random(40)) / 40
    rad = 0.6 + 0.4 * rng.random(40)
    out["random star with hole"] = [np.column_stack([rad * np.cos(t), rad * np.sin(t)]), circle((0.05, 0), 0.25, 10)]
    return out


def domains():
    from meshcore.domain import PlanarDomain

    return {name: PlanarDomain.from_loops(loops) for name, loops in domain_loops().items()}


def loops_area(loops):
    def shoelace(r):
        return 0.5 * abs(np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1]))

    return shoelace(loops[0]) - sum(shoelace(r) for r in loops[1:])


def stats(P, T):
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    la = np.hypot(*(b - c).T)
    lb = np.hypot(*(c - a).T)
    lc = np.hypot(*(a - b).T)
    area = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    s = 0.5 * (la + lb + lc)
    rin = area / s
    rcirc = la * lb * lc / (4 * area)
    cosines = [((lb ** 2 + lc ** 2 - la ** 2) / (2 * lb * lc)), ((la ** 2 + lc ** 2 - lb ** 2) / (2 * la * lc)),
               ((la ** 2 + lb ** 2 - lc ** 2) / (2 * la * lb))]
    amin = np.degrees(np.arccos(np.clip(np.max(cosines, axis=0), -1, 1))).min()
    return float(amin), float(np.mean(2 * rin / rcirc))


def best(fn, k=3):
    out = None
    tb = math.inf
    for _ in range(k):
        t = time.perf_counter()
        out = fn()
        tb = min(tb, time.perf_counter() - t)
    return tb, out


class Gmsh:
    """Gmsh's 2D Delaunay (Mesh.Algorithm 5) on the loops, uniform size h: (points, triangles)."""

    def __init__(self):
        import gmsh

        self.gmsh = gmsh
        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.Algorithm", 5)

    def mesh(self, loops, h):
        g = self.gmsh
        g.model.add("bench")
        curve_loops = []
        for ring in loops:
            p = [g.model.geo.addPoint(float(x), float(y), 0.0, h) for x, y in ring]
            lines = [g.model.geo.addLine(p[i], p[(i + 1) % len(p)]) for i in range(len(p))]
            curve_loops.append(g.model.geo.addCurveLoop(lines))
        g.model.geo.addPlaneSurface(curve_loops)
        g.model.geo.synchronize()
        g.model.mesh.generate(2)
        tags, coords, _ = g.model.mesh.getNodes()
        P = np.zeros((int(tags.max()) + 1, 2))
        P[tags.astype(np.int64)] = coords.reshape(-1, 3)[:, :2]
        _, _, nodes = g.model.mesh.getElements(2, -1)
        T = np.concatenate(nodes).astype(np.int64).reshape(-1, 3)
        g.model.remove()
        return P, T


def fixed(a):
    """a number as Triangle's switches read it (no exponent: 'e' would be a switch)."""
    return f"{a:.12f}".rstrip("0")


def comparable_h(area, n):
    """The side of equilateral triangles of which n cover the area."""
    return math.sqrt(4.0 * area / (math.sqrt(3.0) * n))


def scaling(gm, refine, triangle):
    name = "square with holes"
    loops = domain_loops()[name]
    d = domains()[name]
    tri_in = {"vertices": d.points, "segments": d.segments, "holes": d.holes}
    rows = []
    print(f"\nscaling on {name}, pq30 with decreasing max_area (best of 3):")
    print(f"{'max_area':>9s} {'meshcore':>20s} {'Triangle':>20s} {'Gmsh':>20s} {'ratio':>6s}")
    for a in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5):
        tm, (mesh, _) = best(lambda a=a: refine(d, 30, max_area=a, size=math.inf))
        ts, T = best(lambda a=a: triangle.triangulate(tri_in, f"pq30a{fixed(a)}Q"))
        nm, nt = len(mesh.cells_of("triangle")), len(T["triangles"])
        h = comparable_h(loops_area(loops), nt)
        tg, (_, TG) = best(lambda h=h: gm.mesh(loops, h), k=1 if a < 1e-4 else 3)
        rows.append({"max_area": a, "meshcore": {"elements": nm, "seconds": tm},
                     "triangle": {"elements": nt, "seconds": ts}, "gmsh": {"elements": len(TG), "seconds": tg}})
        print(f"{a:9.0e} {nm:8d} {tm:9.4f} s {nt:8d} {ts:9.4f} s {len(TG):8d} {tg:9.4f} s {tm / ts:6.2f}")
    fits = {}
    for key in ("meshcore", "triangle", "gmsh"):
        n = np.log([r[key]["elements"] for r in rows])
        t = np.log([r[key]["seconds"] for r in rows])
        fits[key] = float(np.polyfit(n, t, 1)[0])
    print("fitted exponent k of seconds ~ elements^k: " + ", ".join(f"{k} {v:.2f}" for k, v in fits.items()))
    return {"domain": name, "rows": rows, "exponent": fits}


def random_stars(refine, triangle):
    from meshcore.domain import PlanarDomain

    out = {}
    print("\nelement-count ratio meshcore / Triangle over 20 random stars with a hole:")
    for q in (30, 33):
        ratios = []
        for seed in range(20):
            rng = np.random.default_rng(seed)
            t = 2 * np.pi * (np.arange(40) + 0.5 * rng.random(40)) / 40
            rad = 0.6 + 0.4 * rng.random(40)
            d = PlanarDomain.from_loops([np.column_stack([rad * np.cos(t), rad * np.sin(t)]),
                                         circle((0.05, 0), 0.25, 10)])
            T = triangle.triangulate({"vertices": d.points, "segments": d.segments, "holes": d.holes}, f"pq{q}Q")
            mesh, _ = refine(d, q, size=math.inf)
            ratios.append(len(mesh.cells_of("triangle")) / len(T["triangles"]))
        r = np.array(ratios)
        out[f"pq{q}"] = {"mean": float(r.mean()), "min": float(r.min()), "max": float(r.max())}
        print(f"  pq{q}: mean {r.mean():.3f}, min {r.min():.3f}, max {r.max():.3f}")
    return out


def main():
    import triangle

    from meshcore.tri.refine import refine

    gm = Gmsh()
    rows = []
    loops_of = domain_loops()
    for name, d in domains().items():
        tri_in = {"vertices": d.points, "segments": d.segments, "holes": d.holes}
        area = loops_area(loops_of[name])
        for q, a in ((30, None), (33, None), (30, 1e-4), (33, 1e-4)):
            sw = f"pq{q}" + (f"a{fixed(a)}" if a else "")
            refine(d, q, max_area=a, size=math.inf)  # warm-up
            ts, T = best(lambda sw=sw, tri_in=tri_in: triangle.triangulate(tri_in, sw + "Q"))
            tm, (mesh, rep) = best(lambda d=d, q=q, a=a: refine(d, q, max_area=a, size=math.inf))
            h = comparable_h(area, len(T["triangles"]))
            tg, (PG, TG) = best(lambda h=h, name=name: gm.mesh(loops_of[name], h))
            sa, ra = stats(T["vertices"], T["triangles"])
            sm, rm = stats(mesh.points[:, :2], mesh.cells_of("triangle"))
            sg, rg = stats(PG, TG)
            nt, nm, ng = len(T["triangles"]), len(mesh.cells_of("triangle")), len(TG)
            rows.append({"domain": name, "switches": sw,
                         "triangle": {"elements": nt, "min_angle": sa, "radius_ratio": ra, "seconds": ts},
                         "meshcore": {"elements": nm, "min_angle": sm, "radius_ratio": rm, "seconds": tm,
                                      "work": rep.work},
                         "gmsh": {"elements": ng, "min_angle": sg, "radius_ratio": rg, "seconds": tg, "h": h},
                         "ratio": {"elements": nm / nt, "seconds": tm / ts}})
            print(f"{name:22s} {sw:12s} elements {nm:6d} / {nt:6d} ({nm / nt:5.3f}) / gmsh {ng:6d}  min angle "
                  f"{sm:5.2f} / {sa:5.2f} / {sg:5.2f}  radius ratio {rm:.3f} / {ra:.3f} / {rg:.3f}  seconds "
                  f"{tm:.4f} / {ts:.4f} ({tm / ts:5.2f}) / gmsh {tg:.4f}")
    scale = scaling(gm, refine, triangle)
    stars = random_stars(refine, triangle)
    out = ROOT / "bench" / "out"
    out.mkdir(exist_ok=True)
    (out / "refine.json").write_text(json.dumps({"rows": rows, "scaling": scale, "random_stars": stars}, indent=1))


def profile_small():
    """Where a small refinement's time goes.  ``refine(d, 30, size=inf)`` against Triangle's whole pq30 run,
    best of 400 interleaved calls; then its parts, each best of 400: the Python checks (``_kernel_inputs``),
    the one kernel call (``_refine_whole``), building the Mesh from its arrays; and inside the kernel, timed
    in a numba loop (no call overhead), the CDT alone (``_cdt``: BRIO, insertion, recovery,
    classification), the CDT plus the refinement's set-up (``_prepare``), and the whole kernel."""
    import triangle
    from numba import njit

    import meshcore.tri.cdt as C
    import meshcore.tri.refine as R
    from meshcore.mesh import CellBlock, Mesh

    @njit
    def loop_cdt(pts, segs, holes, regions, seed, snap, dg, nx, reps):
        s = 0
        for _ in range(reps):
            s += C._cdt(pts, segs, holes, regions, seed, snap, dg, nx)[5]
        return s

    @njit
    def loop_prepare(pts, segs, holes, regions, seed, snap, dg, nx, reps):
        s = 0
        for _ in range(reps):
            c = C._cdt(pts, segs, holes, regions, seed, snap, dg, nx)
            s += R._prepare(c[1], c[2], c[3], c[4], c[5], c[6], c[10], c[11], c[12], pts, segs, regions, -1.0,
                            np.int64(50_000_000))[-1]
        return s

    @njit
    def loop_whole(pts, segs, holes, regions, seed, snap, dg, nx, markers, b2, offk, lens2, cb, reps):
        s = 0
        for _ in range(reps):
            s += R._refine_whole(pts, segs, holes, regions, seed, snap, dg, nx, markers, -1.0, np.int64(50_000_000),
                                 b2, offk, lens2, True, cb)[0]
        return s

    def best_loop(fn, args, reps=200, k=10):
        fn(*args, 1)
        tb = math.inf
        for _ in range(k):
            t = time.perf_counter()
            fn(*args, reps)
            tb = min(tb, time.perf_counter() - t)
        return tb / reps * 1e6

    q = 30.0
    c = math.cos(math.radians(q))
    offk = R.OFF_CENTRE * math.sqrt((1.0 + c) / (1.0 - c))
    b2 = (1.0 / (2.0 * math.sin(math.radians(q)))) ** 2
    lens2 = math.cos(math.radians(2 * q)) ** 2
    cb = math.cos(math.radians(q - 1e-9))
    for name, d in domains().items():
        tri_in = {"vertices": d.points, "segments": d.segments, "holes": d.holes}
        R.refine(d, q, size=math.inf)
        args = C._kernel_inputs(d, 0)
        markers = np.ascontiguousarray(d.segment_markers, dtype=np.int32)
        _, _, out, _ = R._refine_whole(*args, markers, -1.0, np.int64(50_000_000), b2, offk, lens2, True, cb)
        P, T, te, attr, L, le, lr, pe = out[:8]
        steps = {  # timed in turn in every one of the 400 rounds, so that a load on the machine hits all alike
            "refine": lambda: R.refine(d, q, size=math.inf),
            "Triangle": lambda: triangle.triangulate(tri_in, "pq30Q"),
            "checks (_kernel_inputs)": lambda: C._kernel_inputs(d, 0),
            "one kernel call": lambda: R._refine_whole(*args, markers, -1.0, np.int64(50_000_000), b2, offk, lens2,
                                                       True, cb),
            "Mesh from the arrays": lambda: Mesh(P, [CellBlock("triangle", T, te), CellBlock("line", L, le)],
                                                 cell_data={"region": [attr, lr]}, point_entity=pe),
        }
        best = dict.fromkeys(steps, math.inf)
        for _ in range(400):
            for k, fn in steps.items():
                t = time.perf_counter()
                fn()
                best[k] = min(best[k], time.perf_counter() - t)
        total, tt = best.pop("refine"), best.pop("Triangle")
        parts = {k: v * 1e6 for k, v in best.items()}
        inside = {
            "_cdt": best_loop(loop_cdt, args),
            "_cdt + _prepare": best_loop(loop_prepare, args),
            "whole kernel": best_loop(loop_whole, args + (markers, b2, offk, lens2, cb)),
        }
        print(f"{name}: refine {total * 1e6:.0f} us, Triangle {tt * 1e6:.0f} us ({total / tt:.2f}x); "
              f"{len(T)} triangles")
        for k, v in parts.items():
            print(f"  {k:26s} {v:7.1f} us")
        print(f"  {'(the rest: report, glue)':26s} {total * 1e6 - sum(parts.values()):7.1f} us")
        print("  inside the kernel (numba loop): " + ", ".join(f"{k} {v:.1f} us" for k, v in inside.items()))


if __name__ == "__main__":
    if "--profile-small" in sys.argv:
        profile_small()
    else:
        main()
