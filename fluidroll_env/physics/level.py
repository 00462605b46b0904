"""The hot path of the flat plane: RK4 substeps on level ground, small enough to be inlined, and the ideal
source's stroke reversals (the rod's closed-form motion, Eq. (8)) that split a step into segments.

On level ground (α = α' = 0, docs/model.md §2) with the ideal torque source and no contact check,
`advance_level` steps a robot segment by segment through `rk4_level_ideal`, whose substep
`rk4_level_substep` evaluates `dynamics.level_derivatives_at` four times. The compiler inlines
all of it into one loop, with no call and no array reference count per stage; every operation
is the one the general `integrate.rk4_body_substep` performs on level ground, so the flat
trajectories are bit for bit those of the general path.
"""

from __future__ import annotations

import math

from numba import njit

from .dynamics import KERNEL_OPTIONS, level_derivatives_at, pressure_at_core
from .kernel_parameters import P_BODY_RADIUS, P_ROD_GAIN, P_STROKE_LENGTH

__all__ = ["MAX_SEGMENTS", "pipe_sector", "stroke_reversal_time", "next_segment", "rod_after", "rk4_level_substep",
           "rk4_level_ideal", "advance_level"]

MAX_SEGMENTS = 1_000_000
"""Most integration segments (stretches between stroke reversals) in one control step; a step
that needs more (a stroke of atoms, a rod of no mass) fails rather than end short of ``dt``."""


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


@njit(**KERNEL_OPTIONS)
def stroke_reversal_time(rod_position, rod_velocity, stroke, accel, stroke_length):
    """Time (s) until the rod reaches the end it is heading for; ``inf`` if it never does.

    ``accel`` = k_rod |T_m| ≥ 0 is the rod's acceleration in the stroke direction. The rod
    moves as D(t) = D + V t + ½ s a t², so the arrival time solves a quadratic; the form
    2 d / (u + √(u² + 2 a d)) is its root without cancellation.
    """
    dist = stroke_length - rod_position if stroke > 0.0 else rod_position
    if dist <= 0.0:
        return 0.0
    u = stroke * rod_velocity  # speed towards the end, >= 0 by construction
    denom = u + math.sqrt(max(u * u + 2.0 * accel * dist, 0.0))
    if denom <= 0.0:
        return math.inf
    return 2.0 * dist / denom


@njit(**KERNEL_OPTIONS)
def next_segment(d, v, s, accel, stroke_length, remaining):
    """(length (s), whether it ends in a stroke reversal) of the next segment of a step with ``remaining`` s
    left, the rod at D_L = ``d``, V_L = ``v``, stroke ``s``, accelerating at ``accel`` (m/s²)."""
    t_rev = stroke_reversal_time(d, v, s, accel, stroke_length)
    reverses = t_rev <= remaining
    return (t_rev if reverses else remaining), reverses


@njit(**KERNEL_OPTIONS)
def rod_after(d, v, s, accel, stroke_length, seg, reverses):
    """(D_L, V_L, s) of the ideal source's rod ``seg`` s into a segment from (``d``, ``v``, ``s``), Eq. (8); at a
    stroke reversal the cylinder stops at its end and switches cycles."""
    if reverses:
        return (stroke_length if s > 0.0 else 0.0), 0.0, -s
    return min(max(d + v * seg + 0.5 * s * accel * seg * seg, 0.0), stroke_length), v + s * accel * seg, s


@njit(inline="always", **KERNEL_OPTIONS)
def advance_level(th, thd, ga, gad, x, d, v, s, torque, dt, p, h_max):
    """The flat plane's hot path of `advance_one`, on scalars: the ideal source, RK4, level ground, no
    contact check; the state as (θ, θ̇, γ, γ̇, X, D_L, V_L, s) in and out, then the top passes and the
    time left (s; > 0 only if `MAX_SEGMENTS` did not reach ``dt``).

    Each segment is `rk4_level_ideal`, the same operations as `advance_segments` through
    `rk4_segment`, so the trajectories are bit for bit the same; small and array-free but for
    the parameter row, so that the step kernel inlines it and keeps the robot in registers.
    """
    accel = p[P_ROD_GAIN] * abs(torque)
    stroke_length = p[P_STROKE_LENGTH]
    remaining = dt
    passes = 0
    for _ in range(MAX_SEGMENTS):
        if remaining <= 0.0:
            break
        seg, reverses = next_segment(d, v, s, accel, stroke_length, remaining)
        if seg > 0.0:
            n = max(1, int(math.ceil(seg / h_max - 1e-9)))
            th_new, thd, ga, gad, k = rk4_level_ideal(th, thd, ga, gad, v, s * accel, torque, torque, s, n,
                                                       seg / n, p)
            x = x + p[P_BODY_RADIUS] * (th_new - th)  # X' = R θ̇ on the level plane
            th = th_new
            passes += k
        d, v, s = rod_after(d, v, s, accel, stroke_length, seg, reverses)
        remaining -= seg
        if not math.isfinite(thd):
            break
    return th, thd, ga, gad, x, d, v, s, passes, remaining
