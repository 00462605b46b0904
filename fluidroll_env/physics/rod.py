"""The pump rod's motion between two stroke reversals, in closed form, and the pressure it drives.

Within one control step (or the part of it a latency leaves to one command) the motor's input
is constant, so the rod's speed along its stroke, w = s V_L ≥ 0, has a closed form in the time
t since the segment began; the integrator reads the rod and the pressure at the core from it
(`rod_pressure`), and finds each stroke reversal where the rod reaches its end. A *rod* is a
tuple of 10 floats, built by `ideal_rod` or `dc_rod`:

* the ideal torque source (``motor="torque"``, Eq. (8)): V_L(t) = V_0 + s k_rod |T_m| t, the
  screw driven with |T_m|; the reversal time solves a quadratic (`level.stroke_reversal_time`);
* the DC motor (``motor="dc"``): the screw turns at ω = (2π/ℓ) w and the motor gives
  T = T_stall (v − ω/ω_0) in the stroke direction, where v ≥ 0 is the applied voltage
  fraction (|u| of the command u, whose sign sets the valves): either v = |u| at once, or
  through a first-order lag v(t) = |u| + (v_0 − |u|) e^{−αt}, α = 1/``motor_time_constant``.
  With K = k_rod T_stall and λ = K (2π/ℓ)/ω_0, w' = K v − λ w, so

      w(t) = w_0 e^{−λt} + K |u| t φ1(−λt) + K b D(t)
      x(t) = w_0 t φ1(−λt) + K |u| t² φ2(−λt) + K b X(t)        (the distance travelled)

  with b = v_0 − |u|, D(t) = (e^{−αt} − e^{−λt})/(λ − α) and X(t) = ∫₀ᵗ D, written with the
  functions φ1(z) = (e^z − 1)/z and φ2(z) = (e^z − 1 − z)/z² so that they stay exact as λ → 0
  (ω_0 → ∞: the ideal source) and as α → λ. The reversal time has no closed form here:
  `dc_reversal_time` finds it by a safeguarded Newton iteration on the monotone x(t).

The electrical power of the DC motor is ω_0 v T (voltage times current, with the torque
constant equal to the back-EMF constant), its mechanical power T ω; the copper loss
ω_0 T² / T_stall is their difference.
"""

from __future__ import annotations

import math

from numba import njit

from .dynamics import KERNEL_OPTIONS, pressure_at_core, pressure_from_pump

__all__ = ["ROD_IDEAL", "ROD_DC", "SERIES_LIMIT", "ideal_rod", "dc_rod", "phi1", "phi2", "dc_rod_motion",
           "rod_pressure", "dc_pressure", "dc_rod_grid",
           "dc_reversal_time"]

ROD_IDEAL = 0.0
"""Kind of a rod driven by the ideal torque source."""
ROD_DC = 1.0
"""Kind of a rod driven by the DC motor."""


@njit(**KERNEL_OPTIONS)
def ideal_rod(rod_velocity, acceleration, torque):
    """The rod of the ideal torque source: V_L(t) = ``rod_velocity`` + ``acceleration`` t, the screw at |``torque``|."""
    return (ROD_IDEAL, rod_velocity, acceleration, torque, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(**KERNEL_OPTIONS)
def dc_rod(speed, stall_gain, decay, voltage, lag_offset, lag_rate, stall_torque, speed_ratio, no_load_speed):
    """The rod of the DC motor over a segment.

    ``speed`` w_0 = s V_L ≥ 0 (m/s) at its start; ``stall_gain`` K = k_rod T_stall (m/s²);
    ``decay`` λ (1/s); ``voltage`` |u|; ``lag_offset`` b = v_0 − |u| (0 without a lag);
    ``lag_rate`` α (1/s); ``stall_torque`` T_stall (N·m); ``speed_ratio`` (2π/ℓ)/ω_0 (s/m);
    ``no_load_speed`` ω_0 (rad/s).
    """
    return (ROD_DC, speed, stall_gain, decay, voltage, lag_offset, lag_rate, stall_torque, speed_ratio,
            no_load_speed)


SERIES_LIMIT = 0.05
"""Below this |z| the φ functions are their Taylor series to z⁸ (error below 1e-18): no exponential at all
in the common case, the rod's decay over a control step (λ dt ≈ 0.04 for the default motor)."""


@njit(**KERNEL_OPTIONS)
def phi1(z):
    """(e^z − 1)/z, 1 at z = 0, to full precision for every z ≤ 0."""
    if abs(z) < SERIES_LIMIT:
        return 1.0 + z * (1.0 / 2.0 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z * (1.0 / 120.0 + z * (
            1.0 / 720.0 + z * (1.0 / 5040.0 + z * (1.0 / 40320.0 + z / 362880.0)))))))
    return math.expm1(z) / z


@njit(**KERNEL_OPTIONS)
def phi2(z):
    """(e^z − 1 − z)/z², 1/2 at z = 0, to full precision for every z ≤ 0."""
    if abs(z) < SERIES_LIMIT:
        return 0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z * (1.0 / 120.0 + z * (1.0 / 720.0 + z * (
            1.0 / 5040.0 + z * (1.0 / 40320.0 + z * (1.0 / 362880.0 + z / 3628800.0)))))))
    return (math.expm1(z) - z) / (z * z)


@njit(**KERNEL_OPTIONS)
def _lag_terms(decay, lag_rate, t):
    """D(t) = (e^{−αt} − e^{−λt})/(λ − α) and X(t) = ∫₀ᵗ D, symmetric in α and λ."""
    low = min(decay, lag_rate)
    high = max(decay, lag_rate)
    gap = (high - low) * t
    d = t * math.exp(-low * t) * phi1(-gap)
    if gap < 1e-5:  # the divided difference of φ1 becomes its derivative, φ1 − φ2
        z = -0.5 * (low + high) * t
        x = t * t * (phi1(z) - phi2(z))
    else:
        x = t * t * (phi1(-low * t) - phi1(-high * t)) / gap
    return d, x


@njit(**KERNEL_OPTIONS)
def dc_rod_motion(rod, t):
    """``(w, x, v)`` of a DC rod ``t`` s into its segment: speed (m/s), distance (m), applied voltage fraction."""
    w0, gain, decay, voltage, offset = rod[1], rod[2], rod[3], rod[4], rod[5]
    z = -decay * t
    f1 = phi1(z)
    w = w0 * math.exp(z) + gain * voltage * t * f1
    x = w0 * t * f1 + gain * voltage * t * t * phi2(z)
    v = voltage
    if offset != 0.0:
        d, xd = _lag_terms(decay, rod[6], t)
        w += gain * offset * d
        x += gain * offset * xd
        v = voltage + offset * math.exp(-rod[6] * t)
    return w, x, v


@njit(**KERNEL_OPTIONS)
def _dc_rod_speed(rod, t):
    """``(w, v)`` of a DC rod ``t`` s into its segment: the speed of `dc_rod_motion` with one exponential."""
    w0, gain, decay, voltage, offset = rod[1], rod[2], rod[3], rod[4], rod[5]
    z = -decay * t
    if abs(z) < SERIES_LIMIT:
        f1 = phi1(z)
        e = 1.0 + z * f1
    else:
        e = math.exp(z)
        f1 = (e - 1.0) / z  # |z| ≥ 0.05: at most 1e-14 relative error
    w = w0 * e + gain * voltage * t * f1
    if offset == 0.0:
        return w, voltage
    # The lag's terms from e = e^{−λt} and one more exponential: D = t e^{−low t} φ1(−gap t), e^{−αt}.
    lag_rate = rod[6]
    gap = abs(lag_rate - decay) * t
    if gap < SERIES_LIMIT:
        g1 = phi1(-gap)
        eg = 1.0 - gap * g1
    else:
        eg = math.exp(-gap)
        g1 = (1.0 - eg) / gap
    if lag_rate >= decay:  # low = λ, so e^{−αt} = e^{−λt} e^{−gap}
        return w + gain * offset * t * e * g1, voltage + offset * e * eg
    lag = math.exp(-lag_rate * t)
    return w + gain * offset * t * lag * g1, voltage + offset * lag


@njit(**KERNEL_OPTIONS)
def rod_pressure(rod, t, stroke, p):
    """``(P_p, V_p, electrical power)`` ``t`` s into the rod's segment: Pa, m/s, W (0 for the ideal source)."""
    if rod[0] == ROD_IDEAL:
        pressure, flow = pressure_at_core(rod[3], rod[1] + rod[2] * t, stroke, p)
        return pressure, flow, 0.0
    w, v = _dc_rod_speed(rod, t)
    return dc_pressure(rod, w, v, stroke, p)


@njit(**KERNEL_OPTIONS)
def dc_pressure(rod, speed, voltage, stroke, p):
    """``(P_p, V_p, electrical power)`` of a DC rod at ``speed`` w (m/s) under the voltage fraction ``voltage``."""
    torque = rod[7] * (voltage - rod[8] * speed)
    pressure, flow = pressure_from_pump(torque, stroke * speed, stroke, p)
    return pressure, flow, rod[9] * voltage * torque


@njit(**KERNEL_OPTIONS)
def dc_rod_grid(rod, delta):
    """``(q, g, c, r)``: a DC rod's speed on a grid of ``delta`` s, exactly, without an exponential per point.

    From one grid point to the next, w ← q w + g + c L and L ← r L, where L = e^{−αt} is the
    lag's factor (1 at the segment's start): q = e^{−λδ}, g = K |u| δ φ1(−λδ), c = K b D(δ),
    r = e^{−αδ}; the voltage fraction is |u| + b L. This is the closed form's own recurrence, so
    the integrator's stage times, a uniform grid, cost a few multiplications each.
    """
    gain, decay, voltage, offset = rod[2], rod[3], rod[4], rod[5]
    z = -decay * delta
    f1 = phi1(z)
    q = 1.0 + z * f1
    g = gain * voltage * delta * f1
    if offset == 0.0:
        return q, g, 0.0, 1.0
    d, _ = _lag_terms(decay, rod[6], delta)
    return q, g, gain * offset * d, math.exp(-rod[6] * delta)


@njit(**KERNEL_OPTIONS)
def dc_reversal_time(rod, distance, horizon):
    """Time (s) at which a DC rod has travelled ``distance`` (m), if within ``horizon`` s; else ``inf``.

    x(t) never decreases (w ≥ 0), so the root is unique; Newton steps that leave the bracket
    are replaced by bisection, and the iteration stops at a relative step of 1e-14.
    """
    if distance <= 0.0:
        return 0.0
    # w' = K v − λ w ≤ K max(v): the rod travels at most w_0 h + ½ K max(v) h², which most steps stay short of.
    most = horizon * (rod[1] + 0.5 * horizon * rod[2] * (rod[4] + max(rod[5], 0.0)))
    if most < distance:
        return math.inf
    w, x, _ = dc_rod_motion(rod, horizon)
    if x < distance:
        return math.inf
    lo, hi = 0.0, horizon
    t = horizon * distance / x
    for _ in range(200):
        w, x, _ = dc_rod_motion(rod, t)
        f = x - distance
        if f >= 0.0:
            hi = t
        else:
            lo = t
        step = t - f / w if w > 0.0 else -1.0
        if not lo <= step <= hi:
            step = 0.5 * (lo + hi)
        if abs(step - t) <= 1e-14 * t or hi - lo <= 1e-15 * hi:
            return min(max(step, lo), hi)
        t = step
    return hi
