"""The Kalman filter: the textbook predict/update loop, :func:`run` and :func:`run_many`.

The loop is the one chapter 3 writes out by hand (thesis eqs. 4.8-4.13, corrected; Bar-Shalom
et al. 2001, §5.2.4), with the Joseph-form covariance update and the covariance symmetrised
every step: the predict and update of :mod:`imulib.kalman.core`, the one core under every filter
of imulib,

    x⁻ = F x,               P⁻ = F P Fᵀ + Q
    S  = H P⁻ Hᵀ + R,       K  = P⁻ Hᵀ S⁻¹
    x  = x⁻ + K (z − H x⁻), P  = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ

Step k of every result array is the estimate after the update with ``z[k]`` (predict, then
update), as in filterpy's ``KalmanFilter`` loop. Two things are added to the textbook loop,
and kept out of its way:

* missing data: a NaN component of ``z[k]`` is not used (:func:`_update_measured`);
* the fast path: once the gain has stopped changing (``GAIN_CHANGE_RTOL`` for a few steps),
  the rest of the record is handed to the exact constant-gain engine of
  :mod:`imulib.kalman.exact`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imulib.models import StateSpaceModel, discretize

from . import core
from ._checks import check_method, check_model, check_P0, check_x0, check_z
from .exact import Covariance, constant_gain_tail

_EPS = np.finfo(float).eps
#: Relative (Frobenius) change of the gain between steps below which it counts as converged.
GAIN_CHANGE_RTOL = 64 * _EPS
#: Consecutive steps the change must stay below GAIN_CHANGE_RTOL before the fast path starts.
_PATIENCE = 5


class CovarianceViews:
    """Accessors shared by the single-run and batch results."""

    _cov: Covariance

    @property
    def P(self) -> np.ndarray:
        """Posterior covariance after each update, shape (N, n, n), state units squared."""
        return self._cov.P

    @property
    def K(self) -> np.ndarray:
        """Kalman gain used at each step, shape (N, n, m) (zero columns where z was NaN)."""
        return self._cov.K

    @property
    def S(self) -> np.ndarray:
        """Innovation covariance H P⁻ Hᵀ + R at each step, shape (N, m, m)."""
        return self._cov.S

    @property
    def std(self) -> np.ndarray:
        """Standard deviation of each state component, sqrt(diag P), shape (N, n)."""
        return np.sqrt(np.clip(self._cov.P_diagonal, 0.0, None))

    @property
    def K_norm(self) -> np.ndarray:
        """Spectral norm (largest singular value) of the gain at each step, shape (N,)."""
        return self._cov.K_norm

    @property
    def P_norm(self) -> np.ndarray:
        """Spectral norm (largest eigenvalue) of the posterior covariance, shape (N,)."""
        return self._cov.P_norm

    @property
    def K_steady(self) -> np.ndarray | None:
        """The constant gain of the fast path (every gain from ``gain_converged_at`` on equals
        it to 64 ε), or None after the recursive path."""
        return self._cov.K_tail

    @property
    def S_steady(self) -> np.ndarray | None:
        """The constant innovation covariance of the fast path, else None."""
        return self._cov.S_tail


@dataclass(frozen=True, eq=False)
class KalmanResult(CovarianceViews):
    """Output of :func:`run`; every array has one row per measurement step.

    Attributes
    ----------
    x : ndarray, shape (N, n)
        State estimate after the update with z[k] (SI units of each state).
    innovation : ndarray, shape (N, m)
        z[k] − H x⁻[k] (NaN where z[k] was NaN).
    nis : ndarray, shape (N,)
        Normalised innovation squared νᵀ S⁻¹ ν over the measured components (NaN if none).
    nis_dof : ndarray of int, shape (N,)
        Number of measured components at each step (the χ² degrees of freedom of ``nis``).
    method : str
        ``"steady-state"`` (fast path taken) or ``"recursive"``.
    gain_converged_at : int or None
        First step from which every later gain differs from the previous one by at most
        ``GAIN_CHANGE_RTOL`` relatively (Frobenius norm): K[gain_converged_at:] is constant to
        machine precision. None if the gain had not settled by the end of the record.
    nan_steps : ndarray of int
        Steps whose measurement had at least one NaN component (update skipped or partial).
    state_names : tuple of str
        Names of the state components, as in the model.
    P, K, S, std, K_norm, P_norm, K_steady, S_steady
        See the properties; P, K and S are computed on first access on the fast path.
    """

    x: np.ndarray
    innovation: np.ndarray
    nis: np.ndarray
    nis_dof: np.ndarray
    method: str
    gain_converged_at: int | None
    nan_steps: np.ndarray
    state_names: tuple[str, ...]
    _cov: Covariance = field(repr=False)


@dataclass(frozen=True, eq=False)
class KalmanBatchResult(CovarianceViews):
    """Output of :func:`run_many`: many independent series filtered with one covariance history.

    Attributes
    ----------
    x : ndarray, shape (runs, N, n)
        State estimates.
    innovation : ndarray, shape (runs, N, m)
    nis : ndarray, shape (runs, N)
    nis_dof : ndarray of int, shape (N,)
    method : str
    gain_converged_at : int or None
    state_names : tuple of str
    P, K, S, std, K_norm, P_norm
        Shared by every run, shapes (N, n, n), (N, n, m), (N, m, m), (N, n), (N,), (N,).
    """

    x: np.ndarray
    innovation: np.ndarray
    nis: np.ndarray
    nis_dof: np.ndarray
    method: str
    gain_converged_at: int | None
    state_names: tuple[str, ...]
    _cov: Covariance = field(repr=False)


# --------------------------------------------------------------------------------------------
# One step
# --------------------------------------------------------------------------------------------


def _update_measured(x_prior, P_prior, z, H, R, I, mask):
    """The update with the measured components ``mask`` of z only (some of z is NaN).

    Returns x, P, K (zero columns for the missing components), the innovation (NaN where
    missing), the NIS and its degrees of freedom. Nothing measured: the prediction is kept.
    """
    B, m = z.shape
    nu = np.full((B, m), np.nan)
    K = np.zeros((H.shape[1], m))
    if not mask.any():
        return x_prior, P_prior, K, nu, np.nan, 0
    Hm, Rm = H[mask], R[np.ix_(mask, mask)]
    x, P, Km, _, nu[:, mask], nis = core.update(x_prior, P_prior, z[:, mask], Hm, Rm, I)
    K[:, mask] = Km
    return x, P, K, nu, nis, int(mask.sum())


# --------------------------------------------------------------------------------------------
# Gain convergence
# --------------------------------------------------------------------------------------------


def _gain_changes(K: np.ndarray) -> np.ndarray:
    """Relative Frobenius change of the gain from the previous step (inf at step 0)."""
    out = np.full(K.shape[0], np.inf)
    if K.shape[0] > 1:
        diff = np.linalg.norm(np.diff(K, axis=0), axis=(1, 2))
        scale = np.linalg.norm(K[1:], axis=(1, 2))
        with np.errstate(divide="ignore", invalid="ignore"):
            # A gain that stays exactly zero (q = 0, P0 = 0) has converged too.
            out[1:] = np.where(scale > 0.0, diff / scale, np.where(diff == 0.0, 0.0, np.inf))
    return out


def _last_change(deltas: np.ndarray) -> int | None:
    """gain_converged_at from the per-step relative changes (deltas[0] is inf)."""
    above = np.flatnonzero(~(deltas <= GAIN_CHANGE_RTOL))
    last = int(above[-1]) if above.size else 0
    if len(deltas) - 1 - last < _PATIENCE:
        return None
    return last


class _GainWatch:
    """Tells when the gain has changed by at most GAIN_CHANGE_RTOL for _PATIENCE steps."""

    def __init__(self):
        self.previous = None
        self.quiet = 0

    def settled(self, K: np.ndarray) -> bool:
        if self.previous is not None:
            diff = (K - self.previous).ravel()
            scale = K.ravel()
            small = diff @ diff <= GAIN_CHANGE_RTOL**2 * (scale @ scale)
            self.quiet = self.quiet + 1 if small else 0
        self.previous = K
        return self.quiet >= _PATIENCE


# --------------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Filtered:
    x: np.ndarray  # (B, N, n)
    innovation: np.ndarray  # (B, N, m)
    nis: np.ndarray  # (B, N)
    nis_dof: np.ndarray  # (N,)
    method: str
    converged: int | None
    cov: Covariance

    def __post_init__(self):
        # Results are immutable, like the dataclasses that hold them.
        for array in (self.x, self.innovation, self.nis, self.nis_dof):
            array.setflags(write=False)


def _filter(
    model: StateSpaceModel,
    zT: np.ndarray,
    x0: np.ndarray,
    P0: np.ndarray,
    method: str,
    finite: np.ndarray | None,
    steps: tuple | None = None,
) -> _Filtered:
    """Shared engine of run (B = 1) and run_many; ``zT`` has shape (B, m, N) (any strides).

    ``finite`` is None when every measurement is finite, else the (N, m) mask of usable ones.
    ``steps`` is None for the model's own constant step, else ``(F, Q, index)`` of
    :func:`imulib.models.discretize`: step k then predicts with ``F[index[k]]``,
    ``Q[index[k]]`` (irregular sampling; the constant-gain fast path needs a constant step).
    The estimates are built component-major, (B, n, N), so that every state's sequence is
    contiguous for the compiled recursions; the caller gets a (B, N, n) view.
    """
    F, Q, H, R = (np.asarray(a) for a in (model.F, model.Q, model.H, model.R))
    n, m = model.n, model.m
    B, _, N = zT.shape
    I = np.eye(n)

    xT = np.empty((B, n, N))
    nuT = np.empty((B, m, N))
    nis_values = np.empty((B, N))
    # All measured: a read-only view of m (writing N integers cost a tenth of the fast path).
    nis_dof = np.broadcast_to(np.int64(m), (N,)) if finite is None else np.full(N, m)
    P_head = np.empty((N, n, n))
    K_head = np.zeros((N, n, m))
    S_head = np.empty((N, m, m))

    watch = _GainWatch() if method != "recursive" and finite is None and steps is None else None
    complete = None if finite is None else finite.all(axis=1).tolist()
    x = np.broadcast_to(x0, (B, n)).copy() if x0.ndim == 1 else x0.copy()
    P = P0
    h = N  # first step of the constant-gain tail (N: none)
    for k in range(N):
        if steps is not None:  # this step's own interval (irregular sampling)
            F, Q = steps[0][steps[2][k]], steps[1][steps[2][k]]
        # Predict (thesis eqs. 4.8-4.9): x⁻ = F x, P⁻ = F P Fᵀ + Q. The rows of x are runs.
        x_prior, P_prior = core.predict(x, P, F, Q)
        # Update (eqs. 4.10-4.13): S, K, and P in Joseph form; then x = x⁻ + K (z − H x⁻).
        if complete is None or complete[k]:
            x, P, K, S, nu, nis_values[:, k] = core.update(x_prior, P_prior, zT[:, :, k], H, R, I)
        else:
            # The predicted innovation covariance is defined whether or not z[k] was measured.
            S = H @ P_prior @ H.T + R
            x, P, K, nu, nis_values[:, k], nis_dof[k] = _update_measured(
                x_prior, P_prior, zT[:, :, k], H, R, I, finite[k]
            )
        xT[:, :, k], nuT[:, :, k] = x, nu
        P_head[k], K_head[k], S_head[k] = P, K, S
        if watch is not None and watch.settled(K) and k + 1 < N:
            h = k + 1
            break

    if h == N:
        if method == "steady-state":
            raise ValueError(
                "method='steady-state' was requested but the gain did not converge to machine "
                f"precision within the {N} steps of the record"
            )
        cov = Covariance(N=N, P_head=P_head, K_head=K_head, S_head=S_head)
        method = "recursive"
    else:
        K_ss, S_ss = K_head[h - 1].copy(), S_head[h - 1].copy()
        A, C = constant_gain_tail(model, K_ss, xT, nuT, nis_values, zT, h, S_ss)
        cov = Covariance(
            N=N,
            P_head=P_head[:h].copy(),
            K_head=K_head[:h].copy(),
            S_head=S_head[:h].copy(),
            K_tail=K_ss,
            S_tail=S_ss,
            A_tail=A,
            C_tail=C,
        )
        method = "steady-state"
    converged = _last_change(_gain_changes(K_head[:h]))
    return _Filtered(
        np.moveaxis(xT, 1, 2), np.moveaxis(nuT, 1, 2), nis_values, nis_dof, method, converged, cov
    )


# --------------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------------


def run(
    model: StateSpaceModel,
    z: np.ndarray,
    *,
    x0: np.ndarray,
    P0: np.ndarray,
    method: str = "auto",
    dt_s=None,
) -> KalmanResult:
    """Run the Kalman filter over a record of measurements.

    Parameters
    ----------
    model : StateSpaceModel
        From :func:`imulib.models.constant_velocity` or
        :func:`imulib.models.constant_acceleration`.
    z : ndarray, shape (N, m) or (N,)
        Measurements in SI units of the measured quantities (m, m/s or m/s²), one row per step;
        a 1-D array is allowed when the model measures a single component. NaN marks a missing
        component (see :mod:`imulib.kalman`).
    x0 : ndarray, shape (n,)
        Initial state estimate (before the first prediction).
    P0 : ndarray, shape (n, n)
        Its covariance, symmetric positive semi-definite.
    method : {"auto", "recursive", "steady-state"}, optional
        ``"auto"`` takes the exact fast path when the record has no NaN and the gain converges
        within the record; ``"recursive"`` forces the plain predict/update loop;
        ``"steady-state"`` requires the fast path and raises if it cannot be taken.
    dt_s : array_like, shape (N,), optional
        The interval before each measurement, s (e.g. ``np.diff(t_s, prepend=t_s[0] - dt)``):
        each step then predicts over its own interval, with F and Q from
        :func:`imulib.models.discretize`. Default: every step is ``model.dt``. Intervals that
        all equal ``model.dt`` (to 1e-12 relative) keep the fast path; others use the loop.

    Returns
    -------
    KalmanResult

    Raises
    ------
    TypeError
        If model is not a StateSpaceModel.
    ValueError
        If x0, P0 or z have the wrong shape, P0 is not symmetric positive semi-definite, z
        contains ±inf, or method is unknown (or "steady-state" is impossible).

    References
    ----------
    Thesis eqs. 4.8-4.13 (corrected); Bar-Shalom et al. 2001, §5.2.4 and eq. 5.2.3-18 (Joseph
    form); filterpy ``KalmanFilter.predict``/``update`` (the reference implementation in the
    tests).

    Examples
    --------
    >>> import numpy as np
    >>> from imulib import kalman, models
    >>> model = models.constant_velocity(0.02, q=0.1, r=1e-4, axes=1)
    >>> z = np.full(1000, 0.5)  # a constant measured velocity, m/s
    >>> result = kalman.run(model, z, x0=np.zeros(2), P0=np.eye(2))
    >>> result.method, result.x.shape, result.P.shape
    ('steady-state', (1000, 2), (1000, 2, 2))
    >>> round(float(result.x[-1, 1]), 6)
    0.5
    """
    model = check_model(model)
    check_method(method)
    z, finite = check_z(model, z)
    if method == "steady-state" and finite is not None:
        raise ValueError("method='steady-state' needs a record without NaN measurements")
    x0 = check_x0(model, x0)
    P0 = check_P0(model, P0)
    steps = _steps(model, dt_s, z.shape[0])
    if method == "steady-state" and steps is not None:
        raise ValueError("method='steady-state' needs a constant step (dt_s varies)")
    out = _filter(model, z.T[None], x0, P0, method, finite, steps)
    nan_steps = np.arange(0) if finite is None else np.flatnonzero(~finite.all(axis=1))
    return KalmanResult(
        x=out.x[0],
        innovation=out.innovation[0],
        nis=out.nis[0],
        nis_dof=out.nis_dof,
        method=out.method,
        gain_converged_at=out.converged,
        nan_steps=nan_steps,
        state_names=model.state_names,
        _cov=out.cov,
    )


def _steps(model: StateSpaceModel, dt_s, N: int):
    """None for constant steps of model.dt, else (F, Q, index) for each step's interval."""
    if dt_s is None:
        return None
    dt = np.asarray(dt_s, dtype=np.float64)
    if dt.shape != (N,):
        raise ValueError(
            f"dt_s must have one interval per measurement, shape ({N},); got {dt.shape}"
        )
    if np.allclose(dt, model.dt, rtol=1e-12, atol=0):
        return None
    return discretize(model, dt)


def run_many(
    model: StateSpaceModel,
    Z: np.ndarray,
    *,
    x0: np.ndarray,
    P0: np.ndarray,
    method: str = "auto",
) -> KalmanBatchResult:
    """Filter many independent records (e.g. Monte Carlo runs) with one covariance recursion.

    The covariance, gain and innovation covariance do not depend on the data, so they are
    computed once; the state recursion is vectorised over the runs.

    Parameters
    ----------
    model : StateSpaceModel
    Z : ndarray, shape (runs, N, m)
        Measurements (SI units); must be finite ((runs, N) is allowed for m = 1).
    x0 : ndarray, shape (n,) or (runs, n)
        Initial estimate, shared or one per run.
    P0 : ndarray, shape (n, n)
        Initial covariance, shared.
    method : {"auto", "recursive", "steady-state"}, optional
        As in :func:`run`.

    Returns
    -------
    KalmanBatchResult

    Raises
    ------
    TypeError, ValueError
        As :func:`run`; also if Z is not finite.

    Examples
    --------
    >>> import numpy as np
    >>> from imulib import kalman, models
    >>> model = models.constant_velocity(0.02, q=0.1, r=1e-4, axes=1)
    >>> Z = np.random.default_rng(0).normal(0.0, 1e-2, size=(8, 500, 1))
    >>> batch = kalman.run_many(model, Z, x0=np.zeros(2), P0=np.eye(2))
    >>> batch.x.shape, batch.P.shape
    ((8, 500, 2), (500, 2, 2))
    """
    model = check_model(model)
    check_method(method)
    Z, finite = check_z(model, Z, batch=True)
    if finite is not None:
        raise ValueError("Z must be finite for run_many (use run for records with NaN)")
    x0 = check_x0(model, x0, runs=Z.shape[0])
    P0 = check_P0(model, P0)
    out = _filter(model, np.swapaxes(Z, 1, 2), x0, P0, method, None)
    return KalmanBatchResult(
        x=out.x,
        innovation=out.innovation,
        nis=out.nis,
        nis_dof=out.nis_dof,
        method=out.method,
        gain_converged_at=out.converged,
        state_names=model.state_names,
        _cov=out.cov,
    )


# --------------------------------------------------------------------------------------------
# Steady state
# --------------------------------------------------------------------------------------------


# float64 keeps ~16 digits: a P0 this many times the measurement variance loses them all in
# the first update P − K H P (Bar-Shalom et al. 2001, §5.2.3 on the Joseph form's motivation).
_P0_PRECISION_RATIO = 1e12


def precision_warnings(
    model: StateSpaceModel, p0: float, q: float, *, names=("P0", "q")
) -> list[str]:
    """Warn where float64 cannot carry the filter: P0 or Q far above the measurement variance.

    float64 keeps about 16 digits. A P0 (or a process noise per step) over 10¹² times the
    smallest measurement variance r makes the first update subtract numbers that differ in
    their 16th digit: the covariance loses its precision, and with such a Q the filter just
    follows z (Bar-Shalom et al. 2001, §5.2.3).

    Parameters
    ----------
    model : StateSpaceModel
        The model the filter runs (its ``R`` and per-step ``Q``).
    p0 : float
        The initial covariance, × identity.
    q : float
        The process noise spectral density the model was built with (for the message).
    names : (str, str)
        How the caller spells ``p0`` and ``q`` in the messages (the CLI: ``--p0``, ``--q``).

    Returns
    -------
    list of str
        The warnings; empty for a plausible P0 and q.

    Examples
    --------
    >>> from imulib.models import constant_acceleration
    >>> model = constant_acceleration(0.1, 1e-3, 1e-2)
    >>> precision_warnings(model, 1.0, 1e-3), precision_warnings(model, 1e300, 1e-3)[0][:25]
    ([], 'P0 1e+300 is 1e+302 × the')
    """
    p0_name, q_name = names
    r_min = float(np.min(np.diag(model.R)))
    warnings = []
    ratio = p0 / r_min
    if ratio > _P0_PRECISION_RATIO:
        warnings.append(
            f"{p0_name} {p0:g} is {ratio:.3g} × the measurement variance r = {r_min:g}: the "
            "first update subtracts numbers that differ in their 16th digit and the covariance "
            "loses its precision; a P0 a few orders of magnitude above r is uninformative enough"
        )
    q_step = float(np.max(np.diag(model.Q)))
    if q_step / r_min > _P0_PRECISION_RATIO:
        warnings.append(
            f"{q_name} {q:g} gives a process noise per step of up to {q_step:.3g}, "
            f"{q_step / r_min:.3g} × r: the filter loses precision (and just follows z)"
        )
    return warnings
