"""The task suite: speed tracking, goal reaching and domain randomisation on the shared env classes."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env import FluidRollParams
from fluidroll_env.control import PDController
from fluidroll_env.control.rollout import run_episode
from fluidroll_env.envs.tasks import GoalTask, SpeedTask
from fluidroll_env.physics.params import STANDARD_RANDOMIZATION

TASK_IDS = ("FluidRollSpeed-v0", "FluidRollGoal-v0", "FluidRollRandom-v0")


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_task_envs_pass_both_checkers_without_warnings(env_id):
    """Gymnasium's and Stable-Baselines3's env checkers accept every task id with no warning at all."""
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(env_id).unwrapped)
        sb3_check_env(gym.make(env_id))
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id, steps", [("FluidRollSpeed-v0", 500), ("FluidRollGoal-v0", 500),
                                           ("FluidRollRandom-v0", 200)])
def test_registered_horizons(env_id, steps):
    """Speed and goal episodes last 10 s (500 steps), the randomised distance task 4 s."""
    assert gym.spec(env_id).max_episode_steps == steps
    env = gym.make(env_id)
    assert env.unwrapped.task.episode_seconds / env.unwrapped.dt == pytest.approx(steps)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_reward_is_the_sum_of_its_named_terms(env_id):
    """Every step's reward equals the sum of info["reward_terms"], whose names the task declares."""
    env = gym.make(env_id)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(60):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        terms = info["reward_terms"]
        assert tuple(terms) == env.unwrapped.task.terms
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)


def test_speed_target_changes_once_inside_the_documented_ranges():
    """The target speed is drawn in 0.3–1.5 m/s and replaced once, between 3 and 7 s."""
    env = gym.make("FluidRollSpeed-v0")
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        targets = [info["target_speed"]]
        for _ in range(500):
            obs, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
            targets.append(info["target_speed"])
            assert obs[7] == pytest.approx(info["target_speed"], rel=1e-6)
            assert obs[8] == pytest.approx(info["target_speed"] - info["speed"], abs=1e-6)
            assert not terminated
        assert truncated
        changes = np.flatnonzero(np.diff(targets))
        assert all(0.3 <= t <= 1.5 for t in targets)
        assert len(changes) == 1 and 3.0 <= (changes[0] + 1) * 0.02 <= 7.0 + 1e-9


def test_speed_tracking_term_is_bounded_and_peaks_at_zero_error():
    """The tracking term lies in [0, 1], is 1 at zero error and falls with the square of the error."""
    env = gym.make("FluidRollSpeed-v0")
    env.reset(seed=0)
    for _ in range(100):
        _, _, _, _, info = env.step(np.array([0.8], np.float32))
        tracking = info["reward_terms"]["tracking"]
        assert 0.0 <= tracking <= 1.0
        assert tracking == pytest.approx(max(0.0, 1.0 - (info["speed_error"] / 1.5) ** 2))


def test_goal_terminates_with_the_bonus_after_a_one_second_hold():
    """A carrier held within 5 cm of the goal below 5 cm/s for 1 s ends the episode with the bonus."""
    env = gym.make("FluidRollGoal-v0", task=GoalTask(goal_range=(0.3, 0.5)))
    traj = run_episode(env, PDController(), seed=0)
    assert traj["success"][-1] == 1.0
    assert len(traj.rewards) < 500  # terminated, not truncated
    hold = traj["hold_time"]
    assert hold[-1] == pytest.approx(1.0)
    # The last 50 steps were all settled: within tolerance and slow.
    assert np.all(np.abs(traj["distance_to_goal"][-50:]) < 0.05)
    assert np.all(np.abs(traj["theta_dot"][-50:] * 0.145) < 0.05)
    assert traj.rewards[-1] > 10.0 - 1.0  # the bonus dominates the last step
    assert traj["success"][:-1].max() == 0.0


def test_goal_observation_and_distance_agree_with_the_state():
    """The goal extras are (x* − x)/5 m, tanh((x* − x)/0.1 m), tanh(v/0.1 m/s) and the hold fraction."""
    env = gym.make("FluidRollGoal-v0")
    obs, info = env.reset(seed=1)
    assert 2.0 <= info["goal"] <= 10.0
    for _ in range(30):
        obs, _, _, _, info = env.step(np.array([0.5], np.float32))
    error = info["goal"] - info["x"]
    assert info["distance_to_goal"] == pytest.approx(error)
    assert obs[7:] == pytest.approx([error / 5.0, np.tanh(error / 0.1), np.tanh(info["theta_dot"] * 0.145 / 0.1),
                                     info["hold_time"]], abs=1e-6)


def test_goal_progress_term_telescopes_to_the_distance_gained():
    """Over an episode the progress terms add up to the initial distance to the goal minus the final one."""
    env = gym.make("FluidRollGoal-v0")
    obs, info = env.reset(seed=2)
    start = abs(info["distance_to_goal"])
    total = 0.0
    for _ in range(200):
        obs, _, _, _, info = env.step(np.array([0.6], np.float32))
        total += info["reward_terms"]["progress"]
    assert total == pytest.approx(start - abs(info["distance_to_goal"]), abs=1e-9)


def test_randomisation_draws_each_episode_within_range_from_np_random():
    """randomize draws the named parameters per episode, in range, reproducibly by seed, and reports them."""
    ranges = {"core_mass": (0.2, 0.3), "fluid_viscosity": 0.1}
    env = gym.make("FluidRoll-v0", randomize=ranges)
    draws = []
    for seed in (0, 1, 0):
        _, info = env.reset(seed=seed)
        drawn = info["randomized"]
        assert set(drawn) == {"core_mass", "fluid_viscosity"}
        assert 0.2 <= drawn["core_mass"] <= 0.3
        assert 1.81e-3 * 0.9 <= drawn["fluid_viscosity"] <= 1.81e-3 * 1.1
        assert env.unwrapped.params.core_mass == drawn["core_mass"]
        draws.append(drawn)
    assert draws[0] == draws[2] and draws[0] != draws[1]
    # The drawn physics is the physics stepped: the same as an env built with those values.
    fixed = gym.make("FluidRoll-v0", params=FluidRollParams(**draws[0]), reset_noise_scale=0.0)
    rand = gym.make("FluidRoll-v0", randomize={k: (v, v) for k, v in draws[0].items()}, reset_noise_scale=0.0)
    fixed.reset(seed=5)
    rand.reset(seed=5)
    for _ in range(50):
        a = np.array([0.7], np.float32)
        assert fixed.step(a)[0].tobytes() == rand.step(a)[0].tobytes()


def test_standard_randomisation_is_ten_percent_with_the_efficiency_capped():
    """FluidRollRandom-v0 draws the masses, the viscosity and the screw efficiency within ±10 % (η ≤ 1)."""
    env = gym.make("FluidRollRandom-v0")
    nominal = FluidRollParams()
    seen = {name: [] for name in STANDARD_RANDOMIZATION}
    for seed in range(40):
        _, info = env.reset(seed=seed)
        for name, value in info["randomized"].items():
            seen[name].append(value)
    assert set(seen) == {"body_mass", "core_mass", "rod_mass", "fluid_viscosity", "screw_efficiency"}
    for name, values in seen.items():
        base = getattr(nominal, name)
        assert min(values) >= base * 0.9 - 1e-12
        assert max(values) <= min(base * 1.1, 1.0 if name == "screw_efficiency" else np.inf) + 1e-12
        assert np.std(values) > 0.02 * base


@pytest.mark.parametrize("bad, match", [
    ({"core_massx": (0.2, 0.3)}, "core_mass"),
    ({"core_mass": (0.3, 0.2)}, "low <= high"),
    ({"core_mass": 1.5}, r"\[0, 1\)"),
    ({"pipe_reynolds_speed": 0.1}, "unknown parameter"),
    ({"core_mass": (0.01, 0.3)}, "core_mass"),
    ("everything", "standard"),
])
def test_bad_randomisation_specs_raise_naming_the_problem(bad, match):
    """Unknown fields (listing the valid ones), reversed or impossible ranges raise ValueError at construction."""
    with pytest.raises(ValueError, match=match):
        gym.make("FluidRoll-v0", randomize=bad)


def test_speed_task_rejects_bad_ranges():
    """A task built with inverted ranges or a non-positive tolerance is refused."""
    with pytest.raises(ValueError):
        SpeedTask(speed_range=(1.5, 0.3))
    with pytest.raises(ValueError):
        SpeedTask(tolerance=0.0)
    with pytest.raises(ValueError):
        GoalTask(goal_range=(3.0, 1.0))
    with pytest.raises(ValueError, match="distance"):
        gym.make("FluidRoll-v0", task="sprint")


def test_task_metrics_match_the_trajectory():
    """evaluate.py's speed and goal metrics are the RMS speed error, the success and the settling time."""
    env = gym.make("FluidRollSpeed-v0")
    traj = run_episode(env, PDController(), seed=4)
    metrics = {m.key: m.compute(traj) for m in SpeedTask.metrics}
    errors = traj["speed"][1:] - traj["target_speed"][1:]
    assert metrics["rms_speed_error"] == pytest.approx(np.sqrt(np.mean(errors**2)))

    env = gym.make("FluidRollGoal-v0", task=GoalTask(goal_range=(0.3, 0.5)))
    traj = run_episode(env, PDController(), seed=0)
    metrics = {m.key: m.compute(traj) for m in GoalTask.metrics}
    assert metrics["success"] == 1.0
    assert metrics["time_to_settle"] == pytest.approx(0.02 * len(traj.rewards))
    assert metrics["final_distance_to_goal"] < 0.05
