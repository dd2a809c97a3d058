"""Chapter 6's plumbing: the robot recordings, their calibration and the filters run on them.

Chapter 6 (``notebooks/06-real-motion.ipynb``) and its appendix (``06a-…``) run the same filters
on the same fourteen robot recordings (data card ``data/README.md``, Rasteiro et al. 2015).
What the cells teach stays in the cells (the equations, the parameters, one call per figure);
what they share is here:

* recordings are keyed by ``(board, path)`` (``("LSM9DS0", 2)``), never by object identity;
* :class:`RealMotion` holds one session: the records, each one's latency and cross-path gyro
  calibration (fitted on the board's *other* paths), the filter settings of the chapter's
  parameters cell, and caches of the filter runs, so the chapter and its appendix run every
  filter once, the same way;
* small scoring helpers (:func:`up_error_deg`, :func:`rms_max`, :func:`band_shares` …).

The figures the chapter adds are drawn by :mod:`imulib.chapters.real_motion_plots`.

The AHRS libraries (``ahrs``, ``imufusion``) are development dependencies: :func:`run_library`
imports them when it is called, so importing this module never needs them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import attitude, datasets, navigation
from ..columns import ACCEL, GYRO, TRUTH_QUATERNION
from ..reference_calibration import gyro_against_reference, mounting_change, specific_force_windows
from ..sample_clock import sample_clock
from ..truth import on_sample_clock
from ..units import STANDARD_GRAVITY_MPS2

__all__ = [
    "LIBRARIES", "RealMotion", "record_name", "load_records", "cross_path_calibration",
    "specific_force_by_board", "mounting_spread", "integrate_gyro", "angle_between_deg",
    "direction_angle_deg",
    "up_vectors", "up_error_deg", "tilt_rms", "rms_max", "robot_angular_speed", "robot_speed",
    "end_of_linear_segment", "band_shares", "run_library", "summary",
]  # fmt: skip

#: The AHRS filters the chapter compares with (development dependencies only).
LIBRARIES = ("Madgwick", "Mahony", "ahrs EKF", "Fusion")


def record_name(board: str, n: int) -> str:
    """The recording's file stem, ``"LSM9DS0_path2"``: the chapter's row label."""
    return f"{board}_path{n}"


def load_records(strict: bool = False) -> dict:
    """Every robot recording of :data:`imulib.datasets.ROBOT_FILES`, keyed by ``(board, path)``.

    Parameters
    ----------
    strict : bool
        Passed to :func:`imulib.datasets.load`; lenient (the default) drops the one NaN packet
        of ``LSM9DS0_path4`` and lists it in ``df.attrs["skipped"]``.

    Returns
    -------
    dict
        ``{(board, n): DataFrame}`` in the order of ``ROBOT_FILES``.
    """
    return {
        (board, n): datasets.load(f"robot-{board.lower()}-path{n}", strict=strict)
        for board, paths in datasets.ROBOT_FILES.items()
        for n in paths
    }


def cross_path_calibration(records: dict, latency: dict, window_s: float) -> dict:
    """Each recording's gyro calibration fitted on its board's *other* paths, so no file
    calibrates itself (:func:`imulib.reference_calibration.gyro_against_reference`).

    Returns
    -------
    dict
        ``{(board, n): GyroCalibration}``.
    """
    out = {}
    for board, n in records:
        others = [m for m in datasets.ROBOT_FILES[board] if m != n]
        out[board, n] = gyro_against_reference(
            [records[board, m] for m in others], [latency[board, m] for m in others],
            window_s=window_s,
        )  # fmt: skip
    return out


def specific_force_by_board(records: dict, latency: dict) -> dict:
    """The robot's known specific force against the accelerometer, pooled over each board's
    paths (:func:`imulib.reference_calibration.specific_force_windows`).

    Returns
    -------
    dict
        ``{board: (measured, reference, rate)}``: (N, 3) measured and reference specific force
        (m/s²) of the windows, and each window's rotation rate (rad/s).
    """
    out = {}
    for board, paths in datasets.ROBOT_FILES.items():
        parts = [specific_force_windows(records[board, n], latency[board, n]) for n in paths]
        out[board] = tuple(np.concatenate([p[i] for p in parts]) for i in range(3))
    return out


def mounting_spread(moved: dict) -> float:
    """τ, rad: the spread of the mounting change between recordings, per axis.

    Method of moments over all recordings and axes, var φ = τ² + SE² (each
    :class:`~imulib.reference_calibration.MountingChange`'s rotation vector φ and its standard
    error); 0 if the standard errors explain all of the scatter.
    """
    phi = np.array([m.rotation_vector for m in moved.values()])
    se = np.array([m.rotation_vector_se for m in moved.values()])
    return float(np.sqrt(max(np.mean(phi**2 - se**2), 0.0)))


def integrate_gyro(t, w) -> np.ndarray:
    """Orientation quaternions from body rates, ``q_{k+1} = q_k ⊗ Exp(ω_k Δt_k)`` (tool → base),
    starting at the identity, on the record's own time steps."""
    q = np.empty((t.size, 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, t.size):
        q[k] = attitude.quat_multiply(q[k - 1], attitude.quat_exp(w[k - 1] * (t[k] - t[k - 1])))
    return q


def angle_between_deg(q1, q2) -> np.ndarray:
    """Angle of the rotation between two unit quaternions, row by row, degrees (sign-blind)."""
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q1 * q2, axis=1)), 0, 1)))


def direction_angle_deg(u, v) -> np.ndarray:
    """Angle between unit vectors, row by row, degrees."""
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=1), -1, 1)))


def up_vectors(q) -> np.ndarray:
    """Gravity's direction (the navigation z axis) in sensor axes: the third row of R(q)."""
    return attitude.quat_to_matrix(q)[:, 2, :]


def up_error_deg(q, q_true, ok) -> np.ndarray:
    """Tilt error angle, degrees: the angle between the estimated and true "up", on ``ok``."""
    return direction_angle_deg(up_vectors(q), up_vectors(q_true))[ok]


def tilt_rms(q, q_ref, ok) -> float:
    """RMS of :func:`up_error_deg`, degrees."""
    return np.sqrt(np.mean(up_error_deg(q, q_ref, ok) ** 2))


def rms_max(e) -> tuple[float, float]:
    """RMS and maximum of the angle of (N, 2) tilt errors in radians, in degrees."""
    a = np.degrees(np.linalg.norm(e, axis=1))
    return np.sqrt(np.mean(a**2)), a.max()


def robot_angular_speed(t, q_true, half_window_s: float = 0.05) -> np.ndarray:
    """The robot's angular speed, rad/s, from its orientations: the angle turned between the
    samples ``half_window_s`` before and after each one, over their time apart (as
    :func:`imulib.truth.truth_latency` differentiates the truth; the robot's own samples are
    ~15 Hz, so neighbouring sensor samples are too close). For figures, not scores."""
    t, q = np.asarray(t, float), np.asarray(q_true, float)
    lo = np.clip(np.searchsorted(t, t - half_window_s), 0, t.size - 1)
    hi = np.clip(np.searchsorted(t, t + half_window_s), 0, t.size - 1)
    span = np.maximum(t[hi] - t[lo], np.finfo(float).tiny)
    return np.radians(angle_between_deg(q[hi], q[lo])) / span


def robot_speed(t, p_true) -> np.ndarray:
    """The robot's speed, m/s, from its positions (the truth, for evaluation only)."""
    return np.linalg.norm(np.gradient(p_true, t, axis=0), axis=1)


def end_of_linear_segment(d) -> int:
    """Index of the last sample before the truth has turned by 2° from its start (path 2: the
    end of its pure translation)."""
    q = d[list(TRUTH_QUATERNION)].to_numpy()
    turned = angle_between_deg(q, np.broadcast_to(q[0], q.shape)) > 2.0
    return int(np.flatnonzero(turned)[0]) - 1


def band_shares(pos, p_true, ok):
    """Per axis: share of position errors inside ±2σ, time-averaged NEES, RMS error (m)."""
    e, s = (pos.position - p_true)[ok], pos.position_std[ok]
    return (
        np.mean(np.abs(e) < 2 * s, axis=0),
        np.mean((e / s) ** 2, axis=0),
        np.sqrt(np.mean(e**2, axis=0)),
    )


#: The navigation axis along which each ahrs MARG filter's reference field points north:
#: Madgwick's b = [b_x, 0, b_z] (Madgwick 2010, eq. 46), Mahony's [0, b_h, b_z] (ahrs 0.4, ENU).
_MARG_NORTH_AXIS = {"Madgwick": 0, "Mahony": 1}


def _facing_field(q, mag, north_axis: int):
    """``q`` (sensor → navigation) turned about navigation z so that the horizontal part of the
    field ``mag`` (sensor axes) points along navigation axis ``north_axis`` (0: x, 1: y)."""
    m = attitude.quat_to_matrix(q) @ np.asarray(mag, float)
    yaw = north_axis * np.pi / 2 - np.arctan2(m[1], m[0])
    return attitude.quat_multiply(attitude.quat_exp([0.0, 0.0, yaw]), q)


def run_library(name: str, t, w, f, rejection_deg: float = 10.0, mag=None) -> np.ndarray:
    """One of :data:`LIBRARIES` on a record, with its defaults and per-sample time steps.

    Parameters
    ----------
    name : str
        ``"Madgwick"``, ``"Mahony"``, ``"ahrs EKF"`` (``ahrs`` 0.4) or ``"Fusion"``
        (``imufusion`` 1.3: gain 0.5, NWU, acceleration rejection ``rejection_deg``, timeout
        500 samples).
    t, w, f : array_like
        Times (s), body rates (rad/s, (N, 3)) and specific force (m/s², (N, 3)).
    rejection_deg : float
        Fusion's acceleration rejection, degrees; 0 switches it off. With ``mag`` the same
        value is its magnetic rejection (its examples use 10° for both).
    mag : (N, 3) array_like, optional
        Calibrated magnetic field in the same axes as ``w`` and ``f`` (any unit: every library
        normalises it): the MARG variants, Fusion's ``update``, Madgwick's and Mahony's
        ``updateMARG`` (the ahrs EKF is run without it). Madgwick and Mahony then start on the
        field's heading (their reference's north, :data:`_MARG_NORTH_AXIS`), as they would
        from a first accelerometer + magnetometer reading; Fusion finds it in its start-up.

    Returns
    -------
    numpy.ndarray
        (N, 4) quaternions, scalar first, sensor → navigation.
    """
    dt = np.diff(t, prepend=t[0] - np.median(np.diff(t)))
    out = np.empty((t.size, 4))
    if name == "Fusion":
        import imufusion  # development dependency

        ahrs_ = imufusion.Ahrs()
        settings = imufusion.AhrsSettings()
        settings.convention, settings.gain, settings.gyroscope_range = (
            imufusion.CONVENTION_NWU,
            0.5,
            2000.0,
        )
        settings.acceleration_rejection, settings.rejection_timeout = (
            rejection_deg,
            500,
        )  # 0: no rejection
        if mag is not None:
            settings.magnetic_rejection = rejection_deg
        ahrs_.set_settings(settings)
        gyro_dps, accel_g = np.degrees(w), f / STANDARD_GRAVITY_MPS2
        for k in range(t.size):
            ahrs_.set_sample_period(dt[k])
            if mag is None:
                ahrs_.update_no_magnetometer(gyro_dps[k], accel_g[k])
            else:
                ahrs_.update(gyro_dps[k], accel_g[k], mag[k])
            out[k] = ahrs_.get_quaternion()
        return out
    from ahrs.common.orientation import acc2q  # development dependency
    from ahrs.filters import EKF, Madgwick, Mahony

    if (
        name == "ahrs EKF"
    ):  # its NED frame, fed the specific force as it is (checked: the up axis then agrees)
        flt, q = EKF(frame="NED"), acc2q(f[:10].mean(axis=0))
        for k in range(t.size):
            q = flt.update(q, w[k], f[k], dt=dt[k])
            out[k] = q
        return out
    flt = {"Madgwick": Madgwick(), "Mahony": Mahony()}[name]
    q = attitude.quat_from_accel(f[:10].mean(axis=0))
    if mag is not None:  # start on the field's heading, as the library's reference has it
        q = _facing_field(q, np.mean(mag[:10], axis=0), north_axis=_MARG_NORTH_AXIS[name])
    for k in range(t.size):
        if mag is None:
            out[k] = q = flt.updateIMU(q, w[k], f[k], dt=dt[k])
        else:
            out[k] = q = flt.updateMARG(q, w[k], f[k], mag[k], dt=dt[k])
    return out


@dataclass
class RealMotion:
    """One session of chapter 6: the records, their calibration, the filters and their runs.

    Parameters
    ----------
    records : dict
        ``{(board, n): DataFrame}`` (:func:`load_records`).
    latency : dict
        ``{(board, n): s}``, the sensor's delay behind the robot clock
        (:func:`imulib.navigation.truth_latency`).
    cross_cal : dict
        ``{(board, n): GyroCalibration}`` fitted on the board's other paths
        (:func:`cross_path_calibration`).
    ekf : dict
        Options of :func:`imulib.attitude.attitude_ekf` for every run (σ_g, σ_b, σ_a, the
        accelerometer priors, σ_s).
    bias0_std : float
        Prior σ of the gyro bias, rad/s, on calibrated input (the calibration's standard error).
    position : dict
        ``vibration_ratio``, ``tilt_fraction``, ``leak_tau_s``, ``jerk_psd`` and
        ``accel_noise`` of the position filter (:func:`imulib.navigation.wiener_position`).
    moved : dict, optional
        ``{(board, n): MountingChange}``; with ``tau`` it defines :meth:`sensor_attitude`.
    tau : float, optional
        The spread of mountings between recordings, rad (:func:`mounting_spread`).
    clocks : dict, optional
        ``{(board, n): SampleClock}`` when the records are on their sample clocks
        (:meth:`on_sample_clock`).
    """

    records: dict
    latency: dict
    cross_cal: dict
    ekf: dict
    bias0_std: float
    position: dict
    moved: dict | None = None
    tau: float | None = None
    clocks: dict | None = None
    _ekf_runs: dict = field(default_factory=dict, repr=False)
    _library_runs: dict = field(default_factory=dict, repr=False)

    def measure_mountings(self, window_s: float) -> dict:
        """Each recording's mounting change against its cross-path calibration
        (:func:`imulib.reference_calibration.mounting_change`); sets ``moved`` and ``tau``."""
        self.moved = {
            (board, n): mounting_change(
                d, self.cross_cal[board, n], self.latency[board, n], window_s=window_s
            )
            for (board, n), d in self.records.items()
        }
        self.tau = mounting_spread(self.moved)
        return self.moved

    def on_sample_clock(self, window_s: float) -> RealMotion:
        """The same session with every record on its sample clock.

        Each record's times become :func:`imulib.sample_clock.sample_clock`'s (a link's
        backlog moved back onto the sensor's constant rate), its truth is taken at them
        (:func:`imulib.truth.on_sample_clock`), and its latency and cross-path calibration are
        measured again on that clock; the filter settings are this session's.

        Returns
        -------
        RealMotion
            With ``clocks``: ``{(board, n): SampleClock}``.
        """
        clocks = {
            key: sample_clock(d["t_s"].to_numpy(), source=record_name(*key))
            for key, d in self.records.items()
        }
        records = {key: on_sample_clock(d, clocks[key].t_s) for key, d in self.records.items()}
        latency = {key: navigation.truth_latency(d) for key, d in records.items()}
        return RealMotion(
            records, latency, cross_path_calibration(records, latency, window_s), self.ekf,
            self.bias0_std, self.position, clocks=clocks,
        )  # fmt: skip

    def inputs(self, board: str, n: int, calibrated: bool = True):
        """Times, gyro and accelerometer of a record, raw or corrected by its cross-path
        calibration (scale, mounting, bias; the accelerometer turned into tool axes)."""
        df = self.records[board, n]
        w = df[list(GYRO)].to_numpy()
        f = df[list(ACCEL)].to_numpy()
        if calibrated:
            cal = self.cross_cal[board, n]
            w, f = cal.correct(w), f @ cal.mounting.T
        return df["t_s"].to_numpy(), w, f

    def run_ekf(self, board: str, n: int, calibrated: bool = True, **options):
        """The attitude EKF on a record with the session's settings (and ``options`` on top);
        each distinct run is made once."""
        key = (board, n, calibrated, tuple(sorted(options.items())))
        if key not in self._ekf_runs:
            t, w, f = self.inputs(board, n, calibrated)
            opts = dict(self.ekf)
            if calibrated:
                opts["bias0_std"] = (
                    self.bias0_std
                )  # the calibration removed the bias, to within its SE
            opts |= options
            self._ekf_runs[key] = attitude.attitude_ekf(t, w, f, **opts)
        return self._ekf_runs[key]

    def library_attitude(self, board: str, n: int, name: str) -> np.ndarray:
        """:func:`run_library` on the calibrated record (made once per record and library)."""
        if (board, n, name) not in self._library_runs:
            self._library_runs[board, n, name] = run_library(name, *self.inputs(board, n))
        return self._library_runs[board, n, name]

    def tool_attitude(self, board: str, n: int) -> np.ndarray:
        """The robot's tool attitude in the navigation frame at the sensor's times (truth
        shifted by the latency)."""
        return navigation.truth_in_nav_frame(self.records[board, n], self.latency[board, n])[0]

    def mounting_posterior(self, board: str, n: int):
        """Mean and σ of this recording's mounting change φ, per component, if changes are
        N(0, τ²) a priori: φ shrunk by τ²/(τ² + SE²), σ = SE·√(τ²/(τ² + SE²)). A well-measured
        change is kept, one the file cannot resolve (path 2) mostly not."""
        m = self.moved[board, n]
        shrink = self.tau**2 / (self.tau**2 + m.rotation_vector_se**2)
        return m.rotation_vector * shrink, m.rotation_vector_se * np.sqrt(shrink)

    def sensor_attitude(self, board: str, n: int) -> np.ndarray:
        """The attitude of the frame the filters estimate: the tool's, turned by this
        recording's mounting change (its posterior mean)."""
        phi = self.mounting_posterior(board, n)[0]
        return attitude.quat_multiply(self.tool_attitude(board, n), attitude.quat_exp(phi))

    def tilt_errors(self, board: str, n: int, q, with_latency: bool = True):
        """Tilt error (N, 2) of ``q`` against the tool (latency-shifted or not), and the mask
        of samples whose truth quaternion is valid."""
        df = self.records[board, n]
        q_nav, _ = navigation.truth_in_nav_frame(
            df, self.latency[board, n] if with_latency else 0.0
        )
        ok = navigation.truth_ok(df)
        return attitude.tilt_error(q, q_nav)[ok], ok

    def side_by_side(self, reference):
        """Tilt RMS / max of the EKF and every library, and the EKF's ±2σ share and NEES.

        Parameters
        ----------
        reference : callable
            ``reference(board, n)`` → reference quaternions (:meth:`sensor_attitude` or
            :meth:`tool_attitude`).

        Returns
        -------
        side, honesty : pandas.DataFrame
            Indexed by :func:`record_name`.
        """
        import pandas as pd

        rows, honesty = [], []
        for (board, n), d in self.records.items():
            q_ref = reference(board, n)
            ok = navigation.truth_ok(d)
            a = self.run_ekf(board, n)
            row = {"file": record_name(board, n)}
            runs = {
                "imulib": a.q,
                **{lib: self.library_attitude(board, n, lib) for lib in LIBRARIES},
            }
            for name, q in runs.items():
                e = up_error_deg(q, q_ref, ok)
                row[f"{name} RMS"], row[f"{name} max"] = np.sqrt(np.mean(e**2)), e.max()
            rows.append(row)
            et, c = attitude.tilt_error(a.q, q_ref)[ok], a.tilt_cov()[ok]
            s = np.sqrt(np.stack([c[:, 0, 0], c[:, 1, 1]], axis=1))
            nees = np.einsum("ni,nij,nj->n", et, np.linalg.inv(c), et)
            honesty.append({
                "file": row["file"], "tilt within ±2σ": np.mean(np.abs(et) < 2 * s),
                "tilt NEES (expect 2)": np.mean(nees),
                "median tilt σ (deg)": np.degrees(np.median(a.tilt_std())),
            })  # fmt: skip
        side = pd.DataFrame(rows).set_index("file")
        side["best library RMS"] = side[[f"{lib} RMS" for lib in LIBRARIES]].min(axis=1)
        return side, pd.DataFrame(honesty).set_index("file")

    def correction_steps(self, board: str, n: int) -> dict:
        """The EKF fed progressively corrected inputs, one correction added per step.

        The raw file; the truth shifted by the latency; gyro scale and bias; the mounting on both
        sensors; the filter's accelerometer-bias states; its scale/misalignment states. The
        first four run with the library's gyro-bias prior (1 °/s) and no accelerometer states.

        Returns
        -------
        dict
            ``{step name: (q, scored with the latency)}``, in that order.
        """
        e = self.ekf
        t, w_raw, f_raw = self.inputs(board, n, calibrated=False)
        cal = self.cross_cal[board, n]
        scale_only = cal.mounting @ np.diag(cal.scale)
        steps = {
            "raw file": (w_raw, f_raw, False),
            "+ latency 95 ms": (w_raw, f_raw, True),
            "+ gyro scale, bias": (
                w_raw @ scale_only.T @ cal.mounting - cal.bias @ cal.mounting, f_raw, True
            ),
            "+ mounting": (cal.correct(w_raw), f_raw @ cal.mounting.T, True),
        }  # fmt: skip
        base = dict(
            gyro_noise=e["gyro_noise"], bias_walk=e["bias_walk"], accel_noise=e["accel_noise"]
        )
        out = {
            name: (attitude.attitude_ekf(t, w, f, **base).q, lat)
            for name, (w, f, lat) in steps.items()
        }
        w, f, _ = steps["+ mounting"]
        states = {
            "+ accelerometer-bias states": {},
            "+ scale/misalignment states": {"accel_scale_std": e["accel_scale_std"]},
        }
        for name, extra in states.items():
            out[name] = (
                attitude.attitude_ekf(
                    t, w, f, **base, accel_bias0_std=e["accel_bias0_std"], **extra
                ).q,
                True,
            )
        return out

    def still(self, board: str, n: int) -> np.ndarray:
        """The chapter's still detector on the calibrated record
        (:func:`imulib.navigation.detect_still` with the session's ``vibration_ratio``)."""
        t, w, f = self.inputs(board, n)
        return navigation.detect_still(t, w, f, vibration_ratio=self.position["vibration_ratio"])

    def run_position(self, board: str, n: int, zupt: bool, leak: bool = True):
        """Attitude EKF → gravity removal → per-axis Wiener + leaked gravity (``leak`` False:
        the plain Wiener model); ``zupt``: zero-velocity updates from :meth:`still`."""
        p = self.position
        t, w, f = self.inputs(board, n)
        a = self.run_ekf(board, n)
        still = self.still(board, n) if zupt else None
        leak_std = (
            navigation.leaked_gravity_std(a, tilt_fraction=p["tilt_fraction"]) if leak else None
        )
        pos = navigation.wiener_position(
            t, navigation.nav_acceleration(a, f), leak_std=leak_std, leak_tau_s=p["leak_tau_s"],
            still=still, jerk_psd=p["jerk_psd"], accel_noise=p["accel_noise"],
        )  # fmt: skip
        return a, pos


def summary(side, honesty, band_goal_pct) -> str:
    """Three lines on a :meth:`RealMotion.side_by_side` result: the tilt bands against the
    goal ``band_goal_pct`` (low, high, %), accuracy against the libraries, and the means."""
    inside = honesty["tilt within ±2σ"].between(band_goal_pct[0] / 100, band_goal_pct[1] / 100)
    share, nees = honesty["tilt within ±2σ"], honesty["tilt NEES (expect 2)"]
    lines = [
        f"tilt ±2σ share inside the {band_goal_pct[0]:.0f}–{band_goal_pct[1]:.1f} % goal on "
        f"{inside.sum()} "
        f"of {len(inside)} files (range {100 * share.min():.1f}–{100 * share.max():.1f} %); "
        f"NEES {nees.min():.2f}–{nees.max():.2f}"
    ]
    gap = side["imulib RMS"] - side["best library RMS"]
    better = {
        lib: (side["imulib RMS"] < side[f"{lib} RMS"]).sum()
        for lib in ("Madgwick", "Mahony", "Fusion")
    }
    lines.append(
        f"imulib at least as accurate as the best library on {(gap <= 0).sum()} of {len(side)} "
        f"files; largest shortfall {gap.max():.2f}° ({gap.idxmax()}); better than Madgwick on "
        f"{better['Madgwick']}, "
        f"than Mahony on {better['Mahony']}, than Fusion on {better['Fusion']} files"
    )
    winner = (
        side[[f"{lib} RMS" for lib in LIBRARIES]]
        .idxmin(axis=1)
        .str.removesuffix(" RMS")
        .value_counts()
    )
    lines.append(
        f"mean tilt RMS over the files: imulib {side['imulib RMS'].mean():.2f}°, each file's best "
        "library "
        f"{side['best library RMS'].mean():.2f}° (best on how many files: "
        f"{', '.join(f'{name} {count}' for name, count in winner.items())})"
    )
    return "\n".join(lines)
