"""What the step reports of each robot besides its state: one row of diagnostics per robot.

The step kernels write a robot's row right after its step, in the same compiled call (the
envs' ``info``), and `write_diagnostics` fills rows on demand (after a reset); docs/model.md §11
defines the height, slope and normal force.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import (
    GAMMA,
    GAMMA_DOT,
    HORIZONTAL_POSITION,
    KERNEL_OPTIONS,
    ROD_VELOCITY,
    STROKE,
    THETA,
    THETA_DOT,
    contact_force_at,
)
from .kernel_parameters import P_BODY_RADIUS
from .terrain import T_KNOTS, path_shape

__all__ = ["DIAGNOSTICS", "D_UPPER", "NO_DIAGNOSTICS", "write_diagnostics"]

DIAGNOSTICS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "x",
               "horizontal_position", "height", "slope_angle", "normal_force", "time", "motor_torque",
               "upper_hemisphere")
"""The columns of a diagnostics block (`FluidRollSimulator.step`'s ``diagnostics``), in order (see `infos`)."""
D_UPPER = DIAGNOSTICS.index("upper_hemisphere")
NO_DIAGNOSTICS = np.empty((1, len(DIAGNOSTICS)))
"""What the kernels receive when nobody asked for diagnostics (never written)."""


@njit(inline="always", **KERNEL_OPTIONS)
def write_diagnostics(i, states, params, terrains, time, torques, normal, out):
    """Robot ``i``'s diagnostics into ``out`` (a row of `DIAGNOSTICS`): its state, x = R θ (m), the height
    h(X) (m), slope angle α (rad) and normal force N (N, docs/model.md §11) under ``torques[i]`` (N·m, NaN
    in ``normal[i]``: computed here), its clock (s), that torque and 1.0 if the core is in the upper half."""
    s = states[i]
    for j in range(7):
        out[j] = s[j]
    out[7] = params[i, P_BODY_RADIUS] * s[THETA]
    x = s[HORIZONTAL_POSITION]
    out[8] = x
    terrain = terrains[i]
    if terrain[T_KNOTS] == 0.0:  # the flat plane: h = 0, α = 0
        out[9] = 0.0
        out[10] = 0.0
    else:
        h, dh, _ = path_shape(x, terrain)
        out[9] = h
        out[10] = math.atan(dh)
    n = normal[i]
    if n != n:
        n = contact_force_at(s[THETA], s[THETA_DOT], s[GAMMA], s[GAMMA_DOT], x, s[ROD_VELOCITY], s[STROKE],
                             torques[i], params[i], terrain)
    out[11] = n
    out[12] = time[i]
    out[13] = torques[i]
    out[14] = 1.0 if math.cos(s[THETA] + s[GAMMA]) < 0.0 else 0.0
