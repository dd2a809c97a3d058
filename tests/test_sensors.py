"""Sensor registry and decoders against the ST datasheets and closed forms."""

import numpy as np
import pytest

from imulib import sensors
from imulib.sensors import INT16_MAX, INT16_MIN
from imulib.units import STANDARD_GRAVITY_MPS2

# Sensitivities typed from the datasheets' mechanical-characteristics tables, in mg, mgauss or
# mdps per LSB (LIS3MDL: LSB per gauss), independently of the registry's own literals.
DATASHEET = {
    "LSM303D-accel": {2: 0.061, 4: 0.122, 6: 0.183, 8: 0.244, 16: 0.732},  # DocID023312 Tab. 3
    "LSM303D-mag": {2: 0.080, 4: 0.160, 8: 0.320, 12: 0.479},  # DocID023312 Tab. 3
    "L3GD20H-gyro": {245: 8.75, 500: 17.50, 2000: 70.00},  # DocID025065 Tab. 3
    "LSM6DS33-accel": {2: 0.061, 4: 0.122, 8: 0.244, 16: 0.488},  # DocID026899 Tab. 3
    "LSM6DS33-gyro": {125: 4.375, 245: 8.75, 500: 17.5, 1000: 35.0, 2000: 70.0},
    "LIS3MDL-mag": {4: 1e3 / 6842, 8: 1e3 / 3421, 12: 1e3 / 2281, 16: 1e3 / 1711},  # Tab. 2
}
SI_PER_NATIVE = {"g": 9.80665, "dps": np.pi / 180, "gauss": 1e-4}


@pytest.mark.parametrize(
    ("low", "high", "expected"),
    [(0x00, 0x80, -32768), (0xFF, 0x7F, 32767), (0xFF, 0xFF, -1), (0x00, 0x00, 0), (0x01, 0x00, 1)],
)
def test_twos_complement_edges(low, high, expected):
    assert sensors.int16_from_bytes([low], [high]).tolist() == [expected]


def test_flat_byte_stream_is_low_byte_first():
    burst = bytes([0x78, 0x00, 0xAC, 0xFE, 0x09, 0x40])
    assert sensors.int16_from_bytes(burst).tolist() == [0x0078, 0xFEAC - 65536, 0x4009]


def test_every_int16_value_decodes():
    # All 65,536 byte pairs against Python's own two's-complement interpretation.
    words = np.arange(65536)
    decoded = sensors.int16_from_bytes(words & 0xFF, words >> 8)
    expected = np.where(words >= 32768, words - 65536, words)
    np.testing.assert_array_equal(decoded, expected)


@pytest.mark.parametrize("bad", [[-1], [256]])
def test_bytes_outside_range_raise(bad):
    with pytest.raises(ValueError, match="byte outside"):
        sensors.int16_from_bytes(bad, [0])


def test_odd_flat_stream_raises():
    with pytest.raises(ValueError, match="even length"):
        sensors.int16_from_bytes(bytes([1, 2, 3]))


@pytest.mark.parametrize("name", list(DATASHEET))
def test_sensitivities_equal_the_datasheet(name):
    spec = sensors.sensor(name)
    assert set(spec.full_scales) == set(DATASHEET[name])
    for fs, milli in DATASHEET[name].items():
        expected = milli * 1e-3 * SI_PER_NATIVE[spec.native_unit]
        assert spec.sensitivity_si(fs) == pytest.approx(expected, rel=1e-12)


def test_noise_densities_equal_the_datasheet():
    # LSM303D An = 150 µg/√Hz (DocID023312 Table 3); L3GD20H Rn = 0.011 dps/√Hz (DocID025065
    # Table 3).
    assert sensors.sensor("LSM303D-accel").noise_density_si == pytest.approx(150e-6 * 9.80665)
    assert sensors.sensor("L3GD20H-gyro").noise_density_si == pytest.approx(0.011 * np.pi / 180)


@pytest.mark.parametrize(
    ("name", "fs"), [(n, fs) for n in DATASHEET for fs in DATASHEET[n]], ids=str
)
def test_counts_si_round_trip(name, fs):
    counts = np.arange(INT16_MIN, INT16_MAX + 1, 97, dtype=np.int16)
    si = sensors.counts_to_si(counts, name, fs)
    np.testing.assert_array_equal(sensors.si_to_counts(si, name, fs), counts)
    # SI → counts → SI is within half an LSB inside the range.
    lsb = sensors.sensor(name).sensitivity_si(fs)
    x = np.random.default_rng(1).uniform(-30000, 30000, 1000) * lsb
    back = sensors.counts_to_si(sensors.si_to_counts(x, name, fs), name, fs)
    assert np.max(np.abs(back - x)) <= 0.5 * lsb * (1 + 1e-12)


def test_si_to_counts_saturates_and_reports():
    lsb = sensors.sensor("LSM303D-accel").sensitivity_si(2)
    counts, saturated = sensors.si_to_counts(
        [40000 * lsb, -40000 * lsb, 0.0], "LSM303D-accel", 2, return_saturated=True
    )
    assert counts.tolist() == [INT16_MAX, INT16_MIN, 0]
    assert saturated.tolist() == [True, True, False]


def test_one_g_at_default_full_scale():
    # At the library default (±2 g), 1 g ≈ 16,393 LSB: 1 / 0.061 mg/LSB = 16393.4 (DocID023312
    # Table 3, LA_So).
    assert int(sensors.si_to_counts(STANDARD_GRAVITY_MPS2, "LSM303D-accel")) == 16393


def test_nan_has_no_count():
    with pytest.raises(ValueError, match="NaN"):
        sensors.si_to_counts([np.nan], "LSM303D-accel")


def test_unknown_full_scale_and_sensor():
    with pytest.raises(ValueError, match="±3 g is not a setting"):
        sensors.sensor("LSM303D-accel").sensitivity_si(3)
    with pytest.raises(KeyError, match="unknown sensor"):
        sensors.sensor("MPU6050")


def test_adc_formula_closed_form():
    # (ADC·Vref/(2^bits − 1) − V0g)/S: full-scale reading of a 10-bit ADC at Vref = 3.3 V,
    # V0g = 1.65 V, S = 0.33 V/g gives (3.3 − 1.65)/0.33 = 5 g.
    a = sensors.adc_to_acceleration(1023, vref_v=3.3, zero_g_v=1.65, sensitivity_v_per_g=0.33)
    assert float(a) == pytest.approx(5 * 9.80665, rel=1e-12)
    with pytest.raises(ValueError, match="outside 0…1023"):
        sensors.adc_to_acceleration(1024, vref_v=3.3, zero_g_v=1.65, sensitivity_v_per_g=0.33)
    with pytest.raises(ValueError, match="positive"):
        sensors.adc_to_acceleration(1, vref_v=3.3, zero_g_v=1.65, sensitivity_v_per_g=0)
