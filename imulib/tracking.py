"""The ``imulib track`` pipeline on a robot-arm record: attitude EKF, gravity removal, Wiener
position with zero-velocity updates (:mod:`imulib.navigation`), and its evaluation against the
robot's truth (:mod:`imulib.truth`); chapter 6's tracker, which the command line prints.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from . import quaternion, scoring
from .attitude import AttitudeResult, attitude_ekf, tilt_error
from .columns import ACCEL, GYRO, MAG, TRUTH_POSITION, TRUTH_QUATERNION
from .magnetometer import MagCalibration, fit_ellipsoid, reference_field
from .navigation import leaked_gravity_std, nav_acceleration, smooth_position, wiener_position
from .sample_clock import sample_clock
from .sampling import describe_sampling
from .scoring import chi2_mean_bounds
from .smoothing import smooth_attitude
from .truth import on_sample_clock, truth_in_nav_frame, truth_latency, truth_ok
from .zupt import detect_still

__all__ = [
    "TRACK_COLUMNS", "TRACK_EXTRA_COLUMNS", "ATTITUDE_DEFAULTS", "MAG_HEADING_STD_DEG",
    "ZUPT_GATE_DEFAULT", "CLOCKS", "COMPILED_MIN_SAMPLES", "compiled_for", "track", "evaluate",
    "nis_verdict", "track_command",
]  # fmt: skip


#: Columns of :func:`track`'s output (the ``imulib track --csv`` contract).
TRACK_COLUMNS = (
    "t_s", "qw", "qx", "qy", "qz", "tilt_std_deg",
    "x_m", "y_m", "z_m", "std_x_m", "std_y_m", "std_z_m",
)  # fmt: skip
#: Columns :func:`track` adds after the contract's: velocity and its σ, heading (about
#: navigation z from the initial heading) and its σ, the per-sample flags (0/1), and the time
#: the filters took the sample at (``clock``).
TRACK_EXTRA_COLUMNS = (
    "vx_mps", "vy_mps", "vz_mps", "std_vx_mps", "std_vy_mps", "std_vz_mps",
    "heading_deg", "heading_std_deg", "still", "zupt", "zupt_rejected", "accel_gated",
    "mag_used", "t_sample_s",
)  # fmt: skip
#: ``track(clock=…)``: the file's stamps as the sample times; the sample clock behind arrival
#: stamps (:func:`imulib.sample_clock.sample_clock`: a backlog's samples moved back); or
#: "auto": the sample clock where the stamps are arrival stamps (the sampling verdict
#: ``"bursty"``, :func:`imulib.sampling.describe_sampling`), else the stamps.
CLOCKS = ("auto", "stamps", "sample")


#: σ of one magnetometer heading measurement, deg, for ``track(mag=True)``: the largest of the
#: grid 5°, 30°, 100°, 300° that ``benchmarks/score_issue23.py`` scored by 3-D attitude error on
#: the 14 robot recordings (the geometric mean over all 14: 6.31°, 5.26°, 4.22°, 4.10°; without
#: the magnetometer 4.21°). Next to the robot the field is disturbed for seconds at a time, so
#: the samples' errors are far from independent: 5° a sample at ~100 Hz would claim 0.5° a
#: second, and it makes the 3-D error grow on 13 of the 14 files.
MAG_HEADING_STD_DEG = 300.0
#: The tracker's attitude settings beyond :func:`imulib.attitude.attitude_ekf`'s defaults (which
#: are for uncalibrated input): the accelerometer bias is estimated, with a prior of the order
#: of the datasheets' zero-g offsets (LSM303D ±60 mg, MPU-6050 ±50–80 mg typical); with
#: ``mag``, one magnetometer sample's heading σ is :data:`MAG_HEADING_STD_DEG`.
ATTITUDE_DEFAULTS = {"accel_bias0_std": 0.5, "mag_heading_std": math.radians(MAG_HEADING_STD_DEG)}
#: χ²(3) 99.9 % quantile: the velocity-innovation gate on a still sample's ZUPT (3 axes).
ZUPT_GATE_DEFAULT = 16.27


#: The shortest record whose tracker runs compiled (numba), causal and with ``smooth``; a
#: shorter one runs the Python reference loops (the step functions the chapter teaches) and
#: never imports numba. numba's fixed cost (importing it and loading its cached code: 0.56-0.65
#: s whatever the length) buys a :func:`track` of 12 µs a sample causal, 27 µs smoothed,
#: instead of the Python loops' 121 µs and 198 µs (the attitude EKF, the Wiener position filter
#: with its ZUPTs, and with ``smooth`` the two RTS smoothers); the crossover is the length at
#: which both engines take the same time.
#: Measured by benchmarks/run.py (``track-engine-crossover-*``, :func:`track_crossover` there):
#: in each of 5 fresh processes (both engines under the same load), the Python :func:`track`
#: of the 3,352-sample MPU9150 path 1 record, numba's fixed cost (the first compiled
#: :func:`track` of its first 200 samples minus a later one) and the compiled :func:`track`;
#: crossover = fixed cost / (Python − compiled time per sample). Medians of the 5 at load
#: 0.6-0.8 on the project's 2 cores: 5,154 samples causal (4,905-5,348), 3,795 smoothed
#: (3,711-3,942); at load 1-1.3, 5,237 (4,951-5,522) and 3,439 (3,390-3,478). (Before issue
#: 23's leaner reference steps: 4,372 and 2,889 at load 2.) Near the crossover the two engines
#: take the same time by definition, so the constants are not critical.
COMPILED_MIN_SAMPLES = {"causal": 5_200, "smooth": 3_800}


def compiled_for(n: int, smooth: bool = False) -> bool:
    """Whether :func:`track` runs an ``n``-sample record compiled (:data:`COMPILED_MIN_SAMPLES`)."""
    return n >= COMPILED_MIN_SAMPLES["smooth" if smooth else "causal"]


def track(
    df, *, zupt="auto", zupt_threshold: float = 3.0, zupt_gate: float | None = ZUPT_GATE_DEFAULT,
    smooth: bool = False, mag: bool = False, calibration=None, attitude_options=None,
    leak_options=None, position_options=None, compiled=None, clock: str = "auto",
):  # fmt: skip
    """The chapter's tracker on a log: attitude EKF, gravity removal, Wiener position + ZUPTs.

    Only the sensor columns (``ax_mps2 … gz_rads``, ``t_s``, with ``mag`` also ``mx_T …``) are
    used to estimate; truth columns, when present, are used for :func:`evaluate` only.

    Parameters
    ----------
    zupt : {"auto", "off"} or bool
        "auto": zero-velocity updates where :func:`imulib.zupt.detect_still` (threshold
        ``zupt_threshold``) calls the sensor still and the filter's velocity agrees
        (``zupt_gate``, see :func:`wiener_position`); "off": only the initial rest.
    smooth : bool
        Fixed-interval RTS smoothing of attitude and position (:mod:`imulib.smoothing`):
        orientation and position given the whole record.
    mag : bool
        Heading from the magnetometer (:func:`imulib.attitude.heading_update`), with its
        hard/soft iron from ``calibration`` or else fitted on the record itself
        (:func:`imulib.magnetometer.fit_ellipsoid`), and the disturbance gate against the
        calibrated field's median norm and dip (:func:`imulib.magnetometer.reference_field`).
    calibration : imulib.track_inputs.TrackCalibration, optional
        Applied to the inputs first: the estimate is then in the calibration's (tool) axes.
    clock : {"auto", "stamps", "sample"}
        The times the filters step by: the file's stamps ``t_s``, or the sample clock behind
        arrival stamps (:func:`imulib.sample_clock.sample_clock`: the samples of a link's
        backlog, stamped up to seconds late, moved back onto the sensor's constant rate).
        "auto" (the default): the sample clock where the stamps are a wireless link's (the
        record's sampling verdict is ``"bursty"``), unless it refuses them (lost samples: then
        the stamps, and ``info["sample_clock"]["note"]`` says why). On the 14 robot recordings,
        every one bursty, it takes the held-out position NEES from 26.5 to 2.5 and the tilt
        NEES from 2.92 into its bounds, 1.02 (``benchmarks/score_issue23.py --clock sample``).
        Column ``t_sample_s`` has the times; ``t_s`` stays the file's stamps.
    attitude_options, leak_options, position_options : dict, optional
        Passed to :func:`imulib.attitude.attitude_ekf`, :func:`leaked_gravity_std`,
        :func:`wiener_position`.
    compiled : bool, optional
        Run the filters' and smoothers' loops compiled (numba) or as the Python reference
        loops (the two agree to rounding, tests/test_attitude_compiled.py); None (the
        default): by the record's length (:func:`compiled_for`), whichever is faster in a
        fresh process. A caller that tracks many records in one process pays numba's fixed
        cost once and passes True.

    Returns
    -------
    out : pandas.DataFrame
        :data:`TRACK_COLUMNS` (orientation scalar first, sensor → navigation, z up, heading =
        the sensor's initial heading; tilt σ; position from the first sample and its σ), then
        :data:`TRACK_EXTRA_COLUMNS`.
    att : AttitudeResult
        The one written (smoothed with ``smooth``).
    pos : PositionResult
    info : dict
        What the run decided: magnetometer calibration and its residual, gate shares.
    """
    missing = [c for c in ["t_s", *ACCEL, *GYRO] if c not in df.columns]
    if missing:
        raise ValueError(f"the log has no column(s) {missing}: track needs t_s, accel and gyro")
    if zupt not in ("auto", "off", True, False):
        raise ValueError(f"zupt must be 'auto' or 'off', got {zupt!r}")
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {CLOCKS}, got {clock!r}")
    stamps = df["t_s"].to_numpy(float)
    f, w = df[list(ACCEL)].to_numpy(float), df[list(GYRO)].to_numpy(float)
    info = {"axes": "sensor" if calibration is None else "calibration (tool)"}
    t, info["sample_clock"] = _sample_times(stamps, clock, df.attrs.get("sampling"))
    options = ATTITUDE_DEFAULTS | (attitude_options or {})
    m = None
    if mag:
        if any(c not in df.columns for c in MAG):
            raise ValueError(f"--mag needs the magnetometer columns {list(MAG)}")
        m, info["mag"] = _calibrated_field(df[list(MAG)].to_numpy(float), f, calibration)
        options |= {"mag_reference": info["mag"]["reference"]}
    if calibration is not None:
        w, f, _ = calibration.apply(w, f)
        if m is not None:
            m = m @ calibration.mounting.T
    compiled = compiled_for(t.size, smooth) if compiled is None else bool(compiled)
    att = attitude_ekf(t, w, f, m, keep_prior=smooth, compiled=compiled, **options)
    if smooth:
        att = smooth_attitude(att, compiled=compiled)
    still = detect_still(t, w, f, threshold=zupt_threshold) if zupt in ("auto", True) else None
    leak = leaked_gravity_std(att, **(leak_options or {}))
    pos = wiener_position(
        t, nav_acceleration(att, f), leak_std=leak, still=still, zupt_gate=zupt_gate,
        keep_prior=smooth, compiled=compiled, **(position_options or {}),
    )  # fmt: skip
    if smooth:
        pos = smooth_position(pos, compiled=compiled)
    R = quaternion.matrix(att.q)
    heading = np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    n = t.size
    flags = [
        np.zeros(n, bool) if still is None else still, pos.zupt, pos.zupt_rejected,
        att.accel_gated, np.zeros(n, bool) if att.mag_used is None else att.mag_used,
    ]  # fmt: skip
    out = pd.DataFrame(
        np.column_stack(
            [stamps, att.q, np.degrees(att.tilt_std()), pos.position, pos.position_std,
             pos.x[:, :, 1], pos.std[:, :, 1], np.degrees(heading),
             np.degrees(att.heading_std())]
        ),
        columns=list(TRACK_COLUMNS + TRACK_EXTRA_COLUMNS[:8]),
    )  # fmt: skip
    for name, flag in zip(TRACK_EXTRA_COLUMNS[8:-1], flags, strict=True):
        out[name] = flag.astype(np.int8)
    out["t_sample_s"] = t
    info["still_share"] = float(flags[0].mean())
    info["zupt_share"] = float(pos.zupt.mean())
    info["zupt_rejected_share"] = float(pos.zupt_rejected.mean())
    if mag:
        info["mag"]["used_share"] = float(att.mag_used.mean())
    return out, att, pos, info


def _sample_times(stamps, clock, sampling=None):
    """The times :func:`track` steps by, and what was decided (its ``clock`` argument).

    ``sampling`` is the record's :class:`~imulib.sampling.Sampling` (``df.attrs["sampling"]``
    of :func:`imulib.read_log`); without one, "auto" describes the stamps itself."""
    stamped = {"used": "stamps", "clock": "the file's stamps"}
    if clock == "auto":
        if (sampling or describe_sampling(stamps)).verdict != "bursty":
            return stamps, stamped | {"clock": "the file's stamps (not a link's arrival stamps)"}
        try:
            sc = sample_clock(stamps)
        except ValueError as e:
            return stamps, stamped | {"note": f"no sample clock: {e}"}
    elif clock == "sample":
        sc = sample_clock(stamps)
    else:
        return stamps, stamped
    return sc.t_s, {"used": "sample"} | sc.summary()


def _calibrated_field(mag, accel, calibration):
    """Hard/soft-iron corrected field (sensor axes) and what was used: the calibration's, or a
    fit on this record; with the gate's reference norm and dip."""
    if calibration is not None and calibration.mag is not None:
        c = calibration.mag
        cal = MagCalibration(
            offset=np.asarray(c["offset"], float), soft_iron=np.asarray(c["soft_iron"], float),
            field_norm=float(c["field_norm"]), residual_rms=float(c["residual_rms"]),
            model=c["model"], n=int(c["n"]),
        )  # fmt: skip
        source = "calibration file"
    else:
        try:
            cal = fit_ellipsoid(mag)
        except ValueError as e:
            raise ValueError(
                f"--mag: {e}; give a magnetometer calibration from other records (--calibration)"
            ) from None
        source = "this record (ellipsoid fit)"
    m = cal.apply(mag)
    norm, dip = reference_field(m, accel)
    residual = float(np.sqrt(np.mean((np.linalg.norm(m, axis=1) / cal.field_norm - 1) ** 2)))
    return m, {
        "source": source, "model": cal.model, "offset_T": cal.offset.tolist(),
        "field_norm_T": cal.field_norm, "fit_residual_rms": cal.residual_rms,
        "residual_rms_this_record": residual, "reference": [norm, dip],
        "reference_dip_deg": math.degrees(dip),
    }  # fmt: skip


def evaluate(df, out, att: AttitudeResult, *, latency_s: float | None = None) -> dict:
    """Errors against the truth columns: tilt RMS/max (deg), position RMS (m), 2σ shares, NEES.

    The truth is taken at t − τ, τ the sensor's latency behind the robot's clock
    (:func:`truth_latency` of this record unless ``latency_s`` is given; reported as
    ``truth_latency_s``). Samples whose truth quaternion the decoder renormalised
    (``df.attrs["truth_renormalised"]``, upstream interpolation across q → −q) are left out.
    ``within_2sigma["tilt"]`` is the share of
    the two horizontal tilt components inside ±2σ of their own σ (95.4 % if the σ is honest).
    A track on the sample clock (``t_sample_s`` not ``t_s``) is scored against the truth at its
    sample times (:func:`imulib.truth.on_sample_clock`), and τ is that clock's.
    """
    if "t_sample_s" in out.columns and not np.array_equal(out["t_sample_s"], df["t_s"]):
        df = on_sample_clock(df, out["t_sample_s"].to_numpy())
    latency = truth_latency(df) if latency_s is None else latency_s
    q_nav, p_nav = truth_in_nav_frame(df, latency)
    ok = truth_ok(df)
    e_tilt = tilt_error(att.q, q_nav)[ok]
    c = att.tilt_cov()[ok]
    s_tilt = np.sqrt(np.stack([c[:, 0, 0], c[:, 1, 1]], axis=1))
    angle = np.degrees(np.linalg.norm(e_tilt, axis=1))
    e_pos = (out[["x_m", "y_m", "z_m"]].to_numpy() - p_nav)[ok]
    s_pos = out[["std_x_m", "std_y_m", "std_z_m"]].to_numpy()[ok]
    within = {"tilt": float(np.mean(np.abs(e_tilt) < 2 * s_tilt))}
    within.update(
        {a: float(np.mean(np.abs(e_pos[:, i]) < 2 * s_pos[:, i])) for i, a in enumerate("xyz")}
    )
    return {
        "tilt_rms_deg": float(np.sqrt(np.mean(angle**2))),
        "tilt_max_deg": float(angle.max()),
        "position_rms_m": np.sqrt(np.mean(e_pos**2, axis=0)).tolist(),
        "within_2sigma": within,
        "tilt_nees": float(np.mean(np.einsum("ni,nij,nj->n", e_tilt, np.linalg.inv(c), e_tilt))),
        "position_nees": np.mean((e_pos / s_pos) ** 2, axis=0).tolist(),
        "position_nees_end": ((e_pos[-1] / s_pos[-1]) ** 2).tolist(),
        "samples_evaluated": int(ok.sum()),
        "truth_latency_s": latency,
    }


def nis_verdict(nis_values, dof: int, *, alpha: float = 0.05) -> dict:
    """Mean NIS against its two-sided χ² bounds (Bar-Shalom et al. 2001, §5.4.2).

    Returns ``{"mean_nis", "nis_bounds": [lo, hi], "fits": bool, "verdict": text}``; the text
    says "the model does not fit this data" when the mean is outside the bounds. NaN values
    (updates not made, e.g. gated out by :func:`imulib.attitude.attitude_ekf`) are not counted.
    """
    v = np.asarray(nis_values, float).ravel()
    v = v[~np.isnan(v)]
    count = v.size
    if count == 0:
        verdict = "no updates were made, so the NIS says nothing about the model"
        return {
            "mean_nis": math.nan,
            "nis_bounds": [math.nan] * 2,
            "fits": False,
            "verdict": verdict,
        }
    lo, hi = (dof * b for b in chi2_mean_bounds(count, dof, alpha))
    mean = float(v.mean())
    fits = lo <= mean <= hi
    verdict = (
        f"mean NIS {mean:.3g} is inside its {100 * (1 - alpha):.0f} % chi-square bounds "
        f"[{lo:.3g}, {hi:.3g}]"
        if fits
        else f"the model does not fit this data: mean NIS {mean:.3g} is outside its "
        f"{100 * (1 - alpha):.0f} % chi-square bounds [{lo:.3g}, {hi:.3g}] (expected {dof})"
    )
    return {"mean_nis": mean, "nis_bounds": [lo, hi], "fits": fits, "verdict": verdict}


#: What every score in ``imulib track --json`` is measured against.
REFERENCE = (
    "the robot's tool attitude (truth_q*) and tool position (truth_*_m), robot base axes "
    "turned about z to the initial heading, origin at the first sample; no per-record fit"
)


def track_command(df, *, plot=False, title="", calibration=None, best_shift=True, **options):
    """What ``imulib track`` computes: :func:`track`, its summary and, optionally, its figure.

    ``options`` go to :func:`track`. With truth columns the summary scores the run three ways,
    each saying its clock: at the file's own timestamps (shift 0), at the calibration's latency
    (with ``calibration``; measured on other records), and at the best constant shift of
    :data:`imulib.scoring.SHIFT_GRID_S` (a diagnostic: fitted against this record's truth). The
    top-level scores are the calibration's clock if there is one, else the file's.
    ``best_shift=False`` leaves the third out (its 81 slerps of the truth cost more than the
    filter; ``imulib track`` prints it only with ``--json``).

    Returns
    -------
    summary : dict
    table : pandas.DataFrame
        The CSV of ``imulib track`` (see :func:`track`).
    figure : matplotlib.figure.Figure or None
        Tilt σ and position with ±2σ (and the robot's), if ``plot``.
    """
    out, att, pos, info = track(df, calibration=calibration, **options)
    summary = {"n": len(out), "duration_s": float(out["t_s"].iloc[-1] - out["t_s"].iloc[0])}
    dt = np.diff(out["t_s"].to_numpy())
    summary["dt_s"] = {
        "min": float(dt.min()),
        "median": float(np.median(dt)),
        "max": float(dt.max()),
    }
    summary |= info
    summary["attitude_nis"] = nis_verdict(att.nis, 3)
    has_truth = all(c in df.columns for c in (*TRUTH_QUATERNION, *TRUTH_POSITION))
    scored = df
    if has_truth:
        on_stamps = np.array_equal(out["t_sample_s"], out["t_s"])
        if not on_stamps:  # the truth at the sample times, for every score below
            scored = on_sample_clock(df, out["t_sample_s"].to_numpy())
        own = "the file's own timestamps" if on_stamps else "the sample clock (t_sample_s)"
        scores = {"file_clock": evaluate(scored, out, att, latency_s=0.0)}
        scores["file_clock"]["clock"] = f"{own} (shift 0)"
        if calibration is not None:
            lat = calibration.latency_s
            scores["calibration_clock"] = evaluate(scored, out, att, latency_s=lat)
            measured_on = "the stamps" if calibration.clock == "stamps" else "the sample clock"
            scores["calibration_clock"]["clock"] = (
                f"truth at t - {lat:.3f} s: the calibration file's latency (other records, "
                f"measured on {measured_on})"
            )
        if best_shift:
            shift, rms = scoring.best_shift(scored, att.q)
            scores["best_shift"] = {
                "shift_s": shift, "tilt_rms_deg": rms,
                "clock": "the best constant shift in [-0.2, 0.2] s (5 ms grid), fitted against "
                "this record's truth: a diagnostic for comparing filters, not a headline",
            }  # fmt: skip
        headline = scores.get("calibration_clock", scores["file_clock"])
        summary |= headline
        summary["reference"] = REFERENCE
        summary["scores"] = scores
    figure = _plot_track(out, scored if has_truth else None, title) if plot else None
    return summary, out, figure


def _plot_track(out, truth_df, title):
    from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

    fig = Figure(figsize=(7, 7))
    axes = fig.subplots(4, 1, sharex=True)
    t = out["t_s"].to_numpy()
    axes[0].plot(t, out["tilt_std_deg"], label="tilt σ")
    axes[0].set_ylabel("tilt σ [deg]")
    p_nav = truth_in_nav_frame(truth_df)[1] if truth_df is not None else None
    for i, a in enumerate("xyz"):
        ax = axes[i + 1]
        x, s = out[f"{a}_m"].to_numpy(), out[f"std_{a}_m"].to_numpy()
        ax.plot(t, x, label="estimate")
        ax.fill_between(t, x - 2 * s, x + 2 * s, alpha=0.25, label="±2σ")
        if p_nav is not None:
            ax.plot(t, p_nav[:, i], "k--", lw=1, label="robot")
        ax.set_ylabel(f"{a} [m]")
    axes[1].legend(loc="upper left", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig
