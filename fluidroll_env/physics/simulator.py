"""The batched simulator: N robots stepped together through the compiled integrator.

`FluidRollSimulator` owns the whole state of N robots (physical state, parameters, clock,
counters, and the task variables of whoever drives it), steps them under zero-order-hold
torques, and can `snapshot`, `restore` and `clone` that state, so that planners and
estimators step exact copies of an episode without a private copy of the simulator. It
knows nothing of tasks, rewards or observations: the env layer builds those on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .dynamics import (
    GAMMA,
    GAMMA_DOT,
    KERNEL_OPTIONS,
    ROD_POSITION,
    ROD_VELOCITY,
    STROKE,
    THETA,
    THETA_DOT,
    rest_state,
)
from .hardware_state import DC_MOTOR, SENSORS, HardwareSnapshot, HardwareState, step_rows_hardware
from .integrate import advance_one, run_rows
from .kernel_parameters import P_BODY_RADIUS, kernel_parameters, params_matrix
from .params import FluidRollParams
from .settings import EnvSettings

__all__ = ["FluidRollSimulator", "Snapshot"]


@njit(**KERNEL_OPTIONS)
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


@dataclass(frozen=True)
class Snapshot:
    """A copy of the whole state of some robots of a `FluidRollSimulator`, one row per robot.

    ``states`` (n, 7) physical state in the column order of `dynamics`; ``time`` (n,) s since
    the episode started; ``motor_torque`` (n,) N·m of the last step; ``circulations`` (n,)
    passes over the top; ``task_state`` (n, k) the task variables; ``param_matrix`` (n, K) and
    ``row_params`` the parameters of each robot (they differ under domain randomisation);
    ``hardware`` the prototype's hardware state (delay line, motor lag, sensor readings and
    noise generator; `HardwareSnapshot`), or None when the simulator has none.
    """

    states: np.ndarray
    time: np.ndarray
    motor_torque: np.ndarray
    circulations: np.ndarray
    task_state: np.ndarray
    param_matrix: np.ndarray
    row_params: tuple
    hardware: HardwareSnapshot | None = None

    _ARRAYS = ("states", "time", "motor_torque", "circulations", "task_state", "param_matrix")

    def __len__(self) -> int:
        return self.states.shape[0]

    def take(self, index) -> Snapshot:
        """The rows ``index`` (integers), e.g. an episode's start repeated for a population of plans."""
        index = np.asarray(index, dtype=np.int64).reshape(-1)
        hardware = None if self.hardware is None else self.hardware.take(index)
        return Snapshot(*(getattr(self, f)[index] for f in self._ARRAYS), tuple(self.row_params[i] for i in index),
                        hardware)

    @classmethod
    def concatenate(cls, parts) -> Snapshot:
        """The rows of several snapshots, one after the other."""
        parts = list(parts)
        arrays = [np.concatenate([getattr(p, f) for p in parts]) for f in cls._ARRAYS]
        with_hardware = {p.hardware is not None for p in parts}
        if len(with_hardware) > 1:
            raise ValueError("cannot concatenate snapshots with and without hardware state")
        hardware = HardwareSnapshot.concatenate([p.hardware for p in parts]) if with_hardware == {True} else None
        return cls(*arrays, tuple(params for p in parts for params in p.row_params), hardware)

    def key(self, row: int = 0) -> bytes:
        """Bytes that identify row ``row``'s full state (a plan from it is valid for exactly that state)."""
        key = b"".join(np.ascontiguousarray(getattr(self, f)[row]).tobytes() for f in self._ARRAYS)
        return key if self.hardware is None else key + self.hardware.key(row)


class FluidRollSimulator:
    """N fluid-actuated rolling robots, stepped together under zero-order-hold torques.

    Args:
        num_robots: batch size N.
        params: the nominal `FluidRollParams` (or a mapping of field overrides), shared by all
            robots until `set_row_params` gives one robot its own (domain randomisation).
        settings: the `EnvSettings` (control step, torque scale, integrator, hardware, ...).
        task_state_size: number of per-robot task variables the simulator stores for its driver.
        hardware: keep the prototype's hardware state (`HardwareState`: latency, DC motor,
            sensors) and step through it; default: when ``settings.uses_hardware``. With it
            off the simulator is exactly the paper's model.

    Attributes (arrays with one row per robot): ``states`` (N, 7) float64 in the column
    order of `fluidroll_env.physics.dynamics`; ``time`` (s); ``motor_torque`` (N·m) of the last
    step; ``circulations``, passes over the top since the episode started; ``prev_theta``, θ
    before the last step (rad); ``task_state`` (N, k), the task variables; ``hardware``, the
    `HardwareState` or None. ``settings`` may be replaced by another `EnvSettings` between steps.
    """

    def __init__(self, num_robots: int, params=None, settings: EnvSettings | None = None, task_state_size: int = 0,
                 hardware: bool | None = None):
        if isinstance(num_robots, bool) or not isinstance(num_robots, (int, np.integer)) or num_robots < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_robots!r}")
        n = self.num_robots = int(num_robots)
        self.params = FluidRollParams.coerce(params)
        self.settings = settings if settings is not None else EnvSettings()
        if not isinstance(self.settings, EnvSettings):
            raise ValueError(f"settings must be an EnvSettings, got {self.settings!r}")
        self._scalars_of = None  # the settings `_step_scalars` were computed from
        self.row_params = [self.params] * n
        self.param_matrix = np.array(params_matrix(self.params, n))  # writable: randomisation edits rows
        self.states = rest_state(n)
        self.time = np.zeros(n)
        self.motor_torque = np.zeros(n)
        self.circulations = np.zeros(n, dtype=np.int64)
        self.prev_theta = np.zeros(n)
        self.task_state = np.zeros((n, int(task_state_size)))
        self.passes = np.zeros(n, dtype=np.int64)
        uses_hardware = self.settings.uses_hardware if hardware is None else bool(hardware)
        self.hardware = HardwareState(n, self.settings, self.params) if uses_hardware else None

    @property
    def radius(self) -> np.ndarray:
        """(N,) rolling radius R of each robot (m)."""
        return self.param_matrix[:, P_BODY_RADIUS]

    def set_row_params(self, row: int, params: FluidRollParams, settings: EnvSettings | None = None) -> None:
        """Give robot ``row`` its own parameters (from its next step on), and its own hardware ``settings``."""
        self.row_params[row] = params
        self.param_matrix[row] = kernel_parameters(params)
        if self.hardware is not None:
            self.hardware.set_row(row, settings or self.hardware.row_settings[row], params)
        elif settings is not None and settings != self.settings:
            raise ValueError("this simulator has no hardware state to give a robot its own hardware settings")

    def start_row(self, row: int, state: np.ndarray) -> None:
        """Start a new episode of robot ``row`` from the physical ``state`` (7,): clock, torque and counter at 0.

        With hardware, the delay line, the motor's lag and the energies start at zero too; the
        sensors start with `start_sensors`.
        """
        self.states[row] = state
        self.time[row] = 0.0
        self.motor_torque[row] = 0.0
        self.circulations[row] = 0
        if self.hardware is not None:
            self.hardware.start_row(row, float(state[THETA_DOT]))

    def start_sensors(self, rows, seeds, biases) -> None:
        """Seed the sensor noise of robots ``rows`` (uint64 ``seeds``), set their gyro ``biases`` (rad/s) and
        take their first readings (after `start_row`)."""
        self.hardware.start_sensors(rows, self.states, self.param_matrix, seeds, biases, self.settings.dt)

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Advance every robot by one control step of ``settings.dt`` at torques ``actions`` · ``max_torque``.

        ``actions``: (N,) float64 in [-1, 1] (validated and clipped by the caller). Returns the
        (N,) bool mask of robots whose integration failed (non-finite or exploding state, see
        `integrate.advance_one`): their step is undone, their state and clock stay as they were.
        """
        if self.settings is not self._scalars_of:  # settings are replaced, never changed: compare identities
            s, i = self.settings, self.settings.integrator
            if self.hardware is None:
                self._step_scalars = (s.max_torque, s.dt, i.code, i.h_max, i.rtol, i.atol)
            else:
                flags = (DC_MOTOR if s.motor == "dc" else 0) | (SENSORS if s.observation == "sensors" else 0)
                self._step_scalars = (s.max_torque, s.dt, flags, i.code, i.h_max, i.rtol, i.atol)
            self._scalars_of = s
        if self.hardware is None:
            run_rows(
                _step_rows,
                (self.states, actions, self.param_matrix, self.passes, self.prev_theta, self.time, self.circulations,
                 self.motor_torque),
                self._step_scalars,
            )
        else:
            h = self.hardware
            run_rows(
                step_rows_hardware,
                (self.states, actions, self.param_matrix, self.passes, self.prev_theta, self.time, self.circulations,
                 self.motor_torque, h.matrix, h.state, h.rng),
                self._step_scalars,
            )
        return self.passes < 0

    # -- state ---------------------------------------------------------------------------------
    def snapshot(self, rows=None) -> Snapshot:
        """A copy of the state of robots ``rows`` (default: all)."""
        index = np.arange(self.num_robots) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
        return Snapshot(
            self.states[index].copy(), self.time[index].copy(), self.motor_torque[index].copy(),
            self.circulations[index].copy(), self.task_state[index].copy(), self.param_matrix[index].copy(),
            tuple(self.row_params[i] for i in index), None if self.hardware is None else self.hardware.snapshot(index),
        )

    def restore(self, snapshot: Snapshot) -> None:
        """Write ``snapshot`` into every robot: one row per robot, or a single row into all of them."""
        n = self.num_robots
        if len(snapshot) not in (1, n):
            raise ValueError(f"cannot restore {len(snapshot)} robot states into a simulator of {n}")
        if snapshot.task_state.shape[1] != self.task_state.shape[1]:
            raise ValueError(f"the snapshot has {snapshot.task_state.shape[1]} task variables, this simulator "
                             f"{self.task_state.shape[1]}")
        if (snapshot.hardware is None) != (self.hardware is None):
            have = "has" if self.hardware is not None else "has no"
            raise ValueError(f"this simulator {have} hardware state (latency, DC motor, sensors) and the snapshot "
                             f"{'has' if snapshot.hardware is not None else 'has no'}")
        for name in Snapshot._ARRAYS:
            getattr(self, name)[:] = getattr(snapshot, name)
        self.row_params[:] = list(snapshot.row_params) * n if len(snapshot) == 1 else list(snapshot.row_params)
        if self.hardware is not None:
            self.hardware.restore(snapshot.hardware, n)

    def clone(self, num_robots: int | None = None) -> FluidRollSimulator:
        """A new simulator of ``num_robots`` (default: as many) with these parameters and settings.

        With as many robots, it starts as a copy of this one's state; otherwise at rest (fill it
        with `restore`).
        """
        n = self.num_robots if num_robots is None else num_robots
        other = FluidRollSimulator(n, self.params, self.settings, self.task_state.shape[1], self.hardware is not None)
        if n == self.num_robots:
            other.restore(self.snapshot())
        return other

    # -- diagnostics -----------------------------------------------------------------------------
    def info(self, row: int) -> dict:
        """The physical diagnostics of robot ``row`` as Python scalars (see `infos`)."""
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
        if self.hardware is not None and self.settings.motor == "dc":  # the motor's energy in the last step
            energy = self.hardware.energy[row].tolist()
            info["motor_electrical_energy"], info["motor_mechanical_work"] = energy
        return info

    def infos(self) -> dict:
        """The physical diagnostics of all robots, each an (N,) array.

        ``theta``, ``theta_dot``, ``gamma``, ``gamma_dot`` (rad, rad/s), ``rod_position`` (m),
        ``rod_velocity`` (m/s), ``stroke``, ``x`` = R θ (m), ``time`` (s), ``motor_torque`` (N·m),
        ``circulations`` (passes over the top since the start) and ``upper_hemisphere`` (cos φ < 0);
        with ``motor="dc"`` also ``motor_electrical_energy`` and ``motor_mechanical_work``, the
        energy the motor drew and the work it did on the screw in the last step (J).
        """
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
        if self.hardware is not None and self.settings.motor == "dc":
            infos["motor_electrical_energy"] = self.hardware.energy[:, 0].copy()
            infos["motor_mechanical_work"] = self.hardware.energy[:, 1].copy()
        return infos

