"""Planar domains: a planar straight-line graph (PSLG) with holes, regions and markers.

A ``PlanarDomain`` is what the planar meshers take (Triangle's ``.poly`` model,
``meshcore.poly`` reads and writes it):

- ``points``, (n, 2) float64: every vertex of the graph, and free points the
  mesh must also contain;
- ``segments``, (s, 2) int64 point indices: edges the mesh must contain (split
  where they cross or pass through a vertex); closed chains of them bound the
  domain, its holes and its regions;
- ``segment_markers``, (s,) int32: the model-edge id of each segment, which
  becomes the entity id of its mesh lines (boundary conditions follow it).
  When not given, each model edge (a maximal chain of segments between
  junctions, where other than two segments meet, or a whole closed loop) gets
  its own id, numbered from 1 in segment order;
- ``holes``, (h, 2) float64 seed points: the part of the plane reachable from a
  seed without crossing a segment is removed (as in Triangle);
- ``regions``, (r, 4) float64 rows (x, y, attribute, max_area): the part
  reachable from (x, y) without crossing a segment gets the attribute (later
  rows win where they overlap), and, for refinement, an area bound; max_area
  <= 0 means none;
- ``point_markers``, (n,) int32 or None: Triangle's vertex markers, carried
  through ``.poly`` files.

Everything outside the outermost closed boundary is removed too: the domain is
what the segments enclose.  Construction validates the data and raises
``MeshError`` with a sentence naming the offending item (NaN coordinates,
segments referring to missing points, zero-length segments, segments that
enclose nothing).

``from_loops(loops, holes=None)`` builds a domain from closed polylines and,
unless hole seeds are given, finds the holes by nesting: a loop inside an odd
number of other loops bounds a hole, and a seed point is placed inside it
(and outside the loops nested in it).  Nesting and seed placement use floating
point point-in-polygon tests on loops that neither cross nor touch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import MeshError


def _as_array(a, dtype, width, what):
    """a as a C-contiguous (k, width) (or (k,) when width is None) array of dtype; None -> empty."""
    if a is None:
        a = np.zeros((0,) if width is None else (0, width), dtype=dtype)
    a = np.asarray(a)
    if a.size == 0:
        a = a.reshape((0,) if width is None else (0, width))
    if width is None:
        if a.ndim != 1:
            raise MeshError(f"The {what} must be a one-dimensional array.")
    elif a.ndim != 2 or a.shape[1] != width:
        raise MeshError(f"The {what} must be a (k, {width}) array, not one of shape {a.shape}.")
    if np.issubdtype(dtype, np.integer) and a.size:
        if not np.issubdtype(a.dtype, np.integer):
            if not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
                raise MeshError(f"The {what} must hold whole numbers.")
    return np.ascontiguousarray(a, dtype=dtype)


@dataclass
class PlanarDomain:
    """A planar straight-line graph with holes, regions and markers; see the module docstring."""

    points: np.ndarray
    segments: np.ndarray = None
    segment_markers: np.ndarray = None
    holes: np.ndarray = None
    regions: np.ndarray = None
    point_markers: np.ndarray = None

    def __post_init__(self):
        self.points = _as_array(self.points, np.float64, 2, "domain's points (x, y)")
        self.segments = _as_array(self.segments, np.int64, 2, "segments (pairs of point indices)")
        self.holes = _as_array(self.holes, np.float64, 2, "hole seed points (x, y)")
        regions = self.regions
        if regions is not None and np.asarray(regions).ndim == 2 and np.asarray(regions).shape[1] == 3:
            regions = np.column_stack([regions, np.zeros(len(regions))])  # no area bound
        self.regions = _as_array(regions, np.float64, 4, "regions (x, y, attribute, max_area)")
        self.validate_graph()
        if self.segment_markers is None:
            self.segment_markers = model_edges(self.points, self.segments)
        self.segment_markers = _as_array(self.segment_markers, np.int32, None, "segment markers")
        if self.point_markers is not None:
            self.point_markers = _as_array(self.point_markers, np.int32, None, "point markers")
        self._validate_rest()

    # -- validation --------------------------------------------------------------------

    def validate_graph(self) -> None:
        """Coordinates finite, segments referring to existing points, no zero-length segment."""
        p, s = self.points, self.segments
        bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
        if len(bad):
            raise MeshError(f"Point {bad[0]} has a NaN or infinite coordinate ({p[bad[0], 0]}, {p[bad[0], 1]}); "
                            "every coordinate must be a finite number.")
        if len(s):
            out = np.flatnonzero((s < 0).any(axis=1) | (s >= len(p)).any(axis=1))
            if len(out):
                i = out[0]
                j = s[i, 0] if not 0 <= s[i, 0] < len(p) else s[i, 1]
                raise MeshError(f"Segment {i} refers to point {j}, but the domain has {len(p)} points "
                                f"(indices 0 to {len(p) - 1}).")
            zero = np.flatnonzero((p[s[:, 0]] == p[s[:, 1]]).all(axis=1))
            if len(zero):
                i = zero[0]
                a, b = s[i]
                where = (f"both ends are point {a}" if a == b
                         else f"points {a} and {b} coincide at ({p[a, 0]}, {p[a, 1]})")
                raise MeshError(f"Segment {i} has zero length: {where}.")

    def validate(self) -> None:
        """Every check of ``validate_graph`` plus: seeds finite, markers matching, something enclosed."""
        self.validate_graph()
        self._validate_rest()

    def _validate_rest(self) -> None:
        p, s = self.points, self.segments
        if len(self.segment_markers) != len(s):
            raise MeshError(f"There are {len(self.segment_markers)} segment markers for {len(s)} segments.")
        if self.point_markers is not None and len(self.point_markers) != len(p):
            raise MeshError(f"There are {len(self.point_markers)} point markers for {len(p)} points.")
        for name, a in (("hole", self.holes), ("region", self.regions)):
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            if len(bad):
                raise MeshError(f"The {name} seed {bad[0]} has a NaN or infinite value; give finite numbers.")
        if len(s) == 0:
            raise MeshError("The domain has no segments, so it encloses no area; give its boundary as closed "
                            "loops of segments.")
        if not self.has_cycle():
            raise MeshError("The segments form no closed loop (only open chains), so the domain encloses no "
                            "area to mesh; close the boundary.")

    # -- graph helpers -----------------------------------------------------------------

    def _graph(self):
        """(vertex id of each point, coincident points merged; unique undirected edges as vertex pairs)."""
        vid = vertex_ids(self.points)
        e = np.sort(vid[self.segments], axis=1)
        if len(e):
            key = np.unique(e[:, 0] * (vid.max() + 1) + e[:, 1])
            e = np.column_stack([key // (vid.max() + 1), key % (vid.max() + 1)])
        return vid, e

    def has_cycle(self) -> bool:
        """Does the segment graph contain a closed chain (E > V - C over the vertices segments touch)?"""
        from .validity import _components

        vid, e = self._graph()
        if len(e) < 3:
            return False
        m = vid.max() + 1
        touched = np.zeros(m, dtype=bool)
        touched[e.ravel()] = True
        root = _components(e[:, 0].copy(), e[:, 1].copy(), m)
        components = np.count_nonzero(touched & (root == np.arange(m)))
        return len(e) > np.count_nonzero(touched) - components

    def closed_loops(self) -> list:
        """The connected parts of the segment graph that are simple closed loops, as point-index cycles.

        A part counts when each of its vertices has exactly two segments; branching
        networks (a two-material square, a T-junction) are not loops.  Coincident
        points are merged (the first index stands for them).
        """
        from .validity import _components

        vid, e = self._graph()
        if len(e) == 0:
            return []
        nodes = np.unique(e)
        local = np.searchsorted(nodes, e)
        m = len(nodes)
        deg = np.bincount(local.ravel(), minlength=m)
        root = _components(local[:, 0].copy(), local[:, 1].copy(), m)
        comp_ok = np.ones(m, dtype=bool)
        np.logical_and.at(comp_ok, root, deg == 2)
        first_point = np.empty(vid.max() + 1, dtype=np.int64)
        first_point[vid[::-1]] = np.arange(len(vid))[::-1]  # the least point index of each vertex
        nbr = np.full((m, 2), -1, dtype=np.int64)
        fill = np.zeros(m, dtype=np.int64)
        for a, b in local:  # degree-2 vertices only matter; others are skipped below
            if fill[a] < 2:
                nbr[a, fill[a]] = b
                fill[a] += 1
            if fill[b] < 2:
                nbr[b, fill[b]] = a
                fill[b] += 1
        loops = []
        seen = np.zeros(m, dtype=bool)
        for r in np.unique(root):
            if not comp_ok[r] or seen[r]:
                continue
            cyc = [r]
            seen[r] = True
            prev, cur = r, nbr[r, 0]
            while cur != r:
                cyc.append(cur)
                seen[cur] = True
                prev, cur = cur, (nbr[cur, 1] if nbr[cur, 0] == prev else nbr[cur, 0])
            loops.append(first_point[nodes[np.array(cyc)]])
        return loops

    # -- construction --------------------------------------------------------------------

    def with_split_segments(self, points, segments, segment_markers, point_markers=None) -> "PlanarDomain":
        """This domain with its segments cut into ``segments`` at new points appended to ``points`` (on the
        segments): holes and regions kept.  The graph is checked again (finite points, indices, no
        zero-length piece), the closed chains are not: cutting a segment at points on it closes every
        chain it closed.  For the boundary discretisation, where the full check cost more than the cut."""
        out = object.__new__(PlanarDomain)
        out.points = _as_array(points, np.float64, 2, "domain's points (x, y)")
        out.segments = _as_array(segments, np.int64, 2, "segments (pairs of point indices)")
        out.segment_markers = _as_array(segment_markers, np.int32, None, "segment markers")
        out.holes, out.regions = self.holes, self.regions
        out.point_markers = (None if point_markers is None
                             else _as_array(point_markers, np.int32, None, "point markers"))
        out.validate_graph()
        if len(out.segment_markers) != len(out.segments) or (
                out.point_markers is not None and len(out.point_markers) != len(out.points)):
            raise MeshError("The cut domain's markers do not match its segments or points (an internal error).")
        return out

    @classmethod
    def from_loops(cls, loops, holes=None, regions=None, markers=None, points=None) -> "PlanarDomain":
        """A domain bounded by closed polylines.

        ``loops``: a list of (k, 2) arrays, each a closed polyline (a repeated
        first point at the end is dropped).  ``holes``: seed points; None finds
        the holes by nesting (a loop inside an odd number of loops bounds a
        hole), an empty list means none.  ``regions``: (r, 4) or (r, 3) rows
        (x, y, attribute[, max_area]).  ``markers``: one marker per loop (or
        an array per loop, one per segment); by default loop i gets i + 1.
        ``points``: extra free points the mesh must contain.
        """
        rings = []
        for i, loop in enumerate(loops):
            q = np.asarray(loop, dtype=np.float64)
            if q.ndim != 2 or q.shape[1] != 2:
                raise MeshError(f"Loop {i} must be a (k, 2) array of x, y coordinates.")
            if len(q) > 1 and (q[0] == q[-1]).all():
                q = q[:-1]
            if len(q) < 3:
                raise MeshError(f"Loop {i} has {len(q)} distinct points; a closed loop needs at least 3.")
            rings.append(q)
        if not rings:
            raise MeshError("No loop was given; a domain needs at least one closed boundary loop.")
        sizes = np.array([len(q) for q in rings])
        start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        local = np.concatenate([np.arange(k) for k in sizes])
        first = np.repeat(start, sizes)
        seg = np.column_stack([first + local, first + (local + 1) % np.repeat(sizes, sizes)])
        if markers is None:
            mk = np.repeat(np.arange(1, len(rings) + 1), sizes)
        else:
            if len(markers) != len(rings):
                raise MeshError(f"There are {len(markers)} loop markers for {len(rings)} loops.")
            mk = np.concatenate([np.broadcast_to(np.asarray(m), (k,)) for m, k in zip(markers, sizes)])
        pts = np.vstack(rings)
        if points is not None and len(points):
            pts = np.vstack([pts, np.asarray(points, dtype=np.float64).reshape(-1, 2)])
        if holes is None:
            holes = hole_seeds(rings)
        return cls(pts, seg, mk, holes, regions)


def vertex_ids(points: np.ndarray) -> np.ndarray:
    """One id per distinct point (coincident points share it), numbered in lexicographic order."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    o = np.lexsort((p[:, 1], p[:, 0]))
    q = p[o]
    new = np.concatenate([[True], (q[1:] != q[:-1]).any(axis=1)])
    vid = np.empty(len(p), dtype=np.int64)
    vid[o] = np.cumsum(new) - 1
    return vid


def model_edges(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Default segment markers: one id per model edge, 1, 2, ... in order of each edge's first segment.

    A model edge is a maximal chain of segments joined at vertices where exactly
    two segments meet (coincident points count as one vertex); a closed loop
    without junctions is one edge.  So each marker lies entirely on the domain's
    boundary or entirely inside it, as the mesh classification needs.
    """
    from .validity import _components

    s = len(segments)
    if s == 0:
        return np.zeros(0, dtype=np.int32)
    vid = vertex_ids(points)
    ends = vid[segments].T.ravel()
    seg_of = np.tile(np.arange(s), 2)
    order = np.argsort(ends, kind="stable")
    ends, seg_of = ends[order], seg_of[order]
    starts = np.flatnonzero(np.r_[True, ends[1:] != ends[:-1]])
    count = np.diff(np.r_[starts, len(ends)])
    two = starts[count == 2]
    root = _components(seg_of[two].astype(np.int64), seg_of[two + 1].astype(np.int64), s)
    return (np.unique(root, return_inverse=True)[1].reshape(-1) + 1).astype(np.int32)


# -- loops, nesting, seeds -------------------------------------------------------------


def polygon_area(ring: np.ndarray) -> float:
    """Signed area of a closed polyline (positive counter-clockwise), shoelace about its first vertex."""
    q = np.asarray(ring, dtype=np.float64) - ring[0]
    r = np.roll(q, -1, axis=0)
    return 0.5 * float(np.sum(q[:, 0] * r[:, 1] - r[:, 0] * q[:, 1]))


def inside(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Which points lie inside a closed polyline (even-odd crossing rule, floating point)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(ring, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    x, y = p[:, 0:1], p[:, 1:2]
    ay, by = a[:, 1][None, :], b[:, 1][None, :]
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0][None, :] + (y - ay) * (b[:, 0] - a[:, 0])[None, :] / (by - ay)
    return (np.count_nonzero(straddle & (x < xc), axis=1) % 2) == 1


def nesting(rings: list) -> np.ndarray:
    """Nesting depth of each loop: how many other loops contain it (loops must not cross or touch)."""
    depth = np.zeros(len(rings), dtype=np.int64)
    boxes = np.array([[r[:, 0].min(), r[:, 1].min(), r[:, 0].max(), r[:, 1].max()] for r in rings])
    probes = np.array([r[0] for r in rings])
    for j, ring in enumerate(rings):
        lo, hi = boxes[j, :2], boxes[j, 2:]
        cand = np.flatnonzero((probes >= lo).all(axis=1) & (probes <= hi).all(axis=1))
        cand = cand[cand != j]
        if len(cand):
            depth[cand[inside(probes[cand], ring)]] += 1
    return depth


def interior_point(ring: np.ndarray, others=()) -> np.ndarray:
    """A point strictly inside the closed polyline ``ring`` and outside the loops ``others`` nested in it.

    Take the lowest-leftmost vertex v (a convex corner) with neighbours u, w.
    If no vertex (of the ring or of ``others``) lies inside triangle uvw, its
    centroid is inside; otherwise the vertex q inside it nearest to v across
    the line uw sees v, and the midpoint of vq is inside (O'Rourke's argument).
    """
    ring = np.asarray(ring, dtype=np.float64)
    i = int(np.lexsort((ring[:, 0], ring[:, 1]))[0])
    u, v, w = ring[i - 1], ring[i], ring[(i + 1) % len(ring)]
    cand = np.vstack([np.delete(ring, [(i - 1) % len(ring), i, (i + 1) % len(ring)], axis=0)]
                     + [np.asarray(o, dtype=np.float64) for o in others])

    def side(a, b, p):
        return (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0])

    orient = np.sign((v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]))
    if len(cand):
        s1, s2, s3 = side(u, v, cand) * orient, side(v, w, cand) * orient, side(w, u, cand) * orient
        hit = (s1 > 0) & (s2 > 0) & (s3 > 0)
    else:
        hit = np.zeros(0, dtype=bool)
    if not hit.any():
        return (u + v + w) / 3.0
    q = cand[hit]
    far = np.abs(side(u, w, q))  # distance to uw, scaled: the largest is nearest to v
    return 0.5 * (v + q[np.argmax(far)])


def hole_seeds(rings: list) -> np.ndarray:
    """Seed points for the loops at odd nesting depth (holes), each outside the loops nested in it."""
    depth = nesting(rings)
    seeds = []
    for i in np.flatnonzero(depth % 2 == 1):
        kids = [rings[j] for j in np.flatnonzero(depth == depth[i] + 1) if inside(rings[j][:1], rings[i])[0]]
        seeds.append(interior_point(rings[i], kids))
    return np.array(seeds, dtype=np.float64).reshape(-1, 2)
