"""The Delaunay tetrahedral mesher: recovery, refinement and sliver removal of a closed surface's solid.

    mesh, report = delaunay_mesh(surface_mesh, radius_edge=1.4, size=None, keep_surface=False, progress=None)

Phases (H. Si's TetGen and J. R. Shewchuk's Delaunay refinement: conforming
recovery, constrained refinement; docs/tet_mesher.md):

1. tetrahedralise the surface's vertices (``tet.delaunay``'s Bowyer-Watson
   kernel, kept alive by ``tet.insertion``);
2. recover the boundary with Steiner points on the surface until every input
   edge and triangle is a union of mesh edges and faces, split subsegments
   and (with ``gabriel``) subfacets that surface points encroach, flood the
   regions (``tet.recover``); with ``keep_surface`` (TetGen's -Y) no point goes
   on the surface: the missing input triangles are recovered by
   re-tetrahedralising the cavities around them (``tet.constrained``);
3. refine: circumcentres of tetrahedra with radius-edge ratio above
   ``radius_edge`` or larger than ``size``, each cavity stopping at the
   recovered faces; a refused one splits the subfacet it encroaches, through
   that facet's faces only, except at acute input vertices (``tet.refine``);
4. improve: 2-3 and 3-2 flips and smoothing by the smallest dihedral angle
   (``tet.slivers``), boundary untouched.

The result is laid out as ``tet.stuffing``'s: a tetra block whose entity is
the material region (``ClosedSurface.region_of_shell``) and a triangle block
of the boundary, outward from the material, whose entity is the input
triangle's own entity where the input carries one, else its shell's number
plus one; boundary nodes are classified (2, that face entity), interior
nodes (3, region).  Every boundary triangle lies in one input facet (a
convex group of coplanar input triangles of one entity, ``tet.recover.
planar_facets``; one triangle with ``merge_coplanar=False``) and together they
cover each exactly (up to the facet's own non-planarity, at most 1e-5 of its
size); the tetrahedra fill the solid (positive
volumes by exact ``orient3d``, conforming, closed outward boundary).  Before
step 4 the tetrahedra are constrained Delaunay (locally Delaunay across every
face that is not a boundary face, by exact ``insphere``; in a convex solid no
node lies strictly inside any circumsphere; not so after a constrained
recovery); ``improve=False`` keeps them so.  With ``keep_surface`` the boundary triangles are the input
triangles themselves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import MeshError
from ..mesh import CellBlock, Mesh
from ..progress import Progress
from . import slivers
from .recover import Conforming
from .refine import check_bound, refine


@dataclass
class DelaunayReport:
    """What ``delaunay_mesh`` did."""

    input_vertices: int
    input_triangles: int
    surface_steiner: int
    interior_points: int
    tetrahedra: int
    boundary_triangles: int
    nodes: int
    radius_edge: float
    above_bound: int
    refine_rounds: int
    min_dihedral_before: float
    min_dihedral: float
    max_dihedral: float
    flips23: int
    flips32: int
    moves: int
    keep_surface: bool
    recovery_steiner: int = 0  # keep_surface: interior points the constrained recovery added
    resplit: int = 0  # planar quadrilaterals of two input triangles split along their other diagonal
    unhosted: int = 0  # surface points whose cavity had to cross other facets' faces (then recovered again)
    times: dict = field(default_factory=dict)

    @property
    def seconds(self) -> float:
        return float(sum(self.times.values()))

    def summary(self) -> list:
        return [
            f"Delaunay mesher: {self.tetrahedra:,} tetrahedra, {self.nodes:,} nodes, {self.boundary_triangles:,} "
            f"boundary triangles in {self.seconds:.2f} s.",
            f"Input {self.input_vertices:,} vertices and {self.input_triangles:,} triangles"
            + (f" ({self.resplit:,} planar quadrilaterals split along their other diagonal)" if self.resplit else "")
            + "; "
            f"{self.surface_steiner:,} Steiner points on the surface, {self.interior_points:,} inside"
            + (f", {self.recovery_steiner:,} more inside for the constrained recovery." if self.keep_surface else "."),
            f"Radius-edge bound {self.radius_edge:g}: {self.above_bound:,} tetrahedra above it (next to small "
            f"input angles) after {self.refine_rounds} rounds.",
            f"Dihedral angles {self.min_dihedral:.2f} to {self.max_dihedral:.2f} degrees (smallest "
            f"{self.min_dihedral_before:.2f} before {self.flips23:,} 2-3 flips, {self.flips32:,} 3-2 flips and "
            f"{self.moves:,} node moves).",
        ]


def _improved(conf, improve, progress):
    """(P, T, regions, boundary triangles, their facets, SliverStats) of the material, after the flips and
    smoothing of step 4 when ``improve``."""
    T, slots, reg = conf.material()
    tri, facet = conf.boundary(slots)
    P = conf.tz.P[: conf.tz.n].copy()
    if improve:
        # the face adjacency is the tetrahedralisation's, restricted to the material
        row = np.full(len(conf.tz.region), -1, dtype=np.int64)
        row[slots] = np.arange(len(slots))
        nbr = row[conf.tz.adj[4 * slots[:, None] + np.arange(4)] >> 2]
        T, reg, sv = slivers.improve(P, T, reg, progress=progress.span(0.8, 0.98, "improvement"), nbr=nbr)
    else:
        q = slivers.qualities(P, T)
        sv = slivers.SliverStats(min_dihedral_before=float(q.min()), min_dihedral_after=float(q.min()))
    return P, T, reg, tri, facet, sv


def _flat(P, T):
    """How many tetrahedra are flatter than ``front.ETA_FLAT`` (mean ratio)."""
    from .aft import _mean_ratio
    from .front import ETA_FLAT

    return int(np.count_nonzero(_mean_ratio(P, T) < ETA_FLAT)) if len(T) else 0


def delaunay_mesh(surface_mesh: Mesh, radius_edge: float = 1.4, size=None, keep_surface: bool = False,
                  progress=None, improve: bool = True, max_points: int = 5_000_000, gabriel: bool = False,
                  merge_coplanar: bool = True):
    """Tetrahedral mesh of the solid a closed triangle surface bounds; see the module docstring.

    - ``radius_edge``: the bound B on circumradius / shortest edge (TetGen's -q), at least 1;
    - ``size``: None, a number h (edge length: a tetrahedron is split when its circumradius exceeds the
      regular tetrahedron's of edge h), or a callable h(points (k, 3)) -> (k,);
    - ``keep_surface``: add no point on the surface (TetGen's -Y): missing input triangles are recovered by
      re-tetrahedralising the cavities around them (``tet.constrained``, interior Steiner points only where
      a cavity needs one); tetrahedra flat to rounding still inside after step 4 (slivers on quads planar
      only up to rounding) are taken out by an edge removal or one interior point each
      (``tet.constrained.take_flat``) and step 4 runs again; a MeshError when one stays;
    - ``progress``: a ``meshcore.progress.Progress``, told each phase and round (cancel raises Cancelled);
    - ``improve``: the flips and smoothing of step 4 (False keeps the constrained Delaunay tetrahedra);
    - ``gabriel``: also split every subsegment and subfacet a surface vertex encroaches, before refinement and
      each round (Shewchuk's eager rule): better angles at the boundary, about 2-3 times the tetrahedra;
    - ``merge_coplanar``: coplanar facet merging (TetGen's default; False is its -M): convex groups of coplanar
      input triangles of one entity are one facet each, cut however the tetrahedralisation cuts them, so no
      Steiner point goes where it takes another diagonal than the input's (ignored with ``keep_surface``).
    Tetrahedra flat to rounding left after step 4 are taken out the same way as with ``keep_surface``.
    Returns (Mesh, DelaunayReport).
    """
    B = check_bound(radius_edge)
    progress = progress or Progress()
    times = {}
    t = time.perf_counter()
    progress.update("surface check", 0.0)
    conf = Conforming(surface_mesh, keep_surface=keep_surface, progress=progress.span(0.05, 0.3, "recovery"),
                      merge_coplanar=merge_coplanar)
    times["tetrahedralise"] = time.perf_counter() - t
    t = time.perf_counter()
    conf.recover()
    conf.classify()
    if gabriel and not keep_surface:
        conf.unencroach()
    times["recover"] = time.perf_counter() - t
    t = time.perf_counter()
    st = refine(conf, B, size, progress=progress.span(0.3, 0.8, "refinement"), max_points=max_points,
                gabriel=gabriel)
    times["refine"] = time.perf_counter() - t
    t = time.perf_counter()
    P, T, reg, tri, facet, sv = _improved(conf, improve, progress)
    # tetrahedra flat to rounding that neither refinement nor the flips took out: slivers on quads planar only
    # up to rounding (keep_surface), or of four cocircular surface points in one plane inside the solid (a box's
    # cross-section, where no interior point lets smoothing reach them): one edge removal or one interior point
    # each (tet.constrained.take_flat), in the tetrahedralisation, then step 4 again
    flat = _flat(P, T) if keep_surface or improve else 0
    if flat:
        from .constrained import take_flat

        if take_flat(conf):
            P, T, reg, tri, facet, sv = _improved(conf, improve, progress)
            flat = _flat(P, T)
    times["improve"] = time.perf_counter() - t
    if flat and keep_surface:
        raise MeshError(f"The surface cannot be kept as it is: {flat:,} tetrahedra inside would be flat to "
                        "rounding (quadrilaterals of the surface that are planar only up to rounding, split "
                        "along the diagonal the tetrahedralisation lacks); mesh without keep_surface.")
    if flat:
        raise MeshError(f"Sliver removal left {flat:,} tetrahedra flat to rounding (four surface points in one "
                        "plane up to rounding, with no edge to remove or point to add between them); a size "
                        "(--size) adds interior points that take them out.")
    # compact the nodes
    used = np.zeros(len(P), dtype=np.bool_)
    used[T.ravel()] = True
    renumber = np.cumsum(used) - 1
    points = P[used]
    T = renumber[T]
    tri = renumber[tri]
    face_entity = conf.entity[facet]
    point_entity = np.empty((len(points), 2), dtype=np.int32)
    point_entity[:, 0] = 3
    region_at = np.zeros(len(points), dtype=np.int64)
    region_at[T.ravel()] = np.repeat(reg, 4)
    point_entity[:, 1] = region_at
    point_entity[tri.ravel(), 0] = 2
    point_entity[tri.ravel(), 1] = np.repeat(face_entity, 3)
    mesh = Mesh(points, [CellBlock("tetra", T, reg.astype(np.int32)),
                         CellBlock("triangle", tri, face_entity.astype(np.int32))], point_entity=point_entity)
    dmax = slivers.max_dihedral(points, T)
    progress.update("done", 1.0)
    report = DelaunayReport(
        input_vertices=conf.n0, input_triangles=len(conf.T), surface_steiner=conf.steiner_surface,
        interior_points=st.interior_points, tetrahedra=len(T), boundary_triangles=len(tri), nodes=len(points),
        radius_edge=B, above_bound=st.above_bound, refine_rounds=st.rounds,
        min_dihedral_before=sv.min_dihedral_before, min_dihedral=sv.min_dihedral_after, max_dihedral=dmax,
        flips23=sv.flips23, flips32=sv.flips32, moves=sv.moves, keep_surface=keep_surface,
        recovery_steiner=conf.constrained.steiner if conf.constrained is not None else 0, resplit=conf.resplit,
        unhosted=conf.unhosted,
        times=times)
    return mesh, report
