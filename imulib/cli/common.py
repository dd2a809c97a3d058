"""What every ``imulib`` sub-command shares on the way in: errors, option checks, input
reading and the report of what was read.

Inputs are only read (:func:`read_input`: any format of :func:`imulib.read_log`, or a CSV
with a header row); reports and warnings go to standard error. A :class:`CliError` exits with
status 1, a :class:`UsageError` with 2. The outputs are :mod:`imulib.cli.outputs`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ..channels import channel_problems
from ..inputs import STDIN, read_table
from ..logs import FORMATS, _fields_for, read_log, stream_log
from ..sampling import Sampling, check_nominal_rate_hz, describe_sampling

_SENSOR_OPTIONS = ("accel", "gyro", "mag")


class CliError(Exception):
    """A failure to report on stderr with exit status 1."""


class UsageError(CliError):
    """A command line that cannot be right whatever the data: exit status 2, like argparse."""


def input_file(path) -> Path:
    if os.fspath(path) == STDIN:  # standard input: the readers read it
        return Path(path)
    path = Path(path)
    if not path.exists():
        raise CliError(f"file not found: {path}")
    if path.is_dir():
        raise CliError(f"{path}: is a directory, not a file")
    if not os.access(path, os.R_OK):
        raise CliError(f"{path}: not readable (permission denied)")
    return path


# --- input ---------------------------------------------------------------------------------


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def rate_option(text: str) -> float:
    try:
        return check_nominal_rate_hz(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_input_options(p, *, sensor_options=True):
    p.add_argument(
        "--format", choices=("csv", *FORMATS), help="input format (default: csv for *.csv)"
    )
    p.add_argument("--rate", type=rate_option, metavar="HZ",
                   help="sample rate in Hz: needed for logs without timestamps; with timestamps "
                        "it must agree with them")  # fmt: skip
    p.add_argument("--columns", help="column names of a 'columns' log, comma-separated")
    p.add_argument("--lenient", action="store_true", help="skip bad lines and report them")
    p.add_argument("--sensor", help="board of a robot-mat file: LSM9DS0, MPU6050RM3100, …")
    for role in _SENSOR_OPTIONS if sensor_options else ():
        example = {"accel": "LSM303D-accel", "gyro": "L3GD20H-gyro", "mag": "LSM303D-mag"}[role]
        p.add_argument(f"--{role}", metavar="SENSOR", help=f"{role} sensor, e.g. {example}")
        p.add_argument(f"--{role}-full-scale", type=positive, metavar="FS")


def _sensor_kwargs(args):
    out = {}
    for role in _SENSOR_OPTIONS:
        if getattr(args, role, None):
            out[role] = getattr(args, role)
        fs = getattr(args, f"{role}_full_scale", None)
        if fs is not None:
            out[f"{role}_full_scale"] = int(fs) if float(fs).is_integer() else fs
    return out


def _format_options(args, fmt) -> list | None:
    """Refuse (usage error) the input options that ``fmt`` would ignore, and bad ``--columns``;
    return the column names of a ``columns`` log."""
    columns = None
    used = {"csv": set(), "robot-mat": {"--sensor", "--lenient"}}.get(fmt)
    if used is None:  # a read_log text format: the sensors of the fields it has
        if fmt == "columns":
            if not args.columns:
                raise UsageError("--format columns needs --columns NAME,NAME,... (every column)")
            columns = [c.strip() for c in args.columns.split(",")]
        try:
            fields = _fields_for(fmt, columns, True)
        except ValueError as e:
            raise UsageError(f"--columns {args.columns!r}: {e}") from None
        roles = {f.role for f in fields if f.role}
        used = {"--lenient", "--columns"} if fmt == "columns" else {"--lenient"}
        used |= {f"--{r}{s}" for r in roles for s in ("", "-full-scale")}
    given = ["--columns", "--lenient", "--sensor"]
    given += [f"--{r}{s}" for r in _SENSOR_OPTIONS for s in ("", "-full-scale")]
    given = [o for o in given if getattr(args, o[2:].replace("-", "_"), None) not in (None, False)]
    ignored = [o for o in given if o not in used]
    if ignored:
        takes = ", ".join(sorted(used)) or "none of them"
        raise UsageError(
            f"{', '.join(ignored)}: not used by --format {fmt} (it takes {takes}); "
            "leave it out rather than have it ignored"
        )
    return columns


def read_input(path, args, progress_label=None) -> pd.DataFrame:
    """Read a log or CSV; ``df.attrs["sampling"]`` always holds its :class:`Sampling`."""
    path = input_file(path)
    fmt = args.format or ("csv" if path.suffix.lower() == ".csv" else None)
    if fmt is None:
        raise CliError(f"{path}: give --format (one of csv, {', '.join(FORMATS)})")
    columns = _format_options(args, fmt)
    if fmt == "csv":
        df = read_table(path)  # the header's columns exactly; errors name the file and line
        if len(df) == 0:
            raise CliError(f"{path}: no data rows")
        try:
            if "t_s" in df:
                t = numeric_column(df, "t_s", path)
                sampling = describe_sampling(t, rate_hz=args.rate, line=df.attrs["line"])
            elif args.rate is not None:
                t = np.arange(len(df)) / args.rate
                sampling = describe_sampling(t, rate_hz=args.rate, timestamped=False)
            else:
                raise CliError(f"{path}: no time column t_s; give --rate HZ")
        except ValueError as e:
            raise CliError(f"{path}: {e}") from None
        df.attrs["sampling"] = sampling
        df.attrs["rate_hz"] = sampling.nominal_rate_hz
        return df
    if fmt == "robot-mat":
        if not args.sensor:
            raise CliError(
                f"{path}: robot-mat needs --sensor (LSM9DS0, MPU6050RM3100, MPU6500RM3100, MPU9150)"
            )
        return read_log(path, fmt, sensor=args.sensor, rate_hz=args.rate, strict=not args.lenient)
    return read_log(path, fmt, **_log_options(args, columns, progress_label))


def _log_options(args, columns, progress_label):
    """The keyword arguments of read_log / stream_log for a text log."""
    progress = Progress(progress_label, not args.quiet) if progress_label else None
    return dict(rate_hz=args.rate, strict=not args.lenient, columns=columns, progress=progress,
                **_sensor_kwargs(args))  # fmt: skip


def streams(path, args) -> bool:
    """Whether :func:`stream_input` can read ``path``: a text log file without timestamps,
    with ``--rate`` (anything else, and every error, is :func:`read_input`'s)."""
    if os.fspath(path) == STDIN or args.format in (None, "csv", "robot-mat") or not args.rate:
        return False
    input_file(path)
    fields = _fields_for(args.format, _format_options(args, args.format), True)
    return not any(f.kind == "time" for f in fields)


def stream_input(path, args, sink, progress_label=None) -> dict:
    """:func:`read_input` of a log that :func:`streams`, its rows handed to ``sink`` a block
    at a time (:func:`imulib.logs.stream_log`); returns the attrs read_input's frame would have."""
    columns = _format_options(args, args.format)
    return stream_log(path, args.format, sink, **_log_options(args, columns, progress_label))


def numeric_column(df: pd.DataFrame, name: str, path) -> np.ndarray:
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


def sample_times(df: pd.DataFrame, sampling: Sampling) -> np.ndarray:
    if "t_s" in df:
        return df["t_s"].to_numpy(dtype=np.float64)
    return np.arange(len(df)) / sampling.nominal_rate_hz


# --- reporting -----------------------------------------------------------------------------


def report_input(df, args, name=None) -> Sampling:
    """Print what was skipped and the sampling verdict (stderr); return the Sampling."""
    return report_attrs(df.attrs, args, name)


def report_attrs(attrs, args, name=None) -> Sampling:
    """:func:`report_input` of a record's ``attrs`` (a streamed log's)."""
    prefix = f"imulib: {name}: " if name else "imulib: "
    skipped = attrs.get("skipped", [])
    sampling = attrs["sampling"]
    if not args.quiet:
        if skipped:
            lines = ", ".join(str(s["line"]) for s in skipped[:20])
            more = f" (+{len(skipped) - 20} more)" if len(skipped) > 20 else ""
            print(f"{prefix}skipped {len(skipped)} bad line(s): {lines}{more}", file=sys.stderr)
        print(f"{prefix}{sampling.summary()}", file=sys.stderr)
        for note in attrs.get("notes", []):  # what a reader normalised (robot-mat: q)
            print(f"{prefix}{note}", file=sys.stderr)
    return sampling


def warn(warnings: list, message: str) -> None:
    """A plausibility warning: always on stderr (even with --quiet) and in --json."""
    warnings.append(message)
    print(f"imulib: warning: {message}", file=sys.stderr)


def channel_warnings(df, columns, warnings: list) -> list:
    """Warn about saturated and dead channels (:func:`imulib.channels.channel_problems`)."""
    for problem in channel_problems(df, columns):
        warn(warnings, problem)
    return warnings


class Progress:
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
