"""Read the robot-arm IMU recordings (Rasteiro et al. 2015) into SI DataFrames in tool axes.

Each MATLAB v5 file of the public "IMU_dataset" holds one sensor board's recording while an
ABB industrial robot moved it along a scripted path, with the robot's own tool pose
interpolated to the sensor times as ground truth. The variables (each 3×N or 4×N; in 11 of the
14 files column 0 is a placeholder, zero time and sensor values, which is dropped; in the three
InvenSense path-4 files ``ABBposition`` is stored at the robot's samples ``ABBtime`` and is
interpolated linearly to the sensor times here, which ``df.attrs["truth_interpolated"]`` says):

=================  =====================================================================
``MATLABtime``     seconds since the start of the recording (irregular, 2–78 ms steps)
``SENSacc``        specific force, g
``SENSgyro``       angular rate: °/s for the InvenSense boards; rad/s for the LSM9DS0
                   (established against the robot's rotation in chapter 6)
``SENSmag``        magnetic field, µT
``ABBposition``    tool position, mm, robot base frame (z up)
``ABBquaternion``  tool orientation, scalar first. Against the integrated gyro it is the
                   rotation from the base frame *into* the tool frame (the conjugate of
                   tool → base; chapter 6 shows the evidence), so it is conjugated here
=================  =====================================================================

The sensor axes are mapped to the robot tool axes as the data set's own example script does
(:data:`AXES`). Nothing else is changed: the LSM9DS0's gyro scale error and every board's
bias, scale and mounting misalignment are left in the data, for chapter 6 to estimate.

A dropped wireless packet is stored as a sample whose sensor values are NaN (and whose time is
0). Strict mode raises :class:`~imulib.logs.LogFormatError` at it, with ``.line`` the 1-based
sample number (placeholder excluded) and ``.field`` the first NaN column; lenient mode
(``strict=False``) drops it and lists it in ``df.attrs["skipped"]``. The same holds for ±Inf
(or a value that overflows on conversion to SI) in any variable, and for a truth quaternion
whose norm is off 1 by more than :data:`QUATERNION_NORM_TOL`, unless it is the data set's own
linear interpolation across q → −q (it lies between unit neighbours of opposite sign), which
is normalised and listed. Files are MATLAB v5 (scipy) or v7.3 (HDF5, read with h5py).

References
----------
M. Rasteiro, H. Costelha, L. Bento, P. Assunção, "Accuracy versus complexity of MARG-based
filters for remote control pointing devices", IEEE ICCE-TW 2015, pp. 51–52. Data:
github.com/miguelrasteiro/IMU_dataset (MIT licence).
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from . import columns, quaternion
from .errors import LogFormatError
from .inputs import STDIN, open_input
from .matfile import read_numeric
from .sampling import JUMP_FACTOR, describe_sampling
from .units import RAD_PER_DEG, STANDARD_GRAVITY_MPS2

__all__ = ["SENSORS", "AXES", "QUATERNION_NORM_TOL", "read_robot_mat"]

#: A truth quaternion whose norm is within this of 1 is normalised (and said); one further
#: away is an error, unless it lies between two unit neighbours of opposite sign (the data
#: set's linear interpolation across q -> -q, normalised and listed).
QUATERNION_NORM_TOL = 0.01

#: Boards of the data set and the unit their ``SENSgyro`` is stored in.
SENSORS = {
    "LSM9DS0": "rad/s",
    "MPU6050RM3100": "deg/s",
    "MPU6500RM3100": "deg/s",
    "MPU9150": "deg/s",
}

#: Sensor axes → tool axes: for each quantity, (source row, sign) of tool x, y, z
#: (the data set's example script).
AXES = {
    "LSM9DS0": {
        "acc": ((1, -1), (0, 1), (2, 1)),
        "gyro": ((1, -1), (0, 1), (2, 1)),
        "mag": ((1, -1), (0, 1), (2, -1)),
    },
    "MPU6050RM3100": {
        "acc": ((0, 1), (1, 1), (2, 1)),
        "gyro": ((0, 1), (1, 1), (2, 1)),
        "mag": ((1, -1), (0, -1), (2, -1)),
    },
    "MPU9150": {
        "acc": ((0, 1), (1, 1), (2, 1)),
        "gyro": ((0, 1), (1, 1), (2, 1)),
        "mag": ((1, 1), (0, 1), (2, -1)),
    },
}
AXES["MPU6500RM3100"] = AXES["MPU6050RM3100"]

_VARIABLES = ("MATLABtime", "SENSacc", "SENSgyro", "SENSmag", "ABBposition", "ABBquaternion")
_OPTIONAL = ("ABBtime",)
_COLUMNS = {
    "SENSacc": columns.ACCEL,
    "SENSgyro": columns.GYRO,
    "SENSmag": columns.MAG,
    "ABBposition": columns.TRUTH_POSITION,
    "ABBquaternion": columns.TRUTH_QUATERNION,
}


def _mapped(raw: np.ndarray, mapping) -> np.ndarray:
    return np.stack([sign * raw[row] for row, sign in mapping])


def _first(numbers, k=10):
    text = ", ".join(map(str, numbers[:k]))
    return (
        text + (f" … (+{len(numbers) - k} more)" if len(numbers) > k else "") if numbers else "none"
    )


def _quaternion_norms(q, norm, usable):
    """(flips, wrong): sample indices whose norm is off by more than the tolerance and that
    are (flips) or are not (wrong) on the chord between unit neighbours of opposite sign."""
    unit = usable & (np.abs(norm - 1) <= QUATERNION_NORM_TOL)
    flips, wrong = [], []
    for i in np.flatnonzero(usable & ~unit):
        before = np.flatnonzero(unit[:i])
        after = np.flatnonzero(unit[i + 1 :])
        on_chord = False
        if before.size and after.size:
            qa, qb = q[before[-1]], q[i + 1 + after[0]]
            d = qb - qa
            s = np.clip((q[i] - qa) @ d / (d @ d), 0.0, 1.0)
            on_chord = qa @ qb < 0 and np.linalg.norm(q[i] - qa - s * d) <= QUATERNION_NORM_TOL
        (flips if on_chord else wrong).append(int(i))
    return flips, wrong


def _load(path) -> dict:
    """The variables of a MATLAB v5 file (imulib.matfile, else scipy) or v7.3 file (HDF5,
    h5py), by name."""
    fh, size = open_input(path)  # a regular file, never a FIFO or device
    with fh:
        if size == 0:
            raise LogFormatError(path, 0, "file", "empty file (0 bytes), not a MATLAB file")
        head = fh.read(128)
        fh.seek(0)
        if head.startswith(b"MATLAB 7.3"):
            return _load_v73(path, fh)
        if head.startswith(b"\x89HDF"):
            return _load_v73(path, fh)
        try:  # plain matrices (the robot recordings'): without importing SciPy
            mat = read_numeric(fh.read(), _VARIABLES + _OPTIONAL)
        except OSError:
            mat = None  # loadmat meets it again and reports it
        if mat is not None:
            return mat
        fh.seek(0)
        from scipy.io import loadmat  # lazy, as h5py below: the rest of the v5 format
        from scipy.io.matlab import MatReadError

        try:
            return loadmat(fh, variable_names=_VARIABLES + _OPTIONAL)
        except (ValueError, OSError, TypeError, MatReadError, NotImplementedError) as e:
            why = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
            raise LogFormatError(path, 0, "file", f"not a readable MATLAB file: {why}") from None


# MATLAB classes of numeric matrices in a v7.3 file (the attribute MATLAB_class of a dataset).
_NUMERIC_CLASSES = {"double", "single", "int8", "uint8", "int16", "uint16", "int32", "uint32",
                    "int64", "uint64", "logical"}  # fmt: skip


def _load_v73(path, fh) -> dict:
    """A MATLAB v7.3 file: HDF5, each variable a dataset stored transposed (column-major)."""
    import h5py

    out = {}
    try:
        f = h5py.File(fh, "r")
    except OSError as e:
        raise LogFormatError(
            path, 0, "file", f"not a readable MATLAB v7.3 (HDF5) file: {e}"
        ) from None
    with f:
        for name in _VARIABLES + _OPTIONAL:
            if name not in f:
                continue
            obj = f[name]
            cls = obj.attrs.get("MATLAB_class", b"")
            cls = cls.decode() if isinstance(cls, bytes) else str(cls)
            if not isinstance(obj, h5py.Dataset) or cls not in _NUMERIC_CLASSES:
                kind = {"cell": "a cell array", "struct": "a struct", "char": "text"}
                raise LogFormatError(path, 0, name, f"{kind.get(cls, f'MATLAB class {cls!r}')}, "
                                                    "expected a numeric matrix")  # fmt: skip
            out[name] = np.asarray(obj[()]).T
    return out


def _matrices(path, mat) -> dict[str, np.ndarray]:
    """Each variable of :data:`_VARIABLES` as a float (rows, N) matrix, checked."""
    raw = {}
    for name in _VARIABLES:
        rows = 1 if name == "MATLABtime" else len(_COLUMNS[name])
        if name not in mat:
            raise LogFormatError(path, 0, name, "variable missing")
        a = np.asarray(mat[name])
        if a.dtype.kind not in "biuf":  # a cell array, struct or text: not a matrix of numbers
            what = {"O": "a cell array", "V": "a struct", "U": "text", "S": "text"}
            raise LogFormatError(path, 0, name, f"{what.get(a.dtype.kind, a.dtype)}, expected "
                                                f"a numeric {rows}xN matrix")  # fmt: skip
        a = a.astype(np.float64)
        if a.ndim != 2 or a.shape[0] != rows or a.shape[1] < 2:
            raise LogFormatError(path, 0, name, f"shape {a.shape}, expected ({rows}, N)")
        raw[name] = a
    return raw


def _interpolate_truth(raw: dict, mat) -> list[str]:
    """Interpolate a truth stored at the robot's own samples to the sensor's; their names."""
    n_samples = raw["MATLABtime"].shape[1]
    interpolated = []
    if raw["ABBposition"].shape[1] != n_samples and "ABBtime" in mat:
        # Three path-4 files store the position at the robot's own ~15 Hz samples (ABBtime,
        # same clock): interpolate linearly to the sensor times, as the other files are.
        abb_t = np.asarray(mat["ABBtime"], dtype=np.float64).ravel()
        if abb_t.size == raw["ABBposition"].shape[1]:
            t_sens = raw["MATLABtime"][0]
            raw["ABBposition"] = np.stack([np.interp(t_sens, abb_t, p) for p in raw["ABBposition"]])
            interpolated.append("ABBposition")
    return interpolated


def _without_placeholder(path, raw: dict) -> tuple[dict, bool]:
    """The samples without the file's placeholder column, and whether there was one."""
    n = {a.shape[1] for a in raw.values()}
    if len(n) != 1:
        raise LogFormatError(path, 0, "file", f"variables of different lengths {sorted(n)}")
    # Most files start with a placeholder column (zero time and sensor values; the ABB
    # columns already hold the start pose); three path-4 files do not.
    sensor_vars = ("MATLABtime", "SENSacc", "SENSgyro", "SENSmag")
    placeholder = all(np.all(raw[name][:, 0] == 0) for name in sensor_vars)
    if placeholder:
        raw = {name: a[:, 1:] for name, a in raw.items()}
    return raw, placeholder


def _in_si(raw: dict, sensor: str) -> pd.DataFrame:
    """The matrices in SI units and tool axes, as the output's columns."""
    axes = AXES[sensor]
    gyro_to_si = 1.0 if SENSORS[sensor] == "rad/s" else RAD_PER_DEG
    with np.errstate(over="ignore"):  # an overflow is inf, reported as not finite
        si = {
            "SENSacc": _mapped(raw["SENSacc"], axes["acc"]) * STANDARD_GRAVITY_MPS2,
            "SENSgyro": _mapped(raw["SENSgyro"], axes["gyro"]) * gyro_to_si,
            "SENSmag": _mapped(raw["SENSmag"], axes["mag"]) * 1e-6,  # µT → T
            "ABBposition": raw["ABBposition"] * 1e-3,  # mm → m
            # conjugate: the file's quaternion takes base-frame vectors into the tool frame
            "ABBquaternion": quaternion.conjugate(raw["ABBquaternion"].T).T,
        }
    values = {"t_s": raw["MATLABtime"][0]}
    for name, rows in si.items():
        values.update(zip(_COLUMNS[name], rows, strict=True))
    return pd.DataFrame(values)


def _not_finite(df, finite, line, column0) -> list[tuple[int, str, str]]:
    """(line, field, reason) of every sample with a NaN or infinite value (its first)."""
    bad = []
    for i in np.flatnonzero(~finite.all(axis=1)):
        field = df.columns[np.flatnonzero(~finite[i])[0]]
        variable = next(v for v, cols in _COLUMNS.items() if field in cols) if field != "t_s" \
            else "MATLABtime"  # fmt: skip
        value = df.at[i, field]
        if np.isnan(value) and variable.startswith("SENS"):  # the field names the variable
            reason = "NaN value (a dropped wireless packet)"
        else:
            what = "NaN value" if np.isnan(value) else "infinite value (or one overflowing in SI)"
            reason = f"{what} in {variable}(:, {i + column0 + 1})"
        bad.append((int(line[i]), field, reason))
    return bad


def _timestamp_problems(t, keep, line, strict: bool) -> list[tuple[int, str, str]]:
    """(line, "t_s", reason) of every kept sample whose timestamp is not after the last kept
    one or jumps impossibly far ahead; each is also taken out of ``keep``."""
    bad = []
    dt = np.diff(t[keep])
    forward = dt[dt > 0]
    jump = JUMP_FACTOR * t.size * (float(np.median(forward)) if forward.size else np.inf)
    last = -np.inf
    for i in range(len(t)):
        if not keep[i]:
            continue
        if t[i] <= last:
            bad.append((int(line[i]), "t_s", f"timestamp {t[i]:g} s not after {last:g} s"))
            keep[i] = False
        elif (
            last > -np.inf
            and t[i] - last > jump
            and (strict or (i + 1 < t.size and 0 < t[i + 1] - last <= jump))
        ):  # lenient: a lone sample out of sequence is dropped; a clock that carries on from
            # there is kept, and the sampling reports the gap
            bad.append((int(line[i]), "t_s", (
                f"timestamp {t[i]:.6g} s jumps ahead by {t[i] - last:.6g} s, more than "
                f"{JUMP_FACTOR:g} times the {t.size} samples' span: not a gap of this "
                "clock")))  # fmt: skip
            keep[i] = False
        else:
            last = t[i]
    return bad


def read_robot_mat(path, *, sensor: str, strict: bool = True, rate_hz: float | None = None):
    """Read one robot-arm recording: SI units, tool axes, truth in the robot base frame.

    Parameters
    ----------
    path : str or path-like
        A ``.mat`` file of the data set.
    sensor : {"LSM9DS0", "MPU6050RM3100", "MPU6500RM3100", "MPU9150"}
        The board that made the recording (it sets the gyro unit and the axis mapping).
    strict : bool
        True (default): a NaN sample raises :class:`~imulib.logs.LogFormatError`. False: it
        is dropped and listed in ``df.attrs["skipped"]`` as ``{"line", "field", "reason"}``.
    rate_hz : float, optional
        Nominal rate for gap detection; default the median interval.

    Returns
    -------
    pandas.DataFrame
        ``t_s`` (s, the file's timestamps), ``ax_mps2 ay_mps2 az_mps2``,
        ``gx_rads gy_rads gz_rads``, ``mx_T my_T mz_T`` (tool axes), ``truth_x_m truth_y_m
        truth_z_m`` (robot base frame) and ``truth_qw truth_qx truth_qy truth_qz`` (scalar
        first, tool → base). ``df.attrs``: ``path``, ``format``, ``sensor``,
        ``placeholder_dropped`` (whether column 0 was the placeholder), ``truth_interpolated``
        (truth variables stored at the robot's ~15 Hz and interpolated here),
        ``truth_renormalised`` (samples whose quaternion was the interpolation across q → −q,
        normalised), ``notes`` (one line saying what was normalised and the largest norm
        deviation), ``line`` (1-based sample numbers), ``skipped``, ``gaps``
        (``{"line", "dt_s"}``), ``wraps`` (empty), ``intervals_s`` (min, median, max of the
        time steps), ``rate_hz``.

    Raises
    ------
    LogFormatError
        Strict mode: a NaN or infinite value, a quaternion off unit norm, a non-increasing
        timestamp or an impossible jump (its line is the sample number). Always: an empty or
        unreadable file, a variable missing, of the wrong shape, or a cell array or struct.
    ValueError
        Unknown sensor; a FIFO, device or standard input instead of a file.

    Examples
    --------
    >>> from imulib import datasets
    >>> df = read_robot_mat(datasets.path("robot-mpu9150-path1"), sensor="MPU9150")
    >>> len(df), round(float(df["az_mps2"][:50].mean()), 1)
    (3352, 9.8)
    """
    if sensor not in SENSORS:
        raise ValueError(f"unknown robot-mat sensor {sensor!r}; known: {', '.join(SENSORS)}")
    path = os.fspath(path)
    if path == STDIN:
        raise ValueError("a .mat file is read from a file, not from standard input")
    mat = _load(path)
    raw = _matrices(path, mat)
    interpolated = _interpolate_truth(raw, mat)
    raw, placeholder = _without_placeholder(path, raw)
    df = _in_si(raw, sensor)
    line = np.arange(1, len(df) + 1)
    column0 = 1 if placeholder else 0  # a sample's column in the file, 0-based
    finite = np.isfinite(df.to_numpy())
    bad = _not_finite(df, finite, line, column0)
    keep = finite.all(axis=1)
    qcols = list(_COLUMNS["ABBquaternion"])
    q = df[qcols].to_numpy()
    norm = np.linalg.norm(q, axis=1)
    flips, wrong = _quaternion_norms(q, norm, keep)
    for i in wrong:
        bad.append((int(line[i]), "truth_qw", (
            f"quaternion ABBquaternion(:, {i + column0 + 1}) has norm {norm[i]:.6g}, not 1 within "
            f"{QUATERNION_NORM_TOL:g}, and is not an interpolation across q -> -q: not a "
            "rotation (never renormalised)")))  # fmt: skip
        keep[i] = False
    # Within the tolerance, and the interpolations across a sign flip, are normalised (said in
    # attrs and in "notes"); the latter take the nearer robot sample's orientation: an error of
    # at most half a robot step, about 35 ms of rotation.
    df[qcols] = q / np.where(keep, norm, 1.0)[:, None]
    bad += _timestamp_problems(df["t_s"].to_numpy(), keep, line, strict)
    bad.sort()
    if bad and strict:
        raise LogFormatError(path, *bad[0])
    # (flips index the file's samples: their numbers are line[i], dropped samples or not)
    renormalised = [int(line[i]) for i in flips if keep[i]]
    plain = keep.copy()
    plain[flips] = False
    deviation = float(np.max(np.abs(norm[plain] - 1), initial=0.0))
    notes = [
        f"truth quaternions normalised: {len(renormalised)} interpolated across q -> -q by the "
        f"data set (samples {_first(renormalised)}), the others' norms within {deviation:.2g} "
        f"of 1 (tolerance {QUATERNION_NORM_TOL:g})"
    ]
    df = df[keep].reset_index(drop=True)
    line = line[keep]
    if df.empty:
        raise ValueError(f"{path}: no valid samples")

    dt = np.diff(df["t_s"].to_numpy())
    try:  # the one description of a record's sampling, as for every read_log format
        sampling = describe_sampling(df["t_s"].to_numpy(), rate_hz=rate_hz, line=line)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    df.attrs.update(
        path=path,
        format="robot-mat",
        sensor=sensor,
        placeholder_dropped=placeholder,
        truth_interpolated=interpolated,
        truth_renormalised=renormalised,
        notes=notes,
        line=line,
        skipped=[{"line": n, "field": f, "reason": r} for n, f, r in bad],
        sampling=sampling,
        gaps=sampling.gaps,
        wraps=sampling.wraps,
        intervals_s=(float(dt.min()), float(np.median(dt)), float(dt.max())),
        rate_hz=sampling.nominal_rate_hz,
        sensors={"board": sensor, "gyro_unit_in_file": SENSORS[sensor]},
    )
    return df
