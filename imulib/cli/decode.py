"""``imulib decode``: any supported log to CSV or Parquet in SI units."""

from __future__ import annotations

import sys

from .common import add_input_options, channel_warnings, read_input, report_input
from .outputs import check_outputs, print_json, write, write_csv, writing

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
    df = read_input(args.log, args, progress_label="decode")
    sampling = report_input(df, args)
    warnings = channel_warnings(df, None, [])
    with writing(args) as outputs:
        if out.suffix.lower() == ".parquet":
            write(outputs, out, lambda tmp: df.to_parquet(tmp, index=False))
        else:
            write_csv(outputs, df, out, index=False)
    if args.json:
        print_json({"output": str(out), "rows": len(df), "columns": list(df.columns),
                    "skipped": df.attrs.get("skipped", []), "sampling": sampling,
                    "gaps": sampling.gaps, "wraps": sampling.wraps,
                    "warnings": warnings})  # fmt: skip
    elif not args.quiet:
        print(f"wrote {out}: {len(df)} rows, columns {', '.join(df.columns)}", file=sys.stderr)
