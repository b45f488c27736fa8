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


@pytest.mark.parametrize("robot", [name for name, _ in benched_robots()])
def test_daqp_called_from_compiled_code_solves_the_recorded_qps_as_daqp_does(robot):
    """The bench's daqp_compiled row (the fused steps' call, timed in compiled code): the same
    solutions as daqp.solve on the same problems, a time for each."""
    import daqp

    from resadapt.control.qp import daqp_arrays
    from resadapt.experiments.bench.qp import bench_qp_family, daqp_compiled

    problems = record_qps(robot, 0.1, 8)
    best, solutions = daqp_compiled(problems, repeats=2)
    assert best.shape == (8,) and (best > 0).all() and np.isfinite(best).all()
    for qp, x in zip(problems, solutions, strict=True):
        reference, _, flag, _ = daqp.solve(*daqp_arrays(qp))
        assert flag in (1, 2) and x is not None
        np.testing.assert_array_equal(x, reference)
    row = bench_qp_family(problems, repeats=1)["solvers"]["daqp_compiled"]
    assert row["failures"] == 0 and row["max_abs_diff_vs_daqp"] == 0.0 and row["median_us"] > 0
