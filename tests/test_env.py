"""The Gymnasium interface of FluidRoll-v0: registration, API conformance, determinism, actions,
reset options, observations, rewards and info, as the env's docstring documents them."""

from __future__ import annotations

import copy
import doctest
import math
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import fluidroll_env
import fluidroll_env.envs.single
import fluidroll_env.physics.params
from fluidroll_env import FluidRollParams

STEPS = 200
# The keys `info` documents (env docstring).
INFO_KEYS = (
    "theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "x", "time",
    "motor_torque", "circulations", "upper_hemisphere", "reward_terms", "numerical_error", "horizontal_position",
    "height", "slope_angle", "normal_force", "lost_contact",
)
FLOAT_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "x", "time", "motor_torque",
              "horizontal_position", "height", "slope_angle", "normal_force")
BODY_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot")
# The documented observation bounds (env docstring, "Observation Space").
OBS_LOW = np.array([-1, -1, -10, -10, 0, -10, -1], dtype=np.float32)
OBS_HIGH = np.array([1, 1, 10, 10, 1, 10, 1], dtype=np.float32)


def random_actions(seed, n=STEPS, low=-1.0, high=1.0):
    return np.random.default_rng(seed).uniform(low, high, (n, 1)).astype(np.float32)


def step_record(result):
    """A step's result with the observation and info made comparable with ==."""
    obs, reward, terminated, truncated, info = result
    return obs.tobytes(), reward, terminated, truncated, repr(sorted(info.items()))


def expected_observation(info, stroke_length):
    """The documented scaling of the observation, from the physical values in info (float64, unclipped)."""
    phi = info["theta"] + info["gamma"]
    return np.array([
        math.sin(phi), math.cos(phi), info["theta_dot"] / 10.0, info["gamma_dot"] / 10.0,
        info["rod_position"] / stroke_length, info["rod_velocity"] / 0.25, info["stroke"],
    ])


# -- registration ------------------------------------------------------------------------------


def test_registered_with_200_step_limit():
    """FluidRoll-v0 is registered with max_episode_steps=200 and gym.make wraps it in a TimeLimit."""
    assert gym.spec("FluidRoll-v0").max_episode_steps == 200
    env = gym.make("FluidRoll-v0")
    assert env.spec.max_episode_steps == 200
    assert isinstance(env, gym.wrappers.TimeLimit)
    assert isinstance(env.unwrapped, fluidroll_env.FluidRollEnv)
    env.close()


def test_make_with_module_prefix_in_fresh_interpreter():
    """gym.make("fluidroll_env:FluidRoll-v0") imports the package itself and builds the env."""
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('fluidroll_env:FluidRoll-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "assert type(env.unwrapped).__name__ == 'FluidRollEnv', env\n"
        "assert env.spec.max_episode_steps == 200, env.spec\n"
        "assert obs.shape == (7,)\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr


def test_params_reach_the_env():
    """`params` given to gym.make is the env's FluidRollParams, as an object or as a mapping."""
    p = FluidRollParams(core_mass=0.3)
    assert gym.make("FluidRoll-v0", params=p).unwrapped.params == p
    assert gym.make("FluidRoll-v0", params={"core_mass": 0.3}).unwrapped.params == p
    assert gym.make("FluidRoll-v0").unwrapped.params == FluidRollParams()


def test_truncated_at_200_never_terminated(make_env, rollout):
    """An episode is truncated exactly at its 200th step and never terminated."""
    env = make_env(reset_noise_scale=0.05)
    episode = rollout(env, random_actions(1), seed=4)
    assert episode.truncated == [False] * 199 + [True]
    assert not any(episode.terminated)
    for action in ([1.0], [-1.0]):  # constant full drive either way
        episode = rollout(env, np.full((STEPS, 1), action), state={})
        assert episode.truncated[-1] and not any(episode.truncated[:-1]) and not any(episode.terminated)


# -- API conformance ---------------------------------------------------------------------------


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_env_checkers_pass_without_warnings(render_mode):
    """Gymnasium's and Stable-Baselines3's env checkers pass and emit no warning at all."""
    env = gym.make("FluidRoll-v0", render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped)
        sb3_check_env(env)
    env.close()
    assert caught == [], "\n".join(f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught)


# -- determinism and copies --------------------------------------------------------------------


def test_same_seed_same_trajectory(make_env):
    """Two envs reset with the same seed and given the same actions produce identical episodes."""
    a, b = make_env(reset_noise_scale=0.05), make_env(reset_noise_scale=0.05)
    ra, rb = a.reset(seed=123), b.reset(seed=123)
    assert ra[0].tobytes() == rb[0].tobytes() and ra[1] == rb[1]
    for action in random_actions(5):
        assert step_record(a.step(action)) == step_record(b.step(action))
    # Reseeding the same env restarts it identically.
    first = a.reset(seed=77)
    a.step(np.array([0.5], np.float32))
    again = a.reset(seed=77)
    assert first[0].tobytes() == again[0].tobytes() and first[1] == again[1]


def test_different_seeds_different_starts(make_env):
    """Different seeds give different noisy starts, and an unseeded reset draws a new start."""
    env = make_env(reset_noise_scale=0.05)
    starts = {env.reset(seed=seed)[0].tobytes() for seed in range(10)}
    assert len(starts) == 10
    seeded = env.reset(seed=3)[0]
    assert env.reset()[0].tobytes() != seeded.tobytes()


@pytest.mark.parametrize("method", ["pickle", "deepcopy"])
def test_copy_mid_episode_continues_identically(method):
    """An env pickled or deep-copied mid-episode continues bitwise like the original, to the same truncation."""
    env = gym.make("FluidRoll-v0", ctrl_cost_weight=0.1)
    env.reset(seed=9)
    actions = random_actions(8, low=-0.5)
    for action in actions[:60]:
        env.step(action)
    twin = pickle.loads(pickle.dumps(env)) if method == "pickle" else copy.deepcopy(env)
    assert twin is not env and twin.unwrapped.core is not env.unwrapped.core
    for action in actions[60:]:
        assert step_record(env.step(action)) == step_record(twin.step(action))
    # The random generator was copied too.
    assert env.reset()[0].tobytes() == twin.reset()[0].tobytes()


# -- actions and reset options ------------------------------------------------------------------


def test_out_of_range_actions_are_clipped(make_env, rollout):
    """Finite actions outside [-1, 1] act exactly as the nearest bound."""
    env = make_env()
    raw = random_actions(2, low=-4.0, high=4.0)
    raw[:10] = 5.0
    raw[10:20] = -7.0
    clipped = rollout(env, raw, state={})
    reference = rollout(env, np.clip(raw, -1.0, 1.0), state={})
    for key in clipped.traces:
        np.testing.assert_array_equal(clipped[key], reference[key], err_msg=key)
    np.testing.assert_array_equal(clipped.rewards, reference.rewards)
    assert clipped["motor_torque"][1] == env.unwrapped.max_torque
    assert clipped["motor_torque"][11] == -env.unwrapped.max_torque


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("when", [0, 20], ids=["first-step", "mid-episode"])
def test_non_finite_action_rejected_without_side_effects(bad, when, make_env):
    """A NaN or infinite action raises ValueError, leaves the state as it was, and the episode goes on as if unsent."""
    env, twin = make_env(reset_noise_scale=0.05), make_env(reset_noise_scale=0.05)
    env.reset(seed=6)
    twin.reset(seed=6)
    actions = random_actions(3)
    for action in actions[:when]:
        env.step(action)
        twin.step(action)
    state = env.unwrapped.state
    with pytest.raises(ValueError):
        env.step(np.array([bad], dtype=np.float32))
    with pytest.raises(ValueError):
        env.step(np.array([bad]))
    np.testing.assert_array_equal(env.unwrapped.state, state)
    for k, action in enumerate(actions[when:], start=when + 1):
        result = env.step(action)
        assert step_record(result) == step_record(twin.step(action)), k
    assert result[3] is True  # still truncated after 200 valid steps


@pytest.mark.parametrize(
    "action",
    [np.zeros(2), np.zeros((1, 1)), np.zeros(0), np.zeros((2, 1)), np.zeros(3, np.float32), "a", [None]],
    ids=["(2,)", "(1,1)", "(0,)", "(2,1)", "(3,)", "str", "object"],
)
def test_malformed_actions_rejected(action, make_env):
    """Actions of the wrong shape or of a non-numeric type raise ValueError and change nothing."""
    env = make_env()
    env.reset(options={"state": {"theta_dot": 1.0}})
    state = env.unwrapped.state
    with pytest.raises(ValueError):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.state, state)


@pytest.mark.parametrize(
    "start",
    [{}, {"theta": 0.3}, {"theta": 0.3, "gamma_dot": -1.5},
     {"theta": -2.0, "theta_dot": 3.0, "gamma": 1.0, "gamma_dot": -4.0}],
    ids=["empty", "theta", "two", "all"],
)
def test_reset_state_option_is_exact(start, make_env):
    """reset(options={"state": ...}) sets exactly the given values, the rest at rest, with no noise."""
    env = make_env(reset_noise_scale=0.05)
    obs, info = env.reset(seed=3, options={"state": start})
    expected = [start.get("theta", 0.0), start.get("theta_dot", 0.0), start.get("gamma", 0.0),
                start.get("gamma_dot", 0.0), 0.0, 0.0, 1.0, 0.0]
    assert env.unwrapped.state.tolist() == expected
    assert [info[k] for k in BODY_KEYS] == expected[:4]
    assert (info["rod_position"], info["rod_velocity"], info["stroke"]) == (0.0, 0.0, 1.0)
    assert (info["time"], info["motor_torque"], info["circulations"]) == (0.0, 0.0, 0)


def test_reset_state_option_unknown_key(make_env):
    """An unknown key in reset(options={"state": ...}) raises ValueError naming it and listing the valid keys."""
    env = make_env()
    with pytest.raises(ValueError) as excinfo:
        env.reset(options={"state": {"theta": 0.1, "phi": 0.2}})
    message = str(excinfo.value)
    assert "phi" in message
    for key in BODY_KEYS:
        assert key in message


@pytest.mark.parametrize(
    "state", [{"theta_dot": 50.5}, {"gamma_dot": -51.0}, {"gamma": math.nan}, {"theta": math.inf},
              {"theta": "x"}],
    ids=["theta_dot>50", "gamma_dot<-50", "nan", "inf", "str"],
)
def test_reset_state_option_bad_values(state, make_env):
    """Start rates beyond ±50 rad/s, non-finite and non-numeric start values raise ValueError."""
    env = make_env()
    with pytest.raises(ValueError):
        env.reset(options={"state": state})


def test_reset_state_option_rate_limit_is_inclusive(make_env):
    """Start rates of exactly ±50 rad/s are accepted, as documented (|rates| ≤ 50 rad/s)."""
    env = make_env()
    env.reset(options={"state": {"theta_dot": 50.0, "gamma_dot": -50.0}})
    assert env.unwrapped.state[[1, 3]].tolist() == [50.0, -50.0]


def test_reset_noise_is_bounded_and_on_phi_and_rates(make_env):
    """The noisy start is the rest state plus uniform noise within ±reset_noise_scale on φ, θ̇ and γ̇."""
    env = make_env(reset_noise_scale=0.05)
    starts = []
    for seed in range(30):
        env.reset(seed=seed)
        starts.append(env.unwrapped.state)
    starts = np.array(starts)
    np.testing.assert_array_equal(starts[:, [0, 4, 5, 6, 7]], np.tile([0.0, 0.0, 0.0, 1.0, 0.0], (30, 1)))
    noise = starts[:, [1, 2, 3]]
    assert np.all(np.abs(noise) <= 0.05)
    assert np.all(noise.std(axis=0) > 0.01)
    quiet = make_env(reset_noise_scale=0.0)
    quiet.reset(seed=1)
    assert quiet.unwrapped.state.tolist() == [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]


# -- observation, reward, info ------------------------------------------------------------------


def test_observation_space_is_documented():
    """The observation space is Box(7,) float32 with the documented bounds; the action space Box(-1, 1, (1,))."""
    env = gym.make("FluidRoll-v0")
    space = env.observation_space
    assert space.shape == (7,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, OBS_LOW)
    np.testing.assert_array_equal(space.high, OBS_HIGH)
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    assert env.action_space.low.tolist() == [-1.0] and env.action_space.high.tolist() == [1.0]


@pytest.mark.parametrize("stroke_length", [0.05, 0.03])
def test_observation_is_scaled_as_documented(stroke_length, make_env, rollout):
    """Each observation is float32, in bounds, and equals (sin φ, cos φ, θ̇/10, γ̇/10, D_L/L_T, V_L/0.25, s)."""
    env = make_env(FluidRollParams(stroke_length=stroke_length), reset_noise_scale=0.05)
    episode = rollout(env, random_actions(12, low=-0.5), seed=2)
    for obs, info in zip(episode.observations, episode.infos):
        assert obs.dtype == np.float32 and obs.shape == (7,)
        assert env.observation_space.contains(obs)
        np.testing.assert_allclose(obs, expected_observation(info, stroke_length), rtol=1e-6, atol=1e-7)
    assert np.ptp(episode.observations[:, 4]) > 0.9  # the rod ran its whole stroke


@pytest.mark.parametrize("drive", ["random", "forward", "backward", "paper"])
def test_distance_task_never_reaches_observation_bounds(drive, make_env, rollout):
    """Under random and constant drives the scaled rates stay strictly inside the bounds, so nothing is clipped."""
    env = make_env(reset_noise_scale=0.05)
    actions = {
        "random": random_actions(21),
        "forward": np.ones((STEPS, 1)),
        "backward": -np.ones((STEPS, 1)),
        "paper": np.array([[0.75 * math.exp(-k * 0.02 / 4.0)] for k in range(STEPS)]),
    }[drive]
    for seed in (0, 1):
        episode = rollout(env, actions, seed=seed)
        unclipped = np.array([expected_observation(info, 0.05) for info in episode.infos])
        rates = unclipped[:, [2, 3, 5]]
        assert np.abs(rates).max() < 10.0
        assert unclipped[:, 4].min() >= 0.0 and unclipped[:, 4].max() <= 1.0
        np.testing.assert_allclose(episode.observations, unclipped, rtol=1e-6, atol=1e-7)


def test_reward_is_distance_minus_control_cost(make_env, rollout):
    """reward = R·Δθ (the change of info["x"]) − ctrl_cost_weight·a²·dt with a the clipped action."""
    weight, dt = 0.7, 0.02
    env = make_env(ctrl_cost_weight=weight)
    raw = random_actions(13, low=-1.5, high=1.5)
    episode = rollout(env, raw, state={"theta_dot": 0.5})
    a = np.clip(raw[:, 0].astype(np.float64), -1.0, 1.0)
    distance = 0.145 * np.diff(episode["theta"])
    np.testing.assert_allclose(np.diff(episode["x"]), distance, rtol=0, atol=1e-12)
    np.testing.assert_allclose(episode.rewards, distance - weight * a**2 * dt, rtol=0, atol=1e-12)
    assert np.abs(weight * a**2 * dt).max() > 1e-3  # the cost really is part of the reward
    for info, reward, cost in zip(episode.infos[1:], episode.rewards, weight * a**2 * dt):
        terms = info["reward_terms"]
        assert set(terms) == {"distance", "control"}
        assert terms["control"] == pytest.approx(-cost, rel=1e-12, abs=1e-15)
        assert terms["distance"] + terms["control"] == pytest.approx(reward, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("start", [{}, {"theta": 0.7, "theta_dot": -1.0}], ids=["rest", "moved"])
def test_return_is_distance_rolled(start, make_env, rollout):
    """With the default zero control cost an episode's return equals info["x"] at the end minus at the start."""
    env = make_env()
    episode = rollout(env, random_actions(14, low=-0.2), state=start)
    distance = episode.infos[-1]["x"] - episode.infos[0]["x"]
    assert abs(distance) > 0.1
    assert episode.rewards.sum() == pytest.approx(distance, rel=1e-12, abs=1e-12)


def test_info_keys_and_types(make_env, rollout):
    """info holds every documented key, with float, int and bool values where documented, at reset and each step."""
    env = make_env(reset_noise_scale=0.05)
    episode = rollout(env, random_actions(15, n=40, low=0.5), seed=0)
    for info in episode.infos:
        assert set(info) == set(INFO_KEYS)
        for key in FLOAT_KEYS:
            assert isinstance(info[key], float), key
        assert info["stroke"] in (-1, 1)
        assert isinstance(info["circulations"], int) and not isinstance(info["circulations"], bool)
        assert isinstance(info["upper_hemisphere"], (bool, np.bool_))
        assert isinstance(info["reward_terms"], dict)
        assert info["numerical_error"] is False and info["lost_contact"] is False
        assert all(isinstance(v, float) for v in info["reward_terms"].values())
        assert info["x"] == pytest.approx(0.145 * info["theta"], rel=1e-15, abs=0)
        assert bool(info["upper_hemisphere"]) == (math.cos(info["theta"] + info["gamma"]) < 0.0)
    assert any(info["upper_hemisphere"] for info in episode.infos)
    circulations = episode["circulations"]
    assert np.all(np.diff(circulations) >= 0) and circulations[-1] > 0


def test_info_time_torque_and_x(make_env, rollout):
    """info["time"] is k·dt, info["motor_torque"] the clipped action times max_torque, info["x"] = R·θ."""
    dt, max_torque, radius = 0.01, 0.3e-3, 0.16
    env = make_env(FluidRollParams(body_radius=radius), dt=dt, max_torque=max_torque)
    raw = random_actions(16, n=50, low=-1.3, high=1.3)
    episode = rollout(env, raw, state={})
    first = episode.infos[0]
    assert (first["time"], first["motor_torque"], first["circulations"]) == (0.0, 0.0, 0)
    assert first["reward_terms"] == {"distance": 0.0, "control": 0.0}
    for k, info in enumerate(episode.infos[1:], start=1):
        assert info["time"] == pytest.approx(k * dt, rel=1e-12)
        expected = float(np.clip(raw[k - 1, 0], -1.0, 1.0)) * max_torque
        assert info["motor_torque"] == pytest.approx(expected, rel=1e-12, abs=0)
        assert info["x"] == pytest.approx(radius * info["theta"], rel=1e-15, abs=0)


def test_blow_up_is_undone_and_truncates(make_env):
    """A blown-up step (extreme parameters) is undone: same state and observation, control-only reward, truncation."""
    weight = 0.5
    # A lead of 1 nm makes the pump pressure ~1e12 Pa: the core would reach tens of thousands of rad/s in one step.
    env = make_env(FluidRollParams(screw_lead=1e-9), ctrl_cost_weight=weight)
    obs0, info0 = env.reset(options={"state": {"theta_dot": 0.2}})
    assert info0["numerical_error"] is False
    state = env.unwrapped.state
    obs, reward, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
    assert info["numerical_error"] is True and truncated is True and terminated is False
    np.testing.assert_array_equal(env.unwrapped.state, state)
    assert np.all(np.isfinite(obs)) and obs.tobytes() == obs0.tobytes()
    assert reward == pytest.approx(-weight * 1.0 * 0.02, rel=1e-12)
    assert info["time"] == 0.0 and [info[k] for k in BODY_KEYS] == [0.0, 0.2, 0.0, 0.0]


# -- documentation ------------------------------------------------------------------------------


@pytest.mark.parametrize("module", [fluidroll_env.envs.single, fluidroll_env.physics.params], ids=["env", "params"])
def test_docstring_examples(module):
    """The doctest examples in the env's and the parameters' docstrings run and give the printed results."""
    result = doctest.testmod(module, verbose=False, report=True)
    assert result.attempted > 0
    assert result.failed == 0, result
