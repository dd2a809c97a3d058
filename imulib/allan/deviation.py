"""The Allan deviation estimators: overlapping (:func:`adev`) and the thesis's non-overlapping one.

Both work on the centred phase P (the cumulative sum of the samples less their mean) and return
an :class:`AllanDeviation` with a χ² interval and the identified noise type at every τ
(:mod:`imulib.allan.ci`).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.special

from imulib.threads import share
from imulib.units import check_rate_hz

from ._checks import averaging_factors, check_ci, check_samples, check_unit, dot
from .ci import (
    MIN_NOISE_ID_POINTS,
    ONE_SIGMA,
    alpha_to_mu,
    chi2_interval,
    edf_greenhall,
    edf_table5,
    fill_alpha,
    identify_clusters,
    identify_noise,
)

#: Samples per block of the in-memory second differences (fits a CPU cache).
_BLOCK = 2**16
#: Records at least this long share their τ between two threads in :func:`adev`.
_THREADED_MIN = 2**17
#: Whether :func:`adev` runs its compiled loops (:func:`_compiled`) on records of at least
#: ``_COMPILED_MIN`` samples (shorter ones: the NumPy loops, faster than importing numba).
#: False: the NumPy loops everywhere (the tests compare the two).
COMPILED = True
_COMPILED_MIN = 2**16


@dataclass(frozen=True)
class AllanDeviation:
    """Allan deviation of a record with its confidence intervals and noise identification.

    Attributes
    ----------
    tau_s : ndarray
        Averaging times τ = m / rate_hz in s, ascending.
    adev : ndarray
        Allan deviation σ(τ), in the units of the input samples.
    lo, hi : ndarray
        Lower and upper ends of the confidence interval of σ(τ) (probability ``confidence``,
        68.27 % by default), same units as ``adev``.
    n : ndarray of int
        Number of terms (squared second differences of the phase) in each sum.
    edf : ndarray
        Equivalent χ² degrees of freedom behind ``lo`` and ``hi``.
    alpha : ndarray of int
        Power-law exponent of the dominant noise at each τ, S_x(f) ∝ f^α (module docstring).
    mu : ndarray of int
        Exponent of the Allan variance for that noise, σ²(τ) ∝ τ^μ (slope of σ is μ/2).
    alpha_measured : ndarray of bool
        True where ``alpha`` was identified by the lag-1 autocorrelation at that τ, False where
        it was carried over from the nearest identified τ (fewer than 30 cluster averages).
    m : ndarray of int
        Averaging factors (samples per cluster), τ = m / rate_hz.
    unit : str
        Unit of the input samples (and of ``adev``), e.g. ``"m/s^2"``; may be empty.
    rate_hz : float
        Sample rate in Hz.
    n_samples : int
        Number of input samples.
    estimator : str
        ``"overlapping"`` or ``"non-overlapping"``.
    ci : str
        How the interval was computed: ``"greenhall"``, ``"table5"`` or ``"simple"``.
    confidence : float
        Probability content of ``[lo, hi]``.
    noise_id : str
        The noise-identification method, for the record.
    """

    tau_s: np.ndarray
    adev: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n: np.ndarray
    edf: np.ndarray
    alpha: np.ndarray
    mu: np.ndarray
    alpha_measured: np.ndarray
    m: np.ndarray
    unit: str
    rate_hz: float
    n_samples: int
    estimator: str
    ci: str
    confidence: float
    noise_id: str = "lag-1 autocorrelation (Riley & Greenhall 2004)"

    def __post_init__(self) -> None:
        # The arrays belong to a frozen result: make accidental in-place edits fail loudly.
        for name in ("tau_s", "adev", "lo", "hi", "n", "edf", "alpha", "mu", "alpha_measured", "m"):
            getattr(self, name).flags.writeable = False

    @property
    def avar(self) -> np.ndarray:
        """Allan variance σ²(τ), in (unit)²."""
        return self.adev**2

    @property
    def slope(self) -> np.ndarray:
        """Local log-log slope dlnσ/dlnτ of the curve (central differences; NaN if < 2 points)."""
        if self.tau_s.size < 2 or np.any(self.adev <= 0):
            return np.full(self.tau_s.shape, np.nan)
        return np.gradient(np.log(self.adev), np.log(self.tau_s))

    def to_frame(self):
        """The curve as a pandas DataFrame, one row per τ."""
        import pandas as pd  # lazy: this table only; the Allan analysis runs on arrays

        return pd.DataFrame(
            {
                "tau_s": self.tau_s,
                "m": self.m,
                "adev": self.adev,
                "lo": self.lo,
                "hi": self.hi,
                "n": self.n,
                "edf": self.edf,
                "alpha": self.alpha,
                "mu": self.mu,
                "alpha_measured": self.alpha_measured,
            }
        )


def finish(
    *,
    m: np.ndarray,
    sumsq: np.ndarray,
    ids: Sequence[int | None],
    n_samples: int,
    rate_hz: float,
    unit: str,
    ci: str,
    confidence: float,
    overlapping: bool,
) -> AllanDeviation:
    """The deviation, its intervals and noise types from each τ's sum of squared second
    differences ``sumsq`` (any engine: in memory, streamed). The number of terms follows from
    the estimator: N + 1 − 2m overlapping (NIST SP 1065 eq. 11, N samples, N + 1 phase
    points), ⌊N/m⌋ − 1 non-overlapping (thesis eq. 4.33: differences of ⌊N/m⌋ cluster means).
    """
    m = np.asarray(m, dtype=np.int64)
    n_terms = n_samples + 1 - 2 * m if overlapping else n_samples // m - 1
    mf = m.astype(np.float64)
    dev = np.sqrt(np.asarray(sumsq, dtype=np.float64) / (2.0 * mf * mf * n_terms))
    alpha, measured = fill_alpha(ids)
    if ci == "simple":
        # The textbook rule: relative 1σ error 1/√(2(N/m − 1)) (N/m clusters).
        edf = n_samples / mf - 1.0
        rel = 1.0 / np.sqrt(2.0 * edf)
        z = scipy.special.ndtri(0.5 + 0.5 * confidence)
        lo, hi = dev * np.clip(1.0 - z * rel, 0.0, None), dev * (1.0 + z * rel)
    else:
        a_edf = np.clip(alpha, -2, 2)  # ADEV cannot tell α ≤ −3 apart from −2 (α + 2d > 1)
        if ci == "greenhall":
            edf = edf_greenhall(a_edf, m, n_samples + 1, overlapping)
        else:
            edf = edf_table5(a_edf, m, n_samples + 1)
        lo, hi = chi2_interval(dev, edf, confidence)
    return AllanDeviation(
        tau_s=mf / rate_hz,
        adev=dev,
        lo=lo,
        hi=hi,
        n=n_terms,
        edf=np.asarray(edf, dtype=np.float64),
        alpha=alpha,
        mu=alpha_to_mu(alpha),
        alpha_measured=measured,
        m=m,
        unit=unit,
        rate_hz=rate_hz,
        n_samples=int(n_samples),
        estimator="overlapping" if overlapping else "non-overlapping",
        ci=ci,
        confidence=confidence,
    )


def centred_phase(x: np.ndarray) -> np.ndarray:
    """P[0] = 0, P[k] = Σ_{j<k}(x_j − x̄): the integrated, centred record in units of x·samples."""
    p = np.empty(x.size + 1)
    if _compiled_for(x.size):
        _compiled()[2](x, x.mean(), p)
        return p
    p[0] = 0.0
    np.subtract(x, x.mean(), out=p[1:])
    np.cumsum(p[1:], out=p[1:])
    return p


def second_difference_sumsq(p: np.ndarray, m: int, n: int) -> float:
    """Σ_{i<n} (P[i+2m] − 2P[i+m] + P[i])², in cache-sized blocks.

    Each term is (P[i+2m] − P[i+m]) − (P[i+m] − P[i]), a difference of two lag-m differences
    d[i] = P[i+m] − P[i]; for m shorter than a block, one block's d serves both (d[i+m] and
    d[i] come from the same buffer), one subtraction fewer per term and the same numbers.
    """
    B = min(_BLOCK, n)
    if m <= B:
        d = np.empty(B + m)
        t = np.empty(B)
    else:
        t1, t2 = np.empty(B), np.empty(B)
    total = 0.0
    for i in range(0, n, B):
        k = min(B, n - i)
        if m <= B:
            dk = np.subtract(p[i + m : i + 2 * m + k], p[i : i + m + k], out=d[: k + m])
            a = np.subtract(dk[m:], dk[:k], out=t[:k])
        else:
            a = np.subtract(p[i + 2 * m : i + 2 * m + k], p[i + m : i + m + k], out=t1[:k])
            a -= np.subtract(p[i + m : i + m + k], p[i : i + k], out=t2[:k])
        total += dot(a, a)
    return total


#: Partial sums of the compiled loops: independent additions in flight (numba compiles
#: without fastmath, so it may not reorder a single running sum itself).
_LANES = 8
#: Terms per block of the compiled second differences (a 16 kB buffer, in the L1 cache).
_TERMS_BLOCK = 2048


def _second_difference_loop(p, m, n):
    """Σ_{i<n} ((P[i+2m] − P[i+m]) − (P[i+m] − P[i]))²: the source of a compiled loop.

    The terms of :func:`second_difference_sumsq` (the same differences, in the same order),
    in one pass over the phase without intermediate arrays of its length: block by block, the
    squared terms into a small buffer (a loop without a running sum, which the compiler
    vectorises), then added in eight interleaved partial sums (eight additions in flight where
    one running sum would wait on each). 1.5 times the speed of one scalar loop doing both,
    about three times NumPy's three passes. The grouping of the sum differs from NumPy's
    pairwise one by a few ε of the sum.
    """
    far, mid, near = p[2 * m :], p[m:], p
    squares = np.empty(_TERMS_BLOCK)
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = tail = 0.0
    for start in range(0, n, _TERMS_BLOCK):
        k = min(_TERMS_BLOCK, n - start)
        a, b, c = far[start : start + k], mid[start : start + k], near[start : start + k]
        for i in range(k):
            v = (a[i] - b[i]) - (b[i] - c[i])
            squares[i] = v * v
        whole = k // _LANES * _LANES
        for i in range(0, whole, _LANES):
            s0 += squares[i]
            s1 += squares[i + 1]
            s2 += squares[i + 2]
            s3 += squares[i + 3]
            s4 += squares[i + 4]
            s5 += squares[i + 5]
            s6 += squares[i + 6]
            s7 += squares[i + 7]
        for i in range(whole, k):
            tail += squares[i]
    return (((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))) + tail


def _cluster_sums_loop(p, m, L):
    """Level-0 sums of the noise identification straight from the phase: the source of a
    compiled loop.

    With the cluster sums y_k = P[(k+1)m] − P[km] (k < L), returns Σ y_k², Σ y_k y_(k+1) and
    Σ_(j=1)^(L−1) P[jm], the sums :func:`imulib.allan.ci.identify_clusters` takes with NumPy
    from a strided copy of y; here in one pass over the phase, without the copy, each in
    ``_LANES`` partial sums.
    """
    q = p[: L * m + 1 : m]  # q[k] = P[km], k = 0..L
    squares, lagged, inner = np.zeros(_LANES), np.zeros(_LANES), np.zeros(_LANES)
    whole = (L - 1) // _LANES * _LANES  # lanes over k < L − 1, where y_(k+1) exists
    for k in range(0, whole, _LANES):
        for j in range(_LANES):
            y, y_next = q[k + j + 1] - q[k + j], q[k + j + 2] - q[k + j + 1]
            squares[j] += y * y
            lagged[j] += y * y_next
            inner[j] += q[k + j + 1]
    s2 = lag = tail = 0.0
    for k in range(whole, L - 1):
        y, y_next = q[k + 1] - q[k], q[k + 2] - q[k + 1]
        s2 += y * y
        lag += y * y_next
        tail += q[k + 1]
    y = q[L] - q[L - 1]
    s2 += y * y
    return squares.sum() + s2, lagged.sum() + lag, inner.sum() + tail


def _centred_phase_loop(x, mean, p):
    """p[0] = 0, p[k+1] = p[k] + (x[k] − mean): NumPy's subtraction and cumulative sum of
    :func:`centred_phase` in one pass, the same operations in the same order (source of a
    compiled loop)."""
    total = 0.0
    p[0] = 0.0
    for k in range(x.size):
        total += x[k] - mean
        p[k + 1] = total


@functools.cache
def _compiled():
    """The three loops above compiled by numba, on first use (importing numba costs about
    0.35 s, which whatever imports imulib.allan without analysing a long record should not
    pay). They release the GIL, so the two threads of :func:`adev` run them side by side."""
    from imulib.jit import njit

    return njit(_second_difference_loop), njit(_cluster_sums_loop), njit(_centred_phase_loop)


def _compiled_for(N: int) -> bool:
    """Whether a record of N samples runs the compiled loops (:data:`COMPILED`)."""
    return COMPILED and N >= _COMPILED_MIN


def _one_tau(p: np.ndarray, N: int, m: int) -> tuple[float, int | None]:
    """The sum of squares and the noise type of one τ = m samples (see :func:`adev`)."""
    n = N + 1 - 2 * m
    if _compiled_for(N):
        sumsq, level0_sums, _ = _compiled()
        return float(sumsq(p, m, n)), identify_clusters(p, m, N // m, level0_sums=level0_sums)
    return second_difference_sumsq(p, m, n), identify_clusters(p, m, N // m)


def _taus(p: np.ndarray, N: int, ms: list[int]) -> list[tuple[float, int | None]]:
    """:func:`_one_tau` of every m; on a long record two threads share them (:func:`share`).

    The calling thread and one worker each take the next τ not yet taken (shortest first, the
    costliest noise identifications), so that neither waits on the other while work is left,
    on a loaded machine too. The τ are independent: each τ's numbers are the same whichever
    thread computes them.
    """
    threads = 2 if N >= _THREADED_MIN and (os.cpu_count() or 1) >= 2 else 1
    return share(lambda m: _one_tau(p, N, m), ms, threads)


def adev(
    x,
    rate_hz: float,
    taus="octave",
    *,
    unit: str = "",
    ci: str = "greenhall",
    confidence: float = ONE_SIGMA,
    allow_counts: bool = False,
) -> AllanDeviation:
    """Overlapping Allan deviation with confidence intervals and noise identification.

    σ²(τ) = Σ_{i=0}^{N−2m} (P_{i+2m} − 2P_{i+m} + P_i)² / (2 m² (N + 1 − 2m)), τ = m/rate_hz,
    with P the cumulative sum of the centred samples (NIST SP 1065 eq. 11 written for rate
    samples). Each τ is one pass over the phase: in cache-sized NumPy blocks
    (:func:`second_difference_sumsq`), or, from ``_COMPILED_MIN`` samples on, a compiled loop
    that also takes the noise identification's sums straight from the phase (:func:`_compiled`);
    on a long record two threads share the τ.

    Parameters
    ----------
    x : array_like, shape (N,)
        Samples of a rate-like quantity, uniformly spaced: acceleration in m/s², angular rate
        in rad/s, or fractional frequency. Must be 1-D (analyse one axis at a time) and finite.
        Integer arrays (raw counts) are refused unless ``allow_counts`` or ``unit="counts"``.
    rate_hz : float
        Sample rate in Hz (> 0).
    taus : {"octave", "decade", "all"} or array_like of float
        Averaging times. "octave": m = 1, 2, 4, ...; "decade": m = 1, 2, 4, 10, 20, 40, ...;
        "all": every m. Each keyword stops at the longest τ the record supports (at least two
        terms, m ≤ (N − 1)/2). An array gives τ in s; each is rounded to the nearest whole
        number of samples m = round(τ·rate_hz) and the τ actually used is returned in
        ``tau_s`` (duplicates after rounding are merged, output sorted). An explicit τ the
        record cannot support raises ValueError.
    unit : str, optional
        Unit of ``x`` ("m/s^2", "rad/s", ...), carried into the result and used by
        :func:`noise_terms` to name the units of the coefficients.
    ci : {"greenhall", "table5", "simple"}, optional
        Confidence interval: χ² with the equivalent degrees of freedom of Greenhall & Riley
        (2003) for the identified noise type (default; what Stable32 does), χ² with the closed
        forms of NIST SP 1065 Table 5, or the simple rule σ(1 ± z/√(2(N/m − 1))).
    confidence : float, optional
        Probability content of [lo, hi]; default erf(1/√2) ≈ 0.683 (±1σ).
    allow_counts : bool, optional
        Accept an integer array (analysed as float counts).

    Returns
    -------
    AllanDeviation
        Frozen result: ``tau_s``, ``adev``, ``lo``, ``hi``, ``n``, ``edf``, ``alpha``, ``mu``...

    Raises
    ------
    ValueError
        ``x`` not 1-D, too short, or containing NaN/inf (count and first index reported);
        ``rate_hz`` not positive; an explicit τ below half a sample or beyond the record;
        unknown ``taus``/``ci`` keyword.
    TypeError
        Integer (counts) or complex input without ``allow_counts``.

    References
    ----------
    Thesis §4.2, eqs. 4.32-4.33 (the non-overlapping form, see :func:`adev_nonoverlapping`);
    NIST SP 1065 (Riley 2008) eq. 11 and §5.3; Greenhall & Riley (2003); Riley & Greenhall
    (2004); IEEE Std 952-1997 Annex C.

    Examples
    --------
    >>> import numpy as np
    >>> from imulib import allan
    >>> rng = np.random.default_rng(0)
    >>> x = 0.01 * rng.standard_normal(100_000)  # white noise, 0.01 m/s² rms at 100 Hz
    >>> r = allan.adev(x, 100.0, unit="m/s^2")
    >>> float(r.tau_s[0]), int(r.alpha[0])
    (0.01, 0)
    >>> bool(r.lo[0] < 0.01 < r.hi[0])
    True
    """
    rate = check_rate_hz(rate_hz)
    unit = check_unit(unit)
    ci, confidence = check_ci(ci, confidence)
    arr = check_samples(x, allow_counts, unit)
    N = arr.size
    ms = averaging_factors(taus, rate, N, overlapping=True)
    p = centred_phase(arr)
    done = _taus(p, N, ms.tolist())
    sumsq = np.array([s for s, _ in done], dtype=np.float64)
    ids = [i for _, i in done]
    return finish(
        m=ms,
        sumsq=sumsq,
        ids=ids,
        n_samples=N,
        rate_hz=rate,
        unit=unit,
        ci=ci,
        confidence=confidence,
        overlapping=True,
    )


def adev_nonoverlapping(
    x,
    rate_hz: float,
    taus="octave",
    *,
    unit: str = "",
    ci: str = "greenhall",
    confidence: float = ONE_SIGMA,
    allow_counts: bool = False,
) -> AllanDeviation:
    """Non-overlapping Allan deviation, the estimator printed in the thesis (eqs. 4.32-4.33).

    The record is cut into M = ⌊N/m⌋ clusters of m samples with means ȳ_k and
    σ²(τ) = 1/(2(M − 1)) Σ_{k=0}^{M−2} (ȳ_{k+1} − ȳ_k)².
    The thesis writes σ(τ) = [1/(2M) Σ_{i=0}^{M−1} (y(i+1) − y(i))²]^½ with M = T/τ − 1: its M
    counts the *differences* of T/τ clusters, so the two are the same formula; here ``n`` is
    that number of differences (M − 1 in the notation above). The overlapping estimator
    (:func:`adev`) uses every start instead of every m-th and has a tighter interval; it is the
    one to report.

    Parameters
    ----------
    x, rate_hz, taus, unit, confidence, allow_counts
        As for :func:`adev`; the longest τ here needs three clusters (m ≤ N/3).
    ci : {"greenhall", "simple"}, optional
        As for :func:`adev` (Greenhall's edf with stride S = 1); SP 1065 Table 5 is for the
        overlapping estimator only.

    Returns
    -------
    AllanDeviation
        With ``estimator="non-overlapping"``.

    Raises
    ------
    ValueError, TypeError
        As for :func:`adev`.

    References
    ----------
    Thesis eqs. 4.32-4.33; NIST SP 1065 eq. 6; Allan (1966).

    Examples
    --------
    >>> import numpy as np
    >>> from imulib import allan
    >>> f = np.array([892, 809, 823, 798, 671, 644, 883, 903, 677], dtype=float)  # NBS14
    >>> np.round(allan.adev_nonoverlapping(f, 1.0, [1, 2]).adev, 4).tolist()
    [91.2294, 115.8082]
    """
    rate = check_rate_hz(rate_hz)
    unit = check_unit(unit)
    ci, confidence = check_ci(ci, confidence, overlapping=False)
    arr = check_samples(x, allow_counts, unit)
    N = arr.size
    ms = averaging_factors(taus, rate, N, overlapping=False)
    p = centred_phase(arr)
    sumsq = np.empty(ms.size)
    ids: list[int | None] = []
    for j, m in enumerate(ms.tolist()):
        L = N // m
        sums = np.diff(p[: L * m + 1 : m])  # m × cluster means
        v = np.diff(sums)
        sumsq[j] = dot(v, v)
        ids.append(identify_noise(sums) if L >= MIN_NOISE_ID_POINTS else None)
    return finish(
        m=ms,
        sumsq=sumsq,
        ids=ids,
        n_samples=N,
        rate_hz=rate,
        unit=unit,
        ci=ci,
        confidence=confidence,
        overlapping=False,
    )
