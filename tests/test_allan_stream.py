"""The compiled one-pass stream of integer records (imulib.allan._stream_kernel) against its
readable counterparts: the NumPy phase-window path of adev_stream, the in-memory adev, and the
definitions (np.cumsum, Σ D², the lag-1 sums of the cluster sums)."""

import numpy as np
import pytest

from imulib import allan
from imulib.allan import _stream_kernel as kernel
from imulib.allan import stream
from imulib.allan.ci import NoiseIdAccumulator

LSB_MPS2 = 0.061e-3 * 9.80665  # LSM303D at ±2 g: 0.061 mg/LSB (ST datasheet)
FIELDS = ("adev", "lo", "hi", "edf")


def _record(n, seed, dtype=np.int16, offset=16_393, white=40.0, walk=0.05):
    # A static accelerometer in counts: ~1 g offset, white noise and a random walk (bias
    # drift), so that the noise identification needs its differenced levels at long τ.
    rng = np.random.default_rng(seed)
    w = offset + white * rng.standard_normal(n) + walk * np.cumsum(rng.standard_normal(n))
    info = np.iinfo(dtype)
    return np.clip(np.rint(w), info.min, info.max).astype(dtype)


def _both(source, taus, **kwargs):
    compiled = allan.adev_stream(source, 100.0, taus, **kwargs)
    stream.COMPILED_COUNTS = False
    try:
        numpy_path = allan.adev_stream(source, 100.0, taus, **kwargs)
    finally:
        stream.COMPILED_COUNTS = True
    return compiled, numpy_path


@pytest.mark.parametrize(
    ("n", "dtype", "taus", "chunk"),
    [
        (2**20 + 4321, np.int16, "octave", 2**14 + 3),  # long lags from rows read far behind
        (300_000, np.int16, "decade", 2**18),  # one chunk holds every lag's history
        (50_000, np.uint8, [0.01, 0.03, 0.07, 1.1, 30.0, 249.0], 1000),  # odd m, m ≫ chunk
        (7_000, np.int32, "octave", 16),  # the smallest chunk: every lag is a far row
    ],
)
def test_compiled_stream_equals_numpy_path(tmp_path, n, dtype, taus, chunk):
    counts = _record(n, 41, dtype, offset=120 if dtype == np.uint8 else 16_393,
                     white=20.0 if dtype == np.uint8 else 40.0)  # fmt: skip
    path = tmp_path / "counts.npy"
    np.save(path, counts)
    assert stream._compiled_counts(counts.dtype, n)
    c, p = _both(path, taus, scale=LSB_MPS2, chunk_samples=chunk, cache_samples=4 * chunk)
    np.testing.assert_array_equal(c.m, p.m)
    np.testing.assert_array_equal(c.n, p.n)
    np.testing.assert_array_equal(c.alpha, p.alpha)
    np.testing.assert_array_equal(c.alpha_measured, p.alpha_measured)
    # Both sum the same exact second differences, in different orders: 1e-12 relative.
    for f in FIELDS:
        np.testing.assert_allclose(getattr(c, f), getattr(p, f), rtol=1e-12, atol=0, err_msg=f)


def test_compiled_stream_from_memmap_equals_in_memory(tmp_path):
    counts = _record(400_000, 42)
    path = tmp_path / "counts.npy"
    np.save(path, counts)
    s = allan.adev_stream(np.load(path, mmap_mode="r"), 100.0, scale=LSB_MPS2,
                          chunk_samples=2**12)  # fmt: skip
    r = allan.adev(counts * LSB_MPS2, 100.0)
    np.testing.assert_allclose(s.adev, r.adev, rtol=1e-11, atol=0)
    np.testing.assert_array_equal(s.alpha, r.alpha)


def test_compiled_noise_sums_equal_the_cluster_sequence(tmp_path):
    # The lag-1 sums accumulated in the compiled loop against NoiseIdAccumulator fed the
    # cluster sums y_k = P[(k+1)m] − P[km] of the exact (int64) phase, in one piece.
    n, C = 200_003, 2**12 + 1
    counts = _record(n, 43)
    path = tmp_path / "counts.npy"
    np.save(path, counts)
    ms = np.array([1, 2, 3, 7, 64, 1000, 2**12, 5000])
    src = stream._NpySource(path)
    try:
        run = stream._CountsPass(src, ms, C, LSB_MPS2)
        run.run(None)
    finally:
        src.close()
    phase = np.concatenate([[0], np.cumsum(counts.astype(np.int64) - run.mu0)])
    for m in ms.tolist():
        L = n // m
        ref = NoiseIdAccumulator(L)
        ref.add((phase[m : L * m + 1 : m] - phase[: L * m : m]) * LSB_MPS2)
        got = run.accs[m]
        assert [lv.n for lv in got.levels] == [lv.n for lv in ref.levels]
        # ρ₁ ∈ [−1, 1] decides α by δ = ρ₁/(1 + ρ₁) against 1/4: agree to 1e-12.
        np.testing.assert_allclose(got.lag1_autocorrelations(), ref.lag1_autocorrelations(),
                                   rtol=0, atol=1e-12, err_msg=str(m))  # fmt: skip
        assert got.alpha() == ref.alpha()


def test_kernel_pieces_equal_their_definitions():
    rng = np.random.default_rng(44)
    counts = rng.integers(-32768, 32768, 3 * 5001).astype(np.int16)
    P = np.zeros(3 * 5002)
    carry = np.array([7, -3, 0], dtype=np.int64)
    start = carry.copy()
    P[np.arange(3) * 5002] = carry  # the carried values, as _CountsPass sets them
    kernel.build_phase(counts, np.arange(3) * 5001, P, np.arange(3) * 5002, carry, 5001, 12)
    for s in range(3):
        want = start[s] + np.concatenate(
            [[0], np.cumsum(counts[s * 5001 : (s + 1) * 5001].astype(np.int64) - 12)]
        )
        np.testing.assert_array_equal(P[s * 5002 : (s + 1) * 5002], want.astype(np.float64))
        assert carry[s] == want[-1]
    x = rng.standard_normal((3, 9999)) * 1e3
    for size in (0, 1, 3, 4, 5, 1000, 9999):
        d = (x[0, :size] - x[1, :size]) - (x[1, :size] - x[2, :size])
        got = kernel.sum_squares(x[0, :size], x[1, :size], x[2, :size], np.empty(9999))
        assert got == pytest.approx(float(np.sum(d * d)), rel=1e-13, abs=0), size


def test_integer_records_beyond_exact_float64_take_the_numpy_path(tmp_path):
    # int64 counts of full range: the phase may leave float64's exact integers; the NumPy
    # int64 path runs instead, with the same result as adev.
    counts = _record(20_000, 45, np.int64)
    assert not stream._compiled_counts(counts.dtype, counts.size)
    assert not stream._compiled_counts(np.dtype(np.float32), counts.size)
    s = allan.adev_stream(counts, 100.0, scale=LSB_MPS2, chunk_samples=4096)
    r = allan.adev(counts * LSB_MPS2, 100.0)
    np.testing.assert_allclose(s.adev, r.adev, rtol=1e-11, atol=0)
