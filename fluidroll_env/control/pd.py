"""``pd``: the classical feedback baseline, a PD law on the core's absolute angle.

The inner loop is written here; the angle it holds comes from the task (each task's file
has its outer loop and gains), so the same controller serves every task. It reads the state
from the state observation (``pd``), or, for an env that observes its sensors, from a model-based
estimate of the state (``pd-estimator``, `fluidroll_env.control.estimator`) or from the sensor
readings taken at face value (``pd-raw``).
"""

from __future__ import annotations

import math

import numpy as np

from ..envs.tasks.base import BASE_OBSERVATIONS
from ..physics.observation import GAMMA_DOT_SCALE, ROD_VELOCITY_SCALE, THETA_DOT_SCALE
from ..physics.sensors import SENSOR_OBSERVATION_NAMES
from .base import Controller
from .estimator import ParticleFilter, read_sensors
from .planning import core_of

__all__ = ["PDController", "STATE_SOURCES"]

STATE_SOURCES = ("auto", "state", "estimator", "raw")
"""Where `PDController` reads the state: as the env allows (``auto``: the state observation, or the estimate of
an env that observes its sensors), the state observation, a particle filter on the sensors, the raw sensors."""


class PDController(Controller):
    r"""``pd``: hold the core at a chosen angle by feedback on its absolute angle (a cascade for tasks).

    The angle φ* the inner law below holds comes from the task's outer loop
    (`Task.lean_target`, written in the task's file with its gains, ``Task.baseline_gains``):
    the constant φ* = ``target`` for the distance task; for the speed and goal tasks the core
    leans forward to speed up and backward to slow down. Keyword arguments other than
    ``kp_mNm`` and ``kd_mNm`` override the task's gains (a gain the task does not have is an
    error at `reset`).

    The law (torques in N·m, angles in rad, rates in rad/s)::

        T_m = clip(K_p (φ − φ*) + K_d φ̇,  −max_torque, +max_torque)

    with φ = atan2(sin φ, cos φ) ∈ (−π, π] the core's absolute angle (0 at the bottom of the
    pipe, negative in front of the carrier) and φ̇ = θ̇ + γ̇, both read from the observation
    (entries 0–3). Defaults: K_p = 4 mN·m/rad, K_d = 0.1 mN·m·s/rad, unless the task recommends
    others (``Task.inner_gains``); for the distance task φ* = −1.6 rad (the core about 92° ahead
    of the bottom).

    Why it works. Held at a fixed φ, the core rolls the carrier with
    θ̈ = −m' g r sin φ / (M_b R² + I_b + m_c R² − m_c R r cos φ), largest near φ = −π/2
    (≈ 7.6 rad/s² with Table I). Holding it there takes a fluid torque on the core of
    m' g r |sin φ| ≈ 0.31 N·m plus the pipe losses ½ r³ k_loss θ̇² (≈ 5.8e-4 θ̇² N·m); positive
    T_m supplies about 0.94 N·m per mN·m on the extend stroke (1.23 on the retract stroke),
    less as the rod speeds up. A constant torque lifts the core like a pendulum released
    from the bottom: it overshoots to twice its equilibrium angle, which is why constant
    torques above ≈ 0.2487 mN·m tip the core over the top. The law instead lifts the core
    at full torque, brakes it with the φ̇ term (negative torque if need be) before it reaches
    φ*, holds it there while the motor can, and saturates at +max_torque once the losses
    exceed what the motor supplies (θ̇ ≳ 11 rad/s), the core then settling where the fluid
    can still hold it. If the core ever passed the top, the wrapped angle makes the law
    push it back over to the front.

    Tuning: φ*, K_p, K_d on a grid (φ* −1.7…−1.5, K_p 2–4.8, K_d 0.06–0.12, in the units
    above) over the seeded episodes 100–109 of the default env (not the benchmark seeds 0–19);
    the best region is flat to 0.2 %. Checks: in 200 seeded default episodes, with
    max_torque from 0.25 to 3 mN·m, θ̇(0) from −π to π rad/s, γ̇(0) within ±5 rad/s and core
    masses 0.2–0.4 kg the core never passed the top (largest |φ| 2.0 rad).

    The state it reads (``source``):

    * ``"auto"`` (the default, ``pd``): the state observation, or for an env that observes its
      sensors the estimate, as ``"estimator"``;
    * ``"state"``: the state observation;
    * ``"estimator"``: the weighted mean of a `ParticleFilter` of ``particles`` particles that
      runs the env's model on the sensor observation (``pd-estimator``); the law then reads
      φ, φ̇ and the rod's speed from the estimate;
    * ``"raw"``: the sensors at face value (``pd-raw``): φ = tilt + Hall angle, θ̇ = the gyro,
      γ̇ = the change of the Hall angle over the last step, the rod's speed from the encoder.

    With a DC motor (``motor="dc"``) the torque the law asks for is turned into the voltage
    that gives it at the rod's current speed, |u| = |T|/T_stall + ω/ω_0 (the motor's model
    inverted, with its nominal constants), the valves set by the torque's sign.
    """

    name = "pd"

    def __init__(self, kp_mNm: float | None = None, kd_mNm: float | None = None, source: str = "auto",
                 particles: int = 200, seed: int = 0, **gains: float):
        super().__init__()
        for label, value in (("kp_mNm", kp_mNm), ("kd_mNm", kd_mNm), *gains.items()):
            if value is None and label in ("kp_mNm", "kd_mNm"):
                continue
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
                raise ValueError(f"pd {label} must be a finite number, got {value!r}")
        if source not in STATE_SOURCES:
            raise ValueError(f"pd source must be one of {STATE_SOURCES}, got {source!r}")
        self.inner = {k: float(v) for k, v in (("kp_mNm", kp_mNm), ("kd_mNm", kd_mNm)) if v is not None}
        self.kp = self.inner.get("kp_mNm", 4.0) * 1e-3
        self.kd = self.inner.get("kd_mNm", 0.1) * 1e-3
        self.requested = source
        self.source = "state" if source == "auto" else source  # resolved against the env at `reset`
        self.filter = ParticleFilter(particles, seed=seed)
        self.overrides = {k: float(v) for k, v in gains.items()}
        self.task = None
        self.gains: dict[str, float] = {}
        self.radius = None
        self.motor = None
        self._last_action = None
        self._last_hall = None

    def reset(self, env) -> None:
        super().reset(env)
        settings = core_of(env).settings
        sensors = settings.observation == "sensors"
        if self.requested == "auto":
            self.source = "estimator" if sensors else "state"
        elif self.requested != "state" and not sensors:
            raise ValueError(f"pd with source {self.requested!r} reads sensors; this env observes the state: use pd")
        base = env.unwrapped
        self.attach(base.task, base.params.body_radius)
        self.motor = (settings.motor_stall_torque, settings.no_load_speed) if settings.motor == "dc" else None
        self.screw_lead = core_of(env).sim.params.screw_lead
        self.stroke_length = core_of(env).sim.params.stroke_length
        if self.source == "estimator":
            self.filter.reset(env)
        self._last_action = None
        self._last_hall = None

    def attach(self, task, radius: float) -> None:
        """Follow the outer loop of ``task`` (a `Task`) for a carrier of radius ``radius`` (m).

        `reset` attaches the env's task; call it directly to use `torques` on observations of
        your own. Raises ``ValueError`` for a gain the task does not have.
        """
        unknown = sorted(set(self.overrides) - set(task.baseline_gains))
        if unknown:
            raise ValueError(f"pd option(s) {unknown} do not apply to the {task.name} task; its options: "
                             f"kp, kd, {', '.join(task.baseline_gains)}")
        self.task = task
        self.gains = {**task.baseline_gains, **self.overrides}
        inner = {"kp_mNm": 4.0, "kd_mNm": 0.1, **task.inner_gains.get(self.source, {}), **self.inner}
        self.kp = inner["kp_mNm"] * 1e-3
        self.kd = inner["kd_mNm"] * 1e-3
        self.radius = float(radius)

    def targets(self, obs: np.ndarray) -> np.ndarray:
        """The core angle φ* (rad) the inner loop holds, for (N, obs_dim) observations (the task's outer loop)."""
        return self.task.lean_target(obs, self.radius, self.gains)

    def torques(self, obs: np.ndarray) -> np.ndarray:
        """The law's torques (N·m, before clipping) for (N, obs_dim) observations."""
        obs = np.asarray(obs, dtype=np.float64).reshape(-1, np.shape(obs)[-1])
        phi = np.arctan2(obs[:, 0], obs[:, 1])
        phi_dot = obs[:, 2] * THETA_DOT_SCALE + obs[:, 3] * GAMMA_DOT_SCALE
        return self.kp * (phi - self.targets(obs)) + self.kd * phi_dot

    def state_observation(self, obs: np.ndarray) -> np.ndarray:
        """The state observation (7 entries, then the task's) that the law reads, from the env's observation."""
        obs = np.asarray(obs, dtype=np.float64)
        extras = len(self.task.extra_observations)
        if self.source == "state":
            if obs.shape[-1] != BASE_OBSERVATIONS + extras:
                raise ValueError(f"pd with source 'state' reads the state observation ({BASE_OBSERVATIONS} entries, "
                                 f"then the task's); this env gives {obs.shape[-1]}: for an env that observes its "
                                 f"sensors use pd, pd-estimator or pd-raw")
            return obs
        base = len(SENSOR_OBSERVATION_NAMES)
        if self.source == "estimator":
            if self._last_action is not None:
                self.filter.predict(self._last_action)
            self.filter.update(obs)
            return np.concatenate([self.filter.estimate(), obs[base:]])
        r = read_sensors(obs, self.stroke_length)
        phi = r["tilt"] + r["hall"]
        hall_rate = 0.0 if self._last_hall is None else _wrap(r["hall"] - self._last_hall) / self.dt
        self._last_hall = r["hall"]
        state = np.array([math.sin(phi), math.cos(phi), r["gyro"] / THETA_DOT_SCALE, hall_rate / GAMMA_DOT_SCALE,
                          r["encoder"] / self.stroke_length, r["rod_rate"] / ROD_VELOCITY_SCALE, r["stroke"]])
        return np.concatenate([state, obs[base:]])

    def law_torque(self, state: np.ndarray, info: dict) -> float:
        """The law's torque (N·m, before clipping) for one robot's state observation ``state`` and ``info``."""
        return float(self.torques(state)[0])

    def act(self, obs, info):
        state = self.state_observation(obs)
        torque = self.law_torque(state, info)
        if self.motor is None:
            action = self.torque_action(torque)
        else:  # the DC motor: the voltage that gives this torque at the rod's speed
            stall, no_load = self.motor
            speed = 2.0 * math.pi * abs(state[5] * ROD_VELOCITY_SCALE) / self.screw_lead
            voltage = min(abs(torque) / stall + speed / no_load, 1.0)
            action = np.array([math.copysign(voltage, torque)], dtype=np.float32)
        self._last_action = action
        return action

    def issued(self, action) -> None:
        """Record ``action`` as the command actually sent this step, where something changed the law's own
        (a residual policy, `fluidroll_env.control.residual`): the estimator predicts with it."""
        self._last_action = np.asarray(action, dtype=np.float32).reshape(1)

    def details(self) -> dict:
        out = {"task": getattr(self.task, "name", None), "kp_mNm_per_rad": self.kp * 1e3,
               "kd_mNm_s_per_rad": self.kd * 1e3, "source": self.source}
        if self.source == "estimator":
            out["particles"] = self.filter.particles
        out.update(self.gains or self.overrides)
        return out


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
