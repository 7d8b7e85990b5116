"""Closed, outward-oriented triangle surfaces for the volume meshers' tests: a torus knot, unions and differences
of boxes (voxel solids), a cylinder with sharp rims, thin plates and star-shaped random solids.

Every builder returns a ``Mesh`` with one triangle block whose triangles face outwards (positive enclosed
volume) and whose surface is a closed 2-manifold without self-intersections, by construction (each docstring
says why).
"""

import numpy as np

from meshcore import CellBlock, Mesh


def enclosed_volume(P, T):
    """The signed volume the triangles enclose (divergence theorem): positive for outward triangles."""
    return np.einsum("ij,ij->i", P[T[:, 0]], np.cross(P[T[:, 1]], P[T[:, 2]])).sum() / 6.0


def surface_area(P, T):
    return 0.5 * np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1).sum()


def _outward(P, T):
    T = np.asarray(T, dtype=np.int64)
    if enclosed_volume(P, T) < 0:
        T = T[:, ::-1].copy()
    return Mesh(np.asarray(P, dtype=np.float64), [CellBlock("triangle", T)])


def _tube(C, radius, nv):
    """A closed tube of circular section around the closed polyline C (m, 3), nv points per section, framed by
    parallel transport (no twist jumps except one spread evenly along the loop)."""
    m = len(C)
    Tg = np.roll(C, -1, axis=0) - np.roll(C, 1, axis=0)
    Tg /= np.linalg.norm(Tg, axis=1, keepdims=True)
    N = np.zeros_like(C)
    a = np.cross(Tg[0], [0.0, 0.0, 1.0] if abs(Tg[0, 2]) < 0.9 else [1.0, 0.0, 0.0])
    N[0] = a / np.linalg.norm(a)
    for i in range(1, m):
        n = N[i - 1] - np.dot(N[i - 1], Tg[i]) * Tg[i]
        N[i] = n / np.linalg.norm(n)
    # the holonomy: the angle from the transported frame back to the first, spread along the loop
    n_end = N[-1] - np.dot(N[-1], Tg[0]) * Tg[0]
    n_end /= np.linalg.norm(n_end)
    twist = np.arctan2(np.dot(np.cross(n_end, N[0]), Tg[0]), np.dot(n_end, N[0]))
    B = np.cross(Tg, N)
    phi = twist * np.arange(m) / m
    N, B = (np.cos(phi)[:, None] * N + np.sin(phi)[:, None] * B,
            -np.sin(phi)[:, None] * N + np.cos(phi)[:, None] * B)
    v = 2 * np.pi * np.arange(nv) / nv
    P = (C[:, None, :] + radius * (np.cos(v)[None, :, None] * N[:, None, :]
                                   + np.sin(v)[None, :, None] * B[:, None, :])).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(m), np.arange(nv), indexing="ij")
    a = (i * nv + j).ravel()
    b = (((i + 1) % m) * nv + j).ravel()
    c = (((i + 1) % m) * nv + (j + 1) % nv).ravel()
    d = (i * nv + (j + 1) % nv).ravel()
    return P, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def torus_knot(p=2, q=3, R=2.0, r=0.8, tube=0.35, nu=96, nv=8):
    """A tube of radius ``tube`` around the (p, q) torus knot on the torus (R, r).  For (2, 3) with the defaults
    the strands stay more than 2 tubes apart, so the surface does not meet itself."""
    t = 2 * np.pi * np.arange(nu) / nu
    C = np.column_stack([(R + r * np.cos(q * t)) * np.cos(p * t), (R + r * np.cos(q * t)) * np.sin(p * t),
                         r * np.sin(q * t)])
    return _outward(*_tube(C, tube, nv))


def voxels(filled, h=1.0):
    """The boundary of a union of unit cubes (a boolean array, True = solid), each boundary square cut into two
    triangles, vertices on the integer grid scaled by h.  A union or difference of boxes is such a solid; the
    caller keeps it manifold (no two cubes meeting at an edge or a corner only)."""
    F = np.pad(np.asarray(filled, dtype=bool), 1)
    quads = []
    for axis in range(3):
        d = np.diff(F.astype(np.int8), axis=axis)  # +1: empty -> solid going up the axis, -1: solid -> empty
        for sign in (1, -1):
            idx = np.argwhere(d == sign)
            for cell in idx:
                base = cell.copy()
                base[axis] += 1  # the face between cell and cell + e_axis
                u, w = (axis + 1) % 3, (axis + 2) % 3
                c = []
                for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    v = base.copy()
                    v[u] += du
                    v[w] += dw
                    c.append(tuple(v))
                # outward normal is -e_axis for sign +1 (solid above), +e_axis for sign -1
                quads.append(c if sign == -1 else c[::-1])
    key = {}
    Q = np.array([[key.setdefault(v, len(key)) for v in q] for q in quads], dtype=np.int64)
    P = (np.array(list(key.keys()), dtype=np.float64) - 1.0) * h
    T = np.concatenate([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]])
    return _outward(P, T)


def l_block():
    """A union of two boxes: an L-shaped prism, 3 x 3 x 1 with a 2 x 2 corner taken out."""
    f = np.ones((3, 3, 1), dtype=bool)
    f[1:, 1:, :] = False
    return voxels(f, 0.5)


def frame():
    """A box minus a box: a square frame 3 x 3 x 1 around a 1 x 1 through-hole (genus one, sharp edges)."""
    f = np.ones((3, 3, 1), dtype=bool)
    f[1, 1, 0] = False
    return voxels(f, 0.5)


def stepped():
    """A union of three boxes stacked as steps, with concave edges in two directions."""
    f = np.zeros((3, 3, 3), dtype=bool)
    f[:, :, 0] = True
    f[:2, :2, 1] = True
    f[0, 0, 2] = True
    return voxels(f, 0.5)


def box(sx, sy, sz, n=(3, 3, 1)):
    """The box [0, sx] x [0, sy] x [0, sz], each face a grid of n squares along its axes, cut into triangles:
    thin plates when sz is small."""
    m = voxels(np.ones(n, dtype=bool), 1.0)
    P = m.points / np.asarray(n, dtype=np.float64) * np.array([sx, sy, sz])
    return Mesh(P, m.cells)


def cylinder(radius=0.5, height=1.0, k=16, layers=2):
    """A closed cylinder: k-gon caps fanned from their centres, ``layers`` bands around; sharp rims."""
    th = 2 * np.pi * np.arange(k) / k
    rings = [np.column_stack([radius * np.cos(th), radius * np.sin(th), np.full(k, height * i / layers)])
             for i in range(layers + 1)]
    P = np.vstack(rings + [[[0.0, 0.0, 0.0]], [[0.0, 0.0, height]]])
    bottom, top = len(P) - 2, len(P) - 1
    T = []
    for i in range(layers):
        for j in range(k):
            a, b = i * k + j, i * k + (j + 1) % k
            T += [[a, b, b + k], [a, b + k, a + k]]
    for j in range(k):
        T.append([bottom, (j + 1) % k, j])
        T.append([top, layers * k + j, layers * k + (j + 1) % k])
    return _outward(P, np.array(T))


def star_solid(radii, k=2):
    """The icosphere of ``k`` subdivisions with vertex i moved to radius radii[i] (positive): a radial graph, so
    each flat triangle projects from the origin onto its own spherical triangle and the surface is embedded."""
    from test_stuffing import icosphere

    s = icosphere(k)
    P = s.points * np.asarray(radii, dtype=np.float64)[:, None]
    return _outward(P, s.cells[0].data)


def icosphere_vertices(k=2):
    """How many vertices ``star_solid`` needs radii for."""
    return 10 * 4 ** k + 2


def uv_sphere(segments=32, rings=16, radius=1.0, float32=True):
    """Blender's default UV sphere: triangle fans at the poles (``segments`` spokes, 360/segments degrees apart:
    11.25 at the default), planar quads between (cut along one diagonal), coordinates rounded to float32 as
    Blender stores them unless asked.  Outward by construction: rings run pole to pole, segments
    counterclockwise seen from +z."""
    th = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    ph = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.column_stack([np.outer(np.sin(th), np.cos(ph)).ravel(), np.outer(np.sin(th), np.sin(ph)).ravel(),
                            np.repeat(np.cos(th), segments)])
    P = radius * np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    if float32:
        P = P.astype(np.float32).astype(np.float64)
    j = np.arange(segments)
    at = lambda r, k: 1 + r * segments + k % segments  # noqa: E731
    south = len(P) - 1
    T = [np.column_stack([np.zeros(segments, int), at(0, j), at(0, j + 1)]),
         np.column_stack([np.full(segments, south), at(rings - 2, j + 1), at(rings - 2, j)])]
    for r in range(rings - 2):
        a, b, c, d = at(r, j), at(r + 1, j), at(r + 1, j + 1), at(r, j + 1)
        T += [np.column_stack([a, b, c]), np.column_stack([a, c, d])]
    return _outward(P, np.vstack(T))
