"""Static calibration of a three-axis accelerometer: bias, scale factors, misalignment.

The deterministic part of the thesis's error model (eq. 3.3) is linear,

    ã = T·a + b,   T = I + diag(S) + M,

and gravity is a free reference input: at rest an accelerometer reads the specific
force, 1 g pointing up. Two classical ways to exploit it:

* **Known attitude** (:func:`known_attitude`, :func:`six_position`). Put the sensor in
  orientations whose specific force in the sensor frame is known (the six-position
  test: each axis up, then down, against a fixture). Each output axis is a linear
  regression on [a, 1], so all twelve parameters (nine of T, three of b) follow from
  one ordinary least-squares solve (Aggarwal et al. 2008; Titterton & Weston 2004,
  ch. 8).
* **Many orientations, no fixture** (:func:`multi_position`). Hold the sensor still in
  many unknown orientations and ask only that the corrected reading have length g:
  |T⁻¹(ã − b)| = g, solved with :func:`scipy.optimize.least_squares`. The attitudes are
  unknown, so T is identifiable only up to a rotation; the fit uses **nine parameters**
  with T upper-triangular (b, S and the three misalignments M_xy, M_xz, M_yz). That
  fixes the frame: the sensor's z axis *is* the reference z axis and its y axis lies in
  the reference y–z plane (Skog & Händel 2006; Fong, Ong & Nee 2008; Tedaldi, Pretto &
  Menegatti 2014). A general T = U·Q (RQ decomposition) is recovered as its
  upper-triangular factor U.

Both report standard errors from the linearised least-squares covariance scaled by the
residual variance, σ̂²·(JᵀJ)⁻¹ (Seber & Wild 1989, ch. 2), unless the measurement noise is
given. (Slightly over 500 lines: the two methods share the result type, the parameter layout
and the covariance, and are read side by side.)

References
----------
Thesis §3.2.1 and §6 (calibration of deterministic errors as future work), ref. [10]:
P. Aggarwal, Z. Syed, X. Niu, N. El-Sheimy, "A standard testing and calibration
procedure for low cost MEMS inertial sensors and units", J. Navigation 61 (2008)
323–336. D. Titterton, J. Weston, *Strapdown Inertial Navigation Technology*, 2nd ed.
(2004), ch. 8. I. Skog, P. Händel, "Calibration of a MEMS inertial measurement unit",
XVII IMEKO World Congress (2006). D. Tedaldi, A. Pretto, E. Menegatti, "A robust and
easy to implement method for IMU calibration without external equipments", ICRA 2014.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from .units import STANDARD_GRAVITY_MPS2

__all__ = [
    "SIX_POSITIONS",
    "CalibrationResult",
    "six_position_reference",
    "six_position",
    "check_orientations",
    "known_attitude",
    "multi_position",
]

#: The six orientations of the six-position test: the axis that points up, in this order.
SIX_POSITIONS = ("+x", "-x", "+y", "-y", "+z", "-z")

_AXES = "xyz"
_OFF_DIAGONAL = [(i, j) for i in range(3) for j in range(3) if i != j]
# Reject a least-squares problem whose normal matrix is this ill-conditioned: the data do
# not determine every parameter.
_MAX_COND = 1e10
# Points whose spread out of their best-fitting plane is below this fraction of the in-plane
# spread lie "on a plane": an ellipsoid through them is not determined.
_MIN_PLANARITY = 1e-4


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Estimated deterministic errors ã = (I + diag(S) + M)·a + b, with standard errors.

    Attributes
    ----------
    method : str
        ``"six-position"``, ``"known-attitude"`` or ``"multi-position"``.
    bias : (3,) ndarray
        b, in ``unit`` (m/s² for an accelerometer).
    scale_factor : (3,) ndarray
        S, dimensionless fraction.
    misalignment : (3, 3) ndarray
        M, rad (small angles), zero diagonal; entry [i, j] couples input j into axis i.
        Below the diagonal it is 0 by construction for ``"multi-position"``.
    bias_se, scale_factor_se, misalignment_se : ndarray
        Standard errors of the above (same shapes and units). NaN marks a term that was
        not estimated (the diagonal of M; the lower triangle in ``"multi-position"``).
    parameter_names : tuple of str
        Names of the estimated parameters, in the order of ``covariance``
        (``b_x``, …, ``S_x``, …, ``M_xy``, …).
    covariance : (p, p) ndarray
        Covariance of the estimates, in the units above.
    residual_rms : float
        RMS residual, in ``unit``: of ã − (T·a + b) over all axes (known attitude) or of
        |T⁻¹(ã − b)| − g (multi-position).
    n_observations : int
        Number of scalar residuals.
    dof : int
        Degrees of freedom of the residual variance (observations − parameters).
    unit : str
        Unit of the bias and the residual.
    """

    method: str
    bias: np.ndarray
    scale_factor: np.ndarray
    misalignment: np.ndarray
    bias_se: np.ndarray
    scale_factor_se: np.ndarray
    misalignment_se: np.ndarray
    parameter_names: tuple
    covariance: np.ndarray
    residual_rms: float
    n_observations: int
    dof: int
    unit: str = "m/s^2"

    @property
    def matrix(self) -> np.ndarray:
        """T = I + diag(S) + M (dimensionless, 3×3)."""
        return np.eye(3) + np.diag(self.scale_factor) + self.misalignment

    def correct(self, measured) -> np.ndarray:
        """Apply the calibration: a = T⁻¹(ã − b) for every row of ``measured`` (N, 3) or (3,)."""
        x = np.asarray(measured, dtype=np.float64)
        if x.shape[-1:] != (3,):
            raise ValueError(f"measured: last dimension must be 3 (x, y, z), got shape {x.shape}")
        return np.linalg.solve(self.matrix, (x - self.bias).T).T

    def to_frame(self) -> pd.DataFrame:
        """One row per estimated parameter: ``estimate``, ``std_error``, ``unit``.

        Examples
        --------
        >>> ref = six_position_reference()
        >>> res = six_position(ref + [0.1, -0.2, 0.3], measurement_std=1e-3)
        >>> round(float(res.to_frame().loc["b_z", "estimate"]), 6)
        0.3
        """
        est, se, units = [], [], []
        for name in self.parameter_names:
            kind, axes = name.split("_")
            if kind == "b":
                i = _AXES.index(axes)
                est.append(self.bias[i])
                se.append(self.bias_se[i])
                units.append(self.unit)
            elif kind == "S":
                i = _AXES.index(axes)
                est.append(self.scale_factor[i])
                se.append(self.scale_factor_se[i])
                units.append("1")
            else:
                i, j = _AXES.index(axes[0]), _AXES.index(axes[1])
                est.append(self.misalignment[i, j])
                se.append(self.misalignment_se[i, j])
                units.append("rad")
        return pd.DataFrame(
            {"estimate": est, "std_error": se, "unit": units},
            index=pd.Index(self.parameter_names, name="parameter"),
        )


def _frozen(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


def six_position_reference(g_mps2: float = STANDARD_GRAVITY_MPS2) -> np.ndarray:
    """The true specific force of the six positions, (6, 3), m/s², in :data:`SIX_POSITIONS` order.

    With axis i pointing up the sensor reads +g on axis i (specific force opposes gravity).

    Examples
    --------
    >>> six_position_reference(1.0)[[0, 1, 4]].tolist()
    [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    if not np.isfinite(g_mps2) or g_mps2 <= 0:
        raise ValueError(f"g_mps2 must be a positive finite number, got {g_mps2!r}")
    ref = np.zeros((6, 3))
    for k in range(3):
        ref[2 * k, k], ref[2 * k + 1, k] = g_mps2, -g_mps2
    return ref


def _as_rows(x, name):
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise ValueError(f"{name}: expected (3,) or (n, 3), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    return arr


def _check_std(measurement_std):
    if measurement_std is None:
        return None
    s = float(measurement_std)
    if not np.isfinite(s) or s <= 0:
        raise ValueError(f"measurement_std must be positive and finite, got {measurement_std!r}")
    return s


def known_attitude(
    measured,
    reference,
    *,
    measurement_std: float | None = None,
    unit: str = "m/s^2",
    method: str = "known-attitude",
) -> CalibrationResult:
    """Fit all twelve parameters of ã = T·a + b to readings at known specific forces.

    Each output axis i is the linear regression ã_i = T_i·a + b_i on the design matrix
    X = [a, 1]; one least-squares solve gives the three rows of T and b. S = diag(T) − 1,
    M = off-diagonal part of T.

    Parameters
    ----------
    measured : (n, 3) array_like
        Sensor readings, ``unit`` (m/s²): one row per sample or per position average.
    reference : (n, 3) array_like
        The true specific force of each row in the sensor frame, same unit.
    measurement_std : float, optional
        Known standard deviation of one reading per axis, ``unit``. Default: estimated
        from the residuals (per axis, with n − 4 degrees of freedom).
    unit : str
        Unit label for the result.
    method : str
        Label stored in the result.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ValueError
        Shapes differ, values not finite, fewer than five rows without
        ``measurement_std`` (four parameters per axis and a residual variance), or a
        degenerate set of references (all on one plane, e.g. no reading with z ≠ 0): T
        and b are then not determined.

    References
    ----------
    Thesis eq. 3.3 and ref. [10] (Aggarwal et al. 2008); Titterton & Weston (2004), ch. 8.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> ref = six_position_reference()
    >>> T = np.eye(3) + np.diag([0.01, -0.02, 0.005]); T[0, 1] = 0.003
    >>> res = known_attitude(ref @ T.T + [0.1, 0.2, -0.3], ref, measurement_std=1e-3)
    >>> res.scale_factor.round(6).tolist(), round(float(res.misalignment[0, 1]), 6)
    ([0.01, -0.02, 0.005], 0.003)
    """
    y = _as_rows(measured, "measured")
    a = _as_rows(reference, "reference")
    if y.shape != a.shape:
        raise ValueError(f"measured {y.shape} and reference {a.shape} must have the same shape")
    std = _check_std(measurement_std)
    n = y.shape[0]
    if n < 4 or (std is None and n < 5):
        raise ValueError(
            f"{n} row(s): the 12-parameter model needs at least 4 reference vectors, and 5 "
            "or more to estimate the noise from the residuals (or give measurement_std)"
        )
    x = np.column_stack([a, np.ones(n)])
    sv = np.linalg.svd(x, compute_uv=False)
    if sv[-1] <= sv[0] / np.sqrt(_MAX_COND):
        raise ValueError(
            "degenerate orientation set: the reference vectors lie on one plane (e.g. no "
            "position with the z axis vertical), so bias, scale factor and misalignment "
            f"are not all determined (singular values of [a, 1]: {np.round(sv, 6).tolist()})"
        )
    theta, *_ = np.linalg.lstsq(x, y, rcond=None)  # (4, 3): column i is [T_i0, T_i1, T_i2, b_i]
    resid = y - x @ theta
    dof = n - 4
    if std is None:
        var_axis = (resid**2).sum(axis=0) / dof
    else:
        var_axis = np.full(3, std**2)
    xtx_inv = np.linalg.inv(x.T @ x)
    t_mat, bias = theta[:3].T, theta[3]

    names = [f"b_{c}" for c in _AXES] + [f"S_{c}" for c in _AXES]
    names += [f"M_{_AXES[i]}{_AXES[j]}" for i, j in _OFF_DIAGONAL]
    # Index of every named parameter in the per-axis [T_i0, T_i1, T_i2, b_i] blocks.
    where = [(i, 3) for i in range(3)] + [(i, i) for i in range(3)] + _OFF_DIAGONAL
    cov = np.zeros((12, 12))
    for p, (ip, kp) in enumerate(where):
        for q, (iq, kq) in enumerate(where):
            if ip == iq:  # the three axes' regressions are independent
                cov[p, q] = var_axis[ip] * xtx_inv[kp, kq]
    se = np.sqrt(np.diag(cov))
    mis_se = np.full((3, 3), np.nan)
    for p, (i, j) in enumerate(_OFF_DIAGONAL):
        mis_se[i, j] = se[6 + p]
    mis = t_mat - np.diag(np.diag(t_mat))
    arrays = _frozen(bias, np.diag(t_mat) - 1.0, mis, se[:3], se[3:6], mis_se, cov)
    return CalibrationResult(
        method=method,
        bias=arrays[0],
        scale_factor=arrays[1],
        misalignment=arrays[2],
        bias_se=arrays[3],
        scale_factor_se=arrays[4],
        misalignment_se=arrays[5],
        parameter_names=tuple(names),
        covariance=arrays[6],
        residual_rms=float(np.sqrt(np.mean(resid**2))),
        n_observations=3 * n,
        dof=3 * dof,
        unit=unit,
    )


def six_position(
    measured,
    *,
    g_mps2: float = STANDARD_GRAVITY_MPS2,
    measurement_std: float | None = None,
) -> CalibrationResult:
    """The six-position static test: each axis up, then down (thesis ref. [10]).

    With the six position averages alone the least-squares solution is the classical
    closed form of Aggarwal et al. (2008): column j of T is
    (ã(+j) − ã(−j)) / (2g), and b is the mean of the six readings. Passing every sample
    of every position instead gives the same estimates with a residual variance that
    reflects the sample noise.

    Parameters
    ----------
    measured : (6, 3), (6, n, 3), a sequence of six (n_k, 3) arrays, or a mapping
        Readings in m/s² for the positions of :data:`SIX_POSITIONS` (in that order, or
        keyed by ``"+x"``, ``"-x"``, …): one average per position, or all samples.
    g_mps2 : float
        Local gravity, m/s² (standard gravity by default).
    measurement_std : float, optional
        Known standard deviation of one row of ``measured`` per axis, m/s² (for position
        averages: the sample σ / √n). Required with only six averages if the two residual
        degrees of freedom per axis are not to set the uncertainty.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ValueError
        Not exactly six positions, a missing key, or bad shapes.

    References
    ----------
    Aggarwal et al. (2008), six-position static test (thesis ref. [10]).

    Examples
    --------
    >>> ref = six_position_reference()
    >>> res = six_position(ref * 1.01 + 0.05)
    >>> res.scale_factor.round(9).tolist(), res.bias.round(9).tolist()
    ([0.01, 0.01, 0.01], [0.05, 0.05, 0.05])
    """
    if isinstance(measured, Mapping):
        missing = [k for k in SIX_POSITIONS if k not in measured]
        if missing or len(measured) != 6:
            raise ValueError(
                f"measured: expected the keys {list(SIX_POSITIONS)}, got {list(measured)}"
            )
        groups = [measured[k] for k in SIX_POSITIONS]
    else:
        groups = list(measured)
    if len(groups) != 6:
        raise ValueError(f"measured: expected 6 positions {SIX_POSITIONS}, got {len(groups)}")
    ref = six_position_reference(g_mps2)
    rows, refs = [], []
    for k, g in enumerate(groups):
        r = _as_rows(g, f"measured[{SIX_POSITIONS[k]!r}]")
        rows.append(r)
        refs.append(np.broadcast_to(ref[k], r.shape))
    return known_attitude(
        np.concatenate(rows),
        np.concatenate(refs),
        measurement_std=measurement_std,
        method="six-position",
    )


def check_orientations(
    means: Mapping, g_mps2: float = STANDARD_GRAVITY_MPS2, *, sources: Mapping | None = None
) -> float:
    """Refuse six averages that are not the six orientations; return cond([mean, 1]).

    Each position must read more than g/2 along its axis with the right sign and less than
    g/2 on the others, and no two positions may read the same (within 10⁻³ g). For six ideal
    positions the matrix of [mean, 1] rows has condition number √2·g/√6 ≈ 5.7
    (g = 9.81 m/s²); the same record six times makes it singular.

    Parameters
    ----------
    means : mapping of str to array_like, shape (3,)
        The average reading of each position of :data:`SIX_POSITIONS` (``"+x"`` …), m/s².
    g_mps2 : float
        Local gravity, m/s².
    sources : mapping of str to str, optional
        The file (or record) of each position, named in the error message.

    Returns
    -------
    float
        The condition number of the six [mean, 1] rows.

    Raises
    ------
    ValueError
        A position that does not point its axis up, or two that read the same.

    Examples
    --------
    >>> means = dict(zip(SIX_POSITIONS, six_position_reference()))
    >>> round(check_orientations(means), 2)
    5.66
    """
    g = g_mps2
    named = {p: f" ({sources[p]})" if sources else "" for p in means}
    rows = np.array([[*m, 1.0] for m in means.values()])
    cond = float(np.linalg.cond(rows))
    problems = []
    for position, m in means.items():
        axis, sign = "xyz".index(position[1]), 1.0 if position[0] == "+" else -1.0
        others = np.delete(np.abs(m), axis)
        if not (sign * m[axis] > g / 2 and (others < g / 2).all()):
            shown = ", ".join(f"{v:.3g}" for v in m)
            problems.append(f"{position}{named[position]} reads ({shown}) m/s²")
    names = list(means)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if np.allclose(means[a], means[b], rtol=0, atol=1e-3 * g):
                both = f" ({sources[a]}, {sources[b]})" if sources else ""
                problems.append(f"{a} and {b} read the same{both}")
    if problems:
        raise ValueError(
            f"the six {'files' if sources else 'averages'} are not the six orientations "
            "+x -x +y -y +z -z (axis up): "
            + "; ".join(problems)
            + f"; condition number of the [mean, 1] matrix {cond:.3g} (≈ 5.7 for six true "
            "positions)"
        )
    return cond


# --- many orientations ------------------------------------------------------------------------

_UPPER = [(0, 1), (0, 2), (1, 2)]


def _unpack(theta):
    u = np.eye(3) + np.diag(theta[3:6])
    for p, (i, j) in enumerate(_UPPER):
        u[i, j] = theta[6 + p]
    return theta[:3], u


def _check_not_planar(y: np.ndarray) -> None:
    """Refuse readings that lie on one plane: the ellipsoid through them is not determined."""
    centred = y - y.mean(axis=0)
    ev = np.linalg.eigvalsh(centred.T @ centred)
    if ev[0] <= _MIN_PLANARITY * ev[-1]:
        raise ValueError(
            "degenerate orientation set: the readings lie (within noise) on one plane, as "
            "when the sensor is only turned about one axis, so the ellipsoid |T⁻¹(ã − b)| = g "
            f"is not determined (out-of-plane/in-plane spread {np.sqrt(ev[0] / ev[-1]):.2g}); "
            "add orientations that tilt every axis"
        )


def _ellipsoid_residual(theta: np.ndarray, y: np.ndarray, g_mps2: float) -> np.ndarray:
    """The residuals |T⁻¹(ã_k − b)| − g of :func:`multi_position`, (n,)."""
    b, u = _unpack(theta)
    return np.linalg.norm(np.linalg.solve(u, (y - b).T).T, axis=1) - g_mps2


def _ellipsoid_jacobian(theta: np.ndarray, y: np.ndarray, g_mps2: float) -> np.ndarray:
    """(n, 9) Jacobian of :func:`_ellipsoid_residual` (``g_mps2`` drops out)."""
    # r = |u|−g, u = K(ã − b), K = U⁻¹: dr = n̂ᵀ dv, dv = −K dU v − K db.
    b, u = _unpack(theta)
    k_inv = np.linalg.inv(u)
    v = (y - b) @ k_inv.T
    nrm = np.linalg.norm(v, axis=1, keepdims=True)
    w = (v / nrm) @ k_inv  # rows: Kᵀ n̂
    jac = np.empty((y.shape[0], 9))
    jac[:, :3] = -w
    for i in range(3):
        jac[:, 3 + i] = -w[:, i] * v[:, i]
    for p, (i, j) in enumerate(_UPPER):
        jac[:, 6 + p] = -w[:, i] * v[:, j]
    return jac


def multi_position(
    measured,
    *,
    g_mps2: float = STANDARD_GRAVITY_MPS2,
    unit: str = "m/s^2",
) -> CalibrationResult:
    """Calibrate from many static orientations of unknown attitude: |T⁻¹(ã − b)| = g.

    Nine parameters (b, S, and M upper-triangular: M_xy, M_xz, M_yz) are fitted with
    :func:`scipy.optimize.least_squares` (trust-region reflective, analytic Jacobian),
    starting from the ideal sensor. Residual k is |T⁻¹(ã_k − b)| − g.

    Parameters
    ----------
    measured : (n, 3) array_like
        One reading (preferably a many-sample average) per static orientation, m/s²;
        n ≥ 10 (nine parameters and a residual variance). Twenty or more orientations
        spread over the sphere give a well-conditioned fit.
    g_mps2 : float
        Magnitude of local gravity, m/s².
    unit : str
        Unit label for the result.

    Returns
    -------
    CalibrationResult
        ``misalignment`` is upper-triangular; the lower triangle's standard errors are NaN.

    Raises
    ------
    ValueError
        Fewer than ten orientations; non-finite values; a degenerate set (all readings
        near one plane, e.g. the sensor only turned about one axis: the ellipsoid is not
        determined); or a fit whose Jacobian is rank-deficient.

    References
    ----------
    Skog & Händel (2006); Fong, Ong & Nee (2008), Meas. Sci. Technol. 19 085202;
    Tedaldi et al. (2014). Covariance: Seber & Wild (1989), *Nonlinear Regression*, ch. 2
    (asymptotic covariance σ̂²(JᵀJ)⁻¹).

    Examples
    --------
    >>> rng = np.random.default_rng(3)
    >>> d = rng.standard_normal((30, 3)); d /= np.linalg.norm(d, axis=1, keepdims=True)
    >>> T = np.array([[1.01, 0.002, -0.001], [0, 0.99, 0.003], [0, 0, 1.005]])
    >>> res = multi_position(9.80665 * d @ T.T + [0.2, -0.1, 0.3])
    >>> res.bias.round(6).tolist()
    [0.2, -0.1, 0.3]
    """
    y = _as_rows(measured, "measured")
    n = y.shape[0]
    if n < 10:
        raise ValueError(
            f"{n} orientation(s): the nine-parameter fit needs at least 10 (better 20+)"
        )
    if not np.isfinite(g_mps2) or g_mps2 <= 0:
        raise ValueError(f"g_mps2 must be a positive finite number, got {g_mps2!r}")
    _check_not_planar(y)
    fit = least_squares(_ellipsoid_residual, np.zeros(9), jac=_ellipsoid_jacobian,
                        method="trf", x_scale="jac", args=(y, g_mps2))  # fmt: skip
    if not fit.success:
        raise ValueError(f"the least-squares fit did not converge: {fit.message}")
    jac = _ellipsoid_jacobian(fit.x, y, g_mps2)
    jtj = jac.T @ jac
    cond = np.linalg.cond(jtj)
    if not cond < _MAX_COND:
        raise ValueError(
            f"degenerate orientation set: the fit's normal matrix has condition number "
            f"{cond:.3g}, so some parameters are not determined; add orientations"
        )
    r = fit.fun
    dof = n - 9
    cov = np.linalg.inv(jtj) * (r @ r / dof)
    se = np.sqrt(np.diag(cov))
    b, u = _unpack(fit.x)
    mis = u - np.diag(np.diag(u))
    mis_se = np.full((3, 3), np.nan)
    for p, (i, j) in enumerate(_UPPER):
        mis_se[i, j] = se[6 + p]
    names = [f"b_{c}" for c in _AXES] + [f"S_{c}" for c in _AXES]
    names += [f"M_{_AXES[i]}{_AXES[j]}" for i, j in _UPPER]
    arrays = _frozen(b.copy(), np.diag(u) - 1.0, mis, se[:3], se[3:6], mis_se, cov)
    return CalibrationResult(
        method="multi-position",
        bias=arrays[0],
        scale_factor=arrays[1],
        misalignment=arrays[2],
        bias_se=arrays[3],
        scale_factor_se=arrays[4],
        misalignment_se=arrays[5],
        parameter_names=tuple(names),
        covariance=arrays[6],
        residual_rms=float(np.sqrt(np.mean(r**2))),
        n_observations=n,
        dof=dof,
        unit=unit,
    )
