"""Steady state of the Kalman filter: the algebraic Riccati equation and gain convergence.

The thesis's models measure only the highest derivative, so position (and, for the Wiener
model, velocity) is unobservable. The gain still converges, to the solution of the algebraic
Riccati equation for the observable part plus constant, non-zero gains for the unobservable
states (they are corrected through their covariance with the observed ones). The observable
covariance approaches its limit like ρ^(2k), the unobservable states' gains like ρ^k, ρ being
the spectral radius of the steady-state filter's observable part. The unobservable variances
grow without bound whatever the data: var(x) ∝ t for the constant-velocity model; var(v) ∝ t
and var(x) ∝ t³ for the Wiener model (var(x) ∝ t² while an initial velocity uncertainty
dominates, since that error is never corrected). This is the "diverging" error band of thesis
Figs. 5.29-5.32.

References
----------
B. D. O. Anderson, J. B. Moore, *Optimal Filtering*, Prentice-Hall, 1979, ch. 4 (steady state,
detectability and stabilisability). Bar-Shalom et al. 2001, §5.2.6 and §7.5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imulib.models import StateSpaceModel, observability

from ._checks import check_model, check_P0
from .core import update_covariance


@dataclass(frozen=True, eq=False)
class SteadyState:
    """Limit of the covariance recursion (discrete algebraic Riccati equation, observable part).

    Attributes
    ----------
    K : ndarray, shape (n, m)
        Steady-state gain, including the rows of the unobservable states (which converge too).
    S : ndarray, shape (m, m)
        Steady-state innovation covariance.
    P_prior, P_posterior : ndarray, shape (n, n)
        Steady-state predicted and updated covariances. Entries between two unobservable states
        have no limit (they grow without bound) and are NaN.
    A : ndarray, shape (n, n)
        Steady-state filter transition (I − K H) F: x[k] = A x[k-1] + K z[k].
    convergence_factor : float
        Spectral radius ρ of the observable part of A. The observable covariance approaches its
        limit like ρ^(2k), the cross-covariances (hence the unobservable states' gains) like
        ρ^k times a polynomial in k.
    rank : int
        Rank of the observability matrix.
    unobservable_states : tuple of str
        Names of the unobservable states.
    """

    K: np.ndarray
    S: np.ndarray
    P_prior: np.ndarray
    P_posterior: np.ndarray
    A: np.ndarray
    convergence_factor: float
    rank: int
    unobservable_states: tuple[str, ...]


def steady_state(model: StateSpaceModel) -> SteadyState:
    """Steady-state Kalman filter from the discrete algebraic Riccati equation.

    The full DARE has no stabilising solution when some states are unobservable (their variance
    grows without bound), so the model is split by a Kalman observability decomposition into
    observable coordinates o and unobservable coordinates u, in which F = [[F_oo, 0], [F_uo,
    F_uu]] and H = [H_o, 0]. The DARE is solved for (F_oo, H_o, Q_oo, R) with
    :func:`scipy.linalg.solve_discrete_are`; the prior cross-covariance X = P⁻_uo then solves the
    Stein equation X = F_uu X Āᵀ + F_uo P⁺_oo F_ooᵀ + Q_uo with Ā = F_oo (I − K_o H_o), which has a
    unique solution because the unobservable modes here are integrators (|λ| = 1) and Ā is stable.
    The unobservable states' gain is K_u = X H_oᵀ S⁻¹: a constant, in general non-zero (a velocity
    innovation still corrects the position estimate of the constant-velocity model).

    Parameters
    ----------
    model : StateSpaceModel

    Returns
    -------
    SteadyState

    Raises
    ------
    ValueError
        If the observable part has no stabilising solution (e.g. q = 0, so that nothing drives
        the state and the gain decays to zero like 1/k instead of settling), or if an
        unobservable mode is unstable (|λ| > 1), so that its gain has no limit.

    References
    ----------
    Anderson & Moore 1979, §4.4; Bar-Shalom et al. 2001, §5.2.6 (steady-state filter); Kalman
    1963 (canonical decomposition); thesis §5 (the gain and covariance norms "converge").

    Examples
    --------
    >>> from imulib import kalman, models
    >>> ss = kalman.steady_state(models.constant_velocity(0.02, q=0.1, r=1e-4, axes=1))
    >>> ss.unobservable_states
    ('x',)
    >>> bool(ss.K[0, 0] > 0)  # the position gain converges to a non-zero constant
    True
    """
    model = check_model(model)
    F, Q, H, R = (np.asarray(a, dtype=float) for a in (model.F, model.Q, model.H, model.R))
    n = model.n
    obs = observability(model)
    To, Tu = obs.observable_basis, obs.unobservable_basis
    Foo, Fuo, Fuu = To.T @ F @ To, Tu.T @ F @ To, Tu.T @ F @ Tu
    Ho = H @ To
    Qoo, Quo = To.T @ Q @ To, Tu.T @ Q @ To
    Qoo = 0.5 * (Qoo + Qoo.T)
    import scipy.linalg  # lazy: importing imulib.kalman (every filter's core) must not load it

    try:
        P_oo = scipy.linalg.solve_discrete_are(Foo.T, Ho.T, Qoo, R)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ValueError(
            "the observable part of the model has no stabilising Riccati solution (is q = 0?): "
            f"{error}"
        ) from None
    P_oo = 0.5 * (P_oo + P_oo.T)
    S = Ho @ P_oo @ Ho.T + R
    S = 0.5 * (S + S.T)
    Ko = np.linalg.solve(S, Ho @ P_oo).T
    r = To.shape[1]
    IKH_o = np.eye(r) - Ko @ Ho
    Poo_post = IKH_o @ P_oo @ IKH_o.T + Ko @ R @ Ko.T
    Poo_post = 0.5 * (Poo_post + Poo_post.T)
    A_bar = Foo @ IKH_o
    rho = float(np.max(np.abs(np.linalg.eigvals(A_bar)))) if r else 0.0
    if not np.all(np.isfinite(P_oo)) or rho >= 1.0 - 1e-9:
        # E.g. q = 0: the DARE then has the non-stabilising solution P = 0.
        raise ValueError(
            "the observable part of the model has no stabilising Riccati solution (is q = 0?): "
            f"the steady-state filter would have a closed-loop spectral radius of {rho:.12g}"
        )

    nu = n - r
    if nu:
        rho_u = float(np.max(np.abs(np.linalg.eigvals(Fuu))))
        if rho_u * rho >= 1.0:
            raise ValueError(
                "an unobservable mode grows too fast for its gain to converge "
                f"(spectral radii {rho_u:.6g} and {rho:.6g})"
            )
        Cst = Fuo @ Poo_post @ Foo.T + Quo
        # vec(F_uu X Āᵀ) = (Ā ⊗ F_uu) vec(X) with column-major vec.
        lhs = np.eye(nu * r) - np.kron(A_bar, Fuu)
        X = np.linalg.solve(lhs, Cst.reshape(-1, order="F")).reshape((nu, r), order="F")
        Ku = np.linalg.solve(S, Ho @ X.T).T
        X_post = X @ IKH_o.T
    else:
        Ku = np.zeros((0, model.m))
        X = X_post = np.zeros((0, r))
    K = To @ Ko + Tu @ Ku

    def assemble(P_block: np.ndarray, cross: np.ndarray) -> np.ndarray:
        P = To @ P_block @ To.T + Tu @ cross @ To.T + To @ cross.T @ Tu.T
        touches_u = np.linalg.norm(Tu, axis=1) > 1e-12 if nu else np.zeros(n, dtype=bool)
        P[np.ix_(touches_u, touches_u)] = np.nan
        return P

    A = (np.eye(n) - K @ H) @ F
    out = SteadyState(
        K=K,
        S=S,
        P_prior=assemble(P_oo, X),
        P_posterior=assemble(Poo_post, X_post),
        A=A,
        convergence_factor=rho,
        rank=obs.rank,
        unobservable_states=obs.unobservable_states,
    )
    return out


def gain_convergence_step(
    model: StateSpaceModel,
    P0: np.ndarray,
    *,
    rtol: float = 1e-12,
    max_steps: int = 1_000_000,
) -> int:
    """First step at which the time-varying gain matches the steady-state (DARE) gain.

    Parameters
    ----------
    model : StateSpaceModel
    P0 : ndarray, shape (n, n)
        Initial covariance (as given to :func:`run`).
    rtol : float, optional
        Relative tolerance in the Frobenius norm: ‖K_k − K_∞‖ ≤ rtol ‖K_∞‖.
    max_steps : int, optional
        Give up after this many steps.

    Returns
    -------
    int
        The step index k (0-based, as in ``KalmanResult.K``) of the first gain within rtol of
        :func:`steady_state`'s gain; that is, after k + 1 predict/update cycles.

    Raises
    ------
    ValueError
        If P0 is invalid, the steady state does not exist, or the tolerance is not reached within
        max_steps.

    Examples
    --------
    >>> import numpy as np
    >>> from imulib import kalman, models
    >>> model = models.constant_velocity(0.02, q=0.1, r=1e-4, axes=1)
    >>> kalman.gain_convergence_step(model, np.eye(2)) < 100
    True
    """
    model = check_model(model)
    P = check_P0(model, P0)
    if not rtol > 0.0:
        raise ValueError(f"rtol must be > 0, got {rtol!r}")
    K_inf = steady_state(model).K
    scale = np.linalg.norm(K_inf)
    F, Q, H, R = (np.asarray(a) for a in (model.F, model.Q, model.H, model.R))
    I = np.eye(model.n)
    for k in range(max_steps):
        P, K, _, _ = update_covariance(F @ P @ F.T + Q, H, R, I)
        if np.linalg.norm(K - K_inf) <= rtol * scale:
            return k
    raise ValueError(f"the gain did not reach rtol={rtol:g} within {max_steps} steps")
