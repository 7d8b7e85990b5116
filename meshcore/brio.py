"""Spatial sort for incremental construction: BRIO rounds, each along a Hilbert curve.

Amenta, Choi and Rote ("Incremental constructions con BRIO", 2003) insert
points in rounds of doubling size: every point lands in the last round with
probability 1/2, in the one before with probability 1/4, and so on, so each
round is a random sample of the points still to come.  That keeps the
randomized-incremental bound on the expected work (no adversarial orders),
while inside a round the points follow a space-filling curve, so that
consecutive insertions are close in space and in memory: the point-location
walk from the previous insertion is short.  This is the order CGAL's
``spatial_sort`` produces; here each round is ordered by its Hilbert index on a
grid over the bounding box (16 to 32 cells per axis per mean point spacing,
at most 2^20), and successive rounds run the curve in alternating directions
so that a round starts near where the previous one ended.  Points sharing a
grid cell are re-sorted on a finer curve over their own bounding box when
there are more than a few of them, recursively, so clustered input keeps
short walks.

Deterministic given ``seed``.  All in numba: a hash per point for its round,
a table walk for its curve index and an LSD radix sort, O(n) for evenly
spread points; crowded cells add a comparison sort of their own points.
"""

import numpy as np
from numba import njit

HILBERT_BITS = 20  # at most, per axis: a 40-bit curve index, the round number above it in an int64
MIN_FIRST_ROUND = 64  # the first round holds every point not drawn into a later one
CROWDED_CELL = 16  # a grid cell with more points than this is re-sorted on a finer curve


def _hilbert_table():
    """Two levels of the Hilbert recursion as a 4-state machine.

    The transform applied to the lower bits is always a composition of a
    transposition and a reflection of both axes, and these commute, so the
    state is two flags (transpose, reflect) and composing them is XOR.  One
    level maps (state, x bit, y bit) to a 2-bit curve digit and a new state;
    the table chains two levels: entry ``state << 4 | x2 << 2 | y2`` (x2, y2
    two bits of each coordinate) holds the 4-bit digit and the state after.
    """
    def level(state, xb, yb):
        swap, refl = state >> 1, state & 1
        rx, ry = (yb, xb) if swap else (xb, yb)
        rx, ry = rx ^ refl, ry ^ refl
        if ry == 0:
            swap ^= 1
            refl ^= rx
        return (3 * rx) ^ ry, swap << 1 | refl

    digit = np.zeros(64, dtype=np.int64)
    nxt = np.zeros(64, dtype=np.int64)
    for state in range(4):
        for x2 in range(4):
            for y2 in range(4):
                d1, s1 = level(state, x2 >> 1, y2 >> 1)
                d2, s2 = level(s1, x2 & 1, y2 & 1)
                digit[state << 4 | x2 << 2 | y2] = d1 << 2 | d2
                nxt[state << 4 | x2 << 2 | y2] = s2
    return digit, nxt


_HILBERT_DIGIT, _HILBERT_NEXT = _hilbert_table()


@njit(cache=True, nogil=True)
def _bounds(xy):
    """(xmin, ymin, xmax, ymax) of an (n, 2) array."""
    x0 = xy[0, 0]
    y0 = xy[0, 1]
    x1 = x0
    y1 = y0
    for i in range(1, xy.shape[0]):
        x = xy[i, 0]
        y = xy[i, 1]
        x0 = min(x0, x)
        x1 = max(x1, x)
        y0 = min(y0, y)
        y1 = max(y1, y)
    return x0, y0, x1, y1


@njit(cache=True, nogil=True)
def _mix64(z):
    """A 64-bit bijective hash (splitmix64's finalizer): point i's random bits for a seed."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True)
def _hilbert_index(x, y, bits, state, digit, nxt):
    """Index of cell (x, y) on a 2^bits grid (bits even) along the curve entered in ``state``.

    The quadrant recursion from the top bit down, two levels (four bits of
    index) per table lookup and no data-dependent branch.  Returns the index
    and the state inside the cell, which orients a finer curve through it.
    """
    d = np.int64(0)
    for b in range(bits - 2, -1, -2):
        j = (state << 4) | (((x >> b) & 3) << 2) | ((y >> b) & 3)
        d = (d << 4) | digit[j]
        state = nxt[j]
    return d, state


@njit(cache=True, nogil=True)
def _grid_cell(v, lo, scale, top):
    c = np.int64((v - lo) * scale)
    return min(max(c, 0), top)


@njit(cache=True, nogil=True)
def _distance(base, i, last):
    """How many rounds before the last point i goes: the trailing zero bits of its hash, at most ``last``
    (geometric, P(k >= j) = 2^-j)."""
    h = _mix64(base + np.uint64(i))
    k = 0
    while k < last and (h & np.uint64(1)) == np.uint64(0):
        k += 1
        h >>= np.uint64(1)
    return k


@njit(cache=True, nogil=True)
def _brio_keys(xy, lo_x, lo_y, scale, bits, last, seed, digit, nxt):
    """Sort key of each point: its BRIO round, then its Hilbert index on a 2^bits grid.

    Round: the number k of trailing zero bits of a hash of (seed, i) is
    geometric, P(k >= j) = 2^-j, and the point goes to round last - min(k, last).
    Odd-distance rounds (k odd) run the curve backwards.
    """
    n = xy.shape[0]
    top = (np.int64(1) << bits) - 1
    total = np.int64(1) << (2 * bits)
    keys = np.empty(n, dtype=np.int64)
    base = _mix64(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(1))
    for i in range(n):
        k = _distance(base, i, last)
        x = _grid_cell(xy[i, 0], lo_x, scale, top)
        y = _grid_cell(xy[i, 1], lo_y, scale, top)
        d, _ = _hilbert_index(x, y, bits, np.int64(0), digit, nxt)
        if (k & 1) == 1:
            d = total - 1 - d
        keys[i] = (np.int64(last - k) << (2 * bits)) | d
    return keys


@njit(cache=True, nogil=True)
def _radix_argsort(keys, nbits):
    """Stable argsort of non-negative int64 keys below 2^nbits (LSD radix, digits of at most 11 bits).

    Returns (permutation, sorted keys).
    """
    n = keys.shape[0]
    passes = max(1, (nbits + 10) // 11)
    digit = (nbits + passes - 1) // passes
    nb = 1 << digit
    mask = nb - 1
    idx = np.arange(n).astype(np.int64)
    tmp = np.empty(n, dtype=np.int64)
    k = keys.copy()
    ktmp = np.empty(n, dtype=np.int64)
    count = np.empty(nb, dtype=np.int64)
    shift = 0
    while shift < nbits:
        for b in range(nb):
            count[b] = 0
        for i in range(n):
            count[(k[i] >> shift) & mask] += 1
        total = 0
        for b in range(nb):
            c = count[b]
            count[b] = total
            total += c
        for i in range(n):
            b = (k[i] >> shift) & mask
            j = count[b]
            count[b] = j + 1
            ktmp[j] = k[i]
            tmp[j] = idx[i]
        k, ktmp = ktmp, k
        idx, tmp = tmp, idx
        shift += digit
    return idx, k


@njit(cache=True, nogil=True)
def _sub_bits(m):
    """Even grid resolution for refining a crowded cell of m points: about 4 cells per point per axis."""
    b = 2
    while (np.int64(1) << b) < 4 * m and b < 2 * (HILBERT_BITS // 2):
        b += 2
    return b


@njit(cache=True, nogil=True)
def _refine_crowded_cells(xy, order, skeys, bits, last, lo_x, lo_y, scale, digit, nxt, crowd):
    """Re-sort, on a finer curve, every run of more than ``crowd`` points that share a grid cell.

    A cell's points are re-indexed on a grid over their own bounding box, the
    curve entering it in the state the parent curve has in that cell (and
    running backwards in backward rounds), recursively while a sub-cell is
    still crowded.  Clustered input thus gets the resolution it needs, and
    uniform input (no crowded cell) pays one scan.
    """
    lo_run, hi_run = _crowded_runs(skeys, crowd)
    if lo_run.shape[0] == 0:
        return
    top = (np.int64(1) << bits) - 1
    cap = 2 * lo_run.shape[0] + 16
    st_lo = np.empty(cap, dtype=np.int64)
    st_hi = np.empty(cap, dtype=np.int64)
    st_state = np.empty(cap, dtype=np.int64)
    st_rev = np.empty(cap, dtype=np.int64)
    sp = 0
    for r in range(lo_run.shape[0]):
        i = lo_run[r]
        p = order[i]
        _, state = _hilbert_index(_grid_cell(xy[p, 0], lo_x, scale, top),
                                  _grid_cell(xy[p, 1], lo_y, scale, top), bits, np.int64(0), digit, nxt)
        st_lo[sp] = i
        st_hi[sp] = hi_run[r]
        st_state[sp] = state
        st_rev[sp] = (last - (skeys[i] >> (2 * bits))) & 1
        sp += 1
    while sp > 0:
        sp -= 1
        a = st_lo[sp]
        b = st_hi[sp]
        state0 = st_state[sp]
        rev = st_rev[sp]
        m = b - a
        x0 = xy[order[a], 0]
        y0 = xy[order[a], 1]
        x1 = x0
        y1 = y0
        for q in range(a + 1, b):
            p = order[q]
            x0 = min(x0, xy[p, 0])
            x1 = max(x1, xy[p, 0])
            y0 = min(y0, xy[p, 1])
            y1 = max(y1, xy[p, 1])
        extent = max(x1 - x0, y1 - y0)
        if extent == 0.0:  # coincident points: nothing to order
            continue
        sb = _sub_bits(m)
        stop = (np.int64(1) << sb) - 1
        stotal = np.int64(1) << (2 * sb)
        sscale = stop / extent
        sub = np.empty(m, dtype=np.int64)
        substate = np.empty(m, dtype=np.int64)
        for q in range(m):
            p = order[a + q]
            d, s2 = _hilbert_index(_grid_cell(xy[p, 0], x0, sscale, stop), _grid_cell(xy[p, 1], y0, sscale, stop),
                                   sb, state0, digit, nxt)
            sub[q] = stotal - 1 - d if rev else d
            substate[q] = s2
        perm = np.argsort(sub, kind="mergesort")
        seg = order[a:b].copy()
        for q in range(m):
            order[a + q] = seg[perm[q]]
        q = 0
        while q < m:
            r = q + 1
            while r < m and sub[perm[r]] == sub[perm[q]]:
                r += 1
            if r - q > crowd:
                if sp == cap:
                    cap *= 2
                    st_lo = _grow(st_lo, cap)
                    st_hi = _grow(st_hi, cap)
                    st_state = _grow(st_state, cap)
                    st_rev = _grow(st_rev, cap)
                st_lo[sp] = a + q
                st_hi[sp] = a + r
                st_state[sp] = substate[perm[q]]
                st_rev[sp] = rev
                sp += 1
            q = r


@njit(cache=True, nogil=True)
def _crowded_runs(skeys, crowd):
    """[start, end) of every run of more than ``crowd`` equal sorted keys."""
    n = skeys.shape[0]
    lo = np.empty(n // (crowd + 1) + 1, dtype=np.int64)
    hi = np.empty_like(lo)
    count = 0
    i = 0
    while i < n:
        j = i + 1
        while j < n and skeys[j] == skeys[i]:
            j += 1
        if j - i > crowd:
            lo[count] = i
            hi[count] = j
            count += 1
        i = j
    return lo[:count], hi[:count]


@njit(cache=True, nogil=True)
def _grow(arr, cap):
    out = np.empty(cap, dtype=arr.dtype)
    for i in range(arr.shape[0]):
        out[i] = arr[i]
    return out


def _rounds_for(n, min_first=MIN_FIRST_ROUND):
    """Index of the last round: rounds 0..last, the last holding about n/2 points."""
    if n <= min_first:
        return 0
    return int(np.floor(np.log2(n / min_first)))


def grid_bits(n):
    """Hilbert grid resolution per axis (even): 16 to 32 cells per uniform point spacing, at most 20."""
    b = int(np.ceil(0.5 * np.log2(max(n, 2)))) + 4
    return min(HILBERT_BITS, max(8, b + (b & 1)))


@njit(cache=True, nogil=True)
def _last_round(n):
    """``_rounds_for(n)`` in integers: the largest k with MIN_FIRST_ROUND 2^k <= n (0 for n <= MIN_FIRST_ROUND)."""
    k = 0
    while n >= (np.int64(MIN_FIRST_ROUND) << (k + 1)):
        k += 1
    return k


@njit(cache=True, nogil=True)
def _grid_bits(n):
    """``grid_bits(n)`` in integers: b = ceil(log2(n) / 2) + 4 (the least k with 4^k >= n, plus 4), made even,
    clamped to [8, HILBERT_BITS]."""
    k = 0
    while (np.int64(1) << (2 * k)) < max(n, 2):
        k += 1
    b = k + 4
    return min(HILBERT_BITS, max(8, b + (b & 1)))


@njit(cache=True, nogil=True)
def _order(xy, seed, digit, nxt):
    """``brio_order`` of a contiguous (n, 2) float64 array, as one kernel (``seed`` already cut to 32 bits)."""
    n = xy.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    x0, y0, x1, y1 = _bounds(xy)
    extent = max(x1 - x0, y1 - y0)
    bits = _grid_bits(n)
    scale = ((np.int64(1) << bits) - 1) / extent if extent > 0 else 0.0
    last = _last_round(n)
    keys = _brio_keys(xy, x0, y0, scale, bits, last, seed, digit, nxt)
    m = max(last, 1)
    length = 0
    while m > 0:  # m.bit_length()
        length += 1
        m >>= 1
    order, skeys = _radix_argsort(keys, 2 * bits + length)
    _refine_crowded_cells(xy, order, skeys, bits, last, x0, y0, scale, digit, nxt, CROWDED_CELL)
    return order


def brio_order(points, seed=0):
    """The insertion order (an int64 permutation) of (n, 2) points: BRIO rounds along a Hilbert curve."""
    xy = np.ascontiguousarray(points, dtype=np.float64)
    return _order(xy, int(seed) & 0xFFFFFFFF, _HILBERT_DIGIT, _HILBERT_NEXT)


# -- three dimensions -------------------------------------------------------------------------------

HILBERT_BITS_3D = 17  # per axis: a 51-bit curve index, the round number above it


@njit(cache=True, nogil=True)
def _hilbert_index_3d(x, y, z, bits):
    """Index of cell (x, y, z) on a 2^bits grid along the 3D Hilbert curve (Skilling's transpose method:
    undo the excess work of the Gray-coded rotations level by level, then read the bits interleaved)."""
    X0, X1, X2 = x, y, z
    m = np.int64(1) << (bits - 1)
    q = m
    while q > 1:
        p = q - 1
        # axis 0, then 1, then 2: invert where the bit is set, else exchange the low bits with axis 0
        if X0 & q:
            X0 ^= p
        if X1 & q:
            X0 ^= p
        else:
            t = (X0 ^ X1) & p
            X0 ^= t
            X1 ^= t
        if X2 & q:
            X0 ^= p
        else:
            t = (X0 ^ X2) & p
            X0 ^= t
            X2 ^= t
        q >>= 1
    X1 ^= X0
    X2 ^= X1
    t = np.int64(0)
    q = m
    while q > 1:
        if X2 & q:
            t ^= q - 1
        q >>= 1
    X0 ^= t
    X1 ^= t
    X2 ^= t
    d = np.int64(0)
    for b in range(bits - 1, -1, -1):
        d = (d << 3) | (((X0 >> b) & 1) << 2) | (((X1 >> b) & 1) << 1) | ((X2 >> b) & 1)
    return d


@njit(cache=True, nogil=True)
def _brio_keys_3d(p, lo, scale, bits, last, seed):
    """Round (as in ``_brio_keys``), then the 3D Hilbert index, run backwards in odd-distance rounds."""
    n = p.shape[0]
    top = (np.int64(1) << bits) - 1
    total = np.int64(1) << (3 * bits)
    keys = np.empty(n, dtype=np.int64)
    base = _mix64(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(1))
    for i in range(n):
        k = _distance(base, i, last)
        x = _grid_cell(p[i, 0], lo[0], scale, top)
        y = _grid_cell(p[i, 1], lo[1], scale, top)
        z = _grid_cell(p[i, 2], lo[2], scale, top)
        d = _hilbert_index_3d(x, y, z, bits)
        if (k & 1) == 1:
            d = total - 1 - d
        keys[i] = (np.int64(last - k) << (3 * bits)) | d
    return keys


def brio_order_3d(points, seed=0):
    """The insertion order (an int64 permutation) of (n, 3) points: BRIO rounds along a 3D Hilbert curve
    on a grid of about 8 cells per point per axis (at most 2^17)."""
    p = np.ascontiguousarray(points, dtype=np.float64)
    n = len(p)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    extent = float((hi - lo).max())
    bits = int(min(HILBERT_BITS_3D, max(4, np.ceil(np.log2(max(n, 2)) / 3) + 3)))
    scale = ((1 << bits) - 1) / extent if extent > 0 else 0.0
    last = _rounds_for(n)
    keys = _brio_keys_3d(p, lo, scale, bits, last, int(seed) & 0xFFFFFFFF)
    nbits = 3 * bits + max(last, 1).bit_length()
    return _radix_argsort(keys, nbits)[0]
