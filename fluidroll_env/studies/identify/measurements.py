"""Measured runs of a robot: the CSV format that system identification reads, its checks, and a writer.

One CSV file holds one run, or several runs told apart by a ``run`` column. Lines starting
with ``#`` are comments and blank lines are skipped; the first other line is the header.
Columns (names as written here; any order):

============================ ======= ===================================================================
column                       unit    meaning
============================ ======= ===================================================================
``time``                     s       time stamp of the row; strictly increasing within a run (required)
``torque`` or ``torque_mNm`` N·m     motor torque T_m commanded from this row's time to the next one's
                             / mN·m  (zero-order hold; exactly one of the two is required)
``run``                      –       label of the run the row belongs to (optional; rows of a run together)
``theta``                    rad     carrier rotation θ (unwrapped), e.g. integrated IMU rate or odometry
``theta_dot``                rad/s   carrier rate θ̇
``gamma``                    rad     core angle in the pipe, relative to the carrier γ (unwrapped)
``gamma_dot``                rad/s   core rate in the pipe γ̇
``phi``                      rad     core's absolute angle φ = θ + γ, 0 at the bottom (unwrapped)
``rod_position``             m       pump rod position D_L, 0 ≤ D_L ≤ L_T
``x``                        m       carrier displacement R θ
``sigma_<channel>``          unit of noise standard deviation of that channel's value on this row
                             channel
``initial_<state>``          –       a known initial state entry of the run: ``theta``, ``theta_dot``,
                                     ``gamma``, ``gamma_dot``, ``rod_position``, ``rod_velocity``, ``stroke``
============================ ======= ===================================================================

Signs and symbols are those of docs/model.md §1. A measured channel may be left empty on a
row (not measured there: a camera slower than the IMU); ``time`` and the torque may not.
Time steps may be non-uniform: each interval between two rows is one zero-order-hold step of
its own length. An interval longer than ``max_step`` (default `GAP_FACTOR` times the run's
median step) is a gap over which the torque is unknown and is refused. The initial state
defaults to the paper's rest state (docs/model.md §1) where the file gives no ``initial_*``
value. A ``voltage`` column is refused for now: it needs a model of the DC motor.

Every error is one line naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...physics.dynamics import GAMMA, GAMMA_DOT, ROD_POSITION, THETA, THETA_DOT
from ...util.atomic import atomic_write

__all__ = [
    "CHANNELS", "INITIAL_STATE_KEYS", "GAP_FACTOR", "Run", "MeasurementError", "read_runs", "load_runs",
    "write_runs", "channel_values", "largest_step",
]


@dataclass(frozen=True)
class Channel:
    """A measurable quantity: its unit and what it is."""

    unit: str
    description: str


CHANNELS: dict[str, Channel] = {
    "theta": Channel("rad", "carrier rotation θ"),
    "theta_dot": Channel("rad/s", "carrier rate θ̇"),
    "gamma": Channel("rad", "core angle in the pipe γ"),
    "gamma_dot": Channel("rad/s", "core rate in the pipe γ̇"),
    "phi": Channel("rad", "core's absolute angle φ = θ + γ"),
    "rod_position": Channel("m", "pump rod position D_L"),
    "x": Channel("m", "carrier displacement R θ"),
}
"""The channels a run may measure, by column name."""

INITIAL_STATE_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke")
"""The entries of a run's initial state (docs/model.md §1), in the simulator's column order."""

TORQUE_COLUMNS = {"torque": 1.0, "torque_mNm": 1e-3}
"""Columns of the motor torque and their factor to N·m."""

_NO_MOTOR_MODEL = ("a voltage input needs a model of the DC motor, which this version does not have; record the "
                   "motor torque instead (column torque, N·m, or torque_mNm)")
UNSUPPORTED_COLUMNS = {"voltage": _NO_MOTOR_MODEL, "voltage_fraction": _NO_MOTOR_MODEL}
"""Columns a later version will read, with why this one refuses them."""

GAP_FACTOR = 3.0
"""By default an interval longer than this many times the run's median time step is a gap, refused."""


class MeasurementError(ValueError):
    """A measurement file or run is malformed; the one-line message names the file, line and column."""


def channel_values(name: str, states: np.ndarray, radius) -> np.ndarray:
    """Channel ``name`` computed from simulated states (..., 7) in the simulator's column order.

    ``radius`` is the rolling radius R (m), a scalar or broadcastable to ``states[..., 0]``.
    """
    if name == "phi":
        return states[..., THETA] + states[..., GAMMA]
    if name == "x":
        return np.asarray(radius) * states[..., THETA]
    column = {"theta": THETA, "theta_dot": THETA_DOT, "gamma": GAMMA, "gamma_dot": GAMMA_DOT,
              "rod_position": ROD_POSITION}.get(name)
    if column is None:
        raise ValueError(f"unknown channel {name!r}; channels: {', '.join(CHANNELS)}")
    return states[..., column]


@dataclass
class Run:
    """One measured run: the torque applied and the channels measured at the same time stamps.

    Attributes:
        name: label of the run in tables and plots.
        time: (n,) time stamps (s), strictly increasing.
        torque: (n,) motor torque T_m (N·m) held from each time stamp to the next (the last is unused).
        measured: channel name → (n,) values in the channel's unit, NaN where not measured.
        sigma: channel name → (n,) noise standard deviations, for the channels whose noise is known.
        initial: known entries of the initial state at ``time[0]`` (keys of `INITIAL_STATE_KEYS`).
        source: the file it was read from ("" if built in Python).

    Building one checks it and raises `MeasurementError` naming the run.
    """

    name: str
    time: np.ndarray
    torque: np.ndarray
    measured: dict[str, np.ndarray]
    sigma: dict[str, np.ndarray] = field(default_factory=dict)
    initial: dict[str, float] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        where = f"run {self.name!r}" + (f" of {self.source}" if self.source else "")
        self.time = np.asarray(self.time, dtype=float).reshape(-1)
        n = self.time.size
        self.torque = _array(self.torque, n, f"{where}: torque")
        if n < 2:
            raise MeasurementError(f"{where}: needs at least 2 time stamps, got {n}")
        if not np.isfinite(self.time).all() or not np.isfinite(self.torque).all():
            raise MeasurementError(f"{where}: time and torque must be finite numbers on every row")
        steps = np.diff(self.time)
        if not (steps > 0).all():
            k = int(np.flatnonzero(steps <= 0)[0])
            raise MeasurementError(f"{where}: time must increase, but time[{k + 1}] = {float(self.time[k + 1])!r} "
                                   f"follows {float(self.time[k])!r}")
        for label, table in (("measured", self.measured), ("sigma", self.sigma)):
            unknown = sorted(set(table) - set(CHANNELS))
            if unknown:
                raise MeasurementError(f"{where}: unknown {label} channel(s) {unknown}; channels: "
                                       f"{', '.join(CHANNELS)}")
        self.measured = {k: _array(v, n, f"{where}: {k}") for k, v in self.measured.items()}
        self.sigma = {k: _array(v, n, f"{where}: sigma_{k}") for k, v in self.sigma.items()}
        if not any(np.isfinite(v).any() for v in self.measured.values()):
            raise MeasurementError(f"{where}: measures no channel (give at least one of {', '.join(CHANNELS)})")
        for name, values in self.measured.items():
            if np.isinf(values).any():
                raise MeasurementError(f"{where}: {name} must be finite where measured")
        for name, values in self.sigma.items():
            if name not in self.measured:
                raise MeasurementError(f"{where}: sigma_{name} given but {name} is not measured")
            seen = np.isfinite(self.measured[name])
            if not (np.isfinite(values[seen]) & (values[seen] > 0)).all():
                raise MeasurementError(f"{where}: sigma_{name} must be a finite number > 0 wherever {name} is "
                                       "measured")
        self.initial = {str(k): float(v) for k, v in self.initial.items()}
        unknown = sorted(set(self.initial) - set(INITIAL_STATE_KEYS))
        if unknown:
            raise MeasurementError(f"{where}: unknown initial state entries {unknown}; entries: "
                                   f"{', '.join(INITIAL_STATE_KEYS)}")
        if not all(math.isfinite(v) for v in self.initial.values()):
            raise MeasurementError(f"{where}: initial state entries must be finite")
        if "stroke" in self.initial and self.initial["stroke"] not in (1.0, -1.0):
            raise MeasurementError(f"{where}: initial stroke must be +1 or -1, got {self.initial['stroke']!r}")

    @property
    def duration(self) -> float:
        """Time from the first to the last time stamp (s)."""
        return float(self.time[-1] - self.time[0])

    def head(self, seconds: float, min_samples: int = 10) -> Run:
        """The run's opening: its samples within ``seconds`` of the start (at least ``min_samples`` of them).

        Channels with no sample in the opening are left out; if none is left, the whole run is returned.
        """
        n = max(int(np.searchsorted(self.time - self.time[0], seconds * (1 + 1e-9), side="right")), min_samples)
        if n >= self.time.size:
            return self
        measured = {c: v[:n] for c, v in self.measured.items() if np.isfinite(v[:n]).any()}
        if not measured:
            return self
        return Run(self.name, self.time[:n], self.torque[:n], measured,
                   {c: v[:n] for c, v in self.sigma.items() if c in measured}, dict(self.initial), self.source)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels measured on at least one row, in `CHANNELS` order."""
        return tuple(c for c in CHANNELS if c in self.measured and np.isfinite(self.measured[c]).any())


def _array(values, n: int, what: str) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.size == 1 and n != 1:
        a = np.full(n, float(a[0]))
    if a.size != n:
        raise MeasurementError(f"{what}: {a.size} values for {n} time stamps")
    return a


def largest_step(run: Run, max_step: float | None = None) -> tuple[int, float] | None:
    """The first interval of ``run`` longer than ``max_step`` (default: `GAP_FACTOR` × the median step).

    Returns ``(k, step)``, the interval from ``time[k]`` to ``time[k + 1]`` and its length (s), or
    None if there is no gap.
    """
    steps = np.diff(run.time)
    limit = GAP_FACTOR * float(np.median(steps)) if max_step is None else float(max_step)
    over = np.flatnonzero(steps > limit * (1.0 + 1e-9))
    if over.size == 0:
        return None
    k = int(over[0])
    return k, float(steps[k])


def _gap_message(run: Run, k: int, step: float, max_step: float | None) -> str:
    median = float(np.median(np.diff(run.time)))
    limit = f"max_step {max_step:g} s" if max_step is not None else \
        f"{GAP_FACTOR:g} times the median step {median:.4g} s"
    return (f"a gap of {step:.4g} s from time {run.time[k]:.6g} to {run.time[k + 1]:.6g} s (longer than {limit}): "
            "the torque over it is unknown; split the run there (a new run label) or accept it with a larger "
            "max_step (--max-step)")


def _number(text: str, path: str, line: int, column: str, *, allow_empty: bool) -> float:
    text = text.strip()
    if not text:
        if allow_empty:
            return math.nan
        raise MeasurementError(f"{path}, line {line}, column {column!r}: empty; a value is required here")
    try:
        value = float(text)
    except ValueError:
        raise MeasurementError(f"{path}, line {line}, column {column!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise MeasurementError(f"{path}, line {line}, column {column!r}: {text!r} is not a finite number "
                               "(leave the cell empty where nothing was measured)")
    return value


def _header(names: list[str], path: str, line: int) -> dict[str, int]:
    known = {"time", "run", *TORQUE_COLUMNS, *CHANNELS, *(f"sigma_{c}" for c in CHANNELS),
             *(f"initial_{k}" for k in INITIAL_STATE_KEYS)}
    columns: dict[str, int] = {}
    for i, raw in enumerate(names):
        name = raw.strip()
        if name in UNSUPPORTED_COLUMNS:
            raise MeasurementError(f"{path}, line {line}, column {name!r}: {UNSUPPORTED_COLUMNS[name]}")
        if name not in known:
            raise MeasurementError(
                f"{path}, line {line}, column {i + 1} {name!r}: unknown column; known columns: time, torque or "
                f"torque_mNm, run, {', '.join(CHANNELS)}, sigma_<channel>, initial_<state> "
                f"(<state>: {', '.join(INITIAL_STATE_KEYS)})")
        if name in columns:
            raise MeasurementError(f"{path}, line {line}, column {name!r}: appears twice in the header")
        columns[name] = i
    if "time" not in columns:
        raise MeasurementError(f"{path}, line {line}: no 'time' column (s)")
    torques = [c for c in TORQUE_COLUMNS if c in columns]
    if len(torques) != 1:
        raise MeasurementError(f"{path}, line {line}: needs exactly one motor torque column, 'torque' (N·m) or "
                               f"'torque_mNm' (mN·m); got {torques or 'none'}")
    for c in CHANNELS:
        if f"sigma_{c}" in columns and c not in columns:
            raise MeasurementError(f"{path}, line {line}, column 'sigma_{c}': there is no column {c!r} it belongs to")
    if not any(c in columns for c in CHANNELS):
        raise MeasurementError(f"{path}, line {line}: no measured channel; give at least one of {', '.join(CHANNELS)}")
    return columns


def read_runs(path: str | os.PathLike, max_step: float | None = None) -> list[Run]:
    """The runs of one measurement file (the format in this module's docstring), in file order.

    A file without a ``run`` column is one run, named after the file. ``max_step`` (s) is the
    longest interval accepted between two rows (default: `GAP_FACTOR` × the run's median step).
    Raises `MeasurementError` (a ``ValueError``) naming the file, line and column.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            text = f.read()
    except FileNotFoundError:
        raise MeasurementError(f"{path}: no such measurement file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MeasurementError(f"{path} cannot be read: {exc}") from None
    stem = os.path.splitext(os.path.basename(path))[0]
    columns: dict[str, int] | None = None
    header_line = 0
    rows: dict[str, list[tuple[int, list[str]]]] = {}
    order: list[str] = []
    for line, fields in enumerate(csv.reader(text.splitlines()), start=1):
        if not fields or not "".join(fields).strip() or fields[0].lstrip().startswith("#"):
            continue
        if columns is None:
            columns, header_line = _header(fields, path, line), line
            continue
        if len(fields) != len(columns):
            raise MeasurementError(f"{path}, line {line}: {len(fields)} fields, the header (line {header_line}) "
                                   f"has {len(columns)}")
        label = fields[columns["run"]].strip() if "run" in columns else stem
        if not label:
            raise MeasurementError(f"{path}, line {line}, column 'run': empty; every row needs its run's label")
        if label not in rows:
            rows[label] = []
            order.append(label)
        elif order[-1] != label:
            raise MeasurementError(f"{path}, line {line}, column 'run': run {label!r} continues after other runs; "
                                   "keep the rows of each run together")
        rows[label].append((line, fields))
    if columns is None:
        raise MeasurementError(f"{path}: empty (no header line)")
    if not rows:
        raise MeasurementError(f"{path}: a header but no rows")
    return [_parse_run(label, rows[label], columns, path, stem, max_step) for label in order]


def _parse_run(label, rows, columns, path, stem, max_step) -> Run:
    torque_column = next(c for c in TORQUE_COLUMNS if c in columns)
    lines = [line for line, _ in rows]
    values = {name: np.array([_number(f[i], path, line, name, allow_empty=name not in ("time", torque_column))
                              for line, f in rows]) for name, i in columns.items() if name != "run"}
    where = f"{path}, run {label!r}" if "run" in columns else path
    if len(rows) < 2:
        raise MeasurementError(f"{where}, line {lines[0]}: a run needs at least 2 rows, got 1")
    time = values["time"]
    for k in range(1, len(time)):
        if not time[k] > time[k - 1]:
            raise MeasurementError(f"{path}, line {lines[k]}, column 'time': {float(time[k])!r} does not increase (the "
                                   f"row before has {float(time[k - 1])!r}); time stamps must strictly increase")
    # a channel of the header that this run leaves empty on every row is not measured in it
    measured = {c: values[c] for c in CHANNELS if c in values and np.isfinite(values[c]).any()}
    for c, v in measured.items():
        s = values.get(f"sigma_{c}")
        if s is None:
            continue
        for k in np.flatnonzero(np.isfinite(v) & ~(s > 0)):
            raise MeasurementError(f"{path}, line {lines[k]}, column 'sigma_{c}': "
                                   + ("empty" if math.isnan(s[k]) else f"{float(s[k])!r} is not > 0")
                                   + f" where {c} is measured; a noise level must be > 0")
    initial = {}
    for key in INITIAL_STATE_KEYS:
        v = values.get(f"initial_{key}")
        if v is None:
            continue
        given = np.flatnonzero(np.isfinite(v))
        if given.size == 0:
            continue
        if (v[given] != v[given[0]]).any():
            k = int(given[np.flatnonzero(v[given] != v[given[0]])[0]])
            raise MeasurementError(f"{path}, line {lines[k]}, column 'initial_{key}': {float(v[k])!r} differs from "
                                   f"the run's value {float(v[given[0]])!r} (line {lines[given[0]]}); a run has one "
                                   "initial state")
        initial[key] = float(v[given[0]])
        if key == "stroke" and initial[key] not in (1.0, -1.0):
            raise MeasurementError(f"{path}, line {lines[given[0]]}, column 'initial_stroke': must be 1 or -1, got "
                                   f"{initial[key]!r}")
    name = label if "run" not in columns else f"{stem}:{label}"
    try:
        run = Run(name, time, values[torque_column] * TORQUE_COLUMNS[torque_column], measured,
                  {c: values[f"sigma_{c}"] for c in measured if f"sigma_{c}" in values}, initial, source=path)
    except MeasurementError as exc:
        raise MeasurementError(f"{where}: {exc}") from None
    gap = largest_step(run, max_step)
    if gap is not None:
        k, step = gap
        raise MeasurementError(f"{path}, line {lines[k + 1]}, column 'time': {_gap_message(run, k, step, max_step)}")
    return run


def load_runs(sources: Sequence, max_step: float | None = None) -> list[Run]:
    """Runs from a list of file paths and `Run` values (each file may hold several runs).

    Every run gets a distinct name; ``max_step`` is checked on Python-built runs too.
    """
    runs: list[Run] = []
    for source in sources:
        if isinstance(source, Run):
            gap = largest_step(source, max_step)
            if gap is not None:
                raise MeasurementError(f"run {source.name!r}: {_gap_message(source, *gap, max_step)}")
            runs.append(source)
        elif isinstance(source, (str, os.PathLike)):
            runs.extend(read_runs(source, max_step))
        else:
            raise MeasurementError(f"a run must be a measurement file's path or a Run, got {type(source).__name__}")
    if not runs:
        raise MeasurementError("no measured runs given")
    names = [r.name for r in runs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise MeasurementError(f"runs named {duplicates} appear more than once; give each file or run a distinct name")
    return runs


def write_runs(path: str | os.PathLike, runs: Run | Sequence[Run], comments: Sequence[str] = ()) -> None:
    """Write runs to one CSV file of this module's format (with a ``run`` column if there are several), atomically.

    ``comments`` are written first as ``#`` lines. Values are written exactly (shortest
    round-trip form); NaN (not measured) as an empty cell.
    """
    runs = [runs] if isinstance(runs, Run) else list(runs)
    channels = [c for c in CHANNELS if any(c in r.measured for r in runs)]
    sigmas = [c for c in channels if any(c in r.sigma for r in runs)]
    initial = [k for k in INITIAL_STATE_KEYS if any(k in r.initial for r in runs)]
    header = (["run"] if len(runs) > 1 else []) + ["time", "torque", *channels, *(f"sigma_{c}" for c in sigmas),
                                                   *(f"initial_{k}" for k in initial)]

    def cell(v) -> str:
        v = float(v)
        return "" if math.isnan(v) else repr(v)

    with atomic_write(path, "w", encoding="utf-8", newline="") as f:
        for text in comments:
            f.write(f"# {text}\n")
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        for r in runs:
            label = r.name.rsplit(":", 1)[-1]
            for k in range(r.time.size):
                row = [label] if len(runs) > 1 else []
                row += [cell(r.time[k]), cell(r.torque[k])]
                row += [cell(r.measured[c][k]) if c in r.measured else "" for c in channels]
                row += [cell(r.sigma[c][k]) if c in r.sigma else "" for c in sigmas]
                row += [cell(r.initial[key]) if key in r.initial and k == 0 else "" for key in initial]
                writer.writerow(row)
