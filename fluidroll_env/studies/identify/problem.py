"""The weighted least-squares problem of a fit: measured runs, the unknowns in scaled coordinates, residuals
and their Jacobian.

The runs share one time grid, the union of their time stamps relative to each run's start,
so that runs of different lengths and non-uniform steps are stepped together; each run's
torque is held from each of its time stamps to the next (zero-order hold). The unknowns are
fitted in scaled coordinates u = value / scale (a parameter's scale is its starting value,
so that u moves by relative amounts). The Jacobian is taken by central differences with all
its columns (every run under every perturbed parameter set) in one `step_batch` pass, each
column's step scaled to the parameter's own sensitivity (`FitProblem.difference_steps`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...physics.dynamics import ROD_POSITION, rest_state
from ...physics.kernel_parameters import P_BODY_RADIUS, kernel_parameters
from ...physics.params import FluidRollParams, field_limits
from ...physics.settings import IntegratorSettings
from .measurements import INITIAL_STATE_KEYS, Run, channel_values
from .simulation import step_batch

__all__ = [
    "FitProblem", "Observation", "IdentificationError", "FITTABLE_INITIAL", "DEFAULT_SIGMA", "INITIAL_SCALES",
    "ZERO_SCALE", "DIFFERENCE_STEP", "SENSITIVITY_FRACTION", "MIN_STEP", "FAILED_RESIDUAL",
]

FITTABLE_INITIAL = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity")
"""Initial state entries that a fit may estimate per run (the stroke direction is given, ±1)."""

DEFAULT_SIGMA = {"theta": 0.01, "theta_dot": 0.05, "gamma": 0.01, "gamma_dot": 0.05, "phi": 0.01,
                 "rod_position": 1e-4, "x": 1e-3}
"""First guess of a channel's noise level (its unit) when neither the files nor the caller give it;
the fit then estimates it from its residuals."""

INITIAL_SCALES = {"theta": 0.1, "theta_dot": 0.1, "gamma": 0.1, "gamma_dot": 0.1, "rod_position": 1e-3,
                  "rod_velocity": 1e-2}
"""Typical size of each initial state entry (rad, rad/s, m, m/s): the unit of its fitted coordinate."""

ZERO_SCALE = 0.01
"""Unit of the fitted coordinate of a parameter that starts at 0 and is 0 in Table I (the port heights, m)."""

DIFFERENCE_STEP = 1e-6
"""Largest finite-difference step of the Jacobian, in fitted coordinates (a relative step of the parameters).
The central differences' error grows as the step squared: at 1e-4 a column on rich excitation is several per
cent wrong (the standard errors then come out about 0.6 times the true ones); from 1e-5 down to 1e-9 the
columns agree to 1e-5 or better (the simulator is deterministic, so small steps add no noise)."""

SENSITIVITY_FRACTION = 0.05
"""A column's step is also at most this fraction of 1 / |its column| (the parameter's own one-at-a-time
standard error): a fit on rich data moves no parameter by more than a twentieth of its error to take a slope."""

MIN_STEP = 1e-9
"""Smallest finite-difference step, in fitted coordinates (times max(1, |u|))."""

FAILED_RESIDUAL = 1e4
"""Weighted residual given to every sample of a run whose simulation fails (rejects the trial point)."""


class IdentificationError(ValueError):
    """A fit cannot be set up or started; the one-line message says why."""


@dataclass
class Observation:
    """The samples of one channel of one run: indices into the run's time stamps, values and weights."""

    run: int
    channel: str
    samples: np.ndarray  # indices into the run's time stamps
    values: np.ndarray
    sigma: np.ndarray
    sigma_source: str  # "file", "given" or "estimated"


class FitProblem:
    """The weighted least-squares problem of `identify`, in scaled coordinates u (value = u · scale).

    Builds the shared time grid of the runs, the torque each robot holds on each grid
    interval, and the observations; `residuals` and `jacobian` run the batched simulator.
    """

    def __init__(self, runs: list[Run], params: FluidRollParams, fit: Sequence[str], fit_initial: Sequence[str],
                 sigma: Mapping[str, float], integrator: IntegratorSettings):
        self.runs = runs
        self.base = params
        self.integrator = integrator
        self.param_names = list(fit)
        self.initial_slots = [(i, key) for i in range(len(runs)) for key in fit_initial]
        self.names = self.param_names + [f"initial_{key}[{runs[i].name}]" for i, key in self.initial_slots]
        self.base_initial = [self._initial_state(r) for r in runs]
        start = [getattr(params, n) for n in self.param_names]
        start += [self.base_initial[i][INITIAL_STATE_KEYS.index(key)] for i, key in self.initial_slots]
        self.start = np.array(start, dtype=float)
        self.scale = np.array([self._scale(n, v) for n, v in zip(self.param_names, self.start)]
                              + [INITIAL_SCALES[key] for _, key in self.initial_slots])
        self.lower, self.upper = self._bounds()
        # The shared grid: every run's time stamps relative to its start, rounded to 1 ns so that
        # equal grids coincide exactly.
        relative = [np.round(r.time - r.time[0], 9) for r in runs]
        self.grid = np.unique(np.concatenate(relative))
        self.steps = np.diff(self.grid)
        self.sample_index = [np.searchsorted(self.grid, t) for t in relative]
        self.last_step = [int(ix[-1]) for ix in self.sample_index]
        self.grid_torque = [r.torque[np.searchsorted(t, self.grid[:-1], side="right") - 1]
                            for r, t in zip(runs, relative)]
        self.observations = []
        for i, r in enumerate(runs):
            for c in r.channels:
                seen = np.flatnonzero(np.isfinite(r.measured[c]))
                if c in r.sigma:
                    s, source = r.sigma[c][seen], "file"
                elif c in sigma:
                    s, source = np.full(seen.size, float(sigma[c])), "given"
                else:
                    s, source = np.full(seen.size, DEFAULT_SIGMA[c]), "estimated"
                self.observations.append(Observation(i, c, seen, r.measured[c][seen], s, source))
        self.size = sum(o.samples.size for o in self.observations)
        self.sensitivity = np.zeros(self.start.size)  # |column| of the last Jacobian: sets the next steps

    def difference_steps(self, u: np.ndarray) -> np.ndarray:
        """The central differences' step of each column at ``u`` (fitted coordinates): `DIFFERENCE_STEP`,
        at most `SENSITIVITY_FRACTION` of the parameter's own standard error, at least `MIN_STEP`."""
        size = np.maximum(1.0, np.abs(u))
        own = np.where(self.sensitivity > 0, SENSITIVITY_FRACTION / np.where(self.sensitivity > 0,
                                                                             self.sensitivity, 1.0), np.inf)
        return np.clip(np.minimum(DIFFERENCE_STEP * size, own), MIN_STEP * size, None)

    # -- set-up ------------------------------------------------------------------------------------
    def _initial_state(self, run: Run) -> np.ndarray:
        state = rest_state()
        for key, value in run.initial.items():
            state[INITIAL_STATE_KEYS.index(key)] = value
        if not 0.0 <= state[ROD_POSITION] <= self.base.stroke_length:
            raise IdentificationError(f"run {run.name!r}: initial rod_position {float(state[ROD_POSITION]):g} m lies "
                                      f"outside the stroke [0, {self.base.stroke_length:g}] m")
        return state

    def _scale(self, name: str, value: float) -> float:
        if value != 0.0:
            return abs(value)
        nominal = getattr(FluidRollParams(), name)
        return abs(nominal) if nominal != 0.0 else ZERO_SCALE

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = [], []
        for name, scale in zip(self.param_names, self.scale):
            low, high = field_limits(name, self.base)
            # A limit may be excluded by the rules: stay a hair inside it.
            lower.append((low + 1e-9 * max(abs(low), scale)) / scale if math.isfinite(low) else -np.inf)
            upper.append((high - 1e-9 * max(abs(high), scale)) / scale if math.isfinite(high) else np.inf)
        for (_, key), scale in zip(self.initial_slots, self.scale[len(self.param_names):]):
            high = self.base.stroke_length / scale if key == "rod_position" else np.inf
            lower.append(0.0 if key == "rod_position" else -np.inf)
            upper.append(high)
        lower, upper = np.array(lower), np.array(upper)
        u0 = self.start / self.scale
        outside = np.flatnonzero((u0 < lower) | (u0 > upper))
        if outside.size:
            n = self.names[outside[0]]
            raise IdentificationError(f"the starting value of {n} lies on or outside its validity limits")
        return lower, upper

    # -- model ---------------------------------------------------------------------------------------
    def point(self, u: np.ndarray) -> tuple[FluidRollParams | None, list[np.ndarray]]:
        """The parameters (None if invalid) and the per-run initial states at scaled coordinates ``u``."""
        values = u * self.scale
        k = len(self.param_names)
        try:
            params = self.base.replace(**{n: float(v) for n, v in zip(self.param_names, values[:k])})
        except ValueError:
            params = None
        states = [s.copy() for s in self.base_initial]
        for (i, key), v in zip(self.initial_slots, values[k:]):
            states[i][INITIAL_STATE_KEYS.index(key)] = v
        return params, states

    def simulate(self, rows: list[tuple[int, FluidRollParams, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """Step every row (run index, parameters, initial state) through the grid in one batch.

        Returns the states (grid points, rows, 7) and the (rows,) mask of failed simulations.
        """
        return step_batch(self.steps, np.stack([self.grid_torque[i] for i, _, _ in rows], axis=1),
                          [p for _, p, _ in rows], np.stack([s for _, _, s in rows]), self.integrator,
                          np.array([self.last_step[i] for i, _, _ in rows]))

    def traces(self, record: np.ndarray, row: int, run: int, params: FluidRollParams) -> list[np.ndarray]:
        """The simulated channels of run ``run`` (row ``row`` of ``record``), one array per observation of it."""
        states = record[self.sample_index[run], row]
        radius = kernel_parameters(params)[P_BODY_RADIUS]
        return [channel_values(o.channel, states[o.samples], radius) for o in self.observations if o.run == run]

    def weighted(self, run: int, traces: list[np.ndarray]) -> np.ndarray:
        """The weighted residuals (simulated − measured) / σ of run ``run``'s observations."""
        obs = [o for o in self.observations if o.run == run]
        return np.concatenate([(t - o.values) / o.sigma for o, t in zip(obs, traces)])

    def block_sizes(self) -> list[int]:
        return [sum(o.samples.size for o in self.observations if o.run == i) for i in range(len(self.runs))]

    def evaluate(self, points: list[np.ndarray], runs_of: list[Sequence[int]]):
        """Weighted residual blocks of each point for the runs listed for it; None for a failed block."""
        rows, where = [], []
        for j, (u, runs) in enumerate(zip(points, runs_of)):
            params, states = self.point(u)
            for i in runs:
                if params is not None:
                    where.append((j, i, len(rows)))
                    rows.append((i, params, states[i]))
                else:
                    where.append((j, i, None))
        record, failed = self.simulate(rows) if rows else (None, np.zeros(0, dtype=bool))
        blocks: list[dict[int, np.ndarray | None]] = [{} for _ in points]
        for j, i, row in where:
            if row is None or failed[row]:
                blocks[j][i] = None
            else:
                blocks[j][i] = self.weighted(i, self.traces(record, row, i, rows[row][1]))
        return blocks

    def residuals(self, u: np.ndarray) -> np.ndarray:
        """All weighted residuals at ``u``; a run that fails gets `FAILED_RESIDUAL` on each sample."""
        blocks = self.evaluate([u], [range(len(self.runs))])[0]
        sizes = self.block_sizes()
        return np.concatenate([b if b is not None else np.full(n, FAILED_RESIDUAL)
                               for b, n in zip((blocks[i] for i in range(len(self.runs))), sizes)])

    def channel_traces(self, u: np.ndarray) -> list[np.ndarray]:
        """The simulated channel of every observation at ``u``, in observation order."""
        params, states = self.point(u)
        record, _ = self.simulate([(i, params, states[i]) for i in range(len(self.runs))])
        out: list[np.ndarray] = []
        for i in range(len(self.runs)):
            out.extend(self.traces(record, i, i, params))
        return out

    def failed_runs(self, u: np.ndarray) -> list[str]:
        """The names of the runs whose simulation fails at ``u``."""
        blocks = self.evaluate([u], [range(len(self.runs))])[0]
        return [self.runs[i].name for i, b in blocks.items() if b is None]

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        """d(weighted residuals)/du by central differences: every column's runs in one simulator batch.

        Each column's step is `difference_steps` (set by the previous Jacobian's columns).

        A column whose step would leave the bounds is taken one-sided; a parameter column moves
        every run, an initial-state column only its own run.
        """
        k = len(self.param_names)
        n_runs = len(self.runs)
        points, runs_of, plan = [u], [range(n_runs)], []
        steps = self.difference_steps(u)
        for c in range(u.size):
            h = float(steps[c])
            runs = range(n_runs) if c < k else [self.initial_slots[c - k][0]]
            up, down = u[c] + h <= self.upper[c], u[c] - h >= self.lower[c]
            plus, minus = u.copy(), u.copy()
            plus[c] += h
            minus[c] -= h
            ends = []
            for ok, p in ((up, plus), (down, minus)):
                if ok:
                    ends.append(len(points))
                    points.append(p)
                    runs_of.append(runs)
                else:
                    ends.append(0)  # the base point
            plan.append((runs, ends, h * ((1 if up else 0) + (1 if down else 0))))
        blocks = self.evaluate(points, runs_of)
        sizes = self.block_sizes()
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        jac = np.zeros((self.size, u.size))
        for c, (runs, (hi, lo), width) in enumerate(plan):
            for i in runs:
                a, b = blocks[hi].get(i), blocks[lo].get(i)
                if a is None or b is None or width == 0.0:
                    continue  # a failed perturbation leaves the column at 0 for this run
                jac[offsets[i]:offsets[i + 1], c] = (a - b) / width
        self.sensitivity = np.linalg.norm(jac, axis=0)
        return jac
