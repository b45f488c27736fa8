"""The push: a force on one body inside its time window only, set from --set, recorded."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from resadapt.config import apply_overrides
from resadapt.errors import ConfigError
from resadapt.sim.loop import run_loop
from resadapt.sim.push import PushConfig, Pusher

BOX = """<mujoco><option timestep="0.001" gravity="0 0 0"/><worldbody>
<body name="box"><freejoint/><geom type="box" size=".1 .1 .1" mass="2"/></body>
</worldbody></mujoco>"""


def test_force_only_inside_the_window_and_the_impulse_arrives():
    model = mujoco.MjModel.from_xml_string(BOX)
    data = mujoco.MjData(model)
    pusher = Pusher(PushConfig(force=(10.0, 0.0, -4.0), time=0.05, duration=0.1), model, "box")
    applied = []
    while data.time < 0.3 - 1e-12:
        pusher.apply(data)
        applied.append((data.time, pusher.force.copy()))
        mujoco.mj_step(model, data)
    on = [f for t, f in applied if 0.05 <= t < 0.15]
    off = [f for t, f in applied if not 0.05 <= t < 0.15]
    assert len(on) in (99, 100, 101) and all(np.array_equal(f, [10, 0, -4]) for f in on)
    assert all(not f.any() for f in off)
    # momentum = impulse: 2 kg gets 10 N x 0.1 s -> 0.5 m/s along x, -0.2 m/s along z
    np.testing.assert_allclose(data.qvel[:3], [0.5, 0.0, -0.2], atol=0.006)
    assert PushConfig(force=(3.0, 4.0, 0.0), duration=0.2).impulse_n_s == pytest.approx(1.0)


@pytest.mark.parametrize("key,value", [("push", "1,2"), ("push.duration", "0"),
                                       ("push.time", "-1"), ("push.force", "1,nan,0")])
def test_bad_push_values_are_config_errors(key, value):
    from resadapt.robots.biped import SPEC

    with pytest.raises(ConfigError):
        apply_overrides(SPEC.default_config(), {key: value})


def test_group_shorthand_sets_the_force_and_keeps_time_and_duration():
    from resadapt.robots.quadruped import SPEC

    config = apply_overrides(SPEC.default_config(), {"push": "0,40,0", "push.time": "1.5"})
    assert config.push == PushConfig(force=(0.0, 40.0, 0.0), time=1.5, duration=0.1)
    assert config.push.enabled and not SPEC.default_config().push.enabled


@pytest.mark.parametrize("robot,sets,axis", [
    ("biped", {"push": "80,0,0", "push.time": "0.2"}, 0),
    ("quadruped", {"push": "0,30,0", "push.time": "0.2"}, 1),
])
def test_robots_apply_record_and_feel_the_push(robot, sets, axis):
    from resadapt.robots import get_robot

    spec = get_robot(robot)
    pushed = run_loop(spec.build(apply_overrides(spec.default_config(), sets), "nominal", 0), 0.5)
    calm = run_loop(spec.build(spec.default_config(), "nominal", 0), 0.5)
    t, force = pushed.series["t"], pushed.series["push_force"]
    inside = (t >= 0.2 + 0.005) & (t < 0.3 - 0.005)
    assert force.shape == (len(t), 3)
    assert np.all(force[inside, axis] > 0) and not force[(t < 0.19) | (t > 0.31)].any()
    assert not calm.series["push_force"].any()
    # the body moved: along the push, the pushed run is faster by the end of the push
    speed = {"biped": "hip_vx", "quadruped": "vy"}[robot]
    end = np.searchsorted(t, 0.3)
    assert pushed.series[speed][end] - calm.series[speed][end] > 0.05
