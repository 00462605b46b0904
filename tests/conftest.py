"""Shared fixtures of the FluidRoll test suite: building environments and running episodes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401  (registers FluidRoll-v0)

# The info entries an `Episode` keeps as arrays.
TRACE_KEYS = (
    "theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "x", "time",
    "motor_torque", "circulations", "upper_hemisphere",
)


class Episode:
    """The record of one episode: info entries at every control instant (reset included)."""

    def __init__(self, infos, observations, rewards, terminated, truncated):
        self.infos = infos
        self.observations = np.array(observations)
        self.rewards = np.array(rewards, dtype=float)
        self.terminated = list(terminated)
        self.truncated = list(truncated)
        self.traces = {k: np.array([info[k] for info in infos]) for k in TRACE_KEYS}

    def __getitem__(self, key):
        return self.traces[key]

    @property
    def body(self) -> np.ndarray:
        """(steps + 1, 4) array of θ, θ̇, γ, γ̇ at every control instant."""
        return np.stack([self.traces[k] for k in ("theta", "theta_dot", "gamma", "gamma_dot")], axis=1)


def run_actions(env, actions, state=None, seed=None, reset=True) -> Episode:
    """Reset ``env`` (exact start ``state`` unless None) and apply ``actions`` one per step."""
    infos, observations, rewards, terminated, truncated = [], [], [], [], []
    if reset:
        options = None if state is None else {"state": dict(state)}
        obs, info = env.reset(seed=seed, options=options)
        infos.append(info)
        observations.append(obs)
    for action in actions:
        obs, reward, term, trunc, info = env.step(np.asarray(action, dtype=np.float32).reshape(1))
        infos.append(info)
        observations.append(obs)
        rewards.append(reward)
        terminated.append(term)
        truncated.append(trunc)
    return Episode(infos, observations, rewards, terminated, truncated)


@pytest.fixture
def make_env():
    """A factory of ``gym.make("FluidRoll-v0", ...)`` environments (noise-free by default), closed afterwards."""
    envs = []

    def factory(params=None, **kwargs):
        kwargs.setdefault("reset_noise_scale", 0.0)
        if params is not None:
            kwargs["params"] = params
        env = gym.make("FluidRoll-v0", **kwargs)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()


@pytest.fixture
def rollout():
    """`run_actions`: reset an env to an exact start and step it through a sequence of actions."""
    return run_actions


def deterministic_returns(model, seeds, episodes_per_seed: int = 1, env_id: str = "FluidRoll-v0",
                          **env_kwargs) -> list[float]:
    """Returns of ``model``'s deterministic policy on ``gym.make(env_id)``, reset with each seed, then
    playing ``episodes_per_seed`` episodes in a row (each next one from the env's own generator)."""
    out = []
    for seed in seeds:
        env = gym.make(env_id, **env_kwargs)
        obs, _ = env.reset(seed=seed)
        for _ in range(episodes_per_seed):
            total, done = 0.0, False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, _ = env.step(action)
                total += reward
                done = terminated or truncated
            out.append(total)
            obs, _ = env.reset()
        env.close()
    return out


@pytest.fixture
def policy_returns():
    """`deterministic_returns`: what a trained model's deterministic policy scores on single envs."""
    return deterministic_returns


@pytest.fixture
def constant_run(make_env, rollout):
    """Run the default model (or ``params``) for 200 steps at a constant torque (N·m) from the rest state."""

    def run(torque, params=None, steps=200, **kwargs):
        env = make_env(params, max_torque=abs(torque), **kwargs)
        return rollout(env, np.full((steps, 1), np.sign(torque)), state={})

    return run
