"""Planar domains and Triangle's .poly files.

PlanarDomain: validation names the offending item in one sentence; the
default markers are model edges (each wholly on the boundary or wholly
inside); closed loops and nesting are found; ``from_loops`` finds holes by
nesting and puts each seed inside its hole and outside the islands in it
(checked by point-in-polygon on random polygons).  .poly: exact round trips
in both numberings, comments anywhere, Triangle's rules for missing fields,
a companion .node file, errors with line numbers, and Triangle's own
example files read as Triangle reads them.
"""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshcore import MeshError
from meshcore.domain import PlanarDomain, hole_seeds, inside, interior_point, model_edges, nesting, polygon_area
from meshcore.poly import dumps_poly, loads_poly, read_poly, write_poly

SQ = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
HOLE = np.array([[1, 1], [1, 3], [3, 3], [3, 1]], float)


def ring_segments(start, k):
    i = np.arange(k)
    return np.column_stack([start + i, start + (i + 1) % k])


def in_ring(p, ring):
    """Independent even-odd test (a ray to +x), for points far from the edges."""
    x, y = p
    c = False
    for (x0, y0), (x1, y1) in zip(ring, np.roll(ring, -1, axis=0)):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            c = not c
    return c


# -- construction and validation ----------------------------------------------------------------


def test_fields_are_coerced():
    d = PlanarDomain(SQ.tolist(), ring_segments(0, 4).tolist(), holes=None, regions=[[1, 1, 5]])
    assert d.points.dtype == np.float64 and d.points.shape == (4, 2)
    assert d.segments.dtype == np.int64 and d.segment_markers.dtype == np.int32
    assert d.holes.shape == (0, 2) and d.regions.shape == (1, 4)
    assert d.regions[0].tolist() == [1, 1, 5, 0]  # a region without an area bound
    assert d.point_markers is None


@pytest.mark.parametrize("kwargs, words", [
    (dict(points=[[0, 0], [1, np.nan], [0, 1]], segments=[[0, 1], [1, 2], [2, 0]]), "Point 1 has a NaN"),
    (dict(points=[[0, 0], [1, np.inf], [0, 1]], segments=[[0, 1], [1, 2], [2, 0]]), "infinite"),
    (dict(points=SQ, segments=[[0, 1], [1, 2], [2, 7], [3, 0]]), "Segment 2 refers to point 7, but the domain has 4"),
    (dict(points=SQ, segments=[[0, 1], [-1, 2]]), "Segment 1 refers to point -1"),
    (dict(points=SQ, segments=[[0, 1], [1, 1], [1, 2]]), "Segment 1 has zero length: both ends are point 1"),
    (dict(points=np.vstack([SQ, [[4, 0]]]), segments=[[0, 1], [1, 4]]), "points 1 and 4 coincide"),
    (dict(points=SQ, segments=[[0, 1], [1, 2], [2, 3]]), "no closed loop"),
    (dict(points=SQ), "no segments"),
    (dict(points=SQ, segments=ring_segments(0, 4), segment_markers=[1, 2]), "2 segment markers for 4 segments"),
    (dict(points=SQ, segments=[[0, 1.5], [1, 2], [2, 0]]), "whole numbers"),
    (dict(points=SQ, segments=ring_segments(0, 4), holes=[[np.nan, 0]]), "hole seed 0"),
    (dict(points=SQ, segments=ring_segments(0, 4), regions=[[0, 0, 1, 1], [np.nan, 0, 1, 1]]), "region seed 1"),
    (dict(points=SQ[:, :1], segments=ring_segments(0, 4)), "(k, 2)"),
    (dict(points=SQ, segments=ring_segments(0, 4), point_markers=[1, 2, 3]), "3 point markers for 4 points"),
])
def test_validation_sentences(kwargs, words):
    with pytest.raises(MeshError, match=words.replace("(", r"\(").replace(")", r"\)")):
        PlanarDomain(**kwargs)


def test_open_chains_with_a_loop_elsewhere_are_fine():
    pts = np.vstack([SQ, [[5, 5], [6, 6], [7, 5]]])
    seg = np.vstack([ring_segments(0, 4), [[4, 5], [5, 6]]])
    d = PlanarDomain(pts, seg)
    assert d.has_cycle() and len(d.closed_loops()) == 1


# -- model edges, loops, nesting ------------------------------------------------------------------


def test_default_markers_are_model_edges():
    # a square cut by an interface between two boundary vertices: three model edges
    pts = np.array([[0, 0], [2, 0], [4, 0], [4, 4], [2, 4], [0, 4]], float)
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]])
    mk = model_edges(pts, seg)
    assert mk.tolist() == [1, 2, 2, 2, 1, 1, 3]
    # two separate loops: one edge each, whatever the segment order
    pts2 = np.vstack([SQ, HOLE])
    seg2 = np.vstack([ring_segments(0, 4), ring_segments(4, 4)])[[0, 4, 1, 5, 2, 6, 3, 7]]
    assert model_edges(pts2, seg2).tolist() == [1, 2, 1, 2, 1, 2, 1, 2]
    # coincident points are one vertex: a loop given with a repeated point is still one edge
    pts3 = np.vstack([SQ, SQ[:1]])
    seg3 = np.array([[0, 1], [1, 2], [2, 3], [3, 4]])
    assert model_edges(pts3, seg3).tolist() == [1, 1, 1, 1]
    # a T-junction splits the loop it touches
    pts4 = np.vstack([SQ, [[2, 0], [2, 2]]])
    seg4 = np.array([[0, 4], [4, 1], [1, 2], [2, 3], [3, 0], [4, 5]])
    assert len(np.unique(model_edges(pts4, seg4))) == 2  # the loop (split at no other junction) and the stub
    assert PlanarDomain(pts4, seg4).segment_markers.tolist() == model_edges(pts4, seg4).tolist()


def test_closed_loops_and_nesting():
    pts = np.vstack([SQ, HOLE, [[5, 5], [6, 5]]])
    seg = np.vstack([ring_segments(0, 4), ring_segments(4, 4), [[8, 9]]])
    loops = PlanarDomain(pts, seg).closed_loops()
    assert sorted(sorted(lp.tolist()) for lp in loops) == [[0, 1, 2, 3], [4, 5, 6, 7]]
    for lp in loops:  # each consecutive pair is a segment
        pairs = {tuple(sorted(p)) for p in zip(lp, np.roll(lp, -1))}
        assert pairs <= {tuple(sorted(s)) for s in seg.tolist()}
    # a branching network holds no simple loop
    pts2 = np.array([[0, 0], [2, 0], [4, 0], [4, 4], [2, 4], [0, 4]], float)
    seg2 = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 0], [1, 4]])
    assert PlanarDomain(pts2, seg2).closed_loops() == []
    box = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    rings = [box * 12, box * 6 + 3, box * 4 + 4, box * 2 + 5]  # four nested squares
    assert nesting(rings).tolist() == [0, 1, 2, 3]
    assert nesting(rings[::-1]).tolist() == [3, 2, 1, 0]
    assert nesting([SQ, HOLE, HOLE + 10]).tolist() == [0, 1, 0]
    assert polygon_area(SQ) == 16.0 and polygon_area(SQ[::-1]) == -16.0
    assert inside(np.array([[2, 2], [5, 5], [0.5, 2]]), SQ).tolist() == [True, False, True]


def test_from_loops_finds_holes_by_nesting():
    outer = SQ * 3                                 # 0..12
    hole = np.array([[2, 2], [10, 2], [10, 10], [2, 10]], float)
    island = np.array([[4, 4], [8, 4], [8, 8], [4, 8]], float)
    lake = np.array([[5, 5], [7, 5], [6, 7]], float)
    d = PlanarDomain.from_loops([outer, hole, island, lake])
    assert len(d.holes) == 2
    h_hole, h_lake = d.holes
    assert in_ring(h_hole, hole) and not in_ring(h_hole, island)
    assert in_ring(h_lake, lake)
    assert d.segment_markers.tolist() == [1] * 4 + [2] * 4 + [3] * 4 + [4] * 3
    # explicit seeds are kept as given; an empty list means none
    assert PlanarDomain.from_loops([outer, hole], holes=[[3, 3]]).holes.tolist() == [[3, 3]]
    assert len(PlanarDomain.from_loops([outer, hole], holes=[]).holes) == 0
    # a closing repeated point is dropped; markers per loop; extra free points
    d2 = PlanarDomain.from_loops([np.vstack([SQ, SQ[:1]])], markers=[7], points=[[1, 1], [2, 3]])
    assert len(d2.points) == 6 and d2.segments.tolist() == ring_segments(0, 4).tolist()
    assert d2.segment_markers.tolist() == [7] * 4


@pytest.mark.parametrize("loops, words", [
    ([], "No loop"),
    ([SQ[:2]], "Loop 0 has 2 distinct points"),
    ([SQ, np.zeros((4, 3))], "Loop 1 must be"),
])
def test_from_loops_errors(loops, words):
    with pytest.raises(MeshError, match=words):
        PlanarDomain.from_loops(loops)


@st.composite
def star_with_islands(draw):
    """A spiky star-shaped polygon around c (gaps below 137 degrees, so it holds the disc of radius 0.11)
    and up to three small pentagons near c, apart."""
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(5, 40))
    ang = (np.arange(n) + 0.05 + 0.9 * rng.random(n)) * 2 * np.pi / n
    rad = 0.3 + 0.7 * rng.random(n)
    c = rng.normal(0, 5, 2)
    ring = c + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    five = np.column_stack([np.cos(np.arange(5) * 1.2566), np.sin(np.arange(5) * 1.2566)])
    k = draw(st.integers(0, 3))
    turn = rng.random() * 2 * np.pi
    kids = [c + 0.055 * np.array([np.cos(turn + 2.0944 * j), np.sin(turn + 2.0944 * j)]) + 0.025 * five
            for j in range(k)]
    return ring, kids


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(star_with_islands())
def test_interior_point_is_inside_and_outside_islands(case):
    ring, kids = case
    p = interior_point(ring, kids)
    assert in_ring(p, ring)
    assert not any(in_ring(p, k) for k in kids)
    big = ring.mean(axis=0) + 5 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    seeds = hole_seeds([big, ring] + kids)
    assert len(seeds) == 1 and in_ring(seeds[0], ring) and not any(in_ring(seeds[0], k) for k in kids)


# -- .poly files -----------------------------------------------------------------------------------


def sample_domain():
    rng = np.random.default_rng(0)
    pts = np.vstack([SQ, HOLE, rng.random((3, 2)) * 0.5 + 3.3]) + rng.normal(0, 1e-9, (11, 2))
    seg = np.vstack([ring_segments(0, 4), ring_segments(4, 4)])
    return PlanarDomain(pts, seg, segment_markers=[1, 1, 2, 3, 10, 10, 10, -4], holes=[[2, 2]],
                        regions=[[0.5, 0.5, 3.5, 0.01], [3.7, 3.7, -1.25, -1]],
                        point_markers=np.arange(11) % 3)


@pytest.mark.parametrize("first", [0, 1])
def test_poly_round_trip_is_exact(first, tmp_path):
    d = sample_domain()
    path = tmp_path / "d.poly"
    write_poly(d, path, first=first, comment="a test domain\nsecond line")
    text = path.read_text()
    assert text.startswith("# a test domain\n# second line\n")
    assert text.splitlines()[2].split()[0] == "11" and text.splitlines()[3].split()[0] == str(first)
    e = read_poly(path)
    for name in ("points", "segments", "segment_markers", "holes", "regions", "point_markers"):
        assert np.array_equal(getattr(d, name), getattr(e, name)), name
    assert dumps_poly(e, first) == dumps_poly(d, first)


def test_poly_without_regions_or_point_markers():
    d = PlanarDomain.from_loops([SQ, HOLE])
    e = loads_poly(dumps_poly(d))
    assert e.point_markers is None and len(e.regions) == 0
    assert np.array_equal(e.holes, d.holes) and np.array_equal(e.segment_markers, d.segment_markers)


TEXT = """
# A square with a square hole, Triangle's layout.
  8 2 1 1     # vertices, dimension, attributes, markers
 1   0 0  9.5  5
 2   4 0  9.5  5
 3   4 4  9.5  5
 4   0 4  9.5  5

# the hole
 5   1 1  0.0  6
 6   1 3  0   6
 7   3 3  0   6
 8   3 1  0
 8 1
 1 1 2 11
 2 2 3 11
 3 3 4
 4 4 1 11
 5 5 6 12 # inline comment
 6 6 7 12
 7 7 8 12
 8 8 5 12
 1
 1 2 2
 2
 1 0.5 0.5 7 0.25
 2 3.5 3.5 0.05
"""


def test_poly_reads_comments_markers_and_triangles_rules():
    d = loads_poly(TEXT)
    assert d.points.tolist() == np.vstack([SQ, HOLE]).tolist()
    assert d.segments.tolist() == np.vstack([ring_segments(0, 4), ring_segments(4, 4)]).tolist()
    assert d.segment_markers.tolist() == [11, 11, 0, 11, 12, 12, 12, 12]  # a missing marker is 0
    assert d.point_markers.tolist() == [5, 5, 5, 5, 6, 6, 6, 0]
    assert d.holes.tolist() == [[2, 2]]
    # a region line without an area bound uses its attribute for both (Triangle's reading)
    assert d.regions.tolist() == [[0.5, 0.5, 7, 0.25], [3.5, 3.5, 0.05, 0.05]]


def test_poly_zero_based_and_no_markers():
    text = "4 2 0 0\n0 0 0\n1 1 0\n2 1 1\n3 0 1\n4 0\n0 0 1\n1 1 2\n2 2 3\n3 3 0\n0\n"
    d = loads_poly(text)
    assert d.segments.tolist() == ring_segments(0, 4).tolist()
    assert d.segment_markers.tolist() == [1, 1, 1, 1]  # none given: one model edge
    assert len(d.regions) == 0 and d.point_markers is None


def test_poly_with_a_node_file(tmp_path):
    (tmp_path / "sq.node").write_text("# vertices\n4 2 0 0\n1 0 0\n2 1 0\n3 1 1\n4 0 1\n")
    (tmp_path / "sq.poly").write_text("0 2 0 0\n4 0\n1 1 2\n2 2 3\n3 3 4\n4 4 1\n0\n")
    d = read_poly(tmp_path / "sq.poly")
    assert d.points.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert d.segments.tolist() == ring_segments(0, 4).tolist()
    with pytest.raises(MeshError, match="its .node file"):
        loads_poly("0 2 0 0\n4 0\n1 1 2\n0\n")


@pytest.mark.parametrize("text, words", [
    ("4 3 0 0\n", "dimension 3"),
    ("4 2 0 0\n1 0 0\n2 1 0\n", "ends before vertex 3"),
    ("3 2 0 0\n1 0 0\n2 1 x\n3 0 1\n", r"line 3: 'x' in vertex 2 is not a number"),
    ("3 2 0 0\n1 0 0\n2 1\n3 0 1\n", r"line 3: vertex 2 needs 3 numbers, found 2"),
    ("3 2 0 0\n1 0 0\n2 1 0\n3 0 1\n3 0\n1 1 2\n2 2 3\n3 3 9\n0\n", r"line 8: segment 3 refers to vertex 9"),
    ("3 2 0 0\n1 0 0\n2 1 0\n3 0 1\n2.5 0\n", "whole number"),
    ("3 2 0 0\n1 0 0\n2 1 0\n3 0 1\n3 0\n1 1 2\n2 2 3\n3 3 1\n", "ends before the hole header"),
])
def test_poly_errors_name_the_line(text, words):
    with pytest.raises(MeshError, match=words):
        loads_poly(text, name="t.poly")


def test_read_poly_missing_file(tmp_path):
    with pytest.raises(MeshError, match="Cannot read"):
        read_poly(tmp_path / "nothing.poly")


def triangle_data():
    triangle = pytest.importorskip("triangle")
    path = Path(triangle.__file__).parent / "data"
    if not (path / "A.poly").exists():
        pytest.skip("Triangle's example files are not installed")
    return triangle, path


@pytest.mark.parametrize("name", ["A", "box", "double_hex", "double_hex2", "double_hex3", "face", "la",
                                  "square_circle_hole"])
def test_reads_triangles_example_files(name):
    triangle, path = triangle_data()
    d = read_poly(path / f"{name}.poly")
    ref = triangle.load(str(path), name)
    assert np.array_equal(d.points, ref["vertices"])
    assert np.array_equal(d.segments, ref["segments"])
    if "segment_markers" in ref:
        assert np.array_equal(d.segment_markers, ref["segment_markers"].ravel())
    if "holes" in ref:
        assert np.array_equal(d.holes, ref["holes"])
    if "vertex_markers" in ref:
        assert np.array_equal(d.point_markers, ref["vertex_markers"].ravel())


def test_triangles_example_details():
    _, path = triangle_data()
    a = read_poly(path / "A.poly")
    assert a.points.shape == (29, 2) and a.segments.shape == (29, 2) and a.holes.tolist() == [[0.47, -0.5]]
    assert a.segments[0].tolist() == [28, 0]  # "1 29 1", numbered from 1
    box = read_poly(path / "box.poly")
    assert box.point_markers[3] == 33 and box.segment_markers.tolist() == [5, 0, 0, 10, 0]
    la = read_poly(path / "la.poly")  # regions written as x y area: attribute and bound the same
    assert la.regions[0].tolist() == [6, -0.2, 0.05, 0.05]


def test_with_split_segments_is_the_full_constructor_less_the_cycle_check():
    # the boundary discretisation builds its domain this way; it must equal the validated construction
    from meshcore.tri.boundary import discretise

    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    d = PlanarDomain.from_loops([sq, 0.25 + 0.5 * sq], regions=[[0.1, 0.1, 3.0, 0.01]])
    d.point_markers = np.arange(len(d.points), dtype=np.int32)
    cut = discretise(d, lambda p: np.full(len(p), 0.1))
    full = PlanarDomain(cut.points, cut.segments, cut.segment_markers, d.holes, d.regions, cut.point_markers)
    for name in ("points", "segments", "segment_markers", "holes", "regions", "point_markers"):
        assert np.array_equal(getattr(cut, name), getattr(full, name)), name
    assert len(cut.segments) == 40 + 20
    with pytest.raises(MeshError, match="zero length"):  # the graph check still runs
        d.with_split_segments(cut.points, np.vstack([cut.segments, [[3, 3]]]),
                              np.append(cut.segment_markers, 1), cut.point_markers)
