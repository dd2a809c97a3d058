"""Error models of the Pololu MinIMU-9 v5's sensors with the datasheet values (LSM303D, L3GD20H).

References
----------
ST DocID023312 (LSM303D), DocID025065 (L3GD20H) datasheets.
"""

from __future__ import annotations

import numpy as np

from imulib.sensors import sensor
from imulib.units import (
    DEG_PER_S,
    MICRO_G,
    MILLI_G,
    MILLIRAD,
    PPM,
    STANDARD_GRAVITY_MPS2,
)

from .parameters import AccelErrorModel, GyroErrorModel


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
    >>> from imulib.error_model import lsm303d_accel
    >>> from imulib.units import MICRO_G, MILLI_G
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
    >>> from imulib.error_model import l3gd20h_gyro
    >>> from imulib.units import DEG_PER_S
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
