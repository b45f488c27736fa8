"""A failed or infeasible QP: found=False, a safe fallback command, counted, never raised."""

from __future__ import annotations

import daqp
import numpy as np
import pytest

from resadapt.control.qp import QuadraticProgram, solve_qp
from resadapt.experiments.run import RunRequest, execute

SOLVERS = ["daqp", "quadprog"]


def _box_qp(**changes):
    qp = dict(H=np.eye(3), g=np.ones(3), A=np.array([[1.0, 1.0, 0.0]]),
              lower=np.array([-1.0]), upper=np.array([1.0]), lb=-np.ones(3), ub=np.ones(3))
    qp.update(changes)
    return QuadraticProgram(**qp)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("case", ["lb>ub", "row lower>upper", "rows contradict bounds",
                                  "nan in H", "inf in g"])
def test_bad_problems_come_back_not_found(solver, case):
    qp = {
        "lb>ub": _box_qp(lb=np.array([2.0, -1, -1])),
        "row lower>upper": _box_qp(lower=np.array([1.0]), upper=np.array([-1.0])),
        "rows contradict bounds": _box_qp(lower=np.array([5.0]), upper=np.array([6.0])),
        "nan in H": _box_qp(H=np.array([[np.nan, 0, 0], [0, 1, 0], [0, 0, 1.0]])),
        "inf in g": _box_qp(g=np.array([np.inf, 0, 0])),
    }[case]
    result = solve_qp(qp, solver)
    assert not result.found and result.x is None
    assert isinstance(result.status, str) and result.status


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_good_problem_still_solves(solver):
    result = solve_qp(_box_qp(), solver)
    assert result.found and np.allclose(result.x, [-0.5, -0.5, -1.0])


def test_solver_exception_is_data_not_a_crash(monkeypatch):
    def boom(*args):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(daqp, "solve", boom)
    result = solve_qp(_box_qp())
    assert not result.found and "solver crashed" in result.status


@pytest.mark.parametrize("failure", ["raises", "exitflag", "nan"])
def test_quadruped_falls_back_and_counts_every_failure(monkeypatch, failure):
    real = daqp.solve
    calls = {"n": 0}

    def flaky(*args):
        calls["n"] += 1
        if calls["n"] % 2:  # every other stance QP fails
            return real(*args)
        if failure == "raises":
            raise RuntimeError("solver crashed")
        if failure == "exitflag":
            return np.zeros(12), 0.0, -1, {}
        return np.full(12, np.nan), 0.0, 1, {}

    monkeypatch.setattr(daqp, "solve", flaky)
    out = execute(RunRequest("quadruped", "residual", "no-payload", {}, 0.3))
    s = out.summary
    n_steps = round(0.3 / 0.002)
    assert s["qp_failures"] == n_steps // 2
    assert out.series["qp_found"].sum() == n_steps - n_steps // 2
    failed = out.series["qp_found"] == 0
    forces = out.series["foot_force"][failed]
    contact = out.series["contact"][failed].astype(bool)
    # the fallback: the nominal weight shared vertically by the stance feet
    fz = forces[:, 2::3]
    assert np.allclose(forces[:, 0::3], 0) and np.allclose(forces[:, 1::3], 0)
    assert np.allclose(fz[~contact], 0)
    assert np.allclose(fz.sum(axis=1), fz.sum(axis=1)[0]) and fz.sum(axis=1)[0] > 100
    assert np.isfinite(out.series["torque"]).all()


def test_quadruped_contradictory_force_bounds_every_step():
    # The command line refuses fz_min_ratio > fz_max_ratio; built directly, the controller
    # must still survive the infeasible QP it gives every step.
    import dataclasses

    from resadapt.robots import get_robot
    from resadapt.sim.loop import run_loop

    spec = get_robot("quadruped")
    config = spec.default_config()
    config = dataclasses.replace(
        config, gains=dataclasses.replace(config.gains, fz_min_ratio=5.0, fz_max_ratio=1.0))
    robot = spec.build(config, "nominal", 0)
    loop = run_loop(robot, 0.2)
    assert robot.qp_failures == 100
    assert np.isfinite(loop.series["torque"]).all()


def test_biped_falls_back_and_counts(monkeypatch):
    monkeypatch.setattr(daqp, "solve", lambda *args: (np.zeros(5), 0.0, -1, {}))
    out = execute(RunRequest("biped", "residual", "nominal", {}, 0.05))
    assert out.summary["qp_failures"] == 50
    assert np.isfinite(out.series["torque"]).all()
