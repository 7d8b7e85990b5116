"""python -m meshcore: the command line.

    python -m meshcore quality IN -o OUT [--size H] [--json]
    python -m meshcore check IN [--json]
    python -m meshcore mesh IN -o OUT [--method delaunay|frontal|quadtree|aft] [--min-angle DEG] [--max-area A]
                                      [--size H] [--keep-boundary] [--smooth] [--conforming] [--json]
                                      [--progress]
    python -m meshcore mesh IN.stl|.obj|.off|.ply -o OUT.msh|.vtu|.inp|.mesh --dim 3 [--method octree|delaunay|aft]
                                      [--size H] [--radius-edge R] [--keep-boundary] [--no-merge] [--json]
                                      [--progress]

Meshing shows a progress bar on a terminal; Ctrl-C cancels it (exit 130).

Exit status: 0 success (and, for ``check``, a valid mesh), 1 an invalid mesh,
2 bad input or usage.  Bad input prints one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import MeshError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m meshcore", description="Automatic mesh generation and mesh quality.")
    sub = p.add_subparsers(dest="command", required=True)

    q = sub.add_parser("quality", help="compute every applicable quality metric and write them as mesh data")
    q.add_argument("input", help="mesh file in any format meshio reads")
    q.add_argument("-o", "--output", required=True, help="output mesh file (metrics as cell data, valence as point data)")
    q.add_argument("--size", type=float, default=None, help="desired element size for size_deviation (default: the mean size)")
    q.add_argument("--json", action="store_true", help="print the overall statistics per metric as JSON")

    m = sub.add_parser("mesh", help="triangulate a planar domain with quality bounds")
    m.add_argument("input", help="a Triangle .poly file, or a planar mesh or polyline in any format meshio reads")
    m.add_argument("-o", "--output", required=True, help="output mesh file (regions as cell data, classification kept)")
    m.add_argument("--method", default=None, choices=["delaunay", "frontal", "quadtree", "aft", "octree"],
                   help="meshing method (default: delaunay in 2D, octree in 3D)")
    m.add_argument("--dim", type=int, default=2, choices=[2, 3],
                   help="2: triangulate a planar domain; 3: tetrahedralise the solid a closed surface bounds")
    m.add_argument("--min-angle", type=float, default=None, help="smallest angle bound in degrees (default 20)")
    m.add_argument("--max-area", type=float, default=None, help="largest triangle area")
    m.add_argument("--size", type=float, default=None, help="element size (default: from the domain's feature size)")
    m.add_argument("--keep-boundary", action="store_true",
                   help="keep the input segments as given (--dim 3 --method delaunay: add no point on the surface)")
    m.add_argument("--radius-edge", type=float, default=None,
                   help="--dim 3 --method delaunay: largest circumradius / shortest edge of a tetrahedron (default 1.4)")
    m.add_argument("--no-merge", action="store_true",
                   help="--dim 3 --method delaunay: every input triangle is a facet of its own (by default a planar "
                        "quadrilateral of two is one facet, split along either diagonal; TetGen's -M)")
    m.add_argument("--graded", action="store_true",
                   help="--dim 3 --method octree: a graded lattice (2:1 balanced octree), --size near the surface only")
    m.add_argument("--smooth", action="store_true", help="smooth and swap edges afterwards")
    m.add_argument("--conforming", action="store_true",
                   help="delaunay: split segments until every triangle is Delaunay (Triangle's -D)")
    m.add_argument("--json", action="store_true", help="print counts, phase times and quality statistics as JSON")
    m.add_argument("--progress", action="store_true", help="show the progress bar even when stderr is not a terminal")

    c = sub.add_parser("check", help="validity report; exits 1 on an invalid mesh")
    c.add_argument("input", help="mesh file in any format meshio reads")
    c.add_argument("--json", action="store_true", help="print the report as JSON")
    return p


def _load(path):
    from . import io

    mesh = io.read(path)
    io.require_usable(mesh, f"'{path}'")
    return mesh


def cmd_quality(args) -> int:
    from . import io, quality

    if args.size is not None and not (args.size > 0):
        raise MeshError("--size must be a positive number.")
    mesh = _load(args.input)
    out = quality.annotate(mesh, size=args.size)
    io.write(out, args.output)
    stats = {name: quality.statistics(values, name) for name, values in quality.evaluate(mesh, size=args.size).items()}
    if args.json:
        print(json.dumps({name: s.to_dict() for name, s in stats.items()}, indent=2))
    else:
        print(f"{'metric':<18} {'mean':>10} {'harmonic':>10} {'worst':>10} {'best':>10} {'count':>9}")
        for name, s in stats.items():
            print(f"{name:<18} {s.mean:>10.4g} {s.harmonic_mean:>10.4g} {s.worst:>10.4g} {s.best:>10.4g} {s.count:>9d}")
        print(f"wrote {args.output}")
    return 0


def cmd_check(args) -> int:
    from . import validity

    mesh = _load(args.input)
    report = validity.check(mesh)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        for line in report.summary():
            print(line)
    return 0 if report.valid else 1


def _load_domain(path):
    """A PlanarDomain and the plane it lies in (None for a .poly file, which is already 2D)."""
    from . import io, planar
    from .poly import read_poly

    if str(path).lower().endswith(".poly"):
        return read_poly(path), None
    mesh = io.read(path)
    if not mesh.cells:
        raise MeshError(f"'{path}' has no cells: give faces or lines that bound the domain.")
    if not np.isfinite(mesh.points).all():
        raise MeshError(f"'{path}' has NaN or infinite coordinates.")
    faces = [b for b in mesh.cells if b.dim == 2]
    what = f"'{path}'"
    if faces:
        sizes = np.concatenate([np.full(len(b), b.data.shape[1]) for b in faces])
        corners = np.concatenate([b.data.ravel() for b in faces])
        region = None
        for key in ("region", "gmsh:physical", "medit:ref"):
            if key in mesh.cell_data:
                region = np.concatenate([mesh.cell_data[key][i] for i, b in enumerate(mesh.cells) if b.dim == 2])
                break
        lines = mesh.cells_of("line")
        return planar.domain_from_faces(mesh.points, sizes, corners, lines, np.ones(len(lines), bool), region, what)
    return planar.domain_from_lines(mesh.points, mesh.cells_of("line"), what)


def run_with_progress(fn, show: bool):
    """fn(progress) in a worker thread, a bar on stderr when ``show``; Ctrl-C cancels it (KeyboardInterrupt)."""
    from .progress import Bar, Job, Progress

    bar = Bar(sys.stderr) if show else None
    job = Job(fn, Progress(bar))
    try:
        while not job.wait(0.1):  # the main thread stays free for Ctrl-C while the kernels work
            pass
    except KeyboardInterrupt:
        job.cancel()
        raise
    finally:
        if bar is not None:
            bar.close()
    return job.result()


def cmd_mesh_volume(args) -> int:
    from . import api, io, quality

    method = args.method or "octree"
    if method not in api.VOLUME_METHODS:
        raise MeshError(f"--method {method} is a planar method; for --dim 3 choose {', '.join(api.VOLUME_METHODS)}.")
    if args.size is not None and not args.size > 0:
        raise MeshError("--size must be a positive number.")
    if method != "delaunay" and (args.radius_edge is not None or args.keep_boundary or args.no_merge):
        raise MeshError("--radius-edge, --keep-boundary and --no-merge apply to --dim 3 --method delaunay only.")
    if method != "octree" and args.graded:
        raise MeshError("--graded applies to --dim 3 --method octree only.")
    for flag in ("min_angle", "max_area", "conforming", "smooth"):
        if getattr(args, flag):
            raise MeshError(f"--{flag.replace('_', '-')} applies to planar meshing, not to --dim 3.")
    surface = _load(args.input)
    options = {"radius_edge": args.radius_edge, "keep_surface": args.keep_boundary,
               "merge_coplanar": not args.no_merge} if method == "delaunay" else {}
    if method == "octree":
        options = {"graded": args.graded}
    mesh, report = run_with_progress(lambda progress: api.volume_mesh(surface, method, args.size, progress, **options),
                                     show=(args.progress or sys.stderr.isatty()) and not args.json)
    io.write(mesh, args.output)
    stats = {name: quality.statistics(quality.measure(mesh, name), name) for name in ("min_dihedral", "radius_ratio")}
    if args.json:
        report["quality"] = {name: s.to_dict() for name, s in stats.items()}
        print(json.dumps(report, indent=2))
    else:
        d, r = stats["min_dihedral"], stats["radius_ratio"]
        print(f"{report['tetrahedra']:,} tetrahedra, {report['points']:,} points; smallest dihedral angle "
              f"{d.worst:.2f} deg, radius ratio mean {r.mean:.4f}, worst {r.worst:.4f}")
        print(f"wrote {args.output}")
    return 0


def cmd_mesh(args) -> int:
    from . import api, io, quality

    if args.dim == 3:
        return cmd_mesh_volume(args)
    if args.radius_edge is not None:
        raise MeshError("--radius-edge bounds tetrahedra: add --dim 3 --method delaunay.")
    if args.graded:
        raise MeshError("--graded grades an octree of tetrahedra: add --dim 3 --method octree.")
    if args.no_merge:
        raise MeshError("--no-merge applies to the facets of a closed surface: add --dim 3 --method delaunay.")
    if args.method is None:
        args.method = "delaunay"
    if args.method not in api.PLANAR_METHODS:
        raise MeshError(f"--method {args.method} meshes volumes: add --dim 3, or choose a planar method.")
    domain, plane = _load_domain(args.input)
    mesh, report = run_with_progress(
        lambda progress: api.planar_mesh(domain, args.method, args.min_angle, args.max_area, args.size,
                                         args.keep_boundary, args.smooth, progress=progress,
                                         conforming=args.conforming),
        show=(args.progress or sys.stderr.isatty()) and not args.json,
    )
    if plane is not None:
        mesh.points = plane.to_3d(mesh.points[:, :2])
    io.write(mesh, args.output)
    stats = {name: quality.statistics(quality.measure(mesh, name), name) for name in ("radius_ratio", "min_angle")}
    if args.json:
        report["quality"] = {name: s.to_dict() for name, s in stats.items()}
        print(json.dumps(report, indent=2))
    else:
        r, a = stats["radius_ratio"], stats["min_angle"]
        print(f"{report['triangles']:,} triangles, {report['points']:,} points; smallest angle {a.worst:.2f} deg, "
              f"radius ratio mean {r.mean:.4f}, harmonic {r.harmonic_mean:.4f}, worst {r.worst:.4f}")
        for line in report["input"]:
            print(line)
        print(f"wrote {args.output}")
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"quality": cmd_quality, "check": cmd_check, "mesh": cmd_mesh}[args.command](args)
    except MeshError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted.", file=sys.stderr)
        return 130
