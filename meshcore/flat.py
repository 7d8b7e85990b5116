"""Flat-array building blocks the numba kernels share: growable arrays and a binary min-heap.

Kernels keep their data in flat numpy arrays that grow by doubling (amortised
O(1) per item) and return the possibly new array, so the caller rebinds it:
``a = grow(a, n + 1)``.  The heap holds (key, id, stamp) in three parallel
arrays and pops the least key first, ties broken by the smaller id when
``by_id`` (else as the sift happens to leave them, which some kernels were
tuned on); a kernel that wants the largest key pushes -key, and ``stamp``
lets it skip entries that went stale since.
"""

import numpy as np
from numba import njit

_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def grow(a, need):
    """``a`` when it holds ``need`` items, else a copy at least twice as long (the tail uninitialised)."""
    if need <= a.shape[0]:
        return a
    b = np.empty(max(need, 2 * a.shape[0]), dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


@njit(**_JIT)
def grow_rows(a, need):
    """``grow`` for a 2D array: at least ``need`` rows."""
    if need <= a.shape[0]:
        return a
    b = np.empty((max(need, 2 * a.shape[0]), a.shape[1]), dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


@njit(**_JIT)
def _before(hk, hi, j, key, ident, by_id):
    """Entry j comes strictly before (key, ident)."""
    return hk[j] < key or (by_id and hk[j] == key and hi[j] < ident)


@njit(**_JIT)
def heap_push(hk, hi, hs, n, key, ident, stamp, by_id):
    """Add (key, ident, stamp) to the heap of n entries; returns (hk, hi, hs, n + 1), grown when full."""
    hk = grow(hk, n + 1)
    hi = grow(hi, n + 1)
    hs = grow(hs, n + 1)
    i = n
    while i > 0:
        par = (i - 1) // 2
        if _before(hk, hi, par, key, ident, by_id) or (not by_id and hk[par] == key):
            break
        hk[i] = hk[par]
        hi[i] = hi[par]
        hs[i] = hs[par]
        i = par
    hk[i] = key
    hi[i] = ident
    hs[i] = stamp
    return hk, hi, hs, n + 1


@njit(**_JIT)
def heap_pop(hk, hi, hs, n, by_id):
    """Remove the least entry; returns (key, ident, stamp, n - 1).  n must be positive."""
    key0, ident0, stamp0 = hk[0], hi[0], hs[0]
    n -= 1
    key, ident, stamp = hk[n], hi[n], hs[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _before(hk, hi, c + 1, hk[c], hi[c], by_id):
            c += 1
        if not _before(hk, hi, c, key, ident, by_id):
            break
        hk[i] = hk[c]
        hi[i] = hi[c]
        hs[i] = hs[c]
        i = c
    if n > 0:
        hk[i] = key
        hi[i] = ident
        hs[i] = stamp
    return key0, ident0, stamp0, n


@njit(cache=True, nogil=True, inline="always")
def sort3(x, y, z):
    """The three integers in ascending order (three compare-and-swaps): the key of an unordered triple, such
    as a tetrahedron's face."""
    if x > y:
        x, y = y, x
    if y > z:
        y, z = z, y
    if x > y:
        x, y = y, x
    return x, y, z


@njit(**_JIT)
def hold(*arrays):
    """Nothing, compiled away.  A kernel helper ends by passing its arrays here so that all of them stay live
    to its end; numba then drops their references in one place, its refcount pruning removes the pairs, and
    the helper costs no atomic increments (a helper with nested branches or several exits otherwise pays two
    per array per call: docs/refine.md, "What made it slow")."""
