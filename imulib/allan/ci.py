"""Confidence intervals of the Allan deviation: noise identification, edf and χ² bounds.

As allantools splits it (``allantools.ci``): the noise type at each τ is identified by the
lag-1 autocorrelation method (Riley & Greenhall 2004, :func:`identify_noise`, streamed by
:class:`NoiseIdAccumulator`); the equivalent degrees of freedom follow from it by Greenhall &
Riley (2003) (:func:`edf_greenhall`) or the closed forms of NIST SP 1065 Table 5
(:func:`edf_table5`); the interval is the χ² one of SP 1065 eq. 45 (:func:`chi2_interval`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy.special

from ._checks import dot

#: Probability content of a ±1σ Gaussian interval, erf(1/√2) ≈ 0.6827 (the "68 %" interval).
ONE_SIGMA = math.erf(1.0 / math.sqrt(2.0))
#: Fewest cluster averages the lag-1 autocorrelation noise identification is used with.
MIN_NOISE_ID_POINTS = 30
#: Longest cluster sequence identified as one array; longer ones go in pieces of ID_PIECE.
WHOLE_ID_MAX = 2**22
ID_PIECE = 2**20


class _Lag1Sums:
    """Running sums of a sequence s_k from which its lag-1 autocorrelation follows exactly.

    Kept as sums (not the sequence) so that a record streamed in pieces gives the same
    answer as the whole array: n, Σs, Σs², Σ s_k s_{k+1}, first and last value, and Σ t_k s_k
    with the centred index t_k = k − (L−1)/2 (for the linear detrend of level 0).
    """

    __slots__ = ("n", "s", "s2", "lag", "st", "first", "last")

    def __init__(self) -> None:
        self.n = 0
        self.s = self.s2 = self.lag = self.st = 0.0
        self.first = self.last = 0.0

    def add(self, a: np.ndarray, t0: float | None = None, ar: np.ndarray | None = None) -> None:
        if a.size == 0:
            return
        if self.n == 0:
            self.first = float(a[0])
        else:
            self.lag += self.last * float(a[0])
        total = float(a.sum())
        self.lag += dot(a[:-1], a[1:])
        self.s += total
        self.s2 += dot(a, a)
        if t0 is not None:
            if ar is None:
                ar = np.arange(a.size, dtype=np.float64)
            self.st += t0 * total + dot(ar, a)
        self.n += a.size
        self.last = float(a[-1])

    def r1(self, detrend: bool) -> float | None:
        """Lag-1 autocorrelation, mean removed (detrend=False) or line removed (True)."""
        L = self.n
        if L < 3:
            return None
        if detrend:
            c = 0.5 * (L - 1)
            stt = (L - 1) * L * (L + 1) / 12.0
            a = self.s / L
            b = self.st / stt
            den = self.s2 - a * self.s - b * self.st
            y0, yl = self.first, self.last
            cross = (
                a * (self.s - yl)
                + b * (self.st - c * yl)
                + b * (self.s - yl)
                + a * (self.s - y0)
                + b * (self.st + c * y0)
                - b * (self.s - y0)
            )
            fit = (
                (L - 1) * a * a - 2 * a * b * c + b * b * (stt - c * c) + b * ((L - 1) * a - b * c)
            )
            num = self.lag - cross + fit
        else:
            mean = self.s / L
            den = self.s2 - self.s * mean
            num = self.lag - mean * (2 * self.s - self.first - self.last) + (L - 1) * mean * mean
        if not (math.isfinite(num) and math.isfinite(den)) or den <= 0.0:
            return None
        return num / den


def _alpha_from_r1(r1: float, d: int) -> tuple[bool, int]:
    """Decision rule of Riley & Greenhall (2004) for frequency-like data, dmax = 2 (ADEV)."""
    delta = r1 / (1.0 + r1) if r1 > -1.0 else -math.inf
    if delta < 0.25 or d == 2:
        # A sample ρ₁ below −1/2 (δ < −1) would give α = +3; the power laws stop at ±2 / −4.
        alpha = 2 - 2 * d if not math.isfinite(delta) else int(-np.rint(2.0 * delta)) - 2 * d
        return True, min(2, max(-4, alpha))
    return False, 0


class NoiseIdAccumulator:
    """Lag-1 noise identification of one τ, fed the cluster sums in consecutive pieces.

    All three levels (the sequence, its first and its second difference) are summed as the
    pieces arrive, since which one decides is only known at the end.
    """

    def __init__(self, length: int) -> None:
        self.length = length
        self.offset = -0.5 * (length - 1)
        self.levels = (_Lag1Sums(), _Lag1Sums(), _Lag1Sums())
        self.prev: list[float | None] = [None, None]  # last value fed to levels 0 and 1
        self.ar = np.empty(0)
        self.bufs = [np.empty(0), np.empty(0)]

    def add(self, y: np.ndarray) -> None:
        y = np.ascontiguousarray(y, dtype=np.float64)
        n = y.size
        if n == 0:
            return
        if self.ar.size < n:
            self.ar = np.arange(n, dtype=np.float64)
            self.bufs = [np.empty(n), np.empty(n)]
        self.levels[0].add(y, self.offset, self.ar[:n])
        self.offset += n
        seq = y
        for lvl in (1, 2):
            if seq.size == 0:
                break
            prev = self.prev[lvl - 1]
            buf = self.bufs[lvl - 1]
            if prev is None:
                d = np.subtract(seq[1:], seq[:-1], out=buf[: seq.size - 1])
            else:
                d = buf[: seq.size]
                d[0] = seq[0] - prev
                np.subtract(seq[1:], seq[:-1], out=d[1:])
            self.prev[lvl - 1] = float(seq[-1])
            self.levels[lvl].add(d)
            seq = d

    def lag1_autocorrelations(self) -> tuple[float | None, float | None, float | None]:
        """ρ₁ of the sequence (line removed), of its first and of its second difference."""
        return tuple(level.r1(detrend=d == 0) for d, level in enumerate(self.levels))

    def alpha(self) -> int | None:
        """The identified α, or None (too few clusters, or no decision possible)."""
        if self.length < MIN_NOISE_ID_POINTS:
            return None
        for d in range(3):
            r1 = self.levels[d].r1(detrend=d == 0)
            if r1 is None:
                return None
            done, alpha = _alpha_from_r1(r1, d)
            if done:
                return alpha
        return None  # pragma: no cover - d == 2 always decides


def identify_noise(y: np.ndarray, *, level0: _Lag1Sums | None = None) -> int | None:
    """Power-law exponent α of the noise in the sequence ``y`` (Riley & Greenhall 2004).

    The lag-1 autocorrelation decision described in :mod:`imulib.allan`, on a whole array:
    the same result as :class:`NoiseIdAccumulator` fed ``y`` in pieces, differencing only when
    needed. None if ``y`` has fewer than ``MIN_NOISE_ID_POINTS`` values or no decision is
    possible (a constant sequence). ``level0``, if given, holds the sums of ``y`` itself
    (:class:`_Lag1Sums` with the centred index), already computed by the caller.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> white = rng.standard_normal(1000)
    >>> identify_noise(white), identify_noise(white.cumsum())  # white FM, random-walk FM
    (0, -2)
    """
    L = y.size
    if L < MIN_NOISE_ID_POINTS:
        return None
    s = np.ascontiguousarray(y, dtype=np.float64)
    for d in range(3):
        if d == 0 and level0 is not None:
            sums = level0  # the caller's sums of y itself (identify_clusters)
        else:
            sums = _Lag1Sums()
            sums.add(s, -0.5 * (L - 1) if d == 0 else None)
        r1 = sums.r1(detrend=d == 0)
        if r1 is None:
            return None
        done, alpha = _alpha_from_r1(r1, d)
        if done:
            return alpha
        s = np.diff(s)
    return None  # pragma: no cover


def identify_clusters(
    p: np.ndarray,
    m: int,
    L: int,
    *,
    whole_max: int = WHOLE_ID_MAX,
    piece: int = ID_PIECE,
    level0_sums=None,
) -> int | None:
    """Noise type α from the L cluster sums P[(k+1)m] − P[km] (m × the cluster means).

    ``p`` is the phase (cumulative sum) of the record. Sequences of more than ``whole_max``
    clusters are fed to a :class:`NoiseIdAccumulator` in pieces of ``piece`` clusters, so that
    memory stays bounded; the decision is the same as on the whole sequence. ``level0_sums``,
    if given, is a function (p, m, L) → (Σ y_k², Σ y_k y_(k+1), Σ_(j=1)^(L−1) P[jm]) of the
    cluster sums y (the compiled pass of :mod:`imulib.allan.deviation`); the sequence y itself
    is then built only if level 0 does not decide.
    """
    if L < MIN_NOISE_ID_POINTS:
        return None
    if L <= whole_max:
        y = None
        if level0_sums is None:
            y = p[m : L * m + 1 : m] - p[: L * m : m]
            s2, lag, inner = dot(y, y), dot(y[:-1], y[1:]), float(p[m : (L - 1) * m + 1 : m].sum())
        else:
            s2, lag, inner = (float(v) for v in level0_sums(p, m, L))
        # Level 0 straight from the phase: Σ y_k = P[Lm] − P[0] telescopes, and by parts
        # Σ k y_k = (L − 1) P[Lm] − Σ_{j=1}^{L−1} P[jm], so no index ramp is built.
        level0 = _Lag1Sums()
        level0.n, level0.first = L, float(p[m] - p[0])
        level0.last = float(p[L * m] - p[(L - 1) * m])
        level0.s = float(p[L * m] - p[0])
        level0.s2, level0.lag = s2, lag
        level0.st = (L - 1) * float(p[L * m]) - inner - 0.5 * (L - 1) * level0.s
        if y is None:
            r1 = level0.r1(detrend=True)
            if r1 is None:
                return None
            done, alpha = _alpha_from_r1(r1, 0)
            if done:
                return alpha
            y = p[m : L * m + 1 : m] - p[: L * m : m]
        return identify_noise(y, level0=level0)
    # Very long records: in pieces, as adev_stream does, so memory stays bounded.
    acc = NoiseIdAccumulator(L)
    step = piece
    for k0 in range(0, L, step):
        k1 = min(k0 + step, L)
        acc.add(p[(k0 + 1) * m : k1 * m + 1 : m] - p[k0 * m : (k1 - 1) * m + 1 : m])
    return acc.alpha()


def fill_alpha(ids: Sequence[int | None]) -> tuple[np.ndarray, np.ndarray]:
    measured = np.array([a is not None for a in ids], dtype=bool)
    alpha = np.zeros(len(ids), dtype=np.int64)
    if not measured.any():
        return alpha, measured  # nothing identifiable: assume white (α = 0), flagged
    idx = np.flatnonzero(measured)
    values = np.array([ids[i] for i in idx], dtype=np.int64)
    # Nearest identified τ on the short side, else on the long side.
    pos = np.searchsorted(idx, np.arange(len(ids)), side="right") - 1
    alpha = np.where(pos >= 0, values[np.clip(pos, 0, None)], values[0])
    return alpha.astype(np.int64), measured


def alpha_to_mu(alpha: np.ndarray) -> np.ndarray:
    # SP 1065 Table: μ = −α − 1 for α ≤ 1 except that both PM types give μ = −2.
    return np.where(alpha >= 1, -2, -alpha - 1).astype(np.int64)


# Greenhall & Riley (2003), Tables 2 and 3, column d = 2 (Allan variance).
_GREENHALL_TABLE2_D2 = {
    1: (790.0, 410.0),
    0: (2.0 / 3.0, 1.0 / 3.0),
    -1: (0.852, 0.375),
    -2: (1.079, 0.368),
}
_GREENHALL_TABLE3_D2_ALPHA1 = (15.23, 12.0)
_J_MAX = 100


def _sw(t: np.ndarray, alpha: int) -> np.ndarray:
    """Generalised autocovariance of the continuous power-law process (Greenhall eq. 7)."""
    at = np.abs(t)
    if alpha == 2:
        return -at
    if alpha == 0:
        return at**3
    if alpha == -2:
        return -(at**5)
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = np.where(at > 0, np.log(np.where(at > 0, at, 1.0)), 0.0)
    if alpha == 1:
        return t * t * lg
    if alpha == -1:
        return -(t**4) * lg
    raise ValueError(
        f"alpha must be in -2..2 for the Allan variance, got {alpha}"
    )  # pragma: no cover


def _sx(t: np.ndarray, F: np.ndarray | None, alpha: int) -> np.ndarray:
    """Greenhall eq. 8; F = None stands for F = ∞, the limit sw(t, α + 2)."""
    if F is None:
        return _sw(t, alpha + 2)
    return F * F * (2.0 * _sw(t, alpha) - _sw(t - 1.0 / F, alpha) - _sw(t + 1.0 / F, alpha))


def _sz(t: np.ndarray, F: np.ndarray | None, alpha: int) -> np.ndarray:
    """Greenhall eq. 9 for d = 2."""
    return (
        6.0 * _sx(t, F, alpha)
        - 4.0 * _sx(t - 1.0, F, alpha)
        - 4.0 * _sx(t + 1.0, F, alpha)
        + _sx(t - 2.0, F, alpha)
        + _sx(t + 2.0, F, alpha)
    )


def _inv_edf_sum(J, M, S, F, alpha: int, norm=None) -> np.ndarray:
    """Greenhall eq. 10 divided by M·sz(0)² (or by ``norm``), vectorised over rows (τ).

    J ≤ J_MAX; F is an array of finite filter factors or None for F = ∞.
    """
    J, M, S = (np.asarray(v, dtype=np.float64) for v in (J, M, S))
    j = np.arange(1, int(J.max()), dtype=np.float64)[None, :]
    Fc = None if F is None else np.asarray(F, dtype=np.float64)[:, None]
    szj = _sz(j / S[:, None], Fc, alpha)
    inner = np.where(j < J[:, None], 2.0 * (1.0 - j / M[:, None]) * szj * szj, 0.0).sum(axis=1)
    Fr = None if F is None else np.asarray(F, dtype=np.float64)
    sz0 = _sz(np.zeros_like(S), Fr, alpha)
    szJ = _sz(J / S, Fr, alpha)
    total = sz0**2 + (1.0 - J / M) * szJ * szJ + inner
    return total / (M * sz0**2) if norm is None else total / norm


def edf_greenhall(alpha: np.ndarray, m: np.ndarray, n_phase: int, overlapping: bool) -> np.ndarray:
    """Equivalent degrees of freedom of the (overlapping) Allan variance, Greenhall & Riley 2003.

    Unmodified variance (F = m), d = 2; stride S = m (overlapping) or 1. ``n_phase`` is the
    number of phase points, N + 1 for N rate samples. α must lie in -2..2.
    """
    alpha = np.asarray(alpha, dtype=np.int64)
    m = np.asarray(m, dtype=np.float64)
    S = m.copy() if overlapping else np.ones_like(m)
    L = 1.0 + 2.0 * m
    M = 1.0 + np.floor(S * (n_phase - L) / m)
    J = np.minimum(M, 3.0 * S)
    r = M / S
    inv = np.full(m.shape, np.nan)
    for a in np.unique(alpha):
        a = int(a)
        rows = alpha == a
        if a == 2:  # case 4 (the basic sum of case 1 at m = 1 gives the same numbers)
            K = np.ceil(r[rows])
            rr, MM = r[rows], M[rows]
            small = 1.0 + np.where(K >= 2, (16.0 / 18.0) * (1.0 - 1.0 / rr), 0.0)
            large = 35.0 / 18.0 - 1.0 / rr
            inv[rows] = np.where(K <= 2, small, large) / MM
            continue
        direct = rows & (J <= _J_MAX)
        table = rows & (J > _J_MAX) & (r > 3.0)
        capped = rows & (J > _J_MAX) & (r <= 3.0)
        if a == 1:  # case 3, flicker PM
            if direct.any():
                inv[direct] = _inv_edf_sum(J[direct], M[direct], S[direct], m[direct], 1)
            b0, b1 = _GREENHALL_TABLE3_D2_ALPHA1
            if table.any():
                a0, a1 = _GREENHALL_TABLE2_D2[1]
                rt = r[table]
                inv[table] = (a0 - a1 / rt) / (rt * (b0 + b1 * np.log(m[table])) ** 2)
            if capped.any():
                mp = _J_MAX / r[capped]
                n = np.full(mp.shape, float(_J_MAX))
                norm = _J_MAX * (b0 + b1 * np.log(m[capped])) ** 2
                inv[capped] = _inv_edf_sum(n, n, mp, mp, 1, norm=norm)
            continue
        # case 2 (α ≤ 0); m = 1 is case 1 of the paper, which coincides with F' = m here
        fin = direct & (3.0 * m <= _J_MAX)  # F' = m
        far = direct & (3.0 * m > _J_MAX)  # F' = ∞
        if fin.any():
            inv[fin] = _inv_edf_sum(J[fin], M[fin], S[fin], m[fin], a)
        if far.any():
            inv[far] = _inv_edf_sum(J[far], M[far], S[far], None, a)
        if table.any():
            a0, a1 = _GREENHALL_TABLE2_D2[a]
            rt = r[table]
            inv[table] = (a0 - a1 / rt) / rt
        if capped.any():
            mp = _J_MAX / r[capped]
            n = np.full(mp.shape, float(_J_MAX))
            inv[capped] = _inv_edf_sum(n, n, mp, None, a)
    return 1.0 / inv


def edf_table5(alpha: np.ndarray, m: np.ndarray, n_phase: int) -> np.ndarray:
    """NIST SP 1065 Table 5 closed forms for the overlapping ADEV (N phase points)."""
    N = float(n_phase)
    m = np.asarray(m, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        e2 = (N + 1) * (N - 2 * m) / (2 * (N - m))
        e1 = np.exp(np.sqrt(np.log((N - 1) / (2 * m)) * np.log((2 * m + 1) * (N - 1) / 4)))
        e0 = (3 * (N - 1) / (2 * m) - 2 * (N - 2) / N) * (4 * m**2 / (4 * m**2 + 5))
        em1 = np.where(m == 1, 2 * (N - 2) / (2.3 * N - 4.9), 5 * N**2 / (4 * m * (N + 3 * m)))
        em2 = (N - 2) / (m * (N - 3) ** 2) * ((N - 1) ** 2 - 3 * m * (N - 1) + 4 * m**2)
    table = {2: e2, 1: e1, 0: e0, -1: em1, -2: em2}
    edf = np.select([alpha == a for a in table], [table[a] for a in table])
    # The closed forms are fits that break down near the longest τ; never claim less than 1.
    return np.where(np.isfinite(edf) & (edf > 1.0), edf, 1.0)


def chi2_interval(
    dev: np.ndarray, edf: np.ndarray, confidence: float
) -> tuple[np.ndarray, np.ndarray]:
    """SP 1065 eq. 45: edf·σ̂²/χ²(p, edf) bounds, two-sided with probability ``confidence``."""
    tail = 0.5 * (1.0 - confidence)
    chi_hi = scipy.special.chdtri(edf, tail)  # exceeded with probability `tail`
    chi_lo = scipy.special.chdtri(edf, 1.0 - tail)
    return dev * np.sqrt(edf / chi_hi), dev * np.sqrt(edf / chi_lo)
