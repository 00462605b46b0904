"""The shipped agents load as plain SB3 models and act on the raw observations of gym.make."""

import json
import os

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env.control import ConstantTorque, make_controller
from fluidroll_env.control.rollout import run_episode

PRETRAINED = os.path.join(os.path.dirname(__file__), "..", "agents", "pretrained")
AGENTS = sorted(name[:-4] for name in os.listdir(PRETRAINED) if name.endswith(".zip"))


def test_every_shipped_agent_has_its_record():
    """Each .zip has a JSON with the train.py command, the env and its evaluation on 20 episodes."""
    assert {"ppo-FluidRoll-v0", "sac-FluidRoll-v0", "ppo-FluidRollSpeed-v0", "ppo-FluidRollGoal-v0"} <= set(AGENTS)
    for name in AGENTS:
        with open(os.path.join(PRETRAINED, name + ".json")) as f:
            record = json.load(f)
        assert record["command"].startswith("python train.py")
        assert record["env_id"] in gym.registry
        assert record["evaluation"]["episodes"] == 20 and record["evaluation"]["seeds"] == list(range(20))


@pytest.mark.parametrize("name", AGENTS)
def test_shipped_agent_loads_and_acts_on_raw_observations(name):
    """PPO.load / SAC.load restores the agent; its actions on gym.make observations are valid."""
    from stable_baselines3 import PPO, SAC

    with open(os.path.join(PRETRAINED, name + ".json")) as f:
        record = json.load(f)
    cls = {"ppo": PPO, "sac": SAC}[record["algo"]]
    model = cls.load(os.path.join(PRETRAINED, name + ".zip"), device="cpu")
    env = gym.make(record["env_id"], **record["env_kwargs"])
    assert model.observation_space == env.observation_space
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)


@pytest.mark.parametrize("name", ["ppo-FluidRoll-v0", "sac-FluidRoll-v0"])
def test_shipped_distance_agents_roll_farther_than_the_best_constant_torque(name):
    """On two benchmark episodes each distance agent rolls over 1.2 times as far as 0.2455 mN·m."""
    env = gym.make("FluidRoll-v0")
    agent = make_controller(os.path.join(PRETRAINED, name + ".zip"))
    for seed in (0, 1):
        ours = run_episode(env, agent, seed=seed).episode_return
        constant = run_episode(env, ConstantTorque(0.2455), seed=seed).episode_return
        assert ours > 1.2 * constant > 0
        assert np.isfinite(ours)
