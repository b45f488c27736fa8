"""The shared loop: stops at a fall, records every step, times the control call."""

import numpy as np

from resadapt.sim.loop import Recorder, run_loop


class Ball:
    """A falling point mass: 'falls' when below zero height."""

    control_period_s = 0.01
    qp_failures = 0
    rejected_samples = 0

    def __init__(self, z0=1.0):
        self.t, self.z, self.vz = 0.0, z0, 0.0

    def control(self):
        self._rec = {"t": self.t, "z": self.z, "pair": np.array([self.z, self.vz])}

    def record(self):
        return self._rec

    def advance(self):
        self.vz -= 9.81 * self.control_period_s
        self.z += self.vz * self.control_period_s
        self.t += self.control_period_s

    def fall_reason(self):
        return "below ground" if self.z < 0 else None

    def metrics(self, series):
        return {}


def test_loop_stops_at_fall_and_records_each_step():
    result = run_loop(Ball(), duration_s=5.0)
    assert result.fell and result.fall_reason == "below ground"
    assert 0.4 < result.survived_s < 0.5  # sqrt(2 / 9.81) = 0.45 s
    assert result.series["z"].shape == (result.n_steps,)
    assert result.series["pair"].shape == (result.n_steps, 2)
    assert result.control_step_us.shape == (result.n_steps,)
    assert np.all(np.diff(result.series["t"]) > 0)


def test_loop_runs_full_duration_without_fall():
    result = run_loop(Ball(z0=1e9), duration_s=1.0)
    assert not result.fell and result.n_steps == 100
    assert result.survived_s == 1.0


def test_recorder_trims_to_appended_rows():
    rec = Recorder(10)
    for i in range(3):
        rec.append({"a": float(i)})
    assert rec.arrays()["a"].tolist() == [0.0, 1.0, 2.0]
