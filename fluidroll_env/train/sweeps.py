"""Hyper-parameter sweeps with Optuna: ``python train.py --optimize``, on one machine or many.

A sweep is an Optuna study. Each trial samples the algorithm's search space
(`fluidroll_env.search_spaces`), trains an agent for ``-n`` env steps and is
scored by the mean return (distance rolled, m) of the deterministic policy over
``--eval-episodes`` seeded evaluation episodes, on envs separate from training's
(the same episodes for every trial: seeds 20,000 + j, the sweeps' part of the tuning
range of `fluidroll_env.util.seeds`; training envs are seeded from 1,000,000).
``--n-evaluations`` evaluations per trial, evenly spaced and the last one after
training, are reported to the pruner, which may stop a trial early (state PRUNED).

Storage. By default the study is the SQLite file
``<log_folder>/<algo>/optuna/<study>.db``, the study name ``<algo>-<env>``. Any
SQLAlchemy URL may be given instead; with a PostgreSQL server
(``postgresql://user:password@host/db``) workers on many machines share one
study by running the same command. Every worker joins the study if it exists.

Budget. ``--n-trials`` is the study's total across all workers, not each
worker's share: trials count once they have ended as COMPLETE, PRUNED or FAIL
(a trial that raised). Trials that did not end on their own do not count: a
trial stopped by Ctrl-C or SIGTERM, and one whose worker died (no heartbeat for
`GRACE_PERIOD` s), is marked FAIL and queued again with the same parameters. A
worker starts a trial only while the finished and running trials together are
fewer than ``--n-trials``; that check and the creation of the trial hold a lock
shared by all workers (a lock file beside an SQLite study, an advisory lock of a
PostgreSQL server), so that the workers together end exactly ``--n-trials``
trials. A worker whose remaining trials are all running elsewhere waits for
them, and takes over any that is queued again.

Results, under ``<log_folder>/<algo>/optuna/<study>/`` and written atomically
by every worker when it stops: ``best_hyperparams.yml`` (the best trial as an
entry of ``agents/hyperparams/<algo>.yml``), ``trials.md`` and ``trials.csv``
(every trial: number, state, value, duration, parameters), ``history.png``
(optimisation history) and ``importance.png`` (parameter importances).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import socket
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field

from ..util.seeds import sweep_seeds, training_seed
from .hyperparams import HyperparamError, eval_policy_kwargs, load_hyperparams, prepare_hyperparams
from .search_spaces import GROUPS, SEARCH_SPACES
from .storage import (
    GRACE_PERIOD,
    HEARTBEAT_INTERVAL,
    BudgetLock,
    make_storage,
    masked_url,
    requeue,
    sqlite_url,
    with_driver,
)
from .sweep_report import count_trials, file_entry, objective_name, write_results

__all__ = [
    "SweepConfig", "TrialInterrupted", "optimize", "write_results", "count_trials", "default_study_name",
    "storage_url", "sweep_folder", "main", "HEARTBEAT_INTERVAL", "GRACE_PERIOD",
]

WAIT_POLL = 2.0
"""Seconds between two looks at the study while this worker waits for others' running trials."""



class TrialInterrupted(Exception):
    """A trial stopped by Ctrl-C or SIGTERM before it ended; it is queued again."""


@dataclass
class SweepConfig:
    """Options of a sweep (the flags of ``train.py --optimize``)."""

    algo: str = "ppo"
    """Algorithm: ppo, sac, td3 or a2c."""
    env: str = "FluidRoll-v0"
    """A registered FluidRoll env id."""
    n_timesteps: int = -1
    """Env steps of training per trial (-1: the hyper-parameter file's n_timesteps)."""
    seed: int = 0
    """Seed of every trial's agent and training envs, and of the sampler."""
    n_envs: int = -1
    """Parallel training envs per trial (-1: the file's n_envs, except for PPO, whose space searches it)."""
    env_kwargs: dict = field(default_factory=dict)
    """Keyword arguments of the env (override the file's env_kwargs)."""
    hyperparams: dict = field(default_factory=dict)
    """Hyper-parameters fixed for every trial (not searched; override the file's)."""
    log_folder: str = "logs"
    """Root folder of the runs; the sweep lives in ``<log_folder>/<algo>/optuna/``."""
    eval_episodes: int = 10
    """Evaluation episodes per evaluation."""
    conf_file: str = ""
    """Hyper-parameter file giving the keys not searched (default: agents/hyperparams/<algo>.yml)."""
    preset: str = ""
    """The file's entry ``<env>@<preset>`` gives the keys not searched ('' : the plain ``<env>`` entry)."""
    device: str = "cpu"
    """Torch device."""
    verbose: int = 1
    """0: warnings only, 1: one line per trial and a summary."""
    n_trials: int = 20
    """Trials of the study in all, over every worker (see the module's docstring)."""
    n_jobs: int = 1
    """Trials this worker runs at once, in threads."""
    sampler: str = "tpe"
    """``tpe`` (Optuna's TPE, multivariate) or ``random``."""
    pruner: str = "median"
    """``median``, ``halving`` (successive halving) or ``none``."""
    n_startup_trials: int = 5
    """Trials sampled at random before TPE takes over, and finished before the median pruner prunes."""
    n_evaluations: int = 2
    """Evaluations per trial reported to the pruner, the last one after training (>= 1)."""
    trial_seconds: float = 0.0
    """A budget of CPU seconds of training per trial (> 0; the evaluations spaced in it, training also stops at
    ``n_timesteps``), instead of a budget of env steps (0)."""
    storage: str = ""
    """SQLAlchemy URL of the study ('' : SQLite file in the log folder; a bare path: that SQLite file)."""
    study_name: str = ""
    """Name of the study ('' : ``<algo>-<env>``)."""


def default_study_name(algo: str, env: str) -> str:
    """The study name used when none is given: ``<algo>-<env>``."""
    return f"{algo}-{env}"


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name) or "study"


def sweep_folder(log_folder: str, algo: str) -> str:
    """The folder of an algorithm's sweeps: ``<log_folder>/<algo>/optuna``."""
    return os.path.join(log_folder, algo, "optuna")


def storage_url(config: SweepConfig, study_name: str) -> str:
    """The storage URL of a sweep: ``config.storage``, or the default SQLite file in the log folder."""
    if config.storage and "://" in config.storage:
        return with_driver(config.storage)
    return sqlite_url(config.storage or os.path.join(sweep_folder(config.log_folder, config.algo),
                                                     f"{_safe_name(study_name)}.db"))


# -- one trial ------------------------------------------------------------------------------------------
class _FixedTrial:
    """A trial whose suggestions of fixed names return the fixed values, unrecorded.

    Names that only build a fixed key (``GROUPS``: the network of a fixed ``policy_kwargs``) are
    not searched either; their stand-in value is overridden by the fixed key.
    """

    def __init__(self, trial, fixed: dict):
        self.trial = trial
        self.fixed = fixed
        self.unused = {name for key, names in GROUPS.items() if key in fixed for name in names}

    def _skip(self, name: str):
        return name in self.fixed or name in self.unused

    def suggest_float(self, name, low, high, **kwargs):
        if self._skip(name):
            return self.fixed.get(name, low)
        return self.trial.suggest_float(name, low, high, **kwargs)

    def suggest_int(self, name, low, high, **kwargs):
        if self._skip(name):
            return self.fixed.get(name, low)
        return self.trial.suggest_int(name, low, high, **kwargs)

    def suggest_categorical(self, name, choices):
        if self._skip(name):
            return self.fixed.get(name, choices[0])
        return self.trial.suggest_categorical(name, choices)


def _json_safe(value):
    return json.loads(json.dumps(value, default=str))


class _Setup:
    """What every trial of this worker shares: the resolved options, the stop flag and the lock."""

    def __init__(self, config: SweepConfig, hyperparams_dir: str):
        from ..envs.registry import fluidroll_spec
        from .training import ALGOS

        if config.algo not in ALGOS:
            raise HyperparamError(f"unknown algorithm {config.algo!r}; choose one of {', '.join(ALGOS)}")
        fluidroll_spec(config.env)  # an unknown env id lists the registered ones, before any file is made
        if config.trial_seconds < 0:
            raise ValueError(f"--trial-seconds must be > 0 (or 0: a budget of env steps), got {config.trial_seconds}")
        for name in ("n_trials", "n_jobs", "n_evaluations", "eval_episodes"):
            if getattr(config, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(config, name)}")
        if config.trial_seconds > 0 and config.n_jobs > 1:
            # The budget is this process's CPU time: trials in threads of one process would share it.
            raise ValueError(f"--trial-seconds budgets each trial in CPU seconds of its process, so it needs "
                             f"--n-jobs 1 (got {config.n_jobs}); run several workers on the same --storage instead")
        if config.n_startup_trials < 0:
            raise ValueError(f"--n-startup-trials must be >= 0, got {config.n_startup_trials}")
        training_seed(config.seed)  # a negative seed has no training seeds
        sweep_seeds(config.eval_episodes)  # the trials' episodes must fit the sweeps' seed range
        if config.sampler not in ("tpe", "random"):
            raise ValueError(f"--sampler must be tpe or random, got {config.sampler!r}")
        if config.pruner not in ("median", "halving", "none"):
            raise ValueError(f"--pruner must be median, halving or none, got {config.pruner!r}")
        self.config = config
        self.conf_file = config.conf_file or os.path.join(hyperparams_dir, f"{config.algo}.yml")
        base = load_hyperparams(self.conf_file, config.env, config.preset)
        base.update(config.hyperparams)
        # Resolve once, so that a malformed file or fixed value fails before any trial.
        prepared = prepare_hyperparams(dict(base), config.algo, source=f"{self.conf_file} [{config.env}]")
        self.n_envs = config.n_envs if config.n_envs > 0 else prepared["n_envs"]
        self.n_timesteps = config.n_timesteps if config.n_timesteps > 0 else prepared["n_timesteps"]
        env_kwargs = {**prepared["env_kwargs"], **config.env_kwargs}
        base.update(n_envs=self.n_envs, n_timesteps=self.n_timesteps)
        base.pop("env_kwargs", None)
        if env_kwargs:
            base["env_kwargs"] = env_kwargs
        self.base = base
        self.fixed = dict(config.hyperparams)
        # The spaces that search n_envs (PPO's) do so unless --n-envs or --hyperparams n_envs fixes it.
        self.space_n_envs = self.n_envs if config.n_envs > 0 or "n_envs" in self.fixed else -1
        self.study_name = config.study_name or default_study_name(config.algo, config.env)
        self.url = storage_url(config, self.study_name)
        self.folder = os.path.join(sweep_folder(config.log_folder, config.algo), _safe_name(self.study_name))
        self.stop = threading.Event()
        self.worker = f"{socket.gethostname()}:{os.getpid()}"
        self.log = None
        """Where each trial reports its evaluations as they come (``optimize``'s ``log`` when verbose)."""

    def make_sampler(self, seed: int):
        import optuna

        if self.config.sampler == "random":
            return optuna.samplers.RandomSampler(seed=seed)
        return optuna.samplers.TPESampler(n_startup_trials=self.config.n_startup_trials, seed=seed,
                                          multivariate=True, constant_liar=True)

    def make_pruner(self):
        import optuna

        if self.config.pruner == "median":
            return optuna.pruners.MedianPruner(n_startup_trials=self.config.n_startup_trials,
                                               n_warmup_steps=self.config.n_evaluations // 3)
        if self.config.pruner == "halving":
            return optuna.pruners.SuccessiveHalvingPruner(min_resource=1, reduction_factor=3)
        return optuna.pruners.NopPruner()


KEPT_POLICY_KEYS = ("residual", "residual_scale")
"""``policy_kwargs`` keys of a hyper-parameter file that no search space builds (a residual policy's controller
and largest correction): a searched ``policy_kwargs`` keeps the file's values of them."""


def _with_file_policy_keys(sampled: dict, base: dict) -> dict:
    """``sampled`` with the ``KEPT_POLICY_KEYS`` of the file's ``policy_kwargs`` (``base``'s) put in front of a
    searched ``policy_kwargs``."""
    searched, written = sampled.get("policy_kwargs"), base.get("policy_kwargs")
    if not isinstance(searched, str) or not isinstance(written, str) or not searched.startswith("dict("):
        return sampled
    kept = {k: v for k, v in eval_policy_kwargs(written).items() if k in KEPT_POLICY_KEYS}
    if not kept:
        return sampled
    front = ", ".join(f"{k}={v!r}" for k, v in kept.items())
    return {**sampled, "policy_kwargs": f"dict({front}, {searched[len('dict('):]}"}


def _objective(trial, setup: _Setup, thread: int) -> float:
    """Train one trial's agent; returns its mean evaluation return (in the task's unit) after ``n_timesteps`` steps."""
    import numpy as np
    import optuna
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor

    from ..util.seeds import SWEEP_SEEDS
    from .callbacks import PeriodicEvaluation
    from .training import algorithm_classes, normalized, policy_envs, stacked
    from .wrappers import resolve_policy

    config = setup.config
    trial.set_user_attr("worker", setup.worker if setup.config.n_jobs == 1 else f"{setup.worker}/{thread}")

    class TrialEvaluation(PeriodicEvaluation):
        """The periodic evaluations before the end of training; the last one runs after it.

        With a budget of CPU seconds they are spaced in CPU time, and training stops when it is spent."""

        def _on_step(self) -> bool:
            if self.num_timesteps >= setup.n_timesteps:
                return True
            if config.trial_seconds <= 0:
                return super()._on_step()
            used = time.process_time() - self._cpu0
            if used >= config.trial_seconds:
                return False
            if used >= (len(self.timesteps) + 1) * config.trial_seconds / config.n_evaluations:
                return self.evaluate()
            return True

    class StopOnRequest(BaseCallback):
        """Stops training once the worker is asked to stop (Ctrl-C, SIGTERM)."""

        def _on_step(self) -> bool:
            return not setup.stop.is_set()

    state = {"index": 0, "final": False, "pruned": False}
    unit = objective_name(config.env)[1]
    unit = f" {unit}" if unit else ""

    def on_result(mean: float, num_timesteps: int) -> bool:
        state["index"] += 1
        trial.report(mean, state["index"])
        if setup.log is not None:
            setup.log(f"Trial {trial.number}: evaluation {state['index']} of {config.n_evaluations} after "
                      f"{num_timesteps:,} steps: mean return {mean:.4f}{unit}", flush=True)
        if not state["final"] and trial.should_prune():
            state["pruned"] = True
            return False
        return True

    venv = eval_env = None
    try:
        sampled = _with_file_policy_keys(SEARCH_SPACES[config.algo](_FixedTrial(trial, setup.fixed),
                                                                    setup.space_n_envs), setup.base)
        entry = file_entry({**setup.base, **sampled, **setup.fixed})
        n_envs = int(entry["n_envs"])
        trial.set_user_attr("hyperparams", _json_safe(dict(entry)))
        prepared = prepare_hyperparams(dict(entry), config.algo, source=f"trial {trial.number}")
        # The policies of agents/hyperparams' other files (privileged, residual, teacher) see the envs
        # through their wrappers, as in training; the sweep's episodes seed the evaluation's estimators.
        policy, needs = resolve_policy(prepared["policy"], config.algo, prepared["algo_kwargs"].get("policy_kwargs"),
                                       f"trial {trial.number}")
        torch.set_num_threads(1)
        env_seed = training_seed(config.seed, n_envs)
        venv, eval_env = policy_envs(config.env, n_envs, env_seed, config.eval_episodes, SWEEP_SEEDS.start,
                                     prepared["env_kwargs"], needs)
        venv = VecMonitor(venv)
        venv, eval_env = normalized(venv, eval_env, prepared["normalize"])
        venv, eval_env = stacked(venv, eval_env, prepared["frame_stack"])
        model = algorithm_classes()[config.algo](policy, venv, seed=config.seed, device=config.device,
                                                 verbose=0, **prepared["algo_kwargs"])
        venv.seed(env_seed)  # SB3 seeded the envs with the agent's seed: back to the training range
        evaluation = TrialEvaluation(
            eval_env, eval_every=max(1, setup.n_timesteps // config.n_evaluations), n_episodes=config.eval_episodes,
            seed=SWEEP_SEEDS.start, run_dir=None, on_result=on_result,
        )
        model.learn(setup.n_timesteps, callback=[evaluation, StopOnRequest()])
        trial.set_user_attr("cpu_seconds", round(time.process_time() - evaluation._cpu0, 2))
        if setup.stop.is_set():
            trial.set_user_attr("interrupted", True)
            raise TrialInterrupted(f"trial {trial.number} stopped at step {model.num_timesteps:,}")
        trial.set_user_attr("num_timesteps", int(model.num_timesteps))
        if state["pruned"]:
            raise optuna.TrialPruned(f"pruned after evaluation {state['index']} at step {model.num_timesteps:,}")
        state["final"] = True
        evaluation.num_timesteps = model.num_timesteps
        evaluation.evaluate()
        value = float(evaluation.last_mean)
        if not np.isfinite(value):
            raise ValueError(f"the evaluation return is {value}")
        return value
    except (optuna.TrialPruned, TrialInterrupted):
        raise
    except Exception as exc:
        trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:1000])
        raise
    finally:
        for env in (venv, eval_env):
            if env is not None:
                env.close()


# -- the worker -----------------------------------------------------------------------------------------
def _open_study(setup: _Setup, storage):
    import optuna

    for attempt in range(5):
        try:
            return optuna.create_study(study_name=setup.study_name, storage=storage, direction="maximize",
                                       sampler=setup.make_sampler(setup.config.seed), pruner=setup.make_pruner(),
                                       load_if_exists=True)
        except optuna.exceptions.DuplicatedStudyError:  # created by another worker meanwhile
            if attempt == 4:
                raise
            time.sleep(0.2)
    raise AssertionError("unreachable")


def _check_study(study, setup: _Setup, log) -> None:
    """Record the sweep's settings on a new study; refuse a study of another algorithm or env."""
    attrs = study.user_attrs
    mine = {"algo": setup.config.algo, "env": setup.config.env, "n_timesteps": setup.n_timesteps,
            "trial_seconds": setup.config.trial_seconds, "preset": setup.config.preset,
            "n_envs": setup.n_envs, "fixed": _json_safe(setup.fixed), "eval_episodes": setup.config.eval_episodes}
    if not attrs.get("algo"):
        # "algo" goes last: another worker that sees it sees every other setting too
        for key in [k for k in mine if k != "algo"] + ["algo"]:
            study.set_user_attr(key, mine[key])
        return
    for key in ("algo", "env"):
        if attrs.get(key) != mine[key]:
            raise ValueError(f"study {setup.study_name!r} is a sweep of {attrs.get('algo')} on {attrs.get('env')}, "
                             f"not of {mine['algo']} on {mine['env']}; choose another --study-name")
    for key in ("n_timesteps", "trial_seconds", "n_envs", "fixed", "eval_episodes"):
        if key in attrs and attrs[key] != mine[key]:
            log(f"warning: study {setup.study_name!r} was started with {key} = {attrs[key]!r}, "
                f"this worker uses {mine[key]!r}")


def _next_trial(study, setup: _Setup, lock: BudgetLock, thread: int) -> bool:
    """Run the study's next trial if the budget allows; returns False once the study has its trials."""
    held = [True]

    def objective(trial):
        lock.release()  # the trial exists: the other workers may count it now
        held[0] = False
        return _objective(trial, setup, thread)

    finished = []
    lock.acquire()
    try:
        import optuna

        optuna.storages.fail_stale_trials(study)
        trials = study.get_trials(deepcopy=False)
        ended, running = count_trials(trials)
        if ended >= setup.config.n_trials:
            return False
        if ended + running >= setup.config.n_trials:
            lock.release()
            held[0] = False
            setup.stop.wait(WAIT_POLL)  # the last trials run elsewhere; one may be queued again
            return True
        # A seed per trial: reproducible alone, different for every trial of concurrent workers.
        study.sampler = setup.make_sampler(setup.config.seed + len(trials))
        study.optimize(objective, n_trials=1, catch=(Exception,), callbacks=[lambda s, t: finished.append(t)])
    finally:
        if held[0]:
            lock.release()
    if finished and finished[0].user_attrs.get("interrupted"):
        requeue(study, finished[0])
    return True


def _worker(setup: _Setup, storage, lock: BudgetLock, thread: int, errors: list) -> None:
    """Run trials until the study has ``n_trials`` ended ones, or until asked to stop."""
    import optuna

    try:
        study = optuna.load_study(study_name=setup.study_name, storage=storage,
                                  sampler=setup.make_sampler(setup.config.seed), pruner=setup.make_pruner())
        while not setup.stop.is_set() and _next_trial(study, setup, lock, thread):
            pass
    except BaseException as exc:  # noqa: BLE001 - reported by the main thread
        errors.append(exc)
        setup.stop.set()


# -- the sweep ------------------------------------------------------------------------------------------
def optimize(config: SweepConfig, hyperparams_dir: str, log=print) -> dict:
    """Run this worker's part of the sweep ``config`` describes, then write the results.

    Returns a summary: ``study_name``, ``storage`` (password hidden), ``folder``, ``paths`` (of the
    results), ``best`` (``{"number", "value", "params"}`` or None), ``ended``, ``n_trials`` and
    ``interrupted``. Ctrl-C and SIGTERM stop the running trials (they are queued again) and return.
    """
    import optuna

    from .training import stop_signals, unchecked_distributions

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.INFO if config.verbose > 0 else optuna.logging.WARNING)
    setup = _Setup(config, hyperparams_dir)
    if config.verbose > 0:
        setup.log = log
    storage = make_storage(setup.url)
    study = _open_study(setup, storage)
    _check_study(study, setup, log)
    lock = BudgetLock(setup.url, setup.study_name)
    if not lock.shared:
        log("warning: workers on this storage do not share a lock; together they may run up to one trial "
            "more per worker than --n-trials")
    ended, running = count_trials(study.get_trials(deepcopy=False))
    budget = f"{setup.n_timesteps:,} steps"
    if config.trial_seconds > 0:
        budget = f"{config.trial_seconds:g} CPU seconds (at most {setup.n_timesteps:,} steps)"
    envs = setup.n_envs if setup.space_n_envs > 0 or config.algo not in ("ppo", "ppo_lstm") else "searched"
    if config.verbose > 0:
        log(f"Sweep {setup.study_name!r} ({config.algo.upper()} on {config.env}, {budget} per "
            f"trial, {envs} envs) in {masked_url(setup.url)}: {ended} of {config.n_trials} trials ended, "
            f"{running} running elsewhere", flush=True)

    errors: list = []
    threads = [threading.Thread(target=_worker, args=(setup, storage, lock, i, errors), daemon=True,
                                name=f"sweep-worker-{i}") for i in range(config.n_jobs)]
    # A signal only sets flags: an exception raised into Thread.join can leave a thread that still runs
    # marked as ended (CPython 3.11), and the interpreter would then exit under a trial's feet.
    signalled = threading.Event()  # setup.stop is also set by a worker that fails

    def stop(signum, frame):
        signalled.set()
        setup.stop.set()

    with stop_signals(stop), unchecked_distributions():
        for t in threads:
            t.start()
        told = False
        while True:
            alive = any(t.is_alive() for t in threads)
            if signalled.is_set() and not told:
                told = True
                log("Stopping: the running trials are marked failed and queued again ...", flush=True)
            if not alive:
                break
            for t in threads:
                t.join(0.2)
    interrupted = signalled.is_set()
    lock.close()
    unexpected = [e for e in errors if not isinstance(e, KeyboardInterrupt)]
    trials = study.get_trials(deepcopy=False)
    ended, running = count_trials(trials)
    paths = write_results(study, setup.folder, config.env, config.algo, config.eval_episodes)
    try:
        best = study.best_trial
        best = {"number": best.number, "value": float(best.value), "params": dict(best.params)}
    except ValueError:
        best = None
    if unexpected:
        raise unexpected[0]
    return {"study_name": setup.study_name, "storage": masked_url(setup.url), "folder": setup.folder, "paths": paths,
            "best": best, "ended": ended, "n_trials": config.n_trials, "interrupted": interrupted}


def config_from_args(args) -> SweepConfig:
    """A `SweepConfig` from ``train.py``'s parsed arguments."""
    from .hyperparams import parse_key_values, with_params_file

    names = {f.name for f in dataclasses.fields(SweepConfig)}
    values = {k: v for k, v in vars(args).items() if k in names and k not in ("env_kwargs", "hyperparams")}
    env_kwargs = with_params_file(parse_key_values(args.env_kwargs, "--env-kwargs"), getattr(args, "params_file", ""))
    return SweepConfig(**values, env_kwargs=env_kwargs, hyperparams=parse_key_values(args.hyperparams, "--hyperparams"))


def main(args, hyperparams_dir: str) -> int:
    """``train.py --optimize``: run the sweep, print where its results are; returns the exit status.

    0: the study has its trials and a best one; 1: no trial completed; 2: bad options;
    130: interrupted (run the same command again to continue).
    """
    os.environ.setdefault("MPLBACKEND", "Agg")
    if getattr(args, "trained_agent", ""):
        print("train.py: error: --optimize trains new agents; it cannot continue a run (-i)", file=sys.stderr)
        return 2
    try:
        config = config_from_args(args)
        summary = optimize(config, hyperparams_dir)
    except (HyperparamError, ValueError, FileNotFoundError) as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    folder = summary["folder"]
    if summary["interrupted"]:
        print(f"Interrupted with {summary['ended']} of {summary['n_trials']} trials ended; the study is kept in "
              f"{summary['storage']}. Run the same command again to continue.")
    best = summary["best"]
    if best is None:
        print(f"No trial has completed; see {os.path.join(folder, 'trials.md')}")
        return 130 if summary["interrupted"] else 1
    if config.verbose > 0:
        print(f"Best trial {best['number']}: mean return {best['value']:.4f} m")
        print(f"Results in {folder}/: best_hyperparams.yml (paste into agents/hyperparams/{config.algo}.yml), "
              f"trials.md, trials.csv, history.png, importance.png")
        with contextlib.suppress(OSError, KeyError):
            with open(summary["paths"]["yml"], encoding="utf-8") as f:
                print(f.read(), end="")
    return 130 if summary["interrupted"] else 0
