"""``imulib kalman``: the constant-velocity or Wiener Kalman filter on measured columns."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from .common import (
    CliError,
    add_input_options,
    channel_warnings,
    numeric_column,
    positive,
    read_input,
    report_input,
    sample_times,
    warn,
)
from .outputs import (
    FIGURE_FORMATS,
    check_outputs,
    figure_title,
    print_json,
    pyplot,
    save_figure,
    write_csv,
    writing,
)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """The ``kalman`` sub-command and its options."""
    p = sub.add_parser("kalman", help="run the CV or Wiener Kalman filter on a log")
    p.add_argument("file")
    add_input_options(p)
    p.add_argument(
        "--column", action="append", required=True,
        help="measured column, once per axis (e.g. --column ax_mps2 --column ay_mps2)",
    )  # fmt: skip
    p.add_argument("--model", choices=("cv", "wiener"), default="wiener")
    p.add_argument(
        "--measure", help="measured quantity (cv: velocity/position; wiener: acceleration)"
    )
    p.add_argument("--q", type=positive, default=1e-3, help="process noise (spectral density)")
    p.add_argument("--r", type=positive, default=1e-2, help="measurement noise variance")
    p.add_argument("--q-form", choices=("continuous", "discrete"), default="continuous")
    p.add_argument("--p0", type=positive, default=1.0, help="initial covariance (× identity)")
    p.add_argument("-o", "--output", help="figure of the estimates (.png, .pdf, .svg)")
    p.add_argument("--csv", help="CSV of the estimates and their standard deviations")
    p.set_defaults(func=run)


def run(args):
    from .. import kalman, models

    out = check_outputs(args, [args.file], output=(args.output, FIGURE_FORMATS),
                        csv=(args.csv, (".csv",)))  # fmt: skip
    df = read_input(args.file, args)
    sampling = report_input(df, args)
    columns = args.column
    z = np.column_stack([numeric_column(df, c, args.file) for c in columns])
    warnings = channel_warnings(df, columns, [])
    t = sample_times(df, sampling)
    rate = sampling.nominal_rate_hz
    # Time is data: a record that is not uniform is filtered with each step's own interval.
    dt_s = None if sampling.uniform else np.diff(t, prepend=t[0] - 1.0 / rate)
    steps = (f"uniform steps of {1e3 / rate:.6g} ms" if dt_s is None else
             "time-varying steps: F and Q from each interval of the timestamps")  # fmt: skip
    build, default_measure = {
        "cv": (models.constant_velocity, "velocity"),
        "wiener": (models.constant_acceleration, "acceleration"),
    }[args.model]
    model = build(
        1.0 / rate, args.q, args.r, axes=len(columns), measure=args.measure or default_measure,
        q_form=args.q_form,
    )  # fmt: skip
    for message in kalman.precision_warnings(model, args.p0, args.q, names=("--p0", "--q")):
        warn(warnings, message)
    n = model.F.shape[0]
    result = kalman.run(
        model, z if len(columns) > 1 else z[:, 0], x0=np.zeros(n), P0=np.eye(n) * args.p0,
        dt_s=dt_s,
    )  # fmt: skip
    std = np.sqrt(np.einsum("kii->ki", np.asarray(result.P)))
    if not (np.isfinite(result.x).all() and np.isfinite(std).all()):
        raise CliError(
            f"{args.file}: the filter's estimates overflowed (non-finite values); "
            f"--p0 {args.p0:g} and --q {args.q:g} are too large for float64"
        )
    names = list(model.state_names)
    table = pd.DataFrame({"t_s": t})
    for j, c in enumerate(columns):
        table[f"z_{c}"] = z[:, j]
    for i, name in enumerate(names):
        table[name] = result.x[:, i]
        table[f"std_{name}"] = std[:, i]
    with writing(args) as outputs:  # the CSV and the figure: both or neither
        if out["csv"]:
            write_csv(outputs, table, out["csv"], index=False)
        if out["output"]:
            _plot_kalman(outputs, t, table, names, out["output"],
                         f"{Path(args.file).name}: {args.model}")  # fmt: skip
    summary = {
        "model": args.model,
        "state_names": names,
        "rate_hz": rate,
        "steps": steps,
        "n": len(t),
        "final_state": result.x[-1],
        "final_std": std[-1],
        "mean_nis": float(np.nanmean(result.nis)),
        "method": result.method,
        "sampling": sampling,
        "warnings": warnings,
    }
    verdict = kalman.nis(result)
    summary["nis_bounds"] = [verdict.lower, verdict.upper]
    summary["model_fits"] = bool(verdict.consistent)
    if not verdict.consistent:
        summary["verdict"] = (
            f"the model does not fit this data: mean NIS {verdict.mean:.3g} is outside its "
            f"95 % chi-square bounds [{verdict.lower:.3g}, {verdict.upper:.3g}]"
        )
        print(f"imulib: {summary['verdict']}", file=sys.stderr)
    if args.json:
        print_json(summary)
    elif not args.quiet:
        print(f"imulib: {steps}", file=sys.stderr)
        for name, value, s in zip(names, result.x[-1], std[-1], strict=True):
            print(f"{name:>3} = {value: .6g} ± {s:.3g}")
        print(f"mean NIS = {summary['mean_nis']:.3f} (expected {z.shape[1]})")


#: Unit of a Kalman state by its name's prefix: x, vx, ax (position, velocity, acceleration).
_STATE_UNITS = {"": "m", "v": "m/s", "a": "m/s²"}


def _plot_kalman(outputs, t, table, names, path, title):
    fig, axes = pyplot().subplots(
        len(names), 1, figsize=(7, 1.6 * len(names) + 0.6), sharex=True, squeeze=False
    )
    axes = axes[:, 0]
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, table[name], lw=1)
        s = table[f"std_{name}"]
        ax.fill_between(t, table[name] - s, table[name] + s, alpha=0.3)
        ax.set_ylabel(f"{name} [{_STATE_UNITS.get(name[:-1] if len(name) > 1 else '', 'm')}]")
    axes[0].set_title(figure_title(title))
    axes[-1].set_xlabel("time [s]")
    save_figure(outputs, fig, path)
