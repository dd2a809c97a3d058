"""What ``imulib track`` takes besides the log: a calibration file and noise densities.

A **calibration** (JSON) holds what other recordings of the same board measured against a
reference motion (:mod:`imulib.reference_calibration`): the gyro's scale-and-mounting matrix A
and bias b (ω_cal = A ω − b, turning the sensor axes into the reference's tool axes), the
mounting rotation C that turns the accelerometer and magnetometer the same way (f_cal = C f),
the sensor's latency behind the reference clock, and optionally the magnetometer's hard and
soft iron (:class:`imulib.magnetometer.MagCalibration`). :func:`fit_calibration` makes one from a
record with truth columns; it is meant for the board's *other* records: applied to the record
it came from, its numbers are fitted against that record's own truth.

**Noise** comes from the command line or from the JSON of ``imulib allan --json``: the white
noise term N of the gyro (rad/√s, the angle random walk, used as σ_g in rad/s/√Hz) or of the
accelerometer (m/s/√s; the per-sample σ is N·√(rate)).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .columns import MAG
from .magnetometer import fit_ellipsoid
from .reference_calibration import gyro_against_reference
from .sample_clock import sample_clock
from .truth import on_sample_clock, truth_latency

__all__ = [
    "TrackCalibration", "fit_calibration", "read_calibration", "noise_from_allan",
    "CALIBRATION_FORMAT",
]  # fmt: skip

#: The "format" field of a calibration file written by :meth:`TrackCalibration.to_json`.
CALIBRATION_FORMAT = "imulib-track-calibration-1"


@dataclass(frozen=True, eq=False)
class TrackCalibration:
    """A board's calibration for ``imulib track --calibration`` (module docstring).

    Attributes
    ----------
    gyro_matrix : (3, 3) ndarray
        A: ω_cal = A ω − b (scale, misalignment and mounting; sensor → tool axes).
    gyro_bias_rads : (3,) ndarray
        b, rad/s, tool axes.
    mounting : (3, 3) ndarray
        C, the rotation part of A: sensor → tool axes for the accelerometer and magnetometer.
    latency_s : float
        The sensor clock's delay behind the reference clock, s (for scoring only).
    clock : {"stamps", "sample"}
        The clock the latency was measured on (``imulib track --clock``; a file without the
        field is from before the option: "stamps").
    mag : dict or None
        :meth:`imulib.magnetometer.MagCalibration.to_dict` of the raw field, sensor axes.
    source : list of str
        What it was fitted on.
    """

    gyro_matrix: np.ndarray
    gyro_bias_rads: np.ndarray
    mounting: np.ndarray
    latency_s: float = 0.0
    mag: dict | None = None
    source: tuple = ()
    clock: str = "stamps"

    def apply(self, gyro_rads, accel_mps2, mag=None):
        """Calibrated gyro, accelerometer and (hard/soft-iron corrected) field, tool axes."""
        w = np.asarray(gyro_rads, float) @ self.gyro_matrix.T - self.gyro_bias_rads
        f = np.asarray(accel_mps2, float) @ self.mounting.T
        if mag is not None and self.mag is not None:
            m = (np.asarray(mag, float) - self.mag["offset"]) @ np.asarray(self.mag["soft_iron"]).T
            mag = m @ self.mounting.T
        elif mag is not None:
            mag = np.asarray(mag, float) @ self.mounting.T
        return w, f, mag

    def to_json(self) -> str:
        return json.dumps(
            {
                "format": CALIBRATION_FORMAT,
                "gyro_matrix": self.gyro_matrix.tolist(),
                "gyro_bias_rads": self.gyro_bias_rads.tolist(),
                "mounting": self.mounting.tolist(),
                "latency_s": self.latency_s,
                "clock": self.clock,
                "mag": self.mag,
                "source": list(self.source),
            },
            indent=1,
        )


def fit_calibration(df, source: str = "", clock: str = "stamps") -> TrackCalibration:
    """Fit a calibration on a record with truth columns: latency, gyro, magnetometer.

    The latency is :func:`imulib.truth.truth_latency` on ``clock`` (the file's stamps, or the
    sample clock of :func:`imulib.sample_clock.sample_clock`, the truth taken at its times by
    :func:`imulib.truth.on_sample_clock`); the gyro fit
    :func:`imulib.reference_calibration.gyro_against_reference` at that latency; the field's
    hard and soft iron :func:`imulib.magnetometer.fit_ellipsoid` where the record has
    magnetometer columns whose directions spread enough (else no ``mag``).
    """
    if clock == "sample":
        df = on_sample_clock(df, sample_clock(df["t_s"].to_numpy(float), source=source).t_s)
    elif clock != "stamps":
        raise ValueError(f"clock must be 'stamps' or 'sample', got {clock!r}")
    latency = truth_latency(df)
    gyro = gyro_against_reference(df, latency)
    mag = None
    if all(c in df.columns for c in MAG):
        try:
            mag = fit_ellipsoid(df[list(MAG)].to_numpy(float)).to_dict()
        except ValueError:
            mag = None
    return TrackCalibration(
        gyro_matrix=gyro.A, gyro_bias_rads=gyro.bias, mounting=gyro.mounting,
        latency_s=latency, mag=mag, source=(source,) if source else (), clock=clock,
    )  # fmt: skip


def _matrix(value, shape, path, field):
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != shape or not np.isfinite(a).all():
        raise ValueError(f"{path}: field {field!r} must be a finite {shape} array of numbers")
    return a


def read_calibration(path) -> TrackCalibration:
    """Read a calibration file; a bad one raises ValueError naming the file and the field."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: line {e.lineno}: not JSON ({e.msg})") from None
    if not isinstance(d, dict) or d.get("format") != CALIBRATION_FORMAT:
        raise ValueError(f"{path}: field 'format' must be {CALIBRATION_FORMAT!r}")
    mounting = _matrix(d.get("mounting"), (3, 3), path, "mounting")
    if not np.allclose(mounting @ mounting.T, np.eye(3), atol=1e-6):
        raise ValueError(f"{path}: field 'mounting' is not a rotation matrix")
    latency = d.get("latency_s", 0.0)
    if not isinstance(latency, (int, float)) or not math.isfinite(latency):
        raise ValueError(f"{path}: field 'latency_s' must be a finite number")
    clock = d.get("clock", "stamps")
    if clock not in ("stamps", "sample"):
        raise ValueError(f"{path}: field 'clock' must be 'stamps' or 'sample', got {clock!r}")
    mag = d.get("mag")
    if mag is not None:
        _matrix(mag.get("offset") if isinstance(mag, dict) else None, (3,), path, "mag.offset")
        _matrix(mag.get("soft_iron"), (3, 3), path, "mag.soft_iron")
    return TrackCalibration(
        gyro_matrix=_matrix(d.get("gyro_matrix"), (3, 3), path, "gyro_matrix"),
        gyro_bias_rads=_matrix(d.get("gyro_bias_rads"), (3,), path, "gyro_bias_rads"),
        mounting=mounting, latency_s=float(latency), mag=mag, source=tuple(d.get("source", ())),
        clock=clock,
    )  # fmt: skip


def noise_from_allan(path, rate_hz: float) -> dict:
    """``{"gyro_noise": σ_g}`` or ``{"accel_noise": σ_a}`` from an ``imulib allan --json`` file.

    The unit of the analysed column says which: rad/s gives σ_g = N (rad/√s ≡ rad/s/√Hz);
    m/s² gives the per-sample σ_a = N √rate at the record's ``rate_hz``. A file whose N was not
    identified (its value 0) is refused: it bounds the noise, it does not measure it.
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
        terms = {t["symbol"]: t for t in d["noise_terms"]}
        unit, value = d["unit"], float(terms["N"]["value"])
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: line {e.lineno}: not JSON ({e.msg})") from None
    except (KeyError, TypeError, ValueError):
        raise ValueError(
            f"{path}: field 'noise_terms' (with symbol 'N') and 'unit' expected: "
            "the output of imulib allan --json"
        ) from None
    if not value > 0:
        raise ValueError(f"{path}: the Allan analysis identified no white noise N (value {value})")
    key = unit.replace(" ", "").replace("²", "^2")
    if key == "rad/s":
        return {"gyro_noise": value}
    if key in ("m/s^2", "m/s2"):
        return {"accel_noise": value * math.sqrt(rate_hz)}
    raise ValueError(f"{path}: field 'unit' is {unit!r}; track takes rad/s or m/s² noise")
