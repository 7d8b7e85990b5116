"""The Delaunay mesher with keep_surface (TetGen's -Y): constrained boundary recovery by re-tetrahedralised cavities
(meshcore.tet.constrained).  The boundary must be the input triangles themselves, the tetrahedra a valid mesh of the
solid (exact positive volumes, every face shared correctly, the input's volume), Steiner points only inside, and an
input whose triangles would leave flat tetrahedra is refused with one sentence, never meshed wrong."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meshcore import MeshError
from meshcore.tet.mesher import delaunay_mesh
from test_stuffing import cube, icosphere, torus
from test_tet_mesher import check_mesh, l_shape, nested, schoenhardt, voxels


def same_triangles(mesh, surface):
    """The boundary triangles are exactly the input's, facing the same way (as oriented triangles)."""
    def keys(P, T):
        X = np.round(P[T], 12)
        out = set()
        for tri in X.tolist():
            k = min(range(3), key=lambda i: tri[i])
            out.add(tuple(map(tuple, tri[k:] + tri[:k])))
        return out
    assert keys(mesh.points, mesh.cells_of("triangle")) == keys(surface.points, surface.cells[0].data)


def check_kept(surface, **kw):
    mesh, rep = delaunay_mesh(surface, keep_surface=True, **kw)
    check_mesh(mesh, surface)
    same_triangles(mesh, surface)
    assert rep.surface_steiner == 0 and rep.keep_surface
    # the surface's nodes are the input's: no node of the boundary is new
    tris = mesh.cells_of("triangle")
    assert len(np.unique(tris)) == len(np.unique(surface.cells[0].data))
    return mesh, rep


@pytest.mark.parametrize("name", ["cube", "l_shape", "hollow", "icosphere", "thin"])
def test_kept_surfaces(name):
    """Axis-aligned faces are cospherical by the dozen: the Delaunay tetrahedralisation takes the other diagonal of
    most squares, and the recovery must put every input triangle back."""
    s = {"cube": lambda: cube(n=2), "l_shape": l_shape, "hollow": nested, "icosphere": lambda: icosphere(2),
         "thin": lambda: voxels([(i, j, 0) for i in range(3) for j in range(2)], scale=(1.0, 1.0, 0.2))}[name]()
    check_kept(s)


def test_schoenhardt_gets_an_interior_point():
    """No tetrahedralisation of Schönhardt's six vertices exists: the recovery adds a point inside, none on the
    surface."""
    s = schoenhardt()
    mesh, rep = check_kept(s)
    assert rep.recovery_steiner >= 1


@settings(max_examples=8, deadline=None)
@given(st.floats(12.0, 48.0), st.tuples(*[st.floats(0.4, 2.5)] * 3))
def test_random_twists_and_boxes(twist, scale):
    """Schönhardt prisms of any twist, and an L of boxes stretched along the axes (coplanar faces stay exactly
    coplanar)."""
    check_kept(schoenhardt(twist))
    cells = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1)]
    check_kept(voxels(cells, scale=scale))


def test_sized_refinement_keeps_the_surface():
    """Refinement inside a constrained (non-Delaunay) tetrahedralisation: every cavity it opens is star-shaped
    from its point (else the point is refused), so the mesh stays valid."""
    s = cube(n=4)
    mesh, rep = check_kept(s, size=0.12)
    assert rep.interior_points > 50
    # the size is met where the kept surface allows: the tetrahedra away from it are no larger than asked
    from meshcore.tet.refine import REGULAR_RADIUS, tet_measures

    T = mesh.cells_of("tetra")
    on = np.zeros(len(mesh.points), bool)
    on[mesh.cells_of("triangle").ravel()] = True
    inner = ~on[T].any(axis=1)
    _, R, _ = tet_measures(mesh.points, T[inner])
    assert inner.sum() > 20 and (R <= REGULAR_RADIUS * 0.12 * (1 + 1e-9)).mean() > 0.8


def test_quads_planar_up_to_rounding():
    """Off the axes a cube's squares are planar only up to rounding, so the Delaunay tetrahedralisation can have
    slivers of zero volume to rounding on them; the recovery fills their neighbourhoods again without them."""
    from test_tet_mesher import rotated

    check_kept(rotated(cube(n=2), (0.7, 0.2, 1.3)))
    check_kept(rotated(schoenhardt(), (1.0, 2.0, 0.5)))


@pytest.mark.parametrize("name", ["torus16", "torus12", "l_a", "l_b", "l_c", "l_d"])
def test_flat_slivers_on_both_input_triangles(name):
    """A torus's quads are isosceles trapezoids (cocircular, planar only up to rounding) and so are a rotated L's
    squares: the Delaunay tetrahedralisation keeps slivers whose two faces are the quad's two input triangles,
    in the material, and most survive refinement and the flips.  Each is taken out through the quad's other
    diagonal: that edge's removal where its ring allows one, else a point inside near it, its ring the cavity.
    (These were refused before.)"""
    from test_tet_mesher import rotated

    turns = {"l_a": (3.2, 6.0, 0.9), "l_b": (5.2, 2.57, 3.45), "l_c": (0.17, 4.73, 3.38), "l_d": (1.0, 2.0, 0.5)}
    s = torus(nu=16, nv=8) if name == "torus16" else torus(nu=12, nv=6) if name == "torus12" else rotated(
        l_shape(), turns[name])
    check_kept(s)


@settings(max_examples=10, deadline=None)
@given(st.tuples(*[st.floats(0.0, 6.3)] * 3), st.tuples(*[st.floats(0.3, 2.0)] * 3),
       st.tuples(*[st.integers(1, 3)] * 3), st.integers(0, 2 ** 32 - 1))
def test_random_nearly_planar_quads(angles, extent, cuts, seed):
    """Boxes whose faces are grids of squares cut into triangles, turned off the axes (each square planar only
    up to rounding), and the same box on the axes with every coordinate moved by about 1e-15 relative."""
    from meshcore import CellBlock, Mesh
    from test_stuffing import box
    from test_tet_mesher import rotated

    b = box((0.0, 0.0, 0.0), extent, cuts)
    check_kept(rotated(b, angles))
    noise = np.random.default_rng(seed).uniform(-2e-15, 2e-15, b.points.shape)
    check_kept(Mesh(b.points * (1.0 + noise), [CellBlock("triangle", b.cells[0].data)]))


def test_flat_tetrahedra_are_refused(monkeypatch):
    """The mesher's last word: a mesh that would keep a tetrahedron flat to rounding is refused in one sentence.
    No input we know of leaves one now, so the last pass is switched off (``take_flat``): torus(12, 6), refused
    before that pass existed, must be refused again."""
    import meshcore.tet.constrained as constrained

    monkeypatch.setattr(constrained, "take_flat", lambda conf: 0)
    with pytest.raises(MeshError, match="planar only up to rounding"):
        delaunay_mesh(torus(nu=12, nv=6), keep_surface=True)
