"""The residual step inside a controller of your own: a pendulum with a payload it does not know.

Your controller already inverts a control-affine model of its output, here the joint angle
q of a pendulum,  qdd = a_bar u + b_bar,  a_bar = 1 / I_bar,  b_bar = -(m_bar g l sin q) / I_bar.
The plant carries an unmodelled 1.5 kg at the tip and 0.3 N m s of joint friction, its velocity
reading is noisy, and 1 % of the readings are lost (the last one is held). The residual step
adds what a real loop needs around the method: the gain check with its fallback, a low-pass on
the learning samples, and skipping the labels that would difference across a lost reading.

Run: python examples/05_residual_in_your_controller.py
"""

import numpy as np

from resadapt.learning import ResidualStep, SlidingWindowRidge, SymmetricGainCheck

DT, G, L = 0.002, 9.81, 0.5  # control period [s], gravity [m/s^2], rod length [m]
M_ROD, PAYLOAD, FRICTION = 1.0, 1.5, 0.3  # [kg], [kg], [N m s]
TORQUE_LIMIT = 40.0  # [N m]


def nominal_terms(q):
    """The controller's model: a point mass M_ROD at the tip, no friction, no payload."""
    inertia = M_ROD * L**2
    return np.array([[1.0 / inertia]]), np.array([-M_ROD * G * L * np.sin(q) / inertia])


def plant_accel(q, qd, u):
    inertia = (M_ROD + PAYLOAD) * L**2
    return (u - (M_ROD + PAYLOAD) * G * L * np.sin(q) - FRICTION * qd) / inertia


def run(learn: bool, seconds: float = 8.0, seed: int = 0) -> tuple[float, ResidualStep | None]:
    rng = np.random.default_rng(seed)
    step = None
    if learn:
        step = ResidualStep(SlidingWindowRidge(1, 1, window=100, ridge=1e-3), 1, 1,
                            gain_check=SymmetricGainCheck(0.1), filter_alpha=0.5)
    q, qd = 0.0, 0.0
    reading = (q, qd)
    qd_prev = None
    errors = []
    for i in range(int(seconds / DT)):
        t = i * DT
        fresh = rng.random() > 0.01  # a lost reading: the controller sees the last one
        if fresh:
            reading = (q, qd + rng.normal(0.0, 0.02))
        q_meas, qd_meas = reading
        q_ref = 1.2 * np.sin(1.5 * t)
        qd_ref, qdd_ref = 1.8 * np.cos(1.5 * t), -2.7 * np.sin(1.5 * t)
        a_bar, b_bar = nominal_terms(q_meas)
        if step is not None:
            ydd = None if qd_prev is None else np.array([(qd_meas - qd_prev) / DT])
            step.learn(ydd, fresh)  # label the last step's sample (skipped across a lost one)
            a, b = step.correct(a_bar, b_bar)
        else:
            a, b = a_bar, b_bar
        qd_prev = qd_meas
        v = qdd_ref - 400.0 * (q_meas - q_ref) - 40.0 * (qd_meas - qd_ref)
        u = np.clip(np.linalg.solve(a, v - b), -TORQUE_LIMIT, TORQUE_LIMIT)
        if step is not None:
            step.hold(u)  # what the motor applied, after the limit
        for _ in range(4):  # the plant at 4x the control rate
            qd += plant_accel(q, qd, u[0]) * DT / 4
            q += qd * DT / 4
        errors.append(q - q_ref)
    return float(np.sqrt(np.mean(np.square(errors[len(errors) // 4:])))), step


rms_nominal, _ = run(learn=False)
rms_residual, step = run(learn=True)
print(f"nominal:  rms tracking error {rms_nominal:.4f} rad")
print(f"residual: rms tracking error {rms_residual:.4f} rad "
      f"({rms_nominal / rms_residual:.0f}x smaller)")
print(f"samples learned {step.learned}, skipped across lost readings {step.skipped}, "
      f"refused {step.refused}, gain-check fallbacks {step.fallbacks}")
