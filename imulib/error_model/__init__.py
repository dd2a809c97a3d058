"""IMU error models: simulate what an accelerometer or gyro reports for a known input.

The package holds the model parameters (:mod:`~imulib.error_model.parameters`), the datasheet
presets (:mod:`~imulib.error_model.presets`) and the simulation
(:mod:`~imulib.error_model.simulate`); every public name is re-exported here, with the unit
aliases of :mod:`imulib.units` and the noise processes of :mod:`imulib.noise` that the chapters
use through this module.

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
*White noise, bias instability, random walk*: the processes and their conventions (the
noise density N as the IEEE/Allan coefficient, σ_sample = N·√f_s; bias instability as a
first-order Gauss–Markov process; the random walk K) are in :mod:`imulib.noise`.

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

from imulib.noise import gauss_markov, random_walk, white_noise, white_noise_sigma
from imulib.units import DEG_PER_H, DEG_PER_S, MICRO_G, MILLI_G, MILLIRAD, PPM

from .parameters import AccelErrorModel, GyroErrorModel
from .presets import l3gd20h_gyro, lsm303d_accel
from .simulate import SimulatedRecord, simulate_accel, simulate_gyro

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
