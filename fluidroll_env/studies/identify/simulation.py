"""Simulating measured runs: robots stepped together through a time grid under zero-order-hold torques.

`step_batch` advances a batch of robots (one row per robot: its parameters, its initial state
and its torque on each interval) through a grid of possibly unequal steps with the package's
batched integrator, `fluidroll_env.physics.integrate.advance_inplace`, which the environments
use too; `simulate` is the same for one robot and one torque log.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ...physics.dynamics import rest_state
from ...physics.integrate import advance_inplace
from ...physics.kernel_parameters import kernel_parameters
from ...physics.params import FluidRollParams
from ...physics.settings import IntegratorSettings
from .measurements import INITIAL_STATE_KEYS

__all__ = ["step_batch", "simulate"]


def step_batch(steps: np.ndarray, torques: np.ndarray, params: Sequence[FluidRollParams], initial: np.ndarray,
               integrator: IntegratorSettings, last: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Step a batch of robots through a grid of zero-order-hold steps in one pass.

    Args:
        steps: (K,) lengths of the grid's intervals (s).
        torques: (K, N) motor torque (N·m) of each robot on each interval.
        params: N `FluidRollParams`, one per robot.
        initial: (N, 7) initial states.
        integrator: the `IntegratorSettings`.
        last: (N,) number of intervals that matter for each robot (a failure after them is ignored).

    Returns:
        The states at the K + 1 grid points, (K + 1, N, 7), and the (N,) mask of failed robots.
    """
    n = len(params)
    states = np.ascontiguousarray(initial, dtype=float).copy()
    matrix = np.ascontiguousarray(np.stack([kernel_parameters(p) for p in params]))
    last = np.full(n, steps.size) if last is None else last
    record = np.empty((steps.size + 1, n, states.shape[1]))
    record[0] = states
    passes = np.zeros(n, dtype=np.int64)
    failed = np.zeros(n, dtype=bool)
    for k, dt in enumerate(steps):
        advance_inplace(states, np.ascontiguousarray(torques[k], dtype=float), float(dt), matrix, passes, integrator)
        failed |= (passes < 0) & (k < last)
        record[k + 1] = states
    failed |= ~np.isfinite(record).all(axis=(0, 2))
    return record, failed


def simulate(params, time_s, torque, initial: Mapping[str, float] | None = None, integrator=None) -> np.ndarray:
    """The states of one robot at the time stamps ``time_s`` (s) under the torques ``torque`` (N·m).

    The torque of each time stamp is held until the next one (zero-order hold), as a fit sees
    a measured run; ``initial`` sets entries of the initial state at ``time_s[0]`` (keys of
    `INITIAL_STATE_KEYS`; the others take the rest state). Returns the (n, 7) states in the
    simulator's column order (docs/model.md §1). Raises ``ValueError`` if the integration fails.
    """
    params = FluidRollParams.coerce(params)
    t = np.asarray(time_s, dtype=float).reshape(-1)
    u = np.broadcast_to(np.asarray(torque, dtype=float), t.shape)
    if t.size < 2 or not (np.diff(t) > 0).all():
        raise ValueError("time_s must hold at least 2 strictly increasing time stamps")
    state = rest_state()
    for key, value in dict(initial or {}).items():
        if key not in INITIAL_STATE_KEYS:
            raise ValueError(f"unknown initial state entry {key!r}; entries: {', '.join(INITIAL_STATE_KEYS)}")
        state[INITIAL_STATE_KEYS.index(key)] = float(value)
    record, failed = step_batch(np.diff(t), u[:-1, None], [params], state[None],
                                IntegratorSettings.coerce(integrator or "auto"))
    if failed[0]:
        raise ValueError("the simulation failed (non-finite or exploding state)")
    return record[:, 0]
