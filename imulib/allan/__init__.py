"""Allan deviation of inertial-sensor records and the IEEE noise terms read from it.

The thesis characterises the stochastic error of a static 882,472-sample accelerometer record
with the Allan variance (thesis §4.2, eqs. 4.32-4.33, Şekil 4.4-4.5). This module computes

* the overlapping Allan deviation (:func:`adev`, the modern standard estimator of NIST SP 1065
  eq. 11) and the thesis's own non-overlapping one (:func:`adev_nonoverlapping`, SP 1065 eq. 6),
  each with a χ² confidence interval and a noise-type identification for every τ;
* the same overlapping deviation for records too long for memory, streamed from disk in chunks
  (:func:`adev_stream`);
* the IEEE Std 952 / 1293 noise coefficients Q, N, B, K, R (:func:`noise_terms`), both by the
  standard graphical read-offs and by a weighted non-negative least-squares fit;
* theoretical curves (:func:`theoretical_adev`, :func:`gauss_markov_adev`).

The package is laid out by concern (as allantools splits it); every public name is
re-exported here, so ``imulib.allan.adev`` and friends are the entry points:

* :mod:`~imulib.allan.deviation` — the estimators and their result, :class:`AllanDeviation`;
* :mod:`~imulib.allan.ci` — noise identification, equivalent degrees of freedom, χ² intervals;
* :mod:`~imulib.allan.stream` — :func:`adev_stream`;
* :mod:`~imulib.allan.terms` — theoretical curves and the IEEE noise terms.

Conventions
-----------
``x`` holds samples of a *rate-like* quantity: acceleration (m/s²), angular rate (rad/s), or
the fractional frequency ``y`` of NIST SP 1065. Its time integral is the "phase" of SP 1065
(velocity for an accelerometer, angle for a gyro). τ = m / ``rate_hz`` with an integer
averaging factor m. Every estimator works on the phase
``P[k] = Σ_{j<k} (x_j − x̄)`` (units of x times samples): the Allan variance is invariant to a
constant offset of x, and removing the mean before the cumulative sum keeps P small, so the
second differences ``P[i+2m] − 2 P[i+m] + P[i]`` do not lose digits to cancellation.

Noise identification uses the lag-1 autocorrelation method of Riley & Greenhall (2004), as in
Stable32 and allantools: the m-sample cluster averages are linearly detrended and differenced
(at most twice) until the lag-1 autocorrelation ρ₁ gives δ = ρ₁/(1+ρ₁) < 0.25; then
α = −2(δ + d), rounded. α is the exponent of the power spectral density of x, S_x(f) ∝ f^α:

=====  ============================  ====================  =============  =========
α      SP 1065 name                  IEEE inertial term    σ(τ) slope     μ
=====  ============================  ====================  =============  =========
+2     white phase (PM)              quantization Q        −1             −2
+1     flicker PM                    (quantization-like)   ≈ −1           −2
 0     white frequency (FM)          vel./angle r. walk N  −1/2           −1
−1     flicker FM                    bias instability B    0              0
−2     random-walk FM                acc./rate r. walk K   +1/2           +1
=====  ============================  ====================  =============  =========

with σ²(τ) ∝ τ^μ. The method needs at least 30 cluster averages; at longer τ the type
identified at the longest identifiable τ is carried over (``alpha_measured`` is False there).
A rate ramp R (slope +1) is deterministic and is removed by the detrending, so it is found from
the local slope of the curve instead (see :func:`noise_terms`).

References
----------
.. [1] W. J. Riley, "Handbook of Frequency Stability Analysis", NIST Special Publication 1065,
   2008 (eqs. 6, 11; Table 5; §5.3 confidence intervals; §12.4 NBS14 test suite).
.. [2] C. A. Greenhall and W. J. Riley, "Uncertainty of stability variances based on finite
   differences", Proc. 35th PTTI Meeting, 2003.
.. [3] W. J. Riley and C. A. Greenhall, "Power law noise identification using the lag 1
   autocorrelation", Proc. 18th European Frequency and Time Forum, 2004.
.. [4] IEEE Std 952-1997 (R2008), IEEE Standard Specification Format Guide and Test Procedure
   for Single-Axis Interferometric Fiber Optic Gyros, Annex C; IEEE Std 1293-2018 (linear,
   non-gyroscopic accelerometers), Annex on Allan variance.
.. [5] N. El-Sheimy, H. Hou and X. Niu, "Analysis and modeling of inertial sensors using Allan
   variance", IEEE Trans. Instrum. Meas. 57(1), 140-149, 2008.
"""

from imulib.units import STANDARD_GRAVITY_MPS2

from .ci import ONE_SIGMA
from .deviation import AllanDeviation, adev, adev_nonoverlapping
from .stream import adev_stream
from .terms import (
    NoiseTerm,
    NoiseTerms,
    fit_warnings,
    gauss_markov_adev,
    noise_terms,
    theoretical_adev,
)

__all__ = [
    "ONE_SIGMA",
    "STANDARD_GRAVITY_MPS2",
    "AllanDeviation",
    "NoiseTerm",
    "NoiseTerms",
    "adev",
    "adev_nonoverlapping",
    "adev_stream",
    "fit_warnings",
    "gauss_markov_adev",
    "noise_terms",
    "theoretical_adev",
]
