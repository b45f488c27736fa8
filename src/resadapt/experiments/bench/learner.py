"""Learner figures: incremental window ridge vs a from-scratch numpy refit, the batched
learner and the memory traffic that bounds it, and the long soak.

Every figure is a median over ``repeats`` interleaved timing blocks, and every ratio compares
two figures measured in this process, so a busy machine slows both sides alike.

- ``update_us``: one ``learn_one`` plus reading ``weight`` and ``bias`` (copies), d = m = 6.
- ``refit_us``: the same step done from scratch: write the sample into the window arrays,
  stack [U 1], form the normal equations and ``np.linalg.solve`` them.
- ``*_k1000``: the same at k = 1000 (the update must not grow with k).
- :func:`windows_update_us`: the same figure for the windows a robot's residual holds (each of
  its shape and window length, summed): the denominator of that robot's in-loop learner
  target.
- ``biped_*``: d = m = 4, k = 100.
- ``batched_per_robot_us``: one ``BatchedSlidingWindowRidge.learn`` over N = 1000 robots
  (numba threads on), divided by N; ``batched_speedup`` = ``update_us`` / that;
  ``batched_serial_*``: the same in one thread (``parallel=False``; steadier on a busy machine,
  where the threads wait for each other); ``batched_thread_scaling``: serial over parallel
  per-robot time.
- ``batched_memory``: the bytes one robot-step must move (:func:`batched_traffic`), the copy
  bandwidth of the machine on a working set of the same size, the minimum per-robot time
  they allow, and the measured time over that minimum.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import get_num_threads, njit, prange

from resadapt.experiments.bench.machine import copy_bandwidth_gb_s, parallel_start_us
from resadapt.learning import BatchedSlidingWindowRidge, SlidingWindowRidge
from resadapt.learning.window import REBUILD_WINDOWS

BATCH_ROBOTS = 1000


def _samples(rng, n, m, d):
    u = rng.normal(0.0, 1.0, (n, m))
    w = rng.normal(0.0, 1.0, (d, m))
    y = u @ w.T + 0.3 + 0.05 * rng.normal(0.0, 1.0, (n, d))
    return np.ascontiguousarray(u), np.ascontiguousarray(y)


class _Refit:
    """From-scratch numpy ridge on the window, the baseline the incremental learner must beat."""

    def __init__(self, m, d, k, ridge=1e-3):
        self.m, self.k = m, k
        self.u = np.zeros((k, m))
        self.y = np.zeros((k, d))
        self.z = np.ones((k, m + 1))
        self.reg = np.diag(np.r_[np.full(m, ridge), 0.0])
        self.head = 0

    def step(self, u, y):
        self.u[self.head] = u
        self.y[self.head] = y
        self.head = (self.head + 1) % self.k
        self.z[:, :self.m] = self.u
        theta = np.linalg.solve(self.z.T @ self.z + self.reg, self.z.T @ self.y)
        return theta[:self.m].T, theta[self.m]


def _time_updates(learner, u, y, steps):
    n = u.shape[0]
    learn = learner.learn_one
    t0 = time.perf_counter()
    for t in range(steps):
        learn(u[t % n], y[t % n])
        _ = learner.weight, learner.bias
    return (time.perf_counter() - t0) / steps


def _time_refits(refit, u, y, steps):
    n = u.shape[0]
    t0 = time.perf_counter()
    for t in range(steps):
        refit.step(u[t % n], y[t % n])
    return (time.perf_counter() - t0) / steps


def _pair(m, d, k, repeats, steps, rng):
    """Median update and refit time [s] for one size, timed in interleaved blocks."""
    u, y = _samples(rng, 4096, m, d)
    learner = SlidingWindowRidge(m, d, window=k)
    refit = _Refit(m, d, k)
    for t in range(k + 10):  # full window: every timed step removes, adds and solves
        learner.learn_one(u[t], y[t])
        refit.step(u[t], y[t])
    upd, ref = [], []
    for _ in range(repeats):
        upd.append(_time_updates(learner, u, y, steps))
        ref.append(_time_refits(refit, u, y, max(steps // 10, 20)))
    return float(np.median(upd)), float(np.median(ref))


def residual_windows(residual) -> list:
    """The sliding windows a residual learns with, in order: a ``ResidualStep``'s window, or
    those of the steps a split residual is built from (its ``steps``, or its attributes that
    are steps); empty for learners without a window (RLS)."""
    from resadapt.learning.step import ResidualStep

    if isinstance(residual, ResidualStep):
        window = residual._window  # also inside a label-clipping wrapper
        return [] if window is None else [window]
    parts = getattr(residual, "steps", None)
    if parts is None:
        parts = [v for v in vars(residual).values() if isinstance(v, ResidualStep)]
    return [w for part in parts for w in residual_windows(part)]


def windows_update_us(windows, repeats: int = 7, steps: int = 3000, seed: int = 0) -> dict:
    """The kernel cost of these windows' learning in one control step: for each, the figure
    ``update_us`` is (one ``learn_one`` plus reading ``weight`` and ``bias``, window full),
    timed on a fresh learner of its shape, window length, ridge and warm-up (the numbers it
    learns do not change the work); ``update_us`` is their sum."""
    rng = np.random.default_rng(seed)
    rows, total = [], 0.0
    for w in windows:
        m, d, k = int(w.n_inputs), int(w.n_outputs), int(w.window)
        u, y = _samples(rng, 4096, m, d)
        learner = SlidingWindowRidge(m, d, window=k, ridge=w.ridge,
                                     regularize_bias=w.regularize_bias,
                                     min_samples=w.min_samples)
        for t in range(k + 10):
            learner.learn_one(u[t % 4096], y[t % 4096])
        us = float(np.median([_time_updates(learner, u, y, steps)
                              for _ in range(repeats)])) * 1e6
        total += us
        rows.append({"n_inputs": m, "n_outputs": d, "window": k, "update_us": round(us, 3)})
    return {"update_us": round(total, 3), "windows": rows}


def _batched(n_robots, m, d, k, repeats, steps, rng, parallel=True):
    u = rng.normal(0.0, 1.0, (64, n_robots, m))
    y = rng.normal(0.0, 1.0, (64, n_robots, d))
    learner = BatchedSlidingWindowRidge(n_robots, m, d, window=k, parallel=parallel)
    for t in range(k + 10):
        learner.learn(u[t % 64], y[t % 64])
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for t in range(steps):
            learner.learn(u[t % 64], y[t % 64])
            _ = learner.parameter_views()  # published in place: reading them is free
        times.append((time.perf_counter() - t0) / steps / n_robots)
    return float(np.median(times))


def batched_traffic(m: int, d: int, k: int) -> dict:
    """Bytes one robot-step of the batched kernel reads plus writes, counted from its layout.

    ``state_bytes``: every per-robot state array read and written once (the ring buffers:
    the one slot the step replaces, plus the whole ring read at a rebuild every
    ``REBUILD_WINDOWS`` windows, amortized), plus the sample and label read: what must reach
    the kernel and leave it, the minimum. ``with_work_bytes`` adds the per-robot workspace
    read and written once (the kernel processes robots in chunks sized so that it can stay
    in cache).
    """
    from resadapt.learning._kernels_batched import per_robot_values

    state, work = per_robot_values(m, d)
    rebuild = k * (m + d) / (REBUILD_WINDOWS * k)  # ring read once per rebuild, amortized
    inputs = m + d
    state_bytes = 8 * (2 * state + rebuild + inputs)
    return {"state_bytes": round(state_bytes, 1),
            "with_work_bytes": round(state_bytes + 16 * work, 1)}


def batched_memory_bound(per_robot_us: float, update_us: float, m: int = 6, d: int = 6,
                         k: int = 100, n_robots: int = BATCH_ROBOTS) -> dict:
    """The least per-robot time a batched step can take on this machine, measured now:
    moving the bytes of :func:`batched_traffic` at the copy bandwidth of a working set of the
    same size, in numba's threads, plus one start of the parallel region shared by the
    ``n_robots``. ``measured_over_min`` = ``per_robot_us`` over that (1: at the bound).
    ``compute`` is the other bound (:func:`batched_compute_bound`); ``bound`` names the
    higher of the two and ``measured_over_bound`` is the measured time over it."""
    traffic = batched_traffic(m, d, k)
    moved = traffic["state_bytes"] * n_robots  # per step, all robots
    bandwidth = copy_bandwidth_gb_s(int(moved // 2))  # a copy moves twice its size
    start_us = parallel_start_us()
    bound_us = traffic["state_bytes"] / (bandwidth * 1e9) * 1e6 + start_us / n_robots
    compute = batched_compute_bound(per_robot_us, m, d, n_robots, start_us)
    higher = max(bound_us, compute["min_per_robot_us"])
    return {
        **traffic,
        "copy_bandwidth_gb_s": round(bandwidth, 2),
        "parallel_start_us": round(start_us, 2),
        "min_per_robot_us": round(bound_us, 4),
        "measured_over_min": round(per_robot_us / bound_us, 2),
        # the largest batched_speedup that bound allows
        "max_speedup": round(update_us / bound_us, 1),
        "compute": compute,
        "bound": "memory" if bound_us >= compute["min_per_robot_us"] else "compute",
        "measured_over_bound": round(per_robot_us / higher, 2),
    }


# ---- the compute bound: the kernel's arithmetic at the machine's measured rates -------------

@njit(cache=True, error_model="numpy")
def _mul_add_share(x, reps):
    # 8 dependent multiply-add pairs per element, elements independent: the loop over
    # elements vectorizes and keeps every adder and multiplier busy (no FMA contraction, like
    # the learner's kernels); the values stay near 0.1, far from denormals
    for _ in range(reps):
        for i in range(x.shape[0]):
            v = x[i]
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            v = v * 0.9999999 + 1e-8
            x[i] = v


@njit(cache=True, error_model="numpy")
def _divide_share(x, reps):
    for _ in range(reps):  # one division (and an add) per element; v stays near 0.62
        for i in range(x.shape[0]):
            x[i] = 1.0 / (x[i] + 1.0)


@njit(cache=True, error_model="numpy")
def _sqrt_share(x, reps):
    for _ in range(reps):  # one square root (and an add) per element; v stays near 1.62
        for i in range(x.shape[0]):
            x[i] = np.sqrt(x[i] + 1.0)


@njit(parallel=True, cache=True, error_model="numpy")
def _rate_passes(x, reps, threads, which):
    n = x.shape[0]
    for t in prange(threads):
        share = x[t * n // threads:(t + 1) * n // threads]
        if which == 0:
            _mul_add_share(share, reps)
        elif which == 1:
            _divide_share(share, reps)
        else:
            _sqrt_share(share, reps)


def arithmetic_rates(repeats: int = 5, min_time_s: float = 0.02) -> dict:
    """The machine's rates [operations per second, all of numba's threads] for the learner's
    kinds of arithmetic on vectorized float64 code held in the level-1 cache: adds and
    multiplies (as separate instructions, no FMA), divisions, square roots. Best of
    ``repeats`` blocks; one parallel region per block."""
    threads = get_num_threads()
    x = np.full(256 * threads, 0.1)  # 2 KB a thread
    per_rep = {0: 16.0, 1: 1.0, 2: 1.0}  # counted operations per element and pass
    out = {}
    for which, name in ((0, "add_mul_per_s"), (1, "div_per_s"), (2, "sqrt_per_s")):
        _rate_passes(x, 2, threads, which)  # compile / load
        reps = 64
        while True:  # passes for a block of about min_time_s
            t0 = time.perf_counter()
            _rate_passes(x, reps, threads, which)
            if time.perf_counter() - t0 >= min_time_s or reps >= 1 << 24:
                break
            reps *= 4
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            _rate_passes(x, reps, threads, which)
            best = min(best, time.perf_counter() - t0)
        out[name] = per_rep[which] * x.shape[0] * reps / best
        x[:] = 0.1
    return out


def batched_compute_bound(per_robot_us: float, m: int = 6, d: int = 6,
                          n_robots: int = BATCH_ROBOTS, start_us: float | None = None) -> dict:
    """The least per-robot time the batched step's arithmetic allows on this machine: its
    operations per robot-step (``_kernels_batched.step_operations``: counted in the
    generated source of a steady step) at the rates :func:`arithmetic_rates` measures now,
    the adds and multiplies and the divider (divisions and square roots) each alone, the
    slower of the two, plus one parallel start shared by the ``n_robots``.
    ``measured_over_min`` = ``per_robot_us`` over that; ``flop_share`` = the fraction of the
    machine's add/multiply rate the measured step reaches."""
    from resadapt.learning._kernels_batched import step_operations

    ops = step_operations(m, d)
    rates = arithmetic_rates()
    start_us = parallel_start_us() if start_us is None else start_us
    arith_us = ops["add_mul"] / rates["add_mul_per_s"] * 1e6
    divider_us = (ops["div"] / rates["div_per_s"] + ops["sqrt"] / rates["sqrt_per_s"]) * 1e6
    bound_us = max(arith_us, divider_us) + start_us / n_robots
    return {
        "add_mul_per_robot_step": ops["add_mul"],
        "div_per_robot_step": ops["div"],
        "sqrt_per_robot_step": ops["sqrt"],
        "add_mul_gflop_s": round(rates["add_mul_per_s"] / 1e9, 2),
        "div_per_ns": round(rates["div_per_s"] / 1e9, 3),
        "sqrt_per_ns": round(rates["sqrt_per_s"] / 1e9, 3),
        "add_mul_us": round(arith_us, 4),
        "divider_us": round(divider_us, 4),
        "min_per_robot_us": round(bound_us, 4),
        "measured_over_min": round(per_robot_us / bound_us, 2),
        "flop_share": round(arith_us / per_robot_us, 3),
    }


def bench_learner(repeats: int = 7, quick: bool = False) -> dict:
    """The learner figures (see the module docstring); times in microseconds."""
    if quick:
        repeats = min(repeats, 3)
    steps = 500 if quick else 3000
    rng = np.random.default_rng(0)
    us = 1e6
    upd, ref = _pair(6, 6, 100, repeats, steps, rng)
    upd_k, ref_k = _pair(6, 6, 1000, repeats, steps, rng)
    upd_b, ref_b = _pair(4, 4, 100, repeats, steps, rng)
    per_robot = _batched(BATCH_ROBOTS, 6, 6, 100, repeats, 20 if quick else 100, rng)
    serial = _batched(BATCH_ROBOTS, 6, 6, 100, repeats, 20 if quick else 100, rng, False)
    return {
        "update_us": round(upd * us, 3),
        "refit_us": round(ref * us, 3),
        "speedup": round(ref / upd, 2),
        "update_us_k1000": round(upd_k * us, 3),
        "refit_us_k1000": round(ref_k * us, 3),
        "speedup_k1000": round(ref_k / upd_k, 2),
        "update_growth_k1000": round(upd_k / upd, 3),
        "biped_update_us": round(upd_b * us, 3),
        "biped_refit_us": round(ref_b * us, 3),
        "biped_speedup": round(ref_b / upd_b, 2),
        "batched_per_robot_us": round(per_robot * us, 4),
        "batched_speedup": round(upd / per_robot, 2),
        "batched_serial_per_robot_us": round(serial * us, 4),
        "batched_serial_speedup": round(upd / serial, 2),
        # what numba's threads bring over one thread (their count: machine.numba_threads); near
        # 1 when the other cores are busy, which then bounds batched_speedup, not memory
        "batched_thread_scaling": round(serial / per_robot, 2),
        "batched_memory": batched_memory_bound(per_robot * us, upd * us),
        "backend": SlidingWindowRidge(1, 1, window=2).resolved_backend,
    }


# ------------------------------------------------------------------------------------ soak

def _window_ridge_reference(u: np.ndarray, y: np.ndarray, ridge: float):
    """Exact ridge fit of one window (bias free: the centered fit), by SVD least squares."""
    u_mean, y_mean = u.mean(axis=0), y.mean(axis=0)
    m = u.shape[1]
    a = np.vstack([u - u_mean, math.sqrt(ridge) * np.eye(m)])
    rhs = np.vstack([y - y_mean, np.zeros((m, y.shape[1]))])
    w = np.linalg.lstsq(a, rhs, rcond=None)[0].T
    return w, y_mean - w @ u_mean


def soak_learner(steps: int = 10_000_000, checkpoints: int = 200, m: int = 6, d: int = 6,
                 window: int = 100, ridge: float = 1e-3, seed: int = 0) -> dict:
    """``steps`` updates of one ``SlidingWindowRidge`` on a hostile stream, checked at
    ``checkpoints`` evenly spaced moments against (a) an exact SVD refit of its window and
    (b) a fresh learner fed only the window's samples.

    Every ``steps / checkpoints`` samples the stream changes: input offset (up to ~1e3),
    input scale (1e-2 to 1e2), true weight and bias; one sample in 10^4 is a transient 1e4
    times the scale, which must leave the window without a trace. All errors are the largest
    parameter difference relative to the parameters' size. (a) is the learner's error; part of
    it is what the window's conditioning allows the algorithm at all, which the fresh learner
    shows (``fresh_vs_refit``); (b) is what the soak's history adds (drift).
    """
    from resadapt.learning import SlidingWindowRidge

    rng = np.random.default_rng(seed)
    learner = SlidingWindowRidge(m, d, window=window, ridge=ridge)
    chunk = steps // checkpoints
    vs_refit, vs_fresh, fresh_refit, t0 = [], [], [], time.perf_counter()
    learn = learner.learn_one
    timed = 0.0
    for _ in range(checkpoints):
        offset = rng.normal(0.0, 300.0, m)
        scale = 10.0 ** rng.uniform(-2, 2)
        w_true = rng.normal(0.0, 1.0, (d, m))
        b_true = rng.normal(0.0, 10.0, d)
        u = offset + scale * rng.normal(0.0, 1.0, (chunk, m))
        spikes = rng.random(chunk) < 1e-4
        u[spikes] += 1e4 * scale * rng.normal(0.0, 1.0, (int(spikes.sum()), m))
        y = u @ w_true.T + b_true + 0.01 * rng.normal(0.0, 1.0, (chunk, d))
        t1 = time.perf_counter()
        for i in range(chunk):
            learn(u[i], y[i])
        timed += time.perf_counter() - t1
        uw, yw = learner.window_samples()
        w, b = learner.weight, learner.bias
        w_ref, b_ref = _window_ridge_reference(uw, yw, ridge)
        fresh = SlidingWindowRidge(m, d, window=window, ridge=ridge)
        for ui, yi in zip(uw, yw, strict=True):
            fresh.learn_one(ui, yi)
        size = max(float(np.abs(w_ref).max()), float(np.abs(b_ref).max()), 1e-300)
        vs_refit.append(max(float(np.abs(w - w_ref).max()),
                            float(np.abs(b - b_ref).max())) / size)
        vs_fresh.append(max(float(np.abs(w - fresh.weight).max()),
                            float(np.abs(b - fresh.bias).max())) / size)
        fresh_refit.append(max(float(np.abs(fresh.weight - w_ref).max()),
                               float(np.abs(fresh.bias - b_ref).max())) / size)
    refit, drift = np.array(vs_refit), np.array(vs_fresh)
    tenth = max(1, checkpoints // 10)

    def g(x: float) -> float:
        return float(f"{x:.3g}")

    return {
        "steps": chunk * checkpoints,
        "checkpoints": checkpoints,
        "max_relative_error_vs_refit": g(refit.max()),
        "median_relative_error_vs_refit": g(np.median(refit)),
        "max_relative_drift_vs_fresh": g(drift.max()),
        "max_relative_error_fresh_vs_refit": g(max(fresh_refit)),
        "median_relative_drift_vs_fresh": g(np.median(drift)),
        "first_tenth_max_vs_refit": g(refit[:tenth].max()),
        "last_tenth_max_vs_refit": g(refit[-tenth:].max()),
        # median error in each tenth of the run: a drift would show as a trend
        "median_vs_refit_by_tenth": [g(np.median(part)) for part in
                                     np.array_split(refit, min(10, checkpoints))],
        "rebuilds": learner.n_rebuilds,
        "wall_s": round(time.perf_counter() - t0, 2),
        "us_per_update": round(timed / (chunk * checkpoints) * 1e6, 3),
        "backend": learner.resolved_backend,
    }

