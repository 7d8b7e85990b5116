"""Quadtree meshing: quality of the named cases and the growth of the cost with the element count.

    python bench/quadtree.py [--repeat 3]

Cases (uniform size h): the unit square at h = 0.05 and h = 0.02; the plate
with holes (a 4 x 2 plate, two circular holes and a slot) at h = 0.05 and
h = 0.02.  Reported per case: elements, smallest angle, mean and harmonic
radius ratio (2r / R, ``meshcore.quality``), seconds (best of ``repeat``,
after a numba warm-up), the per-phase seconds of the best run, and the
boundary cells clipped and fallen back to the gap treatment.

Scaling: the unit square at h = 0.04 / 2^k (k = 0..4, about 1.5 thousand to
0.4 million triangles), with seconds / (N log2 N) per run; near-constant
values mean the N log N growth the method promises (a tree of depth log N,
a constant number of neighbour lookups per cell, one CDT of the cut cells).  Writes
bench/out/quadtree.json.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import circle  # noqa: E402
from meshcore import quality
from meshcore.domain import PlanarDomain
from meshcore.tri.quadtree import quadtree


SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
PLATE = [np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float), circle((1, 1), 0.5, 64), circle((3, 1), 0.3, 48, 0.1),
         np.array([[1.9, 0.3], [2.1, 0.3], [2.1, 1.7], [1.9, 1.7]])]


def stats(mesh):
    rr = quality.measure(mesh, "radius_ratio")
    ang = quality.measure(mesh, "min_angle")
    return {"elements": len(rr), "smallest_angle": float(ang.min()), "mean_radius_ratio": float(rr.mean()),
            "harmonic_radius_ratio": float(len(rr) / np.sum(1.0 / rr))}


def run(loops, h, repeat):
    d = PlanarDomain.from_loops(loops)
    best, best_report, mesh = np.inf, None, None
    for _ in range(repeat):
        t = time.perf_counter()
        mesh, r = quadtree(d, size=h)
        dt = time.perf_counter() - t
        if dt < best:
            best, best_report = dt, r
    return mesh, best, best_report


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    quadtree(PlanarDomain.from_loops([SQUARE]), size=0.1)  # numba warm-up (compile or load the cache)
    rows = []
    for name, loops, h in [("unit square", [SQUARE], 0.05), ("unit square", [SQUARE], 0.02),
                           ("plate with holes", PLATE, 0.05), ("plate with holes", PLATE, 0.02)]:
        m, s, r = run(loops, h, args.repeat)
        a = stats(m)
        rows.append(dict(case=name, h=h, **a, seconds=s, phases=r.times, leaves=sum(r.cells_per_level),
                         template_cells=r.template_cells, cut_cells=r.cut_cells, snapped=r.snapped,
                         fallback_cells=r.fallback_cells, whole_fallback=r.whole_fallback))
        print(f"{name:18s} h={h:<6g} {a['elements']:8d} el  min {a['smallest_angle']:5.2f} deg  "
              f"rr {a['mean_radius_ratio']:.4f} / {a['harmonic_radius_ratio']:.4f}  {s:7.3f} s  "
              f"cut cells {r.cut_cells} (fallback {r.fallback_cells}{', whole gap' if r.whole_fallback else ''})",
              flush=True)
    scaling = []
    for k in range(5):
        h = 0.04 / 2 ** k
        m, s, r = run([SQUARE], h, max(1, args.repeat if k < 4 else 1))
        n = len(m.cells_of("triangle"))
        per = s / (n * np.log2(n))
        scaling.append({"h": h, "elements": n, "seconds": s, "seconds_per_n_log_n": per, "phases": r.times})
        print(f"scaling h={h:<9g} {n:9d} el  {s:8.3f} s  {per * 1e9:7.1f} ns / (N log2 N)", flush=True)
    out = ROOT / "bench" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "quadtree.json").write_text(json.dumps({"cases": rows, "scaling": scaling}, indent=2) + "\n")


if __name__ == "__main__":
    main()
