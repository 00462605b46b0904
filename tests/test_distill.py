"""Teacher-student distillation (fluidroll_env/train/distill.py): the student learns the teacher's labels, sees the
sensors only, and is an ordinary PPO agent that evaluate.py replays and train.py fine-tunes."""

import json
import os

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

import fluidroll_env  # noqa: F401
from fluidroll_env.control import make_controller
from fluidroll_env.envs.sb3 import FluidRollVecEnv
from fluidroll_env.train.distill import DistillConfig, distill, main
from fluidroll_env.train.training import TrainConfig, train
from fluidroll_env.train.wrappers import resolve_policy, wrap_for_policy

ENV = "FluidRollPrototype-v0"
HYPERPARAMS = os.path.join(os.path.dirname(__file__), "..", "agents", "hyperparams")
LABEL = 0.37


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    """A teacher whose deterministic action is LABEL on every observation (its mean layer: zero weights, bias)."""
    cls, needs = resolve_policy("TeacherMlpPolicy", "ppo", {}, "test")
    model = PPO(cls, wrap_for_policy(FluidRollVecEnv(2, ENV, seed=0), needs, 0), n_steps=8, batch_size=16, seed=0,
                policy_kwargs=dict(net_arch=[16]))
    with th.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.fill_(LABEL)
    path = str(tmp_path_factory.mktemp("teacher") / "teacher.zip")
    model.save(path)
    return path


def test_the_student_learns_the_teachers_labels_from_the_sensors_alone(teacher, tmp_path):
    out = str(tmp_path / "student")
    config = DistillConfig(teacher=teacher, out=out, n_envs=4, iterations=3, steps_per_iteration=400, epochs=30,
                           batch_size=64, learning_rate=3e-3, frame_stack=4, net_arch=(48, 32), progress=False)
    result = distill(config)
    history = json.load(open(os.path.join(out, "distill.json")))["iterations"]
    assert [h["beta"] for h in history] == [1.0, 0.0, 0.0] and history[-1]["samples"] == 1200
    agent = make_controller(out)  # evaluate.py's spec: the run folder
    assert agent.model.observation_space.shape == (36,) and not agent.details()["privileged_critic"]
    widths = [m.out_features for m in agent.model.policy.mlp_extractor.policy_net if hasattr(m, "out_features")]
    assert widths == [48, 32]  # the student's hidden layers, as asked
    env = gym.make(ENV)
    obs, info = env.reset(seed=0)
    agent.reset(env)
    actions = []
    for _ in range(60):
        action = agent.act(obs, info)
        actions.append(float(action[0]))
        obs, *_, info = env.step(action)
    assert agent.n_stack == 4
    assert np.allclose(actions, LABEL, atol=0.03)  # the teacher's label, read off the sensor history
    assert result["model_path"].endswith(f"{ENV}.zip")
    # the optional PPO fine-tune continues it like any PPO run, on the student's own history (not the file's 4)
    config.out, config.frame_stack = str(tmp_path / "student-3"), 3
    distill(config)
    tuned = train(TrainConfig(algo="ppo", env=ENV, trained_agent=config.out, n_timesteps=512, n_envs=2, eval_freq=-1,
                              log_folder=str(tmp_path / "logs"), progress=False, verbose=0,
                              hyperparams={"n_steps": 256, "batch_size": 256, "n_epochs": 1}), HYPERPARAMS)
    assert tuned["num_timesteps"] >= 512
    tuned_agent = make_controller(tuned["run_dir"])
    tuned_agent.reset(env)
    assert tuned_agent.n_stack == 3


def test_bad_options_and_teachers_are_named(teacher, tmp_path, capsys):
    with pytest.raises(ValueError, match="privileged teacher"):  # never a controller: its actor reads the state
        make_controller(teacher)
    assert main(["--teacher", teacher, "--out", str(tmp_path / "a"), "--iterations", "0"]) == 2
    assert "iterations must be a positive integer" in capsys.readouterr().err
    assert main(["--teacher", teacher, "--out", str(tmp_path / "b"), "--beta", "1.5"]) == 2
    assert "beta must lie in [0, 1]" in capsys.readouterr().err
    assert main(["--teacher", teacher, "--out", str(tmp_path / "b"), "--net-arch", "64", "0"]) == 2
    assert "net_arch must be one or more positive layer widths" in capsys.readouterr().err
    plain = PPO("MlpPolicy", FluidRollVecEnv(2, ENV, seed=0), n_steps=8, batch_size=16)
    plain.save(str(tmp_path / "plain.zip"))
    assert main(["--teacher", str(tmp_path / "plain.zip"), "--out", str(tmp_path / "c")]) == 2
    assert "not TeacherMlpPolicy" in capsys.readouterr().err


def test_a_distilled_student_ships_with_its_teacher_and_distillation(tmp_path, monkeypatch):
    """agents/export_agent.py ships a student's run folder: the record names the distill command, the teacher's
    train.py command and step count (found from the folder the distillation ran in, after the folders moved),
    the DAgger steps, and that the student needs the sensors alone (no estimator, no privileged critic)."""
    import shutil
    import sys

    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)  # relative paths, as a user's runs/ folder
    teacher_argv = ["train.py", "--algo", "ppo", "--env", ENV, "-conf", "teacher.yml", "-f", "runs/teacher"]
    with open(os.path.join(HYPERPARAMS, "teacher", "ppo.yml")) as f:
        (work / "teacher.yml").write_text(f.read())
    trained = train(TrainConfig(algo="ppo", env=ENV, conf_file="teacher.yml", n_timesteps=512, n_envs=2, eval_freq=-1,
                                log_folder="runs/teacher", progress=False, verbose=0,
                                hyperparams={"n_steps": 256, "batch_size": 256, "n_epochs": 1}),
                    HYPERPARAMS, argv=teacher_argv)
    teacher_model = os.path.relpath(trained["model_path"], work)
    argv = ["--teacher", teacher_model, "--out", "runs/student", "--n-envs", "2", "--iterations", "2",
            "--steps-per-iteration", "200", "--frame-stack", "3", "--net-arch", "32", "--no-progress"]
    assert main(argv) == 0
    moved = tmp_path / "elsewhere"
    shutil.move(str(work), str(moved))
    monkeypatch.chdir(tmp_path)
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "agents"))
    import export_agent

    name = str(tmp_path / "shipped" / "student")
    assert export_agent.main([str(moved / "runs" / "student"), name, "--episodes", "1", "--baselines",
                              "const:0.27"]) == 0
    record = json.load(open(name + ".json"))
    assert record["command"].startswith("python -m fluidroll_env.train.distill --teacher runs/teacher/")
    assert record["teacher"]["command"] == "python " + " ".join(teacher_argv)
    assert record["teacher"]["policy"] == "TeacherMlpPolicy"
    assert record["teacher"]["num_timesteps"] == trained["num_timesteps"] >= 512
    assert record["distill"]["env_steps"] == 400 and len(record["distill"]["iterations"]) == 2
    assert record["distill"]["settings"]["frame_stack"] == 3 and record["distill"]["settings"]["net_arch"] == [32]
    assert record["num_timesteps"] == record["checkpoint"]["num_timesteps"] == record["run"]["num_timesteps"] == 0
    runtime = record["runtime"]
    assert runtime["frame_stack"] == 3 and not runtime["needs_estimator"] and not runtime["privileged_critic"]
    assert runtime["residual"] is None and runtime["policy"] == "ActorCriticPolicy"
    assert os.path.isfile(name + ".zip")
