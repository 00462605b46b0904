"""Agents with a memory: PPO on a short observation history (``frame_stack``) and RecurrentPPO (``ppo_lstm``).

Both train through train.py's work function with tiny budgets, and the `SB3Agent` controller that evaluate.py
uses replays them on a single env exactly as SB3's own evaluation does on the training
wrappers (VecFrameStack; the LSTM state carried within an episode and reset between them).
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecFrameStack

import fluidroll_env  # noqa: F401  (registers the ids)
from fluidroll_env.control import SB3Agent, detect_algorithm, make_controller, run_episode
from fluidroll_env.envs.sb3 import make_sb3_env
from fluidroll_env.train.hyperparams import HyperparamError, prepare_hyperparams
from fluidroll_env.train.training import TrainConfig
from fluidroll_env.train.training import train as run_training

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV_ID = "FluidRollPrototype-v0"
TINY = {"n_steps": 32, "batch_size": 64, "n_epochs": 1}


def train(algo: str, hyperparams: dict, folder) -> str:
    """Train with train.py's work function (in-process) and a tiny budget; returns the run folder."""
    config = TrainConfig(algo=algo, env=ENV_ID, n_timesteps=1024, n_envs=4, seed=1_000_000, eval_freq=512,
                         eval_episodes=2, log_folder=str(folder), hyperparams={**TINY, **hyperparams},
                         progress=False, verbose=0)
    result = run_training(config, os.path.join(ROOT, "agents", "hyperparams"), argv=["train.py", "--algo", algo])
    assert result["num_timesteps"] == 1024
    return result["run_dir"]


def replayed_returns(agent: SB3Agent, seeds) -> list[float]:
    env = gym.make(ENV_ID)
    agent.prepare(env, list(seeds))
    return [run_episode(env, agent, seed=s).episode_return for s in seeds]


def sb3_returns(model, stack: int, seed: int, episodes: int) -> list[float]:
    """SB3's evaluate_policy on the training wrappers: sub-env i's first episode from seed + i."""
    venv = make_sb3_env(ENV_ID, num_envs=episodes, seed=seed)
    if stack > 1:
        venv = VecFrameStack(venv, stack)
    returns, _ = evaluate_policy(model, venv, n_eval_episodes=episodes, deterministic=True,
                                 return_episode_rewards=True)
    venv.close()
    return sorted(returns)


def test_training_stacks_frames_and_the_agent_replays_the_stack(tmp_path):
    """frame_stack 3 gives a policy of 3 × 9 inputs; SB3Agent replays it as VecFrameStack does."""
    run = train("ppo", {"frame_stack": 3}, tmp_path)
    path = os.path.join(run, f"{ENV_ID}.zip")
    model = PPO.load(path, device="cpu")
    assert model.observation_space.shape == (27,)
    assert make_controller(run).n_stack == 1  # set when it meets an env
    agent = make_controller(path)
    assert sorted(replayed_returns(agent, [500, 501])) == pytest.approx(sb3_returns(model, 3, 500, 2), abs=1e-6)
    assert agent.n_stack == 3 and agent.details()["frame_stack"] == 3


def test_training_recurrent_ppo_and_the_agent_resets_its_lstm_per_episode(tmp_path):
    """ppo_lstm trains, is detected from its file, and SB3Agent replays evaluate_policy's returns; a second
    episode from the same seed gives the same return (its LSTM state starts again)."""
    from sb3_contrib import RecurrentPPO

    run = train("ppo_lstm", {"policy_kwargs": "dict(lstm_hidden_size=8)"}, tmp_path)
    path = os.path.join(run, f"{ENV_ID}.zip")
    assert detect_algorithm(path) == "ppo_lstm"
    model = RecurrentPPO.load(path, device="cpu")
    agent = make_controller(path)
    assert agent.recurrent
    first = replayed_returns(agent, [510, 511])
    assert sorted(first) == pytest.approx(sb3_returns(model, 1, 510, 2), abs=1e-6)
    assert replayed_returns(agent, [510]) == pytest.approx(first[:1], abs=0)


def test_frame_stack_is_validated_and_defaults_to_none():
    assert prepare_hyperparams({}, "ppo")["frame_stack"] == 1
    assert prepare_hyperparams({"frame_stack": 4}, "ppo")["frame_stack"] == 4
    for bad in (0, 2.5, "4", True):
        with pytest.raises(HyperparamError, match="frame_stack"):
            prepare_hyperparams({"frame_stack": bad}, "ppo")


def test_a_stacked_agent_on_an_env_it_does_not_fit_is_refused(tmp_path):
    """A model of 27 inputs meets a state env of 7: a clear error naming both shapes."""
    venv = VecFrameStack(make_sb3_env(ENV_ID, num_envs=1, seed=0), 3)
    path = tmp_path / "stacked.zip"
    PPO("MlpPolicy", venv, n_steps=32, batch_size=32, device="cpu", policy_kwargs={"net_arch": [8]}).save(path)
    agent = make_controller(str(path))
    with pytest.raises(ValueError, match=r"observes shape \(27,\), the env gives \(7,\)"):
        agent.prepare(gym.make("FluidRoll-v0"), [0])
    assert np.isfinite(replayed_returns(agent, [520])[0])
