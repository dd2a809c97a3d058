"""Sensor registry and decoders: register bytes → int16 counts → SI units, and back.

The registry holds the numbers of the ST datasheets for the sensors of the Pololu
MinIMU-9 boards (thesis §3.1, Table 3.1). Every value is
kept in the datasheet's own unit (g, °/s, gauss per LSB) *and* exposed in SI, because
the datasheet unit is what a reader checks against the PDF and SI is what the rest of
``imulib`` computes in.

References
----------
ST DocID023312 Rev 3, *LSM303D* datasheet (2012), Table 3.
ST DocID025065 Rev 2, *L3GD20H* datasheet (2013), Table 3.
ST DocID026899 Rev 7, *LSM6DS33* datasheet (2016), Table 3.
ST DocID024204 Rev 6, *LIS3MDL* datasheet (2017), Table 2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .units import RAD_PER_DEG, STANDARD_GRAVITY_MPS2, TESLA_PER_GAUSS

__all__ = [
    "STANDARD_GRAVITY_MPS2",
    "TESLA_PER_GAUSS",
    "RAD_PER_DEG",
    "INT16_MIN",
    "INT16_MAX",
    "UNIT_TO_SI",
    "SensorSpec",
    "SENSORS",
    "sensor",
    "int16_from_bytes",
    "counts_to_si",
    "si_to_counts",
    "adc_to_acceleration",
]

INT16_MIN = -32768
INT16_MAX = 32767

#: Factor from a unit, as a column name spells it (``ax_g``, ``gx_dps``, ``mx_gauss``; the
#: datasheets' native units and the SI ones), to SI.
UNIT_TO_SI = {
    "mps2": 1.0,
    "g": STANDARD_GRAVITY_MPS2,
    "rads": 1.0,
    "dps": RAD_PER_DEG,
    "T": 1.0,
    "gauss": TESLA_PER_GAUSS,
}
_SI_UNIT = {"g": "m/s^2", "dps": "rad/s", "gauss": "T"}


@dataclass(frozen=True)
class SensorSpec:
    """One sensing element of a chip, as its datasheet specifies it.

    Attributes
    ----------
    name : str
        Registry key, e.g. ``"LSM303D-accel"``.
    part : str
        Chip, e.g. ``"LSM303D"``.
    quantity : {"acceleration", "angular_rate", "magnetic_field"}
    native_unit : {"g", "dps", "gauss"}
        The datasheet's unit of full scale and sensitivity.
    sensitivity_native_per_lsb : dict
        Full scale (± value, in ``native_unit``) → sensitivity in ``native_unit`` per LSB.
    default_full_scale : float
        The Pololu Arduino library's default full scale (``native_unit``).
    odr_hz : tuple of float
        Selectable output data rates, Hz.
    noise_density_native : float or None
        Typical noise density, ``native_unit``/√Hz (one-sided), where the datasheet gives one.
    noise_rms_native : float or None
        Typical RMS noise, ``native_unit``, where the datasheet gives RMS instead of a density.
    offset_typ_native : float or None
        Typical zero-level offset (zero-g, zero-rate), ± ``native_unit``.
    datasheet : str
        Document and table the numbers come from.
    """

    name: str
    part: str
    quantity: str
    native_unit: str
    sensitivity_native_per_lsb: dict = field(repr=False)
    default_full_scale: float
    odr_hz: tuple
    noise_density_native: float | None
    noise_rms_native: float | None
    offset_typ_native: float | None
    datasheet: str

    @property
    def si_unit(self) -> str:
        """SI unit of the decoded quantity: ``"m/s^2"``, ``"rad/s"`` or ``"T"``."""
        return _SI_UNIT[self.native_unit]

    @property
    def native_to_si(self) -> float:
        """Factor from ``native_unit`` to SI (9.80665 for g, π/180 for °/s, 1e-4 for gauss)."""
        return UNIT_TO_SI[self.native_unit]

    @property
    def full_scales(self) -> tuple:
        """Selectable full-scale settings, ± ``native_unit``."""
        return tuple(self.sensitivity_native_per_lsb)

    def sensitivity_si(self, full_scale: float | None = None) -> float:
        """Sensitivity in SI units per LSB (m/s² / LSB, rad/s / LSB or T / LSB).

        Parameters
        ----------
        full_scale : float, optional
            ± full scale in ``native_unit``; the library default when omitted.

        Raises
        ------
        ValueError
            If ``full_scale`` is not one of the chip's settings.

        Examples
        --------
        >>> round(sensor("LSM303D-accel").sensitivity_si(2) / STANDARD_GRAVITY_MPS2 * 1e3, 3)
        0.061
        """
        fs = self.default_full_scale if full_scale is None else full_scale
        try:
            native = self.sensitivity_native_per_lsb[fs]
        except KeyError:
            raise ValueError(
                f"{self.name}: full scale ±{fs} {self.native_unit} is not a setting of this chip; "
                f"choose one of {', '.join(f'±{v:g}' for v in self.full_scales)}"
            ) from None
        return native * self.native_to_si

    @property
    def noise_density_si(self) -> float | None:
        """Noise density in SI units per √Hz (one-sided), or None."""
        if self.noise_density_native is None:
            return None
        return self.noise_density_native * self.native_to_si


def _spec(
    name, part, quantity, unit, table, default, odr, *, density=None, rms=None, offset=None, ds
):
    return SensorSpec(
        name=name,
        part=part,
        quantity=quantity,
        native_unit=unit,
        sensitivity_native_per_lsb=dict(table),
        default_full_scale=default,
        odr_hz=tuple(odr),
        noise_density_native=density,
        noise_rms_native=rms,
        offset_typ_native=offset,
        datasheet=ds,
    )


_LSM303D_ODR = (3.125, 6.25, 12.5, 25, 50, 100, 200, 400, 800, 1600)
_LSM6_ODR = (12.5, 26, 52, 104, 208, 416, 833, 1660, 3330, 6660)

#: The registry: every sensor element of the MinIMU-9 v3 (thesis) and v5 (real recording) boards.
SENSORS: dict[str, SensorSpec] = {
    s.name: s
    for s in (
        _spec(
            "LSM303D-accel", "LSM303D", "acceleration", "g",
            {2: 0.061e-3, 4: 0.122e-3, 6: 0.183e-3, 8: 0.244e-3, 16: 0.732e-3},
            2, _LSM303D_ODR, density=150e-6, offset=60e-3,
            ds="ST DocID023312 Rev 3, Table 3 (LA_So, An, LA_TyOff)",
        ),
        _spec(
            "LSM303D-mag", "LSM303D", "magnetic_field", "gauss",
            {2: 0.080e-3, 4: 0.160e-3, 8: 0.320e-3, 12: 0.479e-3},
            4, (3.125, 6.25, 12.5, 25, 50, 100), rms=5e-3,
            ds="ST DocID023312 Rev 3, Table 3 (M_GN, M_R)",
        ),
        _spec(
            "L3GD20H-gyro", "L3GD20H", "angular_rate", "dps",
            {245: 8.75e-3, 500: 17.50e-3, 2000: 70.00e-3},
            245, (12.5, 25, 50, 100, 200, 400, 800), density=0.011, offset=25.0,
            ds="ST DocID025065 Rev 2, Table 3 (So, Rn, DVoff)",
        ),
        _spec(
            "LSM6DS33-accel", "LSM6DS33", "acceleration", "g",
            {2: 0.061e-3, 4: 0.122e-3, 8: 0.244e-3, 16: 0.488e-3},
            2, _LSM6_ODR, density=90e-6, offset=40e-3,
            ds="ST DocID026899 Rev 7, Table 3 (LA_So, An, LA_TyOff)",
        ),
        _spec(
            "LSM6DS33-gyro", "LSM6DS33", "angular_rate", "dps",
            {125: 4.375e-3, 245: 8.75e-3, 500: 17.50e-3, 1000: 35.0e-3, 2000: 70.0e-3},
            245, _LSM6_ODR[:8], density=7e-3, offset=10.0,
            ds="ST DocID026899 Rev 7, Table 3 (G_So, Rn, G_TyOff)",
        ),
        _spec(
            "LIS3MDL-mag", "LIS3MDL", "magnetic_field", "gauss",
            {4: 1 / 6842, 8: 1 / 3421, 12: 1 / 2281, 16: 1 / 1711},
            4, (0.625, 1.25, 2.5, 5, 10, 20, 40, 80), rms=3.2e-3,
            ds="ST DocID024204 Rev 6, Table 2 (GN, Rn)",
        ),
    )
}  # fmt: skip


def sensor(name: str | SensorSpec) -> SensorSpec:
    """Look a sensor up by registry name (``"LSM303D-accel"``, ``"L3GD20H-gyro"``, …).

    Raises
    ------
    KeyError
        With the list of known names, if ``name`` is not in the registry.
    """
    if isinstance(name, SensorSpec):
        return name
    try:
        return SENSORS[name]
    except KeyError:
        raise KeyError(f"unknown sensor {name!r}; known: {', '.join(SENSORS)}") from None


def int16_from_bytes(low, high=None) -> np.ndarray:
    """Assemble 16-bit two's-complement samples from register bytes (low byte first).

    The ST sensors present each axis as two 8-bit registers, ``OUT_X_L`` then
    ``OUT_X_H`` (LSM303D OUT_X_L_A = 0x28 … OUT_Z_H_A = 0x2D), which the Arduino reads in
    one auto-incremented I²C burst (thesis §3.1).

    Parameters
    ----------
    low, high : array_like of int in 0…255
        Low and high bytes. If ``high`` is omitted, ``low`` is a flat byte sequence
        ``L0, H0, L1, H1, …`` (``bytes``, ``bytearray`` or an integer array) as read off
        the bus.

    Returns
    -------
    numpy.ndarray of int16
        Signed counts.

    Raises
    ------
    ValueError
        If a byte is outside 0…255 or a flat sequence has an odd length.

    Examples
    --------
    >>> int16_from_bytes([0x00, 0xFF, 0xFF], [0x80, 0x7F, 0xFF]).tolist()
    [-32768, 32767, -1]
    >>> int16_from_bytes(bytes([0x34, 0x12])).tolist()
    [4660]
    """
    if high is None:
        flat = np.frombuffer(low, dtype=np.uint8) if isinstance(low, bytes | bytearray) else low
        flat = np.asarray(flat)
        if flat.ndim != 1 or flat.size % 2:
            raise ValueError(f"a flat byte sequence needs an even length, got shape {flat.shape}")
        low, high = flat[0::2], flat[1::2]
    low, high = np.asarray(low), np.asarray(high)
    for label, b in (("low", low), ("high", high)):
        if b.size and (b.min() < 0 or b.max() > 255):
            raise ValueError(f"{label} byte outside 0…255")
    word = (high.astype(np.uint16) << 8) | low.astype(np.uint16)
    return word.view(np.int16)


def counts_to_si(counts, name: str | SensorSpec, full_scale: float | None = None) -> np.ndarray:
    """Convert raw int16 counts to SI units (m/s², rad/s or T).

    ``value = counts · sensitivity`` (thesis eq. 3.1 without its error terms; the
    sensitivity table of :data:`SENSORS`).

    Parameters
    ----------
    counts : array_like of int
        Raw register values.
    name : str or SensorSpec
        Sensor, e.g. ``"LSM303D-accel"``.
    full_scale : float, optional
        ± full scale in the datasheet unit (g, °/s, gauss); the Pololu library default if omitted.

    Examples
    --------
    >>> round(float(counts_to_si(16393, "LSM303D-accel", 2)), 4)   # 1 g at ±2 g
    9.8064
    """
    spec = sensor(name)
    return np.asarray(counts, dtype=np.float64) * spec.sensitivity_si(full_scale)


def si_to_counts(
    values, name: str | SensorSpec, full_scale: float | None = None, *, return_saturated=False
):
    """Quantise SI values to the int16 counts the sensor would report.

    Rounds to the nearest LSB and saturates at the int16 limits, as the sensor's
    ADC and output registers do; the inverse of :func:`counts_to_si` up to ±½ LSB.

    Parameters
    ----------
    values : array_like of float
        Physical values in SI units.
    name, full_scale
        As in :func:`counts_to_si`.
    return_saturated : bool
        Also return a boolean mask of the samples that were clipped.

    Returns
    -------
    counts : numpy.ndarray of int16
    saturated : numpy.ndarray of bool, only if ``return_saturated``

    Raises
    ------
    ValueError
        If a value is NaN (a NaN has no count).

    Examples
    --------
    >>> si_to_counts([0.0, 9.80665, 1e3], "LSM303D-accel").tolist()
    [0, 16393, 32767]
    """
    spec = sensor(name)
    x = np.asarray(values, dtype=np.float64)
    if np.isnan(x).any():
        raise ValueError(f"{np.isnan(x).sum()} NaN value(s) cannot be converted to counts")
    ideal = np.rint(x / spec.sensitivity_si(full_scale))
    saturated = (ideal < INT16_MIN) | (ideal > INT16_MAX)
    counts = np.clip(ideal, INT16_MIN, INT16_MAX).astype(np.int16)
    return (counts, saturated) if return_saturated else counts


def adc_to_acceleration(adc, *, vref_v, zero_g_v, sensitivity_v_per_g, bits=10) -> np.ndarray:
    """The thesis's conversion for an analog accelerometer read by an ADC, in m/s².

    ``a = (ADC · Vref / (2^bits − 1) − V₀g) / sensitivity`` (thesis §3.1). The thesis
    writes the divisor both as 1023 (the Arduino Uno's 10-bit ADC) and as 65535
    (16 bits); it is ``2^bits − 1`` for the ADC actually used, hence the parameter.
    The LSM303D itself is digital and needs :func:`counts_to_si` instead.

    Parameters
    ----------
    adc : array_like of int
        ADC readings, 0 … 2^bits − 1.
    vref_v : float
        ADC reference voltage, V.
    zero_g_v : float
        Sensor output at 0 g, V.
    sensitivity_v_per_g : float
        Sensor sensitivity, V/g.
    bits : int
        ADC resolution (10 for the Arduino Uno).

    Raises
    ------
    ValueError
        For a reading outside the ADC's range or a non-positive sensitivity/reference.

    Examples
    --------
    >>> round(float(adc_to_acceleration(512, vref_v=3.3, zero_g_v=1.65,
    ...     sensitivity_v_per_g=0.3)), 3)
    0.053
    """
    if sensitivity_v_per_g <= 0 or vref_v <= 0:
        raise ValueError("vref_v and sensitivity_v_per_g must be positive")
    full = 2**bits - 1
    adc = np.asarray(adc)
    if adc.size and (adc.min() < 0 or adc.max() > full):
        raise ValueError(f"ADC reading outside 0…{full} for a {bits}-bit converter")
    volts = adc * (vref_v / full)
    return (volts - zero_g_v) / sensitivity_v_per_g * STANDARD_GRAVITY_MPS2
