"""``imulib`` on the command line: decode a log, Allan deviation, a Kalman run, calibration.

Every sub-command reads any log format of :func:`imulib.read_log` (``--format pololu`` …)
or a CSV file with a header row (``--format csv``, the default for ``*.csv``), and writes
its result as files (PNG, CSV) and, with ``--json``, one JSON object on standard output for
scripts. Errors go to standard error with a non-zero exit status: 1 for bad input (the
message names the file, line and field of a corrupt log), 2 for a usage error.

Examples::

    imulib decode my.log --format pololu --rate 10 -o my.csv
    imulib allan my.csv --column az_mps2 --rate 10 --json
    imulib kalman my.csv --column ax_mps2 --column ay_mps2 --rate 10 --model wiener -o k.png
    imulib calibrate xp.log xm.log yp.log ym.log zp.log zm.log --format pololu --rate 10
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from .logs import FORMATS, LogFormatError, read_log
from .units import STANDARD_GRAVITY_MPS2

__all__ = ["main"]

_SENSOR_OPTIONS = ("accel", "gyro", "mag")


class CliError(Exception):
    """A failure to report on stderr with exit status 1."""


# --- input ---------------------------------------------------------------------------------


def _add_input_options(p, *, rate_required=False):
    p.add_argument(
        "--format", choices=("csv", *FORMATS), help="input format (default: csv for *.csv)"
    )
    p.add_argument("--rate", type=float, required=rate_required, metavar="HZ",
                   help="sample rate in Hz (needed for logs without timestamps)")  # fmt: skip
    p.add_argument("--columns", help="column names of a 'columns' log, comma-separated")
    p.add_argument("--lenient", action="store_true", help="skip bad lines and report them")
    for role in _SENSOR_OPTIONS:
        p.add_argument(f"--{role}", metavar="SENSOR", help=f"{role} sensor, e.g. LSM303D-{role}")
        p.add_argument(f"--{role}-full-scale", type=float, metavar="FS")


def _sensor_kwargs(args):
    out = {}
    for role in _SENSOR_OPTIONS:
        if getattr(args, role):
            out[role] = getattr(args, role)
        fs = getattr(args, f"{role}_full_scale")
        if fs is not None:
            out[f"{role}_full_scale"] = int(fs) if float(fs).is_integer() else fs
    return out


def _read_input(path, args) -> pd.DataFrame:
    path = Path(path)
    fmt = args.format or ("csv" if path.suffix.lower() == ".csv" else None)
    if fmt is None:
        raise CliError(f"{path}: give --format (one of csv, {', '.join(FORMATS)})")
    if fmt == "csv":
        if not path.exists():
            raise CliError(f"file not found: {path}")
        df = pd.read_csv(path)
        df.attrs["skipped"] = []
        return df
    columns = args.columns.split(",") if args.columns else None
    return read_log(
        path, fmt, rate_hz=args.rate, strict=not args.lenient, columns=columns,
        **_sensor_kwargs(args),
    )  # fmt: skip


def _column(df: pd.DataFrame, name: str, path) -> np.ndarray:
    if name not in df:
        raise CliError(f"{path}: no column {name!r}; columns are {', '.join(map(str, df.columns))}")
    x = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        line = int(df.attrs["line"][bad[0]]) if "line" in df.attrs else int(bad[0]) + 2
        raise CliError(
            f"{path}, line {line}, field {name!r}: {bad.size} non-numeric or missing value(s); "
            "nothing is dropped silently: clean the file or use a log format with --lenient"
        )
    return x


def _rate(df: pd.DataFrame, args, path) -> float:
    if args.rate is not None:
        return args.rate
    if "t_s" in df and len(df) > 1:
        dt = np.diff(df["t_s"].to_numpy())
        return float(f"{1.0 / np.median(dt):.9g}")  # the nominal rate, not its float noise
    raise CliError(f"{path}: no time column t_s; give --rate HZ")


def _json_safe(value):
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_json(obj) -> None:
    json.dump(_json_safe(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


def _report_skipped(df, quiet):
    skipped = df.attrs.get("skipped", [])
    if skipped and not quiet:
        lines = ", ".join(str(s["line"]) for s in skipped[:20])
        more = f" (+{len(skipped) - 20} more)" if len(skipped) > 20 else ""
        print(f"imulib: skipped {len(skipped)} bad line(s): {lines}{more}", file=sys.stderr)


class _Progress:
    """A one-line progress bar on stderr, only on a terminal and without --quiet."""

    def __init__(self, label, enabled):
        self.label, self.enabled, self.last = label, enabled and sys.stderr.isatty(), -1

    def __call__(self, fraction):
        if not self.enabled:
            return
        pct = int(100 * fraction)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r{self.label} [{bar:<25}] {pct:3d}%")
            if pct >= 100:
                sys.stderr.write("\n")
            sys.stderr.flush()


# --- sub-commands --------------------------------------------------------------------------


def _cmd_decode(args):
    df = _read_input(args.log, args)
    _report_skipped(df, args.quiet)
    out = Path(args.output)
    if out.suffix.lower() == ".parquet":
        try:
            df.to_parquet(out, index=False)
        except ImportError as e:
            raise CliError(f"writing Parquet needs pyarrow, which is not installed ({e})") from None
    else:
        df.to_csv(out, index=False, float_format="%.9g")
    if args.json:
        _print_json({"output": str(out), "rows": len(df), "columns": list(df.columns),
                     "skipped": df.attrs.get("skipped", []), "gaps": df.attrs.get("gaps", []),
                     "wraps": df.attrs.get("wraps", [])})  # fmt: skip
    elif not args.quiet:
        print(f"wrote {out}: {len(df)} rows, columns {', '.join(df.columns)}", file=sys.stderr)


def _parse_taus(text):
    if text in ("octave", "decade", "all"):
        return text
    try:
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise CliError(
            f"--taus must be octave, decade, all or a list like 0.1,1,10: {text!r}"
        ) from None


STREAM_THRESHOLD = 20_000_000  # samples: above this, stream with a progress bar


def _cmd_allan(args):
    from . import allan

    df = _read_input(args.file, args)
    _report_skipped(df, args.quiet)
    x = _column(df, args.column, args.file)
    rate = _rate(df, args, args.file)
    taus = _parse_taus(args.taus)
    unit = args.unit if args.unit is not None else _unit_of(args.column)
    if x.size > STREAM_THRESHOLD:
        result = allan.adev_stream(
            x, rate, taus, unit=unit, progress=_Progress("allan", not args.quiet)
        )
    else:
        result = allan.adev(x, rate, taus, unit=unit)
    terms = allan.noise_terms(result).to_frame()
    table = pd.DataFrame(
        {"tau_s": result.tau_s, "adev": result.adev, "lo": result.lo, "hi": result.hi,
         "n": result.n}
    )  # fmt: skip
    if args.csv:
        table.to_csv(args.csv, index=False, float_format="%.9g")
    if args.output:
        _plot_allan(result, args.output, f"{Path(args.file).name}: {args.column}")
    if args.json:
        _print_json({"tau_s": result.tau_s, "adev": result.adev, "lo": result.lo,
                     "hi": result.hi, "n": result.n, "unit": unit, "rate_hz": rate,
                     "n_samples": int(x.size),
                     "noise_terms": terms.reset_index().to_dict(orient="records")})  # fmt: skip
    else:
        with pd.option_context("display.width", 120, "display.max_columns", 20):
            print(table.to_string(index=False))
            print()
            print(terms.to_string())


def _unit_of(column: str) -> str:
    for suffix, unit in (("_mps2", "m/s^2"), ("_rads", "rad/s"), ("_T", "T")):
        if column.endswith(suffix):
            return unit
    return ""


def _pyplot():
    """pyplot on the file-only Agg backend, in the compendium's style (imported on demand:
    decode and --json runs need no Matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import use_style

    use_style()
    return plt


def _save(fig, path):
    from .plotting import close, save_figure

    path = Path(path)
    save_figure(fig, path.with_suffix("").name, path.parent)
    close(fig)


def _plot_allan(result, path, title):
    fig, ax = _pyplot().subplots()
    ax.loglog(result.tau_s, result.adev, "o-", ms=3, label="overlapping ADEV")
    ax.fill_between(result.tau_s, result.lo, result.hi, alpha=0.3, label="68 % interval")
    ax.set_xlabel("averaging time τ [s]")
    ax.set_ylabel(f"σ(τ) [{result.unit or 'input units'}]")
    ax.set_title(title)
    ax.legend()
    _save(fig, path)


def _cmd_kalman(args):
    from . import kalman, models

    df = _read_input(args.file, args)
    _report_skipped(df, args.quiet)
    columns = args.column
    z = np.column_stack([_column(df, c, args.file) for c in columns])
    rate = _rate(df, args, args.file)
    dt = 1.0 / rate
    axes = len(columns)
    build, default_measure = {
        "cv": (models.constant_velocity, "velocity"),
        "wiener": (models.constant_acceleration, "acceleration"),
    }[args.model]
    model = build(
        dt, args.q, args.r, axes=axes, measure=args.measure or default_measure, q_form=args.q_form
    )
    n = model.F.shape[0]
    x0 = np.zeros(n)
    P0 = np.eye(n) * args.p0
    result = kalman.run(model, z if axes > 1 else z[:, 0], x0=x0, P0=P0)
    t = df["t_s"].to_numpy() if "t_s" in df else np.arange(len(df)) * dt
    names = list(model.state_names)
    std = np.sqrt(np.einsum("kii->ki", np.asarray(result.P)))
    table = pd.DataFrame({"t_s": t})
    for j, c in enumerate(columns):
        table[f"z_{c}"] = z[:, j]
    for i, name in enumerate(names):
        table[name] = result.x[:, i]
        table[f"std_{name}"] = std[:, i]
    if args.csv:
        table.to_csv(args.csv, index=False, float_format="%.9g")
    if args.output:
        _plot_kalman(t, table, names, args.output, f"{Path(args.file).name}: {args.model}")
    summary = {
        "model": args.model,
        "state_names": names,
        "rate_hz": rate,
        "n": len(t),
        "final_state": result.x[-1],
        "final_std": std[-1],
        "mean_nis": float(np.mean(result.nis)),
        "method": result.method,
    }
    if args.json:
        _print_json(summary)
    elif not args.quiet:
        for name, value, s in zip(names, result.x[-1], std[-1], strict=True):
            print(f"{name:>3} = {value: .6g} ± {s:.3g}")
        print(f"mean NIS = {summary['mean_nis']:.3f} (expected {z.shape[1]})")


def _plot_kalman(t, table, names, path, title):
    fig, axes = _pyplot().subplots(
        len(names), 1, figsize=(7, 1.6 * len(names) + 0.6), sharex=True, squeeze=False
    )
    axes = axes[:, 0]
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, table[name], lw=1)
        s = table[f"std_{name}"]
        ax.fill_between(t, table[name] - s, table[name] + s, alpha=0.3)
        ax.set_ylabel(name)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    _save(fig, path)


def _cmd_calibrate(args):
    from . import calibration

    if len(args.files) != 6:
        order = " ".join(calibration.SIX_POSITIONS)
        raise CliError(f"calibrate needs six files, in the order {order} (axis up)")
    measured = {}
    for position, file in zip(calibration.SIX_POSITIONS, args.files, strict=True):
        df = _read_input(file, args)
        _report_skipped(df, args.quiet)
        cols = [f"a{a}_mps2" for a in "xyz"]
        measured[position] = np.column_stack([_column(df, c, file) for c in cols])
    result = calibration.six_position(measured, g_mps2=args.g)
    frame = result.to_frame()
    if args.csv:
        frame.to_csv(args.csv, float_format="%.9g")
    if args.json:
        _print_json({"parameters": frame.reset_index().to_dict(orient="records"),
                     "residual_rms": getattr(result, "residual_rms", None)})  # fmt: skip
    else:
        print(frame.to_string())


# --- parser --------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="imulib", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run 'imulib COMMAND --help' for a command's options.",
    )  # fmt: skip
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("decode", help="any supported log -> CSV/Parquet in SI units")
    p.add_argument("log")
    _add_input_options(p)
    p.add_argument("-o", "--output", required=True, help="output file (.csv or .parquet)")
    p.set_defaults(func=_cmd_decode)

    p = sub.add_parser("allan", help="Allan deviation with intervals and noise coefficients")
    p.add_argument("file")
    _add_input_options(p)
    p.add_argument("--column", required=True, help="column to analyse, e.g. az_mps2")
    p.add_argument("--taus", default="octave", help="octave, decade, all or a list 0.1,1,10 (s)")
    p.add_argument("--unit", help="unit of the column (default from its name: m/s^2, rad/s)")
    p.add_argument("-o", "--output", help="PNG of the Allan deviation")
    p.add_argument("--csv", help="CSV of tau_s, adev, lo, hi, n")
    p.set_defaults(func=_cmd_allan)

    p = sub.add_parser("kalman", help="run the CV or Wiener Kalman filter on a log")
    p.add_argument("file")
    _add_input_options(p)
    p.add_argument(
        "--column", action="append", required=True,
        help="measured column, once per axis (e.g. --column ax_mps2 --column ay_mps2)",
    )  # fmt: skip
    p.add_argument("--model", choices=("cv", "wiener"), default="wiener")
    p.add_argument(
        "--measure", help="measured quantity (cv: velocity/position; wiener: acceleration)"
    )
    p.add_argument("--q", type=float, default=1e-3, help="process noise (spectral density)")
    p.add_argument("--r", type=float, default=1e-2, help="measurement noise variance")
    p.add_argument("--q-form", choices=("continuous", "discrete"), default="continuous")
    p.add_argument("--p0", type=float, default=1.0, help="initial covariance (× identity)")
    p.add_argument("-o", "--output", help="PNG of the estimates")
    p.add_argument("--csv", help="CSV of the estimates and their standard deviations")
    p.set_defaults(func=_cmd_kalman)

    p = sub.add_parser("calibrate", help="six-position calibration -> parameter table")
    p.add_argument("files", nargs="+", help="six static logs: +x -x +y -y +z -z (axis up)")
    _add_input_options(p)
    p.add_argument(
        "--g", type=float, default=STANDARD_GRAVITY_MPS2, help="local gravity, m/s² (default g0)"
    )
    p.add_argument("--csv", help="CSV of the parameter table")
    p.set_defaults(func=_cmd_calibrate)

    for action in sub.choices.values():
        action.add_argument("--json", action="store_true", help="print one JSON object")
        action.add_argument("-q", "--quiet", action="store_true", help="no progress or notes")
    return parser


def _version() -> str:
    from . import __version__

    return f"imulib {__version__}"


def main(argv=None) -> int:
    """Entry point of the ``imulib`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        args.func(args)
    except LogFormatError as e:
        print(f"imulib: error: {e}", file=sys.stderr)
        return 1
    except (CliError, ValueError, TypeError, FileNotFoundError, KeyError) as e:
        print(f"imulib: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
