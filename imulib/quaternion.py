"""Unit quaternions, scalar first: product, exponential, logarithm, rotation matrix.

A quaternion q = [w, x, y, z] here is the rotation taking sensor-frame vectors into the
navigation frame, v_n = R(q) v_s (Sola 2017, §2-§3; Hamilton convention, q = [cos(θ/2),
sin(θ/2) u] for a rotation by θ about the unit axis u).

Each formula is written once, on components (``_product``, ``_exp_parts``, ``_matrix_rows``).
Two entry points share it:

* the array functions (:func:`multiply`, :func:`exp`, :func:`matrix`, …) take (..., 4) or
  (..., 3) arrays and broadcast over the leading axes;
* the ``*_single`` functions take one quaternion or rotation vector: the per-sample path of the
  filters' loops, where building and stacking arrays would cost more than the arithmetic.

Both give the same numbers: the product and the matrix are the same IEEE arithmetic; the
exponential's sine and cosine come from ``math`` on one sample and from numpy on an array (the
tests hold the two to 4 ε).

References
----------
J. Solà, "Quaternion kinematics for the error-state Kalman filter", arXiv:1711.02508 (2017),
eqs. 12 (product), 101 (exponential), 105 (logarithm), 115 (rotation matrix).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "multiply",
    "exp",
    "log",
    "matrix",
    "matrix_rows",
    "conjugate",
    "normalize",
    "slerp",
    "multiply_single",
    "exp_single",
    "matrix_single",
]

#: Below this angle, rad, sin(θ/2)/θ is its limit 1/2 (the series' next term is θ²/48 ≈ 2e-18).
_SMALL_ANGLE = 1e-8
_CONJUGATE = np.array([1.0, -1.0, -1.0, -1.0])


def _product(pw, px, py, pz, qw, qx, qy, qz):
    """Hamilton product p ⊗ q on components (Sola 2017, eq. 12)."""
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def _exp_parts(cos_half, k, vx, vy, vz):
    """[cos(θ/2), sin(θ/2)/θ · v] from cos(θ/2) and k = sin(θ/2)/θ (Sola 2017, eq. 101)."""
    return cos_half, k * vx, k * vy, k * vz


def _matrix_rows(w, x, y, z):
    """R(q) row by row (Sola 2017, eq. 115)."""
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _components(a):
    return np.moveaxis(np.asarray(a, float), -1, 0)


def multiply(p, q) -> np.ndarray:
    """Hamilton product p ⊗ q of scalar-first quaternions (broadcasts over leading axes).

    Examples
    --------
    >>> multiply([0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]).tolist()  # i j = k
    [0.0, 0.0, 0.0, 1.0]
    """
    return np.stack(_product(*_components(p), *_components(q)), axis=-1)


def exp(rotvec) -> np.ndarray:
    """Exp(θ): the unit quaternion of the rotation vector θ (rad), shape (..., 3) → (..., 4).

    Examples
    --------
    >>> np.round(exp([0.0, 0.0, np.pi / 2]), 12).tolist()  # 90° about z
    [0.707106781187, 0.0, 0.0, 0.707106781187]
    """
    rotvec = np.asarray(rotvec, float)
    angle = np.linalg.norm(rotvec, axis=-1)
    half = 0.5 * angle
    small = angle > _SMALL_ANGLE
    k = np.where(small, np.sin(half) / np.where(small, angle, 1.0), 0.5)
    return np.stack(_exp_parts(np.cos(half), k, *_components(rotvec)), axis=-1)


def log(q) -> np.ndarray:
    """Log(q): the rotation vector (rad) of a unit quaternion, the shorter way round (q and −q
    are one rotation); the inverse of :func:`exp` for angles up to π (Sola 2017, eq. 105)."""
    q = np.asarray(q, float)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(s, q[..., :1])
    k = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return k * q[..., 1:]


def matrix(q) -> np.ndarray:
    """Rotation matrix R(q) (sensor → navigation) of unit quaternions, (..., 4) → (..., 3, 3)."""
    return np.stack([np.stack(row, axis=-1) for row in matrix_rows(q)], axis=-2)


def matrix_rows(q) -> tuple:
    """R(q)'s nine entries as three rows of three arrays of q's leading shape: what
    :func:`matrix` stacks, for a caller that needs one row (row 2 is navigation z, "up", in
    sensor axes)."""
    return _matrix_rows(*_components(q))


def conjugate(q) -> np.ndarray:
    """q* = [w, −x, −y, −z]: the inverse rotation of a unit quaternion."""
    return np.asarray(q, float) * _CONJUGATE


def normalize(q) -> np.ndarray:
    """q / |q| along the last axis."""
    q = np.asarray(q, float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def slerp(t_knots, q_knots, t_query) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions given at increasing times.

    Between the knots k and k+1 the rotation turns at a constant rate about one axis, the
    shorter way round: q(t) = q_k ⊗ Exp(τ Log(q_k* ⊗ q_{k+1})), τ = (t − t_k)/(t_{k+1} − t_k)
    (Sola 2017, eq. 229; what SciPy's ``Slerp`` computes, with arrays instead of ``Rotation``
    objects, whose product alone takes ~5 ms on 3,000 samples in SciPy 1.17). Query times
    outside the knots are an error, as for SciPy; clip them first where the ends should be held.

    Parameters
    ----------
    t_knots : array_like, (K,)
        Strictly increasing knot times, s (K ≥ 2).
    q_knots : array_like, (K, 4)
        Unit quaternions at the knots, scalar first.
    t_query : array_like, (N,)
        Times to interpolate at, inside [t_knots[0], t_knots[-1]].

    Returns
    -------
    numpy.ndarray, (N, 4)

    Examples
    --------
    >>> q = slerp([0.0, 1.0], [[1.0, 0.0, 0.0, 0.0], exp([0.0, 0.0, np.pi / 2])], [0.5])
    >>> np.round(np.degrees(log(q)), 9).tolist()  # half of 90° about z
    [[0.0, 0.0, 45.0]]
    """
    t_knots, t_query = np.asarray(t_knots, float), np.asarray(t_query, float)
    q_knots = np.asarray(q_knots, float)
    if t_knots.size < 2 or np.any(np.diff(t_knots) <= 0):
        raise ValueError("slerp needs at least two strictly increasing knot times")
    if t_query.size and (t_query.min() < t_knots[0] or t_query.max() > t_knots[-1]):
        raise ValueError(
            f"slerp query times [{t_query.min()}, {t_query.max()}] leave the knots "
            f"[{t_knots[0]}, {t_knots[-1]}]"
        )
    k = np.clip(np.searchsorted(t_knots, t_query, side="right") - 1, 0, t_knots.size - 2)
    step = log(multiply(conjugate(q_knots[:-1]), q_knots[1:]))  # (K-1, 3), each ≤ π
    tau = (t_query - t_knots[k]) / (t_knots[k + 1] - t_knots[k])
    return multiply(q_knots[k], exp(tau[:, None] * step[k]))


def _floats(a) -> list:
    """One quaternion or vector as Python floats: the ``*_single`` functions compute on these,
    as the arithmetic of NumPy scalars costs about three times that of floats."""
    return np.asarray(a, float).tolist()


def multiply_single(p, q) -> np.ndarray:
    """:func:`multiply` of two single quaternions (the per-sample path, same formula)."""
    return np.array(_product(*_floats(p), *_floats(q)))


def exp_single(v) -> np.ndarray:
    """:func:`exp` of one rotation vector (the per-sample path, same formula)."""
    vx, vy, vz = _floats(v)
    angle = math.sqrt(vx * vx + vy * vy + vz * vz)
    k = math.sin(0.5 * angle) / angle if angle > _SMALL_ANGLE else 0.5
    return np.array(_exp_parts(math.cos(0.5 * angle), k, vx, vy, vz))


def matrix_single(q) -> np.ndarray:
    """:func:`matrix` of one quaternion (the per-sample path, same formula)."""
    return np.array(_matrix_rows(*_floats(q)))
