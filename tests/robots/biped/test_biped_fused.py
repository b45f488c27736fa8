"""RABBIT's fused control step: the compiled call that calls MuJoCo's C functions gives the
numbers the Python bindings give, bit for bit."""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.robots.biped import SPEC
from resadapt.robots.biped.dynamics import NominalDynamics, fused_terms_available
from resadapt.robots.biped.gait import VirtualConstraints
from resadapt.sim import mujoco_c
from resadapt.sim.loop import run_loop

pytestmark = pytest.mark.skipif(not fused_terms_available(),
                                reason="MuJoCo's C library cannot be called from numba here")


def make(scenario="mass2x", controller="residual", **sets):
    config = apply_overrides(SPEC.default_config(), {**SPEC.scenario(scenario).overrides, **sets})
    return SPEC.build(config, controller, 0)


def test_library_is_the_bindings_own_copy():
    """A warning handler set through the bindings is the one the C library calls: the
    compiled calls' warnings reach CapturedWarnings."""
    lib = mujoco_c.library()
    hook = ctypes.c_void_p.in_dll(lib, "mju_user_warning")
    previous = mujoco.get_mju_user_warning()
    try:
        mujoco.set_mju_user_warning(None)
        assert hook.value is None
        mujoco.set_mju_user_warning(lambda text: None)
        assert hook.value is not None
    finally:
        mujoco.set_mju_user_warning(previous)


def test_fused_model_terms_equal_the_bindings_along_a_walk():
    """Each step of a walk (touchdowns, both stances): the fused outputs and a_bar, b_bar
    equal VirtualConstraints.update + NominalDynamics.terms_bindings (mj_forward) bit for
    bit, and the model data's M factor and bias as mj_forward leaves them."""
    robot = make()
    c = robot.controller
    assert c.nominal.fused
    reference = NominalDynamics(c.nominal.model, fused=False)
    outputs = VirtualConstraints(c.outputs.gait, c.outputs.alpha, accel_cutoff_hz=0.0)
    stances = set()
    for _ in range(700):
        q, qd = robot.data.qpos.copy(), robot.data.qvel.copy()
        robot.control()
        outputs.update(q, qd, c.stance)
        a, b = reference.terms_bindings(q, qd, c.stance, outputs.jac_y, outputs.jy_dqd)
        for mine, theirs in ((c.outputs.eta, outputs.eta), (c.outputs.jac_y, outputs.jac_y),
                             (c.nominal.a, a), (c.nominal.b, b),
                             (c.nominal.data.qLD, reference.data.qLD),
                             (c.nominal.data.qfrc_bias, reference.data.qfrc_bias),
                             (c.nominal.data.qacc_smooth, reference.data.qacc_smooth)):
            np.testing.assert_array_equal(mine, theirs)
        assert c.outputs.s == outputs.s
        stances.add(c.stance)
        robot.advance()
    assert stances == {0, 1}


@pytest.mark.parametrize("controller", ["nominal", "residual"])
def test_unfused_step_gives_the_same_run(controller):
    """The controller with its nominal model through the bindings (the path used where the C
    library cannot be reached) and its QP built and solved in two calls (the path of a
    profiled run) records the same series as the fused one."""
    fused, plain = make(controller=controller), make(controller=controller)
    plain.controller.nominal.table = None
    plain.controller.qp.build = plain.controller.qp.build  # ClfQp.solve: build, then solve
    assert not plain.controller.nominal.fused
    a, b = run_loop(fused, 0.6), run_loop(plain, 0.6)
    assert a.series.keys() == b.series.keys()
    for key in a.series:
        np.testing.assert_array_equal(a.series[key], b.series[key], err_msg=key)


def test_controller_model_without_geoms_has_the_full_models_dynamics():
    """The controller's model drops the geoms, sites and light: the same inertias, and the
    same a_bar, b_bar bit for bit as the contact-free model with them (oracle's scales too)."""
    from resadapt.robots.biped.model import PlantParameters, build_controller_model, build_model

    for params in (PlantParameters(), PlantParameters(body_scale=(4.0, 1.0, 1.0, 1.0, 1.0),
                                                      input_scale=0.8)):
        lean, full = build_controller_model(params), build_model(params, contact=False)
        assert lean.ngeom == lean.nsite == 0 and full.ngeom > 0
        for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos",
                      "actuator_gear"):
            np.testing.assert_array_equal(getattr(lean, field), getattr(full, field))
        a, b = NominalDynamics(lean), NominalDynamics(full, fused=False)
        rng = np.random.default_rng(1)
        for k in range(50):
            q, qd = rng.normal(size=7), 3.0 * rng.normal(size=7)
            jac_y, jy_dqd = rng.normal(size=(4, 7)), rng.normal(size=4)
            mine = [x.copy() for x in a.terms(q, qd, k % 2, jac_y, jy_dqd)]
            theirs = b.terms_bindings(q, qd, k % 2, jac_y, jy_dqd)
            for x, y in zip(mine, theirs, strict=True):
                np.testing.assert_array_equal(x, y)


def test_fused_build_and_solve_equals_build_then_solve():
    """ClfQp.solve as one compiled call gives InPlaceQP.solve's answer on the QP build()
    makes, bit for bit: the same problem arrays, solution, status and iterations."""
    from resadapt.control.qp import daqp_direct_available

    if not daqp_direct_available():
        pytest.skip("DAQP's direct call is not available")
    one, two = make(), make()
    run_loop(one, 0.2)
    c = one.controller
    qp, other = c.qp, two.controller.qp
    other.build = other.build  # the separate calls
    other.u_prev[:] = qp.u_prev
    rng = np.random.default_rng(2)
    failed = 0
    for k in range(200):
        eta = c.outputs.eta + 0.05 * rng.standard_normal(8)
        a = c.nominal.a * (1.0 + 0.1 * rng.standard_normal((4, 4)))
        b = c.nominal.b + 5.0 * rng.standard_normal(4)
        if k % 50 == 49:  # a non-finite model: the solve fails, found=False on both
            b[0] = np.nan
        mine, theirs = qp.solve(eta, a, b), other.solve(eta, a, b)
        assert (mine.found, mine.status, mine.iterations) == (
            theirs.found, theirs.status, theirs.iterations)
        if mine.found:
            np.testing.assert_array_equal(mine.x, theirs.x)
        for name in ("H", "g", "A", "upper", "lb", "ub"):
            np.testing.assert_array_equal(getattr(mine.problem, name),
                                          getattr(theirs.problem, name))
        np.testing.assert_array_equal([qp.V, qp.LfV], [other.V, other.LfV])
        failed += not mine.found
    assert failed == 4


def test_fused_solve_and_take_equals_solve_then_take_input():
    """ClfQp.solve_and_take as one compiled call (build, DAQP, the solution into u, u_prev and
    the motor torques) leaves what solve + take_input leave, in both stances, failures
    included (then nothing is taken)."""
    from resadapt.robots.biped.clf_qp import take_input

    one, two = make(), make()
    run_loop(one, 0.2)
    c = one.controller
    qp, other = c.qp, two.controller.qp
    other.u_prev[:] = qp.u_prev
    u, torque = np.zeros(4), np.zeros(4)
    u_ref, torque_ref = np.zeros(4), np.zeros(4)
    eta = np.zeros(8)  # one array throughout, as the controller's outputs
    rng = np.random.default_rng(3)
    for k in range(100):
        eta[:] = c.outputs.eta + 0.05 * rng.standard_normal(8)
        a = c.nominal.a * (1.0 + 0.1 * rng.standard_normal((4, 4)))
        b = c.nominal.b + 5.0 * rng.standard_normal(4)
        if k % 25 == 24:
            b[1] = np.inf
        stance = k % 2
        mine = qp.solve_and_take(eta, a, b, stance, u, torque)
        theirs = other.solve(eta, a, b)
        assert (mine.found, mine.status, mine.iterations) == (
            theirs.found, theirs.status, theirs.iterations)
        if theirs.found:
            slack = take_input(theirs.x, stance, u_ref, other.u_prev, torque_ref)
            assert qp.slack == slack
        else:
            assert np.isnan(qp.slack)
        for x, y in ((u, u_ref), (torque, torque_ref), (qp.u_prev, other.u_prev)):
            np.testing.assert_array_equal(x, y)
    assert qp._table is not None  # the fused call was the one made


def test_model_call_through_kept_addresses_equals_the_array_call():
    """The robot passes the same reading arrays every step, whose addresses the controller
    keeps (model_table_kernel); a caller passing new arrays each step gets model_kernel on
    them: the same torques."""
    kept, fresh = make(), make()
    for _ in range(300):
        q, qd = fresh.data.qpos.copy(), fresh.data.qvel.copy()
        kept.control()
        torque = fresh.controller.update(q, qd).copy()
        fresh.data.ctrl[:] = torque
        np.testing.assert_array_equal(kept.data.ctrl, torque)
        kept.advance()
        fresh.advance()
    assert kept.controller._bound_q is kept._qpos and fresh.controller._bound_q is None


def _state(robot) -> dict:
    """Everything a control step writes: the plant's torques, every part's workspace, the
    residual step's and its learner's flat state, the QP's result, the controller's counters."""
    c = robot.controller
    qp = c.qp
    result = qp.in_place.result
    state = {"ctrl": robot.data.ctrl, "u": c.u, "outputs": c.outputs.ws, "nominal": c.nominal.ws,
             "qp": qp.ws, "x": np.zeros(0) if result.x is None else result.x,
             "scalars": np.array([c.slack, c.found, c.qp_failures, c.hold_off, c.outputs.s,
                                  c.outputs.ydd_ready, qp.slack, result.found,
                                  result.iterations], dtype=float),
             "status": result.status}
    if c.residual is not None:
        kernel, ws, f, s = c.residual.compiled_update() or (None, c.residual._ws, None, None)
        state["residual"] = ws
        state["held"] = c.residual.u_held
        if f is not None:
            state["f"], state["s"] = f, s
        w = c.windows
        if w is not None:
            state["windows"] = np.array([*w.full, w.restores, *(x.n_samples
                                                                for x in w.collectors)])
    return {k: np.array(v, copy=True) if not isinstance(v, str) else v for k, v in state.items()}


def _lockstep(one, two, steps: int, between=None) -> None:
    """Step both robots, the state after every step equal bit for bit (``between(k)`` first)."""
    for k in range(steps):
        if between is not None:
            between(k)
        one.control()
        two.control()
        a, b = _state(one), _state(two)
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], str):
                assert a[key] == b[key], (k, key)
            else:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"step {k}: {key}")
        one.advance()
        two.advance()


@pytest.mark.parametrize(("scenario", "controller", "sets"), [
    ("mass2x", "residual", {}),
    ("right-leg4x", "residual", {"learner.window": "10"}),
    ("mass2x", "residual", {"delay.sensor": "0.002"}),  # input lag: begin_update, hold called
    ("mass2x", "residual", {"faults.dropout_rate": "0.05", "faults.sensor_nan_rate": "0.02"}),
    ("nominal", "nominal", {}),
    ("torso4x", "oracle", {}),
])
def test_whole_step_equals_the_phase_by_phase_step(monkeypatch, scenario, controller, sets):
    """The whole control step in one compiled call (outputs, nominal model, the residual step's
    update, the CLF-QP, the held input) leaves after every step what the parts called one by
    one (update_by_phase) leave: torques, every workspace, the learner's state, the QP's
    result, the counters, through touchdowns and restored windows, held readings, an input lag."""
    from resadapt.robots.biped import controller as module

    calls = {"n": 0}
    for name in ("residual_step_kernel", "nominal_step_kernel"):
        kernel = getattr(module, name)

        def counted(*args, kernel=kernel):
            calls["n"] += 1
            return kernel(*args)

        monkeypatch.setattr(module, name, counted)
    whole, parts = make(scenario, controller, **sets), make(scenario, controller, **sets)
    parts.controller.update = parts.controller.update_by_phase
    _lockstep(whole, parts, 900)
    assert whole.n_impacts >= 2 and whole.controller.stance == parts.controller.stance
    assert calls["n"] > 850  # every step but the first two (binding, the first held sample)
    if controller == "residual":
        assert whole.residual.learned > 100


def test_whole_step_hands_over_to_the_parts_and_back():
    """A spy installed mid-run (a replaced part) moves the step to the separate calls, its
    removal back to the whole-step call; the sample held across each switch is the same."""
    whole, parts = make(), make()
    parts.controller.update = parts.controller.update_by_phase
    c = whole.controller
    seen = []
    update = whole.residual.update

    def spy(*args):
        seen.append(1)
        return update(*args)

    def between(k):
        if k == 300:
            whole.residual.update = spy
        elif k == 400:
            del whole.residual.update
    _lockstep(whole, parts, 600, between)
    assert len(seen) == 100 and c._whole is not None


def test_whole_step_falls_back_like_the_parts_when_the_qp_fails():
    """A non-finite reading makes the QP fail inside the whole-step call: the fallback law,
    the count and the held input are those of the separate calls."""
    whole, parts = make(), make()
    parts.controller.update = parts.controller.update_by_phase

    def between(k):
        if k == 200:
            for robot in (whole, parts):
                robot.data.qvel[3] = np.nan
    _lockstep(whole, parts, 203, between)
    assert whole.qp_failures == parts.qp_failures >= 1
