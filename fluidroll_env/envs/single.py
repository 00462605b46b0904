"""`FluidRollEnv`: the fluid-actuated rolling robot as a single Gymnasium environment."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..physics.diagnostics import DIAGNOSTICS
from ..physics.integrate import LOST_CONTACT
from ..physics.settings import EnvSettings
from .core import FluidRollCore, parse_reset_options, validate_actions
from .tasks import Task

__all__ = ["FluidRollEnv"]


class FluidRollEnv(gym.Env):
    r"""
    ## Description

    A rolling carrier (a sphere or disc of radius R) holds a circular pipe of radius r;
    a heavy spherical core runs round the pipe, pushed by fluid that a DC motor pumps
    through a ball screw and a double-acting cylinder. Moving the core shifts the centre
    of mass and rolls the carrier. The model is the one of the paper "A Fluid-Actuated
    Driving Mechanism for Rolling Robots" (rolling-body Eqs. (5)–(6), pump Eqs. (8)–(9),
    fluid Eqs. (16)–(21)), with the departures from the paper's text listed in the model
    page of the documentation (``docs/model.md``).

    Below a critical motor torque (about 0.2487 mN·m from rest) the core *swings* in the
    lower half of the pipe, like a pendulum drive; above it the core *circulates* over
    the top and the carrier goes less far. The task is the paper's: roll as far as
    possible in the main direction (θ increasing) in 4 s.

    ## Action Space

    `Box(-1, 1, (1,), float32)`: the motor torque as a fraction of `max_torque`.

    | Num | Action                          | Min | Max | Unit            |
    |-----|---------------------------------|-----|-----|-----------------|
    | 0   | motor torque T_m / `max_torque` | -1  | 1   | – (N·m × 1/max) |

    Positive torque pushes the core backwards in the pipe (towards negative γ), which
    rolls the carrier forward; negative torque reverses the flow. Finite actions outside
    [-1, 1] are clipped; a NaN or infinite action raises `ValueError` and leaves the
    state untouched. The torque is held constant over each control step `dt`.

    ## Observation Space

    `Box(low, high, (7,), float32)`, each entry scaled to order one. No absolute position
    is observed (the dynamics do not depend on it). φ = θ + γ is the core's absolute angle
    (0 at the bottom of the pipe).

    | Num | Observation                | Scaling                 | Min | Max | Unit  |
    |-----|----------------------------|-------------------------|-----|-----|-------|
    | 0   | sin φ                      | –                       | -1  | 1   | –     |
    | 1   | cos φ                      | –                       | -1  | 1   | –     |
    | 2   | carrier rate θ̇             | ÷ 10 rad/s              | -10 | 10  | rad/s |
    | 3   | core rate in the pipe γ̇    | ÷ 10 rad/s              | -10 | 10  | rad/s |
    | 4   | pump rod position D_L      | ÷ `stroke_length` L_T   | 0   | 1   | m     |
    | 5   | pump rod velocity V_L      | ÷ 0.25 m/s              | -10 | 10  | m/s   |
    | 6   | stroke direction s         | –                       | -1  | 1   | –     |

    Entries are clipped to these bounds, which the distance task never reaches.

    ## Rewards

    The reward of a step is the carrier's forward displacement during the step in
    metres, R·Δθ, minus `ctrl_cost_weight`·a²·dt. With the default weight 0 an episode's
    return is the distance rolled. The terms are reported in `info["reward_terms"]`
    (`distance`, `control`).

    ## Starting State

    The paper's rest state (θ = θ̇ = γ = γ̇ = 0, rod at rest at D_L = 0, stroke +1) plus
    uniform noise in ±`reset_noise_scale` on φ (rad), θ̇ and γ̇ (rad/s), drawn from
    `self.np_random`. `reset(options={"state": {...}})` sets any of `theta`, `theta_dot`,
    `gamma`, `gamma_dot` exactly (|rates| ≤ 50 rad/s), and `horizontal_position` (X, m) on
    a terrain; the others take their rest values and no noise is drawn.

    ## Episode End

    The episode is never terminated; it is truncated after 200 steps (the paper's 4 s
    horizon at `dt` = 0.02 s) by the `TimeLimit` wrapper of `gym.make`.

    `info`, after reset and every step, holds `theta`, `theta_dot`, `gamma`, `gamma_dot`
    (rad, rad/s), `rod_position` (m), `rod_velocity` (m/s), `stroke`, `x` = R θ (m),
    `horizontal_position` X (m), `height` h(X) (m) and `slope_angle` α (rad) of the terrain
    under the carrier's centre, `normal_force` (N, the ground's push, docs/model.md §11),
    `time` (s), `motor_torque` (N·m), `circulations` (passes of the core over the top
    since reset) and `upper_hemisphere` (cos φ < 0), so that swing is told from
    circulation, `reward_terms`, `numerical_error` and `lost_contact`.

    If the integration ever produces a non-finite or exploding state (possible only
    with extreme parameters), the step is undone (the state stays as it was, the reward
    is the control term alone), the episode is truncated and `info["numerical_error"]`
    is True; it is False on every other step. The env never returns NaN. On a terrain that
    checks contact (every one but the flat default), a step in which the carrier would
    leave the ground (normal force < 0) is undone the same way, with `info["lost_contact"]`.

    ## Arguments

    * `params`: a `FluidRollParams` (or a dict of its fields), the physics (default: Table I).
    * `task`: `"distance"` (this page, the default), `"speed"`, `"goal"`, `"pit"`, `"hill"`
      or `"prototype"`, or a `fluidroll_env.envs.tasks.Task`; the registered ids
      `FluidRollSpeed-v0`, `FluidRollGoal-v0`, `FluidRollPit-v0`, `FluidRollHill-v0` and
      `FluidRollPrototype-v0` pick the others (see `fluidroll_env.envs.tasks` for their
      observation extras, reward terms and termination, docs/terrain.md for the terrain
      tasks and docs/prototype.md for the prototype).
    * `randomize`: domain randomisation, drawn per episode from `self.np_random`: None
      (default), `"standard"` (±10 % on the masses, the viscosity and the screw
      efficiency, as `FluidRollRandom-v0`) or a dict such as
      `{"core_mass": (0.2, 0.3), "fluid_viscosity": 0.1, "action_delay": (0.0, 0.03)}`
      (absolute range, or relative half-width) of parameters and of the numeric hardware
      settings below. The drawn values are in `info["randomized"]`.
    * `render_mode`: `"rgb_array"` or `"human"` (default None).
    * the env settings (`fluidroll_env.EnvSettings`), as keyword arguments or as one value
      `settings=EnvSettings(...)`:
      * `dt`: control step in seconds (default 0.02);
      * `max_torque`: motor torque at action 1, N·m (default 0.0004);
      * `ctrl_cost_weight`: weight of the a²·dt torque cost (default 0.0);
      * `reset_noise_scale`: half-width of the start noise, rad and rad/s (default 0.05);
      * `integrator`: an `IntegratorSettings` or a dict of its fields (method and step
        sizes of the integrator; default method "auto");
      * `terrain`: a `fluidroll_env.Terrain` (or a dict such as `{"slope": 0.1}`), the
        ground under the robot (default flat: the plane, no contact check; docs/terrain.md).
      * the prototype's hardware (docs/prototype.md; every option off by default, which is
        the paper's model exactly):
      * `action_delay`: latency from command to motor, s, up to 4 steps (default 0.0);
      * `motor`: `"torque"` (the ideal source) or `"dc"` (a DC motor: the action is its
        voltage fraction; default "torque");
      * `stall_torque`: the DC motor's stall torque, N·m (default None: `max_torque`);
      * `no_load_speed`: the DC motor's no-load speed at the screw, rad/s (default 480.66);
      * `motor_time_constant`: first-order lag of the motor's voltage, s (default 0.0);
      * `observation`: `"state"` (this page's table) or `"sensors"` (gyro, tilt, Hall
        ring, rod encoder, last command; default "state");
      * `gyro_noise`: the gyro's white noise, rad/s (default 0.01);
      * `gyro_bias`: standard deviation of the gyro's per-episode bias, rad/s (default 0.02);
      * `tilt_noise`: the accelerometer tilt's noise, rad (default 0.02);
      * `hall_sensors`: Hall sensors round the pipe (default 16);
      * `encoder_resolution`: the rod encoder's step, m (default 0.000109375);
      * `sensor_delay`: sensor latency, s, in whole steps up to 4 (default 0.0).

    ```python
    >>> import gymnasium as gym
    >>> import fluidroll_env
    >>> from fluidroll_env import FluidRollParams
    >>> env = gym.make("FluidRoll-v0", params=FluidRollParams(core_mass=0.3), max_torque=0.3e-3)
    >>> env
    <TimeLimit<OrderEnforcing<PassiveEnvChecker<FluidRollEnv<FluidRoll-v0>>>>>
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (7,)
    >>> env.close()

    ```

    ## Version History

    * v0: Initial version.

    ## References

    "A Fluid-Actuated Driving Mechanism for Rolling Robots", the paper this model
    follows; see the README for how to cite it.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        params=None,
        task: Task | str | None = None,
        randomize=None,
        render_mode: str | None = None,
        settings: EnvSettings | None = None,
        **setting_kwargs,
    ):
        self.core = FluidRollCore(1, params=params, task=task, randomize=randomize,
                                  settings=EnvSettings.from_kwargs(settings, **setting_kwargs))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        fps = 1.0 / self.dt
        self.metadata = {**self.metadata, "render_fps": int(round(fps)) if abs(fps - round(fps)) < 1e-9 else fps}
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(self.core.observation_low, self.core.observation_high, dtype=np.float32)
        self._renderer = None
        self._action = np.zeros(1)
        self._block = np.empty((1, len(DIAGNOSTICS)))  # the step's diagnostics, read into info at once
        self._last_terms = dict.fromkeys(self.core.task.terms, 0.0)

    # Attributes users reach for, forwarded to the simulator.
    @property
    def params(self):
        """The `FluidRollParams` of the current episode (drawn at reset under randomisation)."""
        return self.core.sim.row_params[0]

    @property
    def settings(self) -> EnvSettings:
        """The `EnvSettings` of this environment."""
        return self.core.settings

    @property
    def dt(self) -> float:
        """Control step (s)."""
        return self.core.settings.dt

    @property
    def max_torque(self) -> float:
        """Motor torque at action 1 (N·m)."""
        return self.core.settings.max_torque

    @property
    def task(self) -> Task:
        """The task the reward and termination come from."""
        return self.core.task

    @property
    def state(self) -> np.ndarray:
        """A copy of the full physical state (θ, θ̇, γ, γ̇, D_L, V_L, s, X)."""
        return self.core.sim.states[0].copy()

    @property
    def terrain(self):
        """The `Terrain` of the current episode (the env's ``terrain`` setting, or the task's)."""
        return self.core.sim.row_terrains[0]

    def _info(self, numerical_error: bool = False, lost_contact: bool = False, block=None) -> dict:
        info = self.core.info(0, block)
        info["reward_terms"] = self._last_terms
        info["numerical_error"] = numerical_error
        info["lost_contact"] = lost_contact
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        parse_reset_options(options)  # a bad option raises before the generator is reseeded
        super().reset(seed=seed)
        self.core.reset_row(0, self.np_random, options)
        self._last_terms = dict.fromkeys(self._last_terms, 0.0)
        if self.render_mode == "human":
            self.render()
        return self.core.observations()[0], self._info()

    def step(self, action):
        # Fast path for the common case (a float array of shape (1,)); everything else is
        # checked in full by `validate_actions`.
        if type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind == "f":
            value = float(action[0])
            if value != value or value in (math.inf, -math.inf):
                validate_actions(action)  # raises, naming the action
            self._action[0] = -1.0 if value < -1.0 else (1.0 if value > 1.0 else value)
        else:
            self._action[:] = validate_actions(action)
        reward, terminated, self._last_terms, passes = self.core.step_one(self._action, self._block)
        refused = passes < 0
        lost_contact = passes == LOST_CONTACT
        info = self.core.info(0, self._block)
        info["reward_terms"] = self._last_terms
        info["numerical_error"] = refused and not lost_contact
        info["lost_contact"] = lost_contact
        if self.render_mode == "human":
            self.render()
        return self.core.observations()[0], reward, terminated, refused, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. "
                'Pass render_mode="rgb_array" or "human" to gym.make("FluidRoll-v0", ...).'
            )
            return None
        if self._renderer is None:
            from .render import Renderer

            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self.core, 0)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # windows and surfaces do not pickle
        return state

    def __repr__(self):
        return super().__str__()


