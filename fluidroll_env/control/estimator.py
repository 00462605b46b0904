"""A model-based state estimator for the sensor observation: a particle filter on clones of the env's core.

With ``observation="sensors"`` a controller sees the gyro, the accelerometer's tilt, the Hall
ring, the rod encoder and its last command (`fluidroll_env.physics.sensors`), not the state.
`ParticleFilter` estimates the state the way a Bayesian filter on the known model does:

* **prior**: P particles, each a full robot state drawn as the env draws its starts (rest,
  then uniform ±``reset_noise_scale`` on φ, θ̇ and γ̇), with its own gyro bias drawn from
  N(0, ``gyro_bias``²) and, when the env randomises its physics or hardware, its own
  parameters drawn from the same ranges, so the filter knows the model up to what the env
  keeps unknown;
* **prediction**: all particles are stepped together, in one call of the batched kernel, by a
  `FluidRollCore` of P robots with the env's physics, task, latency and motor, fed the commands
  the controller issued (so each particle's delay line holds the same pending commands), on
  the episode's terrain from where the task starts on it (the robot's map of its ground);
* **update**: each particle is weighted by the likelihood of the reading the env returned
  (taken ``sensor_delay`` steps ago, so against the particle's state of that instant): Gaussian
  in the gyro (noise ``gyro_noise``, the particle's bias) and in the tilt (noise
  ``tilt_noise``, the particle's own acceleration on its path tilting it,
  `fluidroll_env.physics.sensors.tilts`), and, for the quantised sensors,
  a likelihood that is flat where the particle would give the same reading (its core within
  the Hall sensor's sector, its rod within half an encoder step) and falls off as a narrow
  Gaussian outside, plus the stroke's limit switch;
* **model error**: when the env draws its physics or hardware per episode, the filter's model
  is only right on average, so each prediction adds process noise (standard deviations
  ``process_noise`` per step on θ̇, γ, γ̇, the bias, D_L and V_L; the core's rate most, where
  ±10 % physics shows first) and the gyro's and the tilt's noise is taken as at least
  ``noise_floor`` in the likelihood (tempering, so that these precise sensors do not collapse
  the particles onto one parameter draw); with the physics known exactly, neither;
* **resampling**: systematic, whenever the effective sample size falls below P/2, followed by
  a jitter of ``bandwidth`` times the posterior's spread of θ̇, γ, γ̇ and the bias
  (regularisation, so that copies of one particle part again).

These settings were chosen on the seeded episodes 100–159 of ``FluidRollPrototype-v0`` (not on
the benchmark's): with 200 particles no episode lost track (a core-angle error above 1 rad),
the median error of the core's angle was 0.04 rad; with 100 particles 3 of 30 lost it, with
less process noise on γ̇ (0.3 rad/s) 1–3 of 30; 400 particles changed the mean return by 0.3 %.

`estimate` returns the weighted mean (the core's angle as a circular mean) in the layout of
the state observation, so that any controller written for the state can run on it
(``pd-estimator``). The filter never reads the env's state: only its settings, nominal
parameters, randomisation ranges, the episode's terrain and the observations.
"""

from __future__ import annotations

import math

import numpy as np

from ..envs.core import FluidRollCore
from ..physics.dynamics import (
    GAMMA,
    GAMMA_DOT,
    HORIZONTAL_POSITION,
    ROD_POSITION,
    ROD_VELOCITY,
    STROKE,
    THETA,
    THETA_DOT,
    rest_state,
)
from ..physics.hardware import H_NO_LOAD_SPEED, H_SCREW_SPEED_GAIN
from ..physics.observation import GAMMA_DOT_SCALE, ROD_VELOCITY_SCALE, THETA_DOT_SCALE
from ..physics.sensors import tilts
from ..physics.settings import RANDOMIZABLE_SETTINGS
from .planning import core_of

__all__ = ["ParticleFilter", "read_sensors", "MODEL_ERROR_NOISE", "MODEL_ERROR_FLOOR"]


MODEL_ERROR_NOISE = (0.02, 0.02, 0.6, 0.0, 1e-5, 1e-3)
"""Process noise per step (θ̇ rad/s, γ rad, γ̇ rad/s, bias rad/s, D_L m, V_L m/s) when the env randomises."""
MODEL_ERROR_FLOOR = 0.05
"""Least gyro (rad/s) and tilt (rad) noise of the likelihood when the env randomises."""


def read_sensors(obs: np.ndarray, stroke_length: float) -> dict:
    """The readings in a sensor observation, in physical units (rad/s, rad, m, m/s; see `physics.sensors`)."""
    obs = np.asarray(obs, dtype=np.float64)
    return {"gyro": obs[0] * THETA_DOT_SCALE, "tilt": math.atan2(obs[1], obs[2]),
            "hall": math.atan2(obs[3], obs[4]), "encoder": obs[5] * stroke_length,
            "rod_rate": obs[6] * ROD_VELOCITY_SCALE, "stroke": obs[7], "last_command": obs[8]}


def _wrap(angle):
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


class ParticleFilter:
    """A particle filter of one robot's state from its sensor observations (see the module docstring).

    Args:
        particles: P, the number of particles (all stepped in one batch).
        seed: seed of the filter's own random numbers (prior draws, resampling, jitter).
        process_noise: standard deviations of the noise added at each prediction, for θ̇
            (rad/s), γ (rad), γ̇ (rad/s), the gyro bias (rad/s), D_L (m) and V_L (m/s); default
            (0.02, 0.02, 0.6, 0, 1e-5, 1e-3) for an env that randomises, else zero.
        noise_floor: the least gyro (rad/s) and tilt (rad) noise the likelihood assumes; default
            0.05 for an env that randomises, else 0.001.
        bandwidth: the resampling jitter, as a fraction of the posterior's spread.
        hall_edge: the width of the fall-off of the Hall likelihood outside the sensor's sector,
            as a fraction of half a sector (the exact likelihood is a step, 0).

    Use: `reset(env)` at the start of each episode, then for every observation `update(obs)`,
    `estimate()`, and after choosing the action `predict(action)`.
    """

    def __init__(self, particles: int = 200, seed: int = 0, process_noise: tuple[float, ...] | None = None,
                 noise_floor: float | None = None, bandwidth: float = 0.5, hall_edge: float = 0.2):
        if isinstance(particles, bool) or not isinstance(particles, (int, np.integer)) or particles < 2:
            raise ValueError(f"the particle filter needs at least 2 particles, got {particles!r}")
        if process_noise is not None and (
                len(process_noise) != 6 or not all(math.isfinite(j) and j >= 0 for j in process_noise)):
            raise ValueError(f"process_noise must be 6 finite numbers >= 0, got {process_noise!r}")
        for name, value in (("noise_floor", noise_floor), ("bandwidth", bandwidth), ("hall_edge", hall_edge)):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.particles = int(particles)
        self.seed = int(seed)
        self.requested = (process_noise, noise_floor)
        self.bandwidth = float(bandwidth)
        self.hall_edge = float(hall_edge)
        self.core: FluidRollCore | None = None
        self._episodes = 0

    # -- episode ------------------------------------------------------------------------------
    def reset(self, env) -> None:
        """Draw the prior for a new episode of ``env`` (a FluidRoll env observing its sensors)."""
        source = core_of(env)
        settings = source.settings
        if settings.observation != "sensors":
            raise ValueError("the particle filter estimates the state from sensors; this env observes "
                             "observation='state'")
        n = self.particles
        self.rng = np.random.default_rng([self.seed, self._episodes])
        self._episodes += 1
        self.settings = settings
        self.core = FluidRollCore(n, params=source.sim.params, task=source.task, settings=settings,
                                  hardware=source.sim.hardware is not None)  # its readings go unused
        sim = self.core.sim
        ranges = source.randomize
        process_noise, noise_floor = self.requested
        if process_noise is None:
            process_noise = MODEL_ERROR_NOISE if ranges else (0.0,) * 6
        self.process_noise = np.array(process_noise, dtype=np.float64)
        self.noise_floor = (MODEL_ERROR_FLOOR if ranges else 1e-3) if noise_floor is None else float(noise_floor)
        terrain = source.sim.row_terrains[0]  # the map: the ground of the episode (drawn per episode on some tasks)
        for i in range(n):
            if ranges:
                values = {name: float(self.rng.uniform(low, high)) for name, low, high in ranges}
                drawn = {k: values.pop(k) for k in list(values) if k in RANDOMIZABLE_SETTINGS}
                sim.set_row_params(i, sim.params.replace(**values), settings.replace(**drawn) if drawn else None)
            if sim.row_terrains[i] is not terrain:
                sim.set_row_terrain(i, terrain)
            start = rest_state()
            start[HORIZONTAL_POSITION] = source.task.start_position(terrain)
            scale = settings.reset_noise_scale
            start[GAMMA], start[THETA_DOT], start[GAMMA_DOT] = self.rng.uniform(-scale, scale, 3)
            sim.start_row(i, start)
        sim.task_state[:] = 0.0  # the filter does not estimate the task's own variables
        self.bias = self.rng.standard_normal(n) * settings.gyro_bias
        self.log_weights = np.zeros(n)
        self.stroke_length = float(sim.params.stroke_length)
        delay = round(settings.sensor_delay / settings.dt)
        self._history = [self._quantities(sim.states[:, THETA_DOT].copy())] * (delay + 1)
        self.started = False

    def _quantities(self, prev_rate: np.ndarray) -> np.ndarray:
        """(P, 5): θ̇, the noise-free tilt (θ̇ one step before was ``prev_rate``), γ, D_L, s of every particle now
        (what the sensors read)."""
        sim = self.core.sim
        s = sim.states
        tilt = tilts(s, prev_rate, sim.hardware.matrix, sim.param_matrix, sim.terrain_rows, self.settings.dt)
        return np.stack([s[:, THETA_DOT], tilt, s[:, GAMMA], s[:, ROD_POSITION], s[:, STROKE]], axis=1)

    # -- filter ---------------------------------------------------------------------------------
    def predict(self, action) -> None:
        """Step every particle by one control step under the command ``action`` the controller issued."""
        a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0).astype(np.float64).reshape(-1)[0]
        prev = self.core.sim.states[:, THETA_DOT].copy()
        failed = self.core.sim.step(np.full(self.particles, a))
        if failed.any():  # a particle the integrator cannot follow is given up
            self.log_weights[failed] = -np.inf
        self._perturb(self.process_noise)  # the model's error over a step
        self._history = [*self._history[1:], self._quantities(prev)]

    def update(self, obs) -> None:
        """Weight the particles by the likelihood of the sensor observation ``obs``; resample if they degenerate."""
        s = self.settings
        r = read_sensors(obs, self.stroke_length)
        rate, tilt, gamma, rod, stroke = self._history[0].T
        ll = -0.5 * ((r["gyro"] - rate - self.bias) / max(s.gyro_noise, self.noise_floor)) ** 2
        ll -= 0.5 * (_wrap(r["tilt"] - tilt) / max(s.tilt_noise, self.noise_floor)) ** 2
        half_sector = math.pi / s.hall_sensors
        outside = np.maximum(np.abs(_wrap(gamma - r["hall"])) - half_sector, 0.0)
        ll -= 0.5 * (outside / max(self.hall_edge * half_sector, 1e-3)) ** 2
        half_step = 0.5 * s.encoder_resolution
        outside = np.maximum(np.abs(rod - r["encoder"]) - half_step, 0.0)
        ll -= 0.5 * (outside / max(half_step, 2e-5)) ** 2
        ll -= 50.0 * (stroke != r["stroke"])
        self.log_weights = self.log_weights + ll
        if not np.isfinite(self.log_weights).any():  # every particle lost: start again from the likelihood
            self.log_weights = np.where(np.isfinite(ll), ll, -np.inf)
            if not np.isfinite(self.log_weights).any():
                self.log_weights = np.zeros(self.particles)
        self.log_weights -= self.log_weights.max()
        w = self.weights()
        if 1.0 / np.sum(w * w) < 0.5 * self.particles:
            self._resample(w)
        self.started = True

    def weights(self) -> np.ndarray:
        """(P,) normalised particle weights."""
        w = np.exp(self.log_weights - self.log_weights.max())
        return w / w.sum()

    def _resample(self, w: np.ndarray) -> None:
        n = self.particles
        st = self.core.sim.states
        columns = [THETA_DOT, GAMMA, GAMMA_DOT]
        spread = np.sqrt(np.maximum(w @ st[:, columns] ** 2 - (w @ st[:, columns]) ** 2, 0.0))
        bias_spread = math.sqrt(max(w @ self.bias**2 - (w @ self.bias) ** 2, 0.0))
        positions = (self.rng.uniform() + np.arange(n)) / n
        index = np.minimum(np.searchsorted(np.cumsum(w), positions), n - 1)
        self.core.restore(self.core.snapshot(index))
        self.bias = self.bias[index]
        self._history = [q[index] for q in self._history]
        self.log_weights = np.zeros(n)
        # Regularisation: a kernel of ``bandwidth`` times the posterior's spread keeps the copies apart.
        h = self.bandwidth
        self._perturb(np.array([h * spread[0], h * spread[1], h * spread[2], h * bias_spread, 0.0, 0.0]))

    def _perturb(self, scales: np.ndarray) -> None:
        """Add Gaussian noise of standard deviations ``scales`` to θ̇, γ, γ̇, the bias, D_L and V_L of the particles."""
        n = self.particles
        st = self.core.sim.states
        noise = self.rng.standard_normal((n, 6)) * scales
        st[:, THETA_DOT] += noise[:, 0]
        st[:, GAMMA] += noise[:, 1]
        st[:, GAMMA_DOT] += noise[:, 2]
        self.bias += noise[:, 3]
        if scales[4] > 0 or scales[5] > 0:
            st[:, ROD_POSITION] = np.clip(st[:, ROD_POSITION] + noise[:, 4], 0.0, self.stroke_length)
            speed = np.maximum(st[:, STROKE] * st[:, ROD_VELOCITY] + noise[:, 5], 0.0)  # s V_L ≥ 0
            if self.settings.motor == "dc":  # and below the motor's no-load speed
                hw = self.core.sim.hardware.matrix
                speed = np.minimum(speed, 0.999 * hw[:, H_NO_LOAD_SPEED] / hw[:, H_SCREW_SPEED_GAIN])
            st[:, ROD_VELOCITY] = st[:, STROKE] * speed

    def estimate(self) -> np.ndarray:
        """The weighted-mean state as a state observation (7,): sin φ, cos φ, θ̇/10, γ̇/10, D_L/L_T, V_L/0.25, s."""
        w = self.weights()
        s = self.core.sim.states
        phi = s[:, THETA] + s[:, GAMMA]
        out = np.array([
            np.sum(w * np.sin(phi)), np.sum(w * np.cos(phi)), np.sum(w * s[:, THETA_DOT]) / THETA_DOT_SCALE,
            np.sum(w * s[:, GAMMA_DOT]) / GAMMA_DOT_SCALE, np.sum(w * s[:, ROD_POSITION]) / self.stroke_length,
            np.sum(w * s[:, ROD_VELOCITY]) / ROD_VELOCITY_SCALE, 1.0 if np.sum(w * s[:, STROKE]) >= 0 else -1.0,
        ])
        norm = math.hypot(out[0], out[1])
        if norm > 0:
            out[:2] /= norm
        return out

    def state(self) -> np.ndarray:
        """The weighted-mean physical state (8,) (θ, θ̇, γ, γ̇, D_L, V_L, s, X); φ = θ + γ averaged on the circle."""
        w = self.weights()
        s = self.core.sim.states
        out = w @ s
        phi = s[:, THETA] + s[:, GAMMA]
        circular = math.atan2(np.sum(w * np.sin(phi)), np.sum(w * np.cos(phi)))
        out[GAMMA] += _wrap(circular - out[THETA] - out[GAMMA])  # so that θ + γ is the circular mean of φ
        out[STROKE] = 1.0 if out[STROKE] >= 0 else -1.0
        return out
