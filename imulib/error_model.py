"""IMU error models: simulate what an accelerometer or gyro reports for a known input.

The models are the thesis's (§3.2–3.4), with the true-input vector that eq. 3.3 leaves
out restored::

    accelerometer (thesis eq. 3.3):  ã = (I + diag(S + δS(t)) + M)·a + b + δb(t) + w
    gyro          (thesis eq. 3.5):  ω̃ = (I + diag(S + δS(t)) + M)·ω + b + δb(t) + D·f + w

then the sensor's ADC: rounding to the full-scale LSB and saturation at the int16
limits (:func:`imulib.sensors.si_to_counts`, the chapter-1 decoders in reverse).

Parameters and units (SI inside imulib; accelerometer name / gyro name):

* bias b: ``bias_mps2`` (m/s²) / ``bias_rads`` (rad/s);
* scale factor S: ``scale_factor``, a dimensionless fraction (1e-6 = 1 ppm);
* misalignment M: ``misalignment_rad``, small angles in rad, 3×3 with zero diagonal;
* g-sensitivity D (gyro only): ``g_sensitivity_rads_per_mps2``, rad/s per m/s²;
* white noise w: ``noise_density_mps2_per_rthz`` (m/s²/√Hz) /
  ``noise_density_rads_per_rthz`` (rad/s/√Hz), the IEEE coefficient N;
* bias instability δb: ``bias_instability_mps2`` / ``bias_instability_rads``, the
  steady-state σ of a Gauss–Markov (GM) process, and ``bias_corr_time_s`` (s), its T_c;
* random walk (added to δb): ``random_walk_mps2_per_rts`` (m/s²/√s) /
  ``random_walk_rads_per_rts`` (rad/s/√s), the IEEE coefficient K;
* scale instability δS: ``scale_instability`` (fraction, GM σ) and ``scale_corr_time_s`` (s).

Conventions
-----------
*White noise.* The noise density N is the IEEE Std 952 coefficient of the Allan
variance, σ²(τ) = N²/τ; equivalently the intensity of continuous white noise
(E[w(t)w(s)] = N²·δ(t−s)). A sample that is the average over its interval Δt = 1/f_s
then has variance N²/Δt, so

    σ_sample = N·√f_s,

and the simulated record's Allan deviation at τ = 1 s is N, which the Allan chapter
checks. As a power spectral density: the samples have a flat *two-sided* PSD N² on
|f| ≤ f_s/2, i.e. a *one-sided* PSD S₁ = 2N² on 0 … f_s/2, and σ² = S₁·f_s/2 = N²·f_s.
The datasheets' "noise density" (µg/√Hz, °/s/√Hz) is taken to be this N. The other
common reading, the density as √S₁ (one-sided) of noise band-limited to f_s/2, gives
σ² = N²·f_s/2: a factor √2 smaller σ and σ_Allan(1 s) = N/√2. Neither ST datasheet
says which it means; the Allan-consistent one is used throughout.

*Bias instability* is simulated as a first-order Gauss–Markov (GM) process, the usual
finite-dimensional stand-in for the flicker (1/f) noise that produces the flat part
of an Allan curve. A GM process of steady-state σ and correlation time T_c makes an
Allan hump, not a floor: its maximum is σ_Allan ≈ 0.617·σ at τ ≈ 1.89·T_c, which an
IEEE bias-instability read-off (σ_min / 0.664) reports as B ≈ 0.93·σ. The recursion is
the exact discretisation of dx = −x/T_c dt + σ√(2/T_c) dW:

    x_k = φ·x_{k−1} + σ·√(1 − φ²)·e_k,   φ = exp(−Δt/T_c),

started from its stationary distribution.

*Random walk* (acceleration or rate random walk, IEEE K) is the integral of white
noise of intensity K²: r_k = r_{k−1} + K·√Δt·e_k with r_0 = 0, so Var r(t) = K²·t and
σ²_Allan(τ) = K²τ/3. Eqs. 3.2–3.5 have no such term; it is here for the Allan chapter.

*Sign.* An accelerometer measures specific force: at rest with its z axis up it reads
a = [0, 0, +g].

References
----------
Thesis §3.2–3.4, eqs. 3.2–3.5. IEEE Std 952-1997, Annex C (Allan variance of the noise
terms). IEEE Std 1293-2018 (accelerometer model equation). El-Sheimy, Hou & Niu (2008),
"Analysis and modeling of inertial sensors using Allan variance", IEEE Trans. Instrum.
Meas. 57(1) (GM Allan variance). Maybeck (1979), *Stochastic Models, Estimation and
Control* vol. 1 (GM discretisation). ST DocID023312 (LSM303D), DocID025065 (L3GD20H).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.signal import lfilter

from .sensors import counts_to_si, sensor, si_to_counts
from .units import (
    DEG_PER_H,
    DEG_PER_S,
    MICRO_G,
    MILLI_G,
    MILLIRAD,
    PPM,
    STANDARD_GRAVITY_MPS2,
    check_rate_hz,
)

__all__ = [
    "MICRO_G",
    "MILLI_G",
    "DEG_PER_S",
    "DEG_PER_H",
    "PPM",
    "MILLIRAD",
    "AccelErrorModel",
    "GyroErrorModel",
    "SimulatedRecord",
    "lsm303d_accel",
    "l3gd20h_gyro",
    "simulate_accel",
    "simulate_gyro",
    "white_noise",
    "gauss_markov",
    "random_walk",
    "white_noise_sigma",
]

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
        White-noise density N, m/s²/√Hz (IEEE convention: σ_sample = N·√f_s; see the
        module notes). 150 µg/√Hz = ``150 * MICRO_G``.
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


# --- presets ---------------------------------------------------------------------------------


def _draw_bias(spec, rng):
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    bound = spec.offset_typ_native * spec.native_to_si
    return tuple(float(v) for v in rng.uniform(-bound, bound, 3))


def lsm303d_accel(full_scale: float = 2, *, rng=None, **overrides) -> AccelErrorModel:
    """The LSM303D accelerometer as the stand-in data simulate it.

    From the datasheet (ST DocID023312 Rev 3, Table 3): noise density An = 150 µg/√Hz
    (given at ±2 g, used at every full scale), the LSB of the full scale, int16
    saturation, and the zero-g offset bound LA_TyOff = ±60 mg. Not in the datasheet, so
    chosen here, small and typical of consumer MEMS, and stated on every data card:

    ====================  ==========================================  ====================
    term                   value                                        why
    ====================  ==========================================  ====================
    bias b                 (+30, −20, +45) mg                           inside ±60 mg typ.
    scale factor S         (+0.5, −0.3, +0.8) %                         illustrative
    misalignment M         E_xy +2, E_xz −1.5, E_yx +1, E_yz +2.5,       illustrative
                           E_zx −2, E_zy +1.2 mrad
    bias instability δb    GM, σ = 20 µg, T_c = 100 s                    small: the thesis's
                                                                        Allan curve is −½
    scale instability δS   GM, σ = 20 ppm, T_c = 300 s                   illustrative
    random walk K          0                                             not in eq. 3.3
    ====================  ==========================================  ====================

    Parameters
    ----------
    full_scale : float
        ± full scale, g.
    rng : numpy.random.Generator, optional
        If given, the bias is drawn instead, uniformly and independently per axis within
        the datasheet's typical zero-g offset (±60 mg); the other values stay fixed.
    **overrides
        Any :class:`AccelErrorModel` field, replacing the preset's value.

    Examples
    --------
    >>> m = lsm303d_accel()
    >>> round(m.noise_density_mps2_per_rthz[0] / MICRO_G, 6), round(m.bias_mps2[2] / MILLI_G, 6)
    (150.0, 45.0)
    """
    spec = sensor("LSM303D-accel")
    params = dict(
        sensor=spec.name,
        full_scale=full_scale,
        bias_mps2=tuple(v * MILLI_G for v in (30.0, -20.0, 45.0)),
        scale_factor=(5e-3, -3e-3, 8e-3),
        misalignment_rad=tuple(v * MILLIRAD for v in (2.0, -1.5, 1.0, 2.5, -2.0, 1.2)),
        noise_density_mps2_per_rthz=spec.noise_density_si,
        bias_instability_mps2=20 * MICRO_G,
        bias_corr_time_s=100.0,
        random_walk_mps2_per_rts=0.0,
        scale_instability=20 * PPM,
        scale_corr_time_s=300.0,
    )
    if rng is not None:
        params["bias_mps2"] = _draw_bias(spec, rng)
    params.update(overrides)
    return AccelErrorModel(**params)


def l3gd20h_gyro(full_scale: float = 245, *, rng=None, **overrides) -> GyroErrorModel:
    """The L3GD20H gyro as the stand-in data simulate it.

    From the datasheet (ST DocID025065 Rev 2, Table 3): rate noise density Rn =
    0.011 °/s/√Hz, the LSB of the full scale, int16 saturation, and the zero-rate level
    bound DVoff = ±25 °/s. Chosen here (not in the datasheet) and stated on every card:

    ====================  ==========================================  ====================
    term                   value                                        why
    ====================  ==========================================  ====================
    bias b                 (+3.0, −2.0, +1.5) °/s                       inside ±25 °/s typ.
    scale factor S         (+0.4, −0.6, +0.2) %                         illustrative
    misalignment M         E_xy −1, E_xz +2, E_yx +1.5, E_yz −1,         illustrative
                           E_zx +0.5, E_zy −2 mrad
    g-sensitivity D        diag 0.01 °/s per g                           no datasheet value
    bias instability δb    GM, σ = 0.005 °/s (18 °/h), T_c = 100 s       consumer MEMS
    scale instability δS   GM, σ = 20 ppm, T_c = 300 s                   illustrative
    random walk K          0                                             not in eq. 3.5
    ====================  ==========================================  ====================

    Parameters
    ----------
    full_scale : float
        ± full scale, °/s.
    rng : numpy.random.Generator, optional
        If given, the bias is drawn uniformly per axis within ±25 °/s instead.
    **overrides
        Any :class:`GyroErrorModel` field.

    Examples
    --------
    >>> g = l3gd20h_gyro()
    >>> round(g.noise_density_rads_per_rthz[0] / DEG_PER_S, 6)
    0.011
    """
    spec = sensor("L3GD20H-gyro")
    params = dict(
        sensor=spec.name,
        full_scale=full_scale,
        bias_rads=tuple(v * DEG_PER_S for v in (3.0, -2.0, 1.5)),
        scale_factor=(4e-3, -6e-3, 2e-3),
        misalignment_rad=tuple(v * MILLIRAD for v in (-1.0, 2.0, 1.5, -1.0, 0.5, -2.0)),
        g_sensitivity_rads_per_mps2=0.01 * DEG_PER_S / STANDARD_GRAVITY_MPS2,
        noise_density_rads_per_rthz=spec.noise_density_si,
        bias_instability_rads=0.005 * DEG_PER_S,
        bias_corr_time_s=100.0,
        random_walk_rads_per_rts=0.0,
        scale_instability=20 * PPM,
        scale_corr_time_s=300.0,
    )
    if rng is not None:
        params["bias_rads"] = _draw_bias(spec, rng)
    params.update(overrides)
    return GyroErrorModel(**params)


# --- stochastic processes --------------------------------------------------------------------


def _check_common(n_samples, rate_hz, rng):
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
        raise TypeError(f"n_samples must be an integer, got {type(n_samples).__name__}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be ≥ 1, got {n_samples}")
    check_rate_hz(rate_hz)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )


def _param(value, name, *, positive=False):
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a scalar or a 1-D array of per-column values")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite")
    if positive and (arr <= 0).any():
        raise ValueError(f"{name}: must be > 0, got {arr.tolist()}")
    if not positive and (arr < 0).any():
        raise ValueError(f"{name}: must be ≥ 0, got {arr.tolist()}")
    return arr


def _shape(out, scalar):
    return out[:, 0] if scalar else out


def white_noise_sigma(noise_density, rate_hz: float) -> float | np.ndarray:
    """Per-sample standard deviation of white noise of density N sampled at f_s: N·√f_s.

    The IEEE/Allan convention (module notes): it makes σ_Allan(1 s) = N. The band-limited
    one-sided-PSD reading would give N·√(f_s/2), smaller by √2.

    Parameters
    ----------
    noise_density : float or array
        N, (SI unit)/√Hz.
    rate_hz : float
        Sample rate f_s, Hz.

    Examples
    --------
    >>> white_noise_sigma(1.0, 100.0)
    10.0
    """
    check_rate_hz(rate_hz)
    sigma = np.asarray(noise_density, dtype=np.float64) * math.sqrt(rate_hz)
    return float(sigma) if sigma.ndim == 0 else sigma


def white_noise(n_samples: int, rate_hz: float, noise_density, rng) -> np.ndarray:
    """Sampled white noise of density N: independent N(0, N²·f_s) samples.

    Parameters
    ----------
    n_samples : int
    rate_hz : float
        Sample rate, Hz.
    noise_density : float or (k,)
        N per column, (unit)/√Hz, ≥ 0.
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, (n_samples,) for a scalar density, else (n_samples, k)

    References
    ----------
    IEEE Std 952-1997, Annex C: σ²(τ) = N²/τ.
    """
    _check_common(n_samples, rate_hz, rng)
    dens = _param(noise_density, "noise_density")
    out = rng.standard_normal((n_samples, dens.size)) * (dens * math.sqrt(rate_hz))
    return _shape(out, np.ndim(noise_density) == 0)


def gauss_markov(n_samples: int, rate_hz: float, sigma, corr_time_s, rng) -> np.ndarray:
    """A stationary first-order Gauss–Markov process, exactly discretised.

    x_k = φ·x_{k−1} + σ·√(1 − φ²)·e_k, φ = exp(−Δt/T_c), x_0 ~ N(0, σ²): every sample
    has variance σ² and the lag-j autocorrelation is φ^j. Run with
    :func:`scipy.signal.lfilter` (no Python loop over samples).

    Parameters
    ----------
    n_samples : int
    rate_hz : float
        Sample rate, Hz (Δt = 1/rate_hz).
    sigma : float or (k,)
        Steady-state standard deviation per column, ≥ 0 (unit of the process).
    corr_time_s : float or (k,)
        Correlation time T_c per column, s, > 0.
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, (n_samples,) or (n_samples, k)

    References
    ----------
    Maybeck (1979), *Stochastic Models, Estimation and Control* vol. 1;
    thesis §3.2.1.6 (Gauss–Markov noise).

    Examples
    --------
    >>> x = gauss_markov(200_000, 100.0, 2.0, 0.5, np.random.default_rng(1))
    >>> round(float(x.std()), 1)
    2.0
    """
    _check_common(n_samples, rate_hz, rng)
    sig = _param(sigma, "sigma")
    tc = _param(corr_time_s, "corr_time_s", positive=True)
    sig, tc = np.broadcast_arrays(sig, tc)
    dt = 1.0 / rate_hz
    # Draw the start and the innovations in one fixed order so that a longer record begins
    # with the shorter one (same seed).
    x0 = rng.standard_normal(sig.size)
    e = rng.standard_normal((n_samples, sig.size))
    out = np.empty_like(e)
    for t in np.unique(tc):  # one lfilter call per distinct correlation time
        cols = np.flatnonzero(tc == t)
        phi = math.exp(-dt / t)
        gain = math.sqrt(-math.expm1(-2.0 * dt / t))  # √(1 − φ²) without cancellation
        # zi = φ·x_{-1} makes x_0 = φ·x_{-1} + gain·e_0 stationary when x_{-1} ~ N(0, 1).
        y, _ = lfilter([gain], [1.0, -phi], e[:, cols], axis=0, zi=phi * x0[None, cols])
        out[:, cols] = y * sig[cols]
    return _shape(out, np.ndim(sigma) == 0 and np.ndim(corr_time_s) == 0)


def random_walk(n_samples: int, rate_hz: float, k, rng) -> np.ndarray:
    """A random walk of coefficient K started at zero: Var x(t_k) = K²·t_k, t_k = k/rate_hz.

    x_0 = 0, x_k = x_{k−1} + K·√Δt·e_k: the integral of white noise of intensity K²
    (rate random walk of a gyro, acceleration random walk of an accelerometer).

    Parameters
    ----------
    n_samples : int
    rate_hz : float
        Sample rate, Hz.
    k : float or (k,)
        K per column, (unit)/√s, ≥ 0 (e.g. m/s²/√s).
    rng : numpy.random.Generator

    Returns
    -------
    numpy.ndarray, (n_samples,) or (n_samples, k)

    References
    ----------
    IEEE Std 952-1997, Annex C: σ²(τ) = K²τ/3.
    """
    _check_common(n_samples, rate_hz, rng)
    kk = _param(k, "k")
    e = rng.standard_normal((n_samples, kk.size))
    e[0] = 0.0  # the walk starts at zero: its variance is K²t, not K²(t + Δt)
    out = np.cumsum(e, axis=0) * (kk * math.sqrt(1.0 / rate_hz))
    return _shape(out, np.ndim(k) == 0)


# --- simulation ------------------------------------------------------------------------------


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
    _check_common(n, rate_hz, rng)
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
