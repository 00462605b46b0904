"""The DC motor on the ball screw (``motor="dc"``): one robot's state advanced under a voltage command.

The command u ∈ [−1, 1] is the fraction of the driver's voltage: |u| drives the motor in the
direction of the stroke (the driver reverses the motor with the stroke, as the ball screw
needs), and the sign of u sets the valves, that is the direction of the flow round the pipe
(the sign of the drive in Eq. (21), as the sign of T_m does for the ideal torque source). The
motor gives T = T_stall (v − ω/ω_0), v the applied voltage fraction (|u|, or |u| through the
optional first-order lag) and ω = (2π/ℓ) s V_L the screw's speed, so its torque falls as the
rod speeds up, down to zero at the no-load speed; the pressure it drives is Eq. (16) with T in
place of |T_m|, and the rod accelerates as V̇_L = s k_rod T (Eq. (8)).

Between stroke reversals the rod's motion has a closed form (`fluidroll_env.physics.rod`); a
reversal is where that motion reaches the end of the cylinder, found by a safeguarded Newton
iteration, and handled exactly as for the ideal source (D_L to the end, V_L := 0, s := −s; the
lag's state carries over). The rolling body and its horizontal position X on the terrain are
integrated between reversals by the same RK4 or Dormand–Prince segments as the ideal source
(`integrate.body_segment`), with the pressure read from the closed form, and the step ends with
the same checks (`integrate.finish_step`: a failed integration, and on a terrain that checks
contact a negative normal force, docs/model.md §11, undo it).

T never leaves ±T_stall: the rod starts every episode at rest and can never outrun the
no-load speed (w ≤ ω_0 ℓ/2π), where T ≥ −T_stall holds; a state set by hand beyond it fails the
step, as a numerical error does, rather than give a wrong answer.
"""

from __future__ import annotations

import math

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
)
from .hardware import H_LAG_RATE, H_NO_LOAD_SPEED, H_SCREW_SPEED_GAIN, H_STALL_TORQUE
from .integrate import FAILED, MAX_SEGMENTS, body_segment, finish_step, resolved_method
from .kernel_parameters import P_ROD_GAIN, P_STROKE_LENGTH
from .rod import dc_reversal_time, dc_rod, dc_rod_motion
from .terrain import T_CHECK_CONTACT

__all__ = ["advance_dc"]


@njit(inline="always", **KERNEL_OPTIONS)
def advance_dc(state, lag, command, duration, max_torque, p, hw, terrain, method, h_max, rtol, atol, normal, report):
    """Advance one robot's state (length-8 array, in place) by ``duration`` s under the DC motor's command.

    Args:
        state: (θ, θ̇, γ, γ̇, D_L, V_L, s, X), updated in place on success.
        lag: the applied voltage fraction v at the start (used only with a lag).
        command: u ∈ [−1, 1], held over ``duration``.
        max_torque: the env's max_torque (N·m): T_stall where the hardware row does not set one.
        p, hw, terrain: the robot's kernel parameter, hardware and terrain rows.
        method, h_max, rtol, atol: the integrator settings (method 0: "auto").
        normal, report: ``normal[0]`` receives the normal force at the end of an accepted step (N)
            on a terrain that checks contact, or with ``report`` on any; NaN otherwise.

    Returns ``(passes, lag, impulse, electrical, mechanical)``: top passes of the core (`FAILED`
    if the integration failed, `LOST_CONTACT` if the carrier would have left the ground,
    docs/model.md §11; the state then untouched), the voltage fraction at the end, the
    integral of the signed motor torque over the time (N·m·s), the electrical energy the
    motor drew and the mechanical work it did on the screw (J; both negative while it brakes).
    """
    method = resolved_method(method, p)
    stall = hw[H_STALL_TORQUE] if hw[H_STALL_TORQUE] > 0.0 else max_torque
    no_load = hw[H_NO_LOAD_SPEED]
    lag_rate = hw[H_LAG_RATE]
    k_rod = p[P_ROD_GAIN]
    gain = k_rod * stall
    ratio = hw[H_SCREW_SPEED_GAIN] / no_load
    decay = gain * ratio
    work_mass = hw[H_SCREW_SPEED_GAIN] / k_rod  # m_L (1 + μ_L) / η: shaft work per ½ Δ(w²)
    voltage = abs(command)
    drive = 1.0 if command >= 0.0 else -1.0
    h = min(h_max, 1.0 / (3.0 * lag_rate)) if lag_rate > 0.0 else h_max  # resolve the lag's transient
    v = lag if lag_rate > 0.0 else voltage
    stroke_length = p[P_STROKE_LENGTH]
    check = terrain[T_CHECK_CONTACT] > 0.5
    th, thd, ga, gad = state[THETA], state[THETA_DOT], state[GAMMA], state[GAMMA_DOT]
    x = state[HORIZONTAL_POSITION]
    d = state[ROD_POSITION]
    vel = state[ROD_VELOCITY]
    s = state[STROKE]
    remaining = duration
    passes = 0
    impulse = 0.0
    electrical = 0.0
    mechanical = 0.0
    lowest = math.inf
    for _ in range(MAX_SEGMENTS):
        if remaining <= 0.0:
            break
        w0 = max(s * vel, 0.0)
        if w0 * ratio > 1.0 + 1e-9:  # beyond the no-load speed: unreachable from an env's start
            normal[0] = math.nan
            return FAILED, lag, 0.0, 0.0, 0.0
        offset = v - voltage if lag_rate > 0.0 else 0.0
        rod = dc_rod(w0, gain, decay, voltage, offset, lag_rate, stall, ratio, no_load)
        t_rev = dc_reversal_time(rod, stroke_length - d if s > 0.0 else d, remaining)
        reverses = t_rev <= remaining
        seg = t_rev if reverses else remaining
        w1 = w0
        x1 = 0.0
        if seg > 0.0:
            th, thd, ga, gad, x, k, energy, low = body_segment(th, thd, ga, gad, x, rod, drive, s, seg, method, h,
                                                               rtol, atol, p, terrain, check)
            passes += k
            lowest = min(lowest, low)
            w1, x1, v1 = dc_rod_motion(rod, seg)
            impulse += (w1 - w0) / k_rod  # ∫ T dt, since w' = k_rod T
            mechanical += work_mass * 0.5 * (w1 * w1 - w0 * w0)  # ∫ T ω dt
            electrical += energy if lag_rate > 0.0 else no_load * voltage * (w1 - w0) / k_rod  # ∫ ω_0 v T dt
            v = v1
        if reverses:
            d = stroke_length if s > 0.0 else 0.0  # the cylinder stops to switch cycles
            vel = 0.0
            s = -s
        else:
            d = min(max(d + s * x1, 0.0), stroke_length)
            vel = s * w1
        remaining -= seg
        if not math.isfinite(thd):
            break
    end = dc_rod(max(s * vel, 0.0), gain, decay, voltage, v - voltage if lag_rate > 0.0 else 0.0, lag_rate, stall,
                 ratio, no_load)  # the rod from the end of the step on: the pressure at the core there
    outcome = finish_step(th, thd, ga, gad, x, remaining, lowest, end, drive, s, p, terrain, check, report, normal)
    if outcome < 0:
        return outcome, lag, 0.0, 0.0, 0.0
    state[THETA] = th
    state[THETA_DOT] = thd
    state[GAMMA] = ga
    state[GAMMA_DOT] = gad
    state[ROD_POSITION] = d
    state[ROD_VELOCITY] = vel
    state[STROKE] = s
    state[HORIZONTAL_POSITION] = x
    return passes, v, drive * impulse, electrical, mechanical
