"""Chapter 1 (thesis §2–§3.1): the sensor, its registers and a first real recording.

The chapter's table of the sensor registry (:func:`sensor_table`), the figure of a recording
(:func:`plot_recording`, returned for the cell to save) and the physical checks of its still
windows (:func:`still_checks`).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..columns import ACCEL, GYRO
from ..units import STANDARD_GRAVITY_MPS2 as g0
from .common import time_window

__all__ = ["plot_recording", "sensor_table", "still_checks"]


def sensor_table(specs):
    """One row per sensor of the registry: full scales, sensitivity per LSB, noise, default.

    ``specs``: :class:`~imulib.sensors.SensorSpec` objects (``imulib.sensors.SENSORS.values()``),
    in their native units (g, °/s, gauss), sensitivities in milli-units per LSB.
    """
    rows = []
    for spec in specs:
        unit = spec.native_unit
        sensitivity = ", ".join(f"{1e3 * s:.4g}" for s in spec.sensitivity_native_per_lsb.values())
        if spec.noise_density_native:
            scale, prefix = (1e6, "µ") if unit == "g" else (1e3, "m")
            noise = f"{spec.noise_density_native * scale:.4g} {prefix}{unit}/√Hz"
        else:
            noise = f"{spec.noise_rms_native * 1e3:.3g} m{unit} rms"
        rows.append(
            {
                "sensor": spec.name,
                "full scales (±)": ", ".join(f"{fs:g}" for fs in spec.full_scales) + f" {unit}",
                "sensitivity per LSB": f"{sensitivity} m{unit}",
                "noise": noise,
                "default": f"±{spec.default_full_scale:g} {unit}",
            }
        )
    return pd.DataFrame(rows).set_index("sensor")


def plot_recording(log, windows):
    """``ch01-real-recording``: acceleration (g), rate (°/s) and field (µT) of a log over time.

    One panel per sensor the log has; ``windows``: the still windows ``(lo_s, hi_s)``, shaded.
    Returns the figure, laid out (the chapter's cell saves it).
    """
    panels = [
        ("a", "mps2", 1 / g0, "acceleration [g]"),
        ("g", "rads", 180 / np.pi, "angular rate [°/s]"),
        ("m", "T", 1e6, "magnetic field [µT]"),
    ]
    panels = [p for p in panels if f"{p[0]}x_{p[1]}" in log]  # a log may lack gyro or magnetometer
    size = (7.5, 2.4 * len(panels) + 0.3)
    fig, axes = plt.subplots(len(panels), 1, figsize=size, sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, (q, unit, scale, label) in zip(axes, panels, strict=True):
        for axis in "xyz":
            column = f"{q}{axis}_{unit}"
            if column in log:
                ax.plot(log["t_s"], log[column] * scale, label=axis)
        ax.set_ylabel(label)
        for lo, hi in windows:
            ax.axvspan(lo, hi, color="0.9", zorder=0)
    axes[0].legend(ncol=3, loc="lower left")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(
        "MinIMU-9 v5 recording: still, rotated, still upside down (shaded: still windows)"
    )
    fig.tight_layout()
    return fig


def still_checks(log, windows):
    """What a reader checks in the still windows: |a| ≈ 1 g, the mean axes, the gyro at rest.

    ``windows``: ``{name: (lo_s, hi_s)}``. Per window: the samples, the mean |a| (g) and its
    departure from 1 g (mg), the mean acceleration per axis (g) and the mean rate (°/s, or
    "no gyro").
    """
    gyro_cols = [c for c in GYRO if c in log]
    checks = []
    for name, (lo, hi) in windows.items():
        w = time_window(log, lo, hi)
        a_norm_g = np.linalg.norm(w[list(ACCEL)].to_numpy(), axis=1).mean() / g0
        mean_g = w[list(ACCEL)].mean().to_numpy() / g0
        gyro_dps = np.degrees(w[gyro_cols].mean().to_numpy())
        checks.append(
            {
                "window": name,
                "samples": len(w),
                "|a| [g]": round(a_norm_g, 4),
                "|a| - 1 g [mg]": round((a_norm_g - 1) * 1e3, 1),
                "mean a_x, a_y, a_z [g]": np.round(mean_g, 3).tolist(),
                "mean gyro [°/s]": np.round(gyro_dps, 2).tolist() if gyro_cols else "no gyro",
            }
        )
    return pd.DataFrame(checks).set_index("window")
