"""Residual policies: a learned, bounded correction added to a classical controller's command.

A residual policy drives with

    u = clip(u_base + scale · clip(a, −1, 1), −1, 1)

where u_base is the command of a classical controller (``residual``: ``pd``, ``pd-raw`` or
``pd-estimator``, with their options) and a the policy's action. The policy observes the env's
observation, then u_base, then, for a controller that runs the particle filter (``pd`` on an env
that observes its sensors, ``pd-estimator``), the filter's estimate of the state observation (7
entries, `fluidroll_env.control.estimator`): `ResidualDriver.features`. With a = 0 it *is* the
classical controller, bit for bit, and `ResidualActorCriticPolicy` starts with a mean action of
exactly 0, so training starts from the classical answer and searches around it; the correction
can never exceed ``scale``.

`ResidualDriver` runs the classical controller of one robot; `ResidualVecEnv` presents an SB3
``VecEnv`` of FluidRoll robots to the policy that corrects them (the training side); `SB3Agent`
replays a trained residual policy with a driver of its own, built from the spec saved in the model.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from ..envs.core import FluidRollCore
from ..envs.privileged import ACTOR
from .pd import PDController
from .pd_spec import make_pd
from .planning import core_of

__all__ = ["RESIDUAL_KINDS", "check_residual", "combine", "ResidualDriver", "ResidualVecEnv"]

RESIDUAL_KINDS = ("pd", "pd-raw", "pd-estimator")
"""The classical controllers a residual policy corrects (their spec's kind; options allowed)."""
ESTIMATE_SIZE = 7


def check_residual(residual, scale) -> None:
    """Raise ``ValueError`` naming ``residual`` or ``residual_scale`` unless they make a residual policy."""
    if not isinstance(residual, str) or residual.partition(":")[0] not in RESIDUAL_KINDS:
        raise ValueError(f"residual must be a controller spec of kind {', '.join(RESIDUAL_KINDS)} "
                         f"(e.g. 'pd-raw' or 'pd:kp=2'), got {residual!r}")
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and 0 < scale <= 2):
        raise ValueError(f"residual_scale must be a number in (0, 2] (the largest correction, as a fraction of the "
                         f"full command), got {scale!r}")


def combine(base: float, correction, scale: float) -> np.ndarray:
    """The command clip(``base`` + ``scale`` · clip(``correction``, −1, 1), −1, 1), shape (1,), float32."""
    a = float(np.clip(np.asarray(correction, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
    return np.array([min(max(float(base) + scale * a, -1.0), 1.0)], dtype=np.float32)


class ResidualDriver:
    """The classical controller ``residual`` (a spec) of one robot, as a residual policy sees it.

    Call `reset` at each episode, `base` with each observation (it returns u_base and the
    features the policy observes beside the observation), then `issue` with the policy's
    correction: it returns the command to send and tells the controller (its estimator predicts
    with the command actually sent).
    """

    def __init__(self, residual: str, scale: float, seed: int = 0):
        check_residual(residual, scale)
        self.spec = residual
        self.scale = scale
        self.controller: PDController = make_pd(residual, seed=seed)
        self._base = 0.0

    def estimates(self, env=None) -> bool:
        """Whether the controller runs the particle filter: on ``env``, or as at its last `reset`."""
        if env is None:
            return self.controller.source == "estimator"
        requested = self.controller.requested
        return requested == "estimator" or (requested == "auto" and core_of(env).settings.observation == "sensors")

    def reset(self, env) -> None:
        self.controller.reset(env)

    def feature_size(self, env=None) -> int:
        """Entries `base` adds to the observation (on ``env``, or as at the last `reset`): u_base, and the
        filter's estimate if it runs one."""
        return 1 + (ESTIMATE_SIZE if self.estimates(env) else 0)

    def base(self, obs, info=None) -> tuple[float, np.ndarray]:
        """``(u_base, features)`` for the observation ``obs`` of this step."""
        action = self.controller.act(np.asarray(obs), info if info is not None else {})
        self._base = float(action[0])
        features = [np.array([self._base], dtype=np.float32)]
        if self.estimates():
            features.append(np.asarray(self.controller.filter.estimate()[:ESTIMATE_SIZE], dtype=np.float32))
        return self._base, np.concatenate(features)

    def issue(self, correction) -> np.ndarray:
        """The command to send for the policy's action ``correction`` (in [−1, 1]) on this step's u_base."""
        command = combine(self._base, correction, self.scale)
        self.controller.issued(command)
        return command


class _RowEnv:
    """What a classical controller reads at `reset` from one robot of a vector env: the shared settings,
    nominal parameters, task and randomisation ranges of its core (never a robot's state)."""

    def __init__(self, core: FluidRollCore, dt: float, max_torque: float):
        self.core = core
        self.unwrapped = self
        self.task = core.task
        self.params = core.sim.params
        self.settings = core.settings
        self.dt = dt
        self.max_torque = max_torque


class ResidualVecEnv(VecEnvWrapper):
    """An SB3 ``VecEnv`` of FluidRoll robots seen by a residual policy.

    Wraps a `FluidRollVecEnv` (or the `PrivilegedVecEnv` around one): each robot gets its own
    `ResidualDriver` (robot i seeded ``seed + i``), the observation gets the driver's features
    appended (to the ``"actor"`` part of a privileged observation), and an action is the
    correction: the robot receives ``driver.issue(action)``.
    """

    def __init__(self, venv, residual: str, scale: float, seed: int = 0):
        from ..envs.privileged import PrivilegedVecEnv
        from ..envs.sb3 import FluidRollVecEnv

        inner = venv.venv if isinstance(venv, PrivilegedVecEnv) else venv
        if not isinstance(inner, FluidRollVecEnv):
            raise ValueError(f"ResidualVecEnv wraps a FluidRollVecEnv (or the PrivilegedVecEnv of one), not "
                             f"{type(venv).__name__}; put VecMonitor and other wrappers outside it")
        core = inner.venv.core
        self._row_env = _RowEnv(core, core.settings.dt, core.settings.max_torque)
        self.drivers = [ResidualDriver(residual, scale, seed=seed + i) for i in range(venv.num_envs)]
        for driver in self.drivers:
            driver.reset(self._row_env)
        self.privileged = isinstance(venv.observation_space, spaces.Dict)
        actor = venv.observation_space[ACTOR] if self.privileged else venv.observation_space
        k = self.drivers[0].feature_size()
        low = np.concatenate([actor.low, -np.full(k, 10.0, dtype=np.float32)]).astype(np.float32)
        high = np.concatenate([actor.high, np.full(k, 10.0, dtype=np.float32)]).astype(np.float32)
        box = spaces.Box(low, high, dtype=np.float32)
        space = spaces.Dict({**venv.observation_space.spaces, ACTOR: box}) if self.privileged else box
        super().__init__(venv, observation_space=space)

    def _augment(self, obs, rows) -> None:
        """Append each robot's features to its observation (in place of ``obs``'s actor part)."""
        actor = obs[ACTOR] if self.privileged else obs
        out = self._actor
        for i in rows:
            _, features = self.drivers[i].base(actor[i])
            out[i, :actor.shape[1]] = actor[i]
            out[i, actor.shape[1]:] = features

    def _observation(self, obs):
        actor = self._actor.copy()
        return {**obs, ACTOR: actor} if self.privileged else actor

    def reset(self):
        obs = self.venv.reset()
        actor = obs[ACTOR] if self.privileged else obs
        self._actor = np.zeros((self.num_envs, self.observation_space[ACTOR].shape[0] if self.privileged
                                else self.observation_space.shape[0]), dtype=np.float32)
        for driver in self.drivers:
            driver.reset(self._row_env)
        self._augment(obs, range(len(actor)))
        return self._observation(obs)

    def step_async(self, actions) -> None:
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        commands = np.array([self.drivers[i].issue(actions[i])[0] for i in range(self.num_envs)], dtype=np.float32)
        self.venv.step_async(commands.reshape(self.num_envs, 1))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        width = self._actor.shape[1]
        for i in np.flatnonzero(dones):
            # The finished episode's last observation, with its driver's features on it; then a new episode.
            terminal = infos[i]["terminal_observation"]
            actor = terminal[ACTOR] if self.privileged else terminal
            extended = np.zeros(width, dtype=np.float32)
            extended[:actor.shape[0]] = actor
            extended[actor.shape[0]:] = self.drivers[i].base(actor)[1]
            infos[i]["terminal_observation"] = {**terminal, ACTOR: extended} if self.privileged else extended
            self.drivers[i].reset(self._row_env)
        self._augment(obs, range(self.num_envs))
        return self._observation(obs), rewards, dones, infos
