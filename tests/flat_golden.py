"""Flat-ground trajectories recorded from the model as it was before terrain existed.

The flat plane must stay bit for bit the model it was: `test_terrain.py` replays every
scenario below on today's code and compares the result with ``==`` against the arrays
in ``data/flat_golden.npz``, which were recorded from the last version without terrain.
The scenarios only use the public API (``gym.make``, ``make_vec``, ``advance``), so they
run unchanged on both versions (the state gained X, the 8th column, with terrain).
Re-record only on purpose, when the flat model itself is meant to change::

    python tests/flat_golden.py        # writes tests/data/flat_golden.npz
"""

from __future__ import annotations

import os
import sys

import gymnasium as gym
import numpy as np

import fluidroll_env  # noqa: F401  (registers the ids)
from fluidroll_env import FluidRollParams
from fluidroll_env.physics.dynamics import STATE_SIZE
from fluidroll_env.physics.integrate import advance

GOLDEN_PATH = os.path.join(os.path.dirname(__file__), "data", "flat_golden.npz")
INFO_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "x", "circulations")
VARIANTS = {"core-paper": {}, "core-force": {"head_loss": "force"}, "pump-paper": {"pipe_reynolds_speed": "pump"}}


def _single(env_id: str, actions: np.ndarray, seed: int, **kwargs) -> dict[str, np.ndarray]:
    kwargs.update(_EXTRA)
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    rows, observations, rewards = [info], [obs], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        rows.append(info)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            obs, info = env.reset()
            rows.append(info)
            observations.append(obs)
    env.close()
    out = {k: np.array([r[k] for r in rows], dtype=np.float64) for k in INFO_KEYS}
    out["observations"] = np.array(observations, dtype=np.float32)
    out["rewards"] = np.array(rewards, dtype=np.float64)
    return out


def _vector(env_id: str, n: int, steps: int, seed: int, **kwargs) -> dict[str, np.ndarray]:
    kwargs.update(_EXTRA)
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    rng = np.random.default_rng(seed)
    obs, infos = envs.reset(seed=seed)
    observations, rewards, thetas = [obs], [], [infos["theta"]]
    for _ in range(steps):
        obs, reward, _, _, infos = envs.step(rng.uniform(-1, 1, (n, 1)).astype(np.float32))
        observations.append(obs)
        rewards.append(reward)
        thetas.append(infos["theta"])
    envs.close()
    return {"observations": np.array(observations), "rewards": np.array(rewards), "theta": np.array(thetas)}


_EXTRA: dict = {}


def scenarios(**env_kwargs) -> dict[str, dict[str, np.ndarray]]:
    """Every recorded scenario by name: a dict of arrays per scenario.

    ``env_kwargs`` are passed to every env (and ``terrain`` also to `advance`), e.g. an explicit
    ``terrain=Terrain.flat()``, which must change nothing.
    """
    _EXTRA.clear()
    _EXTRA.update(env_kwargs)
    advance_kwargs = {"terrain": env_kwargs["terrain"]} if "terrain" in env_kwargs else {}
    rng = np.random.default_rng(20240601)
    random_actions = rng.uniform(-1, 1, (230, 1)).astype(np.float32)
    out = {}
    for name, overrides in VARIANTS.items():
        params = FluidRollParams(**overrides)
        out[f"random-{name}"] = _single("FluidRoll-v0", random_actions, seed=3, params=params)
        out[f"const-{name}"] = _single("FluidRoll-v0", np.full((200, 1), 0.7, np.float32), seed=4, params=params)
    out["goal"] = _single("FluidRollGoal-v0", rng.uniform(-1, 1, (300, 1)).astype(np.float32), seed=1)
    out["speed-dt0.05"] = _single("FluidRollSpeed-v0", rng.uniform(-1, 1, (120, 1)).astype(np.float32), seed=2,
                                  dt=0.05)
    out["vector-random"] = _vector("FluidRollRandom-v0", 6, 230, seed=5)
    states = []
    state = np.array([0.1, 1.5, -0.3, 2.0, 0.0, 0.0, 1.0] + [0.0] * (STATE_SIZE - 7))  # X = 0 where there is one
    for k in range(8):
        state, _ = advance(state, 0.3e-3 if k % 3 else -0.25e-3, 0.5, FluidRollParams(), **advance_kwargs)
        states.append(state[:7].copy())
    out["advance-long-steps"] = {"states": np.array(states)}
    return out


def flatten(recorded: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """``{"scenario/array": values}``, the form the npz file stores."""
    return {f"{name}/{key}": value for name, arrays in recorded.items() for key, value in arrays.items()}


def main() -> int:
    from fluidroll_env.util.atomic import atomic_write

    os.makedirs(os.path.dirname(GOLDEN_PATH), exist_ok=True)
    arrays = flatten(scenarios())
    with atomic_write(GOLDEN_PATH, "wb") as f:
        np.savez_compressed(f, **arrays)
    print(f"wrote {len(arrays)} arrays to {GOLDEN_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
