"""The hot path of the flat plane: RK4 substeps on level ground, small enough to be inlined.

On level ground (α = α' = 0, docs/model.md §2) with the ideal torque source and no contact check,
`integrate.advance_one` steps a robot through `rk4_level_ideal`, whose substep
`rk4_level_substep` evaluates `dynamics.level_derivatives_at` four times. The compiler inlines
all of it into one loop, with no call and no array reference count per stage; every operation
is the one the general `integrate.rk4_body_substep` performs on level ground, so the flat
trajectories are bit for bit those of the general path.
"""

from __future__ import annotations

import math

from numba import njit

from .dynamics import KERNEL_OPTIONS, level_derivatives_at, pressure_at_core

__all__ = ["pipe_sector", "rk4_level_substep", "rk4_level_ideal"]


@njit(**KERNEL_OPTIONS)
def pipe_sector(phi):
    """Index of the pipe revolution the core is in; it changes when the core passes the top."""
    return math.floor((phi + math.pi) / (2.0 * math.pi))


@njit(**KERNEL_OPTIONS)
def rk4_level_substep(th, thd, ga, gad, h, pa, fa, pm, fm, pb, fb, drive, p):
    """`rk4_body_substep` on level ground (α = α' = 0), operation for operation: the new (θ, θ̇, γ, γ̇).

    Small enough for the compiler to inline into the segment's loop: the flat plane's hot path.
    """
    a1, b1, _, _ = level_derivatives_at(th, thd, ga, gad, pa, fa, drive, p)
    th2 = th + 0.5 * h * thd
    thd2 = thd + 0.5 * h * a1
    ga2 = ga + 0.5 * h * gad
    gad2 = gad + 0.5 * h * b1
    a2, b2, _, _ = level_derivatives_at(th2, thd2, ga2, gad2, pm, fm, drive, p)
    th3 = th + 0.5 * h * thd2
    thd3 = thd + 0.5 * h * a2
    ga3 = ga + 0.5 * h * gad2
    gad3 = gad + 0.5 * h * b2
    a3, b3, _, _ = level_derivatives_at(th3, thd3, ga3, gad3, pm, fm, drive, p)
    th4 = th + h * thd3
    thd4 = thd + h * a3
    ga4 = ga + h * gad3
    gad4 = gad + h * b3
    a4, b4, _, _ = level_derivatives_at(th4, thd4, ga4, gad4, pb, fb, drive, p)
    th = th + h / 6.0 * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4)
    ga = ga + h / 6.0 * (gad + 2.0 * gad2 + 2.0 * gad3 + gad4)
    thd = thd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    gad = gad + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return th, thd, ga, gad


@njit(**KERNEL_OPTIONS)
def rk4_level_ideal(th, thd, ga, gad, v0, dv, torque, drive, stroke, n, h, p):
    """`rk4_segment`'s hot path: the ideal source on the level plane, ``n`` substeps of ``h`` s.

    Returns the new (θ, θ̇, γ, γ̇) and the top passes.
    """
    sector = pipe_sector(th + ga)
    passes = 0
    pa, fa = pressure_at_core(torque, v0, stroke, p)
    for k in range(n):
        t0 = k * h
        pm, fm = pressure_at_core(torque, v0 + dv * (t0 + 0.5 * h), stroke, p)
        pb, fb = pressure_at_core(torque, v0 + dv * (t0 + h), stroke, p)
        th, thd, ga, gad = rk4_level_substep(th, thd, ga, gad, h, pa, fa, pm, fm, pb, fb, drive, p)
        pa, fa = pb, fb
        new_sector = pipe_sector(th + ga)
        passes += abs(new_sector - sector)
        sector = new_sector
    return th, thd, ga, gad, passes
