"""train.py end to end with tiny budgets: the zoo run layout, loadable models, continuing a run, overrides,
the final benchmark, compatibility with rl-baselines3-zoo's trainer and player, and the speed switch that
changes no weight."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml
from filelock import FileLock
from stable_baselines3 import PPO, SAC

import fluidroll_env  # noqa: F401  (registers FluidRoll-v0)
from fluidroll_env.train.hyperparams import load_hyperparams
from fluidroll_env.util.seeds import SELECTION_SEEDS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAIN = os.path.join(ROOT, "train.py")
ENV_ID = "FluidRoll-v0"
TINY_SAC = ["learning_starts:100", "batch_size:32", "buffer_size:1000", "gradient_steps:1", "train_freq:1",
            "policy_kwargs:dict(net_arch=[16])"]


def run(args: list[str], cwd, timeout: int = 120) -> subprocess.CompletedProcess:
    """Run a command in a subprocess (one torch thread), failing with its output if it fails."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg",
           "SDL_VIDEODRIVER": "dummy"}
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{shlex.join(args)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def train(args: list[str], cwd) -> subprocess.CompletedProcess:
    return run([sys.executable, TRAIN, "--no-progress", *args], cwd)


def load_yaml(path) -> dict:
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f)


def acts_on_raw_observations(model) -> None:
    """The model turns observations of gym.make(ENV_ID) into valid actions for a whole episode."""
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (1,) and env.action_space.contains(action.astype(np.float32))
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()


PPO_ARGS = ["--algo", "ppo", "-n", "2048", "--n-envs", "4", "--eval-freq", "1024", "--eval-episodes", "2",
            "--save-freq", "1024", "--benchmark-episodes", "2"]


def shared_run(tmp_path_factory, name: str, args: list[str]) -> dict:
    """A train.py run into its own log folder, made once per test session and only read by the tests.

    pytest-xdist workers share it: the first to take the lock trains, the others wait for it.
    """
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    logs = base / f"train-{name}"
    args = [*args, "-f", str(logs)]
    stdout = base / f"train-{name}.stdout"
    with FileLock(str(base / f"train-{name}.lock")):
        if not stdout.is_file():
            logs.mkdir(exist_ok=True)
            proc = train(args, cwd=logs)
            stdout.write_text(proc.stdout, encoding="utf-8")
    algo = args[args.index("--algo") + 1]
    return {"logs": logs, "run": logs / algo / f"{ENV_ID}_1", "stdout": stdout.read_text(encoding="utf-8"),
            "args": args}


@pytest.fixture(scope="session")
def ppo_run(tmp_path_factory):
    """A PPO run of 2048 steps with evaluations, checkpoints and the final benchmark."""
    return shared_run(tmp_path_factory, "ppo", PPO_ARGS)


SAC_ARGS = ["--algo", "sac", "-n", "400", "--n-envs", "2", "--eval-freq", "200", "--eval-episodes", "2",
            "--save-freq", "200", "--benchmark-episodes", "0", "--hyperparams", *TINY_SAC]


@pytest.fixture(scope="session")
def sac_run(tmp_path_factory):
    """A SAC run of 400 steps (learning from step 100) with evaluations and checkpoints."""
    return shared_run(tmp_path_factory, "sac", SAC_ARGS)


def test_ppo_run_writes_the_zoo_layout(ppo_run):
    """The run folder holds the model, best model, evaluations, checkpoints, config, args, command and summary."""
    run_dir = ppo_run["run"]
    assert sorted(p.name for p in (ppo_run["logs"] / "ppo").iterdir()) == [f"{ENV_ID}_1"]
    for name in (f"{ENV_ID}.zip", "best_model.zip", "evaluations.npz", "rl_model_1024_steps.zip",
                 "rl_model_2048_steps.zip", "monitor.csv"):
        assert (run_dir / name).is_file(), name
    assert sorted(p.name for p in run_dir.glob("rl_model_*")) == ["rl_model_1024_steps.zip", "rl_model_2048_steps.zip"]
    params = run_dir / ENV_ID
    for name in ("config.yml", "args.yml", "command.txt", "summary.json"):
        assert (params / name).is_file(), name
    # config.yml: the hyper-parameter file's entry as it was used.
    assert load_yaml(params / "config.yml") == load_yaml(os.path.join(ROOT, "agents", "hyperparams", "ppo.yml"))[ENV_ID]
    args = load_yaml(params / "args.yml")
    assert args["algo"] == "ppo" and args["env"] == ENV_ID and args["seed"] == 0
    assert args["n_timesteps"] == 2048 and args["n_envs"] == 4
    assert args["eval_freq"] == 1024 and args["save_freq"] == 1024 and args["eval_episodes"] == 2
    assert args["env_kwargs"] == {} and args["hyperparams"] == {} and args["log_folder"] == str(ppo_run["logs"])
    command = (params / "command.txt").read_text()
    program, *arguments = shlex.split(command)
    assert os.path.basename(program).startswith("python")
    assert arguments == [TRAIN, "--no-progress", *ppo_run["args"]]
    summary = json.loads((params / "summary.json").read_text())
    assert summary["num_timesteps"] == 2048 and summary["start_timesteps"] == 0
    assert summary["interrupted"] is False and summary["model"] == f"{ENV_ID}.zip"
    evaluations = np.load(run_dir / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [1024, 2048]
    assert evaluations["results"].shape == (2, 2) and np.isfinite(evaluations["results"]).all()
    assert (evaluations["ep_lengths"] == 200).all()
    assert evaluations["seconds"].shape == (2,) and 0 < evaluations["seconds"][0] < evaluations["seconds"][1]


def test_ppo_models_load_and_act_on_raw_observations(ppo_run, policy_returns):
    """The final, best and checkpoint models load with PPO.load, carry their step counts and act on gym.make."""
    run_dir = ppo_run["run"]
    steps = {f"{ENV_ID}.zip": 2048, "rl_model_1024_steps.zip": 1024, "rl_model_2048_steps.zip": 2048,
             "best_model.zip": None}
    for name, count in steps.items():
        model = PPO.load(run_dir / name, device="cpu")
        if count is not None:
            assert model.num_timesteps == count, name
        assert model.n_envs == 4 and model.n_steps == 256
        acts_on_raw_observations(model)
    # The best model is the one whose evaluation (model-selection seeds 10,000 + j) scored best.
    evaluations = np.load(run_dir / "evaluations.npz")
    best = PPO.load(run_dir / "best_model.zip", device="cpu")
    returns = policy_returns(best, [SELECTION_SEEDS.start, SELECTION_SEEDS.start + 1])
    best_row = evaluations["results"][int(np.argmax(evaluations["results"].mean(axis=1)))]
    assert sorted(returns) == pytest.approx(sorted(best_row), abs=1e-4)
    # The last evaluation is the final model's, made after its last update.
    final = PPO.load(run_dir / f"{ENV_ID}.zip", device="cpu")
    returns = policy_returns(final, [SELECTION_SEEDS.start, SELECTION_SEEDS.start + 1])
    assert sorted(returns) == pytest.approx(sorted(evaluations["results"][-1]), abs=1e-4)


def test_final_benchmark_prints_a_table_with_const_best(ppo_run):
    """After training, the benchmark table compares the run's agent with const:0.27, const:best and pd."""
    lines = [line for line in ppo_run["stdout"].splitlines() if line.startswith("|")]
    assert lines and lines[0].startswith("| controller |")
    names = [line.split("|")[1].strip() for line in lines[2:]]
    assert names == [str(ppo_run["run"]), "const:0.27", "const:best", "pd"]
    assert "const:best = " in ppo_run["stdout"] and "mN·m" in ppo_run["stdout"]
    results = json.loads((ppo_run["run"] / "benchmark" / "results.json").read_text())
    assert results["env_id"] == ENV_ID and results["episodes"] == 2


@pytest.mark.parametrize("source, old", [(f"{ENV_ID}.zip", 2048), ("rl_model_1024_steps.zip", 1024)],
                         ids=["run-folder", "checkpoint"])
def test_continue_keeps_the_step_count(source, old, ppo_run, tmp_path):
    """-i with a run folder or a checkpoint continues it: the new run's model has the old steps plus the new."""
    trained_agent = ppo_run["run"] if source == f"{ENV_ID}.zip" else ppo_run["run"] / source
    proc = train(["--algo", "ppo", "-n", "1024", "--n-envs", "4", "--eval-freq", "-1", "--benchmark-episodes", "0",
                  "-f", str(tmp_path), "-i", str(trained_agent)], cwd=tmp_path)
    assert f"from step {old:,}" in proc.stdout
    run_dir = tmp_path / "ppo" / f"{ENV_ID}_1"
    model = PPO.load(run_dir / f"{ENV_ID}.zip", device="cpu")
    assert model.num_timesteps == old + 1024
    summary = json.loads((run_dir / ENV_ID / "summary.json").read_text())
    assert summary["start_timesteps"] == old and summary["num_timesteps"] == old + 1024
    assert load_yaml(run_dir / ENV_ID / "args.yml")["trained_agent"] == str(trained_agent)
    before = PPO.load(ppo_run["run"] / source, device="cpu")
    obs = gym.make(ENV_ID).reset(seed=0)[0]
    assert not np.array_equal(model.predict(obs, deterministic=True)[0], before.predict(obs, deterministic=True)[0])
    acts_on_raw_observations(model)


def test_sac_run_layout_and_models(sac_run):
    """A tiny SAC run writes the layout with its replay buffers; its models load with SAC.load and act."""
    run_dir = sac_run["run"]
    for name in (f"{ENV_ID}.zip", "best_model.zip", "evaluations.npz", "replay_buffer.pkl", "rl_model_200_steps.zip",
                 "rl_model_400_steps.zip", "rl_model_replay_buffer_200_steps.pkl",
                 "rl_model_replay_buffer_400_steps.pkl", "monitor.csv"):
        assert (run_dir / name).is_file(), name
    for name in ("config.yml", "args.yml", "command.txt", "summary.json"):
        assert (run_dir / ENV_ID / name).is_file(), name
    config = load_yaml(run_dir / ENV_ID / "config.yml")
    assert config["learning_starts"] == 100 and config["buffer_size"] == 1000 and config["tau"] == 0.01
    args = load_yaml(run_dir / ENV_ID / "args.yml")
    assert args["algo"] == "sac" and args["n_timesteps"] == 400 and args["n_envs"] == 2
    command = shlex.split((run_dir / ENV_ID / "command.txt").read_text())
    assert command[1:] == [TRAIN, "--no-progress", *sac_run["args"]]
    assert json.loads((run_dir / ENV_ID / "summary.json").read_text())["num_timesteps"] == 400
    assert np.load(run_dir / "evaluations.npz")["timesteps"].tolist() == [200, 400]
    for name, count in ((f"{ENV_ID}.zip", 400), ("rl_model_200_steps.zip", 200), ("best_model.zip", None)):
        model = SAC.load(run_dir / name, device="cpu")
        if count is not None:
            assert model.num_timesteps == count
        assert model.learning_starts == 100 and model.batch_size == 32
        acts_on_raw_observations(model)
    model.load_replay_buffer(run_dir / "replay_buffer.pkl")
    assert model.replay_buffer.pos == 200  # 400 steps over 2 envs


def test_sac_continues_with_its_replay_buffer(sac_run, tmp_path):
    """-i on a SAC run folder continues the step count and the replay buffer."""
    train(["--algo", "sac", "-n", "200", "--n-envs", "2", "--eval-freq", "-1", "--benchmark-episodes", "0",
           "-f", str(tmp_path), "-i", str(sac_run["run"]), "--hyperparams", *TINY_SAC], cwd=tmp_path)
    continued = tmp_path / "sac" / f"{ENV_ID}_1"
    model = SAC.load(continued / f"{ENV_ID}.zip", device="cpu")
    assert model.num_timesteps == 600
    model.load_replay_buffer(continued / "replay_buffer.pkl")
    assert model.replay_buffer.pos == 300  # the old 200 rows per env and 100 new ones
    acts_on_raw_observations(model)


def test_hyperparams_and_env_kwargs_overrides_are_applied(tmp_path, policy_returns):
    """--hyperparams reach config.yml and the model; --env-kwargs reach args.yml and both the training and eval envs."""
    train(["--algo", "ppo", "-n", "512", "--n-envs", "2", "--eval-freq", "512", "--eval-episodes", "2",
           "--benchmark-episodes", "0", "-f", str(tmp_path),
           "--hyperparams", "n_steps:128", "batch_size:64", "n_epochs:1", "learning_rate:0.001",
           "policy_kwargs:dict(net_arch=[8])",
           "--env-kwargs", "max_torque:0.0003", "ctrl_cost_weight:1000"], cwd=tmp_path)
    run_dir = tmp_path / "ppo" / f"{ENV_ID}_1"
    config = load_yaml(run_dir / ENV_ID / "config.yml")
    assert config["n_steps"] == 128 and config["batch_size"] == 64 and config["n_epochs"] == 1
    assert config["learning_rate"] == 0.001 and config["policy_kwargs"] == "dict(net_arch=[8])"
    shipped = load_hyperparams(os.path.join(ROOT, "agents", "hyperparams", "ppo.yml"), ENV_ID)
    assert config["gamma"] == shipped["gamma"]  # not overridden: from agents/hyperparams/ppo.yml
    args = load_yaml(run_dir / ENV_ID / "args.yml")
    assert args["env_kwargs"] == {"max_torque": 0.0003, "ctrl_cost_weight": 1000}
    assert args["hyperparams"]["n_steps"] == 128 and args["n_timesteps"] == 512 and args["n_envs"] == 2
    model = PPO.load(run_dir / f"{ENV_ID}.zip", device="cpu")
    assert model.n_steps == 128 and model.batch_size == 64 and model.n_epochs == 1 and model.n_envs == 2
    assert model.learning_rate == 0.001 and model.policy_kwargs["net_arch"] == [8]
    assert model.num_timesteps == 512
    # Training episodes paid the control cost of weight 1000 (hundreds per episode; distances are metres).
    with open(run_dir / "monitor.csv", encoding="utf-8") as f:
        rows = [line.split(",") for line in f.read().splitlines()[2:]]
    assert len(rows) >= 2 and all(float(r[0]) < -50 for r in rows)
    # The evaluation (at step 512, the best model) ran on max_torque 0.3 mN·m with the cost.
    evaluations = np.load(run_dir / "evaluations.npz")
    best = PPO.load(run_dir / "best_model.zip", device="cpu")
    seeds = [SELECTION_SEEDS.start, SELECTION_SEEDS.start + 1]
    returns = policy_returns(best, seeds, max_torque=3e-4, ctrl_cost_weight=1000)
    assert sorted(evaluations["results"][0]) == pytest.approx(sorted(returns), rel=1e-5)
    default = policy_returns(best, seeds, ctrl_cost_weight=1000)
    assert sorted(default) != pytest.approx(sorted(returns), rel=1e-3)


def test_rl_zoo3_trains_with_our_hyperparams_file(tmp_path):
    """python -m rl_zoo3.train with agents/hyperparams/ppo.yml trains FluidRoll-v0; the model acts on gym.make."""
    run([sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "fluidroll_env",
         "-conf", os.path.join(ROOT, "agents", "hyperparams", "ppo.yml"), "-n", "1024", "-f", str(tmp_path),
         "--eval-freq", "-1", "--n-eval-envs", "1", "--num-threads", "1", "--seed", "0", "--log-interval", "-1",
         "--hyperparams", "n_envs:4", "n_steps:128"], cwd=tmp_path)
    run_dir = tmp_path / "ppo" / f"{ENV_ID}_1"
    model = PPO.load(run_dir / f"{ENV_ID}.zip", device="cpu")
    assert model.num_timesteps == 1024 and model.n_envs == 4 and model.n_steps == 128
    assert model.policy_kwargs["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}  # from ppo.yml
    assert model.batch_size == 512 and model.observation_space == gym.make(ENV_ID).observation_space
    acts_on_raw_observations(model)


ZOO_PLAYER = """
import json, sys, types
try:
    import requests  # noqa: F401  (rl_zoo3.enjoy imports its hub download helper, which needs it)
except ImportError:
    sys.modules["rl_zoo3.load_from_hub"] = types.SimpleNamespace(download_from_hub=None)
from rl_zoo3.utils import get_saved_hyperparams
hyperparams, stats_path = get_saved_hyperparams(sys.argv[1], test_mode=True)
print("HYPERPARAMS " + json.dumps({"hyperparams": hyperparams, "stats_path": stats_path}), flush=True)
from rl_zoo3.enjoy import enjoy
sys.argv = ["enjoy", *sys.argv[2:]]
enjoy()
"""


def test_rl_zoo3_reads_and_plays_our_run_folder(ppo_run, policy_returns):
    """rl_zoo3's get_saved_hyperparams reads our run folder and rl_zoo3.enjoy plays its model headless."""
    proc = run([sys.executable, "-c", ZOO_PLAYER, str(ppo_run["run"] / ENV_ID),
                "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "fluidroll_env", "-f", str(ppo_run["logs"]),
                "--exp-id", "1", "-n", "450", "--no-render", "--num-threads", "1", "--seed", "0"],
               cwd=ppo_run["logs"])
    line = next(line for line in proc.stdout.splitlines() if line.startswith("HYPERPARAMS "))
    saved = json.loads(line[len("HYPERPARAMS "):])
    config = load_yaml(ppo_run["run"] / ENV_ID / "config.yml")
    assert saved["hyperparams"] == {**config, "normalize": False}
    assert saved["stats_path"] == str(ppo_run["run"] / ENV_ID)
    assert f"Loading {ppo_run['run'] / f'{ENV_ID}.zip'}" in proc.stdout
    # Two whole episodes, from seed 0 and then on, with the returns of the model on gym.make.
    lengths = [int(m) for m in re.findall(r"Episode Length (\d+)", proc.stdout)]
    rewards = [float(m) for m in re.findall(r"Episode Reward: (-?[\d.]+)", proc.stdout)]
    assert lengths == [200, 200]
    model = PPO.load(ppo_run["run"] / f"{ENV_ID}.zip", device="cpu")
    assert rewards == pytest.approx(policy_returns(model, [0], episodes_per_seed=2), abs=0.006)


def test_training_skips_distribution_checks_and_ends_at_the_same_weights(tmp_path, monkeypatch):
    """Training turns torch's distribution argument checks off (for speed) and back on after; with them left on
    it ends at the same weights, bit for bit: the switch changes no number."""
    import contextlib

    import torch
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from torch.distributions import Distribution

    from fluidroll_env.train import training

    seen = []
    collect = OnPolicyAlgorithm.collect_rollouts

    def spy(self, *args, **kwargs):
        seen.append(Distribution._validate_args)
        return collect(self, *args, **kwargs)

    monkeypatch.setattr(OnPolicyAlgorithm, "collect_rollouts", spy)

    def weights(folder: str) -> dict:
        config = training.TrainConfig(algo="ppo", n_timesteps=256, n_envs=2, log_folder=str(tmp_path / folder),
                                      eval_freq=-1, progress=False, verbose=0,
                                      hyperparams={"n_steps": 64, "batch_size": 32, "n_epochs": 2})
        return PPO.load(training.train(config, os.path.join(ROOT, "agents", "hyperparams"))["model_path"]
                        ).policy.state_dict()

    before = Distribution._validate_args
    unchecked = weights("unchecked")
    assert seen and not any(seen)
    assert Distribution._validate_args == before
    with pytest.raises(ValueError, match="loc"):
        torch.distributions.Normal(torch.tensor(float("nan")), torch.tensor(1.0), validate_args=None)

    monkeypatch.setattr(training, "unchecked_distributions", contextlib.nullcontext)
    seen.clear()
    checked = weights("checked")
    assert seen and all(seen)
    assert unchecked.keys() == checked.keys()
    assert all(torch.equal(unchecked[k], checked[k]) for k in unchecked)
