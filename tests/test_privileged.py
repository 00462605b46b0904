"""The privileged observation (docs/prototype.md): only an explicit wrapper adds it, its values are the true ones,
and no actor of an asymmetric policy ever receives a privileged value."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO

import fluidroll_env  # noqa: F401
from fluidroll_env.control import SB3Agent
from fluidroll_env.control.policies import AsymmetricActorCriticPolicy, AsymmetricResidualPolicy
from fluidroll_env.control.recurrent_policies import AsymmetricLstmPolicy
from fluidroll_env.envs.privileged import ACTOR, CRITIC, PrivilegedObservation, PrivilegedVecEnv, privileged_names
from fluidroll_env.envs.sb3 import FluidRollVecEnv, make_sb3_env
from fluidroll_env.train.wrappers import resolve_policy, wrap_for_policy

ENV = "FluidRollPrototype-v0"


def test_the_env_alone_never_observes_privileged_values():
    """Without the wrapper the observation is the 9 sensor entries; with it the actor part is that observation,
    bit for bit, on the same seeded episode and commands."""
    bare, wrapped = gym.make(ENV), PrivilegedObservation(gym.make(ENV))
    assert isinstance(bare.observation_space, gym.spaces.Box) and bare.observation_space.shape == (9,)
    a, _ = bare.reset(seed=4)
    b, _ = wrapped.reset(seed=4)
    assert set(b) == {ACTOR, CRITIC} and np.array_equal(a, b[ACTOR])
    rng = np.random.default_rng(0)
    for _ in range(30):
        u = rng.uniform(-1, 1, 1).astype(np.float32)
        a, *_ = bare.step(u)
        b, *_ = wrapped.step(u)
        assert np.array_equal(a, b[ACTOR])


def test_the_privileged_vector_holds_the_true_state_physics_and_commands():
    env = PrivilegedObservation(gym.make(ENV))
    names = privileged_names(env.unwrapped.core)
    obs, info = env.reset(seed=2)
    for u in (0.7, -0.3, 0.2):
        obs, _, _, _, info = env.step(np.array([u], dtype=np.float32))
    c = dict(zip(names, obs[CRITIC].astype(np.float64)))
    phi = info["theta"] + info["gamma"]
    assert c["sin_phi"] == pytest.approx(math.sin(phi), abs=1e-6)
    assert c["cos_phi"] == pytest.approx(math.cos(phi), abs=1e-6)
    assert c["theta_dot"] == pytest.approx(info["theta_dot"] / 10, abs=1e-6)
    assert c["time"] == pytest.approx(3 * 0.02 / 4.0, abs=1e-7)  # three 20 ms steps of a 4 s episode
    assert [c["command_1"], c["command_2"], c["command_3"]] == pytest.approx([0.2, -0.3, 0.7], abs=1e-7)
    # each drawn value, mapped to [-1, 1] over the prototype's ranges (±10 % physics; latency 15-35 ms)
    assert c["action_delay"] == pytest.approx((info["randomized"]["action_delay"] - 0.025) / 0.01, abs=1e-5)
    assert c["core_mass"] == pytest.approx((info["randomized"]["core_mass"] / 0.25 - 1) / 0.1, abs=1e-4)
    assert all(-1 <= c[k] <= 1 for k in info["randomized"])


def test_the_vector_wrapper_gives_terminal_observations_both_parts():
    venv = PrivilegedVecEnv(make_sb3_env(ENV, num_envs=2, seed=7, monitor=False))
    plain = make_sb3_env(ENV, num_envs=2, seed=7, monitor=False)
    obs, ref = venv.reset(), plain.reset()
    assert np.array_equal(obs[ACTOR], ref)
    time = privileged_names(venv.layout.core).index("time")
    assert np.all(obs[CRITIC][:, time] == 0)
    for _ in range(200):
        venv.step_async(np.full((2, 1), 0.5, np.float32))
        plain.step_async(np.full((2, 1), 0.5, np.float32))
        (obs, _, dones, infos), (ref, _, _, ref_infos) = venv.step_wait(), plain.step_wait()
        assert np.array_equal(obs[ACTOR], ref)
    assert dones.all()  # the 4 s episode ends at step 200
    for info, ref_info in zip(infos, ref_infos):
        terminal = info["terminal_observation"]
        assert np.array_equal(terminal[ACTOR], ref_info["terminal_observation"])
        assert terminal[CRITIC][time] == pytest.approx(1.0)  # the final state, not the next episode's start
    assert np.all(obs[CRITIC][:, time] == 0)
    with pytest.raises(ValueError, match="FluidRollVecEnv"):
        PrivilegedVecEnv(make_sb3_env(ENV, num_envs=1, monitor=True))


def _model(kind: str):
    if kind == "lstm":
        venv = PrivilegedVecEnv(FluidRollVecEnv(2, ENV, seed=0))
        return RecurrentPPO(AsymmetricLstmPolicy, venv, n_steps=8, batch_size=16, seed=0,
                            policy_kwargs=dict(lstm_hidden_size=16, net_arch=dict(pi=[16], vf=[16])))
    policy = {"mlp": "AsymmetricMlpPolicy", "residual": "AsymmetricResidualMlpPolicy"}[kind]
    kwargs = {"residual": "pd-raw", "residual_scale": 0.3} if kind == "residual" else {}
    cls, needs = resolve_policy(policy, "ppo", kwargs, "test")
    venv = wrap_for_policy(FluidRollVecEnv(2, ENV, seed=0), needs, 0)
    model = PPO(cls, venv, n_steps=8, batch_size=16, seed=0, policy_kwargs=dict(net_arch=[16, 16], **kwargs))
    if kind == "residual":  # a trained correction, not the zero one it starts with
        th.nn.init.normal_(model.policy.action_net.weight)
    return model


@pytest.mark.parametrize("kind", ["mlp", "lstm", "residual"])
def test_no_actor_receives_a_privileged_value(kind):
    """Perturb the critic part: the actions are bit for bit the same and the value changes; no tensor entering
    or leaving a module of the actor holds the critic's marker value; the action's gradient through it is zero."""
    model = _model(kind)
    policy = model.policy
    assert isinstance(policy, (AsymmetricActorCriticPolicy, AsymmetricLstmPolicy, AsymmetricResidualPolicy))
    space = model.observation_space
    rng = np.random.default_rng(1)
    actor = rng.uniform(-1, 1, (3, *space[ACTOR].shape)).astype(np.float32)
    marker = np.float32(1234.5)
    recurrent = kind == "lstm"
    state = None if not recurrent else (np.zeros((1, 3, 16), np.float32),) * 2
    starts = np.ones(3, dtype=bool)

    def act(critic):
        kwargs = {"state": state, "episode_start": starts} if recurrent else {}
        return model.predict({ACTOR: actor, CRITIC: critic}, deterministic=True, **kwargs)[0]

    zeros = np.zeros((3, *space[CRITIC].shape), np.float32)
    noise = rng.normal(0, 5, zeros.shape).astype(np.float32)
    assert np.array_equal(act(zeros), act(noise)) and np.array_equal(act(zeros), act(np.full_like(zeros, marker)))

    actor_modules = [policy.pi_features_extractor, policy.action_net,
                     *( [policy.lstm_actor] if recurrent else [policy.mlp_extractor.policy_net])]
    seen = []

    def record(module, inputs, output):
        stack = [*inputs, output]
        while stack:
            x = stack.pop()
            if isinstance(x, (tuple, list)):
                stack += list(x)
            elif isinstance(x, th.Tensor):
                seen.append(x.detach())

    hooks = [m.register_forward_hook(record) for m in actor_modules]
    obs = {ACTOR: th.as_tensor(actor), CRITIC: th.full((3, *space[CRITIC].shape), float(marker), requires_grad=True)}
    if recurrent:
        zero = th.zeros(1, 3, 16)
        dist, _ = policy.get_distribution(obs, (zero, zero), th.ones(3))
        values = policy.predict_values(obs, (zero, zero), th.ones(3))
    else:
        dist = policy.get_distribution(obs)
        values = policy.predict_values(obs)
    for h in hooks:
        h.remove()
    assert seen and not any(bool((t == marker).any()) for t in seen)
    mean = dist.distribution.mean.sum()
    grad = th.autograd.grad(mean, obs[CRITIC], allow_unused=True)[0]
    assert grad is None or not grad.any()
    # the critic does read it (so the checks above could fail)
    other = {ACTOR: obs[ACTOR], CRITIC: th.as_tensor(noise)}
    others = policy.predict_values(other, (zero, zero), th.ones(3)) if recurrent else policy.predict_values(other)
    assert not th.equal(values, others)


def test_an_asymmetric_agent_replays_on_the_plain_env(tmp_path):
    """evaluate.py's agent feeds the actor the env's own observation (stacked as in training) and zeros as the
    critic part, so it runs on gym.make's env; its actions do not depend on what it puts there."""
    cls, needs = resolve_policy("AsymmetricMlpPolicy", "ppo", {}, "test")
    from stable_baselines3.common.vec_env import VecFrameStack

    venv = VecFrameStack(wrap_for_policy(FluidRollVecEnv(2, ENV, seed=0), needs, 0), 4)
    model = PPO(cls, venv, n_steps=8, batch_size=16, seed=0, policy_kwargs=dict(net_arch=[16]))
    path = str(tmp_path / "asym.zip")
    model.save(path)
    agent = SB3Agent(path)
    env = gym.make(ENV)
    obs, info = env.reset(seed=0)
    agent.reset(env)
    assert agent.n_stack == 4 and agent.details()["privileged_critic"] is True
    first = agent.act(obs, info)
    stacked = np.zeros(36, np.float32)
    stacked[-9:] = obs
    want, _ = model.predict({ACTOR: stacked, CRITIC: np.full(model.observation_space[CRITIC].shape, 7, np.float32)},
                            deterministic=True)
    assert np.array_equal(first, np.asarray(want, np.float32).reshape(1))
