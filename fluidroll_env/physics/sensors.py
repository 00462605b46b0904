"""What the prototype's sensors measure: the readings, their noise, and the sensor observation.

With ``observation="sensors"`` a robot no longer observes its state; at every control instant
(after each step, and at reset) the simulator takes one *reading* of its sensors
(`take_reading`, compiled, batch-first) and keeps the last few, so that a sensor latency of
L steps observes the reading taken L steps ago. The readings, in physical units:

========== ================================================================================
gyro       the carrier's rate θ̇ + b + σ_g n (rad/s): white noise n, and a bias b drawn per
           episode with standard deviation ``gyro_bias``
tilt       the carrier's orientation from the accelerometer at its centre (rad, wrapped to
           [−π, π)): θ − atan2(f_x, f_z) + σ_a n, where f is the specific force the sensor
           feels, the centre's acceleration less gravity (`accelerometer_tilt`): on the flat
           plane θ − atan2(R a, g), a the carrier's mean angular acceleration over the last
           step, so that the centre's acceleration R a tilts the measured vertical as it does
           on the robot; on a terrain R a acts along the path (slope angle α) and the
           centripetal R² κ θ̇² across it (docs/model.md §11)
hall       the angle (rad, in the carrier's frame, wrapped) of the Hall sensor nearest the
           core: ``hall_sensors`` = M sensors at γ = 2π j / M, so the core's angle γ is known
           to ±π / M
encoder    the rod position D_L rounded to the encoder's step (m)
rod_rate   the rod velocity estimated from the encoder: the difference of the last two
           encoder readings over dt (m/s); it is wrong in a step with a stroke reversal
stroke     the stroke direction s (the cylinder's limit switches)
========== ================================================================================

The noise comes from a small counter-based generator per robot (SplitMix64, one 64-bit state
seeded at reset from the env's ``np_random``; Box–Muller for the normal pair each reading
draws), so that it is reproducible from the env's seed, cheap at any N, and copied by
snapshots. The observation (`SENSOR_OBSERVATION_NAMES`) scales the delayed reading to order
one and appends the last command the controller issued (known without delay).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import GAMMA, HORIZONTAL_POSITION, KERNEL_OPTIONS, ROD_POSITION, STROKE, THETA, THETA_DOT
from .hardware import (
    H_ENCODER_RESOLUTION,
    H_GRAVITY,
    H_GYRO_NOISE,
    H_HALL_SENSORS,
    H_SENSOR_DELAY_STEPS,
    H_TILT_NOISE,
    READING_SIZE,
    S_BIAS,
    S_COMMANDS,
    S_READINGS,
)
from .kernel_parameters import P_BODY_RADIUS, P_STROKE_LENGTH
from .observation import ROD_VELOCITY_SCALE, THETA_DOT_SCALE
from .terrain import slope_terms

__all__ = [
    "READING_NAMES", "N_READINGS", "SENSOR_OBSERVATION_NAMES", "SENSOR_OBSERVATION_LOW", "SENSOR_OBSERVATION_HIGH",
    "splitmix64", "normal_pair", "accelerometer_tilt", "take_reading", "start_readings", "observe_sensors",
    "tilts",
]

READING_NAMES = ("gyro", "tilt", "hall", "encoder", "rod_rate", "stroke")
"""The readings a robot's sensors take at each control instant, in this order (see the module docstring)."""
R_GYRO, R_TILT, R_HALL, R_ENCODER, R_ROD_RATE, R_STROKE = range(6)
N_READINGS = READING_SIZE

SENSOR_OBSERVATION_NAMES = (
    "gyro_rate", "sin_tilt", "cos_tilt", "sin_hall", "cos_hall", "rod_position", "rod_rate", "stroke", "last_command",
)
"""The sensor observation: gyro ÷ 10 rad/s, sin and cos of the tilt and of the Hall angle, encoder ÷ L_T,
rod rate ÷ 0.25 m/s, stroke, and the last action issued (the command of the step just taken)."""
SENSOR_OBSERVATION_LOW = np.array([-10.0, -1.0, -1.0, -1.0, -1.0, 0.0, -10.0, -1.0, -1.0], dtype=np.float32)
SENSOR_OBSERVATION_HIGH = np.array([10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 10.0, 1.0, 1.0], dtype=np.float32)

_GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX_2 = np.uint64(0x94D049BB133111EB)
_TWO_PI = 2.0 * math.pi


@njit(**KERNEL_OPTIONS)
def splitmix64(state):
    """One step of SplitMix64 (Steele, Lea & Flood 2014): ``(next state, 64 random bits)``, both uint64."""
    state = state + _GOLDEN_GAMMA
    z = state
    z = (z ^ (z >> np.uint64(30))) * _MIX_1
    z = (z ^ (z >> np.uint64(27))) * _MIX_2
    return state, z ^ (z >> np.uint64(31))


@njit(inline="always", **KERNEL_OPTIONS)
def normal_pair(rng, i):
    """Two independent standard normal numbers from robot ``i``'s generator state ``rng[i]`` (advanced twice)."""
    state, z1 = splitmix64(rng[i])
    state, z2 = splitmix64(state)
    rng[i] = state
    u1 = (float(z1 >> np.uint64(11)) + 1.0) * (1.0 / 9007199254740992.0)  # in (0, 1]
    u2 = float(z2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    radius = math.sqrt(-2.0 * math.log(u1))
    return radius * math.cos(_TWO_PI * u2), radius * math.sin(_TWO_PI * u2)


@njit(inline="always", **KERNEL_OPTIONS)
def _wrap(angle):
    return (angle + math.pi) % _TWO_PI - math.pi


@njit(**KERNEL_OPTIONS)
def accelerometer_tilt(theta, theta_dot, accel, x, terrain, radius, gravity):
    """The accelerometer's tilt without noise (rad, not wrapped): θ − atan2(f_x, f_z).

    f is the specific force at the carrier's centre (its acceleration less gravity, m/s²) in
    the ground's frame: the centre at X = ``x`` (m) on its terrain row accelerates by R a along
    the path (``accel`` a, rad/s², the sensor's low-pass filtered θ̈) and by R² κ θ̇² = R α' θ̇²
    towards the path's centre of curvature, so f = R (a cos α − α' θ̇² sin α, a sin α + α' θ̇² cos α)
    + (0, g) with α, α' the slope terms at X (docs/model.md §11). On the flat plane this is
    θ − atan2(R a, g), operation for operation.
    """
    sin_a, cos_a, alpha_rate = slope_terms(x, terrain, radius)
    centripetal = alpha_rate * theta_dot * theta_dot
    along = radius * (accel * cos_a - centripetal * sin_a)
    up = radius * (accel * sin_a + centripetal * cos_a) + gravity
    return theta - math.atan2(along, up)


@njit(inline="always", **KERNEL_OPTIONS)
def take_reading(i, states, prev_theta_dot, hw, p, terrains, hw_state, rng, dt):
    """Robot ``i``'s sensors read its state: the readings shift one slot back and slot 0 gets the new one.

    ``prev_theta_dot`` is θ̇ at the previous control instant (rad/s); ``terrains`` the robots'
    terrain rows (the tilt sees the path's slope). The readings are the columns ``S_READINGS``
    on of the hardware state matrix, slot by slot (newest first).
    """
    row = hw_state[i]
    for k in range(row.shape[0] - 1, S_READINGS + N_READINGS - 1, -1):
        row[k] = row[k - N_READINGS]
    s = states[i]
    h = hw[i]
    n_gyro, n_tilt = normal_pair(rng, i)
    r = S_READINGS
    row[r + R_GYRO] = s[THETA_DOT] + row[S_BIAS] + h[H_GYRO_NOISE] * n_gyro
    accel = (s[THETA_DOT] - prev_theta_dot) / dt  # mean over the last step: the sensor's low-pass filter
    tilt = accelerometer_tilt(s[THETA], s[THETA_DOT], accel, s[HORIZONTAL_POSITION], terrains[i], p[i, P_BODY_RADIUS],
                              h[H_GRAVITY])
    row[r + R_TILT] = _wrap(tilt + h[H_TILT_NOISE] * n_tilt)
    spacing = _TWO_PI / h[H_HALL_SENSORS]
    row[r + R_HALL] = _wrap(math.floor(_wrap(s[GAMMA]) / spacing + 0.5) * spacing)
    resolution = h[H_ENCODER_RESOLUTION]
    encoder = s[ROD_POSITION] if resolution == 0.0 else math.floor(s[ROD_POSITION] / resolution + 0.5) * resolution
    row[r + R_ROD_RATE] = (encoder - row[r + N_READINGS + R_ENCODER]) / dt
    row[r + R_ENCODER] = encoder
    row[r + R_STROKE] = s[STROKE]


@njit(**KERNEL_OPTIONS)
def start_readings(i, states, hw, p, terrains, hw_state, rng, dt):
    """The readings of robot ``i`` at the start of an episode: every slot holds the first reading (rates 0)."""
    resolution = hw[i, H_ENCODER_RESOLUTION]
    d = states[i, ROD_POSITION]
    row = hw_state[i]
    row[S_READINGS + R_ENCODER] = d if resolution == 0.0 else math.floor(d / resolution + 0.5) * resolution
    take_reading(i, states, states[i, THETA_DOT], hw, p, terrains, hw_state, rng, dt)  # no acceleration before
    for k in range(S_READINGS + N_READINGS, row.shape[0]):
        row[k] = row[S_READINGS + (k - S_READINGS) % N_READINGS]


@njit(**KERNEL_OPTIONS)
def _tilt_rows(states, prev_theta_dot, hw, p, terrains, dt, out):
    for i in range(states.shape[0]):
        s = states[i]
        accel = (s[THETA_DOT] - prev_theta_dot[i]) / dt
        out[i] = accelerometer_tilt(s[THETA], s[THETA_DOT], accel, s[HORIZONTAL_POSITION], terrains[i],
                                    p[i, P_BODY_RADIUS], hw[i, H_GRAVITY])


def tilts(states: np.ndarray, prev_theta_dot: np.ndarray, hw: np.ndarray, p: np.ndarray, terrains: np.ndarray,
          dt: float) -> np.ndarray:
    """(N,) the noise-free tilt (rad, not wrapped) each robot's accelerometer reads (`accelerometer_tilt`).

    ``states`` (N, 8), ``prev_theta_dot`` (N,) θ̇ one control step (``dt`` s) before (rad/s), and
    the robots' hardware, kernel parameter and terrain rows; what a model-based estimator
    predicts the tilt to be.
    """
    out = np.empty(states.shape[0])
    _tilt_rows(states, np.ascontiguousarray(prev_theta_dot, dtype=np.float64), hw, p, terrains, float(dt), out)
    return out


@njit(**KERNEL_OPTIONS)
def observe_sensors(hw_state, hw, p, out):
    """Write the sensor observation of every robot into ``out`` ((N, 9) float32), clipped to its bounds.

    ``hw_state`` is the robots' hardware state matrix (`hardware_state.HardwareState.state`),
    ``hw`` and ``p`` their hardware and kernel parameter rows.
    """
    for i in range(hw_state.shape[0]):
        row = hw_state[i]
        r = S_READINGS + N_READINGS * int(hw[i, H_SENSOR_DELAY_STEPS])
        out[i, 0] = row[r + R_GYRO] / THETA_DOT_SCALE
        out[i, 1] = math.sin(row[r + R_TILT])
        out[i, 2] = math.cos(row[r + R_TILT])
        out[i, 3] = math.sin(row[r + R_HALL])
        out[i, 4] = math.cos(row[r + R_HALL])
        out[i, 5] = row[r + R_ENCODER] / p[i, P_STROKE_LENGTH]
        out[i, 6] = row[r + R_ROD_RATE] / ROD_VELOCITY_SCALE
        out[i, 7] = row[r + R_STROKE]
        out[i, 8] = row[S_COMMANDS]
        for k in range(9):
            out[i, k] = min(max(out[i, k], SENSOR_OBSERVATION_LOW[k]), SENSOR_OBSERVATION_HIGH[k])
