"""Chapter 3 (thesis §4 and §5.1–5.3): model 1, the constant-velocity Kalman filter.

The chapter's plumbing, so that its cells keep the equations, the parameters and one call per
figure: the bias handling of the integrated acceleration, the chain integrate → model 1 →
filter (:func:`cv_chain`), the q picked by the NIS (:func:`nis_tuned_q`), draws from a model
(:func:`simulate_model`), the verdicts' line fits and marks, and the chapter's tables. The
figures are drawn by :mod:`imulib.chapters.kalman_cv_plots`.

A *chain* is the dict :func:`cv_chain` returns: ``t`` (s), ``v`` and ``p`` (the integrated
acceleration, m/s and m, shape (N, 2) for x and y), ``model``, ``P0`` and ``result`` (the
:class:`~imulib.kalman.KalmanResult`); the chapter adds ``q`` (its NIS-accepted q, m²/s³).
The state is ``[x, vx, y, vy]`` (thesis eq. 4.18).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import datasets, kalman, models
from ..columns import ACCEL
from ..integrate import trapezoid
from .robot import nis_q
from .verdicts import turning_points, verdict_table

__all__ = [
    "STATE",
    "TRUTH_COLUMN",
    "UNIT",
    "agreement_table",
    "consistency_table",
    "cv_chain",
    "gain_table",
    "horizontal_acceleration",
    "line_deviation",
    "line_fit",
    "marks_for",
    "measured",
    "nees_table",
    "nis_sweep",
    "nis_tuned_q",
    "q_form_table",
    "r_from_noise",
    "simulate_model",
    "still_window",
    "summary_table",
    "tuning_table",
    "verdict_table",
]


#: Index of (quantity, axis) in model 1's state ``[x, vx, y, vy]`` (thesis eq. 4.18).
STATE = {("position", "X"): 0, ("velocity", "X"): 1, ("position", "Y"): 2, ("velocity", "Y"): 3}
#: Axis label and SI unit of each quantity.
UNIT = {"position": ("position", "m"), "velocity": ("velocity", "m/s")}
#: The stand-ins' truth column of each (quantity, axis).
TRUTH_COLUMN = {
    ("position", "X"): "x_m",
    ("position", "Y"): "y_m",
    ("velocity", "X"): "vx_mps",
    ("velocity", "Y"): "vy_mps",
}
_CASES = (("position", "X"), ("position", "Y"), ("velocity", "X"), ("velocity", "Y"))


def horizontal_acceleration(log, method, accel_model=None, window_s=None):
    """The x and y acceleration of a log with its bias handled as ``method`` says.

    Parameters
    ----------
    log : pandas.DataFrame
        A log with ``t_s`` (s) and ``ax_mps2``, ``ay_mps2``, ``az_mps2`` (m/s²).
    method : {"none", "lead-in", "calibration"}
        ``"lead-in"``: subtract the mean over ``window_s``; ``"calibration"``: invert the
        accelerometer model, ``T⁻¹(ã − b)`` (thesis eq. 3.3, a comparison only: it needs the
        stand-in's true model); ``"none"``: the raw output.
    accel_model : imulib.standin.AccelModel, optional
        Needed by ``"calibration"`` (``matrix`` and ``bias_mps2``).
    window_s : (float, float), optional
        The still lead-in ``[start, end)``, s; needed by ``"lead-in"``.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        x and y acceleration, m/s².

    Raises
    ------
    ValueError
        An unknown ``method``.
    """
    a = log[list(ACCEL)].to_numpy()
    t = log["t_s"].to_numpy()
    if method == "calibration":
        a = np.linalg.solve(accel_model.matrix, (a - np.asarray(accel_model.bias_mps2)).T).T
    elif method == "lead-in":
        still = (t >= window_s[0]) & (t < window_s[1])
        a = a - a[still].mean(axis=0)
    elif method != "none":
        raise ValueError(f"bias_removal must be 'none', 'lead-in' or 'calibration', got {method!r}")
    return a[:, :2]


def still_window(name, lead_in_s=None):
    """The lead-in used for the bias: ``lead_in_s`` if given, else the stand-in's still seconds.

    Returns
    -------
    tuple of float
        ``(start, end)`` in s.
    """
    return lead_in_s if lead_in_s is not None else (0.0, datasets.DATASETS[name].standin.still_s)


def r_from_noise(sigma_a_mps2, dt_s):
    """One sample of accelerometer noise integrated over one step: ``r = (σ·Δt)²``, (m/s)².

    The measurement variance of model 1, whose measurement is the integrated acceleration.
    """
    return (np.asarray(sigma_a_mps2) * dt_s) ** 2


def nis_tuned_q(z, dt_s, r, q_form, P0, low=1e-12, high=1e2):
    """The q (m²/s³) at which the time-averaged NIS of model 1 on ``z`` is m = 2.

    Bisection on log q, 60 steps (the NIS falls monotonically as q grows), by
    :func:`imulib.chapters.robot.nis_q` with the nominal step ``dt_s`` (s) and measurement
    variance ``r`` ((m/s)², scalar or per axis); the state starts at zero with covariance ``P0``.
    """

    def model(q):
        return models.constant_velocity(dt_s, q, r, q_form=q_form)

    return nis_q(model, z, x0=np.zeros(4), P0=P0, dt_s=None, low=low, high=high, steps=60)


def cv_chain(t_s, a_xy, q, r, q_form, dt_s, sigma_v0_mps):
    """Integrate the acceleration, build model 1 and filter the integrated velocity.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (N,)
        Timestamps, s.
    a_xy : numpy.ndarray, shape (N, 2)
        x and y acceleration, m/s².
    q, r : float
        Process noise PSD (m²/s³) and velocity measurement variance ((m/s)²), eq. 4.21.
    q_form : {"continuous", "discrete"}
        As in :func:`imulib.models.constant_velocity`.
    dt_s : float
        The model's step, s.
    sigma_v0_mps : float
        Initial velocity standard deviation, m/s (the position starts known exactly: it
        defines the origin).

    Returns
    -------
    dict
        A chain: ``t``, ``v``, ``p``, ``model``, ``P0``, ``result`` (module docstring).
    """
    v_meas, p_meas = trapezoid(t_s, a_xy)
    model = models.constant_velocity(dt_s, q, r, q_form=q_form)
    P0 = np.diag([0.0, sigma_v0_mps**2, 0.0, sigma_v0_mps**2])
    result = kalman.run(model, v_meas, x0=np.zeros(4), P0=P0)
    return {"t": t_s, "v": v_meas, "p": p_meas, "model": model, "P0": P0, "result": result}


def simulate_model(model, steps, runs, rng, x0, P0):
    """Draw true states and measurements from a linear model itself.

    ``x_k = F x_{k−1} + w_k``, ``z_k = H x_k + v_k`` with ``w ~ N(0, Q)``, ``v ~ N(0, R)`` and
    ``x_0 ~ N(x0, P0)`` (``P0`` may be singular: a known position).

    Returns
    -------
    X : numpy.ndarray, shape (runs, steps, n)
        The true states.
    Z : numpy.ndarray, shape (runs, steps, m)
        The measurements.
    """
    n, m = model.n, model.m
    L_P0 = np.linalg.cholesky(P0 + 1e-30 * np.eye(n))  # P0 may be singular (position known)
    L_Q, L_R = np.linalg.cholesky(model.Q), np.linalg.cholesky(model.R)
    x = x0 + rng.standard_normal((runs, n)) @ L_P0.T
    X, Z = np.empty((runs, steps, n)), np.empty((runs, steps, m))
    for k in range(steps):
        x = x @ model.F.T + rng.standard_normal((runs, n)) @ L_Q.T
        X[:, k] = x
        Z[:, k] = x @ model.H.T + rng.standard_normal((runs, m)) @ L_R.T
    return X, Z


def line_deviation(t, y):
    """Largest distance of ``y(t)`` from its least-squares straight line (units of ``y``)."""
    return float(np.abs(y - np.polyval(np.polyfit(t, y, 1), t)).max())


def line_fit(t, y, start_s):
    """The thesis's "decreases linearly" (Fig. 5.9) as a number.

    The stretch from ``start_s`` (the end of the still lead-in, s) to ``y``'s lowest point,
    its least-squares line, and the line's largest distance from ``y`` relative to ``y``'s
    range there.

    Returns
    -------
    seg : numpy.ndarray of int
        The stretch's sample indices.
    fit : numpy.ndarray
        The line at those samples.
    share : float
        Largest distance over the range (0 for a line).
    """
    seg = np.arange(int(np.searchsorted(t, start_s)), int(np.argmin(y)) + 1)
    fit = np.polyval(np.polyfit(t[seg], y[seg], 1), t[seg])
    return seg, fit, float(np.abs(y[seg] - fit).max() / np.ptp(y[seg]))


def marks_for(chain, truth, start_s, turn_m, line_share):
    """What the verdicts of Figs. 5.9–5.10 / 5.19 rest on, as lines for
    :func:`~imulib.chapters.kalman_cv_plots.plot_signal`.

    The x position's line fit (:func:`line_fit`, estimate and truth) and the y position's
    first turn (:func:`~imulib.chapters.verdicts.turning_points` with threshold ``turn_m``, m).
    ``line_share`` is the largest distance from the line that still counts as linear.

    Returns
    -------
    dict
        ``{("position", "X"): [...], ("position", "Y"): [...]}``, lists of ``(k, y, kwargs)``.
    """
    seg, fit, share = line_fit(chain["t"], chain["result"].x[:, 0], start_s)
    label = (
        f"estimate's line, lead-in end to lowest point: largest distance {100 * share:.1f} % of "
        f"the range (linear: < {100 * line_share:.0f} %)"
    )
    marks = {
        ("position", "X"): [(seg + 1, fit, dict(color="C2", lw=1.2, ls=(0, (2, 2)), label=label))]
    }
    if truth is not None:
        seg_t, fit_t, share_t = line_fit(chain["t"], truth["x_m"].to_numpy(), start_s)
        label = f"truth's line: largest distance {100 * share_t:.1f} % of the range"
        marks[("position", "X")].append(
            (seg_t + 1, fit_t, dict(color="0.4", lw=1, ls=":", label=label))
        )
    y_marks = []
    truth_y = None if truth is None else truth["y_m"].to_numpy()
    for what, y, color in (("estimate", chain["result"].x[:, 2], "C0"), ("truth", truth_y, "k")):
        if y is None:
            continue
        for turn in turning_points(y, turn_m)[:1]:
            again = ", then falls below it again" if turn.falls_again else ""
            rise = f"rises {1e3 * turn.rise:.0f} mm{again}"
            label = f"{what}: turns at iteration {turn.index + 1}, {rise}"
            y_marks.append(
                (
                    np.array([turn.index + 1, turn.peak_index + 1]),
                    y[[turn.index, turn.peak_index]],
                    dict(color=color, marker="v", ms=7, ls="none", label=label),
                )
            )
    marks[("position", "Y")] = y_marks
    return marks


def measured(chain, quantity, axis):
    """The measurement of a chain's (quantity, axis): integrated position (m) or velocity (m/s)."""
    return (chain["p"] if quantity == "position" else chain["v"])[:, "XY".index(axis)]


def agreement_table(reference, candidates, rtol=1e-12):
    """Do other filters reproduce a reference filter's x, P and K to ``rtol`` of their largest?

    Parameters
    ----------
    reference : (x, P, K)
        Arrays of the reference (the chapter's hand-written filter), one row per step.
    candidates : dict
        ``{name: (x, P, K)}`` of the same shapes.

    Returns
    -------
    pandas.DataFrame
        One row per candidate, a bool per quantity.
    """
    rows = []
    for name, found in candidates.items():
        row = {"compared with the hand-written filter": name}
        for label, ref, got in zip(("x", "P", "K"), reference, found, strict=True):
            key = f"max |Δ{label}| / max |{label}| < {rtol:g}"
            row[key] = bool(np.abs(got - ref).max() < rtol * np.abs(ref).max())
        rows.append(row)
    return pd.DataFrame(rows).set_index("compared with the hand-written filter")


def summary_table(sources, chains):
    """σ from P at the end, RMS(estimate − measurement) and (stand-ins) RMS(estimate − truth).

    Per run (``sources``: dicts with ``name`` and ``truth``; ``chains``: name → chain), in mm
    and mm/s, as strings of 3 significant digits; one column per run.
    """
    summary = []
    for source in sources:
        name, truth = source["name"], source["truth"]
        chain = chains[name]
        res = chain["result"]
        row = {"run": name, "iterations": str(len(chain["t"]))}
        for quantity, axis in _CASES:
            i = STATE[(quantity, axis)]
            z = measured(chain, quantity, axis)
            unit = "mm" if quantity == "position" else "mm/s"
            what = f"{axis} {quantity}"
            row[f"{what}: σ from P at the end [{unit}]"] = f"{1e3 * res.std[-1, i]:.3g}"
            rms = np.sqrt(np.mean((res.x[:, i] - z) ** 2))
            row[f"{what}: RMS(estimate − measurement) [{unit}]"] = f"{1e3 * rms:.3g}"
            if truth is not None:
                column = truth[TRUTH_COLUMN[(quantity, axis)]].to_numpy()
                rms = np.sqrt(np.mean((res.x[:, i] - column) ** 2))
                row[f"{what}: RMS(estimate − truth) [{unit}]"] = f"{1e3 * rms:.3g}"
        summary.append(row)
    return pd.DataFrame(summary).set_index("run").T


def consistency_table(groups):
    """The NIS average and the innovations' whiteness (Ljung–Box) of each figure group.

    Also the lag-1 correlation of the measurement increments: the r → 0 limit of the
    innovations, 0.5 for white acceleration under the trapezoid rule (consecutive increments
    share a sample).

    Parameters
    ----------
    groups : dict
        ``{figures: chain}`` (chains with ``q``).

    Returns
    -------
    table : pandas.DataFrame
        One row per group.
    whiteness : imulib.kalman.Whiteness
        The last group's test (its lags, bound and α are printed under the table).
    """
    rows = []
    white_g = None
    for group, chain in groups.items():
        res = chain["result"]
        nis_g, white_g = kalman.nis(res), kalman.whiteness(res)
        dv = np.diff(chain["v"], axis=0)
        rho_dv = [float(np.corrcoef(dv[:-1, j], dv[1:, j])[0, 1]) for j in range(2)]
        rows.append(
            {
                "figures": group,
                "q [m²/s³]": chain["q"],
                "r [(m/s)²]": float(chain["model"].R[0, 0]),
                "NIS": round(nis_g.mean, 3),
                "NIS bounds": f"{nis_g.lower:.3f}–{nis_g.upper:.3f}",
                "NIS inside": nis_g.consistent,
                "ρ(1) x": round(float(white_g.autocorrelation[0, 0]), 3),
                "ρ(1) y": round(float(white_g.autocorrelation[0, 1]), 3),
                "Ljung–Box p (largest)": float(white_g.p_value.max()),
                "white": white_g.white,
                "both": bool(nis_g.consistent and white_g.white),
                "ρ(1) of Δz, x (r → 0)": round(rho_dv[0], 3),
                "ρ(1) of Δz, y (r → 0)": round(rho_dv[1], 3),
            }
        )
    return pd.DataFrame(rows).set_index("figures"), white_g


def gain_table(chains):
    """The gain's convergence per run: the steps at which it is constant and equals the DARE.

    One column per run (``chains``: name → chain): the gain constant to 64 ε from step…, equal
    to the DARE gain to 1e-12 from step… (:func:`imulib.kalman.gain_convergence_step`), the
    steady gains and var(vx), and the convergence factor ρ.
    """
    rows = []
    for name, chain in chains.items():
        m, res = chain["model"], chain["result"]
        ss_run = kalman.steady_state(m)
        step = kalman.gain_convergence_step(m, chain["P0"], rtol=1e-12)
        var_ok = abs(res.P[-1][1, 1] / ss_run.P_posterior[1, 1] - 1) < 1e-9
        rows.append(
            {
                "run": name,
                "method": res.method,
                "gain constant from step (64 ε)": res.gain_converged_at,
                "gain = DARE to 1e-12 from step": step,
                "max |K_last − K_DARE| < 1e-12": bool(np.abs(res.K[-1] - ss_run.K).max() < 1e-12),
                "velocity gain": round(float(ss_run.K[1, 0]), 6),
                "position gain [s]": round(float(ss_run.K[0, 0]), 6),
                "var(vx) = DARE to 1e-9 (relative)": bool(var_ok),
                "convergence factor ρ": round(ss_run.convergence_factor, 6),
            }
        )
    return pd.DataFrame(rows).set_index("run").T


def _rms_mm(error):
    return 1e3 * float(np.sqrt(np.mean(error**2)))


def q_form_table(forms, P0, truth_v):
    """The continuous and the discrete Q with the same number q, side by side.

    ``forms``: ``{q_form: (model, result)}``; ``truth_v``: the true (vx, vy), m/s. One column
    per form: Q_vv/R, the last velocity gain, the DARE step, σ at the end (mm/s, mm), the
    time-averaged NIS and RMS(v̂ − truth) (mm/s).
    """
    rows = []
    for form, (m, res) in forms.items():
        rows.append(
            {
                "q_form": form,
                "Q_vv / R": round(float(m.Q[1, 1] / m.R[0, 0]), 2),
                "velocity gain": round(float(res.K[-1][1, 0]), 4),
                "gain = DARE from step": kalman.gain_convergence_step(m, P0),
                "σ_v at end [mm/s]": round(1e3 * float(res.std[-1, 1]), 4),
                "σ_x at end [mm]": round(1e3 * float(res.std[-1, 0]), 4),
                "time-averaged NIS (2 expected)": round(kalman.nis(res).mean, 3),
                "RMS(v̂ − truth) [mm/s]": round(_rms_mm(res.x[:, [1, 3]] - truth_v), 3),
            }
        )
    return pd.DataFrame(rows).set_index("q_form").T


def nis_sweep(make_model, factors, X_mc, Z_mc, z, truth_v, x0, P0):
    """The NIS and the velocity error as q sweeps, on draws from the model and on a run.

    Parameters
    ----------
    make_model : callable
        ``factor -> model`` (model 1 with ``q · factor``).
    factors : sequence of float
        The factors of q.
    X_mc, Z_mc : numpy.ndarray
        True states and measurements drawn from the model (:func:`simulate_model`).
    z, truth_v : numpy.ndarray, shape (N, 2)
        A run's velocity measurements and true velocity, m/s.
    x0, P0
        The filter's start.

    Returns
    -------
    pandas.DataFrame
        Per factor: Q_vv/R, the NIS (mean and 95 % bounds) on the model's draws and on the run,
        and RMS velocity errors in mm/s (the estimate's; the measurement's on the run).
    """
    sweep = []
    for factor in factors:
        m = make_model(factor)
        batch = kalman.run_many(m, Z_mc, x0=x0, P0=P0)
        nis_mc = kalman.nis(batch)
        res = kalman.run(m, z, x0=x0, P0=P0)
        nis_run = kalman.nis(res)
        sweep.append(
            {
                "q factor": factor,
                "Qvv/R": float(m.Q[1, 1] / m.R[0, 0]),
                "NIS model data": nis_mc.mean,
                "NIS model lower": nis_mc.lower,
                "NIS model upper": nis_mc.upper,
                "NIS moving": nis_run.mean,
                "NIS moving lower": nis_run.lower,
                "NIS moving upper": nis_run.upper,
                "RMS v model [mm/s]": _rms_mm(batch.x[..., [1, 3]] - X_mc[..., [1, 3]]),
                "RMS v moving [mm/s]": _rms_mm(res.x[:, [1, 3]] - truth_v),
                "RMS v meas moving [mm/s]": _rms_mm(z - truth_v),
            }
        )
    return pd.DataFrame(sweep)


def tuning_table(sweep):
    """The sweep's table (:func:`nis_sweep`) with whether each NIS is inside its bounds."""
    columns = ["q factor", "Qvv/R", "NIS model data", "RMS v model [mm/s]", "NIS moving"]
    table = sweep[[*columns, "RMS v moving [mm/s]"]].copy()
    for data, column in (("model", "NIS model data"), ("moving", "NIS moving")):
        nis = sweep[column]
        inside = (nis >= sweep[f"NIS {data} lower"]) & (nis <= sweep[f"NIS {data} upper"])
        table[f"NIS {data} inside"] = inside
    return table.round(
        {
            "q factor": 4,
            "Qvv/R": 3,
            "NIS model data": 3,
            "RMS v model [mm/s]": 4,
            "NIS moving": 4,
            "RMS v moving [mm/s]": 4,
        }
    )


def nees_table(candidates, X_mc, Z_mc, x0, P0):
    """The NEES of candidate filters on draws from the model (:func:`simulate_model`).

    Parameters
    ----------
    candidates : dict
        ``{label: model}``.
    X_mc, Z_mc : numpy.ndarray
        True states (runs, steps, 4) and measurements (runs, steps, 2).
    x0, P0
        The filters' start.

    Returns
    -------
    table : pandas.DataFrame
        Per filter: the time-averaged mean NEES (4 expected), the share of steps inside the
        95 % bounds, consistent or not, and the NEES of the velocities alone (2 expected).
    tests : dict
        ``{label: imulib.kalman.NEES}`` (the per-step means for
        :func:`~imulib.chapters.kalman_cv_plots.plot_nees`).
    """
    rows, tests = [], {}
    for label, m in candidates.items():
        batch = kalman.run_many(m, Z_mc, x0=x0, P0=P0)
        test = tests[label] = kalman.nees(X_mc, batch)
        vel = [1, 3]  # the velocity states alone: e_vᵀ P_vv⁻¹ e_v, 2 expected
        e_v = X_mc[..., vel] - batch.x[..., vel]
        P_vv = batch.P[:, vel][:, :, vel]
        nees_v = np.einsum("rki,rki->rk", e_v, np.linalg.solve(P_vv[None], e_v[..., None])[..., 0])
        rows.append(
            {
                "filter": label,
                "time-averaged mean NEES (4 expected)": round(float(test.mean.mean()), 3),
                "share of steps inside the 95 % bounds": round(test.fraction_inside, 3),
                "consistent": test.consistent,
                "velocities only (2 expected)": round(float(nees_v.mean()), 3),
            }
        )
    return pd.DataFrame(rows).set_index("filter"), tests
