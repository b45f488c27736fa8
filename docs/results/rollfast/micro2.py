import json, time
import numpy as np
from resadapt.config import apply_overrides
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.robot import _residual_step
single = _residual_step(apply_overrides(SPEC.default_config(), {"roll_unit": "0"}))
split = _residual_step(apply_overrides(SPEC.default_config(), {}))
main, roll = split.main, split.roll
split2 = _residual_step(apply_overrides(SPEC.default_config(), {}))
m2, r2 = split2.main, split2.roll
rng = np.random.default_rng(0)
a_bar = np.diag([1 / 11.0] * 3 + [14.7, 4.4, 3.9]); b_bar = np.array([0, 0, -9.81, 0, 0, 0.0])
n, warm = 20000, 2000
U = rng.normal([0, 0, 110, 0, 0, 0], [15, 15, 15, 2, 3, 1], (n + warm, 6))
Y = U @ (a_bar * 0.8).T + b_bar + rng.normal(0, 0.05, (n + warm, 6))
k_main = m2.compiled_update(); k_roll = r2.compiled_update()
def raw(i, y):  # the two group kernels called directly, no Python around them but begin_update
    yy = m2.begin_update(y); r2.begin_update(y)
    k_main[0](yy, a_bar, b_bar, *k_main[1:]); k_roll[0](yy, a_bar, b_bar, *k_roll[1:])
    m2.hold(U[i]); r2.hold(U[i])
cases = {"single": lambda i, y: (single.update(y, a_bar, b_bar, True), single.hold(U[i])),
         "split": lambda i, y: (split.update(y, a_bar, b_bar, True), split.hold(U[i])),
         "two_kernels_raw": raw}
times = {k: np.empty(n) for k in cases}
clock = time.perf_counter
for i in range(n + warm):
    y = Y[i - 1] if i else None
    for k, f in cases.items():
        t0 = clock(); f(i, y); dt = clock() - t0
        if i >= warm: times[k][i - warm] = dt * 1e6
print(json.dumps({k: round(float(np.median(v)), 2) for k, v in times.items()}))
