"""A quadruped described by its model file: the trot controller, the body read from the file.

:class:`FileQuadruped` is everything a robot other than the built-in A1 needs: a model file
and its name table (:class:`~.plant.ModelFile`), a nominal gait height, and optional changes
to the quadruped's settings. Its nominal body is read from the file
(:func:`~.body.body_from_plant`), its default settings are the quadruped's at that height with
each motor at the file's own limit, and :meth:`FileQuadruped.spec` is its
:class:`~resadapt.robots.spec.RobotSpec` (the quadruped's panels, tables and camera). The Go2
(``robots/go2``) is one; a TOML file (:mod:`.spec_file`) makes one with no Python.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from resadapt.robots.spec import RobotSpec, Scenario, scenario_table

from .body import QuadrupedBody, body_from_plant
from .config import QuadrupedConfig
from .plant import ModelFile
from .plant import load as load_plant
from .robot import QUADRUPED_CONTROLLERS, QuadrupedRobot

# Every quadruped controller: the residual and the baselines read the body's nominal model
# (``identification``'s prior, ``rff``'s reference wrench) or the plant's own (``oracle``).
FILE_CONTROLLERS = QUADRUPED_CONTROLLERS


def trot_scenarios(payloads_kg=(4, 8, 12, 15), step_kg: float = 8.0,
                   ramp_kg_s: float = 3.0) -> dict[str, Scenario]:
    """The quadruped's scenario set for another robot: no payload, fixed payloads, a payload
    step at 3 s, a payload ramp with unlimited torque, a push, the Kalman estimator."""
    return scenario_table(
        Scenario("no-payload", "trot at 0.5 m/s, no payload"),
        *(Scenario(f"payload-{m:g}kg", f"{m:g} kg fixed from the start",
                   {"payload.mass": f"{m:g}"}) for m in payloads_kg),
        Scenario("payload-step",
                 f"{step_kg:g} kg dropped onto the trot at t = 3 s (a sudden dynamics jump)",
                 {"payload.schedule": f"0:3,{step_kg:g}:5"}, duration_s=8.0),
        Scenario("payload-ramp", f"payload grows +{ramp_kg_s:g} kg/s from empty, unlimited "
                 "torque", {"payload.rate": f"{ramp_kg_s:g}", "torque_limit": "inf"}),
        Scenario("push", "a 0.1 s, 80 N forward shove at t = 2 s",
                 {"push.force": "80,0,0", "push.time": "2", "push.duration": "0.1"}),
        Scenario("kalman", "no payload, IMU + leg-odometry Kalman estimator with noisy sensors",
                 {"estimator": "kalman"}),
    )


@dataclass(frozen=True)
class FileQuadruped:
    """A quadruped robot from ``model``, trotting at ``height`` [m]; ``settings`` are ``--set``
    style changes to its defaults (key -> value)."""

    name: str
    model: ModelFile
    height: float
    settings: Mapping[str, Any] = field(default_factory=dict)
    controllers: tuple[str, ...] = FILE_CONTROLLERS

    @cached_property
    def body(self) -> QuadrupedBody:
        """The robot as the controller models it, read from the model file."""
        plant = load_plant(QuadrupedConfig(torque_limit=math.inf), self.model.path, 0.001,
                           self.model.names)
        return body_from_plant(plant, self.name, self.height)

    def default_config(self) -> QuadrupedConfig:
        """The quadruped's settings at this robot's height, ``torque_limit`` at its largest
        motor's limit (so each motor keeps the file's own), then ``settings``."""
        from resadapt.config import apply_overrides

        config = dataclasses.replace(QuadrupedConfig(), height=self.body.standing_height,
                                     torque_limit=float(self.body.torque_limits.max()))
        return apply_overrides(config, dict(self.settings)) if self.settings else config

    def build(self, config: QuadrupedConfig, controller: str, seed: int) -> QuadrupedRobot:
        return QuadrupedRobot(config, controller, seed, body=self.body, model=self.model,
                              name=self.name, controllers=self.controllers)

    def spec(self, description: str, scenarios: Mapping[str, Scenario] | None = None,
             paper_figure=None) -> RobotSpec:
        """This robot's :class:`RobotSpec`: the quadruped's, with its own name, settings,
        scenarios (default :func:`trot_scenarios`) and builder."""
        from resadapt.robots.quadruped import SPEC as QUADRUPED

        return dataclasses.replace(
            QUADRUPED, name=self.name, description=description,
            default_config=self.default_config, build=self.build,
            scenarios=trot_scenarios() if scenarios is None else scenarios,
            default_scenario="no-payload", controllers=self.controllers,
            paper_figure=paper_figure or QUADRUPED.paper_figure,
            bench_scenario=None, bench_step_us=None)
