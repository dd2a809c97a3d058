"""Tests of imulib.allan against published references, closed forms and allantools.

Sources of the expected numbers:

* NIST SP 1065 (Riley 2008), §12.4 and pp. 107-108: the NBS14 10-point and 1000-point test
  suites (the 1000-point data are generated from the formula printed there; the published
  deviations carry 7 significant digits).
* allantools 2024.6 (aewallin/allantools), an independent implementation: oadev/adev values,
  Greenhall/Table 5 edf, χ² intervals and the lag-1 noise identification.
* Closed forms: discrete white noise σ_A² = σ²/m exactly; white phase (quantization)
  σ_A² = 3σ_e²/τ² exactly; the interval average of a Wiener process σ_A² = K²τ/3 exactly
  (IEEE Std 952-1997 Annex C); first-order Gauss-Markov (IEEE 952 Annex C, El-Sheimy et al.
  2008); the binomial distribution for interval coverage.
* scipy.signal.welch for the one-sided noise density.
"""

from __future__ import annotations

import dataclasses
import math

import allantools
import allantools.ci
import numpy as np
import pytest
import scipy.optimize
import scipy.signal
import scipy.stats

from imulib import allan

# --------------------------------------------------------------------------------------------
# NIST SP 1065 NBS14 reference data
# --------------------------------------------------------------------------------------------

# SP 1065 §12.4: 10-point NBS14 set as phase and as the equivalent frequency data (rate 1 Hz).
NBS14_PHASE = [
    0.0,
    103.11111,
    123.22222,
    157.33333,
    166.44444,
    48.55555,
    -96.33333,
    -2.22222,
    111.88889,
    0.0,
]
NBS14_FREQ = [892.0, 809.0, 823.0, 798.0, 671.0, 644.0, 883.0, 903.0, 677.0]
NBS14_ADEV = {1: 91.22945, 2: 115.8082}
NBS14_OADEV = {1: 91.22945, 2: 85.95287}

# SP 1065 pp. 107-108: 1000-point set, τ = 1, 10, 100 s.
NBS14_1000_ADEV = {1: 2.922319e-01, 10: 9.965736e-02, 100: 3.897804e-02}
NBS14_1000_OADEV = {1: 2.922319e-01, 10: 9.159953e-02, 100: 3.241343e-02}
# Published values have 7 significant digits: rounding alone allows 5e-7 relative.
NBS14_RTOL = 1e-6


def nbs14_1000() -> np.ndarray:
    """The NBS14 1000-point frequency data: n_{i+1} = 16807 n_i mod (2^31 − 1), n_0 = 1234567890."""
    n = [1234567890]
    for _ in range(999):
        n.append((16807 * n[-1]) % 2147483647)
    return np.array(n, dtype=np.float64) / 2147483647.0, n


def test_nbs14_generator_matches_published_first_values():
    _, n = nbs14_1000()
    assert n[1:4] == [395529916, 1209410747, 633705974]  # printed in SP 1065


def test_nbs14_10_point_phase_and_frequency_forms_agree():
    # The published phase set is the integral of the frequency set with its mean removed
    # (printed to 5 decimals); the Allan variance ignores that mean.
    freq = np.array(NBS14_FREQ)
    np.testing.assert_allclose(np.diff(NBS14_PHASE), freq - freq.mean(), rtol=0, atol=2e-5)


def test_nbs14_10_point_adev_and_oadev():
    o = allan.adev(NBS14_FREQ, 1.0, [1, 2])
    a = allan.adev_nonoverlapping(NBS14_FREQ, 1.0, [1, 2])
    np.testing.assert_allclose(o.adev, [NBS14_OADEV[1], NBS14_OADEV[2]], rtol=NBS14_RTOL)
    np.testing.assert_allclose(a.adev, [NBS14_ADEV[1], NBS14_ADEV[2]], rtol=NBS14_RTOL)
    # Fractional frequency fed at 1 Hz: τ equals m.
    np.testing.assert_array_equal(o.tau_s, [1.0, 2.0])


def test_nbs14_1000_point_adev_and_oadev():
    y, _ = nbs14_1000()
    taus = [1, 10, 100]
    o = allan.adev(y, 1.0, taus)
    a = allan.adev_nonoverlapping(y, 1.0, taus)
    np.testing.assert_allclose(o.adev, [NBS14_1000_OADEV[t] for t in taus], rtol=NBS14_RTOL)
    np.testing.assert_allclose(a.adev, [NBS14_1000_ADEV[t] for t in taus], rtol=NBS14_RTOL)


def test_thesis_formula_is_the_nonoverlapping_estimator():
    # Thesis eqs. 4.32-4.33 written out literally: cluster means y(i) over τ, M = T/τ − 1
    # differences, σ = [1/(2M) Σ_{i=0}^{M-1} (y(i+1) − y(i))²]^½.
    x = np.random.default_rng(5).standard_normal(1003)
    r = allan.adev_nonoverlapping(x, 10.0, "octave")
    for m, dev in zip(r.m, r.adev, strict=True):
        clusters = x[: (x.size // m) * m].reshape(-1, m).mean(axis=1)
        M = clusters.size - 1
        thesis = math.sqrt(np.sum(np.diff(clusters) ** 2) / (2 * M))
        assert dev == pytest.approx(thesis, rel=1e-12)


# --------------------------------------------------------------------------------------------
# Equality with allantools
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("taus", ["octave", "decade", "all"])
def test_oadev_equals_allantools(taus):
    rng = np.random.default_rng(42)
    n = 1000 if taus == "all" else 20_000
    # A large offset (gravity) on small noise stresses the centring of the phase.
    x = 9.80665 + 1e-3 * rng.standard_normal(n) + 1e-5 * np.cumsum(rng.standard_normal(n))
    t_ref, d_ref, _, n_ref = allantools.oadev(x, rate=50.0, data_type="freq", taus=taus)
    r = allan.adev(x, 50.0, taus)
    np.testing.assert_allclose(r.tau_s, t_ref, rtol=1e-15)
    np.testing.assert_array_equal(r.n, n_ref)
    np.testing.assert_allclose(r.adev, d_ref, rtol=1e-12)


def test_nonoverlapping_equals_allantools_adev():
    x = np.random.default_rng(7).standard_normal(5000)
    t_ref, d_ref, _, n_ref = allantools.adev(x, rate=8.0, data_type="freq", taus="octave")
    r = allan.adev_nonoverlapping(x, 8.0)
    np.testing.assert_allclose(r.tau_s, t_ref, rtol=1e-15)
    np.testing.assert_array_equal(r.n, n_ref)
    np.testing.assert_allclose(r.adev, d_ref, rtol=1e-12)


def test_offset_invariance():
    x = np.random.default_rng(8).standard_normal(10_000)
    np.testing.assert_allclose(allan.adev(x + 1e4, 1.0).adev, allan.adev(x, 1.0).adev, rtol=1e-9)


@pytest.mark.parametrize("overlapping", [True, False])
def test_greenhall_edf_equals_allantools(overlapping):
    # Greenhall & Riley (2003) as implemented independently in allantools.ci.edf_greenhall.
    # allantools does not implement case 4 with K = ceil(r) <= 2 (white PM, m >= N/4
    # overlapping); those rows are left out.
    for n_phase in (101, 4097, 100_001):
        m = 2 ** np.arange(int(math.log2((n_phase - 1) // 2)) + 1)
        for alpha in (2, 1, 0, -1, -2):
            ours = allan.ci.edf_greenhall(np.full(m.size, alpha), m, n_phase, overlapping)
            for mi, e in zip(m, ours, strict=True):
                try:
                    ref = allantools.ci.edf_greenhall(
                        alpha, 2, int(mi), n_phase, overlapping=overlapping
                    )
                except NotImplementedError:
                    assert alpha == 2
                    continue
                assert e == pytest.approx(ref, rel=1e-9), (n_phase, alpha, mi)


def test_table5_edf_equals_allantools_edf_simple():
    n_phase = 10_001
    m = 2 ** np.arange(12)
    for alpha in (2, 1, 0, -1, -2):
        ours = allan.ci.edf_table5(np.full(m.size, alpha), m, n_phase)
        ref = np.array([allantools.ci.edf_simple(n_phase, int(mi), alpha) for mi in m])
        ok = np.isfinite(ref) & (ref > 1)
        np.testing.assert_allclose(ours[ok], ref[ok], rtol=1e-12)


def test_chi2_interval_equals_allantools():
    dev = np.array([1.0, 2.5, 0.3])
    edf = np.array([3.7, 41.0, 2.0e5])
    lo, hi = allan.ci.chi2_interval(dev, edf, allan.ONE_SIGMA)
    for j in range(3):
        ref = allantools.ci.confidence_interval(dev[j], edf[j])
        np.testing.assert_allclose([lo[j], hi[j]], ref, rtol=1e-10)


def _white_fm(rng, n):
    return rng.standard_normal(n)


def _random_walk_fm(rng, n):
    return np.cumsum(rng.standard_normal(n))


def _white_pm(rng, n):
    return np.diff(rng.standard_normal(n + 1))


def _flicker_fm(rng, n):
    # 1/f noise by spectral shaping of white noise.
    f = np.fft.rfftfreq(2 * n)
    spec = np.fft.rfft(rng.standard_normal(2 * n))
    spec[1:] /= np.sqrt(f[1:])
    spec[0] = 0
    return np.fft.irfft(spec)[:n]


@pytest.mark.parametrize(
    ("make", "expected"), [(_white_fm, 0), (_random_walk_fm, -2), (_white_pm, 2), (_flicker_fm, -1)]
)
def test_noise_id_equals_allantools_autocorr(make, expected):
    # Riley & Greenhall (2004) lag-1 method, allantools.ci.autocorr_noise_id(data_type="freq").
    x = make(np.random.default_rng(3), 4096)
    r = allan.adev(x, 1.0, [1, 2, 4, 8, 16])
    ref = [allantools.ci.autocorr_noise_id(x, int(m), data_type="freq")[0] for m in r.m]
    np.testing.assert_array_equal(r.alpha, ref)
    assert r.alpha[0] == expected
    assert r.alpha_measured.all()


def test_noise_id_accumulator_in_pieces_equals_whole_array():
    rng = np.random.default_rng(4)
    for y in (rng.standard_normal(5000), np.cumsum(np.cumsum(rng.standard_normal(5000)))):
        acc = allan.ci.NoiseIdAccumulator(y.size)
        cuts = np.sort(rng.choice(np.arange(1, y.size), 7, replace=False))
        for piece in np.split(y, cuts):
            acc.add(piece)
        whole = allan.ci.identify_noise(y)
        assert acc.alpha() == whole
        ref = allan.ci.NoiseIdAccumulator(y.size)
        ref.add(y)
        for r_pieces, r_whole in zip(
            acc.lag1_autocorrelations(), ref.lag1_autocorrelations(), strict=True
        ):
            assert r_pieces == pytest.approx(r_whole, rel=1e-9, abs=1e-12)


def test_long_cluster_sequences_identified_in_pieces():
    # Records with more than WHOLE_ID_MAX clusters are identified piecewise (bounded memory);
    # the decisions must equal the whole-array ones, which adev reports.
    x = np.cumsum(np.random.default_rng(6).standard_normal(50_000)) + np.arange(50_000) * 1e-2
    p = np.concatenate([[0.0], np.cumsum(x - x.mean())])
    whole = allan.adev(x, 1.0)
    pieces = [
        allan.ci.identify_clusters(p, int(m), x.size // int(m), whole_max=100, piece=997)
        for m in whole.m
    ]
    measured = np.array([a is not None for a in pieces])
    np.testing.assert_array_equal(measured, whole.alpha_measured)
    np.testing.assert_array_equal(np.array(pieces)[measured].astype(int), whole.alpha[measured])


def test_second_difference_sums_equal_the_textbook_formula(monkeypatch):
    # SP 1065 eq. 11's numerator Σ (P[i+2m] − 2P[i+m] + P[i])², written out on whole arrays,
    # against the blocked sums (lag-m differences reused within a block when m ≤ the block,
    # three-slice differences beyond it); blocks of 64 so that both paths and ragged ends run.
    from imulib.allan import deviation

    monkeypatch.setattr(deviation, "_BLOCK", 64)
    x = np.random.default_rng(11).standard_normal(1000)
    p = deviation.centred_phase(x)
    for m in (1, 2, 7, 63, 64, 65, 200, 499):
        n = x.size + 1 - 2 * m
        v = p[2 * m : 2 * m + n] - 2.0 * p[m : m + n] + p[:n]
        got = deviation.second_difference_sumsq(p, m, n)
        assert got == pytest.approx(float(v @ v), rel=1e-13), m


def test_cluster_noise_id_from_the_phase_equals_the_sequence_rule():
    # identify_clusters takes level 0's sums straight from the phase (telescoping sum and
    # summation by parts); the decision must equal identify_noise on the cluster sums.
    rng = np.random.default_rng(12)
    w = rng.standard_normal(20_000)
    for x in (w, np.cumsum(w), w + np.cumsum(w) * 0.05, np.cumsum(np.cumsum(w))):
        p = np.concatenate([[0.0], np.cumsum(x - x.mean())])
        for m in (1, 3, 16, 100, 600):
            L = x.size // m
            y = p[m : L * m + 1 : m] - p[: L * m : m]
            assert allan.ci.identify_clusters(p, m, L) == allan.ci.identify_noise(y), m


def _noise_records(N, seed):
    """White, random-walk and flicker-like records, and a quantised IMU-like sum of them."""
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(N)
    flicker = np.fft.irfft(np.fft.rfft(w) / np.sqrt(np.maximum(np.arange(N // 2 + 1), 1)), N)
    lsb = 0.061e-3 * 9.80665  # LSM303 at ±2 g, m/s² per count
    imu = np.round((9.81 + 0.02 * w + 1e-5 * np.cumsum(w) + 3e-4 * flicker) / lsb) * lsb
    return {"white": w, "random walk": np.cumsum(w), "flicker": flicker, "imu": imu}


def test_compiled_loops_equal_the_numpy_ones(monkeypatch):
    # The compiled loops (second differences, the lag-1 sums of the noise identification, the
    # centred phase) add the same terms as the NumPy ones in other groupings: every number of
    # adev must agree to 1e-12 relative, α and n exactly, on records long enough to take them
    # and with ragged ends (sizes not multiples of the 8 lanes).
    from imulib.allan import deviation

    N = 2**16 + 2**14 + 7
    for name, x in _noise_records(N, seed=21).items():
        for taus in ("octave", "decade", np.array([3, 5, 13, 999, 2047, 10001]) / 100.0):
            monkeypatch.setattr(deviation, "COMPILED", False)
            ref = allan.adev(x, 100.0, taus)
            monkeypatch.setattr(deviation, "COMPILED", True)
            got = allan.adev(x, 100.0, taus)
            for f in ("adev", "lo", "hi", "edf"):
                np.testing.assert_allclose(
                    getattr(got, f), getattr(ref, f), rtol=1e-12, err_msg=name
                )
            for f in ("alpha", "alpha_measured", "n", "m"):
                np.testing.assert_array_equal(getattr(got, f), getattr(ref, f), err_msg=name)
        # The τ shared by two threads: the serial numbers to the bit.
        monkeypatch.setattr(deviation, "_THREADED_MIN", 1)
        threaded = allan.adev(x, 100.0, "octave")
        monkeypatch.setattr(deviation, "_THREADED_MIN", 1 << 60)
        serial = allan.adev(x, 100.0, "octave")
        for f in ("adev", "lo", "hi", "alpha", "edf", "n"):
            np.testing.assert_array_equal(getattr(threaded, f), getattr(serial, f), err_msg=name)


def test_compiled_kernels_on_short_and_ragged_sequences():
    # Lengths from below one set of lanes to several blocks, ragged ends, against the
    # textbook sums (SP 1065 eq. 11's numerator; Σy², Σ y_k y_(k+1), Σ P[jm] of the cluster
    # sums) and the phase against NumPy's subtraction and cumulative sum to the bit.
    from imulib.allan import deviation

    sumsq, cluster_sums, phase = deviation._compiled()
    x = np.random.default_rng(22).standard_normal(4500) + 0.3
    p = np.concatenate([[0.0], np.cumsum(x - x.mean())])
    got = np.empty(x.size + 1)
    phase(x, x.mean(), got)
    np.testing.assert_array_equal(got, p)
    for m in (1, 2, 3, 7, 8, 9, 13):
        for n in [*range(1, 40), 2047, 2048, 2049, 4097, x.size + 1 - 2 * m]:
            v = p[2 * m : 2 * m + n] - 2.0 * p[m : m + n] + p[:n]
            assert sumsq(p, m, n) == pytest.approx(float(v @ v), rel=1e-13)
        for L in [*range(2, 40), x.size // m]:
            y = p[m : L * m + 1 : m] - p[: L * m : m]
            s2, lag, inner = cluster_sums(p, m, L)
            assert s2 == pytest.approx(float(y @ y), rel=1e-13)
            assert lag == pytest.approx(float(y[:-1] @ y[1:]), rel=1e-12, abs=1e-12 * s2)
            assert inner == pytest.approx(
                float(p[m : (L - 1) * m + 1 : m].sum()), abs=1e-12 * np.abs(p).sum()
            )


def test_stream_integrates_counts_in_float64_exactly(monkeypatch, tmp_path):
    # An int16 phase is a sum of integers, exact in float64 below 2**53: the float64 path and
    # the int64 one (forced by lowering the bound) must give the same numbers to the bit.
    # (The NumPy phase-window path; the compiled one is compared with it in test_allan_stream.)
    from imulib.allan import stream

    monkeypatch.setattr(stream, "COMPILED_COUNTS", False)
    counts = np.random.default_rng(14).integers(-3000, 3000, 40_000).astype(np.int16)
    path = tmp_path / "counts.npy"
    np.save(path, counts)
    kwargs = dict(scale=0.061e-3 * 9.80665, chunk_samples=4096, cache_samples=8192)
    fast = allan.adev_stream(path, 100.0, **kwargs)
    monkeypatch.setattr(stream, "EXACT_IN_FLOAT64", 0)
    exact = allan.adev_stream(path, 100.0, **kwargs)
    for f in ("adev", "lo", "hi", "alpha", "edf", "n"):
        np.testing.assert_array_equal(getattr(fast, f), getattr(exact, f))


def test_threaded_adev_equals_serial(monkeypatch):
    # Long records share their τ between two threads; every number must be the serial one.
    from imulib.allan import deviation

    x = np.random.default_rng(13).standard_normal(3000) + np.linspace(0.0, 1.0, 3000)
    monkeypatch.setattr(deviation, "_THREADED_MIN", 1 << 60)
    serial = allan.adev(x, 10.0, "all")
    monkeypatch.setattr(deviation, "_THREADED_MIN", 1)
    threaded = allan.adev(x, 10.0, "all")
    for f in ("adev", "lo", "hi", "alpha", "edf", "n"):
        np.testing.assert_array_equal(getattr(threaded, f), getattr(serial, f))


# --------------------------------------------------------------------------------------------
# Synthetic noise of known coefficients
# --------------------------------------------------------------------------------------------

RATE_HZ = 100.0


def test_white_noise_gives_n_equal_sigma_over_sqrt_rate():
    sigma = 0.02  # m/s²
    x = sigma * np.random.default_rng(21).standard_normal(2**18)
    r = allan.adev(x, RATE_HZ, unit="m/s^2")
    nt = allan.noise_terms(r)
    n_true = sigma / math.sqrt(RATE_HZ)  # σ_A² = σ²/m exactly, so N = σ/√f
    term = nt["N"]
    assert term.unit == "m/s/√s"
    assert term.uncertainty / n_true < 0.02  # the check below is not vacuous
    assert abs(term.value - n_true) <= 3 * term.uncertainty
    assert abs(term.readoff - n_true) <= 3 * term.readoff_uncertainty
    assert abs(term.fit - n_true) <= 3 * term.fit_uncertainty
    assert (r.alpha[r.alpha_measured] == 0).mean() > 0.8
    # Density in µg/√Hz: two-sided = N, one-sided = √2 N (1 g = 9.80665 m/s²).
    assert nt.density_unit == "µg/√Hz"
    assert nt.noise_density_two_sided == pytest.approx(term.value / 9.80665 * 1e6, rel=1e-12)
    assert nt.noise_density_one_sided == pytest.approx(
        math.sqrt(2) * nt.noise_density_two_sided, rel=1e-12
    )


def test_one_sided_density_is_sqrt2_n_by_welch():
    # scipy.signal.welch returns the one-sided PSD; its root is the datasheet noise density.
    sigma = 0.02
    x = sigma * np.random.default_rng(22).standard_normal(2**18)
    f, pxx = scipy.signal.welch(x, fs=RATE_HZ, nperseg=4096)
    welch_density = math.sqrt(np.mean(pxx[1:-1]))
    nt = allan.noise_terms(allan.adev(x, RATE_HZ, unit="m/s^2"))
    one_sided_mps2 = nt.noise_density_one_sided * 9.80665e-6
    assert one_sided_mps2 == pytest.approx(welch_density, rel=0.02)


def test_random_walk_gives_k():
    # Interval average of a Wiener process of intensity K (what an integrating sensor
    # outputs): σ_A²(τ) = K²τ/3 exactly at every τ = m/f.
    K = 1e-4  # m/s²/√s
    n = 2**18
    dt = 1.0 / RATE_HZ
    rng = np.random.default_rng(23)
    w = np.concatenate(([0.0], np.cumsum(K * math.sqrt(dt) * rng.standard_normal(n))))
    x = 0.5 * (w[1:] + w[:-1]) + K * math.sqrt(dt / 12.0) * rng.standard_normal(n)
    r = allan.adev(x, RATE_HZ, unit="m/s^2")
    # The lag-1 classification has sampling errors of its own: most points, not all.
    assert (r.alpha[r.alpha_measured] == -2).mean() >= 0.8
    term = allan.noise_terms(r)["K"]
    assert term.unit == "m/s²/√s"
    assert term.uncertainty / K < 0.1
    assert abs(term.value - K) <= 3 * term.uncertainty
    # Every point near the exact curve: (hi − lo)/2 is a 68 % half-width.
    dev_true = allan.theoretical_adev(r.tau_s, K=K)
    width = 0.5 * (r.hi - r.lo)
    assert np.all(np.abs(r.adev - dev_true) <= 3.5 * width)


def test_quantization_gives_slope_minus_one_and_q():
    # IEEE 952 quantization: the integrated signal (angle) carries an iid error uniform on
    # ±q/2, so the rate is its difference: σ_A² = 3Q²/τ² with Q = q/√12, exactly.
    q = 1e-3  # rad, one LSB of angle
    rng = np.random.default_rng(24)
    e = q * (rng.random(2**18 + 1) - 0.5)
    x = np.diff(e) * RATE_HZ + 1e-4 * rng.standard_normal(2**18)  # + a little white rate
    r = allan.adev(x, RATE_HZ, unit="rad/s")
    short = r.tau_s < 1.0
    assert (r.alpha[short] == 2).all()
    np.testing.assert_allclose(r.slope[short][1:-1], -1.0, atol=0.02)
    term = allan.noise_terms(r)["Q"]
    q_true = q / math.sqrt(12.0)
    assert term.unit == "rad"
    assert term.uncertainty / q_true < 0.05
    assert abs(term.value - q_true) <= 3 * term.uncertainty


def test_rate_ramp_gives_r():
    R = 1e-5  # m/s³
    n = 2**18
    x = R * np.arange(n) / RATE_HZ + 1e-3 * np.random.default_rng(25).standard_normal(n)
    nt = allan.noise_terms(allan.adev(x, RATE_HZ, unit="m/s^2"))
    term = nt["R"]
    assert term.unit == "m/s³"
    assert term.uncertainty / R < 0.1
    assert abs(term.value - R) <= 3 * term.uncertainty
    assert abs(nt["N"].value - 1e-4) <= 3 * nt["N"].uncertainty  # the white part, σ/√f


def test_fit_separates_a_sum_of_terms():
    # White + random walk + quantization: the read-offs see overlapping regions, the fit of
    # the sum-of-terms model separates them.
    n = 2**18
    dt = 1.0 / RATE_HZ
    rng = np.random.default_rng(26)
    K, sigma, q = 1e-4, 2e-3, 2e-4  # Q, N, K dominate below 0.25 s, 0.25-3.5 s, above
    w = np.concatenate(([0.0], np.cumsum(K * math.sqrt(dt) * rng.standard_normal(n))))
    x = (
        0.5 * (w[1:] + w[:-1])
        + K * math.sqrt(dt / 12.0) * rng.standard_normal(n)
        + sigma * rng.standard_normal(n)
        + np.diff(q * (rng.random(n + 1) - 0.5)) * RATE_HZ
    )
    nt = allan.noise_terms(allan.adev(x, RATE_HZ, unit="m/s^2"))
    truth = {"Q": q / math.sqrt(12), "N": sigma / math.sqrt(RATE_HZ), "K": K}
    for sym, value in truth.items():
        t = nt[sym]
        assert abs(t.fit - value) <= 3 * t.fit_uncertainty, sym
        assert t.fit_uncertainty <= 0.1 * value, sym  # K from a 2621 s record: ~5 %
    assert nt["R"].fit <= 3 * nt["R"].fit_uncertainty  # no ramp in the data


def test_gauss_markov_closed_form_properties():
    # Peak at τ = 1.8926 T_c with σ_A = 0.6174 σ; limits 2σ²τ/(3T_c) and 2σ²T_c/τ.
    f = lambda u: -allan.gauss_markov_adev(u, sigma=1.0, corr_time_s=1.0)  # noqa: E731
    peak = scipy.optimize.minimize_scalar(
        f, bounds=(0.5, 5.0), method="bounded", options={"xatol": 1e-9}
    )
    assert peak.x == pytest.approx(1.8926, abs=5e-4)
    assert -peak.fun == pytest.approx(0.6174, abs=5e-5)
    s, tc = 3e-3, 2.0
    small = np.array([1e-6, 1e-4])
    np.testing.assert_allclose(
        allan.gauss_markov_adev(small * tc, s, tc), s * np.sqrt(2 * small / 3), rtol=1e-4
    )
    big = np.array([1e5, 1e7])
    np.testing.assert_allclose(
        allan.gauss_markov_adev(big * tc, s, tc), s * np.sqrt(2 / big), rtol=1e-4
    )
    # The series and the direct form meet at u = 0.1 without a jump.
    u = np.array([0.1 - 1e-9, 0.1 + 1e-9])
    g = allan.gauss_markov_adev(u * tc, s, tc)
    assert g[0] == pytest.approx(g[1], rel=1e-7)


def test_gauss_markov_record_matches_closed_form():
    # AR(1) sampled at f with φ = exp(−Δt/T_c) is the sampled first-order GM process; with
    # T_c = 200 samples the sampling effects are O(Δt/T_c) = 0.5 %, well inside the intervals.
    # A GM process is not a power law: past ~4 T_c it is identified as white and its interval
    # is then somewhat narrow (3 half-widths were exceeded for 1 seed in 20), hence 4.
    sigma, tau_c = 1e-3, 2.0
    n = 2**19
    phi = math.exp(-1.0 / (RATE_HZ * tau_c))
    w = sigma * math.sqrt(1 - phi**2) * np.random.default_rng(27).standard_normal(n)
    x = scipy.signal.lfilter([1.0], [1.0, -phi], w)
    r = allan.adev(x, RATE_HZ, unit="m/s^2")
    band = (r.tau_s >= tau_c / 4) & (r.tau_s <= 8 * tau_c)
    expected = allan.gauss_markov_adev(r.tau_s[band], sigma, tau_c)
    width = 0.5 * (r.hi - r.lo)[band]
    assert np.all(np.abs(r.adev[band] - expected) <= 4 * width)
    assert band.sum() >= 5


def test_theoretical_adev_read_off_points():
    # IEEE 952 Table C.1: each term equals its coefficient at its read-off τ.
    assert allan.theoretical_adev(1.0, N=2.0) == pytest.approx(2.0)
    assert allan.theoretical_adev(3.0, K=2.0) == pytest.approx(2.0)
    assert allan.theoretical_adev(math.sqrt(3.0), Q=2.0) == pytest.approx(2.0)
    assert allan.theoretical_adev(math.sqrt(2.0), R=2.0) == pytest.approx(2.0)
    assert allan.theoretical_adev(123.0, B=2.0) == pytest.approx(2.0 * 0.6643, abs=1e-4)
    tau = np.logspace(-2, 4, 9)
    total = allan.theoretical_adev(tau, Q=1, N=2, B=3, K=4, R=5) ** 2
    parts = sum(
        allan.theoretical_adev(tau, **{k: v}) ** 2 for k, v in dict(Q=1, N=2, B=3, K=4, R=5).items()
    )
    np.testing.assert_allclose(total, parts, rtol=1e-14)


# --------------------------------------------------------------------------------------------
# Confidence-interval coverage
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("estimator", [allan.adev, allan.adev_nonoverlapping])
def test_interval_coverage_on_white_noise(estimator):
    # Unit white noise at 1 Hz: σ_A(m) = 1/√m exactly. Over 400 records the 68.27 % interval
    # must contain it a number of times inside the central 99 % of Binomial(400, 0.6827).
    n_rec, n = 400, 2048
    m_check = np.array([1, 16, 128])
    rng = np.random.default_rng(28)
    hits = np.zeros(m_check.size, dtype=int)
    for _ in range(n_rec):
        r = estimator(rng.standard_normal(n), 1.0, m_check.astype(float))
        truth = 1.0 / np.sqrt(r.m)
        hits += (r.lo <= truth) & (truth <= r.hi)
    lo, hi = scipy.stats.binom.ppf([0.005, 0.995], n_rec, allan.ONE_SIGMA)
    assert np.all((hits >= lo) & (hits <= hi)), (hits, lo, hi)


def test_simple_interval_is_the_textbook_rule():
    x = np.random.default_rng(29).standard_normal(4096)
    r = allan.adev(x, 2.0, ci="simple")
    rel = 1.0 / np.sqrt(2.0 * (4096 / r.m - 1.0))
    np.testing.assert_allclose(r.hi / r.adev - 1.0, rel, rtol=1e-12)
    np.testing.assert_allclose(1.0 - r.lo / r.adev, np.minimum(rel, 1.0), rtol=1e-12)


def test_every_point_has_an_interval_up_to_the_longest_tau():
    # allantools' CI path gives up where fewer than 30 cluster averages remain; here the
    # noise type is carried over and flagged instead.
    x = np.random.default_rng(30).standard_normal(882_472)
    r = allan.adev(x, RATE_HZ)
    assert r.m[-1] == 2**18
    assert np.all(np.isfinite(r.lo) & np.isfinite(r.hi) & (r.lo < r.adev) & (r.adev < r.hi))
    assert not r.alpha_measured[-1] and r.alpha_measured[0]


# --------------------------------------------------------------------------------------------
# Streaming
# --------------------------------------------------------------------------------------------

LSB_MPS2 = 0.061e-3 * 9.80665  # LSM303D at ±2 g: 0.061 mg/LSB (ST datasheet)


@pytest.fixture(scope="module")
def counts_file(tmp_path_factory):
    # 2.1 M int16 samples: ~1 g offset, white noise and a random walk (so that the noise
    # identification needs its differenced levels at long τ).
    n = 2**21 + 12_345
    rng = np.random.default_rng(31)
    w = 16_393 + 40 * rng.standard_normal(n) + 0.05 * np.cumsum(rng.standard_normal(n))
    counts = np.rint(w).astype(np.int16)
    path = tmp_path_factory.mktemp("allan") / "static_counts.npy"
    np.save(path, counts)
    return path, counts


@pytest.mark.parametrize("taus", ["octave", "decade"])
def test_stream_equals_in_memory(counts_file, taus):
    path, counts = counts_file
    # Small chunks and a short look-ahead exercise every path: short lags from the block
    # window, long lags from cached chunks, and longer ones from recomputed chunks.
    fractions = []
    s = allan.adev_stream(
        path,
        RATE_HZ,
        taus,
        scale=LSB_MPS2,
        unit="m/s^2",
        chunk_samples=2**15 + 7,
        cache_samples=2**17,
        progress=fractions.append,
    )
    r = allan.adev(counts * LSB_MPS2, RATE_HZ, taus, unit="m/s^2")
    np.testing.assert_array_equal(s.m, r.m)
    np.testing.assert_array_equal(s.n, r.n)
    np.testing.assert_allclose(s.adev, r.adev, rtol=1e-9)
    np.testing.assert_array_equal(s.alpha, r.alpha)
    np.testing.assert_allclose(s.lo, r.lo, rtol=1e-9)
    np.testing.assert_allclose(s.hi, r.hi, rtol=1e-9)
    assert (r.alpha == -2).any()  # the differenced levels were needed and agree
    assert fractions == sorted(fractions) and fractions[-1] == 1.0


def test_stream_from_memmap_and_float_source(counts_file, tmp_path):
    path, counts = counts_file
    ref = allan.adev(counts * LSB_MPS2, RATE_HZ)
    mm = np.load(path, mmap_mode="r")
    s = allan.adev_stream(mm, RATE_HZ, scale=LSB_MPS2, chunk_samples=2**16)
    np.testing.assert_allclose(s.adev, ref.adev, rtol=1e-9)
    fpath = tmp_path / "si.npy"
    np.save(fpath, counts[:300_000] * LSB_MPS2)
    s = allan.adev_stream(fpath, RATE_HZ, [0.01, 0.5, 100.0], chunk_samples=2**14)
    r = allan.adev(counts[:300_000] * LSB_MPS2, RATE_HZ, [0.01, 0.5, 100.0])
    np.testing.assert_allclose(s.adev, r.adev, rtol=1e-9)


# --------------------------------------------------------------------------------------------
# Results and noise-term table
# --------------------------------------------------------------------------------------------


def test_result_is_frozen():
    r = allan.adev(np.random.default_rng(32).standard_normal(100), 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.unit = "x"
    with pytest.raises(ValueError, match="read-only"):
        r.adev[0] = 0.0
    assert list(r.to_frame().columns[:3]) == ["tau_s", "m", "adev"]


@pytest.mark.parametrize(
    ("unit", "expected"),
    [
        ("m/s^2", {"Q": "m/s", "N": "m/s/√s", "B": "m/s²", "K": "m/s²/√s", "R": "m/s³"}),
        ("rad/s", {"Q": "rad", "N": "rad/√s", "B": "rad/s", "K": "rad/s/√s", "R": "rad/s²"}),
        ("V", {"Q": "V·s", "N": "V·s^½", "B": "V", "K": "V/s^½", "R": "V/s"}),
    ],
)
def test_noise_term_units_follow_the_record(unit, expected):
    r = allan.adev(np.random.default_rng(33).standard_normal(5000), 10.0, unit=unit)
    nt = allan.noise_terms(r)
    assert {t.symbol: t.unit for t in nt.terms} == expected
    frame = nt.to_frame()
    assert list(frame.index) == list("QNBKR")
    assert {"value", "uncertainty", "readoff", "fit", "unit", "name"} <= set(frame.columns)
    with pytest.raises(KeyError):
        nt["X"]


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


def test_nan_and_inf_are_reported_not_dropped():
    x = np.ones(50)
    x[[7, 30]] = np.nan
    x[40] = np.inf
    with pytest.raises(ValueError, match=r"3 non-finite value\(s\).*index 7"):
        allan.adev(x, 1.0)


def test_two_d_input_is_refused():
    with pytest.raises(ValueError, match="1-D"):
        allan.adev(np.zeros((100, 3)), 1.0)


def test_integer_counts_need_conversion_or_consent():
    counts = np.random.default_rng(34).integers(-100, 100, 1000).astype(np.int16)
    with pytest.raises(TypeError, match="convert counts"):
        allan.adev(counts, 1.0)
    a = allan.adev(counts, 1.0, allow_counts=True)
    b = allan.adev(counts, 1.0, unit="counts")
    np.testing.assert_allclose(a.adev, allan.adev(counts.astype(float), 1.0).adev, rtol=1e-15)
    np.testing.assert_array_equal(a.adev, b.adev)
    with pytest.raises(TypeError, match="real"):
        allan.adev(np.ones(10, dtype=complex), 1.0)


@pytest.mark.parametrize("rate", [0.0, -1.0, math.nan, math.inf])
def test_bad_rate(rate):
    with pytest.raises(ValueError, match="rate_hz"):
        allan.adev(np.ones(10), rate)


def test_tau_checks():
    x = np.random.default_rng(35).standard_normal(1000)  # 10 s at 100 Hz
    with pytest.raises(ValueError, match=r"τ = 6 s"):
        allan.adev(x, 100.0, [0.1, 6.0])  # m = 600 > (N − 1)/2
    with pytest.raises(ValueError, match=r"τ = 0.001 s is shorter"):
        allan.adev(x, 100.0, [0.001])
    with pytest.raises(ValueError, match="taus"):
        allan.adev(x, 100.0, "weekly")
    with pytest.raises(ValueError, match="positive"):
        allan.adev(x, 100.0, [-1.0])
    # Not a multiple of the sample period: rounded to the nearest m, merged, sorted.
    r = allan.adev(x, 100.0, [0.052, 0.013, 0.011])
    np.testing.assert_allclose(r.tau_s, [0.01, 0.05])
    # Keywords stop at the longest supported τ.
    assert allan.adev(x, 100.0, "octave").m[-1] == 256
    assert allan.adev_nonoverlapping(x, 100.0, "decade").m[-1] == 200


def test_too_short_record():
    with pytest.raises(ValueError, match="at least 3"):
        allan.adev([1.0, 2.0], 1.0)


def test_bad_options():
    x = np.ones(100)
    with pytest.raises(ValueError, match="ci must be"):
        allan.adev(x, 1.0, ci="bootstrap")
    with pytest.raises(ValueError, match="overlapping estimator only"):
        allan.adev_nonoverlapping(x, 1.0, ci="table5")
    with pytest.raises(ValueError, match="confidence"):
        allan.adev(x, 1.0, confidence=1.5)
    with pytest.raises(TypeError, match="AllanDeviation"):
        allan.noise_terms({"tau_s": [1.0]})
    with pytest.raises(ValueError, match="fit_terms"):
        allan.noise_terms(
            allan.adev(np.random.default_rng(0).standard_normal(100), 1.0), fit_terms="NX"
        )
    with pytest.raises(ValueError, match="tau_s"):
        allan.theoretical_adev([0.0, 1.0], N=1.0)
    with pytest.raises(ValueError, match="sigma"):
        allan.gauss_markov_adev(1.0, sigma=-1.0, corr_time_s=1.0)


def test_stream_bad_input(tmp_path):
    counts = np.arange(1000, dtype=np.int16)
    p = tmp_path / "c.npy"
    np.save(p, counts)
    with pytest.raises(TypeError, match="scale="):
        allan.adev_stream(p, 1.0)
    assert allan.adev_stream(p, 1.0, allow_counts=True).n_samples == 1000
    f = np.ones(5000)
    f[[1234, 4000]] = np.nan
    q = tmp_path / "f.npy"
    np.save(q, f)
    with pytest.raises(ValueError, match=r"2 non-finite value\(s\).*index 1234"):
        allan.adev_stream(q, 1.0, chunk_samples=1024)
    with pytest.raises(ValueError, match="'all'"):
        allan.adev_stream(p, 1.0, "all", allow_counts=True)
    with pytest.raises(ValueError, match="chunk_samples"):
        allan.adev_stream(p, 1.0, allow_counts=True, chunk_samples=4)
    np.save(tmp_path / "two_d.npy", np.zeros((10, 2)))
    with pytest.raises(ValueError, match="1-D"):
        allan.adev_stream(tmp_path / "two_d.npy", 1.0)
    with pytest.raises(TypeError, match="source"):
        allan.adev_stream(12345, 1.0)
    with pytest.raises(TypeError, match="progress"):
        allan.adev_stream(p, 1.0, allow_counts=True, progress="bar")


def test_fit_warnings_flag_too_few_taus_and_thin_clusters():
    # 3 samples give one τ (n = 2 terms): both warnings. Overlapping ADEV at m samples per
    # cluster has n = N - 2m + 1 terms: for N = 1000, m = 496 gives n = 9 < 10, m = 16 gives 969.
    x = np.random.default_rng(1).normal(size=1000)
    tiny = allan.fit_warnings(allan.adev(x[:3], 10.0), 3)
    assert len(tiny) == 2 and tiny[0].startswith("only 1 averaging time(s) from 3 samples")
    m = np.array([1, 2, 4, 8, 16])
    assert allan.fit_warnings(allan.adev(x, 10.0, m / 10.0), 1000) == []
    (thin,) = allan.fit_warnings(allan.adev(x, 10.0, np.r_[m, 496] / 10.0), 1000)
    assert thin.startswith("1 τ value(s) rest on fewer than 10 terms (τ ≥ 49.6 s: n = 9 … 9)")
