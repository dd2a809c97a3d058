"""Issue 25 ("Reliability, round 2"), the command's share: a --rate the timestamps contradict,
outputs never written over a file that appeared meanwhile, saturated and dead channels,
signals, usage errors. One test (or a few) per class of the issue; the classes about the
process (concurrent writers, signals) run real processes."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from cli_run import run_imulib as imulib

from imulib.channels import channel_problems
from imulib.files import OutputExists, Outputs
from imulib.logs import read_log
from imulib.sampling import check_nominal_rate_hz, describe_sampling
from imulib.sensors import sensor

COLUMNS = "t_ms,ax_counts,ay_counts,az_counts"
ACC_LSB = sensor("LSM303D-accel").sensitivity_si(2)  # 0.061 mg/LSB at ±2 g (LSM303D datasheet)


def noisy_columns_log(path, n=1000, period_ms=10, az=None, seed=0):
    """A still board at 1000/period_ms Hz: a few LSB of noise on every axis, +1 g on z."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(-4, 5, size=(n, 3)) + [0, 0, 16393]
    if az is not None:
        counts[:, 2] = az
    path.write_text("".join(f"{i * period_ms} {a} {b} {c}\n" for i, (a, b, c) in enumerate(counts)))
    return path


def one_error(proc, status):
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    (error,) = [line for line in proc.stderr.splitlines() if line.startswith("imulib: error: ")]
    return error


# --- class 2: a --rate far from the timestamps ---------------------------------------------------


def test_a_rate_far_from_the_timestamps_is_refused(tmp_path):
    # 100 Hz timestamps. --rate 1000 made every interval a gap ("999 gap(s)") and passed; the
    # median interval (10 ms) is now compared with 1/rate (1 ms) within max(resolution 1 ms,
    # 1 %): |10 - 1| ms > 1 ms. --rate 10 (no gaps at all) fails the same way; --rate 100 agrees.
    log = noisy_columns_log(tmp_path / "val.log")
    base = ("--format", "columns", "--columns", COLUMNS)
    for rate in (1000, 10, 300):
        err = one_error(imulib("decode", log, *base, "--rate", rate, "-o", tmp_path / "p.csv"), 1)
        assert "contradicts the timestamps" in err and "median interval is 10 ms" in err
        assert not (tmp_path / "p.csv").exists()
    resample = imulib("allan", log, *base, "--rate", 1000, "--irregular", "resample",
                      "--column", "az_mps2")  # fmt: skip
    assert "contradicts the timestamps" in one_error(resample, 1)
    imulib("decode", log, *base, "--rate", 100, "-o", tmp_path / "p.csv", check=True)


def test_the_median_check_sees_what_the_gap_mean_cannot():
    t = np.arange(1000) * 0.01
    with pytest.raises(ValueError, match="999 of 999 intervals would be gaps at 1000 Hz"):
        describe_sampling(t, rate_hz=1000)
    # A millis()-stamped 150 Hz record (6, 7, 7 ms): median 7 ms is within the 1 ms resolution.
    t150 = np.r_[0, np.cumsum(np.tile([6, 7, 7], 100))] / 1e3
    assert describe_sampling(t150, rate_hz=150).nominal_rate_hz == 150


@pytest.mark.parametrize("rate", ["1e-320", "inf", "nan", "0", "-100", "1e7", "ten"])
def test_rate_must_be_finite_positive_and_sane(tmp_path, rate):
    # 1e-320 Hz was accepted ("jitter inf ms"). Range 1e-4 Hz ... 1 MHz (imulib.sampling).
    log = noisy_columns_log(tmp_path / "val.log", n=10)
    proc = imulib("decode", log, "--format", "columns", "--columns", COLUMNS, "--rate", rate,
                  "-o", tmp_path / "p.csv")  # fmt: skip
    assert proc.returncode == 2 and "--rate" in proc.stderr and "Traceback" not in proc.stderr
    with pytest.raises(ValueError, match="rate"):
        check_nominal_rate_hz(float(rate) if rate != "ten" else rate)


# --- class 5: no output over a file that appeared after the pre-flight check ---------------------


@pytest.fixture(scope="module")
def big_log(tmp_path_factory):
    """300,000 Pololu lines (15 MB): `imulib decode` takes a few seconds on it."""
    path = tmp_path_factory.mktemp("big") / "big.log"
    rng = np.random.default_rng(1)
    counts = rng.integers(-50, 50, size=(300_000, 6)) + [0, 0, 16384, 100, 200, 300]
    path.write_text("".join(f"A: {a} {b} {c}    M: {d} {e} {f}\n" for a, b, c, d, e, f in counts))
    return path


def start_decode(log, out, *extra):
    argv = [sys.executable, "-m", "imulib", "decode", str(log), "--format", "pololu", "--rate",
            "100", "-o", str(out), *extra]  # fmt: skip

    # SIGINT at its default in the child: a test run started in the background by a script
    # (`... &`) ignores SIGINT, the child would inherit that, and an ignored signal stays
    # ignored (imulib.files.exit_on_signals), which is not what the signal test is about.
    def default_sigint():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # fmt: skip


def wait_for_temporary(out, proc, timeout_s=120):
    """Block until ``proc`` writes its temporary file next to ``out`` (past the pre-flight)."""
    deadline = time.monotonic() + timeout_s
    while not list(out.parent.glob(f".{out.name}.*.tmp")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)


def test_a_file_created_during_the_run_is_not_overwritten(tmp_path, big_log):
    out = tmp_path / "late.csv"
    proc = start_decode(big_log, out)
    wait_for_temporary(out, proc)
    out.write_text("precious\n")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1 and f"{out}: exists; use --force" in err, err
    assert out.read_text() == "precious\n"
    assert [p.name for p in tmp_path.iterdir()] == ["late.csv"]  # no temporary left


def test_two_concurrent_runs_one_wins_the_other_fails_cleanly(tmp_path, big_log):
    out = tmp_path / "o.csv"
    procs = [start_decode(big_log, out), start_decode(big_log, out)]
    results = [p.communicate(timeout=300) for p in procs]
    statuses = sorted(p.returncode for p in procs)
    assert statuses == [0, 1], results
    loser = results[[p.returncode for p in procs].index(1)][1]
    assert "exists; use --force" in loser and "Traceback" not in loser
    with open(out) as fh:  # the winner's complete file: header + one line per sample
        assert sum(1 for _ in fh) == 300_001
    assert [p.name for p in tmp_path.iterdir()] == ["o.csv"]


def test_outputs_commit_all_or_nothing_and_refuse_an_existing_target(tmp_path):
    (tmp_path / "b.csv").write_text("precious")
    with pytest.raises(OutputExists), Outputs() as out:
        out.path(tmp_path / "a.csv").write_text("new")
        out.path(tmp_path / "b.csv").write_text("new")
    # a.csv was moved first and taken back when b.csv refused: nothing of the run is left
    assert [p.name for p in tmp_path.iterdir()] == ["b.csv"]
    assert (tmp_path / "b.csv").read_text() == "precious"
    with Outputs(overwrite=True) as out:
        out.path(tmp_path / "b.csv").write_text("new")
    assert (tmp_path / "b.csv").read_text() == "new"


def test_without_hard_links_the_fallback_is_as_safe(tmp_path, monkeypatch):
    # FAT and some network mounts refuse os.link (EPERM): the name is then claimed with
    # O_CREAT | O_EXCL, which fails just as atomically when the target exists.
    def no_links(src, dst):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "link", no_links)
    with Outputs() as out:
        out.path(tmp_path / "a.csv").write_text("new")
    assert (tmp_path / "a.csv").read_text() == "new"
    with pytest.raises(OutputExists), Outputs() as out:
        out.path(tmp_path / "a.csv").write_text("newer")
    assert (tmp_path / "a.csv").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]


# --- class 8: signals ---------------------------------------------------------------------------


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_while_writing_leaves_nothing_and_says_one_line(tmp_path, big_log, signum, status):
    # SIGTERM left a 23 MB hidden .tmp; SIGINT printed a KeyboardInterrupt traceback.
    out = tmp_path / "o.csv"
    proc = start_decode(big_log, out, "--quiet")
    wait_for_temporary(out, proc)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    name = signal.Signals(signum).name
    assert err.splitlines() == [f"imulib: interrupted by {name} (no partial output is left)"]
    assert list(tmp_path.iterdir()) == []


# --- class 6: saturation and dead channels ------------------------------------------------------


def test_saturation_and_dead_channels_are_found(tmp_path):
    # One second (100 samples at 100 Hz) stuck at +32767 on z, then one at -32768; x all zero.
    log = tmp_path / "sat.log"
    rng = np.random.default_rng(2)
    az = rng.integers(16380, 16400, size=1000)
    az[300:400], az[600:700] = 32767, -32768
    ay = rng.integers(-4, 5, size=1000)
    log.write_text("".join(f"{10 * i} 0 {ay[i]} {az[i]}\n" for i in range(1000)))
    df = read_log(log, "columns", columns=COLUMNS.split(","))
    problems = channel_problems(df)
    assert len(problems) == 2, problems
    dead, saturated = sorted(problems)
    assert dead == "ax_mps2 dead: all 1000 samples are 0 (standard deviation 0)"
    assert saturated.startswith("az_mps2 saturated: 200 of 1000 samples at the sensor's full")
    assert saturated.endswith("the longest run 100 samples from line 301")
    assert channel_problems(df, ["ay_mps2"]) == []  # noise a few LSB wide: nothing

    base = ("--format", "columns", "--columns", COLUMNS)
    for argv in (("decode", log, *base, "-o", tmp_path / "o.csv"),
                 ("allan", log, *base, "--column", "az_mps2"),
                 ("kalman", log, *base, "--column", "az_mps2", "--column", "ax_mps2")):  # fmt: skip
        proc = imulib(*argv, "--json", check=True)
        warnings = json.loads(proc.stdout)["warnings"]
        assert any(w.startswith("az_mps2 saturated: 200 of 1000") for w in warnings), argv
        assert "imulib: warning: az_mps2 saturated" in proc.stderr
        assert any(w.startswith("ax_mps2 dead") for w in warnings) == (argv[0] != "allan")


def test_a_csv_flat_top_is_saturation_but_two_level_noise_is_not():
    # Without the sensor's full scale (a CSV): a run of >= 1 s (and >= 10 samples) at the
    # column's extreme, in a channel of >= 8 distinct values. At 10 Hz, noise quantised to two
    # levels (a still gyro at 1 LSB) holds its maximum for 10 samples by chance about once in
    # 1000 positions; here for 16 (seed 4), and it is not reported.
    from imulib.channels import _runs

    rng = np.random.default_rng(4)
    x = rng.normal(0, 1, size=2000)
    two_level = rng.integers(0, 2, size=2000).astype(float)
    assert _runs(two_level == 1)[0] == 16
    x[500:700] = x.max() + 1
    df = pd.DataFrame({"t_s": np.arange(2000) / 10, "gz_rads": x, "gx_rads": two_level})
    (problem,) = channel_problems(df, rate_hz=10)
    # 201: the flat top's 200 and the one sample at the column's minimum
    assert problem.startswith("gz_rads saturated: 201 of 2000 samples flat at the column's")
    assert problem.endswith("longest run 200 samples from line 502")
    short = rng.normal(0, 1, size=2000)
    short[500:509] = short.max() + 1  # 9 samples, under 1 s: not reported
    assert channel_problems(df.assign(gz_rads=short), rate_hz=10) == []


# --- class 11: usage errors exit 2; outputs all or nothing; the Parquet writer checked first ------


@pytest.mark.parametrize("taus", ["1e308", "", "nan", "-1", "0.1,,1", "1e-9"])
def test_bad_taus_are_usage_errors(tmp_path, taus):
    # 1e308 gave "cannot convert float infinity to integer" (exit 1); '' exit 1.
    log = noisy_columns_log(tmp_path / "val.log")
    proc = imulib("allan", log, "--format", "columns", "--columns", COLUMNS, "--column",
                  "az_mps2", "--taus", taus)  # fmt: skip
    assert proc.returncode == 2 and "--taus" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and "cannot convert" not in proc.stderr


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (("--format", "columns"), "needs --columns"),
        (("--format", "columns", "--columns", "t_ms,ax_counts,ax_counts"), "given twice"),
        (("--format", "columns", "--columns", "t_ms, ,az_counts"), "may not be empty"),
        (("--format", "columns", "--columns", "t_ms,t_us,az_counts"), "more than one time"),
        (("--format", "pololu", "--rate", "10", "--columns", COLUMNS), "--columns: not used"),
        (("--format", "pololu", "--rate", "10", "--gyro", "L3GD20H-gyro"), "--gyro: not used"),
        (("--format", "columns", "--columns", COLUMNS, "--sensor", "LSM9DS0"), "--sensor: not"),
        (("--format", "columns", "--columns", "t_ms,ax_mps2", "--accel", "LSM303D-accel"),
         "--accel: not used"),
        (("--format", "robot-mat", "--sensor", "LSM9DS0", "--accel", "LSM303D-accel"),
         "--accel: not used"),
        (("--format", "csv", "--lenient"), "--lenient: not used"),
    ],
)  # fmt: skip
def test_bad_or_ignored_input_options_are_usage_errors(tmp_path, options, message):
    log = noisy_columns_log(tmp_path / "val.log", n=20)
    err = one_error(imulib("decode", log, *options, "-o", tmp_path / "o.csv"), 2)
    assert message in err
    assert not (tmp_path / "o.csv").exists()


def test_options_a_format_uses_are_accepted(tmp_path):
    log = noisy_columns_log(tmp_path / "val.log", n=20)
    out = imulib("decode", log, "--format", "columns", "--columns", COLUMNS, "--accel",
                 "LSM303D-accel", "--accel-full-scale", 4, "-o", tmp_path / "o.csv", "--json",
                 check=True)  # fmt: skip
    assert json.loads(out.stdout)["rows"] == 20


def test_a_missing_parquet_writer_is_found_before_the_log_is_read(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # not installed (find_spec gives None)
    log = tmp_path / "bad.log"
    log.write_text("A: 1 zz 3 M: 0 0 0\n")  # reading it would fail on line 1
    err = one_error(imulib("decode", log, "--format", "pololu", "--rate", 10, "-o",
                           tmp_path / "o.parquet"), 1)  # fmt: skip
    assert "needs pyarrow" in err and "line 1" not in err


def test_allan_writes_its_csv_and_figure_together_or_neither(tmp_path, monkeypatch):
    import matplotlib.figure

    def full_disk(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    log = noisy_columns_log(tmp_path / "val.log")
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full_disk)
    proc = imulib("allan", log, "--format", "columns", "--columns", COLUMNS, "--column",
                  "az_mps2", "--csv", tmp_path / "a.csv", "-o", tmp_path / "a.png")  # fmt: skip
    assert "a.png: could not be written (No space left on device)" in one_error(proc, 1)
    assert [p.name for p in tmp_path.iterdir()] == ["val.log"]  # no CSV, no temporary


def test_a_dollar_in_a_file_name_is_not_mathtext(tmp_path):
    log = noisy_columns_log(tmp_path / "x$\\foo$.log")
    imulib("allan", log, "--format", "columns", "--columns", COLUMNS, "--column", "az_mps2",
           "-o", tmp_path / "a.png", check=True)  # fmt: skip
    assert (tmp_path / "a.png").stat().st_size > 0


def test_the_signal_handlers_are_restored_after_main(tmp_path):
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    imulib("decode", noisy_columns_log(tmp_path / "v.log", n=5), "--format", "columns",
           "--columns", COLUMNS, "-o", tmp_path / "o.csv", check=True)  # fmt: skip
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
    assert os.path.exists(tmp_path / "o.csv")
