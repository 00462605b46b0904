"""TQC and CrossQ in train.py, named presets, and both in the multi-seed benchmark, with tiny budgets."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys

import numpy as np
import optuna
import pytest
import yaml

import fluidroll_env  # noqa: F401  (registers the envs)
from fluidroll_env.control import SB3Agent, detect_algorithm
from fluidroll_env.studies.benchmark.config import BenchmarkConfig, split_algo, train_command, validate
from fluidroll_env.train.hyperparams import HyperparamError, load_hyperparams, presets
from fluidroll_env.train.search_spaces import PPO_N_ENVS, SEARCH_SPACES

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAIN = os.path.join(ROOT, "train.py")
HYPERPARAMS = os.path.join(ROOT, "agents", "hyperparams")
ENV_ID = "FluidRoll-v0"
TINY_OFF_POLICY = ["learning_starts:100", "batch_size:32", "buffer_size:1000", "gradient_steps:1", "train_freq:1"]


def train(args: list[str], cwd, code: int = 0) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, TRAIN, "--no-progress", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=180)
    assert proc.returncode == code, f"{shlex.join(args)}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.mark.parametrize("algo, cls, net", [("tqc", "TQC", "dict(net_arch=[16])"),
                                            ("crossq", "CrossQ", "dict(net_arch=dict(pi=[16], qf=[32]))")])
def test_tqc_and_crossq_train_continue_and_act(tmp_path, algo, cls, net):
    """A tiny run of each writes the zoo layout with its replay buffer, is recognised as its algorithm, continues
    from its folder with the buffer, and acts as a controller within the action bounds."""
    train(["--algo", algo, "-n", "300", "--n-envs", "2", "--eval-freq", "150", "--eval-episodes", "2",
           "--benchmark-episodes", "0", "-f", str(tmp_path), "--hyperparams", *TINY_OFF_POLICY,
           f"policy_kwargs:{net}"], cwd=tmp_path)
    run = tmp_path / algo / f"{ENV_ID}_1"
    for name in (f"{ENV_ID}.zip", "best_model.zip", "evaluations.npz", "replay_buffer.pkl"):
        assert (run / name).is_file(), name
    assert detect_algorithm(str(run / f"{ENV_ID}.zip")) == algo
    evaluations = np.load(run / "evaluations.npz")
    cpu, wall = evaluations["cpu_seconds"], evaluations["seconds"]
    assert len(cpu) == len(wall) == 2 and np.all(np.diff(cpu) > 0) and np.all(cpu > 0)
    assert np.all(cpu <= wall * (os.cpu_count() or 1) + 0.5)  # one process's CPU time cannot outrun its cores
    training = evaluations["training_seconds"]  # the evaluations' own time left out: less than the wall clock
    assert np.all(np.diff(training) > 0) and np.all(training > 0) and np.all(training < wall)
    assert np.all(np.diff(wall - training) > 0)  # each evaluation adds its own time to what is left out
    config = yaml.safe_load((run / ENV_ID / "config.yml").read_text())
    assert config["policy_kwargs"] == net and config["learning_starts"] == 100
    proc = train(["--algo", algo, "-i", str(run), "-n", "100", "--eval-freq", "-1", "--benchmark-episodes", "0",
                  "-f", str(tmp_path), "--n-envs", "2"], cwd=tmp_path)
    assert "Continuing" in proc.stdout and "from step 300" in proc.stdout
    summary = json.loads((tmp_path / algo / f"{ENV_ID}_2" / ENV_ID / "summary.json").read_text())
    assert summary["start_timesteps"] == 300 and summary["num_timesteps"] == 400
    agent = SB3Agent(str(run))
    assert type(agent.model).__name__ == cls
    import gymnasium as gym

    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    agent.reset(env)
    for _ in range(5):
        action = agent.act(obs, info)
        assert env.action_space.contains(action)
        obs, _, _, _, info = env.step(action)
    env.close()


def test_a_preset_is_the_files_env_at_name_entry(tmp_path):
    """--preset fast trains with the FluidRoll-v0@fast entry of ppo.yml (its n_envs and n_steps, saved in the run's
    config.yml); an unknown preset exits 2 naming it and listing the presets, before any run folder exists."""
    entry = load_hyperparams(os.path.join(HYPERPARAMS, "ppo.yml"), ENV_ID, "fast")
    plain = load_hyperparams(os.path.join(HYPERPARAMS, "ppo.yml"), ENV_ID)
    assert entry["n_envs"] != plain["n_envs"]
    train(["--preset", "fast", "-n", str(entry["n_envs"] * entry["n_steps"]), "--eval-freq", "-1",
           "--benchmark-episodes", "0", "-f", str(tmp_path)], cwd=tmp_path)
    run = tmp_path / "ppo" / f"{ENV_ID}_1" / ENV_ID
    config = yaml.safe_load((run / "config.yml").read_text())
    args = yaml.safe_load((run / "args.yml").read_text())
    assert config["n_steps"] == entry["n_steps"] and args["n_envs"] == entry["n_envs"] and args["preset"] == "fast"
    proc = train(["--preset", "nope", "-f", str(tmp_path / "bad")], cwd=tmp_path, code=2)
    assert "'nope'" in proc.stderr and "fast" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "bad").exists()
    assert "fast" in presets(os.path.join(HYPERPARAMS, "ppo.yml"), ENV_ID)


def test_fast95_preset_is_the_distance_entry_before_its_discount_sweep():
    """The fast95 preset is what its comment says: the plain FluidRoll-v0 entry at 1M steps with a discount of 0.99,
    every other key the same (the ten-seed wall-clock grid ran those values as the plain entry)."""
    path = os.path.join(HYPERPARAMS, "ppo.yml")
    preset, plain = load_hyperparams(path, ENV_ID, "fast95"), load_hyperparams(path, ENV_ID)
    assert preset["gamma"] == 0.99 and plain["gamma"] != 0.99 and float(preset["n_timesteps"]) == 1e6
    differing = {key for key in set(preset) | set(plain) if preset.get(key) != plain.get(key)}
    assert differing == {"gamma", "n_timesteps"}


def test_shipped_hyperparameter_files_have_tqc_and_crossq_entries_that_build():
    """tqc.yml and crossq.yml have an entry for every task the benchmark runs them on, and each names its origin."""
    from fluidroll_env.train.hyperparams import prepare_hyperparams

    for algo in ("tqc", "crossq"):
        path = os.path.join(HYPERPARAMS, f"{algo}.yml")
        with open(path, encoding="utf-8") as f:
            text = f.read()
        table = yaml.safe_load(text)
        assert ENV_ID in table
        for key in table:
            prepare_hyperparams(load_hyperparams(path, key), algo, source=f"{path} [{key}]")
            before = text[:text.index(f"\n{key}:")]
            assert "sweep" in before.rsplit("\n\n", 1)[-1], f"{path} [{key}]: no comment names its sweep"


def test_ppo_space_searches_n_envs_unless_fixed():
    """Given no n_envs (-1) PPO's space samples one of PPO_N_ENVS and keeps the mini-batch within a rollout;
    given one it keeps it."""
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    seen = set()
    for _ in range(20):
        trial = study.ask()
        entry = SEARCH_SPACES["ppo"](trial, -1)
        assert entry["n_envs"] in PPO_N_ENVS and "n_envs" in trial.params
        assert entry["batch_size"] <= entry["n_steps"] * entry["n_envs"]
        seen.add(entry["n_envs"])
        fixed = SEARCH_SPACES["ppo"](study.ask(), 8)
        assert fixed["n_envs"] == 8 and fixed["batch_size"] <= fixed["n_steps"] * 8
    assert len(seen) > 1


def test_benchmark_takes_algorithms_with_presets(tmp_path):
    """--algos ppo@fast tqc crossq resolves each entry (the preset's own n_envs), names the preset in the train.py
    command of its cells, and an unknown preset or algorithm is refused naming it."""
    config = BenchmarkConfig(algos=("ppo@fast", "tqc", "crossq"), seeds=1, out=str(tmp_path))
    settings = validate(config)
    fast = load_hyperparams(os.path.join(HYPERPARAMS, "ppo.yml"), ENV_ID, "fast")
    assert settings["ppo@fast"]["n_envs"] == fast["n_envs"] and settings["ppo@fast"]["preset"] == "fast"
    assert settings["tqc"]["algo"] == "tqc" and settings["crossq"]["preset"] == ""
    command = train_command(config, "ppo@fast", 3, settings["ppo@fast"])
    assert command[command.index("--algo") + 1] == "ppo" and command[command.index("--preset") + 1] == "fast"
    assert split_algo("ppo@fast") == ("ppo", "fast") and split_algo("sac") == ("sac", "")
    with pytest.raises(HyperparamError, match="'slow'"):
        validate(BenchmarkConfig(algos=("ppo@slow",), seeds=1, out=str(tmp_path)))
    with pytest.raises(HyperparamError, match="dqn@fast"):
        validate(BenchmarkConfig(algos=("dqn@fast",), seeds=1, out=str(tmp_path)))


def test_time_to_threshold_reports_wall_cpu_and_training_seconds():
    """The first evaluation at or above the threshold, with its wall-clock, CPU and training-only seconds; None if
    never."""
    from fluidroll_env.studies.benchmark.statistics import time_to_threshold

    scores, wall, steps, cpu = [0.5, 0.94, 0.96, 0.99], [10.0, 20.0, 30.0, 40.0], [1, 2, 3, 4], [8.0, 15.0, 22.0, 29.0]
    training = [9.0, 17.0, 25.0, 33.0]
    assert time_to_threshold(scores, wall, steps, 0.95, cpu, training) == {
        "seconds": 30.0, "timesteps": 3, "cpu_seconds": 22.0, "training_seconds": 25.0}
    assert time_to_threshold(scores, wall, steps, 0.95) == {
        "seconds": 30.0, "timesteps": 3, "cpu_seconds": None, "training_seconds": None}
    assert time_to_threshold(scores, wall, steps, 0.995, cpu, training) is None


def test_sweep_budget_of_cpu_seconds_refuses_trials_in_threads(tmp_path):
    """A budget of CPU seconds is the process's CPU time, so trials in threads of one process would each get
    a share of it: --trial-seconds with --n-jobs 2 is refused before any trial, naming both options."""
    proc = subprocess.run(
        [sys.executable, TRAIN, "--optimize", "--n-trials", "2", "--n-jobs", "2", "--trial-seconds", "4", "-n", "1000",
         "--n-envs", "4", "-f", str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "--trial-seconds" in proc.stderr and "--n-jobs 1" in proc.stderr, proc.stderr
    assert not list(tmp_path.rglob("*.db"))


def test_sweep_with_a_budget_of_cpu_seconds(tmp_path):
    """--trial-seconds 4 stops every trial after about 4 CPU seconds of training, well before its -n cap of
    10M steps, and the trials' table names the budget and each trial's steps and CPU seconds."""
    env = {**os.environ, "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, TRAIN, "--optimize", "--n-trials", "2", "--pruner", "none", "-n", "10000000", "--n-envs", "4",
         "--eval-episodes", "2", "--n-evaluations", "2", "--trial-seconds", "4", "-f", str(tmp_path),
         "--hyperparams", "n_steps:64", "n_epochs:1"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    study = optuna.load_study(study_name="ppo-FluidRoll-v0",
                              storage=f"sqlite:///{tmp_path / 'ppo' / 'optuna' / 'ppo-FluidRoll-v0.db'}")
    assert study.user_attrs["trial_seconds"] == 4
    for trial in study.trials:
        assert trial.state == optuna.trial.TrialState.COMPLETE
        assert 4 <= trial.user_attrs["cpu_seconds"] < 12
        assert 0 < trial.user_attrs["num_timesteps"] < 10_000_000
        assert len(trial.intermediate_values) == 2
    table = (tmp_path / "ppo" / "optuna" / "ppo-FluidRoll-v0" / "trials.md").read_text()
    assert "4 CPU seconds of training" in table and "CPU s" in table
