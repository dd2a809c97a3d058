"""``imulib decode``: any supported log to CSV or Parquet in SI units.

A text log without timestamps decoded to CSV is streamed (:func:`imulib.logs.stream_log`):
each block of rows is written and its channels checked (:class:`imulib.channels.ChannelCheck`)
as it is read, so only the time and line columns are held whole; the output, the reports and
the errors are those of reading the whole record (tests/test_decode_stream.py).
"""

from __future__ import annotations

import sys

from ..channels import ChannelCheck
from .common import (
    add_input_options,
    channel_warnings,
    read_input,
    report_attrs,
    report_input,
    stream_input,
    streams,
    warn,
)
from .outputs import TableWriter, check_outputs, print_json, temporary, write, write_csv, writing

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """The ``decode`` sub-command and its options."""
    p = sub.add_parser("decode", help="any supported log -> CSV/Parquet in SI units")
    p.add_argument("log")
    add_input_options(p)
    p.add_argument("-o", "--output", required=True, help="output file (.csv or .parquet)")
    p.set_defaults(func=run)


def run(args):
    out = check_outputs(args, [args.log], output=(args.output, (".csv", ".parquet")))["output"]
    if out.suffix.lower() == ".csv" and streams(args.log, args):
        return _run_streamed(args, out)
    df = read_input(args.log, args, progress_label="decode")
    sampling = report_input(df, args)
    warnings = channel_warnings(df, None, [])
    with writing(args) as outputs:
        if out.suffix.lower() == ".parquet":
            write(outputs, out, lambda tmp: df.to_parquet(tmp, index=False))
        else:
            write_csv(outputs, df, out, index=False)
    _report(args, out, len(df), list(df.columns), df.attrs, sampling, warnings)


class _Sink:
    """The blocks of a streamed log: written as CSV to the output's temporary file, checked."""

    def __init__(self, tmp, out):
        self.tmp, self.out, self.table = tmp, out, None

    def begin(self, names, capacity, sensors):
        self.names = names
        self.table = TableWriter(self.tmp, names, target=self.out)
        self.check = ChannelCheck(names[1:], sensors, capacity)  # every column but t_s

    def write(self, t_s, values):
        self.table.write([t_s, *values])
        self.check.update(values)


def _run_streamed(args, out):
    with writing(args) as outputs:
        sink = _Sink(temporary(outputs, out), out)
        try:
            attrs = stream_input(args.log, args, sink, progress_label="decode")
        finally:
            if sink.table is not None:
                sink.table.close()
        sampling = report_attrs(attrs, args)
        warnings = []
        for problem in sink.check.problems(attrs["rate_hz"], attrs["line"]):
            warn(warnings, problem)
    _report(args, out, len(attrs["line"]), sink.names, attrs, sampling, warnings)


def _report(args, out, rows, columns, attrs, sampling, warnings):
    if args.json:
        print_json({"output": str(out), "rows": rows, "columns": columns,
                    "skipped": attrs.get("skipped", []), "sampling": sampling,
                    "gaps": sampling.gaps, "wraps": sampling.wraps,
                    "warnings": warnings})  # fmt: skip
    elif not args.quiet:
        print(f"wrote {out}: {rows} rows, columns {', '.join(columns)}", file=sys.stderr)
