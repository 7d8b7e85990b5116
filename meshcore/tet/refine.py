"""Delaunay refinement of a recovered tetrahedralisation (Shewchuk's 3D Delaunay refinement).

    refine(conf, radius_edge=1.4, size=None, progress=None) -> RefineStats

A tetrahedron of the material is bad when its radius-edge ratio R / l_min
(circumradius over shortest edge) exceeds the bound B, or when it is too
large: its circumradius exceeds that of the regular tetrahedron of edge h,
h sqrt(6) / 4 (h a number, or a callable h(points) evaluated at the
centroids).  Rounds, worst ratio first:

- the circumcentre of each bad tetrahedron is inserted by protected
  Bowyer-Watson into the constrained Delaunay tetrahedralisation
  (``tet.insertion``, CONSTRAINED): the cavity grows from the tetrahedron
  itself and stops at the recovered faces, so cavities never cross a
  boundary facet and every accepted circumcentre lies in the tetrahedron's
  own region; the point is refused when it lies beyond a recovered face of
  its cavity or encroaches a subfacet or subsegment on its border (inside
  its equatorial or diametral ball);
- each refused point's subfacet is split instead: at its circumcentre, or,
  when that lies in the diametral ball of a subsegment of its input
  triangle (or outside the triangle), that subsegment is split (Shewchuk's
  rule, ``Conforming.facet_splits``); the split points are inserted through
  their own facets' faces only (``Tetrahedralisation.insert_surface``), the
  boundary checked again (a split point may encroach other subfacets, which
  are then split the same way) and the regions flooded again;
- except next to small input angles.  A tetrahedron refused for its ratio
  (not for the size field) splits no subsegment with an end at an acute
  input vertex (``Conforming.acute``: two ridge subsegments of one input
  triangle meet there below 60 degrees, TetGen's rule): a split there would
  rebuild the same small angle at half the size, forever.  Nor does one
  split the face or side at its apex z when its shortest edge joins points
  on two input edges meeting at z below 90 degrees (z's concentric shells);
  nor a piece whose radius is below ``MIN_PIECE`` times its input triangle's
  shortest edge (at a sharp vertex the same tetrahedra come back at every
  scale).  Such tetrahedra stay, counted in ``above_bound``; a tetrahedron
  too large for the size field splits its piece at any scale.

Exact ``orient3d``/``insphere`` decide every cavity; circumcentres are
floating point.  The mesh is the Delaunay tetrahedralisation of all its
points when refinement starts and constrained Delaunay after (locally
Delaunay across every face that is not recovered; in a convex solid that is
Delaunay).  Shewchuk proves termination for B >= 2 and input angles
of at least 90 degrees; below that (the default 1.4 is TetGen's usual -q)
refinement is capped by ``max_rounds`` and ``max_points``: past the rounds it
stops and the report counts the tetrahedra still above the bound (next to
small input angles); past the points it is a MeshError.  B below 1 is
refused (no tetrahedron of a point set reaches it near a boundary, so the
refinement could not stop).  With keep_surface no surface point is added: a
refused circumcentre is dropped and its tetrahedron may stay bad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import MeshError
from .insertion import CONSTRAINED, circumsphere_terms
from .recover import ON_EDGE, VERTEX, _circumcentre3, unique_rows

STALL_ROUNDS = 3  # keep_surface: rounds without fewer bad tetrahedra before refinement stops
MIN_PIECE = 1.0 / 16.0  # no split for a tetrahedron's ratio makes a piece below this times its triangle's shortest edge
SPLIT_FRACTION = 0.5  # a refused circumcentre splits its subfacet when that is at least this times its l_min
REGULAR_RADIUS = math.sqrt(6.0) / 4.0  # circumradius of the regular tetrahedron of unit edge


@dataclass
class RefineStats:
    rounds: int = 0
    interior_points: int = 0
    refused: int = 0
    subfacet_splits: int = 0
    above_bound: int = 0
    too_large: int = 0
    kept_for_boundary: int = 0  # refused circumcentres whose subfacet was too small to split
    kept_for_angle: int = 0  # refused circumcentres not split for at a small input angle
    log: list = None  # per round: (candidates, inserted, refused, surface points added)


@njit(cache=True, nogil=True, error_model="numpy")
def _tet_measures(P, T):
    k = T.shape[0]
    o = np.empty((k, 3))
    R = np.empty(k)
    lmin = np.empty(k)
    for j in range(k):
        a, b, c, d = T[j, 0], T[j, 1], T[j, 2], T[j, 3]
        x, y, z, det, e2 = circumsphere_terms(P, a, b, c, d)
        ox, oy, oz = x / det, y / det, z / det
        o[j, 0], o[j, 1], o[j, 2] = P[a, 0] + ox, P[a, 1] + oy, P[a, 2] + oz
        R[j] = np.sqrt(ox * ox + oy * oy + oz * oz)
        lmin[j] = np.sqrt(e2)
    return o, R, lmin


def tet_measures(P, T):
    """(circumcentres (m, 3), circumradii, shortest edges) of tetrahedra T of points P, in floating point
    (``tet.insertion.circumsphere_terms``)."""
    return _tet_measures(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(T, dtype=np.int64))


@njit(cache=True, nogil=True, error_model="numpy")
def _material_measures(P, tet, region, nt, inf):
    """Slots, circumradii and shortest edges of the live material tetrahedra (region > 0), in one pass over the
    flat arrays (``_tet_measures``' formulas; a tetrahedron flat in floating point gets an infinite or NaN
    radius, as there: its circumcentre is then never inserted)."""
    k = 0
    for t in range(nt):
        if tet[4 * t] >= 0 and region[t] > 0:
            k += 1
    slots = np.empty(k, dtype=np.int64)
    R = np.empty(k)
    lmin = np.empty(k)
    k = 0
    for t in range(nt):
        if tet[4 * t] < 0 or region[t] <= 0:
            continue
        a, b, c, d = tet[4 * t], tet[4 * t + 1], tet[4 * t + 2], tet[4 * t + 3]
        if a == inf or b == inf or c == inf or d == inf:
            continue
        x, y, z, det, e2 = circumsphere_terms(P, a, b, c, d)
        ox, oy, oz = x / det, y / det, z / det
        slots[k] = t
        R[k] = np.sqrt(ox * ox + oy * oy + oz * oz)
        lmin[k] = np.sqrt(e2)
        k += 1
    return slots[:k], R[:k], lmin[:k]


@njit(cache=True, nogil=True, error_model="numpy")
def _bad_material(P, tet, region, nt, inf, B, rlim):
    """``bad_tetrahedra`` for a constant radius bound rlim (inf without a size): rows (slot, four vertices) of the
    live material tetrahedra with R / l_min > B or R > rlim, in slot order, their ratios, and the counts above
    the ratio bound and above rlim (``_material_measures``' formulas and comparisons, one pass)."""
    slots, R, lmin = _material_measures(P, tet, region, nt, inf)
    k = 0
    above = 0
    big = 0
    for j in range(slots.shape[0]):
        r = R[j] / lmin[j]
        a, b = r > B, R[j] > rlim
        above += a
        big += b
        if a or b:
            k += 1
    rows = np.empty((k, 5), dtype=np.int64)
    ratio = np.empty(k)
    k = 0
    for j in range(slots.shape[0]):
        r = R[j] / lmin[j]
        if r > B or R[j] > rlim:
            t = slots[j]
            rows[k, 0] = t
            for i in range(4):
                rows[k, 1 + i] = tet[4 * t + i]
            ratio[k] = r
            k += 1
    return rows, ratio, above, big


def _radius_limit(size, centres):
    if size is None:
        return np.full(len(centres), np.inf)
    if callable(size):
        h = np.asarray(size(centres), dtype=np.float64).reshape(-1)
        if len(h) != len(centres):
            raise MeshError("The size callable must return one size per point.")
    else:
        h = np.full(len(centres), float(size))
    if not (np.isfinite(h).all() and (h > 0).all()):
        raise MeshError("Sizes must be positive finite numbers.")
    return h * REGULAR_RADIUS


@njit(cache=True, nogil=True)
def _on_edge_at(x, z, kind, ident, E, ekeys, base, vertex, on_edge):
    """x lies on an input edge that ends at input vertex z: x is the edge's other end, or a point on it."""
    if kind[x] == on_edge:
        return E[ident[x], 0] == z or E[ident[x], 1] == z
    if kind[x] == vertex and x != z:
        key = np.int64(min(x, z)) * base + np.int64(max(x, z))
        pos = np.searchsorted(ekeys, key)
        return pos < ekeys.shape[0] and ekeys[pos] == key
    return False


@njit(cache=True, nogil=True)
def _apices(P, T, E, ekeys, kind, ident, vertex, on_edge):
    """``small_angle_apices`` of each tetrahedron, its shortest edge (u, v) being the first shortest of the pairs
    01 02 03 12 13 23."""
    m = T.shape[0]
    base = np.int64(kind.shape[0] + 1)
    z = np.full(m, -1, dtype=np.int64)
    for t in range(m):
        best = np.inf
        u = v = -1
        for i in range(4):
            for j in range(i + 1, 4):
                x, y = T[t, i], T[t, j]
                d2 = (P[x, 0] - P[y, 0]) ** 2 + (P[x, 1] - P[y, 1]) ** 2 + (P[x, 2] - P[y, 2]) ** 2
                if d2 < best or u < 0:
                    best, u, v = d2, x, y
        if kind[u] == on_edge and kind[v] == on_edge and ident[u] == ident[v]:
            continue  # both on one input edge
        # the apex: an end of u's or v's input edge, or another vertex of the tetrahedron
        cands = (T[t, 0], T[t, 1], T[t, 2], T[t, 3], E[max(ident[u], 0), 0], E[max(ident[u], 0), 1],
                 E[max(ident[v], 0), 0], E[max(ident[v], 0), 1])
        for i in range(8):
            if i >= 4 and kind[(u, u, v, v)[i - 4]] != on_edge:
                continue
            w = cands[i]
            if w == u or w == v or kind[w] != vertex:
                continue
            if not (_on_edge_at(u, w, kind, ident, E, ekeys, base, vertex, on_edge)
                    and _on_edge_at(v, w, kind, ident, E, ekeys, base, vertex, on_edge)):
                continue
            dot = 0.0
            for q in range(3):
                dot += (P[u, q] - P[w, q]) * (P[v, q] - P[w, q])
            if dot > 0.0:  # the input angle at w is below 90 degrees
                z[t] = w
                break
    return z


def small_angle_apices(conf, T):
    """For tetrahedra T (m, 4): the input vertex z where two input edges meet below 90 degrees that the
    tetrahedron's shortest edge (u, v) joins (u and v each a point on one of them, or its far end); z is a
    vertex of the tetrahedron or an end of u's or v's input edge; -1 where there is none."""
    conf._label(np.zeros(0, dtype=np.int64), 0, 0)  # labels for the interior points too (kind -1)
    base = np.int64(len(conf.kind) + 1)
    ekeys = np.sort(conf.E[:, 0].astype(np.int64) * base + conf.E[:, 1])
    return _apices(conf.tz.P, np.ascontiguousarray(T, dtype=np.int64), conf.E, ekeys, conf.kind, conf.ident, VERTEX,
                   ON_EDGE)


def _trapped(refused, z):
    """Refusing pieces (rows a, b, c, facet; c = -1 for a subsegment a-b) at their tetrahedron's small-angle
    apex z: a face or a subsegment with z as a corner."""
    return (z >= 0) & ((refused[:, 0] == z) | (refused[:, 1] == z) | (refused[:, 2] == z))


def check_bound(radius_edge: float) -> float:
    B = float(radius_edge)
    if not (np.isfinite(B) and B >= 1.0):
        raise MeshError(f"The radius-edge bound must be at least 1 (given {radius_edge}): below 1 Delaunay "
                        "refinement cannot terminate.")
    return B


def bad_tetrahedra(conf, radius_edge, size):
    """Candidates (k, 5): slot and vertices of the material tetrahedra above the bound or the size, worst
    ratio first; and the counts (above the ratio bound, too large)."""
    tz = conf.tz
    if not callable(size):  # a constant bound: the kernel keeps only the bad ones
        rlim = np.inf if size is None else _radius_limit(size, np.zeros((1, 3)))[0]
        rows, ratio, above, big = _bad_material(tz.P, tz.tet, tz.region, tz.ctr[0], tz.inf, radius_edge, rlim)
        return rows[np.argsort(-ratio, kind="stable")], above, big
    slots, R, lmin = _material_measures(tz.P, tz.tet, tz.region, tz.ctr[0], tz.inf)
    if not len(slots):
        return np.zeros((0, 5), dtype=np.int64), 0, 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = R / lmin
    if size is None:
        big = np.zeros(len(R), dtype=np.bool_)
    elif callable(size):  # the size at the centroid: always inside
        big = R > _radius_limit(size, tz.P[tz.tet.reshape(-1, 4)[slots]].mean(axis=1))
    else:
        big = R > _radius_limit(size, np.zeros((1, 3)))[0]
    bad = (ratio > radius_edge) | big
    idx = np.flatnonzero(bad)
    idx = idx[np.argsort(-ratio[idx], kind="stable")]
    cand = np.column_stack([slots[idx], tz.tet.reshape(-1, 4)[slots[idx]]])
    return cand, int(np.count_nonzero(ratio > radius_edge)), int(np.count_nonzero(big))


def refine(conf, radius_edge: float = 1.4, size=None, progress=None, max_rounds: int = 100,
           max_points: int = 5_000_000, gabriel: bool = False) -> RefineStats:
    """Refine ``conf`` (a recovered, classified ``tet.recover.Conforming``) in place; see the module docstring.
    ``gabriel``: before each round also split every boundary piece a surface vertex encroaches
    (``Conforming.unencroach``): a finer surface and better angles next to it, for more tetrahedra and time."""
    B = check_bound(radius_edge)
    st = RefineStats(log=[])
    if not conf.keep_surface:
        # from here on the mesh is constrained Delaunay: cavities stop at the recovered faces
        conf.tz.walls = CONSTRAINED
    best_bad, last_bad, stall = np.inf, np.inf, 0
    for rnd in range(max_rounds):
        split = 0
        if gabriel and not conf.keep_surface:
            split = conf.unencroach()
            st.subfacet_splits += split
            if split:
                conf.classify()
        cand, st.above_bound, st.too_large = bad_tetrahedra(conf, B, size)
        if progress is not None:
            progress.update("refinement", min(0.99, rnd / 30))
        if not len(cand):
            return st  # the scan just made counts what is left
        st.rounds += 1
        done, refused, lmin, which = conf.tz.insert_centres(cand, conf.segment_keys())
        st.interior_points += done
        st.refused += len(refused)
        if len(refused) and not conf.keep_surface:
            # split a subfacet for a refused tetrahedron only when that makes no edge shorter than the
            # tetrahedron's own shortest: below B = 2 the splits could otherwise chase each other
            P = conf.tz.P
            seg = refused[:, 2] < 0
            r = np.where(seg, 0.5 * np.linalg.norm(P[refused[:, 1]] - P[refused[:, 0]], axis=1), np.linalg.norm(
                _circumcentre3(P[refused[:, 0]], P[refused[:, 1]], P[np.where(seg, refused[:, 0], refused[:, 2])])
                - P[refused[:, 0]], axis=1))
            keep = r >= SPLIT_FRACTION * lmin
            st.kept_for_boundary += int(np.count_nonzero(~keep))
            # a small input angle's trap: a tetrahedron whose shortest edge spans an input angle below 90 degrees
            # at z, refused by a piece with z as a corner, would split it at its circumcentre, which lies in the
            # diametral balls of z's subsegments, so those are split at the next concentric shell and the same
            # piece comes back at half the size, round after round; a tetrahedron too large for the size field
            # is split all the same (the size ends that chain)
            T = cand[which, 1:]
            z = small_angle_apices(conf, T)
            _, R, _ = tet_measures(P, T)
            big = R > _radius_limit(size, P[T].mean(axis=1))
            trap = keep & ~big & _trapped(refused, z)
            # a sharp vertex (a spike whose faces meet at 18-30 degrees) has traps no local rule names: its
            # tetrahedra span several edges at one shell and are bad at every scale, so splits for their ratio
            # stop at a floor, a fraction of the input triangle's shortest edge (the meshes without small
            # angles split no piece below 0.09 of it); else they go on until a split point rounds onto a point
            trap |= keep & ~big & (r < MIN_PIECE * conf.facet_len_min[refused[:, 3]])
            st.kept_for_angle += int(np.count_nonzero(trap))
            big = big[keep & ~trap]
            refused = refused[keep & ~trap]
        if len(refused) and not conf.keep_surface:
            seg = refused[:, 2] < 0
            ends = np.sort(refused[:, :2], axis=1)
            faces = np.column_stack([refused[:, 3], np.sort(refused[:, :3], axis=1)])
            faces[seg] = np.column_stack([np.full(seg.sum(), -1), ends[seg], np.full(seg.sum(), -1)])
            # a tetrahedron refused for its ratio splits no subsegment at an acute input vertex; one too large
            # for the size field splits whatever it must
            faces, _, inv = unique_rows(faces)
            big_f = np.zeros(len(faces), dtype=np.bool_)
            big_f[inv[big]] = True
            new, spared = conf.split_faces(faces, spare=~big_f)
            st.kept_for_angle += spared
            split += len(new)
            st.subfacet_splits += len(new)
            conf.insert(new)
            conf.recover()
            conf.classify()
        st.log.append((len(cand), done, len(refused), split))
        if conf.tz.n > max_points:
            raise MeshError(f"Delaunay refinement passed {max_points:,} points; the bounds ask for too fine a mesh "
                            "(or small input angles keep it splitting).")
        if conf.keep_surface and not st.too_large:
            # no termination proof holds next to a kept surface (points are refused, not split for): once no
            # tetrahedron is too large, stop when those above the ratio bound have not become fewer for
            # STALL_ROUNDS rounds (they can cascade against the fixed surface triangles)
            best_bad = min(best_bad, st.above_bound)
            stall = 0 if st.above_bound <= best_bad and st.above_bound < last_bad else stall + 1
            last_bad = st.above_bound
            if stall >= STALL_ROUNDS:
                break
        if done == 0 and split == 0:
            break
    cand, st.above_bound, st.too_large = bad_tetrahedra(conf, B, size)
    return st
