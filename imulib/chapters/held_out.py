"""Issue 23's held-out scoring of the attitude EKF: leave one board out, against the tool.

Chapter 6 (section *Held out*) and ``benchmarks/score_issue23.py`` score the same way:

* the reference is the robot's tool attitude (``truth_q*``) with no per-record fit, and every
  filter (ours, each library) is scored at its own best constant clock shift
  (:class:`imulib.scoring.TiltScorer`, −200…200 ms);
* the EKF runs on a grid of settings (:data:`GRID`: σ_g, σ_a and the accelerometer gate, with
  :data:`EKF_FIXED` for the rest), on inputs calibrated on each board's *other* paths;
* each record's setting is the one whose :data:`CRITERION` mean tilt RMS over the *other
  boards'* records is smallest (:func:`imulib.scoring.leave_one_group_out`), so no board
  chooses its own setting; the smoother runs with that setting too.

The criterion was decided before the grid was scored with it: the geometric mean is the mean
log ratio to each record's best library, the goal's own comparison, so each record counts by
its ratio and one record with large errors cannot choose for the others.
"""

from __future__ import annotations

import pandas as pd

from .. import attitude, scoring
from ..smoothing import smooth_attitude
from .real_motion import LIBRARIES, record_name

__all__ = ["GRID", "EKF_FIXED", "CRITERION", "settings", "tilt_grid", "library_scores",
           "choose", "smoothed_scores", "table", "goals"]  # fmt: skip

#: (σ_g rad/s/√Hz, σ_a m/s², accelerometer gate °) scored on every record.
GRID = tuple(
    (g, a, gate)
    for g in (0.002, 0.005, 0.02)
    for a in (0.6, 1.25, 2.5, 5.0)
    for gate in (0.0, 10.0)
)
#: The EKF's other options on calibrated input: accelerometer-bias prior (the datasheets'
#: zero-g offsets), gyro-bias prior (the calibration's standard error), bias walk, and the
#: gyro scale/misalignment σ left after calibration.
EKF_FIXED = {"accel_bias0_std": 0.5, "bias0_std": 0.003, "bias_walk": 1e-5,
             "gyro_scale_std": 0.02}  # fmt: skip
#: How the folds average the other boards' tilt RMS (module docstring).
CRITERION = "geometric"


def settings(gyro_noise: float, accel_noise: float, accel_gate_deg: float) -> dict:
    """:func:`imulib.attitude.attitude_ekf`'s options for one setting of :data:`GRID`."""
    return EKF_FIXED | {"gyro_noise": gyro_noise, "accel_noise": accel_noise,
                        "accel_gate_deg": accel_gate_deg}  # fmt: skip


def tilt_grid(records: dict, inputs, grid=GRID) -> dict:
    """Tilt RMS (deg, at each run's best clock shift) of the EKF at every setting.

    Parameters
    ----------
    records : dict
        ``{(board, n): DataFrame}`` with truth columns.
    inputs : callable
        ``inputs(board, n)`` → (t, w, f), the calibrated record (as
        :meth:`imulib.chapters.real_motion.RealMotion.inputs`).
    grid : sequence of tuple
        Settings (:func:`settings`' arguments).

    Returns
    -------
    dict
        ``{(board, n): {setting: tilt RMS}}``.
    """
    out = {}
    for key, d in records.items():
        scorer, (t, w, f) = scoring.TiltScorer(d), inputs(*key)
        out[key] = {s: scorer.best(attitude.attitude_ekf(t, w, f, **settings(*s)).q)[1]
                    for s in grid}  # fmt: skip
    return out


def library_scores(records: dict, library_attitude) -> dict:
    """``{(board, n): {library: tilt RMS at its best shift}}``; ``library_attitude(board, n,
    name)`` → its (N, 4) quaternions on the same calibrated inputs."""
    out = {}
    for key, d in records.items():
        scorer = scoring.TiltScorer(d)
        out[key] = {name: scorer.best(library_attitude(*key, name))[1] for name in LIBRARIES}
    return out


def choose(scores: dict) -> dict:
    """Each record's held-out setting and score: ``{(board, n): (setting, tilt RMS)}``."""
    return scoring.leave_one_group_out(scores, group=lambda r: r[0], mean=CRITERION)


def smoothed_scores(records: dict, inputs, chosen: dict) -> dict:
    """Tilt RMS of the fixed-interval smoother (:func:`imulib.smoothing.smooth_attitude`) at
    each record's held-out setting: ``{(board, n): tilt RMS}``."""
    out = {}
    for key, d in records.items():
        t, w, f = inputs(*key)
        att = attitude.attitude_ekf(t, w, f, keep_prior=True, **settings(*chosen[key][0]))
        out[key] = scoring.best_shift(d, smooth_attitude(att).q)[1]
    return out


def table(chosen: dict, libraries: dict, smoothed: dict) -> pd.DataFrame:
    """One row a record: its held-out setting, the causal and smoothed EKF, each library, the
    best library, and the two goals' ratios (causal / best ≤ 1, smoothed / best ≤ 0.8)."""
    rows = []
    for key, ((gn, an, gate), causal) in chosen.items():
        best = min(libraries[key].values())
        rows.append({
            "file": record_name(*key), "σ_g (mrad/s/√Hz)": 1000 * gn, "σ_a (m/s²)": an,
            "gate (°)": gate,
            "EKF (deg)": causal, "smoothed (deg)": smoothed[key],
            **{f"{name} (deg)": v for name, v in libraries[key].items()},
            "best library (deg)": best, "EKF / best": causal / best,
            "smoothed / best": smoothed[key] / best,
        })  # fmt: skip
    return pd.DataFrame(rows).set_index("file")


def goals(held_out: pd.DataFrame) -> dict:
    """Issue 23's two tilt goals over the records of :func:`table`."""
    return {
        "causal ≤ best library": int((held_out["EKF / best"] <= 1).sum()),
        "smoothed ≤ 0.8 × best library": int((held_out["smoothed / best"] <= 0.8).sum()),
        "records": len(held_out),
        "mean EKF (deg)": float(held_out["EKF (deg)"].mean()),
        "mean smoothed (deg)": float(held_out["smoothed (deg)"].mean()),
        "mean best library (deg)": float(held_out["best library (deg)"].mean()),
        "worst EKF − best library (deg)": float(
            (held_out["EKF (deg)"] - held_out["best library (deg)"]).max()
        ),
        "worst smoothed / best": float(held_out["smoothed / best"].max()),
    }
