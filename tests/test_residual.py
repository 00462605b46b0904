"""Residual policies (docs/prototype.md): a fresh one is its classical controller bit for bit, on every kind of
task; its correction is bounded; bad settings name themselves; train.py trains one and evaluate.py replays it from
the model file alone."""

import os

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

import fluidroll_env  # noqa: F401
from fluidroll_env.control import SB3Agent, make_controller
from fluidroll_env.control.residual import ResidualDriver, combine
from fluidroll_env.envs.sb3 import FluidRollVecEnv
from fluidroll_env.train.hyperparams import HyperparamError
from fluidroll_env.train.training import TrainConfig, train
from fluidroll_env.train.wrappers import resolve_policy, wrap_for_policy

HYPERPARAMS = os.path.join(os.path.dirname(__file__), "..", "agents", "hyperparams")


def _episode(env, controller, seed):
    obs, info = env.reset(seed=seed)
    controller.reset(env)
    actions = []
    for _ in range(200):
        action = controller.act(obs, info)
        actions.append(float(action[0]))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return np.array(actions), info["x"]


def _fresh(tmp_path, env_id, policy, base):
    kwargs = {"residual": base, "residual_scale": 0.3}
    cls, needs = resolve_policy(policy, "ppo", kwargs, "test")
    venv = wrap_for_policy(FluidRollVecEnv(2, env_id, seed=0), needs, 0)
    model = PPO(cls, venv, n_steps=8, batch_size=16, seed=0, policy_kwargs=dict(net_arch=[16], **kwargs))
    path = str(tmp_path / f"{policy}-{base}.zip")
    model.save(path)
    return path


@pytest.mark.parametrize("env_id,policy,base", [
    ("FluidRollPrototype-v0", "ResidualMlpPolicy", "pd-raw"),
    ("FluidRollPrototype-v0", "AsymmetricResidualMlpPolicy", "pd"),  # pd on the particle filter's estimate
    ("FluidRoll-v0", "ResidualMlpPolicy", "pd"),                    # pd on the state
    ("FluidRollGoal-v0", "AsymmetricResidualMlpPolicy", "pd"),
])
def test_a_fresh_residual_agent_is_its_classical_controller_exactly(tmp_path, env_id, policy, base):
    agent = SB3Agent(_fresh(tmp_path, env_id, policy, base))  # the model file alone names the controller
    env = gym.make(env_id)
    ours, x = _episode(env, agent, seed=3)
    theirs, x_ref = _episode(env, make_controller(base), seed=3)
    assert np.array_equal(ours, theirs) and x == x_ref
    details = agent.details()
    assert details["residual"] == base and details["residual_scale"] == 0.3
    assert details["needs_estimator"] == (base == "pd" and env_id == "FluidRollPrototype-v0")


def test_the_correction_is_bounded_and_clipped():
    assert combine(0.2, [1.0], 0.3)[0] == np.float32(0.5)
    assert combine(0.2, [-7.0], 0.3)[0] == np.float32(0.2 - 0.3)  # the action is clipped to [-1, 1] first
    assert combine(0.9, [1.0], 0.3)[0] == 1.0 and combine(-0.9, [-1.0], 0.3)[0] == -1.0
    rng = np.random.default_rng(0)
    for base, a in zip(rng.uniform(-1, 1, 200), rng.normal(0, 3, 200)):
        u = float(combine(base, [a], 0.25)[0])
        assert -1 <= u <= 1 and abs(u - base) <= 0.25 + 1e-6


def test_the_estimator_predicts_with_the_command_actually_sent():
    """With a correction, pd's particle filter must be fed the corrected command: its estimate then differs
    from that of a filter fed pd's own command."""
    env = gym.make("FluidRollPrototype-v0")
    driver, reference = ResidualDriver("pd", 0.3), make_controller("pd")
    obs, info = env.reset(seed=1)
    driver.reset(env)
    reference.reset(env)
    for _ in range(10):
        driver.base(obs, info)
        reference.act(obs, info)
        action = driver.issue([-1.0])  # pd asks for full voltage here: only a correction down changes it
        obs, *_, info = env.step(action)
    assert driver.controller.filter.estimate()[2] != reference.filter.estimate()[2]


@pytest.mark.parametrize("residual,scale,match", [
    ("const:0.2", 0.3, "residual must be"), ("pd-raw", 0.0, "residual_scale"),
    ("pd-raw", float("nan"), "residual_scale"),
    (3, 0.3, "residual must")])
def test_bad_residual_settings_name_themselves(residual, scale, match):
    with pytest.raises(HyperparamError, match=match):
        resolve_policy("ResidualMlpPolicy", "ppo", {"residual": residual, "residual_scale": scale}, "file [env]")
    with pytest.raises(HyperparamError, match="policy_kwargs residual needs"):
        resolve_policy("MlpPolicy", "ppo", {"residual": "pd"}, "file [env]")
    with pytest.raises(HyperparamError, match="is for ppo_lstm, not ppo"):
        resolve_policy("AsymmetricMlpLstmPolicy", "ppo", {}, "file [env]")


@pytest.mark.parametrize("variant", ["residual-raw", "asymmetric"])
def test_train_py_trains_and_evaluate_replays_the_prototype_variants(tmp_path, variant):
    config = TrainConfig(algo="ppo", env="FluidRollPrototype-v0", n_timesteps=1024, n_envs=2, eval_freq=512,
                         eval_episodes=1, log_folder=str(tmp_path), progress=False, verbose=0,
                         conf_file=os.path.join(HYPERPARAMS, variant, "ppo.yml"),
                         hyperparams={"n_steps": 256, "batch_size": 256, "n_epochs": 1})
    result = train(config, HYPERPARAMS)
    agent = make_controller(result["run_dir"])  # evaluate.py's spec: the run folder
    env = gym.make("FluidRollPrototype-v0")
    actions, x = _episode(env, agent, seed=0)
    assert len(actions) == 200 and np.isfinite(x) and np.all(np.abs(actions) <= 1)
    details = agent.details()
    assert details["privileged_critic"] is True and details["frame_stack"] in (2, 4)
    assert details["residual"] == ("pd-raw" if variant == "residual-raw" else None)
