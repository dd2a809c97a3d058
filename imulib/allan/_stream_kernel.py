"""The compiled loops of :func:`imulib.allan.adev_stream` for integer records (raw counts).

For counts the phase P of the centred record (P[0] = 0, P[j+1] = P[j] + x[j] − mu0) is a sum
of integers, exact in float64 while |P| < 2**53, and so is every second difference
D_m[i] = (P[i+2m] − P[i+m]) − (P[i+m] − P[i]). The record is walked once, a block at a time:

* :func:`build_phase` turns the block's counts into its phase, and the counts that lie m and
  2m behind it (read again from the source for the long lags) into theirs, each continued
  exactly from the last value of the previous block (``carry``): every phase sample is built
  once per stream, never from a cache;
* :func:`lag_block` adds, for every τ = m samples, the squares D_m² of the terms whose
  leading index i + 2m falls in the block, and the lag-1 noise-identification sums of
  :class:`imulib.allan.ci.NoiseIdAccumulator` at every m-th index.

The noise identification needs, per τ, the cluster sums y_k = P[(k+1)m] − P[km] and their
first and second differences; at a leading index p = e·m these are P[p] − P[p−m] (y_{e−1}),
D_m[(e−2)m] (the first difference y_{e−1} − y_{e−2}) and its change from the previous one:
the same exact integers, whose running sums (Σv, Σv², Σ v_k v_{k+1}, Σ t_k v_k, first, last;
the fields of ``ci._Lag1Sums``) are kept in counts and scaled once at the end.

Compiled with numba (:mod:`imulib.jit`, ``nogil``): each block is 27 lagged passes for
octave τ over the same phase, which NumPy would spend four array passes on per τ (and the
noise identification a dozen more), and a recursion (the phase; the lag products) that NumPy
cannot express without temporaries. The sums of squares are pairwise (error O(log n · ε)).
The main thread builds the next block's phase while two threads run the τ of the current
one. The readable counterpart is
the phase-window implementation in :mod:`imulib.allan.stream` (``_StreamedPhase`` and
``_LagSums``), which the tests compare with this one.
"""

from __future__ import annotations

import numpy as np

from imulib.jit import njit

#: A τ's state (float64, in counts) carried from block to block: its sum of squares, then
#: for the noise identification Σy², Σ y_k y_{k+1}, Σy, Σ t_k y_k, first and last y (the
#: cluster sums); Σd², Σ d_k d_{k+1}, first and last d (their first differences); the same
#: for the second differences; and the number of y so far.
STATE = ("sumsq", "q0", "lag0", "s0", "st0", "first0", "last0", "q1", "lag1", "first1",
         "last1", "q2", "lag2", "first2", "last2", "count")  # fmt: skip
N_STATE = len(STATE)


@njit
def build_phase(raw, raw_start, P, P_start, carry, n, mu0):
    """Phase of each stream s over one block: ``P[P_start[s] + u + 1]`` = ``carry[s]`` +
    Σ_{v ≤ u} (``raw[raw_start[s] + v]`` − mu0) for u < n, exactly (int64, then float64);
    ``carry`` becomes the last value (``P[P_start[s]]`` holds the carried one already)."""
    for s in range(raw_start.size):
        c = carry[s]
        counts = raw[raw_start[s] : raw_start[s] + n]
        phase = P[P_start[s] + 1 : P_start[s] + 1 + n]
        for u in range(n):
            c += np.int64(counts[u]) - mu0
            phase[u] = np.float64(c)
        carry[s] = c


@njit
def pairwise_sum(work, n):
    """Σ work[:n] by pairwise summation (the upper half folded onto the lower one until one
    value is left: error O(log n · ε), and each fold is an elementwise loop that compiles to
    SIMD instructions without reordering any addition). Overwrites ``work``."""
    if n <= 0:
        return 0.0
    while n > 1:
        h = n // 2
        low, high = work[:h], work[n - h : n]
        for i in range(h):
            low[i] = low[i] + high[i]
        n -= h
    return work[0]


@njit
def sum_squares(p0, p1, p2, work):
    """Σ_u D², D = (p0[u] − p1[u]) − (p1[u] − p2[u]), by pairwise summation: the first two
    levels of the tree are formed in the elementwise (SIMD) loop, each ``work[u]`` being the
    sum of the squares at u in the four quarters, then :func:`pairwise_sum`."""
    n = p0.size
    q = n // 4
    a0, a1, a2, a3 = p0[:q], p0[q : 2 * q], p0[2 * q : 3 * q], p0[3 * q : 4 * q]
    b0, b1, b2, b3 = p1[:q], p1[q : 2 * q], p1[2 * q : 3 * q], p1[3 * q : 4 * q]
    c0, c1, c2, c3 = p2[:q], p2[q : 2 * q], p2[2 * q : 3 * q], p2[3 * q : 4 * q]
    for u in range(q):
        d0 = (a0[u] - b0[u]) - (b0[u] - c0[u])
        d1 = (a1[u] - b1[u]) - (b1[u] - c1[u])
        d2 = (a2[u] - b2[u]) - (b2[u] - c2[u])
        d3 = (a3[u] - b3[u]) - (b3[u] - c3[u])
        work[u] = (d0 * d0 + d1 * d1) + (d2 * d2 + d3 * d3)
    for u in range(4 * q, n):
        d = (p0[u] - p1[u]) - (p1[u] - p2[u])
        work[u - 3 * q] = d * d
    return pairwise_sum(work, n - 3 * q)


@njit
def _noise_sums(p, pm, step, centre, first_e, st):
    """The noise-identification values of one τ at the leading indices p = e·m of the block,
    ``p[::step]`` and ``pm[::step]`` (P[e·m] and P[(e−1)·m], e = first_e, first_e + 1, ...),
    appended to its running sums in ``st`` (columns :data:`STATE`), in counts.

    y_{e−1} = P[em] − P[(e−1)m]; its first difference D_m[(e−2)m] = y_{e−1} − y_{e−2} and the
    second one are differences of integers, exact. Σ y² and the lag products are accumulated;
    n and the plain sums of the differences follow from the count and first/last values
    (telescoping). Two loops (the sequence; its differences) keep every running sum in a
    register."""
    q0, l0, s0, t0, y_prev, t = st[1], st[2], st[3], st[4], st[6], st[15]
    tc = t - centre
    k = 0
    if first_e == 1:
        st[5] = y_prev = p[0] - pm[0]
        q0, s0, t0, tc, k = y_prev * y_prev, y_prev, tc * y_prev, tc + 1.0, step
    for u in range(k, p.size, step):
        y = p[u] - pm[u]
        q0 += y * y
        l0 += y_prev * y
        s0 += y
        t0 += tc * y
        tc += 1.0
        y_prev = y
    st[1], st[2], st[3], st[4], st[15] = q0, l0, s0, t0, tc + centre
    _difference_sums(p, pm, step, first_e, st)
    st[6] = y_prev


@njit
def _difference_sums(p, pm, step, first_e, st):
    """The first and second differences' part of :func:`_noise_sums` (before ``st[6]``, the
    last y of the previous block, is updated)."""
    q1, l1, d_prev, q2, l2, dd_prev, y_prev = st[7], st[8], st[10], st[11], st[12], st[14], st[6]
    u, e = 0, first_e
    while e <= 3 and u < p.size:  # the first values of each level
        y = p[u] - pm[u]
        if e >= 2:
            d = y - y_prev
            q1 += d * d
            if e == 2:
                st[9] = d
            else:
                l1 += d_prev * d
                dd = d - d_prev
                q2 += dd * dd
                st[13] = dd_prev = dd
            d_prev = d
        y_prev = y
        u += step
        e += 1
    for v in range(u, p.size, step):
        y = p[v] - pm[v]
        d = y - y_prev
        q1 += d * d
        l1 += d_prev * d
        dd = d - d_prev
        q2 += dd * dd
        l2 += dd_prev * dd
        dd_prev = dd
        d_prev = d
        y_prev = y
    st[7], st[8], st[10], st[11], st[12], st[14] = q1, l1, d_prev, q2, l2, dd_prev


@njit
def _lagged(window, b0, rows, offset, row, lo, n):
    """P[p − offset] for the leading indices p = j0 + 1 + u, lo ≤ u < n: from the window
    (``row`` < 0) or from the phase row that starts at ``rows[row]``."""
    if row < 0:
        return window[b0 - offset + lo : b0 - offset + n]
    return rows[row + 1 + lo : row + 1 + n]


@njit
def lag_block(window, b0, rows, ms, row1, row2, n, j0, N, state, work):
    """Every τ of ``ms`` over one block: the leading indices p = j0 + 1 + u, u < n, whose phase
    is ``window[b0 + u]``; P[p − m] and P[p − 2m] come from the window too, or from the phase
    rows at ``rows[row1[q]]`` and ``rows[row2[q]]`` (see :func:`_lagged`). Adds to
    ``state[q]`` (:data:`STATE`) the sum of squares of the terms p − 2m ≥ 0 in the block and
    the noise-identification sums; ``work`` is scratch of at least n."""
    for q in range(ms.size):
        m = ms[q]
        lo = max(0, 2 * m - 1 - j0)
        if lo < n:
            p1 = _lagged(window, b0, rows, m, row1[q], lo, n)
            p2 = _lagged(window, b0, rows, 2 * m, row2[q], lo, n)
            state[q, 0] += sum_squares(window[b0 + lo : b0 + n], p1, p2, work)
        u = (m - (j0 + 1) % m) % m  # the first leading index p = j0 + 1 + u divisible by m
        if u < n:
            _noise_sums(window[b0 + u : b0 + n], _lagged(window, b0, rows, m, row1[q], u, n),
                        m, 0.5 * (N // m - 1), (j0 + 1 + u) // m, state[q])  # fmt: skip
