"""The seed protocol (docs/benchmark.md): training, model selection and test episodes never meet.

An episode is its start: the physical state, the task's targets (goal, speed targets) and, with
domain randomisation, the physics drawn at reset. These tests record the start of every episode
the training code actually plays and compare them with the test episodes 0-99, for every
registered env id.
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env
from fluidroll_env.envs.core import FluidRollCore
from fluidroll_env.envs.registry import fluidroll_spec
from fluidroll_env.envs.sb3 import make_sb3_env
from fluidroll_env.envs.vector import FluidRollVectorEnv
from fluidroll_env.studies.evaluation import SeedRangeWarning, evaluate
from fluidroll_env.util.seeds import (
    SELECTION_SEEDS,
    TEST_SEEDS,
    TRAINING_SEED_START,
    benchmark_seeds,
    seed_use,
    selection_seeds,
    training_seed,
)

ENV_IDS = fluidroll_env.fluidroll_ids()
HYPERPARAMS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "agents", "hyperparams")


def start_key(core: FluidRollCore, row: int) -> bytes:
    """Bytes of what an episode of robot ``row`` starts from: state, task variables and physics parameters."""
    sim = core.sim
    return b"".join(np.ascontiguousarray(a).tobytes()
                    for a in (sim.states[row], sim.task_state[row], sim.param_matrix[row]))


def test_episode_starts(env_id: str) -> set[bytes]:
    env = gym.make(env_id)
    keys = set()
    for seed in TEST_SEEDS:
        env.reset(seed=seed)
        keys.add(start_key(env.unwrapped.core, 0))
    env.close()
    assert len(keys) == len(TEST_SEEDS)  # every test episode is a different one
    return keys


test_episode_starts.__test__ = False


@pytest.fixture
def recorded_starts(monkeypatch):
    """Every episode start (by the core that played it) and every seed passed to a vector env's reset."""
    starts: dict[int, list[bytes]] = {}
    seeds: list = []
    reset_row = FluidRollCore.reset_row
    reset_rows = FluidRollCore.reset_rows
    reset = FluidRollVectorEnv.reset

    def recording_reset_row(self, row, rng, options=None):
        reset_row(self, row, rng, options)
        starts.setdefault(id(self), []).append(start_key(self, row))

    def recording_reset_rows(self, rows, rngs):  # the vector envs' autoresets (it may call reset_row)
        before = len(starts.get(id(self), []))
        reset_rows(self, rows, rngs)
        if len(starts.get(id(self), [])) == before:
            starts.setdefault(id(self), []).extend(start_key(self, int(row)) for row in rows)

    def recording_reset(self, *, seed=None, options=None):
        seeds.append(seed)
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(FluidRollCore, "reset_row", recording_reset_row)
    monkeypatch.setattr(FluidRollCore, "reset_rows", recording_reset_rows)
    monkeypatch.setattr(FluidRollVectorEnv, "reset", recording_reset)
    return starts, seeds


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_training_never_plays_a_test_episode(env_id, recorded_starts, tmp_path):
    """train() with 4 sub-envs, each through 3 episodes, and its model-selection evaluations: no start equals a
    test episode's, and the seeds it resets with lie in the training and model-selection ranges."""
    from fluidroll_env.train.training import TrainConfig, train

    starts, seeds = recorded_starts
    steps = fluidroll_spec(env_id).max_episode_steps
    config = TrainConfig(algo="ppo", env=env_id, n_timesteps=4 * 3 * steps, n_envs=4, seed=3,
                         hyperparams={"n_steps": 3 * steps, "batch_size": 4 * steps, "n_epochs": 1,
                                      "policy_kwargs": "dict(net_arch=[8])"},
                         log_folder=str(tmp_path), eval_freq=4 * steps, eval_episodes=2, progress=False, verbose=0)
    train(config, HYPERPARAMS, argv=["train.py"])
    played = [key for keys in starts.values() for key in keys]
    assert len(played) >= 4 * 3 + 2, "the sub-envs did not play their episodes"
    assert not set(played) & test_episode_starts(env_id)
    flat = [s for seed in seeds if seed is not None for s in (seed if isinstance(seed, list) else [seed])]
    assert training_seed(3) in flat and SELECTION_SEEDS.start in flat
    assert all(seed_use(s) == "training" or s in SELECTION_SEEDS for s in flat), flat


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_benchmark_training_seeds_never_start_a_test_episode(env_id):
    """The training envs of run seeds 0-9 (32 sub-envs each, their first two episodes) against the test episodes."""
    tests = test_episode_starts(env_id)
    for run_seed in range(10):
        venv = make_sb3_env(env_id, num_envs=32, seed=training_seed(run_seed, 32), monitor=False)
        venv.reset()
        core = venv.venv.core
        played = {start_key(core, i) for i in range(32)}
        steps = venv.venv.max_episode_steps
        for _ in range(steps):  # every sub-env through its first episode, into its second
            venv.step(np.zeros((32, 1), dtype=np.float32))
        played |= {start_key(core, i) for i in range(32)}
        assert len(played) == 64
        assert not played & tests, f"{env_id}: run seed {run_seed} trains on a test episode"
        venv.close()


def test_protocol_ranges():
    assert benchmark_seeds(20) == list(range(20))
    assert selection_seeds(3) == [10_000, 10_001, 10_002]
    assert training_seed(0) == TRAINING_SEED_START and training_seed(2) == 1_020_000
    with pytest.raises(ValueError, match="seeds 0–99"):
        benchmark_seeds(10, first=95)
    with pytest.raises(ValueError, match="non-negative"):
        training_seed(-1)
    with pytest.raises(ValueError, match="at most"):
        training_seed(0, 20_000)


def test_evaluate_warns_about_episodes_outside_the_test_range():
    with pytest.warns(SeedRangeWarning, match="2 of the 3 episodes"):
        evaluate("FluidRoll-v0", ["zero"], episodes=3, seed=99, progress=False, reference_scan=False)
