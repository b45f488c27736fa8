"""The fused control step (packed buffers, few compiled calls) against the phase-by-phase one.

The unprofiled step runs the gait, nominal model and desired accelerations in one compiled call
on packed buffers; profiling runs them one call each. Both must give the same run, bit for
bit, whatever the controller and estimator.
"""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.control.gait import PeriodicGait
from resadapt.robots.quadruped import SPEC
from resadapt.robots.quadruped.estimator import BaseState
from resadapt.sim.loop import run_loop


def _series(controller, overrides, phase_by_phase, duration=0.6, config=None):
    if config is None:  # (a given config is used as it is: it may be one the checks refuse)
        config = apply_overrides(SPEC.default_config(), overrides)
    robot = SPEC.build(config, controller, 3)
    robot.controller.phase_by_phase = phase_by_phase
    series = run_loop(robot, duration).series
    if not phase_by_phase:  # the step ran on its address table, QP and legs in one call: the
        # whole step's, or the two-call step's (an IMU label, a lagged input, a baseline)
        ctrl = robot.controller
        assert (ctrl._whole is not None
                or ctrl._table_model[2] is ctrl.qp.in_place.direct_table())
    return series, robot.sensor_faults


@pytest.mark.parametrize("controller, overrides", [
    ("residual", {"payload.mass": "12"}),
    ("residual", {"estimator": "kalman", "payload.mass": "6"}),
    ("residual", {"faults.dropout_rate": "0.05", "faults.sensor_nan_rate": "0.02"}),
    ("residual", {"delay.sensor": "0.002", "delay.actuation": "0.002"}),
    ("residual", {"roll_unit": "0.2", "roll_window": "500", "payload.mass": "12"}),
    ("l1", {"payload.mass": "6"}),
    ("oracle", {"payload.mass": "12"}),
    ("nominal", {}),
])
def test_fused_step_equals_the_phase_by_phase_step(controller, overrides):
    fused, faults = _series(controller, overrides, False)
    phased, faults_phased = _series(controller, overrides, True)
    assert faults == faults_phased and (faults > 0) == ("faults.dropout_rate" in overrides)
    assert fused.keys() == phased.keys()
    for key in fused:
        np.testing.assert_array_equal(fused[key], phased[key], err_msg=key)
    # the run did something: the legs swung (lift-offs latched) and the feet pushed
    assert np.ptp(fused["contact"], axis=0).min() == 1.0
    assert np.abs(fused["foot_force"]).max() > 10.0
    if controller == "residual":
        assert np.isfinite(fused["accel_measured"][-1]).all()


def test_failed_qps_fall_back_alike_in_the_fused_step():
    """An infeasible stance QP every step (force bounds that contradict): the one-call QP and
    legs fall back to the weight split and redo the legs, as the phase-by-phase step does."""
    import dataclasses

    config = SPEC.default_config()
    config = dataclasses.replace(
        config, gains=dataclasses.replace(config.gains, fz_min_ratio=5.0, fz_max_ratio=1.0))
    fused, _ = _series("residual", {}, False, 0.1, config)
    phased, _ = _series("residual", {}, True, 0.1, config)
    assert not fused["qp_found"].any()
    for key in fused:
        np.testing.assert_array_equal(fused[key], phased[key], err_msg=key)
    fz = fused["foot_force"][:, 2::3]
    assert np.allclose(fz.sum(axis=1), fz.sum(axis=1)[0]) and fz.sum(axis=1)[0] > 100


def test_state_arrays_are_views_of_one_buffer():
    state = BaseState()
    state.buf[:] = np.arange(state.buf.size)
    assert state.rot[2, 2] == 8.0  # the first block
    assert state.legs.FL.jac.base is not None
    state.legs.FL.q[:] = -1.0
    assert np.count_nonzero(state.buf == -1.0) == 3
    state.yaw, state.height_m = 0.5, 0.25
    assert (state.yaw, state.height_m) == (0.5, 0.25)
    assert np.isin([0.5, 0.25], state.buf).all()


def test_gait_arrays_are_views_of_its_two_buffers():
    gait = PeriodicGait.trot(0.5, 0.6)
    assert gait.update(0.0) is False  # the first update latches nothing
    assert gait.in_stance.all()  # t = 0: a four-foot phase
    assert gait.update(0.31) is True  # FR and RL lift off at 0.3 s
    assert gait.lift_off.tolist() == [True, False, False, True]
    assert np.shares_memory(gait.lift_off, gait.flags)
    np.testing.assert_allclose(gait.phase, gait.times[-4:])
    gait.reset()
    assert gait.update(0.31) is False  # after a reset, again no latch at the first update


def test_the_step_solves_through_the_qp_objects_solve():
    """Tools hook the QP object's ``solve`` (the bench records the A1's QPs and their solve
    times so): the fused step must call it, once per step."""
    from resadapt.experiments.bench.qp import record_qps

    times: list = []
    problems = record_qps("quadruped", 0.1, 10, solve_times_s=times)
    assert len(problems) == 10 and len(times) == 50
    assert all(p.H.shape == (12, 12) for p in problems)


@pytest.mark.parametrize("fz_min", [10.8, 2000.0], ids=["solvable", "infeasible"])
def test_one_call_build_and_solve_equals_build_then_solve(fz_min):
    """The stance QP given the state builds and solves in one compiled call; given the arrays,
    in two. Same problem, solution (or fallback), status and iterations."""
    from resadapt.robots.quadruped.stance_qp import StanceForceQP

    robot = SPEC.build(SPEC.default_config(), "residual", 0)
    run_loop(robot, 0.1)
    ctrl, state = robot.controller, robot.estimator.state
    one, two = (StanceForceQP((1, 1, 1, 10, 10, 1), 1e-4, 0.45, fz_min, 1080.0, 108.0, 33.5)
                for _ in range(2))
    assert one._qp.direct_operands() is not None  # the one-call path is the one tested
    contact = ctrl.gait.in_stance
    r1 = one.solve(ctrl.a, ctrl.b, state, contact, ctrl.pdd_des).copy()
    r2 = two.solve(ctrl.a, ctrl.b, state.foot_world, contact, ctrl.pdd_des, state.jac,
                   state.rot).copy()
    assert (r1.found, r1.status, r1.iterations) == (r2.found, r2.status, r2.iterations)
    assert r1.found == (fz_min < 100.0)
    np.testing.assert_array_equal(one.forces, two.forces)
    for name in ("H", "g", "A", "bupper", "blower"):
        np.testing.assert_array_equal(getattr(one._qp, name), getattr(two._qp, name))
