"""The whole step's guard, A/B in the loop: four robots of the A1 default stepped in turn, the
controller's compute as it is ("full"), without any guard ("none"), with only the dict-size
sum ("lens"), with only the identities ("ids"). Prints the control step medians per round.
    PYTHONPATH=src python docs/results/a1fuse/guard_ab.py
"""
import time, numpy as np, types
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped import controller as cm
from resadapt.config import apply_overrides
cfg = apply_overrides(SPEC.default_config(), {})
whole_step_at, rest_step_at = cm.whole_step_at, cm.rest_step_at
def tail(self, whole, t, state, sample_ok):
    code = whole_step_at(t, whole, sample_ok)
    if code & 4:
        self._latch(state); code = rest_step_at(whole, code, sample_ok)
    if code & 1:
        if not code & 2: self._fall_back_after_whole(state)
        return self.tau
    return self.compute_two_calls(t, state, sample_ok)
def none(self, t, state, sample_ok=True):
    whole = self._whole
    code = whole_step_at(t, whole, sample_ok)
    if code & 4:
        self._latch(state); code = rest_step_at(whole, code, sample_ok)
    if code & 1:
        if not code & 2: self._fall_back_after_whole(state)
        return self.tau
    return self.compute_two_calls(t, state, sample_ok)
def lens(self, t, state, sample_ok=True):
    whole = self._whole
    (residual, d0, d1, d2, d3, d4, size, s0, l0, s1, l1, solver, solve, cls, cls_solve) = self._whole_guard
    if len(d0) + len(d1) + len(d2) + len(d3) + len(d4) != size: raise RuntimeError
    code = whole_step_at(t, whole, sample_ok)
    if code & 4:
        self._latch(state); code = rest_step_at(whole, code, sample_ok)
    if code & 1:
        if not code & 2: self._fall_back_after_whole(state)
        return self.tau
    return self.compute_two_calls(t, state, sample_ok)
def ids(self, t, state, sample_ok=True):
    whole = self._whole
    (residual, d0, d1, d2, d3, d4, size, s0, l0, s1, l1, solver, solve, cls, cls_solve) = self._whole_guard
    if (self.residual is not residual or s0.learner is not l0
                    or s1.learner is not l1 or solver.solve is not solve
                    or cls.solve is not cls_solve): raise RuntimeError
    code = whole_step_at(t, whole, sample_ok)
    if code & 4:
        self._latch(state); code = rest_step_at(whole, code, sample_ok)
    if code & 1:
        if not code & 2: self._fall_back_after_whole(state)
        return self.tau
    return self.compute_two_calls(t, state, sample_ok)
variants = {"full": None, "none": none, "lens": lens, "ids": ids}
robots = {k: SPEC.build(cfg, "residual", 0) for k in variants}
for k, r in robots.items():
    for _ in range(5): r.control(); r.advance()
    if variants[k]: r.controller.compute = types.MethodType(variants[k], r.controller)
times = {k: [] for k in variants}
clock = time.perf_counter_ns
for rnd in range(3):
  for i in range(2000):
    for k, r in robots.items():
        t0 = clock(); r.control(); dt = clock() - t0
        r.record(); r.advance(); r.fall_reason()
        if i > 200: times[k].append(dt / 1e3)
  print({k: round(float(np.median(t[-1800:])), 2) for k, t in times.items()})
