"""Overlapping Allan deviation of records too long for memory, streamed from disk in chunks.

:func:`adev_stream` gives the result of :func:`imulib.allan.adev` on the whole record (to
rounding) with bounded memory; the noise identification is accumulated across blocks with
:class:`imulib.allan.ci.NoiseIdAccumulator`. Integer records (raw counts) go through one
compiled pass (:class:`_CountsPass`, loops in :mod:`._stream_kernel`); float records, and
integer ones when :data:`COMPILED_COUNTS` is False, through the NumPy phase windows
(:class:`_StreamedPhase`, :class:`_LagSums`), its readable counterpart.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from imulib.units import check_rate_hz

from ._checks import (
    averaging_factors,
    check_ci,
    check_unit,
    counts_error,
    dot,
    is_counts,
    nonfinite_error,
)
from .ci import MIN_NOISE_ID_POINTS, ONE_SIGMA, NoiseIdAccumulator
from .deviation import AllanDeviation, finish

#: Integers up to this size are exact in float64 (2**53): an integer record whose phase
#: cannot exceed it is integrated in float64, with the same numbers as in int64.
EXACT_IN_FLOAT64 = 2**53

#: Phase samples adev_stream keeps cached ahead of the current block by default (8 bytes
#: each): lags up to this long are served without computing a chunk twice.
CACHE_SAMPLES = 2**24


class _NpySource:
    """Reads ranges of a 1-D .npy file with plain file reads (no mapping, so RSS stays small)."""

    def __init__(self, path) -> None:
        self._f = open(path, "rb")  # noqa: SIM115 - closed by close()
        try:
            version = np.lib.format.read_magic(self._f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(self._f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(self._f)
            else:
                raise ValueError(f"source: unsupported .npy format version {version} in {path}")
            if len(shape) != 1:
                raise ValueError(f"source must hold a 1-D record, {path} has shape {shape}")
            if dtype.hasobject:
                raise TypeError(f"source: {path} holds Python objects, not samples")
        except BaseException:
            self._f.close()
            raise
        self.n = int(shape[0])
        self.dtype = dtype
        self._offset = self._f.tell()

    def read(self, a: int, b: int, buffer: np.ndarray | None = None) -> np.ndarray:
        """Samples a..b-1, into ``buffer`` (of this dtype, at least b - a long) if given."""
        self._f.seek(self._offset + a * self.dtype.itemsize)
        if buffer is None:
            out = np.fromfile(self._f, dtype=self.dtype, count=b - a)
            got = out.size
        else:
            out = buffer[: b - a]
            got = (self._f.readinto(out) or 0) // self.dtype.itemsize
        if got != b - a:
            raise OSError(f"source: short read ({got} of {b - a} samples at index {a})")
        return out

    def close(self) -> None:
        self._f.close()


class _ArraySource:
    """Any 1-D array-like with shape, dtype and slicing (ndarray, np.memmap, h5py, zarr...)."""

    def __init__(self, arr) -> None:
        shape = tuple(arr.shape)
        if len(shape) != 1:
            raise ValueError(f"source must be a 1-D record, got shape {shape}")
        self.n = int(shape[0])
        self.dtype = np.dtype(arr.dtype)
        if self.dtype.kind not in "biuf":
            raise TypeError(f"source must hold real numbers, got dtype {self.dtype}")
        self._arr = arr

    def read(self, a: int, b: int, buffer: np.ndarray | None = None) -> np.ndarray:
        return np.asarray(self._arr[a:b])

    def close(self) -> None:
        pass


class _StreamedPhase:
    """The centred phase P of a streamed record, served in windows from a small chunk cache.

    Pass 1 (``scan``) reads every chunk once: it checks for non-finite values and stores the
    phase at chunk boundaries, P[kC]. Any window P[a:b] is then a cumulative sum that starts
    from the boundary value of its chunk, with exactly the operations of pass 1, so windows
    far ahead of the current block (the lags m and 2m of a long τ) agree bit for bit with the
    ones next to it and cost one extra chunk read instead of a 2m-sample halo in memory.

    Centring: integer sources (counts) subtract the rounded mean count of the first chunk and
    accumulate exactly (in float64 while no phase can reach 2**53, else in int64), before one
    multiplication by ``scale``; float sources
    subtract the first chunk's mean. Both are exact for the Allan variance, which ignores a
    constant offset; the residual offset only makes P drift slowly.
    """

    def __init__(self, src, chunk: int, scale: float | None, ahead: int) -> None:
        self.src = src
        self.N = src.n
        self.C = chunk
        self.ahead = ahead
        self.integer = is_counts(src.dtype)
        self.scale = 1.0 if scale is None else float(scale)
        self.n_chunks = -(-self.N // chunk)
        self.mu0 = 0.0
        self.bounds: list = [0] if self.integer else [0.0]
        self.bounds_f = np.zeros(1)
        self.cache: dict[int, np.ndarray] = {}
        # Every chunk is computed into a buffer that is reused once the chunk leaves the
        # cache, and read through one raw buffer: no fresh pages per chunk.
        self._free: list[np.ndarray] = []
        self._raw = np.empty(chunk, dtype=src.dtype)
        # Integer phases are sums of integers; float64 holds them exactly below 2**53, and
        # the same numbers come out as with int64 (then one multiplication by scale).
        span = 0
        if self.integer:
            info = np.iinfo(src.dtype)
            span = int(info.max) - int(info.min)
        self._exact_in_float = self.integer and self.N * span < EXACT_IN_FLOAT64

    def _read(self, k: int) -> np.ndarray:
        return self.src.read(k * self.C, min((k + 1) * self.C, self.N), self._raw)

    def _buffer(self) -> np.ndarray:
        return self._free.pop() if self._free else np.empty(self.C + 1)

    def _cumulative(self, k: int, raw: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Z[j] = P[kC + j] for j = 0..n_k (the last one is the next boundary)."""
        if self.integer:
            z = np.empty(raw.size + 1, dtype=np.int64)
            z[0] = self.bounds[k]
            np.subtract(raw, self.mu0, out=z[1:], dtype=np.int64)
        else:
            z = np.empty(raw.size + 1) if out is None else out[: raw.size + 1]
            z[0] = self.bounds[k]
            np.multiply(raw, self.scale, out=z[1:], dtype=np.float64)
            z[1:] -= self.mu0
        np.cumsum(z, out=z)
        return z

    def scan(self, tick: Callable[[], None]) -> None:
        first = self._read(0)
        if self.integer:
            self.mu0 = int(np.rint(first.astype(np.float64).mean()))
        else:
            vals = first.astype(np.float64) * self.scale
            ok = np.isfinite(vals)
            self.mu0 = float(vals[ok].mean()) if ok.any() else 0.0
        bad_count, bad_first = 0, -1
        work = None if self.integer else self._buffer()
        for k in range(self.n_chunks):
            raw = self._read(k)
            if self.integer:
                # The boundary is the chunk's exact sum: no cumulative sum is needed for it.
                total = int(raw.sum(dtype=np.int64)) - self.mu0 * raw.size
                self.bounds.append(self.bounds[k] + total)
            elif bad_count == 0:
                self.bounds.append(float(self._cumulative(k, raw, work)[-1]))
            if not self.integer and (bad_count or not math.isfinite(self.bounds[-1])):
                bad = np.flatnonzero(~np.isfinite(raw))
                if bad.size:
                    if bad_first < 0:
                        bad_first = k * self.C + int(bad[0])
                    bad_count += bad.size
                elif bad_count == 0:
                    raise ValueError(
                        f"source: the running sum overflowed at chunk {k} (samples near "
                        "the float64 limit?); rescale the record"
                    )
            tick()
        if work is not None:
            self._free.append(work)
        if bad_count:
            raise nonfinite_error("source", bad_count, bad_first, self.N)
        if self.integer:
            self.bounds_f = np.array(self.bounds, dtype=np.float64) * self.scale
        else:
            self.bounds_f = np.array(self.bounds, dtype=np.float64)

    def chunk(self, k: int) -> np.ndarray:
        got = self.cache.get(k)
        if got is None:
            raw = self._read(k)
            buf = self._buffer()
            if self._exact_in_float:
                got = buf[: raw.size]
                got[0] = self.bounds[k]
                np.subtract(raw[:-1], self.mu0, out=got[1:], dtype=np.float64)
                np.cumsum(got, out=got)
                got *= self.scale
            elif self.integer:
                got = buf[: raw.size]
                np.multiply(self._cumulative(k, raw)[:-1], self.scale, out=got)
            else:
                got = self._cumulative(k, raw, buf)[:-1]
            self.cache[k] = got
        return got

    def chunks_of(self, a: int, b: int) -> set[int]:
        """Chunk indices holding P[a:b] (index N itself is a boundary value, no chunk)."""
        b = min(b, self.N)
        if b <= a:
            return set()
        return set(range(a // self.C, (b - 1) // self.C + 1))

    def retain(self, keep: set[int], block: int) -> None:
        # Chunks just ahead of the block stay cached until the block reaches them, so each
        # lag of up to `ahead` chunks is served without computing a chunk twice.
        keep = keep | set(range(block, min(block + self.ahead + 1, self.n_chunks)))
        for k in [k for k in self.cache if k not in keep]:
            self._free.append(self.cache.pop(k).base)

    def window(self, a: int, b: int, out: np.ndarray | None = None) -> np.ndarray:
        """P[a:b] for 0 ≤ a < b ≤ N + 1 (a view of the cache, or joined into ``out``)."""
        parts = []
        j = a
        while j < b:
            if j == self.N:
                parts.append(self.bounds_f[-1:])
                break
            k = j // self.C
            arr = self.chunk(k)
            lo = j - k * self.C
            hi = min(b - k * self.C, arr.size)
            parts.append(arr[lo:hi])
            j = k * self.C + hi
        if len(parts) == 1:
            return parts[0]
        return np.concatenate(parts, out=None if out is None else out[: b - a])


def adev_stream(
    source,
    rate_hz: float,
    taus="octave",
    *,
    scale: float | None = None,
    unit: str = "",
    chunk_samples: int = 2**18,
    cache_samples: int = CACHE_SAMPLES,
    ci: str = "greenhall",
    confidence: float = ONE_SIGMA,
    allow_counts: bool = False,
    progress: Callable[[float], object] | None = None,
) -> AllanDeviation:
    """Overlapping Allan deviation of a record too long for memory, streamed in chunks.

    Gives the same result as ``adev(np.load(path) * scale, rate_hz, taus)`` (to rounding,
    ~1e-12 relative) with bounded memory: a month at 100 Hz (2.6e8 int16 samples, octave τ
    up to 7.8 days) takes 11-12 s of CPU, at most 3.8 s of it in one thread, with 252 MB
    peak RSS (the NumPy path below: 26.6 s of CPU, 252 MB; measured on a 2-core machine
    shared with four other CPU-bound jobs, where the wall times were 22-24 s and 49 s).

    Integer sources (counts whose phase is exact in float64) take one compiled pass
    (:mod:`imulib.allan._stream_kernel`, numba): blocks of C samples are read once, and
    again at the distinct lags m and 2m beyond 8 C behind them; each of those streams' phase
    is built once per sample, exactly, continued from the previous block, and every τ's sum
    of squared second differences and lag-1 noise-identification sums are accumulated from
    it while it is in the CPU cache. The τ are shared between two threads; the main thread
    reads and builds the next block meanwhile.

    Other sources (float samples) take two NumPy passes, the readable counterpart of the
    compiled one. The first checks the samples and stores the phase P at chunk boundaries.
    The second walks the record in blocks of C samples; for each τ = m/rate_hz the terms
    whose first index falls in the block need P on [i0, i0 + C + 2m). Short lags (2m ≤ C)
    come from one window with a halo of at most C samples; long lags from windows m and 2m
    ahead, rebuilt from the boundary phase (chunks up to 2**24 samples ahead stay cached, so
    only the few longest lags re-read the source). The per-τ sums of squares and the running
    sums of the lag-1 noise identification are accumulated across blocks; the τ of a block
    are shared between two threads, while the main thread builds the next block's chunks.

    The same blockwise structure maps onto dask.array without change: ``P = da.cumsum(x -
    mu0)`` is a blockwise cumulative sum with a carried offset, and each τ is
    ``((P[2m:] - 2 * P[m:-m] + P[:-2m]) ** 2).sum()``, whose slices dask serves with halos of
    2m samples (``map_overlap`` depth 2m); dask is not imported here.

    Parameters
    ----------
    source : str, os.PathLike or 1-D array-like
        A path to a 1-D ``.npy`` file (read with plain file reads, so mapped pages do not count
        against the process), or any 1-D object with ``shape``, ``dtype`` and slicing
        (``np.memmap``, ``np.ndarray``, h5py/zarr datasets). Raw int16 counts are typical.
    rate_hz : float
        Sample rate in Hz (> 0).
    taus : {"octave", "decade"} or array_like of float
        As for :func:`adev`. "all" is refused: it is O(N²) work on a record this long.
    scale : float, optional
        Multiplies every sample, e.g. the sensitivity in (m/s²)/LSB for counts. Required for
        integer sources unless ``allow_counts`` or ``unit="counts"``.
    unit : str, optional
        Unit of the scaled samples ("m/s^2", "rad/s", ...).
    chunk_samples : int, optional
        Samples per chunk C (default 2**18, whose 2 MB float64 windows stay in a CPU cache).
        Integer sources: memory is a phase window of 20 C samples and two buffers of one
        C-sample row per distinct lag beyond 8 C (67 MB for a month at octave τ; 252 MB peak
        RSS with Python, NumPy, SciPy and numba). Float sources: about 2**24 cached phase
        samples (128 MB) plus a few chunks.
    cache_samples : int, optional
        Float sources: phase samples kept cached ahead of the current block (default 2**24,
        8 bytes each): lags up to this long are served without computing a chunk twice; a
        smaller cache trades memory for re-reading the source at the longest τ. Integer
        sources keep no cache (their phase is rebuilt from the counts, once per lag row).
        The result does not depend on it.
    ci, confidence : optional
        As for :func:`adev`.
    allow_counts : bool, optional
        Accept an integer source without ``scale`` (analysed as counts).
    progress : callable, optional
        Called as ``progress(fraction)`` with 0 < fraction ≤ 1 after each chunk of each pass
        (one pass for integer sources; e.g. to drive a progress bar).

    Returns
    -------
    AllanDeviation
        As from :func:`adev`.

    Raises
    ------
    ValueError
        Non-finite samples (count and first index), ``taus="all"``, unsupported τ, bad
        ``chunk_samples``, or as for :func:`adev`.
    TypeError
        Integer source without ``scale``/``allow_counts``, or an unreadable source.

    References
    ----------
    NIST SP 1065 eq. 11; see :func:`adev`.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from imulib import allan
    >>> counts = np.random.default_rng(1).integers(-300, 300, 50_000).astype(np.int16)
    >>> path = os.path.join(tempfile.mkdtemp(), "static.npy")
    >>> np.save(path, counts)
    >>> s = allan.adev_stream(path, 100.0, scale=0.061e-3 * 9.80665, unit="m/s^2",
    ...                       chunk_samples=8192)
    >>> r = allan.adev(counts * (0.061e-3 * 9.80665), 100.0, unit="m/s^2")
    >>> bool(np.allclose(s.adev, r.adev, rtol=1e-10, atol=0))
    True
    """
    rate = check_rate_hz(rate_hz)
    unit = check_unit(unit)
    ci, confidence = check_ci(ci, confidence)
    if isinstance(taus, str) and taus.lower() == "all":
        raise ValueError(
            "adev_stream: taus='all' is O(N²) on a long record; use 'octave', "
            "'decade' or an array of τ in s"
        )
    if isinstance(chunk_samples, bool) or not isinstance(chunk_samples, int | np.integer):
        raise TypeError(f"chunk_samples must be an integer, got {chunk_samples!r}")
    C = int(chunk_samples)
    if C < 16:
        raise ValueError(f"chunk_samples must be at least 16, got {C}")
    if isinstance(cache_samples, bool) or not isinstance(cache_samples, int | np.integer):
        raise TypeError(f"cache_samples must be an integer, got {cache_samples!r}")
    if cache_samples < 0:
        raise ValueError(f"cache_samples must be ≥ 0, got {cache_samples}")
    if scale is not None:
        scale = float(scale)
        if not math.isfinite(scale) or scale == 0.0:
            raise ValueError(f"scale must be a finite non-zero factor, got {scale!r}")
    if progress is not None and not callable(progress):
        raise TypeError("progress must be a callable taking the fraction done")

    if isinstance(source, str | os.PathLike):
        src = _NpySource(source)
    elif hasattr(source, "shape") and hasattr(source, "dtype"):
        src = _ArraySource(source)
    else:
        raise TypeError(
            f"source must be a path to a .npy file or a 1-D array-like, got {type(source).__name__}"
        )
    try:
        if src.dtype.kind not in "biuf":
            raise TypeError(f"source must hold real numbers, got dtype {src.dtype}")
        if is_counts(src.dtype) and scale is None and not (allow_counts or unit == "counts"):
            raise counts_error("source", src.dtype, " by passing scale=")
        N = src.n
        ms = averaging_factors(taus, rate, N, overlapping=True)
        if _compiled_counts(src.dtype, N):
            sums = _CountsPass(src, ms, C, 1.0 if scale is None else scale).run(progress)
        else:
            sums = _numpy_passes(src, ms, C, scale, cache_samples, progress)
        return finish(
            m=ms,
            sumsq=sums[0],
            ids=sums[1],
            n_samples=N,
            rate_hz=rate,
            unit=unit,
            ci=ci,
            confidence=confidence,
            overlapping=True,
        )
    finally:
        src.close()


def _numpy_passes(src, ms, C, scale, cache_samples, progress) -> tuple[np.ndarray, list]:
    """The NumPy path: every τ's sum of squares and noise type in two passes over ``src``."""
    phase = _StreamedPhase(src, C, scale, ahead=max(1, int(cache_samples) // C))
    n_blocks = src.n // C + 1
    work_total = phase.n_chunks + n_blocks
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(min(done[0] / work_total, 1.0))

    phase.scan(tick)
    return _stream_pass(phase, ms, n_blocks, tick)


def _stream_pass(phase, ms, n_blocks, tick) -> tuple[np.ndarray, list]:
    """The second pass: every τ's sum of squared second differences and noise type, a block
    of ``phase.C`` samples at a time (:class:`_LagSums`)."""
    lags = _LagSums(phase, ms)
    # The τ of one block are independent: two threads (NumPy releases the GIL in its loops)
    # nearly halve the wall time. Each τ's block sums are still added in block order, so the
    # result does not depend on scheduling.
    workers = max(1, min(2, os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for blk in range(n_blocks):
            jobs = lags.submit_block(pool, blk)
            if blk + 1 < n_blocks:
                # While the threads work on this block, build the chunks the next one reads
                # (the cache only grows here: this block's chunks stay until it is done).
                for k in sorted(lags.needed(blk + 1)):
                    phase.chunk(k)
            for m, job in jobs:
                lags.sumsq[m] += job.result()
            tick()
    for m in lags.large:
        pm = np.concatenate(lags.multiples[m])
        lags.accs[m].add(np.diff(pm)[: phase.N // m])
    return np.array([lags.sumsq[int(m)] for m in ms]), [lags.accs[int(m)].alpha() for m in ms]


class _LagSums:
    """Per τ (averaging factor m): the running sum of squared second differences of the
    cluster sums, and the noise-identification accumulator.

    A short lag (2m within a chunk) is computed from the block's own window; a long lag from
    three windows m apart (the block's and the two ahead), whose values at multiples of m are
    also kept for its noise identification (few: N / m of them).
    """

    def __init__(self, phase, ms):
        self.phase, self.N, self.C = phase, phase.N, phase.C
        self.small = [int(m) for m in ms if 2 * m <= self.C]
        self.large = [int(m) for m in ms if 2 * m > self.C]
        self.H = 2 * max(self.small) if self.small else 0
        self.sumsq = dict.fromkeys(ms.tolist(), 0.0)
        self.accs = {int(m): NoiseIdAccumulator(self.N // int(m)) for m in ms}
        self.multiples = {m: [] for m in self.large}  # P at multiples of m (long τ)
        # Work arrays of each thread, reused from block to block (no fresh pages per τ, block).
        self._local = threading.local()
        self._joined = np.empty(self.C + self.H + 1)  # a window spanning two chunks (reused)

    def _work(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        local = self._local
        if getattr(local, "size", 0) < size:
            local.size, local.arrays = size, (np.empty(size), np.empty(size))
        return local.arrays

    def _window_end(self, i0: int) -> int:
        return max(min(i0 + self.C + self.H, self.N + 1), i0 + 1)

    def needed(self, blk: int) -> set[int]:
        """The chunks block ``blk`` reads: its window, and the long lags' windows ahead."""
        i0, N, phase = blk * self.C, self.N, self.phase
        keep = phase.chunks_of(i0, self._window_end(i0))
        for m in self.large:
            i1 = min(i0 + self.C, N + 1 - 2 * m)
            if i1 > i0:
                keep |= phase.chunks_of(i0 + m, i1 + m) | phase.chunks_of(i0 + 2 * m, i1 + 2 * m)
        return keep

    def submit_block(self, pool, blk: int) -> list:
        """Queue every τ's work on block ``blk``: ``[(m, future of its sum of squares)]``."""
        i0, C, N, phase = blk * self.C, self.C, self.N, self.phase
        phase.retain(self.needed(blk), blk)
        W = phase.window(i0, self._window_end(i0), out=self._joined)
        jobs = [(m, pool.submit(self._small, m, W, i0)) for m in self.small]
        for m in self.large:
            i1 = min(i0 + C, N + 1 - 2 * m)
            if i1 > i0:
                # Windows come from the (single-threaded) cache before the job is queued.
                B = phase.window(i0 + m, i1 + m)
                Cw = phase.window(i0 + 2 * m, i1 + 2 * m)
                jobs.append((m, pool.submit(self._large, W[: i1 - i0], B, Cw)))
            first = -(-i0 // m) * m
            stop = min(i0 + C, N + 1)
            if first < stop:
                self.multiples[m].append(W[first - i0 : stop - i0 : m].copy())
        return jobs

    def _small(self, m: int, W: np.ndarray, i0: int) -> float:
        C, N, acc = self.C, self.N, self.accs[m]
        e = min(i0 + C + m, N + 1 - m)  # end of the cluster-sum indices this block needs
        if e <= i0:
            return 0.0
        d_work, v_work = self._work(C + C // 2 + 1)
        D = np.subtract(W[m : e - i0 + m], W[: e - i0], out=d_work[: e - i0])
        i1 = min(i0 + C, N + 1 - 2 * m)
        out = 0.0
        if i1 > i0:
            v = np.subtract(D[m : m + i1 - i0], D[: i1 - i0], out=v_work[: i1 - i0])
            out = dot(v, v)
        first = -(-i0 // m) * m
        stop = min(i0 + C, N - m + 1)
        if first < stop and acc.length >= MIN_NOISE_ID_POINTS:
            acc.add(D[first - i0 : stop - i0 : m])
        return out

    def _large(self, A: np.ndarray, B: np.ndarray, Cw: np.ndarray) -> float:
        v = np.subtract(Cw, B, out=self._work(self.C + self.C // 2 + 1)[1][: B.size])
        v -= B
        v += A
        return dot(v, v)


#: Integer records go through the compiled one-pass loop of :mod:`._stream_kernel`; False
#: sends them through the phase-window implementation above (its readable counterpart).
COMPILED_COUNTS = True


def _compiled_counts(dtype: np.dtype, n: int) -> bool:
    """Whether a record of ``n`` samples of ``dtype`` goes through the compiled loop: integer
    counts whose phase, and so every second difference of it, is exact in float64."""
    if not COMPILED_COUNTS or dtype.kind not in "iu":
        return False
    info = np.iinfo(dtype)
    return n * (int(info.max) - int(info.min)) < EXACT_IN_FLOAT64


#: History of the compiled pass's phase window, in chunks: lags m and 2m up to this long are
#: served from it, longer ones from phase rows rebuilt from the counts read there again.
HISTORY_CHUNKS = 8


class _CountsPass:
    """One pass over an integer record: every τ's sum of squares and noise-identification
    sums from the compiled loops of :mod:`._stream_kernel`, a block of C samples at a time.

    The phase lives in a window that holds P[g] at ``g - g0`` for the last H = 8 C samples
    before the block and the block itself (appended block after block; the last H + 1 values
    move to the front when the next block would not fit, never over what the τ threads still
    read). It serves every lag m and 2m up to H; each longer distinct lag has a phase row
    with the phase that far behind the block, built from the counts read there again (for
    octave τ on a month, 6 rows serve the 6 longest τ). Before the record the centred counts
    are zero (raw: mu0, the rounded mean of the first chunk). The main thread reads the next
    block and builds its phase (its rows in the other of two row buffers) while two threads
    run the τ, split in two groups of about equal work, on the current one.
    """

    def __init__(self, src, ms: np.ndarray, C: int, scale: float) -> None:
        self.src, self.N, self.C, self.scale = src, src.n, C, scale
        self.ms = ms.astype(np.int64)
        first = src.read(0, min(C, self.N))
        self.mu0 = int(np.rint(first.astype(np.float64).mean()))
        self.H = HISTORY_CHUNKS * C
        self.far = sorted({int(o) for m in self.ms for o in (m, 2 * m) if o > self.H})
        k = len(self.far)
        self.raw = np.empty((1 + k) * C, dtype=src.dtype)
        self.raw_start = np.arange(1 + k, dtype=np.int64) * C
        self.window = np.zeros(2 * self.H + 4 * C + 1)
        self.g0 = -self.H  # P[g] = 0 for g ≤ 0
        self.rows = [np.zeros(k * (C + 1)) for _ in range(2)]
        self.row_start = np.arange(k, dtype=np.int64) * (C + 1)
        self.carry = np.zeros(1, dtype=np.int64)  # P[j0] of the window, then of each row
        self.carry_rows = np.zeros(k, dtype=np.int64)
        # The τ in two groups of about equal work: every sample, plus the noise
        # identification at every m-th one (about 6 samples' worth).
        cost = self.N + 6.0 * self.N / self.ms
        groups: list[list[int]] = [[], []]
        for q in np.argsort(-cost, kind="stable"):
            load = [sum(cost[i] for i in g) for g in groups]
            groups[int(np.argmin(load))].append(int(q))
        self.groups = [np.array(sorted(g), dtype=np.int64) for g in groups if g]
        self.accs: dict[int, NoiseIdAccumulator] = {}  # per m, once run

    def _row(self, o: int) -> int:
        """Start of the phase row of lag ``o`` in a row buffer, or −1: from the window."""
        return -1 if o <= self.H else int(self.row_start[self.far.index(o)])

    def _next(self, kernel, blk: int) -> tuple[int, int]:
        """Read block ``blk`` and build its phase: its sample count and where P[j0 + 1] is."""
        C, N, H = self.C, self.N, self.H
        j0 = blk * C
        n = min(C, N - j0)
        self._read(j0, j0 + n, self.raw[:n])
        for r, o in enumerate(self.far, start=1):
            a, row = j0 - o, self.raw[r * C : r * C + n]
            pad = min(max(0, -a), n)
            row[:pad] = self.mu0
            if pad < n:
                self._read(a + pad, a + n, row[pad:])
        if j0 + n + 1 - self.g0 > self.window.size:
            a = j0 - H - self.g0
            self.window[: H + 1] = self.window[a : a + H + 1]
            self.g0 = j0 - H
        start = np.array([j0 - self.g0], dtype=np.int64)
        kernel.build_phase(self.raw, self.raw_start[:1], self.window, start, self.carry, n,
                           self.mu0)  # fmt: skip
        rows = self.rows[blk % 2]
        rows[self.row_start] = self.carry_rows  # P[j0 − o], carried
        kernel.build_phase(self.raw, self.raw_start[1:], rows, self.row_start, self.carry_rows,
                           n, self.mu0)  # fmt: skip
        return n, j0 + 1 - self.g0

    def _read(self, a: int, b: int, out: np.ndarray) -> None:
        got = self.src.read(a, b, out)
        if not np.shares_memory(got, out):
            out[...] = got

    def run(self, progress) -> tuple[np.ndarray, list]:
        from . import _stream_kernel as kernel

        N, C = self.N, self.C
        n_blocks = -(-N // C)
        parts = []
        for g in self.groups:
            ms = self.ms[g]
            row1 = np.array([self._row(int(m)) for m in ms], dtype=np.int64)
            row2 = np.array([self._row(int(2 * m)) for m in ms], dtype=np.int64)
            state = np.zeros((ms.size, kernel.N_STATE))
            parts.append((ms, row1, row2, state, np.empty(C)))
        n, b0 = self._next(kernel, 0)
        with ThreadPoolExecutor(max_workers=len(parts)) as pool:
            for blk in range(n_blocks):
                rows, j0 = self.rows[blk % 2], blk * C
                jobs = [
                    pool.submit(kernel.lag_block, self.window, b0, rows, ms, row1, row2, n, j0, N,
                                state, work)
                    for ms, row1, row2, state, work in parts
                ]  # fmt: skip
                if blk + 1 < n_blocks:
                    n_next, b0 = self._next(kernel, blk + 1)
                for job in jobs:
                    job.result()
                n = n_next if blk + 1 < n_blocks else 0
                if progress is not None:
                    progress((blk + 1) / n_blocks)
        return self._results(parts, kernel.STATE)

    def _results(self, parts, fields) -> tuple[np.ndarray, list]:
        sumsq, ids = {}, {}
        scale = self.scale
        for ms, _, _, state, _ in parts:
            for m, row in zip(ms.tolist(), state, strict=True):
                v = dict(zip(fields, row.tolist(), strict=True))
                sumsq[m] = v["sumsq"] * scale * scale
                L = self.N // m
                acc = NoiseIdAccumulator(L)
                # Level sums in counts, scaled; n and the plain sums of the differenced
                # levels follow from the count and the first/last values (telescoping).
                levels = (
                    (L, v["s0"], v["q0"], v["lag0"], v["st0"], v["first0"], v["last0"]),
                    (L - 1, v["last0"] - v["first0"], v["q1"], v["lag1"], 0.0, v["first1"],
                     v["last1"]),
                    (L - 2, v["last1"] - v["first1"], v["q2"], v["lag2"], 0.0, v["first2"],
                     v["last2"]),
                )  # fmt: skip
                for level, (n, s, s2, lag, st, first, last) in zip(acc.levels, levels, strict=True):
                    level.n = max(n, 0)
                    level.s, level.st = s * scale, st * scale
                    level.first, level.last = first * scale, last * scale
                    level.s2, level.lag = s2 * scale * scale, lag * scale * scale
                self.accs[m] = acc
                ids[m] = acc.alpha()
        ms = self.ms.tolist()
        return np.array([sumsq[m] for m in ms]), [ids[m] for m in ms]
