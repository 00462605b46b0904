"""Hyper-parameter sweeps with Optuna: ``python train.py --optimize``, on one machine or many.

A sweep is an Optuna study. Each trial samples the algorithm's search space
(`fluidroll_env.search_spaces`), trains an agent for ``-n`` env steps and is
scored by the mean return (distance rolled, m) of the deterministic policy over
``--eval-episodes`` seeded evaluation episodes, on envs separate from training's
(the same episodes for every trial). ``--n-evaluations`` evaluations per trial,
evenly spaced and the last one after training, are reported to the pruner,
which may stop a trial early (state PRUNED).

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
import csv
import dataclasses
import hashlib
import io
import json
import os
import re
import socket
import sys
import threading
import time
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field

import yaml

from .atomic import atomic_save, write_text
from .hyperparams import HyperparamError, load_hyperparams, prepare_hyperparams
from .search_spaces import GROUPS, SEARCH_SPACES

__all__ = [
    "SweepConfig", "TrialInterrupted", "optimize", "write_results", "count_trials", "default_study_name",
    "storage_url", "sweep_folder", "main", "HEARTBEAT_INTERVAL", "GRACE_PERIOD",
]

HEARTBEAT_INTERVAL = 30
"""Seconds between two heartbeats of a running trial in the storage."""
GRACE_PERIOD = 120
"""Seconds without a heartbeat after which a running trial is taken as dead, failed and queued again."""
WAIT_POLL = 2.0
"""Seconds between two looks at the study while this worker waits for others' running trials."""

TARGET_NAME = "Mean return (m)"
"""The objective's name on the plots."""
ZOO_ORDER = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs")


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
    """Parallel training envs per trial (-1: the file's n_envs)."""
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
        return _with_driver(config.storage)
    path = config.storage or os.path.join(sweep_folder(config.log_folder, config.algo), f"{_safe_name(study_name)}.db")
    path = os.path.abspath(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    return f"sqlite:///{path}"


def _with_driver(url: str) -> str:
    """``url`` with a PostgreSQL driver that is installed when it names none (``postgresql://``,
    ``postgres://``): psycopg (version 3), else psycopg2. Other URLs are returned as they are."""
    import importlib.util

    scheme, _, rest = url.partition("://")
    if scheme not in ("postgresql", "postgres"):
        return url
    for module in ("psycopg", "psycopg2"):
        if importlib.util.find_spec(module) is not None:
            return f"postgresql+{module}://{rest}"
    raise ValueError("a PostgreSQL storage needs a driver: pip install -e '.[optimize]' (it installs psycopg)")


def _masked(url: str) -> str:
    """``url`` without its password, for messages."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return re.sub(r"://([^:/@]*):[^@]*@", r"://\1:***@", url)


# -- the budget ---------------------------------------------------------------------------------------
def count_trials(trials) -> tuple[int, int]:
    """``(ended, running)`` of a study's trials.

    ``ended`` counts towards ``--n-trials``: COMPLETE, PRUNED, and FAIL unless the trial was
    interrupted or queued again (``user_attrs['interrupted']``, or another trial's
    ``user_attrs['retry_of']`` names it). ``running`` counts RUNNING trials.
    """
    from optuna.trial import TrialState

    retried = {t.user_attrs.get("retry_of") for t in trials}
    ended = running = 0
    for t in trials:
        if t.state in (TrialState.COMPLETE, TrialState.PRUNED):
            ended += 1
        elif t.state == TrialState.FAIL:
            ended += not (t.user_attrs.get("interrupted") or t.number in retried)
        elif t.state == TrialState.RUNNING:
            running += 1
    return ended, running


def _requeue(study, trial) -> None:
    """Queue a trial that did not end on its own again, with the same parameters (``retry_of`` names it)."""
    study.enqueue_trial(dict(trial.params), user_attrs={"retry_of": trial.number})


class _BudgetLock:
    """Serialises "count the trials, then create the next one" over this worker's threads and all workers.

    SQLite: ``flock`` on ``<database>.lock``. PostgreSQL: a session advisory lock keyed by the study
    name (released by the server if the worker dies). Other storages: this process's threads only.
    """

    def __init__(self, url: str, study_name: str):
        self._threads = threading.Lock()
        self._file = None
        self._conn = None
        self.shared = True
        self._key = int.from_bytes(hashlib.sha256(f"fluidroll-sweep:{study_name}".encode()).digest()[:8],
                                   "big", signed=True)
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
        if parsed.get_backend_name() == "sqlite":
            database = parsed.database or ""
            if database and database != ":memory:" and not database.startswith("file:"):
                self._file = open(os.path.abspath(database) + ".lock", "a+")  # noqa: SIM115 - held for the run
        elif parsed.get_backend_name() == "postgresql":
            from sqlalchemy import create_engine
            from sqlalchemy.pool import NullPool

            engine = create_engine(url, poolclass=NullPool)
            self._conn = engine.connect().execution_options(isolation_level="AUTOCOMMIT")
        else:
            self.shared = False

    def acquire(self) -> None:
        self._threads.acquire()
        try:
            if self._file is not None:
                import fcntl

                fcntl.flock(self._file.fileno(), fcntl.LOCK_EX)
            elif self._conn is not None:
                from sqlalchemy import text

                self._conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": self._key})
        except BaseException:
            self._threads.release()
            raise

    def release(self) -> None:
        try:
            if self._file is not None:
                import fcntl

                fcntl.flock(self._file.fileno(), fcntl.LOCK_UN)
            elif self._conn is not None:
                from sqlalchemy import text

                self._conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": self._key})
        finally:
            self._threads.release()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
        if self._conn is not None:
            self._conn.close()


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


def _file_entry(entry: dict) -> OrderedDict:
    """A hyper-parameter entry in the files' order: the zoo's keys, the rest sorted, policy_kwargs last."""
    out = OrderedDict((k, entry[k]) for k in ZOO_ORDER if k in entry)
    for key in sorted(k for k in entry if k not in out and k != "policy_kwargs"):
        out[key] = entry[key]
    if "policy_kwargs" in entry:
        out["policy_kwargs"] = entry["policy_kwargs"]
    return out


def _json_safe(value):
    return json.loads(json.dumps(value, default=str))


class _Setup:
    """What every trial of this worker shares: the resolved options, the stop flag and the lock."""

    def __init__(self, config: SweepConfig, hyperparams_dir: str):
        from . import fluidroll_spec
        from .training import ALGOS

        if config.algo not in ALGOS:
            raise HyperparamError(f"unknown algorithm {config.algo!r}; choose one of {', '.join(ALGOS)}")
        fluidroll_spec(config.env)  # an unknown env id lists the registered ones, before any file is made
        for name in ("n_trials", "n_jobs", "n_evaluations", "eval_episodes"):
            if getattr(config, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(config, name)}")
        if config.n_startup_trials < 0:
            raise ValueError(f"--n-startup-trials must be >= 0, got {config.n_startup_trials}")
        if config.sampler not in ("tpe", "random"):
            raise ValueError(f"--sampler must be tpe or random, got {config.sampler!r}")
        if config.pruner not in ("median", "halving", "none"):
            raise ValueError(f"--pruner must be median, halving or none, got {config.pruner!r}")
        self.config = config
        self.conf_file = config.conf_file or os.path.join(hyperparams_dir, f"{config.algo}.yml")
        base = load_hyperparams(self.conf_file, config.env)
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
        self.study_name = config.study_name or default_study_name(config.algo, config.env)
        self.url = storage_url(config, self.study_name)
        self.folder = os.path.join(sweep_folder(config.log_folder, config.algo), _safe_name(self.study_name))
        self.stop = threading.Event()
        self.worker = f"{socket.gethostname()}:{os.getpid()}"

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


def _objective(trial, setup: _Setup, thread: int) -> float:
    """Train one trial's agent; returns the mean evaluation return (m) after ``n_timesteps`` steps."""
    import numpy as np
    import optuna
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from .callbacks import PeriodicEvaluation
    from .sb3 import make_sb3_env
    from .training import EVAL_SEED_OFFSET, _algos, normalized

    config = setup.config
    trial.set_user_attr("worker", setup.worker if setup.config.n_jobs == 1 else f"{setup.worker}/{thread}")

    class TrialEvaluation(PeriodicEvaluation):
        """The periodic evaluations before the end of training; the last one runs after it."""

        def _on_step(self) -> bool:
            if self.num_timesteps >= setup.n_timesteps:
                return True
            return super()._on_step()

    class StopOnRequest(BaseCallback):
        """Stops training once the worker is asked to stop (Ctrl-C, SIGTERM)."""

        def _on_step(self) -> bool:
            return not setup.stop.is_set()

    state = {"index": 0, "final": False, "pruned": False}

    def on_result(mean: float, num_timesteps: int) -> bool:
        state["index"] += 1
        trial.report(mean, state["index"])
        if not state["final"] and trial.should_prune():
            state["pruned"] = True
            return False
        return True

    venv = eval_env = None
    try:
        sampled = SEARCH_SPACES[config.algo](_FixedTrial(trial, setup.fixed), setup.n_envs)
        entry = _file_entry({**setup.base, **sampled, **setup.fixed})
        trial.set_user_attr("hyperparams", _json_safe(dict(entry)))
        prepared = prepare_hyperparams(dict(entry), config.algo, source=f"trial {trial.number}")
        torch.set_num_threads(1)
        env_kwargs = prepared["env_kwargs"]
        venv = make_sb3_env(config.env, num_envs=setup.n_envs, seed=config.seed, **env_kwargs)
        eval_env = make_sb3_env(config.env, num_envs=config.eval_episodes, **env_kwargs)
        venv, eval_env = normalized(venv, eval_env, prepared["normalize"])
        model = _algos()[config.algo](prepared["policy"], venv, seed=config.seed, device=config.device, verbose=0,
                                      **prepared["algo_kwargs"])
        evaluation = TrialEvaluation(
            eval_env, eval_every=max(1, setup.n_timesteps // config.n_evaluations), n_episodes=config.eval_episodes,
            seed=config.seed + EVAL_SEED_OFFSET, run_dir=None, on_result=on_result,
        )
        model.learn(setup.n_timesteps, callback=[evaluation, StopOnRequest()])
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


def _make_storage(url: str, heartbeat_interval: int = HEARTBEAT_INTERVAL, grace_period: int = GRACE_PERIOD):
    """Optuna's RDB storage at ``url``, with heartbeats; a trial whose worker died is failed and queued again."""
    import optuna

    engine_kwargs = {"pool_pre_ping": True}
    if url.startswith("sqlite"):
        engine_kwargs = {"connect_args": {"timeout": 60}}
    last = None
    for _ in range(5):  # workers starting together may race to create the tables
        try:
            return optuna.storages.RDBStorage(
                url, engine_kwargs=engine_kwargs, heartbeat_interval=heartbeat_interval, grace_period=grace_period,
                heartbeat_stale_trial_callback=_requeue,
            )
        except ModuleNotFoundError as exc:
            raise ValueError(f"storage {_masked(url)} needs the module {exc.name!r}: "
                             f"pip install -e '.[optimize]'") from None
        except Exception as exc:  # noqa: BLE001 - retried, then reported
            if "No module named" in str(exc):
                raise ValueError(f"storage {_masked(url)}: {exc}; pip install -e '.[optimize]'") from None
            last = exc
            time.sleep(0.5)
    raise ValueError(f"cannot open the storage {_masked(url)}: {last}")


def _check_study(study, setup: _Setup, log) -> None:
    """Record the sweep's settings on a new study; refuse a study of another algorithm or env."""
    attrs = study.user_attrs
    mine = {"algo": setup.config.algo, "env": setup.config.env, "n_timesteps": setup.n_timesteps,
            "n_envs": setup.n_envs, "fixed": _json_safe(setup.fixed), "eval_episodes": setup.config.eval_episodes}
    if not attrs.get("algo"):
        for key, value in mine.items():
            study.set_user_attr(key, value)
        return
    for key in ("algo", "env"):
        if attrs.get(key) != mine[key]:
            raise ValueError(f"study {setup.study_name!r} is a sweep of {attrs.get('algo')} on {attrs.get('env')}, "
                             f"not of {mine['algo']} on {mine['env']}; choose another --study-name")
    for key in ("n_timesteps", "n_envs", "fixed", "eval_episodes"):
        if key in attrs and attrs[key] != mine[key]:
            log(f"warning: study {setup.study_name!r} was started with {key} = {attrs[key]!r}, "
                f"this worker uses {mine[key]!r}")


def _next_trial(study, setup: _Setup, lock: _BudgetLock, thread: int) -> bool:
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
        _requeue(study, finished[0])
    return True


def _worker(setup: _Setup, storage, lock: _BudgetLock, thread: int, errors: list) -> None:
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


# -- results --------------------------------------------------------------------------------------------
class _Dumper(yaml.SafeDumper):
    """YAML in the style of agents/hyperparams: strings quoted, ``policy_kwargs`` in double quotes."""


def _represent_str(dumper, value):
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"' if "(" in value else "'")


class _Key(str):
    """A mapping key, written plain."""


_Dumper.add_representer(str, _represent_str)
_Dumper.add_representer(_Key, lambda dumper, value: dumper.represent_scalar("tag:yaml.org,2002:str", str(value)))


def _duration(trial) -> float | None:
    if trial.datetime_start is None or trial.datetime_complete is None:
        return None
    return (trial.datetime_complete - trial.datetime_start).total_seconds()


def _note(trial, retried_by: dict) -> str:
    parts = []
    if "retry_of" in trial.user_attrs:
        parts.append(f"retry of #{trial.user_attrs['retry_of']}")
    if trial.user_attrs.get("interrupted"):
        parts.append("interrupted")
    if trial.number in retried_by:
        parts.append(f"queued again as #{retried_by[trial.number]}")
    if trial.state.name == "PRUNED" and trial.intermediate_values:
        parts.append(f"pruned after evaluation {max(trial.intermediate_values)}")
    if "error" in trial.user_attrs:
        parts.append(trial.user_attrs["error"])
    return "; ".join(parts)


def _placeholder(ax_text: str):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 2.4))
    ax.axis("off")
    ax.text(0.5, 0.5, ax_text, ha="center", va="center", wrap=True)
    return fig


def _save_figure(fig, path: str) -> None:
    import matplotlib.pyplot as plt

    try:
        fig.tight_layout()
        atomic_save(lambda p: fig.savefig(p, format="png", dpi=110), path)
    finally:
        plt.close(fig)


def write_results(study, folder: str, env_id: str, algo: str, eval_episodes: int | None = None) -> dict:
    """Write the sweep's results into ``folder`` (atomically); returns their paths.

    ``best_hyperparams.yml`` only once a trial has completed; the plots say so when they cannot be drawn.
    """
    import optuna
    from optuna.trial import TrialState

    os.makedirs(folder, exist_ok=True)
    trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    retried_by = {t.user_attrs["retry_of"]: t.number for t in trials if "retry_of" in t.user_attrs}
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    names = sorted({name for t in trials for name in t.params})
    paths = {}

    # The table of trials.
    header = ["number", "state", "value", "duration_s", "worker", *(f"params_{n}" for n in names), "note"]
    rows = []
    for t in trials:
        duration = _duration(t)
        rows.append([t.number, t.state.name, "" if t.value is None else repr(float(t.value)),
                     "" if duration is None else f"{duration:.1f}", t.user_attrs.get("worker", ""),
                     *(_cell(t.params[n]) if n in t.params else "" for n in names), _note(t, retried_by)])
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    paths["csv"] = os.path.join(folder, "trials.csv")
    write_text(paths["csv"], buffer.getvalue())

    ended, running = count_trials(trials)
    counts = {s.name: sum(t.state == s for t in trials) for s in TrialState if any(t.state == s for t in trials)}
    best = max(complete, key=lambda t: t.value) if complete else None
    attrs = study.user_attrs
    lines = [
        f"# Sweep `{study.study_name}`",
        "",
        f"{algo.upper()} on `{env_id}`: objective = mean return (m, distance rolled) of the deterministic "
        f"policy over {attrs.get('eval_episodes', eval_episodes)} evaluation episodes after "
        f"{_steps(attrs.get('n_timesteps'))} env steps ({attrs.get('n_envs', '?')} envs); maximised.",
        "",
        f"Trials: {len(trials)} ({', '.join(f'{v} {k.lower()}' for k, v in counts.items()) or 'none'}); "
        f"{ended} count towards the budget, {running} running.",
        "",
    ]
    if best is not None:
        lines += [f"Best: trial {best.number}, mean return {best.value:.4f} m "
                  f"([best_hyperparams.yml](best_hyperparams.yml)).", ""]
    else:
        lines += ["No trial has completed yet.", ""]
    lines += ["![optimisation history](history.png) ![parameter importances](importance.png)", "",
              "| # | state | value (m) | duration (s) | parameters | note |", "| --- | --- | --- | --- | --- | --- |"]
    for t in trials:
        duration = _duration(t)
        params = ", ".join(f"{k}={_short(v)}" for k, v in sorted(t.params.items()))
        value = "" if t.value is None else f"{t.value:.4f}"
        note = _note(t, retried_by).replace("|", "\\|")
        lines.append(f"| {t.number} | {t.state.name} | {value} | {'' if duration is None else f'{duration:.1f}'} "
                     f"| {params} | {note} |")
    paths["md"] = os.path.join(folder, "trials.md")
    write_text(paths["md"], "\n".join(lines) + "\n")

    # The plots.
    from optuna.visualization import matplotlib as ovm

    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(max(verbosity, optuna.logging.ERROR))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if complete:
                fig = ovm.plot_optimization_history(study, target_name=TARGET_NAME).figure
            else:
                fig = _placeholder("Optimisation history: no trial has completed yet.")
        except Exception as exc:  # noqa: BLE001 - a plot must not lose the rest of the results
            fig = _placeholder(f"Optimisation history could not be drawn: {exc}")
        paths["history"] = os.path.join(folder, "history.png")
        _save_figure(fig, paths["history"])

        varying = {n for n in names if len({repr(t.params.get(n)) for t in complete}) > 1}
        if len(complete) < 2 or not varying:
            fig = _placeholder(f"Parameter importances need at least 2 completed trials with different "
                               f"parameters; the study has {len(complete)} completed.")
        else:
            try:
                fig = ovm.plot_param_importances(study, target_name=TARGET_NAME).figure
            except Exception as exc:  # noqa: BLE001
                fig = _placeholder(f"Parameter importances could not be computed: {exc}")
        paths["importance"] = os.path.join(folder, "importance.png")
        _save_figure(fig, paths["importance"])
    optuna.logging.set_verbosity(verbosity)

    if best is not None:
        entry = best.user_attrs.get("hyperparams")
        if entry:
            steps = entry.get("n_timesteps", attrs.get("n_timesteps"))
            comment = (
                f"# Best trial of the sweep {study.study_name}: trial {best.number}, mean return {best.value:.4f} m\n"
                f"# ({attrs.get('eval_episodes', eval_episodes)} deterministic episodes after {int(steps):,} steps; "
                f"{len(complete)} of {len(trials)} trials complete).\n"
                f"# Paste into agents/hyperparams/{algo}.yml in place of its {env_id} entry.\n"
            )
            body = {_Key(env_id): {_Key(k): v for k, v in _file_entry(entry).items()}}
            text = comment + yaml.dump(body, Dumper=_Dumper, sort_keys=False,
                                       default_flow_style=None, width=1000)
            paths["yml"] = os.path.join(folder, "best_hyperparams.yml")
            write_text(paths["yml"], text)
    return paths


def _cell(value) -> str:
    return value if isinstance(value, str) else repr(value)


def _steps(value) -> str:
    return f"{int(value):,}" if isinstance(value, (int, float)) else "?"


def _short(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


# -- the sweep ------------------------------------------------------------------------------------------
def optimize(config: SweepConfig, hyperparams_dir: str, log=print) -> dict:
    """Run this worker's part of the sweep ``config`` describes, then write the results.

    Returns a summary: ``study_name``, ``storage`` (password hidden), ``folder``, ``paths`` (of the
    results), ``best`` (``{"number", "value", "params"}`` or None), ``ended``, ``n_trials`` and
    ``interrupted``. Ctrl-C and SIGTERM stop the running trials (they are queued again) and return.
    """
    import optuna

    from .training import _stop_signals

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.INFO if config.verbose > 0 else optuna.logging.WARNING)
    setup = _Setup(config, hyperparams_dir)
    storage = _make_storage(setup.url)
    study = _open_study(setup, storage)
    _check_study(study, setup, log)
    lock = _BudgetLock(setup.url, setup.study_name)
    if not lock.shared:
        log("warning: workers on this storage do not share a lock; together they may run up to one trial "
            "more per worker than --n-trials")
    ended, running = count_trials(study.get_trials(deepcopy=False))
    if config.verbose > 0:
        log(f"Sweep {setup.study_name!r} ({config.algo.upper()} on {config.env}, {setup.n_timesteps:,} steps per "
            f"trial, {setup.n_envs} envs) in {_masked(setup.url)}: {ended} of {config.n_trials} trials ended, "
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

    with _stop_signals(stop):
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
    return {"study_name": setup.study_name, "storage": _masked(setup.url), "folder": setup.folder, "paths": paths,
            "best": best, "ended": ended, "n_trials": config.n_trials, "interrupted": interrupted}


def config_from_args(args) -> SweepConfig:
    """A `SweepConfig` from ``train.py``'s parsed arguments."""
    from .hyperparams import parse_key_values

    names = {f.name for f in dataclasses.fields(SweepConfig)}
    values = {k: v for k, v in vars(args).items() if k in names and k not in ("env_kwargs", "hyperparams")}
    return SweepConfig(**values, env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"),
                       hyperparams=parse_key_values(args.hyperparams, "--hyperparams"))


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
