"""Chapter 4 (thesis §4.3, eqs. 4.22–4.31, Figs. 5.29–5.32): the Wiener filter.

The Wiener model is the constant-acceleration model with a random-walk acceleration. This is
the chapter's plumbing, so that its cells keep the model, the parameters, the covariance
recursion by hand and one call per figure: the tuning scan over q (:func:`tuning_scan`), the
tables (:func:`matrix_table`, :func:`state_table`) and the figures (:func:`plot_error_figure`
for thesis Figs. 5.29–5.32, :func:`plot_growth`, :func:`plot_bias_drift`,
:func:`plot_position_aided`, :func:`plot_consistency`, :func:`plot_real_still`,
:func:`plot_robot_errors`, each returning its figure laid out for the cell to save under its
name). The state of one axis is ``[x, vx, ax]`` (m, m/s, m/s²), of two
axes ``[x, vx, ax, y, vy, ay]``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .. import kalman, plotting
from ..units import MILLI_G

__all__ = [
    "matrix_table",
    "plot_bias_drift",
    "plot_consistency",
    "plot_error_figure",
    "plot_growth",
    "plot_position_aided",
    "plot_real_still",
    "plot_robot_errors",
    "state_table",
    "tuning_scan",
]


def matrix_table(matrix, rows, columns, fmt="{:.6g}"):
    """A matrix as a labelled table of strings, zeros shown as ``0`` (eqs. 4.29–4.30)."""
    return pd.DataFrame(matrix, index=rows, columns=columns).map(
        lambda v: fmt.format(v) if v else "0"
    )


def tuning_scan(make_model, q_values, z, *, x0, P0, dt_s=None, axes=("x", "y"), bounds=True):
    """The NIS and the innovations' whiteness of the filter for each candidate q.

    Parameters
    ----------
    make_model : callable
        ``q -> model`` (q in m²/s⁵ for the continuous Q).
    q_values : iterable of float
        The candidates, in table order.
    z : numpy.ndarray, shape (N, 2)
        The measurements (accelerations, m/s²).
    x0, P0, dt_s
        As in :func:`imulib.kalman.run` (``dt_s``: the record's own steps, s).
    axes : (str, str)
        Names of the two measured axes (the ρ(1) columns).
    bounds : bool
        Include the NIS's 95 % bounds.

    Returns
    -------
    pandas.DataFrame
        Indexed by q: the time-averaged NIS (and its bounds), inside or not, the lag-1
        autocorrelation of each innovation, the smaller Ljung–Box p and white or not
        (:func:`imulib.kalman.nis`, :func:`imulib.kalman.whiteness`).
    """
    scan = []
    for q_try in q_values:
        res = kalman.run(make_model(q_try), z, x0=x0, P0=P0, dt_s=dt_s)
        nis_try, white_try = kalman.nis(res), kalman.whiteness(res)
        row = {"q [m²/s⁵]": q_try, "NIS mean": nis_try.mean}
        if bounds:
            row |= {"95 % lower": nis_try.lower, "95 % upper": nis_try.upper}
        row["NIS inside"] = nis_try.consistent
        for j, name in enumerate(axes):
            row[f"ρ(1) {name}"] = white_try.autocorrelation[0, j]
        row |= {"Ljung–Box p (smaller)": float(np.min(white_try.p_value)), "white": white_try.white}
        scan.append(row)
    return pd.DataFrame(scan).set_index("q [m²/s⁵]")


def state_table(result, state_names, measured, truth, true_columns, rate_hz):
    """Per state: σ at 10 s and at the end, the largest |estimate − measured| and, against a
    truth, the last error and the share of steps inside ±σ (rounded to 4 decimals)."""
    rows = []
    n_steps = result.x.shape[0]
    for state in measured:
        i = state_names.index(state)
        row = {
            "state": state,
            "σ at 10 s": result.std[min(int(round(10 * rate_hz)), n_steps - 1), i],
            "σ at the end": result.std[-1, i],
            "max |estimate − measured|": np.max(np.abs(result.x[:, i] - measured[state])),
        }
        if truth is not None:
            e = result.x[:, i] - truth[true_columns[state]].to_numpy()
            row["|estimate − truth| at the end"] = abs(e[-1])
            row["share of steps inside ±σ"] = np.mean(np.abs(e) <= result.std[:, i])
        rows.append(row)
    return pd.DataFrame(rows).set_index("state").round(4)


def plot_error_figure(number, estimate, sd, measured, truth, rate_hz, labels, title_detail):
    """Thesis Figs. 5.29–5.32: one estimate's error and the filter's ±σ band.

    Parameters
    ----------
    number : str
        Thesis figure number.
    estimate, sd : numpy.ndarray, shape (N,)
        The state's estimate and σ from P.
    measured : numpy.ndarray, shape (N,)
        The integrated measurement (the thesis's reference).
    truth : numpy.ndarray or None
        The stand-in's true state.
    labels : (str, str, str, float)
        ``(quantity, unit, inset unit, inset scale)``, e.g. ``("position X", "m", "mm", 1e3)``.
    title_detail : str
        The line under the caption.

    The inset shows estimate − measurement with its mean, RMS and least-squares drift: the
    numbers that decide "zero-mean".
    """
    quantity, unit, inset_unit, inset_scale = labels
    k_steps = np.arange(estimate.size)
    error = estimate - measured
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ax.fill_between(k_steps, -sd, sd, color="0.85", lw=0, label="±σ band of the filter, ±√P")
    ax.plot(k_steps, sd, color="0.4", lw=0.8)
    ax.plot(k_steps, -sd, color="0.4", lw=0.8)
    label = "estimate − integrated measurement (the thesis's error)"
    ax.plot(k_steps, error, color="C0", lw=1.2, label=label)
    if truth is not None:
        ax.plot(
            k_steps, estimate - truth, color="C3", lw=1.2, label="estimate − truth (stand-in only)"
        )
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel(f"iteration (sample at {rate_hz:.0f} Hz)")
    ax.set_ylabel(f"{quantity} error [{unit}]")
    ax.legend(loc="lower left", fontsize=8, frameon=True, framealpha=0.92, edgecolor="none")
    inset = ax.inset_axes([0.07, 0.68, 0.3, 0.24])
    inset.plot(k_steps, error * inset_scale, color="C0", lw=0.8)
    # "zero-mean" is decided by the mean against the RMS; the least-squares line shows the drift.
    drift_fit = np.polyval(np.polyfit(k_steps, error, 1), k_steps)
    inset.plot(k_steps, drift_fit * inset_scale, color="k", lw=0.8, ls="--")
    text = (
        f"mean {np.mean(error) * inset_scale:.2g}, "
        f"RMS {np.sqrt(np.mean(error**2)) * inset_scale:.2g}; "
        f"dashed: drift {(drift_fit[-1] - drift_fit[0]) * inset_scale:+.2g}"
    )
    inset.text(0.02, 0.96, text, transform=inset.transAxes, fontsize=6, va="top")
    inset.set_title(f"estimate − integrated measurement [{inset_unit}]", fontsize=7)
    inset.tick_params(labelsize=6)
    ax.set_title(plotting.thesis_title(number, title_detail), fontsize=9)
    fig.tight_layout()
    return fig


def plot_growth(t, var, gains, steady, converged_at, laws, exponents, state_names):
    """``ch04-growth``: the variances of one axis grow as the laws say, while the gains converge.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Time of each step, s.
    var, gains : numpy.ndarray, shape (N, 3)
        The posterior variances and the gains of ``state_names`` (x, vx, ax).
    steady : imulib.kalman.SteadyState
        The DARE solution (its P_aa and gains dashed).
    converged_at : int
        The step from which the gain equals the DARE gain to 1e-12.
    laws : dict
        ``{"x": N²t³/3, "vx": N²t}`` (arrays over ``t``).
    exponents : dict
        The fitted exponent of each variance.
    """
    n = t.size
    show_k = (
        np.unique(np.geomspace(1, n, 400).astype(int)) - 1
    )  # log-spaced: the lines look the same
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.3))
    colours = {"x": "C3", "vx": "C0", "ax": "C2"}
    labels = {"x": "position, m²", "vx": "velocity, (m/s)²", "ax": "acceleration, (m/s²)²"}
    for j, state in enumerate(state_names):
        label = f"P[{state},{state}]: {labels[state]}, fitted ∝ t^{exponents[state]:.3f}"
        ax1.loglog(t[show_k], var[show_k, j], color=colours[state], lw=2, label=label)
    ax1.loglog(t[show_k], laws["vx"][show_k], "k--", lw=1, label="N²·t")
    ax1.loglog(t[show_k], laws["x"][show_k], "k:", lw=1.2, label="N²·t³/3")
    ax1.axhline(
        steady.P_posterior[2, 2], color="k", ls="-.", lw=1, label="DARE steady state of P[ax,ax]"
    )
    ax1.set_xlabel("time t [s]")
    ax1.set_ylabel("variance (posterior P diagonal)")
    ax1.set_ylim(1e-12, None)
    ax1.legend(fontsize=7, loc="upper left")
    ax1.set_title(
        f"Variances of the Wiener filter, one axis, {n} steps (no data needed)", fontsize=9
    )
    steps = np.arange(n)
    for j, state in enumerate(state_names):
        ax2.semilogx(
            steps[show_k] + 1,
            gains[show_k, j],
            color=colours[state],
            lw=2,
            label=f"gain of {state}",
        )
        ax2.axhline(steady.K[j, 0], color=colours[state], ls="--", lw=0.8)
    ax2.axvline(converged_at + 1, color="0.3", lw=0.8, ls=":")
    text = f"within 1e-12 of the DARE gain\nfrom step {converged_at}"
    ax2.text(converged_at * 1.15, 3e-4, text, fontsize=7)
    ax2.set_xlabel("step k + 1")
    ax2.set_ylabel("Kalman gain K (x: s², vx: s, ax: 1)")
    ax2.set_yscale("log")
    ax2.set_ylim(1e-4, 2)
    ax2.legend(fontsize=7, loc="center right")
    ax2.set_title("…while every gain converges (dashed: kalman.steady_state)", fontsize=9)
    fig.tight_layout()
    return fig


def plot_bias_drift(t_s, dt, runs, corrected, a_true, truth, sd, labels, n_vrw, run_name):
    """``ch04-bias``: random growth (the filter's σ) against bias-driven drift, x axis.

    Parameters
    ----------
    t_s, dt : numpy.ndarray, shape (N,), and float
        Time from the first sample and the nominal step, s (the log axes start at ``t_s + dt``).
    runs : dict
        Bias removal → the filter's result on ``corrected[name]``.
    corrected : dict
        Bias removal → the (x, y) accelerations used, m/s².
    a_true : numpy.ndarray, shape (N, 2)
        The true accelerations, m/s²; ``truth`` the stand-in's truth (``vx_mps``, ``x_m``).
    sd : (numpy.ndarray, numpy.ndarray)
        The filter's σ of vx and x.
    labels : dict
        Bias removal → legend label.
    n_vrw : float
        The white noise as a density N, m/s²/√Hz (N·√t and N·t^1.5/√3).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure, laid out (the cell saves it as ``ch04-bias``).
    table : pandas.DataFrame
        Per bias removal: the residual bias δb (µg), the time t* = 4N²/(3δb²) after which the
        bias outgrows the noise in position, the errors at the end, δb·T²/2 and the NIS.
    """
    t = t_s + dt  # so that a log axis can start at the first sample
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.3))
    rows = []
    for c, (name, res) in enumerate(runs.items()):
        resid = np.mean(corrected[name][:, 0] - a_true[:, 0])
        e_v = res.x[:, 1] - truth["vx_mps"].to_numpy()
        e_x = res.x[:, 0] - truth["x_m"].to_numpy()
        colour = ("C3", "C1", "C0")[c]
        label = f"{labels[name]}: δb = {resid / MILLI_G * 1e3:+.0f} µg"
        ax1.loglog(t, np.abs(e_v), color=colour, lw=1, label=label)
        ax1.loglog(t, abs(resid) * t, color=colour, lw=1, ls="--")
        ax2.loglog(t, np.abs(e_x), color=colour, lw=1, label=labels[name])
        ax2.loglog(t, abs(resid) * t**2 / 2, color=colour, lw=1, ls="--")
        rows.append(
            {
                "bias removal": labels[name],
                "residual bias δb [µg]": resid / MILLI_G * 1e3,
                "t* position [s]": 4 * n_vrw**2 / (3 * resid**2),
                "|v error| at end [m/s]": abs(e_v[-1]),
                "|x error| at end [m]": abs(e_x[-1]),
                "δb·T²/2 [m]": abs(resid) * t_s[-1] ** 2 / 2,
                "NIS (time average)": kalman.nis(res).mean,
            }
        )
    sd_v, sd_x = sd
    laws = (
        (ax1, sd_v, n_vrw * np.sqrt(t), "N·√t"),
        (ax2, sd_x, n_vrw * t**1.5 / np.sqrt(3), "N·t^1.5/√3"),
    )
    for ax, s, law, name in laws:
        ax.fill_between(t, 1e-12, s, color="0.85", lw=0, label="below the filter's σ")
        ax.loglog(t, law, "k:", lw=1.2, label=name)
    ax1.set_ylim(1e-6, 30)
    ax2.set_ylim(1e-7, 500)
    ax1.set_ylabel("|velocity X error| vs truth [m/s]")
    ax2.set_ylabel("|position X error| vs truth [m]")
    for ax in (ax1, ax2):
        ax.set_xlabel("time [s]")
        ax.set_xlim(t[0], t[-1])
    ax1.legend(fontsize=7, loc="upper left")
    ax2.legend(fontsize=7, loc="upper left")
    ax1.set_title("velocity: dashed δb·t", fontsize=9)
    ax2.set_title("position: dashed δb·t²/2", fontsize=9)
    fig.suptitle(
        f"{run_name}: random growth (grey band) and bias-driven drift (dashed), "
        "Wiener filter, x axis",
        fontsize=10,
    )
    fig.tight_layout()
    return fig, pd.DataFrame(rows).set_index("bias removal").round(4)


def plot_position_aided(
    t, result, aided, x_true, state_names, rate_hz, position_every, position_sigma_m, run_name
):
    """``ch04-position-aided``: position fixes make P bounded (σ of x and vx; the x error).

    ``result``, ``aided``: the filter on accelerations only and with position fixes every
    ``position_every`` samples (σ ``position_sigma_m``, m), over the times ``t`` (s) of
    ``aided``; ``x_true``: the true x position, m.
    """
    n = t.size
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.2))
    for state, colour in (("x", "C3"), ("vx", "C0")):
        i = state_names.index(state)
        label = f"σ of {state}, acceleration only"
        ax1.semilogy(t, result.std[:n, i], color=colour, lw=1.5, ls="--", label=label)
        label = f"σ of {state}, + position at {rate_hz / position_every:g} Hz"
        ax1.semilogy(t, aided.std[:, i], color=colour, lw=1.5, label=label)
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("σ [m, m/s]")
    ax1.legend(fontsize=7)
    ax1.set_title("filter's σ: growing vs bounded", fontsize=9)
    e_aided = aided.x[:, 0] - x_true
    sd_mm = aided.std[:, 0] * 1e3
    label = "±2σ, position-aided (counted below)"
    ax2.fill_between(t, -2 * sd_mm, 2 * sd_mm, color="0.9", lw=0, label=label)
    ax2.fill_between(t, -sd_mm, sd_mm, color="0.78", lw=0, label="±σ")
    ax2.plot(t, e_aided * 1e3, color="C3", lw=1, label="estimate − truth, position-aided")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("position X error [mm]")
    ax2.legend(fontsize=7, loc="upper left", frameon=True, framealpha=0.92, edgecolor="none")
    ax2.set_title(f"position error with fixes of σ = {position_sigma_m * 100:g} cm", fontsize=9)
    fig.suptitle(
        f"{run_name}: the Wiener filter with position fixes (simulated) — full rank, bounded P",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_consistency(
    white,
    nis_mean,
    t_s,
    nees_mc,
    mc_bounds,
    mc_runs,
    nees_run,
    run_bounds,
    state_names,
    title_right,
):
    """``ch04-consistency``: the innovations' whiteness, the Monte Carlo NEES and one run's NEES.

    Parameters
    ----------
    white : imulib.kalman.Whiteness
        The innovations' test (``nis_mean`` its NIS, for the title).
    t_s : numpy.ndarray, shape (N,)
        Time, s; the Monte Carlo covers its first ``nees_mc.shape[0]`` steps.
    nees_mc : numpy.ndarray, shape (steps, states)
        Mean of e²/P over ``mc_runs`` runs, with its 95 % ``mc_bounds``.
    nees_run : numpy.ndarray, shape (N, states)
        e²/P of one run, with the 95 % range ``run_bounds`` of χ²(1).
    """
    lo_mc, hi_mc = mc_bounds
    lo_1, hi_1 = run_bounds
    n_check = nees_mc.shape[0]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    lags = white.lags
    for j, (name, colour) in enumerate((("x", "C0"), ("y", "C1"))):
        label = f"innovation a_{name}"
        axes[0].plot(
            lags + (j - 0.5) * 0.2,
            white.autocorrelation[:, j],
            "o",
            ms=4,
            color=colour,
            label=label,
        )
    axes[0].axhspan(-white.bound, white.bound, color="0.88", lw=0, label="±1.96/√N")
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].set_xlabel("lag [samples]")
    axes[0].set_ylabel("normalised autocorrelation")
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"whiteness of the innovations (NIS = {nis_mean:.2f})", fontsize=9)
    for state, colour in (("x", "C3"), ("vx", "C0"), ("ax", "C2")):
        i = state_names.index(state)
        axes[1].plot(t_s[:n_check], nees_mc[:, i], color=colour, lw=1, label=f"NEES of {state}")
        axes[2].semilogy(t_s, nees_run[:, i], color=colour, lw=0.8, label=f"NEES of {state}")
    axes[1].axhspan(lo_mc, hi_mc, color="0.88", lw=0, label=f"95 % bounds, {mc_runs} runs")
    axes[1].set_ylim(0, 3)
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("mean of e²/P over the runs")
    axes[1].legend(
        fontsize=7, loc="upper center", ncol=2, frameon=True, framealpha=0.92, edgecolor="none"
    )
    axes[1].set_title(f"Monte Carlo, {mc_runs} runs, white noise only", fontsize=9)
    axes[2].axhspan(lo_1, hi_1, color="0.88", lw=0, label="95 % range of χ²(1)")
    axes[2].set_ylim(1e-4, 1e4)
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylabel("e²/P, one run")
    axes[2].legend(fontsize=7, loc="upper left")
    axes[2].set_title(title_right, fontsize=9)
    fig.suptitle(
        "Consistency of the Wiener filter: innovations (left), "
        "NEES against the truth (centre, right)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_real_still(t, dt, runs, inputs, lead, axis_names, still_s):
    """``ch04-real-still``: the Wiener filter's horizontal velocity and position on a still board.

    Parameters
    ----------
    t, dt : numpy.ndarray, shape (N,), and float
        Time since the start of the still window ``still_s`` (s) and the nominal step (the log
        axes start at ``t + dt``).
    runs, inputs : dict
        Input variant (``"raw"``, ``"lead-in removed"``) → the filter's result and its two
        horizontal accelerations (m/s²).
    lead : numpy.ndarray of bool
        The lead-in samples (left out of the corrected input's residual bias).
    axis_names : (str, str)
        The horizontal axes.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure, laid out (the cell saves it as ``ch04-real-still``).
    table : pandas.DataFrame
        Per axis and input: the residual bias δb (mg), |v| and |x| at the end against δb·T and
        δb·T²/2, and the filter's σ (rounded to 4 decimals).
    """
    tp = t + dt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.3))
    rows = []
    for j, name in enumerate(axis_names):
        iv, ix = 3 * j + 1, 3 * j
        for variant in ("raw", "lead-in removed"):
            res = runs[variant]
            z = inputs[variant][:, j]
            b_res = z[~lead].mean() if variant != "raw" else z.mean()  # the bias the filter keeps
            colour = f"C{2 * j + (variant != 'raw')}"
            label = f"{name}, {variant}: δb = {b_res / MILLI_G:+.2f} mg"
            ax1.loglog(tp, np.abs(res.x[:, iv]), color=colour, lw=1, label=label)
            ax1.loglog(tp, abs(b_res) * tp, color=colour, lw=0.8, ls="--")
            ax2.loglog(tp, np.abs(res.x[:, ix]), color=colour, lw=1, label=f"{name}, {variant}")
            ax2.loglog(tp, abs(b_res) * tp**2 / 2, color=colour, lw=0.8, ls="--")
            rows.append(
                {
                    "axis": name,
                    "input": variant,
                    "δb [mg]": b_res / MILLI_G,
                    "|v| at end [m/s]": abs(res.x[-1, iv]),
                    "δb·T [m/s]": abs(b_res) * t[-1],
                    "σ_v at end [m/s]": res.std[-1, iv],
                    "|x| at end [m]": abs(res.x[-1, ix]),
                    "δb·T²/2 [m]": abs(b_res) * t[-1] ** 2 / 2,
                    "σ_x at end [m]": res.std[-1, ix],
                }
            )
    sd = runs["raw"].std
    label = "below the filter's σ (noise alone)"
    ax1.fill_between(tp, 1e-9, np.maximum(sd[:, 1], sd[:, 4]), color="0.85", lw=0, label=label)
    ax2.fill_between(
        tp, 1e-9, np.maximum(sd[:, 0], sd[:, 3]), color="0.85", lw=0, label="below the filter's σ"
    )
    for ax, unit in ((ax1, "|velocity estimate| [m/s]"), (ax2, "|position estimate| [m]")):
        ax.set_xlabel(f"time since {still_s[0]:g} s [s]")
        ax.set_ylabel(unit + " (truth: 0)")
        ax.set_xlim(tp[0], tp[-1])
    ax1.set_ylim(1e-6, 10)
    ax2.set_ylim(1e-7, 100)
    ax1.legend(fontsize=7, loc="upper left")
    ax1.set_title("velocity (dashed: δb·t)", fontsize=9)
    ax2.set_title("position (dashed: δb·t²/2)", fontsize=9)
    fig.suptitle(
        f"Real MinIMU-9 v5 (LSM6DS33) at rest, {still_s[0]:g}–{still_s[1]:g} s: "
        "the Wiener filter's horizontal velocity and position drift",
        fontsize=10,
    )
    fig.tight_layout()
    return fig, pd.DataFrame(rows).set_index(["axis", "input"]).round(4)


def plot_robot_errors(robot, res, title):
    """``ch04-robot-translation``: model 2's position and velocity errors against the robot.

    ``robot``: from :func:`imulib.chapters.robot.translation_segment`; ``res``: the filter's
    result (two axes, y and z); ``title``: the figure's title.
    """
    t = robot["t"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True)
    for col, axis in enumerate("yz"):
        states = (
            (3 * col, robot["p_truth"][:, col], "position error [m]"),
            (3 * col + 1, robot["v_truth"][:, col], "velocity error [m/s]"),
        )
        for row, (state, truth, unit) in enumerate(states):
            ax = axes[row, col]
            sig = res.std[:, state]
            label = f"±σ band of the filter, ±√P (σ at the end {sig[-1]:.3g})"
            ax.fill_between(t, -sig, sig, color="0.82", lw=0, label=label)
            ax.plot(
                t, res.x[:, state] - truth, color="C3", lw=0.9, label="estimate − truth (robot)"
            )
            ax.axhline(0, color="k", lw=0.6)
            ax.set_ylabel(f"{axis} {unit}")
            ax.legend(fontsize=7.5, loc="lower left")
        axes[0, col].set_title(f"{axis} axis", fontsize=10)
        axes[1, col].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
