"""Run the ``imulib`` command in the test process, as a subprocess would see it.

A ``python -m imulib`` subprocess pays 1.5-2.5 s of NumPy/pandas/Matplotlib imports per
call; :func:`imulib.cli.main` does the same work for a few milliseconds of set-up. The
result is a :class:`subprocess.CompletedProcess` (exit status, stdout, stderr) so a test
reads the same either way. What only a real process shows (the console entry point, the
process's exit status) is tested with true subprocesses in ``test_cli.py``.
"""

import contextlib
import io
import subprocess
import warnings

import matplotlib

from imulib import cli


def run_imulib(*args, check=False) -> subprocess.CompletedProcess:
    """``imulib ARGS…`` in-process: its exit status and what it wrote on stdout and stderr.

    ``main`` must return an int (argparse's ``SystemExit`` for ``--help`` and usage errors
    gives the status the process would exit with). Python warnings are written to stderr
    as an interpreter would print them, so "one error line, no traceback" still sees them.
    Matplotlib's rcParams (``use_style``) are restored afterwards; an exception that ``main``
    does not handle propagates (a real process would print its traceback).
    """
    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        warnings.catch_warnings(record=True) as caught,
        matplotlib.rc_context(),
    ):
        try:
            status = cli.main(argv)
            assert type(status) is int, f"main returned {status!r}, not an exit status"
        except SystemExit as e:  # argparse: --help, --version, usage errors
            assert type(e.code) is int or e.code is None, e.code
            status = e.code or 0
    for w in caught:
        err.write(warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line))
    proc = subprocess.CompletedProcess(["imulib", *argv], status, out.getvalue(), err.getvalue())
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc
