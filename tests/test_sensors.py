"""The sensor observation: what each sensor reads, its noise, its reproducibility, and the estimator on it.

Expected values come from the true state in ``info`` (the env still reports it), from the
sensor models as documented (nearest Hall sensor, encoder steps, the accelerometer tilted by
the carrier's acceleration) and from sampling statistics; the estimator is checked against
the true state it must converge to when the sensors are noise-free and dense.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401  (registers the ids)
from fluidroll_env.control import PDController, run_episode
from fluidroll_env.control.estimator import read_sensors
from fluidroll_env.physics.sensors import (
    SENSOR_OBSERVATION_HIGH,
    SENSOR_OBSERVATION_LOW,
    SENSOR_OBSERVATION_NAMES,
)

CLEAN = dict(observation="sensors", gyro_noise=0.0, gyro_bias=0.0, tilt_noise=0.0)
R, G, L_T, DT = 0.145, 9.8, 0.05, 0.02


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def episode(env_id="FluidRoll-v0", seed=0, steps=200, actions=None, **kwargs) -> tuple[np.ndarray, dict]:
    """Observations (steps + 1, dim) and the true state's info arrays of one seeded episode under random actions."""
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    observations, infos = [obs], [info]
    for k in range(steps):
        a = rng.uniform(-1, 1, 1) if actions is None else actions[k : k + 1]
        obs, _, _, _, info = env.step(np.asarray(a, dtype=np.float32))
        observations.append(obs)
        infos.append(info)
    env.close()
    return np.array(observations), {k: np.array([i[k] for i in infos]) for k in infos[0] if np.isscalar(infos[0][k])}


def test_the_sensor_observation_is_documented_and_stays_in_its_bounds():
    """Nine entries, named and bounded as documented; a circulating drive never leaves the bounds."""
    env = gym.make("FluidRoll-v0", observation="sensors")
    assert env.observation_space.shape == (len(SENSOR_OBSERVATION_NAMES),) == (9,)
    assert np.array_equal(env.observation_space.low, SENSOR_OBSERVATION_LOW)
    assert np.array_equal(env.observation_space.high, SENSOR_OBSERVATION_HIGH)
    obs, _ = episode(actions=np.full(200, 1.0), observation="sensors", max_torque=1e-3)
    assert np.all(obs >= SENSOR_OBSERVATION_LOW) and np.all(obs <= SENSOR_OBSERVATION_HIGH)
    assert np.all(np.abs(obs[:, 0]) < 10.0)  # the gyro's entry is not clipped on the way


def test_each_reading_is_the_documented_function_of_the_true_state():
    """Noise-free sensors: the gyro is θ̇, the tilt θ − atan2(R a, g) with a the mean θ̈ of the step, the Hall
    angle the nearest of 16 sensors to γ, the encoder D_L to its step, the rod rate its difference over dt."""
    obs, info = episode(**CLEAN)
    reads = [read_sensors(o, L_T) for o in obs]
    gyro = np.array([r["gyro"] for r in reads])
    assert np.abs(gyro - info["theta_dot"]).max() < 1e-5  # float32 rounding of θ̇/10
    accel = np.concatenate([[0.0], np.diff(info["theta_dot"]) / DT])
    tilt = np.array([r["tilt"] for r in reads])
    assert np.abs(wrap(tilt - (info["theta"] - np.arctan2(R * accel, G)))).max() < 1e-6
    hall = np.array([r["hall"] for r in reads])
    spacing = 2 * math.pi / 16
    assert np.allclose(hall / spacing, np.round(hall / spacing), atol=1e-6)  # a sensor's angle
    assert np.abs(wrap(hall - info["gamma"])).max() <= spacing / 2 + 1e-6  # the nearest one
    encoder = np.array([r["encoder"] for r in reads])
    step = 0.007 / 64
    assert np.abs(encoder - info["rod_position"]).max() <= step / 2 + 1e-8
    assert np.allclose(encoder / step, np.round(encoder / step), atol=1e-4)
    rate = np.array([r["rod_rate"] for r in reads])
    assert np.allclose(rate[1:], np.diff(encoder) / DT, atol=1e-5) and rate[0] == 0.0
    assert np.array_equal(obs[:, 7], info["stroke"])


def test_the_last_command_is_the_action_just_taken():
    actions = np.random.default_rng(5).uniform(-1, 1, 30).astype(np.float32)
    obs, _ = episode(steps=30, actions=actions, observation="sensors")
    assert obs[0, 8] == 0.0 and np.array_equal(obs[1:, 8], actions)


def test_gyro_noise_and_bias_have_the_documented_statistics():
    """Over 512 robots × 40 steps the gyro's error is a per-episode bias of standard deviation ``gyro_bias``
    plus white noise of standard deviation ``gyro_noise`` (5-sigma sampling bounds)."""
    n, steps = 512, 40
    envs = gym.make_vec("FluidRoll-v0", num_envs=n, vectorization_mode="vector_entry_point", observation="sensors",
                        gyro_noise=0.01, gyro_bias=0.02)
    obs, infos = envs.reset(seed=1)
    errors = [obs[:, 0] * 10.0 - infos["theta_dot"]]
    for _ in range(steps):
        obs, _, _, _, infos = envs.step(np.full((n, 1), 0.5, dtype=np.float32))
        errors.append(obs[:, 0].astype(np.float64) * 10.0 - infos["theta_dot"])
    envs.close()
    errors = np.array(errors)  # (steps + 1, n)
    bias = errors.mean(axis=0)
    white = errors - bias
    noise_std = white.std() * math.sqrt((steps + 1) / steps)  # one mean per robot removed
    assert abs(noise_std - 0.01) < 5 * 0.01 / math.sqrt(2 * white.size)
    assert abs(bias.std() - 0.02) < 5 * 0.02 / math.sqrt(2 * n) + 0.01 / math.sqrt(steps)
    assert abs(np.corrcoef(white[1:].ravel(), white[:-1].ravel())[0, 1]) < 0.05  # white, not a walk


def test_tilt_noise_has_its_documented_standard_deviation():
    obs, info = episode(seed=2, steps=400, observation="sensors", tilt_noise=0.02, gyro_noise=0.0, gyro_bias=0.0)
    accel = np.concatenate([[0.0], np.diff(info["theta_dot"]) / DT])
    tilt = np.arctan2(obs[:, 1].astype(np.float64), obs[:, 2].astype(np.float64))
    error = wrap(tilt - info["theta"] + np.arctan2(R * accel, G))
    assert abs(error.std() - 0.02) < 5 * 0.02 / math.sqrt(2 * error.size) and abs(error.mean()) < 5 * 0.02 / 20


def test_noise_is_reproducible_from_the_seed_and_copied_by_snapshots():
    """Same seed, same noisy observations; another seed, others; a snapshot restored mid-episode replays the noise."""
    a, _ = episode(seed=3, steps=50, observation="sensors")
    b, _ = episode(seed=3, steps=50, observation="sensors")
    c, _ = episode(seed=4, steps=50, observation="sensors")
    assert a.tobytes() == b.tobytes() and not np.array_equal(a[:, 0], c[:, 0])
    env = gym.make("FluidRollPrototype-v0")
    env.reset(seed=5)
    core = env.unwrapped.core
    for _ in range(20):
        env.step(np.array([0.7], dtype=np.float32))
    snap = core.snapshot()
    first = [env.step(np.array([0.3], dtype=np.float32))[0] for _ in range(10)]
    core.restore(snap)
    again = [env.step(np.array([0.3], dtype=np.float32))[0] for _ in range(10)]
    assert np.array(first).tobytes() == np.array(again).tobytes()
    clone = core.clone()
    clone.restore(snap)
    clone.step(np.array([0.3]))
    assert clone.observations()[0].tobytes() == first[0].tobytes()


def test_sensor_latency_observes_the_readings_of_steps_ago():
    """With a sensor latency of two steps the observation at step n is the undelayed one of step n − 2, noise
    included (the first reading stands in before the start); the last command is never delayed."""
    actions = np.random.default_rng(6).uniform(-1, 1, 40)
    now, _ = episode(seed=7, steps=40, actions=actions, observation="sensors")
    late, _ = episode(seed=7, steps=40, actions=actions, observation="sensors", sensor_delay=0.04)
    assert late[2:, :8].tobytes() == now[:-2, :8].tobytes()
    assert late[1, :8].tobytes() == now[0, :8].tobytes()
    assert np.array_equal(late[:, 8], now[:, 8])


def test_every_env_class_sees_the_same_noise_for_the_same_seeds():
    """The single env, the vector env and the SB3 adapter give the same noisy observations for the same seeds."""
    from fluidroll_env.envs.sb3 import FluidRollVecEnv

    single = [episode("FluidRollPrototype-v0", seed=s, steps=5, actions=np.full(5, 0.5))[0] for s in (20, 21)]
    venv = FluidRollVecEnv(2, "FluidRollPrototype-v0", seed=20)
    rows = [venv.reset()]
    for _ in range(5):
        rows.append(venv.step(np.full((2, 1), 0.5, dtype=np.float32))[0])
    assert np.array(rows).transpose(1, 0, 2).tobytes() == np.array(single).tobytes()


# -- the estimator -------------------------------------------------------------------------------


def test_with_noise_free_dense_sensors_the_estimator_converges_to_the_true_state():
    """Noise 0, 3600 Hall sensors, an exact encoder: after 0.5 s the particle filter's φ, θ̇ and γ̇ stay within
    0.025 rad, 0.02 rad/s and 0.1 rad/s of the true state (ten times the largest errors measured), latency and
    DC motor included; the sensors carry what the state observation does."""
    for kwargs in ({}, {"motor": "dc", "action_delay": 0.025}):
        env = gym.make("FluidRoll-v0", hall_sensors=3600, encoder_resolution=0.0, **CLEAN, **kwargs)
        pd = PDController(source="estimator")
        obs, info = env.reset(seed=100)
        pd.reset(env)
        for k in range(100):
            action = pd.act(obs, info)
            est, true = pd.filter.state(), env.unwrapped.core.sim.states[0]
            if k >= 25:
                assert abs(wrap(est[0] + est[2] - true[0] - true[2])) < 0.025
                assert abs(est[1] - true[1]) < 0.02 and abs(est[3] - true[3]) < 0.1
            obs, _, _, _, info = env.step(action)


def test_pd_on_the_estimate_does_what_pd_on_the_state_does_and_raw_sensors_do_worse():
    """On the prototype (seeded episodes 10 000–10 004): pd on the estimated state is within 3 % of pd on the
    true state; pd on the raw sensors with the same gains falls further behind."""
    sensors = gym.make("FluidRollPrototype-v0")
    state = gym.make("FluidRollPrototype-v0", observation="state")
    seeds = range(10000, 10005)
    true = np.mean([run_episode(state, PDController(), seed=s).episode_return for s in seeds])
    estimated = np.mean([run_episode(sensors, PDController(source="estimator"), seed=s).episode_return
                         for s in seeds])
    raw = np.mean([run_episode(sensors, PDController(source="raw", kp_mNm=2.0, kd_mNm=0.2), seed=s).episode_return
                   for s in seeds])
    assert abs(estimated - true) < 0.03 * true
    assert raw < estimated - 0.05 * true


@pytest.mark.parametrize("spec", ["pd-raw", "pd-estimator"])
def test_pd_on_sensors_needs_sensors_and_pd_on_the_state_needs_the_state(spec):
    """pd-raw or pd-estimator on a state env, or pd told to read the state on a sensor env, is a clear error."""
    from fluidroll_env.control import make_controller

    with pytest.raises(ValueError, match="observes the state"):
        run_episode(gym.make("FluidRoll-v0"), make_controller(spec), seed=0, max_steps=2)
    with pytest.raises(ValueError, match="use pd, pd-estimator or pd-raw"):
        run_episode(gym.make("FluidRoll-v0", observation="sensors"), PDController(source="state"), seed=0, max_steps=2)


def test_plain_pd_reads_the_state_the_env_allows():
    """``pd`` is pd on the state observation, and on an env that observes its sensors pd on the estimate."""
    from fluidroll_env.control import make_controller

    pd = make_controller("pd")
    run_episode(gym.make("FluidRollPrototype-v0"), pd, seed=10000, max_steps=3)
    assert pd.details()["source"] == "estimator" and pd.details()["particles"] == 200
    run_episode(gym.make("FluidRoll-v0"), pd, seed=10000, max_steps=3)
    assert pd.details()["source"] == "state" and "particles" not in pd.details()
