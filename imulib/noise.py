"""The noise processes of the IMU simulation: white noise, Gauss–Markov, random walk.

Each is a seeded generator of ``n_samples`` rows (one column per axis), in the unit of the
quantity it perturbs; :mod:`imulib.error_model` adds them to the true input.

Conventions
-----------
*White noise.* The noise density N is the IEEE Std 952 coefficient of the Allan
variance, σ²(τ) = N²/τ; equivalently the intensity of continuous white noise
(E[w(t)w(s)] = N²·δ(t−s)). A sample that is the average over its interval Δt = 1/f_s
then has variance N²/Δt, so

    σ_sample = N·√f_s,

and the simulated record's Allan deviation at τ = 1 s is N, which the Allan chapter
checks. As a power spectral density: the samples have a flat *two-sided* PSD N² on
|f| ≤ f_s/2, i.e. a *one-sided* PSD S₁ = 2N² on 0 … f_s/2, and σ² = S₁·f_s/2 = N²·f_s.
The datasheets' "noise density" (µg/√Hz, °/s/√Hz) is taken to be this N. The other
common reading, the density as √S₁ (one-sided) of noise band-limited to f_s/2, gives
σ² = N²·f_s/2: a factor √2 smaller σ and σ_Allan(1 s) = N/√2. Neither ST datasheet
says which it means; the Allan-consistent one is used throughout.

*Bias instability* is simulated as a first-order Gauss–Markov (GM) process, the usual
finite-dimensional stand-in for the flicker (1/f) noise that produces the flat part
of an Allan curve. A GM process of steady-state σ and correlation time T_c makes an
Allan hump, not a floor: its maximum is σ_Allan ≈ 0.617·σ at τ ≈ 1.89·T_c, which an
IEEE bias-instability read-off (σ_min / 0.664) reports as B ≈ 0.93·σ. The recursion is
the exact discretisation of dx = −x/T_c dt + σ√(2/T_c) dW:

    x_k = φ·x_{k−1} + σ·√(1 − φ²)·e_k,   φ = exp(−Δt/T_c),

started from its stationary distribution.

*Random walk* (acceleration or rate random walk, IEEE K) is the integral of white
noise of intensity K²: r_k = r_{k−1} + K·√Δt·e_k with r_0 = 0, so Var r(t) = K²·t and
σ²_Allan(τ) = K²τ/3. Eqs. 3.2–3.5 have no such term; it is here for the Allan chapter.

References
----------
IEEE Std 952-1997, Annex C (Allan variance of the noise terms). El-Sheimy, Hou & Niu (2008),
"Analysis and modeling of inertial sensors using Allan variance", IEEE Trans. Instrum. Meas.
57(1) (GM Allan variance). Maybeck (1979), *Stochastic Models, Estimation and Control* vol. 1
(GM discretisation). Thesis §3.2.1.6 (Gauss–Markov noise).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from .units import check_rate_hz

__all__ = ["gauss_markov", "random_walk", "white_noise", "white_noise_sigma"]


def check_common(n_samples, rate_hz, rng):
    """Check the arguments every generator here takes: a sample count, a rate, a Generator."""
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
        raise TypeError(f"n_samples must be an integer, got {type(n_samples).__name__}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be ≥ 1, got {n_samples}")
    check_rate_hz(rate_hz)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )


def _param(value, name, *, positive=False):
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a scalar or a 1-D array of per-column values")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite")
    if positive and (arr <= 0).any():
        raise ValueError(f"{name}: must be > 0, got {arr.tolist()}")
    if not positive and (arr < 0).any():
        raise ValueError(f"{name}: must be ≥ 0, got {arr.tolist()}")
    return arr


def _shape(out, scalar):
    return out[:, 0] if scalar else out


def white_noise_sigma(noise_density, rate_hz: float) -> float | np.ndarray:
    """Per-sample standard deviation of white noise of density N sampled at f_s: N·√f_s.

    The IEEE/Allan convention (module docstring): it makes σ_Allan(1 s) = N. The band-limited
    one-sided-PSD reading would give N·√(f_s/2), smaller by √2.

    Parameters
    ----------
    noise_density : float or array
        N, (SI unit)/√Hz.
    rate_hz : float
        Sample rate f_s, Hz.

    Examples
    --------
    >>> from imulib.noise import white_noise_sigma
    >>> white_noise_sigma(1.0, 100.0)
    10.0
    """
    check_rate_hz(rate_hz)
    sigma = np.asarray(noise_density, dtype=np.float64) * math.sqrt(rate_hz)
    return float(sigma) if sigma.ndim == 0 else sigma


def white_noise(n_samples: int, rate_hz: float, noise_density, rng) -> np.ndarray:
    """Sampled white noise of density N: independent N(0, N²·f_s) samples.

    Parameters
    ----------
    n_samples : int
    rate_hz : float
        Sample rate, Hz.
    noise_density : float or (k,)
        N per column, (unit)/√Hz, ≥ 0.
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, (n_samples,) for a scalar density, else (n_samples, k)

    References
    ----------
    IEEE Std 952-1997, Annex C: σ²(τ) = N²/τ.
    """
    check_common(n_samples, rate_hz, rng)
    dens = _param(noise_density, "noise_density")
    out = rng.standard_normal((n_samples, dens.size)) * (dens * math.sqrt(rate_hz))
    return _shape(out, np.ndim(noise_density) == 0)


def gauss_markov(n_samples: int, rate_hz: float, sigma, corr_time_s, rng) -> np.ndarray:
    """A stationary first-order Gauss–Markov process, exactly discretised.

    x_k = φ·x_{k−1} + σ·√(1 − φ²)·e_k, φ = exp(−Δt/T_c), x_0 ~ N(0, σ²): every sample
    has variance σ² and the lag-j autocorrelation is φ^j. Run with
    :func:`scipy.signal.lfilter` (no Python loop over samples).

    Parameters
    ----------
    n_samples : int
    rate_hz : float
        Sample rate, Hz (Δt = 1/rate_hz).
    sigma : float or (k,)
        Steady-state standard deviation per column, ≥ 0 (unit of the process).
    corr_time_s : float or (k,)
        Correlation time T_c per column, s, > 0.
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, (n_samples,) or (n_samples, k)

    References
    ----------
    Maybeck (1979), *Stochastic Models, Estimation and Control* vol. 1;
    thesis §3.2.1.6 (Gauss–Markov noise).

    Examples
    --------
    >>> import numpy as np
    >>> from imulib.noise import gauss_markov
    >>> x = gauss_markov(200_000, 100.0, 2.0, 0.5, np.random.default_rng(1))
    >>> round(float(x.std()), 1)
    2.0
    """
    check_common(n_samples, rate_hz, rng)
    sig = _param(sigma, "sigma")
    tc = _param(corr_time_s, "corr_time_s", positive=True)
    sig, tc = np.broadcast_arrays(sig, tc)
    dt = 1.0 / rate_hz
    # Draw the start and the innovations in one fixed order so that a longer record begins
    # with the shorter one (same seed).
    x0 = rng.standard_normal(sig.size)
    e = rng.standard_normal((n_samples, sig.size))
    out = np.empty_like(e)
    for t in np.unique(tc):  # one lfilter call per distinct correlation time
        cols = np.flatnonzero(tc == t)
        phi = math.exp(-dt / t)
        gain = math.sqrt(-math.expm1(-2.0 * dt / t))  # √(1 − φ²) without cancellation
        # zi = φ·x_{-1} makes x_0 = φ·x_{-1} + gain·e_0 stationary when x_{-1} ~ N(0, 1).
        y, _ = lfilter([gain], [1.0, -phi], e[:, cols], axis=0, zi=phi * x0[None, cols])
        out[:, cols] = y * sig[cols]
    return _shape(out, np.ndim(sigma) == 0 and np.ndim(corr_time_s) == 0)


def random_walk(n_samples: int, rate_hz: float, k, rng) -> np.ndarray:
    """A random walk of coefficient K started at zero: Var x(t_k) = K²·t_k, t_k = k/rate_hz.

    x_0 = 0, x_k = x_{k−1} + K·√Δt·e_k: the integral of white noise of intensity K²
    (rate random walk of a gyro, acceleration random walk of an accelerometer).

    Parameters
    ----------
    n_samples : int
    rate_hz : float
        Sample rate, Hz.
    k : float or (k,)
        K per column, (unit)/√s, ≥ 0 (e.g. m/s²/√s).
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, (n_samples,) or (n_samples, k)

    References
    ----------
    IEEE Std 952-1997, Annex C: σ²(τ) = K²τ/3.
    """
    check_common(n_samples, rate_hz, rng)
    kk = _param(k, "k")
    e = rng.standard_normal((n_samples, kk.size))
    e[0] = 0.0  # the walk starts at zero: its variance is K²t, not K²(t + Δt)
    out = np.cumsum(e, axis=0) * (kk * math.sqrt(1.0 / rate_hz))
    return _shape(out, np.ndim(k) == 0)
