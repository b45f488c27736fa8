"""The bench's QP recording sees the solves of every benched robot that solves a QP."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.control.qp import QuadraticProgram, solve_qp
from resadapt.experiments.bench import benched_robots, record_qps


@pytest.mark.parametrize("robot", [name for name, _ in benched_robots()])
def test_record_qps_sees_every_solve_whichever_method_the_controller_calls(robot):
    times: list = []
    problems = record_qps(robot, 0.1, 5, solve_times_s=times)
    assert len(problems) == 5
    assert len(times) >= 50 and all(t > 0.0 for t in times)  # one solve per control step
    for qp in problems:  # copies that own their arrays, and solvable as recorded
        assert isinstance(qp, QuadraticProgram) and qp.H.base is None
        result = solve_qp(qp)
        assert result.found and np.isfinite(result.x).all()
