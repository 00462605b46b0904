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
    ROD_POSITION,
    ROD_VELOCITY,
    STROKE,
    THETA,
    THETA_DOT,
    contact_force_at,
)
from .kernel_parameters import P_BODY_RADIUS
from .terrain import T_KNOTS, path_shape

__all__ = ["DIAGNOSTICS", "D_UPPER", "NO_DIAGNOSTICS", "fill_diagnostics", "write_diagnostics"]

DIAGNOSTICS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke", "x",
               "horizontal_position", "height", "slope_angle", "normal_force", "time", "motor_torque",
               "upper_hemisphere")
"""The columns of a diagnostics block (`FluidRollSimulator.step`'s ``diagnostics``), in order (see `infos`)."""
D_UPPER = DIAGNOSTICS.index("upper_hemisphere")
NO_DIAGNOSTICS = np.empty((1, len(DIAGNOSTICS)))
"""What the kernels receive when nobody asked for diagnostics (never written)."""


@njit(inline="always", **KERNEL_OPTIONS)
def fill_diagnostics(out, th, thd, ga, gad, rod_position, rod_velocity, stroke, x_rolled, x, height, slope, force,
                     clock, torque, cos_phi):
    """One row of `DIAGNOSTICS` into ``out``, in its column order, from its values: the state (θ, θ̇, γ, γ̇, D_L,
    V_L, s), x = R θ (m), X (m), h(X) (m), α (rad), N (N), the clock (s), the torque (N·m); the last
    column is 1.0 if the core is in the upper half (``cos_phi`` = cos φ < 0)."""
    out[0] = th
    out[1] = thd
    out[2] = ga
    out[3] = gad
    out[4] = rod_position
    out[5] = rod_velocity
    out[6] = stroke
    out[7] = x_rolled
    out[8] = x
    out[9] = height
    out[10] = slope
    out[11] = force
    out[12] = clock
    out[13] = torque
    out[14] = 1.0 if cos_phi < 0.0 else 0.0


@njit(inline="always", **KERNEL_OPTIONS)
def write_diagnostics(i, states, params, terrains, time, torques, normal, out):
    """Robot ``i``'s diagnostics into ``out`` (a row of `DIAGNOSTICS`): its state, x = R θ (m), the height
    h(X) (m), slope angle α (rad) and normal force N (N, docs/model.md §11) under ``torques[i]`` (N·m, NaN
    in ``normal[i]``: computed here), its clock (s), that torque and 1.0 if the core is in the upper half."""
    s = states[i]
    x = s[HORIZONTAL_POSITION]
    terrain = terrains[i]
    height = slope = 0.0  # the flat plane: h = 0, α = 0
    if terrain[T_KNOTS] != 0.0:
        height, dh, _ = path_shape(x, terrain)
        slope = math.atan(dh)
    n = normal[i]
    if n != n:
        n = contact_force_at(s[THETA], s[THETA_DOT], s[GAMMA], s[GAMMA_DOT], x, s[ROD_VELOCITY], s[STROKE],
                             torques[i], params[i], terrain)
    fill_diagnostics(out, s[THETA], s[THETA_DOT], s[GAMMA], s[GAMMA_DOT], s[ROD_POSITION], s[ROD_VELOCITY],
                     s[STROKE], params[i, P_BODY_RADIUS] * s[THETA], x, height, slope, n, time[i], torques[i],
                     math.cos(s[THETA] + s[GAMMA]))
