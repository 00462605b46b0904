"""Zero-order-hold stepping of the FluidRoll model with exact stroke reversals.

The motor torque is held constant over a control step ``dt``. The pump rod's
motion, Eq. (8), is then an exact quadratic in time, so each stroke reversal
instant has a closed form: the integrator splits the control step there,
applies the reversal (D_L to the end, V_L := 0, s := −s) and goes on. Between
reversals the rod velocity is known exactly and only the rolling body's four
states, and the centre's horizontal position X on its terrain (docs/model.md §11),
are integrated numerically:

* ``"rk4"``: classical Runge–Kutta with substeps of at most ``h_max`` (default
  2.5 ms, 8 substeps per 20 ms step). Serves the default model.
* ``"dopri5"``: adaptive Dormand–Prince 5(4) with error control. Needed by the
  literal ``pipe_reynolds_speed="pump"`` variant, whose loss term brakes the
  core sharply right after every reversal.
* ``"auto"`` (the default) picks ``"dopri5"`` for the ``"pump"`` variant and
  ``"rk4"`` otherwise.

The segments read the rod's motion from a *rod* tuple (`fluidroll_env.physics.rod`), so that
the same RK4 and Dormand–Prince code serves the ideal torque source (`advance_one`) and the DC
motor (`motor.advance_dc`); both end a step with `finish_step`, the terrain's contact check
(docs/model.md §11 Contact) included. All functions work on batches (batch-first arrays); the
single environment is a batch of one. The compiled kernels are shared by every environment class.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from .dynamics import (
    GAMMA,
    GAMMA_DOT,
    HORIZONTAL_POSITION,
    KERNEL_OPTIONS,
    ROD_POSITION,
    ROD_VELOCITY,
    STATE_SIZE,
    STROKE,
    THETA,
    THETA_DOT,
    as_batch,
    body_derivatives_at,
    contact_force_under,
    level_derivatives_at,
    normal_force,
    pressure_at_core,
    terrain_rows,
)
from .kernel_parameters import P_BODY_RADIUS, P_PUMP_REYNOLDS, P_ROD_GAIN, P_STROKE_LENGTH
from .level import (
    MAX_SEGMENTS,
    advance_level,
    next_segment,
    pipe_sector,
    rk4_level_substep,
    rod_after,
    stroke_reversal_time,
)
from .rod import ROD_IDEAL, dc_pressure, dc_rod_grid, ideal_rod, rod_pressure
from .settings import IntegratorSettings
from .terrain import T_CHECK_CONTACT, T_KNOTS, slope_terms, slope_terms_near

__all__ = ["advance", "advance_inplace", "advance_one", "run_rows", "stroke_reversal_time", "rk4_segment",
           "dopri5_segment", "body_segment", "advance_level", "advance_segments", "level_end_force",
           "next_segment", "rod_after", "resolved_method", "takes_level_path", "step_failed", "finish_step", "RK4",
           "DOPRI5", "LOST_CONTACT", "FAILED"]

RK4, DOPRI5 = 1, 2
"""Method codes of `IntegratorSettings.code` (0 is "auto")."""


@njit(inline="always", **KERNEL_OPTIONS)
def _stage_slope(x, terrain, radius, level, knot):
    """(sin α, cos α, α', knot) at a stage's X (docs/model.md §11): constants on the level plane, else from the
    terrain row, the knot search starting at ``knot``, the knot the previous stage found."""
    if level:
        return 0.0, 1.0, 0.0, knot
    return slope_terms_near(x, terrain, radius, knot)


@njit(inline="always", **KERNEL_OPTIONS)
def rk4_body_substep(th, thd, ga, gad, x, h, pa, fa, pm, fm, pb, fb, drive, p, terrain, level, check, knot):
    """One classical RK4 substep of (θ, θ̇, γ, γ̇) and X over ``h`` s on the terrain row ``terrain``.

    ``pa, fa``, ``pm, fm``, ``pb, fb`` are the pressure at the core (Pa) and the pump flow (m/s)
    at the substep's start, middle and end; ``drive``'s sign is the flow's direction (Eq. (21)).
    Each stage reads the slope terms at its own X (docs/model.md §11; on the ``level`` plane they
    are constants and X is left to the caller). Returns the new (θ, θ̇, γ, γ̇, X), the knot the
    last stage found and, if ``check``, the normal force at the substep's start (N; +inf otherwise).
    """
    radius = p[P_BODY_RADIUS]
    s1, c1, r1, knot = _stage_slope(x, terrain, radius, level, knot)
    a1, b1, cc, sc = body_derivatives_at(th, thd, ga, gad, pa, fa, drive, s1, c1, r1, p)
    normal = normal_force(thd, thd + gad, a1 + b1, cc, sc, c1, r1, p) if check else math.inf
    x1 = radius * thd * c1  # X' = R θ̇ cos α
    th2 = th + 0.5 * h * thd
    thd2 = thd + 0.5 * h * a1
    ga2 = ga + 0.5 * h * gad
    gad2 = gad + 0.5 * h * b1
    s2, c2, r2, knot = _stage_slope(x + 0.5 * h * x1, terrain, radius, level, knot)
    a2, b2, _, _ = body_derivatives_at(th2, thd2, ga2, gad2, pm, fm, drive, s2, c2, r2, p)
    x2 = radius * thd2 * c2
    th3 = th + 0.5 * h * thd2
    thd3 = thd + 0.5 * h * a2
    ga3 = ga + 0.5 * h * gad2
    gad3 = gad + 0.5 * h * b2
    s3, c3, r3, knot = _stage_slope(x + 0.5 * h * x2, terrain, radius, level, knot)
    a3, b3, _, _ = body_derivatives_at(th3, thd3, ga3, gad3, pm, fm, drive, s3, c3, r3, p)
    x3 = radius * thd3 * c3
    th4 = th + h * thd3
    thd4 = thd + h * a3
    ga4 = ga + h * gad3
    gad4 = gad + h * b3
    s4, c4, r4, knot = _stage_slope(x + h * x3, terrain, radius, level, knot)
    a4, b4, _, _ = body_derivatives_at(th4, thd4, ga4, gad4, pb, fb, drive, s4, c4, r4, p)
    x4 = radius * thd4 * c4
    th = th + h / 6.0 * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4)
    ga = ga + h / 6.0 * (gad + 2.0 * gad2 + 2.0 * gad3 + gad4)
    thd = thd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    gad = gad + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    if not level:
        x = x + h / 6.0 * (x1 + 2.0 * x2 + 2.0 * x3 + x4)
    return th, thd, ga, gad, x, knot, normal


@njit(**KERNEL_OPTIONS)
def rk4_segment(th, thd, ga, gad, x, rod, drive, stroke, duration, h_max, p, terrain, check):
    """Integrate the body state (θ, θ̇, γ, γ̇) and X over ``duration`` (s) with RK4, the rod moving as ``rod``.

    The rod's motion is known in closed form (`fluidroll_env.physics.rod`), so the pressure at
    the core is a function of time alone: it is evaluated once per stage time (start, middle,
    end of each substep) and shared; the DC motor's rod speed on that grid of stage times comes
    from its exact recurrence (`rod.dc_rod_grid`). The slope terms come from the terrain row at
    each stage's X (docs/model.md §11); on the level plane without the contact check the
    substep is `rk4_level_substep`. Returns the new (θ, θ̇, γ, γ̇, X), the number of top passes,
    the motor's electrical energy over the segment (J, Simpson's rule on the stage times; 0 for
    the ideal source) and, if ``check``, the lowest normal force at the substeps' starts (N;
    +inf otherwise). It works on scalars only: no memory is allocated, so threads stepping
    robots never contend.
    """
    n = max(1, int(math.ceil(duration / h_max - 1e-9)))
    h = duration / n
    level = terrain[T_KNOTS] == 0.0  # the flat plane: the slope terms are constants (0, 1, 0)
    ideal = rod[0] == ROD_IDEAL
    sector = pipe_sector(th + ga)
    passes = 0
    energy = 0.0
    lowest = math.inf
    fast = level and not check
    knot = -1  # the terrain knot last found: where the search for the next stage's starts
    th_start, x_start = th, x
    if ideal:  # V_L(t) = V_0 + a t, the screw at |T_m| (`rod.ideal_rod`)
        pa, fa = pressure_at_core(rod[3], rod[1], stroke, p)
        ea = 0.0
        q = g = c = r = w = 0.0
    else:
        q, g, c, r = dc_rod_grid(rod, 0.5 * h)
        w = rod[1]
        pa, fa, ea = dc_pressure(rod, w, rod[4] + rod[5], stroke, p)
    lag = 1.0
    for k in range(n):
        if ideal:
            t0 = k * h
            pm, fm = pressure_at_core(rod[3], rod[1] + rod[2] * (t0 + 0.5 * h), stroke, p)
            pb, fb = pressure_at_core(rod[3], rod[1] + rod[2] * (t0 + h), stroke, p)
            em = eb = 0.0
        else:
            w = q * w + g + c * lag
            lag *= r
            pm, fm, em = dc_pressure(rod, w, rod[4] + rod[5] * lag, stroke, p)
            w = q * w + g + c * lag
            lag *= r
            pb, fb, eb = dc_pressure(rod, w, rod[4] + rod[5] * lag, stroke, p)
            energy += h / 6.0 * (ea + 4.0 * em + eb)
        if fast:
            th, thd, ga, gad = rk4_level_substep(th, thd, ga, gad, h, pa, fa, pm, fm, pb, fb, drive, p)
        else:
            th, thd, ga, gad, x, knot, normal = rk4_body_substep(th, thd, ga, gad, x, h, pa, fa, pm, fm, pb, fb,
                                                                 drive, p, terrain, level, check, knot)
            lowest = min(lowest, normal)
        pa, fa, ea = pb, fb, eb
        new_sector = pipe_sector(th + ga)
        passes += abs(new_sector - sector)
        sector = new_sector
    if level:  # X' = R θ̇: RK4 moves X by exactly R times what it moves θ
        x = x_start + p[P_BODY_RADIUS] * (th - th_start)
    return th, thd, ga, gad, x, passes, energy, lowest


# Dormand–Prince 5(4) coefficients.
_C = (0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0)
_A = (
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0),
    (44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0),
    (19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0),
    (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0),
    (35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0),
)
_E = (71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)


@njit(**KERNEL_OPTIONS)
def _f(y, t, rod, stroke, drive, p, terrain, check, out):
    """Derivatives of y = (θ, θ̇, γ, γ̇, X) at time ``t`` of the rod's segment into ``out``.

    Returns the motor's electrical power there (W) and, if ``check``, the normal force (N; +inf otherwise).
    """
    pressure, flow, power = rod_pressure(rod, t, stroke, p)
    sin_a, cos_a, alpha_rate = slope_terms(y[4], terrain, p[P_BODY_RADIUS])
    a, b, c, sn = body_derivatives_at(y[0], y[1], y[2], y[3], pressure, flow, drive, sin_a, cos_a, alpha_rate, p)
    out[0] = y[1]
    out[1] = a
    out[2] = y[3]
    out[3] = b
    out[4] = p[P_BODY_RADIUS] * y[1] * cos_a  # X' = R θ̇ cos α, docs/model.md §11
    if not check:
        return power, math.inf
    return power, normal_force(y[1], y[1] + y[3], a + b, c, sn, cos_a, alpha_rate, p)


@njit(**KERNEL_OPTIONS)
def _scaled_rms(e, y0, y1, rtol, atol):
    """The error norm of the body states (θ, θ̇, γ, γ̇); X follows θ and is not part of the step control."""
    acc = 0.0
    for i in range(4):
        sc = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        acc += (e[i] / sc) ** 2
    return math.sqrt(acc / 4.0)


@njit(**KERNEL_OPTIONS)
def dopri5_segment(y, rod, drive, stroke, duration, rtol, atol, p, terrain, check):
    """Integrate ``y`` = (θ, θ̇, γ, γ̇, X) in place over ``duration`` (s) with adaptive Dormand–Prince 5(4).

    The rod moves as ``rod``; the slope terms come from the terrain row at each stage's X
    (docs/model.md §11). Returns the number of top passes, the motor's electrical energy (J, the
    method's fifth-order quadrature of its power on each accepted step) and, if ``check``, the
    lowest normal force at the accepted steps (N; +inf otherwise).
    """
    k = np.empty((7, 5))
    power = np.empty(7)
    ytmp = np.empty(5)
    ynew = np.empty(5)
    err = np.empty(5)
    power[0], lowest = _f(y, 0.0, rod, stroke, drive, p, terrain, check, k[0])
    # Initial step size, Hairer–Nørsett–Wanner II.4.
    d0 = 0.0
    d1 = 0.0
    for i in range(4):
        sc = atol + rtol * abs(y[i])
        d0 += (y[i] / sc) ** 2
        d1 += (k[0, i] / sc) ** 2
    d0 = math.sqrt(d0 / 4.0)
    d1 = math.sqrt(d1 / 4.0)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h = min(h, duration)
    for i in range(5):
        ytmp[i] = y[i] + h * k[0, i]
    _f(ytmp, h, rod, stroke, drive, p, terrain, False, k[1])
    d2 = 0.0
    for i in range(4):
        sc = atol + rtol * abs(y[i])
        d2 += ((k[1, i] - k[0, i]) / sc) ** 2
    d2 = math.sqrt(d2 / 4.0) / h
    dmax = max(d1, d2)
    h1 = max(1e-6, h * 1e-3) if dmax <= 1e-15 else (0.01 / dmax) ** 0.2
    h = min(100.0 * h, h1, duration)

    t = 0.0
    sector = pipe_sector(y[0] + y[2])
    passes = 0
    energy = 0.0
    normal = math.inf
    while t < duration:
        if h >= duration - t:
            h = duration - t
            last = True
        else:
            last = False
        for s in range(1, 7):
            for i in range(5):
                acc = y[i]
                for j in range(s):
                    acc += h * _A[s][j] * k[j, i]
                ytmp[i] = acc
            if s == 6:
                for i in range(5):
                    ynew[i] = ytmp[i]
            power[s], normal = _f(ytmp, t + _C[s] * h, rod, stroke, drive, p, terrain, check and s == 6, k[s])
        for i in range(4):
            e = 0.0
            for j in range(7):
                e += _E[j] * k[j, i]
            err[i] = h * e
        en = _scaled_rms(err, y, ynew, rtol, atol)
        if not math.isfinite(en):
            en = 1e10
        if en <= 1.0:
            t = duration if last else t + h
            for j in range(6):
                energy += h * _A[6][j] * power[j]  # the fifth-order weights, as a quadrature of the power
            power[0] = power[6]
            for i in range(5):
                y[i] = ynew[i]
                k[0, i] = k[6, i]  # first same as last
            lowest = min(lowest, normal)  # stage 7 was evaluated at the new state
            new_sector = pipe_sector(y[0] + y[2])
            passes += abs(new_sector - sector)
            sector = new_sector
            factor = 5.0 if en == 0.0 else min(5.0, 0.9 * en ** -0.2)
        else:
            factor = max(0.2, 0.9 * en ** -0.2)
        h = h * factor
        if not h > 1e-14 or not math.isfinite(y[0] + y[1] + y[2] + y[3] + y[4]):
            # Step size collapsed or the state blew up: leave a non-finite state for the caller to report.
            y[1] = math.nan
            return passes, energy, lowest
    return passes, energy, lowest


@njit(inline="always", **KERNEL_OPTIONS)  # a dispatch: inlined, its segments stay calls
def body_segment(th, thd, ga, gad, x, rod, drive, stroke, duration, method, h_max, rtol, atol, p, terrain, check):
    """One stretch between stroke reversals with the method ``method`` (`RK4` or `DOPRI5`; never 0).

    Returns (θ, θ̇, γ, γ̇, X), the top passes, the motor's electrical energy (J) and the lowest
    normal force (N; +inf unless ``check``), as `rk4_segment` and `dopri5_segment` do.
    """
    if method == DOPRI5:
        y = np.array((th, thd, ga, gad, x))
        passes, energy, lowest = dopri5_segment(y, rod, drive, stroke, duration, rtol, atol, p, terrain, check)
        return y[0], y[1], y[2], y[3], y[4], passes, energy, lowest
    return rk4_segment(th, thd, ga, gad, x, rod, drive, stroke, duration, h_max, p, terrain, check)


BLOW_UP_RATE = 1e4
"""A carrier or core rate (rad/s) beyond which the integration is taken to have blown up."""

FAILED = -1
"""What `advance_one` returns when the integration failed (non-finite or exploding state)."""
LOST_CONTACT = -2
"""What `advance_one` returns when the normal force turned negative (docs/model.md §11 Contact)."""


@njit(**KERNEL_OPTIONS)
def resolved_method(method, p):
    """The integration method code for a robot with parameter row ``p``: ``method``, or for 0 ("auto")
    `DOPRI5` with the ``"pump"`` Reynolds variant and `RK4` otherwise."""
    if method == 0:
        return DOPRI5 if p[P_PUMP_REYNOLDS] > 0.5 else RK4
    return method


@njit(**KERNEL_OPTIONS)
def takes_level_path(method, terrain):
    """Whether a step by ``method`` (resolved) on the terrain row ``terrain`` is the flat plane's hot path,
    `advance_level`: RK4, level ground, no contact check."""
    return method == RK4 and terrain[T_KNOTS] == 0.0 and not terrain[T_CHECK_CONTACT] > 0.5


@njit(**KERNEL_OPTIONS)
def step_failed(th, thd, ga, gad, x, remaining):
    """Whether a step that ended at (θ, θ̇, γ, γ̇, X) with ``remaining`` s left failed: a non-finite state,
    a rate beyond `BLOW_UP_RATE`, or time left over."""
    finite = math.isfinite(th) and math.isfinite(ga) and math.isfinite(x)
    return not (finite and abs(thd) < BLOW_UP_RATE and abs(gad) < BLOW_UP_RATE) or remaining > 0.0


@njit(**KERNEL_OPTIONS)
def finish_step(th, thd, ga, gad, x, remaining, lowest, rod, drive, stroke, p, terrain, check, report, normal):
    """Whether a step that ended at (θ, θ̇, γ, γ̇, X) is accepted: 0, or `FAILED` / `LOST_CONTACT`.

    It failed if the state is not finite, a rate exceeds `BLOW_UP_RATE`, or ``remaining`` s of
    the step were left; it lost contact if ``check`` and the normal force was negative at a
    substep (``lowest``, N) or is at the end (docs/model.md §11 Contact). ``rod`` is the rod's
    motion from the end on (its time 0 is the end of the step) and ``drive`` the flow's
    direction, which set the pressure at the core there. ``normal[0]`` receives the normal force
    at the end of an accepted step (N) if ``check`` or ``report``, else NaN.
    """
    normal[0] = math.nan
    if step_failed(th, thd, ga, gad, x, remaining):
        return FAILED
    if check or report:
        pressure, flow, _ = rod_pressure(rod, 0.0, stroke, p)
        end = contact_force_under(th, thd, ga, gad, x, pressure, flow, drive, p, terrain)
        if check and not min(lowest, end) >= 0.0:
            return LOST_CONTACT
        normal[0] = end
    return 0


@njit(**KERNEL_OPTIONS)
def advance_segments(th, thd, ga, gad, x, d, v, s, torque, dt, p, terrain, method, h_max, rtol, atol, check):
    """`advance_level` for any terrain and method (`RK4` or `DOPRI5`), each segment a `body_segment`; also
    returns the lowest normal force at the substeps (N; +inf unless ``check``)."""
    accel = p[P_ROD_GAIN] * abs(torque)
    stroke_length = p[P_STROKE_LENGTH]
    remaining = dt
    passes = 0
    lowest = math.inf
    for _ in range(MAX_SEGMENTS):
        if remaining <= 0.0:
            break
        seg, reverses = next_segment(d, v, s, accel, stroke_length, remaining)
        if seg > 0.0:
            th, thd, ga, gad, x, k, _, low = body_segment(th, thd, ga, gad, x, ideal_rod(v, s * accel, torque),
                                                          torque, s, seg, method, h_max, rtol, atol, p, terrain,
                                                          check)
            passes += k
            lowest = min(lowest, low)
        d, v, s = rod_after(d, v, s, accel, stroke_length, seg, reverses)
        remaining -= seg
        if not math.isfinite(thd):
            break
    return th, thd, ga, gad, x, d, v, s, passes, remaining, lowest


@njit(**KERNEL_OPTIONS)
def level_end_force(th, thd, ga, gad, v, s, torque, p):
    """(N, cos φ) at the end of an `advance_level` step: the normal force (N) under ``torque`` with the rod at
    V_L = ``v``, stroke ``s``, and the cosine of the core's angle φ = θ + γ; what `finish_step` computes on
    level ground, operation for operation."""
    pressure, flow = pressure_at_core(torque, v, s, p)
    a, b, c, sn = level_derivatives_at(th, thd, ga, gad, pressure, flow, torque, p)
    return normal_force(thd, thd + gad, a + b, c, sn, 1.0, 0.0, p), c


@njit(inline="always", **KERNEL_OPTIONS)
def advance_one(state, torque, dt, p, terrain, method, h_max, rtol, atol, normal, report):
    """Advance one robot's state (length-8 array, in place) by ``dt`` seconds at constant ``torque`` (N·m).

    ``terrain`` is the robot's terrain row (`terrain.Terrain.row`). Returns the number of times
    the core passed over the top of the pipe; `FAILED` if the integration produced a non-finite
    state or a rate above `BLOW_UP_RATE`, or could not reach ``dt`` within `MAX_SEGMENTS` stroke
    reversals; `LOST_CONTACT` if the terrain asks for the contact check and the normal force was
    negative at a substep or at the end. In both cases the state is left exactly as it was.
    ``normal[0]`` receives the normal force at the end of an accepted step (N) on a terrain that
    checks contact, or with ``report`` on any, NaN otherwise (`finish_step`).
    """
    method = resolved_method(method, p)
    check = terrain[T_CHECK_CONTACT] > 0.5
    th, thd, ga, gad, x = state[THETA], state[THETA_DOT], state[GAMMA], state[GAMMA_DOT], state[HORIZONTAL_POSITION]
    d, v, s = state[ROD_POSITION], state[ROD_VELOCITY], state[STROKE]
    if takes_level_path(method, terrain):
        th, thd, ga, gad, x, d, v, s, passes, remaining = advance_level(th, thd, ga, gad, x, d, v, s, torque, dt,
                                                                        p, h_max)
        lowest = math.inf
    else:
        th, thd, ga, gad, x, d, v, s, passes, remaining, lowest = advance_segments(
            th, thd, ga, gad, x, d, v, s, torque, dt, p, terrain, method, h_max, rtol, atol, check)
    end = ideal_rod(v, s * (p[P_ROD_GAIN] * abs(torque)), torque)  # the rod from the step's end on
    outcome = finish_step(th, thd, ga, gad, x, remaining, lowest, end, torque, s, p, terrain, check, report, normal)
    if outcome < 0:
        return outcome
    state[THETA] = th
    state[THETA_DOT] = thd
    state[GAMMA] = ga
    state[GAMMA_DOT] = gad
    state[ROD_POSITION] = d
    state[ROD_VELOCITY] = v
    state[STROKE] = s
    state[HORIZONTAL_POSITION] = x
    return passes


@njit(**KERNEL_OPTIONS)
def _advance_rows(states, torques, p, terrains, passes, dt, method, h_max, rtol, atol):
    normal = np.empty(1)
    for i in range(states.shape[0]):
        passes[i] = advance_one(states[i], torques[i], dt, p[i], terrains[i], method, h_max, rtol, atol, normal,
                                False)


def _worker_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


WORKERS = _worker_count()
"""Threads a large batch is split over: the cores this process may run on."""

PARALLEL_THRESHOLD = 512
"""Batches at least this large are split over a thread pool (one thread per core); the
compiled loop releases the GIL, and every robot's arithmetic is the same either way."""

_pool: ThreadPoolExecutor | None = None
_pool_pid: int | None = None


def _thread_pool() -> ThreadPoolExecutor:
    global _pool, _pool_pid
    if _pool is None or _pool_pid != os.getpid():  # a forked child needs its own threads
        _pool = ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="fluidroll")
        _pool_pid = os.getpid()
    return _pool


def run_rows(kernel, rows: tuple, scalars: tuple, parallel: bool | None = None, tail: tuple = ()) -> None:
    """Call the compiled ``kernel(*rows, *tail, *scalars)`` on a batch, split over threads when it pays.

    ``rows`` are arrays whose first axis is the batch (the kernel treats each row on its own),
    ``tail`` arguments every part receives whole; by default batches of at least
    `PARALLEL_THRESHOLD` rows are cut into a few chunks per core, each run by a thread of a
    pool (the kernels release the GIL).
    """
    n = rows[0].shape[0]
    if parallel is None:
        parallel = n >= PARALLEL_THRESHOLD and WORKERS > 1
    if not parallel:
        kernel(*rows, *tail, *scalars)
        return
    # A few chunks per thread even out robots whose steps cost more (reversals, adaptive steps).
    bounds = np.linspace(0, n, min(n, 2 * WORKERS) + 1).astype(int)
    pool = _thread_pool()
    futures = [
        pool.submit(kernel, *(r[a:b] for r in rows), *tail, *scalars) for a, b in zip(bounds[:-1], bounds[1:])
        if b > a
    ]
    for future in futures:
        future.result()


def advance_inplace(states, torques, dt, param_matrix, passes, settings: IntegratorSettings | None = None,
                    parallel=None, terrains=None):
    """Advance a batch of states in place by ``dt`` s.

    Args:
        states: (N, 8) C-contiguous float64 array, updated in place.
        torques: (N,) float64 motor torques (N·m), held over the step.
        dt: control step (s).
        param_matrix: (N, K) float64 kernel parameters (see `kernel_parameters.params_matrix`).
        passes: (N,) int64 array that receives the number of top passes per robot, or `FAILED` /
            `LOST_CONTACT` where the step was refused (that robot's state is then unchanged).
        settings: the `IntegratorSettings` (None: the defaults).
        parallel: split the batch over one thread per core (True) or not (False); by default
            only for N ≥ `PARALLEL_THRESHOLD` on a machine with several cores.
        terrains: (N, width) float64 terrain rows (see `dynamics.terrain_rows`); None: the flat plane.
    """
    settings = settings or IntegratorSettings()
    if terrains is None:
        terrains = terrain_rows(None, states.shape[0])
    run_rows(
        _advance_rows, (states, torques, param_matrix, terrains, passes),
        (dt, settings.code, settings.h_max, settings.rtol, settings.atol), parallel,
    )


def advance(state, torque, dt, params, settings: IntegratorSettings | None = None, terrain=None):
    """Pure form of `advance_inplace`: the state after ``dt`` seconds of constant ``torque``.

    Args:
        state: (N, 8) or (8,) state (θ, θ̇, γ, γ̇, D_L, V_L, s, X).
        torque: motor torque T_m (N·m), scalar or (N,).
        dt: duration (s) > 0.
        params: a `FluidRollParams`, or a sequence of N of them.
        terrain: a `Terrain` for every row (default the flat plane), or a sequence of N of them.

    Returns:
        ``(new_state, top_passes)``: the (N, 8) state and the (N,) number of times each core
        passed over the top of the pipe (`FAILED` or `LOST_CONTACT` where the step was refused
        and the state was kept).
    """
    single = np.ndim(state) == 1
    states, torques, p = as_batch(state, torque, params)
    states = states.copy()
    passes = np.zeros(states.shape[0], dtype=np.int64)
    advance_inplace(states, torques, float(dt), np.ascontiguousarray(p), passes, settings,
                    terrains=terrain_rows(terrain, states.shape[0]))
    assert states.shape[1] == STATE_SIZE
    return (states[0], passes[0]) if single else (states, passes)
