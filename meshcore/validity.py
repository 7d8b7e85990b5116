"""Mesh validity: a report of every defect, with the offending indices, and a classification of the mesh.

``check(mesh)`` returns a ``ValidityReport``; ``classify(mesh)`` a dict.  The checks,
in the lecture's words (docs/validity.md gives the rules and tolerances):

- topological compatibility: facets shared by more than two elements, neighbours
  that see their shared facet in the same orientation, and (when the mesh carries
  classification) boundary facets that lie on no model boundary, boundary cells
  that are no element's side, region interfaces on no model face;
- topological holes: boundary loops (planar: outer, inner, cracks; surfaces: open
  loops), boundary shells, cracks (boundary facets that coincide once coincident
  nodes are merged, or planar loops that enclose no area);
- topological redundancy: duplicate elements, orphan and coincident nodes;
- inverted and degenerate elements, from signed corner measures;
- geometric similarity: pairs of elements whose interiors overlap, found through
  a uniform grid over sub-simplex bounding boxes (``spatial.box_pairs``).

Element ids are global, in the order of ``Mesh.element_blocks()``; node ids index
``mesh.points``; a facet is given by its node list (padded with -1).

Geometry decisions use floating point with one relative tolerance ``tol``
(default 1e-10), each in a small kernel that exact predicates can replace later:
lengths are compared with tol * L, measures with tol * L^d, where L is the
longest edge of the element (or of the two elements being compared).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit

from . import spatial, topology
from .mesh import Mesh

TOL = 1e-10

# A type holds a share of at least DOMINANT of the elements to name a mixed mesh after it.
DOMINANT = 0.75
# Uniform when the 95th / 5th percentile of element size (mean edge length) is at most this.
UNIFORM_RATIO = 2.5
# Anisotropic when the 90th percentile of element stretch is above this.
STRETCH_LIMIT = 3.0

TYPE_NAMES = {
    "vertex": "point",
    "line": "line",
    "triangle": "tri",
    "quad": "quad",
    "polygon": "polygon",
    "tetra": "tet",
    "hexahedron": "hex",
    "wedge": "prism",
    "pyramid": "pyramid",
}

# Corner simplices (local nodes), each positive in a valid element: the sign of the
# Jacobian at that corner.  Triangles and tets are their own single corner.
CORNERS = {
    "triangle": [(0, 1, 2)],
    "tetra": [(0, 1, 2, 3)],
    "hexahedron": [(0, 1, 3, 4), (1, 2, 0, 5), (2, 3, 1, 6), (3, 0, 2, 7),
                   (4, 7, 5, 0), (5, 4, 6, 1), (6, 5, 7, 2), (7, 6, 4, 3)],
    "wedge": [(0, 2, 1, 3), (1, 0, 2, 4), (2, 1, 0, 5), (3, 4, 5, 0), (4, 5, 3, 1), (5, 3, 4, 2)],
    "pyramid": [(0, 1, 3, 4), (1, 2, 0, 4), (2, 3, 1, 4), (3, 0, 2, 4)],
}

# Measure of the type's ideal shape with unit edges (equilateral, square, regular).
IDEAL = {
    "triangle": np.sqrt(3) / 4,
    "quad": 1.0,
    "tetra": 1 / (6 * np.sqrt(2)),
    "hexahedron": 1.0,
    "wedge": np.sqrt(3) / 4,
    "pyramid": 1 / (3 * np.sqrt(2)),
}


def _corners(cell_type: str, k: int) -> list:
    if cell_type in CORNERS:
        return CORNERS[cell_type]
    return [(i, (i + 1) % k, (i - 1) % k) for i in range(k)]  # quad, polygon


def _ideal(cell_type: str, k: int) -> float:
    if cell_type == "polygon":
        return k / (4 * np.tan(np.pi / k))
    return IDEAL[cell_type]


# -- geometric kernels: the only float decisions; each can become an exact predicate ------


@njit(cache=True)
def _max_edge(p):
    m = 0.0
    for i in range(p.shape[0]):
        for j in range(i + 1, p.shape[0]):
            s = 0.0
            for a in range(p.shape[1]):
                s += (p[i, a] - p[j, a]) ** 2
            m = max(m, s)
    return np.sqrt(m)


@njit(cache=True)
def _ccw(t):
    """Make the 3x2 triangle t counterclockwise, in place."""
    o = (t[1, 0] - t[0, 0]) * (t[2, 1] - t[0, 1]) - (t[1, 1] - t[0, 1]) * (t[2, 0] - t[0, 0])
    if o < 0:
        for a in range(2):
            x = t[1, a]
            t[1, a] = t[2, a]
            t[2, a] = x


@njit(cache=True)
def _apart2(p, q, eps):
    """Some edge line of counterclockwise triangle p has all of q outside it or within distance eps."""
    for i in range(3):
        j = (i + 1) % 3
        ex = p[j, 0] - p[i, 0]
        ey = p[j, 1] - p[i, 1]
        lim = eps * np.sqrt(ex * ex + ey * ey)
        apart = True
        for k in range(3):
            if ex * (q[k, 1] - p[i, 1]) - ey * (q[k, 0] - p[i, 0]) > lim:
                apart = False
                break
        if apart:
            return True
    return False


@njit(cache=True)
def _overlap2(p, q, eps):
    """Interiors of triangles p, q (3x2) overlap: no edge line separates them (separating axis theorem).

    Contact within distance eps (a shared edge or vertex) is not overlap.  p and q are made counterclockwise.
    """
    _ccw(p)
    _ccw(q)
    return not (_apart2(p, q, eps) or _apart2(q, p, eps))


@njit(cache=True)
def _cross(u0, u1, u2, v0, v1, v2):
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


@njit(cache=True)
def _interval(T, d, D):
    """Extent, along direction D, of the part of triangle T (3x3) on the plane where the signed distances d vanish."""
    lo = np.inf
    hi = -np.inf
    for i in range(3):
        ti = D[0] * T[i, 0] + D[1] * T[i, 1] + D[2] * T[i, 2]
        if d[i] == 0.0:
            lo = min(lo, ti)
            hi = max(hi, ti)
        j = (i + 1) % 3
        if d[i] * d[j] < 0.0:
            tj = D[0] * T[j, 0] + D[1] * T[j, 1] + D[2] * T[j, 2]
            t = ti + (tj - ti) * d[i] / (d[i] - d[j])
            lo = min(lo, t)
            hi = max(hi, t)
    return lo, hi


@njit(cache=True)
def _plane_distances(T, S, d, eps):
    """d[i] = n_S . (T_i - S_0) with n_S the (unnormalised) normal of S, zero where within distance eps; returns |n_S|."""
    n0, n1, n2 = _cross(S[1, 0] - S[0, 0], S[1, 1] - S[0, 1], S[1, 2] - S[0, 2],
                        S[2, 0] - S[0, 0], S[2, 1] - S[0, 1], S[2, 2] - S[0, 2])
    ln = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    for i in range(3):
        v = n0 * (T[i, 0] - S[0, 0]) + n1 * (T[i, 1] - S[0, 1]) + n2 * (T[i, 2] - S[0, 2])
        d[i] = 0.0 if abs(v) <= eps * ln else v
    return n0, n1, n2, ln


@njit(cache=True)
def _cross3(P, Q, eps, p2, q2, dp, dq):
    """Relative interiors of triangles P, Q (3x3) intersect (by more than distance eps).

    Coplanar triangles are tested in 2D; otherwise each must have vertices strictly
    on both sides of the other's plane and their open segments on the planes'
    common line must overlap (Moller's interval test).
    """
    a0, a1, a2, la = _plane_distances(P, Q, dp, eps)  # a = normal of Q
    b0, b1, b2, lb = _plane_distances(Q, P, dq, eps)  # b = normal of P
    if (dp[0] == 0.0 and dp[1] == 0.0 and dp[2] == 0.0) or (dq[0] == 0.0 and dq[1] == 0.0 and dq[2] == 0.0):
        n0, n1, n2 = (b0, b1, b2) if lb >= la else (a0, a1, a2)
        drop = 0 if abs(n0) >= abs(n1) and abs(n0) >= abs(n2) else (1 if abs(n1) >= abs(n2) else 2)
        u, v = (drop + 1) % 3, (drop + 2) % 3
        for i in range(3):
            p2[i, 0] = P[i, u]
            p2[i, 1] = P[i, v]
            q2[i, 0] = Q[i, u]
            q2[i, 1] = Q[i, v]
        return _overlap2(p2, q2, eps)
    if not (max(dp[0], dp[1], dp[2]) > 0.0 and min(dp[0], dp[1], dp[2]) < 0.0):
        return False
    if not (max(dq[0], dq[1], dq[2]) > 0.0 and min(dq[0], dq[1], dq[2]) < 0.0):
        return False
    D = np.empty(3)
    D[0], D[1], D[2] = _cross(b0, b1, b2, a0, a1, a2)
    lo_p, hi_p = _interval(P, dp, D)
    lo_q, hi_q = _interval(Q, dq, D)
    return min(hi_p, hi_q) - max(lo_p, lo_q) > eps * np.sqrt(D[0] ** 2 + D[1] ** 2 + D[2] ** 2)


@njit(cache=True)
def _apart_along(n0, n1, n2, P, Q, eps):
    """The projections of P and Q on axis n are disjoint or overlap by at most distance eps."""
    lim = eps * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    p_lo, p_hi, q_lo, q_hi = np.inf, -np.inf, np.inf, -np.inf
    for i in range(P.shape[0]):
        t = n0 * P[i, 0] + n1 * P[i, 1] + n2 * P[i, 2]
        p_lo, p_hi = min(p_lo, t), max(p_hi, t)
        t = n0 * Q[i, 0] + n1 * Q[i, 1] + n2 * Q[i, 2]
        q_lo, q_hi = min(q_lo, t), max(q_hi, t)
    return p_hi <= q_lo + lim or q_hi <= p_lo + lim


_TET_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], dtype=np.int64)


@njit(cache=True)
def _overlap_tet(P, Q, eps):
    """Interiors of tetrahedra P, Q (4x3) overlap: no face normal or edge-edge cross product separates them."""
    for t in range(2):
        T = P if t == 0 else Q
        for f in range(4):
            a, b, c = (f + 1) % 4, (f + 2) % 4, (f + 3) % 4
            n0, n1, n2 = _cross(T[b, 0] - T[a, 0], T[b, 1] - T[a, 1], T[b, 2] - T[a, 2],
                                T[c, 0] - T[a, 0], T[c, 1] - T[a, 1], T[c, 2] - T[a, 2])
            if _apart_along(n0, n1, n2, P, Q, eps):
                return False
    for i in range(6):
        u0 = P[_TET_EDGES[i, 1], 0] - P[_TET_EDGES[i, 0], 0]
        u1 = P[_TET_EDGES[i, 1], 1] - P[_TET_EDGES[i, 0], 1]
        u2 = P[_TET_EDGES[i, 1], 2] - P[_TET_EDGES[i, 0], 2]
        lu = u0 * u0 + u1 * u1 + u2 * u2
        for j in range(6):
            v0 = Q[_TET_EDGES[j, 1], 0] - Q[_TET_EDGES[j, 0], 0]
            v1 = Q[_TET_EDGES[j, 1], 1] - Q[_TET_EDGES[j, 0], 1]
            v2 = Q[_TET_EDGES[j, 1], 2] - Q[_TET_EDGES[j, 0], 2]
            n0, n1, n2 = _cross(u0, u1, u2, v0, v1, v2)
            # (nearly) parallel edges give no new axis: the face normals cover them
            if n0 * n0 + n1 * n1 + n2 * n2 <= 1e-16 * lu * (v0 * v0 + v1 * v1 + v2 * v2):
                continue
            if _apart_along(n0, n1, n2, P, Q, eps):
                return False
    return True


@njit(cache=True)
def _pair_hits(X, simp, pairs, tol):
    """For each candidate pair of simplices (rows of simp, node ids into X), do their interiors intersect?

    Triangles in 2D (X is n x 2), triangles in 3D, or tetrahedra (simp is m x 4).
    """
    k = simp.shape[1]
    dim = X.shape[1]
    hit = np.zeros(pairs.shape[0], dtype=np.bool_)
    P = np.empty((k, dim))
    Q = np.empty((k, dim))
    p2 = np.empty((3, 2))
    q2 = np.empty((3, 2))
    dp = np.empty(3)
    dq = np.empty(3)
    for r in range(pairs.shape[0]):
        for i in range(k):
            for a in range(dim):
                P[i, a] = X[simp[pairs[r, 0], i], a]
                Q[i, a] = X[simp[pairs[r, 1], i], a]
        eps = tol * max(_max_edge(P), _max_edge(Q))
        if k == 4:
            hit[r] = _overlap_tet(P, Q, eps)
        elif dim == 2:
            hit[r] = _overlap2(P, Q, eps)
        else:
            hit[r] = _cross3(P, Q, eps, p2, q2, dp, dq)
    return hit


# -- graph kernels ----------------------------------------------------------------------


@njit(cache=True)
def _components(a, b, n):
    """Union-find over n items joined by the pairs (a[i], b[i]); returns each item's root, the least item of its set."""
    root = np.arange(n)
    for i in range(a.shape[0]):
        x = a[i]
        while root[x] != x:
            root[x] = root[root[x]]
            x = root[x]
        y = b[i]
        while root[y] != y:
            root[y] = root[root[y]]
            y = root[y]
        if x < y:
            root[y] = x
        elif y < x:
            root[x] = y
    for i in range(n):
        root[i] = root[root[i]]
    return root


@njit(cache=True)
def _trace(src, dst, n):
    """Chain directed edges head to tail into loops.

    Returns ``order`` (edge ids, chain after chain), ``starts`` (first position of
    each chain, plus the end) and ``closed`` (the chain returns to its first node).
    Chains start preferably at a node with more outgoing than incoming edges, so
    an open chain is found whole.
    """
    m = src.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    indeg = np.zeros(n, dtype=np.int64)
    for e in range(m):
        start[src[e] + 1] += 1
        indeg[dst[e]] += 1
    for v in range(n):
        start[v + 1] += start[v]
    out = np.empty(m, dtype=np.int64)
    ptr = start[:-1].copy()
    for e in range(m):
        out[ptr[src[e]]] = e
        ptr[src[e]] += 1
    ptr = start[:-1].copy()
    used = np.zeros(m, dtype=np.bool_)
    order = np.empty(m, dtype=np.int64)
    starts = np.empty(m + 1, dtype=np.int64)
    closed = np.zeros(m, dtype=np.bool_)
    k = 0
    nc = 0
    for sweep in range(2):
        for e0 in range(m):
            if used[e0] or (sweep == 0 and start[src[e0] + 1] - start[src[e0]] <= indeg[src[e0]]):
                continue
            starts[nc] = k
            used[e0] = True
            order[k] = e0
            k += 1
            v = dst[e0]
            while v != src[e0]:
                e = -1
                while ptr[v] < start[v + 1]:
                    c = out[ptr[v]]
                    ptr[v] += 1
                    if not used[c]:
                        e = c
                        break
                if e < 0:
                    break
                used[e] = True
                order[k] = e
                k += 1
                v = dst[e]
            closed[nc] = v == src[e0]
            nc += 1
    starts[nc] = k
    return order, starts[: nc + 1], closed[:nc]


# -- the report -------------------------------------------------------------------------

# Defect fields, in report order: (field, what an item is, sentence for one, sentence for several).
DEFECTS = (
    ("nonmanifold_facets", "facet", "facet is shared by more than two elements (non-manifold)",
     "facets are shared by more than two elements (non-manifold)"),
    ("misoriented_facets", "facet", "facet is seen in the same orientation by both its elements (inconsistent orientation)",
     "facets are seen in the same orientation by both their elements (inconsistent orientation)"),
    ("hole_facets", "facet", "boundary facet lies where the mesh should have no boundary (a hole or a crack)",
     "boundary facets lie where the mesh should have no boundary (a hole or a crack)"),
    ("orphan_facets", "facet", "boundary cell is no element's side", "boundary cells are no element's side"),
    ("unclassified_facets", "facet", "facet between two regions lies on no model face",
     "facets between two regions lie on no model face"),
    ("duplicate_elements", "pair", "element repeats the nodes of an earlier one (first, copy)",
     "elements repeat the nodes of an earlier one (first, copy)"),
    ("orphan_nodes", "node", "node is used by no element", "nodes are used by no element"),
    ("duplicate_nodes", "pair", "pair of nodes coincides", "pairs of nodes coincide"),
    ("inverted_elements", "element", "element is inverted (negative area, volume or corner Jacobian)",
     "elements are inverted (negative area, volume or corner Jacobian)"),
    ("degenerate_elements", "element", "element is degenerate (zero area or volume)", "elements are degenerate (zero area or volume)"),
    ("intersecting_elements", "pair", "pair of elements overlaps or crosses", "pairs of elements overlap or cross"),
    ("nonmanifold_edges", "pair", "boundary edge of a volume mesh is shared by more than two boundary facets "
     "(elements touching only along it)", "boundary edges of a volume mesh are shared by more than two boundary "
     "facets (elements touching only along them)"),
)
_LABEL = {"facet": ("nodes ", "nodes "), "node": ("node ", "nodes "), "element": ("element ", "elements "), "pair": ("", "")}


def _item_text(row) -> str:
    a = np.atleast_1d(row)
    a = a[a >= 0]
    return str(int(a[0])) if a.size == 1 else "(" + ", ".join(str(int(x)) for x in a) + ")"


def _rows_list(a: np.ndarray) -> list:
    if a.ndim == 1:
        return [int(x) for x in a]
    return [[int(x) for x in r if x >= 0] for r in a]


@dataclass
class ValidityReport:
    """Defects found by ``check``, each an array of offending ids; plus boundary loops and the classification.

    Facet fields are (k, w) node lists padded with -1; ``duplicate_elements`` is
    (k, 2) (first, copy); ``duplicate_nodes`` and ``intersecting_elements`` are
    (k, 2) pairs (i < j); the others are id vectors.  ``boundary_loops`` are node
    cycles (planar and surface meshes) with ``loop_kinds``: outer, inner, crack
    (encloses no area or is a seam of coincident nodes), loop (a closed surface
    boundary) or open (a chain that does not close).
    """

    nonmanifold_facets: np.ndarray
    misoriented_facets: np.ndarray
    hole_facets: np.ndarray
    orphan_facets: np.ndarray
    unclassified_facets: np.ndarray
    duplicate_elements: np.ndarray
    orphan_nodes: np.ndarray
    duplicate_nodes: np.ndarray
    inverted_elements: np.ndarray
    degenerate_elements: np.ndarray
    intersecting_elements: np.ndarray
    nonmanifold_edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    boundary_loops: list = field(default_factory=list)
    loop_kinds: list = field(default_factory=list)
    classification: dict = field(default_factory=dict)
    tol: float = TOL

    @property
    def valid(self) -> bool:
        return not any(len(getattr(self, name)) for name, *_ in DEFECTS)

    def defects(self) -> dict:
        """Non-empty defect fields: name -> array."""
        return {name: getattr(self, name) for name, *_ in DEFECTS if len(getattr(self, name))}

    def bad_nodes(self) -> np.ndarray:
        """Every node some defect names: orphan and coincident nodes, the nodes of bad facets."""
        parts = [self.orphan_nodes.ravel(), self.duplicate_nodes.ravel()]
        parts += [getattr(self, name).ravel() for name, item, *_ in DEFECTS if item == "facet"]
        ids = np.concatenate([np.asarray(p, dtype=np.int64) for p in parts])
        return np.unique(ids[ids >= 0])

    def bad_elements(self, mesh: Mesh) -> np.ndarray:
        """Every element some defect names, including the elements on either side of a bad facet."""
        parts = [self.inverted_elements, self.degenerate_elements, self.intersecting_elements.ravel()]
        if len(self.duplicate_elements):
            parts.append(self.duplicate_elements[:, 1])
        bad = [getattr(self, name) for name, item, *_ in DEFECTS if item == "facet" and len(getattr(self, name))]
        if bad:
            f = topology.facets(mesh)
            width = max(f.nodes.shape[1], max(b.shape[1] for b in bad))
            sides = np.sort(_pad([f.nodes[f.facet]], width), axis=1)
            wanted = np.sort(_pad(bad, width), axis=1)
            inverse, _, _ = topology.group_rows(np.concatenate([wanted, sides]))
            hit = np.isin(inverse[len(wanted):], inverse[: len(wanted)])
            parts.append(f.elem[hit])
        ids = np.concatenate([np.asarray(p, dtype=np.int64).ravel() for p in parts])
        return np.unique(ids[ids >= 0])

    def summary(self, examples: int = 5) -> list:
        """One-line sentences for a user: the verdict, each defect with a few examples, then what the mesh is."""
        c = self.classification
        lines = []
        found = self.defects()
        if not found:
            lines.append("The mesh is valid: no defect found.")
        else:
            kinds = len(found)
            lines.append(f"The mesh is not valid: {kinds} kind{'s' if kinds > 1 else ''} of defect found.")
        for name, item, one, several in DEFECTS:
            a = getattr(self, name)
            if not len(a):
                continue
            shown = ", ".join(_item_text(r) for r in a[:examples])
            more = f" and {len(a) - examples:,} more" if len(a) > examples else ""
            label = _LABEL[item][len(a) > 1]
            lines.append(f"{len(a):,} {one if len(a) == 1 else several}: {label}{shown}{more}.")
        if c:
            lines.extend(_describe(c))
        return lines

    def to_dict(self) -> dict:
        """JSON-ready: validity, each defect as lists (facets without padding), loops and classification."""
        return {
            "valid": self.valid,
            "tol": self.tol,
            "defects": {name: _rows_list(getattr(self, name)) for name, *_ in DEFECTS},
            "boundary_loops": [[int(x) for x in loop] for loop in self.boundary_loops],
            "loop_kinds": list(self.loop_kinds),
            "classification": _jsonable(self.classification),
        }


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _describe(c: dict) -> list:
    """Sentences describing a classification dict."""
    if c["n_elements"] == 0:
        return ["The mesh has no elements."]
    kind = {"planar": "Planar", "surface": "Surface", "volume": "Volume", "curve": "Curve", "points": "Point"}[c["embedding"]]
    name = "" if c["type"] in ("line", "point") else f" {c['type']}"
    types = ", ".join(f"{n:,} {t}" for t, n in c["element_types"].items())
    ne = c["n_elements"]
    lines = [f"{kind}{name} mesh: {ne:,} element{'s' if ne != 1 else ''} ({types}) on {c['n_nodes']:,} nodes."]
    if "structured" in c:
        lines.append(
            f"It is {'structured' if c['structured'] else 'unstructured'}, "
            f"{c['size']} in size (5-95% size ratio {c['size_ratio']:.2g}) and "
            f"{c['shape']} (90% stretch {c['stretch']:.2g})."
        )
    topo = f"{c['components']:,} connected component{'s' if c['components'] != 1 else ''}, Euler characteristic {c['euler_characteristic']}"
    if c.get("genus") is not None:
        topo += f", genus {c['genus']}"
    lines.append(topo + ".")
    if c["embedding"] == "planar":
        lines.append(f"Boundary: {c['outer_loops']} outer loop{'s' if c['outer_loops'] != 1 else ''} and "
                     f"{c['holes']} inner loop{'s' if c['holes'] != 1 else ''} (holes in the domain).")
    elif c["embedding"] == "surface":
        b = c["boundary_loops"]
        lines.append("The surface is closed." if b == 0 else f"The surface is open: {b} boundary loop{'s' if b != 1 else ''}.")
    elif c["embedding"] == "volume":
        s = c["boundary_shells"]
        lines.append(f"Boundary: {s} shell{'s' if s != 1 else ''}.")
    return lines


# -- analysis ---------------------------------------------------------------------------


def _empty_facets() -> topology.Facets:
    z = np.zeros(0, np.int64)
    return topology.Facets(np.zeros((0, 1), np.int64), z, z, np.zeros((0, 2), np.int64), z, z, z, np.zeros(0, np.int8))


def _pad(rows: list, width: int) -> np.ndarray:
    out = [np.hstack([r, np.full((len(r), width - r.shape[1]), -1, np.int64)]) for r in rows]
    return np.concatenate(out) if out else np.zeros((0, width), np.int64)


def _dot3(a, b):
    return np.einsum("...i,...i->...", a, b)


def _triangles(b, first: int, corners: np.ndarray):
    """Triangles covering each 2D element of block b, and their element ids (elements numbered from ``first``).

    A quad is cut on the diagonal 0-2 when both its triangles are positive (corners
    1 and 3, oriented), else on 1-3, so a non-convex quad is cut inside itself.  A
    polygon is fanned from its node 0 (right for convex polygons only).
    """
    data, m, k = b.data, len(b), b.data.shape[1]
    ids = first + np.arange(m)
    if k == 3:
        return data, ids
    if b.type == "quad":
        ok = ((corners[:, 1] > 0) & (corners[:, 3] > 0))[:, None]
        t1 = np.where(ok, data[:, [0, 1, 2]], data[:, [0, 1, 3]])
        t2 = np.where(ok, data[:, [0, 2, 3]], data[:, [1, 2, 3]])
        return np.stack([t1, t2], axis=1).reshape(-1, 3), np.repeat(ids, 2)
    fan = np.array([(0, i, i + 1) for i in range(1, k - 1)])
    return data[:, fan].reshape(-1, 3), np.repeat(ids, len(fan))


def _tetrahedra(b, first: int, centroid: int):
    """Positive tetrahedra covering each cell of block b, and their element ids.

    A tet is itself.  Another cell joins its face triangles to its centroid
    (node ids ``centroid``, ``centroid + 1``, ... for the block's cells); a quad
    face is cut on the diagonal through its least node, so both cells that share
    it cut it alike and their tetrahedra meet face to face even when it is warped.
    """
    data, m = b.data, len(b)
    ids = first + np.arange(m)
    if b.type == "tetra":
        return data, ids
    cen = centroid + np.arange(m)
    parts = []
    for face in topology.LOCAL_FACETS[b.type]:
        fv = data[:, list(face)]
        if len(face) == 4:
            r = np.argmin(fv, axis=1)[:, None]
            fv = np.take_along_axis(fv, (r + np.arange(4)) % 4, axis=1)
            parts += [np.column_stack([fv[:, 0], fv[:, 2], fv[:, 1], cen]), np.column_stack([fv[:, 0], fv[:, 3], fv[:, 2], cen])]
        else:  # an outward face (a, b, c): the tet (a, c, b, centroid) is positive
            parts.append(np.column_stack([fv[:, 0], fv[:, 2], fv[:, 1], cen]))
    return np.stack(parts, axis=1).reshape(-1, 4), np.repeat(ids, len(parts))


class _Analysis:
    """Derived data shared by the checks and the classification, each computed once, on demand."""

    def __init__(self, mesh: Mesh, tol: float):
        self.mesh = mesh
        self.tol = float(tol)
        self.d = mesh.dim
        self.blocks = [mesh.cells[i] for i in mesh.element_blocks()]
        self.offsets = mesh.element_offsets()
        self.n = int(self.offsets[-1])
        width = max((b.data.shape[1] for b in self.blocks), default=1)
        self.conn = _pad([b.data for b in self.blocks], width)  # (n, width) padded with -1
        self.size = np.concatenate([np.full(len(b), b.data.shape[1], np.int64) for b in self.blocks]) if self.blocks else np.zeros(0, np.int64)
        self.region = np.concatenate([b.entity for b in self.blocks]) if self.blocks else np.zeros(0, np.int32)

    # -- redundancy ---------------------------------------------------------------------

    @cached_property
    def used(self) -> np.ndarray:
        used = np.zeros(self.mesh.n_points, dtype=bool)
        used[self.conn[self.conn >= 0]] = True
        return used

    @cached_property
    def duplicate_elements(self) -> np.ndarray:
        """(first, copy) for each element whose node set repeats an earlier element's."""
        if self.n < 2:
            return np.zeros((0, 2), np.int64)
        inverse, first, counts = topology.group_rows(np.sort(self.conn, axis=1))
        copy = np.flatnonzero(first[inverse] != np.arange(self.n))
        return np.column_stack([first[inverse[copy]], copy]).astype(np.int64)

    @cached_property
    def keep(self) -> np.ndarray:
        """Elements the topological and intersection checks see: every element but the later copies."""
        keep = np.ones(self.n, dtype=bool)
        keep[self.duplicate_elements[:, 1]] = False
        return keep

    @cached_property
    def duplicate_nodes(self) -> np.ndarray:
        p = self.mesh.points
        if len(p) < 2:
            return np.zeros((0, 2), np.int64)
        return spatial.close_pairs(p, self.tol * self.diagonal)

    @cached_property
    def node_root(self) -> np.ndarray:
        """Each node's representative once coincident nodes are merged (the least id of its cluster)."""
        dn = self.duplicate_nodes
        return _components(dn[:, 0].copy(), dn[:, 1].copy(), self.mesh.n_points)

    @cached_property
    def diagonal(self) -> float:
        p = self.mesh.points
        return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))) if len(p) else 0.0

    # -- topology -----------------------------------------------------------------------

    @cached_property
    def kept_mesh(self) -> Mesh:
        """The mesh without the later copies of duplicate elements (the mesh itself when there are none)."""
        if self.keep.all():
            return self.mesh
        cells, start = [], 0
        for b in self.mesh.cells:
            if b.dim == self.d and len(b):
                m = self.keep[start:start + len(b)]
                start += len(b)
                b = dataclasses.replace(b, data=b.data[m], entity=b.entity[m])
            cells.append(b)
        return Mesh(self.mesh.points, cells)

    @cached_property
    def facets(self) -> topology.Facets:
        """Facets of the kept elements, with element ids in the global numbering."""
        if self.d < 2 or self.n == 0:  # a curve network may branch: its facet checks are not defects
            return _empty_facets()
        f = topology.facets(self.kept_mesh)
        if self.kept_mesh is self.mesh:
            return f
        kept = np.flatnonzero(self.keep)
        owners = np.where(f.owners >= 0, kept[np.maximum(f.owners, 0)], -1)
        return dataclasses.replace(f, owners=owners, elem=kept[f.elem])

    @cached_property
    def nonmanifold_edges(self) -> np.ndarray:
        """(k, 2) node pairs (i < j): edges of a volume mesh's boundary used by more than two boundary facets.

        The boundary of a set of solids is closed, so each of its edges has an even number of boundary
        facets; more than two means elements meet only along that edge (a bow-tie), and the boundary is no
        surface a solver or a surface tool can take."""
        f = self.facets
        if self.d != 3 or not len(f.count):
            return np.zeros((0, 2), np.int64)
        once = f.count == 1
        B, size = f.nodes[once], f.size[once]
        k = np.arange(B.shape[1])
        live = k[None, :] < size[:, None]
        nxt = np.where(k[None, :] + 1 < size[:, None], k[None, :] + 1, 0)
        a = B[live]
        b = np.take_along_axis(B, nxt, axis=1)[live]
        e = np.column_stack([np.minimum(a, b), np.maximum(a, b)])
        if not len(e):
            return np.zeros((0, 2), np.int64)
        edges, counts = np.unique(e, axis=0, return_counts=True)
        return edges[counts > 2].astype(np.int64)

    @cached_property
    def orientation_sum(self) -> np.ndarray:
        f = self.facets
        return np.bincount(f.facet, weights=f.sign.astype(np.float64), minlength=len(f.count))

    @cached_property
    def boundary_mask(self) -> np.ndarray:
        f = self.facets
        nodes = f.nodes[f.count == 1]
        mask = np.zeros(self.mesh.n_points, dtype=bool)
        mask[nodes[nodes >= 0]] = True
        return mask

    @cached_property
    def model(self):
        """Facets against the classification: (is model facet, its entity id, node lists of orphan cells).

        Model facets are cells of dimension d-1 with an entity id >= 0; all cells of
        dimension d-1 are matched against element sides for ``orphan_facets``.
        """
        f = self.facets
        nf = len(f.count)
        lower = [b for b in self.mesh.cells if b.dim == self.d - 1 and len(b)]
        is_model = np.zeros(nf, dtype=bool)
        entity = np.full(nf, -1, np.int64)
        if not lower or nf == 0:
            return is_model, entity, np.zeros((0, f.nodes.shape[1]), np.int64)
        width = max(f.nodes.shape[1], max(b.data.shape[1] for b in lower))
        cells = _pad([b.data for b in lower], width)
        ents = np.concatenate([b.entity for b in lower]).astype(np.int64)
        keys = np.sort(np.vstack([_pad([f.nodes], width), cells]), axis=1)
        inverse, first, counts = topology.group_rows(keys)
        g_elem, g_cell = inverse[:nf], inverse[nf:]
        has_elem = np.zeros(len(first), dtype=bool)
        has_elem[g_elem] = True
        orphan = cells[~has_elem[g_cell]]
        classified = ents >= 0
        cell_of_group = np.full(len(first), -1, np.int64)
        cell_of_group[g_cell[classified]] = np.flatnonzero(classified)
        c = cell_of_group[g_elem]
        is_model = c >= 0
        entity[is_model] = ents[c[is_model]]
        return is_model, entity, orphan

    @cached_property
    def components(self) -> np.ndarray:
        """Connected component label (least node id) of every node; elements connect through shared nodes."""
        c = self.conn
        a = np.repeat(c[:, 0], c.shape[1])
        b = c.ravel()
        m = b >= 0
        return _components(a[m], b[m], self.mesh.n_points)

    @cached_property
    def n_components(self) -> int:
        return int(np.unique(self.components[self.used]).size)

    # -- geometry -----------------------------------------------------------------------

    @cached_property
    def embedding(self) -> str:
        if self.n == 0:
            return "empty"
        if self.d == 3:
            return "volume"
        if self.d <= 1:
            return "curve" if self.d == 1 else "points"
        return "planar" if self.plane is not None else "surface"

    @cached_property
    def plane(self):
        """(uv coordinates, unit normal) when every element node lies on one plane within tol * diagonal, else None.

        The normal is +z when z is constant; otherwise the least principal axis, with its last nonzero
        component positive.  (u, v, normal) is right-handed, so a positive area in (u, v) is positive about the normal.
        """
        p = self.mesh.points
        q = p[self.used]
        if len(q) == 0:
            return None
        if np.ptp(q[:, 2]) == 0:
            return np.ascontiguousarray(p[:, :2]), np.array([0.0, 0.0, 1.0])
        c = q.mean(axis=0)
        w, v = np.linalg.eigh(np.cov((q - c).T))
        n = v[:, 0]
        if np.abs((q - c) @ n).max() > self.tol * self.diagonal:
            return None
        n = n * np.sign(n[np.flatnonzero(np.abs(n) > 1e-12)[-1]])
        e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        return np.ascontiguousarray(np.column_stack([(p - c) @ e1, (p - c) @ e2])), n

    @cached_property
    def geometry(self) -> dict:
        """Per element: signed ``corners`` (n, most corners; NaN pads), ``measure``, ``longest`` and ``mean_edge`` length.

        Planar corners are areas in the plane's (u, v) frame; surface corners are
        areas projected on the element's own (Newell) normal; volume corners are
        the corner tetrahedra's volumes.  A planar measure is the signed shoelace
        area, a surface measure the Newell area, a volume measure the sum over the
        element's tetrahedra (``tets``, with ``points``, ``tet_parent``).
        """
        mesh, d = self.mesh, self.d
        planar = self.embedding == "planar"
        X = self.plane[0] if planar else mesh.points
        ncorner = max(len(_corners(b.type, b.data.shape[1])) for b in self.blocks)
        corners = np.full((self.n, ncorner), np.nan)
        measure, longest, mean_edge = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)
        for j, b in enumerate(self.blocks):
            data, k = b.data, b.data.shape[1]
            ids = slice(self.offsets[j], self.offsets[j + 1])
            edges = np.array(topology.local_edges(b.type, k))
            ev = mesh.points[data[:, edges[:, 1]]] - mesh.points[data[:, edges[:, 0]]]
            el = np.sqrt(_dot3(ev, ev))
            longest[ids], mean_edge[ids] = el.max(axis=1), el.mean(axis=1)
            cn = np.array(_corners(b.type, k))
            v = [X[data[:, cn[:, i]]] for i in range(cn.shape[1])]
            if d == 3:
                cm = _dot3(np.cross(v[1] - v[0], v[2] - v[0]), v[3] - v[0]) / 6.0
            elif planar:
                u, w = v[1] - v[0], v[2] - v[0]
                cm = 0.5 * (u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0])
                xy = X[data] - X[data[:, :1]]  # about the first vertex: exact far from the origin
                nxt = np.roll(xy, -1, axis=1)
                measure[ids] = 0.5 * (xy[:, :, 0] * nxt[:, :, 1] - nxt[:, :, 0] * xy[:, :, 1]).sum(axis=1)
            else:
                xyz = X[data] - X[data[:, :1]]
                newell = 0.5 * np.cross(xyz, np.roll(xyz, -1, axis=1)).sum(axis=1)
                area = np.sqrt(_dot3(newell, newell))
                unit = newell / np.where(area > 0, area, 1.0)[:, None]
                cm = 0.5 * _dot3(np.cross(v[1] - v[0], v[2] - v[0]), unit[:, None, :])
                measure[ids] = area
            corners[ids, : cm.shape[1]] = cm
        out = {"corners": corners, "measure": measure, "longest": longest, "mean_edge": mean_edge}
        if d == 3:
            parts = []
            centroid = mesh.n_points
            for j, b in enumerate(self.blocks):
                parts.append(_tetrahedra(b, self.offsets[j], centroid))
                centroid += 0 if b.type == "tetra" else len(b)
            extra = [mesh.points[b.data].mean(axis=1) for b in self.blocks if b.type != "tetra"]
            pts = np.vstack([mesh.points] + extra)
            tets = np.concatenate([t for t, _ in parts])
            par = np.concatenate([p for _, p in parts])
            a, b_, c, e = (pts[tets[:, i]] for i in range(4))
            vol = _dot3(np.cross(b_ - a, c - a), e - a) / 6.0
            out.update(measure=np.bincount(par, weights=vol, minlength=self.n), points=pts, tets=tets, tet_parent=par)
        return out

    @cached_property
    def orientation(self) -> int:
        """+1 or -1: the planar mesh's orientation about its normal, by majority of the non-degenerate elements (ties: +1)."""
        if self.embedding != "planar":
            return 1
        g = self.geometry
        meas = g["measure"]
        big = np.abs(meas) > self.tol * g["longest"] ** 2
        return -1 if (meas[big] < 0).sum() > (meas[big] > 0).sum() else 1

    @cached_property
    def corner_status(self):
        """(inverted, degenerate) element masks from the signed corner measures, relative to tol * L^d."""
        if self.d < 2 or self.n == 0:
            z = np.zeros(self.n, dtype=bool)
            return z, z
        g = self.geometry
        c = g["corners"] * self.orientation
        lim = (self.tol * g["longest"] ** self.d)[:, None]
        with np.errstate(invalid="ignore"):  # NaN pads rows of types with fewer corners: compares False
            inverted = (c < -lim).any(axis=1)
            degenerate = ~inverted & (c <= lim).any(axis=1)
        return inverted, degenerate

    @cached_property
    def simplices(self):
        """(coordinates, simplex node ids, parent element) for the intersection test: kept, non-degenerate elements."""
        g = self.geometry
        if self.d == 3:
            X, S, P = g["points"], g["tets"], g["tet_parent"]
        else:
            X = self.plane[0] if self.embedding == "planar" else self.mesh.points
            c = g["corners"] * self.orientation
            parts = [_triangles(b, self.offsets[j], c[self.offsets[j]:self.offsets[j + 1]]) for j, b in enumerate(self.blocks)]
            S = np.concatenate([t for t, _ in parts])
            P = np.concatenate([p for _, p in parts])
        m = (self.keep & ~self.corner_status[1])[P]
        return np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(S[m]), P[m]

    @cached_property
    def intersecting_elements(self) -> np.ndarray:
        if self.d < 2 or self.n < 2:
            return np.zeros((0, 2), np.int64)
        X, S, P = self.simplices
        V = X[S]
        lo, hi = V.min(axis=1), V.max(axis=1)
        found = [np.zeros((0, 2), np.int64)]
        for pairs in spatial.box_pairs(lo, hi, strict=True):
            pa, pb = P[pairs[:, 0]], P[pairs[:, 1]]
            other = pa != pb  # the pieces of one element touch each other by construction
            hit = _pair_hits(X, S, pairs[other], self.tol)
            found.append(np.column_stack([pa[other][hit], pb[other][hit]]))
        return np.unique(np.sort(np.concatenate(found), axis=1), axis=0)

    # -- holes --------------------------------------------------------------------------

    @cached_property
    def loops(self):
        """Boundary loops of a 2D mesh: (list of node cycles, list of kinds, facet ids in cracks)."""
        f = self.facets
        if self.d != 2:
            return [], [], np.zeros(0, np.int64)
        b = np.flatnonzero(f.count == 1)
        src, dst = f.nodes[b, 0].copy(), f.nodes[b, 1].copy()
        order, starts, closed = _trace(src, dst, self.mesh.n_points)
        cycles, kinds = [], []
        planar = self.embedding == "planar"
        crack = []
        if planar:
            uv = self.plane[0]
            loop_of = np.repeat(np.arange(len(closed)), np.diff(starts))
            base = uv[src[order[starts[:-1]]]][loop_of] if len(order) else np.zeros((0, 2))
            u, v = uv[src[order]] - base, uv[dst[order]] - base
            area = 0.5 * np.bincount(loop_of, weights=u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], minlength=len(closed))
            seg = uv[dst[order]] - uv[src[order]]
            perim = np.bincount(loop_of, weights=np.sqrt((seg ** 2).sum(1)), minlength=len(closed))
            area = area * self.orientation
        for i in range(len(closed)):
            e = order[starts[i]:starts[i + 1]]
            nodes = src[e] if closed[i] else np.append(src[e], dst[e[-1]])
            cycles.append(nodes)
            if not closed[i]:
                kinds.append("open")
            elif planar and abs(area[i]) <= self.tol * perim[i] ** 2:
                kinds.append("crack")
                crack.append(b[e])
            elif planar:
                kinds.append("outer" if area[i] > 0 else "inner")
            else:
                kinds.append("loop")
        return cycles, kinds, np.concatenate(crack) if crack else np.zeros(0, np.int64)

    @cached_property
    def seam_facets(self) -> np.ndarray:
        """Boundary facets that coincide with another boundary facet once coincident nodes are merged (a crack)."""
        f = self.facets
        if not len(self.duplicate_nodes):
            return np.zeros(0, np.int64)
        b = np.flatnonzero(f.count == 1)
        rows = f.nodes[b]
        merged = np.sort(np.where(rows >= 0, self.node_root[np.maximum(rows, 0)], -1), axis=1)
        inverse, first, counts = topology.group_rows(merged)
        return b[counts[inverse] > 1]

    @cached_property
    def hole_facets(self) -> np.ndarray:
        """Facet ids that should not be on the boundary: seams, planar cracks, and classified holes.

        With classification, a boundary facet is a hole unless it is a model facet
        whose entity lies on the model boundary (no facet of that entity is shared by two elements).
        """
        f = self.facets
        parts = [self.seam_facets, self.loops[2]]
        is_model, entity, _ = self.model
        if is_model.any():
            ent = entity[is_model]
            interior = np.unique(ent[f.count[is_model] == 2])
            on_boundary = is_model & ~np.isin(entity, interior)
            parts.append(np.flatnonzero((f.count == 1) & ~on_boundary))
        return np.unique(np.concatenate(parts)).astype(np.int64)

    @cached_property
    def unclassified_facets(self) -> np.ndarray:
        f = self.facets
        is_model, _, _ = self.model
        if not is_model.any():
            return np.zeros(0, np.int64)
        two = f.count == 2
        r0 = np.where(two, self.region[np.maximum(f.owners[:, 0], 0)], -1)
        r1 = np.where(two, self.region[np.maximum(f.owners[:, 1], 0)], -1)
        return np.flatnonzero(two & (r0 >= 0) & (r1 >= 0) & (r0 != r1) & ~is_model)

    @cached_property
    def n_shells(self) -> int:
        f = self.facets
        nodes = f.nodes[f.count == 1]
        if not len(nodes):
            return 0
        a = np.repeat(nodes[:, 0], nodes.shape[1])
        b = nodes.ravel()
        m = b >= 0
        root = _components(a[m], b[m], self.mesh.n_points)
        return int(np.unique(root[b[m]]).size)

    # -- classification -----------------------------------------------------------------

    def euler(self) -> int:
        """V - E + F (2D) or V - E + F - C (3D) of the kept elements, over the nodes they use."""
        kept = self.keep
        f = self.facets
        V = int(self.used.sum())
        if self.d == 2:
            return V - len(f.count) + int(kept.sum())
        if self.d == 3:
            return V - len(topology.edges(self.kept_mesh)) + len(f.count) - int(kept.sum())
        if self.d == 1:
            return V - int(kept.sum())
        return V

    def structured(self) -> bool:
        """A logically rectangular I x J quad or I x J x K hex grid: see docs/validity.md."""
        types = {b.type for b in self.blocks}
        if types == {"quad"}:
            d = 2
        elif types == {"hexahedron"}:
            d = 3
        else:
            return False
        if self.n_components != 1 or not self.keep.all():
            return False
        count = np.bincount(self.conn.ravel(), minlength=self.mesh.n_points)[self.used]
        bnd = self.boundary_mask[self.used]
        full = 2 ** d
        if (count[~bnd] != full).any() or not np.isin(count[bnd], [2 ** i for i in range(d)]).all():
            return False
        n = [int((count == 2 ** i).sum()) for i in range(d + 1)]
        if n[0] != full:
            return False
        # corner/edge/face/interior node counts are the elementary symmetric sums of (I-1, J-1[, K-1])
        # (a root of the cubic may be triple, hence inexact: round it and verify in integers)
        sums = [n[1] / 2, n[2]] if d == 2 else [n[1] / 4, n[2] / 2, n[3]]
        x = np.rint(np.roots([1.0] + [(-1) ** (i + 1) * v for i, v in enumerate(sums)]).real).astype(np.int64)
        elementary = [int(sum(np.prod(c) for c in itertools.combinations(x.tolist(), r))) for r in range(1, d + 1)]
        return (x >= 0).all() and elementary == sums and int(np.prod(x + 1)) == self.n

    def classify(self) -> dict:
        types = {}
        for b in self.blocks:
            types[b.type] = types.get(b.type, 0) + len(b)
        c = {
            "dimension": self.d,
            "embedding": self.embedding if self.n else "points",
            "element_types": types,
            "type": _type_name(types),
            "n_elements": self.n,
            "n_nodes": int(self.used.sum()),
        }
        if self.n == 0:
            return c
        c["components"] = self.n_components
        c["euler_characteristic"] = self.euler()
        if self.d >= 2:
            g = self.geometry
            inverted, degenerate = self.corner_status
            ok = self.keep & ~degenerate & ~inverted
            h = g["mean_edge"][ok]
            ratio = float(np.percentile(h, 95) / np.percentile(h, 5)) if len(h) else 1.0
            ideal = np.concatenate([np.full(len(b), _ideal(b.type, b.data.shape[1])) for b in self.blocks])
            stretch = g["longest"][ok] / (np.abs(g["measure"][ok]) / ideal[ok]) ** (1.0 / self.d)
            s90 = float(np.percentile(stretch, 90)) if len(stretch) else 1.0
            c.update(
                measure=float(np.abs(g["measure"][self.keep]).sum()),
                structured=self.structured(),
                size="uniform" if ratio <= UNIFORM_RATIO else "graded",
                size_ratio=ratio,
                shape="isotropic" if s90 <= STRETCH_LIMIT else "anisotropic",
                stretch=s90,
            )
        if self.embedding == "planar":
            kinds = self.loops[1]
            c["normal"] = (self.plane[1] * self.orientation).tolist()
            c["outer_loops"] = kinds.count("outer")
            c["holes"] = kinds.count("inner")
        elif self.embedding == "surface":
            kinds = self.loops[1]
            c["boundary_loops"] = len(kinds)
            f = self.facets
            manifold = not (f.count > 2).any() and "open" not in kinds
            orientable = not ((f.count == 2) & (self.orientation_sum != 0)).any()
            genus2 = 2 * c["components"] - c["euler_characteristic"] - len(kinds)
            c["genus"] = genus2 // 2 if manifold and orientable and genus2 >= 0 and genus2 % 2 == 0 else None
        elif self.embedding == "volume":
            c["boundary_shells"] = self.n_shells
        return c


def _type_name(types: dict) -> str:
    total = sum(types.values())
    if not total:
        return "empty"
    if len(types) == 1:
        return TYPE_NAMES[next(iter(types))]
    name, n = max(types.items(), key=lambda kv: kv[1])
    return f"{TYPE_NAMES[name]}-dominant" if n >= DOMINANT * total else "mixed"


# -- entry points -----------------------------------------------------------------------


def check(mesh: Mesh, tol: float = TOL, classify: bool = True) -> ValidityReport:
    """Every validity check of the module docstring; ``tol`` is the relative tolerance of docs/validity.md.
    ``classify=False`` leaves ``classification`` empty (the defects are the same; a caller that only needs the
    verdict skips the size and shape statistics)."""
    a = _Analysis(mesh, tol)
    f = a.facets
    inverted, degenerate = a.corner_status
    cycles, kinds, _ = a.loops
    _, _, orphan_cells = a.model
    return ValidityReport(
        nonmanifold_facets=f.nodes[f.count > 2],
        misoriented_facets=f.nodes[(f.count == 2) & (a.orientation_sum != 0)],
        hole_facets=f.nodes[a.hole_facets],
        orphan_facets=orphan_cells,
        unclassified_facets=f.nodes[a.unclassified_facets],
        duplicate_elements=a.duplicate_elements,
        orphan_nodes=np.flatnonzero(~a.used).astype(np.int64),
        duplicate_nodes=a.duplicate_nodes,
        inverted_elements=np.flatnonzero(inverted).astype(np.int64),
        degenerate_elements=np.flatnonzero(degenerate).astype(np.int64),
        intersecting_elements=a.intersecting_elements,
        nonmanifold_edges=a.nonmanifold_edges,
        boundary_loops=cycles,
        loop_kinds=kinds,
        classification=a.classify() if classify else {},
        tol=a.tol,
    )


def classify(mesh: Mesh, tol: float = TOL) -> dict:
    """Dimension, embedding, element types, structured, uniform/graded, isotropic/anisotropic, and topology counts."""
    return _Analysis(mesh, tol).classify()
