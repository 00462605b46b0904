"""The prototype's hardware as the compiled kernels read it: one float64 vector per robot.

`hardware_vector` packs the hardware settings of `EnvSettings` (action latency, DC motor,
sensors; see its table) and the constants they need from `FluidRollParams` into a vector
whose entries are named by the ``H_*`` index constants below. The simulator keeps one row
per robot (`FluidRollSimulator.hardware`), so that ``randomize`` can draw these settings per
robot and episode like the physical parameters. Every entry is read by a kernel of `motor`,
`sensors` or `hardware_state`. The ``S_*`` constants name the columns of the matrix that holds
each robot's hardware *state* (delay line, lag, energies, bias, sensor readings).
"""

from __future__ import annotations

import math

import numpy as np

from .params import FluidRollParams, randomize_range
from .settings import (
    MAX_ACTION_DELAY_STEPS,
    MAX_SENSOR_DELAY_STEPS,
    RANDOMIZABLE_SETTINGS,
    EnvSettings,
    delay_split,
)

__all__ = ["hardware_vector", "N_HARDWARE_PARAMETERS", "hardware_ranges", "drawn_settings"]

H_DELAY_STEPS = 0  # whole control steps k of the action latency (k + f) dt
H_DELAY_FRACTION = 1  # its fraction f of a step, 0 ≤ f < 1
H_STALL_TORQUE = 2  # T_stall of the DC motor (N·m); 0: the env's max_torque, read at each step
H_NO_LOAD_SPEED = 3  # ω_0 (rad/s at the screw)
H_LAG_RATE = 4  # 1 / motor_time_constant (1/s); 0: no lag
H_SCREW_SPEED_GAIN = 5  # 2π / ℓ (rad per m of rod travel): the screw's speed per rod speed
H_GYRO_NOISE = 6  # gyro noise standard deviation (rad/s)
H_TILT_NOISE = 7  # accelerometer tilt noise standard deviation (rad)
H_HALL_SENSORS = 8  # number M of Hall sensors round the pipe
H_ENCODER_RESOLUTION = 9  # rod encoder step (m); 0: exact
H_SENSOR_DELAY_STEPS = 10  # sensor latency in whole control steps
H_GRAVITY = 11  # g (m/s²), for the accelerometer
N_HARDWARE_PARAMETERS = 12
"""Length of the hardware vector."""

# Columns of the hardware *state* matrix (`hardware_state.HardwareState.state`), one row per robot.
COMMAND_SLOTS = MAX_ACTION_DELAY_STEPS + 2  # the newest command and those of the longest latency's steps
READING_SLOTS = MAX_SENSOR_DELAY_STEPS + 1  # the newest reading and those of the longest sensor latency
READING_SIZE = 6  # entries of one sensor reading (`sensors.READING_NAMES`)
S_COMMANDS = 0  # the commands issued, newest first (COMMAND_SLOTS columns)
S_LAG = S_COMMANDS + COMMAND_SLOTS  # the DC motor's applied voltage fraction
S_PREV_THETA_DOT = S_LAG + 1  # θ̇ at the previous control instant (rad/s)
S_ELECTRICAL = S_PREV_THETA_DOT + 1  # the motor's electrical energy in the last step (J)
S_MECHANICAL = S_ELECTRICAL + 1  # the motor's mechanical work in the last step (J)
S_BIAS = S_MECHANICAL + 1  # the gyro's bias of the episode (rad/s)
S_READINGS = S_BIAS + 1  # the sensor readings, newest first (READING_SLOTS × READING_SIZE columns)
STATE_COLUMNS = S_READINGS + READING_SLOTS * READING_SIZE


def hardware_vector(settings: EnvSettings, params: FluidRollParams) -> np.ndarray:
    """The (`N_HARDWARE_PARAMETERS`,) float64 vector of one robot's hardware settings."""
    s = settings
    v = [math.nan] * N_HARDWARE_PARAMETERS  # a list, turned into an array once
    v[H_DELAY_STEPS], v[H_DELAY_FRACTION] = delay_split(s.action_delay, s.dt)
    v[H_STALL_TORQUE] = 0.0 if s.stall_torque is None else s.stall_torque
    v[H_NO_LOAD_SPEED] = s.no_load_speed
    v[H_LAG_RATE] = 0.0 if s.motor_time_constant == 0.0 else 1.0 / s.motor_time_constant
    v[H_SCREW_SPEED_GAIN] = 2.0 * math.pi / params.screw_lead
    v[H_GYRO_NOISE] = s.gyro_noise
    v[H_TILT_NOISE] = s.tilt_noise
    v[H_HALL_SENSORS] = s.hall_sensors
    v[H_ENCODER_RESOLUTION] = s.encoder_resolution
    v[H_SENSOR_DELAY_STEPS] = round(s.sensor_delay / s.dt)  # readings exist at control instants only
    v[H_GRAVITY] = params.gravity
    v = np.array(v, dtype=np.float64)
    if np.isnan(v).any():  # an index constant without its entry
        raise AssertionError(f"hardware vector entries {np.flatnonzero(np.isnan(v)).tolist()} were not filled")
    return v


def hardware_ranges(spec: dict, settings: EnvSettings) -> tuple[tuple[str, float, float], ...]:
    """Validate the `RANDOMIZABLE_SETTINGS` entries of a ``randomize`` spec; ``((name, low, high), ...)``.

    A value is a ``(low, high)`` pair or a relative half-width f in [0, 1) of the nominal value
    in ``settings`` (``stall_torque`` None counts as ``max_torque``). Raises ``ValueError``
    naming the setting for a range whose ends are not valid settings (a latency beyond four
    steps, a negative noise, ...).
    """
    ranges = []
    for name in sorted(spec):
        if name not in RANDOMIZABLE_SETTINGS:
            raise ValueError(f"randomize: {name!r} is not a setting that can be drawn; those are "
                             f"{', '.join(RANDOMIZABLE_SETTINGS)}")
        nominal = settings.motor_stall_torque if name == "stall_torque" else getattr(settings, name)
        low, high = randomize_range(name, spec[name], nominal)
        for bound in (low, high):
            try:
                settings.replace(**{name: bound})
            except ValueError as exc:
                raise ValueError(
                    f"randomize[{name!r}] range ({low:g}, {high:g}) gives invalid settings: {exc}"
                ) from None
        ranges.append((name, low, high))
    return tuple(ranges)


def drawn_settings(settings: EnvSettings, values: dict) -> EnvSettings:
    """``settings`` with the fields in ``values`` changed to floats drawn within ranges `hardware_ranges` accepted.

    Every rule on these settings holds on a whole range when it holds at its ends, so the draws
    are valid by construction and not validated again (the per-episode path of ``randomize``).
    """
    out = object.__new__(type(settings))
    out.__dict__.update(settings.__dict__, **values)  # a frozen dataclass: no __init__, no validation
    return out
