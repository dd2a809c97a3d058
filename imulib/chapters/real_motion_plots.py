"""Chapter 6's figures: calibration with error bars, the remount, the Monte Carlo, the detector.

Each function draws one figure from the chapter's computed results and returns it; the chapter
saves it with :func:`imulib.plotting.save_figure` (``ch06-….png``). Nothing here computes a
result that the chapter prints.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = [
    "plot_calibration",
    "plot_remount",
    "plot_monte_carlo",
    "plot_still_detector",
    "plot_held_out",
    "plot_sample_clock",
]


_AXES = {"x": "C0", "y": "C1", "z": "C2"}


def _per_board(ax, boards, values, errors, label_fmt="{}"):
    """Values of (board, axis) with ±2 SE error bars, the three axes side by side per board."""
    for i, (axis, colour) in enumerate(_AXES.items()):
        x = np.arange(len(boards)) + (i - 1) * 0.22
        ax.errorbar(x, values[:, i], yerr=2 * errors[:, i], fmt="o", ms=4, capsize=3,
                    color=colour, label=label_fmt.format(axis))  # fmt: skip
    ax.set_xticks(np.arange(len(boards)), boards, rotation=20, ha="right")
    ax.axhline(0, color="0.5", lw=0.6)


def plot_calibration(gyro_cal: dict, cross_cal: dict, accel_cal: dict, tolerance_pct: float = 2.0):
    """The deterministic errors against the robot, ±2 standard errors.

    Parameters
    ----------
    gyro_cal : dict
        ``{board: GyroCalibration}`` pooled over the board's paths.
    cross_cal : dict
        ``{(board, n): GyroCalibration}`` fitted on the other paths (drawn as small dots).
    accel_cal : dict
        ``{board: KnownAttitudeCalibration}`` (bias, scale factor and their standard errors).
    tolerance_pct : float
        The datasheets' sensitivity tolerance, %, drawn as a band on the scale panels.
    """
    boards = list(gyro_cal)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    gyro = np.array([100 * (gyro_cal[b].scale - 1) for b in boards])
    gyro_se = np.array([100 * np.diag(gyro_cal[b].A_se) for b in boards])
    _per_board(axes[0], boards, gyro, gyro_se, "{} (all paths)")
    for (board, _), cal in cross_cal.items():
        i = boards.index(board)
        axes[0].plot(
            i + np.array([-0.22, 0, 0.22]) + 0.08, 100 * (cal.scale - 1), ".", color="0.4", ms=3
        )
    axes[0].plot([], [], ".", color="0.4", label="fit on the other paths")
    axes[0].set_ylabel("gyro scale error [%]")
    axes[0].set_title("gyro scale (multiply the reading by 1 + this)")
    bias = np.array([accel_cal[b].bias for b in boards])
    bias_se = np.array([accel_cal[b].bias_se for b in boards])
    _per_board(axes[1], boards, bias, bias_se)
    axes[1].set_ylabel("accelerometer bias [m/s²]")
    axes[1].set_title("accelerometer bias")
    scale = np.array([100 * accel_cal[b].scale_factor for b in boards])
    scale_se = np.array([100 * accel_cal[b].scale_factor_se for b in boards])
    _per_board(axes[2], boards, scale, scale_se)
    axes[2].set_ylabel("accelerometer scale error [%]")
    axes[2].set_title("accelerometer scale factor")
    for ax in (axes[0], axes[2]):
        ax.axhspan(-tolerance_pct, tolerance_pct, color="0.9", zorder=0)
    axes[2].text(0.02, 0.03, f"grey band: ±{tolerance_pct:g} % (datasheet tolerance)",
                 transform=axes[2].transAxes, fontsize=8)  # fmt: skip
    axes[0].legend(fontsize=8, loc="upper right")
    fig.suptitle("Calibration against the robot: estimates with ±2 standard errors", fontsize=11)
    fig.tight_layout()
    return fig


def plot_remount(moved: dict, accel_rotation_deg: dict, accel_rotation_se_deg: dict, highlight=()):
    """The mounting check: each recording's change of mounting about z, from the gyro against
    the robot and from the accelerometer alone, ±2 standard errors.

    Parameters
    ----------
    moved : dict
        ``{(board, n): MountingChange}`` against the cross-path calibration.
    accel_rotation_deg, accel_rotation_se_deg : dict
        ``{(board, n): deg}``: the accelerometer's own rotation about z on that file alone, and
        its standard error.
    highlight : iterable of (board, n)
        Recordings drawn in red (the remounted ones).
    """
    keys = list(moved)
    x = np.arange(len(keys))
    red = np.array([k in set(highlight) for k in keys])
    phi = np.degrees([moved[k].rotation_vector[2] for k in keys])
    phi_se = np.degrees([moved[k].rotation_vector_se[2] for k in keys])
    acc = np.array([accel_rotation_deg[k] for k in keys])
    acc_se = np.array([accel_rotation_se_deg[k] for k in keys])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, v, s, label in (
        (ax1, phi, phi_se, "φ_z [deg]"),
        (ax2, acc, acc_se, "rotation about z [deg]"),
    ):
        for mask, colour, name in (
            (~red, "k", "other recordings"),
            (red, "C3", "path 4, InvenSense boards"),
        ):
            ax.errorbar(
                x[mask],
                v[mask],
                yerr=2 * s[mask],
                fmt="o",
                ms=5,
                capsize=3,
                color=colour,
                label=name,
            )
        ax.set_ylabel(label)
        ax.axhline(0, color="0.5", lw=0.6)
    ax1.set_title(
        "change of mounting about z: gyro against the robot on this file (0: as on other paths)"
    )
    ax2.set_title(
        "accelerometer alone, no gyro and no other file (the board's usual mounting is 3–4°)"
    )
    ax1.legend(fontsize=8, loc="lower left")
    ax2.set_xticks(x, [f"{b}\npath {n}" for b, n in keys], rotation=90, fontsize=8)
    fig.tight_layout()
    return fig


def plot_monte_carlo(shares, simulated, band_goal_pct):
    """Share of each (file, axis) position error inside ±2σ: the filter on the robot against
    runs of a filter whose model is exactly right.

    Parameters
    ----------
    shares : array_like
        The filter's shares on the robot, one per (file, axis).
    simulated : array_like
        The simulated runs' shares, shape (files, runs, 3).
    band_goal_pct : tuple of float
        The goal (low, high), %.
    """
    shares, simulated = np.asarray(shares), np.asarray(simulated)
    runs = simulated.shape[1]
    lo, hi = band_goal_pct[0] / 100, band_goal_pct[1] / 100
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1.5, 1]})
    bins = np.linspace(0, 1, 21)
    ax1.axvspan(
        lo,
        hi,
        color="C2",
        alpha=0.15,
        label=f"goal {band_goal_pct[0]:.0f}–{band_goal_pct[1]:.1f} %",
    )
    ax1.hist(simulated.ravel(), bins=bins, weights=np.full(simulated.size, 1 / runs), color="0.6",
             label=f"model exactly right (mean of {runs} runs)")  # fmt: skip
    ax1.hist(
        shares, bins=bins, histtype="step", color="k", lw=1.8, label="this filter on the robot"
    )
    ax1.set_xlabel("share of the record inside ±2σ, per (file, axis)")
    ax1.set_ylabel(f"(file, axis) pairs (of {shares.size})")
    ax1.set_title("Share inside ±2σ, one record and axis at a time")
    ax1.legend(fontsize=8, loc="upper left")
    groups = [
        f"too narrow\n(< {band_goal_pct[0]:.0f} %)",
        "in the goal",
        f"padded\n(> {band_goal_pct[1]:.1f} %)",
    ]

    def count(v):
        return np.array([np.sum(v < lo), np.sum((v >= lo) & (v <= hi)), np.sum(v > hi)])

    sim = np.mean([count(simulated[:, r, :]) for r in range(runs)], axis=0)
    x = np.arange(3)
    ax2.bar(x - 0.2, sim, 0.38, color="0.6", label="model exactly right (mean)")
    ax2.bar(x + 0.2, count(shares), 0.38, color="k", label="this filter on the robot")
    for xi, v in zip(x, sim, strict=True):
        ax2.text(xi - 0.2, v + 0.5, f"{v:.1f}", ha="center", fontsize=8)
    ax2.set_xticks(x, groups)
    ax2.set_ylabel(f"(file, axis) pairs (of {shares.size})")
    ax2.set_title("Even an exactly right σ misses the goal on most")
    ax2.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def plot_still_detector(t, speed, calls: dict, scores, title: str, still_mps: float = 0.02):
    """The still detectors against the robot's true speed: one record over time, and precision
    and recall per board.

    Parameters
    ----------
    t, speed : array_like
        Times (s) and the robot's speed (m/s) of one record.
    calls : dict
        ``{detector name: boolean array}``: the samples each detector calls still.
    scores : pandas.DataFrame
        Indexed by (board, detector), with ``precision`` and ``recall`` columns.
    title : str
        The record's name, for the first panel.
    still_mps : float
        Truly still below this speed, m/s.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1.7, 1]})
    ax1.plot(t, 100 * speed, "k", lw=1, label="robot's speed (truth)")
    ax1.axhline(
        100 * still_mps,
        color="0.4",
        ls=":",
        lw=1,
        label=f"truly still below {100 * still_mps:g} cm/s",
    )
    top = 100 * speed.max()
    for i, (name, c) in enumerate(calls.items()):
        y = top * (1.1 + 0.14 * i)
        moving = c & (speed >= still_mps)
        ax1.plot(t[c & ~moving], np.full((c & ~moving).sum(), y), "|", color="C2", ms=9, mew=1.5)
        ax1.plot(t[moving], np.full(moving.sum(), y), "|", color="C3", ms=9, mew=1.5)
        ax1.text(
            t[0] + 0.35 * (t[-1] - t[0]),
            y + 0.035 * top,
            f"called still by the {name} detector",
            fontsize=8,
        )
    ax1.plot([], [], "|", color="C2", mew=1.5, label="called still, truly still")
    ax1.plot([], [], "|", color="C3", mew=1.5, label="called still while moving")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("speed [cm/s]")
    ax1.set_ylim(0, top * (1.55 + 0.14 * len(calls)))
    ax1.set_title(f"{title}: what each detector calls still")
    ax1.legend(fontsize=8, loc="upper center", ncol=2)
    boards = list(dict.fromkeys(scores.index.get_level_values(0)))
    detectors = list(dict.fromkeys(scores.index.get_level_values(1)))
    x = np.arange(len(boards))
    for j, name in enumerate(detectors):
        s = scores.xs(name, level=1).loc[boards]
        ax2.bar(
            x + (j - 0.5) * 0.38, s["precision"], 0.36, color=f"C{j}", label=f"precision, {name}"
        )
        ax2.plot(
            x + (j - 0.5) * 0.38,
            s["recall"],
            "v",
            color="k",
            ms=7,
            label="recall" if j == 0 else None,
        )
    ax2.set_xticks(x, boards, rotation=15)
    ax2.set_ylim(0, 1.15)
    ax2.set_ylabel("share")
    ax2.set_title("all paths of each board")
    ax2.legend(fontsize=7, loc="upper center", ncol=2)
    fig.tight_layout()
    return fig


def plot_held_out(
    held_out,
    libraries=("Madgwick", "Mahony", "ahrs EKF", "Fusion"),
    title="held out: each board's setting chosen on the other boards",
):
    """Held-out tilt RMS per record: the EKF and its smoother against each library.

    Parameters
    ----------
    held_out : pandas.DataFrame
        :func:`imulib.chapters.held_out.table` (one row a record).
    libraries : sequence of str
        The library columns drawn (``"<name> (deg)"``).
    title : str
        Of the left panel.

    Left: each record's tilt RMS (deg), the libraries as thin marks, their best as a cross,
    the causal EKF and the smoother; a library far off the scale is written at the edge.
    Right: the EKF's and the smoother's ratio to the best library, with the goals' lines at 1
    and 0.8.
    """
    files = list(held_out.index)[::-1]  # first record on top
    y = np.arange(len(files))
    rows = held_out.loc[files]
    ours = rows[["EKF (deg)", "smoothed (deg)", "best library (deg)"]].to_numpy()
    right = 1.3 * ours.max()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 6.2), sharey=True,
                                   gridspec_kw={"width_ratios": [3, 2]})  # fmt: skip
    for name, colour in zip(libraries, ("C2", "C4", "C5", "C1"), strict=False):
        v = rows[f"{name} (deg)"].to_numpy()
        ax1.plot(np.minimum(v, right), y, "|", ms=10, mew=1.5, color=colour, label=name)
        for k in np.flatnonzero(v > right):
            ax1.annotate(f"{name} {v[k]:.1f} →", (right, y[k]), xytext=(-4, 5), fontsize=7,
                         textcoords="offset points", ha="right", color=colour)  # fmt: skip
    ax1.plot(rows["best library (deg)"], y, "x", color="C3", ms=7, label="best library")
    ax1.plot(rows["EKF (deg)"], y, "o", color="k", ms=5, label="EKF (causal)")
    ax1.plot(rows["smoothed (deg)"], y, "o", mfc="none", color="C0", ms=7, label="EKF smoothed")
    ax1.set_xlim(0, right)
    ax1.set_yticks(y, files)
    ax1.set_xlabel("tilt RMS against the tool, each at its best clock shift [deg]")
    ax1.set_title(title, fontsize=10)
    ax2.plot(rows["EKF / best"], y, "o", color="k", ms=5, label="EKF / best library")
    ax2.plot(rows["smoothed / best"], y, "o", mfc="none", color="C0", ms=7,
             label="smoothed / best library")  # fmt: skip
    ax2.axvline(1.0, color="k", lw=0.8, ls="--", label="causal goal: ≤ 1")
    ax2.axvline(0.8, color="C0", lw=0.8, ls=":", label="smoothed goal: ≤ 0.8")
    ax2.set_xlabel("ratio to the record's best library")
    ax2.set_title("the goals", fontsize=10)
    for ax in (ax1, ax2):
        ax.grid(axis="x", lw=0.4, alpha=0.5)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=4 if ax is ax1 else 2,
                  fontsize=8, frameon=False)  # fmt: skip
    fig.tight_layout()
    return fig


def plot_sample_clock(clocks: dict, show, rates: dict, first_s: float = 6.0):
    """The link's backlog: how late the stamps are, and what that does to one rotation.

    Parameters
    ----------
    clocks : dict
        ``{(board, n): SampleClock}`` (:func:`imulib.sample_clock.sample_clock`).
    show : tuple
        The record of the right panel.
    rates : dict
        For ``show``: ``"stamps"`` and ``"sample clock"`` → (t, |ω| deg/s) of the gyro on each
        clock, and ``"robot"`` → (t, deg/s) of the truth at the sample clock's latency; t from
        the file's first stamp (the sample clock starts before it).
    first_s : float
        How much of each record the left panel shows, s.

    Left: each record's delay of its stamps above the line under them (log scale), its delay
    limit as a tick at the right; the moved samples are above it. Right: the gyro's angular
    speed on the stamps and on the sample clock against the robot's.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    boards = list(dict.fromkeys(b for b, _ in clocks))
    for (board, n), c in clocks.items():
        t = c.stamps_s - c.stamps_s[0]
        keep = t <= first_s
        colour = f"C{boards.index(board)}"
        delay = np.maximum(c.stamps_s - c.line_s, 1e-4)[keep]
        ax1.plot(t[keep], delay, lw=0.7, color=colour,
                 label=board if n == min(m for b, m in clocks if b == board) else None)  # fmt: skip
        ax1.plot(first_s, c.delay_limit_s, "<", color=colour, ms=4)
    ax1.set_yscale("log")
    ax1.set_xlabel("time from the first stamp [s]")
    ax1.set_ylabel("stamp − line under the stamps [s]")
    ax1.set_title("every record starts with a backlog (◁: each one's delay limit)", fontsize=10)
    ax1.legend(fontsize=8, frameon=False)
    for (name, (t, rate)), style in zip(rates.items(), ("C3-", "C0-", "k--"), strict=True):
        ax2.plot(t, rate, style, lw=1.0 if name != "robot" else 1.2, label=name)
    ax2.set_xlim(-first_s / 2, first_s / 2)
    ax2.set_ylim(0, 1.3 * max(np.max(r[(t > -first_s / 2) & (t < first_s / 2)])
                              for t, r in rates.values()))  # fmt: skip
    ax2.set_xlabel("time from the first stamp [s]")
    ax2.set_ylabel("angular speed [deg/s]")
    ax2.set_title(f"{show[0]} path {show[1]}: its first rotation", fontsize=10)
    ax2.legend(fontsize=8, frameon=False)
    for ax in (ax1, ax2):
        ax.grid(lw=0.4, alpha=0.5)
    fig.tight_layout()
    return fig
