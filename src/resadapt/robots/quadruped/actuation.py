"""The motors: the torque command clipped at each joint's limit, and the motor inputs.

The robot's actuation buffer (see :mod:`.packed`) holds the limits, the command as issued and
the torque applied (12 each); the controller's last kernel fills it in the same call as the leg
torques (:meth:`~.controller.TrotController.drive`).
"""

from __future__ import annotations

from ._jit import kernel
from .packed import offsets

A_LIMITS, A_CMD, A_TAU, A_SIZE = offsets(12, 12, 12)


@kernel
def actuate(tau_cmd, limits, out_cmd, out_tau, out_ctrl):
    """Keep the command, clip joint i at +-``limits[i]`` [N m] (the motors), and set the motor
    inputs. A NaN command stays NaN (the fall detector sees it)."""
    for i in range(tau_cmd.shape[0]):
        v = tau_cmd[i]
        out_cmd[i] = v
        limit = limits[i]
        if v < -limit:
            v = -limit
        elif v > limit:
            v = limit
        out_tau[i] = v
        out_ctrl[i] = v


@kernel
def actuate_at(tau_cmd, act, out_ctrl):
    """:func:`actuate` with the limits and outputs in the actuation buffer ``act`` (``A_*``)."""
    actuate(tau_cmd, act[A_LIMITS:A_LIMITS + 12], act[A_CMD:A_CMD + 12], act[A_TAU:A_TAU + 12],
            out_ctrl)
