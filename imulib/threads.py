"""Independent jobs shared among threads, none waiting while work is left.

The compiled loops (:mod:`imulib.jit`) release the GIL, so two threads run two of them on the
two cores: the axes of the Kalman fast path (:mod:`imulib.kalman.exact`) and the τ of the
Allan deviation (:mod:`imulib.allan.deviation`). :func:`share` is how both hand out the work:
the calling thread and ``threads − 1`` workers each take the next job not yet taken, so that a
thread slowed by a loaded machine takes fewer jobs instead of holding the others up. The jobs
must be independent; each job's result is then the same whichever thread runs it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

__all__ = ["share"]


def share(run: Callable, jobs: Sequence, threads: int = 2) -> list:
    """``[run(job) for job in jobs]``, on ``threads`` threads (the caller's one of them).

    Examples
    --------
    >>> share(lambda x: x * x, [1, 2, 3, 4])
    [1, 4, 9, 16]
    """
    results: list = [None] * len(jobs)
    pending = iter(range(len(jobs)))
    lock = threading.Lock()

    def drain() -> None:
        while True:
            with lock:
                j = next(pending, None)
            if j is None:
                return
            results[j] = run(jobs[j])

    workers = min(threads, len(jobs)) - 1
    if workers < 1:
        drain()
        return results
    with ThreadPoolExecutor(workers) as pool:
        others = [pool.submit(drain) for _ in range(workers)]
        drain()
        for other in others:
            other.result()
    return results
