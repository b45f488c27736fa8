"""One QP result contract: every solve returns a QPResult that carries the problem it solved."""

from __future__ import annotations

import numpy as np
import pytest

from resadapt.control.qp import (
    InPlaceQP,
    QPResult,
    QuadraticProgram,
    daqp_arrays,
    daqp_found,
    solve_qp,
)
from resadapt.errors import UnknownChoiceError


def _box_qp() -> QuadraticProgram:
    return QuadraticProgram(H=np.diag([2.0, 1.0, 3.0]), g=np.array([1.0, -2.0, 0.5]),
                            A=np.array([[1.0, 1.0, 0.0]]), lower=np.array([-np.inf]),
                            upper=np.array([0.5]), lb=-np.ones(3), ub=np.ones(3))


def _in_place(qp: QuadraticProgram, solver: str = "daqp") -> InPlaceQP:
    n, m = qp.n_variables, qp.n_constraints
    out = InPlaceQP(n, m, solver)
    out.H[:], out.g[:], out.A[:] = qp.H, qp.g, qp.A
    out.bupper[:n], out.blower[:n] = qp.ub, qp.lb
    out.bupper[n:], out.blower[n:] = qp.upper, qp.lower
    return out


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_solve_qp_result_carries_its_problem(solver):
    qp = _box_qp()
    result = solve_qp(qp, solver)
    assert isinstance(result, QPResult) and result.found and result.problem is qp
    assert result.solve_time_s > 0 and result.status
    assert qp.violation(result.x) < 1e-9


@pytest.mark.parametrize("solver", ["daqp", "quadprog"])
def test_in_place_qp_solves_what_solve_qp_solves(solver):
    qp = _box_qp()
    in_place = _in_place(qp, solver)
    result = in_place.solve()
    assert result is in_place.result and result.problem is in_place.problem
    assert result.found
    np.testing.assert_array_equal(result.x, solve_qp(qp, solver).x)
    if solver == "daqp":  # the same arrays DAQP is given by the generic path
        for mine, generic in zip(in_place._args, daqp_arrays(qp), strict=True):
            np.testing.assert_array_equal(mine, generic)


def test_in_place_problem_views_its_arrays_and_copies_own_theirs():
    in_place = _in_place(_box_qp())
    first = in_place.solve().copy()
    in_place.g[:] = [-5.0, 0.0, 0.0]
    in_place.bupper[3] = 10.0
    assert in_place.problem.g[0] == -5.0 and in_place.problem.upper[0] == 10.0
    second = in_place.solve()
    assert second is in_place.result and first is not second
    assert first.problem.g[0] == 1.0 and first.problem.upper[0] == 0.5
    assert not np.array_equal(first.x, second.x)
    np.testing.assert_array_equal(second.x, solve_qp(in_place.problem.copy()).x)


def test_in_place_failure_is_data_and_the_next_solve_recovers():
    in_place = _in_place(_box_qp())
    in_place.blower[0], in_place.bupper[0] = 2.0, 1.0  # lb > ub
    result = in_place.solve()
    assert not result.found and result.x is None and "exitflag" in result.status
    in_place.blower[0], in_place.bupper[0] = -1.0, 1.0
    assert in_place.solve().found


def test_non_finite_answer_is_refused(monkeypatch):
    import daqp

    monkeypatch.setattr(daqp, "solve", lambda *args: (np.full(3, np.nan), 0.0, 1, {}))
    result = _in_place(_box_qp()).solve()
    assert not result.found and "non-finite" in result.status
    assert not solve_qp(_box_qp()).found


def test_daqp_acceptance():
    x = np.ones(3)
    assert daqp_found(x, 1) and daqp_found(x, 2)
    assert not daqp_found(x, -1) and not daqp_found(x, 0)
    assert not daqp_found(np.array([1.0, np.inf, 0.0]), 1)
    assert not daqp_found(np.array([1.0, np.nan, 0.0]), 2)
    assert not daqp_found(np.array([np.inf, -np.inf, 0.0]), 1)


def test_unknown_solver_raises_naming_the_valid_ones():
    with pytest.raises(UnknownChoiceError, match="quadprog"):
        InPlaceQP(3, 1, "osqp")


def _clf_qp():
    from resadapt.control.clf import RESCLF
    from resadapt.robots.biped.clf_qp import ClfQp

    rng = np.random.default_rng(0)
    qp = ClfQp(RESCLF.design(4, eps=0.1), 150.0, 1e7, accel_weight=1e-3, smooth_weight=1e-4)
    a = np.eye(4) * 30.0 + rng.normal(0.0, 3.0, (4, 4))
    return qp, (rng.normal(0.0, 0.1, 8), a, rng.normal(0.0, 5.0, 4))


def _stance_qp():
    from resadapt.robots.quadruped import constants as c
    from resadapt.robots.quadruped.stance_qp import StanceForceQP

    feet = np.array([[0.18, -0.13, -0.3], [0.18, 0.13, -0.3], [-0.18, -0.13, -0.3],
                     [-0.18, 0.13, -0.3]])
    a = np.zeros((6, 6))
    a[:3, :3] = np.eye(3) / c.NOMINAL_MASS_KG
    a[3:, 3:] = np.linalg.inv(c.NOMINAL_INERTIA_BODY)
    b = np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0])
    qp = StanceForceQP((1, 1, 1, 10, 10, 1), 1e-4, 0.45, 10.8, 1080.0, 108.0)
    return qp, (a, b, feet, np.array([True, False, False, True]),
                np.array([0.5, 0.0, 0.3, 0.1, 0.0, 0.0]))


@pytest.mark.parametrize("make", [_clf_qp, _stance_qp], ids=["clf_qp", "stance_qp"])
def test_every_robot_qp_returns_the_common_result(make):
    """What a tool needs of any robot's QP object: ``solve`` returns a QPResult whose
    ``problem`` re-solves (anywhere, with any solver) to the same answer."""
    qp, args = make()
    result = qp.solve(*args)
    assert isinstance(result, QPResult) and result.found
    assert isinstance(result.problem, QuadraticProgram) and result.problem is qp.problem
    kept = result.copy()
    assert kept.problem.violation(kept.x) < 1e-6
    np.testing.assert_array_equal(solve_qp(kept.problem).x, kept.x)
    np.testing.assert_allclose(solve_qp(kept.problem, "quadprog").x, kept.x, atol=1e-5)
    assert qp.solve(*args) is result  # one result object, rewritten each step


def test_in_place_qp_survives_pickling():
    import pickle

    in_place = _in_place(_box_qp())
    expected = in_place.solve().x.copy()
    clone = pickle.loads(pickle.dumps(in_place))
    assert clone.problem.lb.base is clone.blower  # views again, not copies
    clone.g[0] = 1.0  # unchanged value, written through the clone's own arrays
    np.testing.assert_array_equal(clone.solve().x, expected)
    assert clone.result.problem is clone.problem


def test_a_replaced_daqp_solve_is_called(monkeypatch):
    """Fault injection replaces ``daqp.solve``; the in-place path then goes through it."""
    import daqp

    calls = []
    real = daqp.solve

    def spy(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(daqp, "solve", spy)
    in_place = _in_place(_box_qp())
    assert in_place.solve().found and calls == [1]


def test_direct_call_matches_the_wrapper_bit_for_bit():
    """On this installation's daqp the C solver is called directly (checked against
    ``daqp.solve`` at first use); it gives the wrapper's answer exactly."""
    import daqp

    from resadapt.control.qp import daqp_direct_available

    rng = np.random.default_rng(3)
    for _ in range(20):
        root = rng.normal(size=(6, 6))
        qp = QuadraticProgram(H=root @ root.T + np.eye(6), g=rng.normal(size=6),
                              A=rng.normal(size=(4, 6)), lower=np.full(4, -np.inf),
                              upper=rng.uniform(-0.2, 0.2, 4), lb=-np.ones(6), ub=np.ones(6))
        in_place = _in_place(qp)
        result = in_place.solve()
        x, _, flag, _ = daqp.solve(*daqp_arrays(qp))
        assert result.found == (flag in (1, 2))
        if result.found:
            np.testing.assert_array_equal(result.x, x)
            assert (result.x is in_place._x) == daqp_direct_available()
