"""Scoring a filter against the robot's truth by issue 23's rules: clock shifts and honesty.

* **Reference**: the robot's tool attitude (``truth_q*``), no per-record fit.
* **Clock**: a filter is scored at a constant shift s of the truth's clock (truth taken at
  t − s, slerped, :func:`imulib.truth.truth_in_nav_frame`); its *best* shift is the one
  of a grid (default −200 … 200 ms, 5 ms steps) with the smallest tilt RMS. A best shift is
  fitted against the record's truth: it compares filters with each other, not with the clock.
* **Tilt error**: the angle between the estimated and the true "up" in the estimate's axes.
* **Honesty over a set of records** (:func:`chi2_mean_bounds`): the mean of n NEES values of
  one degree of freedom each lies inside the two-sided χ²(n)/n bounds if the σ's are right
  (Bar-Shalom et al. 2001, §5.4.2).
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

from . import quaternion
from .attitude import tilt_angle
from .columns import TRUTH_QUATERNION
from .truth import truth_in_nav_frame, truth_ok

__all__ = [
    "SHIFT_GRID_S", "up_error_deg", "tilt_rms_at_shifts", "best_shift", "TiltScorer",
    "chi2_mean_bounds",
    "leave_one_group_out", "honesty", "attitude_error_deg", "attitude_rms_deg",
]  # fmt: skip

#: The scoring rules' clock-shift grid, s: −200 … 200 ms in 5 ms steps.
SHIFT_GRID_S = np.round(np.arange(-200, 201, 5) * 1e-3, 3)


def up_error_deg(q_est, q_true) -> np.ndarray:
    """Angle between the estimated and the true "up" (navigation z in the estimate's axes), deg:
    :func:`imulib.attitude.tilt_angle` in degrees."""
    return np.degrees(tilt_angle(q_est, q_true))


def attitude_error_deg(q_est, q_true) -> tuple[np.ndarray, float]:
    """3-D attitude error after one constant heading offset between the two navigation frames.

    The relative rotation R_true R_estᵀ (navigation frame) would be the identity but for a
    constant rotation ψ about z (the earth's north against the robot's base axes, unknown): ψ
    is the circular mean of the relative rotations' headings, and the error is the angle of
    Rz(ψ)ᵀ R_true R_estᵀ. Returns the per-sample angles (deg) and ψ (rad).
    """
    rel = quaternion.matrix(q_true) @ np.swapaxes(quaternion.matrix(q_est), -1, -2)
    yaw = np.arctan2(rel[:, 1, 0] - rel[:, 0, 1], rel[:, 0, 0] + rel[:, 1, 1])
    psi = float(np.arctan2(np.mean(np.sin(yaw)), np.mean(np.cos(yaw))))
    c, s = math.cos(psi), math.sin(psi)
    rz_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(ψ)ᵀ
    left = rz_t @ rel
    cos_angle = np.clip((np.trace(left, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    return np.degrees(np.arccos(cos_angle)), psi


def attitude_rms_deg(df, q_est) -> float:
    """3-D attitude RMS (deg) of ``q_est`` against the record's truth: at the estimate's best
    clock shift (by tilt, :func:`best_shift`), after one constant heading offset
    (:func:`attitude_error_deg`), over the truth's usable samples (issue 23's heading score)."""
    shift, _ = best_shift(df, q_est)
    err, _ = attitude_error_deg(q_est, truth_in_nav_frame(df, shift)[0])
    return float(np.sqrt(np.mean(err[truth_ok(df)] ** 2)))


def tilt_rms_at_shifts(df, q_est, shifts_s=SHIFT_GRID_S, *, samples=None) -> np.ndarray:
    """Tilt RMS (deg) of the orientation ``q_est`` (N, 4) at each clock shift of the truth.

    ``samples`` (bool, (N,)): the samples scored; default :func:`imulib.truth.truth_ok`. One
    estimate's :meth:`TiltScorer.rms`; build a :class:`TiltScorer` to score many on one record.
    """
    return TiltScorer(df, shifts_s, samples=samples).rms(q_est)


class TiltScorer:
    """The truth's "up" at every clock shift of one record, to score estimates against.

    The truth is slerped (:func:`imulib.quaternion.slerp`) at t − s, held at its ends, and its
    navigation z in tool axes kept for :data:`_SHIFTS_AT_ONCE` shifts at a time, once (up to
    :data:`_KEEP_BYTES`; a longer record is slerped again at each call). :meth:`rms` is then
    :func:`up_error_deg`'s angle between the two "up" directions, RMS over the samples: a grid
    of filter settings on one record costs one slerp of the truth, not one per setting.

    Parameters
    ----------
    df : pandas.DataFrame
        A record with truth columns (``t_s``, ``truth_q*``).
    shifts_s : array_like
        Clock shifts, s (default :data:`SHIFT_GRID_S`).
    samples : (N,) bool, optional
        The samples scored, within :func:`imulib.truth.truth_ok`.
    """

    def __init__(self, df, shifts_s=SHIFT_GRID_S, *, samples=None):
        t = df["t_s"].to_numpy(float)
        ok = truth_ok(df)
        self.use = ok if samples is None else ok & np.asarray(samples, bool)
        self.shifts_s = np.asarray(shifts_s, float)
        self._t_ok, self._q_true = t[ok], df[list(TRUTH_QUATERNION)].to_numpy(float)[ok]
        self._t_use = t[self.use]
        starts = range(0, self.shifts_s.size, _SHIFTS_AT_ONCE)
        keep = self.shifts_s.size * self._t_use.size * 3 * 8 <= _KEEP_BYTES
        self._kept = [self._up_true(i) for i in starts] if keep else None

    def _up_true(self, i):
        s = self.shifts_s[i : i + _SHIFTS_AT_ONCE, None]
        tq = np.clip(self._t_use - s, self._t_ok[0], self._t_ok[-1])
        return _up(quaternion.slerp(self._t_ok, self._q_true, tq.ravel())).reshape(*tq.shape, 3)

    def rms(self, q_est) -> np.ndarray:
        """Tilt RMS (deg) of ``q_est`` ((N, 4), the record's samples) at each shift."""
        up_est = _up(np.asarray(q_est, float)[self.use])
        out = np.empty(self.shifts_s.size)
        for b, i in enumerate(range(0, self.shifts_s.size, _SHIFTS_AT_ONCE)):
            up_true = self._up_true(i) if self._kept is None else self._kept[b]
            cross = np.linalg.norm(np.cross(up_true, up_est), axis=-1)
            angle = np.degrees(np.arctan2(cross, np.sum(up_true * up_est, axis=-1)))
            out[i : i + len(up_true)] = np.sqrt(np.mean(angle**2, axis=-1))
        return out

    def best(self, q_est) -> tuple[float, float]:
        """(shift s, tilt RMS deg) at the best shift, as :func:`best_shift`."""
        rms = self.rms(q_est)
        i = int(np.argmin(rms))
        return float(self.shifts_s[i]), float(rms[i])


#: Clock shifts scored together by :class:`TiltScorer` (its temporaries: 16 × N quaternions).
_SHIFTS_AT_ONCE = 16
#: Largest truth "up" table a :class:`TiltScorer` keeps between calls, bytes.
_KEEP_BYTES = 64 * 2**20


def _up(q) -> np.ndarray:
    """Navigation z in sensor axes: row 2 of R(q), (..., 4) → (..., 3)."""
    return np.stack(quaternion.matrix_rows(q)[2], axis=-1)


def best_shift(df, q_est, shifts_s=SHIFT_GRID_S, *, samples=None) -> tuple[float, float]:
    """(shift s, tilt RMS deg) at the grid's best clock shift (module docstring)."""
    return TiltScorer(df, shifts_s, samples=samples).best(q_est)


def chi2_mean_bounds(n: int, dof: int = 1, alpha: float = 0.05) -> tuple[float, float]:
    """Two-sided 1 − α bounds of the mean of n independent χ²(dof) values, divided by dof.

    Exact quantiles of χ²(n·dof)/(n·dof) from :func:`scipy.special.gammaincinv` (χ²_k quantile
    = 2 P⁻¹(k/2, p)) for k = n·dof ≤ 1000; above, the Wilson–Hilferty cube (relative error
    below 1e-5 there), which needs no SciPy import.
    """
    k = n * dof
    if k <= 0:
        raise ValueError(f"need at least one value, got n={n}, dof={dof}")
    if k <= 1000:
        from scipy.special import gammaincinv

        return (
            float(2 * gammaincinv(k / 2, alpha / 2) / k),
            float(2 * gammaincinv(k / 2, 1 - alpha / 2) / k),
        )
    z = NormalDist().inv_cdf(1 - alpha / 2)
    c = 2 / (9 * k)
    return (1 - c - z * math.sqrt(c)) ** 3, (1 - c + z * math.sqrt(c)) ** 3


def leave_one_group_out(scores: dict, group, mean: str = "arithmetic") -> dict:
    """Leave-one-group-out choice of a setting: each record gets the setting whose mean score
    over the *other* groups' records is smallest, and is scored with it.

    Parameters
    ----------
    scores : dict
        ``{record: {setting: score}}`` (smaller is better), every record with the same settings.
    group : callable
        ``group(record)`` → its group (for the robot files: the board).
    mean : {"arithmetic", "geometric"}
        How the training records' scores are averaged. The geometric mean (of positive scores)
        weighs each record by its *ratio* between settings: one record whose scores are far
        larger than the others' cannot decide the choice alone. It is the mean log ratio to any
        per-record constant too (each record's best setting, its best library), so it ranks
        settings as those criteria would.

    Returns
    -------
    dict
        ``{record: (setting, held-out score)}``.
    """
    if mean not in ("arithmetic", "geometric"):
        raise ValueError(f"mean must be 'arithmetic' or 'geometric', got {mean!r}")
    records = list(scores)
    settings = list(scores[records[0]])
    average = np.mean if mean == "arithmetic" else lambda v: np.exp(np.mean(np.log(v)))
    out = {}
    for r in records:
        train = [o for o in records if group(o) != group(r)]
        if not train:
            raise ValueError(f"no record outside the group of {r!r} to choose on")
        chosen = min(settings, key=lambda s: average([scores[o][s] for o in train]))
        out[r] = (chosen, scores[r][chosen])
    return out


def honesty(nees, alpha: float = 0.05, dof: int = 1, outlier: float = 10.83) -> dict:
    """Issue 23's honesty test of a set of NEES values, one per (record, axis) pair.

    ``nees`` holds each pair's NEES (time-averaged, or at the record's end), ``dof`` degrees of
    freedom each (1 for a position axis; the tilt's tilt²/σ² has 2, so pass its values divided
    by 2 with ``dof=2``). Passes when the mean lies inside :func:`chi2_mean_bounds` and no
    value exceeds ``outlier`` (χ²(1) 99.9 %: 10.83).
    """
    v = np.asarray(nees, float).ravel()
    lo, hi = chi2_mean_bounds(v.size, dof, alpha)
    mean = float(v.mean())
    above = int(np.sum(v > outlier))
    return {
        "mean": mean, "bounds": [lo, hi], "inside": bool(lo <= mean <= hi),
        "above_outlier": above, "n": int(v.size),
    }  # fmt: skip
