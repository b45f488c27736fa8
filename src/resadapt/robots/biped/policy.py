"""A learned torque added to the CLF-QP's: the comparison method of the paper (its ref. [30]).

The commanded input is ``u_QP(x) + s a(x)`` (stance order), ``a`` in [-1, 1]^4 the action of
a policy, ``s`` its action scale [N m], the sum clipped at the torque limit. The QP's
smoothing term then compares with the torque the motors actually got (``qp.u_prev``).

:class:`PolicyController` is the nominal :class:`~resadapt.robots.biped.controller.
BipedController` with that addition: the ``rl`` controller of ``resadapt run`` (its
``policy``: a trained :class:`Policy`, ``rl.policy``) and the controller inside the
Gymnasium environment (``policy`` None: the environment sets the action of each step with
:meth:`PolicyController.apply_action`).

The policy sees :func:`observe` of the joint readings: the planar state without the hip's
forward position (walking is invariant to it, and it grows without bound over a run), with
the legs in stance order, so that one policy serves both stances (the gait is symmetric).

:func:`load_policy` reads a policy written by ``resadapt train rl``: ``policy.zip`` (the
stable-baselines3 PPO model) and ``policy.json`` beside it (its action scale and
observation layout). It needs the ``rl`` extra (torch, stable-baselines3); inference runs in
numpy on the network's weights (the deterministic action: the Gaussian's mean, clipped).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from resadapt.errors import ConfigError
from resadapt.robots.biped import constants as C
from resadapt.robots.biped.controller import BipedController
from resadapt.robots.biped.gait import Gait
from resadapt.robots.biped.scenarios import BipedConfig

OBSERVATION = "z,pitch,q_stance_hip,q_stance_knee,q_swing_hip,q_swing_knee,+rates(x first)"
OBS_SIZE = 13
# qpos/qvel indices in stance order: z, pitch, stance hip/knee, swing hip/knee (q: no x)
_Q_RIGHT = np.array([1, 2, 3, 4, 5, 6])
_Q_LEFT = np.array([1, 2, 5, 6, 3, 4])
_QD_RIGHT = np.array([0, 1, 2, 3, 4, 5, 6])
_QD_LEFT = np.array([0, 1, 2, 5, 6, 3, 4])

# Fixed observation scaling (``env.normalize_obs``): (obs - OBS_CENTER) / OBS_SCALE. Measured:
# the mean and the standard deviation of each observation over 2 s of the nominal controller
# walking the nominal plant (rounded; the standard deviations of z, pitch and the stance knee
# raised to 0.02 rad/m, of the rates to 0.2/s, so no input is amplified beyond 50x). Raw,
# the 4 rad/s swing rates vary 300x more than the torso pitch and the hip height, the two
# a fall shows in first, and a randomly initialised network barely sees those two.
OBS_CENTER = np.array([0.771, 0.197, -0.464, 0.505, -0.523, 0.905,
                       0.726, 0.002, -0.005, 0.918, 0.021, -0.89, 0.045])
OBS_SCALE = np.array([0.02, 0.02, 0.091, 0.02, 0.189, 0.226,
                      0.2, 0.2, 0.26, 0.366, 0.66, 1.639, 4.142])

# The shipped policy (``resadapt train rl``; the command is in docs/rl.md).
DEFAULT_POLICY = Path(__file__).parent / "data" / "rl_mass2x_policy.zip"


def observe(q: np.ndarray, qd: np.ndarray, stance: int, out: np.ndarray | None = None
            ) -> np.ndarray:
    """The policy's observation (:data:`OBS_SIZE`): q without x, then qd, legs in stance
    order [stance hip, stance knee, swing hip, swing knee]."""
    out = np.empty(OBS_SIZE) if out is None else out
    if stance == C.RIGHT:
        out[:6] = q[_Q_RIGHT]
        out[6:] = qd[_QD_RIGHT]
    else:
        out[:6] = q[_Q_LEFT]
        out[6:] = qd[_QD_LEFT]
    return out


class Policy:
    """A tanh MLP's deterministic action in numpy: ``clip(W_n tanh(... tanh(W_1 o + b_1)) +
    b_n, -1, 1)`` (``o`` scaled by :data:`OBS_CENTER`, :data:`OBS_SCALE` first when
    ``normalize_obs``, as in training). ``layers``: (weight, bias) pairs, hidden layers
    first; ``action_scale`` [N m] per unit action; ``action_repeat`` control periods each
    action is held (as in training); ``source`` where it came from (shown in errors)."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], action_scale: float,
                 source: str = "", action_repeat: int = 1, normalize_obs: bool = False):
        self.normalize_obs = bool(normalize_obs)
        self.layers = [(np.ascontiguousarray(w, dtype=float), np.asarray(b, dtype=float))
                       for w, b in layers]
        self.action_scale = float(action_scale)
        self.action_repeat = int(action_repeat)
        self.source = source
        if self.layers[0][0].shape[1] != OBS_SIZE or self.layers[-1][0].shape[0] != 4:
            raise ConfigError(f"policy {source} maps {self.layers[0][0].shape[1]} observations "
                              f"to {self.layers[-1][0].shape[0]} actions; the biped's take "
                              f"{OBS_SIZE} to 4")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        h = (obs - OBS_CENTER) / OBS_SCALE if self.normalize_obs else obs
        for w, b in self.layers[:-1]:
            h = np.tanh(w @ h + b)
        w, b = self.layers[-1]
        return np.clip(w @ h + b, -1.0, 1.0)


def policy_from_sb3(model, action_scale: float, source: str = "",
                    action_repeat: int = 1, normalize_obs: bool = False) -> Policy:
    """The deterministic part of a stable-baselines3 ``ActorCriticPolicy`` with a tanh MLP
    (``model``: the PPO model or its ``policy``) as a numpy :class:`Policy`."""
    import torch

    policy = getattr(model, "policy", model)
    modules = list(policy.mlp_extractor.policy_net) + [policy.action_net]
    layers = []
    for m in modules:
        if isinstance(m, torch.nn.Linear):
            layers.append((m.weight.detach().cpu().numpy().astype(float),
                           m.bias.detach().cpu().numpy().astype(float)))
        elif not isinstance(m, torch.nn.Tanh):
            raise ConfigError(f"policy {source}: layer {type(m).__name__} is not supported "
                              "(a tanh MLP is)")
    return Policy(layers, action_scale, source, action_repeat, normalize_obs)


def metadata_path(policy_path: Path) -> Path:
    return policy_path.with_suffix(".json")


def load_policy(path: str | Path = "") -> Policy:
    """The policy at ``path`` (``""``: the shipped :data:`DEFAULT_POLICY`); a missing or
    unreadable file, or a missing ``rl`` extra, raises ConfigError in one line."""
    path = Path(path) if str(path) else DEFAULT_POLICY
    if not path.is_file():
        raise ConfigError(f"rl.policy {str(path)!r}: no such file (a policy.zip written by "
                          "`resadapt train rl`)")
    meta_file = metadata_path(path)
    try:
        meta = json.loads(meta_file.read_text())
        scale = float(meta["action_scale"])
        repeat = int(meta.get("action_repeat", 1))
        normalize = bool(meta.get("normalize_obs", False))
        layout = meta["observation"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"rl.policy {str(path)!r}: its metadata {meta_file.name} is missing "
                          f"or unreadable ({type(exc).__name__})") from exc
    if layout != OBSERVATION:
        raise ConfigError(f"rl.policy {str(path)!r} observes {layout!r}; this controller gives "
                          f"{OBSERVATION!r}")
    try:
        from stable_baselines3 import PPO
    except ImportError as exc:
        raise ConfigError("the rl controller needs the rl extra (pip install "
                          "'resadapt[rl]': torch, stable-baselines3)") from exc
    try:
        model = PPO.load(str(path), device="cpu")
    except Exception as exc:  # a zip of something else: SB3 raises many kinds
        detail = " ".join(str(exc).split())[:120] or type(exc).__name__
        raise ConfigError(f"rl.policy {str(path)!r} is not a stable-baselines3 PPO model: "
                          f"{detail}") from exc
    return policy_from_sb3(model, scale, str(path), repeat, normalize)


class PolicyController(BipedController):
    """The nominal CLF-QP plus ``action_scale`` x a policy's action (see module).

    ``policy`` None: no action of its own (the environment applies one per step with
    :meth:`apply_action`). ``u_qp`` keeps the QP's own torque (stance order) of the step,
    ``action`` the last action.
    """

    def __init__(self, config: BipedConfig, gait: Gait, policy: Policy | None = None,
                 action_scale: float | None = None):
        super().__init__(config, gait)
        self.policy = policy
        if action_scale is None:
            action_scale = policy.action_scale if policy is not None else 0.0
        self.action_scale = float(action_scale)
        self.u_qp = np.zeros(4)
        self.action = np.zeros(4)
        self._held = np.zeros(4)
        self._hold = 0  # control periods the held action still applies
        self._obs = np.empty(OBS_SIZE)

    def update(self, q: np.ndarray, qd: np.ndarray, fresh: bool = True) -> np.ndarray:
        torque = super().update(q, qd, fresh)
        self.u_qp[:] = self.u
        policy = self.policy
        if policy is not None:
            if self._hold == 0:
                self._held[:] = policy(observe(q, qd, self.stance, self._obs))
                self._hold = policy.action_repeat
            self._hold -= 1
            self.apply_action(self._held)
        else:
            self.action[:] = 0.0
        return torque

    def apply_action(self, action: np.ndarray) -> np.ndarray:
        """This step's torques become ``clip(u_QP + action_scale action, +-limit)`` (action
        clipped to [-1, 1]); an all-zero action leaves the QP's torques untouched. Returns the
        motor torques (the array ``update`` returned)."""
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        self.action[:] = a
        if not a.any():
            self.u[:] = self.u_qp
        else:
            limit = self.config.torque_limit
            np.clip(self.u_qp + self.action_scale * a, -limit, limit, out=self.u)
        self.qp.u_prev[:] = self.u  # the smoothing term compares with what the motors got
        u, torque = self.u, self.torque
        if self.stance == C.RIGHT:
            torque[:] = u
        else:
            torque[:] = u[[2, 3, 0, 1]]
        return torque
