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
(``strict=False``) drops it and lists it in ``df.attrs["skipped"]``.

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

from .errors import LogFormatError
from .sampling import describe_sampling
from .units import RAD_PER_DEG, STANDARD_GRAVITY_MPS2

__all__ = ["SENSORS", "AXES", "read_robot_mat"]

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
    "SENSacc": ("ax_mps2", "ay_mps2", "az_mps2"),
    "SENSgyro": ("gx_rads", "gy_rads", "gz_rads"),
    "SENSmag": ("mx_T", "my_T", "mz_T"),
    "ABBposition": ("truth_x_m", "truth_y_m", "truth_z_m"),
    "ABBquaternion": ("truth_qw", "truth_qx", "truth_qy", "truth_qz"),
}


def _mapped(raw: np.ndarray, mapping) -> np.ndarray:
    return np.stack([sign * raw[row] for row, sign in mapping])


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
        ``truth_renormalised`` (samples whose quaternion was shorter than 0.99), ``line`` (1-based
        sample numbers), ``skipped``, ``gaps`` (``{"line", "dt_s"}``), ``wraps`` (empty),
        ``intervals_s`` (min, median, max of the time steps), ``rate_hz``.

    Raises
    ------
    LogFormatError
        A NaN sample or a non-increasing timestamp (strict mode), or a variable missing or
        of the wrong shape.
    ValueError
        Unknown sensor.

    Examples
    --------
    >>> from imulib import datasets
    >>> df = read_robot_mat(datasets.path("robot-mpu9150-path1"), sensor="MPU9150")
    >>> len(df), round(float(df["az_mps2"][:50].mean()), 1)
    (3352, 9.8)
    """
    from scipy.io import loadmat

    if sensor not in SENSORS:
        raise ValueError(f"unknown robot-mat sensor {sensor!r}; known: {', '.join(SENSORS)}")
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"log file not found: {path}")
    try:
        mat = loadmat(path, variable_names=_VARIABLES + _OPTIONAL)
    except (ValueError, OSError, TypeError) as e:
        raise LogFormatError(path, 0, "file", f"not a readable MATLAB v5 file: {e}") from None
    raw = {}
    for name in _VARIABLES:
        rows = 1 if name == "MATLABtime" else len(_COLUMNS[name])
        if name not in mat:
            raise LogFormatError(path, 0, name, "variable missing")
        a = np.asarray(mat[name], dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != rows or a.shape[1] < 2:
            raise LogFormatError(path, 0, name, f"shape {a.shape}, expected ({rows}, N)")
        raw[name] = a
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
    n = {a.shape[1] for a in raw.values()}
    if len(n) != 1:
        raise LogFormatError(path, 0, "file", f"variables of different lengths {sorted(n)}")
    # Most files start with a placeholder column (zero time and sensor values; the ABB
    # columns already hold the start pose); three path-4 files do not.
    sensor_vars = ("MATLABtime", "SENSacc", "SENSgyro", "SENSmag")
    placeholder = all(np.all(raw[name][:, 0] == 0) for name in sensor_vars)
    if placeholder:
        raw = {name: a[:, 1:] for name, a in raw.items()}

    axes = AXES[sensor]
    gyro_to_si = 1.0 if SENSORS[sensor] == "rad/s" else RAD_PER_DEG
    si = {
        "SENSacc": _mapped(raw["SENSacc"], axes["acc"]) * STANDARD_GRAVITY_MPS2,
        "SENSgyro": _mapped(raw["SENSgyro"], axes["gyro"]) * gyro_to_si,
        "SENSmag": _mapped(raw["SENSmag"], axes["mag"]) * 1e-6,  # µT → T
        "ABBposition": raw["ABBposition"] * 1e-3,  # mm → m
        # conjugate: the file's quaternion takes base-frame vectors into the tool frame
        "ABBquaternion": raw["ABBquaternion"] * np.array([[1.0], [-1.0], [-1.0], [-1.0]]),
    }
    values = {"t_s": raw["MATLABtime"][0]}
    for name, rows in si.items():
        values.update(zip(_COLUMNS[name], rows, strict=True))
    df = pd.DataFrame(values)
    line = np.arange(1, len(df) + 1)
    # Upstream interpolated the robot's quaternion linearly, also across a sign flip (q → −q):
    # there the stored samples shrink towards zero length. Normalise every quaternion and
    # report the samples that were shorter than 0.99 (their orientation is then the nearer
    # robot sample's: an error of at most half a robot step, ≈ 35 ms of rotation).
    qcols = list(_COLUMNS["ABBquaternion"])
    norm = np.linalg.norm(df[qcols].to_numpy(), axis=1)
    short = np.flatnonzero(norm < 0.99)
    df[qcols] = df[qcols].to_numpy() / norm[:, None]

    bad = []
    nan = df.isna().to_numpy()
    for i in np.flatnonzero(nan.any(axis=1)):
        field = df.columns[np.flatnonzero(nan[i])[0]]
        bad.append((int(line[i]), field, "NaN value (a dropped wireless packet)"))
    keep = ~nan.any(axis=1)
    t = df["t_s"].to_numpy()
    last = -np.inf
    for i in range(len(t)):
        if not keep[i]:
            continue
        if t[i] <= last:
            bad.append((int(line[i]), "t_s", f"timestamp {t[i]:g} s not after {last:g} s"))
            keep[i] = False
        else:
            last = t[i]
    bad.sort()
    if bad and strict:
        raise LogFormatError(path, *bad[0])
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
        truth_renormalised=[int(line[i]) for i in short],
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
