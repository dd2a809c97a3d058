"""``imulib calibrate``: the six-position calibration, as a parameter table."""

from __future__ import annotations

import numpy as np

from ..units import STANDARD_GRAVITY_MPS2
from .common import (
    UsageError,
    add_input_options,
    numeric_column,
    positive,
    read_input,
    report_input,
    warn,
)
from .outputs import check_outputs, print_json, write_csv, writing

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """The ``calibrate`` sub-command and its options."""
    p = sub.add_parser("calibrate", help="six-position calibration -> parameter table")
    p.add_argument("files", nargs="+", help="six static logs: +x -x +y -y +z -z (axis up)")
    add_input_options(p)
    p.add_argument(
        "--g",
        type=positive,
        default=STANDARD_GRAVITY_MPS2,
        help="local gravity, m/s² (default g0)",
    )
    p.add_argument("--csv", help="CSV of the parameter table")
    p.set_defaults(func=run)


def run(args):
    from .. import calibration

    if len(args.files) != 6:
        order = " ".join(calibration.SIX_POSITIONS)
        raise UsageError(
            f"calibrate needs six files, in the order {order} (axis up); got {len(args.files)}"
        )
    out = check_outputs(args, args.files, csv=(args.csv, (".csv",)))
    measured, samplings, files = {}, {}, {}
    for position, file in zip(calibration.SIX_POSITIONS, args.files, strict=True):
        df = read_input(file, args)
        samplings[position] = report_input(df, args, name=f"{position} {file}")
        cols = [f"a{a}_mps2" for a in "xyz"]
        measured[position] = np.column_stack([numeric_column(df, c, file) for c in cols])
        files[position] = file
    means = {p: m.mean(axis=0) for p, m in measured.items()}
    cond = calibration.check_orientations(means, args.g, sources=files)
    result = calibration.six_position(measured, g_mps2=args.g)
    warnings = []
    residual = getattr(result, "residual_rms", None)
    if residual is not None and residual > 0.01 * args.g:
        warn(warnings, (
            f"residual rms {residual:.3g} m/s² ({residual / args.g * 1e3:.3g} mg): the model "
            "(bias, scale factor, misalignment) does not explain the six positions; check "
            "that the board was still and each axis really pointed up"
        ))  # fmt: skip
    frame = result.to_frame()
    if out["csv"]:
        with writing(args) as outputs:
            write_csv(outputs, frame, out["csv"])
    if args.json:
        print_json({"parameters": frame.reset_index().to_dict(orient="records"),
                    "residual_rms": residual, "condition_number": cond,
                    "sampling": samplings, "warnings": warnings})  # fmt: skip
    else:
        print(frame.to_string())
        print(f"\nresidual rms {residual:.3g} m/s²; condition number of the positions {cond:.3g}")
