"""Issue 23's scoring of ``imulib track`` on the 14 robot files, leave-one-board-out.

Not a benchmark and not a test: the measurement behind the issue's closing note (it needs the
development dependencies ahrs and imufusion, which ``imulib`` never imports). For each file:

* the gyro calibration (scale, mounting, bias) and latency come from the *other* paths of the
  same board (:func:`imulib.reference_calibration.gyro_against_reference`), as the per-board
  calibration that ships with a board would;
* the causal EKF runs on a grid of (σ_g, σ_a, accelerometer gate); each file's setting is
  chosen on the files of the *other* boards by the **geometric** mean tilt RMS at each run's
  own best clock shift (tool truth, no per-record fit): :mod:`imulib.chapters.held_out`, which
  chapter 6 runs too. The criterion was decided before this run: the last run's arithmetic
  mean let one file (MPU6050RM3100 path 1, 4–6° where the others are near 2°) weigh most;
* ahrs Madgwick, Mahony (per-sample dt), the ahrs EKF and x-io Fusion run on the same calibrated
  inputs, each scored at its own best shift;
* with the chosen setting, ``tracking.track`` (causal and ``smooth=True``) gives each
  (file, axis) position NEES (time-averaged and at the end) at the calibration's latency, and the
  tilt NEES per degree of freedom, tested with :func:`imulib.scoring.honesty`;
* heading (``--mag``, :func:`heading`): the 3-D attitude error (after each run's best clock
  shift and one constant heading offset, :func:`imulib.scoring.attitude_error_deg`) of
  ``tracking.track(mag=True)`` (hard/soft iron as :func:`_mag_calibration` finds them, the
  disturbance gate), on a grid of the heading measurement's σ chosen by the same folds and
  criterion, against the EKF without the magnetometer and against Fusion (magnetic rejection 10°),
  Madgwick and Mahony MARG on the same calibrated field.

Run: ``.venv/bin/python benchmarks/score_issue23.py benchmarks/score_issue23.json`` (minutes on 2
cores, the EKF compiled); the committed JSON is the run the closing note of issue 23 quotes.
``… benchmarks/score_issue23_sample_clock.json --clock sample`` runs all of it on each record's
sample clock (``imulib track --clock sample``: a link's backlog moved back; every filter and the
truth on that clock, and the libraries on the file's stamps too, ``*_on_stamps_deg``). Then
``… --vertical benchmarks/score_issue23.json benchmarks/score_issue23_vertical.json``: the
vertical error model's σ by the same folds (:func:`vertical`; with ``--clock sample`` after the
two files, on the sample clock).
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

import imulib
from imulib import columns, datasets, scoring, tracking, truth
from imulib.chapters import held_out
from imulib.chapters.real_motion import run_library  # chapter 6's library runs
from imulib.magnetometer import fit_ellipsoid
from imulib.reference_calibration import gyro_against_reference
from imulib.sample_clock import sample_clock
from imulib.track_inputs import TrackCalibration

#: σ of one magnetometer heading measurement, deg (``mag_heading_std``; the EKF's default is
#: 5°). The field next to the robot is disturbed for seconds at a time, so one sample's error is
#: far from independent of the next: at ~100 Hz a white-noise σ of 5° claims 0.5° a second.
MAG_GRID_DEG = (5.0, 30.0, 100.0, 300.0)


def _records_and_calibration(clock="stamps"):
    """The 14 files and each file's calibration from its board's other paths; with
    ``clock="sample"`` each record on its sample clock (:func:`imulib.sample_clock.sample_clock`,
    the truth taken at the sample times), so that every filter and every score runs on it."""
    records = {
        (b, n): imulib.read_log(datasets.path(f"robot-{b.lower()}-path{n}"), "robot-mat",
                                sensor=b, strict=False)
        for b, paths in datasets.ROBOT_FILES.items() for n in paths
    }  # fmt: skip
    if clock == "sample":
        records = {k: truth.on_sample_clock(d, sample_clock(d["t_s"].to_numpy()).t_s)
                   for k, d in records.items()}  # fmt: skip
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


def _mag_calibration(records, key):
    """Hard and soft iron as ``imulib track --mag`` finds them: an ellipsoid fitted on the
    record itself; where the record refuses one (the path-2 records turn about too few axes),
    an ellipsoid fitted on the board's other paths together, as ``--calibration`` would give.
    Returns the calibration and where it came from."""
    board, n = key
    try:
        return fit_ellipsoid(records[key][list(columns.MAG)].to_numpy()), "this record"
    except ValueError:
        others = [d for (b, m), d in records.items() if b == board and m != n]
        raw = np.vstack([d[list(columns.MAG)].to_numpy() for d in others])
        return fit_ellipsoid(raw), "the board's other paths"


def main(out_path, clock="stamps"):
    records, cal = _records_and_calibration(clock)

    def inputs(board, n):  # the calibrated record, as chapter 6's RealMotion.inputs
        d = records[board, n]
        w, f, _ = cal[board, n].apply(d[list(columns.GYRO)].to_numpy(),
                                      d[list(columns.ACCEL)].to_numpy())  # fmt: skip
        return d["t_s"].to_numpy(), w, f

    tilt = held_out.tilt_grid(records, inputs)
    libs = held_out.library_scores(records, lambda b, n, name: run_library(name, *inputs(b, n)))
    if clock == "sample":  # the libraries as people run them, on the file's stamps, too
        libs_on_stamps = held_out.library_scores(records, lambda b, n, name: run_library(
            name, records[b, n].attrs["stamps_s"], *inputs(b, n)[1:]))  # fmt: skip
    for key in records:
        print(key, {k: round(v, 2) for k, v in tilt[key].items()}, libs[key], flush=True)
    chosen = held_out.choose(tilt)
    rows, smoothed, pairs = [], {}, {"causal": [], "smooth": []}
    ends, tilt_nees = {"causal": [], "smooth": []}, {"causal": [], "smooth": []}
    for key, d in records.items():
        (gn, an, gate), held_rms = chosen[key]
        row = {"file": f"{key[0]}_path{key[1]}", "sigma_g": gn, "sigma_a": an,
               "accel_gate_deg": gate, "ekf_tilt_rms_deg": held_rms}  # fmt: skip
        row |= {f"{k}_deg": v for k, v in libs[key].items()}
        row["best_library_deg"] = min(libs[key].values())
        if clock == "sample":
            row |= {f"{k}_on_stamps_deg": v for k, v in libs_on_stamps[key].items()}
        for mode in ("causal", "smooth"):
            out, att, pos, _ = tracking.track(
                d, calibration=cal[key], smooth=mode == "smooth", clock="stamps",
                attitude_options=held_out.settings(gn, an, gate), compiled=True,
            )  # fmt: skip
            ev = tracking.evaluate(d, out, att, latency_s=cal[key].latency_s)
            pairs[mode] += ev["position_nees"]
            ends[mode] += ev["position_nees_end"]
            tilt_nees[mode].append(ev["tilt_nees"] / 2)
            if mode == "smooth":
                row["smooth_tilt_rms_deg"] = smoothed[key] = scoring.best_shift(d, att.q)[1]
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
    summary["tilt_goal"] = held_out.goals(held_out.table(chosen, libs, smoothed))
    summary["heading"] = heading(records, cal, chosen)
    summary["criterion"] = held_out.CRITERION
    summary["clock"] = clock
    with open(out_path, "w") as fh:
        json.dump(summary, fh, indent=1, default=float)
    print(json.dumps({k: summary[k] for k in ("honesty", "tilt_goal")}, indent=1, default=float))
    print(json.dumps(summary["heading"]["goal"], indent=1, default=float))


def heading(records, cal, chosen):
    """Issue 23's heading goal: each file's ``--mag`` run, its σ chosen by the folds."""
    scores, rows = {}, {}
    columns_used = (columns.GYRO, columns.ACCEL, columns.MAG)
    for key, d in records.items():
        (gn, an, gate), _ = chosen[key]
        options = held_out.settings(gn, an, gate)
        t = d["t_s"].to_numpy()
        mag_cal, source = _mag_calibration(records, key)
        board_cal = dataclasses.replace(cal[key], mag=mag_cal.to_dict())
        w, f, m = board_cal.apply(*(d[list(c)].to_numpy() for c in columns_used))
        without = tracking.track(
            d, calibration=cal[key], attitude_options=options, compiled=True, clock="stamps"
        )[1]
        scores[key] = {
            s: scoring.attitude_rms_deg(d, tracking.track(
                d, calibration=board_cal, mag=True, compiled=True, clock="stamps",
                attitude_options=options | {"mag_heading_std": np.radians(s)},
            )[1].q)
            for s in MAG_GRID_DEG
        }  # fmt: skip
        rows[key] = {"mag_calibration": source, "mag_fit_residual": mag_cal.residual_rms,
                     "without_mag_deg": scoring.attitude_rms_deg(d, without.q)} | {
            f"{name}_marg_deg": scoring.attitude_rms_deg(d, run_library(name, t, w, f, mag=m))
            for name in ("Madgwick", "Mahony", "Fusion")
        }  # fmt: skip
        print(key, {k: round(v, 2) for k, v in scores[key].items()}, rows[key], flush=True)
    held = held_out.choose(scores)
    out = []
    for key, row in rows.items():
        best_lib = min(row[f"{name}_marg_deg"] for name in ("Madgwick", "Mahony", "Fusion"))
        out.append({"file": f"{key[0]}_path{key[1]}", "mag_heading_std_deg": held[key][0],
                    "with_mag_deg": held[key][1], **row, "best_marg_library_deg": best_lib,
                    "grid_deg": scores[key]})  # fmt: skip
    with_mag = np.array([r["with_mag_deg"] for r in out])
    without = np.array([r["without_mag_deg"] for r in out])
    best = np.array([r["best_marg_library_deg"] for r in out])
    goal = {
        "files_at_most_best_marg_library": int(np.sum(with_mag <= best)),
        "files_at_most_1.02_without_mag": int(np.sum(with_mag <= 1.02 * without)),
        "mean_with_mag": float(with_mag.mean()), "mean_without_mag": float(without.mean()),
        "mean_best_marg_library": float(best.mean()), "n": len(out),
    }  # fmt: skip
    return {"rows": out, "goal": goal}


def vertical(scored_path, out_path, grid=(0.01, 0.03, 0.1), clock="stamps"):
    """The vertical error model by leave-one-board-out: the σ of the accelerometer scale error
    that leaks g into z (``leaked_gravity_std(scale_std=…)``), chosen on the other boards'
    files by mean |ln NEES_z| (0 when the σ is honest), with each file's σ_g, σ_a of ``main``."""
    records, cal = _records_and_calibration(clock)
    with open(scored_path) as fh:
        chosen = {r["file"]: (r["sigma_g"], r["sigma_a"], r.get("accel_gate_deg", 0.0))
                  for r in json.load(fh)["rows"]}  # fmt: skip
    nees = {}
    for key, d in records.items():
        gn, an, gate = chosen[f"{key[0]}_path{key[1]}"]
        nees[key] = {}
        for s in grid:
            out, att, _, _ = tracking.track(
                d, calibration=cal[key], leak_options={"scale_std": s}, clock="stamps",
                attitude_options=held_out.settings(gn, an, gate), compiled=True,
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
        vertical(sys.argv[2], sys.argv[3], clock="sample" if "--clock" in sys.argv else "stamps")
    else:
        main(sys.argv[1], *(["sample"] if sys.argv[2:] == ["--clock", "sample"] else []))
