"""``make bench``: imulib against filterpy and allantools, side by side in one run.

Cases (the thesis's sizes: 50,000 and 882,472 samples; and the month-long record of its
future work, 100 Hz × 30 days = 259,200,000 samples of raw int16 counts on disk):

* ``kalman-cv-*`` / ``kalman-wiener-*``: :func:`imulib.kalman.run` (exact fast path) against
  filterpy's ``KalmanFilter`` predict/update loop; ``*-batch`` against ``batch_filter``;
* ``allan-*``: :func:`imulib.allan.adev` *with* confidence intervals and noise identification
  against allantools' ``oadev`` *without* them, octave τ;
* ``allan-month-stream``: :func:`imulib.allan.adev_stream` on a memory-mapped ``.npy`` of int16
  counts (generated once into ``benchmarks/``, not committed), in a child process whose peak
  RSS is the reported memory; reference: the in-memory :func:`imulib.allan.adev` of the same
  record as float64 (allantools would need several copies of 2 GB).

* ``track-causal-ekf`` / ``track-command``: issue 23's speed goals (:func:`track_cases`);
  ``track-engine-crossover-*``: where ``imulib track``'s Python loops cost what numba's fixed
  cost does (:func:`track_crossover`, :data:`imulib.tracking.COMPILED_MIN_SAMPLES`).
* ``decode-pololu-2M`` / ``allan-pololu-2M``: ``imulib decode`` and ``imulib allan`` on a
  2,000,000-line Pololu ``Serial`` log (102 MB, generated once into ``benchmarks/``, not
  committed), each in a child process whose peak RSS is the reported memory (issue 14: bounded
  memory, at most 3x the file); reference: pandas ``read_csv`` + ``to_csv`` of the same text,
  which checks nothing (labels, field counts, int16 range, line numbers) and converts nothing.

Each goal of issue 27 is judged on its case (``GOALS``): the run ends with the measured
ratio, the target and met/missed, and for a missed goal what its profile says (``WHY_MISSED``);
``--readme`` (``make bench``) puts both tables into the README. ``--only kalman,allan`` runs
some groups alone (into ``--json``, the README untouched), for measuring one change.

Prints a table (ratio = reference_seconds / seconds: > 1 means imulib is faster) and writes
``benchmarks/results.json``: a list of objects with ``name, n, seconds, reference_seconds,
ratio, max_rel_diff, peak_mb``. ``max_rel_diff`` is the largest difference from the reference
relative to each state component's range (Kalman) or to each σ(τ) (Allan).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MONTH_SAMPLES = 100 * 86400 * 30
MONTH_FILE = HERE / "month-int16.npy"
POLOLU_LINES = 2_000_000
POLOLU_FILE = HERE / "pololu-2M.log"
ACC_LSB = 0.061e-3 * 9.80665  # LSM303D at ±2 g, m/s² per count


def peak_mb() -> float:
    """This process's peak resident memory, MB.

    VmHWM belongs to the process's own address space, which a child gets new at exec; the
    ru_maxrss fallback is inherited across fork/exec on Linux, so it would report the parent's
    peak for the month-long child.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def best_of(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def filterpy_filter(model, x0, P0):
    from filterpy.kalman import KalmanFilter

    n, m = model.F.shape[0], model.H.shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.F, kf.H, kf.Q, kf.R = model.F, model.H, model.Q, model.R
    kf.x, kf.P = x0.reshape(n, 1).copy(), P0.copy()
    return kf


def filterpy_loop(model, z, x0, P0):
    kf = filterpy_filter(model, x0, P0)
    m = model.H.shape[0]
    out = np.empty((len(z), model.F.shape[0]))
    for k in range(len(z)):
        kf.predict()
        kf.update(z[k].reshape(m, 1))
        out[k] = kf.x[:, 0]
    return out


def filterpy_batch(model, z, x0, P0):
    kf = filterpy_filter(model, x0, P0)
    means, *_ = kf.batch_filter(list(z.reshape(len(z), model.H.shape[0], 1)))
    return means[:, :, 0]


#: One data line of each text format, printed for sample k (Pololu sketches at rest, z up),
#: and the read_log arguments; the ``columns`` log carries a millis() clock, the others none.
_FORMAT_LINES = {
    "pololu": ("A: {a:6d} {b:6d} {c:6d}    M: {d:6d} {e:6d} {f:6d}", {"rate_hz": 100}),
    "pololu-legacy": ("A X: {a} Y: {b} Z: {c} M X: {d} Y: {e} Z: {f}", {"rate_hz": 100}),
    "pololu-gyro": ("G X: {a} Y: {b} Z: {c}", {"rate_hz": 100}),
    "pololu-ahrs": ("!ANG:{a:.2f},{b:.2f},{c:.2f}", {"rate_hz": 50}),
    "columns": ("{t} {a} {b} {c}", {"columns": ["t_ms", "ax_counts", "ay_counts", "az_counts"]}),
}

#: The goals of issue 27, each judged on one case of the run: (case, what is measured, the
#: target as text, the test). Ratios are reference_seconds / seconds (> 1: imulib faster).
GOALS = (
    ("kalman-cv-882472", "ratio", "≥ 1000× filterpy, diff ≤ 1e-12 of range",
     lambda r: r["ratio"] >= 1000 and r["max_rel_diff"] <= 1e-12),
    ("kalman-wiener-882472", "ratio", "≥ 1000× filterpy, diff ≤ 1e-12 of range",
     lambda r: r["ratio"] >= 1000 and r["max_rel_diff"] <= 1e-12),
    ("allan-882472", "time", "≤ 0.4× allantools oadev",
     lambda r: r["seconds"] <= 0.4 * r["reference_seconds"]),
    ("allan-month-stream", "seconds", "< 8 s, ≤ 300 MB",
     lambda r: r["seconds"] < 8.0 and r["peak_mb"] <= 300),
    *((f"decode-{fmt}-2M", "decode", "≥ 1× pandas, ≤ 3× the file in memory",
       lambda r: r["ratio"] >= 1.0 and r["peak_mb"] <= 3 * r["file_mb"]) for fmt in _FORMAT_LINES),
    *((f"read-log-overhead-{fmt}", "overhead", "output + a constant: growth ≤ 1 MB",
       lambda r: r["growth_mb"] <= 1.0) for fmt in _FORMAT_LINES),
    # issue 23 (numba's cache warm)
    ("track-causal-ekf", "samples/s", "≥ 50,000 samples/s",
     lambda r: r["samples_per_s"] >= 50_000),
    ("track-command", "wall", "< 1 s, imports included", lambda r: r["seconds"] < 1.0),
)  # fmt: skip


#: What the profile says about a goal when it is missed (printed, and put under the table).
WHY_MISSED = {
    "read-log-overhead-columns": (
        "The growth is describe_sampling's, not the reader's; by stage (tracemalloc): scanning "
        "+4.6 MB at both lengths, the timestamps +4.1 / +4.25 MB, describe_sampling +11.3 / "
        "+13.0 MB. Its burst check (imulib.bursts) works on at most 200,000 evenly spread "
        "intervals: 166,667 of the 500,000-line record, 200,000 of the 2,000,000-line one, so its "
        "copies grow up to that cap and then stay (a constant of about 13 MB). The reader's own "
        "constant used to be 23 MB (2 MB chunks through pandas), which hid it; it is 4-5 MB now."
    ),
    "allan-month-stream": (
        "Integer records take one compiled pass (imulib.allan._stream_kernel): each block's "
        "phase, and that of the 6 distinct lags beyond its 8-chunk history window, built "
        "once, exactly; all 27 τ's squares (pairwise, SIMD) and noise-identification sums "
        "from it. Measured on the shared 2-core machine (load 4-6): 11-12 s of CPU (the NumPy "
        "path 26.6 s), of which the main thread (reads + phase of the next block) 3.3 s and "
        "each of the two τ threads 3.8 s; so about 6 s wall when the two cores are free, "
        "22-24 s under that load. Per τ and sample: squares 0.62 ns, phase 0.58 ns per "
        "stream, noise sums 2.6 ns per cluster (m = 1 costs as much as 4 τ of squares)."
    ),
    "track-command": (
        "Profile of the default run (stage times in a fresh process, 2 cores at load 1.2-1.5, "
        "bytecode cached): NumPy 0.07-0.08 s (OpenBLAS started with one thread: its pool cost "
        "0.06 s more), pandas 0.24 s (read_log's DataFrame), imulib.cli's and imulib.tracking's "
        "modules 0.04 s (0.07 s when Python may not cache bytecode), reading the .mat 0.013 s "
        "(imulib.matfile: scipy.io's import, 0.1-0.2 s, is gone), the filters 0.40 s (the "
        "Python reference loops, EKF 0.22 s and Wiener with ZUPTs 0.17 s: numba's fixed cost, "
        "0.57 s, is more, track-engine-crossover-causal), the CSV 0.06 s; interpreter start and "
        "exit the rest (0.03 s; the exit's garbage collection took 0.05 s more before main() "
        "froze the imports' objects). Against the same commit before issue 23's speed work, "
        "interleaved runs at load 0.6-0.8: 0.89 s against 1.21 s (best of 6)."
    ),
}


def _measured(measure, name, r) -> str:
    if measure == "ratio":
        if name.startswith("kalman"):
            return f"{r['ratio']:.0f}× (diff {r['max_rel_diff']:.1e})"
        return f"{r['ratio']:.2f}×"
    if measure == "time":
        return f"{r['seconds'] / r['reference_seconds']:.2f}× the time"
    if measure == "samples/s":
        return f"{r['samples_per_s']:,.0f} samples/s"
    if measure == "wall":
        return f"{r['seconds']:.2f} s (cold cache {r['cold_s']:.1f} s)"
    if measure == "seconds":
        return f"{r['seconds']:.1f} s, {r['peak_mb']:.0f} MB"
    if measure == "decode":
        return f"{r['ratio']:.2f}×, {r['peak_mb'] / r['file_mb']:.2f}× the file"
    return f"{r['overhead_small_mb']:.1f} → {r['overhead_large_mb']:.1f} MB ({r['growth_mb']:+.2f})"


def judge(results) -> list[dict]:
    """Each goal of GOALS whose case is in ``results``: measured value, target, met or not."""
    by_name = {r["name"]: r for r in results}
    out = []
    for name, measure, target, test in GOALS:
        r = by_name.get(name)
        if r is None:
            continue
        value = _measured(measure, name, r)
        met = bool(test(r))
        why = "" if met else WHY_MISSED.get(name, "")
        out.append({"case": name, "measured": value, "target": target, "met": met, "why": why})
    return out


def goals_table(results) -> str:
    lines = ["| goal (issue 27) | measured | target | |", "|---|---|---|---|"]
    for g in judge(results):
        verdict = "met" if g["met"] else "**missed**"
        lines.append(f"| {g['case']} | {g['measured']} | {g['target']} | {verdict} |")
    notes = [f"* {g['case']}: {g['why']}" for g in judge(results) if g["why"]]
    return "\n".join(lines + ([""] + notes if notes else []))


def row(name, n, seconds, reference_seconds, max_rel_diff, reference, **extra):
    """One entry of results.json (ratio > 1: imulib is faster than the reference)."""
    return dict(name=name, n=n, seconds=seconds, reference_seconds=reference_seconds,
                ratio=reference_seconds / seconds, max_rel_diff=max_rel_diff, peak_mb=peak_mb(),
                reference=reference, **extra)  # fmt: skip


def range_rel_diff(x, ref):
    span = np.ptp(ref, axis=0)
    span[span == 0] = 1.0
    return float(np.max(np.abs(x - ref) / span))


def kalman_cases(sizes, rng):
    from imulib import kalman, models

    out = []
    for label, build, measure in (
        ("cv", models.constant_velocity, "velocity"),
        ("wiener", models.constant_acceleration, "acceleration"),
    ):
        model = build(0.02, 1e-3, 1e-4, axes=2, measure=measure)
        n, m = model.F.shape[0], model.H.shape[0]
        x0, P0 = np.zeros(n), np.eye(n)
        for size in sizes:
            z = rng.normal(0.0, 1e-2, (size, m)) + np.linspace(0, 0.05, size)[:, None]
            t_imu, res = best_of(partial(kalman.run, model, z, x0=x0, P0=P0), 9)
            t_ref, ref = best_of(partial(filterpy_loop, model, z, x0, P0), 1)
            diff = range_rel_diff(res.x, ref)
            out.append(row(f"kalman-{label}-{size}", size, t_imu, t_ref, diff,
                           "filterpy predict/update loop", method=res.method))  # fmt: skip
            if size <= 50_000:
                t_b, ref_b = best_of(partial(filterpy_batch, model, z, x0, P0), 1)
                out.append(row(f"kalman-{label}-{size}-batch", size, t_imu, t_b,
                               range_rel_diff(res.x, ref_b), "filterpy batch_filter",
                               method=res.method))  # fmt: skip
    return out


def allan_cases(sizes, rng):
    import allantools

    from imulib import allan

    out = []
    for size in sizes:
        x = rng.normal(0.0, 1.5e-3 * 9.80665, size)  # white noise, m/s², as the static stand-in
        rate = 100.0
        t_imu, res = best_of(partial(allan.adev, x, rate, "octave", unit="m/s^2"), 9)
        oadev = partial(allantools.oadev, x, rate=rate, data_type="freq", taus="octave")
        t_ref, ref = best_of(oadev, 9)
        taus_ref, dev_ref = ref[0], ref[1]
        common = np.isin(np.round(res.tau_s * rate), np.round(taus_ref * rate))
        ref_common = np.isin(np.round(taus_ref * rate), np.round(res.tau_s * rate))
        diff = float(np.max(np.abs(res.adev[common] / dev_ref[ref_common] - 1)))
        note = "imulib includes chi-square intervals and noise identification"
        out.append(row(f"allan-{size}", size, t_imu, t_ref, diff,
                       "allantools oadev (no intervals)", note=note))  # fmt: skip
    return out


def make_month_file():
    if MONTH_FILE.exists() and np.load(MONTH_FILE, mmap_mode="r").shape == (MONTH_SAMPLES,):
        return
    rng = np.random.default_rng(2017)
    mm = np.lib.format.open_memmap(MONTH_FILE, mode="w+", dtype=np.int16, shape=(MONTH_SAMPLES,))
    chunk = 10_000_000
    walk = 0.0
    for start in range(0, MONTH_SAMPLES, chunk):
        stop = min(start + chunk, MONTH_SAMPLES)
        # 16393 counts of gravity + 17-count white noise + a slow random walk (bias drift).
        steps = rng.normal(0.0, 0.002, stop - start).cumsum() + walk
        walk = steps[-1]
        mm[start:stop] = np.rint(16393 + rng.normal(0.0, 17.0, stop - start) + steps)
    mm.flush()
    del mm


def month_child(which):
    """Run in a child process so that ru_maxrss is this case's own peak memory."""
    from imulib import allan

    if which == "stream":
        # Imported before the clock like imulib.allan (numba itself takes 0.45 s); loading
        # the compiled loops from numba's cache (0.5 s) stays inside the timed call.
        import imulib.allan._stream_kernel  # noqa: F401

    t0 = time.perf_counter()
    if which == "stream":
        # The path, not a memmap object: the stream maps one chunk at a time, so the pages it
        # has read do not stay in this process's resident set.
        res = allan.adev_stream(MONTH_FILE, 100.0, "octave", scale=ACC_LSB, unit="m/s^2")
    else:
        counts = np.load(MONTH_FILE, mmap_mode="r")
        res = allan.adev(np.asarray(counts, dtype=np.float64) * ACC_LSB, 100.0, "octave",
                         unit="m/s^2")  # fmt: skip
    seconds = time.perf_counter() - t0
    json.dump(
        {
            "seconds": seconds,
            "peak_mb": peak_mb(),
            "tau_s": res.tau_s.tolist(),
            "adev": res.adev.tolist(),
        },
        sys.stdout,
    )


def month_case():
    make_month_file()
    # numba compiles the stream's loops once per machine (cache=True, kept beside the module):
    # warm that cache here, so that the timed child measures the pass, not the compiler.
    from imulib import allan

    allan.adev_stream(np.zeros(1000, dtype=np.int16), 100.0, allow_counts=True)

    def child(which):
        proc = subprocess.run(
            [sys.executable, __file__, "--month-child", which],
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(proc.stdout)

    stream, memory = child("stream"), child("memory")
    tau_s, tau_m = np.array(stream["tau_s"]), np.array(memory["tau_s"])
    dev_s = np.array(stream["adev"])[np.isin(tau_s, tau_m)]
    dev_m = np.array(memory["adev"])[np.isin(tau_m, tau_s)]
    reference = f"imulib adev in memory (float64, peak {memory['peak_mb']:.0f} MB)"
    result = row("allan-month-stream", MONTH_SAMPLES, stream["seconds"], memory["seconds"],
                 float(np.max(np.abs(dev_s / dev_m - 1))), reference)  # fmt: skip
    result["peak_mb"] = stream["peak_mb"]  # the child's own peak, not this process's
    return [result]


def make_pololu_file():
    """The 2-million-line log of the lsm303-arduino Serial example at rest (z up), once."""
    if POLOLU_FILE.exists() and POLOLU_FILE.stat().st_size == 51 * POLOLU_LINES:
        return
    rng = np.random.default_rng(2017)
    mean = np.array([0, 0, 16393, 2000, -1500, 3000])
    tmp = POLOLU_FILE.with_suffix(".tmp")
    with open(tmp, "w") as fh:
        for _ in range(POLOLU_LINES // 200_000):
            counts = np.rint(mean + rng.normal(0.0, 17.0, (200_000, 6))).astype(int)
            np.savetxt(fh, counts, fmt="A: %6d %6d %6d    M: %6d %6d %6d")
    tmp.replace(POLOLU_FILE)


def cli_child(argv):
    """Run ``imulib ARGV`` in this (child) process; report its time and own peak memory."""
    import contextlib
    import io

    from imulib import cli

    out = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out):
        status = cli.main(argv)
    json.dump({"seconds": time.perf_counter() - t0, "peak_mb": peak_mb(), "status": status,
               "stdout": out.getvalue()}, sys.stdout)  # fmt: skip


#: How pandas reads each format for the decode reference (separator, the number columns): the
#: same text, split but not checked; the AHRS lines keep "!ANG:roll" as one text column.
_PANDAS_READ = {
    "pololu": (r"\s+", [1, 2, 3, 5, 6, 7]),
    "pololu-legacy": (r"\s+", [2, 4, 6, 9, 11, 13]),
    "pololu-gyro": (r"\s+", [2, 4, 6]),
    "pololu-ahrs": (",", None),
    "columns": (r"\s+", None),
}


def pandas_child(out_csv, fmt="pololu", log=POLOLU_FILE):
    """The reference: pandas parses the same text (no checks) and writes it back."""
    import pandas as pd

    sep, usecols = _PANDAS_READ[fmt]
    t0 = time.perf_counter()
    frame = pd.read_csv(log, sep=sep, header=None, usecols=usecols)
    frame.to_csv(out_csv, index=False)
    json.dump({"seconds": time.perf_counter() - t0, "peak_mb": peak_mb()}, sys.stdout)


def pololu_cases():
    make_pololu_file()
    out_csv, ref_csv = HERE / "pololu-2M.csv", HERE / "pololu-2M-reference.csv"

    def child(*args):
        proc = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True,
                              check=True)  # fmt: skip
        return json.loads(proc.stdout)

    log = ["--format", "pololu", "--rate", "100", "-q"]
    decodes, references = [], []
    for _ in range(3):  # best of 3, side by side, so that both see the same load
        decodes.append(child("--cli-child", "decode", str(POLOLU_FILE), *log, "-o", str(out_csv),
                             "--force"))  # fmt: skip
        references.append(child("--pandas-child", str(ref_csv)))
    decode = min(decodes, key=lambda r: r["seconds"])
    reference = min(references, key=lambda r: r["seconds"])
    allan_run = child("--cli-child", "allan", str(POLOLU_FILE), *log, "--column", "az_mps2",
                      "--json")  # fmt: skip
    # The decoded z axis is the counts times the LSB, exactly as the reference's counts say.
    import pandas as pd

    az = pd.read_csv(out_csv, usecols=["az_mps2"])["az_mps2"].to_numpy()
    counts = pd.read_csv(ref_csv, usecols=["3"])["3"].to_numpy()
    diff = float(np.max(np.abs(az / (counts * ACC_LSB) - 1)))
    out_csv.unlink()
    ref_csv.unlink()
    file_mb = POLOLU_FILE.stat().st_size / 1e6
    ref = f"pandas read_csv + to_csv, unchecked (peak {reference['peak_mb']:.0f} MB)"
    rows = []
    for name, run in (("decode-pololu-2M", decode), ("allan-pololu-2M", allan_run)):
        assert run["status"] == 0, run
        r = row(name, POLOLU_LINES, run["seconds"], reference["seconds"], diff, ref,
                file_mb=file_mb)  # fmt: skip
        r["peak_mb"] = run["peak_mb"]  # the child's own peak
        rows.append(r)
    return rows


# read_log alone in a child process: its time, its peak RSS (VmHWM) after the imports and at
# the end, and the bytes of the arrays it returns (issue 25: "output arrays plus a constant").
_READ_LOG_CHILD = """
import json, sys, time
import pandas as pd
from imulib import read_log
def hwm():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) / 1024 for l in fh if l.startswith("VmHWM:"))
fmt, path = sys.argv[1], sys.argv[2]
base = hwm()
t0 = time.perf_counter()
if fmt == "pandas":
    df = pd.read_csv(path, sep=r"\\s+", header=None)
else:
    kw = {"rate_hz": 100} if fmt == "pololu" else {"columns": ["t_ms", "ax_counts", "ay_counts",
                                                               "az_counts"]}
    df = read_log(path, fmt, **kw)
seconds = time.perf_counter() - t0
out = sum(df[c].to_numpy().nbytes for c in df) + df.attrs.get("line", df.index).nbytes
json.dump({"seconds": seconds, "peak_mb": hwm(), "imports_mb": base, "output_mb": out / 2**20},
          sys.stdout)
"""
COLUMNS_FILE = HERE / "columns-2M.log"


def make_columns_file():
    """The 2,000,000-line ``columns`` log (t_ms and three raw counts, 60 MB, 100 Hz), once."""
    if not (COLUMNS_FILE.exists() and COLUMNS_FILE.stat().st_size == 30 * POLOLU_LINES):
        rng = np.random.default_rng(2025)
        t = 10_000_000 + 10 * np.arange(POLOLU_LINES)
        counts = np.rint([0, 0, 16393] + rng.normal(0.0, 17.0, (POLOLU_LINES, 3))).astype(int)
        with open(COLUMNS_FILE.with_suffix(".tmp"), "w") as fh:
            np.savetxt(fh, np.column_stack([t, counts]), fmt="%d %6d %6d %6d")
        COLUMNS_FILE.with_suffix(".tmp").replace(COLUMNS_FILE)


def write_format_lines(path, fmt, lines):
    """``lines`` lines of a text format (_FORMAT_LINES), seeded by their number."""
    template = _FORMAT_LINES[fmt][0]
    rng = np.random.default_rng(lines)
    v = np.rint([0, 0, 16393, 2000, -1500, 3000] + rng.normal(0, 17.0, (lines, 6)))
    with open(path, "w") as fh:
        for k, (a, b, c, d, e, f) in enumerate(v.astype(int).tolist()):
            fh.write(template.format(t=10_000_000 + 10 * k, a=a, b=b, c=c, d=d, e=e, f=f) + "\n")


def decode_cases(repeat=3):
    """``decode-<format>-2M`` for the text formats other than ``pololu`` (that one is in
    :func:`pololu_cases`): ``imulib decode`` of 2,000,000 lines in a child process, best of
    ``repeat``, its peak RSS the memory; reference: pandas ``read_csv`` + ``to_csv`` of the same
    text (:data:`_PANDAS_READ`), best of ``repeat``. The ``columns`` log is the 60 MB one of
    :func:`read_log_memory_cases`; the others are generated once into ``benchmarks/`` (not
    committed). Every output is compared with the reference's numbers."""
    import pandas as pd

    make_columns_file()
    rows = []
    for fmt in ("pololu-legacy", "pololu-gyro", "pololu-ahrs", "columns"):
        log = COLUMNS_FILE if fmt == "columns" else HERE / f"{fmt}-2M.log"
        if not log.exists():
            write_format_lines(log.with_suffix(".tmp"), fmt, POLOLU_LINES)
            log.with_suffix(".tmp").replace(log)
        extra = _FORMAT_LINES[fmt][1]
        options = (["--columns", ",".join(extra["columns"])] if fmt == "columns"
                   else ["--rate", str(extra["rate_hz"])])  # fmt: skip
        out_csv, ref_csv = HERE / f"{fmt}-2M.csv", HERE / f"{fmt}-2M-reference.csv"
        runs, refs = [], []
        for _ in range(repeat):  # side by side, so that both see the same load
            runs.append(_child("--cli-child", "decode", str(log), "--format", fmt, *options,
                               "-q", "-o", str(out_csv), "--force"))  # fmt: skip
            refs.append(_child("--pandas-child", os.pathsep.join([str(ref_csv), fmt, str(log)])))
        run, ref = min(runs, key=lambda r: r["seconds"]), min(refs, key=lambda r: r["seconds"])
        assert run["status"] == 0, run
        ours, theirs = pd.read_csv(out_csv).iloc[:, -1], pd.read_csv(ref_csv).iloc[:, -1]
        ratio = ours.to_numpy() / theirs.to_numpy()  # the last column, SI / file units: constant
        diff = float(np.max(np.abs(ratio / ratio[0] - 1)))
        out_csv.unlink()
        ref_csv.unlink()
        file_mb = log.stat().st_size / 1e6
        r = row(f"decode-{fmt}-2M", POLOLU_LINES, run["seconds"], ref["seconds"], diff,
                f"pandas read_csv + to_csv, unchecked (peak {ref['peak_mb']:.0f} MB)",
                file_mb=file_mb)  # fmt: skip
        r["peak_mb"] = run["peak_mb"]  # the child's own peak
        rows.append(r)
        print(
            f"{r['name']}: {run['seconds']:.2f} s, peak {run['peak_mb']:.0f} MB "
            f"({run['peak_mb'] / file_mb:.2f}× the file); pandas {ref['seconds']:.2f} s"
        )
    return rows


def _child(*args):
    proc = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True,
                          check=True)  # fmt: skip
    return json.loads(proc.stdout)


def read_log_memory_cases():
    """``read-log-*-2M``: read_log's peak memory against its output arrays (pololu, columns).

    The 2,000,000-line ``columns`` log (t_ms and three raw counts, 60 MB, 100 Hz) is generated
    once into ``benchmarks/`` (not committed); reference: pandas ``read_csv`` of the same text.
    ``peak_mb - imports_mb - output_mb`` is what reading costs beyond its result.
    """
    make_pololu_file()
    make_columns_file()

    def child(*args):
        proc = subprocess.run([sys.executable, "-c", _READ_LOG_CHILD, *map(str, args)],
                              capture_output=True, text=True, check=True)  # fmt: skip
        return json.loads(proc.stdout)

    rows = []
    for fmt, file in (("pololu", POLOLU_FILE), ("columns", COLUMNS_FILE)):
        run, ref = child(fmt, file), child("pandas", file)
        file_mb = file.stat().st_size / 2**20
        r = row(f"read-log-{fmt}-2M", POLOLU_LINES, run["seconds"], ref["seconds"], 0.0,
                f"pandas read_csv, unchecked (peak {ref['peak_mb']:.0f} MB)", file_mb=file_mb,
                imports_mb=run["imports_mb"], output_mb=run["output_mb"])  # fmt: skip
        r["peak_mb"] = run["peak_mb"]  # the child's own peak
        rows.append(r)
        print(f"{r['name']}: {run['seconds']:.2f} s, peak {run['peak_mb']:.0f} MB = imports "
              f"{run['imports_mb']:.0f} + output {run['output_mb']:.0f} + "
              f"{run['peak_mb'] - run['imports_mb'] - run['output_mb']:.0f} MB "
              f"({file_mb:.0f} MB file)")  # fmt: skip
    return rows


# read_log in a child process under tracemalloc: the peak of what it allocates beyond the arrays
# it returns (issue 25, class 12: "output arrays plus a constant", on every text format).
_OVERHEAD_CHILD = """
import json, sys, time, tracemalloc
from imulib import read_log
fmt, path, extra = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
tracemalloc.start()
t0 = time.perf_counter()
df = read_log(path, fmt, **extra)
seconds = time.perf_counter() - t0
peak = tracemalloc.get_traced_memory()[1]
out = sum(df[c].to_numpy().nbytes for c in df) + df.attrs["line"].nbytes
json.dump({"seconds": seconds, "overhead_mb": (peak - out) / 2**20, "output_mb": out / 2**20},
          sys.stdout)
"""

#: The two record lengths whose overheads are compared.
OVERHEAD_LINES = (500_000, 2_000_000)


def read_log_overhead_cases():
    """``read-log-overhead-<format>``: read_log's allocations beyond its output, at 500,000 and
    at 2,000,000 lines of each text format (generated into a temporary folder, deleted after).

    "Output arrays plus a constant" holds when the overhead does not grow with the record:
    the goal is a growth of at most 1 MB from the short record to the long one (before issue
    25's block-wise intervals a log's peak grew by about 9 MB per million lines once it passed
    the parsing's own constant: one float64 interval and a mask per line while the sampling was
    described, and a mask per line while the timestamps were checked).
    """
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory(dir=HERE) as tmp:
        for fmt, (template, extra) in _FORMAT_LINES.items():
            runs = []
            for lines in OVERHEAD_LINES:
                path = Path(tmp) / f"{fmt}-{lines}.log"
                rng = np.random.default_rng(lines)
                v = np.rint([0, 0, 16393, 2000, -1500, 3000] + rng.normal(0, 17.0, (lines, 6)))
                with open(path, "w") as fh:
                    for k, (a, b, c, d, e, f) in enumerate(v.astype(int).tolist()):
                        fh.write(template.format(t=10_000_000 + 10 * k, a=a, b=b, c=c, d=d,
                                                 e=e, f=f) + "\n")  # fmt: skip
                proc = subprocess.run(
                    [sys.executable, "-c", _OVERHEAD_CHILD, fmt, str(path), json.dumps(extra)],
                    capture_output=True, text=True, check=True,
                )  # fmt: skip
                runs.append(json.loads(proc.stdout))
                path.unlink()
            small, large = runs
            growth = large["overhead_mb"] - small["overhead_mb"]
            rows.append(row(f"read-log-overhead-{fmt}", OVERHEAD_LINES[1], large["seconds"],
                            small["seconds"], 0.0,
                            f"its time at {OVERHEAD_LINES[0]:,} lines (a quarter of the lines)",
                            overhead_small_mb=small["overhead_mb"],
                            overhead_large_mb=large["overhead_mb"], growth_mb=growth,
                            output_mb=large["output_mb"]))  # fmt: skip
            # the child's traced peak (output + overhead), not this generating process's
            rows[-1]["peak_mb"] = large["output_mb"] + large["overhead_mb"]
            print(f"{rows[-1]['name']}: overhead {small['overhead_mb']:.2f} MB at "
                  f"{OVERHEAD_LINES[0]:,} lines, {large['overhead_mb']:.2f} MB at "
                  f"{OVERHEAD_LINES[1]:,} (output {large['output_mb']:.0f} MB): growth "
                  f"{growth:+.2f} MB")  # fmt: skip
    return rows


def track_cases():
    """Issue 23's speed goals on a robot record (MPU9150 path 1, 3,352 samples, 30.8 s).

    * ``track-causal-ekf``: the causal attitude EKF of ``imulib track`` (samples/s goal:
      50,000), compiled with numba, cache warm (a first call loads it; ``first_call_s``),
      against x-io Fusion's AHRS (C, per-sample Δt) on the same samples; max rel diff is
      the two filters' tilt-RMS difference relative to Fusion's (file clock, tool truth).
      ``reference_loop_s``: the same filter as the Python loop over its step functions.
    * ``track-command``: the whole ``imulib track`` (a fresh ``python -m imulib`` process,
      imports included) against the goal of 1 s, numba's and Python's bytecode caches warm
      (one untimed run first, which may write bytecode whatever the environment says);
      ``cold_s``: one run with an empty numba cache (NUMBA_CACHE_DIR), which compiles.
    """
    import imufusion

    import imulib
    from imulib import attitude, columns, datasets, scoring, tracking

    path = datasets.path("robot-mpu9150-path1")
    df = imulib.read_log(path, "robot-mat", sensor="MPU9150")
    t = df["t_s"].to_numpy()
    w, f = df[list(columns.GYRO)].to_numpy(), df[list(columns.ACCEL)].to_numpy()
    options = tracking.ATTITUDE_DEFAULTS
    first_s, _ = best_of(lambda: attitude.attitude_ekf(t, w, f, **options), 1)
    ekf_s, att = best_of(lambda: attitude.attitude_ekf(t, w, f, **options), 5)
    loop_s, _ = best_of(lambda: attitude.attitude_ekf(t, w, f, compiled=False, **options), 1)

    def fusion():  # chapter 6's settings: gain 0.5, acceleration rejection 10°, NWU
        ahrs = imufusion.Ahrs()
        settings = imufusion.AhrsSettings()
        settings.convention, settings.gain = imufusion.CONVENTION_NWU, 0.5
        settings.gyroscope_range, settings.acceleration_rejection = 2000.0, 10.0
        settings.rejection_timeout = 500
        ahrs.set_settings(settings)
        q = np.empty((t.size, 4))
        dt = np.diff(t, prepend=t[0] - np.median(np.diff(t)))
        gyro_dps, accel_g = np.degrees(w), f / 9.80665
        for k in range(t.size):
            ahrs.set_sample_period(dt[k])
            ahrs.update_no_magnetometer(gyro_dps[k], accel_g[k])
            q[k] = ahrs.get_quaternion()
        return q

    fusion_s, q_fusion = best_of(fusion, 3)
    rms = [scoring.tilt_rms_at_shifts(df, q, [0.0])[0] for q in (att.q, q_fusion)]
    rows = [row("track-causal-ekf", t.size, ekf_s, fusion_s, abs(rms[0] - rms[1]) / rms[1],
                "x-io Fusion AHRS, per-sample dt; numba cache warm",
                samples_per_s=t.size / ekf_s, first_call_s=first_s,
                reference_loop_s=loop_s)]  # fmt: skip
    out = HERE / "track-bench.csv"
    argv = [sys.executable, "-m", "imulib", "track", str(path), "--format", "robot-mat",
            "--sensor", "MPU9150", "--csv", str(out), "--force", "--quiet"]  # fmt: skip

    def command(env=None):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True, env=env)
        return time.perf_counter() - t0

    import os
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        cold = command(os.environ | {"NUMBA_CACHE_DIR": cache})
    # warms numba's own cache, and Python's bytecode cache as any installation has it after a
    # first run (an environment with PYTHONDONTWRITEBYTECODE would compile imulib's modules
    # at every start: 0.05-0.1 s)
    command({k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"})
    times = [command() for _ in range(5)]
    out.unlink()
    rows.append(row("track-command", t.size, min(times), 1.0, 0.0,
                    "goal: 1 s, imports included; numba cache warm", cold_s=cold))  # fmt: skip
    return rows + [track_crossover(smooth) for smooth in (False, True)]


_CROSSOVER = """
import sys, time
import imulib
from imulib import datasets, tracking
smooth = sys.argv[1] == "smooth"
df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
head = df.iloc[:200].reset_index(drop=True)
def clock(data, compiled):
    t0 = time.perf_counter()
    tracking.track(data, smooth=smooth, compiled=compiled)
    return time.perf_counter() - t0
clock(head, False)  # the Python path's own first-call costs
python = min(clock(df, False) for _ in range(3))
assert "numba" not in sys.modules
fixed = clock(head, True) - min(clock(head, True) for _ in range(3))
print(len(df), python, fixed, min(clock(df, True) for _ in range(3)))
"""


def track_crossover(smooth, repeat=5):
    """``track-engine-crossover-{causal,smooth}``: the record length from which
    :func:`imulib.tracking.track` is faster compiled, as :data:`imulib.tracking.
    COMPILED_MIN_SAMPLES` says it was measured: in each of ``repeat`` fresh processes (both
    engines under the same load) the Python ``track()`` of MPU9150 path 1 (3,352 samples),
    numba's fixed cost (the first compiled ``track()`` of 200 samples, importing numba and
    loading its cached code, minus a later one) and the compiled ``track()``; crossover =
    fixed / (Python − compiled per sample), the median. seconds: the Python track(),
    reference: numba's fixed cost + the compiled track() (ratio > 1: Python faster here)."""
    mode = "smooth" if smooth else "causal"
    runs = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", _CROSSOVER, mode], check=True,
                             capture_output=True, text=True).stdout  # fmt: skip
        n, python, fixed, compiled = (float(v) for v in out.split())
        runs.append((fixed / ((python - compiled) / n), python, fixed, compiled))
    crossover, python, fixed, compiled = sorted(runs)[repeat // 2]
    from imulib.tracking import COMPILED_MIN_SAMPLES

    return row(f"track-engine-crossover-{mode}", int(n), python, fixed + compiled, 0.0,
               f"numba import + cache load + compiled track(); crossover {crossover:,.0f} "
               f"samples (COMPILED_MIN_SAMPLES {COMPILED_MIN_SAMPLES[mode]:,})",
               crossover_samples=crossover, numba_fixed_s=fixed, compiled_s=compiled,
               crossovers=sorted(r[0] for r in runs))  # fmt: skip


def markdown_table(results) -> str:
    lines = [
        "| case | n | imulib [s] | reference [s] | ratio | max rel diff | peak MB | reference |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['name']} | {r['n']:,} | {r['seconds']:.4f} | {r['reference_seconds']:.3f} "
            f"| **{r['ratio']:.1f}×** | {r['max_rel_diff']:.1e} | {r['peak_mb']:.0f} "
            f"| {r['reference']} |"
        )
    return "\n".join(lines)


def write_readme(results, readme=HERE.parent / "README.md"):
    """Replace the table between the bench markers of the README."""
    begin, end = "<!-- bench:begin -->", "<!-- bench:end -->"
    text = readme.read_text(encoding="utf-8")
    start, stop = text.index(begin), text.index(end) + len(end)
    block = f"{begin}\n{markdown_table(results)}\n\n{goals_table(results)}\n{end}"
    readme.write_text(text[:start] + block + text[stop:], encoding="utf-8")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="skip the month-long record")
    parser.add_argument("--readme", action="store_true", help="put the table into README.md")
    parser.add_argument(
        "--from-json",
        action="store_true",
        help="only re-render the README table from benchmarks/results.json",
    )
    parser.add_argument(
        "--only",
        help="comma-separated groups to run (kalman, allan, logs, month); the others are "
        "skipped and the README is not touched",
    )
    parser.add_argument(
        "--json", type=Path, default=HERE / "results.json", help="where to write the results"
    )
    parser.add_argument("--month-child", choices=("stream", "memory"), help=argparse.SUPPRESS)
    parser.add_argument("--cli-child", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    parser.add_argument("--pandas-child", help=argparse.SUPPRESS)
    parser.add_argument(
        "--only-logs",
        action="store_true",
        help="only the 2-million-line log cases (merged into results.json)",
    )
    args = parser.parse_args(argv)
    if args.cli_child:
        cli_child(args.cli_child)
        return 0
    if args.pandas_child:
        pandas_child(*args.pandas_child.split(os.pathsep))
        return 0
    if args.only_logs:
        old = json.loads((HERE / "results.json").read_text())
        new = pololu_cases()
        names = {r["name"] for r in new}
        results = [r for r in old if r["name"] not in names] + new
        (HERE / "results.json").write_text(json.dumps(results, indent=1) + "\n")
        for r in new:
            print(f"{r['name']}: {r['seconds']:.2f} s, peak {r['peak_mb']:.0f} MB "
                  f"({r['peak_mb'] / r['file_mb']:.2f} x the {r['file_mb']:.0f} MB file); "
                  f"reference {r['reference_seconds']:.2f} s")  # fmt: skip
        if args.readme:
            write_readme(results)
        return 0
    if args.month_child:
        month_child(args.month_child)
        return 0
    if args.from_json:
        write_readme(json.loads((HERE / "results.json").read_text()))
        return 0
    groups = {"kalman", "allan", "logs", "track", "month"}
    if args.only:
        wanted = {g.strip() for g in args.only.split(",")}
        if not wanted <= groups:
            parser.error(f"--only takes {sorted(groups)}, got {sorted(wanted - groups)}")
        groups = wanted
    if args.quick:
        groups.discard("month")
    rng = np.random.default_rng(0)
    results = []
    if "kalman" in groups:
        results += kalman_cases((50_000, 882_472), rng)
    if "allan" in groups:
        results += allan_cases((50_000, 882_472), np.random.default_rng(1))
    if "logs" in groups:
        results += pololu_cases() + decode_cases() + read_log_memory_cases()
        results += read_log_overhead_cases()
    if "track" in groups:
        results += track_cases()
    if "month" in groups:
        results += month_case()
    machine = f"{platform.machine()}, {platform.python_version()}, numpy {np.__version__}"
    print(f"machine: {machine}")
    print(
        f"{'case':32} {'n':>11} {'imulib s':>9} {'ref s':>9} {'ratio':>8} {'max rel diff':>13} "
        f"{'peak MB':>8}"
    )
    for r in results:
        print(
            f"{r['name']:32} {r['n']:>11,} {r['seconds']:9.4f} {r['reference_seconds']:9.3f} "
            f"{r['ratio']:8.1f} {r['max_rel_diff']:13.2e} {r['peak_mb']:8.0f}"
        )
    print()
    for g in judge(results):
        print(f"{g['case']:24} {g['measured']:28} target {g['target']:42} "
              f"{'met' if g['met'] else 'MISSED'}")  # fmt: skip
        if g["why"]:
            print(f"    {g['why']}")
    args.json.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.json}")
    if args.readme and not args.only:
        write_readme(results)
        print("updated the README's table")
    return 0


if __name__ == "__main__":
    sys.exit(main())
