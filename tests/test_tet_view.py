"""tet/view.py (cut and exploded views of tetrahedra) and tet/tags.py (model faces carried to the boundary)."""

import numpy as np
import pytest

from meshcore import topology
from meshcore.tet import tags, view
from meshcore.tet.stuffing import stuffing
from test_stuffing import cube


@pytest.fixture(scope="module")
def block():
    """The tetrahedra of the unit cube at h = 0.25 (stuffing: boundary closed and outward)."""
    mesh, _ = stuffing(cube(0.0, 1.0, 4), size=0.25)
    return mesh


def tet_volumes(P, T):
    a, b, c, d = (P[T[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0


def enclosed(P, F):
    """The volume a closed outward triangle surface encloses (divergence theorem)."""
    return np.einsum("ij,ij->i", P[F[:, 0]], np.cross(P[F[:, 1]], P[F[:, 2]])).sum() / 6.0


def test_the_whole_hull_is_the_boundary(block):
    T, B = block.cells_of("tetra"), block.cells_of("triangle")
    faces, owner = view.hull_faces(T)
    assert np.array_equal(np.sort(np.sort(faces, axis=1), axis=0), np.sort(np.sort(B, axis=1), axis=0))
    # each face is one of its owner's faces, outward: the hull encloses the tetrahedra's volume
    assert all(set(f) <= set(T[o]) for f, o in zip(faces.tolist(), owner.tolist()))
    assert enclosed(block.points, faces) == pytest.approx(tet_volumes(block.points, T).sum(), rel=1e-12)


@pytest.mark.parametrize("axis, offset, flip", [(0, 0.5, False), (2, 0.3, True), (1, 0.77, False)])
def test_a_cut_keeps_the_tetrahedra_on_one_side_and_closes_their_surface(block, axis, offset, flip):
    P, T = block.points, block.cells_of("tetra")
    keep = view.side_of_plane(P, T, axis, offset, flip)
    c = P[T, axis].mean(axis=1)
    plane = P[:, axis].min() + offset * np.ptp(P[:, axis])
    assert np.array_equal(keep, c >= plane if flip else c <= plane) and 0 < keep.sum() < len(T)
    faces, owner = view.hull_faces(T, keep)
    assert keep[owner].all()
    # closed and outward: every edge used twice, volume that of the kept tetrahedra
    from meshcore import CellBlock, Mesh

    assert len(topology.boundary_facets(Mesh(P, [CellBlock("triangle", faces)]))) == 0
    assert enclosed(P, faces) == pytest.approx(tet_volumes(P, T[keep]).sum(), rel=1e-12)
    # faces exposed by the cut are not boundary faces: tag -1; the others keep their tag
    tag = view.face_tags(faces, block.cells_of("triangle"), np.arange(len(block.cells_of("triangle"))) + 7)
    inner = tag < 0
    assert inner.any() and (tag[~inner] >= 7).all()
    B = block.cells_of("triangle")
    assert np.array_equal(np.sort(faces[~inner], axis=1), np.sort(B[tag[~inner] - 7], axis=1))


def test_shrunk_tetrahedra_move_towards_their_centroids(block):
    P, T = block.points, block.cells_of("tetra")
    keep = np.zeros(len(T), bool)
    keep[::3] = True
    X, faces, owner = view.shrunk_faces(P, T, keep, 0.5)
    k = int(keep.sum())
    assert X.shape == (4 * k, 3) and faces.shape == (4 * k, 3) and np.array_equal(owner, np.repeat(np.flatnonzero(keep), 4))
    c = P[T[keep]].mean(axis=1)
    assert np.allclose(X.reshape(k, 4, 3), c[:, None] + 0.5 * (P[T[keep]] - c[:, None]))
    # each shrunk tetrahedron's faces are outward and enclose 1/8 of its volume
    per = np.einsum("ij,ij->i", X[faces[:, 0]], np.cross(X[faces[:, 1]], X[faces[:, 2]])).reshape(k, 4).sum(axis=1) / 6
    assert np.allclose(per, tet_volumes(P, T[keep]) / 8.0)


def test_model_faces_follow_materials_and_sharp_edges():
    surf = cube(0.0, 1.0, 2)  # 6 sides of 8 triangles
    T = surf.cells_of("triangle")
    P = surf.points
    normal = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    side = np.argmax(np.abs(normal), axis=1) * 2 + (normal.max(axis=1) > 1e-9)
    sizes = np.full(len(T), 3)
    # no barrier: one model face
    assert (tags.model_faces(sizes, T.ravel(), len(P)) == 1).all()
    # materials by side: six model faces, numbered by first face
    label = tags.model_faces(sizes, T.ravel(), len(P), keys=[side])
    assert len(np.unique(label)) == 6 and label[0] == 1 and all((label[side == s] == label[side == s][0]).all() for s in range(6))
    # the cube's 12 edges as sharp edges: the same six
    e = np.sort(np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    fe = np.repeat(np.arange(len(T))[None], 3, axis=0).ravel()
    keys, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.ravel()
    sharp = np.array([len(set(side[fe[inv == i]])) > 1 for i in range(len(keys))])
    assert np.array_equal(tags.model_faces(sizes, T.ravel(), len(P), barriers=keys[sharp]), label)


def test_transfer_gives_each_boundary_triangle_the_side_it_lies_on(block):
    surf = cube(0.0, 1.0, 2)
    T, P = surf.cells_of("triangle"), surf.points
    normal = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    side = np.argmax(np.abs(normal), axis=1) * 2 + (normal.max(axis=1) > 1e-9)
    B = block.cells_of("triangle")
    tag = tags.transfer(block.points, B, P, T, side + 1)
    bn = np.cross(block.points[B[:, 1]] - block.points[B[:, 0]], block.points[B[:, 2]] - block.points[B[:, 0]])
    expect = np.argmax(np.abs(bn), axis=1) * 2 + (bn.max(axis=1) > 1e-9) + 1
    assert np.array_equal(tag, expect)
    tagged = tags.tag_boundary(block, tag)
    assert np.array_equal(tagged.cells[1].entity, tag)
    on = np.unique(B)
    assert (tagged.point_entity[on, 0] == 2).all() and set(tagged.point_entity[on, 1]) == set(range(1, 7))
