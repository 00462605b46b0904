"""The batched simulator behind every FluidRoll environment.

`FluidRollSimulator` holds N robots (state, parameters, clock, counters, task
variables) and steps them together through the compiled integrator. The
Gymnasium single env is a simulator of one robot, the vector env a simulator
of N, the SB3 adapter a reshaping of the vector env; they differ only in how
they present arrays, so they agree by construction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from .dynamics import (
    _JIT,
    GAMMA,
    GAMMA_DOT,
    ROD_POSITION,
    ROD_VELOCITY,
    STATE_SIZE,
    STROKE,
    THETA,
    THETA_DOT,
    params_matrix,
    rest_state,
)
from .integrate import DEFAULT_SETTINGS, IntegratorSettings, advance_one, run_rows
from .params import P_BODY_RADIUS, P_STROKE_LENGTH, FluidRollParams, kernel_parameters, randomization_ranges
from .tasks import Task, make_task

__all__ = [
    "FluidRollSimulator", "OBSERVATION_NAMES",
    "STATE_OPTION_KEYS", "MAX_START_RATE", "parse_reset_options",
]

# Observation entries and the constants that scale them to order one.
OBSERVATION_NAMES = (
    "sin_phi", "cos_phi", "theta_dot", "gamma_dot", "rod_position", "rod_velocity", "stroke",
)
THETA_DOT_SCALE = 10.0  # rad/s per unit of observation
GAMMA_DOT_SCALE = 10.0  # rad/s per unit of observation
ROD_VELOCITY_SCALE = 0.25  # m/s per unit of observation
BASE_LOW = np.array([-1.0, -1.0, -10.0, -10.0, 0.0, -10.0, -1.0], dtype=np.float32)
BASE_HIGH = np.array([1.0, 1.0, 10.0, 10.0, 1.0, 10.0, 1.0], dtype=np.float32)

STATE_OPTION_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot")
MAX_START_RATE = 50.0
"""Largest |θ̇(0)| and |γ̇(0)| (rad/s) that ``reset(options={"state": ...})`` accepts."""

@njit(**_JIT)
def _observe(states, param_matrix, low, high, out):
    """Write the base observation of every robot into ``out`` (N, 7) float32, clipped to bounds."""
    for i in range(states.shape[0]):
        s = states[i]
        phi = s[THETA] + s[GAMMA]
        out[i, 0] = math.sin(phi)
        out[i, 1] = math.cos(phi)
        out[i, 2] = s[THETA_DOT] / THETA_DOT_SCALE
        out[i, 3] = s[GAMMA_DOT] / GAMMA_DOT_SCALE
        out[i, 4] = s[ROD_POSITION] / param_matrix[i, P_STROKE_LENGTH]
        out[i, 5] = s[ROD_VELOCITY] / ROD_VELOCITY_SCALE
        out[i, 6] = s[STROKE]
        for k in range(7):
            out[i, k] = min(max(out[i, k], low[k]), high[k])


@njit(**_JIT)
def _step_rows(states, actions, params, passes, prev_theta, time, circulations, motor_torque,
               max_torque, dt, method, h_max, rtol, atol):
    """One control step of every robot, with its bookkeeping (the simulator's inner loop)."""
    for i in range(states.shape[0]):
        prev_theta[i] = states[i, THETA]
        torque = actions[i] * max_torque
        k = advance_one(states[i], torque, dt, params[i], method, h_max, rtol, atol)
        passes[i] = k
        motor_torque[i] = torque
        if k >= 0:  # a failed step is undone: the clock and the counter stay
            time[i] += dt
            circulations[i] += k


def check_positive(name: str, value, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        rule = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {rule}, got {value!r}")
    return value


def as_params(params) -> FluidRollParams:
    """Accept a `FluidRollParams`, a mapping of field overrides, or None (the defaults)."""
    if params is None:
        return FluidRollParams()
    if isinstance(params, FluidRollParams):
        return params
    if isinstance(params, Mapping):
        return FluidRollParams().replace(**dict(params))
    raise ValueError(f"params must be a FluidRollParams or a mapping of its fields, got {type(params).__name__}")


class FluidRollSimulator:
    """N fluid-actuated rolling robots, stepped together under zero-order-hold torques.

    Args:
        num_robots: batch size N.
        params: `FluidRollParams` (or a mapping of field overrides) shared by all robots.
        task: the `Task` (or its name: "distance", "speed", "goal") that defines observation
            extras, reward terms and termination.
        dt: control step (s).
        max_torque: motor torque at action 1 (N·m).
        ctrl_cost_weight: weight of the torque cost (reward units per s at |a| = 1).
        reset_noise_scale: half-width of the uniform noise on φ (rad), θ̇ and γ̇ (rad/s) at reset.
        integrator: `IntegratorSettings`.
        randomize: domain randomisation: None, ``"standard"`` (±10 % on the masses, the
            viscosity and the screw efficiency) or a dict ``{field: (low, high)}`` or
            ``{field: relative half-width}`` (see `params.randomization_ranges`); each robot draws
            its parameters at every reset from its own generator.

    Attributes (arrays with one row per robot): ``states`` (N, 7) float64 in the column
    order of `fluidroll_env.dynamics`; ``time`` (s); ``motor_torque`` (N·m) of the last step;
    ``circulations``, passes over the top since reset; ``task_state``, the task variables.
    """

    def __init__(
        self,
        num_robots: int,
        *,
        params=None,
        task: Task | str | None = None,
        dt: float = 0.02,
        max_torque: float = 0.4e-3,
        ctrl_cost_weight: float = 0.0,
        reset_noise_scale: float = 0.05,
        integrator: IntegratorSettings = DEFAULT_SETTINGS,
        randomize=None,
    ):
        if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_robots!r}")
        self.num_robots = int(num_robots)
        self.params = as_params(params)
        self.task = make_task(task)
        self.randomize = randomization_ranges(randomize, self.params)
        self.dt = check_positive("dt", dt)
        self.max_torque = check_positive("max_torque", max_torque)
        self.ctrl_cost_weight = check_positive("ctrl_cost_weight", ctrl_cost_weight, allow_zero=True)
        self.reset_noise_scale = check_positive("reset_noise_scale", reset_noise_scale, allow_zero=True)
        if not isinstance(integrator, IntegratorSettings):
            raise ValueError(f"integrator must be an IntegratorSettings, got {integrator!r}")
        self.integrator = integrator

        n = self.num_robots
        self.row_params = [self.params] * n  # per robot: randomisation replaces entries
        self.param_matrix = np.array(params_matrix(self.params, n))  # a writable copy: randomisation edits rows
        self.states = rest_state(n)
        self.time = np.zeros(n)
        self.motor_torque = np.zeros(n)
        self.circulations = np.zeros(n, dtype=np.int64)
        self.task_state = np.zeros((n, len(self.task.variables)))
        self._passes = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, STATE_SIZE), dtype=np.float32)
        self.observation_low = np.concatenate([BASE_LOW, self.task.extra_low]).astype(np.float32)
        self.observation_high = np.concatenate([BASE_HIGH, self.task.extra_high]).astype(np.float32)

    @property
    def radius(self) -> np.ndarray:
        """(N,) rolling radius R of each robot (m)."""
        return self.param_matrix[:, P_BODY_RADIUS]

    # -- reset ---------------------------------------------------------------------
    def reset_row(self, row: int, rng: np.random.Generator, options: Mapping | None = None) -> None:
        """Start a new episode for robot ``row``: the rest state plus noise from ``rng``.

        ``options={"state": {...}}`` sets any of theta, theta_dot, gamma, gamma_dot (rad, rad/s)
        exactly; the others take their rest values and no noise is drawn. With randomisation,
        the robot's parameters are drawn first, then the start noise, then the task variables.
        """
        state_opts = parse_reset_options(options)
        if self.randomize:
            lows = [low for _, low, _ in self.randomize]
            highs = [high for _, _, high in self.randomize]
            values = rng.uniform(lows, highs)
            params = self.params.replace(**{name: float(v) for (name, _, _), v in zip(self.randomize, values)})
            self.row_params[row] = params
            self.param_matrix[row] = kernel_parameters(params)
        start = rest_state()
        if state_opts is None:
            noise = rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, size=3)
            start[GAMMA] = noise[0]  # θ = 0, so φ = γ
            start[THETA_DOT] = noise[1]
            start[GAMMA_DOT] = noise[2]
        else:
            for key, column in zip(STATE_OPTION_KEYS, (THETA, THETA_DOT, GAMMA, GAMMA_DOT)):
                if key in state_opts:
                    start[column] = state_opts[key]
        self.states[row] = start
        self.time[row] = 0.0
        self.motor_torque[row] = 0.0
        self.circulations[row] = 0
        self.task_state[row] = self.task.sample(rng, self, row)

    # -- step ----------------------------------------------------------------------
    def step(self, actions: np.ndarray):
        """Advance every robot by one control step.

        Args:
            actions: (N,) float64 actions in [-1, 1] (already validated and clipped).

        Returns:
            ``(rewards, terminated, reward_terms, failed)``: (N,) float64 rewards, (N,) bool
            terminations, a dict of (N,) arrays (one per named reward term) and an (N,) bool
            mask of the robots whose integration failed (non-finite or exploding state). A
            failed robot's step is undone: its state and clock stay as they were.
        """
        prev_theta = np.empty(self.num_robots)
        s = self.integrator
        run_rows(
            _step_rows,
            (self.states, actions, self.param_matrix, self._passes, prev_theta, self.time, self.circulations,
             self.motor_torque),
            (self.max_torque, self.dt, s.code, s.h_max, s.rtol, s.atol),
        )
        failed = self._passes < 0
        terms, terminated = self.task.step(self, prev_theta, actions)
        values = list(terms.values())
        rewards = sum(values[1:], values[0])
        return rewards, terminated, terms, failed

    # -- views -----------------------------------------------------------------------
    def observations(self) -> np.ndarray:
        """(N, obs_dim) float32 observations, clipped to the declared bounds."""
        _observe(self.states, self.param_matrix, BASE_LOW, BASE_HIGH, self._obs)
        if not self.task.extra_observations:
            return self._obs.copy()
        extras = np.clip(self.task.observation_extras(self), self.task.extra_low, self.task.extra_high)
        return np.concatenate([self._obs, extras.astype(np.float32)], axis=1)

    def info(self, row: int) -> dict:
        """The physical diagnostics of one robot (and the task's quantities), as Python scalars."""
        th, thd, ga, gad, d, v, s = self.states[row].tolist()
        info = {
            "theta": th,
            "theta_dot": thd,
            "gamma": ga,
            "gamma_dot": gad,
            "rod_position": d,
            "rod_velocity": v,
            "stroke": s,
            "x": float(self.param_matrix[row, P_BODY_RADIUS]) * th,
            "time": float(self.time[row]),
            "motor_torque": float(self.motor_torque[row]),
            "circulations": int(self.circulations[row]),
            "upper_hemisphere": math.cos(th + ga) < 0.0,
        }
        for key, value in self.task.info(self).items():
            info[key] = value[row].item()
        if self.randomize:
            params = self.row_params[row]
            info["randomized"] = {name: getattr(params, name) for name, _, _ in self.randomize}
        return info

    def infos(self) -> dict:
        """The diagnostics of all robots (and the task's quantities) as a dict of (N,) arrays."""
        s = self.states
        infos = {
            "theta": s[:, THETA].copy(),
            "theta_dot": s[:, THETA_DOT].copy(),
            "gamma": s[:, GAMMA].copy(),
            "gamma_dot": s[:, GAMMA_DOT].copy(),
            "rod_position": s[:, ROD_POSITION].copy(),
            "rod_velocity": s[:, ROD_VELOCITY].copy(),
            "stroke": s[:, STROKE].copy(),
            "x": self.radius * s[:, THETA],
            "time": self.time.copy(),
            "motor_torque": self.motor_torque.copy(),
            "circulations": self.circulations.copy(),
            "upper_hemisphere": np.cos(s[:, THETA] + s[:, GAMMA]) < 0.0,
        }
        infos.update(self.task.info(self))
        if self.randomize:
            infos["randomized"] = {
                name: np.array([getattr(p, name) for p in self.row_params]) for name, _, _ in self.randomize
            }
        return infos


def parse_reset_options(options, valid: tuple[str, ...] = ("state",)) -> dict | None:
    """Validate ``reset(options=...)``; return the exact start values, or None for a noisy start.

    ``valid`` names the options the caller accepts (the vector env adds ``"reset_mask"``, which
    it handles itself). Raises ``ValueError`` listing the valid keys for an unknown one, and for
    a start value that is not a finite number or a rate beyond ±`MAX_START_RATE` rad/s.
    """
    if options is None:
        return None
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; valid options: {sorted(valid)}")
    if "state" not in options or options["state"] is None:
        return None
    state = options["state"]
    if not isinstance(state, Mapping):
        raise ValueError(f'reset options["state"] must be a dict, got {type(state).__name__}')
    unknown = sorted(set(state) - set(STATE_OPTION_KEYS))
    if unknown:
        raise ValueError(f'unknown key(s) {unknown} in reset options["state"]; valid keys: {list(STATE_OPTION_KEYS)}')
    out = {}
    for key, value in state.items():
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f'reset options["state"]["{key}"] must be a number, got {value!r}') from None
        if not math.isfinite(value):
            raise ValueError(f'reset options["state"]["{key}"] must be finite, got {value!r}')
        if key.endswith("_dot") and abs(value) > MAX_START_RATE:
            raise ValueError(
                f'reset options["state"]["{key}"] must lie in [-{MAX_START_RATE}, {MAX_START_RATE}] rad/s, '
                f"got {value!r}"
            )
        out[key] = value
    return out
