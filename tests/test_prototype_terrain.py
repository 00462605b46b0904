"""The prototype's options on a terrain: latency, the DC motor and the sensors where the ground is not flat.

The options and the terrain share the compiled kernels (docs/prototype.md, docs/terrain.md):
a hardware step integrates X and the slope terms, checks contact and undoes a step that would
leave the ground, and the sensors see the path. Expected values come from the reference
transcription of §11 (``reference_terrain.py``), from the sensor model as documented and from
replaying the same actions.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import reference_terrain

import fluidroll_env  # noqa: F401  (registers the ids)
from fluidroll_env.control import PumpController, run_episode
from fluidroll_env.control.estimator import read_sensors
from fluidroll_env.envs.tasks import PitTask

PROTOTYPE = dict(motor="dc", observation="sensors", action_delay=0.025)
R, G, DT = 0.145, 9.8, 0.02


def pit_shape():
    """The pit's centre path as the reference evaluates it (scipy's spline through the task's points)."""
    profile = PitTask().terrain.to_dict()["profile"]
    return reference_terrain.spline_terrain(profile["x"], profile["h"])


def test_the_options_step_on_the_pit_and_a_restored_snapshot_replays_exactly():
    """DC motor, sensors and latency on FluidRollPit-v0: the robot moves along the well, and the steps from a
    snapshot replay bit for bit after a restore (state, X, delay line, motor, sensor noise, normal force)."""
    env = gym.make("FluidRollPit-v0", **PROTOTYPE)
    core = env.unwrapped.core
    obs, info = env.reset(seed=10000)
    rng = np.random.default_rng(5)
    rocking = np.where(np.arange(70) % 40 < 20, 0.7, -0.7)[:, None]  # a swing of 0.8 s each way
    actions = (rocking + rng.uniform(-0.3, 0.3, (70, 1))).astype(np.float32)
    for a in actions[:40]:
        obs, _, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated) and env.observation_space.contains(obs)
    assert abs(info["horizontal_position"]) > 0.01 and info["slope_angle"] != 0.0
    assert info["normal_force"] > 0.0 and math.isfinite(info["motor_electrical_energy"])
    snapshot = core.snapshot()
    at_snapshot = core.infos()

    def replay():
        out = []
        for a in actions[40:]:
            obs, reward, _, _, info = env.step(a)
            out.append((obs.copy(), reward, {k: v for k, v in info.items() if np.isscalar(v)}))
        return out

    first = replay()
    core.restore(snapshot)
    assert all(np.array_equal(at_snapshot[k], v) for k, v in core.infos().items() if k in at_snapshot)
    second = replay()
    for (obs1, r1, info1), (obs2, r2, info2) in zip(first, second):
        assert np.array_equal(obs1, obs2) and r1 == r2
        assert info1 == info2


def test_the_dc_motor_reports_the_normal_force_under_its_own_torque():
    """With the DC motor at a constant voltage fraction u, info's N is §11's under the motor's torque at the
    end of the step, T = T_stall (|u| − ω/ω_0), as the reference computes it (it drives the pump with |T|)."""
    u = float(np.float32(0.6))  # the action as the env applies it
    env = gym.make("FluidRollPit-v0", motor="dc")
    settings = env.unwrapped.core.settings
    env.reset(seed=10001)
    shape = pit_shape()
    for _ in range(60):
        _, _, _, _, info = env.step(np.array([u], dtype=np.float32))
        speed = 2.0 * math.pi / 0.007 * info["stroke"] * info["rod_velocity"]  # ω at the screw (rad/s)
        torque = settings.motor_stall_torque * (u - speed / settings.no_load_speed)
        state = [info[k] for k in ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity",
                                   "horizontal_position")]
        expected = reference_terrain.normal_force(state, torque, info["stroke"], shape)
        assert abs(info["normal_force"] / expected - 1.0) < 1e-10


def test_a_step_that_would_leave_the_ground_is_undone_with_the_options_on():
    """Full voltage tips the core over and its circulation lifts the carrier: that step is refused, as on the
    ideal source (§11 Contact), and the robot, its delay line and its motor stay as they were."""
    env = gym.make("FluidRollPit-v0", motor="dc", action_delay=0.025)
    core = env.unwrapped.core
    env.reset(seed=10000)
    for _ in range(500):
        before, hardware = core.sim.states.copy(), core.sim.hardware.state.copy()
        _, reward, terminated, _, info = env.step(np.array([1.0], dtype=np.float32))
        if info["lost_contact"]:
            break
    assert info["lost_contact"] and terminated and not info["numerical_error"]
    assert np.array_equal(core.sim.states, before) and np.array_equal(core.sim.hardware.state, hardware)


def test_the_tilt_reading_sees_the_slope_and_the_curvature_of_the_path():
    """Noise-free sensors on the pit: the tilt is θ − atan2(f_x, f_z), f the specific force at the centre, with
    the mean θ̈ of the step along the path (slope angle α) and the centripetal R² κ θ̇² across it."""
    env = gym.make("FluidRollPit-v0", observation="sensors", gyro_noise=0.0, gyro_bias=0.0, tilt_noise=0.0)
    obs, info = env.reset(seed=10002)
    terrain = env.unwrapped.core.sim.row_terrains[0]
    rng = np.random.default_rng(6)
    errors, flat_errors = [], []
    for _ in range(150):
        prev = info["theta_dot"]
        obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        if terminated or truncated:
            break
        accel = (info["theta_dot"] - prev) / DT
        x = info["horizontal_position"]
        alpha, kappa = float(terrain.slope_angle(x)), float(terrain.curvature(x))
        centripetal = R * R * kappa * info["theta_dot"] ** 2
        f_x = R * accel * math.cos(alpha) - centripetal * math.sin(alpha)
        f_z = R * accel * math.sin(alpha) + centripetal * math.cos(alpha) + G
        tilt = read_sensors(obs, 0.05)["tilt"]
        errors.append(abs(math.remainder(tilt - (info["theta"] - math.atan2(f_x, f_z)), 2 * math.pi)))
        flat_errors.append(abs(math.remainder(tilt - (info["theta"] - math.atan2(R * accel, G)), 2 * math.pi)))
    assert max(errors) < 1e-6  # float32 rounding of sin and cos of the tilt
    assert max(flat_errors) > 1e-3  # the flat plane's formula would not do


def test_the_pumping_law_still_escapes_the_pit_on_sensors_with_latency():
    """The ideal motor, the sensors (the law on the particle filter's estimate, on the pit's map) and a 10 ms
    latency: the pumping law still gets out of the well (tuning seeds 10 000-10 002)."""
    env = gym.make("FluidRollPit-v0", observation="sensors", action_delay=0.01)
    for seed in (10000, 10001, 10002):
        trajectory = run_episode(env, PumpController(), seed=seed)
        assert trajectory["escaped"][-1] and not trajectory["lost_contact"].any()
        assert trajectory["time"][-1] < 8.0
