"""Consistency tests of a Kalman filter's output: NEES, NIS and innovation whiteness.

A filter is consistent when its errors are as large as its covariance says: the normalised
estimation error squared (NEES, needs the true state, so Monte Carlo runs of a simulation) and
the normalised innovation squared (NIS, needs only the measurements) follow χ² laws, and the
innovations are white.

References
----------
Bar-Shalom et al. 2001, §5.4 (consistency: NEES, NIS, whiteness).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import check_alpha
from .filter import KalmanBatchResult, KalmanResult


def _stats():
    """scipy.stats, imported when a test is computed: it takes about 0.6 s to import, and
    everything that imports :mod:`imulib.kalman` (the attitude EKF through its core, so
    ``imulib track``) would pay that at start-up."""
    import scipy.stats

    return scipy.stats


@dataclass(frozen=True, eq=False)
class NEESResult:
    """Normalised estimation error squared over Monte Carlo runs (Bar-Shalom et al. §5.4.2).

    Attributes
    ----------
    nees : ndarray, shape (runs, N)
        eᵀ P⁻¹ e for each run and step, e = x_true − x̂.
    mean : ndarray, shape (N,)
        Average over the runs; runs · mean[k] ~ χ²(runs · n) for a consistent filter.
    lower, upper : float
        Two-sided (1 − alpha) bounds of ``mean``: χ²_{α/2}(runs·n)/runs and χ²_{1−α/2}(runs·n)/runs.
    dof : int
        n, the expected value of ``mean``.
    runs : int
    fraction_inside : float
        Share of the steps whose ``mean`` lies inside the bounds (about 1 − alpha if consistent).
    consistent : bool
        ``fraction_inside >= 1 - 2 * alpha``: at most twice the nominal share of excursions (a
        rule of thumb; steps are correlated, so no exact binomial test applies).
    alpha : float
    """

    nees: np.ndarray
    mean: np.ndarray
    lower: float
    upper: float
    dof: int
    runs: int
    fraction_inside: float
    consistent: bool
    alpha: float


def nees(
    x_true: np.ndarray, result: KalmanResult | KalmanBatchResult, *, alpha: float = 0.05
) -> NEESResult:
    """Normalised estimation error squared against the true state, with χ² bounds.

    Parameters
    ----------
    x_true : ndarray, shape (N, n) or (runs, N, n)
        True states (same units as the estimates); (runs, N, n) for a batch result.
    result : KalmanResult or KalmanBatchResult
        The filter output for those runs.
    alpha : float, optional
        Significance level of the two-sided bounds (default 0.05: 95 % bounds).

    Returns
    -------
    NEESResult

    Raises
    ------
    ValueError
        If the shapes do not match, alpha is not in (0, 1), or some P is not positive definite.

    References
    ----------
    Bar-Shalom et al. 2001, §5.4.2, eqs. 5.4.2-1 to 5.4.2-6.
    """
    alpha = check_alpha(alpha)
    x_hat = result.x if result.x.ndim == 3 else result.x[None]
    x_true = np.asarray(x_true, dtype=float)
    if x_true.ndim == 2:
        x_true = x_true[None]
    if x_true.shape != x_hat.shape:
        raise ValueError(
            f"x_true must have the shape of the estimates {result.x.shape}, got {x_true.shape}"
        )
    error = x_true - x_hat
    try:
        L = np.linalg.cholesky(result.P)
    except np.linalg.LinAlgError:
        raise ValueError("NEES needs a positive-definite covariance at every step") from None
    runs, N, n = x_hat.shape
    # eᵀ P⁻¹ e = |L⁻¹ e|² with P = L Lᵀ, solved for every step and run at once.
    w = np.linalg.solve(L, np.moveaxis(error, 0, 2))  # (N, n, runs)
    values = np.sum(w * w, axis=1).T
    mean = values.mean(axis=0)
    lower = float(_stats().chi2.ppf(alpha / 2, runs * n) / runs)
    upper = float(_stats().chi2.ppf(1 - alpha / 2, runs * n) / runs)
    inside = float(np.mean((mean >= lower) & (mean <= upper)))
    return NEESResult(
        nees=values,
        mean=mean,
        lower=lower,
        upper=upper,
        dof=n,
        runs=runs,
        fraction_inside=inside,
        consistent=bool(inside >= 1 - 2 * alpha),
        alpha=alpha,
    )


@dataclass(frozen=True, eq=False)
class NISResult:
    """Time-averaged normalised innovation squared (Bar-Shalom et al. §5.4.2).

    Attributes
    ----------
    mean : float
        Average NIS over the steps with a measurement (and over runs for a batch result).
    lower, upper : float
        Two-sided (1 − alpha) bounds: χ²_{α/2}(D)/count and χ²_{1−α/2}(D)/count, with D the total
        degrees of freedom; innovations of an optimal filter are white, so the sum is χ²(D).
    dof : int
        D, the total degrees of freedom.
    count : int
        Number of (step, run) terms averaged.
    consistent : bool
        ``lower <= mean <= upper``.
    alpha : float
    """

    mean: float
    lower: float
    upper: float
    dof: int
    count: int
    consistent: bool
    alpha: float


def nis(result: KalmanResult | KalmanBatchResult, *, alpha: float = 0.05) -> NISResult:
    """Time-averaged normalised innovation squared of one run (or pooled over a batch).

    Parameters
    ----------
    result : KalmanResult or KalmanBatchResult
    alpha : float, optional
        Significance level of the two-sided bounds (default 0.05).

    Returns
    -------
    NISResult

    References
    ----------
    Bar-Shalom et al. 2001, §5.4.2, eqs. 5.4.2-7 to 5.4.2-10 (single-run time average).
    """
    alpha = check_alpha(alpha)
    values = np.atleast_2d(result.nis)
    used = result.nis_dof > 0
    runs = values.shape[0]
    count = int(used.sum()) * runs
    if count == 0:
        raise ValueError("the result has no step with a measurement")
    total = float(np.sum(values[:, used]))
    dof = int(result.nis_dof.sum()) * runs
    mean = total / count
    lower = float(_stats().chi2.ppf(alpha / 2, dof) / count)
    upper = float(_stats().chi2.ppf(1 - alpha / 2, dof) / count)
    return NISResult(
        mean=mean,
        lower=lower,
        upper=upper,
        dof=dof,
        count=count,
        consistent=bool(lower <= mean <= upper),
        alpha=alpha,
    )


@dataclass(frozen=True, eq=False)
class WhitenessResult:
    """Normalised autocorrelation of the innovations (Bar-Shalom et al. §5.4.2).

    Attributes
    ----------
    lags : ndarray of int, shape (L,)
        1 .. max_lag, in steps.
    autocorrelation : ndarray, shape (L, m)
        ρ(l) = Σ a[k] a[k+l] / sqrt(Σ a[k]² Σ a[k+l]²) for each measured component, with a the
        innovation divided by sqrt(S_ii) (so that the transient does not weigh more).
    bound : float
        z_{1−α/2} / sqrt(N): ρ(l) of a white sequence lies within ±bound with probability 1 − α.
    fraction_inside : ndarray, shape (m,)
        Share of lags inside ±bound, per component.
    ljung_box : ndarray, shape (m,)
        Ljung–Box statistic N (N+2) Σ ρ(l)² / (N − l), ~χ²(L) for a white sequence.
    p_value : ndarray, shape (m,)
    white : bool
        Every component's p-value ≥ alpha / m (Bonferroni over components).
    alpha : float
    """

    lags: np.ndarray
    autocorrelation: np.ndarray
    bound: float
    fraction_inside: np.ndarray
    ljung_box: np.ndarray
    p_value: np.ndarray
    white: bool
    alpha: float


def whiteness(result: KalmanResult, *, max_lag: int = 20, alpha: float = 0.05) -> WhitenessResult:
    """Test the innovations of one run for whiteness.

    Parameters
    ----------
    result : KalmanResult
    max_lag : int, optional
        Largest lag, in steps (default 20).
    alpha : float, optional
        Significance level (default 0.05; the bound is ±1.96/√N).

    Returns
    -------
    WhitenessResult

    Notes
    -----
    Missing innovations (NaN) are set to zero, which removes them from every sum.

    References
    ----------
    Bar-Shalom et al. 2001, §5.4.2, eq. 5.4.2-11; G. M. Ljung, G. E. P. Box, "On a measure of lack
    of fit in time series models", Biometrika 65(2), 1978.
    """
    if not isinstance(result, KalmanResult):
        raise TypeError("whiteness takes the KalmanResult of a single run")
    alpha = check_alpha(alpha)
    N, m = result.innovation.shape
    if isinstance(max_lag, bool) or not isinstance(max_lag, int | np.integer):
        raise TypeError(f"max_lag must be an integer, got {max_lag!r}")
    if not 1 <= max_lag < N:
        raise ValueError(f"max_lag must be in 1 .. N-1 = {N - 1}, got {max_lag}")
    scale = np.sqrt(np.diagonal(result.S, axis1=1, axis2=2))
    a = np.nan_to_num(result.innovation / scale, nan=0.0)
    lags = np.arange(1, max_lag + 1)
    rho = np.empty((max_lag, m))
    for i, lag in enumerate(lags):
        head, tail = a[:-lag], a[lag:]
        rho[i] = np.sum(head * tail, axis=0) / np.sqrt(
            np.sum(head**2, axis=0) * np.sum(tail**2, axis=0)
        )
    count = int(np.sum(np.isfinite(result.innovation).all(axis=1)))
    bound = float(_stats().norm.ppf(1 - alpha / 2) / np.sqrt(count))
    q_stat = count * (count + 2) * np.sum(rho**2 / (count - lags)[:, None], axis=0)
    p_value = _stats().chi2.sf(q_stat, max_lag)
    return WhitenessResult(
        lags=lags,
        autocorrelation=rho,
        bound=bound,
        fraction_inside=np.mean(np.abs(rho) <= bound, axis=0),
        ljung_box=q_stat,
        p_value=p_value,
        white=bool(np.all(p_value >= alpha / m)),
        alpha=alpha,
    )
