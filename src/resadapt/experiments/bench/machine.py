"""The machine a benchmark ran on: CPU, cores, load, library versions, memory bandwidth."""

from __future__ import annotations

import os
import platform
import time

import numpy as np
from numba import get_num_threads, njit, prange


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("numpy", "numba", "mujoco", "daqp", "quadprog", "proxsuite", "qpsolvers"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


@njit(cache=True)
def _copy_share(x, y, passes):
    # indices from 0 to the length: no negative-index wrap-around, so the loops vectorize
    for p in range(passes):
        if p % 2 == 0:
            for i in range(x.shape[0]):
                y[i] = x[i]
        else:
            for i in range(x.shape[0]):
                x[i] = y[i]


@njit(parallel=True, cache=True)
def _copy_passes(x, y, passes, threads):
    """``passes`` copies, x -> y and back, each of ``threads`` on its own contiguous share."""
    n = x.shape[0]
    for t in prange(threads):
        lo, hi = t * n // threads, (t + 1) * n // threads
        _copy_share(x[lo:hi], y[lo:hi], passes)


@njit(parallel=True, cache=True)
def _touch(x):
    for t in prange(x.shape[0]):
        x[t] += 1.0


def copy_bandwidth_gb_s(n_bytes: int, repeats: int = 5, min_time_s: float = 0.02) -> float:
    """Streaming bandwidth [GB/s = 1e9 B/s]: bytes read plus written per second by repeated
    copies between two float64 arrays of ``n_bytes`` each, split over numba's threads (those
    the batched learner runs on); the best of ``repeats`` blocks of at least ``min_time_s``.

    Arrays that fit in a cache level measure that level (the batched learner's per-step
    working set is such a size); large ones (``machine``'s figure) measure main memory. One
    parallel region per block, so its start-up cost (:func:`parallel_start_us`) is not in it.
    """
    copy = _copy_passes
    n = max(1, int(n_bytes) // 8)
    x = np.random.default_rng(0).random(n)
    y = np.empty_like(x)
    threads = get_num_threads()
    copy(x, y, 2, threads)  # compile / load, and touch every page
    passes = max(2, int(min_time_s * 5e9 / max(n_bytes, 1)) // 2 * 2)  # ~min_time_s at 10 GB/s
    clock = time.perf_counter
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        copy(x, y, passes, threads)
        best = min(best, (clock() - t0) / passes)
    return 2.0 * n * 8 / best / 1e9


def parallel_start_us(repeats: int = 2000) -> float:
    """Median cost [us] of entering and leaving one parallel region of numba's threads that
    does (almost) nothing: what every call of a parallel kernel pays before any work."""
    touch = _touch
    x = np.zeros(get_num_threads())
    touch(x)
    clock = time.perf_counter
    times = np.empty(repeats)
    for i in range(repeats):
        t0 = clock()
        touch(x)
        times[i] = clock() - t0
    return float(np.median(times)) * 1e6


def machine() -> dict:
    return {
        "cpu": cpu_model(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "numba_threads": get_num_threads(),
        "load_average_start": load_average(),
        "versions": versions(),
        # main memory: 256 MB, far above any cache
        "copy_bandwidth_gb_s_256mb": round(copy_bandwidth_gb_s(256 << 20, repeats=3), 2),
    }
