"""The grid: every cell of a benchmark done exactly once, by any number of workers on any number of machines.

The grid is an Optuna study (the storage the sweeps use: an SQLite file for one machine, a
PostgreSQL server for many). Each cell is a trial whose user attribute ``cell`` names it
(``train/ppo/3``, ``reference/pd``); its results are the trial's user attribute ``result``. A
worker takes the first cell that has neither a COMPLETE nor a RUNNING trial, under the lock the
sweeps use (a lock file beside an SQLite study, an advisory lock of the PostgreSQL server), so no
two workers ever take the same cell. A finished cell is never done again: running the command
again continues the grid. A cell whose worker stopped (Ctrl-C, SIGTERM) is marked FAIL at once,
one whose worker died (killed, machine lost) once its heartbeat is `GRACE_PERIOD` s old; either
way the next free worker restarts it (a worker of this machine whose process is gone is known dead at
once). A cell that fails with an error twice stops the grid.

The study records the benchmark's settings and each algorithm's resolved hyper-parameters when
it is created; a worker with other settings is refused, so that a grid never mixes two protocols.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import socket
import time

from ...train.storage import BudgetLock, make_storage, masked_url, sqlite_url, with_driver
from ..report import jsonable
from .config import BenchmarkConfig, Cell, cells

__all__ = ["GridError", "open_grid", "grid_url", "grid_state", "run_workers", "work", "fail_dead_local_cells",
           "HEARTBEAT_INTERVAL", "GRACE_PERIOD", "MAX_ERRORS"]

HEARTBEAT_INTERVAL = 10
"""Seconds between two heartbeats of a running cell."""
GRACE_PERIOD = 40
"""Seconds without a heartbeat after which a running cell is taken as dead and handed out again."""
MAX_ERRORS = 2
"""Failures with an error after which a cell stops the grid instead of being tried again."""
POLL = 3.0
"""Seconds between two looks at the grid while waiting for cells running elsewhere."""
SHARED_SETTINGS = ("env", "env_kwargs", "episodes", "eval_episodes", "eval_points", "reference", "n_timesteps",
                   "n_envs")


class GridError(RuntimeError):
    """The grid cannot go on: a cell failed repeatedly, or the storage refuses."""


def grid_url(config: BenchmarkConfig) -> str:
    """The storage URL of the grid: ``config.storage``, or the SQLite file ``<out>/grid.db``."""
    if config.storage and "://" in config.storage:
        return with_driver(config.storage)
    return sqlite_url(config.storage or os.path.join(config.folder, "grid.db"))


def _storage(config: BenchmarkConfig):
    return make_storage(grid_url(config), heartbeat_interval=HEARTBEAT_INTERVAL, grace_period=GRACE_PERIOD,
                        on_stale=None)


def open_grid(config: BenchmarkConfig, algorithms: dict, log=print):
    """Create or join the grid's study; refuse one made with other settings. Returns the study."""
    import warnings

    import optuna

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = _storage(config)
    for attempt in range(5):
        try:
            study = optuna.create_study(study_name=config.name, storage=storage, direction="maximize",
                                        sampler=optuna.samplers.RandomSampler(seed=0), load_if_exists=True)
            break
        except optuna.exceptions.DuplicatedStudyError:  # created by another worker meanwhile
            if attempt == 4:
                raise
            time.sleep(0.2)
    mine = {k: v for k, v in config.to_dict().items() if k in SHARED_SETTINGS}
    mine = json.loads(json.dumps(mine, default=str))
    stored = study.user_attrs.get("settings")
    if stored is None:
        study.set_user_attr("settings", mine)
    elif stored != mine:
        diff = sorted(k for k in set(stored) | set(mine) if stored.get(k) != mine.get(k))
        raise ValueError(f"grid {config.name!r} in {masked_url(grid_url(config))} was made with other settings "
                         f"({', '.join(f'{k}: {stored.get(k)!r}, here {mine.get(k)!r}' for k in diff)}); "
                         "choose another --out or --study-name")
    for algo, settings in algorithms.items():
        key = f"algo:{algo}"
        wanted = json.loads(json.dumps({k: v for k, v in settings.items() if k != "conf_file"}, default=str))
        have = study.user_attrs.get(key)
        if have is None:
            study.set_user_attr(key, wanted)
        elif have != wanted:
            diff = sorted(k for k in set(have["entry"]) | set(wanted["entry"])
                          if have["entry"].get(k) != wanted["entry"].get(k))
            diff += [k for k in ("n_timesteps", "n_envs", "eval_freq") if have.get(k) != wanted.get(k)]
            raise ValueError(f"grid {config.name!r} trained {algo} with other hyper-parameters ({', '.join(diff)}) "
                             f"than {settings['conf_file']}; choose another --out or --study-name")
    return study


def grid_state(study, wanted: list[Cell]) -> dict:
    """``{"done": {key: result}, "running": set, "errors": {key: [messages]}, "todo": [Cell]}`` of ``wanted``."""
    from optuna.trial import TrialState

    done, running, errors = {}, set(), {}
    for t in study.get_trials(deepcopy=False):
        key = t.user_attrs.get("cell")
        if key is None:
            continue
        if t.state == TrialState.COMPLETE and "result" in t.user_attrs:
            done.setdefault(key, t.user_attrs["result"])
        elif t.state == TrialState.RUNNING:
            running.add(key)
        elif t.state == TrialState.FAIL and t.user_attrs.get("error"):
            errors.setdefault(key, []).append(t.user_attrs["error"])
    todo = [c for c in wanted if c.key not in done and c.key not in running]
    return {"done": done, "running": running & {c.key for c in wanted}, "errors": errors, "todo": todo}


def _run_cell(config: BenchmarkConfig, cell: Cell, algorithms: dict, log) -> dict:
    from .cells import reference_cell, train_cell

    if cell.kind == "reference":
        return reference_cell(config, cell, log)
    return train_cell(config, cell, algorithms[cell.algo], log)


def _process_gone(worker: str) -> bool:
    """Whether ``worker`` ("host:pid") is a process of this machine that no longer exists."""
    host, _, pid = str(worker).rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def fail_dead_local_cells(study, storage) -> list[str]:
    """Mark FAIL the running cells of this machine's workers that were killed; returns their keys.

    ``storage`` is the study's storage (Optuna's `RDBStorage`).
    """
    from optuna.trial import TrialState

    failed = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if _process_gone(t.user_attrs.get("worker", "")):
            trial_id = storage.get_trial_id_from_study_id_trial_number(
                storage.get_study_id_from_name(study.study_name), t.number)
            storage.set_trial_user_attr(trial_id, "killed", True)
            storage.set_trial_state_values(trial_id, TrialState.FAIL)
            failed.append(t.user_attrs.get("cell", str(t.number)))
    return failed


def _next(study, storage, config: BenchmarkConfig, wanted: list[Cell], algorithms: dict, lock: BudgetLock,
          log) -> str:
    """Do the grid's next free cell; returns "done" (nothing left), "wait" (the rest runs elsewhere) or "ran"."""
    import optuna

    held = [True]
    lock.acquire()
    try:
        optuna.storages.fail_stale_trials(study)
        fail_dead_local_cells(study, storage)
        state = grid_state(study, wanted)
        failing = {k: v for k, v in state["errors"].items() if len(v) >= MAX_ERRORS and k not in state["done"]}
        if failing:
            key, messages = next(iter(failing.items()))
            raise GridError(f"cell {key} failed {len(messages)} times, last with: {messages[-1]}")
        if not state["todo"]:
            return "wait" if state["running"] else "done"
        cell = state["todo"][0]

        def objective(trial):
            try:
                trial.set_user_attr("cell", cell.key)
                trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
                lock.release()  # the cell is taken: the other workers may look now
                held[0] = False
                t0 = time.time()
                result = _run_cell(config, cell, algorithms, log)
            except Exception as exc:
                trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:1000])
                raise
            trial.set_user_attr("result", jsonable(result))
            trial.set_user_attr("seconds", round(time.time() - t0, 2))
            return float(result.get("curve", {}).get("mean_return", [0.0])[-1])  # the model-selection score

        study.optimize(objective, n_trials=1, catch=(Exception,))
        return "ran"
    finally:
        if held[0]:
            lock.release()


def work(config: BenchmarkConfig, algorithms: dict, log=print, stop=None, on_cell=None) -> None:
    """Do cells of the grid until none is left here (waiting for those running elsewhere).

    ``stop()`` returning True ends the loop between cells; ``on_cell()`` is called after each cell.
    KeyboardInterrupt (Ctrl-C, SIGTERM in a worker process) stops the running cell, which is
    marked FAIL and handed out again.
    """
    import warnings

    import optuna

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = _storage(config)
    study = optuna.load_study(study_name=config.name, storage=storage, sampler=optuna.samplers.RandomSampler(seed=0))
    lock = BudgetLock(grid_url(config), config.name)
    wanted = cells(config)
    try:
        while stop is None or not stop():
            status = _next(study, storage, config, wanted, algorithms, lock, log)
            if status == "done":
                return
            if status == "wait":
                time.sleep(POLL)
            elif on_cell is not None:
                on_cell()
    finally:
        lock.close()


def _raise_interrupt(signum, frame):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def _worker_process(config_dict: dict, algorithms: dict) -> None:
    """Entry point of a worker process: one torch thread, SIGINT or SIGTERM stops it after saving."""
    import torch

    torch.set_num_threads(1)
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    config = BenchmarkConfig(**config_dict)
    try:
        work(config, algorithms, log=lambda *a, **k: None)
    except KeyboardInterrupt:
        os._exit(130)
    except GridError as exc:
        print(f"benchmark worker {os.getpid()}: {exc}", flush=True)
        os._exit(1)


def run_workers(config: BenchmarkConfig, algorithms: dict, on_progress=None) -> int:
    """Run ``config.worker_count()`` worker processes (0: work in this process) until the grid is done here.

    ``on_progress(state)`` is called every few seconds with `grid_state`. SIGINT and SIGTERM are
    passed on to the workers, which save and mark their cells for a restart. Returns 0 when the
    grid is complete, 130 when interrupted, 1 when a cell failed repeatedly.
    """
    import optuna

    wanted = cells(config)
    study = optuna.load_study(study_name=config.name, storage=_storage(config))
    n = config.worker_count()
    if n == 0:
        try:
            work(config, algorithms, on_cell=None if on_progress is None else
                 lambda: on_progress(grid_state(study, wanted)))
        except KeyboardInterrupt:
            return 130
        return 0
    context = multiprocessing.get_context("spawn")
    processes = [context.Process(target=_worker_process, args=(config.to_dict(), algorithms), daemon=False)
                 for _ in range(n)]
    signalled = []

    def forward(signum, frame):
        signalled.append(signum)
        for p in processes:
            if p.is_alive() and p.pid is not None:
                os.kill(p.pid, signal.SIGTERM)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for p in processes:
            p.start()
        while any(p.is_alive() for p in processes):
            for p in processes:
                p.join(timeout=POLL / len(processes))
            if on_progress is not None:
                on_progress(grid_state(study, wanted))
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if signalled:
        return 130
    codes = [p.exitcode for p in processes]
    if any(code == 1 for code in codes):
        return 1
    return 0 if not grid_state(study, wanted)["todo"] else 1
