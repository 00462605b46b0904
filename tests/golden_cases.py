"""Trajectories of the envs with every prototype option off, and their recorded fingerprints.

`CASES` runs the suite's kinds of trajectories (constant torque from rest, seeded random and
coasting torque sequences, the paper's second case, every model variant, randomised physics,
the speed and goal tasks, the vector env across an autoreset, the SB3 adapter, a shorter control
step and the adaptive integrator). `fingerprints` reduces each to the SHA-256 of its arrays
(observations, rewards, the physical state at every control instant, clock, torque, passes).
``tests/data/golden_v0.json`` holds the fingerprints of the code before the prototype options
existed (commit bba7110); ``test_prototype_off.py`` checks that today's code reproduces them
bit for bit. Re-record (``python tests/golden_cases.py``) only for an intended change of the
default model, never to make that test pass.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys

import gymnasium as gym
import numpy as np

import fluidroll_env  # noqa: F401  (registers the ids)

STATE_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "time",
              "motor_torque", "circulations")
GOLDEN_PATH = os.path.join(os.path.dirname(__file__), "data", "golden_v0.json")
VARIANTS = {"core-paper": {}, "core-force": {"head_loss": "force"}, "pump-paper": {"pipe_reynolds_speed": "pump"},
            "pump-force": {"pipe_reynolds_speed": "pump", "head_loss": "force"}}


def _coasting() -> np.ndarray:
    return np.array([1.0] * 20 + [0.0] * 40 + [-0.75] * 20 + [0.0] * 30 + [-0.0] * 10 + [0.625] * 80)


def _random(seed: int, steps: int = 200) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.2, 1.2, steps)


def _single(env_id, kwargs, actions, seed=None, options=None) -> dict:
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed, options=options)
    rows, observations, rewards = [info], [obs], []
    for a in actions:
        obs, r, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        rows.append(info)
        observations.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    env.close()
    out = {"obs": np.array(observations, dtype=np.float32), "rewards": np.array(rewards, dtype=np.float64)}
    for key in STATE_KEYS:
        out[key] = np.array([row[key] for row in rows], dtype=np.float64)
    return out


def _vector(num_envs=6, steps=230, seed=5) -> dict:
    envs = gym.make_vec("FluidRoll-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    obs, infos = envs.reset(seed=seed)
    rng = np.random.default_rng(7)
    observations, rewards, states = [obs], [], [np.stack([infos[k] for k in STATE_KEYS], axis=1)]
    for _ in range(steps):
        obs, r, _, _, infos = envs.step(rng.uniform(-1.2, 1.2, (num_envs, 1)).astype(np.float32))
        observations.append(obs)
        rewards.append(r)
        states.append(np.stack([np.asarray(infos[k], dtype=np.float64) for k in STATE_KEYS], axis=1))
    envs.close()
    return {"obs": np.array(observations), "rewards": np.array(rewards), "states": np.array(states)}


def _sb3(num_envs=4, steps=210, seed=9) -> dict:
    from fluidroll_env.envs.sb3 import FluidRollVecEnv

    venv = FluidRollVecEnv(num_envs, "FluidRollRandom-v0", seed=seed)
    obs = venv.reset()
    rng = np.random.default_rng(8)
    observations, rewards = [obs], []
    for _ in range(steps):
        obs, r, _, _ = venv.step(rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32))
        observations.append(obs)
        rewards.append(r)
    venv.close()
    return {"obs": np.array(observations), "rewards": np.array(rewards)}


def cases() -> dict:
    """Every case by name: a function that runs it and returns its named arrays."""
    out = {}
    for name, params in VARIANTS.items():
        kw = {"params": params, "reset_noise_scale": 0.0}
        out[f"{name}/const-0.3"] = lambda kw=kw: _single("FluidRoll-v0", {**kw, "max_torque": 0.3e-3},
                                                          np.ones(200), options={"state": {}})
        out[f"{name}/random-11"] = lambda params=params: _single("FluidRoll-v0", {"params": params}, _random(11),
                                                                 seed=3)
        out[f"{name}/coasting"] = lambda kw=kw: _single("FluidRoll-v0", kw, _coasting(), options={"state": {}})
    paper = np.array([math.exp(-k * 0.02 / 4.0) for k in range(200)])
    for rate in (-math.pi, math.pi):
        out[f"paper-exp/theta_dot0={rate:+.3f}"] = lambda rate=rate: _single(
            "FluidRoll-v0", {"max_torque": 0.3e-3}, paper, options={"state": {"theta_dot": rate}})
    for seed in (0, 1, 2):
        out[f"random-physics/seed-{seed}"] = lambda seed=seed: _single("FluidRollRandom-v0", {}, _random(20 + seed),
                                                                       seed=seed)
    out["speed/seed-0"] = lambda: _single("FluidRollSpeed-v0", {}, _random(30, 250), seed=0)
    out["goal/seed-0"] = lambda: _single("FluidRollGoal-v0", {}, _random(31, 250), seed=0)
    out["dt-0.01/seed-4"] = lambda: _single("FluidRoll-v0", {"dt": 0.01, "max_torque": 0.3e-3}, _random(40, 400),
                                            seed=4)
    out["dopri5/seed-5"] = lambda: _single("FluidRoll-v0", {"integrator": "dopri5"}, _random(41), seed=5)
    out["vector/n-6"] = _vector
    out["sb3/random-physics"] = _sb3
    return out


def fingerprint(arrays: dict) -> dict:
    """SHA-256 of each array's bytes (with its dtype and shape), and the last row of every state array."""
    out = {}
    for key, value in sorted(arrays.items()):
        a = np.ascontiguousarray(value)
        digest = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode() + a.tobytes()).hexdigest()
        out[key] = {"sha256": digest, "last": np.asarray(a[-1]).tolist()}
    return out


def fingerprints() -> dict:
    return {name: fingerprint(run()) for name, run in cases().items()}


if __name__ == "__main__":
    from fluidroll_env.util.atomic import write_json

    result = fingerprints()
    write_json(GOLDEN_PATH, result)
    print(f"{len(result)} cases written to {GOLDEN_PATH}", file=sys.stderr)
    json.dumps(result)
