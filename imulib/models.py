"""Linear state-space models of the thesis: constant velocity and constant acceleration ("Wiener").

Both models describe each axis independently as a chain of integrators driven by white noise,

    x[k+1] = F x[k] + w[k],   w[k] ~ N(0, Q)      (thesis eqs. 4.5, 4.18-4.19, 4.29)
    z[k]   = H x[k] + v[k],   v[k] ~ N(0, R)      (thesis eqs. 4.6, 4.20, 4.30, corrected)

with the state ordered axis after axis, each axis position, velocity (, acceleration): ``[x, vx, y,
vy]`` for the constant-velocity model and ``[x, vx, ax, y, vy, ay]`` for the constant-acceleration
model, exactly as the thesis writes them.

Two process-noise forms are offered, because the thesis names one and prints the other:

* ``q_form="continuous"``: the continuous white-noise forms the thesis prints (eqs. 4.21, 4.31).
  ``q`` is the power spectral density of the white noise driving the highest derivative:
  acceleration for the constant-velocity model (unit (m/s²)²/Hz = m²/s³), jerk for the
  constant-acceleration model (unit (m/s³)²/Hz = m²/s⁵). Q is the exact integral
  ∫₀^Δt e^{As} L q Lᵀ e^{Aᵀs} ds (Bar-Shalom et al. 2001, §6.2.2 CWNA and §6.2.3 CWPA).
* ``q_form="discrete"``: the discrete forms whose names the thesis uses, Q = Γ Γᵀ σ² with
  Γ = [Δt²/2, Δt]ᵀ (DWNA) or [Δt²/2, Δt, 1]ᵀ (DWPA); ``q`` is then the variance of the
  piecewise-constant acceleration over one step (m²/s⁴, DWNA) or of the acceleration increment
  over one step (m²/s⁴, DWPA) (Bar-Shalom et al. 2001, §6.3.2 and §6.3.3).

The two are not interchangeable: the same number means different things in each.

(Slightly over 500 lines: both models, their process-noise forms and the observability test
that explains their unobservable states belong together.)

References
----------
Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with Applications to Tracking and
Navigation*, Wiley, 2001, ch. 6.
R. E. Kalman, "Mathematical description of linear dynamical systems", J. SIAM Control A 1(2),
1963 (observability, canonical decomposition).
D. Pınar, *İvmeölçer Sinyallerinin İleri Yöntemlerle Analizi*, MSc thesis, Başkent University,
2017, §4.1.2, eqs. 4.14-4.31.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import isfinite

import numpy as np

__all__ = [
    "Observability",
    "StateSpaceModel",
    "constant_acceleration",
    "constant_velocity",
    "discretize",
    "observability",
]

_AXIS_NAMES = ("x", "y", "z")
_QUANTITIES = ("position", "velocity", "acceleration")
_Q_FORMS = ("continuous", "discrete")


def _state_name(quantity_index: int, axis: str) -> str:
    return (axis, "v" + axis, "a" + axis)[quantity_index]


@dataclass(frozen=True, eq=False)
class StateSpaceModel:
    """A linear time-invariant state-space model ``x[k+1] = F x[k] + w``, ``z = H x + v``.

    Built by :func:`constant_velocity` or :func:`constant_acceleration`; the arrays are read-only.

    Attributes
    ----------
    F : ndarray, shape (n, n)
        State transition matrix over one step (thesis eqs. 4.18, 4.29).
    G : ndarray, shape (n, axes)
        Noise gain of the thesis (eqs. 4.19, 4.29): how a per-axis white-noise sample enters the
        state. With ``q_form="discrete"``, ``Q == G @ G.T * q``; with ``"continuous"``, Q is the
        exact integral instead, and G is kept for reference only. Filters use Q, never G.
    H : ndarray, shape (m, n)
        Measurement matrix (thesis eqs. 4.20, 4.30), one row per measured quantity and axis.
    Q : ndarray, shape (n, n)
        Covariance of the process noise added to the state over one step, in state units squared.
    R : ndarray, shape (m, m)
        Covariance of the measurement noise, in measured units squared.
    dt : float
        Sampling interval, s.
    q : ndarray, shape (axes,)
        The noise intensity per axis, as given (see the module docstring for its unit).
    state_names : tuple of str
        Names of the state components, e.g. ``("x", "vx", "y", "vy")``.
    measurement_names : tuple of str
        Names of the measured components, e.g. ``("vx", "vy")``.
    measure : str or tuple of str
        The measured quantity (``"position"``, ``"velocity"``, ``"acceleration"``), or a tuple of
        them when several are measured.
    q_form : str
        ``"continuous"`` or ``"discrete"``.
    kind : str
        ``"constant_velocity"`` or ``"constant_acceleration"``.
    axes : int
        Number of independent axes, 1 to 3.
    """

    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    dt: float
    q: np.ndarray
    state_names: tuple[str, ...]
    measurement_names: tuple[str, ...]
    measure: str | tuple[str, ...]
    q_form: str
    kind: str
    axes: int

    @property
    def n(self) -> int:
        """Number of state components."""
        return self.F.shape[0]

    @property
    def m(self) -> int:
        """Number of measured components."""
        return self.H.shape[0]

    @property
    def order(self) -> int:
        """Number of state components per axis (2: position, velocity; 3: plus acceleration)."""
        return self.n // self.axes


def _check_dt(dt: float) -> float:
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise TypeError(f"dt must be a real number of seconds, got {dt!r}") from None
    if not isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be a finite positive number of seconds, got {dt!r}")
    return dt


def _check_axes(axes: int) -> int:
    if isinstance(axes, bool) or not isinstance(axes, int | np.integer):
        raise TypeError(f"axes must be an integer 1, 2 or 3, got {axes!r}")
    if not 1 <= axes <= 3:
        raise ValueError(f"axes must be 1, 2 or 3, got {axes}")
    return int(axes)


def _check_q(q: float | Sequence[float], axes: int) -> np.ndarray:
    qa = np.asarray(q, dtype=float)
    if qa.ndim == 0:
        qa = np.full(axes, float(qa))
    if qa.shape != (axes,):
        raise ValueError(
            f"q must be a scalar or one value per axis (shape ({axes},)), got shape {qa.shape}"
        )
    if not np.all(np.isfinite(qa)):
        raise ValueError(f"q must be finite, got {q!r}")
    if np.any(qa < 0.0):
        raise ValueError(f"q is a noise intensity and must be >= 0, got {q!r}")
    return qa


def _check_measure(measure: str | Sequence[str], order: int, kind: str) -> tuple[str, ...]:
    items = (measure,) if isinstance(measure, str) else tuple(measure)
    if not items:
        raise ValueError("measure must name at least one quantity")
    allowed = _QUANTITIES[:order]
    for item in items:
        if not isinstance(item, str) or item not in _QUANTITIES:
            raise ValueError(
                f"measure must be one of {allowed} (or a tuple of them), got {measure!r}"
            )
        if item not in allowed:
            raise ValueError(
                f"measure={item!r} is not a state of the {kind.replace('_', '-')} model, whose "
                f"states per axis are {allowed}; use constant_acceleration to measure acceleration"
            )
    if len(set(items)) != len(items):
        raise ValueError(f"measure lists a quantity twice: {measure!r}")
    return items


def _check_r(r: float | np.ndarray, m: int) -> np.ndarray:
    ra = np.asarray(r, dtype=float)
    if ra.ndim == 0:
        R = np.eye(m) * float(ra)
    elif ra.shape == (m,):
        R = np.diag(ra)
    elif ra.shape == (m, m):
        R = ra.copy()
    else:
        raise ValueError(
            f"r must be a scalar variance, a vector of {m} variances or an ({m}, {m}) covariance "
            f"matrix, got shape {ra.shape}"
        )
    if not np.all(np.isfinite(R)):
        raise ValueError("r (measurement noise covariance) must be finite")
    if not np.allclose(R, R.T, rtol=1e-12, atol=0.0):
        raise ValueError("r (measurement noise covariance) must be symmetric")
    R = 0.5 * (R + R.T)
    try:
        np.linalg.cholesky(R)
    except np.linalg.LinAlgError:
        raise ValueError(
            "r (measurement noise covariance) must be positive definite: every measurement needs "
            "noise with a variance > 0"
        ) from None
    return R


def _transition_block(dt, order: int) -> np.ndarray:
    # Exact discretisation e^{A dt} of a chain of integrators (A nilpotent, so the series stops).
    # dt is a scalar, or an array of intervals: one block per interval, shape dt.shape + (o, o).
    d = np.asarray(dt, dtype=np.float64)
    F = np.broadcast_to(np.eye(order), d.shape + (order, order)).copy()
    F[..., 0, 1] = d
    if order == 3:
        F[..., 1, 2] = d
        F[..., 0, 2] = d**2 / 2.0
    return F


def _noise_gain_block(dt, order: int) -> np.ndarray:
    d = np.asarray(dt, dtype=np.float64)
    if order == 2:
        return np.stack([d**2 / 2.0, d], axis=-1)[..., None]
    return np.stack([d**2 / 2.0, d, np.ones_like(d)], axis=-1)[..., None]


def _q_block(dt, order: int, q_form: str) -> np.ndarray:
    d = np.asarray(dt, dtype=np.float64)
    if q_form == "discrete":
        g = _noise_gain_block(d, order)
        return g @ g.mT
    if order == 2:
        # thesis eq. 4.21; Bar-Shalom et al. 2001, eq. 6.2.2-12
        rows = [[d**3 / 3.0, d**2 / 2.0], [d**2 / 2.0, d]]
    else:
        # thesis eq. 4.31; Bar-Shalom et al. 2001, eq. 6.2.3-8
        rows = [
            [d**5 / 20.0, d**4 / 8.0, d**3 / 6.0],
            [d**4 / 8.0, d**3 / 3.0, d**2 / 2.0],
            [d**3 / 6.0, d**2 / 2.0, d],
        ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def _block_diagonal(blocks) -> np.ndarray:
    """The blocks (each (..., r, c), one leading shape) on the diagonal, zeros elsewhere."""
    rows, cols = sum(b.shape[-2] for b in blocks), sum(b.shape[-1] for b in blocks)
    out = np.zeros(blocks[0].shape[:-2] + (rows, cols))
    i = j = 0
    for b in blocks:
        out[..., i : i + b.shape[-2], j : j + b.shape[-1]] = b
        i, j = i + b.shape[-2], j + b.shape[-1]
    return out


def _build(
    kind: str,
    order: int,
    dt: float,
    q: float | Sequence[float],
    r: float | np.ndarray,
    axes: int,
    measure: str | Sequence[str],
    q_form: str,
) -> StateSpaceModel:
    dt = _check_dt(dt)
    axes = _check_axes(axes)
    qa = _check_q(q, axes)
    if not isinstance(q_form, str) or q_form not in _Q_FORMS:
        raise ValueError(f"q_form must be one of {_Q_FORMS}, got {q_form!r}")
    measured = _check_measure(measure, order, kind)

    n = order * axes
    axis_names = _AXIS_NAMES[:axes]
    state_names = tuple(_state_name(i, a) for a in axis_names for i in range(order))
    quantity_index = [_QUANTITIES.index(item) for item in measured]
    # Rows axis after axis, like the state, then in the order the caller listed the quantities.
    rows = [a * order + i for a in range(axes) for i in quantity_index]
    H = np.zeros((len(rows), n))
    H[np.arange(len(rows)), rows] = 1.0

    F = _block_diagonal([_transition_block(dt, order)] * axes)
    G = _block_diagonal([_noise_gain_block(dt, order)] * axes)
    Q = _block_diagonal([_q_block(dt, order, q_form) * qa[a] for a in range(axes)])
    R = _check_r(r, len(rows))

    for array in (F, G, H, Q, R, qa):
        array.setflags(write=False)
    return StateSpaceModel(
        F=F,
        G=G,
        H=H,
        Q=Q,
        R=R,
        dt=dt,
        q=qa,
        state_names=state_names,
        measurement_names=tuple(state_names[i] for i in rows),
        measure=measured[0] if len(measured) == 1 else measured,
        q_form=q_form,
        kind=kind,
        axes=axes,
    )


def constant_velocity(
    dt: float,
    q: float | Sequence[float],
    r: float | np.ndarray,
    *,
    axes: int = 2,
    measure: str | Sequence[str] = "velocity",
    q_form: str = "continuous",
) -> StateSpaceModel:
    """Constant-velocity model, the thesis's model 1 (white-noise acceleration).

    Per axis the state is (position, velocity) and F = [[1, Δt], [0, 1]].

    Parameters
    ----------
    dt : float
        Sampling interval, s (> 0).
    q : float or sequence of float
        Process-noise intensity, one value or one per axis (>= 0). With
        ``q_form="continuous"``: power spectral density of the white acceleration noise,
        (m/s²)²/Hz = m²/s³. With ``q_form="discrete"``: variance of the acceleration held
        constant over one step, m²/s⁴.
    r : float, sequence of float or ndarray
        Measurement-noise variance in the measured unit squared (m² for position, m²/s² for
        velocity): a scalar (same for every measurement), a vector of m variances, or an
        (m, m) symmetric positive-definite covariance.
    axes : int, optional
        Number of independent axes, 1 to 3 (default 2, as the thesis: x and y).
    measure : str or tuple of str, optional
        ``"velocity"`` (the thesis, eq. 4.20), ``"position"``, or a tuple such as
        ``("position", "velocity")``.
    q_form : {"continuous", "discrete"}, optional
        Process-noise form; ``"continuous"`` (default) is the Q the thesis prints (eq. 4.21).

    Returns
    -------
    StateSpaceModel
        With state ``[x, vx, (y, vy, (z, vz))]``.

    Raises
    ------
    ValueError
        If dt is not finite and positive, q is negative, r is not symmetric positive definite,
        axes is not 1..3, or measure / q_form is unknown (including ``"acceleration"``, which is
        not a state of this model).

    References
    ----------
    Thesis eqs. 4.14-4.21; Bar-Shalom et al. 2001, §6.2.2 (CWNA) and §6.3.2 (DWNA).

    Examples
    --------
    >>> from imulib.models import constant_velocity
    >>> m = constant_velocity(0.1, q=1.0, r=0.01, axes=1)
    >>> m.state_names, m.measurement_names
    (('x', 'vx'), ('vx',))
    >>> m.Q  # q * [[dt^3/3, dt^2/2], [dt^2/2, dt]], thesis eq. 4.21
    array([[0.00033333, 0.005     ],
           [0.005     , 0.1       ]])
    """
    return _build("constant_velocity", 2, dt, q, r, axes, measure, q_form)


def constant_acceleration(
    dt: float,
    q: float | Sequence[float],
    r: float | np.ndarray,
    *,
    axes: int = 2,
    measure: str | Sequence[str] = "acceleration",
    q_form: str = "continuous",
) -> StateSpaceModel:
    """Constant-acceleration model, the thesis's model 2 (Wiener-process acceleration).

    Per axis the state is (position, velocity, acceleration) and
    F = [[1, Δt, Δt²/2], [0, 1, Δt], [0, 0, 1]].

    Parameters
    ----------
    dt : float
        Sampling interval, s (> 0).
    q : float or sequence of float
        Process-noise intensity, one value or one per axis (>= 0). With
        ``q_form="continuous"``: power spectral density of the white jerk noise,
        (m/s³)²/Hz = m²/s⁵. With ``q_form="discrete"``: variance of the acceleration increment
        over one step, m²/s⁴.
    r : float, sequence of float or ndarray
        Measurement-noise variance in the measured unit squared (m²/s⁴ for acceleration): a
        scalar, a vector of m variances, or an (m, m) symmetric positive-definite covariance.
    axes : int, optional
        Number of independent axes, 1 to 3 (default 2, as the thesis).
    measure : str or tuple of str, optional
        ``"acceleration"`` (the thesis, eq. 4.30), ``"velocity"``, ``"position"``, or a tuple of
        them.
    q_form : {"continuous", "discrete"}, optional
        Process-noise form; ``"continuous"`` (default) is the Q the thesis prints (eq. 4.31).

    Returns
    -------
    StateSpaceModel
        With state ``[x, vx, ax, (y, vy, ay, (z, vz, az))]``.

    Raises
    ------
    ValueError
        If dt is not finite and positive, q is negative, r is not symmetric positive definite,
        axes is not 1..3, or measure / q_form is unknown.

    References
    ----------
    Thesis eqs. 4.22-4.31; Bar-Shalom et al. 2001, §6.2.3 (CWPA) and §6.3.3 (DWPA).

    Examples
    --------
    >>> from imulib.models import constant_acceleration
    >>> m = constant_acceleration(0.5, q=1.0, r=0.01, axes=1, q_form="discrete")
    >>> m.Q  # G G^T q with G = [dt^2/2, dt, 1]^T
    array([[0.015625, 0.0625  , 0.125   ],
           [0.0625  , 0.25    , 0.5     ],
           [0.125   , 0.5     , 1.      ]])
    """
    return _build("constant_acceleration", 3, dt, q, r, axes, measure, q_form)


@dataclass(frozen=True, eq=False)
class Observability:
    """Observability of a model's (F, H) pair.

    Attributes
    ----------
    matrix : ndarray, shape (m * n, n)
        The observability matrix [H; H F; ...; H F^(n-1)].
    rank : int
        Its rank, computed after scaling each column to unit norm (the rank does not change,
        and the powers of Δt that make the columns differ by orders of magnitude no longer
        fool the singular-value threshold).
    n : int
        Number of states; the model is observable when ``rank == n``.
    unobservable_states : tuple of str
        Names of the states whose unit vector lies in the unobservable subspace. For the models
        of this module they span that subspace (``axis_aligned`` is then True).
    unobservable_basis : ndarray, shape (n, n - rank)
        Orthonormal basis of the unobservable subspace (the null space of ``matrix``); columns
        are coordinate unit vectors when ``axis_aligned``.
    observable_basis : ndarray, shape (n, rank)
        Orthonormal basis of its orthogonal complement, the observable subspace.
    axis_aligned : bool
        True when the unobservable subspace is spanned by coordinate axes.
    """

    matrix: np.ndarray
    rank: int
    n: int
    unobservable_states: tuple[str, ...]
    unobservable_basis: np.ndarray
    observable_basis: np.ndarray
    axis_aligned: bool

    @property
    def observable(self) -> bool:
        """True when every state is observable."""
        return self.rank == self.n


def discretize(model: StateSpaceModel, dt_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F and Q of ``model`` for each of the intervals ``dt_s`` (irregular sampling).

    The same exact discretisation as the constructors (thesis eqs. 4.18-4.21, 4.29-4.31),
    evaluated once per distinct interval, vectorised over the intervals.

    Parameters
    ----------
    model : StateSpaceModel
    dt_s : array_like, shape (N,)
        The interval before each step, s, finite and ≥ 0 (0: two samples at the same time,
        F = I and Q = 0).

    Returns
    -------
    F, Q : ndarray, shape (U, n, n)
        One transition and process-noise covariance per distinct interval.
    index : ndarray of int, shape (N,)
        ``F[index[k]]``, ``Q[index[k]]`` belong to step k.

    Examples
    --------
    >>> import numpy as np
    >>> m = constant_velocity(0.01, q=1.0, r=1.0, axes=1)
    >>> F, Q, index = discretize(m, [0.01, 0.02, 0.01])
    >>> F[index[1]][0, 1], index.tolist()
    (np.float64(0.02), [0, 1, 0])
    """
    dt = np.asarray(dt_s, dtype=np.float64).reshape(-1)
    if not (np.isfinite(dt).all() and (dt >= 0).all()):
        raise ValueError("dt_s must be finite intervals ≥ 0 s")
    unique, index = np.unique(dt, return_inverse=True)
    F = _block_diagonal([_transition_block(unique, model.order)] * model.axes)
    Q = _block_diagonal([_q_block(unique, model.order, model.q_form) * qa for qa in model.q])
    return F, Q, index


def observability(model: StateSpaceModel, *, rtol: float = 1e-10) -> Observability:
    """Observability matrix, rank and unobservable directions of a model.

    Parameters
    ----------
    model : StateSpaceModel
        The model (only F, H and state_names are used).
    rtol : float, optional
        Singular values below ``rtol`` times the largest (of the column-scaled matrix) count as
        zero.

    Returns
    -------
    Observability

    Notes
    -----
    Measuring only the highest derivative of an integrator chain leaves every lower derivative
    unobservable: a constant offset in position (constant-velocity model, velocity measured) or
    in position and velocity (Wiener model, acceleration measured) changes no measurement. The
    rank is then 1 of 2 (or 1 of 3) per axis, and the filter's variance of those states grows
    without bound whatever the data.

    References
    ----------
    Kalman 1963; Bar-Shalom et al. 2001, §3.7 (observability of linear systems); thesis eqs.
    4.18-4.20 and 4.29-4.30.

    Examples
    --------
    >>> from imulib.models import constant_velocity, observability
    >>> obs = observability(constant_velocity(0.02, q=1.0, r=1e-4))
    >>> obs.rank, obs.n, obs.unobservable_states
    (2, 4, ('x', 'y'))
    """
    F = np.asarray(model.F, dtype=float)
    H = np.asarray(model.H, dtype=float)
    n = F.shape[0]
    blocks = [H]
    for _ in range(n - 1):
        blocks.append(blocks[-1] @ F)
    O = np.vstack(blocks)

    norms = np.linalg.norm(O, axis=0)
    nonzero = norms > 0.0
    scaled = O[:, nonzero] / norms[nonzero]
    s = np.linalg.svd(scaled, compute_uv=False)
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0.0 else 0

    # Null space of O: right singular vectors of the unscaled-but-column-normalised matrix,
    # mapped back through the scaling, then re-orthonormalised.
    full_scaled = np.zeros_like(O)
    full_scaled[:, nonzero] = scaled
    _, _, vt = np.linalg.svd(full_scaled)
    null_scaled = vt[rank:].T
    inv_norms = np.where(nonzero, 1.0 / np.where(nonzero, norms, 1.0), 1.0)
    null = null_scaled * inv_norms[:, None]
    if null.shape[1]:
        null, _ = np.linalg.qr(null)

    # A coordinate axis e_i is unobservable when its projection onto the null space has unit norm.
    projection = np.linalg.norm(null, axis=1) if null.shape[1] else np.zeros(n)
    unobservable_idx = np.flatnonzero(projection > 1.0 - 1e-9)
    axis_aligned = len(unobservable_idx) == n - rank
    if axis_aligned:
        basis_u = np.eye(n)[:, unobservable_idx]
        basis_o = np.eye(n)[:, np.setdiff1d(np.arange(n), unobservable_idx)]
    else:
        basis_u = null
        full_q, _ = np.linalg.qr(np.hstack([null, np.eye(n)]))
        basis_o = full_q[:, null.shape[1] : n]
    names = tuple(model.state_names[i] for i in unobservable_idx)
    return Observability(
        matrix=O,
        rank=rank,
        n=n,
        unobservable_states=names,
        unobservable_basis=basis_u,
        observable_basis=basis_o,
        axis_aligned=bool(axis_aligned),
    )
