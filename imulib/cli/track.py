"""``imulib track``: the attitude and position tracker of chapter 6 on accel + gyro."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from .common import CliError, add_input_options, input_file, positive, read_input, report_input
from .outputs import (
    FIGURE_FORMATS,
    check_outputs,
    print_json,
    save_figure,
    write,
    write_csv,
    writing,
)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> None:
    """The ``track`` sub-command and its options."""
    p = sub.add_parser("track", help="attitude + position tracker (chapter 6) on accel+gyro")
    p.add_argument("file")
    # (no --accel/--gyro/--mag SENSOR: a robot-mat file names its board with --sensor, and
    # track's --mag is the heading switch of issue 23's contract)
    add_input_options(p, sensor_options=False)
    p.add_argument("--csv", required=True, help="CSV of orientation, position and their σ")
    p.add_argument("-o", "--output", help="PNG of tilt σ and position with ±2σ")
    p.add_argument("--smooth", action="store_true", help="fixed-interval (RTS) smoother")
    p.add_argument(
        "--clock",
        choices=("auto", "stamps", "sample"),
        default="auto",
        help="the filters' times: the file's stamps, or the sample clock behind arrival stamps "
        "(a link's backlog moved back onto the sensor's constant rate); auto (default): the "
        "sample clock where the stamps are a wireless link's",
    )
    p.add_argument(
        "--mag",
        dest="use_mag",
        action="store_true",
        help="heading from the magnetometer (hard/soft iron, disturbance gate)",
    )
    p.add_argument(
        "--mag-heading-std",
        type=positive,
        metavar="DEG",
        help="with --mag: σ of one sample's magnetometer heading, degrees (default 300, chosen "
        "on the robot recordings: their field is disturbed for seconds at a time)",
    )
    p.add_argument(
        "--zupt",
        choices=("auto", "off"),
        default="auto",
        help="zero-velocity updates where the sensor is still (default auto)",
    )
    p.add_argument(
        "--zupt-threshold",
        type=positive,
        default=3.0,
        metavar="T",
        help="still detector threshold, × the initial rest's noise (default 3)",
    )
    p.add_argument(
        "--zupt-gate",
        type=positive,
        default=16.27,
        metavar="NIS",
        help="refuse a ZUPT whose velocity NIS exceeds this (default 16.27)",
    )
    p.add_argument("--gyro-noise", type=positive, metavar="RAD/S/√HZ", help="gyro σ_g")
    p.add_argument(
        "--accel-noise",
        type=positive,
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
    p.set_defaults(func=run, mag=None)


def run(args):
    from .. import tracking  # lazy, as track_inputs below: a run imports only what it uses

    inputs = [args.file, *args.noise_from, *([args.calibration] if args.calibration else [])]
    out = check_outputs(args, inputs, output=(args.output, FIGURE_FORMATS),
                        csv=(args.csv, (".csv",)),
                        write_calibration=(args.write_calibration, (".json",)))  # fmt: skip
    df = read_input(args.file, args)
    sampling = report_input(df, args)
    if args.calibration or args.noise_from or out["write_calibration"]:
        from .. import track_inputs  # SciPy's linalg and rotations: only for these options
    try:
        calibration = (
            track_inputs.read_calibration(input_file(args.calibration))
            if args.calibration
            else None
        )
        noise = {}
        for path in args.noise_from:
            noise |= track_inputs.noise_from_allan(input_file(path), sampling.mean_rate_hz)
        given = {
            "gyro_noise": args.gyro_noise,
            "accel_noise": args.accel_noise,
            "mag_heading_std": args.mag_heading_std and math.radians(args.mag_heading_std),
        }
        noise |= {k: v for k, v in given.items() if v is not None}
        summary, table, figure = tracking.track_command(
            df, plot=out["output"] is not None, title=Path(args.file).name,
            calibration=calibration, zupt=args.zupt, zupt_threshold=args.zupt_threshold,
            zupt_gate=args.zupt_gate, smooth=args.smooth, mag=args.use_mag, attitude_options=noise,
            best_shift=args.json, clock=args.clock,
        )  # fmt: skip
        fitted = (
            track_inputs.fit_calibration(df, str(args.file), summary["sample_clock"]["used"])
            if out["write_calibration"]
            else None
        )
    except ValueError as e:
        raise CliError(f"{args.file}: {e}") from None
    summary["sampling"] = sampling
    summary["noise"] = noise
    with writing(args) as outputs:
        if fitted is not None:
            write(outputs, out["write_calibration"], lambda tmp: tmp.write_text(fitted.to_json()))
        write_csv(outputs, table, out["csv"], index=False)
        if figure is not None:
            save_figure(outputs, figure, out["output"])
    clock = summary["sample_clock"]
    if not args.quiet and (clock.get("samples_moved") or "note" in clock):
        print("imulib: " + (clock.get("note") or (
            f"sample clock: {clock['samples_moved']} samples of a link's backlog moved back by "
            f"up to {clock['largest_move_s']:.2f} s (--clock stamps keeps the file's stamps)"
        )), file=sys.stderr)  # fmt: skip
    if not summary["attitude_nis"]["fits"]:
        print(f"imulib: {summary['attitude_nis']['verdict']}", file=sys.stderr)
    if args.json:
        print_json(summary)
    elif not args.quiet:
        for key in ("tilt_rms_deg", "tilt_max_deg", "position_rms_m", "within_2sigma"):
            if key in summary:
                print(f"{key} = {summary[key]}")
