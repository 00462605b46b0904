"""Agents trained with ``normalize: true`` are benchmarked through the statistics saved with them.

The best model observes through the statistics of its own step, the final model through the final
ones; the returns must equal those SB3 measured through its VecNormalize wrapper during training.
"""

from __future__ import annotations

import os
import shutil

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env.control import SB3Agent, make_controller, resolve_agent
from fluidroll_env.studies.evaluation import evaluate_controller, metrics_for
from fluidroll_env.util.seeds import selection_seeds

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV_ID = "FluidRoll-v0"


@pytest.fixture(scope="module")
def normalized_run(tmp_path_factory):
    from fluidroll_env.train.training import TrainConfig, train

    logs = tmp_path_factory.mktemp("normalized")
    config = TrainConfig(algo="ppo", env=ENV_ID, n_timesteps=1536, n_envs=2, seed=1, log_folder=str(logs),
                         eval_freq=512, eval_episodes=2, progress=False, verbose=0,
                         hyperparams={"normalize": True, "n_steps": 256, "batch_size": 128, "n_epochs": 1,
                                      "policy_kwargs": "dict(net_arch=[16])"})
    result = train(config, os.path.join(ROOT, "agents", "hyperparams"), argv=["train.py"])
    return result["run_dir"]


def returns_of(agent, seeds) -> list[float]:
    env = gym.make(ENV_ID)
    run = evaluate_controller(env, agent, seeds, metrics_for(env))
    env.close()
    return run.episodes["return"]


def test_best_and_final_models_observe_through_their_own_statistics(normalized_run):
    run = normalized_run
    evaluations = np.load(os.path.join(run, "evaluations.npz"))
    means = evaluations["results"].mean(axis=1)
    seeds = selection_seeds(2)

    best = make_controller(run)  # the run folder: its best model
    assert best.source["model"].endswith("best_model.zip")
    assert best.source["normalization"] == os.path.join(run, "best_model_vecnormalize.pkl")
    assert returns_of(best, seeds) == pytest.approx(evaluations["results"][int(np.argmax(means))], abs=1e-4)

    final = SB3Agent(os.path.join(run, f"{ENV_ID}.zip"))
    assert final.source["normalization"] == os.path.join(run, ENV_ID, "vecnormalize.pkl")
    assert returns_of(final, seeds) == pytest.approx(evaluations["results"][-1], abs=1e-4)
    if int(np.argmax(means)) != len(means) - 1:  # different steps: different statistics
        assert best.normalization.obs_rms.count < final.normalization.obs_rms.count


def test_missing_statistics_are_refused(normalized_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(normalized_run, copy)
    os.remove(copy / "best_model_vecnormalize.pkl")
    with pytest.raises(ValueError, match="normalize: true.*best_model_vecnormalize.pkl.*missing"):
        resolve_agent(str(copy))
    (copy / ENV_ID / "vecnormalize.pkl").write_bytes(b"\x80\x04truncated")
    with pytest.raises(ValueError, match="cannot be loaded"):
        SB3Agent(str(copy / f"{ENV_ID}.zip"))
