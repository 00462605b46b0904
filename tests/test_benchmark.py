"""The multi-seed benchmark, ``python -m fluidroll_env.benchmark``, with tiny budgets: a grid shared by two
workers on SQLite and on PostgreSQL (every cell done exactly once), a killed grid that continues, the
report's numbers against the models and episodes they come from, and the statistics against hand counts.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest

optuna = pytest.importorskip("optuna")

from fluidroll_env.studies.benchmark.statistics import (  # noqa: E402
    iqm,
    mean_difference,
    probability_of_improvement,
    score_summary,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV_ID = "FluidRoll-v0"
TINY_PPO = """FluidRoll-v0:
  n_envs: 2
  n_timesteps: {steps}
  policy: 'MlpPolicy'
  n_steps: 128
  batch_size: 128
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[16])"
"""
TINY_SAC = """FluidRoll-v0:
  n_envs: 2
  n_timesteps: 400
  policy: 'MlpPolicy'
  learning_starts: 100
  batch_size: 32
  buffer_size: 1000
  gradient_steps: 1
  train_freq: 1
  policy_kwargs: "dict(net_arch=[16])"
"""
TINY_REFERENCE = "best-plan:population=8,iterations=1,knots=5"


def hyperparams(tmp_path, ppo_steps: int = 512) -> str:
    folder = tmp_path / "hyperparams"
    folder.mkdir(exist_ok=True)
    (folder / "ppo.yml").write_text(TINY_PPO.format(steps=ppo_steps))
    (folder / "sac.yml").write_text(TINY_SAC)
    return str(folder)


def command(out, hp: str, *flags: str, algos=("ppo", "sac"), seeds: int = 2) -> list[str]:
    return [sys.executable, "-m", "fluidroll_env.benchmark", "--env", ENV_ID, "--algos", *algos, "--seeds",
            str(seeds), "--episodes", "2", "--eval-episodes", "2", "--eval-points", "2", "--hyperparams-dir", hp,
            "--out", str(out), "--bootstrap-reps", "300", "--no-progress", *flags]


def environment() -> dict:
    return {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1",
            "PYTHONPATH": os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")])}


def trials(url: str, name: str = f"benchmark-{ENV_ID}") -> list:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=name, storage=url).get_trials(deepcopy=False)


def cells_of(found) -> dict[str, list]:
    out: dict[str, list] = {}
    for t in found:
        out.setdefault(t.user_attrs.get("cell"), []).append(t.state)
    return out


def two_workers(tmp_path, storage_flags: list[str], url: str, name: str, algos=("ppo", "sac"),
                report: bool = True, workers: int = 1) -> dict | None:
    """Two commands (two "machines", with ``workers`` worker processes each, 0: the command itself) on one
    grid; the first writes the report once the grid is complete, which it returns."""
    out = tmp_path / "out"
    hp = hyperparams(tmp_path)
    flags = ["--workers", str(workers), "--reference", f"{TINY_REFERENCE},warm_starts=pd", *storage_flags]
    procs = [subprocess.Popen(command(out, hp, *flags, *([] if report and i == 0 else ["--no-report"]), algos=algos),
                              cwd=ROOT, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for i in range(2)]
    outputs = [p.communicate(timeout=300)[0] for p in procs]
    for p, text in zip(procs, outputs):
        assert p.returncode == 0, text
    found = trials(url, name)
    by_cell = cells_of(found)
    expected = {"reference/pd", *(f"train/{a}/{s}" for a in algos for s in (0, 1))}
    assert set(by_cell) == expected
    assert all(states == [optuna.trial.TrialState.COMPLETE] for states in by_cell.values()), by_cell
    assert len({t.user_attrs["worker"] for t in found}) == 2, "one worker did every cell"
    for algo in algos:  # each seed trained once, into its own run folder
        for seed in (0, 1):
            summary = json.loads((out / "runs" / algo / f"seed_{seed}" / ENV_ID / "summary.json").read_text())
            assert summary["start_timesteps"] == 0 and not summary["interrupted"]
    return json.loads((out / "benchmark.json").read_text()) if report else None


def test_two_workers_share_a_sqlite_grid_and_the_report_holds(tmp_path):
    results = two_workers(tmp_path, [], f"sqlite:///{tmp_path / 'out' / 'grid.db'}", f"benchmark-{ENV_ID}")
    assert results["schema"] == "fluidroll-benchmark/1" and results["env_id"] == ENV_ID
    assert results["protocol"]["test_seeds"] == [0, 1] and results["protocol"]["selection_seeds"] == [10_000, 10_001]
    for name in ("benchmark.md", "summary.csv", "runs.csv", "episodes.csv", "iqm.png", "profiles.png",
                 "sample_efficiency.png", "time_to_threshold.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    low = results["references"]["const:best"]["test_mean_return"]
    high = results["references"]["best-plan"]["test_mean_return"]
    by_name = {c["name"]: c for c in results["controllers"]}
    assert by_name["const:best"]["score"] == 0 and by_name["best-plan"]["score"] == 1
    assert by_name["pd"]["summary"]["return"]["mean"] > low  # physics: feedback beats any constant torque

    from fluidroll_env.control import SB3Agent
    from fluidroll_env.studies.benchmark.cells import make_env
    from fluidroll_env.studies.benchmark.config import BenchmarkConfig
    from fluidroll_env.studies.evaluation import evaluate_controller, metrics_for

    env = make_env(BenchmarkConfig())
    for entry in results["algorithms"].values():
        scores = []
        for run in entry["runs"]:
            folder = run["run_dir"]
            # The recorded test returns are those of the model files, replayed here on seeds 0 and 1.
            for kind, file in (("final", f"{ENV_ID}.zip"), ("best", "best_model.zip")):
                agent = SB3Agent(os.path.join(folder, file))
                replay = evaluate_controller(env, agent, [0, 1], metrics_for(env)).episodes["return"]
                assert run[kind]["episodes"]["return"] == pytest.approx(replay, abs=1e-9)
                assert run[kind]["num_timesteps"] == agent.model.num_timesteps
                assert run[kind]["score"] == pytest.approx((np.mean(replay) - low) / (high - low), abs=1e-9)
            evaluations = np.load(os.path.join(folder, "evaluations.npz"))
            best_step = int(evaluations["timesteps"][int(np.argmax(evaluations["results"].mean(axis=1)))])
            assert run["best"]["num_timesteps"] == best_step
            assert run["final"]["num_timesteps"] == int(evaluations["timesteps"][-1])
            assert run["curve"]["training_seconds"] == evaluations["training_seconds"].tolist()
            scores.append(run["final"]["score"])
        stats = entry["final"]["score"]
        assert stats["iqm"] == pytest.approx(iqm(np.array(scores)), abs=1e-12)
        assert stats["iqm_ci"][0] <= stats["iqm"] <= stats["iqm_ci"][1]
        pd_return = by_name["pd"]["summary"]["return"]["mean"]
        wins = np.mean([run["final"]["metrics"]["return"] > pd_return for run in entry["runs"]])
        assert entry["final"]["improvement"]["pd"]["probability"] == pytest.approx(wins)
    env.close()
    table = (tmp_path / "out" / "benchmark.md").read_text()
    assert results["command"] in table and "| ppo (final) |" in table and "## Final model against best" in table

    # A seed folder ships like any run folder: its final model, with the step count of that model.
    sys.path.insert(0, os.path.join(ROOT, "agents"))
    import export_agent

    seed_folder = results["algorithms"]["sac"]["runs"][1]["run_dir"]
    name = str(tmp_path / "shipped" / "sac-FluidRoll-v0")
    assert export_agent.main([seed_folder, name, "--episodes", "2", "--baselines", "const:0.27"]) == 0
    record = json.loads(open(name + ".json").read())
    assert record["checkpoint"]["kind"] == "final" and record["command"].startswith("python train.py --algo sac")
    assert record["checkpoint"]["num_timesteps"] == results["algorithms"]["sac"]["runs"][1]["final"]["num_timesteps"]
    assert record["evaluation"]["episode_values"]["return"] == pytest.approx(
        results["algorithms"]["sac"]["runs"][1]["final"]["episodes"]["return"], abs=1e-9)


def test_two_workers_share_a_postgres_grid(tmp_path, postgres_url):
    name = f"test-benchmark-{uuid.uuid4().hex[:8]}"
    try:
        two_workers(tmp_path, ["--storage", postgres_url, "--study-name", name], postgres_url, name, algos=("ppo",),
                    report=False, workers=0)
    finally:
        with contextlib.suppress(KeyError):
            optuna.delete_study(study_name=name, storage=postgres_url)


def test_killed_grid_continues_without_training_a_finished_seed_again(tmp_path):
    out = tmp_path / "out"
    hp = hyperparams(tmp_path, ppo_steps=2048)  # seconds per seed, so that the kill lands in one
    args = command(out, hp, "--workers", "0", "--reference", f"{TINY_REFERENCE},warm_starts=zero", "--no-report",
                   algos=("ppo",), seeds=3)
    url = f"sqlite:///{out / 'grid.db'}"
    first = subprocess.Popen(args, cwd=ROOT, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, start_new_session=True)
    try:
        deadline = time.time() + 240
        while time.time() < deadline:
            time.sleep(0.5)
            assert first.poll() is None, first.communicate()[0]
            with contextlib.suppress(Exception):
                by_cell = cells_of(trials(url))
                if by_cell.get("train/ppo/0") == [optuna.trial.TrialState.COMPLETE] and by_cell.get(
                        "train/ppo/1") == [optuna.trial.TrialState.RUNNING]:
                    break
        else:
            pytest.fail("seed 1 never started")
        os.killpg(first.pid, signal.SIGKILL)  # without a word
        first.communicate(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(first.pid, signal.SIGKILL)
    finished = (out / "runs" / "ppo" / "seed_0" / "benchmark.json").read_bytes()

    second = subprocess.run(args, cwd=ROOT, env=environment(), capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stdout + second.stderr
    by_cell = cells_of(trials(url))
    done, fail = optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL
    assert by_cell["train/ppo/0"] == [done]  # not trained again
    assert by_cell["train/ppo/1"] == [fail, done]  # the killed one, restarted
    assert by_cell["train/ppo/2"] == [done] and by_cell["reference/zero"] == [done]
    assert (out / "runs" / "ppo" / "seed_0" / "benchmark.json").read_bytes() == finished
    killed = [t for t in trials(url) if t.state == fail]
    assert killed[0].user_attrs["killed"] is True


def test_bad_options_are_refused_before_any_work(tmp_path):
    hp = hyperparams(tmp_path)
    for flags, message in ((["--episodes", "101"], "seeds 0–99"), (["--reference", "pd"], "best-plan spec"),
                           (["--algos", "dqn"], "each once, among")):
        proc = subprocess.run(command(tmp_path / "x", hp, *flags), cwd=ROOT, env=environment(), capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "x").exists()
    # A grid made with other settings is not joined.
    from fluidroll_env.studies.benchmark import BenchmarkConfig, open_grid, validate

    config = BenchmarkConfig(algos=("ppo",), seeds=1, episodes=2, eval_episodes=2, hyperparams_dir=hp,
                             out=str(tmp_path / "y"))
    open_grid(config, validate(config))
    config.episodes = 3
    with pytest.raises(ValueError, match="other settings.*episodes"):
        open_grid(config, validate(config))


def test_statistics_against_hand_counts():
    scores = np.array([0.1, 0.5, 0.55, 0.6, 0.9, 0.95, 0.97, 2.0])
    summary = score_summary(scores, reps=2000)
    assert summary["iqm"] == pytest.approx(np.mean(np.sort(scores)[2:6]))  # the middle half
    assert summary["median"] == pytest.approx(np.median(scores)) and summary["std"] == pytest.approx(
        np.std(scores, ddof=1))
    assert summary["iqm_ci"][0] < summary["iqm"] < summary["iqm_ci"][1]
    # P(X > Y) counts the pairs: against one run at 0.58, 5 of the 8 runs are above.
    assert probability_of_improvement(scores, [0.58], reps=2000)["probability"] == pytest.approx(5 / 8)
    p = probability_of_improvement(scores, [0.58], reps=2000)
    assert p["ci"][0] < 0.5 < p["ci"][1] and p["verdict"] == "tie"
    assert probability_of_improvement(scores + 10, scores, reps=2000)["verdict"] == "better"
    assert probability_of_improvement(scores, scores, reps=2000)["probability"] == pytest.approx(0.5)
    d = mean_difference([0.01, 0.02, 0.015, 0.03], reps=2000)
    assert d["verdict"] == "higher" and d["ci"][0] > 0
    assert mean_difference([0.01, -0.02, 0.015, -0.01], reps=2000)["verdict"] == "tie"
