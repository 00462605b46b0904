"""The shipped agents load as plain SB3 models and act on the raw observations of gym.make."""

import json
import os
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env.control import ConstantTorque, make_controller
from fluidroll_env.control.rollout import run_episode
from fluidroll_env.studies.evaluation import metrics_for

PRETRAINED = os.path.join(os.path.dirname(__file__), "..", "agents", "pretrained")
AGENTS = sorted(name[:-4] for name in os.listdir(PRETRAINED) if name.endswith(".zip"))


def record_of(name: str) -> dict:
    with open(os.path.join(PRETRAINED, name + ".json")) as f:
        return json.load(f)


def test_every_shipped_agent_has_its_record():
    """Each .zip has a JSON with the train.py command (a distilled student: the distill command and its teacher's
    train.py command), the env, the checkpoint it is, and its evaluation on the test episodes 0-19; the
    checkpoint's step count is the model file's own."""
    assert {"ppo-FluidRoll-v0", "sac-FluidRoll-v0", "ppo-FluidRollSpeed-v0", "ppo-FluidRollGoal-v0"} <= set(AGENTS)
    for name in AGENTS:
        record = record_of(name)
        if "distill" in record:  # learned from a teacher's labels: its model counts no PPO steps of its own
            assert record["command"].startswith("python -m fluidroll_env.train.distill --teacher ")
            assert record["teacher"]["command"].startswith("python train.py")
            assert record["teacher"]["policy"] == "TeacherMlpPolicy" and record["teacher"]["num_timesteps"] > 0
            assert record["distill"]["env_steps"] > 0 and record["num_timesteps"] == 0
        else:
            assert record["command"].startswith("python train.py")
        assert record["env_id"] in gym.registry
        assert record["evaluation"]["episodes"] == 20 and record["evaluation"]["seeds"] == list(range(20))
        with zipfile.ZipFile(os.path.join(PRETRAINED, name + ".zip")) as archive:
            steps = json.loads(archive.read("data"))["num_timesteps"]
        checkpoint = record["checkpoint"]
        assert checkpoint["num_timesteps"] == record["num_timesteps"] == steps, name
        assert checkpoint["kind"] in ("final", "best")
        if checkpoint["kind"] == "best":  # chosen on model-selection episodes, never on test ones
            assert checkpoint["selected_on"]["seeds"] and min(checkpoint["selected_on"]["seeds"]) >= 100
        else:
            assert steps == record["run"]["num_timesteps"]


@pytest.mark.parametrize("name", AGENTS)
def test_shipped_agent_replays_its_record(name):
    """The first three test episodes, replayed, give the JSON's values to the printed digits (4 decimals), and
    the JSON's means are those of its episodes."""
    record = record_of(name)
    evaluation = record["evaluation"]
    env = gym.make(record["env_id"], **record["env_kwargs"])
    agent = make_controller(os.path.join(PRETRAINED, name + ".zip"))
    recorded = evaluation["episode_values"]
    metrics = {m.key: m for m in metrics_for(env)}
    for j, seed in enumerate(evaluation["seeds"][:3]):
        replay = run_episode(env, agent, seed=seed)
        for key, values in recorded.items():
            got = metrics[key].compute(replay)
            assert abs(got - values[j]) < 5e-5, f"{name}, episode {seed}, {key}: {got} against {values[j]}"
    for metric, values in recorded.items():
        assert evaluation["summary"][metric]["mean"] == pytest.approx(np.mean(values), abs=1e-12)
    env.close()


@pytest.mark.parametrize("name", AGENTS)
def test_shipped_agent_loads_and_acts_on_the_envs_observations(name):
    """PPO.load / SAC.load / RecurrentPPO.load restores the agent; on gym.make's observations (stacked as it
    was trained, if it was) its actions are valid; a recurrent agent carries its LSTM state."""
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO, SAC

    with open(os.path.join(PRETRAINED, name + ".json")) as f:
        record = json.load(f)
    cls = {"ppo": PPO, "sac": SAC, "ppo_lstm": RecurrentPPO}[record["algo"]]
    model = cls.load(os.path.join(PRETRAINED, name + ".zip"), device="cpu")
    env = gym.make(record["env_id"], **record["env_kwargs"])
    runtime = record.get("runtime") or {}
    if runtime.get("privileged_critic") or runtime.get("residual"):
        _check_runtime_needs(name, record, env)
        return
    n_stack, rest = divmod(model.observation_space.shape[0], env.observation_space.shape[0])
    assert rest == 0 and n_stack >= 1
    obs, _ = env.reset(seed=0)
    history = [obs] * n_stack  # VecFrameStack starts from zeros; any valid stack tests the shapes here
    state, start = None, np.array([True])
    for _ in range(20):
        stacked = np.concatenate(history[-n_stack:])
        assert model.observation_space.shape == stacked.shape
        action, state = model.predict(stacked, state=state, episode_start=start, deterministic=True)
        start = np.array([False])
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)
        history.append(obs)
    if record["algo"] == "ppo_lstm":
        assert state is not None


@pytest.mark.parametrize("name", ["ppo-FluidRoll-v0", "sac-FluidRoll-v0"])
def test_shipped_distance_agents_roll_farther_than_the_best_constant_torque(name):
    """On two benchmark episodes each distance agent rolls over 1.2 times as far as 0.2455 mN·m."""
    env = gym.make("FluidRoll-v0")
    agent = make_controller(os.path.join(PRETRAINED, name + ".zip"))
    for seed in (0, 1):
        ours = run_episode(env, agent, seed=seed).episode_return
        constant = run_episode(env, ConstantTorque(0.2455), seed=seed).episode_return
        assert ours > 1.2 * constant > 0
        assert np.isfinite(ours)


def _check_runtime_needs(name: str, record: dict, env) -> None:
    """An agent trained with a privileged critic or as a residual policy: what its JSON says it needs at run time
    is what evaluate.py's agent reads from the model file alone, and it acts validly on gym.make's observations."""
    agent = make_controller(os.path.join(PRETRAINED, name + ".zip"))
    obs, info = env.reset(seed=0)
    agent.reset(env)
    details = agent.details()
    runtime = record["runtime"]
    for key in ("privileged_critic", "residual", "residual_scale", "needs_estimator", "frame_stack"):
        assert details[key] == runtime[key], f"{name}: {key}"
    for _ in range(20):
        action = agent.act(obs, info)
        assert env.action_space.contains(action)
        obs, *_, info = env.step(action)


def test_prototype_agents_say_what_they_need_at_run_time():
    """Every shipped prototype agent's JSON names its run-time needs, and a residual policy on pd names the
    particle filter."""
    for name in (n for n in AGENTS if "Prototype" in n):
        record = record_of(name)
        if "runtime" not in record:  # agents shipped before the record had one: plain policies
            continue
        runtime = record["runtime"]
        assert runtime["needs_estimator"] == (runtime["residual"] is not None
                                              and runtime["residual"].partition(":")[0] in ("pd", "pd-estimator"))
