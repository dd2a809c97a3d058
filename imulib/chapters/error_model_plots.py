"""Chapter 2's figures: thesis Fig. 3.3 and one ``ch02-*`` figure per error type and record.

One function per figure: it draws what the chapter's cells simulated or measured and returns
the figure, laid out; the cell saves it under its name (:func:`imulib.plotting.save_figure`,
so that the figure map finds it). Inputs in SI (m/s², rad/s, s) unless a parameter says
otherwise; the axes show mg, µg, g, °/s or LSB.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..units import MICRO_G as UG
from ..units import MILLI_G as MG
from ..units import MILLIRAD, PPM
from ..units import STANDARD_GRAVITY_MPS2 as g0

__all__ = [
    "plot_bias",
    "plot_bias_instability",
    "plot_drift",
    "plot_g_sensitivity",
    "plot_kalman_bias",
    "plot_misalignment",
    "plot_moving_standin",
    "plot_quantization_saturation",
    "plot_random_noise",
    "plot_real_calibration",
    "plot_scale_factor",
    "plot_scale_factor_line",
    "plot_scale_instability",
    "plot_static_record",
]


def plot_scale_factor_line(ramp_g, output_g, scale_factor, stand_in_scale_factors):
    """Thesis Fig. 3.3: output against input with a scale-factor error S (slope 1 + S).

    Parameters
    ----------
    ramp_g, output_g : numpy.ndarray
        Simulated input and output of the x axis, g.
    scale_factor : float
        The exaggerated S of the demonstration (0.10 is 10 %).
    stand_in_scale_factors : array_like, shape (3,)
        The stand-in's S per axis (right panel: the error S·a in mg).
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.5, 4.2))
    line_g = np.array([-1.6, 1.6])
    ax1.plot(line_g, line_g, color="k", lw=1.5, label="ideal: output = input")
    label = f"S = {scale_factor:+.0%}: output = (1 + S)·input"
    ax1.plot(line_g, (1 + scale_factor) * line_g, color="C3", lw=1.5, label=label)
    label = f"S = {-scale_factor:+.0%}"
    ax1.plot(line_g, (1 - scale_factor) * line_g, color="C0", lw=1.2, ls="--", label=label)
    label = "simulated samples (S > 0)"
    ax1.plot(ramp_g, output_g, "o", ms=3, color="C3", alpha=0.7, label=label)
    x_mark = 1.3  # where the error S·a is marked, g
    ax1.vlines(x_mark, x_mark, (1 + scale_factor) * x_mark, color="0.2", lw=2.5, zorder=5)
    ax1.annotate(
        "error S·a:\ngrows with the input",
        xy=(x_mark, (1 + scale_factor / 2) * x_mark),
        xytext=(0.55, -0.9),
        fontsize=8,
        color="0.2",
        arrowprops=dict(arrowstyle="->", color="0.2"),
    )
    ax1.set_xlabel("input (true acceleration) [g]")
    ax1.set_ylabel("sensor output [g]")
    ax1.set_title("output vs input: the slope is 1 + S")
    ax1.legend(loc="upper left", fontsize=8)
    in_g = np.linspace(-2, 2, 5)
    for i, axis in enumerate("xyz"):
        s_i = stand_in_scale_factors[i]
        ax2.plot(in_g, s_i * in_g * 1e3, color=f"C{i}", label=f"{axis}: S = {s_i:+.1%}")
    ax2.set_xlabel("input [g]")
    ax2.set_ylabel("error S·a [mg]")
    ax2.set_title("the stand-in's scale-factor errors")
    ax2.legend(fontsize=8)
    fig.suptitle("Fig. 3.3 — Scale-factor error (Orantı katsayısı hatası)")
    fig.tight_layout()
    return fig


def plot_bias(t, a_true, output, b_x):
    """``ch02-bias``: a 0.1 g sine read with a bias (x axis; time and output against input).

    ``a_true``, ``output``: the x acceleration and its reading, m/s²; ``b_x`` the bias, m/s².
    """
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(9.5, 3.8), gridspec_kw=dict(width_ratios=(1.6, 1))
    )
    ax1.plot(t, output / MG, color="C3", lw=0.6, label="sensor output")
    ax1.plot(t, a_true / MG, color="k", lw=1.2, label="true acceleration")
    ax1.axhline(b_x / MG, color="C3", ls="--", lw=1, label=f"b_x = {b_x / MG:+.0f} mg")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("a_x [mg]")
    ax1.set_ylim(-130, 200)
    ax1.legend(loc="upper center", fontsize=8, ncol=3)
    ax1.set_title("a 0.1 g sine, read with a +30 mg bias")
    ax2.plot(a_true[::10] / MG, output[::10] / MG, ".", ms=3, color="C3", label="output")
    ax2.plot([-100, 100], [-100, 100], color="k", label="ideal")
    ax2.plot([-100, 100], np.array([-100, 100]) + b_x / MG, color="C3", ls="--", label="input + b")
    ax2.set_xlabel("input [mg]")
    ax2.set_ylabel("output [mg]")
    ax2.set_title("output vs input: a parallel shift")
    ax2.legend(fontsize=8)
    fig.suptitle("Bias (sabit kayma hatası)")
    fig.tight_layout()
    return fig


def plot_scale_factor(t, a_true, output, scale_factor):
    """``ch02-scale-factor``: a 1 g sine read with a scale-factor error; the error is S·a.

    ``a_true``, ``output``: the x acceleration and its reading, m/s²; ``scale_factor`` S.
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5), sharex=True)
    label = f"output, S = {scale_factor:+.0%}"
    ax1.plot(t, output / g0, color="C3", lw=0.8, label=label)
    ax1.plot(t, a_true / g0, color="k", lw=1.2, label="true acceleration")
    ax1.set_ylabel("a_x [g]")
    ax1.set_ylim(-1.3, 1.75)
    ax1.legend(loc="upper center", fontsize=8, ncol=2)
    ax2.plot(t, (output - a_true) / MG, color="C3", lw=0.6, label="output − input")
    ax2.plot(t, scale_factor * a_true / MG, color="k", lw=1.0, ls="--", label="S·a")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("error [mg]")
    ax2.set_ylim(-1.3 * scale_factor * 1e3, 1.75 * scale_factor * 1e3)
    ax2.legend(loc="upper center", fontsize=8, ncol=2)
    fig.suptitle("Scale-factor error (orantı katsayısı hatası): the error follows the signal")
    fig.tight_layout()
    return fig


def plot_misalignment(t, a_true, output, misalignment_rad, misalignment_mrad):
    """``ch02-misalignment``: an x input leaks into y and z by the misalignments M_yx, M_zx.

    ``a_true``: the x acceleration, m/s²; ``output`` (N, 3) the readings, m/s²;
    ``misalignment_rad`` the model's 3×3 misalignment matrix; ``misalignment_mrad`` the
    demonstration's size (the axis limits).
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5), sharex=True)
    ax1.plot(t, output[:, 0] / g0, color="C0", lw=2.5, alpha=0.6, label="output x")
    ax1.plot(t, a_true / g0, color="k", lw=1, label="true a_x (the only input)")
    ax1.set_ylabel("a_x [g]")
    ax1.set_ylim(-1.3, 1.75)
    ax1.legend(loc="upper center", fontsize=8, ncol=2)
    for i, axis in ((1, "y"), (2, "z")):
        m_ij = misalignment_rad[i][0]
        label = f"output {axis} (M_{axis}x = {m_ij / MILLIRAD:+.0f} mrad)"
        ax2.plot(t, output[:, i] / MG, color=f"C{i}", lw=0.6, label=label)
        ax2.plot(t, m_ij * a_true / MG, color="k", lw=1)
    ax2.plot([], [], color="k", lw=1, label="M·a_x")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("a_y, a_z [mg]")
    ax2.set_ylim(-1.6 * misalignment_mrad, 2.4 * misalignment_mrad)
    ax2.legend(loc="upper center", fontsize=8, ncol=3)
    fig.suptitle("Misalignment (eksenel kaçıklık hatası): the x input leaks into y and z")
    fig.tight_layout()
    return fig


def plot_bias_instability(
    t, realisations, sigma, corr_time_s, taus_s, spread, tau_grid, theory_white, theory_gm
):
    """``ch02-bias-instability``: Gauss–Markov bias realisations, and averaging a sensor at rest.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Time, s.
    realisations : numpy.ndarray, shape (N, runs)
        Gauss–Markov bias draws, m/s² (σ = ``sigma``, correlation time ``corr_time_s``, s).
    taus_s : numpy.ndarray
        Averaging times, s.
    spread : dict
        ``{label: std of τ-averages}`` (m/s², :func:`~imulib.chapters.error_model.std_of_averages`).
    tau_grid, theory_white, theory_gm : numpy.ndarray
        The theory curves: N/√τ and the Gauss–Markov term, m/s².
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.9))
    for j in range(realisations.shape[1]):
        ax1.plot(t, realisations[:, j] / UG, lw=0.8)
    ax1.axhspan(-sigma / UG, sigma / UG, color="0.85", zorder=0, label="±σ")
    ax1.axhline(0, color="k", lw=0.6)
    y_arrow = -2.8 * sigma / UG
    ax1.annotate(
        "", xy=(corr_time_s, y_arrow), xytext=(0, y_arrow), arrowprops=dict(arrowstyle="<->")
    )
    ax1.text(corr_time_s / 2, -2.6 * sigma / UG, "T_c", ha="center")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("δb [µg]")
    ax1.set_ylim(-3.2 * sigma / UG, 3.2 * sigma / UG)
    title = (
        f"{realisations.shape[1]} realisations, σ = {sigma / UG:.0f} µg, T_c = {corr_time_s:.0f} s"
    )
    ax1.set_title(title)
    ax1.legend(loc="upper right", fontsize=8)
    for (label, values), (marker, colour) in zip(
        spread.items(), (("o", "C0"), ("s", "C3")), strict=True
    ):
        ax2.loglog(taus_s, values / UG, marker, color=colour, ms=5, label=label)
    ax2.loglog(tau_grid, theory_white / UG, color="C0", lw=1, label="theory: N/√τ")
    both = np.hypot(theory_white, theory_gm) / UG
    ax2.loglog(tau_grid, both, color="C3", lw=1, label="theory: white + GM")
    ax2.loglog(tau_grid, theory_gm / UG, color="C3", lw=0.8, ls=":", label="GM alone")
    ax2.set_xlabel("averaging time τ [s]")
    ax2.set_ylabel("std of τ-averages of a_z [µg]")
    ax2.set_title("a sensor at rest: averaging longer")
    ax2.legend(fontsize=7, loc="lower left")
    fig.suptitle("Bias instability (sabit kayma kararsızlığı) as a Gauss–Markov process")
    fig.tight_layout()
    return fig


def plot_scale_instability(t, delta_s, sigma_s, error):
    """``ch02-scale-instability``: a wandering scale factor δS and the error it gives on 1 g.

    ``delta_s``: δS(t) (1); ``sigma_s`` its σ; ``error``: output − input on a 1 g sine, m/s².
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5), sharex=True)
    ax1.plot(t, delta_s / PPM, color="C4")
    ax1.axhspan(-sigma_s / PPM, sigma_s / PPM, color="0.88", zorder=0, label="±σ")
    ax1.set_ylabel("δS [ppm]")
    ax1.legend(loc="upper right", fontsize=8)
    band = np.abs(delta_s) * g0 / UG
    ax2.fill_between(t, -band, band, color="0.85", label="±|δS|·1 g")
    ax2.plot(t, error / UG, color="C4", lw=0.6, label="output − input (1 g sine)")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("error [µg]")
    ax2.legend(loc="upper right", fontsize=8, ncol=2)
    fig.suptitle("Scale-factor instability (orantı katsayısı kararsızlığı): a wandering gain")
    fig.tight_layout()
    return fig


def plot_random_noise(t5, w5, means_1s, sigma_sample, noise_density, rate_hz, t_vrw, v_runs):
    """``ch02-random-noise``: white noise (samples, 1 s means, ±N√f_s) and its random walk.

    Parameters
    ----------
    t5, w5 : numpy.ndarray
        5 s of white noise, s and m/s²; ``means_1s`` its 1 s means.
    sigma_sample : float
        σ = N·√f_s per sample, m/s² (eq. 3.6); ``noise_density`` N, m/s²/√Hz; ``rate_hz`` f_s.
    t_vrw, v_runs : numpy.ndarray
        Time (s) and integrated runs (m/s), shape (N, runs): the velocity random walk, N·√t.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.9))
    ax1.plot(t5, w5 / MG, color="C0", lw=0.6, label=f"samples at {rate_hz:g} Hz")
    steps = np.r_[means_1s, means_1s[-1]] / MG
    ax1.step(
        np.arange(means_1s.size + 1), steps, where="post", color="C3", lw=1.5, label="1 s averages"
    )
    for s, ls in ((sigma_sample, "--"), (noise_density, ":")):
        ax1.axhline(s / MG, color="k", ls=ls, lw=0.9)
        ax1.axhline(-s / MG, color="k", ls=ls, lw=0.9)
    ax1.plot([], [], "k--", lw=0.9, label=f"±N√f_s = ±{sigma_sample / MG:.2f} mg")
    ax1.plot([], [], "k:", lw=0.9, label=f"±N = ±{noise_density / MG:.2f} mg")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("white noise [mg]")
    ax1.set_title(f"N = {noise_density / UG:.0f} µg/√Hz")
    ax1.set_ylim(-6, 8)
    ax1.legend(loc="upper center", fontsize=7, ncol=2)
    ax2.plot(t_vrw, v_runs[:, :20] * 1e3, lw=0.5, color="0.6")
    label = f"spread of {v_runs.shape[1]} runs (±1 std)"
    ax2.plot(t_vrw, v_runs.std(axis=1) * 1e3, color="C3", lw=1.5, label=label)
    ax2.plot(t_vrw, -v_runs.std(axis=1) * 1e3, color="C3", lw=1.5)
    ax2.plot(t_vrw, noise_density * np.sqrt(t_vrw) * 1e3, "k--", lw=1, label="±N√t")
    ax2.plot(t_vrw, -noise_density * np.sqrt(t_vrw) * 1e3, "k--", lw=1)
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("velocity error [mm/s]")
    ax2.set_title("integrated: velocity random walk (20 runs drawn)")
    ax2.legend(loc="lower left", fontsize=8)
    fig.suptitle(
        "Random noise (rasgele gürültü): white acceleration noise and velocity random walk"
    )
    fig.tight_layout()
    return fig


def plot_quantization_saturation(ramp, sat, lsb):
    """``ch02-quantization-saturation``: the ADC's rounding and clipping.

    Parameters
    ----------
    ramp : dict
        ``input``, ``analogue``, ``decoded``: a ramp over a few LSB through a noise-free ADC
        (m/s²); ``error_lsb``: rounding errors of a noisy record, LSB.
    sat : dict
        ``t`` (s), ``input``, ``decoded`` (m/s²) and ``saturated`` (bool) of a 2.5 g sine read
        at ±2 g full scale.
    lsb : float
        1 LSB, m/s².
    """
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.7))
    x = ramp["input"] / lsb
    axes[0].plot(x, ramp["analogue"] / lsb, color="k", lw=1, label="analogue output")
    label = "counts × LSB"
    axes[0].step(x, ramp["decoded"] / lsb, where="mid", color="C0", lw=1.3, label=label)
    axes[0].set_xlabel("input [LSB]")
    axes[0].set_ylabel("output [LSB]")
    axes[0].set_title(f"quantization (1 LSB = {lsb / MG:.3f} mg)")
    axes[0].legend(fontsize=8)
    err = ramp["error_lsb"]
    bins = np.linspace(-0.6, 0.6, 25)
    axes[1].hist(err, bins=bins, density=True, color="C0", alpha=0.7, label="rounding error")
    axes[1].plot([-0.5, -0.5, 0.5, 0.5], [0, 1, 1, 0], color="k", lw=1, label="uniform ±½ LSB")
    axes[1].set_xlabel("quantization error [LSB]")
    axes[1].set_ylabel("probability density [1/LSB]")
    axes[1].set_title(f"with white noise: std {err.std():.3f} LSB")
    axes[1].legend(fontsize=8, loc="lower center")
    t, clipped = sat["t"], sat["saturated"]
    axes[2].plot(t, sat["input"] / g0, color="k", lw=1, label="true input")
    axes[2].plot(t, sat["decoded"] / g0, color="C3", lw=1.2, label="sensor output")
    label = "clipped samples"
    axes[2].plot(t[clipped], sat["decoded"][clipped] / g0, "o", ms=2.5, color="C3", label=label)
    axes[2].set_xlabel("time [s]")
    axes[2].set_ylabel("a_x [g]")
    axes[2].set_title("saturation at ±2 g full scale")
    axes[2].set_ylim(-2.8, 4.2)
    axes[2].legend(fontsize=7, loc="upper center", ncol=2)
    fig.suptitle("Quantization and saturation: the ADC's errors")
    fig.tight_layout()
    return fig


def plot_g_sensitivity(t, gz_dps, gz_1s, b_z, d_dps_per_g):
    """``ch02-g-sensitivity``: a gyro at rest turned over after 30 s: its bias moves by 2·D·g.

    ``gz_dps``: the z rate, °/s (``gz_1s`` its 1 s means); ``b_z`` the bias, °/s; ``d_dps_per_g``
    the g-sensitivity D, °/s per g (thesis eq. 3.5).
    """
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    ax.plot(t, gz_dps, color="0.7", lw=0.5, label="samples")
    ax.plot(np.arange(gz_1s.size) + 0.5, gz_1s, "o-", ms=3, color="C2", label="1 s averages")
    for sign, lo, hi in ((+1, 0, 30), (-1, 30, 60)):
        ax.hlines(b_z + sign * d_dps_per_g, lo, hi, color="k", ls="--", lw=1)
    ax.plot([], [], "k--", lw=1, label=f"b_z ± D·g (D = {d_dps_per_g:g} °/s per g)")
    ax.axvline(30, color="0.3", lw=0.8)
    ax.text(15, 0.98, "z up", transform=ax.get_xaxis_transform(), ha="center", va="top")
    ax.text(45, 0.98, "z down", transform=ax.get_xaxis_transform(), ha="center", va="top")
    ax.set_ylim(b_z - 0.75, b_z + 0.45)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ω_z output [°/s] (true rate 0)")
    ax.legend(loc="lower left", fontsize=8, ncol=3)
    ax.set_title("Gyro g-sensitivity (eq. 3.5): turning a gyro over changes its bias")
    fig.tight_layout()
    return fig


def plot_static_record(head, z, lsb, rate_hz, minutes, source):
    """``ch02-static-standin``: the first minutes of a static record, and a_z in 1-LSB bins.

    Parameters
    ----------
    head : pandas.DataFrame
        The first ``minutes`` of the record (``t_s``, ``a*_mps2``).
    z : numpy.ndarray
        All of a_z, m/s²; ``lsb`` 1 LSB, m/s²; ``rate_hz`` the record's rate.
    source : str
        The record's name (title).
    """
    fig, axes = plt.subplot_mosaic(
        [["x", "h"], ["y", "h"], ["z", "h"]],
        figsize=(10.5, 6),
        gridspec_kw=dict(width_ratios=(1.7, 1)),
    )
    per_second = max(int(round(rate_hz)), 1)
    for i, axis in enumerate("xyz"):
        ax = axes[axis]
        values = head[f"a{axis}_mps2"].to_numpy() / MG
        ax.plot(head["t_s"], values, color=f"C{i}", lw=0.3, alpha=0.6, label="samples")
        n_sec = values.size // per_second
        means = values[: n_sec * per_second].reshape(n_sec, per_second).mean(axis=1)
        ax.plot(np.arange(n_sec) + 0.5, means, color="k", lw=1, label="1 s averages")
        ax.set_ylabel(f"a_{axis} [mg]")
    axes["x"].legend(loc="upper right", fontsize=8, ncol=2)
    axes["z"].set_xlabel("time [s]")
    axes["x"].set_title(f"first {minutes:g} min")
    z_counts = np.rint(z / lsb).astype(np.int64)
    edges = np.arange(z_counts.min(), z_counts.max() + 2) - 0.5
    axes["h"].hist(z_counts, bins=edges, color="C2", alpha=0.75, label="a_z, 1-LSB bins")
    centre, spread = z_counts.mean(), z_counts.std()
    grid = np.linspace(edges[0], edges[-1], 400)
    gauss = z.size * np.exp(-0.5 * ((grid - centre) / spread) ** 2) / (spread * np.sqrt(2 * np.pi))
    axes["h"].plot(grid, gauss, color="k", lw=1, label="Gaussian, same mean and σ")
    axes["h"].set_xlim(centre - 5 * spread, centre + 5 * spread)
    axes["h"].set_xlabel(f"a_z [counts] (1 LSB = {lsb / MG:.3f} mg)")
    axes["h"].set_ylabel("samples per LSB")
    axes["h"].set_title(f"all {z.size:,} samples, σ = {spread:.1f} LSB")
    axes["h"].legend(fontsize=8, loc="upper left")
    fig.suptitle(f"The static record at rest: {source}")
    fig.tight_layout()
    return fig


def plot_moving_standin(t, a_meas, a_known, truth, rate_hz, name):
    """``ch02-moving-standin``: the moving stand-in's x and y output, and with T⁻¹(ã − b).

    ``a_meas``, ``a_known``: (N, 3) the output and the output with the known deterministic
    errors removed, m/s²; ``truth``: the stand-in's truth (``ax_mps2``, ``ay_mps2``).
    """
    fig, axes = plt.subplots(2, 2, figsize=(10, 5.6), sharex=True)
    for j, axis in enumerate("xy"):
        true_mg = truth[f"a{axis}_mps2"] / MG
        axes[0, j].plot(t, a_meas[:, j] / MG, color=f"C{j}", lw=0.5, label="sensor output")
        axes[0, j].plot(t, true_mg, color="k", lw=1.2, label="true acceleration")
        axes[0, j].set_title(f"{axis} axis")
        smooth = pd.Series(a_known[:, j]).rolling(int(rate_hz), center=True).mean()
        label = "T⁻¹(ã − b), samples"
        axes[1, j].plot(t, a_known[:, j] / MG, color=f"C{j}", lw=0.4, alpha=0.5, label=label)
        axes[1, j].plot(t, smooth / MG, color=f"C{j}", lw=1.5, label="1 s moving average")
        axes[1, j].plot(t, true_mg, color="k", lw=1.2, label="true acceleration")
        axes[1, j].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("output [mg]")
    axes[1, 0].set_ylabel("deterministic errors removed [mg]")
    axes[0, 0].legend(fontsize=8, loc="center right")
    axes[1, 0].legend(fontsize=7, loc="lower right", ncol=2)
    fig.suptitle(f"{name}: the pushes are 2 mg, the deterministic errors tens of mg")
    fig.tight_layout()
    return fig


def plot_drift(t, raw, cal, b_eff, sigma_p_white, sigma_p_bias):
    """``ch02-drift``: a biased accelerometer at rest, integrated, before and after calibration.

    ``raw``, ``cal``: ``(v, p)`` integrated from the raw and the calibrated x axis (m/s, m);
    ``b_eff`` the raw mean, m/s² (b·t²/2); ``sigma_p_white`` (N·t^1.5/√3) and ``sigma_p_bias``
    (the bias's standard error · t²/2), m.
    """
    (v_raw, p_raw), (v_cal, p_cal) = raw, cal
    fig, axes = plt.subplots(1, 3, figsize=(11.5, 3.8))
    axes[0].plot(t, v_raw, color="C3", label="raw")
    axes[0].plot(t, v_cal, color="C0", label="calibrated")
    axes[0].set_ylabel("velocity [m/s]")
    axes[1].plot(t, p_raw, color="C3", label="raw")
    axes[1].plot(t, p_cal, color="C0", label="calibrated")
    axes[1].set_ylabel("position [m]")
    axes[2].loglog(t, np.abs(p_raw), color="C3", label="|raw|")
    axes[2].loglog(t, np.abs(p_cal), color="C0", label="|calibrated|")
    label = f"b·t²/2, b = {b_eff / MG:.1f} mg"
    axes[2].loglog(t, abs(b_eff) * t**2 / 2, "k--", lw=1, label=label)
    axes[2].loglog(t, sigma_p_white, "k:", lw=1, label="white noise: N·t^1.5/√3")
    axes[2].loglog(t, sigma_p_bias, "k-.", lw=1, label="bias standard error · t²/2")
    axes[2].set_xlim(t[1], None)  # log axis: from the first step (t = 0 is the origin)
    axes[2].set_ylim(1e-6, None)
    axes[2].set_ylabel("|position| [m]")
    axes[2].legend(fontsize=7, loc="upper left")
    for ax in axes:
        ax.set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.suptitle(
        "A biased accelerometer at rest, integrated: drift ∝ t (velocity) and t² (position), "
        "before and after calibration"
    )
    fig.tight_layout()
    return fig


def plot_kalman_bias(t, measured, kf_raw, kf_cal, b_eff):
    """``ch02-kalman-bias``: the Wiener-model filter at rest: the bias passes straight through.

    ``measured``: the raw x axis, m/s²; ``kf_raw``, ``kf_cal``: the filter's results
    (state ``[p, v, a]``) on the raw and the calibrated axis; ``b_eff`` the raw mean, m/s².
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax1.plot(t, measured / MG, color="0.8", lw=0.4, label="raw measurement")
    ax1.plot(t, kf_raw.x[:, 2] / MG, color="C3", lw=1.5, label="Kalman estimate, raw")
    ax1.plot(t, kf_cal.x[:, 2] / MG, color="C0", lw=1.5, label="Kalman estimate, calibrated")
    ax1.axhline(b_eff / MG, color="k", ls="--", lw=1, label="bias b (mean of raw)")
    ax1.axhline(0, color="k", lw=0.6)
    ax1.set_ylim(-5, b_eff / MG + 8)
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("acceleration [mg]")
    ax1.legend(fontsize=7, loc="center right")
    ax1.set_title("acceleration estimate (true value: 0)")
    ax2.plot(t, kf_raw.x[:, 1], color="C3", lw=1.5, label="Kalman velocity, raw")
    ax2.plot(t, kf_cal.x[:, 1], color="C0", lw=1.5, label="Kalman velocity, calibrated")
    ax2.plot(t, b_eff * t, "k--", lw=1, label="b·t")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("velocity [m/s]")
    ax2.legend(fontsize=8)
    ax2.set_title("velocity estimate (true value: 0)")
    fig.suptitle(
        "Wiener-model Kalman filter on a biased accelerometer at rest: "
        "the bias passes straight through"
    )
    fig.tight_layout()
    return fig


def plot_real_calibration(real, windows, b_x, s_x):
    """``ch02-real-calibration``: a real x axis up, then down; its two means give b_x and S_x.

    ``windows``: ``[((lo_s, hi_s), f, name), …]``, the still windows and their mean a_x (m/s²);
    ``b_x`` (m/s²) and ``s_x`` (1) for the labels.
    """
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    ax.plot(real["t_s"], real["ax_mps2"] / g0, color="C0", lw=0.8, label="a_x (real)")
    for (lo, hi), f, name in windows:
        ax.axvspan(lo, hi, color="0.9", zorder=0)
        ax.hlines(f / g0, lo, hi, color="C3", lw=2)
        y = f / g0 + (0.12 if f > 0 else -0.12)
        ax.text((lo + hi) / 2, y, f"{name} = {f / g0:+.4f} g", ha="center", va="center", fontsize=9)
    label = f"b_x = (f₊ + f₋)/2 = {b_x / MG:+.1f} mg"
    ax.axhline(b_x / g0, color="C3", ls="--", lw=1, label=label)
    ax.set_ylim(-1.35, 1.35)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("a_x [g]")
    ax.legend(loc="center left", fontsize=8)
    title = f"x up, then x down: b_x = {b_x / MG:+.1f} mg, S_x = {s_x:+.2%} (shaded: still windows)"
    ax.set_title(title)
    fig.tight_layout()
    return fig
