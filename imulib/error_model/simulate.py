"""Simulate what a sensor with a given error model reports for a known input.

The thesis's model equation (eq. 3.3 for the accelerometer, 3.5 for the gyro, with the true
input restored) applied to a true input, with the noise processes of :mod:`imulib.noise`,
then the sensor's ADC: rounding to the full-scale LSB and int16 saturation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imulib.noise import check_common, gauss_markov, random_walk, white_noise
from imulib.sensors import counts_to_si, sensor, si_to_counts

from .parameters import AccelErrorModel, GyroErrorModel


@dataclass(frozen=True, eq=False)
class SimulatedRecord:
    """What a simulated sensor reported, with every error term kept for inspection.

    Attributes
    ----------
    t_s : (N,) ndarray
        Sample times, s (k / rate_hz).
    rate_hz : float
        Sample rate, Hz.
    sensor : str
        Registry name of the sensor.
    full_scale : float
        ± full scale in the datasheet unit (g or °/s).
    true_si : (N, 3) ndarray
        The true input (specific force in m/s², or angular rate in rad/s).
    output_si : (N, 3) ndarray
        The sensor's analogue output before the ADC (thesis eq. 3.3 / 3.5), SI.
    counts : (N, 3) ndarray of int16
        What the registers hold: output_si rounded to the LSB, saturated at int16.
    saturated : (N, 3) ndarray of bool
        Samples clipped at the int16 limits.
    bias_si : (N, 3) ndarray
        Total additive bias b + δb(t) (+ random walk), SI.
    scale_factor : (N, 3) ndarray
        Total scale-factor error S + δS(t), fraction.
    white_noise_si : (N, 3) ndarray
        The white-noise term w, SI.

    Terms that are zero in the model are read-only broadcast zeros (no memory).
    """

    t_s: np.ndarray
    rate_hz: float
    sensor: str
    full_scale: float
    true_si: np.ndarray
    output_si: np.ndarray
    counts: np.ndarray
    saturated: np.ndarray
    bias_si: np.ndarray
    scale_factor: np.ndarray
    white_noise_si: np.ndarray

    @property
    def lsb_si(self) -> float:
        """One count in SI units."""
        return sensor(self.sensor).sensitivity_si(self.full_scale)

    @property
    def decoded_si(self) -> np.ndarray:
        """The counts decoded back to SI (what :func:`imulib.read_log` returns), (N, 3)."""
        return counts_to_si(self.counts, self.sensor, self.full_scale)

    def __len__(self) -> int:
        return self.t_s.size


def _check_input(x, name):
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1:
        raise ValueError(f"{name}: expected shape (N, 3) with N ≥ 1, got {arr.shape}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).any(axis=1).sum())
        raise ValueError(f"{name}: {bad} sample(s) are NaN or infinite")
    return arr


def _zeros(n):
    return np.broadcast_to(np.zeros(3), (n, 3))


def _add_matrix_product(out, matrix, x):
    """out += x @ matrix.T, column by column, skipping zero entries."""
    for i in range(3):
        for j in range(3):
            if matrix[i, j] != 0:
                out[:, i] += matrix[i, j] * x[:, j]


def _simulate(model, prefix, x_true, f_true, g_sens, rate_hz, rng):
    n = x_true.shape[0]
    check_common(n, rate_hz, rng)
    # One child stream per term: switching a term on or off leaves the others' draws alone.
    rng_white, rng_bias, rng_walk, rng_scale = rng.spawn(4)

    density = np.asarray(getattr(model, f"noise_density_{prefix}_per_rthz"))
    white = white_noise(n, rate_hz, density, rng_white) if density.any() else _zeros(n)

    bias = np.asarray(getattr(model, f"bias_{prefix}"))
    b_sig = np.asarray(getattr(model, f"bias_instability_{prefix}"))
    k_rw = np.asarray(getattr(model, f"random_walk_{prefix}_per_rts"))
    total_bias = np.broadcast_to(bias, (n, 3))
    if b_sig.any():
        total_bias = total_bias + gauss_markov(n, rate_hz, b_sig, model.bias_corr_time_s, rng_bias)
    if k_rw.any():
        total_bias = total_bias + random_walk(n, rate_hz, k_rw, rng_walk)

    scale = np.broadcast_to(np.asarray(model.scale_factor), (n, 3))
    s_sig = np.asarray(model.scale_instability)
    if s_sig.any():
        scale = scale + gauss_markov(n, rate_hz, s_sig, model.scale_corr_time_s, rng_scale)

    # Element-wise products and sums only (no BLAS matmul): the same bits on every machine
    # and thread count, which the stand-ins' checksums rely on.
    out = x_true * (1.0 + scale)
    _add_matrix_product(out, np.asarray(model.misalignment_rad), x_true)
    out += total_bias
    if g_sens is not None:
        _add_matrix_product(out, g_sens, f_true)
    out += white

    counts, saturated = si_to_counts(out, model.sensor, model.full_scale, return_saturated=True)
    x_true = x_true.view()
    for arr in (x_true, out, counts, saturated):
        arr.flags.writeable = False
    return SimulatedRecord(
        t_s=np.arange(n) / rate_hz,
        rate_hz=float(rate_hz),
        sensor=model.sensor,
        full_scale=model.full_scale,
        true_si=x_true,
        output_si=out,
        counts=counts,
        saturated=saturated,
        bias_si=total_bias,
        scale_factor=scale,
        white_noise_si=white,
    )


def simulate_accel(model: AccelErrorModel, a_true_mps2, rate_hz: float, rng) -> SimulatedRecord:
    """Simulate an accelerometer record (thesis eq. 3.3, corrected) down to its int16 counts.

    Parameters
    ----------
    model : AccelErrorModel
    a_true_mps2 : (N, 3) array_like
        True specific force in the sensor frame, m/s² (at rest, z up: [0, 0, +9.80665]).
    rate_hz : float
        Sample rate, Hz (> 0).
    rng : numpy.random.Generator
        Source of every random draw (``numpy.random.default_rng(seed)``); the same seed
        gives the same record bit for bit.

    Returns
    -------
    SimulatedRecord

    Raises
    ------
    TypeError
        ``model`` is not an :class:`AccelErrorModel` or ``rng`` not a Generator.
    ValueError
        ``a_true_mps2`` is not (N, 3) or not finite; ``rate_hz`` not positive and finite.

    References
    ----------
    Thesis eq. 3.3; IEEE Std 1293-2018.

    Examples
    --------
    >>> import numpy as np
    >>> from imulib.error_model import lsm303d_accel, simulate_accel
    >>> a = np.tile([0.0, 0.0, 9.80665], (1000, 1))
    >>> rec = simulate_accel(lsm303d_accel(), a, 100.0, np.random.default_rng(0))
    >>> rec.counts.dtype, rec.counts.shape
    (dtype('int16'), (1000, 3))
    """
    if not isinstance(model, AccelErrorModel):
        raise TypeError(f"model must be an AccelErrorModel, got {type(model).__name__}")
    a = _check_input(a_true_mps2, "a_true_mps2")
    return _simulate(model, "mps2", a, None, None, rate_hz, rng)


def simulate_gyro(
    model: GyroErrorModel,
    omega_true_rads,
    rate_hz: float,
    rng,
    *,
    specific_force_mps2=None,
) -> SimulatedRecord:
    """Simulate a gyro record (thesis eq. 3.5) down to its int16 counts.

    Parameters
    ----------
    model : GyroErrorModel
    omega_true_rads : (N, 3) array_like
        True angular rate in the sensor frame, rad/s.
    rate_hz : float
        Sample rate, Hz.
    rng : numpy.random.Generator
    specific_force_mps2 : (N, 3) or (3,) array_like, optional
        Specific force on the sensor, m/s², for the g-sensitivity term D·f. Required when
        the model's g-sensitivity is not zero (a gyro at rest still feels +1 g).

    Returns
    -------
    SimulatedRecord

    Raises
    ------
    TypeError, ValueError
        As :func:`simulate_accel`; and a missing ``specific_force_mps2`` when D ≠ 0.

    References
    ----------
    Thesis eq. 3.5.
    """
    if not isinstance(model, GyroErrorModel):
        raise TypeError(f"model must be a GyroErrorModel, got {type(model).__name__}")
    w = _check_input(omega_true_rads, "omega_true_rads")
    d = np.asarray(model.g_sensitivity_rads_per_mps2)
    f = None
    if specific_force_mps2 is not None:
        f = np.asarray(specific_force_mps2, dtype=np.float64)
        if f.shape == (3,):
            f = np.broadcast_to(f, w.shape)
        f = _check_input(f, "specific_force_mps2")
        if f.shape != w.shape:
            raise ValueError(
                f"specific_force_mps2 has {f.shape[0]} samples, omega_true_rads {w.shape[0]}"
            )
    elif d.any():
        raise ValueError(
            "the model has a g-sensitivity: give specific_force_mps2 (at rest, z up: "
            "[0, 0, 9.80665] m/s²), or set g_sensitivity_rads_per_mps2=0"
        )
    return _simulate(model, "rads", w, f, d, rate_hz, rng)
