"""RABBIT's CLF-QP failing: the documented fallback command, counted, never raised, walking on."""

from __future__ import annotations

import daqp
import numpy as np
import pytest

import resadapt.robots.biped.clf_qp as clf_qp
from resadapt.errors import UnknownChoiceError
from resadapt.experiments.run import RunRequest, execute
from resadapt.robots.biped import SPEC as BIPED
from resadapt.robots.biped.dynamics import stance_dofs


def _io_linearisation(robot, eta, a, b):
    """docs/biped.md: the clipped I/O linearisation with the RES-CLF's LQR gain,
    u = a^-1 (-K eta - b)."""
    u = np.linalg.solve(a, -robot.controller.qp.clf.K_eps @ eta - b)
    return np.clip(u, -robot.config.torque_limit, robot.config.torque_limit)


def _motor_order(u, stance):
    out = np.zeros(4)
    out[np.array(stance_dofs(int(stance))) - 3] = u
    return out


@pytest.mark.parametrize("controller", ["nominal", "residual"])
def test_every_qp_failing_walks_on_the_fallback(monkeypatch, controller):
    monkeypatch.setattr(daqp, "solve", lambda *args: (np.zeros(5), 0.0, -1, {}))
    commands = []

    def hook(robot):
        qp = robot.controller.qp
        fallback = qp.fallback

        def spy(eta, a, b):
            u = fallback(eta, a, b)
            np.testing.assert_allclose(u, _io_linearisation(robot, eta, a, b), atol=1e-9)
            commands.append((u.copy(), robot.stance))
            return u

        qp.fallback = spy

    out = execute(RunRequest("biped", controller, "nominal", {}, 1.0), on_build=hook)
    s = out.summary
    assert not s["fell"], s["fall_reason"]
    assert s["qp_failures"] == 1000 == len(commands)
    assert s["metrics"]["steps"] >= 2  # through touchdowns on the fallback alone
    assert not out.series["qp_found"].any() and np.isnan(out.series["slack"]).all()
    applied = np.array([_motor_order(u, st) for u, st in commands])
    np.testing.assert_array_equal(out.series["torque"], applied)
    assert np.all(np.abs(applied) <= out.config.torque_limit)
    # the smoothing term's last input is the command that was applied
    np.testing.assert_array_equal(out.robot.controller.qp.u_prev, commands[-1][0])


@pytest.mark.parametrize("failure", ["daqp raises", "daqp exitflag", "nan solution"])
def test_intermittent_failures_are_counted_and_never_raised(monkeypatch, failure):
    """Every other QP fails in DAQP: raising, a failure exit flag, a non-finite solution."""

    def boom(*args, **kwargs):
        raise RuntimeError("solver crashed")

    real = daqp.solve
    bad = {"daqp raises": boom,
           "daqp exitflag": lambda *a: (np.zeros(5), 0.0, -1, {}),
           "nan solution": lambda *a: (np.full(5, np.nan), 0.0, 1, {})}[failure]
    calls = {"n": 0}

    def every_other(*args, **kwargs):
        calls["n"] += 1
        return real(*args, **kwargs) if calls["n"] % 2 else bad(*args, **kwargs)

    monkeypatch.setattr(daqp, "solve", every_other)
    out = execute(RunRequest("biped", "residual", "mass2x", {}, 0.4))
    s = out.summary
    assert not s["fell"], s["fall_reason"]
    assert s["qp_failures"] == 200 == np.count_nonzero(out.series["qp_found"] == 0)
    assert np.isfinite(out.series["torque"]).all()


def test_fallback_with_a_singular_or_non_finite_model_is_zero_torque():
    qp = BIPED.build(BIPED.default_config(), "nominal", 0).controller.qp
    eta = np.full(8, 0.01)
    assert not qp.fallback(eta, np.zeros((4, 4)), np.zeros(4)).any()
    assert not qp.fallback(eta, np.full((4, 4), np.nan), np.zeros(4)).any()


def test_unknown_solver_is_misuse_not_a_silent_failure():
    qp = BIPED.build(BIPED.default_config(), "nominal", 0).controller.qp
    with pytest.raises(UnknownChoiceError, match="daqp"):
        clf_qp.ClfQp(qp.clf, 150.0, 1e7, solver="osqp")
