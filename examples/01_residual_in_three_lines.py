"""The method on a toy plant: a mass-spring the nominal model gets wrong by 3x in mass.

    ydd = a u + b     nominal: a_bar = 1 / m_bar, b_bar = -k x / m_bar
The residual step learns what the nominal model misses, online, and the PD + feedforward
controller uses the corrected terms. Run: python examples/01_residual_in_three_lines.py
"""

import numpy as np

from resadapt.learning import ResidualStep, SlidingWindowRidge

m_true, m_bar, k_spring, dt = 3.0, 1.0, 20.0, 0.001
x, v = 0.5, 0.0
step = ResidualStep(SlidingWindowRidge(1, 1, window=100), n_inputs=1, n_outputs=1)
v_prev = None
errors = []
for i in range(5000):
    t = i * dt
    x_ref, v_ref, a_ref = np.sin(t), np.cos(t), -np.sin(t)
    a_bar, b_bar = np.array([[1 / m_bar]]), np.array([-k_spring * x / m_bar])
    # 1. the label of the last step exists only now: its measured acceleration
    step.learn(None if v_prev is None else np.array([(v - v_prev) / dt]))
    # 2. the corrected model, used where the controller used a_bar, b_bar
    a, b = step.correct(a_bar, b_bar)
    accel_des = a_ref - 100 * (x - x_ref) - 20 * (v - v_ref)
    u = np.linalg.solve(a, accel_des - b)
    # 3. what the plant gets: the sample the next step labels
    step.hold(u)
    v_prev = v
    # the true plant
    acc = (u[0] - k_spring * x) / m_true
    v += acc * dt
    x += v * dt
    errors.append(x - x_ref)

errors = np.abs(errors)
print(f"tracking error, first 0.1 s (nominal model only): {errors[:100].max():.4f} m")
print(f"tracking error, last second (with the residual):  {errors[-1000:].max():.6f} m")
# The fit is local: over a 100 ms window u varies little, so the bias carries most of the
# correction and the weight need not equal the global a - a_bar (= -0.667 here).
print(f"local residual: weight {step.weight[0, 0]:+.3f}, bias {step.bias[0]:+.3f}, "
      f"{step.learned} samples learned")
