"""The imulib command driven as a subprocess, on fixture logs (good and corrupt)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from imulib import error_model
from imulib.units import STANDARD_GRAVITY_MPS2


def imulib(*args, check=False):
    proc = subprocess.run(
        [sys.executable, "-m", "imulib", *map(str, args)], capture_output=True, text=True
    )
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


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
    assert wrong.returncode == 1 and "six files" in wrong.stderr
