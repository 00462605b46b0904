"""Controllers for FluidRoll: the paper's feed-forward inputs, classical baselines, a trajectory
optimiser on the model itself, and trained Stable-Baselines3 agents.

A controller maps the latest observation and ``info`` to an action in [-1, 1]
(the motor torque as a fraction of the env's ``max_torque``). ``reset(env)`` is
called at the start of every episode with the (unwrapped) environment, so a
controller can read ``dt`` and ``max_torque``. ``prepare(env, seeds)`` is called
once before a set of seeded episodes (episode j starts from
``env.reset(seed=seeds[j])``); controllers that tune themselves on those
episodes (``const:best``) do it there.

`make_controller` turns a spec string into a controller:

=====================  ===========================================================
``zero``               T_m = 0 (`ZeroTorque`)
``const:<T>``          constant torque T in mN·m (`ConstantTorque`)
``const:best``         the constant torque that rolls farthest on the episodes (`BestConstantTorque`)
``paper-exp``          the paper's T_m = 0.3 e^(−t/4) mN·m (`PaperExponential`)
``pd``                 feedback on the core's absolute angle (`PDController`)
``optimal[:k=v,...]``  cross-entropy trajectory optimisation on the model (`TrajectoryOptimizer`)
``<file>.zip``         a Stable-Baselines3 model, algorithm read from the file (`SB3Agent`)
``<algo>:<file.zip>``  the same with the algorithm given
``<run folder>``       a run of ``train.py`` (zoo layout): its ``best_model.zip``
=====================  ===========================================================

The batched helpers (`SimState`, `episode_starts`, `batch_simulator`,
`rollout_returns`) step many copies of an episode's exact start state at once in
the env's own `FluidRollSimulator`, with the same physics, task and integrator,
so that a plan computed on them plays back identically in the env.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field

import numpy as np

from .progress import progress_bar

__all__ = [
    "Controller", "ZeroTorque", "ConstantTorque", "PaperExponential", "BestConstantTorque", "PDController",
    "TrajectoryOptimizer", "SB3Agent", "ConstantScan", "SimState", "make_controller", "CONTROLLER_KINDS",
    "SB3_ALGOS", "best_constant_torque", "batch_simulator", "episode_starts", "episode_horizon",
    "rollout_returns", "closed_loop_actions", "detect_algorithm", "resolve_agent",
]


class Controller:
    """Base class: override `act`; `reset` stores the env's control step and torque scale."""

    name = "controller"

    def __init__(self):
        self.dt = 0.02
        self.max_torque = 0.4e-3

    def prepare(self, env, seeds) -> None:
        """Called once before the episodes ``env.reset(seed=s)`` for ``s`` in ``seeds``; nothing by default."""

    def reset(self, env) -> None:
        """Prepare for a new episode of ``env`` (reads ``dt`` and ``max_torque``)."""
        base = env.unwrapped
        self.dt = base.dt
        self.max_torque = base.max_torque

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        """The action (shape (1,), float32) for the current observation and info."""
        raise NotImplementedError

    def torque_action(self, torque: float) -> np.ndarray:
        """The action that asks for motor torque ``torque`` (N·m); clipped to [-1, 1]."""
        return np.array([np.clip(torque / self.max_torque, -1.0, 1.0)], dtype=np.float32)

    def details(self) -> dict:
        """JSON-ready facts about the controller (its settings, what it found), for reports."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class ZeroTorque(Controller):
    """T_m = 0: the motor is off (the rod coasts if it was moving, see erratum E6)."""

    name = "zero"

    def act(self, obs, info):
        return np.zeros(1, dtype=np.float32)


class ConstantTorque(Controller):
    """The paper's feed-forward baseline: a constant motor torque ``torque_mNm`` (mN·m)."""

    def __init__(self, torque_mNm: float):
        super().__init__()
        if not math.isfinite(torque_mNm):
            raise ValueError(f"constant torque must be finite, got {torque_mNm!r} mN·m")
        self.torque = torque_mNm * 1e-3
        self.name = f"const:{torque_mNm:g}"

    def prepare(self, env, seeds) -> None:
        self._check(env.unwrapped.max_torque)

    def _check(self, max_torque: float) -> None:
        if abs(self.torque) > max_torque * (1 + 1e-12):
            raise ValueError(
                f"constant torque {self.torque * 1e3:g} mN·m exceeds the env's max_torque "
                f"{max_torque * 1e3:g} mN·m; raise max_torque"
            )

    def reset(self, env) -> None:
        super().reset(env)
        self._check(self.max_torque)

    def act(self, obs, info):
        return self.torque_action(self.torque)

    def details(self) -> dict:
        return {"torque_mNm": self.torque * 1e3}


class PaperExponential(Controller):
    """The paper's second case: T_m = T0 · exp(−t / tau), T0 in mN·m, tau in s.

    t is the time at the start of each control step (zero-order hold).
    """

    def __init__(self, initial_mNm: float = 0.3, tau: float = 4.0):
        super().__init__()
        self.initial = initial_mNm * 1e-3
        self.tau = tau
        self.name = "paper-exp"

    def act(self, obs, info):
        return self.torque_action(self.initial * math.exp(-info["time"] / self.tau))

    def details(self) -> dict:
        return {"initial_mNm": self.initial * 1e3, "tau_s": self.tau}


# -- batched rollouts on the env's own simulator ---------------------------------------------------


@dataclass
class SimState:
    """The full state of some robots of a `FluidRollSimulator`, one row per robot.

    ``states`` (n, 7) physical state (θ, θ̇, γ, γ̇, D_L, V_L, s); ``time`` (n,) s since reset;
    ``motor_torque`` (n,) N·m of the last step; ``circulations`` (n,) passes over the top;
    ``task_state`` (n, k) the task's per-episode variables; ``param_matrix`` (n, K) the
    kernel parameters and ``row_params`` the `FluidRollParams` of each robot (they differ
    between robots under domain randomisation).
    """

    states: np.ndarray
    time: np.ndarray
    motor_torque: np.ndarray
    circulations: np.ndarray
    task_state: np.ndarray
    param_matrix: np.ndarray
    row_params: list

    _ARRAYS = ("states", "time", "motor_torque", "circulations", "task_state", "param_matrix")

    @classmethod
    def capture(cls, sim, rows=None) -> SimState:
        """A copy of rows ``rows`` (default: all) of ``sim``."""
        index = np.arange(sim.num_robots) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
        return cls(
            np.array(sim.states[index], dtype=np.float64),
            np.array(sim.time[index], dtype=np.float64),
            np.array(sim.motor_torque[index], dtype=np.float64),
            np.array(sim.circulations[index], dtype=np.int64),
            np.array(sim.task_state[index], dtype=np.float64),
            np.array(sim.param_matrix[index], dtype=np.float64),
            [sim.row_params[i] for i in index],
        )

    @classmethod
    def concatenate(cls, parts) -> SimState:
        """The rows of several `SimState`s, one after the other."""
        parts = list(parts)
        arrays = [np.concatenate([getattr(p, f) for p in parts]) for f in cls._ARRAYS]
        return cls(*arrays, [params for p in parts for params in p.row_params])

    def __len__(self) -> int:
        return self.states.shape[0]

    def take(self, index) -> SimState:
        """The rows ``index`` (an integer array), e.g. to repeat an episode's start for a population."""
        index = np.asarray(index, dtype=np.int64).reshape(-1)
        return SimState(*(getattr(self, f)[index] for f in self._ARRAYS), [self.row_params[i] for i in index])

    def load(self, sim) -> None:
        """Write these rows into every row of ``sim`` (one row is broadcast to all)."""
        n = sim.num_robots
        if len(self) not in (1, n):
            raise ValueError(f"cannot load {len(self)} robot states into a simulator of {n}")
        for f in self._ARRAYS:
            getattr(sim, f)[:] = getattr(self, f)
        sim.row_params[:] = self.row_params * n if len(self) == 1 else self.row_params


def _simulator_of(env):
    sim = getattr(env.unwrapped, "sim", None)
    if sim is None or not hasattr(sim, "states"):
        raise ValueError(f"{env.unwrapped!r} is not a FluidRoll environment (no batched simulator to plan on)")
    return sim


def batch_simulator(env, num_robots: int):
    """A `FluidRollSimulator` of ``num_robots`` robots with ``env``'s physics, task, step and integrator."""
    from .simulator import FluidRollSimulator

    sim = _simulator_of(env)
    return FluidRollSimulator(
        int(num_robots), params=sim.params, task=sim.task, dt=sim.dt, max_torque=sim.max_torque,
        ctrl_cost_weight=sim.ctrl_cost_weight, reset_noise_scale=sim.reset_noise_scale, integrator=sim.integrator,
    )


def episode_starts(env, seeds) -> SimState:
    """The start state of every episode ``env.reset(seed=s)``, ``s`` in ``seeds`` (one row each)."""
    rows = []
    for s in seeds:
        env.reset(seed=int(s))
        rows.append(SimState.capture(_simulator_of(env), [0]))
    return SimState.concatenate(rows)


def episode_horizon(env) -> int:
    """Control steps left in the current episode of ``env`` (its time limit, else the task's length)."""
    return episode_horizon_from_start(env, SimState.capture(_simulator_of(env), [0]))


def _step(sim, actions: np.ndarray):
    """Step ``sim``; returns (rewards, terminated, failed) whatever the simulator's tuple length."""
    out = sim.step(actions)
    failed = out[3] if len(out) > 3 else np.zeros(sim.num_robots, dtype=bool)
    return out[0], out[1], failed


def as_float32_actions(actions) -> np.ndarray:
    """Actions rounded to float32 and clipped to [-1, 1], as float64: what the env applies to a float32 action."""
    return np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0).astype(np.float64)


def rollout_returns(env, start: SimState, actions: np.ndarray, horizon: int, sim=None) -> np.ndarray:
    """Returns of open-loop action sequences from ``start``, all stepped together.

    Args:
        env: the FluidRoll env whose physics and task to use.
        start: start states, one row per sequence or a single row for all.
        actions: (P, horizon) actions per step, or (P,) constant actions, in [-1, 1].
        horizon: number of control steps.
        sim: a simulator of P robots to reuse (else one is built).

    Returns:
        (P,) sums of rewards until termination; −inf for a sequence whose integration failed.
    """
    actions = np.asarray(actions, dtype=np.float64)
    p = actions.shape[0]
    sim = batch_simulator(env, p) if sim is None else sim
    start.load(sim)
    total = np.zeros(p)
    alive = np.ones(p, dtype=bool)
    for k in range(horizon):
        rewards, terminated, failed = _step(sim, actions if actions.ndim == 1 else actions[:, k])
        total += np.where(alive, rewards, 0.0)
        if failed.any():
            total[failed & alive] = -np.inf
            alive &= ~failed
        alive &= ~np.asarray(terminated, dtype=bool)
        if not alive.any():
            break
    total[~np.isfinite(total)] = -np.inf
    return total


def closed_loop_actions(env, controller: Controller, start: SimState, horizon: int) -> tuple[np.ndarray, float]:
    """Run ``controller`` from ``start`` (one row) on a private copy of the env's simulator.

    Returns the (horizon,) actions it applied (float32 values) and the return. The env
    itself is not touched, and the actions replayed in the env give the same return.
    """
    sim = batch_simulator(env, 1)
    start.load(sim)
    controller.reset(env)
    actions = np.zeros(horizon)
    total = 0.0
    for k in range(horizon):
        info = sim.info(0)
        a = as_float32_actions(np.asarray(controller.act(sim.observations()[0], info)).reshape(1))
        actions[k] = a[0]
        rewards, terminated, failed = _step(sim, a)
        if failed[0]:
            return actions, -math.inf
        total += float(rewards[0])
        if terminated[0]:
            break
    return actions, total


# -- const:best -----------------------------------------------------------------------------------


@dataclass
class ConstantScan:
    """Result of `best_constant_torque`: the best torque (N·m), its mean return, and every torque tried."""

    torque: float
    mean_return: float
    torques: np.ndarray = field(repr=False)
    mean_returns: np.ndarray = field(repr=False)
    seconds: float = 0.0


def best_constant_torque(env, seeds, *, coarse_points: int = 81, refine_points: int = 21, levels: int = 5,
                         beam: int = 3, low: float | None = None, high: float | None = None) -> ConstantScan:
    """The constant motor torque with the largest mean return over the episodes ``seeds``.

    A grid of ``coarse_points`` torques over [low, high] (default [0, max_torque]) is refined
    ``levels`` times: around each of the ``beam`` best torques so far a grid of
    ``refine_points`` spans ± one previous spacing, so the spacing shrinks about tenfold per
    level (from 5 µN·m to 0.5 nN·m by default). The mean return rises with the torque up to
    each episode's critical torque and drops just above it (the core starts to circulate), so
    the best constant lies just below one of those jumps; the beam keeps several candidate
    jumps in play. All torques × episodes of a level are stepped in one batch. Torques are
    rounded as the env rounds a float32 action, so `ConstantTorque` reproduces each value.
    """
    t0 = time.perf_counter()
    sim = _simulator_of(env)
    max_torque = sim.max_torque
    low = 0.0 if low is None else float(low)
    high = max_torque if high is None else float(high)
    if not (-max_torque <= low < high <= max_torque):
        raise ValueError(f"scan range [{low}, {high}] N·m must lie within ±max_torque = {max_torque} N·m")
    starts = episode_starts(env, seeds)
    n_ep = len(starts)
    horizon = episode_horizon_from_start(env, starts)
    tried: dict[float, float] = {}

    def evaluate(torques):
        actions = np.unique(as_float32_actions(np.asarray(torques) / max_torque))
        actions = np.array([a for a in actions if float(a * max_torque) not in tried])
        if actions.size:
            rows = np.tile(np.arange(n_ep), actions.size)
            returns = rollout_returns(env, starts.take(rows), np.repeat(actions, n_ep), horizon)
            for a, r in zip(actions, returns.reshape(actions.size, n_ep).mean(axis=1)):
                tried[float(a * max_torque)] = float(r)

    grid = np.linspace(low, high, coarse_points)
    evaluate(grid)
    spacing = (high - low) / max(coarse_points - 1, 1)
    for _ in range(levels):
        ranked = sorted(tried, key=lambda t: (-tried[t], t))[:beam]
        points = [np.linspace(max(low, c - spacing), min(high, c + spacing), refine_points) for c in ranked]
        evaluate(np.concatenate(points))
        spacing *= 2.0 / max(refine_points - 1, 1)
    best = max(tried, key=lambda t: (tried[t], -abs(t)))
    torques = np.array(sorted(tried))
    return ConstantScan(best, tried[best], torques, np.array([tried[t] for t in torques]),
                        time.perf_counter() - t0)


def episode_horizon_from_start(env, start: SimState) -> int:
    """Steps of an episode that begins at ``start`` (its clock): the env's time limit minus elapsed steps."""
    sim = _simulator_of(env)
    spec = getattr(env, "spec", None)
    total = getattr(spec, "max_episode_steps", None) or int(round(sim.task.episode_seconds / sim.dt))
    return max(int(total) - int(round(float(start.time[0]) / sim.dt)), 0)


class BestConstantTorque(ConstantTorque):
    """``const:best``: the constant torque that rolls farthest on the episodes being evaluated.

    `prepare(env, seeds)` finds it with `best_constant_torque` (mean return over exactly those
    seeded episodes); afterwards it is a `ConstantTorque`. In the default model the mean return
    jumps down just above the critical torque (≈ 0.2487 mN·m from rest, slightly different for
    each noisy start), so the torque found lies just below the lowest such jump that pays.
    """

    def __init__(self, **scan_options):
        Controller.__init__(self)
        self.torque = None
        self.scan: ConstantScan | None = None
        self.scan_options = scan_options
        self.name = "const:best"

    def prepare(self, env, seeds) -> None:
        self.scan = best_constant_torque(env, seeds, **self.scan_options)
        self.torque = self.scan.torque

    def reset(self, env) -> None:
        if self.torque is None:
            raise RuntimeError("const:best must be prepared on the episodes first: call prepare(env, seeds)")
        super().reset(env)

    def details(self) -> dict:
        if self.scan is None:
            return {}
        return {"torque_mNm": self.torque * 1e3, "scan_mean_return": self.scan.mean_return,
                "scan_evaluations": int(self.scan.torques.size), "scan_seconds": self.scan.seconds}


# -- pd -------------------------------------------------------------------------------------------


class PDController(Controller):
    r"""``pd``: hold the core at a chosen angle by feedback on its absolute angle (a cascade for tasks).

    For the speed and goal tasks an outer loop sets the angle the inner law below holds (see
    `targets`): lean the core forward to speed up, backward to slow down. Their gains were
    tuned on a grid over seeded episodes 100–119 of ``FluidRollSpeed-v0`` (``speed_gain`` 1–8,
    ``max_lean`` 0.5–1.6) and ``FluidRollGoal-v0`` (``goal_gain``, ``brake_gain`` 1–8,
    ``max_lean`` 1–2), not on the benchmark seeds.

    The law (torques in N·m, angles in rad, rates in rad/s)::

        T_m = clip(K_p (φ − φ*) + K_d φ̇,  −max_torque, +max_torque)

    with φ = atan2(sin φ, cos φ) ∈ (−π, π] the core's absolute angle (0 at the bottom of the
    pipe, negative in front of the carrier) and φ̇ = θ̇ + γ̇, both read from the observation
    (entries 0–3). Defaults: φ* = −1.6 rad (the core about 92° ahead of the bottom),
    K_p = 4 mN·m/rad, K_d = 0.1 mN·m·s/rad.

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
    """

    name = "pd"

    def __init__(self, target: float = -1.6, kp_mNm: float = 4.0, kd_mNm: float = 0.1, speed_gain: float = 4.0,
                 goal_gain: float = 2.0, brake_gain: float = 2.0, max_lean: float = 1.5):
        super().__init__()
        for label, value in (("target", target), ("kp_mNm", kp_mNm), ("kd_mNm", kd_mNm),
                             ("speed_gain", speed_gain), ("goal_gain", goal_gain), ("brake_gain", brake_gain),
                             ("max_lean", max_lean)):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"pd {label} must be a finite number, got {value!r}")
        self.target = float(target)
        self.kp = float(kp_mNm) * 1e-3
        self.kd = float(kd_mNm) * 1e-3
        self.speed_gain = float(speed_gain)
        self.goal_gain = float(goal_gain)
        self.brake_gain = float(brake_gain)
        self.max_lean = float(max_lean)
        self.task = "distance"
        self.radius = 0.145

    def reset(self, env) -> None:
        super().reset(env)
        base = env.unwrapped
        self.task = getattr(getattr(base, "task", None), "name", "distance")
        self.radius = base.params.body_radius

    def targets(self, obs: np.ndarray) -> np.ndarray:
        """The core angle φ* (rad) the inner loop holds, for (N, obs_dim) observations.

        distance: the constant ``target``; speed: φ* = clip(−``speed_gain`` (v* − v), ±``max_lean``)
        (rad per m/s); goal: φ* = clip(−``goal_gain`` (x* − x) + ``brake_gain`` v, ±``max_lean``)
        (rad per m and per m/s), so the core leans forward to go and backward to brake. v* − v
        and x* − x are read from the task's observation entries, v = R θ̇.
        """
        from .simulator import THETA_DOT_SCALE
        from .tasks import GOAL_SCALE, SPEED_SCALE

        if self.task == "speed":
            error = obs[:, 8] * SPEED_SCALE
            return np.clip(-self.speed_gain * error, -self.max_lean, self.max_lean)
        if self.task == "goal":
            error = obs[:, 7] * GOAL_SCALE
            speed = obs[:, 2] * THETA_DOT_SCALE * self.radius
            return np.clip(-self.goal_gain * error + self.brake_gain * speed, -self.max_lean, self.max_lean)
        return np.full(obs.shape[0], self.target)

    def torques(self, obs: np.ndarray) -> np.ndarray:
        """The law's torques (N·m, before clipping) for (N, obs_dim) observations."""
        from .simulator import GAMMA_DOT_SCALE, THETA_DOT_SCALE

        obs = np.asarray(obs, dtype=np.float64).reshape(-1, np.shape(obs)[-1])
        phi = np.arctan2(obs[:, 0], obs[:, 1])
        phi_dot = obs[:, 2] * THETA_DOT_SCALE + obs[:, 3] * GAMMA_DOT_SCALE
        return self.kp * (phi - self.targets(obs)) + self.kd * phi_dot

    def act(self, obs, info):
        return self.torque_action(float(self.torques(obs)[0]))

    def details(self) -> dict:
        out = {"task": self.task, "kp_mNm_per_rad": self.kp * 1e3, "kd_mNm_s_per_rad": self.kd * 1e3}
        if self.task == "speed":
            out.update(speed_gain_rad_s_per_m=self.speed_gain, max_lean_rad=self.max_lean)
        elif self.task == "goal":
            out.update(goal_gain_rad_per_m=self.goal_gain, brake_gain_rad_s_per_m=self.brake_gain,
                       max_lean_rad=self.max_lean)
        else:
            out["target_rad"] = self.target
        return out


# -- optimal --------------------------------------------------------------------------------------


def _state_key(start: SimState) -> bytes:
    """Bytes that identify one robot's full start state (a plan is valid for exactly that start)."""
    return b"".join(np.ascontiguousarray(getattr(start, f)).tobytes() for f in SimState._ARRAYS)


def _setting_key(env) -> bytes:
    """Bytes that identify the physics, task, step and integrator of ``env`` (what a plan depends on)."""
    sim = _simulator_of(env)
    return repr((sim.params, sim.dt, sim.max_torque, sim.ctrl_cost_weight, repr(sim.integrator),
                 repr(sim.task))).encode()


def _interpolation_matrix(knots: int, horizon: int) -> np.ndarray:
    """(horizon, knots) weights of a piecewise-linear sequence through ``knots`` evenly spaced values."""
    if knots >= horizon:
        return np.eye(horizon)
    if knots < 2:
        return np.ones((horizon, 1))
    position = np.linspace(0.0, knots - 1.0, horizon)
    left = np.minimum(np.floor(position).astype(int), knots - 2)
    w = position - left
    m = np.zeros((horizon, knots))
    m[np.arange(horizon), left] = 1.0 - w
    m[np.arange(horizon), left + 1] = w
    return m


class TrajectoryOptimizer(Controller):
    """``optimal``: the best torque sequence found for each episode by optimising on the model itself.

    It plans the whole episode from the env's exact start state (in `prepare`, or at `reset`
    for an episode it was not prepared for), then plays the plan open loop. The plan is an
    estimate (from below) of the best any controller can do on that episode, the yardstick
    other controllers are divided by.

    Method: the cross-entropy method over residuals added to a warm start, in stages of
    increasing resolution. The warm start is the sequence of the `PDController` (run on a copy
    of the simulator), so the result is never worse than ``pd``. Stage i perturbs the best
    sequence so far by a piecewise-linear residual through ``knots[i]`` evenly spaced values
    (``knots`` ≥ horizon: every step free), drawn from a diagonal Gaussian of initial spread
    ``sigmas[i]`` (in action units); each of ``iterations`` rounds samples ``population``
    residuals (the first is the current mean), clips the actions to [-1, 1], rolls all of them
    out together in the batched simulator, and moves the mean and spread towards the best
    ``elite_fraction`` (smoothing ``smoothing``). The best sequence ever evaluated is kept.
    Candidates are rounded to float32, so the plan replays exactly in the env.

    The random numbers come from ``seed`` and the start state, so a plan depends only on the
    episode and the seed. `prepare` plans all the episodes of an evaluation in one batch (the
    kernel then uses every core); `reset` plans an episode it has not seen alone, with the same
    result. With the defaults (4 stages × 30 rounds × 256 candidates, 30 720 rollouts of the
    episode) that takes about 4–6 s per episode on two cores.

    How good it is, on seeds 0–19 of the default env: 7.941 m against ``pd``'s 7.873 m
    (+0.9 %). Doubling the population or the rounds, or adding a stage with every step free,
    adds under 0.01 %; a finite-difference gradient from its plans under 0.005 % (the optimum
    sits next to the cliff where the core tips over the top); searches from zero or from full
    torque, even with 8× the population, end 0.2–0.3 % lower than the ``pd`` warm start.

    Args:
        population: candidates per round.
        iterations: rounds per stage.
        knots: residual resolution of each stage (number of values over the episode).
        sigmas: initial spread of each stage (action units).
        elite_fraction: share of each round that moves the distribution.
        smoothing: weight of the new elite statistics in the update (0–1].
        seed: random seed.
        warm_start: the controller whose sequence seeds the search (``"pd"``, the default, is
            `PDController()`); None starts from zero torque.
        progress: show a progress bar over the rounds.
    """

    name = "optimal"

    def __init__(self, population: int = 256, iterations: int = 30, knots=(10, 20, 40, 100),
                 sigmas=(0.3, 0.15, 0.1, 0.05), elite_fraction: float = 0.1, smoothing: float = 0.7, seed: int = 0,
                 warm_start: Controller | None | str = "pd", progress: bool = False):
        super().__init__()
        knots, sigmas = tuple(int(k) for k in knots), tuple(float(s) for s in sigmas)
        if len(knots) != len(sigmas) or not knots:
            raise ValueError(f"optimal: knots {knots} and sigmas {sigmas} must be non-empty and of equal length")
        if population < 2 or iterations < 0 or min(knots) < 1 or min(sigmas) <= 0:
            raise ValueError("optimal: population must be ≥ 2, iterations ≥ 0, knots ≥ 1 and sigmas > 0")
        if not (0 < elite_fraction <= 1 and 0 < smoothing <= 1):
            raise ValueError("optimal: elite_fraction and smoothing must lie in (0, 1]")
        self.population = int(population)
        self.iterations = int(iterations)
        self.knots = knots
        self.sigmas = sigmas
        self.elite_fraction = float(elite_fraction)
        self.smoothing = float(smoothing)
        self.seed = int(seed)
        self.warm_start = PDController() if warm_start == "pd" else warm_start
        self.progress = progress
        self.plan = np.zeros(0)
        self.plan_return = math.nan
        self.warm_start_return = math.nan
        self.history: list[dict] = []
        self._plans: dict[bytes, tuple] = {}
        self._k = 0

    def prepare(self, env, seeds) -> None:
        """Plan every episode ``env.reset(seed=s)``, ``s`` in ``seeds``, in one batch (uses all cores)."""
        starts = episode_starts(env, seeds)
        t0 = time.perf_counter()
        plans = self.optimize_batch(env, starts)
        seconds = (time.perf_counter() - t0) / max(len(starts), 1)
        for j, plan in enumerate(plans):
            self._plans[_setting_key(env) + _state_key(starts.take([j]))] = (*plan, seconds)

    def reset(self, env) -> None:
        super().reset(env)
        start = SimState.capture(_simulator_of(env), [0])
        key = _setting_key(env) + _state_key(start)
        if key not in self._plans:
            t0 = time.perf_counter()
            self._plans[key] = (*self.optimize_batch(env, start)[0], time.perf_counter() - t0)
        self.plan, self.plan_return, self.warm_start_return, seconds = self._plans[key]
        self.history.append({"planned_return": self.plan_return, "warm_start_return": self.warm_start_return,
                             "seconds": seconds})
        self._k = 0

    def optimize(self, env, start: SimState) -> tuple[np.ndarray, float, float]:
        """Plan from ``start`` (one row): returns (actions (horizon,), their return, the warm start's return)."""
        return self.optimize_batch(env, start.take([0]))[0]

    def optimize_batch(self, env, starts: SimState) -> list[tuple[np.ndarray, float, float]]:
        """Plan from each row of ``starts``; all episodes' candidates are stepped in one batch.

        Each episode's plan is the same as if it were planned alone (its own random stream,
        independent rows), only faster. Returns one (actions, return, warm-start return) per row.
        """
        n_ep = len(starts)
        horizons = {episode_horizon_from_start(env, starts.take([j])) for j in range(n_ep)}
        if len(horizons) != 1:
            return [self.optimize_batch(env, starts.take([j]))[0] for j in range(n_ep)]
        horizon = horizons.pop()
        if horizon == 0:
            return [(np.zeros(0), 0.0, 0.0)] * n_ep
        best = np.zeros((n_ep, horizon))
        best_r = np.zeros(n_ep)
        for j in range(n_ep):
            if self.warm_start is None:
                best_r[j] = rollout_returns(env, starts.take([j]), best[j : j + 1], horizon)[0]
            else:
                best[j], best_r[j] = closed_loop_actions(env, self.warm_start, starts.take([j]), horizon)
        warm_r = best_r.copy()
        rngs = [np.random.default_rng([self.seed, zlib.crc32(_state_key(starts.take([j])))]) for j in range(n_ep)]
        pop = self.population
        n_elite = max(2, int(round(pop * self.elite_fraction)))
        sim = batch_simulator(env, n_ep * pop)
        rows = starts.take(np.repeat(np.arange(n_ep), pop))
        bar = progress_bar(len(self.knots) * self.iterations,
                           f"optimal: planning {n_ep} episode{'s' if n_ep > 1 else ''}", self.progress, leave=False)
        try:
            for knots, sigma in zip(self.knots, self.sigmas):
                m = _interpolation_matrix(knots, horizon)
                base = best.copy()
                mean = np.zeros((n_ep, m.shape[1]))
                spread = np.full((n_ep, m.shape[1]), sigma)
                for _ in range(self.iterations):
                    z = np.stack([rng.standard_normal((pop, m.shape[1])) for rng in rngs])
                    z = mean[:, None, :] + spread[:, None, :] * z
                    z[:, 0] = mean
                    candidates = as_float32_actions(base[:, None, :] + z @ m.T)
                    returns = rollout_returns(env, rows, candidates.reshape(n_ep * pop, horizon), horizon, sim=sim)
                    returns = returns.reshape(n_ep, pop)
                    for j in range(n_ep):
                        i = int(np.argmax(returns[j]))
                        if returns[j, i] > best_r[j]:
                            best_r[j], best[j] = returns[j, i], candidates[j, i]
                        elite = z[j, np.argsort(-returns[j], kind="stable")[:n_elite]]
                        mean[j] = (1 - self.smoothing) * mean[j] + self.smoothing * elite.mean(axis=0)
                        spread[j] = (1 - self.smoothing) * spread[j] + self.smoothing * elite.std(axis=0) + 1e-4 * sigma
                    bar.update(1)
                    bar.set_postfix_str(f"mean return {best_r.mean():.4f}")
        finally:
            bar.close()
        return [(best[j].copy(), float(best_r[j]), float(warm_r[j])) for j in range(n_ep)]

    def act(self, obs, info):
        """The plan's next action; after the planned horizon, the last one is held."""
        if self.plan.size == 0:
            return np.zeros(1, dtype=np.float32)
        a = self.plan[min(self._k, self.plan.size - 1)]
        self._k += 1
        return np.array([a], dtype=np.float32)

    def details(self) -> dict:
        out = {"population": self.population, "iterations_per_stage": self.iterations, "knots": list(self.knots),
               "sigmas": list(self.sigmas), "elite_fraction": self.elite_fraction, "smoothing": self.smoothing,
               "seed": self.seed, "warm_start": getattr(self.warm_start, "name", None)}
        if self.history:
            out["planned_returns"] = [h["planned_return"] for h in self.history]
            out["warm_start_returns"] = [h["warm_start_return"] for h in self.history]
            out["planning_seconds"] = [h["seconds"] for h in self.history]
        return out


# -- Stable-Baselines3 agents ---------------------------------------------------------------------

SB3_ALGOS = {
    "a2c": ("stable_baselines3", "A2C"), "ddpg": ("stable_baselines3", "DDPG"), "dqn": ("stable_baselines3", "DQN"),
    "ppo": ("stable_baselines3", "PPO"), "sac": ("stable_baselines3", "SAC"), "td3": ("stable_baselines3", "TD3"),
    "ars": ("sb3_contrib", "ARS"), "crossq": ("sb3_contrib", "CrossQ"), "qrdqn": ("sb3_contrib", "QRDQN"),
    "tqc": ("sb3_contrib", "TQC"), "trpo": ("sb3_contrib", "TRPO"),
}
"""Algorithms an agent file may come from: name → (package, class)."""


def detect_algorithm(path: str) -> str:
    """The algorithm (a key of `SB3_ALGOS`) that saved the SB3 model ``path``, read from its ``data``.

    The policy's module names it (``stable_baselines3.sac.policies`` → sac); for the shared
    actor-critic policy the saved hyper-parameters decide (``clip_range``: ppo,
    ``cg_max_steps``: trpo, else a2c), and DDPG is told from TD3 by its policy delay of 1
    with no target smoothing.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise ValueError(f"{path} is not a Stable-Baselines3 model file, or not all of one (truncated or foreign?): "
                         f"{type(exc).__name__}: {exc}") from None
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    if "recurrent" in module:
        raise ValueError(f"{path} holds a recurrent policy ({module}), which needs its hidden state; not supported")
    parts = module.split(".")
    algo = parts[1] if len(parts) >= 3 and parts[-1] == "policies" else "common"
    if algo == "common":
        if "clip_range" in data:
            return "ppo"
        if "cg_max_steps" in data:
            return "trpo"
        if "normalize_advantage" in data or "gae_lambda" in data:
            return "a2c"
        raise ValueError(f"cannot tell which algorithm saved {path}; name it as <algo>:{path}")
    if algo == "td3" and data.get("policy_delay") == 1 and not data.get("target_policy_noise"):
        return "ddpg"
    if algo not in SB3_ALGOS:
        raise ValueError(f"{path} was saved by {module.split('.')[0]}.{algo}, which is not supported; "
                         f"supported: {', '.join(sorted(SB3_ALGOS))}")
    return algo


def _zoo_yaml(path: str):
    """Read a YAML file written by rl-baselines3-zoo or ``train.py`` (plain, or the zoo's OrderedDict tags)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def ordered_dict(loader, suffix, node):
        pairs = loader.construct_sequence(node, deep=True)
        items = pairs[0] if len(pairs) == 1 and isinstance(pairs[0], list) else pairs
        return {k: v for k, v in items}

    def other(loader, suffix, node):
        if isinstance(node, yaml.MappingNode):
            return loader.construct_mapping(node, deep=True)
        if isinstance(node, yaml.SequenceNode):
            return loader.construct_sequence(node, deep=True)
        return loader.construct_scalar(node)

    Loader.add_multi_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered_dict)
    Loader.add_multi_constructor("tag:yaml.org,2002:python/", other)
    with open(path, encoding="utf-8") as f:
        return yaml.load(f, Loader=Loader)  # noqa: S506 - a SafeLoader subclass


def resolve_agent(path: str, algo: str | None = None) -> dict:
    """Where an agent spec's model is and which algorithm saved it.

    ``path`` is an SB3 ``.zip`` or a run folder ``logs/<algo>/<env>_<n>/`` (rl-baselines3-zoo's
    layout, as ``train.py`` writes it): there ``best_model.zip`` is preferred, else
    ``<env>.zip``; the algorithm is ``algo`` if given, else the ``algo`` of ``<env>/args.yml``,
    else the folder above the run folder, else read from the model file.

    Returns ``{"model": file, "algo": name, "run_dir": folder or None, "env_id": id or None,
    "env_kwargs": the run's env kwargs or None}``.
    """
    info = {"model": None, "algo": algo, "run_dir": None, "env_id": None, "env_kwargs": None}
    if os.path.isdir(path):
        run_dir = os.path.normpath(path)
        info["run_dir"] = run_dir
        name = os.path.basename(run_dir)
        env_id = name.rsplit("_", 1)[0] if name.rsplit("_", 1)[-1].isdigit() else name
        args = {}
        for candidate in (os.path.join(run_dir, env_id, "args.yml"), os.path.join(run_dir, "args.yml")):
            if os.path.isfile(candidate):
                try:
                    loaded = _zoo_yaml(candidate)
                except Exception as exc:
                    raise ValueError(f"{candidate} cannot be read: {exc}") from None
                args = loaded if isinstance(loaded, dict) else {}
                break
        env_id = args.get("env", env_id)
        info["env_id"] = env_id
        info["env_kwargs"] = args.get("env_kwargs")
        for model in ("best_model.zip", f"{env_id}.zip"):
            if os.path.isfile(os.path.join(run_dir, model)):
                info["model"] = os.path.join(run_dir, model)
                break
        else:
            raise ValueError(f"run folder {path} holds neither best_model.zip nor {env_id}.zip")
        if info["algo"] is None:
            parent = os.path.basename(os.path.dirname(os.path.abspath(run_dir))).lower()
            info["algo"] = args.get("algo") or (parent if parent in SB3_ALGOS else None)
        if os.path.isfile(os.path.join(run_dir, env_id, "vecnormalize.pkl")):
            warnings.warn(f"{path} has observation normalisation statistics (vecnormalize.pkl); they are not "
                          "applied: the agent acts on raw observations", stacklevel=2)
    elif os.path.isfile(path):
        info["model"] = path
    else:
        raise ValueError(f"agent {path!r}: no such file or folder")
    if info["algo"] is None:
        info["algo"] = detect_algorithm(info["model"])
    info["algo"] = str(info["algo"]).lower()
    if info["algo"] not in SB3_ALGOS:
        raise ValueError(f"agent {path!r}: unknown algorithm {info['algo']!r}; known: {', '.join(sorted(SB3_ALGOS))}")
    return info


class SB3Agent(Controller):
    """A trained Stable-Baselines3 agent, acting deterministically on the raw observations.

    ``act`` returns ``model.predict(obs, deterministic=True)``; no normalisation wrapper is
    applied. ``path`` is a model ``.zip`` or a run folder (see `resolve_agent`).
    """

    def __init__(self, path: str, algo: str | None = None, name: str | None = None, device: str = "cpu"):
        super().__init__()
        import importlib

        self.source = resolve_agent(path, algo)
        self.algo = self.source["algo"]
        package, cls_name = SB3_ALGOS[self.algo]
        try:
            cls = getattr(importlib.import_module(package), cls_name)
        except ImportError as exc:
            raise ValueError(f"agent {path!r} needs {package} ({exc})") from None
        model_path = self.source["model"]
        if not zipfile.is_zipfile(model_path):
            raise ValueError(f"{model_path} is not a Stable-Baselines3 model (not a zip archive: truncated or "
                             "foreign?)")
        # Schedules saved as closures may not unpickle elsewhere; prediction does not need them.
        custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
        try:
            self.model = cls.load(model_path, device=device, custom_objects=custom)
        except Exception as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{model_path} cannot be loaded as a {cls_name} model: {reason}") from None
        self.name = name or path

    def prepare(self, env, seeds) -> None:
        self._check(env)

    def _check(self, env) -> None:
        want, have = env.observation_space.shape, self.model.observation_space.shape
        if want != have:
            raise ValueError(f"agent {self.name!r} observes shape {have}, the env gives {want}")
        if self.model.action_space.shape != env.action_space.shape:
            raise ValueError(f"agent {self.name!r} acts with shape {self.model.action_space.shape}, "
                             f"the env takes {env.action_space.shape}")

    def act(self, obs, info):
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float32).reshape(1)

    def details(self) -> dict:
        return {"algo": self.algo, "model": self.source["model"], "run_dir": self.source["run_dir"],
                "trained_env_id": self.source["env_id"], "trained_env_kwargs": self.source["env_kwargs"]}


# -- specs ----------------------------------------------------------------------------------------

CONTROLLER_KINDS = (
    "zero", "const:<torque in mN·m>", "const:best", "paper-exp",
    "pd[:target=..,kp=..,kd=..,speed_gain=..,goal_gain=..,brake_gain=..,max_lean=..]",
    "optimal[:population=..,iterations=..,knots=a/b/..,sigmas=a/b/..]", "<model>.zip", "<algo>:<model>.zip",
    "<run folder>",
)
"""The spec forms `make_controller` accepts."""


def _options(spec: str, text: str, allowed: dict) -> dict:
    """Parse ``k=v,k=v`` with each value converted by ``allowed[k]``."""
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in allowed:
            raise ValueError(f"controller {spec!r}: bad option {item!r}; options: {', '.join(allowed)}")
        try:
            out[key] = allowed[key](value.strip())
        except ValueError:
            raise ValueError(f"controller {spec!r}: option {key} has a bad value {value!r}") from None
    return out


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split("/"))


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split("/"))


def make_controller(spec: str, *, seed: int = 0, progress: bool = False, device: str = "cpu") -> Controller:
    """The controller a spec string names (see the module docstring and `CONTROLLER_KINDS`).

    Args:
        spec: e.g. ``"const:0.27"``, ``"pd"``, ``"optimal:population=64"``, ``"ppo:agent.zip"``.
        seed: random seed of controllers that draw numbers (``optimal``).
        progress: let controllers that take long show a progress bar.
        device: torch device of SB3 agents.

    Raises:
        ValueError: an unknown or malformed spec (the message lists the valid kinds), a missing
            agent file, or one that cannot be loaded.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"controller spec must be a non-empty string, got {spec!r}; "
                         f"valid kinds: {', '.join(CONTROLLER_KINDS)}")
    spec = spec.strip()
    kind, sep, arg = spec.partition(":")
    if spec == "zero":
        return ZeroTorque()
    if spec == "paper-exp":
        return PaperExponential()
    if kind == "const" and sep:
        if arg == "best":
            return BestConstantTorque()
        try:
            value = float(arg)
        except ValueError:
            raise ValueError(f"controller {spec!r}: const needs a torque in mN·m or 'best', got {arg!r}") from None
        return ConstantTorque(value)
    if kind == "pd":
        opts = _options(spec, arg, {"target": float, "kp": float, "kd": float, "speed_gain": float,
                                    "goal_gain": float, "brake_gain": float, "max_lean": float})
        renamed = {"kp": "kp_mNm", "kd": "kd_mNm"}
        ctrl = PDController(**{renamed.get(k, k): v for k, v in opts.items()})
        ctrl.name = spec
        return ctrl
    if kind == "optimal":
        opts = _options(spec, arg, {"population": int, "iterations": int, "knots": _ints, "sigmas": _floats,
                                    "elite_fraction": float, "smoothing": float, "seed": int})
        if "knots" in opts and "sigmas" not in opts:
            default = TrajectoryOptimizer().sigmas
            opts["sigmas"] = tuple(default[min(i, len(default) - 1)] for i in range(len(opts["knots"])))
        opts.setdefault("seed", seed)
        ctrl = TrajectoryOptimizer(progress=progress, **opts)
        ctrl.name = spec
        return ctrl
    if sep and kind.lower() in SB3_ALGOS and arg:
        return SB3Agent(arg, algo=kind.lower(), name=spec, device=device)
    if spec.endswith(".zip") or os.path.isdir(spec) or os.sep in spec or "/" in spec:
        return SB3Agent(spec, name=spec, device=device)
    raise ValueError(f"unknown controller {spec!r}; valid kinds: {', '.join(CONTROLLER_KINDS)}")
