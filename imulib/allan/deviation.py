"""Allan deviation of inertial-sensor records and the IEEE noise terms read from it.

The thesis characterises the stochastic error of a static 882,472-sample accelerometer record
with the Allan variance (thesis §4.2, eqs. 4.32-4.33, Şekil 4.4-4.5). This module computes

* the overlapping Allan deviation (:func:`adev`, the modern standard estimator of NIST SP 1065
  eq. 11) and the thesis's own non-overlapping one (:func:`adev_nonoverlapping`, SP 1065 eq. 6),
  each with a χ² confidence interval and a noise-type identification for every τ;
* the same overlapping deviation for records too long for memory, streamed from disk in chunks
  (:func:`adev_stream`);
* the IEEE Std 952 / 1293 noise coefficients Q, N, B, K, R (:func:`noise_terms`), both by the
  standard graphical read-offs and by a weighted non-negative least-squares fit;
* theoretical curves (:func:`theoretical_adev`, :func:`gauss_markov_adev`).

Conventions
-----------
``x`` holds samples of a *rate-like* quantity: acceleration (m/s²), angular rate (rad/s), or
the fractional frequency ``y`` of NIST SP 1065. Its time integral is the "phase" of SP 1065
(velocity for an accelerometer, angle for a gyro). τ = m / ``rate_hz`` with an integer
averaging factor m. Every estimator works on the phase
``P[k] = Σ_{j<k} (x_j − x̄)`` (units of x times samples): the Allan variance is invariant to a
constant offset of x, and removing the mean before the cumulative sum keeps P small, so the
second differences ``P[i+2m] − 2 P[i+m] + P[i]`` do not lose digits to cancellation.

Noise identification uses the lag-1 autocorrelation method of Riley & Greenhall (2004), as in
Stable32 and allantools: the m-sample cluster averages are linearly detrended and differenced
(at most twice) until the lag-1 autocorrelation ρ₁ gives δ = ρ₁/(1+ρ₁) < 0.25; then
α = −2(δ + d), rounded. α is the exponent of the power spectral density of x, S_x(f) ∝ f^α:

=====  ============================  ====================  =============  =========
α      SP 1065 name                  IEEE inertial term    σ(τ) slope     μ
=====  ============================  ====================  =============  =========
+2     white phase (PM)              quantization Q        −1             −2
+1     flicker PM                    (quantization-like)   ≈ −1           −2
 0     white frequency (FM)          vel./angle r. walk N  −1/2           −1
−1     flicker FM                    bias instability B    0              0
−2     random-walk FM                acc./rate r. walk K   +1/2           +1
=====  ============================  ====================  =============  =========

with σ²(τ) ∝ τ^μ. The method needs at least 30 cluster averages; at longer τ the type
identified at the longest identifiable τ is carried over (``alpha_measured`` is False there).
A rate ramp R (slope +1) is deterministic and is removed by the detrending, so it is found from
the local slope of the curve instead (see :func:`noise_terms`).

References
----------
.. [1] W. J. Riley, "Handbook of Frequency Stability Analysis", NIST Special Publication 1065,
   2008 (eqs. 6, 11; Table 5; §5.3 confidence intervals; §12.4 NBS14 test suite).
.. [2] C. A. Greenhall and W. J. Riley, "Uncertainty of stability variances based on finite
   differences", Proc. 35th PTTI Meeting, 2003.
.. [3] W. J. Riley and C. A. Greenhall, "Power law noise identification using the lag 1
   autocorrelation", Proc. 18th European Frequency and Time Forum, 2004.
.. [4] IEEE Std 952-1997 (R2008), IEEE Standard Specification Format Guide and Test Procedure
   for Single-Axis Interferometric Fiber Optic Gyros, Annex C; IEEE Std 1293-2018 (linear,
   non-gyroscopic accelerometers), Annex on Allan variance.
.. [5] N. El-Sheimy, H. Hou and X. Niu, "Analysis and modeling of inertial sensors using Allan
   variance", IEEE Trans. Instrum. Meas. 57(1), 140-149, 2008.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.special

__all__ = [
    "ONE_SIGMA",
    "STANDARD_GRAVITY_MPS2",
    "AllanDeviation",
    "NoiseTerm",
    "NoiseTerms",
    "adev",
    "adev_nonoverlapping",
    "adev_stream",
    "gauss_markov_adev",
    "noise_terms",
    "theoretical_adev",
]

#: Probability content of a ±1σ Gaussian interval, erf(1/√2) ≈ 0.6827 (the "68 %" interval).
ONE_SIGMA = math.erf(1.0 / math.sqrt(2.0))
#: Standard gravity in m/s² (CGPM 1901), used to express noise densities in µg/√Hz.
STANDARD_GRAVITY_MPS2 = 9.80665

#: σ(τ) of bias instability relative to B on its flat part, √(2 ln 2 / π) ≈ 0.664 (IEEE 952).
_FLICKER_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
#: Fewest cluster averages the lag-1 autocorrelation noise identification is used with [3].
_MIN_NOISE_ID_POINTS = 30
_TAU_KEYWORDS = ("octave", "decade", "all")
_CI_METHODS = ("greenhall", "table5", "simple")
#: Longest cluster sequence identified as one array; longer ones go in pieces of _ID_PIECE.
_WHOLE_ID_MAX = 2**22
_ID_PIECE = 2**20
#: Samples per block of the in-memory second differences (fits a CPU cache).
_BLOCK = 2**16
#: Phase samples adev_stream keeps cached ahead of the current block (8 bytes each): lags up
#: to this long are served without computing a chunk twice.
_STREAM_AHEAD_SAMPLES = 2**24


# --------------------------------------------------------------------------------------------
# Result type
# --------------------------------------------------------------------------------------------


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
        import pandas as pd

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


# --------------------------------------------------------------------------------------------
# Input checking
# --------------------------------------------------------------------------------------------


def _check_rate(rate_hz) -> float:
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise TypeError(f"rate_hz must be a number in Hz, got {rate_hz!r}") from None
    if not math.isfinite(rate) or rate <= 0.0:
        raise ValueError(f"rate_hz must be a finite positive sample rate in Hz, got {rate_hz!r}")
    return rate


def _check_unit(unit) -> str:
    if not isinstance(unit, str):
        raise TypeError(f"unit must be a string such as 'm/s^2' or 'rad/s', got {unit!r}")
    return unit.strip()


def _check_ci(ci: str, confidence: float, overlapping: bool = True) -> tuple[str, float]:
    if ci not in _CI_METHODS:
        raise ValueError(f"ci must be one of {_CI_METHODS}, got {ci!r}")
    if ci == "table5" and not overlapping:
        raise ValueError("ci='table5' (NIST SP 1065 Table 5) is for the overlapping estimator only")
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie strictly between 0 and 1, got {confidence!r}")
    return ci, confidence


def _is_counts(dtype: np.dtype) -> bool:
    return dtype.kind in "biu"


def _counts_error(name: str, dtype: np.dtype, hint: str) -> TypeError:
    return TypeError(
        f"{name} has integer dtype {dtype} (raw ADC counts?): convert counts to physical units "
        f"first (e.g. x * sensitivity, m/s² per LSB){hint}, or pass allow_counts=True or "
        "unit='counts' to analyse counts as they are"
    )


def _nonfinite_error(name: str, count: int, first: int, total: int) -> ValueError:
    return ValueError(
        f"{name} contains {count} non-finite value(s) (NaN or inf) out of {total}; the first is at "
        f"index {first}. Nothing is dropped silently: remove or fill them (a gap breaks the "
        "uniform sampling the Allan variance assumes, so analyse the segments separately)"
    )


def _check_samples(x, allow_counts: bool, unit: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise ValueError(
            f"x must be a 1-D record of samples, got shape {arr.shape}; analyse one axis at a "
            "time, e.g. adev(a[:, 0], rate_hz)"
        )
    if arr.dtype.kind == "c":
        raise TypeError("x must be real-valued, got a complex array")
    if _is_counts(arr.dtype):
        if not (allow_counts or unit == "counts"):
            raise _counts_error("x", arr.dtype, "")
    elif arr.dtype.kind != "f":
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"x must be numeric, got dtype {arr.dtype}") from None
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    finite = np.isfinite(arr)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise _nonfinite_error("x", bad.size, int(bad[0]), arr.size)
    return arr


def _max_m(n_samples: int, overlapping: bool) -> int:
    # A point needs at least two terms in its sum (allantools drops n = 1 too): overlapping
    # N + 1 - 2m >= 2, non-overlapping floor(N/m) - 1 >= 2.
    return (n_samples - 1) // 2 if overlapping else n_samples // 3


def _averaging_factors(taus, rate_hz: float, n_samples: int, overlapping: bool) -> np.ndarray:
    m_max = _max_m(n_samples, overlapping)
    if m_max < 1:
        raise ValueError(
            f"x has {n_samples} sample(s); at least 3 are needed for one Allan deviation point"
        )
    if isinstance(taus, str):
        key = taus.lower()
        if key == "octave":
            m = 2 ** np.arange(int(math.floor(math.log2(m_max))) + 1, dtype=np.int64)
        elif key == "decade":
            k_max = int(math.floor(math.log10(m_max))) + 1
            m = np.array([c * 10**k for k in range(k_max) for c in (1, 2, 4)], dtype=np.int64)
        elif key == "all":
            m = np.arange(1, m_max + 1, dtype=np.int64)
        else:
            raise ValueError(
                f"taus must be one of {_TAU_KEYWORDS} or an array of τ in s, got {taus!r}"
            )
        return m[m <= m_max]
    tau = np.atleast_1d(np.asarray(taus, dtype=np.float64))
    if tau.ndim != 1 or tau.size == 0:
        raise ValueError(f"taus must be a keyword or a non-empty 1-D array of τ in s, got {taus!r}")
    if not np.all(np.isfinite(tau)) or np.any(tau <= 0):
        bad = tau[~(np.isfinite(tau) & (tau > 0))][0]
        raise ValueError(f"taus must be finite and positive (s), got τ = {bad!r}")
    m = np.rint(tau * rate_hz)
    if np.any(m < 1):
        bad = tau[m < 1][0]
        raise ValueError(
            f"taus: τ = {bad:g} s is shorter than half the sample period {1 / rate_hz:g} s "
            f"(rate_hz = {rate_hz:g}); the shortest τ is one sample"
        )
    if np.any(m > m_max):
        bad = tau[m > m_max][0]
        raise ValueError(
            f"taus: τ = {bad:g} s needs {int(np.rint(bad * rate_hz))} samples per cluster, but a "
            f"record of {n_samples} samples at {rate_hz:g} Hz supports τ up to "
            f"{m_max / rate_hz:g} s (m = {m_max}) with this estimator"
        )
    return np.unique(m.astype(np.int64))


# --------------------------------------------------------------------------------------------
# Noise identification: lag-1 autocorrelation (Riley & Greenhall 2004)
# --------------------------------------------------------------------------------------------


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
        self.lag += _dot(a[:-1], a[1:])
        self.s += total
        self.s2 += _dot(a, a)
        if t0 is not None:
            if ar is None:
                ar = np.arange(a.size, dtype=np.float64)
            self.st += t0 * total + _dot(ar, a)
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


class _NoiseIdAccumulator:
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

    def alpha(self) -> int | None:
        if self.length < _MIN_NOISE_ID_POINTS:
            return None
        for d in range(3):
            r1 = self.levels[d].r1(detrend=d == 0)
            if r1 is None:
                return None
            done, alpha = _alpha_from_r1(r1, d)
            if done:
                return alpha
        return None  # pragma: no cover - d == 2 always decides


def _identify_array(y: np.ndarray) -> int | None:
    """Same decision as _NoiseIdAccumulator on a whole array, differencing only when needed."""
    L = y.size
    if L < _MIN_NOISE_ID_POINTS:
        return None
    s = np.ascontiguousarray(y, dtype=np.float64)
    for d in range(3):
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


def _identify_clusters(p: np.ndarray, m: int, L: int) -> int | None:
    """Noise type from the L cluster sums P[(k+1)m] − P[km] (m × the cluster means)."""
    if L < _MIN_NOISE_ID_POINTS:
        return None
    if L <= _WHOLE_ID_MAX:
        return _identify_array(p[m : L * m + 1 : m] - p[: L * m : m])
    # Very long records: in pieces, as adev_stream does, so memory stays bounded.
    acc = _NoiseIdAccumulator(L)
    step = _ID_PIECE
    for k0 in range(0, L, step):
        k1 = min(k0 + step, L)
        acc.add(p[(k0 + 1) * m : k1 * m + 1 : m] - p[k0 * m : (k1 - 1) * m + 1 : m])
    return acc.alpha()


def _fill_alpha(ids: Sequence[int | None]) -> tuple[np.ndarray, np.ndarray]:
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


def _alpha_to_mu(alpha: np.ndarray) -> np.ndarray:
    # SP 1065 Table: μ = −α − 1 for α ≤ 1 except that both PM types give μ = −2.
    return np.where(alpha >= 1, -2, -alpha - 1).astype(np.int64)


# --------------------------------------------------------------------------------------------
# Equivalent degrees of freedom
# --------------------------------------------------------------------------------------------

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


def _edf_greenhall(alpha: np.ndarray, m: np.ndarray, n_phase: int, overlapping: bool) -> np.ndarray:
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


def _edf_table5(alpha: np.ndarray, m: np.ndarray, n_phase: int) -> np.ndarray:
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


def _chi2_interval(
    dev: np.ndarray, edf: np.ndarray, confidence: float
) -> tuple[np.ndarray, np.ndarray]:
    """SP 1065 eq. 45: edf·σ̂²/χ²(p, edf) bounds, two-sided with probability ``confidence``."""
    tail = 0.5 * (1.0 - confidence)
    chi_hi = scipy.special.chdtri(edf, tail)  # exceeded with probability `tail`
    chi_lo = scipy.special.chdtri(edf, 1.0 - tail)
    return dev * np.sqrt(edf / chi_hi), dev * np.sqrt(edf / chi_lo)


def _finish(
    *,
    m: np.ndarray,
    sumsq: np.ndarray,
    n_terms: np.ndarray,
    ids: Sequence[int | None],
    n_samples: int,
    rate_hz: float,
    unit: str,
    ci: str,
    confidence: float,
    overlapping: bool,
) -> AllanDeviation:
    m = np.asarray(m, dtype=np.int64)
    n_terms = np.asarray(n_terms, dtype=np.int64)
    mf = m.astype(np.float64)
    dev = np.sqrt(np.asarray(sumsq, dtype=np.float64) / (2.0 * mf * mf * n_terms))
    alpha, measured = _fill_alpha(ids)
    if ci == "simple":
        # The textbook rule: relative 1σ error 1/√(2(N/m − 1)) (N/m clusters).
        edf = n_samples / mf - 1.0
        rel = 1.0 / np.sqrt(2.0 * edf)
        z = scipy.special.ndtri(0.5 + 0.5 * confidence)
        lo, hi = dev * np.clip(1.0 - z * rel, 0.0, None), dev * (1.0 + z * rel)
    else:
        a_edf = np.clip(alpha, -2, 2)  # ADEV cannot tell α ≤ −3 apart from −2 (α + 2d > 1)
        if ci == "greenhall":
            edf = _edf_greenhall(a_edf, m, n_samples + 1, overlapping)
        else:
            edf = _edf_table5(a_edf, m, n_samples + 1)
        lo, hi = _chi2_interval(dev, edf, confidence)
    return AllanDeviation(
        tau_s=mf / rate_hz,
        adev=dev,
        lo=lo,
        hi=hi,
        n=n_terms,
        edf=np.asarray(edf, dtype=np.float64),
        alpha=alpha,
        mu=_alpha_to_mu(alpha),
        alpha_measured=measured,
        m=m,
        unit=unit,
        rate_hz=rate_hz,
        n_samples=int(n_samples),
        estimator="overlapping" if overlapping else "non-overlapping",
        ci=ci,
        confidence=confidence,
    )


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    # NumPy's own SIMD loop, not BLAS: OpenBLAS's threaded ddot pays a thread wake-up of
    # several ms per call when it is interleaved with other work, which dominated run time.
    return float(np.einsum("i,i->", a, b))


def _phase(x: np.ndarray) -> np.ndarray:
    """P[0] = 0, P[k] = Σ_{j<k}(x_j − x̄): the integrated, centred record in units of x·samples."""
    p = np.empty(x.size + 1)
    p[0] = 0.0
    np.subtract(x, x.mean(), out=p[1:])
    np.cumsum(p[1:], out=p[1:])
    return p


# --------------------------------------------------------------------------------------------
# Public estimators
# --------------------------------------------------------------------------------------------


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
    samples). All τ are computed in one pass over the phase, with no temporaries beyond two
    work buffers.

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
    rate = _check_rate(rate_hz)
    unit = _check_unit(unit)
    ci, confidence = _check_ci(ci, confidence)
    arr = _check_samples(x, allow_counts, unit)
    N = arr.size
    ms = _averaging_factors(taus, rate, N, overlapping=True)
    p = _phase(arr)
    # Blocks small enough for the CPU cache: two small buffers instead of two N-sample work
    # arrays, and about 40 % less time than whole-array operations on the thesis record.
    B = min(_BLOCK, N)
    t1, t2 = np.empty(B), np.empty(B)
    sumsq = np.empty(ms.size)
    n_terms = np.empty(ms.size, dtype=np.int64)
    ids: list[int | None] = []
    for j, m in enumerate(ms.tolist()):
        n = N + 1 - 2 * m
        total = 0.0
        for i in range(0, n, B):
            k = min(B, n - i)
            # (P[i+2m] − P[i+m]) − (P[i+m] − P[i]): two small differences, then their difference
            a = np.subtract(p[i + 2 * m : i + 2 * m + k], p[i + m : i + m + k], out=t1[:k])
            b = np.subtract(p[i + m : i + m + k], p[i : i + k], out=t2[:k])
            a -= b
            total += _dot(a, a)
        sumsq[j] = total
        n_terms[j] = n
        ids.append(_identify_clusters(p, m, N // m))
    return _finish(
        m=ms,
        sumsq=sumsq,
        n_terms=n_terms,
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
    rate = _check_rate(rate_hz)
    unit = _check_unit(unit)
    ci, confidence = _check_ci(ci, confidence, overlapping=False)
    arr = _check_samples(x, allow_counts, unit)
    N = arr.size
    ms = _averaging_factors(taus, rate, N, overlapping=False)
    p = _phase(arr)
    sumsq = np.empty(ms.size)
    n_terms = np.empty(ms.size, dtype=np.int64)
    ids: list[int | None] = []
    for j, m in enumerate(ms.tolist()):
        L = N // m
        sums = np.diff(p[: L * m + 1 : m])  # m × cluster means
        v = np.diff(sums)
        sumsq[j] = _dot(v, v)
        n_terms[j] = v.size
        ids.append(_identify_array(sums) if L >= _MIN_NOISE_ID_POINTS else None)
    return _finish(
        m=ms,
        sumsq=sumsq,
        n_terms=n_terms,
        ids=ids,
        n_samples=N,
        rate_hz=rate,
        unit=unit,
        ci=ci,
        confidence=confidence,
        overlapping=False,
    )


# --------------------------------------------------------------------------------------------
# Streaming
# --------------------------------------------------------------------------------------------


class _NpySource:
    """Reads ranges of a 1-D .npy file with plain file reads (no mapping, so RSS stays small)."""

    def __init__(self, path) -> None:
        self._f = open(path, "rb")  # noqa: SIM115 - closed by close()
        try:
            version = np.lib.format.read_magic(self._f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(self._f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(self._f)
            else:
                raise ValueError(f"source: unsupported .npy format version {version} in {path}")
            if len(shape) != 1:
                raise ValueError(f"source must hold a 1-D record, {path} has shape {shape}")
            if dtype.hasobject:
                raise TypeError(f"source: {path} holds Python objects, not samples")
        except BaseException:
            self._f.close()
            raise
        self.n = int(shape[0])
        self.dtype = dtype
        self._offset = self._f.tell()

    def read(self, a: int, b: int) -> np.ndarray:
        self._f.seek(self._offset + a * self.dtype.itemsize)
        out = np.fromfile(self._f, dtype=self.dtype, count=b - a)
        if out.size != b - a:
            raise OSError(f"source: short read ({out.size} of {b - a} samples at index {a})")
        return out

    def close(self) -> None:
        self._f.close()


class _ArraySource:
    """Any 1-D array-like with shape, dtype and slicing (ndarray, np.memmap, h5py, zarr...)."""

    def __init__(self, arr) -> None:
        shape = tuple(arr.shape)
        if len(shape) != 1:
            raise ValueError(f"source must be a 1-D record, got shape {shape}")
        self.n = int(shape[0])
        self.dtype = np.dtype(arr.dtype)
        if self.dtype.kind not in "biuf":
            raise TypeError(f"source must hold real numbers, got dtype {self.dtype}")
        self._arr = arr

    def read(self, a: int, b: int) -> np.ndarray:
        return np.asarray(self._arr[a:b])

    def close(self) -> None:
        pass


class _StreamedPhase:
    """The centred phase P of a streamed record, served in windows from a small chunk cache.

    Pass 1 (``scan``) reads every chunk once: it checks for non-finite values and stores the
    phase at chunk boundaries, P[kC]. Any window P[a:b] is then a cumulative sum that starts
    from the boundary value of its chunk, with exactly the operations of pass 1, so windows
    far ahead of the current block (the lags m and 2m of a long τ) agree bit for bit with the
    ones next to it and cost one extra chunk read instead of a 2m-sample halo in memory.

    Centring: integer sources (counts) subtract the rounded mean count of the first chunk and
    accumulate in int64, which is exact, before one multiplication by ``scale``; float sources
    subtract the first chunk's mean. Both are exact for the Allan variance, which ignores a
    constant offset; the residual offset only makes P drift slowly.
    """

    def __init__(self, src, chunk: int, scale: float | None, ahead: int) -> None:
        self.src = src
        self.N = src.n
        self.C = chunk
        self.ahead = ahead
        self.integer = _is_counts(src.dtype)
        self.scale = 1.0 if scale is None else float(scale)
        self.n_chunks = -(-self.N // chunk)
        self.mu0 = 0.0
        self.bounds: list = [0] if self.integer else [0.0]
        self.bounds_f = np.zeros(1)
        self.cache: dict[int, np.ndarray] = {}

    def _cumulative(self, k: int, raw: np.ndarray | None = None) -> np.ndarray:
        """Z[j] = P[kC + j] for j = 0..n_k (the last one is the next boundary)."""
        if raw is None:
            raw = self.src.read(k * self.C, min((k + 1) * self.C, self.N))
        if self.integer:
            z = np.empty(raw.size + 1, dtype=np.int64)
            z[0] = self.bounds[k]
            np.subtract(raw, self.mu0, out=z[1:], dtype=np.int64)
        else:
            z = np.empty(raw.size + 1)
            z[0] = self.bounds[k]
            np.multiply(raw, self.scale, out=z[1:], dtype=np.float64)
            z[1:] -= self.mu0
        np.cumsum(z, out=z)
        return z

    def scan(self, tick: Callable[[], None]) -> None:
        first = self.src.read(0, min(self.C, self.N))
        if self.integer:
            self.mu0 = int(np.rint(first.astype(np.float64).mean()))
        else:
            vals = first.astype(np.float64) * self.scale
            ok = np.isfinite(vals)
            self.mu0 = float(vals[ok].mean()) if ok.any() else 0.0
        bad_count, bad_first = 0, -1
        for k in range(self.n_chunks):
            raw = self.src.read(k * self.C, min((k + 1) * self.C, self.N))
            if bad_count == 0:
                end = self._cumulative(k, raw)[-1]
                self.bounds.append(int(end) if self.integer else float(end))
            if not self.integer and (bad_count or not math.isfinite(self.bounds[-1])):
                bad = np.flatnonzero(~np.isfinite(raw))
                if bad.size:
                    if bad_first < 0:
                        bad_first = k * self.C + int(bad[0])
                    bad_count += bad.size
                elif bad_count == 0:
                    raise ValueError(
                        f"source: the running sum overflowed at chunk {k} (samples near "
                        "the float64 limit?); rescale the record"
                    )
            tick()
        if bad_count:
            raise _nonfinite_error("source", bad_count, bad_first, self.N)
        if self.integer:
            self.bounds_f = np.array(self.bounds, dtype=np.float64) * self.scale
        else:
            self.bounds_f = np.array(self.bounds, dtype=np.float64)

    def chunk(self, k: int) -> np.ndarray:
        got = self.cache.get(k)
        if got is None:
            z = self._cumulative(k)[:-1]
            got = z * self.scale if self.integer else z
            self.cache[k] = got
        return got

    def chunks_of(self, a: int, b: int) -> set[int]:
        """Chunk indices holding P[a:b] (index N itself is a boundary value, no chunk)."""
        b = min(b, self.N)
        if b <= a:
            return set()
        return set(range(a // self.C, (b - 1) // self.C + 1))

    def retain(self, keep: set[int], block: int) -> None:
        # Chunks just ahead of the block stay cached until the block reaches them, so each
        # lag of up to `ahead` chunks is served without computing a chunk twice.
        keep = keep | set(range(block, min(block + self.ahead + 1, self.n_chunks)))
        for k in [k for k in self.cache if k not in keep]:
            del self.cache[k]

    def window(self, a: int, b: int) -> np.ndarray:
        """P[a:b] for 0 ≤ a < b ≤ N + 1."""
        parts = []
        j = a
        while j < b:
            if j == self.N:
                parts.append(self.bounds_f[-1:])
                break
            k = j // self.C
            arr = self.chunk(k)
            lo = j - k * self.C
            hi = min(b - k * self.C, arr.size)
            parts.append(arr[lo:hi])
            j = k * self.C + hi
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


def adev_stream(
    source,
    rate_hz: float,
    taus="octave",
    *,
    scale: float | None = None,
    unit: str = "",
    chunk_samples: int = 2**18,
    ci: str = "greenhall",
    confidence: float = ONE_SIGMA,
    allow_counts: bool = False,
    progress: Callable[[float], object] | None = None,
) -> AllanDeviation:
    """Overlapping Allan deviation of a record too long for memory, streamed in chunks.

    Gives the same result as ``adev(np.load(path) * scale, rate_hz, taus)`` (to rounding,
    ~1e-12 relative) with bounded memory: a month at 100 Hz (2.6e8 int16 samples, octave τ
    up to 7.8 days) took 22-33 s with 285 MB peak RSS on a shared 2-core machine.

    Two passes. The first checks the samples and stores the phase P at chunk boundaries.
    The second walks the record in blocks of C samples; for each τ = m/rate_hz the terms
    whose first index falls in the block need P on [i0, i0 + C + 2m). Short lags (2m ≤ C)
    come from one window with a halo of at most C samples; long lags from windows m and 2m
    ahead, rebuilt from the boundary phase (chunks up to 2**24 samples ahead stay cached, so
    only the few longest lags re-read the source). The per-τ sums of squares and the running
    sums of the lag-1 noise identification are accumulated across blocks; the τ of a block
    are shared between two threads. Integer sources are centred and integrated in exact
    int64 arithmetic before scaling.

    The same blockwise structure maps onto dask.array without change: ``P = da.cumsum(x -
    mu0)`` is a blockwise cumulative sum with a carried offset, and each τ is
    ``((P[2m:] - 2 * P[m:-m] + P[:-2m]) ** 2).sum()``, whose slices dask serves with halos of
    2m samples (``map_overlap`` depth 2m); dask is not imported here.

    Parameters
    ----------
    source : str, os.PathLike or 1-D array-like
        A path to a 1-D ``.npy`` file (read with plain file reads, so mapped pages do not count
        against the process), or any 1-D object with ``shape``, ``dtype`` and slicing
        (``np.memmap``, ``np.ndarray``, h5py/zarr datasets). Raw int16 counts are typical.
    rate_hz : float
        Sample rate in Hz (> 0).
    taus : {"octave", "decade"} or array_like of float
        As for :func:`adev`. "all" is refused: it is O(N²) work on a record this long.
    scale : float, optional
        Multiplies every sample, e.g. the sensitivity in (m/s²)/LSB for counts. Required for
        integer sources unless ``allow_counts`` or ``unit="counts"``.
    unit : str, optional
        Unit of the scaled samples ("m/s^2", "rad/s", ...).
    chunk_samples : int, optional
        Samples per chunk C (default 2**18, whose 2 MB float64 windows stay in a CPU cache).
        Memory is about 2**24 cached phase samples (128 MB) plus a few chunks: a month at
        100 Hz peaked at ~285 MB RSS.
    ci, confidence : optional
        As for :func:`adev`.
    allow_counts : bool, optional
        Accept an integer source without ``scale`` (analysed as counts).
    progress : callable, optional
        Called as ``progress(fraction)`` with 0 < fraction ≤ 1 after each chunk of each pass
        (e.g. to drive a progress bar).

    Returns
    -------
    AllanDeviation
        As from :func:`adev`.

    Raises
    ------
    ValueError
        Non-finite samples (count and first index), ``taus="all"``, unsupported τ, bad
        ``chunk_samples``, or as for :func:`adev`.
    TypeError
        Integer source without ``scale``/``allow_counts``, or an unreadable source.

    References
    ----------
    NIST SP 1065 eq. 11; see :func:`adev`.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from imulib import allan
    >>> counts = np.random.default_rng(1).integers(-300, 300, 50_000).astype(np.int16)
    >>> path = os.path.join(tempfile.mkdtemp(), "static.npy")
    >>> np.save(path, counts)
    >>> s = allan.adev_stream(path, 100.0, scale=0.061e-3 * 9.80665, unit="m/s^2",
    ...                       chunk_samples=8192)
    >>> r = allan.adev(counts * (0.061e-3 * 9.80665), 100.0, unit="m/s^2")
    >>> bool(np.allclose(s.adev, r.adev, rtol=1e-10, atol=0))
    True
    """
    rate = _check_rate(rate_hz)
    unit = _check_unit(unit)
    ci, confidence = _check_ci(ci, confidence)
    if isinstance(taus, str) and taus.lower() == "all":
        raise ValueError(
            "adev_stream: taus='all' is O(N²) on a long record; use 'octave', "
            "'decade' or an array of τ in s"
        )
    if isinstance(chunk_samples, bool) or not isinstance(chunk_samples, int | np.integer):
        raise TypeError(f"chunk_samples must be an integer, got {chunk_samples!r}")
    C = int(chunk_samples)
    if C < 16:
        raise ValueError(f"chunk_samples must be at least 16, got {C}")
    if scale is not None:
        scale = float(scale)
        if not math.isfinite(scale) or scale == 0.0:
            raise ValueError(f"scale must be a finite non-zero factor, got {scale!r}")
    if progress is not None and not callable(progress):
        raise TypeError("progress must be a callable taking the fraction done")

    if isinstance(source, str | os.PathLike):
        src = _NpySource(source)
    elif hasattr(source, "shape") and hasattr(source, "dtype"):
        src = _ArraySource(source)
    else:
        raise TypeError(
            f"source must be a path to a .npy file or a 1-D array-like, got {type(source).__name__}"
        )
    try:
        if src.dtype.kind not in "biuf":
            raise TypeError(f"source must hold real numbers, got dtype {src.dtype}")
        if _is_counts(src.dtype) and scale is None and not (allow_counts or unit == "counts"):
            raise _counts_error("source", src.dtype, " by passing scale=")
        N = src.n
        ms = _averaging_factors(taus, rate, N, overlapping=True)
        phase = _StreamedPhase(src, C, scale, ahead=max(1, _STREAM_AHEAD_SAMPLES // C))
        n_blocks = N // C + 1
        work_total = phase.n_chunks + n_blocks
        done = [0]

        def tick() -> None:
            done[0] += 1
            if progress is not None:
                progress(min(done[0] / work_total, 1.0))

        phase.scan(tick)
        return _stream_pass(phase, ms, n_blocks, rate, unit, ci, confidence, tick)
    finally:
        src.close()


def _stream_pass(phase, ms, n_blocks, rate, unit, ci, confidence, tick) -> AllanDeviation:
    N, C = phase.N, phase.C
    small = [int(m) for m in ms if 2 * m <= C]
    large = [int(m) for m in ms if 2 * m > C]
    H = 2 * max(small) if small else 0
    sumsq = dict.fromkeys(ms.tolist(), 0.0)
    accs = {int(m): _NoiseIdAccumulator(N // int(m)) for m in ms}
    multiples = {m: [] for m in large}  # P at multiples of m: the few cluster sums of long τ

    def small_task(m: int, W: np.ndarray, i0: int) -> float:
        e = min(i0 + C + m, N + 1 - m)  # end of the cluster-sum indices this block needs
        if e <= i0:
            return 0.0
        D = W[m : e - i0 + m] - W[: e - i0]
        i1 = min(i0 + C, N + 1 - 2 * m)
        out = 0.0
        if i1 > i0:
            v = D[m : m + i1 - i0] - D[: i1 - i0]
            out = _dot(v, v)
        first = -(-i0 // m) * m
        stop = min(i0 + C, N - m + 1)
        if first < stop and accs[m].length >= _MIN_NOISE_ID_POINTS:
            accs[m].add(D[first - i0 : stop - i0 : m])
        return out

    def large_task(A: np.ndarray, B: np.ndarray, Cw: np.ndarray) -> float:
        v = Cw - B
        v -= B
        v += A
        return _dot(v, v)

    # The τ of one block are independent: two threads (NumPy releases the GIL in its loops)
    # nearly halve the wall time. Each τ's block sums are still added in block order, so the
    # result does not depend on scheduling.
    workers = max(1, min(2, os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for blk in range(n_blocks):
            i0 = blk * C
            w_end = max(min(i0 + C + H, N + 1), i0 + 1)
            keep = phase.chunks_of(i0, w_end)
            for m in large:
                i1 = min(i0 + C, N + 1 - 2 * m)
                if i1 > i0:
                    keep |= phase.chunks_of(i0 + m, i1 + m) | phase.chunks_of(
                        i0 + 2 * m, i1 + 2 * m
                    )
            phase.retain(keep, blk)
            W = phase.window(i0, w_end)
            jobs = [(m, pool.submit(small_task, m, W, i0)) for m in small]
            for m in large:
                i1 = min(i0 + C, N + 1 - 2 * m)
                if i1 > i0:
                    # Windows come from the (single-threaded) cache before the job is queued.
                    B = phase.window(i0 + m, i1 + m)
                    Cw = phase.window(i0 + 2 * m, i1 + 2 * m)
                    jobs.append((m, pool.submit(large_task, W[: i1 - i0], B, Cw)))
                first = -(-i0 // m) * m
                stop = min(i0 + C, N + 1)
                if first < stop:
                    multiples[m].append(W[first - i0 : stop - i0 : m].copy())
            for m, job in jobs:
                sumsq[m] += job.result()
            tick()
    for m in large:
        pm = np.concatenate(multiples[m])
        accs[m].add(np.diff(pm)[: N // m])
    n_terms = N + 1 - 2 * ms
    return _finish(
        m=ms,
        sumsq=np.array([sumsq[int(m)] for m in ms]),
        n_terms=n_terms,
        ids=[accs[int(m)].alpha() for m in ms],
        n_samples=N,
        rate_hz=rate,
        unit=unit,
        ci=ci,
        confidence=confidence,
        overlapping=True,
    )


# --------------------------------------------------------------------------------------------
# Theoretical curves
# --------------------------------------------------------------------------------------------


def _check_tau(tau_s) -> np.ndarray:
    tau = np.asarray(tau_s, dtype=np.float64)
    if not np.all(np.isfinite(tau)) or np.any(tau <= 0):
        raise ValueError("tau_s must be finite and positive (s)")
    return tau


def theoretical_adev(
    tau_s, Q: float = 0.0, N: float = 0.0, B: float = 0.0, K: float = 0.0, R: float = 0.0
) -> np.ndarray:
    """Allan deviation of the sum of the five IEEE noise terms.

    σ²(τ) = 3Q²/τ² + N²/τ + (2 ln 2/π) B² + K²τ/3 + R²τ²/2, the terms being independent.

    Parameters
    ----------
    tau_s : array_like
        Averaging times in s (> 0).
    Q : float
        Quantization noise, units of x·s (m/s for acceleration, rad for rate).
    N : float
        Velocity/angle random walk, x·√s (m/s/√s; equals the two-sided noise density).
    B : float
        Bias instability, units of x (m/s²), the flat part σ = 0.664 B.
    K : float
        Acceleration/rate random walk, x/√s (m/s²/√s = m/s^2.5; rad/s/√s).
    R : float
        Rate ramp, x/s (m/s³; rad/s²).

    Returns
    -------
    ndarray
        σ(τ) in the units of x, same shape as ``tau_s``.

    References
    ----------
    IEEE Std 952-1997 Annex C, Table C.1; IEEE Std 1293-2018; thesis Şekil 4.4.

    Examples
    --------
    >>> from imulib.allan import theoretical_adev
    >>> float(theoretical_adev(1.0, N=2e-3)), float(theoretical_adev(3.0, K=1e-4))
    (0.002, 0.0001)
    """
    tau = _check_tau(tau_s)
    for name, v in (("Q", Q), ("N", N), ("B", B), ("K", K), ("R", R)):
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"{name} must be a finite non-negative coefficient, got {v!r}")
    avar = (
        3 * Q**2 / tau**2
        + N**2 / tau
        + _FLICKER_FACTOR**2 * B**2
        + K**2 * tau / 3
        + R**2 * tau**2 / 2
    )
    return np.sqrt(avar)


def gauss_markov_adev(tau_s, sigma: float, tau_c_s: float) -> np.ndarray:
    """Allan deviation of a first-order Gauss-Markov process (exponentially correlated noise).

    For a stationary process of standard deviation σ and correlation time T_c
    (autocorrelation σ² e^{−|t|/T_c}), with u = τ/T_c,
    σ_A²(τ) = σ² (2u − 3 + 4e^{−u} − e^{−2u}) / u²
    (the IEEE 952 form (q_c T_c)²/τ [1 − T_c/(2τ)(3 − 4e^{−u} + e^{−2u})] with q_c² = 2σ²/T_c).
    It rises as √(2τ/(3T_c)) σ (a rate random walk) for τ ≪ T_c, peaks at τ = 1.893 T_c with
    σ_A = 0.6174 σ, and falls as σ √(2T_c/τ) (white noise) for τ ≫ T_c: the hump often read as
    "bias instability".

    Parameters
    ----------
    tau_s : array_like
        Averaging times in s (> 0).
    sigma : float
        Standard deviation of the process, units of x (> 0).
    tau_c_s : float
        Correlation time T_c in s (> 0).

    Returns
    -------
    ndarray
        σ_A(τ) in the units of x.

    References
    ----------
    IEEE Std 952-1997 Annex C (exponentially correlated noise); El-Sheimy, Hou & Niu (2008).

    Examples
    --------
    >>> from imulib.allan import gauss_markov_adev
    >>> round(float(gauss_markov_adev(1.8926, sigma=1.0, tau_c_s=1.0)), 4)
    0.6174
    """
    tau = _check_tau(tau_s)
    sigma, tau_c = float(sigma), float(tau_c_s)
    if not (math.isfinite(sigma) and sigma > 0 and math.isfinite(tau_c) and tau_c > 0):
        raise ValueError("sigma and tau_c_s must be finite and positive")
    u = tau / tau_c
    g = np.empty_like(u)
    small = u < 0.1
    # 2u − 3 + 4e^{−u} − e^{−2u} cancels to O(u³); use its series Σ_{k≥3} (−1)^k (4 − 2^k) u^k/k!.
    us = u[small]
    g[small] = sum((-1) ** k * (4 - 2**k) / math.factorial(k) * us**k for k in range(3, 14))
    ub = u[~small]
    g[~small] = 2 * ub - 3 + 4 * np.exp(-ub) - np.exp(-2 * ub)
    return sigma * np.sqrt(g) / u


# --------------------------------------------------------------------------------------------
# IEEE noise terms
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseTerm:
    """One IEEE Std 952/1293 noise coefficient.

    Attributes
    ----------
    name, symbol : str
        E.g. "velocity random walk", "N".
    unit : str
        Unit of the coefficient (derived from the unit of the record).
    value, uncertainty : float
        The reported value and its standard uncertainty: the read-off where the curve has a
        region dominated by this term (for B always σ_min/0.664, the IEEE and datasheet
        definition), else the least-squares fit. ``source`` says which.
    source : str
        "read-off", "fit" or "none".
    readoff, readoff_uncertainty : float
        Graphical read-off (NaN where the curve has no region of this slope).
    fit, fit_uncertainty : float
        Weighted non-negative least-squares value; a term fitted to zero has value 0 and a
        one-sigma upper limit as its uncertainty.
    slope : float
        Log-log slope of σ(τ) for this term.
    n_points : int
        Points of the curve in the read-off region.
    note : str
        Caveats (extrapolation, upper bound, term not resolved...).
    """

    name: str
    symbol: str
    unit: str
    value: float
    uncertainty: float
    source: str
    readoff: float
    readoff_uncertainty: float
    fit: float
    fit_uncertainty: float
    slope: float
    n_points: int
    note: str


@dataclass(frozen=True)
class NoiseTerms:
    """The five IEEE noise coefficients of one Allan deviation curve.

    Attributes
    ----------
    terms : tuple of NoiseTerm
        Q, N, B, K, R in that order; also reachable as ``terms_obj["N"]``.
    unit : str
        Unit of the analysed record.
    noise_density_two_sided, noise_density_one_sided : float
        N expressed as a noise density in ``density_unit``: the two-sided density equals N
        (σ² = N²/τ for a two-sided PSD S = N², the IEEE 952 convention); the one-sided density
        that datasheets quote (rms = density·√bandwidth) is √2·N.
    density_unit : str
        "µg/√Hz" for acceleration in m/s², "°/s/√Hz" for rate in rad/s, else "<unit>/√Hz".
    fit_chi2 : float
        Weighted residual sum of squares of the fit.
    fit_dof : int
        Points minus fitted (non-zero) terms.
    """

    terms: tuple[NoiseTerm, ...]
    unit: str
    noise_density_two_sided: float
    noise_density_one_sided: float
    density_unit: str
    fit_chi2: float
    fit_dof: int

    def __getitem__(self, symbol: str) -> NoiseTerm:
        for t in self.terms:
            if t.symbol == symbol:
                return t
        raise KeyError(f"no noise term {symbol!r}; the symbols are Q, N, B, K, R")

    def to_frame(self):
        """The table of terms as a pandas DataFrame indexed by symbol."""
        import pandas as pd

        rows = [t.__dict__ for t in self.terms]
        return pd.DataFrame(rows).set_index("symbol")


_TERM_NAMES = {
    "Q": "quantization",
    "N": "velocity random walk",
    "B": "bias instability",
    "K": "acceleration random walk",
    "R": "rate ramp",
}
_TERM_SLOPES = {"Q": -1.0, "N": -0.5, "B": 0.0, "K": 0.5, "R": 1.0}
#: How far the local log-log slope may stray from a term's slope for a read-off point.
_SLOPE_TOLERANCE = 0.25
#: Largest share of σ² the fit may give the other terms at a point of a read-off region.
_CLEAN_REGION = 0.1


def _term_units(unit: str) -> tuple[dict[str, str], dict[str, str], str, float]:
    key = unit.replace(" ", "").replace("²", "^2").replace("**", "^").lower()
    if key in ("m/s^2", "m/s2", "ms^-2"):
        units = {"Q": "m/s", "N": "m/s/√s", "B": "m/s²", "K": "m/s²/√s", "R": "m/s³"}
        return units, dict(_TERM_NAMES), "µg/√Hz", 1e6 / STANDARD_GRAVITY_MPS2
    if key == "rad/s":
        units = {"Q": "rad", "N": "rad/√s", "B": "rad/s", "K": "rad/s/√s", "R": "rad/s²"}
        names = dict(_TERM_NAMES, N="angle random walk", K="rate random walk")
        return units, names, "°/s/√Hz", 180.0 / math.pi
    u = unit or "[x]"
    units = {"Q": f"{u}·s", "N": f"{u}·s^½", "B": u, "K": f"{u}/s^½", "R": f"{u}/s"}
    return units, dict(_TERM_NAMES), f"{u}/√Hz", 1.0


def _line_readoff(tau, dev, u_log, mask, exponent, tau_read, symbol):
    """Fit σ = c τ^exponent through the masked points (weighted in ln σ) and read it at τ_read.

    Returns (value at τ_read, standard uncertainty, number of points, note). The points of an
    overlapping curve are correlated, so the statistical part of the uncertainty is that of
    the most precise point (not the smaller value independence would give); the weighted
    scatter of the single-point estimates about the line is added in quadrature, so that a
    neighbouring term bending the region shows up as uncertainty instead of a hidden bias.
    """
    if not mask.any():
        return math.nan, math.nan, 0, f"no τ identified with slope {exponent:+g}"
    w = 1.0 / u_log[mask] ** 2
    single = np.log(dev[mask]) - exponent * np.log(tau[mask])
    log_c = float(np.sum(w * single) / np.sum(w))
    spread2 = float(np.sum(w * (single - log_c) ** 2) / np.sum(w))
    value = math.exp(log_c + exponent * math.log(tau_read))
    unc = value * math.sqrt(float(np.min(u_log[mask])) ** 2 + spread2)
    t_lo, t_hi = float(tau[mask].min()), float(tau[mask].max())
    note = ""
    if not t_lo <= tau_read <= t_hi:
        note = (
            f"{symbol} read at τ = {tau_read:.4g} s, outside the region {t_lo:.4g}-{t_hi:.4g} s:"
            " extrapolated along the line"
        )
    return value, unc, int(mask.sum()), note


def noise_terms(result: AllanDeviation, *, fit_terms: str = "QNBKR") -> NoiseTerms:
    """IEEE Std 952 / 1293 noise coefficients from an Allan deviation curve.

    Two estimates of each coefficient:

    * **fit**: σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π)B² + K²τ/3 + R²τ²/2 fitted to every point by
      non-negative least squares (scipy.optimize.nnls) on σ², each point weighted by the
      relative half-width (hi² − lo²)/(2σ̂²) of its interval times the model's σ² (iterated:
      weighting by σ̂² itself favours the points that came out low). Uncertainties come from
      the covariance of the active terms, inflated by √(χ²/dof) when that exceeds 1 and
      floored at what the single most informative point gives (the points are correlated).
    * **read-off** (IEEE 952 Annex C): a line of the term's slope is fitted (weighted in ln σ
      by the intervals) through the points where that term dominates, and read at the
      standard τ: N = σ(1 s) on the −½ line, K = σ(3 s) on the +½ line, Q = σ(√3 s) on the −1
      line, R = σ(√2 s) on the +1 line; B = σ_min / 0.664 at the minimum. A point belongs to
      a term's region when its identified noise type is that term's (α = 0 for N, −2 for K,
      +1/+2 for Q; R by slope alone, since the detrending of the noise identification
      removes a deterministic ramp), its local log-log slope is within ±0.25 of the term's,
      and the fit gives the other terms at most 10 % of its σ² (``note`` says how many points
      that left out). The uncertainty combines that of the most precise point (the points
      are correlated), the scatter of the points about the line, and half the remaining
      foreign share of σ² (the bias it causes).

    ``value`` is the read-off where a clean region exists, else the fit (``source``).
    Without the 10 % rule the read-offs are biased wherever two terms overlap (N read between
    a Q and a K region came out ~10 % high). In simulations of 2^18-sample records (40 seeds
    each, white + random walk + quantization, and a pure random walk) the standardised
    errors (value − true)/uncertainty had standard deviations 0.06-0.9 and never exceeded 3.

    Units follow ``result.unit``: for "m/s^2", Q in m/s, N in m/s/√s, B in m/s², K in
    m/s²/√s (= m/s^2.5), R in m/s³; for "rad/s", Q in rad, N in rad/√s, B in rad/s, K in
    rad/s/√s, R in rad/s²; otherwise generic ("<unit>·s^½" ...).

    N is also given as a noise density (``noise_density_*``, in µg/√Hz for m/s²). N in
    m/s/√s equals the density of the *two-sided* PSD in m/s²/√Hz (IEEE 952: S = N²,
    σ² = 4∫₀^∞ S sin⁴(πfτ)/(πfτ)² df); the one-sided density of a datasheet
    (rms = density·√bandwidth) is √2 N. For a white record of rms σ at f_s: N = σ/√f_s.

    Parameters
    ----------
    result : AllanDeviation
        From :func:`adev`, :func:`adev_nonoverlapping` or :func:`adev_stream`.
    fit_terms : str, optional
        Which terms the least-squares model contains, a subset of "QNBKR" (default all).

    Returns
    -------
    NoiseTerms
        Rows Q, N, B, K, R; ``to_frame()`` gives the table.

    Raises
    ------
    TypeError
        ``result`` is not an AllanDeviation.
    ValueError
        ``fit_terms`` contains other letters.

    References
    ----------
    IEEE Std 952-1997 Annex C; IEEE Std 1293-2018; El-Sheimy, Hou & Niu (2008); thesis §4.2.

    Examples
    --------
    >>> import numpy as np
    >>> from imulib import allan
    >>> x = 0.01 * np.random.default_rng(0).standard_normal(200_000)  # 100 Hz
    >>> nt = allan.noise_terms(allan.adev(x, 100.0, unit="m/s^2"))
    >>> nt["N"].unit, bool(abs(nt["N"].value / 1e-3 - 1) < 3 * nt["N"].uncertainty / 1e-3)
    ('m/s/√s', True)
    """
    if not isinstance(result, AllanDeviation):
        raise TypeError(f"result must be an AllanDeviation, got {type(result).__name__}")
    fit_terms = fit_terms.upper()
    if not fit_terms or set(fit_terms) - set("QNBKR"):
        raise ValueError(f"fit_terms must be a non-empty subset of 'QNBKR', got {fit_terms!r}")
    units, names, density_unit, density_factor = _term_units(result.unit)

    ok = (result.adev > 0) & (result.lo > 0) & np.isfinite(result.hi)
    tau, dev = result.tau_s[ok], result.adev[ok]
    lo, hi, alpha = result.lo[ok], result.hi[ok], result.alpha[ok]
    u_log = 0.5 * (np.log(hi) - np.log(lo))
    slope = np.gradient(np.log(dev), np.log(tau)) if tau.size >= 2 else np.full(tau.shape, np.nan)

    def near(target: float) -> np.ndarray:
        return np.abs(slope - target) <= _SLOPE_TOLERANCE

    masks = {
        "Q": (alpha >= 1) & near(-1.0),
        "N": (alpha == 0) & near(-0.5),
        "K": (alpha == -2) & near(0.5),
        "R": near(1.0),
    }
    # The fit says where each term dominates: a point where it gives the other terms more
    # than _CLEAN_REGION of σ² is left out of that term's read-off region.
    fit, fit_u, chi2, dof = _fit_terms(tau, dev, lo, hi, fit_terms)
    fitted_var = {k: _term_variance(k, tau, v) for k, v in fit.items()}
    foreign: dict[str, np.ndarray] = {}
    if fitted_var:
        total_var = sum(fitted_var.values())
        for sym in "QNKR":
            if sym in fitted_var:
                with np.errstate(invalid="ignore", divide="ignore"):
                    share = 1.0 - fitted_var[sym] / total_var
                foreign[sym] = np.clip(np.nan_to_num(share, nan=1.0), 0.0, 1.0)
    dropped = {}
    for sym, share in foreign.items():
        clean = masks[sym] & (share <= _CLEAN_REGION)
        dropped[sym] = int(masks[sym].sum() - clean.sum())
        masks[sym] = clean
    read_tau = {"Q": math.sqrt(3.0), "N": 1.0, "K": 3.0, "R": math.sqrt(2.0)}
    read: dict[str, tuple[float, float, int, str]] = {}
    for sym in "QNKR":
        value, unc, n_pts, note = _line_readoff(
            tau, dev, u_log, masks[sym], _TERM_SLOPES[sym], read_tau[sym], sym
        )
        if sym in foreign and n_pts:
            # The remaining foreign share (≤ 10 %) biases σ up by about half of it.
            w = 1.0 / u_log[masks[sym]] ** 2
            bias = 0.5 * float(np.sum(w * foreign[sym][masks[sym]]) / np.sum(w))
            unc = math.hypot(unc, bias * value)
        if dropped.get(sym):
            extra = (
                f"{dropped[sym]} point(s) of slope {_TERM_SLOPES[sym]:+g} left out where the "
                f"fit gives other terms > {_CLEAN_REGION:.0%} of σ²"
            )
            note = "; ".join(filter(None, [note, extra]))
        read[sym] = (value, unc, n_pts, note)
    if tau.size:
        i = int(np.argmin(dev))
        b = float(dev[i]) / _FLICKER_FACTOR
        notes = []
        if i == tau.size - 1:
            notes.append("σ still falling at the longest τ: σ_min/0.664 is an upper bound")
        elif i == 0 and tau.size > 1:
            notes.append("σ rising from the shortest τ: the minimum is not resolved (upper bound)")
        if alpha[i] != -1:
            notes.append(f"noise at the minimum identified as α = {int(alpha[i])}, not flicker")
        read["B"] = (b, b * float(u_log[i]), 1, "; ".join(notes))
    else:
        read["B"] = (math.nan, math.nan, 0, "no usable points")

    terms = []
    for sym in "QNBKR":
        r_val, r_unc, n_pts, note = read[sym]
        f_val, f_unc = fit.get(sym, math.nan), fit_u.get(sym, math.nan)
        if sym in fit and f_val == 0.0:
            note = "; ".join(
                filter(None, [note, "fitted to zero (uncertainty is a 1σ upper limit)"])
            )
        if math.isfinite(r_val):
            value, unc, source = r_val, r_unc, "read-off"
        elif math.isfinite(f_val):
            value, unc, source = f_val, f_unc, "fit"
        else:
            value, unc, source = math.nan, math.nan, "none"
        terms.append(
            NoiseTerm(
                name=names[sym],
                symbol=sym,
                unit=units[sym],
                value=value,
                uncertainty=unc,
                source=source,
                readoff=r_val,
                readoff_uncertainty=r_unc,
                fit=f_val,
                fit_uncertainty=f_unc,
                slope=_TERM_SLOPES[sym],
                n_points=n_pts,
                note=note,
            )
        )
    n_val = terms[1].value
    return NoiseTerms(
        terms=tuple(terms),
        unit=result.unit,
        noise_density_two_sided=n_val * density_factor,
        noise_density_one_sided=math.sqrt(2.0) * n_val * density_factor,
        density_unit=density_unit,
        fit_chi2=chi2,
        fit_dof=dof,
    )


def _term_variance(sym: str, tau: np.ndarray, coef: float) -> np.ndarray:
    """σ²(τ) of one IEEE term with coefficient ``coef`` (see theoretical_adev)."""
    return {
        "Q": 3.0 * coef**2 / tau**2,
        "N": coef**2 / tau,
        "B": np.full(tau.shape, _FLICKER_FACTOR**2 * coef**2),
        "K": coef**2 * tau / 3.0,
        "R": coef**2 * tau**2 / 2.0,
    }[sym]


def _fit_terms(tau, dev, lo, hi, which: str):
    """Weighted NNLS of the sum-of-terms model on σ²; returns values, uncertainties, χ², dof."""
    basis = {
        "Q": 3.0 / tau**2,
        "N": 1.0 / tau,
        "B": np.full(tau.shape, _FLICKER_FACTOR**2),
        "K": tau / 3.0,
        "R": tau**2 / 2.0,
    }
    syms = [s for s in "QNBKR" if s in which]
    # Standard uncertainty of each σ̂², relative to σ̂²: half the width of its interval.
    rel = 0.5 * (hi**2 - lo**2) / dev**2
    use = np.isfinite(rel) & (rel > 0)
    if use.sum() < 1:
        return {}, {}, math.nan, 0
    X = np.column_stack([basis[k][use] for k in syms])
    y = dev[use] ** 2
    rel = rel[use]
    sd = rel * y
    # Weighting σ̂² by its own interval favours the points that came out low (their interval
    # is narrower) and biases the long-τ terms down; re-weight with the model's σ² instead.
    for _ in range(4):
        A = X / sd[:, None]
        col = np.linalg.norm(A, axis=0)
        col[col == 0] = 1.0
        c_scaled, _ = scipy.optimize.nnls(A / col, y / sd)
        c = c_scaled / col
        model = X @ c
        if not np.all(model > 0):
            break
        sd = rel * model
    A = X / sd[:, None]
    col = np.linalg.norm(A, axis=0)
    col[col == 0] = 1.0
    resid = A @ c - y / sd
    chi2 = float(resid @ resid)
    active = c > 0
    dof = int(use.sum() - active.sum())
    infl = max(1.0, chi2 / dof) if dof > 0 else 1.0
    var = np.full(len(syms), np.nan)
    if active.any():
        Aa = A[:, active]
        try:
            var[active] = np.diag(np.linalg.inv(Aa.T @ Aa)) * infl
        except np.linalg.LinAlgError:
            pass
    # The covariance treats the points as independent; overlapping estimates at octave τ are
    # not (strongly so at long τ, where K and R live), so no term is claimed more precise
    # than its single most informative point makes it (the read-off rule).
    floor = np.min(sd[:, None] / np.where(X > 0, X, np.nan), axis=0) ** 2
    var = np.where(np.isfinite(floor), np.fmax(var, floor), var)
    value, unc = {}, {}
    for j, k in enumerate(syms):
        if active[j]:
            value[k] = math.sqrt(c[j])
            unc[k] = math.sqrt(var[j]) / (2.0 * value[k]) if np.isfinite(var[j]) else math.nan
        else:
            value[k] = 0.0
            unc[k] = math.sqrt(math.sqrt(infl) / col[j])
    return value, unc, chi2, dof
