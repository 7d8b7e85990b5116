"""Area bounds as sizes: the maximum areas of the domain (global and per region) as one size field.

    area_size(domain, field, max_area=None, gradation=0.3) -> SizeField
    area_excess(mesh, domain, max_area=None) -> (k,) triangles above their bound

Delaunay refinement tests a triangle's area against its region's bound
exactly; the methods that place points by size (frontal, quadtree, advancing
front) need the bound as a size instead.  A triangle of area A is
equilateral with side s(A) = sqrt(4 A / sqrt 3), so a bound A becomes the size
s(A): globally by clamping the field, and inside a region by point sizes
(``sizing.PointSizes``) sampled over the region's part of the domain's
constrained Delaunay triangulation at spacing s / 2, graded by ``gradation``
so the size changes smoothly across the region's border.  The size aimed at
is ``MARGIN`` s (0.8 s, area 0.64 A), since point placement spreads sizes by
some 20%; inside the region it is at most (1 + gradation / 2) times that.  Meshing at a size gives triangles
of about that area, not a proof: ``area_excess`` finds the triangles above
their bound, and the methods report how many there are.
"""

from __future__ import annotations

import math

import numpy as np

from ..domain import PlanarDomain
from ..errors import MeshError
from ..mesh import Mesh
from ..sizing import PointSizes, clamped, default_size, minimum

SQ3 = math.sqrt(3.0)
# Sizes from an area bound are this fraction of the equilateral side: triangles meshed at a size spread
# by some 20% around it, so aiming at 0.8 s(A) (area 0.64 A) leaves few of them above A.
MARGIN = 0.8


def side_of_area(area):
    """The side of the equilateral triangle of the given area."""
    return np.sqrt(4.0 * np.asarray(area, dtype=np.float64) / SQ3)


def _lattice(P, T, step):
    """Points of a barycentric lattice on each triangle, at most ``step[t]`` apart (vertices included)."""
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    longest = np.max([np.hypot(*(b - a).T), np.hypot(*(c - b).T), np.hypot(*(a - c).T)], axis=0)
    k = np.maximum(1, np.ceil(longest / step)).astype(np.int64)
    out, sizes = [], []
    for kk in np.unique(k):
        sel = np.flatnonzero(k == kk)
        i, j = np.meshgrid(np.arange(kk + 1), np.arange(kk + 1), indexing="ij")
        keep = i + j <= kk
        u, v = (i[keep] / kk)[None, :, None], (j[keep] / kk)[None, :, None]
        pts = a[sel, None] + u * (b - a)[sel, None] + v * (c - a)[sel, None]
        out.append(pts.reshape(-1, 2))
        sizes.append(np.repeat(sel, keep.sum()))
    return np.concatenate(out), np.concatenate(sizes)


def area_size(domain: PlanarDomain, field, max_area=None, gradation: float = 0.3):
    """``field`` bounded by the domain's area bounds (see the module docstring)."""
    from .cdt import cdt_full

    if max_area is not None:
        field = clamped(field, None, MARGIN * float(side_of_area(max_area)))
    regions = np.asarray(domain.regions, dtype=np.float64).reshape(-1, 4)
    if not (regions[:, 3] > 0).any():
        return field
    coarse, report = cdt_full(domain)
    P = coarse.points[:, :2]
    T = coarse.cells_of("triangle")
    row = report.triangle_region
    bound = np.where(row >= 0, regions[np.maximum(row, 0), 3], 0.0)
    bounded = np.flatnonzero(bound > 0)
    if len(bounded) == 0:
        return field
    h = MARGIN * side_of_area(bound[bounded])
    pts, tri = _lattice(P, T[bounded], 0.5 * h)
    return minimum(field, PointSizes(pts, h[tri], gradation))


def method_field(domain, size, min_angle, max_area, what: str):
    """The checks every size-driven method makes of its input, then its size field: ``size`` as
    ``sizing.default_size`` takes it, bounded by the global and per-region areas (``area_size``)."""
    if not isinstance(domain, PlanarDomain):
        raise MeshError(f"{what} needs a PlanarDomain (meshcore.domain).")
    domain.validate()
    if len(domain.points) < 3:
        raise MeshError(f"A triangulation needs at least 3 points; the domain has {len(domain.points)}.")
    if min_angle is not None and not (0.0 <= float(min_angle) < 60.0):
        raise MeshError(f"The smallest angle must be between 0 and 60 degrees, not {min_angle}.")
    if max_area is not None and not (np.isfinite(max_area) and max_area > 0):
        raise MeshError(f"The largest area must be positive, not {max_area}.")
    return area_size(domain, default_size(domain.points, domain.segments, size), max_area)


def triangle_bounds(mesh: Mesh, domain: PlanarDomain, max_area=None) -> np.ndarray:
    """Each triangle's area bound (inf for none): the smaller of ``max_area`` and its region's."""
    n = len(mesh.cells_of("triangle"))
    bound = np.full(n, math.inf if max_area is None else float(max_area))
    regions = np.asarray(domain.regions, dtype=np.float64).reshape(-1, 4)
    if len(regions) and (regions[:, 3] > 0).any() and "region" in mesh.cell_data:
        attr = mesh.element_data("region")
        # a region's bound applies to the triangles carrying its attribute (the smallest when rows share one)
        for _, _, a, area in regions:
            if area > 0:
                bound = np.where(attr == a, np.minimum(bound, area), bound)
    return bound


def area_excess(mesh: Mesh, domain: PlanarDomain, max_area=None) -> np.ndarray:
    """Indices of the triangles whose area exceeds their bound (``triangle_bounds``)."""
    regions = np.asarray(domain.regions, dtype=np.float64).reshape(-1, 4)
    if max_area is None and not (regions[:, 3] > 0).any():
        return np.zeros(0, dtype=np.int64)  # no bound anywhere
    T = mesh.cells_of("triangle")
    P = mesh.points[:, :2]
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    return np.flatnonzero(area > triangle_bounds(mesh, domain, max_area) * (1 + 1e-9))


def bound_lines(min_angle, violations: int, above_area: int, what: str) -> list:
    """The report's sentences on the bounds a size-driven method (``what``: "frontal placement", ...) checks
    but does not prove: triangles below the requested angle, above their area bound."""
    out = []
    if min_angle is not None:
        if violations:
            out.append(f"{violations:,} triangles have an angle below the requested {min_angle:g} degrees ({what} "
                       "proves no angle bound; planar_mesh finishes them with Delaunay refinement).")
        else:
            out.append(f"Every angle is at least the requested {min_angle:g} degrees.")
    if above_area:
        out.append(f"{above_area:,} triangles are larger than their area bound ({what} meshes at the bound's "
                   "size; refine guarantees areas).")
    return out
