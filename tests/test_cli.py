"""The imulib command on fixture logs (good and corrupt): in-process, and as a real process."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_imulib as imulib  # in-process; test_the_real_command runs processes

from imulib import error_model
from imulib.sensors import sensor
from imulib.units import STANDARD_GRAVITY_MPS2


def pololu_log(path, counts):
    lines = [f"A: {a:6d} {b:6d} {c:6d}    M: {0:6d} {0:6d} {0:6d}\n" for a, b, c in counts]
    path.write_text("".join(lines))
    return path


@pytest.fixture
def white_log(tmp_path):
    """A still LSM303D at 50 Hz: white noise of known density (150 µg/√Hz) around +1 g on z."""
    model = error_model.lsm303d_accel().noise_only()
    n = 20_000
    a = np.tile([0.0, 0.0, STANDARD_GRAVITY_MPS2], (n, 1))
    record = error_model.simulate_accel(model, a, 50.0, np.random.default_rng(3))
    return pololu_log(tmp_path / "still.log", record.counts.tolist()), model


def test_help_and_usage_errors():
    assert imulib("--help", check=True).stdout.startswith("usage: imulib")
    for command in ("decode", "allan", "kalman", "calibrate"):
        assert imulib(command, "--help").returncode == 0
    bad = imulib("allan")  # missing FILE and --column
    assert bad.returncode == 2 and "required" in bad.stderr


def test_the_real_command(tmp_path):
    # What only a process shows (the other tests call imulib.cli.main in-process): the console
    # script and `python -m imulib` start, the process exits with main()'s status (2 for a usage
    # error, 1 for bad input) and stderr carries the message, not a traceback.
    script = Path(sys.executable).with_name("imulib")  # pyproject's [project.scripts] entry
    usage = subprocess.run([script, "allan"], capture_output=True, text=True)
    assert usage.returncode == 2 and "required" in usage.stderr
    assert "Traceback" not in usage.stderr
    log = tmp_path / "bad.log"
    log.write_text("A: 1 2 16384 M: 0 0 0\n" * 3 + "A: 1 zz 3 M: 0 0 0\n")
    out = tmp_path / "o.csv"
    argv = ["decode", log, "--format", "pololu", "--rate", "10", "-o", out]
    bad = subprocess.run([sys.executable, "-m", "imulib", *argv], capture_output=True, text=True)
    err = one_line_error(bad)
    assert "line 4" in err and "'ay'" in err and str(log) in err and not out.exists()


def test_decode_allan_kalman_chain(tmp_path, white_log):
    log, model = white_log
    csv = tmp_path / "still.csv"
    imulib("decode", log, "--format", "pololu", "--rate", 50, "-o", csv, check=True)
    header = csv.read_text().splitlines()[0]
    assert header == "t_s,ax_mps2,ay_mps2,az_mps2,mx_T,my_T,mz_T"

    out = imulib("allan", csv, "--column", "az_mps2", "--json", "-o", tmp_path / "a.png",
                 check=True)  # fmt: skip
    result = json.loads(out.stdout)
    for key in ("tau_s", "adev", "lo", "hi", "n", "noise_terms"):
        assert key in result
    assert result["rate_hz"] == 50 and result["unit"] == "m/s^2"
    # White noise: σ(τ) = N/√τ (IEEE Std 952), N = 150 µg/√Hz; at τ = 1 s within the 68 %
    # interval widened to 3σ (quantization adds LSB²/12, 0.3 % of the variance here).
    tau, dev = np.array(result["tau_s"]), np.array(result["adev"])
    lo, hi = np.array(result["lo"]), np.array(result["hi"])
    i = int(np.argmin(abs(tau - 1.0)))
    expected = model.noise_density_mps2_per_rthz[2] / np.sqrt(tau[i])
    assert dev[i] - 3 * (dev[i] - lo[i]) < expected < dev[i] + 3 * (hi[i] - dev[i])
    assert (tmp_path / "a.png").stat().st_size > 0

    k = imulib("kalman", csv, "--column", "ax_mps2", "--column", "ay_mps2", "--model", "wiener",
               "-o", tmp_path / "k.png", "--csv", tmp_path / "k.csv", "--json",
               check=True)  # fmt: skip
    summary = json.loads(k.stdout)
    assert summary["state_names"] == ["x", "vx", "ax", "y", "vy", "ay"]
    # At rest the acceleration estimate is near zero (x, y carry no gravity; bias is off).
    assert abs(summary["final_state"][2]) < 5 * summary["final_std"][2] + 1e-3
    assert (tmp_path / "k.png").stat().st_size > 0
    assert (tmp_path / "k.csv").read_text().startswith("t_s,z_ax_mps2,z_ay_mps2,x,std_x")


def test_decode_corrupt_log_strict_and_lenient(tmp_path):
    good = "A:      1      2  16384    M:      0      0      0\n"
    log = tmp_path / "bad.log"
    log.write_text(good * 3 + "A:      1   zz    3    M: 0 0 0\n" + good)
    strict = imulib("decode", log, "--format", "pololu", "--rate", 10, "-o", tmp_path / "o.csv")
    assert strict.returncode == 1
    assert "line 4" in strict.stderr and "'ay'" in strict.stderr and str(log) in strict.stderr
    lenient = imulib("decode", log, "--format", "pololu", "--rate", 10, "-o", tmp_path / "o.csv",
                     "--lenient", "--json", check=True)  # fmt: skip
    report = json.loads(lenient.stdout)
    assert report["rows"] == 4 and [s["line"] for s in report["skipped"]] == [4]
    assert "skipped 1 bad line(s): 4" in lenient.stderr


def test_missing_rate_and_column_are_clear_errors(tmp_path):
    log = pololu_log(tmp_path / "x.log", [(0, 0, 16384)] * 5)
    no_rate = imulib("decode", log, "--format", "pololu", "-o", tmp_path / "o.csv")
    assert no_rate.returncode == 1 and "rate_hz" in no_rate.stderr
    csv = tmp_path / "o.csv"
    imulib("decode", log, "--format", "pololu", "--rate", 10, "-o", csv, check=True)
    missing = imulib("allan", csv, "--column", "gz_rads")
    assert missing.returncode == 1 and "no column 'gz_rads'" in missing.stderr
    text = csv.read_text().splitlines()
    text[3] = text[3].replace(text[3].split(",")[3], "", 1)
    csv.write_text("\n".join(text) + "\n")
    hole = imulib("allan", csv, "--column", "az_mps2", "--rate", 10)
    assert hole.returncode == 1 and "line 4" in hole.stderr


def test_calibrate_six_positions(tmp_path):
    # Six static positions simulated with the LSM303D preset (bias (+30, −20, +45) mg, scale
    # (+0.5, −0.3, +0.8) %): the estimates recover them within 5 reported standard errors plus
    # the preset's bias instability (20 µg Gauss–Markov, which least squares cannot average out).
    model = error_model.lsm303d_accel()
    rng = np.random.default_rng(11)
    files = []
    ups = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1), "+z": (2, 1), "-z": (2, -1)}
    for name, (axis, sign) in ups.items():
        a = np.zeros((400, 3))
        a[:, axis] = sign * STANDARD_GRAVITY_MPS2
        rec = error_model.simulate_accel(model, a, 50.0, rng)
        files.append(pololu_log(tmp_path / f"{name}.log", rec.counts.tolist()))
    out = imulib("calibrate", *files, "--format", "pololu", "--rate", 50, "--json", check=True)
    params = {row["parameter"]: row for row in json.loads(out.stdout)["parameters"]}
    gm = 3 * 20e-6 * STANDARD_GRAVITY_MPS2
    for i, axis in enumerate("xyz"):
        b = params[f"b_{axis}"]
        assert abs(b["estimate"] - model.bias_mps2[i]) < 5 * b["std_error"] + gm
        s = params[f"S_{axis}"]
        assert abs(s["estimate"] - model.scale_factor[i]) < 5 * s["std_error"] + 1e-4
    wrong = imulib("calibrate", *files[:5], "--format", "pololu", "--rate", 50)
    assert wrong.returncode == 2 and "six files" in wrong.stderr  # a usage error (issue 25)


# --- issue 14: time is data, files are safe, plausibility ------------------------------------

COLUMNS = "t_ms,ax_counts,ay_counts,az_counts"
ACC_LSB = sensor("LSM303D-accel").sensitivity_si(2)  # 0.061 mg/LSB at ±2 g (LSM303D datasheet)


def columns_log(path, times_ms, ax=1672):
    path.write_text("".join(f"{t} {ax} 0 16393\n" for t in times_ms))
    return path


def one_line_error(proc):
    """Exit 1 with one error line (notes such as the sampling verdict may precede it)."""
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert all(line.startswith("imulib: ") for line in lines), proc.stderr  # no traceback
    errors = [line for line in lines if line.startswith("imulib: error: ")]
    assert len(errors) == 1, proc.stderr
    return errors[0]


def test_kalman_integrates_over_a_gap(tmp_path):
    # Issue 14 defect 1: 1672 counts = 1.0002 m/s² for 5 s, a 60 s gap, 5 s more. The velocity
    # after 69.99 s is a·t = 70.0 m/s (it came out 10 with a constant 10 ms step).
    log = columns_log(
        tmp_path / "g.log", [i * 10 + (60000 if i >= 500 else 0) for i in range(1000)]
    )
    out = imulib("kalman", log, "--format", "columns", "--columns", COLUMNS, "--column",
                 "ax_mps2", "--json", check=True)  # fmt: skip
    summary = json.loads(out.stdout)
    a = 1672 * ACC_LSB
    assert summary["final_state"][1] == pytest.approx(a * 69.99, rel=1e-3)
    assert summary["sampling"]["verdict"] == "gaps" and summary["steps"].startswith("time-varying")
    assert summary["sampling"]["gaps"][0]["line"] == 501
    assert "1 gap(s), 6000 sample(s) missing" in out.stderr  # reported without --json too


def test_kalman_uses_each_interval_of_a_jittery_log(tmp_path):
    # Issue 14 defect 1: intervals of 2-65 ms (median 10 ms, mean ~15 ms); v = a·T at the end.
    rng = np.random.default_rng(5)
    dt = rng.choice([2, 5, 10, 10, 10, 20, 65], size=600)
    t = np.r_[0, np.cumsum(dt)]
    log = columns_log(tmp_path / "j.log", t.tolist())
    out = imulib("kalman", log, "--format", "columns", "--columns", COLUMNS, "--column",
                 "ax_mps2", "--json", check=True)  # fmt: skip
    summary = json.loads(out.stdout)
    assert summary["sampling"]["verdict"] in ("jitter", "irregular")
    assert summary["final_state"][1] == pytest.approx(1672 * ACC_LSB * t[-1] / 1e3, rel=1e-3)


def test_allan_refuses_an_irregular_record_unless_asked(tmp_path):
    log = columns_log(
        tmp_path / "g.log", [i * 10 + (60000 if i >= 500 else 0) for i in range(1000)]
    )
    base = ("allan", log, "--format", "columns", "--columns", COLUMNS, "--column", "az_mps2")
    err = one_line_error(imulib(*base))
    assert "needs uniform sampling" in err and "6000 sample(s) missing" in err
    seg = json.loads(imulib(*base, "--irregular", "longest-segment", "--json", check=True).stdout)
    assert seg["n_samples"] == 500 and "longest segment" in seg["decision"]
    res = json.loads(imulib(*base, "--irregular", "resample", "--json", check=True).stdout)
    assert res["n_samples"] == 6999 + 1 and "interpolation" in res["decision"]


def test_decode_keeps_microsecond_timestamps_after_days_of_uptime(tmp_path):
    # Issue 14 defect 2: past 10⁶ s (11.6 days of millis()) t_s lost its milliseconds.
    start = 4_000_000_000  # 46 days
    log = columns_log(tmp_path / "up.log", [start + 10 * i for i in range(100)])
    csv = tmp_path / "up.csv"
    imulib("decode", log, "--format", "columns", "--columns", COLUMNS, "-o", csv, check=True)
    t = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=0)
    assert np.unique(t).size == 100
    np.testing.assert_array_equal(t, (start + 10 * np.arange(100)) / 1e3)
    imulib("allan", csv, "--column", "az_mps2", "--json", check=True)


def test_no_output_overwrites_an_input_or_an_existing_file(tmp_path):
    # Issue 14 defect 6: `decode keep.log ... -o keep.log` destroyed the raw log.
    keep = pololu_log(tmp_path / "keep.log", [(1, 2, 16384)] * 5)
    before = keep.read_bytes()
    err = one_line_error(imulib("decode", keep, "--format", "pololu", "--rate", 10, "--lenient",
                                "-o", keep))  # fmt: skip
    assert "is an input" in err and keep.read_bytes() == before
    out = tmp_path / "o.csv"
    imulib("decode", keep, "--format", "pololu", "--rate", 10, "-o", out, check=True)
    out.write_text("precious")
    err = one_line_error(imulib("decode", keep, "--format", "pololu", "--rate", 10, "-o", out))
    assert "--force" in err and out.read_text() == "precious"
    imulib("decode", keep, "--format", "pololu", "--rate", 10, "-o", out, "--force", check=True)
    assert out.read_text().startswith("t_s,")
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # as open(path, "w") would make it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.log", "o.csv"]  # no temp files


def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    from imulib import cli
    from imulib.cli import outputs

    keep = pololu_log(tmp_path / "keep.log", [(1, 2, 16384)] * 5)
    out = tmp_path / "o.csv"

    def interrupted(table, columns):
        table.fh.write(b"0.0,1")  # half a file, then the run dies
        raise KeyboardInterrupt

    # the CSV writer of every table, also of a streamed decode (issue 27)
    monkeypatch.setattr(outputs.TableWriter, "write", interrupted)
    # issue 25: an interrupt is one line and the conventional status 128 + SIGINT, no traceback
    assert (
        cli.main(["decode", str(keep), "--format", "pololu", "--rate", "10", "-o", str(out)]) == 130
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.log"]


def test_clean_errors_instead_of_tracebacks(tmp_path):
    # Issue 14 defect 7.
    log = pololu_log(tmp_path / "x.log", [(0, 0, 16384)] * 5)
    csv = tmp_path / "x.csv"
    imulib("decode", log, "--format", "pololu", "--rate", 10, "-o", csv, check=True)
    zero = imulib("kalman", csv, "--rate", 0, "--column", "az_mps2")
    assert zero.returncode == 2 and "positive" in zero.stderr and "Traceback" not in zero.stderr
    err = one_line_error(imulib("decode", log, "--format", "pololu", "--rate", 10, "-o",
                                tmp_path / "missing" / "o.csv"))  # fmt: skip
    assert "does not exist" in err and "missing" in err
    err = one_line_error(imulib("decode", tmp_path, "--format", "pololu", "--rate", 10, "-o",
                                tmp_path / "o.csv"))  # fmt: skip
    assert "is a directory" in err and str(tmp_path) in err
    err = one_line_error(imulib("decode", log, "--format", "pololu", "--rate", 10, "-o", tmp_path))
    assert "is a directory" in err
    if Path("/sys/kernel").is_dir():  # unwritable even for root (sysfs)
        unwritable = Path("/sys/kernel/imulib-test.csv")
        err = one_line_error(imulib("decode", log, "--format", "pololu", "--rate", 10, "-o",
                                    unwritable))  # fmt: skip
        assert err.startswith(f"imulib: error: {unwritable}: ")


def test_columns_with_spaces_rate_with_timestamps_and_pdf(tmp_path):
    # Issue 14 defect 8.
    log = columns_log(tmp_path / "c.log", [10 * i for i in range(200)])
    spaced = tmp_path / "spaced.csv"
    imulib("decode", log, "--format", "columns", "--columns", "t_ms, ax_counts, ay_counts, "
           "az_counts", "-o", spaced, check=True)  # fmt: skip
    header = spaced.read_text().splitlines()[0]
    assert header == "t_s,ax_mps2,ay_mps2,az_mps2"  # converted, not passed through as counts
    wrong = imulib("decode", log, "--format", "columns", "--columns", COLUMNS, "--rate", 50,
                   "-o", tmp_path / "w.csv")  # fmt: skip
    assert "contradicts the timestamps" in one_line_error(wrong)
    agree = imulib("decode", log, "--format", "columns", "--columns", COLUMNS, "--rate", 100,
                   "-o", tmp_path / "a.csv", check=True)  # fmt: skip
    assert "given, checked against the timestamps" in agree.stderr
    pdf = tmp_path / "k.pdf"
    imulib("kalman", spaced, "--column", "ax_mps2", "-o", pdf, check=True)
    assert pdf.read_bytes().startswith(b"%PDF") and not (tmp_path / "k.png").exists()
    bad = imulib("kalman", spaced, "--column", "ax_mps2", "-o", tmp_path / "k.jpg")
    assert ".png, .pdf, .svg" in one_line_error(bad)


def test_allan_warns_on_too_few_samples(tmp_path):
    # Issue 14 defect 9: 3 samples gave one τ and five "noise terms" without a word.
    csv = tmp_path / "three.csv"
    csv.write_text("t_s,az_mps2\n0,9.8\n0.1,9.81\n0.2,9.79\n")
    out = imulib("allan", csv, "--column", "az_mps2", "--json", check=True)
    warnings = json.loads(out.stdout)["warnings"]
    assert any("only 1 averaging time(s) from 3 samples" in w for w in warnings)
    assert "warning: only 1 averaging time" in out.stderr


def test_kalman_warns_when_p0_is_too_large_for_float64(tmp_path):
    csv = tmp_path / "k.csv"
    csv.write_text("t_s,ax_mps2\n" + "".join(f"{i / 10},{1.0 + i % 3 / 100}\n" for i in range(50)))
    # Issue 14 defect 9: P0 or q = 1e300 gave a silent result. float64 has ~16 digits, so
    # anything over 1e12 × r is flagged (with the ratio).
    out = imulib("kalman", csv, "--column", "ax_mps2", "--p0", 1e300, "--json", check=True)
    (warning,) = json.loads(out.stdout)["warnings"]
    assert "--p0 1e+300 is 1e+302 × the measurement variance" in warning
    out = imulib("kalman", csv, "--column", "ax_mps2", "--q", 1e300, "--json", check=True)
    assert "--q 1e+300" in json.loads(out.stdout)["warnings"][0]
    out = imulib("kalman", csv, "--column", "ax_mps2", "--json", check=True)
    assert json.loads(out.stdout)["warnings"] == []  # the defaults are plausible


def test_calibrate_refuses_positions_that_are_not_six_orientations(tmp_path):
    # Issue 14 defect 9: the same file six times, or +x and -x swapped, gave S = -1 and exit 0.
    g = STANDARD_GRAVITY_MPS2
    ups = {"+x": (0, 1), "-x": (0, -1), "+y": (1, 1), "-y": (1, -1), "+z": (2, 1), "-z": (2, -1)}
    files = {}
    for name, (axis, sign) in ups.items():
        counts = [0, 0, 0]
        counts[axis] = round(sign * g / ACC_LSB)
        files[name] = pololu_log(tmp_path / f"{name}.log", [tuple(counts)] * 20)
    opts = ("--format", "pololu", "--rate", 50)
    same = imulib("calibrate", *[files["+z"]] * 6, *opts)
    err = one_line_error(same)
    assert "not the six orientations" in err and "condition number" in err
    order = [files[p] for p in ("-x", "+x", "+y", "-y", "+z", "-z")]
    assert "+x (" in one_line_error(imulib("calibrate", *order, *opts))
    good = imulib("calibrate", *[files[p] for p in ups], *opts, "--json", check=True)
    assert json.loads(good.stdout)["condition_number"] == pytest.approx(
        np.sqrt(2) * g / np.sqrt(6), rel=2e-3
    )
