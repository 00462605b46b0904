"""Hyper-parameter sweeps: ``python train.py --optimize`` on SQLite and PostgreSQL, several workers,
failing and interrupted trials, and the results (YAML entry, table of trials, plots).

The PostgreSQL tests use the server at ``FLUIDROLL_TEST_POSTGRES_URL`` (``.ci/run`` starts one); without
it they start a throwaway server when PostgreSQL's binaries are installed, and are skipped otherwise.
"""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import yaml

optuna = pytest.importorskip("optuna")

from fluidroll_env.train.hyperparams import load_hyperparams, prepare_hyperparams  # noqa: E402
from fluidroll_env.train.search_spaces import SEARCH_SPACES  # noqa: E402
from fluidroll_env.train.sweep_report import count_trials, write_results  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "FluidRoll-v0"
STUDY = "ppo-FluidRoll-v0"
# A tiny budget per trial; n_steps and n_epochs fixed to keep every trial about a second long.
TINY = ["-n", "2048", "--n-envs", "4", "--eval-episodes", "2", "--n-evaluations", "2"]
FIXED = ["n_steps:128", "n_epochs:2"]
TrialState = optuna.trial.TrialState


def sweep_command(logs: Path, *flags: str, n_trials: int = 3, fixed=FIXED, budget=TINY) -> list[str]:
    return [sys.executable, "train.py", "--optimize", "--n-trials", str(n_trials), *budget, "-f", str(logs),
            *flags, "--hyperparams", *fixed]


def subprocess_env() -> dict:
    return {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}


def run_sweep(logs: Path, *flags: str, timeout: float = 240, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(sweep_command(logs, *flags, **kwargs), cwd=ROOT, env=subprocess_env(), capture_output=True,
                          text=True, timeout=timeout)


def start_sweep(logs: Path, *flags: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(sweep_command(logs, *flags, **kwargs), cwd=ROOT, env=subprocess_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def sqlite_url(logs: Path, study: str = STUDY) -> str:
    return f"sqlite:///{logs / 'ppo' / 'optuna' / f'{study}.db'}"


def load(url: str, study: str = STUDY):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=study, storage=url)


def states(study) -> dict:
    out = {}
    for t in study.get_trials(deepcopy=False):
        out[t.state] = out.get(t.state, 0) + 1
    return out


def check(proc: subprocess.CompletedProcess, code: int = 0) -> None:
    assert proc.returncode == code, f"exit {proc.returncode}, expected {code}\n{proc.stdout}\n{proc.stderr}"


# -- the pieces ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", sorted(SEARCH_SPACES))
def test_search_space_gives_valid_hyperparams(algo):
    """Every space's samples make an algorithm, and its docstring documents every parameter it samples."""
    from fluidroll_env.envs.sb3 import make_sb3_env
    from fluidroll_env.train.training import algorithm_classes as _algos

    space = SEARCH_SPACES[algo]
    base = load_hyperparams(str(ROOT / "agents" / "hyperparams" / f"{algo}.yml"), ENV_ID)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1), direction="maximize")
    venv = make_sb3_env(ENV_ID, num_envs=2, seed=0)
    try:
        for _ in range(3):
            trial = study.ask()
            entry = {**base, **space(trial, 2)}
            assert isinstance(entry["policy_kwargs"], str)
            prepared = prepare_hyperparams(entry, algo)
            model = _algos()[algo](prepared["policy"], venv, seed=0, **prepared["algo_kwargs"])
            assert model.policy is not None
            for name in trial.params:
                assert name in space.__doc__, f"{algo}: {name} is searched but not in the docstring's table"
            study.tell(trial, 0.0)
    finally:
        venv.close()


def test_fixed_keys_leave_the_names_that_build_them_unsearched():
    """Fixing gradient_steps, learning_rate or policy_kwargs leaves the names that only build them out of the
    trial's parameters (they would be recorded as searched, and steer TPE, while changing nothing)."""
    from fluidroll_env.train.sweeps import _FixedTrial

    fixed = {"gradient_steps": 4, "learning_rate": 1e-3, "policy_kwargs": "dict(net_arch=[64, 64])"}
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0), direction="maximize")
    trial = study.ask()
    sampled = SEARCH_SPACES["sac"](_FixedTrial(trial, fixed), 4)
    assert not {"gradient_steps_per_step", "lr_schedule", "net_width", "net_depth"} & set(trial.params)
    assert {"train_freq", "batch_size", "target_entropy"} <= set(trial.params)
    assert {**sampled, **fixed}["gradient_steps"] == 4
    free = study.ask()
    SEARCH_SPACES["sac"](_FixedTrial(free, {}), 4)
    assert {"gradient_steps_per_step", "lr_schedule", "net_width"} <= set(free.params)


def _trial(number: int, state, **user_attrs):
    trial = optuna.trial.create_trial(state=state, value=1.0 if state == TrialState.COMPLETE else None,
                                      user_attrs=user_attrs)
    trial.number = number
    return trial


def test_budget_counts_ended_trials_but_not_interrupted_ones():
    trials = [
        _trial(0, TrialState.COMPLETE),
        _trial(1, TrialState.PRUNED),
        _trial(2, TrialState.FAIL, error="ValueError: x"),  # raised: counts
        _trial(3, TrialState.FAIL, interrupted=True),  # Ctrl-C: queued again, does not count
        _trial(4, TrialState.FAIL),  # its worker died; queued again as 6
        _trial(5, TrialState.RUNNING),
        _trial(6, TrialState.WAITING, retry_of=4),
        _trial(7, TrialState.WAITING, retry_of=3),
    ]
    assert count_trials(trials) == (3, 1)


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::optuna.exceptions.ExperimentalWarning")
def test_trial_of_a_dead_worker_is_queued_again(tmp_path):
    """A RUNNING trial without heartbeat for the grace period is failed, queued again and not counted."""
    from fluidroll_env.train.storage import make_storage as _make_storage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = _make_storage(f"sqlite:///{tmp_path / 'study.db'}", heartbeat_interval=1, grace_period=1)
    study = optuna.create_study(storage=storage, study_name="dead", direction="maximize")
    trial = study.ask()
    trial.suggest_float("learning_rate", 1e-5, 1e-2, log=True)
    storage.record_heartbeat(trial._trial_id)  # what the worker's heartbeat thread does, then it dies
    time.sleep(2.5)
    optuna.storages.fail_stale_trials(study)
    trials = study.get_trials(deepcopy=False)
    assert [t.state for t in trials] == [TrialState.FAIL, TrialState.WAITING]
    assert trials[1].user_attrs["retry_of"] == 0
    assert trials[1].system_attrs["fixed_params"] == trials[0].params
    assert count_trials(trials) == (0, 0)


@pytest.mark.parametrize("env_id, metres", [("FluidRoll-v0", True), ("FluidRollRandom-v0", True),
                                             ("FluidRollPrototype-v0", True), ("FluidRollSpeed-v0", False),
                                             ("FluidRollGoal-v0", False)])
def test_trial_table_gives_metres_only_where_the_return_is_a_distance(tmp_path, env_id, metres):
    """The distance tasks' returns (the prototype's too) are metres rolled; the speed and goal tasks' rewards are
    not."""
    study = optuna.create_study(direction="maximize", study_name="units")
    study.add_trial(optuna.trial.create_trial(
        value=488.1, params={"gamma": 0.98},
        distributions={"gamma": optuna.distributions.CategoricalDistribution([0.98, 0.99])}))
    write_results(study, str(tmp_path), env_id, "ppo", eval_episodes=2)
    table = (tmp_path / "trials.md").read_text()
    assert ("mean return 488.1000 m " in table) == metres
    assert ("| value (m) |" in table) == metres
    assert ("distance rolled" in table) == metres


def test_results_of_degenerate_studies(tmp_path):
    """No completed trial, then one: a report with placeholder plots, the YAML entry once there is a best."""
    study = optuna.create_study(direction="maximize", study_name="degenerate")
    study.add_trial(optuna.trial.create_trial(state=TrialState.FAIL, user_attrs={"error": "ValueError: bad"}))
    paths = write_results(study, str(tmp_path / "a"), ENV_ID, "ppo", eval_episodes=2)
    assert "yml" not in paths and not (tmp_path / "a" / "best_hyperparams.yml").exists()
    for name in ("history.png", "importance.png", "trials.md", "trials.csv"):
        assert (tmp_path / "a" / name).stat().st_size > 0
    assert "No trial has completed" in (tmp_path / "a" / "trials.md").read_text()

    entry = {"n_envs": 4, "n_timesteps": 2048, "policy": "MlpPolicy", "learning_rate": 1e-3,
             "policy_kwargs": "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"}
    study.add_trial(optuna.trial.create_trial(
        value=1.5, params={"learning_rate": 1e-3},
        distributions={"learning_rate": optuna.distributions.FloatDistribution(1e-5, 1e-2, log=True)},
        user_attrs={"hyperparams": entry}))
    paths = write_results(study, str(tmp_path / "b"), ENV_ID, "ppo", eval_episodes=2)
    loaded = load_hyperparams(paths["yml"], ENV_ID)
    assert loaded == entry
    prepare_hyperparams(loaded, "ppo")
    assert (tmp_path / "b" / "importance.png").stat().st_size > 0


# -- the command --------------------------------------------------------------------------------------------------
def test_sqlite_sweep_end_to_end(tmp_path):
    logs = tmp_path / "logs"
    proc = run_sweep(logs, "--pruner", "none", n_trials=3)
    check(proc)
    study = load(sqlite_url(logs))
    assert states(study) == {TrialState.COMPLETE: 3}
    best = study.best_trial
    # each trial reports its evaluations as they come: what it stored, in order, with the distance's unit
    for trial in study.trials:
        for step, mean in sorted(trial.intermediate_values.items()):
            assert f"Trial {trial.number}: evaluation {step} of 2 after " in proc.stdout
            assert f"mean return {mean:.4f} m" in proc.stdout
    assert proc.stdout.count(": evaluation ") == sum(len(t.intermediate_values) for t in study.trials) == 6

    folder = logs / "ppo" / "optuna" / STUDY
    path = folder / "best_hyperparams.yml"
    assert list(yaml.safe_load(path.read_text())) == [ENV_ID]
    entry = load_hyperparams(str(path), ENV_ID)
    prepared = prepare_hyperparams(entry, "ppo")
    assert (prepared["n_envs"], prepared["n_timesteps"], prepared["policy"]) == (4, 2048, "MlpPolicy")
    assert isinstance(entry["policy_kwargs"], str) and entry["policy_kwargs"].startswith("dict(")
    rate = best.params["learning_rate"]
    assert entry["learning_rate"] == (f"lin_{rate!r}" if best.params["lr_schedule"] == "linear" else rate)
    assert (entry["n_steps"], entry["n_epochs"]) == (128, 2)  # fixed with --hyperparams, not searched
    assert "n_steps" not in best.params

    with open(folder / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["number"]) for r in rows] == [0, 1, 2]
    assert {r["state"] for r in rows} == {"COMPLETE"}
    assert float(rows[best.number]["value"]) == pytest.approx(best.value)
    assert {"duration_s", "params_learning_rate", "params_net_width"} <= set(rows[0])
    table = (folder / "trials.md").read_text()
    assert table.count("| COMPLETE |") == 3 and f"Best: trial {best.number}" in table
    for name in ("history.png", "importance.png"):
        assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _two_workers(logs: Path, url: str, study_name: str, *flags: str) -> None:
    """Two worker processes on one study of 4 trials: exactly 4 trials, each run once, by both workers."""
    args = ("--pruner", "none", *flags)
    workers = [start_sweep(logs, *args, n_trials=4) for _ in range(2)]
    outputs = [w.communicate(timeout=240)[0] for w in workers]
    for w, out in zip(workers, outputs):
        assert w.returncode == 0, out
    study = load(url, study_name)
    trials = study.get_trials(deepcopy=False)
    assert states(study) == {TrialState.COMPLETE: 4}
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    params = [tuple(sorted(t.params.items())) for t in trials]
    assert len(set(params)) == 4, "two trials evaluated the same parameters"
    assert len({t.user_attrs["worker"] for t in trials}) == 2, "one worker ran every trial"


def test_two_workers_share_a_sqlite_study(tmp_path):
    logs = tmp_path / "logs"
    _two_workers(logs, sqlite_url(logs), STUDY)


def test_two_workers_share_a_postgres_study(tmp_path, postgres_url):
    name = f"test-two-workers-{uuid.uuid4().hex[:8]}"
    try:
        _two_workers(tmp_path / "logs", postgres_url, name, "--storage", postgres_url, "--study-name", name)
        assert (tmp_path / "logs" / "ppo" / "optuna" / name / "best_hyperparams.yml").exists()
    finally:
        with contextlib.suppress(KeyError):
            optuna.delete_study(study_name=name, storage=postgres_url)


@pytest.mark.parametrize("folder, policy", [("residual", "ResidualMlpPolicy"), ("asymmetric", "AsymmetricMlpPolicy")])
def test_sweep_trains_the_policies_of_the_other_hyperparameter_files(tmp_path, folder, policy):
    # A residual or privileged-critic policy needs its env wrappers in a sweep as in training.
    logs = tmp_path / "logs"
    conf = str(ROOT / "agents" / "hyperparams" / folder / "ppo.yml")
    check(run_sweep(logs, "--pruner", "none", "-conf", conf, n_trials=1))
    study = load(sqlite_url(logs))
    assert states(study) == {TrialState.COMPLETE: 1}
    entry = study.trials[0].user_attrs["hyperparams"]
    assert entry["policy"] == policy
    # the searched network keeps the file's residual settings (the residual file's default entry: pd, 0.3)
    assert ("residual='pd', residual_scale=0.3" in entry["policy_kwargs"]) == (folder == "residual")


def test_failing_trials_do_not_stop_the_study(tmp_path):
    logs = tmp_path / "logs"
    # batch_size 1 makes PPO raise: every trial fails, each is recorded and the next one still runs.
    proc = run_sweep(logs, n_trials=2, fixed=[*FIXED, "batch_size:1"])
    check(proc, 1)
    assert "No trial has completed" in proc.stdout
    study = load(sqlite_url(logs))
    assert states(study) == {TrialState.FAIL: 2}
    assert all("batch_size" in t.user_attrs["error"] for t in study.trials)
    folder = logs / "ppo" / "optuna" / STUDY
    assert (folder / "trials.md").read_text().count("| FAIL |") == 2
    assert not (folder / "best_hyperparams.yml").exists()

    # The same study goes on: failed trials count towards --n-trials, one more completes it.
    check(run_sweep(logs, "--pruner", "none", n_trials=3))
    study = load(sqlite_url(logs))
    assert states(study) == {TrialState.FAIL: 2, TrialState.COMPLETE: 1}
    assert study.best_trial.number == 2
    assert (folder / "best_hyperparams.yml").exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stopped_worker_leaves_a_resumable_study(tmp_path, signum):
    logs = tmp_path / "logs"
    budget = ["-n", "8192", *TINY[2:]]  # trials of a few seconds, so that the signal lands in one
    worker = start_sweep(logs, "--pruner", "none", n_trials=2, budget=budget)
    url = sqlite_url(logs)
    deadline = time.time() + 180
    try:
        while time.time() < deadline:  # wait for trial 0 to complete and trial 1 to start
            time.sleep(0.3)
            if worker.poll() is not None:
                pytest.fail(f"the worker ended early:\n{worker.communicate()[0]}")
            try:
                found = states(load(url))
            except Exception:  # the study does not exist yet
                continue
            if found.get(TrialState.COMPLETE) == 1 and found.get(TrialState.RUNNING) == 1:
                break
        else:
            pytest.fail("trial 1 never started")
        worker.send_signal(signum)
        out = worker.communicate(timeout=120)[0]
    finally:
        if worker.poll() is None:
            worker.kill()
            worker.wait()
    assert worker.returncode == 130, out
    assert "Run the same command again" in out
    study = load(url)
    trials = {t.number: t for t in study.get_trials(deepcopy=False)}
    assert states(study) == {TrialState.COMPLETE: 1, TrialState.FAIL: 1, TrialState.WAITING: 1}
    assert trials[1].state == TrialState.FAIL and trials[1].user_attrs["interrupted"]
    assert trials[2].user_attrs["retry_of"] == 1 and trials[2].system_attrs["fixed_params"] == trials[1].params
    assert count_trials(list(trials.values())) == (1, 0)

    # Running the same command again runs the interrupted trial's parameters, which completes the study.
    check(run_sweep(logs, "--pruner", "none", n_trials=2, budget=budget))
    study = load(url)
    trials = {t.number: t for t in study.get_trials(deepcopy=False)}
    assert states(study) == {TrialState.COMPLETE: 2, TrialState.FAIL: 1}
    assert trials[2].state == TrialState.COMPLETE and trials[2].params == trials[1].params
    assert count_trials(list(trials.values())) == (2, 0)
