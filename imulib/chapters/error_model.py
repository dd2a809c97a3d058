"""Chapter 2 (thesis §3): the error model of a MEMS accelerometer and gyro, and its calibration.

The chapter's plumbing, so that its cells keep the error equations (eq. 3.3), the parameters and
one call per figure: the demonstrations' independent random streams (:func:`demo_streams`), the
spread of τ-averages (:func:`std_of_averages`) and the chapter's tables
(:func:`noise_summary`, :func:`model_check`, :func:`calibration_table`);
:func:`~imulib.chapters.common.time_window` is re-exported for its cells. The figures are
drawn by :mod:`imulib.chapters.error_model_plots`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import sensors
from ..columns import ACCEL, GYRO
from ..units import DEG_PER_H, MICRO_G, MILLI_G, MILLIRAD, STANDARD_GRAVITY_MPS2
from ..units import DEG_PER_S as DPS
from .common import time_window

__all__ = [
    "calibration_table",
    "demo_streams",
    "model_check",
    "noise_summary",
    "std_of_averages",
    "time_window",
]


def demo_streams(seed, names):
    """One independent random stream per demonstration, derived from ``seed`` and its name.

    Parameters
    ----------
    seed : int
        The chapter's seed.
    names : sequence of str
        The demonstrations, in a fixed order: stream ``i`` is child ``i`` of ``seed``
        (``numpy.random.SeedSequence(seed, spawn_key=(i,))``), so adding a draw to one
        demonstration leaves every other one unchanged.

    Returns
    -------
    callable
        ``rng_for(name)``: a fresh :class:`numpy.random.Generator` of that stream at each call.
    """
    names = tuple(names)

    def rng_for(name):
        return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(names.index(name),)))

    return rng_for


def std_of_averages(x, window_samples):
    """The standard deviation (ddof 1) of the means of non-overlapping windows of ``x``.

    Parameters
    ----------
    x : array_like, shape (N,)
        A record at rest (any unit).
    window_samples : sequence of int
        Window lengths in samples; the incomplete last window is dropped.

    Returns
    -------
    numpy.ndarray
        One standard deviation per window length (the unit of ``x``). For white noise of σ per
        sample it is σ/√m for windows of m samples (N/√τ for a noise density N, chapter 5).
    """
    x = np.asarray(x, dtype=float)
    return np.array(
        [x[: x.size // m * m].reshape(-1, m).mean(axis=1).std(ddof=1) for m in window_samples]
    )


def noise_summary(df, rate_hz):
    """What a static record says about bias and noise: one row per accelerometer / gyro column.

    Parameters
    ----------
    df : pandas.DataFrame
        A log from :func:`imulib.read_log` (its ``attrs["sensors"]`` name the parts).
    rate_hz : float
        The record's rate, Hz.

    Returns
    -------
    pandas.DataFrame
        Per column (mg or °/s): the mean, σ per sample, σ from the first differences
        (``std(Δx)/√2``, the white part), the white-noise density ``N = σ_diff/√f_s``
        (thesis eq. 3.6, Allan-consistent convention), the datasheet's N and σ in LSB.
    """
    rows = []
    for role, quantity, unit, per in (("accel", "a", "mps2", MILLI_G), ("gyro", "g", "rads", DPS)):
        if role not in df.attrs.get("sensors", {}):
            continue
        spec_name, fs = df.attrs["sensors"][role]
        spec = sensors.sensor(spec_name)
        label = "mg" if role == "accel" else "°/s"
        for axis in "xyz":
            column = f"{quantity}{axis}_{unit}"
            if column not in df:
                continue
            x = df[column].to_numpy()
            sigma, sigma_diff = x.std(ddof=1), np.diff(x).std(ddof=1) / np.sqrt(2)
            datasheet = spec.noise_density_si
            rows.append(
                {
                    "column": column,
                    "mean": round(x.mean() / per, 3),
                    "σ per sample": round(sigma / per, 4),
                    "σ from differences": round(sigma_diff / per, 4),
                    "unit": label,
                    "N = σ_diff/√f_s [unit/√Hz]": round(sigma_diff / np.sqrt(rate_hz) / per, 6),
                    "datasheet N": None if datasheet is None else round(datasheet / per, 6),
                    "σ / LSB": round(sigma / spec.sensitivity_si(fs), 1),
                }
            )
    return pd.DataFrame(rows).set_index("column")


def model_check(card, record):
    """A static stand-in's means against what its model says a board lying flat reads.

    Accelerometer: ``(I + S + M)·[0, 0, g] + b`` (thesis eq. 3.3 without noise); gyro:
    ``b + D·[0, 0, g]`` (eq. 3.5 at rest).

    Parameters
    ----------
    card : imulib.standin.StandIn
        The stand-in's definition (``accel_model``, ``gyro_model``).
    record : pandas.DataFrame
        Its record.

    Returns
    -------
    pandas.DataFrame
        Per axis: the model (mg or °/s), the record's mean, the difference (µg or °/h).
    """
    flat = np.array([0.0, 0.0, STANDARD_GRAVITY_MPS2])
    gyro = card.gyro_model
    expected_a = card.accel_model.matrix @ flat + card.accel_model.bias_mps2
    expected_g = np.asarray(gyro.bias_rads) + np.asarray(gyro.g_sensitivity_rads_per_mps2) @ flat
    measured_a = record[list(ACCEL)].mean().to_numpy()
    measured_g = record[list(GYRO)].mean().to_numpy()
    difference = np.r_[(measured_a - expected_a) / MICRO_G, (measured_g - expected_g) / DEG_PER_H]
    return pd.DataFrame(
        {
            "model [mg or °/s]": np.r_[expected_a / MILLI_G, expected_g / DPS],
            "record mean": np.r_[measured_a / MILLI_G, measured_g / DPS],
            "difference [µg or °/h]": difference,
        },
        index=["a_x", "a_y", "a_z", "ω_x", "ω_y", "ω_z"],
    ).round(3)


#: Display unit of each kind of calibration parameter: (factor in SI, label).
_UNITS = {"b": (MILLI_G, "mg"), "S": (1e-2, "%"), "M": (MILLIRAD, "mrad")}


def _true_value(name, T, b):
    # A parameter "b_x", "S_y" or "M_xz" of the model ã = T a + b.
    kind, axes = name.split("_")
    i = "xyz".index(axes[0])
    if kind == "b":
        return b[i]
    if kind == "S":
        return T[i, i] - 1
    return T[i, "xyz".index(axes[1])]


def calibration_table(six_fit, multi_fit, T_true, U_true, bias_true):
    """True and estimated calibration parameters, their standard errors and z-scores.

    Parameters
    ----------
    six_fit, multi_fit : imulib.calibration.CalibrationResult
        The six-position and the multi-position fits (``to_frame()``: estimate, std_error).
    T_true : numpy.ndarray, shape (3, 3)
        The true ``T = I + S + M`` (thesis eq. 3.3).
    U_true : numpy.ndarray, shape (3, 3)
        Its upper-triangular factor ``T = U·Q`` (what the multi-position method can see).
    bias_true : array_like, shape (3,)
        The true bias, m/s².

    Returns
    -------
    pandas.DataFrame
        Per parameter, in mg, % or mrad: the truth, each estimate with its standard error and
        ``z = (estimate − truth)/standard error`` (about ±2 if the errors are right).
    """
    six_frame, multi_frame = six_fit.to_frame(), multi_fit.to_frame()
    rows = []
    for name in six_frame.index:
        per, unit = _UNITS[name.split("_")[0]]
        truth_T = _true_value(name, T_true, bias_true)
        estimate, se = six_frame.loc[name, "estimate"], six_frame.loc[name, "std_error"]
        row = {
            "parameter": name,
            "unit": unit,
            "true": truth_T / per,
            "six-position": estimate / per,
            "± (six)": se / per,
            "z (six)": (estimate - truth_T) / se,
        }
        if name in multi_frame.index:
            truth_U = _true_value(name, U_true, bias_true)
            estimate, se = multi_frame.loc[name, "estimate"], multi_frame.loc[name, "std_error"]
            row |= {
                "true (U)": truth_U / per,
                "multi-position": estimate / per,
                "± (multi)": se / per,
                "z (multi)": (estimate - truth_U) / se,
            }
        rows.append(row)
    digits = {"true": 4, "six-position": 4, "± (six)": 4, "z (six)": 1}
    digits |= {"true (U)": 4, "multi-position": 4, "± (multi)": 4, "z (multi)": 1}
    return pd.DataFrame(rows).set_index("parameter").round(digits)
