"""Physical constants and unit aliases, each defined once; SI inside imulib.

A quantity in a non-SI unit is written as a number times its alias, and read back by
dividing: ``150 * MICRO_G`` is 150 µg in m/s², ``sigma / MILLI_G`` is ``sigma`` in mg.
Every other module imports its constants from here (some re-export them under their old
paths, e.g. ``imulib.error_model.MILLI_G``, which is the same object).

Examples
--------
>>> from imulib.units import DEG_PER_H, MICRO_G, STANDARD_GRAVITY_MPS2
>>> round(150 * MICRO_G, 10)  # the LSM303D noise density, 150 µg/√Hz, in m/s²/√Hz
0.0014709975
>>> round(STANDARD_GRAVITY_MPS2 / MICRO_G)
1000000
>>> f"{10 * DEG_PER_H:.3e}"  # 10 °/h in rad/s
'4.848e-05'

References
----------
BIPM, *The International System of Units (SI)*, 9th ed., 2019 (rad, Hz, T);
CGPM 1901 and ISO 80000-3:2019 (standard acceleration of gravity g₀ = 9.80665 m/s², exact).
"""

from __future__ import annotations

import math

__all__ = [
    "STANDARD_GRAVITY_MPS2",
    "MILLI_G",
    "MICRO_G",
    "RAD_PER_DEG",
    "DEG_PER_S",
    "DEG_PER_H",
    "TESLA_PER_GAUSS",
    "PPM",
    "MILLIRAD",
    "check_rate_hz",
]

#: Standard gravity, m/s² (CGPM 1901; ISO 80000-3). Datasheets state accelerations in g₀.
STANDARD_GRAVITY_MPS2 = 9.80665
#: 1 mg in m/s².
MILLI_G = 1e-3 * STANDARD_GRAVITY_MPS2
#: 1 µg in m/s² (datasheet accelerometer unit).
MICRO_G = 1e-6 * STANDARD_GRAVITY_MPS2
#: Degrees to radians.
RAD_PER_DEG = math.pi / 180.0
#: 1 °/s in rad/s.
DEG_PER_S = RAD_PER_DEG
#: 1 °/h in rad/s (the gyro bias-instability unit of navigation-grade specifications).
DEG_PER_H = RAD_PER_DEG / 3600.0
#: 1 gauss = 1e-4 tesla (exact, by definition of the CGS unit).
TESLA_PER_GAUSS = 1e-4
#: 1 ppm as a fraction (scale-factor unit).
PPM = 1e-6
#: 1 mrad in rad (misalignment unit).
MILLIRAD = 1e-3


def check_rate_hz(rate_hz, name: str = "rate_hz") -> float:
    """A sample rate as a float in Hz: finite and positive.

    Raises
    ------
    TypeError
        If ``rate_hz`` is not a number.
    ValueError
        If it is not finite or not positive.

    Examples
    --------
    >>> check_rate_hz(100)
    100.0
    >>> check_rate_hz(0.0)
    Traceback (most recent call last):
    ...
    ValueError: rate_hz must be a finite positive sample rate in Hz, got 0.0
    """
    try:
        if isinstance(rate_hz, str | bytes):
            raise TypeError
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number in Hz, got {rate_hz!r}") from None
    if not math.isfinite(rate) or rate <= 0.0:
        raise ValueError(f"{name} must be a finite positive sample rate in Hz, got {rate_hz!r}")
    return rate
