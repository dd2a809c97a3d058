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

One module per sub-command (:mod:`~imulib.cli.decode`, :mod:`~imulib.cli.allan`,
:mod:`~imulib.cli.kalman`, :mod:`~imulib.cli.track`, :mod:`~imulib.cli.calibrate`), each
with ``add_parser`` and ``run``: it parses, calls the library, and prints. What they share
(input and reporting) is :mod:`imulib.cli.common`, their outputs :mod:`imulib.cli.outputs`;
every analysis decision is the library's.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys

# Before NumPy loads OpenBLAS: the commands' linear algebra is on small matrices (filters of
# at most 18 states, calibrations of a dozen parameters), which OpenBLAS does not split among
# threads, and starting its thread pool costs 0.06 s of every command's start on the project's
# 2 cores (imulib's own parallel loops are numba's, see imulib.threads). A user's setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from ..files import Interrupted, exit_on_signals
from ..logs import LogFormatError
from . import allan, calibrate, decode, kalman, track
from .common import CliError, UsageError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="imulib", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run 'imulib COMMAND --help' for a command's options.",
    )  # fmt: skip
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in (decode, allan, kalman, track, calibrate):
        command.add_parser(sub)
    for action in sub.choices.values():
        action.add_argument("--json", action="store_true", help="print one JSON object")
        action.add_argument("-q", "--quiet", action="store_true", help="no progress or notes")
        action.add_argument(
            "--force", action="store_true", help="overwrite existing output files (never an input)"
        )
    return parser


def _version() -> str:
    from .. import __version__

    return f"imulib {__version__}"


def main(argv=None) -> int:
    """Entry point of the ``imulib`` command; returns the exit status.

    2 for a usage error, 1 for bad input or a file that cannot be written, 130 / 143 after
    SIGINT / SIGTERM (no traceback; no temporary or partial output is left).
    """
    if argv is None:  # this process is the command (the console script, python -m imulib)
        # what the imports made (NumPy's, pandas' objects …) lives until the process ends:
        # out of the collector's reach, the exit's collection does not walk it (0.05 s)
        gc.freeze()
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
