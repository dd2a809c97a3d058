"""``imulib`` on the command line: decode a log, Allan deviation, a Kalman run, calibration.

Every sub-command reads any log format of :func:`imulib.read_log` (``--format pololu`` …)
or a CSV file with a header row (``--format csv``, the default for ``*.csv``), and writes
its result as files (PNG, CSV) and, with ``--json``, one JSON object on standard output for
scripts. Errors go to standard error with a non-zero exit status: 1 for bad input (the
message names the file, line and field of a corrupt log), 2 for a usage error (also an option
the chosen format would ignore), 130 / 143 after SIGINT / SIGTERM. Outputs are written by
:mod:`imulib.files`: all of a command's or none, never over a file that exists.

Examples::

    imulib decode my.log --format pololu --rate 10 -o my.csv
    imulib allan my.csv --column az_mps2 --rate 10 --json
    imulib kalman my.csv --column ax_mps2 --column ay_mps2 --rate 10 --model wiener -o k.png
    imulib calibrate xp.log xm.log yp.log ym.log zp.log zm.log --format pololu --rate 10

(About 950 lines, over the project's ~500: one sub-command is a screenful next to the
others, sharing the input, output and reporting helpers at the top; a package would scatter
them.)
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from .channels import channel_problems
from .files import Interrupted, OutputExists, Outputs, exit_on_signals
from .inputs import STDIN, read_table
from .logs import FORMATS, LogFormatError, _fields_for, read_log
from .sampling import (
    GAP_FACTOR,
    Sampling,
    check_nominal_rate_hz,
    describe_sampling,
    resample_uniform,
)
from .units import STANDARD_GRAVITY_MPS2

__all__ = ["main"]

_SENSOR_OPTIONS = ("accel", "gyro", "mag")


class CliError(Exception):
    """A failure to report on stderr with exit status 1."""


class UsageError(CliError):
    """A command line that cannot be right whatever the data: exit status 2, like argparse."""


# --- files: inputs are only read; outputs are checked first and written atomically ----------

FIGURE_FORMATS = (".png", ".pdf", ".svg")
# Metadata that would make two runs' bytes differ.
_NO_DATES = {".png": {"Software": None}, ".pdf": {"CreationDate": None}, ".svg": {"Date": None}}


def _input_file(path) -> Path:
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


def _check_outputs(args, inputs, **outputs) -> dict:
    """Check every output path before any work: {option: Path or None}.

    Refused: an output that is one of the inputs, the same path twice, an existing file
    without ``--force``, a directory, a missing or unwritable parent directory, a suffix the
    option cannot write.
    """
    checked, seen = {}, {}
    inputs = [Path(p).resolve() for p in inputs]
    for option, (value, suffixes) in outputs.items():
        if value is None:
            checked[option] = None
            continue
        path = Path(value)
        resolved = path.resolve()
        flag = "-o" if option == "output" else f"--{option}"
        if resolved in inputs:
            raise CliError(f"{path}: is an input of this command; refusing to overwrite it")
        if resolved in seen:
            raise CliError(f"{path}: given for both {seen[resolved]} and {flag}")
        seen[resolved] = flag
        parent = resolved.parent
        if path.is_dir():
            raise CliError(f"{path}: is a directory; give a file name")
        if path.suffix.lower() not in suffixes:
            raise CliError(f"{path}: {flag} writes {', '.join(suffixes)} files")
        if not parent.is_dir():
            raise CliError(f"{path}: directory {parent} does not exist")
        if not os.access(parent, os.W_OK):
            raise CliError(f"{path}: cannot write in {parent} (permission denied)")
        if path.exists() and not args.force:
            raise CliError(f"{path}: exists; use --force to overwrite it")
        if path.suffix.lower() == ".parquet" and importlib.util.find_spec("pyarrow") is None:
            raise CliError(f"{path}: writing Parquet needs pyarrow, which is not installed "
                           "(pip install pyarrow, or write .csv)")  # fmt: skip
        checked[option] = path
    return checked


@contextmanager
def _writing(args):
    """The outputs of one command (:class:`imulib.files.Outputs`): all written to temporary
    files, then moved into place together, never over a file that appeared meanwhile unless
    ``--force``; a failure or a signal leaves none of them."""
    try:
        with Outputs(overwrite=args.force) as outputs:
            yield outputs
    except OutputExists as e:
        raise CliError(f"{e.filename}: {e.strerror}") from None
    except OSError as e:  # the move itself failed (a directory made there meanwhile, say)
        target = e.filename2 or e.filename
        if target is None:
            raise
        raise CliError(f"{target}: could not be moved into place ({e.strerror or e})") from None


def _write(outputs: Outputs, path: Path, write) -> None:
    """``write(tmp)`` the content of ``path``; name ``path`` (not the temporary) on failure."""
    try:
        tmp = outputs.path(path)
    except OSError as e:
        raise CliError(f"{path}: cannot write there ({e.strerror or e})") from None
    try:
        write(tmp)
    except OSError as e:  # a full disk, say
        raise CliError(f"{path}: could not be written ({e.strerror or e})") from None


_CSV_ROWS = 20_000  # rows formatted at a time by _write_table (a few MB of text)


def _write_csv(outputs: Outputs, frame: pd.DataFrame, path: Path, **kwargs) -> None:
    """Write ``frame`` as one of ``outputs``; floats as their shortest exact repr (they read
    back bit for bit: no %.9g, which made 100 timestamps after 11.6 days of uptime 11)."""
    if kwargs == {"index": False} and all(d == np.float64 for d in frame.dtypes):
        _write(outputs, path, lambda tmp: _write_table(frame, tmp))
    else:
        _write(outputs, path, lambda tmp: frame.to_csv(tmp, **kwargs))


def _write_table(frame: pd.DataFrame, path: Path) -> None:
    """A float64 table as CSV, ``_CSV_ROWS`` rows at a time: the same text as
    ``to_csv(index=False)`` (repr of each float, "" for NaN) in bounded memory, and faster
    (25 s against 33 s for the bench's 2 million rows of 7 columns)."""
    columns = [frame[c].to_numpy() for c in frame.columns]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(map(str, frame.columns)) + "\n")
        for start in range(0, len(frame), _CSV_ROWS):
            text = [_reprs(col[start : start + _CSV_ROWS]) for col in columns]
            fh.write("\n".join(map(",".join, zip(*text, strict=True))))
            fh.write("\n")


def _reprs(values: np.ndarray) -> list:
    text = list(map(repr, values.tolist()))
    for i in np.flatnonzero(np.isnan(values)):
        text[i] = ""
    return text


# --- input ---------------------------------------------------------------------------------


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _rate(text: str) -> float:
    try:
        return check_nominal_rate_hz(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_input_options(p, *, sensor_options=True):
    p.add_argument(
        "--format", choices=("csv", *FORMATS), help="input format (default: csv for *.csv)"
    )
    p.add_argument("--rate", type=_rate, metavar="HZ",
                   help="sample rate in Hz: needed for logs without timestamps; with timestamps "
                        "it must agree with them")  # fmt: skip
    p.add_argument("--columns", help="column names of a 'columns' log, comma-separated")
    p.add_argument("--lenient", action="store_true", help="skip bad lines and report them")
    p.add_argument("--sensor", help="board of a robot-mat file: LSM9DS0, MPU6050RM3100, …")
    for role in _SENSOR_OPTIONS if sensor_options else ():
        example = {"accel": "LSM303D-accel", "gyro": "L3GD20H-gyro", "mag": "LSM303D-mag"}[role]
        p.add_argument(f"--{role}", metavar="SENSOR", help=f"{role} sensor, e.g. {example}")
        p.add_argument(f"--{role}-full-scale", type=_positive, metavar="FS")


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


def _read_input(path, args, progress_label=None) -> pd.DataFrame:
    """Read a log or CSV; ``df.attrs["sampling"]`` always holds its :class:`Sampling`."""
    path = _input_file(path)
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
                t = _column(df, "t_s", path)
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
    progress = _Progress(progress_label, not args.quiet) if progress_label else None
    return read_log(
        path, fmt, rate_hz=args.rate, strict=not args.lenient, columns=columns,
        progress=progress, **_sensor_kwargs(args),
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


def _times(df: pd.DataFrame, sampling: Sampling) -> np.ndarray:
    if "t_s" in df:
        return df["t_s"].to_numpy(dtype=np.float64)
    return np.arange(len(df)) / sampling.nominal_rate_hz


# --- reporting -----------------------------------------------------------------------------


def _json_safe(value):
    if isinstance(value, Sampling):
        return _json_safe(value.to_dict())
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


def _report_input(df, args, name=None) -> Sampling:
    """Print what was skipped and the sampling verdict (stderr); return the Sampling."""
    prefix = f"imulib: {name}: " if name else "imulib: "
    skipped = df.attrs.get("skipped", [])
    sampling = df.attrs["sampling"]
    if not args.quiet:
        if skipped:
            lines = ", ".join(str(s["line"]) for s in skipped[:20])
            more = f" (+{len(skipped) - 20} more)" if len(skipped) > 20 else ""
            print(f"{prefix}skipped {len(skipped)} bad line(s): {lines}{more}", file=sys.stderr)
        print(f"{prefix}{sampling.summary()}", file=sys.stderr)
        for note in df.attrs.get("notes", []):  # what a reader normalised (robot-mat: q)
            print(f"{prefix}{note}", file=sys.stderr)
    return sampling


def _warn(warnings: list, message: str) -> None:
    """A plausibility warning: always on stderr (even with --quiet) and in --json."""
    warnings.append(message)
    print(f"imulib: warning: {message}", file=sys.stderr)


def _channel_warnings(df, columns, warnings: list) -> list:
    """Warn about saturated and dead channels (:func:`imulib.channels.channel_problems`)."""
    for problem in channel_problems(df, columns):
        _warn(warnings, problem)
    return warnings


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
    out = _check_outputs(args, [args.log], output=(args.output, (".csv", ".parquet")))["output"]
    df = _read_input(args.log, args, progress_label="decode")
    sampling = _report_input(df, args)
    warnings = _channel_warnings(df, None, [])
    with _writing(args) as outputs:
        if out.suffix.lower() == ".parquet":
            _write(outputs, out, lambda tmp: df.to_parquet(tmp, index=False))
        else:
            _write_csv(outputs, df, out, index=False)
    if args.json:
        _print_json({"output": str(out), "rows": len(df), "columns": list(df.columns),
                     "skipped": df.attrs.get("skipped", []), "sampling": sampling,
                     "gaps": sampling.gaps, "wraps": sampling.wraps,
                     "warnings": warnings})  # fmt: skip
    elif not args.quiet:
        print(f"wrote {out}: {len(df)} rows, columns {', '.join(df.columns)}", file=sys.stderr)


def _parse_taus(text):
    """``--taus``: a keyword or a list of finite positive τ in s (argparse type: exit 2)."""
    if text in ("octave", "decade", "all"):
        return text
    try:
        taus = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be octave, decade, all or a list like 0.1,1,10 (s), got {text!r}"
        ) from None
    if not (np.isfinite(taus) & (taus > 0)).all():
        raise argparse.ArgumentTypeError(f"τ must be finite and positive (s), got {text!r}")
    return taus


def _check_taus(taus, n_samples: int, rate_hz: float) -> None:
    """A τ list the record cannot have (longer than it, shorter than a sample): usage error."""
    if isinstance(taus, str):
        return
    from .allan._checks import averaging_factors

    longest = float(np.max(taus))
    try:
        if longest * rate_hz > n_samples:  # (before any int(): τ = 1e308 s overflows)
            raise ValueError(
                f"τ = {longest:g} s is longer than the record ({n_samples} samples at "
                f"{rate_hz:g} Hz, {n_samples / rate_hz:g} s)"
            )
        averaging_factors(taus, rate_hz, n_samples, overlapping=True)
    except ValueError as e:
        raise UsageError(f"--taus: {e}") from None


STREAM_THRESHOLD = 20_000_000  # samples: above this, stream with a progress bar


def _uniform_record(t, x, sampling: Sampling, how: str, path):
    """The samples the Allan variance may use, its rate, and a sentence saying what was done.

    The Allan variance assumes uniform sampling (NIST SP 1065 §5.2). ``how``: "refuse" (the
    default), "longest-segment" (the longest stretch without a gap, itself uniform) or
    "resample" (linear interpolation onto a uniform grid at the nominal rate).
    """
    rate = sampling.nominal_rate_hz
    if sampling.uniform:
        return x, rate, f"uniform sampling: analysed at {rate:.9g} Hz"
    if how == "refuse":
        raise CliError(
            f"{path}: the Allan variance needs uniform sampling, and this record is not: "
            f"{sampling.summary().removeprefix('sampling: ')}. Use --irregular longest-segment "
            "(the longest stretch without a gap) or --irregular resample (linear "
            f"interpolation onto a {rate:.6g} Hz grid, which smooths the shortest τ)"
        )
    if how == "resample":
        resampled = resample_uniform(t, x, rate)  # refuses a grid > 10x the samples
        return (
            resampled,
            rate,
            (
                f"resampled by linear interpolation onto a uniform {rate:.9g} Hz grid "
                f"({resampled.size} samples from {t.size}; {sampling.missing} of them fill gaps); "
                "interpolation averages neighbours, so σ at the shortest τ is biased low"
            ),
        )
    cuts = np.flatnonzero(np.diff(t) > GAP_FACTOR / rate) + 1
    starts, stops = np.r_[0, cuts], np.r_[cuts, t.size]
    k = int(np.argmax(stops - starts))
    lo, hi = int(starts[k]), int(stops[k])
    seg = describe_sampling(t[lo:hi], resolution_s=sampling.resolution_s or None)
    if not seg.uniform:
        raise CliError(
            f"{path}: even the longest segment without a gap (samples {lo}-{hi - 1}) is not "
            f"uniform: {seg.summary().removeprefix('sampling: ')}; use --irregular resample"
        )
    return (
        x[lo:hi],
        seg.nominal_rate_hz,
        (
            f"analysed the longest segment without a gap: samples {lo}-{hi - 1} of {t.size} "
            f"({hi - lo} samples, t = {t[lo]:.6g}-{t[hi - 1]:.6g} s) at "
            f"{seg.nominal_rate_hz:.9g} Hz; "
            f"{len(starts)} segment(s) in all"
        ),
    )


# Fewer τ values than terms in the fit, or clusters at the longest τ, make terms unidentifiable.
_MIN_TAUS = 5
_MIN_CLUSTERS = 10


def _allan_warnings(result, terms, n_samples, warnings):
    n_taus = int(result.tau_s.size)
    if n_taus < _MIN_TAUS:
        _warn(warnings, (
            f"only {n_taus} averaging time(s) from {n_samples} samples: five noise terms "
            f"(Q, N, B, K, R) need at least {_MIN_TAUS} τ values to be told apart; the terms "
            "below are not identified by these data"
        ))  # fmt: skip
    few = np.flatnonzero(np.asarray(result.n) < _MIN_CLUSTERS)
    if few.size:
        _warn(warnings, (
            f"{few.size} τ value(s) rest on fewer than {_MIN_CLUSTERS} terms (τ ≥ "
            f"{result.tau_s[few[0]]:.4g} s: n = {int(result.n[few[0]])} … "
            f"{int(result.n[few[-1]])}); their intervals are wide and the noise terms read "
            "there are unreliable"
        ))  # fmt: skip


def _cmd_allan(args):
    from . import allan

    out = _check_outputs(args, [args.file], output=(args.output, FIGURE_FORMATS),
                         csv=(args.csv, (".csv",)))  # fmt: skip
    df = _read_input(args.file, args, progress_label="allan")
    sampling = _report_input(df, args)
    x = _column(df, args.column, args.file)
    warnings = _channel_warnings(df, [args.column], [])
    t = None if sampling.uniform else _times(df, sampling)
    del df  # memory: only the analysed column (and the times of an irregular record) stay
    x, rate, decision = _uniform_record(t, x, sampling, args.irregular, args.file)
    if not args.quiet:
        print(f"imulib: {decision}", file=sys.stderr)
    taus = args.taus
    unit = args.unit if args.unit is not None else _unit_of(args.column)
    if x.size < 3:
        raise CliError(f"{args.file}: {x.size} sample(s); the Allan variance needs at least 3")
    _check_taus(taus, x.size, rate)
    if x.size > STREAM_THRESHOLD:
        result = allan.adev_stream(
            x, rate, taus, unit=unit, progress=_Progress("allan", not args.quiet)
        )
    else:
        result = allan.adev(x, rate, taus, unit=unit)
    terms = allan.noise_terms(result).to_frame()
    _allan_warnings(result, terms, x.size, warnings)
    table = pd.DataFrame(
        {"tau_s": result.tau_s, "adev": result.adev, "lo": result.lo, "hi": result.hi,
         "n": result.n}
    )  # fmt: skip
    with _writing(args) as outputs:  # the CSV and the figure: both or neither
        if out["csv"]:
            _write_csv(outputs, table, out["csv"], index=False)
        if out["output"]:
            _plot_allan(outputs, result, out["output"], f"{Path(args.file).name}: {args.column}")
    if args.json:
        _print_json({"tau_s": result.tau_s, "adev": result.adev, "lo": result.lo,
                     "hi": result.hi, "n": result.n, "unit": unit, "rate_hz": rate,
                     "n_samples": int(x.size), "sampling": sampling, "decision": decision,
                     "warnings": warnings,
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


def _save(outputs: Outputs, fig, path: Path):
    from .plotting import close

    suffix = path.suffix.lower()
    try:
        _write(outputs, path, lambda tmp: fig.savefig(tmp, format=suffix[1:],
                                                      metadata=_NO_DATES[suffix]))  # fmt: skip
    finally:
        close(fig)


def _title(text: str) -> str:
    """A file name as a figure title: its ``$`` are not Matplotlib mathtext."""
    return text.replace("$", r"\$")


def _plot_allan(outputs, result, path, title):
    fig, ax = _pyplot().subplots()
    ax.loglog(result.tau_s, result.adev, "o-", ms=3, label="overlapping ADEV")
    ax.fill_between(result.tau_s, result.lo, result.hi, alpha=0.3, label="68 % interval")
    ax.set_xlabel("averaging time τ [s]")
    ax.set_ylabel(f"σ(τ) [{result.unit or 'input units'}]")
    ax.set_title(_title(title))
    ax.legend()
    _save(outputs, fig, path)


# float64 keeps ~16 digits: a P0 this many times the measurement variance loses them all in
# the first update P − K H P (Bar-Shalom et al. 2001, §5.2.3 on the Joseph form's motivation).
_P0_PRECISION_RATIO = 1e12


def _kalman_warnings(args, model, warnings):
    r_min = float(np.min(np.diag(model.R)))
    ratio = args.p0 / r_min
    if ratio > _P0_PRECISION_RATIO:
        _warn(warnings, (
            f"--p0 {args.p0:g} is {ratio:.3g} × the measurement variance r = {r_min:g}: the "
            "first update subtracts numbers that differ in their 16th digit and the covariance "
            "loses its precision; a P0 a few orders of magnitude above r is uninformative enough"
        ))  # fmt: skip
    q_step = float(np.max(np.diag(model.Q)))
    if q_step / r_min > _P0_PRECISION_RATIO:
        _warn(warnings, (
            f"--q {args.q:g} gives a process noise per step of up to {q_step:.3g}, "
            f"{q_step / r_min:.3g} × r: the filter loses precision (and just follows z)"
        ))  # fmt: skip


def _cmd_kalman(args):
    from . import kalman, models

    out = _check_outputs(args, [args.file], output=(args.output, FIGURE_FORMATS),
                         csv=(args.csv, (".csv",)))  # fmt: skip
    df = _read_input(args.file, args)
    sampling = _report_input(df, args)
    columns = args.column
    z = np.column_stack([_column(df, c, args.file) for c in columns])
    warnings = _channel_warnings(df, columns, [])
    t = _times(df, sampling)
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
    _kalman_warnings(args, model, warnings)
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
    with _writing(args) as outputs:  # the CSV and the figure: both or neither
        if out["csv"]:
            _write_csv(outputs, table, out["csv"], index=False)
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
        _print_json(summary)
    elif not args.quiet:
        print(f"imulib: {steps}", file=sys.stderr)
        for name, value, s in zip(names, result.x[-1], std[-1], strict=True):
            print(f"{name:>3} = {value: .6g} ± {s:.3g}")
        print(f"mean NIS = {summary['mean_nis']:.3f} (expected {z.shape[1]})")


def _cmd_track(args):
    from . import navigation, track_inputs

    inputs = [args.file, *args.noise_from, *([args.calibration] if args.calibration else [])]
    out = _check_outputs(args, inputs, output=(args.output, FIGURE_FORMATS),
                         csv=(args.csv, (".csv",)),
                         write_calibration=(args.write_calibration, (".json",)))  # fmt: skip
    df = _read_input(args.file, args)
    sampling = _report_input(df, args)
    try:
        calibration = (
            track_inputs.read_calibration(_input_file(args.calibration))
            if args.calibration
            else None
        )
        noise = {}
        for path in args.noise_from:
            noise |= track_inputs.noise_from_allan(_input_file(path), sampling.mean_rate_hz)
        given = {"gyro_noise": args.gyro_noise, "accel_noise": args.accel_noise}
        noise |= {k: v for k, v in given.items() if v is not None}
        summary, table, figure = navigation.track_command(
            df, plot=out["output"] is not None, title=Path(args.file).name,
            calibration=calibration, zupt=args.zupt, zupt_threshold=args.zupt_threshold,
            zupt_gate=args.zupt_gate, smooth=args.smooth, mag=args.use_mag, attitude_options=noise,
        )  # fmt: skip
        fitted = (
            track_inputs.fit_calibration(df, str(args.file)) if out["write_calibration"] else None
        )
    except ValueError as e:
        raise CliError(f"{args.file}: {e}") from None
    summary["sampling"] = sampling
    summary["noise"] = noise
    with _writing(args) as outputs:
        if fitted is not None:
            _write(outputs, out["write_calibration"], lambda tmp: tmp.write_text(fitted.to_json()))
        _write_csv(outputs, table, out["csv"], index=False)
        if figure is not None:
            _save(outputs, figure, out["output"])
    if not summary["attitude_nis"]["fits"]:
        print(f"imulib: {summary['attitude_nis']['verdict']}", file=sys.stderr)
    if args.json:
        _print_json(summary)
    elif not args.quiet:
        for key in ("tilt_rms_deg", "tilt_max_deg", "position_rms_m", "within_2sigma"):
            if key in summary:
                print(f"{key} = {summary[key]}")


#: Unit of a Kalman state by its name's prefix: x, vx, ax (position, velocity, acceleration).
_STATE_UNITS = {"": "m", "v": "m/s", "a": "m/s²"}


def _plot_kalman(outputs, t, table, names, path, title):
    fig, axes = _pyplot().subplots(
        len(names), 1, figsize=(7, 1.6 * len(names) + 0.6), sharex=True, squeeze=False
    )
    axes = axes[:, 0]
    for ax, name in zip(axes, names, strict=True):
        ax.plot(t, table[name], lw=1)
        s = table[f"std_{name}"]
        ax.fill_between(t, table[name] - s, table[name] + s, alpha=0.3)
        ax.set_ylabel(f"{name} [{_STATE_UNITS.get(name[:-1] if len(name) > 1 else '', 'm')}]")
    axes[0].set_title(_title(title))
    axes[-1].set_xlabel("time [s]")
    _save(outputs, fig, path)


def _check_orientations(means: dict, files: dict, g: float) -> float:
    """Refuse six averages that are not the six orientations; return cond([mean, 1]).

    Each position must read more than g/2 along its axis with the right sign and less than
    g/2 on the others. For six ideal positions the matrix of [mean, 1] rows has condition
    number √2·g/√6 ≈ 5.7 (g = 9.81 m/s²); the same file six times makes it singular.
    """
    rows = np.array([[*m, 1.0] for m in means.values()])
    cond = float(np.linalg.cond(rows))
    problems = []
    for position, m in means.items():
        axis, sign = "xyz".index(position[1]), 1.0 if position[0] == "+" else -1.0
        others = np.delete(np.abs(m), axis)
        if not (sign * m[axis] > g / 2 and (others < g / 2).all()):
            shown = ", ".join(f"{v:.3g}" for v in m)
            problems.append(f"{position} ({files[position]}) reads ({shown}) m/s²")
    names = list(means)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if np.allclose(means[a], means[b], rtol=0, atol=1e-3 * g):
                problems.append(f"{a} and {b} read the same ({files[a]}, {files[b]})")
    if problems:
        raise CliError(
            "the six files are not the six orientations +x -x +y -y +z -z (axis up): "
            + "; ".join(problems)
            + f"; condition number of the [mean, 1] matrix {cond:.3g} (≈ 5.7 for six true "
            "positions)"
        )
    return cond


def _cmd_calibrate(args):
    from . import calibration

    if len(args.files) != 6:
        order = " ".join(calibration.SIX_POSITIONS)
        raise UsageError(
            f"calibrate needs six files, in the order {order} (axis up); got {len(args.files)}"
        )
    out = _check_outputs(args, args.files, csv=(args.csv, (".csv",)))
    measured, samplings, files = {}, {}, {}
    for position, file in zip(calibration.SIX_POSITIONS, args.files, strict=True):
        df = _read_input(file, args)
        samplings[position] = _report_input(df, args, name=f"{position} {file}")
        cols = [f"a{a}_mps2" for a in "xyz"]
        measured[position] = np.column_stack([_column(df, c, file) for c in cols])
        files[position] = file
    means = {p: m.mean(axis=0) for p, m in measured.items()}
    cond = _check_orientations(means, files, args.g)
    result = calibration.six_position(measured, g_mps2=args.g)
    warnings = []
    residual = getattr(result, "residual_rms", None)
    if residual is not None and residual > 0.01 * args.g:
        _warn(warnings, (
            f"residual rms {residual:.3g} m/s² ({residual / args.g * 1e3:.3g} mg): the model "
            "(bias, scale factor, misalignment) does not explain the six positions; check "
            "that the board was still and each axis really pointed up"
        ))  # fmt: skip
    frame = result.to_frame()
    if out["csv"]:
        with _writing(args) as outputs:
            _write_csv(outputs, frame, out["csv"])
    if args.json:
        _print_json({"parameters": frame.reset_index().to_dict(orient="records"),
                     "residual_rms": residual, "condition_number": cond,
                     "sampling": samplings, "warnings": warnings})  # fmt: skip
    else:
        print(frame.to_string())
        print(f"\nresidual rms {residual:.3g} m/s²; condition number of the positions {cond:.3g}")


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
    p.add_argument(
        "--taus",
        type=_parse_taus,
        default="octave",
        help="octave, decade, all or a list 0.1,1,10 (s)",
    )
    p.add_argument("--unit", help="unit of the column (default from its name: m/s^2, rad/s)")
    p.add_argument("-o", "--output", help="figure of the Allan deviation (.png, .pdf, .svg)")
    p.add_argument("--csv", help="CSV of tau_s, adev, lo, hi, n")
    p.add_argument(
        "--irregular", choices=("refuse", "longest-segment", "resample"), default="refuse",
        help="what to do with a record that is not uniformly sampled (gaps, jitter): refuse "
             "(default), analyse the longest stretch without a gap, or resample it linearly",
    )  # fmt: skip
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
    p.add_argument("--q", type=_positive, default=1e-3, help="process noise (spectral density)")
    p.add_argument("--r", type=_positive, default=1e-2, help="measurement noise variance")
    p.add_argument("--q-form", choices=("continuous", "discrete"), default="continuous")
    p.add_argument("--p0", type=_positive, default=1.0, help="initial covariance (× identity)")
    p.add_argument("-o", "--output", help="figure of the estimates (.png, .pdf, .svg)")
    p.add_argument("--csv", help="CSV of the estimates and their standard deviations")
    p.set_defaults(func=_cmd_kalman)

    p = sub.add_parser("track", help="attitude + position tracker (chapter 6) on accel+gyro")
    p.add_argument("file")
    # (no --accel/--gyro/--mag SENSOR: a robot-mat file names its board with --sensor, and
    # track's --mag is the heading switch of issue 23's contract)
    _add_input_options(p, sensor_options=False)
    p.add_argument("--csv", required=True, help="CSV of orientation, position and their σ")
    p.add_argument("-o", "--output", help="PNG of tilt σ and position with ±2σ")
    p.add_argument("--smooth", action="store_true", help="fixed-interval (RTS) smoother")
    p.add_argument(
        "--mag",
        dest="use_mag",
        action="store_true",
        help="heading from the magnetometer (hard/soft iron, disturbance gate)",
    )
    p.add_argument(
        "--zupt",
        choices=("auto", "off"),
        default="auto",
        help="zero-velocity updates where the sensor is still (default auto)",
    )
    p.add_argument(
        "--zupt-threshold",
        type=_positive,
        default=3.0,
        metavar="T",
        help="still detector threshold, × the initial rest's noise (default 3)",
    )
    p.add_argument(
        "--zupt-gate",
        type=_positive,
        default=16.27,
        metavar="NIS",
        help="refuse a ZUPT whose velocity NIS exceeds this (default 16.27)",
    )
    p.add_argument("--gyro-noise", type=_positive, metavar="RAD/S/√HZ", help="gyro σ_g")
    p.add_argument(
        "--accel-noise",
        type=_positive,
        metavar="M/S²",
        help="accelerometer σ_a per sample as a gravity sensor",
    )
    p.add_argument(
        "--noise-from",
        action="append",
        default=[],
        metavar="ALLAN.json",
        help="noise density N from imulib allan --json (gyro or accelerometer)",
    )
    p.add_argument("--calibration", metavar="FILE.json", help="board calibration to apply")
    p.add_argument(
        "--write-calibration",
        metavar="OUT.json",
        help="fit a calibration on this record's truth, for the board's other records",
    )
    p.set_defaults(func=_cmd_track, mag=None)

    p = sub.add_parser("calibrate", help="six-position calibration -> parameter table")
    p.add_argument("files", nargs="+", help="six static logs: +x -x +y -y +z -z (axis up)")
    _add_input_options(p)
    p.add_argument(
        "--g",
        type=_positive,
        default=STANDARD_GRAVITY_MPS2,
        help="local gravity, m/s² (default g0)",
    )
    p.add_argument("--csv", help="CSV of the parameter table")
    p.set_defaults(func=_cmd_calibrate)

    for action in sub.choices.values():
        action.add_argument("--json", action="store_true", help="print one JSON object")
        action.add_argument("-q", "--quiet", action="store_true", help="no progress or notes")
        action.add_argument(
            "--force", action="store_true", help="overwrite existing output files (never an input)"
        )
    return parser


def _version() -> str:
    from . import __version__

    return f"imulib {__version__}"


def main(argv=None) -> int:
    """Entry point of the ``imulib`` command; returns the exit status.

    2 for a usage error, 1 for bad input or a file that cannot be written, 130 / 143 after
    SIGINT / SIGTERM (no traceback; no temporary or partial output is left).
    """
    with exit_on_signals():
        try:
            return _run(argv)
        except (Interrupted, KeyboardInterrupt) as e:
            status = e.status if isinstance(e, Interrupted) else 130
            name = e.args[0] if isinstance(e, Interrupted) else "SIGINT"
            print(f"imulib: interrupted by {name} (no partial output is left)", file=sys.stderr)
            return status


def _run(argv) -> int:
    args = _parser().parse_args(argv)
    try:
        args.func(args)
    except UsageError as e:
        print(f"imulib: error: {e}", file=sys.stderr)
        return 2
    except LogFormatError as e:
        print(f"imulib: error: {e}", file=sys.stderr)
        return 1
    except (CliError, ValueError, TypeError, KeyError, ArithmeticError, np.linalg.LinAlgError) as e:
        print(f"imulib: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # file system: name the path once, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"imulib: error: {where}{e.strerror or e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
