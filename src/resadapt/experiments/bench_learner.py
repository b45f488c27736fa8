"""Learner figures of SPEC 6: incremental window ridge vs a from-scratch numpy refit.

Every figure is a median over ``repeats`` interleaved timing blocks, and every ratio compares
two figures measured in this process, so a busy machine slows both sides alike.

- ``update_us``: one ``learn_one`` plus reading ``weight`` and ``bias`` (copies), d = m = 6.
- ``refit_us``: the same step done from scratch: write the sample into the window arrays,
  stack [U 1], form the normal equations and ``np.linalg.solve`` them.
- ``*_k1000``: the same at k = 1000 (the update must not grow with k).
- ``biped_*``: d = m = 4, k = 100.
- ``batched_per_robot_us``: one ``BatchedSlidingWindowRidge.learn`` over N = 1000 robots
  (numba threads on), divided by N; ``batched_speedup`` = ``update_us`` / that.
"""

from __future__ import annotations

import time

import numpy as np

from resadapt.learning import BatchedSlidingWindowRidge, SlidingWindowRidge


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


def _batched(n_robots, m, d, k, repeats, steps, rng):
    u = rng.normal(0.0, 1.0, (64, n_robots, m))
    y = rng.normal(0.0, 1.0, (64, n_robots, d))
    learner = BatchedSlidingWindowRidge(n_robots, m, d, window=k)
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
    per_robot = _batched(1000, 6, 6, 100, repeats, 20 if quick else 100, rng)
    return {
        "update_us": round(upd * us, 3),
        "refit_us": round(ref * us, 3),
        "speedup": round(ref / upd, 2),
        "update_us_k1000": round(upd_k * us, 3),
        "refit_us_k1000": round(ref_k * us, 3),
        "speedup_k1000": round(ref_k / upd_k, 2),
        "biped_update_us": round(upd_b * us, 3),
        "biped_refit_us": round(ref_b * us, 3),
        "biped_speedup": round(ref_b / upd_b, 2),
        "batched_per_robot_us": round(per_robot * us, 4),
        "batched_speedup": round(upd / per_robot, 2),
        "backend": SlidingWindowRidge(1, 1, window=2).resolved_backend,
    }
