"""What the ``imulib`` command loads at start (its time is in benchmarks/run.py, case
``track-command``; here only what it does)."""

import os
import subprocess
import sys

import pytest

# OpenBLAS's own count of its threads, from the library NumPy loaded (numpy.libs/…openblas…)
_CHILD = """
import ctypes, imulib.cli, numpy
path = next(line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower())
print(getattr(ctypes.CDLL(path), "scipy_openblas_get_num_threads64_")())
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="reads Linux's /proc")
@pytest.mark.parametrize("given, expected", [(None, "1"), ("2", "2")])
def test_the_command_starts_openblas_with_one_thread_unless_the_user_says(given, expected):
    # set before NumPy loads OpenBLAS, so that its thread pool is never started (0.06 s of
    # each start); a user's own setting is kept
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    assert out.stdout.strip() == expected


def test_the_command_keeps_its_imports_out_of_the_collector_a_caller_keeps_its_own():
    # the process's exit then does not walk NumPy's and pandas' objects (0.05 s); main(argv)
    # called by a program (these tests) leaves that program's collector alone
    import gc

    from cli_run import run_imulib

    code = (
        "import atexit, gc, runpy, sys\n"
        "atexit.register(lambda: print(gc.get_freeze_count() > 0))\n"
        "sys.argv = ['imulib', '--version']\n"
        "runpy.run_module('imulib', run_name='__main__')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.split()[-1] == "True"
    before = gc.get_freeze_count()
    assert run_imulib("--version").returncode == 0
    assert gc.get_freeze_count() == before
