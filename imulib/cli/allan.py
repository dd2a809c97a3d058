"""``imulib allan``: the Allan deviation of one column, its intervals and noise terms."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ..sampling import uniform_record
from .common import (
    CliError,
    Progress,
    UsageError,
    add_input_options,
    channel_warnings,
    numeric_column,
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
    """The ``allan`` sub-command and its options."""
    p = sub.add_parser("allan", help="Allan deviation with intervals and noise coefficients")
    p.add_argument("file")
    add_input_options(p)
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
    p.set_defaults(func=run)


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
    from ..allan._checks import averaging_factors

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


def run(args):
    from .. import allan

    out = check_outputs(args, [args.file], output=(args.output, FIGURE_FORMATS),
                        csv=(args.csv, (".csv",)))  # fmt: skip
    df = read_input(args.file, args, progress_label="allan")
    sampling = report_input(df, args)
    x = numeric_column(df, args.column, args.file)
    warnings = channel_warnings(df, [args.column], [])
    t = None if sampling.uniform else sample_times(df, sampling)
    del df  # memory: only the analysed column (and the times of an irregular record) stay
    x, rate, decision = uniform_record(
        t, x, sampling, args.irregular, source=args.file, option="--irregular"
    )
    if not args.quiet:
        print(f"imulib: {decision}", file=sys.stderr)
    taus = args.taus
    unit = args.unit if args.unit is not None else _unit_of(args.column)
    if x.size < 3:
        raise CliError(f"{args.file}: {x.size} sample(s); the Allan variance needs at least 3")
    _check_taus(taus, x.size, rate)
    if x.size > STREAM_THRESHOLD:
        result = allan.adev_stream(
            x, rate, taus, unit=unit, progress=Progress("allan", not args.quiet)
        )
    else:
        result = allan.adev(x, rate, taus, unit=unit)
    terms = allan.noise_terms(result).to_frame()
    for message in allan.fit_warnings(result, x.size):
        warn(warnings, message)
    table = pd.DataFrame(
        {"tau_s": result.tau_s, "adev": result.adev, "lo": result.lo, "hi": result.hi,
         "n": result.n}
    )  # fmt: skip
    with writing(args) as outputs:  # the CSV and the figure: both or neither
        if out["csv"]:
            write_csv(outputs, table, out["csv"], index=False)
        if out["output"]:
            _plot_allan(outputs, result, out["output"], f"{Path(args.file).name}: {args.column}")
    if args.json:
        print_json({"tau_s": result.tau_s, "adev": result.adev, "lo": result.lo,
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


def _plot_allan(outputs, result, path, title):
    fig, ax = pyplot().subplots()
    ax.loglog(result.tau_s, result.adev, "o-", ms=3, label="overlapping ADEV")
    ax.fill_between(result.tau_s, result.lo, result.hi, alpha=0.3, label="68 % interval")
    ax.set_xlabel("averaging time τ [s]")
    ax.set_ylabel(f"σ(τ) [{result.unit or 'input units'}]")
    ax.set_title(figure_title(title))
    ax.legend()
    save_figure(outputs, fig, path)
