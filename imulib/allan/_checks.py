"""Input checks and a numeric helper shared by the Allan estimators (private).

The checks raise TypeError/ValueError naming the argument and what was expected; nothing is
dropped or converted silently (integer counts need ``allow_counts``, NaN is refused with its
count and first index).
"""

from __future__ import annotations

import math

import numpy as np

CI_METHODS = ("greenhall", "table5", "simple")
_TAU_KEYWORDS = ("octave", "decade", "all")


def check_unit(unit) -> str:
    if not isinstance(unit, str):
        raise TypeError(f"unit must be a string such as 'm/s^2' or 'rad/s', got {unit!r}")
    return unit.strip()


def check_ci(ci: str, confidence: float, overlapping: bool = True) -> tuple[str, float]:
    if ci not in CI_METHODS:
        raise ValueError(f"ci must be one of {CI_METHODS}, got {ci!r}")
    if ci == "table5" and not overlapping:
        raise ValueError("ci='table5' (NIST SP 1065 Table 5) is for the overlapping estimator only")
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie strictly between 0 and 1, got {confidence!r}")
    return ci, confidence


def is_counts(dtype: np.dtype) -> bool:
    return dtype.kind in "biu"


def counts_error(name: str, dtype: np.dtype, hint: str) -> TypeError:
    return TypeError(
        f"{name} has integer dtype {dtype} (raw ADC counts?): convert counts to physical units "
        f"first (e.g. x * sensitivity, m/s² per LSB){hint}, or pass allow_counts=True or "
        "unit='counts' to analyse counts as they are"
    )


def nonfinite_error(name: str, count: int, first: int, total: int) -> ValueError:
    return ValueError(
        f"{name} contains {count} non-finite value(s) (NaN or inf) out of {total}; the first is at "
        f"index {first}. Nothing is dropped silently: remove or fill them (a gap breaks the "
        "uniform sampling the Allan variance assumes, so analyse the segments separately)"
    )


def check_samples(x, allow_counts: bool, unit: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise ValueError(
            f"x must be a 1-D record of samples, got shape {arr.shape}; analyse one axis at a "
            "time, e.g. adev(a[:, 0], rate_hz)"
        )
    if arr.dtype.kind == "c":
        raise TypeError("x must be real-valued, got a complex array")
    if is_counts(arr.dtype):
        if not (allow_counts or unit == "counts"):
            raise counts_error("x", arr.dtype, "")
    elif arr.dtype.kind != "f":
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"x must be numeric, got dtype {arr.dtype}") from None
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    finite = np.isfinite(arr)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise nonfinite_error("x", bad.size, int(bad[0]), arr.size)
    return arr


def _max_m(n_samples: int, overlapping: bool) -> int:
    # A point needs at least two terms in its sum (allantools drops n = 1 too): overlapping
    # N + 1 - 2m >= 2, non-overlapping floor(N/m) - 1 >= 2.
    return (n_samples - 1) // 2 if overlapping else n_samples // 3


def averaging_factors(taus, rate_hz: float, n_samples: int, overlapping: bool) -> np.ndarray:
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


def dot(a: np.ndarray, b: np.ndarray) -> float:
    # NumPy's own SIMD loop, not BLAS: OpenBLAS's threaded ddot pays a thread wake-up of
    # several ms per call when it is interleaved with other work, which dominated run time.
    return float(np.einsum("i,i->", a, b))
