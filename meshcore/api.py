"""One entry per meshing method: domain + settings -> Mesh.

The command line and the Blender add-on both call these, so a method behaves
the same everywhere.  Each returns ``(mesh, report)``: the mesh classified
(nodes and lines on model edges carry the segment markers, triangles their
region), and a report dict with counts, phase times and what was done to the
input.
"""

from __future__ import annotations

import time

from .domain import PlanarDomain
from .errors import MeshError

PLANAR_METHODS = ("delaunay", "frontal", "quadtree", "aft")
VOLUME_METHODS = ("delaunay", "octree", "aft")
DEFAULT_MIN_ANGLE = 20.0


def planar_mesh(
    domain: PlanarDomain,
    method: str = "delaunay",
    min_angle: float | None = None,
    max_area: float | None = None,
    size=None,
    keep_boundary: bool = False,
    smooth: bool = False,
    progress=None,
    conforming: bool = False,
):
    """Triangulate a planar domain with quality bounds.

    - ``method``: "delaunay" (Ruppert/Chew refinement with off-centres),
      "frontal" (Rebay's frontal-Delaunay: near-equilateral triangles),
      "quadtree" (a balanced quadtree cut by the boundary, cells split by
      templates) or "aft" (an advancing front of boundary edges);
    - ``min_angle`` (degrees): the smallest angle bound, honoured everywhere
      except next to input angles smaller than it.  "delaunay" refines to it
      (default 20); the other methods, when it is given and some triangle
      falls below it, finish with Delaunay refinement on their own nodes
      (``enforce_angle``), which adds points only where triangles are bad;
    - ``max_area``: an area bound for every triangle (regions may set their own):
      exact for "delaunay"; the other methods mesh at the size of the
      equilateral triangle of that area, and ``above_area_bound`` in the report
      counts the triangles left above it;
    - ``size``: a number, a callable h(points), a SizeField, or None for the
      domain's own local feature size, graded;
    - ``keep_boundary``: keep the input segments' discretisation: no segment
      is divided, before or during meshing (for "delaunay", Triangle's -YY:
      a triangle that could only be improved by splitting a segment stays as
      it is, and the report counts those below the bounds);
    - ``conforming`` ("delaunay" only): split segments until every triangle
      is Delaunay, not only constrained Delaunay (Triangle's -D);
    - ``smooth``: Laplacian smoothing and quality edge swaps afterwards, never
      inverting a triangle nor moving boundary nodes;
    - ``progress``: a ``meshcore.progress.Progress`` told each phase; cancelling
      it stops the work at the next checkpoint with ``Cancelled``.
    """
    from . import sizing
    from .progress import Progress
    from .tri import aft, boundary, frontal, quadtree, refine, regions

    if method not in PLANAR_METHODS:
        raise MeshError(f"Unknown planar method '{method}'; choose one of {', '.join(PLANAR_METHODS)}.")
    if max_area is not None and not max_area > 0:
        raise MeshError("The maximum area must be a positive number.")
    if conforming and method != "delaunay":
        raise MeshError("Conforming Delaunay meshes come from the delaunay method only.")
    if conforming and keep_boundary:
        raise MeshError("A conforming Delaunay mesh splits segments, so it cannot keep the boundary as given.")
    progress = progress or Progress()
    times = {}
    # crossings, T-junctions and coincident points resolved once, before sizes and the boundary's division
    progress.update("planarise", 0.0)
    t = time.perf_counter()
    domain, notes = boundary.planarise(domain)
    times["planarise"] = time.perf_counter() - t
    progress.update("size field", 0.02)
    t = time.perf_counter()
    field = sizing.default_size(domain.points, domain.segments, size)
    times["size field"] = time.perf_counter() - t
    angle = DEFAULT_MIN_ANGLE if min_angle is None else float(min_angle)
    if method == "delaunay":
        d = domain
        if not keep_boundary:
            progress.update("boundary", 0.05)
            t = time.perf_counter()
            d = boundary.discretise(domain, field)
            times["boundary"] = time.perf_counter() - t
        progress.update(method, 0.1)
        t = time.perf_counter()
        mesh, rep = refine.refine(d, min_angle=angle, max_area=max_area, size=field,
                                  split_boundary=not keep_boundary, conforming=conforming,
                                  progress=progress.span(0.1, 0.9, method))
    else:  # these divide the boundary themselves and turn the area bounds into sizes (tri/regions.py)
        mesher = {"frontal": frontal.frontal, "quadtree": quadtree.quadtree, "aft": aft.aft}[method]
        progress.update(method, 0.1)
        t = time.perf_counter()
        mesh, rep = mesher(domain, size=field, min_angle=min_angle, max_area=max_area, keep_boundary=keep_boundary,
                           progress=progress.span(0.1, 0.9, method))
    times[method] = time.perf_counter() - t
    fixed = None
    if method != "delaunay" and min_angle is not None:
        progress.update("angle bound", 0.9)
        t = time.perf_counter()
        mesh, fixed = enforce_angle(mesh, domain, float(min_angle), keep_boundary)
        times["angle bound"] = time.perf_counter() - t
    if smooth:
        from .optimize import smooth as smoothing
        from .optimize import swap

        progress.update("smooth", 0.9)
        t = time.perf_counter()
        mesh = swap.quality_flips(smoothing.laplacian(mesh))
        times["smooth"] = time.perf_counter() - t
    progress.update("done", 1.0)
    report = {
        "method": method,
        "points": mesh.n_points,
        "triangles": len(mesh.cells_of("triangle")),
        "boundary_pieces": len(mesh.cells_of("line")),
        "min_angle_bound": angle if method == "delaunay" else min_angle,
        "above_area_bound": int(len(regions.area_excess(mesh, domain, max_area))),
        "times": times,
        "input": notes + (rep.summary() if hasattr(rep, "summary") else []) + ([fixed] if fixed else []),
    }
    return mesh, report


def enforce_angle(mesh, domain: PlanarDomain, min_angle: float, keep_boundary: bool = False):
    """``mesh`` with every angle at least ``min_angle`` (but next to smaller input angles), and a sentence.

    When some triangle is below the bound, the mesh's nodes and boundary pieces become the input of Delaunay
    refinement with no size bound (``refine(..., size=math.inf)``, Triangle's -q): the constrained Delaunay
    triangulation of the nodes, refined only where a triangle fails the bound, so a good mesh keeps its nodes
    and gains points only around its bad triangles (its connectivity becomes constrained Delaunay).  With
    ``keep_boundary`` no boundary piece is split.  Returns (mesh, None) when nothing was below the bound.
    """
    import math

    import numpy as np

    from . import quality
    from .tri import refine

    ang = quality.measure(mesh, "min_angle")
    bad = int(np.count_nonzero(ang < min_angle))
    if bad == 0:
        return mesh, None
    lines = mesh.cells_of("line")
    line_entity = next(b.entity for b in mesh.cells if b.type == "line")
    P = mesh.points[:, :2]
    nodes = PlanarDomain(P, lines, line_entity, domain.holes, domain.regions)
    out, rep = refine.refine(nodes, min_angle=min_angle, size=math.inf, split_boundary=not keep_boundary)
    added = out.n_points - mesh.n_points
    return out, (f"{bad:,} triangles were below the {min_angle:g} degree bound; Delaunay refinement on the "
                 f"mesh's nodes added {added:,} points and left {len(rep.below_bound):,} below it (next to "
                 "smaller input angles).")


def volume_mesh(surface, method: str = "octree", size=None, progress=None, radius_edge=None, keep_surface=False,
                graded=False, merge_coplanar=True):
    """Tetrahedralise the solid a closed surface mesh bounds.

    - ``method``: "octree" (isosurface stuffing on a body-centred cubic lattice, ``tet.stuffing``: dihedral
      angles within the paper's 10.7-164.8 degrees, as tested; a uniform lattice, or with ``graded`` a 2:1
      balanced octree's graded lattice, coarser inside) or "delaunay"
      (``tet.mesher.delaunay_mesh``: boundary recovery with Steiner points on the surface, Delaunay refinement
      to the radius-edge bound, sliver removal; every input triangle is a union of boundary faces);
      or "aft" (``tet.aft.advancing_front``: tetrahedra grown inwards from the input triangles, which stay the
      boundary exactly; stuck pockets closed by a node or the Delaunay kernel; sliver removal);
    - ``size``: octree: the lattice spacing (None: the bounding-box diagonal / 20); delaunay: the largest
      edge wanted (None: the quality bound alone); aft: the target edge length (None: graded from the
      surface's own edge lengths);
    - ``graded`` (octree): finest cubes of side ``size`` (None: ``tet.stuffing.surface_spacing``) near the
      surface, coarser inside; a ``sizing.SizeField`` as ``size`` grades too;
    - ``radius_edge`` (delaunay): circumradius over shortest edge, default 1.4 (TetGen's -q), at least 1;
    - ``keep_surface`` (delaunay): no point added on the surface (TetGen's -Y): the triangles the Delaunay
      tetrahedralisation lacks are recovered by re-tetrahedralised cavities (``tet.constrained``); refused with
      one sentence when that would leave tetrahedra flat to rounding;
    - ``merge_coplanar`` (delaunay): a planar quadrilateral of two input triangles is one facet, split along
      the diagonal the tetrahedralisation has (TetGen's coplanar facet merging); False keeps every input
      triangle a facet of its own (TetGen's -M).
    The surface is checked first (``tet.surface.closed_surface``); an open, non-manifold, misoriented or
    self-intersecting one is a MeshError naming the first defect.  Each material region (nested shells) is
    the tetrahedra's entity and "region" cell data; boundary triangles are grouped by input entity or shell.
    Returns (mesh, report dict).
    """
    from .progress import Progress

    if method not in VOLUME_METHODS:
        raise MeshError(f"Unknown volume method '{method}'; choose one of {', '.join(VOLUME_METHODS)}.")
    if method != "delaunay" and (radius_edge is not None or keep_surface or not merge_coplanar):
        raise MeshError("The radius-edge bound, keeping the surface and coplanar merging apply to the delaunay "
                        "volume method.")
    if method != "octree" and graded:
        raise MeshError("A graded lattice applies to the octree volume method.")
    progress = progress or Progress()
    progress.update("surface check", 0.0)
    t = time.perf_counter()
    if method == "delaunay":
        from .tet.mesher import delaunay_mesh

        mesh, rep = delaunay_mesh(surface, radius_edge=1.4 if radius_edge is None else radius_edge, size=size,
                                  keep_surface=bool(keep_surface), progress=progress.span(0.05, 0.95, method),
                                  merge_coplanar=bool(merge_coplanar))
    elif method == "aft":
        from .tet.aft import advancing_front

        mesh, rep = advancing_front(surface, size=size, progress=progress.span(0.05, 0.95, method))
    else:
        from .tet.stuffing import stuffing

        mesh, rep = stuffing(surface, size=size, progress=progress.span(0.05, 0.95, method), graded=bool(graded))
    seconds = time.perf_counter() - t
    progress.update("done", 1.0)
    times = dict(getattr(rep, "times", None) or {method: seconds})
    return mesh, {
        "method": method,
        "points": mesh.n_points,
        "tetrahedra": len(mesh.cells_of("tetra")),
        "boundary_triangles": len(mesh.cells_of("triangle")),
        "times": times,
        "input": rep.summary() if hasattr(rep, "summary") else [],
    }
