"""Where studies live: storage URLs and drivers, Optuna's storage with heartbeats, a lock shared by workers.

Sweeps (`sweeps`) and the multi-seed benchmark's grid share these: an SQLite file for the
workers of one machine, or a PostgreSQL server for many machines.
"""

from __future__ import annotations

import hashlib
import os
import re
import threading
import time

__all__ = ["with_driver", "masked_url", "requeue", "BudgetLock", "make_storage", "sqlite_url", "HEARTBEAT_INTERVAL",
           "GRACE_PERIOD"]

HEARTBEAT_INTERVAL = 30
"""Seconds between two heartbeats of a running trial in the storage."""
GRACE_PERIOD = 120
"""Seconds without a heartbeat after which a running trial is taken as dead, failed and queued again."""


def sqlite_url(path: str) -> str:
    """The SQLAlchemy URL of the SQLite file ``path`` (its folder is created)."""
    path = os.path.abspath(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    return f"sqlite:///{path}"


def with_driver(url: str) -> str:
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


def masked_url(url: str) -> str:
    """``url`` without its password, for messages."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return re.sub(r"://([^:/@]*):[^@]*@", r"://\1:***@", url)


def requeue(study, trial) -> None:
    """Queue a trial that did not end on its own again, with the same parameters (``retry_of`` names it)."""
    study.enqueue_trial(dict(trial.params), user_attrs={"retry_of": trial.number})


class BudgetLock:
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


def make_storage(url: str, heartbeat_interval: int = HEARTBEAT_INTERVAL, grace_period: int = GRACE_PERIOD,
                 on_stale=requeue):
    """Optuna's RDB storage at ``url``, with heartbeats; a trial whose worker died is failed, then passed to
    ``on_stale(study, trial)`` (default: queued again with the same parameters; None: only failed)."""
    import optuna

    engine_kwargs = {"pool_pre_ping": True}
    if url.startswith("sqlite"):
        engine_kwargs = {"connect_args": {"timeout": 60}}
    last = None
    for _ in range(5):  # workers starting together may race to create the tables
        try:
            return optuna.storages.RDBStorage(
                url, engine_kwargs=engine_kwargs, heartbeat_interval=heartbeat_interval, grace_period=grace_period,
                heartbeat_stale_trial_callback=on_stale,
            )
        except ModuleNotFoundError as exc:
            raise ValueError(f"storage {masked_url(url)} needs the module {exc.name!r}: "
                             f"pip install -e '.[optimize]'") from None
        except Exception as exc:  # noqa: BLE001 - retried, then reported
            if "No module named" in str(exc):
                raise ValueError(f"storage {masked_url(url)}: {exc}; pip install -e '.[optimize]'") from None
            last = exc
            time.sleep(0.5)
    raise ValueError(f"cannot open the storage {masked_url(url)}: {last}")
