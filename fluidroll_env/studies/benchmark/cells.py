"""The work of one cell of the grid: train a seed and test its final and best models, or one reference restart.

A training cell is a ``train.py`` run written into ``<out>/runs/<algo>/seed_<s>/`` (a run folder
that ``evaluate.py`` and ``agents/export_agent.py`` read like any other). Its final model
(``<env>.zip``) and its best checkpoint (``best_model.zip``, chosen on the model-selection
episodes) are both played on the test episodes; the evaluations during training (model-selection
episodes, ``evaluations.npz``) give the learning curve. A reference cell plans the test and the
model-selection episodes with one restart of the best-plan search. Each returns a JSON-ready
dict, also written to ``benchmark.json`` in the run folder (training cells).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time

import numpy as np

from ...control import SB3Agent, make_controller
from ...util.atomic import write_json
from ..evaluation import evaluate_controller, metrics_for
from .config import BenchmarkConfig, Cell, train_command

__all__ = ["run_folder", "train_cell", "reference_cell", "controller_episodes", "make_env"]


def run_folder(config: BenchmarkConfig, algo: str, seed: int) -> str:
    """Where cell (``algo``, ``seed``) writes its run."""
    return os.path.join(config.folder, "runs", algo, f"seed_{seed}")


def make_env(config: BenchmarkConfig, env_kwargs: dict | None = None):
    import gymnasium as gym  # the envs are registered: importing this package imported fluidroll_env

    return gym.make(config.env, **(config.env_kwargs if env_kwargs is None else env_kwargs))


def controller_episodes(env, controller, seeds, *, prepared: bool = False) -> dict:
    """Every metric of ``controller`` on each episode ``seeds`` (lists in the order of the seeds)."""
    run = evaluate_controller(env, controller, seeds, metrics_for(env), prepared=prepared)
    return {"episodes": run.episodes, "seconds": run.prepare_seconds + float(np.sum(run.episode_seconds))}


def _model_result(env, path: str, seeds, device: str) -> dict:
    agent = SB3Agent(path, device=device)
    out = controller_episodes(env, agent, seeds)
    out.update(model=os.path.basename(path), num_timesteps=int(agent.model.num_timesteps),
               normalization=agent.source["normalization"] and os.path.basename(agent.source["normalization"]))
    return out


def train_cell(config: BenchmarkConfig, cell: Cell, settings: dict, log=print) -> dict:
    """Train run seed ``cell.seed`` of ``cell.algo`` from scratch and test its final and best models.

    A folder left by an earlier, unfinished attempt is removed first (the run restarts; training
    is deterministic given the seed). Ctrl-C or SIGTERM during training raises KeyboardInterrupt
    once the model is saved.
    """
    from ...train.training import TrainConfig, train

    folder = run_folder(config, cell.algo, cell.seed)
    if os.path.exists(folder):
        shutil.rmtree(folder)
    command = train_command(config, cell.algo, cell.seed, settings)
    train_config = TrainConfig(
        algo=settings["algo"], preset=settings["preset"], env=config.env, n_timesteps=settings["n_timesteps"],
        seed=cell.seed,
        n_envs=settings["n_envs"], env_kwargs=dict(config.env_kwargs), log_folder=os.path.join(config.folder, "runs"),
        eval_freq=settings["eval_freq"], eval_episodes=config.eval_episodes, device=config.device,
        conf_file=settings["conf_file"], progress=False, verbose=0, run_folder=folder,
    )
    t0 = time.time()
    result = train(train_config, config.hyperparams_folder, argv=command[1:])
    if result["interrupted"]:
        raise KeyboardInterrupt(f"{cell.key} interrupted at step {result['num_timesteps']:,}")
    train_seconds = time.time() - t0
    evaluations = np.load(os.path.join(folder, "evaluations.npz"))
    env = make_env(config, result["env_kwargs"])
    try:
        final = _model_result(env, result["model_path"], config.test_seeds(), config.device)
        best = _model_result(env, os.path.join(folder, "best_model.zip"), config.test_seeds(), config.device)
    finally:
        env.close()
    means = evaluations["results"].mean(axis=1)
    out = {
        "cell": cell.key, "algo": cell.algo, "seed": cell.seed, "host": socket.gethostname(),
        "run_dir": os.path.abspath(folder), "command": " ".join(command),
        "num_timesteps": result["num_timesteps"], "train_seconds": round(train_seconds, 2),
        "final": final, "best": best,
        "best_selection": {"num_timesteps": int(evaluations["timesteps"][int(np.argmax(means))]),
                           "mean_return": float(means.max()), "seeds": config.selection_seeds()},
        "curve": {"timesteps": evaluations["timesteps"].tolist(), "mean_return": means.tolist(),
                  "seconds": evaluations["seconds"].tolist(),
                  "cpu_seconds": evaluations["cpu_seconds"].tolist() if "cpu_seconds" in evaluations else None,
                  "training_seconds": (evaluations["training_seconds"].tolist()
                                       if "training_seconds" in evaluations else None)},
    }
    write_json(os.path.join(folder, "benchmark.json"), out)
    return out


def reference_cell(config: BenchmarkConfig, cell: Cell, log=print) -> dict:
    """One restart of the best-plan search on the test and the model-selection episodes."""
    planner = make_controller(config.reference, progress=False).only(cell.warm_start)
    env = make_env(config)
    out = {"cell": cell.key, "warm_start": cell.warm_start, "host": socket.gethostname(),
           "planner": {k: v for k, v in planner.details().items() if k != "bound"}}
    try:
        for name, seeds in (("test", config.test_seeds()), ("selection", config.selection_seeds())):
            t0 = time.perf_counter()
            planner.history.clear()
            planner.prepare(env, seeds)
            result = controller_episodes(env, planner, seeds, prepared=True)
            result["seconds"] = time.perf_counter() - t0
            result["warm_start_returns"] = [h["restarts"][cell.warm_start]["warm_start_return"]
                                            for h in planner.history]
            out[name] = result
    finally:
        env.close()
    return out


def read_cell_file(folder: str) -> dict | None:
    """The ``benchmark.json`` a training cell left in its run folder, or None."""
    path = os.path.join(folder, "benchmark.json")
    if not os.path.isfile(path):
        return None
    with open(path, encoding="utf-8") as f:
        return json.load(f)
