"""Linear Kalman filter for :mod:`imulib.models`, with an exact steady-state fast path.

The package is laid out by concern; every public name is re-exported here, so
``imulib.kalman.run`` and friends are the entry points:

* :mod:`~imulib.kalman.core` — the one predict/update step (Joseph form) under every filter of
  imulib: this loop, :func:`imulib.navigation.wiener_position` and
  :func:`imulib.attitude.attitude_ekf`;
* :mod:`~imulib.kalman.filter` — the textbook predict/update loop (thesis eqs. 4.8-4.13,
  corrected), :func:`run` and :func:`run_many`, and their results;
* :mod:`~imulib.kalman.exact` — the private engine that evaluates the constant-gain tail of a
  record exactly, in compiled code;
* :mod:`~imulib.kalman.steady` — the algebraic Riccati equation (:func:`steady_state`) and
  :func:`gain_convergence_step`;
* :mod:`~imulib.kalman.consistency` — :func:`nees`, :func:`nis`, :func:`whiteness`.

Fast path (``method="auto"``). For a time-invariant model the covariance recursion does not depend
on the data. It is run only until the gain has converged to machine precision (a relative change
between steps of at most ``GAIN_CHANGE_RTOL`` = 64 ε for several steps; typically tens to a few
hundred steps). From then on the filter is the constant-gain linear recursion
``x[k] = A x[k-1] + K z[k]`` with ``A = (I − K H) F``, evaluated exactly
(:mod:`~imulib.kalman.exact`). The covariance after convergence obeys
``P[k] = A P[k-1] Aᵀ + C`` and is evaluated the same way, on first access only: the states that
cannot be observed keep a growing variance even though the gain is constant
(:mod:`~imulib.kalman.steady`).

Missing data: a NaN measurement component is not used. A row that is entirely NaN skips the
update (the prediction is kept, K is zero, the innovation and NIS are NaN); a row that is partly
NaN is used through the finite components only (the rows of H and R that were measured). Such
steps are listed in ``KalmanResult.nan_steps`` and force the recursive path. ±inf is an error.

References
----------
Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with Applications to Tracking and
Navigation*, Wiley, 2001: §5.2 (filter), §5.2.5 (Joseph form), §5.4 (consistency: NEES, NIS,
whiteness), §5.2.6 and §7.5 (steady-state filter and the algebraic Riccati equation).
B. D. O. Anderson, J. B. Moore, *Optimal Filtering*, Prentice-Hall, 1979, ch. 4 (steady state,
detectability and stabilisability).
D. Pınar, MSc thesis, Başkent University, 2017, §4.1, eqs. 4.5-4.13 and Figs. 5.13-5.32.
"""

from .consistency import NEESResult, NISResult, WhitenessResult, nees, nis, whiteness
from .filter import (
    GAIN_CHANGE_RTOL,
    KalmanBatchResult,
    KalmanResult,
    precision_warnings,
    run,
    run_many,
)
from .steady import SteadyState, gain_convergence_step, steady_state

__all__ = [
    "GAIN_CHANGE_RTOL",
    "KalmanBatchResult",
    "KalmanResult",
    "NEESResult",
    "NISResult",
    "SteadyState",
    "WhitenessResult",
    "gain_convergence_step",
    "nees",
    "nis",
    "precision_warnings",
    "run",
    "run_many",
    "steady_state",
    "whiteness",
]
