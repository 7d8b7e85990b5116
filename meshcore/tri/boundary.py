"""Boundary discretisation (1D meshing): divide every segment so its pieces follow the size field.

A segment from a to b of length L is cut into n = max(1, round(I)) pieces,
where I = integral over the segment of ds / h(s) is the number of size-h
elements that fit along it; the cut points sit at equal steps of that
integral, so pieces are about h(s) long and grade with the field.  The
integral is the trapezoid rule over ``SAMPLES`` points per segment, all
segments evaluated in one vectorised call of the field.  Segment ends
(shared vertices) are kept, so the domain's topology is unchanged; every
piece keeps its segment's marker.
"""

from __future__ import annotations

import numpy as np

from ..domain import PlanarDomain

SAMPLES = 33


def discretise(domain: PlanarDomain, size, parents: bool = False):
    """The domain with every segment divided by the size field ``size`` (callable on (m, 2) points).

    Segment i's pieces come in a row, in order from its first point to its second; ``parents``: also
    return the segment each piece comes from, (k,) int64."""
    p, s = domain.points, domain.segments
    a, b = p[s[:, 0]], p[s[:, 1]]
    t = np.linspace(0.0, 1.0, SAMPLES)
    xy = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
    h = np.asarray(size(xy.reshape(-1, 2)), dtype=np.float64).reshape(len(s), SAMPLES)
    length = np.linalg.norm(b - a, axis=1)
    inv = 1.0 / h
    step = 0.5 * (inv[:, 1:] + inv[:, :-1]) * (length / (SAMPLES - 1))[:, None]
    cum = np.concatenate([np.zeros((len(s), 1)), np.cumsum(step, axis=1)], axis=1)
    pieces = np.maximum(1, np.rint(cum[:, -1])).astype(np.int64)
    # cut k of segment i at the parameter where the integral reaches k/n of its total
    n_cuts = pieces - 1
    seg_of_cut = np.repeat(np.arange(len(s)), n_cuts)
    k = np.arange(len(seg_of_cut)) - np.repeat(np.cumsum(n_cuts) - n_cuts, n_cuts)
    target = (k + 1) / pieces[seg_of_cut] * cum[seg_of_cut, -1]
    # one sorted search over all segments: shift each segment's cumulative integral past the previous ones
    shift = np.concatenate([[0.0], np.cumsum(cum[:, -1] + 1.0)[:-1]])
    flat = (cum + shift[:, None]).ravel()
    j = np.searchsorted(flat, target + shift[seg_of_cut], side="right") - 1
    j = np.minimum(j, seg_of_cut * SAMPLES + SAMPLES - 2)
    c0, c1 = flat[j], flat[j + 1]
    frac = np.where(c1 > c0, (target + shift[seg_of_cut] - c0) / np.where(c1 > c0, c1 - c0, 1.0), 0.0)
    tt = t[j - seg_of_cut * SAMPLES] + frac * (t[1] - t[0])
    new_pts = a[seg_of_cut] + tt[:, None] * (b - a)[seg_of_cut]
    # piece j of segment i runs from its (j-1)-th cut (or the start) to its j-th cut (or the end)
    first_new = len(p) + np.cumsum(n_cuts) - n_cuts
    seg_of_piece = np.repeat(np.arange(len(s)), pieces)
    jj = np.arange(len(seg_of_piece)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    start = np.where(jj == 0, s[seg_of_piece, 0], first_new[seg_of_piece] + jj - 1)
    end = np.where(jj == pieces[seg_of_piece] - 1, s[seg_of_piece, 1], first_new[seg_of_piece] + jj)
    segs = np.column_stack([start, end])
    markers = np.repeat(domain.segment_markers, pieces)
    point_markers = None
    if domain.point_markers is not None:
        point_markers = np.concatenate([domain.point_markers, np.repeat(domain.segment_markers, pieces - 1)])
    out = domain.with_split_segments(np.vstack([p, new_pts]), segs, markers, point_markers)
    return (out, seg_of_piece) if parents else out


def planarise(domain: PlanarDomain):
    """The domain's segments as a planar straight-line graph, and what was done to make it one.

    Methods that build on the boundary alone (quadtree, advancing front) need segments that meet only at
    their ends.  The constrained Delaunay triangulation's recovery (``cdt``) already makes that
    arrangement: coincident points merged, crossings split at a new node, a segment through a vertex split
    there, overlapping collinear segments merged; its lines are the pieces.  Returns ``(domain, notes)``:
    the same domain object and no notes when nothing needed it, else a domain whose points are the CDT's
    nodes (input order, then the new ones; points in holes left out) and whose segments are its lines,
    with their markers, and the CDT report's sentences.
    """
    from .cdt import cdt_full

    mesh, rep = cdt_full(domain)
    if not (len(rep.merged_points) or len(rep.intersections) or len(rep.vertex_splits) or len(rep.overlaps)):
        return domain, []
    line = next(b for b in mesh.cells if b.type == "line")
    pm = None
    if domain.point_markers is not None:
        pm = np.zeros(mesh.n_points, dtype=np.int32)
        ok = rep.point_index >= 0
        pm[rep.point_index[ok]] = domain.point_markers[ok]
    out = PlanarDomain(mesh.points[:, :2].copy(), line.data, line.entity, domain.holes, domain.regions, pm)
    return out, [s for s in rep.summary() if "hole seed" not in s and "region seed" not in s]
