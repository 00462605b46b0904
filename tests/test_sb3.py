"""The Stable-Baselines3 adapter: the same episodes as SB3's DummyVecEnv over gym.make, terminal observations
at the time limit and on termination, the VecEnv attribute API, and PPO and SAC training on it."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import fluidroll_env  # noqa: F401  (registers the FluidRoll ids)
from fluidroll_env import FluidRollParams
from fluidroll_env.control import PDController
from fluidroll_env.envs.sb3 import FluidRollVecEnv, make_sb3_env
from fluidroll_env.envs.tasks import GoalTask

VECTOR_ENTRY_POINT = "fluidroll_env.envs.vector:FluidRollVectorEnv"
ENV_IDS = sorted(k for k, spec in gym.registry.items() if spec.vector_entry_point == VECTOR_ENTRY_POINT)
SHORT_GOAL = {"task": GoalTask(goal_range=(0.2, 0.3))}
SMALL_NET = {"net_arch": [32, 32]}


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Small networks on a shared machine: one torch thread is fastest."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


def terminates(env_id: str) -> bool:
    return gym.spec(env_id).kwargs.get("task") == "goal"


def actions_for(env_id: str, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random actions; on the goal task the pd controller's plus noise, so that episodes terminate."""
    n = obs.shape[0]
    if not terminates(env_id):
        return rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    pd = PDController()
    pd.attach(GoalTask(), FluidRollParams().body_radius)
    return np.clip(pd.torques(obs) / 0.4e-3 + rng.normal(0, 0.05, n), -1, 1).reshape(n, 1).astype(np.float32)


def monitor_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught if "Monitor" in str(w.message) or "same type" in str(w.message)]


def test_ppo_trains_and_evaluate_policy_reports_the_single_env_returns(policy_returns):
    """PPO learns 3072 steps on make_sb3_env; evaluate_policy needs no Monitor and gives gym.make's returns."""
    venv = make_sb3_env("FluidRoll-v0", num_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=2, seed=0, device="cpu",
                policy_kwargs=SMALL_NET)
    model.learn(3072)
    assert model.num_timesteps == 3072
    assert len(model.ep_info_buffer) >= 4 and all(ep["l"] == 200 for ep in model.ep_info_buffer)
    assert all(math.isfinite(ep["r"]) for ep in model.ep_info_buffer)
    eval_env = make_sb3_env("FluidRoll-v0", num_envs=2, seed=50)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        returns, lengths = evaluate_policy(model, eval_env, n_eval_episodes=4, deterministic=True,
                                           return_episode_rewards=True)
    assert monitor_warnings(caught) == []
    assert lengths == [200] * 4
    # Sub-env i plays its first episode from seed 50 + i, then the next one from its generator.
    expected = policy_returns(model, [50, 51], episodes_per_seed=2)
    assert sorted(returns) == pytest.approx(sorted(expected), abs=1e-4)
    venv.close()
    eval_env.close()


def test_terminal_observation_at_the_200_step_limit():
    """Step 200 returns the reset obs; its info has terminal_observation, TimeLimit.truncated and the diagnostics."""
    num_envs = 2
    venv = make_sb3_env("FluidRoll-v0", num_envs=num_envs, seed=3)
    singles = [gym.make("FluidRoll-v0") for _ in range(num_envs)]
    obs = venv.reset()
    for i, env in enumerate(singles):
        assert obs[i].tobytes() == env.reset(seed=3 + i)[0].tobytes()
    rng = np.random.default_rng(0)
    returns = np.zeros(num_envs)
    for t in range(1, 201):
        actions = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(actions)
        expected = [env.step(actions[i]) for i, env in enumerate(singles)]
        returns += [e[1] for e in expected]
        assert rewards.dtype == np.float32 and rewards.tolist() == [np.float32(e[1]) for e in expected]
        if t < 200:
            assert not dones.any()
            assert [e[3] for e in expected] == [False] * num_envs
            for i in range(num_envs):
                assert obs[i].tobytes() == expected[i][0].tobytes()
                assert infos[i]["TimeLimit.truncated"] is False and "terminal_observation" not in infos[i]
            continue
        assert dones.tolist() == [True] * num_envs
        for i, env in enumerate(singles):
            last_obs, _, terminated, truncated, last_info = expected[i]
            assert truncated and not terminated
            info = infos[i]
            assert info["TimeLimit.truncated"] is True
            assert info["terminal_observation"].tobytes() == last_obs.tobytes()
            assert obs[i].tobytes() == env.reset()[0].tobytes()
            assert not np.array_equal(obs[i], last_obs)
            for key in ("x", "theta", "circulations", "time", "rod_position", "upper_hemisphere"):
                assert info[key] == last_info[key], key
            assert info["time"] == pytest.approx(4.0)
            assert info["episode"]["l"] == 200 and info["episode"]["r"] == pytest.approx(returns[i], abs=1e-5)
    venv.close()


def dummy_vec_env(env_id: str, num_envs: int, **kwargs) -> DummyVecEnv:
    return DummyVecEnv([lambda: gym.make(env_id, **kwargs) for _ in range(num_envs)])


def assert_info_equal(got: dict, want: dict, where: str):
    assert sorted(got) == sorted(want), where
    for key, value in want.items():
        if key == "terminal_observation":
            assert got[key].dtype == value.dtype and got[key].tobytes() == value.tobytes(), where
        else:
            assert got[key] == value, f"{where}: {key}"
            assert type(got[key]) is type(value), f"{where}: {key} {type(got[key])} != {type(value)}"


@pytest.mark.parametrize("step_infos", [False, True], ids=["final-infos", "step-infos"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_adapter_equals_dummy_vec_env(env_id, step_infos):
    """Step by step the adapter equals DummyVecEnv over gym.make seeded alike: obs, rewards, dones and infos."""
    num_envs = 3
    kwargs = SHORT_GOAL if terminates(env_id) else {}
    horizon = gym.spec(env_id).max_episode_steps
    steps = 2 * horizon + 50 if horizon <= 200 else horizon + 50
    venv = make_sb3_env(env_id, num_envs=num_envs, seed=11, monitor=False, step_infos=step_infos, **kwargs)
    oracle = dummy_vec_env(env_id, num_envs, **kwargs)
    oracle.seed(11)
    obs, want_obs = venv.reset(), oracle.reset()
    assert obs.dtype == want_obs.dtype and obs.tobytes() == want_obs.tobytes()
    for i in range(num_envs):
        assert_info_equal(venv.reset_infos[i], oracle.reset_infos[i], f"reset info {i}")
    rng = np.random.default_rng(4)
    truncations = terminations = 0
    for t in range(steps):
        actions = actions_for(env_id, obs, rng)
        obs, rewards, dones, infos = venv.step(actions)
        want_obs, want_rewards, want_dones, want_infos = oracle.step(actions)
        assert obs.tobytes() == want_obs.tobytes(), t
        assert rewards.dtype == want_rewards.dtype and rewards.tobytes() == want_rewards.tobytes(), t
        assert dones.dtype == want_dones.dtype and dones.tolist() == want_dones.tolist(), t
        for i in range(num_envs):
            if step_infos or dones[i]:
                assert_info_equal(infos[i], want_infos[i], f"step {t} env {i}")
            else:
                assert infos[i] == {"TimeLimit.truncated": False}
            if dones[i]:
                truncations += infos[i]["TimeLimit.truncated"]
                terminations += not infos[i]["TimeLimit.truncated"]
    if terminates(env_id):
        assert terminations >= 1
    else:
        assert terminations == 0 and truncations >= num_envs
    venv.close()
    oracle.close()


def test_reset_infos_follow_autoresets_as_dummy_vec_env():
    """After an autoreset, reset_infos hold the new episode's reset info, as DummyVecEnv's do."""
    num_envs = 2
    venv = make_sb3_env("FluidRoll-v0", num_envs=num_envs, seed=0, monitor=False)
    oracle = dummy_vec_env("FluidRoll-v0", num_envs)
    oracle.seed(0)
    venv.reset()
    oracle.reset()
    action = np.full((num_envs, 1), 0.5, np.float32)
    for _ in range(200):
        _, _, dones, _ = venv.step(action)
        oracle.step(action)
    assert dones.all()
    for i in range(num_envs):
        assert oracle.reset_infos[i]["time"] == 0.0
        assert_info_equal(venv.reset_infos[i], oracle.reset_infos[i], f"reset info {i}")


def test_vecnormalize_and_eval_callback_accept_the_adapter(tmp_path):
    """A short PPO run through VecNormalize with an EvalCallback: evaluations are written, no wrapper warnings."""
    venv = VecNormalize(make_sb3_env("FluidRoll-v0", num_envs=4, seed=0))
    eval_env = VecNormalize(make_sb3_env("FluidRoll-v0", num_envs=2, seed=100), training=False, norm_reward=False)
    callback = EvalCallback(eval_env, eval_freq=128, n_eval_episodes=2, log_path=str(tmp_path),
                            best_model_save_path=str(tmp_path), deterministic=True, verbose=0)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=128, n_epochs=1, seed=0, device="cpu",
                policy_kwargs=SMALL_NET)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.learn(1024, callback=callback)
    assert monitor_warnings(caught) == []
    data = np.load(tmp_path / "evaluations.npz")
    assert data["timesteps"].tolist() == [512, 1024]
    assert data["results"].shape == (2, 2) and np.isfinite(data["results"]).all()
    assert (data["ep_lengths"] == 200).all()
    assert (tmp_path / "best_model.zip").is_file()
    # The statistics count the reset and every step's observations; the last evaluation synced them.
    assert venv.obs_rms.count == pytest.approx(4 + 1024)
    assert venv.obs_rms.mean.shape == (7,) and np.isfinite(venv.obs_rms.var).all()
    assert np.array_equal(eval_env.obs_rms.mean, venv.obs_rms.mean)
    assert eval_env.obs_rms.count == venv.obs_rms.count
    venv.close()
    eval_env.close()


def test_get_attr_env_method_and_env_is_wrapped_answer_like_dummy_vec_env():
    """get_attr, env_method("get_wrapper_attr") and env_is_wrapped give what DummyVecEnv over gym.make gives."""
    num_envs = 3
    venv = make_sb3_env("FluidRollRandom-v0", num_envs=num_envs, seed=6)
    oracle = dummy_vec_env("FluidRollRandom-v0", num_envs)
    oracle.seed(6)
    venv.reset()
    oracle.reset()
    for name in ("render_mode", "dt", "max_torque", "params"):
        got = venv.get_attr(name)
        assert got == oracle.get_attr(name), name
        assert got == venv.env_method("get_wrapper_attr", name) == oracle.env_method("get_wrapper_attr", name)
    for mine, theirs in zip(venv.get_attr("np_random"), oracle.get_attr("np_random")):
        assert mine.bit_generator.state == theirs.bit_generator.state
    for state, env in zip(venv.get_attr("state"), oracle.envs):
        assert state.tobytes() == env.unwrapped.state.tobytes()
    params = venv.get_attr("params")
    assert len({p.core_mass for p in params}) == num_envs  # each sub-env drew its own physics
    assert venv.get_attr("params", indices=[2]) == [params[2]]
    assert venv.get_attr("params", indices=1) == [params[1]]
    assert venv.get_attr("dt") == [0.02] * num_envs and venv.get_attr("render_mode") == [None] * num_envs
    assert venv.env_is_wrapped(Monitor) == oracle.env_is_wrapped(Monitor) == [False] * num_envs
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit, indices=[0]) == [False]
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    with pytest.raises(AttributeError):
        venv.env_method("no_such_method")
    rendered = make_sb3_env("FluidRoll-v0", num_envs=2, seed=0, render_mode="rgb_array")
    rendered.reset()
    assert rendered.get_attr("render_mode") == ["rgb_array"] * 2
    frames = rendered.get_images()
    assert len(frames) == 2 and all(f.dtype == np.uint8 and f.ndim == 3 for f in frames)
    single = gym.make("FluidRoll-v0", render_mode="rgb_array")
    single.reset(seed=1)
    assert np.array_equal(frames[1], single.render())
    venv.close()
    oracle.close()
    rendered.close()


def test_set_attr_changes_every_sub_env_and_rejects_the_rest():
    """set_attr("max_torque") acts like gym.make(max_torque=...); unknown names and partial indices raise."""
    num_envs = 2
    venv = make_sb3_env("FluidRoll-v0", num_envs=num_envs, seed=0, monitor=False)
    venv.set_attr("max_torque", 2e-4)
    assert venv.get_attr("max_torque") == [2e-4] * num_envs
    obs = venv.reset()
    singles = [gym.make("FluidRoll-v0", max_torque=2e-4) for _ in range(num_envs)]
    for i, env in enumerate(singles):
        env.reset(seed=i)
    action = np.ones((num_envs, 1), np.float32)
    for _ in range(30):
        obs, rewards, _, _ = venv.step(action)
        expected = [env.step(action[i]) for i, env in enumerate(singles)]
        assert obs.tobytes() == np.stack([e[0] for e in expected]).tobytes()
    with pytest.raises(AttributeError):
        venv.set_attr("params", None)
    with pytest.raises(AttributeError):
        venv.set_attr("no_such_attribute", 1.0)
    with pytest.raises(ValueError):
        venv.set_attr("max_torque", 1e-4, indices=[0])
    assert venv.get_attr("max_torque") == [2e-4] * num_envs
    venv.close()


def test_set_attr_rejects_values_the_constructor_rejects():
    """set_attr refuses (ValueError) the values gym.make refuses, and keeps the old value."""
    bad = [("max_torque", float("nan")), ("max_torque", -4e-4), ("max_torque", 0.0), ("ctrl_cost_weight", -1.0),
           ("reset_noise_scale", float("inf"))]
    venv = make_sb3_env("FluidRoll-v0", num_envs=2, seed=0)
    accepted = []
    for name, value in bad:
        with pytest.raises(ValueError):
            gym.make("FluidRoll-v0", **{name: value})
        before = venv.get_attr(name)
        try:
            venv.set_attr(name, value)
        except ValueError:
            assert venv.get_attr(name) == before
        else:
            accepted.append((name, value))
            venv.set_attr(name, before[0])
    assert accepted == []
    venv.close()


def test_sac_trains_with_terminal_observations_in_its_replay_buffer():
    """SAC learns a few hundred steps; its buffer holds the terminal observation and a timeout at step 200."""
    num_envs = 2
    venv = make_sb3_env("FluidRoll-v0", num_envs=num_envs, seed=0)
    model = SAC("MlpPolicy", venv, learning_starts=100, batch_size=64, buffer_size=1000, train_freq=1,
                gradient_steps=1, seed=0, device="cpu", policy_kwargs=SMALL_NET)
    model.learn(440)
    assert model.num_timesteps == 440
    buffer = model.replay_buffer
    assert buffer.pos == 220
    assert buffer.dones[199].all() and buffer.timeouts[199].all()
    assert not buffer.dones[:199].any() and not buffer.timeouts[:199].any()
    # Within an episode next_obs is the following obs; at the limit it is the terminal one, not the reset one.
    assert np.array_equal(buffer.next_observations[:199], buffer.observations[1:200])
    assert not np.array_equal(buffer.next_observations[199], buffer.observations[200])
    reset = buffer.observations[200]
    assert (reset[:, 4] == 0).all() and (reset[:, 6] == 1).all() and (reset[:, 1] > 0.99).all()
    # Replaying the stored actions on gym.make reproduces the stored transitions.
    for i in range(num_envs):
        env = gym.make("FluidRoll-v0")
        obs, _ = env.reset(seed=i)
        assert obs.tobytes() == buffer.observations[0, i].tobytes()
        for t in range(200):
            obs, reward, _, truncated, _ = env.step(buffer.actions[t, i])
            assert obs.tobytes() == buffer.next_observations[t, i].tobytes()
            assert buffer.rewards[t, i] == np.float32(reward)
        assert truncated
    actor_params = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(20, reset_num_timesteps=False)
    assert any(not torch.equal(a, b) for a, b in zip(actor_params, model.actor.parameters()))
    venv.close()


def test_seed_gives_sub_env_i_seed_plus_i():
    """seed(s) makes the next reset that of gym.make reset with s + i; later resets go on from each generator."""
    num_envs = 3
    venv = FluidRollVecEnv(num_envs, env_id="FluidRollRandom-v0")
    assert venv.seed(20) == [20, 21, 22]
    obs = venv.reset()
    singles = [gym.make("FluidRollRandom-v0") for _ in range(num_envs)]
    for i, env in enumerate(singles):
        assert obs[i].tobytes() == env.reset(seed=20 + i)[0].tobytes()
        assert venv.get_attr("params", indices=[i]) == [env.unwrapped.params]
    again = venv.reset()
    assert not np.array_equal(again, obs)
    for i, env in enumerate(singles):
        assert again[i].tobytes() == env.reset()[0].tobytes()
    assert venv.seed(20) == [20, 21, 22]
    assert venv.reset().tobytes() == obs.tobytes()
    assert make_sb3_env("FluidRollRandom-v0", num_envs=num_envs, seed=20).reset().tobytes() == obs.tobytes()
    seeds = venv.seed()
    assert len(seeds) == num_envs and seeds == list(range(seeds[0], seeds[0] + num_envs))
    first = venv.reset()
    venv.seed(seeds[0])
    assert venv.reset().tobytes() == first.tobytes()
    assert isinstance(make_sb3_env("FluidRoll-v0", num_envs=1), VecMonitor)
    venv.close()


def test_set_options_reach_every_sub_env_as_in_dummy_vec_env():
    """set_options({"state": ...}) makes the next reset that exact start in every sub-env, and only the next."""
    num_envs = 2
    venv = make_sb3_env("FluidRoll-v0", num_envs=num_envs, seed=0)
    oracle = dummy_vec_env("FluidRoll-v0", num_envs)
    oracle.seed(0)
    options = {"state": {"gamma": 0.5, "theta_dot": -1.0}}
    venv.set_options(options)
    oracle.set_options(options)
    obs = venv.reset()
    assert obs.tobytes() == oracle.reset().tobytes()
    assert obs.tobytes() == np.stack([gym.make("FluidRoll-v0").reset(options=options)[0]] * num_envs).tobytes()
    again = venv.reset()
    assert again.tobytes() == oracle.reset().tobytes() and not np.array_equal(again, obs)
    venv.close()
