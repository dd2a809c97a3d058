"""Magnetometer calibration from the record itself: hard and soft iron by an ellipsoid fit.

Near a robot the field a magnetometer reads is m = S m_e + c: the earth's field m_e (constant
in the navigation frame) distorted by soft iron S (fields induced in nearby steel, and the
sensor's own scale and cross-axis errors) and offset by hard iron c (permanent magnets,
currents, the sensor's own offset). As the sensor turns, m traces an ellipsoid
(m − c)ᵀ A (m − c) = 1 (Vasconcelos et al. 2011; Renaudin et al. 2010). The fit is linear in
the nine coefficients of the quadric mᵀQm + 2uᵀm = 1, then c = −Q⁻¹u, A = Q / (1 + cᵀQc),
and the calibrated field W (m − c), W = B A^{1/2} (symmetric), has the constant norm
B = det(A)^{−1/6} (the ellipsoid's mean radius, so the unit stays the input's). Only the
symmetric part of S can be found: a rotation of the field is a heading offset, which the
heading filter's reference direction absorbs. The residual, |W(m − c)| − B, says how well one
ellipsoid explains the record: a field that changes with the robot's position (its motors, its
steel) shows up there, and in the disturbance gate (:func:`imulib.attitude.field_is_undisturbed`).

References
----------
J. F. Vasconcelos, G. Elkaim, C. Silvestre, P. Oliveira, B. Cardeira, "Geometric approach to
strapdown magnetometer calibration in sensor frame", IEEE TAES 47(2), 2011. V. Renaudin,
M. H. Afzal, G. Lachapelle, "Complete triaxis magnetometer calibration in the magnetic domain",
J. Sensors 2010, 967245.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sensors import STANDARD_GRAVITY_MPS2

__all__ = ["MagCalibration", "fit_ellipsoid", "reference_field", "dip_angle"]


@dataclass(frozen=True, eq=False)
class MagCalibration:
    """Result of :func:`fit_ellipsoid`.

    Attributes
    ----------
    offset : (3,) ndarray
        Hard iron c, the input's unit.
    soft_iron : (3, 3) ndarray
        W (symmetric): the calibrated field is W (m − c).
    field_norm : float
        B, the calibrated field's norm, the input's unit.
    residual_rms : float
        RMS of (|W(m − c)| − B) / B over the fitted samples, dimensionless.
    model : str
        "ellipsoid" (hard and soft iron) or "sphere" (hard iron only, W = I).
    n : int
        Samples fitted.
    """

    offset: np.ndarray
    soft_iron: np.ndarray
    field_norm: float
    residual_rms: float
    model: str
    n: int

    def apply(self, mag) -> np.ndarray:
        """W (m − c), (N, 3)."""
        return (np.asarray(mag, float) - self.offset) @ self.soft_iron.T

    def to_dict(self) -> dict:
        return {
            "offset": self.offset.tolist(), "soft_iron": self.soft_iron.tolist(),
            "field_norm": self.field_norm, "residual_rms": self.residual_rms,
            "model": self.model, "n": self.n,
        }  # fmt: skip


def fit_ellipsoid(mag, *, model: str = "ellipsoid", min_spread: float = 0.3) -> MagCalibration:
    """Fit hard and soft iron to a record's magnetometer samples (module docstring).

    Parameters
    ----------
    mag : (N, 3) array_like
        Raw field, any unit, sensor axes; finite.
    model : {"ellipsoid", "sphere"}
        "sphere" fits the hard iron alone (|m − c| = B, four coefficients): for records that
        turn about too few axes to fix an ellipsoid.
    min_spread : float
        Smallest allowed spread of the field's directions about the centre: the square root
        of the least eigenvalue of their scatter matrix (1/√3 ≈ 0.58 for directions spread
        over the whole sphere, 0 for a single turn axis). Below it the fit is refused.

    Raises
    ------
    ValueError
        Too few samples, directions too little spread, or no ellipsoid fits (Q not positive
        definite).
    """
    m = np.asarray(mag, float)
    if m.ndim != 2 or m.shape[1] != 3 or len(m) < 10 or not np.isfinite(m).all():
        raise ValueError(f"mag must be finite, (N >= 10, 3); got shape {m.shape}")
    if model not in ("ellipsoid", "sphere"):
        raise ValueError(f"model must be 'ellipsoid' or 'sphere', got {model!r}")
    centre0 = m.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((m - centre0) ** 2, axis=1))))
    x = (m - centre0) / scale  # conditioning: unit spread about the mean
    if model == "sphere":
        # |x|² = 2 cᵀx + (r² − |c|²)
        design = np.column_stack([2 * x, np.ones(len(x))])
        sol = np.linalg.lstsq(design, np.sum(x * x, axis=1), rcond=None)[0]
        c = sol[:3]
        radius = float(np.sqrt(sol[3] + c @ c))
        W = np.eye(3)
    else:
        X, Y, Z = x.T
        design = np.column_stack(
            [X * X, Y * Y, Z * Z, 2 * X * Y, 2 * X * Z, 2 * Y * Z, 2 * X, 2 * Y, 2 * Z]
        )
        v = np.linalg.lstsq(design, np.ones(len(x)), rcond=None)[0]
        Q = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
        c = -np.linalg.solve(Q, v[6:])
        A = Q / (1 + c @ Q @ c)
        eig, vec = np.linalg.eigh(A)
        if eig.min() <= 0:
            raise ValueError("no ellipsoid fits these samples (try model='sphere')")
        radius = float(np.prod(eig) ** (-1 / 6))
        W = radius * (vec * np.sqrt(eig)) @ vec.T
    directions = x - c
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    spread = float(np.sqrt(max(np.linalg.eigvalsh(directions.T @ directions / len(x)).min(), 0)))
    if spread < min_spread:
        raise ValueError(
            f"the field's directions spread {spread:.2f} (< {min_spread}): the record turns "
            "about too few axes to calibrate the magnetometer"
        )
    resid = np.linalg.norm((x - c) @ W.T, axis=1) / radius - 1.0
    return MagCalibration(
        offset=centre0 + scale * c, soft_iron=W, field_norm=radius * scale,
        residual_rms=float(np.sqrt(np.mean(resid**2))), model=model, n=len(m),
    )  # fmt: skip


def dip_angle(mag, up) -> np.ndarray:
    """Angle of the field below the horizontal, rad: asin(−up·m/|m|) (positive when the field
    points down, as in the northern hemisphere). ``up`` in the same (sensor) axes."""
    m = np.asarray(mag, float)
    u = np.asarray(up, float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return np.arcsin(np.clip(-np.sum(u * m, axis=-1) / np.linalg.norm(m, axis=-1), -1.0, 1.0))


def reference_field(mag_calibrated, accel_mps2, *, still_tol: float = 0.02,
                    g_mps2: float = STANDARD_GRAVITY_MPS2):  # fmt: skip
    """Calibrated field norm and dip angle (rad) for the disturbance gate: their medians.

    The dip uses the accelerometer as "up" on the samples whose |f| is within ``still_tol``·g
    of g = ``g_mps2`` (where f is mostly gravity). Medians: a disturbed stretch does not move them.
    """
    m = np.asarray(mag_calibrated, float)
    f = np.asarray(accel_mps2, float)
    quiet = np.abs(np.linalg.norm(f, axis=1) - g_mps2) <= still_tol * g_mps2
    if quiet.sum() < 10:
        raise ValueError("fewer than 10 samples with |f| near g: no dip reference")
    return float(np.median(np.linalg.norm(m, axis=1))), float(
        np.median(dip_angle(m[quiet], f[quiet]))
    )
