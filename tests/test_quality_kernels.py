"""The numba kernels of meshcore.quality_kernels compute the numpy definitions.

``measure`` calls a kernel for the metrics in ``quality._FAST``; the numpy
function in ``METRICS[name].kernel`` is the definition.  On random, inverted and
degenerate elements (collapsed nodes, nodes on a small integer lattice, which
makes collinear and coplanar corners, flattened elements) the two give the same
NaN and the same sign everywhere, and the same value to 1e-12 relative.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from meshcore import Mesh, MeshError
from meshcore import quality as q
from meshes import hex_grid, quad_grid, tet_grid, tri_grid

SETTINGS = settings(max_examples=60, deadline=None)
N = 8  # elements per example
CASES = [(t, name) for t, names in q._FAST.items() for name in names]


def block_mesh(t, X):
    X = np.asarray(X, dtype=float)
    m, k, _ = X.shape
    return Mesh(X.reshape(-1, 3), [(t, np.arange(m * k).reshape(m, k))])


@st.composite
def elements(draw, t):
    """(N, k, 3) elements of type t: perturbed ideal ones (often inverted), lattice ones, with
    collapsed nodes and flattened coordinates mixed in, at a random scale and position."""
    k = len(q.REFERENCE[t])
    kind = draw(st.sampled_from(["perturbed", "lattice"]))
    if kind == "perturbed":
        amp = draw(st.sampled_from([0.05, 0.4, 1.5]))
        d = draw(hnp.arrays(np.float64, (N, k, 3), elements=st.floats(-amp, amp, allow_nan=False, width=64)))
        X = q.REFERENCE[t][None] + d
    else:
        X = draw(hnp.arrays(np.int64, (N, k, 3), elements=st.integers(0, 2))).astype(float)
    planar = t in q.TYPES_2D and draw(st.booleans())
    for e in range(N):
        how = draw(st.sampled_from(["keep", "keep", "collapse", "flatten", "mirror", "point"]))
        if how == "collapse":
            i, j = draw(st.integers(0, k - 1)), draw(st.integers(0, k - 1))
            X[e, i] = X[e, j]
        elif how == "flatten":
            X[e, :, draw(st.integers(0, 2))] = draw(st.sampled_from([0.0, 0.7]))
        elif how == "mirror":
            X[e, :, 0] *= -1.0
        elif how == "point":
            X[e] = X[e, 0]
    if planar:
        X[:, :, 2] = 0.0
    scale = 10.0 ** draw(st.integers(-3, 3))
    shift = np.array(draw(st.lists(st.floats(-10, 10), min_size=3, max_size=3)))
    return X * scale + shift * scale


def assert_same(fast, ref, name):
    assert fast.dtype == ref.dtype == np.float64
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(ref), err_msg=name)
    np.testing.assert_array_equal(np.sign(fast), np.sign(ref), err_msg=name)
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=0, err_msg=name)


@pytest.mark.parametrize("t,name", CASES)
@SETTINGS
@given(data=st.data())
def test_kernel_is_the_numpy_definition(t, name, data):
    X = data.draw(elements(t))
    normal = None
    if t in q.TYPES_2D:
        normal = data.draw(st.sampled_from([None, "one", "each"]))
        if normal == "one":
            normal = np.array([0.0, 0.0, 1.0])
        elif normal == "each":
            normal = data.draw(hnp.arrays(np.float64, (N, 3), elements=st.floats(-1, 1, width=64)))
    ref = q.METRICS[name].kernel(t, X, None if normal is None else np.broadcast_to(normal, (N, 3)))
    fast = q.measure(block_mesh(t, X), name, normal=normal)
    assert_same(fast, ref, name)


@pytest.mark.parametrize("t", q._FAST_SIZE)
@SETTINGS
@given(data=st.data())
def test_sizes_are_the_numpy_definition(t, data):
    X = data.draw(elements(t))
    m = block_mesh(t, X)
    assert_same(q.element_sizes(m), q._element_size(t, X), "element_sizes")
    desired = np.full(N, 0.3)
    assert_same(q.measure(m, "size_deviation", size=0.3), q._size_deviation(t, X, None, desired), "size_deviation")


@pytest.mark.parametrize("mesh", [tri_grid(30, 20, jitter=0.45), quad_grid(25, 20, jitter=0.45), tet_grid(6),
                                  hex_grid(6)], ids=["triangles", "quads", "tets", "hexes"])
def test_kernels_read_shared_nodes_through_the_connectivity(mesh):
    mesh = mesh.copy()
    mesh.points = mesh.points + np.random.default_rng(3).uniform(-0.05, 0.05, mesh.points.shape)
    b = mesh.cells[mesh.element_blocks()[0]]
    for name in q._FAST[b.type]:
        assert_same(q.measure(mesh, name), q.METRICS[name].kernel(b.type, mesh.points[b.data], None), name)
        assert_same(q.measure_cells(name, b.type, mesh.points, b.data), q.measure(mesh, name), name)
    with pytest.raises(MeshError, match="no kernel"):
        q.measure_cells("valence", b.type, mesh.points, b.data)


def test_importing_quality_imports_no_numba():
    code = "import sys, meshcore.quality as q; q.METRICS; print('numba' in sys.modules)"
    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "False"
