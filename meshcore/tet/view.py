"""What to draw of a tetrahedral mesh: its hull, the tetrahedra on one side of a cut plane, or shrunk tetrahedra.

    keep = side_of_plane(points, tets, axis, offset, flip)    # (m,) bool: the tetrahedra to show
    faces, owner = hull_faces(tets, keep)                     # the surface of the shown set, outward
    pts, faces, owner = shrunk_faces(points, tets, keep, s)   # each shown tet's 4 faces, shrunk by s
    tag = face_tags(faces, boundary, boundary_tag)            # a boundary face's model face, -1 inside

A tetrahedron is shown when its centroid c satisfies c[axis] <= lo + offset (hi - lo), where lo, hi are the
mesh's extent along the axis (with ``flip``, c[axis] >= that plane).  Its faces are those used by exactly one
shown tetrahedron, oriented out of it: the part of the boundary on the kept side plus the faces the cut
exposes, so the viewport shows a closed, stepped cut-away of solid tetrahedra.  ``offset`` 1 (or 0 with
``flip``) shows the whole boundary.  In the exploded view each shown tetrahedron's corners move towards its
centroid, p' = c + s (p - c), so every tetrahedron stands apart (s = 1: touching).  ``owner[f]`` is the
tetrahedron face f belongs to, so per-tetrahedron values (quality) become face values as ``values[owner]``.
Tetrahedra are in VTK order with positive volume (meshcore's convention): face i, opposite corner i, is
outward with the corners of ``FACES[i]``.  numpy only.
"""

from __future__ import annotations

import numpy as np

# the face opposite corner i of a positive tetrahedron (VTK order), oriented outwards
FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)
AXES = ("X", "Y", "Z")


def side_of_plane(points, tets, axis: int, offset: float, flip: bool = False) -> np.ndarray:
    """(m,) bool: the tetrahedra whose centroid lies on the kept side of the cut plane; see the module docstring."""
    P = np.asarray(points, dtype=np.float64)
    T = np.asarray(tets, dtype=np.int64)
    if not len(T):
        return np.zeros(0, dtype=bool)
    c = P[T, axis].mean(axis=1)
    used = P[np.unique(T), axis]
    plane = used.min() + float(offset) * (used.max() - used.min())
    return c >= plane if flip else c <= plane


def _face_keys(faces: np.ndarray, n: int) -> np.ndarray:
    s = np.sort(faces, axis=1)
    if n < 2_000_000:  # n**3 fits in int64
        return (s[:, 0] * n + s[:, 1]) * n + s[:, 2]
    return np.unique(s, axis=0, return_inverse=True)[1].ravel()


def hull_faces(tets, keep=None) -> tuple[np.ndarray, np.ndarray]:
    """(faces (k, 3), owner (k,)): the faces used once by the kept tetrahedra, outward, in tetrahedron order."""
    T = np.asarray(tets, dtype=np.int64)
    idx = np.arange(len(T)) if keep is None else np.flatnonzero(keep)
    if not len(idx):
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    faces = T[idx][:, FACES].reshape(-1, 3)
    owner = np.repeat(idx, 4)
    key = _face_keys(faces, int(T.max()) + 1)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    single = np.ones(len(ks), dtype=bool)
    same = ks[1:] == ks[:-1]
    single[1:] &= ~same
    single[:-1] &= ~same
    chosen = np.sort(order[single])
    return faces[chosen], owner[chosen]


def shrunk_faces(points, tets, keep=None, shrink: float = 0.8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points (4k, 3), faces (4k, 3), owner (4k,)): each kept tetrahedron on its own 4 corners, moved towards
    its centroid by the factor ``shrink`` (0 < shrink <= 1); face 4 j + i is the face opposite corner i of
    the j-th kept tetrahedron."""
    P = np.asarray(points, dtype=np.float64)
    T = np.asarray(tets, dtype=np.int64)
    idx = np.arange(len(T)) if keep is None else np.flatnonzero(keep)
    X = P[T[idx]]  # (k, 4, 3)
    c = X.mean(axis=1, keepdims=True)
    X = c + float(shrink) * (X - c)
    base = 4 * np.arange(len(idx))[:, None, None]
    faces = (base + FACES[None]).reshape(-1, 3)
    return X.reshape(-1, 3), faces, np.repeat(idx, 4)


def face_tags(faces, boundary, boundary_tag, n: int | None = None) -> np.ndarray:
    """(k,) the tag of the boundary triangle each face is (any orientation), -1 for a face inside the volume."""
    F = np.asarray(faces, dtype=np.int64)
    B = np.asarray(boundary, dtype=np.int64)
    out = np.full(len(F), -1, dtype=np.int64)
    if not len(F) or not len(B):
        return out
    n = n or int(max(F.max(), B.max())) + 1
    keys = _face_keys(np.concatenate([B, F]), n)
    kb, kf = keys[:len(B)], keys[len(B):]
    order = np.argsort(kb)
    at = np.clip(np.searchsorted(kb, kf, sorter=order), 0, len(kb) - 1)
    hit = kb[order[at]] == kf
    out[hit] = np.asarray(boundary_tag)[order[at[hit]]]
    return out
