"""evaluate.py and the controllers it compares: every controller kind, the files it writes, and
that the numbers are those of the environment itself."""

from __future__ import annotations

import collections
import json
import math
import os
import shutil
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

import fluidroll_env  # noqa: F401  (registers FluidRoll-v0)
from fluidroll_env.control import (
    BestConstantTorque,
    ConstantTorque,
    PaperExponential,
    PDController,
    SB3Agent,
    TrajectoryOptimizer,
    ZeroTorque,
    best_constant_torque,
    detect_algorithm,
    make_controller,
    resolve_agent,
)
from fluidroll_env.control.rollout import run_episode
from fluidroll_env.studies.evaluation import SCHEMA, benchmark_run, evaluate, markdown_table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import evaluate as evaluate_script  # noqa: E402

ENV_ID = "FluidRoll-v0"
TINY_PLAN = "best-plan:population=16,iterations=2,knots=5/10"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def agents(tmp_path_factory):
    """A PPO model trained for a few hundred steps, and a zoo-layout run folder of an (untrained) SAC model."""
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("agents")
    env = gym.make(ENV_ID)
    ppo = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu",
              policy_kwargs={"net_arch": [16]})
    ppo.learn(256)
    ppo_path = str(root / "ppo-FluidRoll-v0.zip")
    ppo.save(ppo_path)

    run = root / "logs" / "sac" / f"{ENV_ID}_1"
    (run / ENV_ID).mkdir(parents=True)
    sac = SAC("MlpPolicy", env, seed=1, device="cpu", buffer_size=100, policy_kwargs={"net_arch": [16]})
    sac.save(str(run / "best_model.zip"))
    SAC("MlpPolicy", env, seed=2, device="cpu", buffer_size=100, policy_kwargs={"net_arch": [16]}).save(
        str(run / f"{ENV_ID}.zip"))
    np.savez(run / "evaluations.npz", timesteps=np.array([100]), results=np.zeros((1, 2)),
             ep_lengths=np.full((1, 2), 200))
    # rl-baselines3-zoo writes these with yaml.dump of an OrderedDict (python/object tags).
    (run / ENV_ID / "config.yml").write_text(yaml.dump(collections.OrderedDict([("policy", "MlpPolicy")])))
    (run / ENV_ID / "args.yml").write_text(yaml.dump(collections.OrderedDict(
        [("algo", "sac"), ("env", ENV_ID), ("env_kwargs", {}), ("seed", 1)])))
    env.close()
    return {"ppo": ppo_path, "run": str(run), "root": root, "sac_best": sac}


def check_schema(results: dict, specs: list[str], episodes: int) -> None:
    """The documented layout of results.json."""
    assert results["schema"] == SCHEMA
    assert results["env_id"] == ENV_ID
    assert isinstance(results["env_kwargs"], dict)
    assert results["task"] == "distance"
    assert results["episodes"] == episodes
    assert results["seeds"] == [results["seed"] + j for j in range(episodes)]
    metric_keys = {"return", "distance_m", "circulations", "mean_abs_torque_mNm", "max_abs_phi_rad"}
    assert set(results["metrics"]) == metric_keys
    for info in results["metrics"].values():
        assert set(info) == {"label", "unit", "description"}
    assert set(results["references"]) == {"const:best", "best-plan"}
    assert [c["spec"] for c in results["controllers"]] == specs
    for c in results["controllers"]:
        assert {"name", "spec", "kind", "details", "summary", "ratio_to_const_best", "ratio_to_best_plan",
                "normalized_score", "seconds", "episodes"} <= set(c)
        assert set(c["summary"]) == metric_keys and set(c["episodes"]) == metric_keys
        for key in metric_keys:
            values = c["episodes"][key]
            assert len(values) == episodes and all(isinstance(v, float) for v in values)
            s = c["summary"][key]
            assert s["mean"] == pytest.approx(np.mean(values), abs=1e-12)
            assert s["std"] == pytest.approx(np.std(values), abs=1e-12)
        assert c["seconds"]["per_episode"] >= 0


def manual_returns(seeds, action, **env_kwargs) -> list[float]:
    """Returns of a constant action, stepping the env by hand."""
    env = gym.make(ENV_ID, **env_kwargs)
    out = []
    for s in seeds:
        env.reset(seed=s)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(np.array([action], dtype=np.float32))
            total += r
            done = term or trunc
        out.append(total)
    env.close()
    return out


def test_every_controller_kind_through_the_script(agents, tmp_path, capsys):
    out = tmp_path / "results"
    specs = ["zero", "const:0.27", "const:best", "paper-exp", "pd", TINY_PLAN, agents["ppo"], agents["run"]]
    rc = evaluate_script.main(["--env", ENV_ID, "--controllers", *specs, "--episodes", "2", "--seed", "0",
                               "--out", str(out), "--no-progress"])
    assert rc == 0
    table = capsys.readouterr().out
    assert table.startswith("| controller |") and "× const:best" in table and "× best plan" in table
    assert len([line for line in table.splitlines() if line.startswith("| ")]) == 2 + len(specs)  # header, rule

    results = json.loads((out / "results.json").read_text())
    check_schema(results, specs, 2)
    by_spec = {c["spec"]: c for c in results["controllers"]}
    assert [by_spec[s]["kind"] for s in specs] == ["zero", "const", "const:best", "paper-exp", "pd", "best-plan",
                                                   "sb3", "sb3"]
    # The physics: feedback rolls farther than any constant torque, the paper's torque scores below const:best.
    assert by_spec["pd"]["ratio_to_const_best"] > 1.2 and 0.5 < by_spec["pd"]["normalized_score"]
    assert by_spec["const:0.27"]["normalized_score"] < -1 and by_spec["const:0.27"]["ratio_to_best_plan"] < 0.5
    assert results["references"]["const:best"]["source"] == "evaluated"
    assert results["references"]["best-plan"]["controller"] == TINY_PLAN
    assert by_spec[agents["ppo"]]["details"]["algo"] == "ppo"
    run = by_spec[agents["run"]]["details"]
    assert run["algo"] == "sac" and run["model"].endswith("best_model.zip")
    # The distance task: return = distance (no control cost), the paper's torque circulates.
    for c in results["controllers"]:
        assert c["episodes"]["return"] == pytest.approx(c["episodes"]["distance_m"], abs=1e-9)
    assert min(by_spec["const:0.27"]["episodes"]["circulations"]) > 0
    assert by_spec["const:0.27"]["summary"]["mean_abs_torque_mNm"]["mean"] == pytest.approx(0.27, rel=1e-6)

    summary = (out / "results.csv").read_text().splitlines()
    assert summary[0].startswith("controller,spec,kind,episodes,return_mean,return_std")
    assert len(summary) == 1 + len(specs)
    assert len((out / "episodes.csv").read_text().splitlines()) == 1 + 2 * len(specs)
    assert (out / "table.md").read_text() == table
    for name in ("trajectories.png", "returns.png"):
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]  # atomic writes leave no temporary files


def test_constant_torque_agrees_with_stepping_the_env_by_hand():
    results = evaluate(ENV_ID, ["const:0.27", "const:0.2"], episodes=2, seed=5, progress=False, out=None)
    for c, torque in zip(results["controllers"], (0.27, 0.2)):
        assert c["episodes"]["return"] == pytest.approx(manual_returns([5, 6], torque / 0.4), abs=1e-12)
    # Without const:best among the controllers, its reference comes from the scan.
    assert results["references"]["const:best"]["source"] == "scan"
    assert results["references"]["best-plan"] is None
    assert results["controllers"][0]["ratio_to_best_plan"] is None


def test_env_kwargs_reach_the_env(tmp_path, capsys):
    rc = evaluate_script.main(["--controllers", "const:0.27", "--episodes", "1", "--env-kwargs", "max_torque:0.3e-3",
                               "reset_noise_scale:0.0", "--out", str(tmp_path), "--no-progress", "--no-plots"])
    assert rc == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["env_kwargs"] == {"max_torque": 0.3e-3, "reset_noise_scale": 0.0}
    got = results["controllers"][0]["episodes"]["return"]
    assert got == pytest.approx(manual_returns([0], 0.27 / 0.3, max_torque=0.3e-3, reset_noise_scale=0.0), abs=1e-12)
    assert not (tmp_path / "trajectories.png").exists()
    # A torque above the env's max_torque, or a malformed pair, is an error before anything runs.
    assert evaluate_script.main(["--controllers", "const:0.35", "--env-kwargs", "max_torque:0.3e-3",
                                 "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "exceeds the env's max_torque" in capsys.readouterr().err
    assert evaluate_script.main(["--controllers", "zero", "--env-kwargs", "max_torque", "--out",
                                 str(tmp_path / "y"), "--no-progress"]) == 2
    assert "key:value" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_best_constant_torque_sits_just_below_the_jump():
    env = gym.make(ENV_ID)
    seeds = [0, 1, 2]
    scan = best_constant_torque(env, seeds)
    assert 0.24e-3 < scan.torque < 0.2495e-3  # just below the critical torque (≈ 0.2487 mN·m from rest)
    evaluated = evaluate(ENV_ID, ["const:best", "const:0.24", "const:0.25"], episodes=3, progress=False)
    best, low, high = (c["summary"]["return"]["mean"] for c in evaluated["controllers"])
    assert best == pytest.approx(scan.mean_return, abs=1e-9)
    assert best > low > high
    assert evaluated["controllers"][0]["details"]["torque_mNm"] == pytest.approx(scan.torque * 1e3)
    assert max(evaluated["controllers"][0]["episodes"]["circulations"]) == 0
    # const:best cannot act before it has seen the episodes.
    with pytest.raises(RuntimeError, match="prepare"):
        run_episode(env, BestConstantTorque(), seed=0)
    env.close()


def test_best_plan_replays_and_its_searches_improve_on_their_warm_starts():
    env = gym.make(ENV_ID)
    returns = {}
    for spec in ("const:0.27", "const:best", "pd", TINY_PLAN):
        ctrl = make_controller(spec, seed=3)
        ctrl.prepare(env, [7])
        returns[spec] = run_episode(env, ctrl, seed=7).episode_return
        if spec == TINY_PLAN:
            plan = ctrl
    # The plan replays exactly in the env, and the pd warm start is what pd plays in the env.
    assert returns[TINY_PLAN] == pytest.approx(plan.plan_return, abs=1e-9)
    assert plan.restarts["pd"]["warm_start_return"] == pytest.approx(returns["pd"], abs=1e-9)
    # The search works: from the episode's best constant torque and from a random sequence it gains
    # far more than rounding (64 rollouts each; float32 actions round returns at about 1e-7 m). How much
    # it gains from const:best depends on the search's random stream, seeded by the start state's bytes:
    # 1-5 % on the streams seen.
    assert plan.restarts["const:best"]["warm_start_return"] == pytest.approx(returns["const:best"], rel=0.02)
    assert plan.restarts["const:best"]["planned_return"] > 1.01 * plan.restarts["const:best"]["warm_start_return"]
    assert plan.restarts["random"]["planned_return"] > plan.restarts["random"]["warm_start_return"] + 1.0
    assert returns["pd"] > 1.2 * returns["const:best"] > returns["const:0.27"]
    details = plan.details()
    assert details["warm_starts"] == ["pd", "const:best", "random"] and details["spread"]["max"] > 0
    # Deterministic given the seed, whether planned in a batch or alone at reset.
    again = make_controller(TINY_PLAN, seed=3)
    run_episode(env, again, seed=7)
    np.testing.assert_array_equal(again.plan, plan.plan)
    env.close()


def test_plans_replay_exactly_under_domain_randomisation():
    # Each episode's own randomised physics travels with its start state into the planner.
    env = gym.make("FluidRollRandom-v0")
    ctrl = make_controller(TINY_PLAN)
    ctrl.prepare(env, [0, 1])
    for s in (0, 1):
        got = run_episode(env, ctrl, seed=s).episode_return
        assert got == pytest.approx(ctrl.plan_return, abs=1e-9)
    assert ctrl.history[0]["planned_return"] != pytest.approx(ctrl.history[1]["planned_return"], abs=1e-3)
    env.close()


def test_pd_never_tips_the_core_over():
    results = evaluate(ENV_ID, ["pd"], episodes=8, seed=100, progress=False, reference_scan=False)
    c = results["controllers"][0]
    assert max(c["episodes"]["circulations"]) == 0
    assert c["summary"]["max_abs_phi_rad"]["max"] < 2.2
    assert c["summary"]["return"]["min"] > 7.5
    assert results["references"]["const:best"] is None


def test_sb3_agent_acts_deterministically_on_raw_observations(agents):
    from stable_baselines3 import PPO

    agent = make_controller(agents["ppo"])
    assert isinstance(agent, SB3Agent) and agent.algo == "ppo"
    model = PPO.load(agents["ppo"], device="cpu")
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=4)
    expected = 0.0
    for _ in range(200):
        action, _ = model.predict(obs, deterministic=True)
        obs, r, _, _, _ = env.step(action)
        expected += r
    assert run_episode(env, agent, seed=4).episode_return == pytest.approx(expected, abs=1e-12)
    # The algorithm may be named in the spec.
    assert make_controller(f"ppo:{agents['ppo']}").algo == "ppo"
    env.close()


def test_algorithm_detection_and_run_folders(agents, tmp_path):
    from stable_baselines3 import A2C, TD3

    env = gym.make(ENV_ID)
    for cls, name in ((A2C, "a2c"), (TD3, "td3")):
        path = str(tmp_path / f"{name}.zip")
        cls("MlpPolicy", env, device="cpu", **({"buffer_size": 10} if cls is TD3 else {})).save(path)
        assert detect_algorithm(path) == name
    assert detect_algorithm(agents["ppo"]) == "ppo"
    assert detect_algorithm(os.path.join(agents["run"], "best_model.zip")) == "sac"
    env.close()

    # best_model.zip is preferred; the algorithm comes from args.yml, else from the folder above.
    info = resolve_agent(agents["run"])
    assert info["algo"] == "sac" and info["model"].endswith("best_model.zip") and info["env_id"] == ENV_ID
    bare = tmp_path / "logs" / "sac" / f"{ENV_ID}_2"
    bare.mkdir(parents=True)
    shutil.copy(os.path.join(agents["run"], f"{ENV_ID}.zip"), bare / f"{ENV_ID}.zip")
    info = resolve_agent(str(bare))
    assert info["algo"] == "sac" and info["model"].endswith(f"{ENV_ID}.zip")
    empty = tmp_path / "logs" / "ppo" / f"{ENV_ID}_3"
    empty.mkdir(parents=True)
    with pytest.raises(ValueError, match="best_model.zip"):
        make_controller(str(empty))


@pytest.mark.parametrize("spec, message", [
    ("bogus", "valid kinds"),
    ("", "valid kinds"),
    ("const:fast", "const needs a torque"),
    ("const:nan", "finite"),
    ("optimal:speed=9", "options: population"),
    ("optimal:population=x", "bad value"),
    ("pd:kp", "bad option"),
    ("no/such/agent.zip", "no such file"),
    ("ppo:no/such/agent.zip", "no such file"),
])
def test_bad_specs_raise_clear_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        make_controller(spec)


def test_specs_build_the_documented_controllers(tmp_path):
    kinds = {"zero": ZeroTorque, "const:0.27": ConstantTorque, "const:best": BestConstantTorque,
             "paper-exp": PaperExponential, "pd": PDController, "best-plan": TrajectoryOptimizer,
             "optimal": TrajectoryOptimizer}
    for spec, cls in kinds.items():
        assert type(make_controller(spec)) is cls
    pd = make_controller("pd:target=-1.4,kp=3,kd=0.2")
    assert (pd.overrides["target"], pd.kp, pd.kd) == (-1.4, 3e-3, pytest.approx(0.2e-3))
    opt = make_controller("optimal:population=8,iterations=1,knots=4/8,seed=9,warm_starts=pd/zero")
    assert (opt.population, opt.iterations, opt.knots, opt.seed, len(opt.sigmas)) == (8, 1, (4, 8), 9, 2)
    assert opt.restart_names == ("pd", "zero") and make_controller("best-plan").restart_names == (
        "pd", "const:best", "random")
    with pytest.raises(ValueError, match="warm_starts"):
        make_controller("best-plan:warm_starts=pd/guess")
    notzip = tmp_path / "model.zip"
    notzip.write_text("not a model")
    with pytest.raises(ValueError, match="not a Stable-Baselines3 model"):
        make_controller(str(notzip))


def test_benchmark_run_writes_into_the_run_folder(agents, capsys):
    results = benchmark_run(agents["run"], episodes=1, controllers=("const:0.27",), progress=False, plots=False)
    assert [c["kind"] for c in results["controllers"]] == ["sb3", "const"]
    assert os.path.isfile(os.path.join(agents["run"], "benchmark", "results.json"))
    assert "| const:0.27 |" in capsys.readouterr().out
    assert math.isfinite(results["references"]["const:best"]["mean_return"])
    assert markdown_table(results).count("\n| ") == 3  # the rule and two rows
