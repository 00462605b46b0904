"""What a controller observes of a robot: the state observation, scaled to order one.

`observe` writes the observation of every robot of a batch in one compiled call. The
entries, in order, are `OBSERVATION_NAMES`; `OBSERVATION_LOW` and `OBSERVATION_HIGH` are
their bounds, and the scales below turn them back into physical units.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import GAMMA, GAMMA_DOT, KERNEL_OPTIONS, ROD_POSITION, ROD_VELOCITY, STROKE, THETA, THETA_DOT
from .kernel_parameters import P_STROKE_LENGTH

__all__ = [
    "OBSERVATION_NAMES", "OBSERVATION_LOW", "OBSERVATION_HIGH", "THETA_DOT_SCALE", "GAMMA_DOT_SCALE",
    "ROD_VELOCITY_SCALE", "observe",
]

OBSERVATION_NAMES = ("sin_phi", "cos_phi", "theta_dot", "gamma_dot", "rod_position", "rod_velocity", "stroke")
"""The state observation's entries: sin φ, cos φ (φ = θ + γ), θ̇, γ̇, D_L, V_L and s, scaled."""
THETA_DOT_SCALE = 10.0
"""rad/s per unit of the carrier-rate entry."""
GAMMA_DOT_SCALE = 10.0
"""rad/s per unit of the core-rate entry."""
ROD_VELOCITY_SCALE = 0.25
"""m/s per unit of the rod-velocity entry (the rod position is divided by the stroke length L_T)."""
OBSERVATION_LOW = np.array([-1.0, -1.0, -10.0, -10.0, 0.0, -10.0, -1.0], dtype=np.float32)
OBSERVATION_HIGH = np.array([1.0, 1.0, 10.0, 10.0, 1.0, 10.0, 1.0], dtype=np.float32)


@njit(**KERNEL_OPTIONS)
def observe(states, param_matrix, out):
    """Write the state observation of every robot into ``out`` ((N, 7) float32), clipped to its bounds."""
    for i in range(states.shape[0]):
        s = states[i]
        phi = s[THETA] + s[GAMMA]
        out[i, 0] = math.sin(phi)
        out[i, 1] = math.cos(phi)
        out[i, 2] = s[THETA_DOT] / THETA_DOT_SCALE
        out[i, 3] = s[GAMMA_DOT] / GAMMA_DOT_SCALE
        out[i, 4] = s[ROD_POSITION] / param_matrix[i, P_STROKE_LENGTH]
        out[i, 5] = s[ROD_VELOCITY] / ROD_VELOCITY_SCALE
        out[i, 6] = s[STROKE]
        for k in range(7):
            out[i, k] = min(max(out[i, k], OBSERVATION_LOW[k]), OBSERVATION_HIGH[k])
