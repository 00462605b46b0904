"""The core every FluidRoll environment shares: N robots of the simulator doing one task.

`FluidRollCore` adds to the batched `FluidRollSimulator` what makes it an environment: the
task (observation extras, reward terms, termination, its terrain if it has one), the
start-state sampler, domain randomisation and the observation. The Gymnasium single env is
a core of one robot, the vector env a core of N, the SB3 adapter a reshaping of the vector
env; they differ only in how they present arrays, so they agree by construction. Planners
step clones of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from operator import itemgetter

import numpy as np

from ..physics.dynamics import GAMMA, GAMMA_DOT, HORIZONTAL_POSITION, THETA, THETA_DOT, rest_state
from ..physics.hardware import drawn_settings, hardware_ranges
from ..physics.observation import OBSERVATION_HIGH, OBSERVATION_LOW, OBSERVATION_NAMES, observe
from ..physics.params import drawn_params, randomization_ranges
from ..physics.sensors import (
    SENSOR_OBSERVATION_HIGH,
    SENSOR_OBSERVATION_LOW,
    SENSOR_OBSERVATION_NAMES,
    observe_sensors,
)
from ..physics.settings import RANDOMIZABLE_SETTINGS, EnvSettings
from ..physics.simulator import FluidRollSimulator, Snapshot
from .registry import make_task
from .tasks import Robots, Task

__all__ = ["FluidRollCore", "STATE_OPTION_KEYS", "MAX_START_RATE", "parse_reset_options", "validate_actions"]

STATE_OPTION_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot", "horizontal_position")
"""The start values ``reset(options={"state": {...}})`` may set (rad, rad/s, and X in m)."""
MAX_START_RATE = 50.0
"""Largest |θ̇(0)| and |γ̇(0)| (rad/s) that ``reset(options={"state": ...})`` accepts."""

_FIRST = itemgetter(0)

START_NOISE_COLUMNS = [GAMMA, THETA_DOT, GAMMA_DOT]
"""The state columns a noisy start draws, in the order drawn: γ (θ = 0, so φ = γ), θ̇, γ̇."""


class FluidRollCore:
    """N robots doing one task: the simulator, the task, randomisation and observations.

    Args:
        num_robots: batch size N.
        params: the nominal `FluidRollParams` (or a mapping of field overrides).
        task: the `Task`, or its name in the registry (default ``"distance"``).
        randomize: domain randomisation: None, ``"standard"`` or a dict of ranges of
            `FluidRollParams` fields (see `fluidroll_env.physics.params.randomization_ranges`)
            and of the hardware settings in `RANDOMIZABLE_SETTINGS` (latency, motor and sensor
            constants); each robot draws its values at every reset from the generator it is
            reset with.
        settings: the `EnvSettings`.
        hardware: keep the simulator's hardware state even with no hardware setting on
            (default: when a setting or the randomisation needs it).

    Attributes: ``sim`` (the `FluidRollSimulator`), ``task``, ``settings``, ``robots`` (what the
    task sees), ``observation_names``, ``observation_low``, ``observation_high``.
    """

    def __init__(self, num_robots: int, *, params=None, task: Task | str | None = None, randomize=None,
                 settings: EnvSettings | None = None, hardware: bool | None = None):
        self.task = make_task(task)
        settings = settings if settings is not None else EnvSettings()
        if not isinstance(settings, EnvSettings):
            raise ValueError(f"settings must be an EnvSettings, got {settings!r}")
        drawn = {} if not isinstance(randomize, Mapping) else {
            k: v for k, v in randomize.items() if k in RANDOMIZABLE_SETTINGS}
        if hardware is None:
            hardware = settings.uses_hardware or bool(drawn)
        self.sim = FluidRollSimulator(num_robots, params, settings, task_state_size=len(self.task.variables),
                                      hardware=hardware)
        if self.task.makes_terrain and not self.settings.terrain.is_flat:
            raise ValueError(f"the {self.task.name} task makes its own terrain, so it takes no terrain setting "
                             f"(got {self.settings.terrain!r}); set the task's own options instead")
        self.randomize = tuple(sorted(
            randomization_ranges(randomize, self.sim.params, others=RANDOMIZABLE_SETTINGS)
            + hardware_ranges(drawn, settings)))
        self._lows = np.array([low for _, low, _ in self.randomize])
        self._highs = np.array([high for _, _, high in self.randomize])
        self._hardware_drawn = [name in RANDOMIZABLE_SETTINGS for name, _, _ in self.randomize]
        self._drawn_names = [name for name, _, _ in self.randomize]
        # The values each robot drew (nominal until its first reset), kept for the infos.
        self.drawn = np.tile(np.array([self._drawn(name, 0) for name, _, _ in self.randomize], dtype=np.float64),
                             (self.num_robots, 1))
        self._drawn_info = [dict(zip(self._drawn_names, row.tolist())) for row in self.drawn]  # info's form
        self.robots = Robots(self.sim)
        self._sensors = sensors = settings.observation == "sensors"  # fixed for the env's life
        names, low, high = ((SENSOR_OBSERVATION_NAMES, SENSOR_OBSERVATION_LOW, SENSOR_OBSERVATION_HIGH) if sensors
                            else (OBSERVATION_NAMES, OBSERVATION_LOW, OBSERVATION_HIGH))
        self.observation_names = names + tuple(self.task.extra_observations)
        self.observation_low = np.concatenate([low, self.task.extra_low]).astype(np.float32)
        self.observation_high = np.concatenate([high, self.task.extra_high]).astype(np.float32)
        self._extras = bool(self.task.extra_observations)
        self._task_info = type(self.task).info is not Task.info  # the base class reports nothing
        self._obs = np.zeros((self.num_robots, len(names)), dtype=np.float32)
        state_size = len(OBSERVATION_NAMES)
        self._state_obs = self._obs if not sensors else np.zeros((self.num_robots, state_size), dtype=np.float32)

    @property
    def num_robots(self) -> int:
        return self.sim.num_robots

    @property
    def settings(self) -> EnvSettings:
        return self.sim.settings

    @settings.setter
    def settings(self, value: EnvSettings) -> None:
        self.sim.settings = value

    # -- reset and step ------------------------------------------------------------------
    def reset_row(self, row: int, rng: np.random.Generator, options: Mapping | None = None) -> None:
        """Start a new episode for robot ``row``: the rest state plus noise from ``rng``.

        ``options={"state": {...}}`` sets any of theta, theta_dot, gamma, gamma_dot (rad, rad/s)
        and horizontal_position (X, m) exactly; the others take their rest values and no noise
        is drawn. X starts where the task puts it (0 unless the task says otherwise). From
        ``rng`` are drawn, in this order: the robot's parameters and hardware settings (with
        randomisation), the terrain (for a task that draws one per episode), the start noise,
        the task variables, and with ``observation="sensors"`` the seed of the sensor noise and
        the gyro's bias.
        """
        state_opts = parse_reset_options(options)
        if self.randomize:
            # rng.uniform(lows, highs), without its overhead for array bounds: the same numbers, bit for bit.
            self.drawn[row] = self._lows + (self._highs - self._lows) * rng.random(len(self._lows))
            values = self.drawn[row].tolist()
            physics, hardware = {}, {}
            for (name, _, _), value, is_hardware in zip(self.randomize, values, self._hardware_drawn):
                (hardware if is_hardware else physics)[name] = value
            self._drawn_info[row] = dict(zip(self._drawn_names, values))
            self.sim.set_row_params(row, drawn_params(self.sim.params, physics),
                                    drawn_settings(self.settings, hardware) if hardware else None)
        terrain = self.task.episode_terrain(rng) if self.task.makes_terrain else self.settings.terrain
        if self.sim.row_terrains[row] is not terrain:
            self.sim.set_row_terrain(row, terrain)
        start = rest_state()
        start[HORIZONTAL_POSITION] = self.task.start_position(terrain)
        if state_opts is None:
            scale = self.settings.reset_noise_scale
            start[START_NOISE_COLUMNS] = rng.uniform(-scale, scale, size=len(START_NOISE_COLUMNS))
        else:
            for key, column in zip(STATE_OPTION_KEYS, (THETA, THETA_DOT, GAMMA, GAMMA_DOT, HORIZONTAL_POSITION)):
                if key in state_opts:
                    start[column] = state_opts[key]
        self.sim.start_row(row, start)
        self.sim.task_state[row] = self.task.sample(rng, self.robots, row)
        if self.settings.observation == "sensors":  # the noise's seed, and the gyro's bias of the episode
            seed = rng.integers(0, 2**64, dtype=np.uint64)
            bias = rng.standard_normal() * self.sim.hardware.row_settings[row].gyro_bias
            self.sim.start_sensors([row], [seed], [bias])

    def reset_rows(self, rows, rngs) -> None:
        """`reset_row` (without options) for each robot of ``rows``, robot ``rows[k]`` drawing from ``rngs[k]``.

        The same numbers as one `reset_row` per robot, bit for bit: each robot's generator is
        drawn in the same order; only the writes are shared. The vector envs' autoresets start
        thousands of robots at once through it. With randomisation, a task that draws a terrain
        per episode or the prototype's hardware, it is one `reset_row` per robot.
        """
        if self.randomize or self.task.makes_terrain or self.sim.hardware is not None:
            for row, rng in zip(rows, rngs):
                self.reset_row(int(row), rng)
            return
        rows = np.asarray(rows, dtype=np.int64)
        terrain = self.settings.terrain
        scale = self.settings.reset_noise_scale
        noise = []
        row_terrains = self.sim.row_terrains
        for row, rng in zip(rows.tolist(), rngs):
            if row_terrains[row] is not terrain:
                self.sim.set_row_terrain(row, terrain)
            noise.append(rng.uniform(-scale, scale, size=len(START_NOISE_COLUMNS)))
        starts = rest_state(len(rows))
        starts[:, HORIZONTAL_POSITION] = self.task.start_position(terrain)
        if len(rows):
            starts[:, START_NOISE_COLUMNS] = noise
        self.sim.start_rows(rows, starts)
        if type(self.task).sample is Task.sample:  # no variables drawn: zeros, and the generators stay
            self.sim.task_state[rows] = 0.0
            return
        for row, rng in zip(rows.tolist(), rngs):  # a task may read the robot's start
            self.sim.task_state[row] = self.task.sample(rng, self.robots, row)

    def step(self, actions: np.ndarray, diagnostics: np.ndarray | None = None):
        """Advance every robot by one control step.

        Args:
            actions: (N,) float64 actions in [-1, 1] (already validated and clipped).
            diagnostics: an (N, len(`DIAGNOSTICS`)) array that receives the robots' diagnostics
                after the step, in the same compiled call (`FluidRollSimulator.step`), for `infos`.

        Returns:
            ``(rewards, terminated, reward_terms, failed)``: (N,) float64 rewards, (N,) bool
            terminations, a dict of (N,) arrays (one per named reward term) and an (N,) bool
            mask of the robots whose step was refused: the integration failed (non-finite or
            exploding state) or the carrier would have left the ground (``sim.lost_contact``
            tells which). A refused robot's step is undone: its state and clock stay as they were.
        """
        failed = self.sim.step(actions, diagnostics)
        terms, terminated = self.task.step(self.robots, actions)
        values = list(terms.values())
        rewards = sum(values[1:], values[0])
        return rewards, terminated, terms, failed

    def step_one(self, actions: np.ndarray, diagnostics: np.ndarray | None = None):
        """`step` for a core of one robot, in Python values (the single env's step).

        Returns ``(reward, terminated, reward_terms, passes)``: the reward (float), whether the
        task ended the episode (bool), the named reward terms as floats, and the robot's
        ``sim.passes`` (int; negative where the step was refused, see `FluidRollSimulator.advance_step`).
        The same numbers as `step`'s, the reward summed over the terms in the same order; only
        the arithmetic on (1,) arrays is left out.
        """
        self.sim.advance_step(actions, diagnostics)
        terms, terminated = self.task.step(self.robots, actions)
        values = list(map(float, map(_FIRST, terms.values())))  # no Python-level loop: kept lean on purpose
        return sum(values[1:], values[0]), bool(terminated[0]), dict(zip(terms, values)), int(self.sim.passes[0])

    # -- views ---------------------------------------------------------------------------
    def observations(self) -> np.ndarray:
        """(N, obs_dim) float32 observations, clipped to the declared bounds.

        The state observation, or with ``observation="sensors"`` the sensor observation
        (`fluidroll_env.physics.sensors`), then the task's entries.
        """
        if self._sensors:
            observe_sensors(self.sim.hardware.state, self.sim.hardware.matrix, self.sim.param_matrix, self._obs)
        else:
            observe(self.sim.states, self.sim.param_matrix, self._obs)
        return self._with_extras(self._obs) if self._extras else self._obs.copy()

    def state_observations(self) -> np.ndarray:
        """(N, 7 + task entries) float32 state observations, whatever the env observes.

        What a controller with full knowledge of the robot sees (planners, the warm start of
        ``optimal``); the same as `observations` with ``observation="state"``.
        """
        observe(self.sim.states, self.sim.param_matrix, self._state_obs)
        return self._with_extras(self._state_obs) if self._extras else self._state_obs.copy()

    def _with_extras(self, base: np.ndarray) -> np.ndarray:
        extras = np.clip(self.task.observation_extras(self.robots), self.task.extra_low, self.task.extra_high)
        return np.concatenate([base, extras.astype(np.float32)], axis=1)

    def info(self, row: int, block: np.ndarray | None = None) -> dict:
        """The physical diagnostics of one robot and the task's quantities, as Python scalars (``block``: the
        diagnostics of the last step, as `step` wrote them; None: computed now)."""
        info = self.sim.info(row, block)
        if self._task_info:
            for key, value in self.task.info(self.robots).items():
                info[key] = value[row].item()
        if self.randomize:
            info["randomized"] = self._drawn_info[row].copy()
        return info

    def _drawn(self, name: str, row: int) -> float:
        """The value robot ``row`` drew for parameter or setting ``name``."""
        if name == "stall_torque":
            return self.sim.hardware.row_settings[row].motor_stall_torque  # None stands for max_torque
        source = self.sim.hardware.row_settings[row] if name in RANDOMIZABLE_SETTINGS else self.sim.row_params[row]
        return getattr(source, name)

    def infos(self, block: np.ndarray | None = None) -> dict:
        """The diagnostics of all robots and the task's quantities, as a dict of (N,) arrays (views of
        ``block``, the diagnostics `step` wrote, when given; see `FluidRollSimulator.infos`)."""
        infos = self.sim.infos(block)
        infos.update(self.task.info(self.robots))
        if self.randomize:
            infos["randomized"] = {name: self.drawn[:, k].copy() for k, name in enumerate(self._drawn_names)}
        return infos

    # -- state -----------------------------------------------------------------------------
    def snapshot(self, rows=None) -> Snapshot:
        """A copy of the whole state of robots ``rows`` (default: all), task variables included."""
        return self.sim.snapshot(rows)

    def restore(self, snapshot: Snapshot) -> None:
        """Write ``snapshot`` into every robot (one row per robot, or one row into all)."""
        self.sim.restore(snapshot)

    def clone(self, num_robots: int | None = None) -> FluidRollCore:
        """A core of ``num_robots`` (default: as many) with this one's physics, task and settings.

        Without randomisation of its own: its robots keep the parameters they are restored with.
        With as many robots it starts as a copy of this core's state.
        """
        n = self.num_robots if num_robots is None else num_robots
        other = FluidRollCore(n, params=self.sim.params, task=self.task, settings=self.settings,
                              hardware=self.sim.hardware is not None)
        if n == self.num_robots:
            other.restore(self.snapshot())
        return other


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


def validate_actions(action, num_envs: int | None = None) -> np.ndarray:
    """Check and clip actions; returns a float64 array in [-1, 1] of shape (1,) or (num_envs,).

    A single env (``num_envs=None``) takes shape (1,) (or a scalar); a vector env of N takes
    (N, 1) (or (N,)). Raises ``ValueError`` naming the action for a wrong shape, a
    non-numeric dtype, or a NaN or infinite entry. Finite values outside [-1, 1] are clipped.
    """
    try:
        a = np.asarray(action)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"action must be an array of numbers, got {action!r}") from exc
    if a.dtype.kind not in "fiu":
        raise ValueError(f"action must be real numbers (float or int), got dtype {a.dtype} in {action!r}")
    if num_envs is None:
        ok, expected, n = a.shape in ((1,), ()), "(1,)", 1
    else:
        ok, expected, n = a.shape in ((num_envs, 1), (num_envs,)), f"({num_envs}, 1)", num_envs
    if not ok:
        raise ValueError(f"action must have shape {expected}, got shape {a.shape}: {action!r}")
    a = a.astype(np.float64).reshape(n)
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {action!r}; the environment state was not changed")
    return np.clip(a, -1.0, 1.0)
