"""The Delaunay tetrahedral mesher on closed solids whose small input angles made refinement split the boundary
without end (tests/solids.py): a cylinder whose cap fans (22.5 degrees between spokes) and side quads' diagonals
(21.3 degrees to the verticals) are input angles, and a random star solid with a spike (face angles of 18 and
dihedral angles of 25 degrees at one vertex).  Before the fixes the cylinder stopped at the 21,000-point cap of
surface Steiner points and the star with "a Steiner point fell on an existing point" after the splits had
walked down to 1e-13 of the spike.  Each mesh must be correct (tests/test_tet_mesher.py's ``check_mesh``:
valid, positive by exact orient3d, conforming, closed outward boundary covering every input triangle exactly,
the input's volume), stay coarse (no cascade of points toward an apex), keep the tetrahedra above the
radius-edge bound few, and improve to a fair smallest dihedral angle."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import solids
from meshcore.tet.mesher import delaunay_mesh
from meshcore.tet.recover import Conforming
from test_stuffing import check_volume_mesh, enclosed_volume
from test_tet_mesher import check_bound, check_mesh, covers_input, not_locally_delaunay


def _shortest_input_edge(surface):
    P, T = surface.points, surface.cells[0].data
    E = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    return np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1).min()


def _closest_pair(P):
    from scipy.spatial import cKDTree

    d, _ = cKDTree(P).query(P, 2)
    return d[:, 1].min()


def _star(seed, k=2):
    return solids.star_solid(np.random.default_rng(seed).uniform(0.6, 1.4, solids.icosphere_vertices(k)), k)


CASES = {
    # before: MeshError at the surface-point cap after 34 s
    "cylinder": (solids.cylinder, 2000, True),
    # before: 78,782 tetrahedra, 16,954 surface Steiner points, 16,108 of them above the bound, 2 minutes
    "cylinder 8 x 1": (lambda: solids.cylinder(k=8, layers=1), 1500, True),
    # before: MeshError "a Steiner point fell on an existing point" after 40 s.  Before improvement its mesh holds
    # 4 near-flat tetrahedra (volume / longest edge^3 about 1e-16, positive by exact orient3d): two points on each
    # of two input edges from one vertex at the same concentric shells, an isosceles trapezoid, so coplanar and
    # cocircular, in a plane that is no input facet (so not a flat wall); validity.check calls them degenerate.
    # The improvement flips them away.
    "star": (lambda: _star(0), 3000, False),
}


@pytest.mark.parametrize("name", list(CASES))
def test_small_angle_solids(name):
    make, most_steiner, raw_valid = CASES[name]
    s = make()
    mesh, rep = delaunay_mesh(s, improve=False)
    if raw_valid:
        check_mesh(mesh, s, merged=True)
    # the splits stop: few surface points, none crowding an apex (the cascades reached 1e-9 to 1e-13 of the
    # shortest input edge; a piece split for a ratio stays above 1/16 of its triangle's shortest edge)
    assert rep.surface_steiner < most_steiner
    assert _closest_pair(mesh.points) > 0.01 * _shortest_input_edge(s)
    # tetrahedra left above the bound (at the small angles, where no subsegment is split for a ratio) are counted
    # right and are few: below 10% (TetGen 1.6 leaves 124 of its 928 on the star, 13%; we leave 87 of 1,041)
    assert check_bound(mesh, 1.4) == rep.above_bound
    assert rep.above_bound < 0.10 * rep.tetrahedra
    better, rep2 = delaunay_mesh(s)
    check_mesh(better, s, merged=True)
    # the star's spike keeps slivers the fixed boundary pins (4.6 degrees here; TetGen's smallest is 2.0)
    assert rep2.min_dihedral > 4.0


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_random_star_solids(seed):
    """Any star-shaped radial graph over the once-subdivided icosphere (radii 0.6 to 1.4) meshes correctly."""
    s = _star(seed, k=1)
    mesh, rep = delaunay_mesh(s, improve=False)
    check_mesh(mesh, s, merged=True)
    assert check_bound(mesh, 1.4) == rep.above_bound


def test_blender_uv_sphere_refines_as_coarsely_as_tetgen():
    """Blender's default UV sphere (32 x 16, float32) has 11.25 degree input angles at its poles: the poles are
    its only acute vertices, and refinement splits no subsegment there for a tetrahedron's ratio (TetGen's rule),
    so the points it adds on the surface keep away from the poles (TetGen 1.6 adds none within 10 degrees of
    them either) and the mesh is about TetGen's size (3,858 tetrahedra; 17,177 here while a refused cavity
    split the facet it crossed).  Before improvement the mesh is constrained Delaunay up to the quads' float32
    cocircularity."""
    s = solids.uv_sphere()
    conf = Conforming(s)
    assert set(conf.input_ids[np.flatnonzero(conf.acute)].tolist()) == {0, len(s.points) - 1}
    mesh, rep = delaunay_mesh(s, improve=False)
    _, _, _, vol = check_volume_mesh(mesh)
    assert vol == pytest.approx(enclosed_volume(s), rel=1e-6)
    covers_input(mesh, s, tol=1e-5, merged=True)
    assert not_locally_delaunay(mesh, tol=1e-6) == 0
    assert check_bound(mesh, 1.4) == rep.above_bound
    given = {tuple(x) for x in s.points.tolist()}
    added = [b for b in np.unique(mesh.cells_of("triangle")) if tuple(mesh.points[b].tolist()) not in given]
    assert len(added) == rep.surface_steiner and rep.surface_steiner < 300
    assert np.degrees(np.arccos(np.abs(mesh.points[added, 2]).max())) > 10.0
    better, rep2 = delaunay_mesh(s)
    check_volume_mesh(better)
    assert rep2.tetrahedra < 5000 and rep2.min_dihedral > 3.0
