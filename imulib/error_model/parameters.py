"""Parameters of the accelerometer and gyro error models (thesis eqs. 3.3 and 3.5, corrected).

Immutable, validated dataclasses; see :mod:`imulib.error_model` for the model equations and
units, :mod:`imulib.error_model.simulate` for what is done with them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from imulib.sensors import sensor

# Largest condition number of I + diag(S) + M accepted: beyond it the model cannot be inverted
# (calibration) and is not a sensor any more.
_MAX_COND = 1e8


# --- parameter checking ---------------------------------------------------------------------


def _vec3(value, name, *, nonneg=False, positive=False) -> tuple:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
        raise ValueError(f"{name}: expected a scalar or 3 values (x, y, z), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite, got {arr.tolist()}")
    if nonneg and (arr < 0).any():
        raise ValueError(f"{name}: must be ≥ 0 (a standard deviation or density), got {arr}")
    if positive and (arr <= 0).any():
        raise ValueError(f"{name}: must be > 0 (a time constant), got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _misalignment(value, name="misalignment_rad") -> tuple:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == (6,):
        # Thesis order below eq. 3.3: E_xy, E_xz, E_yx, E_yz, E_zx, E_zy.
        m = np.zeros((3, 3))
        m[0, 1], m[0, 2], m[1, 0], m[1, 2], m[2, 0], m[2, 1] = arr
        arr = m
    if arr.ndim == 0 and arr == 0:
        arr = np.zeros((3, 3))
    if arr.shape != (3, 3):
        raise ValueError(
            f"{name}: expected a 3×3 matrix with zero diagonal or the six off-diagonal terms "
            f"(xy, xz, yx, yz, zx, zy), got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite")
    if np.any(np.diag(arr) != 0):
        raise ValueError(
            f"{name}: the diagonal must be zero (the diagonal error is the scale factor), "
            f"got {np.diag(arr).tolist()}"
        )
    return tuple(tuple(float(v) for v in row) for row in arr)


def _matrix3(value, name) -> tuple:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0 or arr.shape == (3,):
        arr = np.diag(np.broadcast_to(arr, (3,)))
    if arr.shape != (3, 3):
        raise ValueError(f"{name}: expected a scalar, 3 diagonal values or a 3×3 matrix")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite")
    return tuple(tuple(float(v) for v in row) for row in arr)


def _check_sensor(name, full_scale, quantity):
    spec = sensor(name)
    if spec.quantity != quantity:
        raise ValueError(f"sensor {spec.name!r} measures {spec.quantity}, not {quantity}")
    spec.sensitivity_si(full_scale)  # raises for a full scale the chip does not have
    return spec


class _ModelMixin:
    """What accelerometer and gyro models share (both follow thesis eq. 3.3's structure)."""

    _quantity: str
    _unit: str

    def _post_init(self, prefix):
        spec = _check_sensor(self.sensor, self.full_scale, self._quantity)
        set_ = object.__setattr__
        set_(self, "sensor", spec.name)
        set_(self, f"bias_{prefix}", _vec3(getattr(self, f"bias_{prefix}"), f"bias_{prefix}"))
        set_(self, "scale_factor", _vec3(self.scale_factor, "scale_factor"))
        set_(self, "misalignment_rad", _misalignment(self.misalignment_rad))
        for name in (
            f"noise_density_{prefix}_per_rthz",
            f"bias_instability_{prefix}",
            f"random_walk_{prefix}_per_rts",
            "scale_instability",
        ):
            set_(self, name, _vec3(getattr(self, name), name, nonneg=True))
        for name in ("bias_corr_time_s", "scale_corr_time_s"):
            set_(self, name, _vec3(getattr(self, name), name, positive=True))
        cond = np.linalg.cond(self.matrix)
        if not cond < _MAX_COND:
            raise ValueError(
                "scale_factor and misalignment_rad make I + diag(S) + M singular "
                f"(condition number {cond:.3g}); a scale factor of -1 zeroes an axis"
            )

    @property
    def spec(self):
        """The :class:`~imulib.sensors.SensorSpec` of the simulated sensor."""
        return sensor(self.sensor)

    @property
    def matrix(self) -> np.ndarray:
        """The deterministic gain matrix I + diag(S) + M (dimensionless, 3×3)."""
        return np.eye(3) + np.diag(self.scale_factor) + np.asarray(self.misalignment_rad)

    @property
    def lsb_si(self) -> float:
        """One count at the model's full scale, in SI units (m/s² or rad/s)."""
        return self.spec.sensitivity_si(self.full_scale)

    def as_dict(self) -> dict:
        """Every parameter by field name (tuples), e.g. for a data card."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _deterministic_fields(cls_prefix):
    return {
        f"bias_{cls_prefix}": 0.0,
        "scale_factor": 0.0,
        "misalignment_rad": 0.0,
        f"bias_instability_{cls_prefix}": 0.0,
        f"random_walk_{cls_prefix}_per_rts": 0.0,
        "scale_instability": 0.0,
    }


@dataclass(frozen=True)
class AccelErrorModel(_ModelMixin):
    """Three-axis accelerometer error model (thesis eq. 3.3, corrected).

    ã = (I + diag(S + δS(t)) + M)·a + b + δb(t) + w, then rounded to counts.

    Every vector parameter takes a scalar (same on all axes) or three values (x, y, z)
    and is stored as a tuple of floats, so a model is immutable and hashable.

    Parameters
    ----------
    sensor : str
        Registry name of the accelerometer (:data:`imulib.sensors.SENSORS`); sets the LSB
        and the int16 saturation.
    full_scale : float
        ± full scale, g (a setting of the chip: 2, 4, 6, 8 or 16 for the LSM303D).
    bias_mps2 : float or (3,)
        Constant bias b, m/s².
    scale_factor : float or (3,)
        Scale-factor error S, dimensionless fraction (0.01 = 1 %, 1e-6 = 1 ppm).
    misalignment_rad : (3, 3) or (6,)
        Misalignment M, rad: entry [i, j] is the sensitivity of axis i to input along
        axis j (small angles); zero diagonal. Six values are E_xy, E_xz, E_yx, E_yz, E_zx,
        E_zy (thesis eq. 3.3).
    noise_density_mps2_per_rthz : float or (3,)
        White-noise density N, m/s²/√Hz (IEEE convention: σ_sample = N·√f_s; see
        :mod:`imulib.noise`). 150 µg/√Hz = ``150 * MICRO_G``.
    bias_instability_mps2 : float or (3,)
        Steady-state σ of the Gauss–Markov bias δb, m/s².
    bias_corr_time_s : float or (3,)
        Correlation time T_c of δb, s (> 0).
    random_walk_mps2_per_rts : float or (3,)
        Acceleration random walk K, m/s²/√s (added to δb).
    scale_instability : float or (3,)
        Steady-state σ of the Gauss–Markov scale-factor error δS, fraction.
    scale_corr_time_s : float or (3,)
        Correlation time of δS, s (> 0).

    Raises
    ------
    ValueError
        Wrong shape, non-finite value, negative density or σ, non-positive time constant,
        non-zero misalignment diagonal, singular I + diag(S) + M, a sensor that is not an
        accelerometer, or a full scale the chip does not have.

    Examples
    --------
    >>> from imulib.error_model import AccelErrorModel, white_noise_sigma
    >>> from imulib.units import MICRO_G, MILLI_G
    >>> m = AccelErrorModel(noise_density_mps2_per_rthz=150 * MICRO_G, bias_mps2=[0, 0, 0.1])
    >>> m.bias_mps2
    (0.0, 0.0, 0.1)
    >>> round(white_noise_sigma(m.noise_density_mps2_per_rthz[0], 100.0) / MILLI_G, 3)
    1.5
    """

    sensor: str = "LSM303D-accel"
    full_scale: float = 2
    bias_mps2: tuple = 0.0
    scale_factor: tuple = 0.0
    misalignment_rad: tuple = 0.0
    noise_density_mps2_per_rthz: tuple = 0.0
    bias_instability_mps2: tuple = 0.0
    bias_corr_time_s: tuple = 100.0
    random_walk_mps2_per_rts: tuple = 0.0
    scale_instability: tuple = 0.0
    scale_corr_time_s: tuple = 100.0

    _quantity = "acceleration"
    _unit = "m/s^2"

    def __post_init__(self):
        self._post_init("mps2")

    def noise_only(self) -> AccelErrorModel:
        """The same sensor with only white noise (and the ADC): every other term zero."""
        return replace(self, **_deterministic_fields("mps2"))


@dataclass(frozen=True)
class GyroErrorModel(_ModelMixin):
    """Three-axis gyro error model (thesis eq. 3.5).

    ω̃ = (I + diag(S + δS(t)) + M)·ω + b + δb(t) + D·f + w, then rounded to counts,
    where f is the specific force the gyro feels (what an accelerometer would read).

    Parameters
    ----------
    sensor : str
        Registry name of the gyro (:data:`imulib.sensors.SENSORS`).
    full_scale : float
        ± full scale, °/s (245, 500 or 2000 for the L3GD20H).
    bias_rads : float or (3,)
        Constant bias (zero-rate level) b, rad/s.
    scale_factor, misalignment_rad, scale_instability, scale_corr_time_s
        As in :class:`AccelErrorModel` (fraction, rad, fraction, s).
    g_sensitivity_rads_per_mps2 : float, (3,) or (3, 3)
        g-sensitivity D, rad/s per m/s² of specific force; a scalar or three values are
        the diagonal (the thesis's eq. 3.5), a 3×3 matrix the general form.
    noise_density_rads_per_rthz : float or (3,)
        Angle-random-walk density N, rad/s/√Hz (σ_sample = N·√f_s). 0.011 °/s/√Hz =
        ``0.011 * DEG_PER_S``.
    bias_instability_rads : float or (3,)
        Steady-state σ of the Gauss–Markov bias δb, rad/s.
    bias_corr_time_s : float or (3,)
        Its correlation time, s.
    random_walk_rads_per_rts : float or (3,)
        Rate random walk K, rad/s/√s.

    Raises
    ------
    ValueError
        As :class:`AccelErrorModel`, and for a sensor that is not a gyro.

    Examples
    --------
    >>> from imulib.error_model import GyroErrorModel
    >>> g = GyroErrorModel(g_sensitivity_rads_per_mps2=1e-5)
    >>> g.g_sensitivity_rads_per_mps2[2]
    (0.0, 0.0, 1e-05)
    """

    sensor: str = "L3GD20H-gyro"
    full_scale: float = 245
    bias_rads: tuple = 0.0
    scale_factor: tuple = 0.0
    misalignment_rad: tuple = 0.0
    g_sensitivity_rads_per_mps2: tuple = 0.0
    noise_density_rads_per_rthz: tuple = 0.0
    bias_instability_rads: tuple = 0.0
    bias_corr_time_s: tuple = 100.0
    random_walk_rads_per_rts: tuple = 0.0
    scale_instability: tuple = 0.0
    scale_corr_time_s: tuple = 100.0

    _quantity = "angular_rate"
    _unit = "rad/s"

    def __post_init__(self):
        self._post_init("rads")
        object.__setattr__(
            self,
            "g_sensitivity_rads_per_mps2",
            _matrix3(self.g_sensitivity_rads_per_mps2, "g_sensitivity_rads_per_mps2"),
        )

    def noise_only(self) -> GyroErrorModel:
        """The same sensor with only white noise (and the ADC): every other term zero."""
        return replace(self, g_sensitivity_rads_per_mps2=0.0, **_deterministic_fields("rads"))
