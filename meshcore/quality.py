"""Element quality: the criteria of the mesh generation literature, each normalised.

Conventions (every metric, every element type):

- ratio metrics (``radius_ratio``, ``edge_ratio``, ``shape_ratio``,
  ``scaled_jacobian``, ``dihedral_ratio``) are 1 for the ideal element, 0 for a
  degenerate one, and negative for an inverted one where orientation is
  meaningful (``scaled_jacobian`` and ``shape_ratio`` only);
- angles are in degrees; ``size_deviation`` and ``valence_deviation`` are 0 at
  the ideal, and a larger ``|value|`` is worse;
- the ideal elements are the equilateral triangle, the square, the regular
  tetrahedron, the cube, the right prism whose nine edges are equal (two
  equilateral triangles, three squares) and the pyramid whose eight edges are
  equal (a square and four equilateral triangles); ``REFERENCE`` holds them.
  One exception: ``shape_ratio`` of wedges and pyramids is scaled by the
  roundest element of the family (``SHAPE_REFERENCE``), so that it stays <= 1;
- node order is meshio's/VTK's.  A valid wedge has (0, 1, 2) counter-clockwise
  seen from (3, 4, 5) (what ``vtkCellValidator`` and VTK's parametric map
  accept); a valid pyramid has (0, 1, 2, 3) counter-clockwise seen from node 4.

Surface elements (triangles, quads, with points anywhere in 3D) have no
orientation of their own.  Their signed metrics are positive, as VTK returns
them, unless a ``normal`` is given (one (3,) vector, or one per element): then
an element whose normal points against it is inverted and its
``scaled_jacobian`` and ``shape_ratio`` are negative.

Where a metric has a Verdict/vtkMeshQuality counterpart (``Metric.verdict``)
the values agree to rounding, the reciprocal where noted.  Two Verdict 1.4.5
(VTK 9.7) functions depart from their own definition and we keep the
definition: ``hex_edge_ratio`` takes its longest edge among edges 0-5 only, and
``tet_minimum_angle`` takes the supplement of the dihedral angles at edges 0-2
and 1-3.  Verdict also returns sentinels (0, 360, 1e30) for degenerate
elements where we return the degenerate value (0, or 180 for a max angle).

API: ``METRICS`` (name -> ``Metric``: types, unit, which way is worse, bins,
Verdict counterpart); ``measure(mesh, name, size=None, normal=None)`` -> one
value per element in global element order (per node for ``valence`` and
``valence_deviation``), NaN where undefined; ``evaluate`` (several at once);
``annotate`` (a copy with them as cell and point data); ``statistics(values,
name)`` -> ``Stats`` (means, worst, histogram, ``to_dict``); ``goodness``
(any metric on one 0..1 scale, for colours).  ``size`` is the desired size for
``size_deviation``: a number, a function of (m, 3) points, or None for the
mesh's mean element size.

Everything here is vectorised numpy over (m, k, 3) coordinate blocks; the only
Python loops run over element types and the fixed corners or edges of a type.
These numpy functions are the definitions.  ``measure`` computes the hot metrics
of every type (``_FAST``) with the numba kernels of
``meshcore.quality_kernels`` instead, one pass over the elements with the same
operations, imported on first use (importing this module imports no numba).
See docs/quality.md for the definitions in one place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import topology
from .errors import MeshError
from .mesh import Mesh

SQRT2 = math.sqrt(2.0)
SQRT3 = math.sqrt(3.0)

# Ideal elements with unit edges, in meshio/VTK node order.
_H = SQRT3 / 2.0
REFERENCE = {
    "triangle": np.array([[0, 0, 0], [1, 0, 0], [0.5, _H, 0]], float),
    "quad": np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float),
    "tetra": np.array([[0, 0, 0], [1, 0, 0], [0.5, _H, 0], [0.5, SQRT3 / 6, math.sqrt(2.0 / 3.0)]], float),
    "hexahedron": np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float
    ),
    "wedge": np.array([[0, 0, 0], [1, 0, 0], [0.5, _H, 0], [0, 0, 1], [1, 0, 1], [0.5, _H, 1]], float),
    "pyramid": np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1 / SQRT2]], float),
}

TYPES_2D = ("triangle", "quad")
TYPES_3D = ("tetra", "hexahedron", "wedge", "pyramid")
TYPES = TYPES_2D + TYPES_3D

# Faces with outward normals for valid elements, as VTK 9.7's cells list them.
# (topology.LOCAL_FACETS lists the wedge's faces the other way round.)
FACES = {
    "tetra": [(0, 1, 3), (1, 2, 3), (2, 0, 3), (0, 2, 1)],
    "hexahedron": [(0, 4, 7, 3), (1, 2, 6, 5), (0, 1, 5, 4), (3, 7, 6, 2), (0, 3, 2, 1), (4, 5, 6, 7)],
    "wedge": [(0, 2, 1), (3, 4, 5), (0, 1, 4, 3), (1, 2, 5, 4), (2, 0, 3, 5)],
    "pyramid": [(0, 3, 2, 1), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)],
}
EDGES = {t: topology.LOCAL_EDGES[t] for t in TYPES}

# The roundest (largest V^2 / S^3) wedge and pyramid, shape_ratio's reference: the
# right prism over a unit equilateral triangle of height 1/sqrt3, and the right
# pyramid over the unit square of height sqrt2 (d/dh of V^2/S^3 = 0 in each family).
# The equal-edge elements of REFERENCE score 0.9105 and 0.7846 against them.
SHAPE_REFERENCE = {
    "wedge": np.array([[0, 0, 0], [1, 0, 0], [0.5, _H, 0], [0, 0, 1 / SQRT3], [1, 0, 1 / SQRT3], [0.5, _H, 1 / SQRT3]],
                      float),
    "pyramid": np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, SQRT2]], float),
}

# shape_ratio = C * A / P^2 (2D) or C * V^2 / S^3 (3D); C makes the reference 1.
_SHAPE_C = {
    "triangle": 12.0 * SQRT3,  # A = sqrt3/4, P = 3
    "quad": 16.0,  # A = 1, P = 4
    "tetra": 216.0 * SQRT3,  # V = 1/(6 sqrt2), S = sqrt3
    "hexahedron": 216.0,  # V = 1, S = 6
    "wedge": 162.0 * SQRT3,  # V = 1/4, S = 3 sqrt3 / 2
    "pyramid": 288.0,  # V = sqrt2/3, S = 4
}
# Area (2D) or volume (3D) of the reference element of unit edge: size h = (|A| / a)^(1/d).
_UNIT_MEASURE = {
    "triangle": SQRT3 / 4.0,
    "quad": 1.0,
    "tetra": 1.0 / (6.0 * SQRT2),
    "hexahedron": 1.0,
    "wedge": SQRT3 / 4.0,
    "pyramid": 1.0 / (3.0 * SQRT2),
}


# -- small vector helpers ---------------------------------------------------------


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _norm(a):
    return np.sqrt(_dot(a, a))


def _unit(a):
    """a / |a|, with the zero vector kept zero (as Verdict's normalize does)."""
    n = _norm(a)[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, a / np.where(n > 0, n, 1.0), 0.0)


def _finite_or(x, value=0.0):
    """Replace NaN/inf, which only 0/0 or x/0 on a degenerate element produce, by ``value``."""
    return np.where(np.isfinite(x), x, value)


def _degrees(rad):
    return rad * (180.0 / math.pi)


def _acos_deg(c):
    return _degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _edge_lengths(t, X):
    """(m, n_edges) edge lengths in topology.LOCAL_EDGES order."""
    return np.stack([_norm(X[:, b] - X[:, a]) for a, b in EDGES[t]], axis=1)


# -- measures of size ------------------------------------------------------------


def _vector_area(F):
    """Vector area of triangles (m, 3, 3) or quads (m, 4, 3): half the cross product of
    the sides (triangle) or of the diagonals (quad).  For a planar polygon its length
    is the area; for a warped quad, the area of its projection on its mean plane."""
    if F.shape[1] == 3:
        return 0.5 * np.cross(F[:, 1] - F[:, 0], F[:, 2] - F[:, 0])
    return 0.5 * np.cross(F[:, 2] - F[:, 0], F[:, 3] - F[:, 1])


def _faces(t, X):
    """(vector areas (m, F, 3), face centroids (m, F, 3)) of a volume element's outward faces."""
    S = np.stack([_vector_area(X[:, list(f)]) for f in FACES[t]], axis=1)
    C = np.stack([X[:, list(f)].mean(axis=1) for f in FACES[t]], axis=1)
    return S, C


def _face_areas(t, X):
    """(m, F) face areas of a volume element: a triangle's area; a quad's as the four
    triangles from its corners' centroid (exact for a planar convex quad, and never
    below its vector area, so a warped face is not understated)."""
    out = []
    for f in FACES[t]:
        F = X[:, list(f)]
        if len(f) == 3:
            out.append(_norm(_vector_area(F)))
        else:
            c = F.mean(axis=1)
            out.append(sum(0.5 * _norm(np.cross(F[:, i] - c, F[:, (i + 1) % 4] - c)) for i in range(4)))
    return np.stack(out, axis=1)


def _volume(t, X):
    """Signed volume, positive for a valid element.

    V = 1/3 sum_f c_f . S_f (divergence theorem, c_f the mean of the face's
    corners, S_f its vector area).  The flux of x through a bilinear patch is
    exactly c_f . S_f, so this is the exact volume of the trilinear hexahedron
    and of wedges and pyramids whose quad faces are bilinear; tetrahedra use
    the triple product directly.
    """
    if t == "tetra":
        return _dot(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), X[:, 3] - X[:, 0]) / 6.0
    Xc = X - X.mean(axis=1, keepdims=True)  # centred: the sum is translation-free, keep it well-conditioned
    S, C = _faces(t, Xc)
    return _dot(C, S).sum(axis=1) / 3.0


def _signed_area(t, X, normal):
    """Vector-area length of a triangle or quad, signed against ``normal`` if one is given."""
    A = _vector_area(X)
    a = _norm(A)
    if normal is None:
        return a
    return np.where(_dot(A, normal) < 0, -a, a)


def _element_size(t, X):
    """h: the edge length of the reference element with the same |area| or |volume|."""
    if t in TYPES_2D:
        return np.sqrt(_norm(_vector_area(X)) / _UNIT_MEASURE[t])
    return np.cbrt(np.abs(_volume(t, X)) / _UNIT_MEASURE[t])


# -- angles -------------------------------------------------------------------------


def _quad_corner_areas(X):
    """Verdict's signed corner areas of a quad: corner normal e_{i-1} x e_i against the
    unit centre normal (e0 - e2) x (e1 - e3).  A negative one marks a reflex or
    inverted corner; the centre normal follows the element, so a planar quad is
    positive whichever way it turns."""
    e = [X[:, (i + 1) % 4] - X[:, i] for i in range(4)]
    n = _unit(np.cross(e[0] - e[2], e[1] - e[3]))
    return np.stack([_dot(n, np.cross(e[i - 1], e[i])) for i in range(4)], axis=1), e


def _corner_angles(t, X):
    """(m, k) interior angle at each corner, degrees, acos((a.b)/(|a||b|)) of the two
    edges leaving it (the form Verdict evaluates).  NaN at a corner with a zero edge."""
    k = X.shape[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = []
        for i in range(k):
            a = X[:, (i + 1) % k] - X[:, i]
            b = X[:, (i - 1) % k] - X[:, i]
            out.append(_acos_deg(_dot(a, b) / (_norm(a) * _norm(b))))
    return np.stack(out, axis=1)


def _collapsed_quads(X):
    """Quads with exactly one zero-length edge, and the triangle each one is.

    Verdict measures a quad whose node 3 equals node 2 as the triangle (0, 1, 2);
    we do the same for any single collapsed edge (dropping the edge's second node).
    """
    zero = np.stack([np.all(X[:, (i + 1) % 4] == X[:, i], axis=1) for i in range(4)], axis=1)
    one = zero.sum(axis=1) == 1
    drop = np.argmax(zero, axis=1)[one]  # edge i -> drop node i + 1
    keep = np.array([[j for j in range(4) if j != (i + 1) % 4] for i in range(4)])[drop]
    tri = np.take_along_axis(X[one], keep[:, :, None], axis=1)
    return one, tri


def _min_max_angle(t, X, which):
    """Smallest or largest corner angle of a triangle or quad, degrees (Verdict's rules).

    Quad max: if any signed corner area is negative (a reflex corner) the largest
    angle is reported as 360 - max, as Verdict does.  A corner with a zero-length
    edge makes the element degenerate: min 0, max 180.
    """
    ang = _corner_angles(t, X)
    bad = np.isnan(ang).any(axis=1)
    if which == "min":
        v = np.where(bad, 0.0, np.nanmin(np.where(np.isnan(ang), np.inf, ang), axis=1))
    else:
        v = np.where(bad, 180.0, np.nanmax(np.where(np.isnan(ang), -np.inf, ang), axis=1))
    if t == "quad":
        if which == "max":
            areas, _ = _quad_corner_areas(X)
            v = np.where(~bad & (areas < 0).any(axis=1), 360.0 - v, v)
        one, tri = _collapsed_quads(X)
        if one.any():
            v[one] = _min_max_angle("triangle", tri, which)
    return v


def _edge_faces(t):
    """For each edge (topology.LOCAL_EDGES order), the two faces of FACES[t] that share it."""
    out = []
    for a, b in EDGES[t]:
        fs = []
        for fi, f in enumerate(FACES[t]):
            k = len(f)
            for j in range(k):
                if {f[j], f[(j + 1) % k]} == {a, b}:
                    fs.append(fi)
        out.append(tuple(fs))
    return out


_EDGE_FACES = {t: _edge_faces(t) for t in TYPES_3D}


def _dihedral_angles(t, X):
    """(m, n_edges) interior dihedral angle at each edge, degrees, in [0, 360).

    theta_e = acos(-n_i . n_j), n_i and n_j the unit outward normals (vector-area
    directions, exact for planar faces) of the two faces at edge e.  At a
    non-convex edge (face j in front of face i's plane) the angle is reflex,
    360 - theta_e.  Inverted elements are measured mirrored (their inward normals
    and the volume sign cancel), so the angles do not depend on orientation, as
    Verdict's tet angles do not.  A zero-area face gives NaN.
    """
    Xc = X - X.mean(axis=1, keepdims=True)
    S, C = _faces(t, Xc)
    N = _unit(S)
    zero = _norm(S) == 0
    sign = np.sign(_volume(t, Xc)) if t != "tetra" else None
    out = []
    for (a, b), (i, j) in zip(EDGES[t], _EDGE_FACES[t]):
        th = _acos_deg(-_dot(N[:, i], N[:, j]))
        if sign is not None:  # a tetrahedron is always convex: skip a test only rounding could fail
            mid = 0.5 * (Xc[:, a] + Xc[:, b])
            reflex = sign * _dot(C[:, j] - mid, S[:, i]) > 0
            th = np.where(reflex, 360.0 - th, th)
        out.append(np.where(zero[:, i] | zero[:, j], np.nan, th))
    return np.stack(out, axis=1)


# Ideal dihedral angle at each edge of each type: those of the reference element
# (tet 70.53; cube 90; prism 90 at triangle edges, 60 at lateral ones; pyramid
# 54.74 at base edges, 109.47 at lateral ones).
IDEAL_DIHEDRAL = {t: _dihedral_angles(t, REFERENCE[t][None])[0] for t in TYPES_3D}


def _corner_neighbours(t):
    k = len(REFERENCE[t])
    nb = [[] for _ in range(k)]
    for a, b in EDGES[t]:
        nb[a].append(b)
        nb[b].append(a)
    return [sorted(n) for n in nb]  # the pyramid apex's 0, 1, 2, 3 is its cyclic order


_CORNER_NEIGHBOURS = {t: _corner_neighbours(t) for t in TYPES_3D}


def _corner_solid_angles(t, X):
    """(m, k) solid angle (steradians) of the tangent cone at each corner of a volume element.

    For the trihedron of unit edge vectors a, b, c (Van Oosterom-Strackee):
    tan(omega / 2) = |a . (b x c)| / (1 + a.b + b.c + c.a).  The pyramid's apex,
    with four edges in cyclic order, is the sum of two such triangles.
    """
    nb = _CORNER_NEIGHBOURS[t]
    out = []
    for i, ns in enumerate(nb):
        u = [_unit(X[:, j] - X[:, i]) for j in ns]
        tris = [(0, 1, 2)] if len(u) == 3 else [(0, 1, 2), (0, 2, 3)]
        om = 0.0
        for p, q, r in tris:
            a, b, c = u[p], u[q], u[r]
            num = np.abs(_dot(a, np.cross(b, c)))
            den = 1.0 + _dot(a, b) + _dot(b, c) + _dot(c, a)
            om = om + 2.0 * np.arctan2(num, den)
        out.append(om)
    return np.stack(out, axis=1)


# -- the metrics, per element type ------------------------------------------------------


def _radius_ratio(t, X, normal):
    """Inscribed over circumscribed radius, 1 for the ideal element; 1 / Verdict's radius ratio.

    - triangle: 2r/R = 16 A^2 / (a b c (a + b + c)), with r = A/s and R = abc/(4A);
    - tetra: 3r/R = 108 V^2 / (|a^2 (b x c) + b^2 (c x a) + c^2 (a x b)| S), with
      r = 3V/S and R = |...|/(12V), a, b, c the edges at node 0, S the surface area;
    - quad (Verdict's extension, not a true radius ratio):
      2 sqrt2 min_i |e_i x e_i+1| / sqrt((sum |e_i|^2) h^2), h the longest edge or diagonal.
    Range [0, 1] (Verdict's quad formula can pass 1 on a warped quad; planar quads
    stay <= 1), unsigned; 0 for a degenerate element.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        if t == "triangle":
            a = X[:, 1] - X[:, 0]
            b = X[:, 2] - X[:, 1]
            la, lb, lc = _norm(a), _norm(b), _norm(X[:, 0] - X[:, 2])
            c2 = _dot(np.cross(a, b), np.cross(a, b))  # (2A)^2
            return _finite_or(4.0 * c2 / (la * lb * lc * (la + lb + lc)))
        if t == "quad":
            e = [X[:, (i + 1) % 4] - X[:, i] for i in range(4)]
            l2 = np.stack([_dot(v, v) for v in e], axis=1)
            d02 = X[:, 2] - X[:, 0]
            d13 = X[:, 3] - X[:, 1]
            h2 = np.maximum(l2.max(axis=1), np.maximum(_dot(d02, d02), _dot(d13, d13)))
            t0 = np.stack([_norm(np.cross(e[i - 1], e[i])) for i in range(4)], axis=1).min(axis=1)
            return _finite_or(2.0 * SQRT2 * t0 / np.sqrt(l2.sum(axis=1) * h2))
        if t == "tetra":
            s0 = X[:, 1] - X[:, 0]
            s1 = X[:, 2] - X[:, 1]
            s2 = X[:, 0] - X[:, 2]
            s3 = X[:, 3] - X[:, 0]
            s4 = X[:, 3] - X[:, 1]
            num = (
                _dot(s3, s3)[:, None] * np.cross(s2, s0)
                + _dot(s2, s2)[:, None] * np.cross(s3, s0)
                + _dot(s0, s0)[:, None] * np.cross(s3, s2)
            )
            area = 0.5 * (
                _norm(np.cross(s2, s0)) + _norm(np.cross(s3, s0)) + _norm(np.cross(s4, s1)) + _norm(np.cross(s3, s2))
            )
            v = _volume(t, X)
            return _finite_or(108.0 * v * v / (_norm(num) * area))
    raise AssertionError(t)


def _edge_ratio(t, X, normal):
    """Shortest over longest edge, all edges of the element; 1 / Verdict's edge ratio.

    Range [0, 1]; 1 iff all edges are equal, 0 if an edge has collapsed.
    (Verdict's hex_edge_ratio takes the longest edge among edges 0-5 only; we take all 12.)
    """
    L = _edge_lengths(t, X)
    with np.errstate(invalid="ignore", divide="ignore"):
        return _finite_or(L.min(axis=1) / L.max(axis=1))


def _shape_ratio(t, X, normal):
    """Isoperimetric quotient, 1 for the ideal element.

    - 2D: C A / P^2 (A the vector-area length, P the perimeter), C = 12 sqrt3 (triangle), 16 (quad);
    - 3D: C sign(V) V^2 / S^3 (V the exact volume, S the face areas of
      _face_areas), C = 216 sqrt3 (tet), 216 (hex), 162 sqrt3 (wedge), 288 (pyramid),
      the last two from SHAPE_REFERENCE, the roundest wedge and pyramid.
    1 for the equilateral triangle, square, regular tet, cube and SHAPE_REFERENCE;
    |value| <= 1 (the isoperimetric inequality of each family, for planar faces).
    Negative: inverted (3D always; 2D when a normal is given).  No Verdict counterpart.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        if t in TYPES_2D:
            P = _edge_lengths(t, X).sum(axis=1)
            return _finite_or(_SHAPE_C[t] * _signed_area(t, X, normal) / (P * P))
        V = _volume(t, X)
        A = _face_areas(t, X).sum(axis=1)
        return _finite_or(_SHAPE_C[t] * np.sign(V) * V * V / (A * A * A))


def _min_angle(t, X, normal):
    """Smallest interior angle, degrees; Verdict's tri/quad minimum angle.

    Ideal 60 (triangle), 90 (quad); 0 for a degenerate element.
    """
    return _min_max_angle(t, X, "min")


def _max_angle(t, X, normal):
    """Largest interior angle, degrees; Verdict's tri/quad maximum angle.

    Ideal 60 (triangle), 90 (quad); 180 for a degenerate element, over 180 for a
    non-convex quad (Verdict's 360 - max).
    """
    return _min_max_angle(t, X, "max")


def _min_dihedral(t, X, normal):
    """Smallest interior dihedral angle, degrees (see _dihedral_angles).

    Ideal 70.53 (tet), 90 (hex), 60 (prism), 54.74 (pyramid); 0 for a flat element.
    For tets this is what Verdict's tet minimum angle means (Verdict evaluates the
    supplement at edges 0-2 and 1-3; we do not).
    """
    d = _dihedral_angles(t, X)
    return np.where(np.isnan(d), 0.0, d).min(axis=1)  # a collapsed face is a flat element


def _max_dihedral(t, X, normal):
    """Largest interior dihedral angle, degrees; ideal 70.53 (tet), 90 (hex, prism), 109.47 (pyramid)."""
    d = _dihedral_angles(t, X)
    return np.where(np.isnan(d).any(axis=1), 180.0, np.nanmax(np.where(np.isnan(d), -np.inf, d), axis=1))


def _dihedral_ratio(t, X, normal):
    """min_e (theta_e / theta*_e) / max_e (theta_e / theta*_e), theta*_e the ideal angle at edge e.

    For tets and hexes theta* is one constant, so this is min over max dihedral
    angle; for prisms and pyramids each edge is compared with its own ideal.
    Range [0, 1]: 1 iff every angle is its ideal times one common factor (the
    regular tet, any rectangular box, the ideal prism and pyramid); 0 for a flat
    element.  No Verdict counterpart.
    """
    r = _dihedral_angles(t, X) / IDEAL_DIHEDRAL[t]
    flat = np.isnan(r).any(axis=1)  # a collapsed face
    r = np.where(np.isnan(r), 1.0, r)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(flat, 0.0, _finite_or(r.min(axis=1) / r.max(axis=1)))


def _tet_scaled_jacobian(X):
    """Verdict: sqrt2 J / max(max_node sqrt(l_a^2 l_b^2 l_c^2), |J|), J = (p1-p0) x (p2-p0) . (p3-p0)."""
    e = {(a, b): X[:, b] - X[:, a] for a, b in EDGES["tetra"]}
    l2 = {k: _dot(v, v) for k, v in e.items()}
    J = _dot(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), X[:, 3] - X[:, 0])
    node = np.stack(
        [
            l2[(0, 1)] * l2[(2, 0)] * l2[(0, 3)],
            l2[(0, 1)] * l2[(1, 2)] * l2[(1, 3)],
            l2[(1, 2)] * l2[(2, 0)] * l2[(2, 3)],
            l2[(0, 3)] * l2[(1, 3)] * l2[(2, 3)],
        ],
        axis=1,
    )
    lp = np.maximum(np.sqrt(node.max(axis=1)), np.abs(J))  # Verdict's guard keeps the value in [-1, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return _finite_or(SQRT2 * J / lp)


# (node, a, b, c): the corner Jacobian is (a - node) . ((b - node) x (c - node)).
_HEX_CORNERS = [(0, 1, 3, 4), (1, 2, 0, 5), (2, 3, 1, 6), (3, 0, 2, 7),
                (4, 7, 5, 0), (5, 4, 6, 1), (6, 5, 7, 2), (7, 6, 4, 3)]
_WEDGE_CORNERS = [(0, 3, 1, 2), (1, 4, 2, 0), (2, 5, 0, 1), (3, 4, 0, 5), (4, 5, 1, 3), (5, 4, 3, 2)]
_PYRAMID_TETS = [(0, 1, 2, 4), (0, 2, 3, 4), (0, 1, 3, 4), (1, 2, 3, 4)]


def _normalised_jacobian(a, b, c):
    """a . (b x c) / (|a| |b| |c|): the corner Jacobian scaled by its edge lengths."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return _dot(a, np.cross(b, c)) / np.sqrt(_dot(a, a) * _dot(b, b) * _dot(c, c))


def _scaled_jacobian(t, X, normal):
    """Minimum Jacobian determinant, each scaled by its edge vectors' lengths; Verdict's scaled jacobian.

    - triangle: (2/sqrt3) |(p1-p0) x (p2-p0)| / max_pairs(|e_i||e_j|); unsigned as in
      Verdict, negative against a given normal;
    - quad: min_i (n . (e_i-1 x e_i)) / (|e_i-1||e_i|), n the unit centre normal
      (e0 - e2) x (e1 - e3); negative at a reflex or inverted corner; the whole value is
      negated if the centre normal points against a given normal;
    - tetra: sqrt2 J / max(max_node l_a l_b l_c, |J|) (J the same at every corner);
    - hexahedron: min over the 8 corners and the centre (principal axes) of J / (l_a l_b l_c);
    - wedge: (2/sqrt3) min over the 6 corners of J / (l_a l_b l_c);
    - pyramid: of the 4 tets (0124), (0234), (0134), (1234), sqrt2 min SJ, 0 if
      min SJ <= 0, and 2 - x where x > 1 (Verdict's clamp: an inverted pyramid gives 0).
    Range [-1, 1] (wedge [-2/sqrt3, 1]: Verdict scales an inverted corner too;
    pyramid [0, 1]); 1 for the ideal element; 0 for a degenerate one.
    A quad with exactly one collapsed edge is measured as its triangle.
    """
    if t == "triangle":
        u = X[:, 1] - X[:, 0]
        v = X[:, 2] - X[:, 0]
        w = X[:, 2] - X[:, 1]
        cr = np.cross(u, v)
        lu, lv, lw = _norm(u), _norm(v), _norm(w)
        prod = np.maximum(lu * lv, np.maximum(lv * lw, lu * lw))
        with np.errstate(invalid="ignore", divide="ignore"):
            sj = _finite_or(2.0 / SQRT3 * _norm(cr) / prod)
        if normal is not None:
            sj = np.where(_dot(cr, normal) < 0, -sj, sj)
        return sj
    if t == "quad":
        areas, e = _quad_corner_areas(X)
        L = np.stack([_norm(v) for v in e], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            sj = np.stack([areas[:, i] / (L[:, i - 1] * L[:, i]) for i in range(4)], axis=1).min(axis=1)
        sj = np.where((L == 0).any(axis=1), 0.0, _finite_or(sj))
        if normal is not None:
            centre = np.cross(e[0] - e[2], e[1] - e[3])
            sj = np.where(_dot(centre, normal) < 0, -sj, sj)
        one, tri = _collapsed_quads(X)
        if one.any():
            sj[one] = _scaled_jacobian("triangle", tri, None if normal is None else normal[one])
        return sj
    if t == "tetra":
        return _tet_scaled_jacobian(X)
    if t in ("hexahedron", "wedge"):
        table = _HEX_CORNERS if t == "hexahedron" else _WEDGE_CORNERS
        cols = [_normalised_jacobian(X[:, a] - X[:, n], X[:, b] - X[:, n], X[:, c] - X[:, n]) for n, a, b, c in table]
        if t == "hexahedron":  # the centre: the three principal axes
            x1 = X[:, 1] - X[:, 0] + X[:, 2] - X[:, 3] + X[:, 5] - X[:, 4] + X[:, 6] - X[:, 7]
            x2 = X[:, 2] - X[:, 0] + X[:, 3] - X[:, 1] + X[:, 6] - X[:, 4] + X[:, 7] - X[:, 5]
            x3 = X[:, 4] - X[:, 0] + X[:, 5] - X[:, 1] + X[:, 6] - X[:, 2] + X[:, 7] - X[:, 3]
            cols.append(_normalised_jacobian(x1, x2, x3))
        J = np.stack(cols, axis=1)
        sj = np.where(np.isnan(J).any(axis=1), 0.0, J.min(axis=1))
        return sj * (2.0 / SQRT3) if t == "wedge" else sj
    if t == "pyramid":
        m = np.stack([_tet_scaled_jacobian(X[:, list(tt)]) for tt in _PYRAMID_TETS], axis=1).min(axis=1)
        x = SQRT2 * m
        return np.where(m <= 0, 0.0, np.where(x < 1.0, x, 2.0 - x))
    raise AssertionError(t)


def _size_deviation(t, X, normal, desired):
    """(h - h*) / h*, h the edge length of the reference element with the same |area| or
    |volume| (h = sqrt(A / (sqrt3/4)) for a triangle, cbrt(V) for a hex, ...), h* the
    desired size at the element's centroid.  0 on target; -1 for a degenerate element;
    positive: too large."""
    return (_element_size(t, X) - desired) / desired


# -- the registry --------------------------------------------------------------------------

UNIT_BINS = (-1.0,) + tuple(round(0.1 * i, 1) for i in range(11))  # [-1, 0) holds inverted elements
MIN_ANGLE_BINS = tuple(float(a) for a in range(0, 181, 10))
MAX_ANGLE_BINS = MIN_ANGLE_BINS + (360.0,)  # the last bin holds reflex angles
SIZE_BINS = (-1.0, -0.5, -0.25, -0.1, 0.1, 0.25, 0.5, 1.0, 2.0)
VALENCE_BINS = tuple(i - 0.5 for i in range(22))  # one bin per valence 0..20
VALENCE_DEVIATION_BINS = tuple(i - 0.5 for i in range(-6, 8))  # one bin per integer -6..6


@dataclass(frozen=True)
class Metric:
    """What a metric applies to and how to read it.

    - ``location``: "element" (one value per element) or "node";
    - ``types``: the element types it is defined for (NaN elsewhere);
    - ``unit``: "1" (ratio), "deg", "edges";
    - ``worse``: "lower", "higher", "abs" (larger |value| is worse) or None;
    - ``signed``: a negative value marks an inverted element;
    - ``bins``: the fixed histogram bin edges (values outside go to the end bins);
    - ``verdict``: type -> (vtkMeshQuality measure, reciprocal?, exact?), where
      exact is False for the Verdict functions that depart from the definition;
    - ``description``: one line for a user (the add-on's tooltip).
    """

    name: str
    location: str
    types: tuple
    unit: str
    worse: str | None
    signed: bool
    bins: tuple
    verdict: dict = field(default_factory=dict)
    description: str = ""
    kernel: object = field(default=None, repr=False, compare=False)


def _m(name, types, unit, worse, bins, kernel, description, signed=False, verdict=None, location="element"):
    return Metric(name, location, tuple(types), unit, worse, signed, bins, verdict or {}, description, kernel)


METRICS = {
    m.name: m
    for m in [
        _m("radius_ratio", ("triangle", "quad", "tetra"), "1", "lower", UNIT_BINS, _radius_ratio,
           "Inscribed over circumscribed radius, 1 for the regular element (triangles, quads, tets)",
           verdict={"triangle": ("RadiusRatio", True, True), "quad": ("RadiusRatio", True, True),
                    "tetra": ("RadiusRatio", True, True)}),
        _m("edge_ratio", TYPES, "1", "lower", UNIT_BINS, _edge_ratio,
           "Shortest over longest edge, 1 when all edges are equal",
           verdict={"triangle": ("EdgeRatio", True, True), "quad": ("EdgeRatio", True, True),
                    "tetra": ("EdgeRatio", True, True), "hexahedron": ("EdgeRatio", True, False),
                    "wedge": ("EdgeRatio", True, True)}),
        _m("shape_ratio", TYPES, "1", "lower", UNIT_BINS, _shape_ratio,
           "Area over perimeter squared, or volume squared over surface cubed, 1 for the roundest element",
           signed=True),
        _m("min_angle", TYPES_2D, "deg", "lower", MIN_ANGLE_BINS, _min_angle,
           "Smallest corner angle in degrees (60 ideal for triangles, 90 for quads)",
           verdict={"triangle": ("MinAngle", False, True), "quad": ("MinAngle", False, True)}),
        _m("max_angle", TYPES_2D, "deg", "higher", MAX_ANGLE_BINS, _max_angle,
           "Largest corner angle in degrees (60 ideal for triangles, 90 for quads)",
           verdict={"triangle": ("MaxAngle", False, True), "quad": ("MaxAngle", False, True)}),
        _m("min_dihedral", TYPES_3D, "deg", "lower", MIN_ANGLE_BINS, _min_dihedral,
           "Smallest angle between two faces of a volume element, in degrees",
           verdict={"tetra": ("MinAngle", False, False)}),
        _m("max_dihedral", TYPES_3D, "deg", "higher", MAX_ANGLE_BINS, _max_dihedral,
           "Largest angle between two faces of a volume element, in degrees"),
        _m("dihedral_ratio", TYPES_3D, "1", "lower", UNIT_BINS, _dihedral_ratio,
           "Smallest over largest dihedral angle, each against its ideal; 1 for the ideal element"),
        _m("scaled_jacobian", TYPES, "1", "lower", UNIT_BINS, _scaled_jacobian,
           "Smallest corner Jacobian over its edge lengths: 1 ideal, 0 degenerate, negative inverted",
           signed=True, verdict={t: ("ScaledJacobian", False, True) for t in TYPES}),
        _m("size_deviation", TYPES, "1", "abs", SIZE_BINS, _size_deviation,
           "Element size against the desired size, (actual - desired) / desired (default: the mean size)"),
        _m("valence", TYPES, "edges", None, VALENCE_BINS, None,
           "Number of edges at each node", location="node"),
        _m("valence_deviation", TYPES, "edges", "abs", VALENCE_DEVIATION_BINS, None,
           "Edges at each node minus the ideal number for its position (6 inside a triangle mesh)",
           location="node"),
    ]
}


# -- valence ------------------------------------------------------------------------------

_IDEAL_CORNER = {  # angle (2D, degrees) or solid angle (3D) at each corner of the reference element
    "triangle": _corner_angles("triangle", REFERENCE["triangle"][None])[0],
    "quad": _corner_angles("quad", REFERENCE["quad"][None])[0],
    **{t: _corner_solid_angles(t, REFERENCE[t][None])[0] for t in TYPES_3D},
}


def _true_corner_angles(t, X):
    """Corner angles in [0, 360): a quad's reflex corner (negative signed corner area) is 360 - acos."""
    ang = _corner_angles(t, X)
    if t == "quad":
        areas, _ = _quad_corner_areas(X)
        ang = np.where(areas < 0, 360.0 - ang, ang)
    return ang


def _boundary_valence(mesh):
    """Edges of the boundary facets at each node (3D meshes): the node's valence on the boundary surface."""
    f = topology.boundary_facets(mesh)
    n = mesh.n_points
    if len(f) == 0:
        return np.zeros(n)
    size = (f >= 0).sum(axis=1)
    pairs = []
    for i in range(f.shape[1]):
        ok = i < size
        nxt = np.where(i + 1 < size, f[:, min(i + 1, f.shape[1] - 1)], f[:, 0])
        pairs.append(np.stack([f[ok, i], nxt[ok]], axis=1))
    e = np.unique(np.sort(np.concatenate(pairs), axis=1), axis=0)
    return np.bincount(e.ravel(), minlength=n).astype(float)


def valence_deviation(mesh: Mesh) -> np.ndarray:
    """valence - ideal valence, per node; NaN where the node touches no supported element.

    The ideal is the valence the node would have if the elements around it were
    ideal elements filling the same angle (2D) or solid angle (3D).  Its link (the
    cycle, path, sphere or disk of its neighbours) then has, by Euler's formula:

    - 2D: ideal = theta / a*, plus 1 on the boundary; theta the sum of the corner
      angles at the node, a* the mean ideal corner angle (60 triangle, 90 quad).
      Planar interior: 6 (tri), 4 (quad); a straight boundary: 4 (tri), 3 (quad);
      a 90-degree corner: 2.5 (tri), 2 (quad); on a curved surface the angle
      deficit lowers the ideal (an icosahedron's vertices: 5).
    - 3D: ideal = 2 + s sum_c (k_c/2 - 1) inside, 1 + B/2 + s sum_c (k_c/2 - 1) on
      the boundary; k_c the corner's edge count (4 at a pyramid apex, else 3), B
      the node's valence on the boundary surface, s = Omega / sum_c Omega*_c the
      number of ideal corners that fill the node's solid angle Omega (4 pi inside)
      relative to the actual ones.  Hexes: 6 inside, 5 on a face, 4 on an edge, 3
      at a corner of a box; regular tets: 2 + 2 pi / acos(23/27) = 13.40 inside.
    The ideal is rounded to 9 decimals so that exact cases are exact.
    """
    val = topology.valence(mesh).astype(float)
    n = mesh.n_points
    d = mesh.dim
    out = np.full(n, np.nan)
    if d not in (2, 3):
        return out
    actual = np.zeros(n)  # theta or Omega
    ideal = np.zeros(n)  # sum of ideal corner angles
    link = np.zeros(n)  # 2D: corner count; 3D: sum (k_c/2 - 1)
    bad = np.zeros(n, dtype=bool)
    seen = np.zeros(n, dtype=bool)
    for bi in mesh.element_blocks():
        b = mesh.cells[bi]
        nodes = b.data.ravel()
        seen[nodes] = True
        if b.type not in TYPES:
            bad[nodes] = True
            continue
        X = mesh.points[b.data]
        if d == 2:
            ang = _true_corner_angles(b.type, X)
            w = np.ones(b.data.shape[1])
        else:
            ang = _corner_solid_angles(b.type, X)
            w = np.array([len(ns) / 2.0 - 1.0 for ns in _CORNER_NEIGHBOURS[b.type]])
        actual += np.bincount(nodes, weights=np.nan_to_num(ang).ravel(), minlength=n)
        ideal += np.bincount(nodes, weights=np.broadcast_to(_IDEAL_CORNER[b.type], ang.shape).ravel(), minlength=n)
        link += np.bincount(nodes, weights=np.broadcast_to(w, ang.shape).ravel(), minlength=n)
    boundary = topology.boundary_nodes(mesh)
    with np.errstate(invalid="ignore", divide="ignore"):
        if d == 2:
            target = actual / ideal * link + boundary
        else:
            omega = np.where(boundary, actual, 4.0 * math.pi)
            base = np.where(boundary, 1.0 + 0.5 * _boundary_valence(mesh), 2.0)
            target = base + omega / ideal * link
    ok = seen & ~bad
    out[ok] = val[ok] - np.round(target[ok], 9)
    return out


# -- the public API -----------------------------------------------------------------------------


def _metric(name: str) -> Metric:
    if name not in METRICS:
        raise MeshError(f"'{name}' is not a quality metric; the metrics are: {', '.join(METRICS)}.")
    return METRICS[name]


def _normals(mesh, normal):
    """The reference normal per element, (n_elements, 3), or None."""
    if normal is None:
        return None
    a = np.asarray(normal, dtype=np.float64)
    if a.shape == (3,):
        return np.broadcast_to(a, (mesh.n_elements, 3))
    if a.shape == (mesh.n_elements, 3):
        return a
    raise MeshError(f"The normal must be one 3-vector or one per element ({mesh.n_elements}, 3), not {a.shape}.")


def element_sizes(mesh: Mesh) -> np.ndarray:
    """h per element, (n_elements,): the edge length of the reference element with the
    same |area| or |volume| (NaN for types without a reference)."""
    off = mesh.element_offsets()
    out = np.full(mesh.n_elements, np.nan)
    for k, bi in enumerate(mesh.element_blocks()):
        b = mesh.cells[bi]
        if b.type in TYPES:
            out[off[k]:off[k + 1]] = _block_sizes(b.type, mesh.points, b.data)
    return out


def _desired_sizes(mesh, size):
    """Desired size at every element centroid, (n_elements,); None means the mean element size."""
    if size is None:
        h = element_sizes(mesh)
        mean = np.nanmean(h) if np.isfinite(h).any() else np.nan
        return np.full(mesh.n_elements, mean if mean > 0 else np.nan)
    if callable(size):
        blocks = [mesh.cells[i] for i in mesh.element_blocks()]
        cent = np.concatenate([mesh.points[b.data].mean(axis=1) for b in blocks]) if blocks else np.zeros((0, 3))
        h = np.asarray(size(cent), dtype=np.float64).reshape(-1)
        if h.shape != (len(cent),):
            raise MeshError(f"The size function returned {h.shape[0]} values for {len(cent)} points.")
    else:
        h = np.full(mesh.n_elements, float(size))
    if not np.all(np.isfinite(h) & (h > 0)):
        raise MeshError("The desired size must be positive and finite everywhere.")
    return h


# Metrics with a numba kernel in meshcore.quality_kernels, per type: measure() calls the kernel,
# which reads points and connectivity directly; the numpy functions above stay the definitions
# (tests/test_quality_kernels.py holds the kernels to them).
_FAST = {
    "triangle": ("radius_ratio", "edge_ratio", "shape_ratio", "min_angle", "max_angle", "scaled_jacobian"),
    "quad": ("radius_ratio", "edge_ratio", "shape_ratio", "min_angle", "max_angle", "scaled_jacobian"),
    "tetra": ("radius_ratio", "edge_ratio", "shape_ratio", "scaled_jacobian", "min_dihedral", "max_dihedral",
              "dihedral_ratio"),
    "hexahedron": ("edge_ratio", "scaled_jacobian"),
    "wedge": ("edge_ratio", "scaled_jacobian"),
    "pyramid": ("edge_ratio", "scaled_jacobian"),
}
_FAST_SIZE = ("triangle", "quad", "tetra")  # the kernels' |area| or |volume|


def _fast(name, t, points, cells, normal=None, out=None):
    """(m,) one metric of a block through its numba kernel (imported here, on first use, so that
    importing meshcore.quality does not import numba).  ``normal``: None, or (m, 3) rows;
    ``out``: a contiguous (m,) float64 array to fill, or None for a new one."""
    from . import quality_kernels as qk

    code = getattr(qk, name.upper())
    C = np.ascontiguousarray(cells, dtype=np.int64)
    if out is None:
        out = np.empty(len(C))
    if t == "tetra":
        qk.tetra(points, C, code, IDEAL_DIHEDRAL["tetra"], out)
        return out
    if t in ("hexahedron", "wedge", "pyramid"):
        getattr(qk, t)(points, C, code, out)
        return out
    if normal is None:
        N = np.zeros((0, 3))
    else:
        N = np.ascontiguousarray(normal[:1] if normal.strides[0] == 0 else normal, dtype=np.float64)
    (qk.triangle if t == "triangle" else qk.quad)(points, C, code, N, out)
    return out


def measure_cells(name: str, cell_type: str, points, cells) -> np.ndarray:
    """``measure`` for one block's cells as arrays, through its numba kernel (a metric of ``_FAST``): for a
    method that holds its elements' arrays and reports on them, without the Mesh's bookkeeping."""
    if name not in _FAST.get(cell_type, ()):
        raise MeshError(f"'{name}' of {cell_type} cells has no kernel; use measure.")
    return _fast(name, cell_type, np.ascontiguousarray(points, dtype=np.float64), cells)


def _block_sizes(t, points, cells):
    """_element_size of a block, through the kernels' |area| or |volume| where there is one."""
    if t not in _FAST_SIZE:
        return _element_size(t, points[cells])
    a = _fast("size_measure", t, points, cells)
    return np.sqrt(a / _UNIT_MEASURE[t]) if t in TYPES_2D else np.cbrt(a / _UNIT_MEASURE[t])


def measure(mesh: Mesh, name: str, size=None, normal=None) -> np.ndarray:
    """One metric over the mesh: (n_elements,) float64 in global element order
    (``mesh.element_blocks()`` order), NaN where the metric is undefined for a type;
    or (n_points,) for the node metrics ``valence`` and ``valence_deviation``.

    ``size``: the desired size for ``size_deviation`` (a number, or a callable
    mapping (m, 3) centroids to (m,) sizes); None: the mesh's mean element size,
    so that size_deviation measures uniformity.  ``normal``: a reference normal for
    surface elements, one (3,) vector or (n_elements, 3), which makes their
    ``scaled_jacobian`` and ``shape_ratio`` negative where they face against it.
    """
    m = _metric(name)
    if name == "valence":
        return topology.valence(mesh).astype(np.float64)
    if name == "valence_deviation":
        return valence_deviation(mesh)
    normals = _normals(mesh, normal)
    desired = _desired_sizes(mesh, size) if name == "size_deviation" else None
    off = mesh.element_offsets()
    out = np.full(mesh.n_elements, np.nan)
    for k, bi in enumerate(mesh.element_blocks()):
        b = mesh.cells[bi]
        if b.type not in m.types:
            continue
        s = slice(off[k], off[k + 1])
        nb = None if normals is None or b.type not in TYPES_2D else normals[s]
        if name in _FAST.get(b.type, ()):
            _fast(name, b.type, mesh.points, b.data, nb, out=out[s])
            continue
        if desired is not None and b.type in _FAST_SIZE:  # _size_deviation with the kernels' sizes
            with np.errstate(invalid="ignore"):
                out[s] = (_block_sizes(b.type, mesh.points, b.data) - desired[s]) / desired[s]
            continue
        X = mesh.points[b.data]
        if desired is not None:
            with np.errstate(invalid="ignore"):  # NaN desired size: a mesh of degenerate elements only
                out[s] = m.kernel(b.type, X, nb, desired[s])
        else:
            out[s] = m.kernel(b.type, X, nb)
    return out


def _default_names(mesh):
    present = {mesh.cells[i].type for i in mesh.element_blocks()}
    return [n for n, m in METRICS.items() if m.location == "node" or present & set(m.types)]


def evaluate(mesh: Mesh, names=None, size=None, normal=None) -> dict:
    """name -> ``measure(mesh, name, ...)`` for the given names, or for every metric that
    applies to the mesh's element types."""
    names = _default_names(mesh) if names is None else list(names)
    return {n: measure(mesh, n, size=size, normal=normal) for n in names}


def annotate(mesh: Mesh, names=None, size=None, normal=None) -> Mesh:
    """A copy of the mesh with each metric stored under its name: element metrics as
    cell data (NaN on facet blocks), valence and valence_deviation as point data."""
    out = mesh.copy()
    for n, v in evaluate(mesh, names, size, normal).items():
        if METRICS[n].location == "node":
            out.point_data[n] = v.astype(np.int64) if n == "valence" else v
        else:
            out.set_element_data(n, v)
    return out


_IDEAL_MIN_ANGLE = {"triangle": 60.0, "quad": 90.0, **{t: float(IDEAL_DIHEDRAL[t].min()) for t in TYPES_3D}}
_IDEAL_MAX_ANGLE = {"triangle": 60.0, "quad": 90.0, **{t: float(IDEAL_DIHEDRAL[t].max()) for t in TYPES_3D}}


def _per_element(mesh, table):
    """(n_elements,) the table's value for each element's type, NaN for types it lacks."""
    off = mesh.element_offsets()
    out = np.full(mesh.n_elements, np.nan)
    for k, bi in enumerate(mesh.element_blocks()):
        out[off[k]:off[k + 1]] = table.get(mesh.cells[bi].type, np.nan)
    return out


def goodness(mesh: Mesh, name: str, values) -> np.ndarray:
    """A metric's values on one scale, 1 ideal and 0 degenerate, to colour and rank by.

    - ratio metrics: the value, capped at 1 (negative, inverted, values are kept);
    - min_angle, min_dihedral: v / a*, a* the type's (smallest) ideal angle, in [0, 1];
    - max_angle, max_dihedral: (180 - v) / (180 - a*), a* the type's (largest) ideal
      angle, in [0, 1] (flat or reflex: 0);
    - size_deviation: min(r, 1/r), r = 1 + d the actual over the desired size;
    - valence, valence_deviation: 1 - |deviation| / 3 in [0, 1] (three edges off: 0).
    NaN stays NaN.  ``values`` are what ``measure(mesh, name)`` returned.
    """
    m = _metric(name)
    v = np.asarray(values, dtype=np.float64)
    n = mesh.n_points if m.location == "node" else mesh.n_elements
    if v.shape != (n,):
        raise MeshError(f"'{name}' has one value per {'node' if m.location == 'node' else 'element'} ({n}), "
                        f"not {v.shape}.")
    with np.errstate(invalid="ignore", divide="ignore"):
        if name in ("valence", "valence_deviation"):
            dev = valence_deviation(mesh) if name == "valence" else v
            return np.clip(1.0 - np.abs(dev) / 3.0, 0.0, 1.0)
        if name in ("min_angle", "min_dihedral"):
            return np.clip(v / _per_element(mesh, _IDEAL_MIN_ANGLE), 0.0, 1.0)
        if name in ("max_angle", "max_dihedral"):
            a = _per_element(mesh, _IDEAL_MAX_ANGLE)
            return np.clip((180.0 - v) / (180.0 - a), 0.0, 1.0)
        if name == "size_deviation":
            r = 1.0 + v
            return np.clip(np.minimum(r, 1.0 / r), 0.0, 1.0)
    return np.minimum(v, 1.0)


@dataclass
class Stats:
    """Summary of one metric over the finite values (NaN is "not defined here" and is left out).

    ``harmonic_mean`` = count / sum(1/v); for metrics where lower is worse it is 0
    as soon as one element is degenerate or inverted (v <= 0, the limit of the
    formula), for the others it is NaN when a value is not positive; ``worst``/``best`` follow ``Metric.worse``
    (for "abs" the signed value of largest/smallest |v|; NaN for valence);
    ``n_inverted`` counts negative values of a signed metric; ``counts`` over the
    bin ``edges`` (numpy's half-open bins, the last one closed) sum to ``count``.
    """

    name: str
    count: int
    mean: float
    harmonic_mean: float
    worst: float
    best: float
    n_inverted: int
    counts: np.ndarray
    edges: np.ndarray

    def to_dict(self) -> dict:
        """Plain JSON types; NaN becomes None."""

        def num(x):
            x = float(x)
            return None if math.isnan(x) else x

        return {
            "name": self.name,
            "count": int(self.count),
            "mean": num(self.mean),
            "harmonic_mean": num(self.harmonic_mean),
            "worst": num(self.worst),
            "best": num(self.best),
            "n_inverted": int(self.n_inverted),
            "counts": [int(c) for c in self.counts],
            "edges": [float(e) for e in self.edges],
        }


def statistics(values, name: str) -> Stats:
    """Mean, harmonic mean, worst, best, inverted count and fixed-bin histogram of one metric."""
    m = _metric(name)
    v = np.asarray(values, dtype=np.float64).ravel()
    v = v[~np.isnan(v)]
    edges = np.asarray(m.bins, dtype=np.float64)
    counts = np.histogram(np.clip(v, edges[0], edges[-1]), bins=edges)[0].astype(np.int64)
    n = len(v)
    if n == 0:
        return Stats(name, 0, np.nan, np.nan, np.nan, np.nan, 0, counts, edges)
    if m.worse == "lower" and (v <= 0).any():
        hm = 0.0  # a degenerate or inverted element: the limit as one value goes to 0
    elif (v <= 0).any():
        hm = np.nan  # deviations and angles: a harmonic mean of signed values means nothing
    else:
        with np.errstate(over="ignore"):  # 1/v overflows only for subnormal v, where hm -> 0 is right
            hm = n / np.sum(1.0 / v)
    if m.worse == "lower":
        worst, best = v.min(), v.max()
    elif m.worse == "higher":
        worst, best = v.max(), v.min()
    elif m.worse == "abs":
        worst, best = v[np.argmax(np.abs(v))], v[np.argmin(np.abs(v))]
    else:
        worst = best = np.nan
    n_inv = int((v < 0).sum()) if m.signed else 0
    return Stats(name, n, float(v.mean()), float(hm), float(worst), float(best), n_inv, counts, edges)


__all__ = ["METRICS", "Metric", "REFERENCE", "SHAPE_REFERENCE", "Stats", "measure", "evaluate", "annotate",
           "statistics", "goodness", "element_sizes", "valence_deviation"]
