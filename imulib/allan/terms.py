"""Theoretical Allan deviation curves and the IEEE Std 952 / 1293 noise terms read from a curve.

:func:`theoretical_adev` (the sum of the five IEEE terms) and :func:`gauss_markov_adev` are the
closed forms; :func:`noise_terms` reads the coefficients Q, N, B, K, R off a measured curve,
graphically and by a weighted non-negative least-squares fit of the same closed forms. (A
little over 500 lines: the closed forms, the read-offs and the fit share one table of terms and
are read together.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from imulib.units import STANDARD_GRAVITY_MPS2

from .deviation import AllanDeviation

#: σ(τ) of bias instability relative to B on its flat part, √(2 ln 2 / π) ≈ 0.664 (IEEE 952).
FLICKER_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)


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
        + FLICKER_FACTOR**2 * B**2
        + K**2 * tau / 3
        + R**2 * tau**2 / 2
    )
    return np.sqrt(avar)


def gauss_markov_adev(tau_s, sigma: float, corr_time_s: float) -> np.ndarray:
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
    corr_time_s : float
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
    >>> round(float(gauss_markov_adev(1.8926, sigma=1.0, corr_time_s=1.0)), 4)
    0.6174
    """
    tau = _check_tau(tau_s)
    sigma, tau_c = float(sigma), float(corr_time_s)
    if not (math.isfinite(sigma) and sigma > 0 and math.isfinite(tau_c) and tau_c > 0):
        raise ValueError("sigma and corr_time_s must be finite and positive")
    u = tau / tau_c
    g = np.empty_like(u)
    small = u < 0.1
    # 2u − 3 + 4e^{−u} − e^{−2u} cancels to O(u³); use its series Σ_{k≥3} (−1)^k (4 − 2^k) u^k/k!.
    us = u[small]
    g[small] = sum((-1) ** k * (4 - 2**k) / math.factorial(k) * us**k for k in range(3, 14))
    ub = u[~small]
    g[~small] = 2 * ub - 3 + 4 * np.exp(-ub) - np.exp(-2 * ub)
    return sigma * np.sqrt(g) / u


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
        import pandas as pd  # lazy: this table only; the Allan analysis runs on arrays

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
    fit, fit_u, chi2, dof = _fit_terms(tau, dev, lo, hi, fit_terms)
    read = _line_readoffs(tau, dev, u_log, alpha, fit)
    read["B"] = _minimum_readoff(dev, u_log, alpha)
    terms = [_chosen(sym, read[sym], fit, fit_u, names[sym], units[sym]) for sym in "QNBKR"]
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


def _line_readoffs(tau, dev, u_log, alpha, fit) -> dict[str, tuple[float, float, int, str]]:
    """The read-offs of Q, N, K and R (value, uncertainty, points, note) on their regions."""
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
    foreign = _foreign_shares(tau, fit)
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
    return read


def _foreign_shares(tau, fit) -> dict[str, np.ndarray]:
    """For each fitted term of Q, N, K, R: the share of σ² the fit gives the other terms."""
    fitted_var = {k: _term_variance(k, tau, v) for k, v in fit.items()}
    foreign: dict[str, np.ndarray] = {}
    if fitted_var:
        total_var = sum(fitted_var.values())
        for sym in "QNKR":
            if sym in fitted_var:
                with np.errstate(invalid="ignore", divide="ignore"):
                    share = 1.0 - fitted_var[sym] / total_var
                foreign[sym] = np.clip(np.nan_to_num(share, nan=1.0), 0.0, 1.0)
    return foreign


def _minimum_readoff(dev, u_log, alpha) -> tuple[float, float, int, str]:
    """B = σ_min / 0.664 at the curve's minimum, with what makes it only a bound."""
    if not dev.size:
        return (math.nan, math.nan, 0, "no usable points")
    i = int(np.argmin(dev))
    b = float(dev[i]) / FLICKER_FACTOR
    notes = []
    if i == dev.size - 1:
        notes.append("σ still falling at the longest τ: σ_min/0.664 is an upper bound")
    elif i == 0 and dev.size > 1:
        notes.append("σ rising from the shortest τ: the minimum is not resolved (upper bound)")
    if alpha[i] != -1:
        notes.append(f"noise at the minimum identified as α = {int(alpha[i])}, not flicker")
    return (b, b * float(u_log[i]), 1, "; ".join(notes))


def _chosen(sym, readoff, fit, fit_u, name, unit) -> NoiseTerm:
    """Term ``sym``: the read-off where there is one, else the fit."""
    r_val, r_unc, n_pts, note = readoff
    f_val, f_unc = fit.get(sym, math.nan), fit_u.get(sym, math.nan)
    if sym in fit and f_val == 0.0:
        note = "; ".join(filter(None, [note, "fitted to zero (uncertainty is a 1σ upper limit)"]))
    if math.isfinite(r_val):
        value, unc, source = r_val, r_unc, "read-off"
    elif math.isfinite(f_val):
        value, unc, source = f_val, f_unc, "fit"
    else:
        value, unc, source = math.nan, math.nan, "none"
    return NoiseTerm(
        name=name,
        symbol=sym,
        unit=unit,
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


def _term_variance(sym: str, tau: np.ndarray, coef: float) -> np.ndarray:
    """σ²(τ) of one IEEE term with coefficient ``coef`` (see theoretical_adev)."""
    return {
        "Q": 3.0 * coef**2 / tau**2,
        "N": coef**2 / tau,
        "B": np.full(tau.shape, FLICKER_FACTOR**2 * coef**2),
        "K": coef**2 * tau / 3.0,
        "R": coef**2 * tau**2 / 2.0,
    }[sym]


def _fit_terms(tau, dev, lo, hi, which: str):
    """Weighted NNLS of the sum-of-terms model on σ²; returns values, uncertainties, χ², dof."""
    basis = {
        "Q": 3.0 / tau**2,
        "N": 1.0 / tau,
        "B": np.full(tau.shape, FLICKER_FACTOR**2),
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


# Fewer τ values than terms in the fit, or clusters at the longest τ, make terms unidentifiable.
_MIN_TAUS = 5
_MIN_CLUSTERS = 10


def fit_warnings(result: AllanDeviation, n_samples: int) -> list[str]:
    """What makes the noise terms read off ``result`` unreliable, one sentence each.

    Five terms (Q, N, B, K, R) need at least five τ values to be told apart, and a τ that
    rests on fewer than ten terms of the overlapping estimator has a wide interval (few
    equivalent degrees of freedom, :mod:`imulib.allan.ci`).

    Parameters
    ----------
    result : AllanDeviation
        The curve the terms are read from.
    n_samples : int
        The number of samples it was computed from (for the message).

    Returns
    -------
    list of str
        The warnings; empty for a curve the terms can be read from.

    Examples
    --------
    >>> import numpy as np
    >>> from imulib.allan import adev
    >>> fit_warnings(adev(np.random.default_rng(0).normal(size=3), 10.0), 3)[0][:37]
    'only 1 averaging time(s) from 3 sampl'
    """
    warnings = []
    n_taus = int(result.tau_s.size)
    if n_taus < _MIN_TAUS:
        warnings.append(
            f"only {n_taus} averaging time(s) from {n_samples} samples: five noise terms "
            f"(Q, N, B, K, R) need at least {_MIN_TAUS} τ values to be told apart; the terms "
            "below are not identified by these data"
        )
    few = np.flatnonzero(np.asarray(result.n) < _MIN_CLUSTERS)
    if few.size:
        warnings.append(
            f"{few.size} τ value(s) rest on fewer than {_MIN_CLUSTERS} terms (τ ≥ "
            f"{result.tau_s[few[0]]:.4g} s: n = {int(result.n[few[0]])} … "
            f"{int(result.n[few[-1]])}); their intervals are wide and the noise terms read "
            "there are unreliable"
        )
    return warnings
