"""Size fields: h(x), the desired element edge length at a point x.

Every mesher consults one ``SizeField`` and nothing else about size, as CGAL's
meshers consult their criteria: the field is a small object, the algorithm is
elsewhere.  A field is called on an (m, 2) or (m, 3) float64 array of points
and returns an (m,) float64 array, vectorised, always positive and finite.

- ``Uniform(h)``; ``Callable(f)`` (any user function, its output checked);
  ``PointSource`` / ``LineSource`` (h_near at the feature growing linearly to
  h_far at ``radius``); ``BackgroundGrid`` (multilinear values on a grid);
  ``PointSizes`` (sizes given at points, extended with a gradation).
- Composition: ``minimum(*fields)``, ``scaled(field, c)``,
  ``clamped(field, hmin, hmax)``.
- ``graded(field, g)``: the largest g-Lipschitz field below ``field``,
  H(x) = inf_y f(y) + g |x - y|, which is what keeps element sizes changing
  smoothly.  In closed form for sources, uniform and point sizes; otherwise on
  a background grid, with the bounds stated in ``Graded``.
- ``local_feature_size`` (Ruppert's lfs at the vertices of a planar straight
  line graph), ``FeatureSize`` (lfs extended with a gradation: the default
  field), ``boundary_size``, ``estimate_elements`` and ``default_size``, the
  one function a method calls to turn a user's ``size`` into a field.

Numba kernels (bounding-volume tree queries, the grid relaxation) compile on
first use; importing this module imports no numba.  See docs/sizing.md.
"""

from __future__ import annotations

import math
import threading
from itertools import product

import numpy as np

from .errors import MeshError

__all__ = [
    "SizeField",
    "Uniform",
    "Callable",
    "PointSource",
    "LineSource",
    "BackgroundGrid",
    "PointSizes",
    "Graded",
    "FeatureSize",
    "minimum",
    "scaled",
    "clamped",
    "graded",
    "local_feature_size",
    "boundary_size",
    "estimate_elements",
    "default_size",
]

# Triangles (2D) or tetrahedra (3D) per unit area/volume at size 1: 1 / (area of the equilateral triangle,
# volume of the regular tetrahedron) of edge 1.
_ELEMENTS_PER_CELL = {2: 4.0 / math.sqrt(3.0), 3: 6.0 * math.sqrt(2.0)}
MAX_ELEMENTS = 1e9
_MAX_GRID_NODES = 1 << 24


# -- validation helpers ------------------------------------------------------------


def _positive(value, what: str) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise MeshError(f"{what} must be a positive number, not {value!r}.")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise MeshError(f"{what} must be a positive finite number, not {v!r}.")
    return v


def _point(value, what: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise MeshError(f"{what} must be a point (x, y) or (x, y, z), not {value!r}.") from None
    if p.shape not in ((2,), (3,)) or not np.isfinite(p).all():
        raise MeshError(f"{what} must be a finite point (x, y) or (x, y, z), not {value!r}.")
    return p


def _fmt(p) -> str:
    return "(" + ", ".join(f"{float(c):.6g}" for c in p) + ")"


def _as_points(points, dim) -> np.ndarray:
    """(m, 2|3) float64 contiguous, in the field's dimension: 2D fields take (m, 3) points with z = 0."""
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError("Points must be an (m, 2) or (m, 3) array of coordinates.") from None
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise MeshError(f"Points must be an (m, 2) or (m, 3) array of coordinates, not shape {np.shape(points)}.")
    if not np.isfinite(p).all():
        raise MeshError("The points contain NaN or infinite coordinates.")
    if dim == 2 and p.shape[1] == 3:
        if np.any(p[:, 2] != 0):
            raise MeshError("This size field is planar: its points must lie in the plane z = 0.")
        p = p[:, :2]
    elif dim == 3 and p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    return np.ascontiguousarray(p)


def _pad3(p: np.ndarray) -> np.ndarray:
    if p.shape[1] == 3:
        return np.ascontiguousarray(p)
    return np.ascontiguousarray(np.column_stack([p, np.zeros(len(p))]))


def _common_dim(fields) -> int | None:
    dims = {f.dim for f in fields if f.dim is not None}
    if len(dims) > 1:
        raise MeshError("Cannot combine a planar (2D) size field with a 3D one.")
    return dims.pop() if dims else None


def _as_bounds(bounds, dim=None):
    try:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(-1) for b in bounds)
    except (TypeError, ValueError):
        raise MeshError("Bounds must be a pair (lo, hi) of points.") from None
    if lo.shape != hi.shape or lo.shape not in ((2,), (3,)) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise MeshError("Bounds must be a pair (lo, hi) of finite 2D or 3D points.")
    if (hi < lo).any():
        raise MeshError(f"Bounds {_fmt(lo)} .. {_fmt(hi)} are inverted: lo must not exceed hi.")
    if dim is not None and len(lo) != dim:
        raise MeshError(f"This size field is {dim}D but the bounds are {len(lo)}D.")
    return lo, hi


# -- the base and the simple fields ------------------------------------------------


class SizeField:
    """h(x) > 0, the desired element edge length at x.

    ``field(points)`` takes (m, 2) or (m, 3) points (or one point) and returns
    (m,) float64 sizes, positive and finite.  ``dim`` is 2 for a planar field
    (it accepts (m, 3) points with z = 0), 3 for a spatial one (it reads (m, 2)
    points as z = 0), None for a field that works in both.  ``min_size`` and
    ``max_size`` are bounds of the field where known, else None.
    """

    dim: int | None = None
    min_size: float | None = None
    max_size: float | None = None

    def __call__(self, points) -> np.ndarray:
        p = _as_points(points, self.dim)
        if len(p) == 0:
            return np.zeros(0)
        return self._eval(p)

    def _eval(self, p: np.ndarray) -> np.ndarray:  # p: (m, d) float64, d = self.dim when set
        raise NotImplementedError

    def _graded(self, g: float):
        """The exact Lipschitz regularisation with gradation g as a field, or None if there is no closed form."""
        return None


class Uniform(SizeField):
    """h(x) = h everywhere."""

    def __init__(self, h):
        self.h = _positive(h, "The size")
        self.min_size = self.max_size = self.h

    def _eval(self, p):
        return np.full(len(p), self.h)

    def _graded(self, g):
        return self

    def __repr__(self):
        return f"Uniform({self.h:g})"


class Callable(SizeField):
    """Any user function f(points) -> sizes, checked at every call.

    f receives an (m, d) float64 array (read-only) and must return m finite
    positive numbers (an (m,) array, or one number for all); anything else is a
    MeshError whose sentence names the problem and a point where it happened.
    ``vectorized=False`` calls f on one point (a (d,) array) at a time.
    ``dim`` (2, 3 or None) is the dimension f expects; ``min_size`` and
    ``max_size`` are bounds the caller vouches for (used for estimates only).
    """

    def __init__(self, f, *, dim=None, vectorized=True, min_size=None, max_size=None):
        if not callable(f):
            raise MeshError(f"A size function must be callable, not {type(f).__name__}.")
        if dim not in (None, 2, 3):
            raise MeshError(f"The dimension of a size function is 2, 3 or None, not {dim!r}.")
        self.f = f
        self.dim = dim
        self.vectorized = bool(vectorized)
        self.min_size = None if min_size is None else _positive(min_size, "min_size")
        self.max_size = None if max_size is None else _positive(max_size, "max_size")

    def _eval(self, p):
        m = len(p)
        view = p.view()
        view.flags.writeable = False
        try:
            if self.vectorized:
                v = self.f(view)
            else:
                v = [self.f(view[i]) for i in range(m)]
        except MeshError:
            raise
        except Exception as e:  # the user's code: report it as a sentence, keep the cause
            raise MeshError(f"The size function raised {type(e).__name__}: {e}") from e
        try:
            v = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise MeshError("The size function must return numbers.") from None
        if v.ndim == 0:
            v = np.full(m, float(v))
        elif v.shape == (m, 1):
            v = v[:, 0]
        if v.shape != (m,):
            hint = " (for a function of one point, use Callable(f, vectorized=False))" if self.vectorized else ""
            raise MeshError(
                f"The size function must return one value per point, shape ({m},) for {m} points, "
                f"not shape {v.shape}{hint}."
            )
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.argmax(bad))
            raise MeshError(
                f"The size function returned {v[i]} at {_fmt(p[i])}: sizes must be finite "
                f"({int(bad.sum())} of {m} values are not)."
            )
        bad = v <= 0
        if bad.any():
            i = int(np.argmax(bad))
            raise MeshError(
                f"The size function returned {v[i]:g} at {_fmt(p[i])}: sizes must be positive "
                f"({int(bad.sum())} of {m} values are not)."
            )
        return np.array(v, dtype=np.float64)  # a copy: f may return a view of the (read-only) points

    def __repr__(self):
        return f"Callable({getattr(self.f, '__name__', self.f)!r})"


class _Source(SizeField):
    """h = h_near + (h_far - h_near) * min(d(x) / radius, 1), d the distance to the feature."""

    def __init__(self, h_near, h_far, radius):
        self.h_near = _positive(h_near, "h_near")
        self.h_far = _positive(h_far, "h_far")
        self.radius = _positive(radius, "The radius")
        self.min_size = min(self.h_near, self.h_far)
        self.max_size = max(self.h_near, self.h_far)

    def _distance(self, p):
        raise NotImplementedError

    def _eval(self, p):
        t = np.minimum(self._distance(p) / self.radius, 1.0)
        return self.h_near + (self.h_far - self.h_near) * t

    def _profile(self, h_near, radius):
        raise NotImplementedError

    def _graded(self, g):
        # The profile is a function of the distance to a convex set, so its regularisation is the 1D one:
        # growing, the slope is cut to g (radius (h_far - h_near) / g); shrinking, the near value drops
        # to h_far + g * radius.
        slope = abs(self.h_far - self.h_near) / self.radius
        if slope <= g:
            return self
        if self.h_near < self.h_far:
            return self._profile(self.h_near, (self.h_far - self.h_near) / g)
        return self._profile(self.h_far + g * self.radius, self.radius)


class PointSource(_Source):
    """h(x) = h_near + (h_far - h_near) * min(|x - c| / radius, 1).

    h_near at the centre, linear in the distance, h_far from ``radius`` on;
    either may be the larger.  Its gradation is |h_far - h_near| / radius.
    2D or 3D by the centre's length.
    """

    def __init__(self, centre, h_near, h_far, radius):
        super().__init__(h_near, h_far, radius)
        self.centre = _point(centre, "The centre")
        self.dim = len(self.centre)

    def _distance(self, p):
        d = p - self.centre
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    def _profile(self, h_near, radius):
        return PointSource(self.centre, h_near, self.h_far, radius)

    def __repr__(self):
        return f"PointSource({_fmt(self.centre)}, {self.h_near:g}, {self.h_far:g}, {self.radius:g})"


class LineSource(_Source):
    """h(x) = h_near + (h_far - h_near) * min(d(x, [a, b]) / radius, 1), d the distance to the segment."""

    def __init__(self, a, b, h_near, h_far, radius):
        super().__init__(h_near, h_far, radius)
        self.a = _point(a, "The segment's first end")
        self.b = _point(b, "The segment's second end")
        if len(self.a) != len(self.b):
            raise MeshError("The segment's two ends must have the same dimension.")
        self.dim = len(self.a)

    def _distance(self, p):
        ab = self.b - self.a
        L2 = float(ab @ ab)
        w = p - self.a
        t = np.zeros(len(p)) if L2 == 0 else np.clip(w @ ab / L2, 0.0, 1.0)
        d = w - t[:, None] * ab
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    def _profile(self, h_near, radius):
        return LineSource(self.a, self.b, h_near, self.h_far, radius)

    def __repr__(self):
        return f"LineSource({_fmt(self.a)}, {_fmt(self.b)}, {self.h_near:g}, {self.h_far:g}, {self.radius:g})"


class BackgroundGrid(SizeField):
    """Multilinear interpolation of sizes given at the nodes of a regular grid.

    ``values[i, j]`` (``[i, j, k]`` in 3D) is the size at ``origin + (i, j) *
    spacing``; between nodes h is bilinear (trilinear), so it lies between the
    values of the cell's corners and reproduces any linear field exactly.
    Outside the grid the point is first moved to the nearest point of the grid's
    box (the boundary values extend constantly).  ``bounds`` is that box.
    """

    def __init__(self, origin, spacing, values):
        try:
            v = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise MeshError("Grid values must be an array of numbers.") from None
        if v.ndim not in (2, 3) or min(v.shape) < 2:
            raise MeshError(f"Grid values must be a 2D or 3D array, at least 2 nodes per axis, not shape {v.shape}.")
        if not np.isfinite(v).all() or (v <= 0).any():
            raise MeshError("Grid values must be positive and finite.")
        self.dim = v.ndim
        self.origin = _point(origin, "The grid origin")
        if len(self.origin) != self.dim:
            raise MeshError(f"The grid origin is {len(self.origin)}D but the values are {self.dim}D.")
        s = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (self.dim,)).copy()
        if not np.isfinite(s).all() or (s <= 0).any():
            raise MeshError(f"The grid spacing must be positive and finite, not {spacing!r}.")
        self.spacing = s
        self.values = np.ascontiguousarray(v)
        self.bounds = (self.origin.copy(), self.origin + s * (np.array(v.shape) - 1))
        self.min_size, self.max_size = float(v.min()), float(v.max())

    def _eval(self, p):
        n = np.array(self.values.shape)
        u = np.clip((p - self.origin) / self.spacing, 0.0, n - 1)
        i0 = np.minimum(u.astype(np.int64), n - 2)
        t = u - i0
        out = np.zeros(len(p))
        for corner in product((0, 1), repeat=self.dim):
            w = np.ones(len(p))
            for a, c in enumerate(corner):
                w *= t[:, a] if c else 1.0 - t[:, a]
            out += w * self.values[tuple(i0[:, a] + c for a, c in enumerate(corner))]
        return out

    def __repr__(self):
        return f"BackgroundGrid(shape={self.values.shape}, spacing={tuple(self.spacing)})"


# -- composition -----------------------------------------------------------------------


class Minimum(SizeField):
    """h(x) = min_k h_k(x)."""

    def __init__(self, fields):
        self.fields = tuple(fields)
        self.dim = _common_dim(self.fields)
        lows = [f.min_size for f in self.fields]
        highs = [f.max_size for f in self.fields if f.max_size is not None]
        self.min_size = None if None in lows else min(lows)
        self.max_size = min(highs) if highs else None

    def _eval(self, p):
        out = self.fields[0](p)
        for f in self.fields[1:]:
            np.minimum(out, f(p), out=out)
        return out

    def _graded(self, g):
        parts = [f._graded(g) for f in self.fields]
        return None if None in parts else minimum(*parts)

    def __repr__(self):
        return "minimum(" + ", ".join(map(repr, self.fields)) + ")"


class Scaled(SizeField):
    """h(x) = c * f(x)."""

    def __init__(self, field, factor):
        self.field = field
        self.factor = factor
        self.dim = field.dim
        self.min_size = None if field.min_size is None else factor * field.min_size
        self.max_size = None if field.max_size is None else factor * field.max_size

    def _eval(self, p):
        return self.factor * self.field(p)

    def _graded(self, g):
        inner = self.field._graded(g / self.factor)  # c f is g-Lipschitz iff f is (g/c)-Lipschitz
        return None if inner is None else Scaled(inner, self.factor)

    def __repr__(self):
        return f"scaled({self.field!r}, {self.factor:g})"


class Clamped(SizeField):
    """h(x) = min(max(f(x), hmin), hmax); either bound may be None."""

    def __init__(self, field, hmin, hmax):
        self.field, self.hmin, self.hmax = field, hmin, hmax
        self.dim = field.dim
        lo, hi = field.min_size, field.max_size
        if hmin is not None:
            lo = hmin if lo is None else max(lo, hmin)
            hi = None if hi is None else max(hi, hmin)
        if hmax is not None:
            lo = None if lo is None else min(lo, hmax)
            hi = hmax if hi is None else min(hi, hmax)
        self.min_size, self.max_size = lo, hi

    def _eval(self, p):
        return np.clip(self.field(p), self.hmin, self.hmax)

    def _graded(self, g):
        # min with a constant commutes with the regularisation; max with one does not (it can only raise it)
        if self.hmin is not None:
            return None
        inner = self.field._graded(g)
        return None if inner is None else Clamped(inner, None, self.hmax)

    def __repr__(self):
        return f"clamped({self.field!r}, {self.hmin}, {self.hmax})"


def _as_field(field, what="A size field") -> SizeField:
    if not isinstance(field, SizeField):
        raise MeshError(f"{what} must be a SizeField (use Uniform, Callable, ...), not {type(field).__name__}.")
    return field


def minimum(*fields) -> SizeField:
    """The pointwise minimum of the fields: the finest of them wins everywhere."""
    if not fields:
        raise MeshError("minimum() needs at least one size field.")
    fields = [_as_field(f) for f in fields]
    return fields[0] if len(fields) == 1 else Minimum(fields)


def scaled(field, factor) -> SizeField:
    """h(x) = factor * field(x), factor > 0."""
    return Scaled(_as_field(field), _positive(factor, "The scale factor"))


def clamped(field, hmin=None, hmax=None) -> SizeField:
    """h(x) = field(x) kept within [hmin, hmax] (None: no bound on that side)."""
    field = _as_field(field)
    hmin = None if hmin is None else _positive(hmin, "hmin")
    hmax = None if hmax is None else _positive(hmax, "hmax")
    if hmin is not None and hmax is not None and hmin > hmax:
        raise MeshError(f"hmin ({hmin:g}) must not exceed hmax ({hmax:g}).")
    if hmin is None and hmax is None:
        return field
    return Clamped(field, hmin, hmax)


# -- kernels (numba, compiled on first use) --------------------------------------------------

_JIT_LOCK = threading.Lock()
_KERNELS = (
    "_spread3", "_morton", "_segdist", "_boxdist", "_bvh_build", "_bvh_query", "_end_pairs", "_relax", "_grid_eval"
)
_jitted = False


def _jit():
    """Replace the kernels below by their numba versions, once; kernels call each other through these globals."""
    global _jitted
    with _JIT_LOCK:
        if not _jitted:
            from numba import njit

            g = globals()
            for name in _KERNELS:
                g[name] = njit(cache=True, nogil=True)(g[name])
            _jitted = True


def _spread3(x):
    """The 21 low bits of x spread to every third bit (Morton interleaving)."""
    x &= 0x1FFFFF
    x = (x | (x << 32)) & 0x1F00000000FFFF
    x = (x | (x << 16)) & 0x1F0000FF0000FF
    x = (x | (x << 8)) & 0x100F00F00F00F00F
    x = (x | (x << 4)) & 0x10C30C30C30C30C3
    x = (x | (x << 2)) & 0x1249249249249249
    return x


def _segdist(x, y, z, ax, ay, az, bx, by, bz):
    """Distance from (x, y, z) to the segment [a, b] (a point when a == b)."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    wx, wy, wz = x - ax, y - ay, z - az
    L2 = dx * dx + dy * dy + dz * dz
    t = 0.0
    if L2 > 0.0:
        t = (wx * dx + wy * dy + wz * dz) / L2
        t = min(max(t, 0.0), 1.0)
    ex, ey, ez = wx - t * dx, wy - t * dy, wz - t * dz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


def _boxdist(x, y, z, lo, hi, k):
    """Distance from (x, y, z) to the box lo[k] .. hi[k]."""
    ex = max(lo[k, 0] - x, 0.0, x - hi[k, 0])
    ey = max(lo[k, 1] - y, 0.0, y - hi[k, 1])
    ez = max(lo[k, 2] - z, 0.0, z - hi[k, 2])
    return math.sqrt(ex * ex + ey * ey + ez * ez)


def _morton(C):
    """Morton codes of the points C (m, 3) over their bounding box, 21 bits per axis."""
    k = C.shape[0]
    lo3 = np.full(3, np.inf)
    hi3 = np.full(3, -np.inf)
    for i in range(k):
        for a in range(3):
            lo3[a] = min(lo3[a], C[i, a])
            hi3[a] = max(hi3[a], C[i, a])
    span = 0.0
    for a in range(3):
        span = max(span, hi3[a] - lo3[a])
    scale = 2097151.0 / span if span > 0.0 else 0.0
    codes = np.empty(k, dtype=np.int64)
    for i in range(k):
        code = 0
        for a in range(3):
            q = int((C[i, a] - lo3[a]) * scale)
            q = min(max(q, 0), 2097151)
            code |= _spread3(q) << a
        codes[i] = code
    return codes


def _bvh_build(A, B, val, leaf):
    """A bounding-volume tree over segments [A_i, B_i] (points when equal) carrying values val_i.

    Items are ordered along a Morton curve of their midpoints; the tree is the
    implicit balanced binary tree over that order (node k has children 2k+1 and
    2k+2 and the item range [start, end)), every node holding the box of its
    items and the least of their values.  Returns (order, start, end, lo, hi,
    vmin, first_leaf).
    """
    k = A.shape[0]
    C = np.empty((k, 3))
    for i in range(k):
        for a in range(3):
            C[i, a] = 0.5 * (A[i, a] + B[i, a])
    codes = _morton(C)
    order = np.argsort(codes)
    depth = 0
    while ((k + (1 << depth) - 1) >> depth) > leaf:
        depth += 1
    n = (1 << (depth + 1)) - 1
    first_leaf = (1 << depth) - 1
    start = np.empty(n, dtype=np.int64)
    end = np.empty(n, dtype=np.int64)
    start[0] = 0
    end[0] = k
    for i in range(first_leaf):
        s, e = start[i], end[i]
        m = (s + e) // 2
        start[2 * i + 1], end[2 * i + 1] = s, m
        start[2 * i + 2], end[2 * i + 2] = m, e
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    vmin = np.full(n, np.inf)
    for i in range(first_leaf, n):
        for t in range(start[i], end[i]):
            it = order[t]
            for a in range(3):
                lo[i, a] = min(lo[i, a], A[it, a], B[it, a])
                hi[i, a] = max(hi[i, a], A[it, a], B[it, a])
            vmin[i] = min(vmin[i], val[it])
    for i in range(first_leaf - 1, -1, -1):
        for a in range(3):
            lo[i, a] = min(lo[2 * i + 1, a], lo[2 * i + 2, a])
            hi[i, a] = max(hi[2 * i + 1, a], hi[2 * i + 2, a])
        vmin[i] = min(vmin[2 * i + 1], vmin[2 * i + 2])
    return order, start, end, lo, hi, vmin, first_leaf


def _bvh_query(Q, qa, qb, A, B, val, ea, eb, start, end, lo, hi, vmin, first_leaf, g, eps, out, arg):
    """out[t] = min over items i of val_i + g * d(Q_t, [A_i, B_i]), within a factor (1 + eps); arg[t] = the item.

    Branch and bound: a node is skipped when (1 + eps) * (vmin + g * box
    distance) >= the best found, so the result is at most (1 + eps) times the
    true minimum (exact for eps = 0).  When qa is not empty, items touching
    vertex qa[t] or qb[t] (ea_i or eb_i equal to one of them) are left out.
    """
    m = Q.shape[0]
    excl = qa.shape[0] > 0
    stack = np.empty(128, dtype=np.int64)
    bound = np.empty(128)
    f = 1.0 + eps
    for t in range(m):
        x, y, z = Q[t, 0], Q[t, 1], Q[t, 2]
        u = qa[t] if excl else -1
        w = qb[t] if excl else -1
        best = np.inf
        barg = -1
        stack[0] = 0
        bound[0] = vmin[0] + g * _boxdist(x, y, z, lo, hi, 0)
        sp = 1
        while sp > 0:
            sp -= 1
            node = stack[sp]
            if bound[sp] * f >= best:
                continue
            if node >= first_leaf:
                for it in range(start[node], end[node]):
                    if excl and (
                        (ea[it] >= 0 and (ea[it] == u or ea[it] == w)) or (eb[it] >= 0 and (eb[it] == u or eb[it] == w))
                    ):
                        continue
                    if val[it] >= best:
                        continue
                    d = val[it] + g * _segdist(x, y, z, A[it, 0], A[it, 1], A[it, 2], B[it, 0], B[it, 1], B[it, 2])
                    if d < best:
                        best = d
                        barg = it
            else:
                c1 = 2 * node + 1
                c2 = c1 + 1
                b1 = vmin[c1] + g * _boxdist(x, y, z, lo, hi, c1)
                b2 = vmin[c2] + g * _boxdist(x, y, z, lo, hi, c2)
                if b1 > b2:  # push the farther child first, so the nearer one is searched next
                    c1, c2, b1, b2 = c2, c1, b2, b1
                if b2 * f < best:
                    stack[sp] = c2
                    bound[sp] = b2
                    sp += 1
                if b1 * f < best:
                    stack[sp] = c1
                    bound[sp] = b1
                    sp += 1
        out[t] = best
        arg[t] = barg


def _end_pairs(Q, E, P, S, adj_start, adj_seg, out):
    """For a point q inside segment e = (a, b): the least max(d(q, F1), d(q, F2)) over non-incident pairs with
    F1 at a (the vertex a or another segment from a) and F2 at b; q is the point Q[t] on segment E[t]."""
    for t in range(Q.shape[0]):
        x, y = Q[t, 0], Q[t, 1]
        e = E[t]
        a, b = S[e, 0], S[e, 1]
        # the two nearest b-side features and the far vertex of each (-1 for the vertex b itself)
        d1 = math.hypot(x - P[b, 0], y - P[b, 1])
        o1 = -1
        d2 = np.inf
        for r in range(adj_start[b], adj_start[b + 1]):
            s = adj_seg[r]
            if s == e:
                continue
            c = S[s, 0] if S[s, 1] == b else S[s, 1]
            d = _segdist(x, y, 0.0, P[b, 0], P[b, 1], 0.0, P[c, 0], P[c, 1], 0.0)
            if d < d1:
                d2 = d1
                d1, o1 = d, c
            elif d < d2:
                d2 = d
        best = max(math.hypot(x - P[a, 0], y - P[a, 1]), d1)
        for r in range(adj_start[a], adj_start[a + 1]):
            s = adj_seg[r]
            if s == e:
                continue
            c = S[s, 0] if S[s, 1] == a else S[s, 1]
            da = _segdist(x, y, 0.0, P[a, 0], P[a, 1], 0.0, P[c, 0], P[c, 1], 0.0)
            db = d1 if o1 != c else d2  # segments (a, c) and (b, c) share c: incident, not a pair
            best = min(best, max(da, db))
        out[t] = best


def _relax(H, nx, ny, nz, off, w):
    """Min-plus relaxation to the fixed point: H_i <= H_j + w_ij for every stencil neighbour j.

    Raster sweeps, forward with the offsets ``off`` (neighbours earlier in
    raster order) and backward with their negatives, repeated until a pair of
    sweeps changes nothing.  Returns the number of sweep pairs.
    """
    K = off.shape[0]
    for it in range(64):
        changed = False
        for sweep in range(2):
            sgn = 1 if sweep == 0 else -1
            for kk in range(nz):
                k = kk if sweep == 0 else nz - 1 - kk
                for jj in range(ny):
                    j = jj if sweep == 0 else ny - 1 - jj
                    for ii in range(nx):
                        i = ii if sweep == 0 else nx - 1 - ii
                        idx = i + nx * (j + ny * k)
                        h = H[idx]
                        for o in range(K):
                            i2 = i + sgn * off[o, 0]
                            j2 = j + sgn * off[o, 1]
                            k2 = k + sgn * off[o, 2]
                            if 0 <= i2 < nx and 0 <= j2 < ny and 0 <= k2 < nz:
                                c = H[i2 + nx * (j2 + ny * k2)] + w[o]
                                if c < h:
                                    h = c
                        if h < H[idx]:
                            # a decrease by rounding alone (equal paths summed in another order) is no change
                            if h < H[idx] * (1.0 - 1e-12):
                                changed = True
                            H[idx] = h
        if not changed:
            return it + 1
    return 64


def _grid_eval(P, origin, s, nx, ny, nz, H, g, out):
    """out = min over the corners j of each point's cell of H_j + g |x - x_j| (cells clamped to the grid)."""
    for t in range(P.shape[0]):
        x, y, z = P[t, 0], P[t, 1], P[t, 2]
        i0 = min(max(int(math.floor((x - origin[0]) / s)), 0), max(nx - 2, 0))
        j0 = min(max(int(math.floor((y - origin[1]) / s)), 0), max(ny - 2, 0))
        k0 = min(max(int(math.floor((z - origin[2]) / s)), 0), max(nz - 2, 0))
        best = np.inf
        for k in range(k0, min(k0 + 2, nz)):
            for j in range(j0, min(j0 + 2, ny)):
                for i in range(i0, min(i0 + 2, nx)):
                    dx = x - (origin[0] + i * s)
                    dy = y - (origin[1] + j * s)
                    dz = z - (origin[2] + k * s)
                    c = H[i + nx * (j + ny * k)] + g * math.sqrt(dx * dx + dy * dy + dz * dz)
                    if c < best:
                        best = c
        out[t] = best


class _Tree:
    """A built ``_bvh_build`` tree with its items in tree order; ``query`` runs ``_bvh_query``."""

    def __init__(self, A, B, val, ea=None, eb=None, ids=None, leaf=8):
        _jit()
        A, B = _pad3(A), _pad3(B)
        val = np.ascontiguousarray(val, dtype=np.float64)
        order, self.start, self.end, self.lo, self.hi, self.vmin, self.first_leaf = _bvh_build(A, B, val, leaf)
        self.A, self.B, self.val = A[order], B[order], val[order]
        k = len(A)
        self.ea = np.full(k, -1, np.int64) if ea is None else np.ascontiguousarray(ea, dtype=np.int64)[order]
        self.eb = np.full(k, -1, np.int64) if eb is None else np.ascontiguousarray(eb, dtype=np.int64)[order]
        self.ids = order if ids is None else np.asarray(ids, dtype=np.int64)[order]

    def query(self, Q, g, eps, qa=None, qb=None):
        """(values, ids): the least val + g * distance over the items (within 1 + eps), and which item (-1: none)."""
        Q = _pad3(Q)
        m = len(Q)
        none = np.zeros(0, np.int64)
        qa = none if qa is None else np.ascontiguousarray(qa, dtype=np.int64)
        qb = none if qb is None else np.ascontiguousarray(qb, dtype=np.int64)
        order = None
        if m >= 1 << 16 and len(self.A) >= 1 << 12:  # nearby queries one after another: the tree stays in cache
            order = np.argsort(_morton(Q))
            Q = Q[order]
            qa = qa[order] if len(qa) else qa
            qb = qb[order] if len(qb) else qb
        out = np.empty(m)
        arg = np.empty(m, dtype=np.int64)
        _bvh_query(Q, qa, qb, self.A, self.B, self.val, self.ea, self.eb, self.start, self.end,
                   self.lo, self.hi, self.vmin, self.first_leaf, float(g), float(eps), out, arg)
        ids = np.where(arg >= 0, self.ids[np.maximum(arg, 0)], -1)
        if order is not None:
            out[order], ids[order] = out.copy(), ids.copy()
        return out, ids


# -- sizes at points, extended with a gradation ----------------------------------------------


class PointSizes(SizeField):
    """Sizes h_i given at points p_i, extended with gradation g: h(x) = min_i (h_i + g |x - p_i|).

    The largest g-Lipschitz field with h(p_i) <= h_i (the lower envelope of
    cones).  Evaluated by branch and bound on a bounding-volume tree of the
    points: the value returned lies in [h(x), (1 + tolerance) h(x)] (exact for
    tolerance 0, which can cost a visit of every point when many are equally
    near, e.g. at the centre of a circle of points).  Points whose cone lies
    strictly above another's are dropped on the first call (``active`` counts
    the rest); that changes no value.  2D or 3D by the points.
    """

    def __init__(self, points, sizes, gradation, *, tolerance=0.02):
        p = _as_points(points, None)
        if len(p) == 0:
            raise MeshError("PointSizes needs at least one point.")
        try:
            h = np.asarray(sizes, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise MeshError("The sizes must be numbers.") from None
        if h.shape != (len(p),):
            raise MeshError(f"There must be one size per point: {len(p)} points, {h.size} sizes.")
        if not np.isfinite(h).all() or (h <= 0).any():
            raise MeshError("The sizes at the points must be positive and finite.")
        self.points = p
        self.sizes = np.ascontiguousarray(h)
        self.gradation = _positive(gradation, "The gradation")
        tol = float(tolerance)
        if not (math.isfinite(tol) and tol >= 0):
            raise MeshError(f"The tolerance must be a finite number >= 0, not {tolerance!r}.")
        self.tolerance = tol
        self.dim = p.shape[1]
        self.min_size = float(h.min())
        self._tree = None
        self.active = None

    def _build(self):
        """The tree over the points whose cone is not strictly above another's (dropping those changes nothing)."""
        if self._tree is None:
            p, h, g = self.points, self.sizes, self.gradation
            ids = np.arange(len(p))
            tree = _Tree(p, p, h, ids, ids)
            others, _ = tree.query(p, g, self.tolerance, ids, ids)  # >= min_{j != i} h_j + g |p_i - p_j|
            keep = ~(others < h)
            self.active = int(keep.sum())
            self._tree = tree if keep.all() else _Tree(p[keep], p[keep], h[keep])
        return self._tree

    def _eval(self, p):
        return self._build().query(p, self.gradation, self.tolerance)[0]

    def _graded(self, g):
        if g >= self.gradation:
            return self
        # a cone above another at slope g is above it at any smaller slope: the same tree serves
        self._build()
        out = PointSizes.__new__(PointSizes)
        out.__dict__.update(self.__dict__)
        out.gradation = g
        return out

    def __repr__(self):
        return f"PointSizes({len(self.points)} points, gradation={self.gradation:g})"


# -- gradation on a background grid -----------------------------------------------------------


def _stencil(dim):
    """Forward half of the chamfer stencil: the primitive offsets within radius 2 (16 neighbours in 2D, 98 in 3D)."""
    r = 2
    offs = []
    for o in product(range(-r, r + 1), repeat=dim):
        if any(o) and math.gcd(*map(abs, o)) == 1:
            o3 = tuple(o) + (0,) * (3 - dim)
            if (o3[2], o3[1], o3[0]) < (0, 0, 0):  # the neighbour comes earlier in raster order
                offs.append(o3)
    offs = np.array(offs, dtype=np.int64)
    return offs, np.sqrt((offs.astype(np.float64) ** 2).sum(axis=1))


# The largest ratio of the stencil's path length to the Euclidean distance: the inverse of the least distance
# from the origin to a face of the convex hull of the unit stencil directions.  2D: 1 / cos(half the angle
# between (1, 0) and (2, 1)); 3D: the 98-direction polytope's nearest face, computed once (tests/test_sizing.py
# checks both on lattice paths).
KAPPA = {2: 1.0 / math.cos(0.5 * math.atan(0.5)), 3: 1.0494174288134912}


class Graded(SizeField):
    """The gradation limit g imposed on a field f by a background grid of spacing s over ``bounds``.

    Nodes x_j carry h0_j = f(x_j), relaxed to the fixed point of
    H_i = min(H_i, H_j + g |x_i - x_j|) over the stencil (16 neighbours in 2D,
    98 in 3D), so H_i = min_j h0_j + g D(x_i, x_j) with D the stencil path
    length, |u| <= D(u) <= kappa |u| (``KAPPA``: 1.0275 in 2D, 1.0494 in 3D).
    Then h(x) = min(f(x), min over the corners j of x's cell of H_j + g |x - x_j|).

    With H*(x) = inf over y in the box of f(y) + g |x - y| (the exact
    regularisation), L the Lipschitz constant of f and d the dimension, for x,
    y in the box:

    - h <= f everywhere, and h = f everywhere if f is already g-Lipschitz;
    - H* <= h <= kappa H* + (L + (2 kappa + 1) g) s sqrt(d) / 2;
    - h(x) - h(y) <= kappa g |x - y| + (L + (2 kappa + 1) g) s sqrt(d) / 2.

    So the limit holds up to the grid's resolution for a field the grid
    resolves; a feature of f finer than s is kept (h <= f wins) but the
    gradation around it is then only as good as the grid.
    """

    def __init__(self, field, gradation, bounds, spacing=None):
        self.field = _as_field(field)
        self.gradation = g = _positive(gradation, "The gradation")
        lo, hi = _as_bounds(bounds, field.dim)
        d = self.dim = len(lo)
        span = hi - lo
        if spacing is None:
            spacing = max(float(span.max()), 1e-300) / (256 if d == 2 else 64)
        s = self.spacing = _positive(spacing, "The grid spacing")
        n = np.ceil(span / s - 1e-9).astype(np.int64) + 1  # a span that is a whole number of cells gets no extra one
        if float(np.prod(n.astype(np.float64))) > _MAX_GRID_NODES:
            raise MeshError(
                f"A grading grid of spacing {s:g} over {_fmt(lo)} .. {_fmt(hi)} would have "
                f"{float(np.prod(n.astype(np.float64))):.3g} nodes (at most {_MAX_GRID_NODES}): use a larger spacing."
            )
        self.shape = tuple(int(v) for v in n)
        self.origin = np.zeros(3)
        self.origin[:d] = lo
        dims = list(self.shape) + [1] * (3 - d)
        axes = [self.origin[a] + s * np.arange(dims[a]) for a in range(3)]
        Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")  # raster order, x fastest
        nodes = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])[:, :d]
        self.h0 = self.field(nodes)
        _jit()
        off, length = _stencil(d)
        self.H = self.h0.copy()
        self.sweeps = int(_relax(self.H, dims[0], dims[1], dims[2], off, g * s * length))
        self._dims = dims
        self.min_size = self.field.min_size
        self.max_size = self.field.max_size
        self.kappa = KAPPA[d]

    def _eval(self, p):
        out = np.empty(len(p))
        nx, ny, nz = self._dims
        _grid_eval(_pad3(p), self.origin, self.spacing, nx, ny, nz, self.H, self.gradation, out)
        return np.minimum(self.field(p), out)

    def __repr__(self):
        return f"Graded({self.field!r}, {self.gradation:g}, grid {self.shape}, spacing {self.spacing:g})"


def graded(field, gradation, bounds=None, spacing=None) -> SizeField:
    """The field with the gradation limit g: H(x) = inf_y f(y) + g |x - y|.

    H is the largest field with H <= f and |H(x) - H(y)| <= g |x - y|; it
    equals f where f already satisfies the limit.  It is exact, in closed form,
    for Uniform, PointSource, LineSource, PointSizes (and FeatureSize) and for
    minimum / scaled / clamped (hmax only) of these; any other part is graded
    on a background grid (``Graded``, whose bounds and guarantee it states)
    over ``bounds`` (lo, hi), default the field's own ``bounds`` if it has them
    (a BackgroundGrid), with ``spacing`` (default: the longest side over 256 in
    2D, over 64 in 3D; a BackgroundGrid's own spacing).
    """
    field = _as_field(field)
    g = _positive(gradation, "The gradation")
    exact = field._graded(g)
    if exact is not None:
        return exact
    if isinstance(field, Minimum):  # grade the closed-form parts exactly and the rest on one grid
        parts = [f._graded(g) for f in field.fields]
        rest = [f for f, q in zip(field.fields, parts) if q is None]
        done = [q for q in parts if q is not None]
        return minimum(*done, graded(minimum(*rest), g, bounds, spacing))
    if bounds is None:
        bounds = getattr(field, "bounds", None)
        if bounds is None:
            raise MeshError(f"graded() needs bounds (lo, hi) to grade {field!r} on a grid.")
        if spacing is None and isinstance(field, BackgroundGrid):
            spacing = float(field.spacing.min())
    return Graded(field, g, bounds, spacing)


# -- local feature size of a planar straight line graph ----------------------------------------


def _pslg(points, segments):
    """Validated (n, 2) float64 points and (s, 2) int64 segments of a planar straight line graph."""
    p = _as_points(points, 2)
    if segments is None:
        s = np.zeros((0, 2), dtype=np.int64)
    else:
        s = np.asarray(segments)
        if s.size == 0:
            s = np.zeros((0, 2), dtype=np.int64)
        if s.ndim != 2 or s.shape[1] != 2 or not np.issubdtype(s.dtype, np.integer):
            raise MeshError("Segments must be an (s, 2) array of integer vertex indices.")
        s = np.ascontiguousarray(s, dtype=np.int64)
    n = len(p)
    if len(s):
        if s.min() < 0 or s.max() >= n:
            raise MeshError(f"A segment refers to a vertex that does not exist (there are {n} vertices).")
        loop = np.flatnonzero(s[:, 0] == s[:, 1])
        if len(loop):
            raise MeshError(f"Segment {loop[0]} joins vertex {s[loop[0], 0]} to itself.")
        key = np.sort(s, axis=1)
        _, first, count = np.unique(key, axis=0, return_index=True, return_counts=True)
        if (count > 1).any():
            j = first[np.argmax(count > 1)]
            raise MeshError(f"Segment {j} ({s[j, 0]}, {s[j, 1]}) is given more than once.")
    return p, s


class _Features:
    """The features of a PSLG (its vertices and segments) in a tree, for nearest non-incident feature queries."""

    def __init__(self, p, s):
        n = len(p)
        self.p, self.s = p, s
        L = np.hypot(*(p[s[:, 1]] - p[s[:, 0]]).T) if len(s) else np.zeros(0)
        span = p.max(axis=0) - p.min(axis=0)
        area = float(span[0] * span[1])
        total = float(L.sum())
        # pieces short enough that a long segment's box does not cover the whole domain
        piece = 2.0 * math.sqrt(area / (n + len(s))) if area > 0 else float(span.max()) / max(n, 1)
        piece = max(piece, total / (4.0 * (n + len(s))), 1e-300)
        k = np.maximum(np.ceil(L / piece).astype(np.int64), 1)
        seg = np.repeat(np.arange(len(s)), k)
        first = np.repeat(np.cumsum(k) - k, k)
        j = np.arange(len(seg)) - first
        t0 = (j / k[seg])[:, None]
        t1 = ((j + 1) / k[seg])[:, None]
        a, b = p[s[seg, 0]], p[s[seg, 1]]
        A = np.concatenate([p, a + t0 * (b - a)])
        B = np.concatenate([p, a + t1 * (b - a)])
        ea = np.concatenate([np.arange(n), s[seg, 0]])
        eb = np.concatenate([np.arange(n), s[seg, 1]])
        ids = np.concatenate([np.arange(n), n + seg])  # feature id: a vertex, or n + segment
        self.tree = _Tree(A, B, np.zeros(len(A)), ea, eb, ids)

    def nearest(self, q, qa, qb):
        """Distance from each q to the nearest feature touching neither vertex qa nor qb, and that feature."""
        return self.tree.query(q, 1.0, 0.0, qa, qb)

    def describe(self, f) -> str:
        n = len(self.p)
        if f < 0:
            return "the features at its own ends"
        if f < n:
            return f"vertex {f} {_fmt(self.p[f])}"
        a, b = self.s[f - n]
        return f"segment {f - n} ({a}, {b})"


def _vertex_lfs(feat: _Features) -> np.ndarray:
    p = feat.p
    n = len(p)
    v = np.arange(n)
    if n < 2:
        raise MeshError("The local feature size needs at least two vertices.")
    lfs, near = feat.nearest(p, v, v)
    zero = np.flatnonzero(lfs <= 0)
    if len(zero):
        i = int(zero[0])
        raise MeshError(
            f"Vertex {i} {_fmt(p[i])} lies on {feat.describe(int(near[i]))}: the local feature size is 0 there."
        )
    return lfs


def local_feature_size(points, segments) -> np.ndarray:
    """Ruppert's local feature size at the vertices of a planar straight line graph, (n,) float64.

    lfs(x) is the radius of the smallest disc centred at x that touches two
    features (vertices, segments) that do not touch each other.  At a vertex v
    that is exactly the distance to the nearest vertex other than v or segment
    not ending at v.  Computed exactly, with a bounding-volume tree over the
    vertices and segment pieces (never all pairs).  A vertex on another
    feature (lfs 0) is a MeshError naming both; segments that cross are not
    detected here.
    """
    p, s = _pslg(points, segments)
    return _vertex_lfs(_Features(p, s))


def _feature_sites(p, s, lfs, feat: _Features, sampling: float):
    """Points along the segments and their exact lfs, bisecting each segment until every piece is shorter than
    ``sampling`` times the lfs at both its ends (so the count grows with the log of a segment's length over
    its ends' lfs, and with its length over the lfs where it runs near another feature)."""
    n = len(p)
    if len(s) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    deg = np.bincount(s.ravel(), minlength=n)
    adj_start = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    adj_seg = np.argsort(s.ravel(), kind="stable") // 2
    adj_seg = np.ascontiguousarray(adj_seg, dtype=np.int64)
    L = np.hypot(*(p[s[:, 1]] - p[s[:, 0]]).T)
    e = np.arange(len(s))
    t0, t1 = np.zeros(len(s)), np.ones(len(s))
    l0, l1 = lfs[s[:, 0]], lfs[s[:, 1]]
    sites, values = [], []
    count = 0
    tiny = 1e-12 * float((p.max(axis=0) - p.min(axis=0)).max())
    for _ in range(64):
        split = (t1 - t0) * L[e] > sampling * np.minimum(l0, l1)
        if not split.any():
            if not sites:
                return np.zeros((0, 2)), np.zeros(0)
            return np.concatenate(sites), np.concatenate(values)
        e, t0, t1, l0, l1 = e[split], t0[split], t1[split], l0[split], l1[split]
        tm = 0.5 * (t0 + t1)
        a, b = s[e, 0], s[e, 1]
        q = np.ascontiguousarray(p[a] + tm[:, None] * (p[b] - p[a]))
        away, near = feat.nearest(q, a, b)
        pair = np.empty(len(q))
        _end_pairs(q, e, p, s, adj_start, adj_seg, pair)
        lq = np.minimum(away, pair)
        if (lq <= tiny).any():  # only segments that cross (or all but touch) come this close
            i = int(np.argmax(lq <= tiny))
            raise MeshError(
                f"Segment {e[i]} meets {feat.describe(int(near[i]))} near {_fmt(q[i])}: segments must not cross."
            )
        sites.append(q)
        values.append(lq)
        count += len(q)
        if count > _MAX_GRID_NODES:
            break
        e = np.concatenate([e, e])
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        l0, l1 = np.concatenate([l0, lq]), np.concatenate([lq, l1])
    raise MeshError("The segments have features too fine to sample (do two of them cross or nearly touch?).")


class FeatureSize(PointSizes):
    """The default size field: the local feature size, scaled and graded.

    h(x) = min_i (factor * lfs(p_i) + g |x - p_i|) over the vertices and points
    p_i sampled along the segments, each with its exact Ruppert lfs (so a
    narrow channel between two long segments is seen along its whole length,
    while a long segment far from others gets only a few samples).  h is
    g-Lipschitz, h(p_i) <= factor * lfs(p_i), and it is evaluated within a
    factor 1 + tolerance (``PointSizes``).  ``lfs`` holds the lfs at the input
    vertices, ``sites`` / ``site_lfs`` every p_i and its lfs.
    """

    def __init__(self, points, segments, gradation=0.3, factor=1.0, *, tolerance=0.02, sampling=0.25):
        p, s = _pslg(points, segments)
        factor = _positive(factor, "The factor")
        sampling = _positive(sampling, "The sampling ratio")
        feat = _Features(p, s)
        self.lfs = _vertex_lfs(feat)
        q, lq = _feature_sites(p, s, self.lfs, feat, sampling)
        self.sites = np.concatenate([p, q])
        self.site_lfs = np.concatenate([self.lfs, lq])
        self.factor = factor
        super().__init__(self.sites, factor * self.site_lfs, gradation, tolerance=tolerance)
        self.dim = 2

    def __repr__(self):
        return (
            f"FeatureSize({len(self.lfs)} vertices, {len(self.sites)} sites, "
            f"gradation={self.gradation:g}, factor={self.factor:g})"
        )


def boundary_size(points, segments, statistic="median") -> float:
    """The median (or mean) length of the segments: the size that keeps the input boundary as it is."""
    p, s = _pslg(points, segments)
    if len(s) == 0:
        raise MeshError("boundary_size needs at least one segment.")
    L = np.hypot(*(p[s[:, 1]] - p[s[:, 0]]).T)
    if statistic == "median":
        return float(np.median(L))
    if statistic == "mean":
        return float(L.mean())
    raise MeshError(f"The statistic is 'median' or 'mean', not {statistic!r}.")


# -- the one entry methods call -------------------------------------------------------------------


def estimate_elements(field, bounds, samples=None) -> float:
    """About how many triangles (2D) or tetrahedra (3D) of the field's size fill the box ``bounds``.

    The integral of 1 / (element area or volume at size h(x)) by the midpoint
    rule on ``samples`` cells per axis (64 in 2D, 24 in 3D): an equilateral
    triangle of edge h has area sqrt(3)/4 h^2, a regular tetrahedron volume
    h^3 / (6 sqrt 2).  Axes of zero extent are dropped (a box that is a line
    holds no elements).
    """
    field = _as_field(field)
    lo, hi = _as_bounds(bounds)
    d = len(lo)
    span = hi - lo
    live = span > 0
    k = int(live.sum())
    if k < 2:
        return 0.0
    if isinstance(field, Uniform):  # the integral is exact: the box's measure over one element's
        return float(_ELEMENTS_PER_CELL[k] * float(np.prod(span[live])) * field.h ** -float(k))
    m = samples or (64 if k == 2 else 24)
    axes = [lo[a] + span[a] * (np.arange(m) + 0.5) / m if live[a] else np.array([lo[a]]) for a in range(d)]
    grid = np.meshgrid(*axes, indexing="ij")
    pts = np.column_stack([g.ravel() for g in grid])
    h = field(pts)
    cell = float(np.prod(span[live])) / m**k
    return float(_ELEMENTS_PER_CELL[k] * cell * np.sum(h**-float(k)))


def default_size(
    points, segments=None, size=None, *, gradation=0.3, hmin=None, hmax=None, max_elements=MAX_ELEMENTS
) -> SizeField:
    """The size field a method uses, from whatever the user gave as ``size``.

    - None: ``FeatureSize(points, segments, gradation)``, the local feature
      size of the input graded by ``gradation`` (planar input only);
    - a number h: ``Uniform(h)``;
    - a function of the points: ``Callable(f)``;
    - a SizeField: itself.

    ``hmin`` / ``hmax`` then bound it (``clamped``), the same for every method.
    A size that is not positive and finite, or one that would need more than
    ``max_elements`` elements over the bounding box of the points (estimated
    by ``estimate_elements``), is a MeshError whose sentence gives the estimate.
    """
    p = _as_points(points, None)
    if len(p) == 0:
        raise MeshError("The domain has no points.")
    if size is None:
        if p.shape[1] == 3 and np.any(p[:, 2] != 0):
            raise MeshError("An automatic size is only available for planar domains: give a size.")
        field = FeatureSize(p[:, :2], segments, gradation)
    elif isinstance(size, SizeField):
        field = size
    elif isinstance(size, (int, float, np.integer, np.floating)) and not isinstance(size, (bool, np.bool_)):
        field = Uniform(_positive(size, "The size"))
    elif callable(size):
        field = Callable(size)
    else:
        raise MeshError(
            f"The size must be None, a number, a SizeField or a function of the points, not {type(size).__name__}."
        )
    field = clamped(field, hmin, hmax)
    lo, hi = p.min(axis=0), p.max(axis=0)
    if field.dim == 2 and len(lo) == 3:
        lo, hi = lo[:2], hi[:2]
    estimate = estimate_elements(field, (lo, hi))
    if estimate > max_elements:
        box = " x ".join(f"{v:g}" for v in (hi - lo) if v > 0)
        what = f"A size of {field.h:g}" if isinstance(field, Uniform) else "This size field"
        raise MeshError(
            f"{what} would need about {estimate:.2g} elements to fill the domain ({box}), "
            f"more than the limit of {max_elements:.0e}: give a larger size."
        )
    return field
