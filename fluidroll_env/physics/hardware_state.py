"""The per-robot state of the prototype's hardware, and the control step that uses it.

When any prototype option is on (`EnvSettings.uses_hardware`, or ``randomize`` draws a
hardware setting), the simulator keeps a `HardwareState` beside the physical state and steps
with `step_rows_hardware` instead of the paper's plain loop. Per robot it holds, in one float
matrix whose columns the ``S_*`` constants of `fluidroll_env.physics.hardware` name:

* the commands issued, newest first: the delay line of the action latency. A latency of
  (k + f) dt applies, during a step, the command of k + 1 steps ago for the first f dt and the
  command of k steps ago for the rest, each exactly over its part of the step. It starts at
  zero after a reset, so the held commands start at zero torque;
* the DC motor's applied voltage fraction (its first-order lag's state);
* θ̇ at the previous control instant (the accelerometer's input);
* the DC motor's electrical energy and mechanical work in the last step (J);
* the gyro's bias of the episode (rad/s) and the latest sensor readings, newest first;

beside it ``matrix``, the hardware vector of each robot, and ``rng``, the sensors' noise
generator (one uint64 per robot). All of it is part of the simulator's snapshots
(`HardwareSnapshot`), so that planners and estimators step exact copies, noise included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .diagnostics import write_diagnostics
from .direct_call import fixed_array
from .dynamics import KERNEL_OPTIONS, STATE_SIZE, THETA, THETA_DOT
from .hardware import (
    COMMAND_SLOTS,
    H_DELAY_FRACTION,
    H_DELAY_STEPS,
    READING_SIZE,
    READING_SLOTS,
    S_BIAS,
    S_COMMANDS,
    S_ELECTRICAL,
    S_LAG,
    S_MECHANICAL,
    S_PREV_THETA_DOT,
    S_READINGS,
    STATE_COLUMNS,
    hardware_vector,
)
from .integrate import advance_one
from .motor import advance_dc
from .params import FluidRollParams
from .sensors import start_readings, take_reading
from .settings import EnvSettings

__all__ = ["HardwareState", "HardwareSnapshot", "step_rows_hardware", "DC_MOTOR", "SENSORS"]

DC_MOTOR = 1
"""Flag of `step_rows_hardware`: the DC motor (else the ideal torque source)."""
SENSORS = 2
"""Flag of `step_rows_hardware`: take a sensor reading after each step."""


@njit(inline="always", **KERNEL_OPTIONS)
def _advance_command(state, lag, command, duration, max_torque, p, hw, terrain, dc, method, h_max, rtol, atol,
                     normal, report):
    """One command held over ``duration`` s: ``(passes, lag, impulse N·m·s, electrical J, mechanical J)``.

    ``normal[0]`` receives the normal force at the end (N, docs/model.md §11) with ``report`` or on a
    terrain that checks contact, NaN otherwise or if the part failed (`integrate.finish_step`).
    """
    if dc:
        return advance_dc(state, lag, command, duration, max_torque, p, hw, terrain, method, h_max, rtol, atol,
                          normal, report)
    torque = command * max_torque
    passes = advance_one(state, torque, duration, p, terrain, method, h_max, rtol, atol, normal, report)
    return passes, lag, torque * duration, 0.0, 0.0


@njit(**KERNEL_OPTIONS)
def step_rows_hardware(states, actions, params, terrains, passes, prev_theta, time, circulations, motor_torque,
                       normal, hw, hw_state, rng, diagnostics, max_torque, dt, flags, report, method, h_max, rtol,
                       atol):
    """One control step of every robot through its delay line, motor and sensors (the simulator's inner loop).

    ``flags`` combines `DC_MOTOR` and `SENSORS`; ``terrains`` are the robots' terrain rows.
    ``motor_torque`` receives the mean signed motor torque over the step (N·m), ``normal`` the
    normal force at its end under the command then acting (N, docs/model.md §11; always, since only the step
    knows the motor's torque at its end: the first part of a step split by a latency skips it). A robot
    whose step is refused, because its integration failed or, on a terrain that checks contact,
    the carrier would have left the ground, is left exactly as it was (state, delay line, lag,
    clock, readings), with ``passes`` `integrate.FAILED` or `integrate.LOST_CONTACT`. With
    ``report``, each robot's `diagnostics.DIAGNOSTICS` row goes into ``diagnostics`` after its step.
    """
    dc = (flags & DC_MOTOR) != 0
    sensors = (flags & SENSORS) != 0
    saved = np.empty(STATE_SIZE)
    last = S_COMMANDS + COMMAND_SLOTS - 1
    for i in range(states.shape[0]):
        state = states[i]
        row = hw_state[i]
        for j in range(STATE_SIZE):
            saved[j] = state[j]
        oldest = row[last]
        for j in range(last, S_COMMANDS, -1):
            row[j] = row[j - 1]
        row[S_COMMANDS] = actions[i]
        k = S_COMMANDS + int(hw[i, H_DELAY_STEPS])
        first = hw[i, H_DELAY_FRACTION] * dt
        p, h, terrain, n_out = params[i], hw[i], terrains[i], normal[i:i + 1]
        if first > 0.0:  # the older command for the first part of the step, then the newer one
            n1, lag1, imp1, el1, mech1 = _advance_command(state, row[S_LAG], row[k + 1], first, max_torque, p, h,
                                                          terrain, dc, method, h_max, rtol, atol, n_out, False)
            n2, lag2, imp2, el2, mech2 = n1, lag1, 0.0, 0.0, 0.0
            if n1 >= 0:
                n2, lag2, imp2, el2, mech2 = _advance_command(state, lag1, row[k], dt - first, max_torque, p, h,
                                                              terrain, dc, method, h_max, rtol, atol, n_out, True)
            total = n1 + n2 if n2 >= 0 else n2  # else the refused part's code
            new_lag, impulse, electrical, mechanical = lag2, imp1 + imp2, el1 + el2, mech1 + mech2
        else:
            total, new_lag, impulse, electrical, mechanical = _advance_command(
                state, row[S_LAG], row[k], dt, max_torque, p, h, terrain, dc, method, h_max, rtol, atol, n_out, True)
        prev_theta[i] = saved[THETA]
        if total < 0:  # undo the step: the state and the delay line stay as they were
            for j in range(STATE_SIZE):
                state[j] = saved[j]
            for j in range(S_COMMANDS, last):
                row[j] = row[j + 1]
            row[last] = oldest
            passes[i] = total
            motor_torque[i] = actions[i] * max_torque
            if report:
                write_diagnostics(i, states, params, terrains, time, motor_torque, normal, diagnostics[i])
            continue
        passes[i] = total
        row[S_LAG] = new_lag
        motor_torque[i] = impulse / dt
        row[S_ELECTRICAL] = electrical
        row[S_MECHANICAL] = mechanical
        time[i] += dt
        circulations[i] += total
        if sensors:
            take_reading(i, states, row[S_PREV_THETA_DOT], hw, params, terrains, hw_state, rng, dt)
        row[S_PREV_THETA_DOT] = state[THETA_DOT]
        if report:
            write_diagnostics(i, states, params, terrains, time, motor_torque, normal, diagnostics[i])


@njit(**KERNEL_OPTIONS)
def _start_sensor_rows(rows, states, hw, params, terrains, hw_state, rng, dt):
    for i in rows:
        start_readings(i, states, hw, params, terrains, hw_state, rng, dt)


@dataclass(frozen=True)
class HardwareSnapshot:
    """A copy of the hardware state of some robots (`HardwareState`'s arrays, one row per robot)."""

    matrix: np.ndarray
    state: np.ndarray
    rng: np.ndarray
    row_settings: tuple

    ARRAYS = ("matrix", "state", "rng")

    def take(self, index) -> HardwareSnapshot:
        return HardwareSnapshot(*(getattr(self, f)[index] for f in self.ARRAYS),
                                tuple(self.row_settings[i] for i in index))

    @classmethod
    def concatenate(cls, parts) -> HardwareSnapshot:
        arrays = [np.concatenate([getattr(p, f) for p in parts]) for f in cls.ARRAYS]
        return cls(*arrays, tuple(s for p in parts for s in p.row_settings))

    def key(self, row: int) -> bytes:
        return b"".join(np.ascontiguousarray(getattr(self, f)[row]).tobytes() for f in self.ARRAYS)


class HardwareState:
    """The hardware state of N robots (see the module docstring), with their settings per robot.

    Args:
        num_robots: N.
        settings: the env's `EnvSettings` (every robot's, until `set_row` gives one its own).
        params: the nominal `FluidRollParams`.

    Attributes: ``matrix`` (N, `N_HARDWARE_PARAMETERS`) hardware vectors; ``state`` (N,
    `STATE_COLUMNS`) the hardware state, with the views ``commands`` (N, 6), ``lag``,
    ``prev_theta_dot``, ``energy`` (N, 2: electrical, mechanical), ``bias`` and ``readings``
    (N, slots, 6); ``rng`` (N,) uint64; ``row_settings`` the `EnvSettings` of each robot.
    """

    matrix = fixed_array("matrix", "(N, `N_HARDWARE_PARAMETERS`) float64 hardware vector of each robot.")
    state = fixed_array("state", "(N, `STATE_COLUMNS`) float64 hardware state of each robot.")
    rng = fixed_array("rng", "(N,) uint64 state of each robot's noise generator.")

    def __init__(self, num_robots: int, settings: EnvSettings, params: FluidRollParams):
        n = num_robots
        self.row_settings = [settings] * n
        self._matrix = np.tile(hardware_vector(settings, params), (n, 1))
        self._state = np.zeros((n, STATE_COLUMNS))
        self._rng = np.zeros(n, dtype=np.uint64)
        self.commands = self.state[:, S_COMMANDS:S_COMMANDS + COMMAND_SLOTS]
        self.lag = self.state[:, S_LAG]
        self.prev_theta_dot = self.state[:, S_PREV_THETA_DOT]
        self.energy = self.state[:, S_ELECTRICAL:S_MECHANICAL + 1]
        self.bias = self.state[:, S_BIAS]
        self.readings = self.state[:, S_READINGS:].reshape(n, READING_SLOTS, READING_SIZE)

    def set_row(self, row: int, settings: EnvSettings, params: FluidRollParams) -> None:
        """Give robot ``row`` its own hardware settings (drawn by ``randomize``) for its physics ``params``."""
        self.row_settings[row] = settings
        self.matrix[row] = hardware_vector(settings, params)

    def start_row(self, row: int, theta_dot: float) -> None:
        """A new episode of robot ``row``: no command held, no lag, no energy; θ̇(0) = ``theta_dot`` (rad/s)."""
        self.state[row, :S_BIAS] = 0.0
        self.state[row, S_PREV_THETA_DOT] = theta_dot

    def start_sensors(self, rows, states: np.ndarray, param_matrix: np.ndarray, terrain_rows: np.ndarray, seeds,
                      biases, dt: float) -> None:
        """Seed the noise of robots ``rows`` (uint64 ``seeds``), set their gyro ``biases`` and take a first reading
        (of ``states`` on ``terrain_rows``, with the kernel parameters ``param_matrix``)."""
        rows = np.asarray(rows, dtype=np.int64)
        self.rng[rows] = np.asarray(seeds, dtype=np.uint64)
        self.state[rows, S_BIAS] = biases
        _start_sensor_rows(rows, states, self.matrix, param_matrix, terrain_rows, self.state, self.rng, dt)

    def snapshot(self, index: np.ndarray) -> HardwareSnapshot:
        return HardwareSnapshot(*(getattr(self, f)[index].copy() for f in HardwareSnapshot.ARRAYS),
                                tuple(self.row_settings[i] for i in index))

    def restore(self, snapshot: HardwareSnapshot, n: int) -> None:
        for name in HardwareSnapshot.ARRAYS:
            getattr(self, name)[:] = getattr(snapshot, name)
        rows = list(snapshot.row_settings)
        self.row_settings[:] = rows * n if len(rows) == 1 else rows
