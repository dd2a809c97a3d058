"""Chapter 3's figures: thesis Figs. 4.2 and 5.1–5.28 and the chapter's own ``ch03-*`` figures.

One function per figure. The thesis's Figs. 5.1–5.28 are stacked panels
(:func:`signal_panels`, :func:`error_panels`, :func:`gain_panels`) that the chapter's cells
draw with :func:`imulib.plotting.thesis_figure`; every other function draws what
:mod:`imulib.chapters.kalman_cv` computed and returns the figure, laid out, which the cell
saves under its name (:func:`imulib.plotting.save_figure`: so the figure map finds it).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from .. import kalman
from .kalman_cv import STATE, TRUTH_COLUMN, UNIT, measured

#: The x axis of the gain figures (:func:`gain_panels`), for :func:`imulib.plotting.thesis_figure`.
GAIN_AXIS = dict(xscale="log", xlabel="iteration (log scale)")

__all__ = [
    "GAIN_AXIS",
    "error_panels",
    "gain_panels",
    "signal_panels",
    "plot_bias_removal",
    "plot_gaussians",
    "plot_knob",
    "plot_nees",
    "plot_p_diagonals",
    "plot_q_form",
    "plot_real_still",
    "plot_robot_translation",
    "plot_tuning",
]


def signal_panels(chain, quantity, axis, truth=None, marks=()):
    """Thesis Figs. 5.1–5.12 and 5.19–5.22: measurement, estimate and (stand-ins) truth.

    The panels for :func:`imulib.plotting.thesis_figure` (the chapter's cell draws and saves
    the figure under its thesis number).

    Parameters
    ----------
    chain : dict
        From :func:`~imulib.chapters.kalman_cv.cv_chain`.
    quantity, axis : str
        ``"position"`` or ``"velocity"``; ``"X"`` or ``"Y"``.
    truth : pandas.DataFrame, optional
        The stand-in's truth (:data:`TRUTH_COLUMN`).
    marks : sequence of (k, y, kwargs)
        Extra lines marking what a verdict rests on (:func:`~imulib.chapters.kalman_cv.marks_for`).
    """
    i = STATE[(quantity, axis)]
    k = np.arange(1, len(chain["t"]) + 1)
    lines = [
        (k, chain["result"].x[:, i], dict(color="C0", lw=3, alpha=0.55, label="Kalman estimate")),
        (
            k,
            measured(chain, quantity, axis),
            dict(color="C1", lw=1.1, ls=(0, (4, 2)), label="measurement (integrated acceleration)"),
        ),
    ]
    if truth is not None:
        column = truth[TRUTH_COLUMN[(quantity, axis)]].to_numpy()
        lines.append((k, column, dict(color="k", lw=0.9, label="truth")))
    lines += list(marks)
    label, unit = UNIT[quantity]
    return [dict(lines=lines, ylabel=f"{axis} {label} [{unit}]")]


def error_panels(chain, quantity, axis, truth=None):
    """Thesis Figs. 5.13–5.16 and 5.23–5.26: |error| against the filter's σ, log axis.

    In mm or mm/s: a ±σ band of a fraction of a mm around an error of nanometres is invisible
    on a linear axis in m. One panel for the thesis's error (estimate − measurement), one more
    against the truth where there is one; the y axis starts three decades below the largest σ.
    Arguments as in :func:`signal_panels`; returns the panels for
    :func:`imulib.plotting.thesis_figure`.
    """
    i = STATE[(quantity, axis)]
    k = np.arange(1, len(chain["t"]) + 1)
    sigma = 1e3 * chain["result"].std[:, i]
    unit = "mm" if quantity == "position" else "mm/s"
    x_hat = chain["result"].x[:, i]
    errors = [
        (
            "|estimate − measurement| (the thesis's error)",
            x_hat - measured(chain, quantity, axis),
            "C0",
        )
    ]
    if truth is not None:
        error = x_hat - truth[TRUTH_COLUMN[(quantity, axis)]].to_numpy()
        errors.append(("|estimate − truth|", error, "C3"))
    panels = []
    bottom = 1e-3 * sigma.max()  # three decades below the largest σ: enough to see |e| ≪ σ
    legend = dict(loc="lower right", fontsize=7.5, frameon=True, framealpha=0.9, edgecolor="none")
    for what, error, color in errors:
        floor = np.full_like(sigma, bottom)
        panels.append(
            dict(
                band=(
                    k,
                    floor,
                    sigma,
                    dict(color="0.82", label="below σ from P (inside the ±σ band)"),
                ),
                lines=[
                    (
                        k,
                        np.maximum(1e3 * np.abs(error), bottom),
                        dict(color=color, lw=0.8, label=what),
                    ),
                    (k, sigma, dict(color="k", lw=1, label="σ from P")),
                ],
                ylabel=f"|{axis} {UNIT[quantity][0]} error| [{unit}]",
                yscale="log",
                ylim=(bottom, None),
                legend=legend,
            )
        )
    return panels


def gain_panels(chain, quantity, compare=None):
    """Thesis Figs. 5.17–5.18 and 5.27–5.28: the gains (X and Y), their DARE limit, a comparison.

    The panel for :func:`imulib.plotting.thesis_figure`, drawn on a log iteration axis
    (``xscale="log"``, :data:`GAIN_AXIS`).

    Parameters
    ----------
    chain : dict
        From :func:`~imulib.chapters.kalman_cv.cv_chain`, with ``q`` (m²/s³).
    quantity : {"position", "velocity"}
        The position gain (s) or the velocity gain (1) of the x and y velocity measurements.
    compare : imulib.models.StateSpaceModel, optional
        Another model 1 (a q with the thesis's "very small" gains) run on the same
        measurements, drawn with its DARE limit (:func:`imulib.kalman.steady_state`).
    """
    k = np.arange(1, len(chain["t"]) + 1)
    K = chain["result"].K
    i = STATE[(quantity, "X")]
    steady = kalman.steady_state(chain["model"]).K[i, 0]
    lines = [
        (
            k,
            K[:, STATE[(quantity, axis)], "XY".index(axis)],
            dict(color=c, ls=ls, lw=w, label=f"{axis}, q = {chain['q']:.2g} (NIS = 2)"),
        )
        for axis, c, ls, w in (("X", "C0", "-", 2.2), ("Y", "C1", ":", 1.6))
    ]
    label = f"DARE limit, q = {chain['q']:.2g}: {steady:.4f}"
    hlines = [(steady, dict(color="k", ls="--", lw=0.8, label=label))]
    if compare is not None:
        res_c = kalman.run(compare, chain["v"], x0=np.zeros(4), P0=chain["P0"])
        ss_c = kalman.steady_state(compare).K
        q_c = compare.Q[1, 1] / compare.dt
        # The thesis's "very small" gains are the velocity gains; this q's position gain is the
        # *larger* one.
        what = (
            f"velocity gain {ss_c[1, 0]:.3f}, the thesis's 'very small'"
            if quantity == "velocity"
            else f"velocity gain {ss_c[1, 0]:.3f} 'very small', but this position gain is larger"
        )
        style = dict(color="C3", ls="--", lw=1.2, label=f"X, q = {q_c:.0e} ({what})")
        lines.append((k, res_c.K[:, i, 0], style))
        label = f"DARE limit, q = {q_c:.0e}: {ss_c[i, 0]:.4f}"
        hlines.append((ss_c[i, 0], dict(color="C3", ls=":", lw=0.8, label=label)))
    units = "s" if quantity == "position" else "1"
    panel = dict(
        lines=lines, ylabel=f"{quantity} gain [{units}]", hlines=hlines, legend=dict(fontsize=7.5)
    )
    return [panel]


def plot_gaussians(x_grid, pdf, printed, scipy_norm_cdf):
    """Thesis Fig. 4.2: the Gaussian density (eq. 4.7 corrected and as printed), ±nσ shares.

    ``pdf(x, mu, sigma)`` and ``printed(x, mu, sigma)`` are the chapter's two forms of eq. 4.7;
    ``scipy_norm_cdf`` the standard normal CDF (the shaded shares).
    """
    fig, ax = plt.subplots()
    ax.plot(
        x_grid, pdf(x_grid, 0.0, 1.0), color="C0", lw=2, label="μ = 0, σ = 1 (eq. 4.7, corrected)"
    )
    ax.plot(x_grid, pdf(x_grid, 0.0, 2.0), color="C1", label="μ = 0, σ = 2 (corrected)")
    ax.plot(
        x_grid,
        printed(x_grid, 0.0, 2.0),
        color="C1",
        ls="--",
        label="μ = 0, σ = 2, eq. 4.7 as printed",
    )
    for n_sigma, shade in ((3, 0.92), (2, 0.85), (1, 0.75)):
        inside = np.abs(x_grid) <= n_sigma
        share = scipy_norm_cdf(n_sigma) - scipy_norm_cdf(-n_sigma)
        ax.fill_between(x_grid[inside], pdf(x_grid[inside], 0.0, 1.0), color=str(shade), zorder=0)
        ax.text(n_sigma - 0.5, 0.01, f"±{n_sigma}σ\n{100 * share:.1f} %", ha="center", fontsize=8)
    ax.set_xlabel("x (in units of the σ = 1 curve)")
    ax.set_ylabel("probability density f(x)")
    ax.set_title("Fig. 4.2 — Gaussian distribution (closed form)\n(«Gauss Dağılım Grafiği»)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_bias_removal(t, velocities, truth, run, window_s):
    """``ch03-bias-removal``: the integrated x acceleration with three ways of handling the bias.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Timestamps, s.
    velocities : dict
        ``{"none" | "lead-in" | "calibration": (v, p)}``, the integrals of
        :func:`~imulib.chapters.kalman_cv.horizontal_acceleration` (m/s, m).
    truth : pandas.DataFrame
        The stand-in's truth (``vx_mps``).
    run : str
        The data set's name (title).
    window_s : (float, float)
        The lead-in, s (title).
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax1.plot(t, velocities["none"][0][:, 0], color="C3", label="raw output integrated")
    ax1.plot(t, truth["vx_mps"], color="k", label="truth")
    ax1.set_ylabel("x velocity [m/s]")
    ax1.set_title("no bias removal: 30 mg → 12 m/s in 40 s", fontsize=10)
    ax2.plot(
        t, 100 * velocities["lead-in"][0][:, 0], color="C0", label="lead-in mean removed (default)"
    )
    ax2.plot(
        t,
        100 * velocities["calibration"][0][:, 0],
        color="C1",
        ls="--",
        label="perfect calibration (T⁻¹(ã − b), comparison)",
    )
    ax2.plot(t, 100 * truth["vx_mps"], color="k", label="truth")
    ax2.set_ylabel("x velocity [cm/s]")
    ax2.set_title(
        f"lead-in mean ({window_s[1]:g} s, the default) vs perfect calibration", fontsize=10
    )
    for ax in (ax1, ax2):
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=8)
    fig.suptitle(f"{run}: integrated x acceleration, three ways of handling the bias")
    fig.tight_layout()
    return fig


def plot_robot_translation(robot, res, v_meas, p_meas, dataset, end_s, q):
    """``ch03-robot-translation``: model 1 on the robot's pure translation, against its truth.

    Per axis (y, z): position and velocity (estimate, integrated measurement, truth), their
    errors against the truth in the filter's ±σ band, and the two gains.

    Parameters
    ----------
    robot : dict
        From :func:`imulib.chapters.robot.translation_segment`.
    res : imulib.kalman.KalmanResult
        The filter on ``v_meas``.
    v_meas, p_meas : numpy.ndarray, shape (N, 2)
        The integrated acceleration, m/s and m.
    dataset : str
        The data set (title); ``end_s`` the end of the segment, s; ``q`` the filter's q, m²/s³.
    """
    t = robot["t"]
    fig, axes = plt.subplots(5, 2, figsize=(10, 11.5), sharex=True)
    for col, axis in enumerate("yz"):
        ix, iv = 2 * col, 2 * col + 1
        sx, sv = res.std[:, ix], res.std[:, iv]
        panels = [
            (res.x[:, ix], p_meas[:, col], robot["p_truth"][:, col], "position [m]"),
            (res.x[:, iv], v_meas[:, col], robot["v_truth"][:, col], "velocity [m/s]"),
        ]
        for row, (est, meas, tru, label) in enumerate(panels):
            ax = axes[row, col]
            ax.plot(t, est, color="C0", lw=3, alpha=0.55, label="Kalman estimate")
            ax.plot(
                t,
                meas,
                color="C1",
                lw=1.1,
                ls=(0, (4, 2)),
                label="measurement (integrated acceleration)",
            )
            ax.plot(t, tru, color="k", lw=0.9, label="truth (robot)")
            ax.set_ylabel(f"{axis} {label}")
        errors = (
            (res.x[:, ix] - robot["p_truth"][:, col], sx, "position error [m]"),
            (res.x[:, iv] - robot["v_truth"][:, col], sv, "velocity error [m/s]"),
        )
        for row, (err, sig, label) in enumerate(errors, start=2):
            ax = axes[row, col]
            ax.fill_between(t, -sig, sig, color="0.82", lw=0, label="±σ band of the filter")
            ax.plot(t, err, color="C3", lw=0.9, label="estimate − truth")
            ax.set_ylabel(f"{axis} {label}")
        ax = axes[4, col]
        ax.plot(t, res.K[:, ix, col], color="C0", label="position gain [s]")
        ax.plot(t, res.K[:, iv, col], color="C1", label="velocity gain")
        ax.set_yscale("log")
        ax.set_ylabel("Kalman gain")
        ax.set_xlabel("time [s]")
        axes[0, col].set_title(f"{axis} axis", fontsize=10)
    for ax in axes[:, 0]:
        ax.legend(fontsize=7)
    fig.suptitle(
        f"{dataset} (real), the first {end_s:g} s: pure translation, model 1 (velocity = "
        f"integrated acceleration), q = {q:.2g} (NIS = 2)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_p_diagonals(
    t, P_diag, pv_diag, growth_per_step, var_v_dare, q_form, position_noise_m, name
):
    """``ch03-observability``: the computed P diagonals of model 1 on a log–log axis.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Time of each step, s.
    P_diag, pv_diag : numpy.ndarray, shape (N, 4)
        Posterior variances with the velocity measured (the thesis), and with the position
        measured too (σ = ``position_noise_m``, m).
    growth_per_step : float
        The predicted growth of var(x) per step, m² (``qΔt³/12 + rΔt²`` for the continuous Q).
    var_v_dare : float
        var(vx) from the DARE, (m/s)².
    q_form : str
        Which Q (the legend of the prediction); ``name`` the run (title).
    """
    n = len(t)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    sel = np.unique(np.geomspace(1, n, 2000).astype(int)) - 1  # evenly spaced on the log axis
    ax.loglog(
        t[sel], P_diag[sel, 0], color="C0", lw=2, label="var(x), velocity measured (the thesis)"
    )
    predicted = "predicted: (qΔt³/12 + rΔt²)·k" if q_form == "continuous" else "predicted: rΔt²·k"
    ax.loglog(t[sel], growth_per_step * (sel + 1), color="k", ls="--", lw=1, label=predicted)
    ax.loglog(t[sel], P_diag[sel, 1], color="C1", lw=2, label="var(vx), velocity measured")
    ax.axhline(var_v_dare, color="C1", ls=":", lw=1, label="var(vx) from the DARE")
    label = f"var(x), position (σ = {100 * position_noise_m:g} cm) and velocity measured"
    ax.loglog(t[sel], pv_diag[sel, 0], color="C2", lw=1.5, label=label)
    label = "var(vx), position and velocity measured"
    ax.loglog(t[sel], pv_diag[sel, 1], color="C4", lw=1.5, ls="-.", label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("posterior variance [m² or (m/s)²]")
    ax.set_title(f"Computed P diagonals, model 1 over {n} steps ({name})", fontsize=10)
    ax.legend(fontsize=7.5, loc="upper left")
    fig.tight_layout()
    return fig


def plot_q_form(z, forms, truth_v, q_forms, q, run):
    """``ch03-q-form``: the first push and the gains with either Q and the same number q.

    ``z``: the velocity measurements (m/s); ``forms``: ``{q_form: (model, result)}``;
    ``q_forms``: the chapter's form and the other, in drawing order; ``q`` (m²/s³) and ``run``
    for the titles.
    """
    k = np.arange(1, len(z) + 1)
    window = (k >= 40) & (k <= 260)  # around the first push (t = 1–3 s)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax1.plot(k[window], 100 * z[window, 0], color="0.6", lw=2.5, label="measurement")
    for form, color in zip(q_forms, ("C0", "C3"), strict=True):
        estimate = 100 * forms[form][1].x[window, 1]
        ax1.plot(k[window], estimate, color=color, lw=1.2, label=f"estimate, q_form={form!r}")
    ax1.plot(k[window], 100 * truth_v[window, 0], color="k", ls="--", lw=1, label="truth")
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("x velocity [cm/s]")
    ax1.set_title(f"the first push, same q = {q:g}", fontsize=10)
    ax1.legend(fontsize=7.5)
    for form, color in zip(q_forms, ("C0", "C3"), strict=True):
        ax2.plot(k, forms[form][1].K[:, 1, 0], color=color, label=f"velocity gain, {form}")
    ax2.set_xscale("log")
    ax2.set_xlabel("iteration (log scale)")
    ax2.set_ylabel("velocity gain")
    ax2.set_title("gains", fontsize=10)
    ax2.legend(fontsize=8)
    fig.suptitle(
        f"{run}: the printed (continuous) Q and the named (discrete) Q with the same number q"
    )
    fig.tight_layout()
    return fig


def plot_tuning(sweep, qvv_over_r, n_monte_carlo, run):
    """``ch03-tuning``: the NIS and the velocity error against Q_vv/R.

    ``sweep``: from :func:`~imulib.chapters.kalman_cv.nis_sweep`.

    ``qvv_over_r``: the NIS-accepted q's Q_vv/R (dotted line); ``n_monte_carlo`` and ``run``
    for the titles.
    """
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True)
    columns = (
        ("model", f"(a) {n_monte_carlo} records from the model itself"),
        ("moving", f"(b) {run}, integrated acceleration"),
    )
    x = sweep["Qvv/R"]
    for col, (data, label) in enumerate(columns):
        ax = axes[0, col]
        lower, upper = sweep[f"NIS {data} lower"], sweep[f"NIS {data} upper"]
        ax.fill_between(x, lower, upper, color="C2", alpha=0.5, lw=0)
        for bound in ("lower", "upper"):  # the band is narrow on a log axis: draw its edges too
            band = f"95 % χ² bounds [{lower.iloc[0]:.2f}, {upper.iloc[0]:.2f}]"
            ax.plot(
                x,
                sweep[f"NIS {data} {bound}"],
                color="C2",
                lw=2,
                label=band if bound == "lower" else None,
            )
        nis = sweep[f"NIS {data}" if data == "moving" else "NIS model data"]
        ax.loglog(x, nis, "o-", color="C0", label="time-averaged NIS")
        ax.axhline(2, color="k", lw=0.6)
        ax.set_title(label, fontsize=10)
        ax.set_ylabel("NIS (m = 2 expected)")
        ax.legend(fontsize=8)
        ax = axes[1, col]
        rms = sweep[f"RMS v {data} [mm/s]"]
        ax.semilogx(x, rms, "o-", color="C3", label="RMS(v̂ − truth)")
        if data == "moving":
            meas = sweep["RMS v meas moving [mm/s]"]
            ax.semilogx(x, meas, color="0.5", ls="--", label="RMS(measurement − truth)")
        ax.set_ylabel("velocity error [mm/s]")
        top = max(rms.max(), sweep["RMS v meas moving [mm/s]"].max() if data == "moving" else 0)
        ax.set_ylim(0, 1.15 * top)
        ax.set_xlabel("Q_vv / R = qΔt / r")
        ax.legend(fontsize=8, loc="upper right" if data == "model" else "lower right")
        for row in (0, 1):
            axes[row, col].axvline(qvv_over_r, color="0.4", ls=":", lw=1)
            axes[row, col].axvspan(x.min(), 1, color="0.93", zorder=0)
    axes[1, 0].text(0.03, 0.45, "R > Q", transform=axes[1, 0].transAxes, fontsize=9)
    axes[1, 0].text(0.85, 0.45, "Q > R", transform=axes[1, 0].transAxes, fontsize=9)
    fig.suptitle("Sweeping q at fixed r (dotted: the NIS-accepted q of the figures); shaded: R > Q")
    fig.tight_layout()
    return fig


def plot_nees(tests, n_monte_carlo, seed):
    """``ch03-nees``: the mean NEES per step of each filter, and its 95 % bounds.

    ``tests``: from :func:`~imulib.chapters.kalman_cv.nees_table`.
    """
    fig, ax = plt.subplots(figsize=(7, 4.3))
    for (label, test), color in zip(tests.items(), ("C0", "C1", "C3", "C4"), strict=False):
        ax.semilogy(np.arange(1, len(test.mean) + 1), test.mean, color=color, lw=1.2, label=label)
    bounds = f"95 % bounds [{test.lower:.2f}, {test.upper:.2f}]"
    ax.axhspan(test.lower, test.upper, color="C2", alpha=0.3, label=bounds)
    ax.axhline(test.dof, color="k", lw=0.6)
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"mean NEES over {n_monte_carlo} runs (n = 4 expected)")
    ax.set_title(
        f"NEES of model 1 on {n_monte_carlo} records drawn from its own model (seed {seed})",
        fontsize=10,
    )
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    return fig


def plot_real_still(t, chains, dt_s, start_s, dataset, q):
    """``ch03-real-still``: |velocity| of a still real record, integrated and filtered.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Time since ``start_s``, s.
    chains : dict
        ``{"raw": chain, "lead-in mean removed": chain}``
        (:func:`~imulib.chapters.kalman_cv.cv_chain`).
    dt_s : float
        The record's nominal step, s (the log axes start at the first sample, ``t + dt_s``).
    dataset : str
        The data set (title); ``q`` the filters' q, m²/s³.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    t_plot = t + dt_s  # log axes start at the first sample
    for col, axis in enumerate(("y", "z")):
        ax = axes[col]
        sigma = chains["raw"]["result"].std[:, 2 * col + 1]  # the same for both: P ignores the data
        ax.fill_between(
            t_plot, 1e-7, sigma, color="0.8", lw=0, label="below the filter's σ (inside ±σ)"
        )
        ax.loglog(t_plot, sigma, color="k", lw=1, label="σ from P")
        for (label, chain), color in zip(chains.items(), ("C3", "C0"), strict=True):
            grey = "0.6" if color == "C3" else "0.75"
            ax.loglog(t_plot, np.abs(chain["v"][:, col]), color=grey, lw=2.5)
            estimate = np.maximum(np.abs(chain["result"].x[:, 2 * col + 1]), 1e-7)
            label = f"|CV estimate|, {label} (grey: |measurement|)"
            ax.loglog(t_plot, estimate, color=color, lw=1, label=label)
        ax.set_ylim(1e-5, 20)
        ax.set_title(f"{axis} axis (horizontal; truth: at rest)", fontsize=10)
        ax.set_xlabel(f"time since {start_s:g} s [s]")
    axes[0].set_ylabel("|velocity| [m/s]")
    axes[0].legend(fontsize=7.5, loc="upper left")
    fig.suptitle(
        f"{dataset} (real), still: integrated horizontal acceleration and the CV filter "
        f"(q = {q:.2g})"
    )
    fig.tight_layout()
    return fig


def plot_knob(t, chain, title, truth_v=None):
    """The "Try it" figure: the x velocity estimate over the integrated measurement (mm/s).

    ``truth_v``: the true x velocity (m/s), drawn dashed and its RMS error appended to the
    ``title``. Shown, not saved.
    """
    res = chain["result"]
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ax.plot(t, res.x[:, 1] * 1e3, lw=2.5, alpha=0.7, label="estimate")
    # On top: visible where the estimate follows it.
    ax.plot(t, chain["v"][:, 0] * 1e3, color="0.25", lw=0.7, label="integrated measurement")
    if truth_v is not None:
        ax.plot(t, truth_v * 1e3, "k--", lw=1, label="truth")
        title += f", RMS error {np.sqrt(np.mean((res.x[:, 1] - truth_v) ** 2)) * 1e3:.2f} mm/s"
    ax.set_xlabel("time [s]")
    ax.set_ylabel("velocity X [mm/s]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    plt.show()
