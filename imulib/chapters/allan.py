"""Chapter 5 (thesis §4.2, Figs. 4.3–4.5): the Allan variance of the static records.

The chapter's plumbing, so that its cells keep eqs. 4.32–4.33 written out, the parameters and
one call per figure: the stand-in's closed-form σ(τ) (:func:`standin_model_adev`), the tables
(:func:`estimator_table`, :func:`terms_table`, :func:`last_octaves_table`,
:func:`held_samples_table`, :func:`decimation_table`, :func:`minimum_table`) and the figures
(:func:`plot_clusters`, :func:`plot_terms`, :func:`plot_adev`, :func:`plot_galaxy`,
:func:`plot_short_records`, :func:`plot_knob`), each returning its figure laid out for the cell
to save under its name. σ in the unit of the record (m/s² or rad/s); tables and axes in µg or
°/h.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .. import allan
from ..units import DEG_PER_H, MILLI_G
from ..units import MICRO_G as UG
from ..units import STANDARD_GRAVITY_MPS2 as g0

__all__ = [
    "DISPLAY_ACCEL",
    "decimation_table",
    "estimator_table",
    "held_samples_table",
    "last_octaves_table",
    "minimum_table",
    "plot_adev",
    "plot_clusters",
    "plot_galaxy",
    "plot_knob",
    "plot_short_records",
    "plot_terms",
    "pm",
    "small",
    "standin_model_adev",
    "terms_table",
]

#: Display units of the five IEEE terms of an accelerometer (thesis Fig. 4.4, IEEE Std 1293).
DISPLAY_ACCEL = {"Q": "µg·s", "N": "µg/√Hz", "B": "µg", "K": "µg/√s", "R": "µg/s"}


def small(d):
    """A relative difference for a table: ``"< 1e-12"`` (rounding) or one significant digit."""
    return "< 1e-12" if d < 1e-12 else f"{d:.0e}"


def pm(value, unc, scale=1.0):
    """``"value ± uncertainty"`` in units of ``scale`` (4 and 2 significant digits) or ``—``."""
    if not np.isfinite(value):
        return "—"
    return (
        f"{value / scale:.4g} ± {unc / scale:.2g}" if np.isfinite(unc) else f"{value / scale:.4g}"
    )


def standin_model_adev(tau_s, accel_model, axis, lsb_mps2, rate_hz):
    """σ(τ) of a stand-in's accelerometer error model, in closed form (its data card).

    Independent terms add in variance: white noise ``N²/τ``, rounding (white, ``LSB²/12`` per
    sample: ``LSB²/(12 f_s τ)``), the Gauss–Markov bias instability
    (:func:`imulib.allan.gauss_markov_adev`) and, on z, the scale-factor instability times
    the 1 g that the axis reads.

    Parameters
    ----------
    tau_s : array_like
        Averaging times, s.
    accel_model : imulib.error_model.AccelErrorModel
        The stand-in's model.
    axis : {"x", "y", "z"}
        The axis (z reads 1 g).
    lsb_mps2 : float
        One count, m/s².
    rate_hz : float
        Sample rate, Hz.

    Returns
    -------
    numpy.ndarray
        σ(τ), m/s².
    """
    model, i = accel_model, "xyz".index(axis)
    var = model.noise_density_mps2_per_rthz[i] ** 2 / tau_s
    var = var + (lsb_mps2**2 / 12) / (rate_hz * tau_s)  # rounding: white, LSB²/12 per sample
    bias = allan.gauss_markov_adev(tau_s, model.bias_instability_mps2[i], model.bias_corr_time_s[i])
    var = var + bias**2
    if axis == "z":  # the scale-factor instability multiplies the 1 g that the z axis reads
        sigma_scale = model.scale_instability[i] * g0
        var = var + allan.gauss_markov_adev(tau_s, sigma_scale, model.scale_corr_time_s[i]) ** 2
    return np.sqrt(var)


def estimator_table(nov, ov, by_hand_nov, by_hand_ov):
    """The hand-written estimators against imulib's, and the two estimators' intervals.

    Parameters
    ----------
    nov, ov : imulib.allan.AllanDeviation
        Non-overlapping and overlapping results at the same τ.
    by_hand_nov, by_hand_ov : array_like
        The chapter's eq. 4.32 and overlapping estimators at those τ (m/s²).

    Returns
    -------
    pandas.DataFrame
        Per τ: both pairs in µg with their relative difference (:func:`small`), the 68 %
        half-widths of the two estimators and how much narrower the overlapping one is.
    """
    rows = []
    for j, tau in enumerate(nov.tau_s):
        h_nov, h_ov = by_hand_nov[j], by_hand_ov[j]
        width_nov = (nov.hi[j] - nov.lo[j]) / nov.adev[j]
        width_ov = (ov.hi[j] - ov.lo[j]) / ov.adev[j]
        rows.append(
            {
                "τ [s]": tau,
                "eq. 4.32 by hand [µg]": round(h_nov / UG, 3),
                "adev_nonoverlapping [µg]": round(nov.adev[j] / UG, 3),
                "|rel. diff|": small(abs(h_nov / nov.adev[j] - 1)),
                "overlapping by hand [µg]": round(h_ov / UG, 3),
                "adev [µg]": round(ov.adev[j] / UG, 3),
                "|rel. diff| ": small(abs(h_ov / ov.adev[j] - 1)),
                "68 % half-width, non-ov. [%]": round(50 * width_nov, 1),
                "68 % half-width, overl. [%]": round(50 * width_ov, 1),
                "overlapping interval narrower by [%]": round(100 * (1 - width_ov / width_nov), 1),
            }
        )
    return pd.DataFrame(rows).set_index("τ [s]")


def terms_table(nt, display=DISPLAY_ACCEL, scale=UG):
    """The five noise terms (:func:`imulib.allan.noise_terms`) with their sources, for display.

    ``display``: the display unit of each term; ``scale``: the SI value of that unit's base
    (1 µg in m/s² for an accelerometer).
    """
    frame = nt.to_frame()

    def column(values, uncertainties, s=scale):
        return [pm(v, u, s) for v, u in zip(frame[values], frame[uncertainties], strict=True)]

    return pd.DataFrame(
        {
            "term": frame["name"],
            "SI unit": frame["unit"],
            "value (SI)": column("value", "uncertainty", 1.0),
            "unit": [display[s] for s in frame.index],
            "value": column("value", "uncertainty"),
            "source": frame["source"],
            "read-off": column("readoff", "readoff_uncertainty"),
            "fit": column("fit", "fit_uncertainty"),
            "points": frame["n_points"],
            "note": frame["note"],
        },
        index=frame.index,
    )


def last_octaves_table(res, n_samples, nov):
    """Per τ: clusters, σ with its 68 % interval, edf (also non-overlapping), noise type.

    ``res``: the overlapping result of a record of ``n_samples``; ``nov``: the non-overlapping
    one (its edf where its τ exist). The rule-of-thumb column is 1/√(2(N/m − 1)).
    """
    edf_nov = dict(zip(nov.m.tolist(), nov.edf, strict=True))
    lo_hi = zip(res.lo, res.hi, res.adev, strict=True)
    return pd.DataFrame(
        {
            "τ [s]": res.tau_s,
            "clusters N/m": np.round(n_samples / res.m, 1),
            "σ [µg]": np.round(res.adev / UG, 1),
            "68 % interval [µg]": [
                f"{lo / UG:.1f} – {hi / UG:.1f}" for lo, hi in zip(res.lo, res.hi, strict=True)
            ],
            "−/+ [%]": [
                f"−{100 * (1 - lo / s):.0f} / +{100 * (hi / s - 1):.0f}" for lo, hi, s in lo_hi
            ],
            "edf": np.round(res.edf, 1),
            "edf non-overlapping": [
                round(edf_nov[m], 1) if m in edf_nov else np.nan for m in res.m.tolist()
            ],
            "rule 1/√(2(N/m−1)) [%]": np.round(100 / np.sqrt(2 * (n_samples / res.m - 1)), 0),
            "noise type α": res.alpha,
            "α measured": res.alpha_measured,
        }
    ).set_index("τ [s]")


def held_samples_table(record, channels, rate_hz):
    """The data path's traces in a record: lag-1 autocorrelation and held (repeated) samples.

    A sample is held when it differs from the previous by less than 1e-4 m/s² (accelerometer
    columns ``a*``) or 1e-5 rad/s (gyro); per channel the share of held samples, the number of
    held stretches and their median and 90th-percentile length, s.
    """
    rows = []
    for c in channels:
        v = record[c].to_numpy()
        held = np.abs(np.diff(v)) < 1e-4 * (1 if c.startswith("a") else 0.1)
        edges = np.diff(np.concatenate(([0], held.astype(np.int8), [0])))
        runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
        rows.append(
            {
                "channel": c,
                "lag-1 autocorrelation": round(float(np.corrcoef(v[:-1], v[1:])[0, 1]), 3),
                "held samples [%]": round(100 * held.mean(), 1),
                "held stretches": runs.size,
                "median stretch [s]": round(float(np.median(runs)) / rate_hz, 1),
                "90th percentile [s]": round(float(np.percentile(runs, 90)) / rate_hz, 1),
            }
        )
    return pd.DataFrame(rows).set_index("channel")


def decimation_table(ways, reference, rate_hz, tau_s, real=None):
    """σ and local slopes of decimated copies of a record, against the record itself.

    Parameters
    ----------
    ways : dict
        ``{name: decimated record}`` at ``rate_hz``; 50 samples are cut at each end (filter
        start-up).
    reference : imulib.allan.AllanDeviation
        The undecimated record at ``tau_s``.
    real : array_like, optional
        A real record at ``rate_hz`` shown for comparison (its slopes only).

    Returns
    -------
    pandas.DataFrame
        Per way: σ(τ₀)/σ_ref(τ₀) and the slopes at the first four τ.
    """
    rows = []
    name = "10 Hz record (simulated)"
    for way, y in ways.items():
        r = allan.adev(y[50:-50], rate_hz, tau_s, unit="m/s^2")
        slopes = {
            f"slope at {t:g} s": round(s, 2) for t, s in zip(r.tau_s[:4], r.slope[:4], strict=True)
        }
        rows.append(
            {
                name: way,
                "σ(0.1 s) / σ_100 Hz(0.1 s)": round(r.adev[0] / reference.adev[0], 3),
                **slopes,
            }
        )
    if real is not None:
        r = allan.adev(real, rate_hz, tau_s, unit="m/s^2")
        slopes = {
            f"slope at {t:g} s": round(s, 2) for t, s in zip(r.tau_s[:4], r.slope[:4], strict=True)
        }
        rows.append({name: "Galaxy S5 a_z (real)", "σ(0.1 s) / σ_100 Hz(0.1 s)": np.nan, **slopes})
    return pd.DataFrame(rows).set_index(name)


def _scale(channel):
    return (UG, "µg") if channel.startswith("a") else (DEG_PER_H, "°/h")


def minimum_table(results, terms):
    """Per channel: the τ and σ of the curve's minimum, B = σ_min/0.664, edf and noise type there.

    ``results``: channel → :class:`~imulib.allan.AllanDeviation`; ``terms``: channel →
    :class:`~imulib.allan.NoiseTerms` (its B). Accelerometer channels in µg, gyro in °/h.
    """
    rows = []
    for c, r in results.items():
        b = terms[c]["B"]
        k = int(np.argmin(r.adev))
        scale, unit = _scale(c)
        longest = (
            f"{r.adev[-1] / scale:.0f} ({r.lo[-1] / scale:.0f}–{r.hi[-1] / scale:.0f}) {unit} "
            f"at {r.tau_s[-1]:.0f} s"
        )
        rows.append(
            {
                "channel": c,
                "τ of the minimum [s]": round(float(r.tau_s[k]), 1),
                "σ_min": f"{r.adev[k] / scale:.0f} {unit}",
                "B = σ_min/0.664": f"{b.value / scale:.0f} ± {b.uncertainty / scale:.0f} {unit}",
                "edf at the minimum": round(float(r.edf[k]), 1),
                "noise type there (α)": int(r.alpha[k]),
                "σ at the longest τ": longest,
            }
        )
    return pd.DataFrame(rows).set_index("channel")


def plot_clusters(x, rate_hz, cluster_taus_s, window_s, axis):
    """Thesis Fig. 4.3: the first ``window_s`` of a record cut into clusters of each τ.

    ``x``: the record, m/s² (drawn minus its mean over the window, mg); ``cluster_taus_s``: the
    cluster lengths, s, one panel each, with the cluster averages ȳᵢ and the Allan deviation of
    those few clusters (eq. 4.32) in the title.
    """
    n_show = int(round(window_s * rate_hz))
    t_show = np.arange(n_show) / rate_hz
    seg_mg = (x[:n_show] - x[:n_show].mean()) / MILLI_G
    fig, axes = plt.subplots(len(cluster_taus_s), 1, figsize=(7.5, 5.6), sharex=True, sharey=True)
    for ax, tau in zip(axes, cluster_taus_s, strict=True):
        m = int(round(tau * rate_hz))
        k = n_show // m
        ybar = seg_mg[: k * m].reshape(k, m).mean(axis=1)  # the cluster averages ȳ_i
        edges = np.arange(k + 1) * m / rate_hz
        ax.plot(t_show, seg_mg, ".", ms=2.5, color="0.55", label=f"samples ({rate_hz:g} Hz)")
        for e in edges:
            ax.axvline(e, color="0.75", lw=0.6, zorder=0)
        ax.hlines(ybar, edges[:-1], edges[1:], color="C1", lw=2.6, label="cluster averages ȳᵢ")
        for i in range(min(3, k)):
            ax.annotate(
                f"ȳ{'₀₁₂'[i]}",
                (0.5 * (edges[i] + edges[i + 1]), ybar[i]),
                xytext=(0, 9),
                textcoords="offset points",
                ha="center",
                color="C1",
                fontsize=9,
            )
        sigma_here = np.sqrt(0.5 * np.mean(np.diff(ybar) ** 2)) * 1e3  # µg, from these k clusters
        title = (
            f"τ = {tau:g} s: {k} clusters of m = {m} samples; "
            f"(½⟨(ȳᵢ₊₁ − ȳᵢ)²⟩)^½ = {sigma_here:.0f} µg here"
        )
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(f"a_{axis} − mean [mg]")
    axes[0].legend(loc="upper right", ncol=2, fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        "Fig. 4.3 — Allan variance time clusters (Allan Varyans Zaman Kümelerinin Gösterimi)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_terms(tau_s, coef, terms):
    """Thesis Fig. 4.4: the closed-form Allan deviation, the five terms and their slopes.

    ``coef``: the coefficients Q, N, B, K, R (SI, :func:`imulib.allan.theoretical_adev`);
    ``terms``: ``(symbol, name, slope, τ of the label, label offset in points)`` per term.
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    total = allan.theoretical_adev(tau_s, **coef) / UG
    ax.loglog(tau_s, total, color="k", lw=2.2, label="sum of the five terms")
    for i, (sym, name, slope, tau_label, offset) in enumerate(terms):
        one = allan.theoretical_adev(tau_s, **{sym: coef[sym]}) / UG
        ax.loglog(tau_s, one, "--", color=f"C{i}", lw=1.2, label=f"{name}: slope {slope}")
        y_label = float(allan.theoretical_adev(tau_label, **{sym: coef[sym]})) / UG
        ax.annotate(
            f"{sym}: {slope}",
            (tau_label, y_label),
            xytext=offset,
            textcoords="offset points",
            color=f"C{i}",
            ha="center",
            fontsize=10,
            fontweight="bold",
        )
    ax.set_ylim(5, 2e4)
    ax.set_xlabel("averaging time τ [s]")
    ax.set_ylabel("Allan deviation σ(τ) [µg]")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(
        "Fig. 4.4 — Allan deviation curve (Allan varyans eğrisi), closed form, "
        "illustrative coefficients",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_adev(results, axis, n_datasheet, model_adev, title):
    """Thesis Fig. 4.5: the computed Allan deviation of x, y and z with their 68 % intervals.

    ``results``: axis → :class:`~imulib.allan.AllanDeviation` (m/s²); ``n_datasheet`` the
    datasheet's noise density N, m/s²/√Hz (the −1/2 reference line over the τ of ``axis``,
    the axis worked in detail);
    ``model_adev``: axis → σ(τ) at those τ of a stand-in's model (dotted), or None.
    """
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for i, a in enumerate("xyz"):
        r = results[a]
        ax.fill_between(r.tau_s, r.lo / UG, r.hi / UG, color=f"C{i}", alpha=0.22, lw=0)
        label = f"a_{a}, with its 68 % interval"
        ax.loglog(r.tau_s, r.adev / UG, "o-", ms=3.5, color=f"C{i}", label=label)
    res = results[axis]
    tau_line = np.array([res.tau_s[0], res.tau_s[-1]])
    label = f"reference: slope −1/2, N = {n_datasheet / UG:.0f} µg/√Hz (datasheet)"
    ax.loglog(tau_line, n_datasheet / np.sqrt(tau_line) / UG, "k--", lw=1.2, label=label)
    if model_adev is not None:
        label = "stand-in error model (closed form): x, y, z dotted"
        for i, a in enumerate("xyz"):
            what = label if a == "z" else None
            ax.loglog(res.tau_s, model_adev[a] / UG, ":", color=f"C{i}", lw=1.6, label=what)
    ax.set_xlabel("averaging time τ [s]")
    ax.set_ylabel("Allan deviation σ(τ) [µg]")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_galaxy(record, results, terms, rate_hz, tau_marked_s):
    """``ch05-galaxy-s5``: the long real record's Allan deviations, minima, and 30 s of raw a_z.

    ``results`` and ``terms``: channel → result and noise terms (``a*_mps2``, ``g*_rads``);
    ``tau_marked_s``: the longest octave τ of the thesis-length record (dotted line).
    """
    fig = plt.figure(figsize=(10, 7.6))
    grid = fig.add_gridspec(2, 2, height_ratios=(1.6, 1.0))
    ax_a, ax_g = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_raw = fig.add_subplot(grid[1, :])
    for ax, prefix in ((ax_a, "a"), (ax_g, "g")):
        scale, unit = _scale(prefix)
        for i, a in enumerate("xyz"):
            c = f"{prefix}{a}_{'mps2' if prefix == 'a' else 'rads'}"
            r, b = results[c], terms[c]["B"]
            k = int(np.argmin(r.adev))
            ax.fill_between(r.tau_s, r.lo / scale, r.hi / scale, color=f"C{i}", alpha=0.22, lw=0)
            label = f"{prefix}_{a}: B = {b.value / scale:.0f} {unit} at τ = {r.tau_s[k]:.0f} s"
            ax.loglog(r.tau_s, r.adev / scale, "o-", ms=3.5, color=f"C{i}", label=label)
            ax.plot(r.tau_s[k], r.adev[k] / scale, "s", ms=9, mfc="none", color=f"C{i}")
        ax.axvline(tau_marked_s, color="0.5", ls=":", lw=1)
        text = " longest octave τ\n of a 2.45 h record"
        ax.text(tau_marked_s, ax.get_ylim()[1], text, fontsize=7, color="0.4", va="top")
        ax.set_xlabel("averaging time τ [s]")
        ax.set_ylabel(f"Allan deviation σ(τ) [{unit}]")
        ax.legend(fontsize=7.5, loc="lower left")
    ax_a.set_title("(a) accelerometer", fontsize=9)
    ax_g.set_title("(b) gyroscope", fontsize=9)
    i0 = int(95 * rate_hz)
    stretch = record.iloc[i0 : i0 + int(30 * rate_hz)]
    az = (stretch["az_mps2"] - record["az_mps2"].mean()) / MILLI_G
    ax_raw.plot(stretch["t_s"], az, ".-", ms=3, lw=0.6, color="C2")
    ax_raw.set_xlabel("time [s]")
    ax_raw.set_ylabel("a_z − mean [mg]")
    ax_raw.set_title(
        "(c) 30 s of the raw 10 Hz a_z: held stretches, ringing before the jumps", fontsize=9
    )
    fig.suptitle(
        "Galaxy S5 lying still for 5.97 h (real): overlapping Allan deviation with 68 % "
        "intervals; □ = minimum",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_short_records(short, n_datasheet, short_title, moving, static, moving_title, static_label):
    """``ch05-short-records``: Allan curves that say little — a short still record, a moving one.

    ``short``: axis → result of the short real record (``n_datasheet`` its datasheet N,
    m/s²/√Hz); ``moving``: axis → result of the moving stand-in; ``static``: the static
    stand-in over the same length. Titles and the static label as given.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.4), sharey=True)
    for i, (a, r) in enumerate(short.items()):
        ax1.fill_between(r.tau_s, r.lo / UG, r.hi / UG, color=f"C{i}", alpha=0.22, lw=0)
        ax1.loglog(r.tau_s, r.adev / UG, "o-", ms=3.5, color=f"C{i}", label=f"a_{a}")
    tau_x = short["x"].tau_s
    label = f"datasheet N = {n_datasheet / UG:.0f} µg/√Hz"
    ax1.loglog(tau_x, n_datasheet / np.sqrt(tau_x) / UG, "k--", lw=1, label=label)
    ax1.set_title(short_title, fontsize=9)
    for i, (a, r) in enumerate(moving.items()):
        ax2.fill_between(r.tau_s, r.lo / UG, r.hi / UG, color=f"C{i + 3}", alpha=0.22, lw=0)
        label = f"moving stand-in a_{a} (simulated)"
        ax2.loglog(r.tau_s, r.adev / UG, "o-", ms=3.5, color=f"C{i + 3}", label=label)
    ax2.fill_between(static.tau_s, static.lo / UG, static.hi / UG, color="0.5", alpha=0.22, lw=0)
    ax2.loglog(static.tau_s, static.adev / UG, "s-", ms=3, color="0.4", label=static_label)
    ax2.set_title(moving_title, fontsize=9)
    for ax in (ax1, ax2):
        ax.set_xlabel("averaging time τ [s]")
        ax.legend(fontsize=7.5, loc="lower left")
    ax1.set_ylabel("Allan deviation σ(τ) [µg]")
    fig.suptitle(
        "Where an Allan curve says little: a short still record, and a moving one (68 % intervals)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_knob(res, keep, label, axis, n_fit):
    """The "Try it" figure: σ(τ) (µg) of part of a record with its 68 % interval; shown only.

    ``keep``: the τ shown; ``n_fit``: the fitted N term (title).
    """
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.loglog(res.tau_s[keep], res.adev[keep] / g0 * 1e6, "o-", ms=3, label=label)
    lo, hi = res.lo[keep] / g0 * 1e6, res.hi[keep] / g0 * 1e6
    ax.fill_between(res.tau_s[keep], lo, hi, alpha=0.3, label="68 % interval")
    ax.set_xlabel("τ [s]")
    ax.set_ylabel(f"σ(τ) of a_{axis} [µg]")
    ax.set_title(f"N = {n_fit.value / g0 * 1e6:.1f} ± {n_fit.uncertainty / g0 * 1e6:.1f} µg/√Hz")
    ax.legend()
    plt.show()
