"""python -m meshcore: outputs, exit codes, and one-line errors for bad input."""

import json
import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

from meshcore import quality
from meshes import tet_grid, tri_grid

ROOT = Path(__file__).resolve().parent.parent


def run(*args):
    return subprocess.run([sys.executable, "-m", "meshcore", *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_quality_writes_every_metric_and_prints_json(tmp_path):
    src = tmp_path / "in.vtu"
    m = tri_grid(4, 3, jitter=0.2)
    meshio.write(src, m.to_meshio())
    out = tmp_path / "out.vtu"
    r = run("quality", src, "-o", out, "--json")
    assert r.returncode == 0, r.stderr
    stats = json.loads(r.stdout)
    back = meshio.read(out)
    expected = quality.evaluate(m)
    for name, values in expected.items():
        assert name in stats
        data = back.cell_data[name][0] if name in back.cell_data else back.point_data[name]
        assert np.allclose(data, values, equal_nan=True)
        assert stats[name]["count"] == np.isfinite(values).sum()
    assert "valence" in back.point_data


def test_check_exit_code_follows_validity(tmp_path):
    good = tmp_path / "good.vtu"
    meshio.write(good, tet_grid(2).to_meshio())
    r = run("check", good, "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads(r.stdout)["valid"] is True
    m = tri_grid(3, 3)
    m.cells[0].data[4] = m.cells[0].data[4][::-1]  # one inverted triangle
    bad = tmp_path / "bad.vtu"
    meshio.write(bad, m.to_meshio())
    r = run("check", bad)
    assert r.returncode == 1
    assert "invert" in r.stdout.lower()


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("missing.vtu", None, "There is no file"),
        ("empty.stl", "solid nothing\nendsolid nothing\n", "has no cells"),
        ("x.unknownformat", "not a mesh at all", "Cannot read"),
        ("garbage.vtu", "<VTKFile><broken", "Cannot read"),
    ],
)
def test_bad_files_get_one_line(tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    r = run("check", path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error:"), r.stderr
    assert message in r.stderr


def test_nan_coordinates_and_empty_meshes_are_refused(tmp_path):
    m = tri_grid(2, 2)
    m.points[3, 0] = np.nan
    nan = tmp_path / "nan.vtu"
    meshio.write(nan, m.to_meshio())
    r = run("quality", nan, "-o", tmp_path / "o.vtu")
    assert r.returncode == 2 and "NaN" in r.stderr and r.stderr.count("\n") == 1
    empty = tmp_path / "empty.obj"
    meshio.write(empty, meshio.Mesh(np.zeros((3, 3)), []))
    r = run("check", empty)
    assert r.returncode == 2 and "no cells" in r.stderr


def test_bad_size_is_refused(tmp_path):
    src = tmp_path / "in.vtu"
    meshio.write(src, tri_grid(2, 2).to_meshio())
    r = run("quality", src, "-o", tmp_path / "o.vtu", "--size", "-1")
    assert r.returncode == 2 and "--size" in r.stderr


def square_with_hole_poly(path):
    from meshcore.domain import PlanarDomain
    from meshcore.poly import write_poly

    outer = [[0, 0], [2, 0], [2, 1], [0, 1]]
    inner = [[0.8, 0.3], [1.2, 0.3], [1.2, 0.7], [0.8, 0.7]]
    d = PlanarDomain.from_loops([np.array(outer, float), np.array(inner, float)])
    write_poly(d, path)
    return 2.0 - 0.16


def triangle_area(mesh):
    t = mesh.cells_dict["triangle"]
    p = mesh.points
    return 0.5 * np.abs(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])[:, 2]).sum()


def test_mesh_a_poly_file_with_bounds(tmp_path):
    src = tmp_path / "plate.poly"
    area = square_with_hole_poly(src)
    out = tmp_path / "plate.vtu"
    r = run("mesh", src, "-o", out, "--min-angle", "30", "--max-area", "0.01", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    back = meshio.read(out)
    assert triangle_area(back) == pytest.approx(area, rel=1e-12)
    assert report["triangles"] == len(back.cells_dict["triangle"])
    assert report["quality"]["min_angle"]["worst"] >= 30 - 1e-6
    assert "gmsh:geometrical" in back.cell_data and "gmsh:dim_tags" in back.point_data


def test_mesh_a_planar_mesh_file_in_its_own_plane(tmp_path):
    m = tri_grid(3, 2)
    R = np.array([[1, 0, 0], [0, np.cos(0.7), -np.sin(0.7)], [0, np.sin(0.7), np.cos(0.7)]])
    m.points = m.points @ R.T + [0, 0, 5]
    src = tmp_path / "tilted.obj"
    meshio.write(src, m.to_meshio())
    out = tmp_path / "out.vtu"
    r = run("mesh", src, "-o", out, "--size", "0.1")
    assert r.returncode == 0, r.stderr
    back = meshio.read(out)
    assert np.abs((back.points - [0, 0, 5]) @ R[:, 2]).max() < 1e-9  # still in the tilted plane


def test_mesh_refuses_non_planar_and_open_input(tmp_path):
    m = tri_grid(2, 2)
    m.points[4, 2] = 0.3
    bumpy = tmp_path / "bumpy.obj"
    meshio.write(bumpy, m.to_meshio())
    r = run("mesh", bumpy, "-o", tmp_path / "o.vtu")
    assert r.returncode == 2 and "not planar" in r.stderr and r.stderr.count("\n") == 1
    line = tmp_path / "open.vtu"
    meshio.write(line, meshio.Mesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], float), [("line", np.array([[0, 1], [1, 2]]))]))
    r = run("mesh", line, "-o", tmp_path / "o.vtu")
    assert r.returncode == 2 and r.stderr.startswith("error:") and "Traceback" not in r.stderr


def test_mesh_frontal_gives_near_equilateral_triangles(tmp_path):
    src = tmp_path / "plate.poly"
    area = square_with_hole_poly(src)
    out = tmp_path / "plate.vtu"
    r = run("mesh", src, "-o", out, "--method", "frontal", "--size", "0.05", "--json")
    assert r.returncode == 0, r.stderr
    q = json.loads(r.stdout)["quality"]
    assert q["radius_ratio"]["mean"] > 0.98 and q["min_angle"]["worst"] > 30
    assert triangle_area(meshio.read(out)) == pytest.approx(area, rel=1e-9)


def icosphere_stl(path, subdivisions=2):
    """A unit icosphere as an STL file (outward triangles)."""
    t = (1 + 5 ** 0.5) / 2
    V = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    V = [np.array(v, float) / np.linalg.norm(v) for v in V]
    for _ in range(subdivisions):
        mid, out = {}, []

        def m(a, b):
            if (a, b) not in mid:
                p = V[a] + V[b]
                V.append(p / np.linalg.norm(p))
                mid[(a, b)] = mid[(b, a)] = len(V) - 1
            return mid[(a, b)]
        for a, b, c in F:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        F = out
    meshio.write(path, meshio.Mesh(np.array(V), [("triangle", np.array(F))]))


def test_mesh_a_closed_stl_into_tetrahedra(tmp_path):
    src = tmp_path / "ball.stl"
    icosphere_stl(src)
    out = tmp_path / "ball.msh"
    r = run("mesh", src, "-o", out, "--dim", "3", "--size", "0.25", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    back = meshio.read(out)
    assert report["tetrahedra"] == len(back.cells_dict["tetra"]) > 100
    assert report["quality"]["min_dihedral"]["worst"] >= 10.7


def test_mesh_a_closed_stl_on_a_graded_octree(tmp_path):
    """--graded: fewer tetrahedra than the uniform lattice at the same --size, inside the same angle bounds;
    refused with one line for other methods and in 2D."""
    src = tmp_path / "ball.stl"
    icosphere_stl(src, 3)
    counts = {}
    for extra in ([], ["--graded"]):
        out = tmp_path / "ball.msh"
        r = run("mesh", src, "-o", out, "--dim", "3", "--size", "0.08", "--json", *extra)
        assert r.returncode == 0, r.stderr
        report = json.loads(r.stdout)
        assert report["quality"]["min_dihedral"]["worst"] >= 10.7
        counts[bool(extra)] = report["tetrahedra"]
    assert counts[True] < 0.9 * counts[False]
    for bad in (["--dim", "3", "--method", "delaunay", "--graded"], ["--graded"]):
        r = run("mesh", src, "-o", tmp_path / "o.msh", *bad)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--graded" in r.stderr, r.stderr


def test_mesh_refuses_an_open_surface_in_3d_with_one_line(tmp_path):
    src = tmp_path / "open.stl"
    icosphere_stl(src, 1)
    m = meshio.read(src)
    meshio.write(src, meshio.Mesh(m.points, [("triangle", m.cells_dict["triangle"][1:])]))
    r = run("mesh", src, "-o", tmp_path / "o.msh", "--dim", "3")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "open boundary edges" in r.stderr
    r = run("mesh", src, "-o", tmp_path / "o.msh", "--method", "octree")
    assert r.returncode == 2 and "--dim 3" in r.stderr


def test_mesh_a_closed_stl_by_the_advancing_front(tmp_path):
    """--dim 3 --method aft: positive tetrahedra whose faces used once are exactly the input triangles (the
    advancing front keeps the surface as given), filling the polyhedron's volume."""
    src = tmp_path / "ball.stl"
    icosphere_stl(src, 1)
    out = tmp_path / "ball.msh"
    r = run("mesh", src, "-o", out, "--dim", "3", "--method", "aft", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    back = meshio.read(out)
    T, P = back.cells_dict["tetra"], back.points
    assert report["method"] == "aft" and report["tetrahedra"] == len(T) > 10
    vol = np.einsum("ij,ij->i", np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), P[T[:, 3]] - P[T[:, 0]])
    assert vol.min() > 0
    F = np.sort(T[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3), axis=1)
    faces, counts = np.unique(F, axis=0, return_counts=True)
    surf = meshio.read(src)
    S = surf.points[surf.cells_dict["triangle"]]
    once = {tuple(sorted(map(tuple, np.round(P[f], 9).tolist()))) for f in faces[counts == 1]}
    given = {tuple(sorted(map(tuple, np.round(t, 9).tolist()))) for t in S}
    assert once == given and counts.max() == 2
    enclosed = np.einsum("ij,ij->i", S[:, 0], np.cross(S[:, 1], S[:, 2])).sum() / 6.0
    assert vol.sum() / 6.0 == pytest.approx(enclosed, rel=1e-9)
    r = run("mesh", src, "-o", tmp_path / "o.msh", "--dim", "3", "--method", "aft", "--radius-edge", "1.5")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--radius-edge" in r.stderr


def test_mesh_a_closed_stl_by_delaunay_refinement(tmp_path):
    """--dim 3 --method delaunay: the tetrahedra fill the ball's polyhedron exactly (its volume), every
    tetrahedron meets the radius-edge bound or was improved past it, and the options are checked."""
    src = tmp_path / "ball.stl"
    icosphere_stl(src)
    out = tmp_path / "ball.vtu"
    r = run("mesh", src, "-o", out, "--dim", "3", "--method", "delaunay", "--radius-edge", "1.5", "--json")
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    back = meshio.read(out)
    T = back.cells_dict["tetra"]
    assert report["method"] == "delaunay" and report["tetrahedra"] == len(T) > 50
    P = back.points
    vol = np.einsum("ij,ij->i", np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), P[T[:, 3]] - P[T[:, 0]])
    assert vol.min() > 0
    surf = meshio.read(src)
    S = surf.points[surf.cells_dict["triangle"]]
    enclosed = np.einsum("ij,ij->i", S[:, 0], np.cross(S[:, 1], S[:, 2])).sum() / 6.0
    assert vol.sum() / 6.0 == pytest.approx(enclosed, rel=1e-9)
    for bad, says in ((["--method", "octree", "--radius-edge", "1.5"], "--radius-edge"),
                      (["--method", "delaunay", "--radius-edge", "0.8"], "radius-edge"),
                      (["--method", "delaunay", "--min-angle", "30"], "--min-angle"),
                      (["--method", "octree", "--no-merge"], "--no-merge")):
        r = run("mesh", src, "-o", tmp_path / "o.msh", "--dim", "3", *bad)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and says in r.stderr, r.stderr


def test_mesh_a_closed_stl_without_coplanar_merging(tmp_path):
    """--no-merge keeps every input triangle a facet: on a cube cut into a grid the boundary then refines the
    input triangles (Steiner points where the tetrahedralisation takes the squares' other diagonals), while by
    default the squares are re-split and no point goes on the surface."""
    from test_stuffing import cube

    src = tmp_path / "cube.stl"
    c = cube(n=3)
    meshio.write(src, meshio.Mesh(c.points, [("triangle", c.cells[0].data)]))
    reports = {}
    for extra in ([], ["--no-merge"]):
        out = tmp_path / f"cube{len(extra)}.vtu"
        r = run("mesh", src, "-o", out, "--dim", "3", "--method", "delaunay", "--json", *extra)
        assert r.returncode == 0, r.stderr
        reports[len(extra)] = json.loads(r.stdout)
        back = meshio.read(out)
        reports[len(extra)]["boundary"] = len(back.cells_dict["triangle"])
    assert "planar quadrilaterals split" in " ".join(reports[0]["input"])
    assert "planar quadrilaterals" not in " ".join(reports[1]["input"])
    assert reports[0]["boundary"] == len(c.cells[0].data) < reports[1]["boundary"]
    r = run("mesh", src, "-o", tmp_path / "o.msh", "--no-merge")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--no-merge" in r.stderr, r.stderr
