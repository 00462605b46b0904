"""Exports (ONNX through onnxruntime, C compiled with warnings as errors) act as the original policy does.

The reference is Stable-Baselines3 itself, on its own evaluation wrappers (a residual policy's
classical controller and a privileged critic's observation as training ran them, VecNormalize,
then VecFrameStack; ``model.predict(..., deterministic=True)`` with the LSTM state and
``episode_start``): every observation the original saw in test episodes 0–99 is replayed through
the export, its state zeroed where an episode starts, and the export's actions must agree to 1e-5
with the commands the robot received (for a residual policy: the classical controller's command
with the policy's correction added, as `ResidualVecEnv` sends it).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

import fluidroll_env  # noqa: F401  (registers the ids)
from fluidroll_env.control import CPolicy, OnnxPolicy
from fluidroll_env.deploy.export import ExportError, export_policy, load_policy
from fluidroll_env.envs.sb3 import FluidRollVecEnv, make_sb3_env
from fluidroll_env.train.wrappers import wrap_for_policy

torch.set_num_threads(1)  # small networks: a second thread only contends (27 ms a batch against 2 ms here)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = sorted(glob.glob(os.path.join(ROOT, "agents", "pretrained", "*.zip")))

def _runtime(path: str) -> dict:
    return json.load(open(path[:-4] + ".json")).get("runtime") or {}


RESIDUAL = [p for p in SHIPPED if _runtime(p).get("residual") and _runtime(p).get("needs_estimator")]
"""Shipped residual policies whose classical controller runs the particle filter: the export refuses them."""
PRETRAINED = [p for p in SHIPPED if p not in RESIDUAL]
TOLERANCE = 1e-5


class Tap(FluidRollVecEnv):
    """The bare env, keeping the raw observations it returned and the commands it received, below every wrapper
    (a residual policy's controller, the privileged observation, the normalisation and the frame stack)."""

    def reset(self):
        self.last = super().reset()
        return self.last

    def step_async(self, actions) -> None:
        self.sent = np.array(actions, dtype=np.float64).reshape(self.num_envs)
        super().step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = super().step_wait()
        self.last = obs
        return obs, rewards, dones, infos


def sb3_reference(loaded, episodes: int):
    """Raw observations (T, N, n), the commands the env received (T, N) and the first-episode mask of test
    episodes 0..N−1, the agent driving through SB3's wrappers."""
    agent = loaded.controller
    tap = Tap(episodes, env_id=loaded.env_id, seed=0, **loaded.env_kwargs)
    needs = {"privileged": agent.privileged, "residual": None if agent.residual is None else agent.residual.spec,
             "scale": 0.0 if agent.residual is None else agent.residual.scale}
    wrapped = wrap_for_policy(tap, needs, seed=0)
    if agent.source["normalization"]:
        wrapped = VecNormalize.load(agent.source["normalization"], wrapped)
        wrapped.training = False
        wrapped.norm_reward = False
    if agent.n_stack > 1:
        wrapped = VecFrameStack(wrapped, agent.n_stack)
    obs = wrapped.reset()
    steps = loaded.env.spec.max_episode_steps
    raw, actions, first = [], [], []
    alive = np.ones(episodes, dtype=bool)
    state, starts = None, np.ones(episodes, dtype=bool)
    for _ in range(steps):
        action, state = agent.model.predict(obs, state=state, episode_start=starts, deterministic=True)
        raw.append(np.array(tap.last, dtype=np.float32))
        first.append(alive.copy())
        obs, _, dones, _ = wrapped.step(action)
        actions.append(tap.sent.copy())  # the action itself, or a residual policy's command
        alive &= ~dones
        starts = dones
        if not alive.any():
            break
    wrapped.close()
    return np.array(raw), np.array(actions), np.array(first)


def exported_actions(policy, raw: np.ndarray, first: np.ndarray) -> np.ndarray:
    """The export's actions on each episode's observations, from a zero state (first episodes only)."""
    steps, episodes = first.shape
    out = np.full((steps, episodes), np.nan)
    if isinstance(policy, OnnxPolicy):
        state = np.zeros((episodes, policy.state_size), dtype=np.float32)
        for t in range(steps):
            action, state = policy.run_batch(raw[t], state)
            out[t] = action
    else:
        for i in range(episodes):
            policy.reset_state()
            for t in range(steps):
                if first[t, i]:
                    out[t, i] = policy.step(np.ascontiguousarray(raw[t, i]))
    return np.where(first, out, np.nan)


def check_exports(spec: str, folder, episodes: tuple, env_id: str | None = None, minimum: int = 0) -> dict:
    """Export ``spec`` and compare on the first of ``episodes`` (counts of test episodes) giving ``minimum`` obs."""
    loaded = load_policy(spec, env_id)
    export_policy(loaded, str(folder), ("onnx", "c"))
    for count in episodes:
        raw, reference, first = sb3_reference(loaded, count)
        if first.sum() >= minimum:
            break
    assert first.sum() >= minimum
    deviation = {}
    for name, policy in (("onnx", OnnxPolicy(str(folder / "policy.onnx"))), ("c", CPolicy(str(folder)))):
        got = exported_actions(policy, raw, first)
        deviation[name] = float(np.nanmax(np.abs(got - reference)[first]))
    assert max(deviation.values()) <= TOLERANCE, deviation
    return {"loaded": loaded, "deviation": deviation, "observations": int(first.sum()), "raw": raw,
            "reference": reference, "first": first}


def assert_the_correction_counts(result, folder) -> None:
    """A residual policy's commands are not its classical controller's alone: the export of that controller by
    itself, on the same observations, differs from the original by well over the tolerance."""
    loaded = result["loaded"]
    export_policy(load_policy(loaded.controller.residual.spec, loaded.env_id, loaded.env_kwargs), str(folder), ("c",))
    base = exported_actions(CPolicy(str(folder)), result["raw"], result["first"])
    assert np.nanmax(np.abs(base - result["reference"])[result["first"]]) > 100 * TOLERANCE


@pytest.mark.parametrize("path", PRETRAINED, ids=[os.path.basename(p)[:-4] for p in PRETRAINED])
def test_every_shipped_agent_exports_to_onnx_and_c_that_act_as_it_does(path, tmp_path):
    """≥ 10,000 observations of test episodes 0–49 (or 0–99) per agent; recurrent, frame-stacked and residual
    agents (on pd-raw, with a privileged critic) included."""
    # 50 episodes of 200 steps; where episodes end early (a goal reached), all hundred test episodes
    result = check_exports(path, tmp_path, episodes=(50, 100), minimum=10_000)
    if _runtime(path).get("residual"):
        assert_the_correction_counts(result, tmp_path / "base")
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    with open(path, "rb") as f:
        assert manifest["source"]["sha256"] == hashlib.sha256(f.read()).hexdigest()
    recorded = json.loads(open(path[:-4] + ".json").read())
    assert manifest["env_id"] == recorded["env_id"]
    assert manifest["source"]["residual"] == _runtime(path).get("residual")
    assert manifest["observation"]["size"] == len(manifest["observation"]["entries"])
    assert manifest["control_period_s"] == pytest.approx(0.02)
    if recorded["algo"] == "ppo_lstm":
        assert manifest["state"]["size"] == 2 * 64  # h and c of its 64-unit LSTM
    if "Prototype" in path and recorded["algo"] == "ppo" and not _runtime(path).get("residual"):
        stack = 8 if "student" in os.path.basename(path) else 4  # the student sees 8 sensor observations, PPO 4
        assert manifest["state"]["size"] == stack * 9  # the stacked sensor observations
    if _runtime(path).get("residual") == "pd-raw":
        assert manifest["state"]["size"] == 2 + 2 * (9 + 1)  # pd-raw's Hall angle, two stacked (sensors, command)


@pytest.mark.filterwarnings("ignore:`torch.jit.load` is deprecated:DeprecationWarning")
@pytest.mark.parametrize("kind", ["ppo_lstm", "ppo-residual-raw"])
def test_the_torchscript_export_acts_as_the_recurrent_and_the_residual_agents_do(kind, tmp_path):
    path = next(p for p in PRETRAINED if os.path.basename(p).startswith(kind + "-"))
    loaded = load_policy(path)
    export_policy(loaded, str(tmp_path), ("torchscript",))
    module = torch.jit.load(str(tmp_path / "policy.pt"))
    raw, reference, first = sb3_reference(loaded, 5)
    state = torch.zeros(5, loaded.program.state_size)
    got = []
    with torch.no_grad():
        for t in range(len(raw)):
            action, state = module(torch.as_tensor(raw[t]), state)
            got.append(action[:, 0].numpy())
    assert np.max(np.abs(np.array(got) - reference)[first]) <= TOLERANCE
    assert not (tmp_path / "policy.onnx").exists()


def test_the_c_export_uses_nothing_but_math_h_and_no_heap(tmp_path):
    export_policy(load_policy(PRETRAINED[0]), str(tmp_path), ("c",))
    source = (tmp_path / "fluidroll_policy.c").read_text()
    assert re.findall(r"#include\s+(\S+)", source) == ["<math.h>", '"fluidroll_policy.h"']
    assert not re.search(r"\b(malloc|calloc|realloc|free|double)\b", source)
    assert "static const float W" in source
    header = (tmp_path / "fluidroll_policy.h").read_text()
    assert "void fluidroll_policy_reset(fluidroll_policy_state *state);" in header
    assert "float fluidroll_policy_step(fluidroll_policy_state *state, const float obs[" in header


# --- agent kinds not shipped: built here with random weights (and random statistics) ---------------------------

def _randomise(model, seed: int = 0) -> None:
    """Random weights, and for batch renormalisation random running statistics (else it folds to the identity)."""
    import torch

    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for module in model.policy.modules():
            for name, buffer in module.named_buffers(recurse=False):
                if name in ("ra_mean", "running_mean"):
                    buffer.copy_(torch.randn(buffer.shape, generator=g) * 0.5)
                elif name in ("ra_var", "running_var"):
                    buffer.copy_(torch.rand(buffer.shape, generator=g) * 2 + 0.2)
            for p in module.parameters(recurse=False):
                p.copy_(torch.randn(p.shape, generator=g) * 0.4)


def _save(model, folder, name: str, stack: int = 1, normalize: bool = False) -> str:
    path = str(folder / f"{name}.zip")
    model.save(path)
    if normalize:
        venv = VecNormalize(make_sb3_env("FluidRoll-v0", num_envs=1, seed=0, monitor=False), norm_reward=False)
        rng = np.random.default_rng(3)
        venv.obs_rms.mean = rng.normal(0, 0.3, 7)
        venv.obs_rms.var = rng.uniform(0.2, 3.0, 7)
        venv.save(str(folder / f"{name}_vecnormalize.pkl"))
        venv.close()
    return path


def _env(stack: int = 1):
    venv = make_sb3_env("FluidRoll-v0", num_envs=1, seed=0, monitor=False)
    return VecFrameStack(venv, stack) if stack > 1 else venv


def _build(algo: str):
    from torch import nn

    small = {"net_arch": [16, 16]}
    if algo == "td3":
        from stable_baselines3 import TD3
        return TD3("MlpPolicy", _env(), policy_kwargs=small, seed=0)
    if algo == "tqc":
        from sb3_contrib import TQC
        return TQC("MlpPolicy", _env(), policy_kwargs={**small, "n_critics": 2}, seed=0)
    if algo == "crossq":
        from sb3_contrib import CrossQ
        return CrossQ("MlpPolicy", _env(), policy_kwargs={"net_arch": {"pi": [16, 16], "qf": [16]}}, seed=0)
    if algo == "sac":
        from stable_baselines3 import SAC
        return SAC("MlpPolicy", _env(), policy_kwargs={**small, "activation_fn": nn.ELU}, seed=0)
    if algo == "a2c":
        from stable_baselines3 import A2C
        return A2C("MlpPolicy", _env(3), policy_kwargs={**small, "activation_fn": nn.LeakyReLU}, seed=0)
    if algo == "ppo_lstm":
        from sb3_contrib import RecurrentPPO
        return RecurrentPPO("MlpLstmPolicy", _env(2), seed=0, n_steps=16, batch_size=16,
                            policy_kwargs={"lstm_hidden_size": 8, "n_lstm_layers": 2, "net_arch": [8]})
    raise AssertionError(algo)


@pytest.mark.parametrize("algo, stack, normalize", [
    ("td3", 1, False), ("tqc", 1, True), ("crossq", 1, False), ("sac", 1, True), ("a2c", 3, False),
    ("ppo_lstm", 2, True),
])
def test_every_agent_kind_exports(algo, stack, normalize, tmp_path):
    """TD3, TQC, CrossQ (batch renormalisation folded), SAC (ELU), A2C (LeakyReLU, 3 frames), RecurrentPPO
    (2 layers, 2 frames), with VecNormalize statistics folded in where ``normalize``."""
    model = _build(algo)
    model.policy.set_training_mode(False)
    _randomise(model)
    path = _save(model, tmp_path, f"{algo}-agent", stack, normalize)
    result = check_exports(f"{algo}:{path}", tmp_path / "export", episodes=(10,), env_id="FluidRoll-v0",
                           minimum=2000)
    agent = result["loaded"].controller
    assert agent.n_stack == stack
    assert (agent.normalization is not None) == normalize
    if algo == "crossq":
        assert any(type(m).__name__.startswith("BatchRenorm") for m in model.policy.actor.modules())
    spread = np.ptp(sb3_reference(result["loaded"], 4)[1])
    assert spread > 1e-3, "the random policy should act differently on different observations"


def test_an_agent_kind_without_an_export_is_refused_by_name(tmp_path):
    from sb3_contrib import ARS
    from stable_baselines3 import PPO
    from torch import nn

    ars = _save(ARS("LinearPolicy", _env(), seed=0), tmp_path, "ars-agent")
    with pytest.raises(ExportError, match="ars agents cannot be exported; exportable: ppo"):
        load_policy(f"ars:{ars}", "FluidRoll-v0")
    gelu = _save(PPO("MlpPolicy", _env(), policy_kwargs={"activation_fn": nn.GELU}, seed=0), tmp_path, "gelu")
    with pytest.raises(ExportError, match="a GELU layer cannot be exported"):
        load_policy(gelu, "FluidRoll-v0")
    with pytest.raises(ExportError, match="no record of the env it was trained on"):
        load_policy(gelu)


# --- the classical baseline ----------------------------------------------------------------------------------

@pytest.mark.parametrize("spec, env_id", [("pd", "FluidRoll-v0"), ("pd-raw", "FluidRollPrototype-v0"),
                                          ("pd:kp=3,target=-1.5", "FluidRoll-v0")])
def test_the_pd_laws_export_and_act_as_the_controller_does(spec, env_id, tmp_path):
    from fluidroll_env.deploy.export import record

    loaded = load_policy(spec, env_id)
    export_policy(loaded, str(tmp_path), ("onnx", "c"))
    episodes = record(loaded.env, loaded.controller, 2000)
    for policy in (OnnxPolicy(str(tmp_path / "policy.onnx")), CPolicy(str(tmp_path))):
        for e in episodes:
            loaded.env.reset(seed=e.seed)
            policy.reset(loaded.env)
            got = np.array([policy.step(np.ascontiguousarray(o)) for o in e.observations])
            assert np.max(np.abs(got - e.actions)) <= TOLERANCE, (type(policy).__name__, e.seed)
        assert np.ptp(np.concatenate([e.actions for e in episodes])) > 0.5


def test_pd_on_the_particle_filter_and_a_task_with_an_outer_loop_are_refused():
    with pytest.raises(ExportError, match="particle filter.*200 particles.*pd-raw"):
        load_policy("pd", "FluidRollPrototype-v0")
    with pytest.raises(ExportError, match="speed task.*not exported"):
        load_policy("pd", "FluidRollSpeed-v0")
    with pytest.raises(ExportError, match="only trained agents and the pd laws"):
        load_policy("const:0.2")


@pytest.mark.parametrize("path", RESIDUAL, ids=[os.path.basename(p)[:-4] for p in RESIDUAL])
def test_a_residual_policy_on_the_particle_filter_is_refused_naming_it(path):
    with pytest.raises(ExportError, match=r"residual policy \(a learned correction to 'pd'\), and 'pd' on this env "
                                          r"reads the state from a particle filter \(200 particles.*pd-raw"):
        load_policy(path)


def test_residual_policies_on_pd_estimator_and_on_a_task_with_an_outer_loop_are_refused(tmp_path):
    from stable_baselines3 import PPO

    from fluidroll_env.control.policies import ResidualActorCriticPolicy

    for env_id, base, match in (("FluidRollPrototype-v0", "pd-estimator", "particle filter"),
                                ("FluidRollSpeed-v0", "pd", "outer loop of the speed task.*not exported")):
        needs = {"privileged": False, "residual": base, "scale": 0.3}
        venv = wrap_for_policy(FluidRollVecEnv(1, env_id=env_id, seed=0), needs, seed=0)
        model = PPO(ResidualActorCriticPolicy, venv, policy_kwargs={"residual": base, "net_arch": [8]}, seed=0)
        path = _save(model, tmp_path, f"residual-{base}")
        with pytest.raises(ExportError, match=f"residual policy.*{match}"):
            load_policy(path, env_id)


def _residual(env_id: str, base: str, stack: int, folder) -> str:
    """A residual PPO policy on ``base`` with random weights (its correction far from zero), random VecNormalize
    statistics of what it observes (the env's observation and the command), and ``stack`` frames."""
    from stable_baselines3 import PPO

    from fluidroll_env.control.policies import ResidualActorCriticPolicy

    needs = {"privileged": False, "residual": base, "scale": 0.4}
    venv = wrap_for_policy(FluidRollVecEnv(1, env_id=env_id, seed=0), needs, seed=0)
    normalize = VecNormalize(venv, norm_reward=False)
    rng = np.random.default_rng(5)
    normalize.obs_rms.mean = rng.normal(0, 0.3, normalize.obs_rms.mean.shape)
    normalize.obs_rms.var = rng.uniform(0.2, 3.0, normalize.obs_rms.var.shape)
    model = PPO(ResidualActorCriticPolicy, VecFrameStack(normalize, stack) if stack > 1 else normalize, seed=0,
                policy_kwargs={"residual": base, "residual_scale": 0.4, "net_arch": [16, 16]})
    _randomise(model)
    path = str(folder / f"residual-{base}.zip")
    model.save(path)
    normalize.save(str(folder / f"residual-{base}_vecnormalize.pkl"))
    return path


@pytest.mark.parametrize("env_id, base, stack", [("FluidRoll-v0", "pd:kp=3", 3),
                                                 ("FluidRollPrototype-v0", "pd-raw", 1)])
def test_residual_policies_on_a_law_without_a_filter_export(env_id, base, stack, tmp_path):
    """pd on the state observation (3 frames) and pd-raw, each with VecNormalize statistics over the observation
    and the command folded in (the shipped residual policy on pd-raw has a privileged critic and 2 frames)."""
    path = _residual(env_id, base, stack, tmp_path)
    result = check_exports(path, tmp_path / "export", episodes=(10,), env_id=env_id, minimum=2000)
    agent = result["loaded"].controller
    assert agent.n_stack == stack and agent.normalization is not None
    assert agent.residual.spec == base and agent.residual.scale == 0.4
    assert_the_correction_counts(result, tmp_path / "base")
