"""Issue 23's scoring of ``imulib track`` on the 14 robot files, leave-one-board-out.

Not a benchmark and not a test: the measurement behind the issue's closing note (it needs the
development dependencies ahrs and imufusion, which ``imulib`` never imports). For each file:

* the gyro calibration (scale, mounting, bias) and latency come from the *other* paths of the
  same board (:func:`imulib.reference_calibration.gyro_against_reference`), as the per-board
  calibration that ships with a board would;
* the causal EKF runs on a grid of (σ_g, σ_a, accelerometer gate); each file's setting is
  chosen on the files of the *other* boards (:func:`imulib.scoring.leave_one_group_out`) by
  mean tilt RMS at each run's own best clock shift (:func:`imulib.scoring.best_shift`, tool
  truth, no per-record fit);
* ahrs Madgwick, Mahony (per-sample dt), the ahrs EKF and x-io Fusion run on the same calibrated
  inputs, each scored at its own best shift;
* with the chosen setting, ``tracking.track`` (causal and ``smooth=True``) gives each
  (file, axis) position NEES (time-averaged and at the end) at the calibration's latency, and the
  tilt NEES per degree of freedom, tested with :func:`imulib.scoring.honesty`.

Run: ``.venv/bin/python benchmarks/score_issue23.py benchmarks/score_issue23.json`` (minutes on 2
cores, the EKF compiled); the committed JSON is the run the closing note of issue 23 quotes. Then
``… --vertical benchmarks/score_issue23.json benchmarks/score_issue23_vertical.json``: the
vertical error model's σ by the same folds (:func:`vertical`).
"""

from __future__ import annotations

import json
import sys

import numpy as np

import imulib
from imulib import attitude, columns, datasets, scoring, tracking, truth
from imulib.chapters.real_motion import run_library  # chapter 6's library runs
from imulib.reference_calibration import gyro_against_reference
from imulib.track_inputs import TrackCalibration

#: (σ_g rad/s/√Hz, σ_a m/s², accelerometer gate °): the last stop's six settings, widened now
#: that the compiled EKF makes a setting cheap (σ_a of 2.5 was chosen at the edge of the grid)
GRID = [(g, a, gate) for g in (0.002, 0.005, 0.02) for a in (0.6, 1.25, 2.5, 5.0)
        for gate in (0.0, 10.0)]  # fmt: skip
EKF_FIXED = {"accel_bias0_std": 0.5, "bias0_std": 0.003, "bias_walk": 1e-5,
             "gyro_scale_std": 0.02}  # fmt: skip


def _settings(gyro_noise, accel_noise, accel_gate_deg):
    """The EKF's options for one setting of :data:`GRID`."""
    return EKF_FIXED | {"gyro_noise": gyro_noise, "accel_noise": accel_noise,
                        "accel_gate_deg": accel_gate_deg}  # fmt: skip


def _records_and_calibration():
    """The 14 files and each file's calibration from its board's other paths."""
    records = {
        (b, n): imulib.read_log(datasets.path(f"robot-{b.lower()}-path{n}"), "robot-mat",
                                sensor=b, strict=False)
        for b, paths in datasets.ROBOT_FILES.items() for n in paths
    }  # fmt: skip
    latency = {k: truth.truth_latency(d) for k, d in records.items()}
    cal = {}
    for b, n in records:
        others = [m for m in datasets.ROBOT_FILES[b] if m != n]
        g = gyro_against_reference([records[b, m] for m in others], [latency[b, m] for m in others])
        cal[b, n] = TrackCalibration(
            gyro_matrix=g.A,
            gyro_bias_rads=g.bias,
            mounting=g.mounting,
            latency_s=float(np.mean([latency[b, m] for m in others])),
        )
    return records, cal


def main(out_path):
    records, cal = _records_and_calibration()
    tilt, libs = {}, {}
    for key, d in records.items():
        t = d["t_s"].to_numpy()
        w, f, _ = cal[key].apply(
            d[list(columns.GYRO)].to_numpy(), d[list(columns.ACCEL)].to_numpy()
        )
        tilt[key] = {}
        for gn, an, gate in GRID:
            att = attitude.attitude_ekf(t, w, f, **_settings(gn, an, gate))
            tilt[key][gn, an, gate] = scoring.best_shift(d, att.q)[1]
        libs[key] = {name: scoring.best_shift(d, run_library(name, t, w, f))[1]
                     for name in ("Madgwick", "Mahony", "ahrs EKF", "Fusion")}  # fmt: skip
        print(key, {k: round(v, 2) for k, v in tilt[key].items()}, libs[key], flush=True)
    chosen = scoring.leave_one_group_out(tilt, group=lambda r: r[0])
    rows, pairs = [], {"causal": [], "smooth": []}
    ends, tilt_nees = {"causal": [], "smooth": []}, {"causal": [], "smooth": []}
    for key, d in records.items():
        (gn, an, gate), held_out = chosen[key]
        row = {"file": f"{key[0]}_path{key[1]}", "sigma_g": gn, "sigma_a": an,
               "accel_gate_deg": gate, "ekf_tilt_rms_deg": held_out}  # fmt: skip
        row |= {f"{k}_deg": v for k, v in libs[key].items()}
        row["best_library_deg"] = min(libs[key].values())
        for mode in ("causal", "smooth"):
            out, att, pos, _ = tracking.track(
                d, calibration=cal[key], smooth=mode == "smooth",
                attitude_options=_settings(gn, an, gate), compiled=True,
            )  # fmt: skip
            ev = tracking.evaluate(d, out, att, latency_s=cal[key].latency_s)
            pairs[mode] += ev["position_nees"]
            ends[mode] += ev["position_nees_end"]
            tilt_nees[mode].append(ev["tilt_nees"] / 2)
            if mode == "smooth":
                row["smooth_tilt_rms_deg"] = scoring.best_shift(d, att.q)[1]
        rows.append(row)
        print(row, flush=True)
    summary = {
        "rows": rows,
        "honesty": {
            mode: {"time_averaged": scoring.honesty(pairs[mode]),
                   "end": scoring.honesty(ends[mode]),
                   "tilt": scoring.honesty(tilt_nees[mode], dof=2)}
            for mode in pairs
        },  # fmt: skip
        "pairs": pairs, "ends": ends, "tilt_nees_per_dof": tilt_nees,
    }  # fmt: skip
    ekf = np.array([r["ekf_tilt_rms_deg"] for r in rows])
    smooth = np.array([r["smooth_tilt_rms_deg"] for r in rows])
    best = np.array([r["best_library_deg"] for r in rows])
    summary["tilt_goal"] = {
        "causal_files_met": int(np.sum(ekf <= best)),
        "smooth_files_met": int(np.sum(smooth <= 0.8 * best)),
        "mean_ekf": float(ekf.mean()), "mean_smooth": float(smooth.mean()),
        "mean_best_library": float(best.mean()),
        "worst_causal_excess_deg": float(np.max(ekf - best)),
        "worst_smooth_ratio": float(np.max(smooth / best)),
    }  # fmt: skip
    with open(out_path, "w") as fh:
        json.dump(summary, fh, indent=1, default=float)
    print(json.dumps({k: summary[k] for k in ("honesty", "tilt_goal")}, indent=1, default=float))


def vertical(scored_path, out_path, grid=(0.01, 0.03, 0.1)):
    """The vertical error model by leave-one-board-out: the σ of the accelerometer scale error
    that leaks g into z (``leaked_gravity_std(scale_std=…)``), chosen on the other boards'
    files by mean |ln NEES_z| (0 when the σ is honest), with each file's σ_g, σ_a of ``main``."""
    records, cal = _records_and_calibration()
    with open(scored_path) as fh:
        chosen = {r["file"]: (r["sigma_g"], r["sigma_a"], r.get("accel_gate_deg", 0.0))
                  for r in json.load(fh)["rows"]}  # fmt: skip
    nees = {}
    for key, d in records.items():
        gn, an, gate = chosen[f"{key[0]}_path{key[1]}"]
        nees[key] = {}
        for s in grid:
            out, att, _, _ = tracking.track(
                d, calibration=cal[key], leak_options={"scale_std": s},
                attitude_options=_settings(gn, an, gate), compiled=True,
            )  # fmt: skip
            ev = tracking.evaluate(d, out, att, latency_s=cal[key].latency_s)
            nees[key][s] = ev["position_nees"][2]
        print(key, nees[key], flush=True)
    loss = {k: {s: abs(np.log(v)) for s, v in row.items()} for k, row in nees.items()}
    held = scoring.leave_one_group_out(loss, group=lambda r: r[0])
    z = [nees[k][held[k][0]] for k in records]
    default = [nees[k][grid[0]] for k in records]
    result = {
        "chosen_scale_std": {f"{k[0]}_path{k[1]}": held[k][0] for k in records},
        "z_nees_held_out": z, "honesty_held_out": scoring.honesty(z),
        "z_nees_default": default, "honesty_default": scoring.honesty(default),
    }  # fmt: skip
    with open(out_path, "w") as fh:
        json.dump(result, fh, indent=1, default=float)
    print(json.dumps({k: result[k] for k in ("honesty_held_out", "honesty_default")}, indent=1))


if __name__ == "__main__":
    if sys.argv[1] == "--vertical":
        vertical(sys.argv[2], sys.argv[3])
    else:
        main(sys.argv[1])
