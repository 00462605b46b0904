"""The per-robot state of the prototype's hardware, and the control step that uses it.

When any prototype option is on (`EnvSettings.uses_hardware`, or ``randomize`` draws a
hardware setting), the simulator keeps a `HardwareState` beside the physical state and steps
with `step_rows_hardware` instead of the paper's plain loop. Per robot it holds:

* ``matrix``: the hardware vector (`fluidroll_env.physics.hardware`), one row per robot;
* ``commands``: the commands issued, newest first; the delay line of the action latency. A
  latency of (k + f) dt applies, during a step, the command of k + 1 steps ago for the first
  f dt and the command of k steps ago for the rest, each exactly over its part of the step.
  It starts at zero after a reset, so the held commands start at zero torque;
* ``lag``: the DC motor's applied voltage fraction (its first-order lag's state);
* ``prev_theta_dot``: θ̇ at the previous control instant (the accelerometer's input);
* ``energy``: the DC motor's electrical energy and mechanical work in the last step (J);
* ``rng``: the sensors' noise generator (one uint64 per robot), ``bias`` the gyro's bias of
  the episode (rad/s), ``readings`` the latest sensor readings, newest first.

All of it is part of the simulator's snapshots (`HardwareSnapshot`), so that planners and
estimators step exact copies, noise included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .dynamics import KERNEL_OPTIONS, STATE_SIZE, THETA, THETA_DOT
from .hardware import H_DELAY_FRACTION, H_DELAY_STEPS, hardware_vector
from .integrate import advance_one
from .motor import advance_dc
from .params import FluidRollParams
from .sensors import N_READINGS, start_readings, take_reading
from .settings import MAX_ACTION_DELAY_STEPS, MAX_SENSOR_DELAY_STEPS, EnvSettings

__all__ = ["HardwareState", "HardwareSnapshot", "step_rows_hardware", "COMMAND_SLOTS", "READING_SLOTS"]

COMMAND_SLOTS = MAX_ACTION_DELAY_STEPS + 2
"""Commands the delay line holds: the newest and those of the longest latency's steps."""
READING_SLOTS = MAX_SENSOR_DELAY_STEPS + 1
"""Sensor readings kept: the newest and those of the longest sensor latency."""


@njit(**KERNEL_OPTIONS)
def _advance_command(state, lag, command, duration, max_torque, p, hw, dc, method, h_max, rtol, atol):
    """One command held over ``duration`` s: ``(passes, lag, impulse N·m·s, electrical J, mechanical J)``."""
    if dc:
        return advance_dc(state, lag, command, duration, max_torque, p, hw, method, h_max, rtol, atol)
    torque = command * max_torque
    passes = advance_one(state, torque, duration, p, method, h_max, rtol, atol)
    return passes, lag, torque * duration, 0.0, 0.0


@njit(**KERNEL_OPTIONS)
def step_rows_hardware(states, actions, params, passes, prev_theta, time, circulations, motor_torque, hw, commands,
                       lag, prev_theta_dot, energy, rng, bias, readings, max_torque, dt, dc, sensors, method, h_max,
                       rtol, atol):
    """One control step of every robot through its delay line, motor and sensors (the simulator's inner loop).

    ``motor_torque`` receives the mean signed motor torque over the step (N·m). A robot whose
    integration fails is left exactly as it was (state, delay line, lag, clock, readings), with
    ``passes`` −1.
    """
    saved = np.empty(STATE_SIZE)
    last = commands.shape[1] - 1
    for i in range(states.shape[0]):
        state = states[i]
        for j in range(STATE_SIZE):
            saved[j] = state[j]
        oldest = commands[i, last]
        for j in range(last, 0, -1):
            commands[i, j] = commands[i, j - 1]
        commands[i, 0] = actions[i]
        k = int(hw[i, H_DELAY_STEPS])
        first = hw[i, H_DELAY_FRACTION] * dt
        row, row_hw = params[i], hw[i]
        if first > 0.0:  # the older command for the first part of the step, then the newer one
            n1, lag1, imp1, el1, mech1 = _advance_command(state, lag[i], commands[i, k + 1], first, max_torque, row,
                                                          row_hw, dc, method, h_max, rtol, atol)
            n2, lag2, imp2, el2, mech2 = -1, lag1, 0.0, 0.0, 0.0
            if n1 >= 0:
                n2, lag2, imp2, el2, mech2 = _advance_command(state, lag1, commands[i, k], dt - first, max_torque,
                                                              row, row_hw, dc, method, h_max, rtol, atol)
            ok = n1 >= 0 and n2 >= 0
            total, new_lag, impulse, electrical, mechanical = n1 + n2, lag2, imp1 + imp2, el1 + el2, mech1 + mech2
        else:
            total, new_lag, impulse, electrical, mechanical = _advance_command(
                state, lag[i], commands[i, k], dt, max_torque, row, row_hw, dc, method, h_max, rtol, atol)
            ok = total >= 0
        prev_theta[i] = saved[THETA]
        if not ok:  # undo the step: the state, the delay line and the lag stay as they were
            for j in range(STATE_SIZE):
                state[j] = saved[j]
            for j in range(last):
                commands[i, j] = commands[i, j + 1]
            commands[i, last] = oldest
            passes[i] = -1
            motor_torque[i] = actions[i] * max_torque
            continue
        passes[i] = total
        lag[i] = new_lag
        motor_torque[i] = impulse / dt
        energy[i, 0] = electrical
        energy[i, 1] = mechanical
        time[i] += dt
        circulations[i] += total
        if sensors:
            take_reading(i, states, prev_theta_dot[i], hw, params, readings, rng, bias, dt)
        prev_theta_dot[i] = state[THETA_DOT]


@njit(**KERNEL_OPTIONS)
def _start_sensor_rows(rows, states, hw, params, readings, rng, bias, dt):
    for i in rows:
        start_readings(i, states, hw, params, readings, rng, bias, dt)


@dataclass(frozen=True)
class HardwareSnapshot:
    """A copy of the hardware state of some robots (the arrays of `HardwareState`, one row per robot)."""

    matrix: np.ndarray
    commands: np.ndarray
    lag: np.ndarray
    prev_theta_dot: np.ndarray
    energy: np.ndarray
    rng: np.ndarray
    bias: np.ndarray
    readings: np.ndarray
    row_settings: tuple

    ARRAYS = ("matrix", "commands", "lag", "prev_theta_dot", "energy", "rng", "bias", "readings")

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
    """The hardware arrays of N robots (see the module docstring), with their settings per robot.

    Args:
        num_robots: N.
        settings: the env's `EnvSettings` (every robot's, until `set_row` gives one its own).
        params: the nominal `FluidRollParams`.
    """

    def __init__(self, num_robots: int, settings: EnvSettings, params: FluidRollParams):
        n = num_robots
        self.row_settings = [settings] * n
        self.matrix = np.tile(hardware_vector(settings, params), (n, 1))
        self.commands = np.zeros((n, COMMAND_SLOTS))
        self.lag = np.zeros(n)
        self.prev_theta_dot = np.zeros(n)
        self.energy = np.zeros((n, 2))
        self.rng = np.zeros(n, dtype=np.uint64)
        self.bias = np.zeros(n)
        self.readings = np.zeros((n, READING_SLOTS, N_READINGS))

    def set_row(self, row: int, settings: EnvSettings, params: FluidRollParams) -> None:
        """Give robot ``row`` its own hardware settings (drawn by ``randomize``) for its physics ``params``."""
        self.row_settings[row] = settings
        self.matrix[row] = hardware_vector(settings, params)

    def start_row(self, row: int, theta_dot: float) -> None:
        """A new episode of robot ``row``: no command held, no lag, no energy; θ̇(0) = ``theta_dot`` (rad/s)."""
        self.commands[row] = 0.0
        self.lag[row] = 0.0
        self.prev_theta_dot[row] = theta_dot
        self.energy[row] = 0.0

    def start_sensors(self, rows, states: np.ndarray, param_matrix: np.ndarray, seeds, biases, dt: float) -> None:
        """Seed the noise of robots ``rows`` (uint64 ``seeds``), set their gyro ``biases`` and take a first reading."""
        rows = np.asarray(rows, dtype=np.int64)
        self.rng[rows] = np.asarray(seeds, dtype=np.uint64)
        self.bias[rows] = biases
        _start_sensor_rows(rows, states, self.matrix, param_matrix, self.readings, self.rng, self.bias, dt)

    def snapshot(self, index: np.ndarray) -> HardwareSnapshot:
        return HardwareSnapshot(*(getattr(self, f)[index].copy() for f in HardwareSnapshot.ARRAYS),
                                tuple(self.row_settings[i] for i in index))

    def restore(self, snapshot: HardwareSnapshot, n: int) -> None:
        for name in HardwareSnapshot.ARRAYS:
            getattr(self, name)[:] = getattr(snapshot, name)
        rows = list(snapshot.row_settings)
        self.row_settings[:] = rows * n if len(rows) == 1 else rows
