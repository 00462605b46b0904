"""The privileged observation: what the simulator knows and the robot does not, for a critic or a teacher.

An env that observes its sensors (``observation="sensors"``, `FluidRollPrototype-v0`) hides the
true state, the physics and hardware drawn for the episode, and the commands still in the delay
line. A learner may use them where the robot never will: in the critic of an actor-critic
(asymmetric actor-critic), or in a teacher that a sensor-only student imitates. They are only
ever added by one of the two explicit wrappers here, never by an env itself:

* `PrivilegedObservation`: a Gymnasium wrapper around one FluidRoll env;
* `PrivilegedVecEnv`: a Stable-Baselines3 ``VecEnvWrapper`` around `FluidRollVecEnv`.

Both turn the observation into a ``Dict`` with two parts: ``"actor"``, the env's own observation,
unchanged (what the robot has), and ``"critic"``, the privileged vector below. A policy built for
them (`fluidroll_env.control.policies`) feeds its actor the ``"actor"`` part only.

The privileged vector (`privileged_names`), each entry of order one:

=====================  ============================================================  =============
entry                  quantity                                                      scaling
=====================  ============================================================  =============
``sin_phi, cos_phi``   the core's absolute angle φ = θ + γ (docs/model.md)           –
``theta_dot``          the carrier's rate θ̇ (rad/s)                                   ÷ 10
``gamma_dot``          the core's rate in the pipe γ̇ (rad/s)                          ÷ 10
``rod_position``       the rod's position D_L (m)                                      ÷ stroke length
``rod_velocity``       the rod's speed V_L (m/s)                                       ÷ 0.25
``stroke``             the stroke direction s                                         –
``time``               the time since the episode began (s)                           ÷ episode length
``slope_angle``        the ground's slope under the carrier α (rad)                    –
``motor_torque``       the step's mean motor torque (N·m)                              ÷ max_torque
``gyro_bias``          the gyro's bias of the episode (rad/s)                          ÷ 0.1
``command_1…3``        the commands issued 1, 2, 3 steps ago (the delay line)          –
``<randomized name>``  each value ``randomize`` drew for the episode                   to [−1, 1] over its range
=====================  ============================================================  =============

Values are clipped to ±10 (the space's bounds).
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from ..physics.observation import GAMMA_DOT_SCALE, ROD_VELOCITY_SCALE, THETA_DOT_SCALE
from .core import FluidRollCore
from .registry import episode_steps

__all__ = ["ACTOR", "CRITIC", "COMMAND_HISTORY", "PRIVILEGED_STATE", "privileged_names", "PrivilegedLayout",
           "PrivilegedObservation", "PrivilegedVecEnv", "privileged_space"]

ACTOR = "actor"
"""The key of what the robot has: the env's own observation."""
CRITIC = "critic"
"""The key of the privileged vector."""
COMMAND_HISTORY = 3
"""Commands of the delay line in the privileged vector (a latency of up to 35 ms is under 2 control steps)."""
PRIVILEGED_STATE = ("sin_phi", "cos_phi", "theta_dot", "gamma_dot", "rod_position", "rod_velocity", "stroke", "time",
                    "slope_angle", "motor_torque", "gyro_bias")
"""The privileged entries read from the state, before the commands and the randomised values."""
BOUND = 10.0
GYRO_BIAS_SCALE = 0.1


def privileged_names(core: FluidRollCore) -> tuple[str, ...]:
    """The names of the privileged vector's entries for the robots of ``core`` (in order)."""
    return (*PRIVILEGED_STATE, *(f"command_{k + 1}" for k in range(COMMAND_HISTORY)),
            *(name for name, _, _ in core.randomize))


def privileged_space(core: FluidRollCore) -> spaces.Box:
    """The Box of the privileged vector of ``core``'s robots."""
    n = len(privileged_names(core))
    return spaces.Box(-BOUND, BOUND, (n,), np.float32)


class PrivilegedLayout:
    """Builds the privileged vectors of a core's robots from state quantities in ``infos()``'s form.

    The episode's constants (the drawn values and the gyro's bias) are read with `constants` at
    each episode's start and kept by the caller, so that the vector of a finished episode's final
    state, which the core has already replaced by the next episode, is still that episode's.
    """

    def __init__(self, core: FluidRollCore, max_episode_steps: int | None = None):
        self.core = core
        steps = episode_steps(core.task, core.settings.dt) if max_episode_steps is None else int(max_episode_steps)
        self.horizon = steps * core.settings.dt
        self.stroke_length = float(core.sim.params.stroke_length)
        self.max_torque = float(core.settings.max_torque)
        self.names = privileged_names(core)
        lows = np.array([low for _, low, _ in core.randomize], dtype=np.float64)
        highs = np.array([high for _, _, high in core.randomize], dtype=np.float64)
        self._mid = 0.5 * (lows + highs)
        self._half = np.where(highs > lows, 0.5 * (highs - lows), 1.0)

    def constants(self, rows=None) -> np.ndarray:
        """(n, 1 + k) the gyro's bias and the k drawn values of robots ``rows`` (default: all), scaled."""
        rows = np.arange(self.core.num_robots) if rows is None else np.asarray(rows)
        hardware = self.core.sim.hardware
        bias = np.zeros(len(rows)) if hardware is None else hardware.bias[rows] / GYRO_BIAS_SCALE
        drawn = (self.core.drawn[rows] - self._mid) / self._half if self.core.randomize else np.zeros((len(rows), 0))
        return np.concatenate([bias[:, None], drawn], axis=1)

    def vectors(self, quantities: Mapping, constants: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """(n, P) float32 privileged vectors.

        Args:
            quantities: ``theta``, ``gamma``, ``theta_dot``, ``gamma_dot``, ``rod_position``,
                ``rod_velocity``, ``stroke``, ``time``, ``slope_angle``, ``motor_torque``, each (n,)
                (the form of `FluidRollCore.infos` and of a final info).
            constants: (n, 1 + k) from `constants`.
            commands: (n, `COMMAND_HISTORY`) the last commands issued, newest first.
        """
        q = {k: np.atleast_1d(np.asarray(quantities[k], dtype=np.float64))
             for k in ("theta", "gamma", "theta_dot", "gamma_dot", "rod_position", "rod_velocity", "stroke", "time",
                       "slope_angle", "motor_torque")}
        phi = q["theta"] + q["gamma"]
        state = np.stack([np.sin(phi), np.cos(phi), q["theta_dot"] / THETA_DOT_SCALE, q["gamma_dot"] / GAMMA_DOT_SCALE,
                          q["rod_position"] / self.stroke_length, q["rod_velocity"] / ROD_VELOCITY_SCALE, q["stroke"],
                          q["time"] / self.horizon, q["slope_angle"], q["motor_torque"] / self.max_torque], axis=1)
        out = np.concatenate([state, constants[:, :1], commands, constants[:, 1:]], axis=1)
        return np.clip(out, -BOUND, BOUND).astype(np.float32)


def _dict_space(actor: spaces.Space, core: FluidRollCore) -> spaces.Dict:
    return spaces.Dict({ACTOR: actor, CRITIC: privileged_space(core)})


class PrivilegedObservation(gym.Wrapper):
    """One FluidRoll env whose observation is ``{"actor": the env's observation, "critic": the privileged vector}``.

    Example:
        >>> import gymnasium as gym
        >>> env = PrivilegedObservation(gym.make("FluidRollPrototype-v0"))
        >>> obs, info = env.reset(seed=0)
        >>> sorted(obs), obs["actor"].shape
        (['actor', 'critic'], (9,))
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        core = getattr(env.unwrapped, "core", None)
        if not isinstance(core, FluidRollCore) or core.num_robots != 1:
            raise ValueError(f"PrivilegedObservation wraps one FluidRoll env, not {env.unwrapped!r}")
        steps = env.spec.max_episode_steps if env.spec is not None else None
        self.layout = PrivilegedLayout(core, steps)
        self.observation_space = _dict_space(env.observation_space, core)
        self._commands = np.zeros((1, COMMAND_HISTORY))
        self._constants = None

    def _observe(self, obs) -> dict:
        critic = self.layout.vectors(self.layout.core.infos(), self._constants, self._commands)[0]
        return {ACTOR: obs, CRITIC: critic}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._commands[:] = 0.0
        self._constants = self.layout.constants()
        return self._observe(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._commands = np.roll(self._commands, 1, axis=1)
        self._commands[0, 0] = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        return self._observe(obs), reward, terminated, truncated, info


class PrivilegedVecEnv(VecEnvWrapper):
    """`FluidRollVecEnv` with Dict observations ``{"actor": ..., "critic": privileged vector}`` (SB3's VecEnv form).

    An episode's ``terminal_observation`` gets the same two parts: the privileged vector of its
    final state, with that episode's constants and commands.
    """

    def __init__(self, venv):
        from .sb3 import FluidRollVecEnv

        if not isinstance(venv, FluidRollVecEnv):
            raise ValueError(f"PrivilegedVecEnv wraps a FluidRollVecEnv (make_sb3_env(..., monitor=False)), "
                             f"not {type(venv).__name__}; put VecMonitor and other wrappers outside it")
        core = venv.venv.core
        self.layout = PrivilegedLayout(core, venv.venv.max_episode_steps)
        super().__init__(venv, observation_space=_dict_space(venv.observation_space, core))
        self._commands = np.zeros((venv.num_envs, COMMAND_HISTORY))
        self._constants = self.layout.constants()
        self._actions = None

    def reset(self):
        obs = self.venv.reset()
        self._commands[:] = 0.0
        self._constants = self.layout.constants()
        return {ACTOR: obs, CRITIC: self.layout.vectors(self.layout.core.infos(), self._constants, self._commands)}

    def step_async(self, actions) -> None:
        self.venv.step_async(actions)
        self._actions = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs), -1.0, 1.0)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._commands = np.roll(self._commands, 1, axis=1)
        self._commands[:, 0] = self._actions
        done = np.flatnonzero(dones)
        if len(done):
            final = {k: np.array([infos[i][k] for i in done]) for k in
                     ("theta", "gamma", "theta_dot", "gamma_dot", "rod_position", "rod_velocity", "stroke", "time",
                      "slope_angle", "motor_torque")}
            critic = self.layout.vectors(final, self._constants[done], self._commands[done])
            for j, i in enumerate(done):
                infos[i]["terminal_observation"] = {ACTOR: infos[i]["terminal_observation"], CRITIC: critic[j]}
            self._commands[done] = 0.0
            self._constants[done] = self.layout.constants(done)
        return {ACTOR: obs, CRITIC: self.layout.vectors(self.layout.core.infos(), self._constants, self._commands)}, \
            rewards, dones, infos
