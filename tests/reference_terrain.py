"""An independent reference solution of the FluidRoll model on a terrain (docs/model.md §11).

A second transcription, sharing no code with the package: the state is (θ, θ̇, γ, γ̇, D_L,
V_L, X), the body equations are the Euler–Lagrange equations of §11's

    T = ½ (M_b R² + I_b + m_c R²) θ̇² + ½ m_c (r² φ̇² − 2 R r θ̇ φ̇ cos(φ + α)),
    V = (M_b + m') g h(X) − m' g r cos φ,        X' = R θ̇ cos α,  dα/dθ = R κ,

written in the coordinates (θ, φ) (the package solves the (θ, γ) rows of §11; the two forms
agree only if both are right), with the fluid torque τ_γ of `reference.fluid_torque` acting
on γ. Terrains are callables X ↦ (h, h', h''): exact formulas, or scipy's own evaluation of a
natural cubic spline through points, extended by its end tangents. Integrated with
``solve_ivp`` (DOP853, rtol 1e-12), stroke reversals found as events.
"""

from __future__ import annotations

import math

import numpy as np
from reference import apparent_core_mass, fluid_torque, rod_gain, symbols
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline


def slope_terrain(angle: float):
    """h = X tan(angle)."""
    t = math.tan(angle)
    return lambda x: (x * t, t, 0.0)


def spline_terrain(xs, hs):
    """The natural cubic spline through the points, straight beyond the ends (scipy evaluates it)."""
    xs = np.asarray(xs, dtype=float)
    spline = CubicSpline(xs, np.asarray(hs, dtype=float), bc_type="natural")
    lo, hi = xs[0], xs[-1]
    h_lo, h_hi = float(spline(lo)), float(spline(hi))
    s_lo, s_hi = float(spline(lo, 1)), float(spline(hi, 1))

    def shape(x):
        if x < lo:
            return h_lo + s_lo * (x - lo), s_lo, 0.0
        if x > hi:
            return h_hi + s_hi * (x - hi), s_hi, 0.0
        return float(spline(x)), float(spline(x, 1)), float(spline(x, 2))

    return shape


def accelerations(x, torque, stroke, c, terrain):
    """(θ̈, φ̈) from the Lagrangian above, and the slope terms (sin α, cos α, κ) at X."""
    theta, theta_dot, gamma, gamma_dot, _d, v_rod, pos = x
    _, dh, ddh = terrain(pos)
    alpha = math.atan(dh)
    kappa = ddh / (1.0 + dh * dh) ** 1.5
    R, r, m_c = c["R"], c["r"], c["m_c"]
    m_app = apparent_core_mass(c)
    phi = theta + gamma
    phi_dot = theta_dot + gamma_dot
    big_a = c["M_b"] * R**2 + c["I_b"] + m_c * R**2
    a = m_c * r**2
    b = m_c * R * r
    cp, sp = math.cos(phi + alpha), math.sin(phi + alpha)
    alpha_rate = R * kappa  # dα/dθ
    tau = fluid_torque(gamma_dot, v_rod, torque, stroke, c)
    # d/dt ∂L/∂θ̇ − ∂L/∂θ = Q_θ = −τ_γ and d/dt ∂L/∂φ̇ − ∂L/∂φ = Q_φ = τ_γ (τ_γ does work on γ = φ − θ):
    #   A θ̈ − b cos(φ+α) φ̈ + b φ̇² sin(φ+α) + (M_b + m') g R sin α = −τ_γ
    #   a φ̈ − b cos(φ+α) θ̈ + b α' θ̇² sin(φ+α) + m' g r sin φ = τ_γ
    matrix = np.array([[big_a, -b * cp], [-b * cp, a]])
    forces = np.array([
        -tau - b * phi_dot**2 * sp - (c["M_b"] + m_app) * c["g"] * R * math.sin(alpha),
        tau - b * alpha_rate * theta_dot**2 * sp - m_app * c["g"] * r * math.sin(phi),
    ])
    theta_ddot, phi_ddot = np.linalg.solve(matrix, forces)
    return theta_ddot, phi_ddot, alpha, kappa


def rhs(t, x, torque, stroke, c, terrain):
    """d/dt of (θ, θ̇, γ, γ̇, D_L, V_L, X)."""
    theta_ddot, phi_ddot, alpha, _ = accelerations(x, torque, stroke, c, terrain)
    return [x[1], theta_ddot, x[3], phi_ddot - theta_ddot, x[5], stroke * rod_gain(c) * abs(torque),
            c["R"] * x[1] * math.cos(alpha)]


def _run_interval(x, stroke, torque, t0, t1, c, terrain):
    while t1 - t0 > 1e-15:
        end = c["L_T"] if stroke > 0 else 0.0
        event = lambda t, y, *a, end=end: y[4] - end  # noqa: E731
        event.terminal = True
        event.direction = 1 if stroke > 0 else -1
        sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=1e-12, atol=1e-12,
                        args=(torque, stroke, c, terrain), events=(event,))
        x = sol.y[:, -1].copy()
        if sol.status == 1 and len(sol.t_events[0]) > 0:
            t0 = sol.t_events[0][0]
            x = sol.y_events[0][0].copy()
            x[4] = end
            x[5] = 0.0
            stroke = -stroke
        else:
            t0 = t1
    return x, stroke


def simulate(torques, terrain, dt=0.02, x0=None, stroke=1.0, **overrides):
    """States (n + 1, 7) and strokes (n + 1,) at the control instants under zero-order-hold torques (N·m)."""
    c = symbols(**overrides)
    x = np.zeros(7) if x0 is None else np.array(x0, dtype=float)
    out = [x.copy()]
    strokes = [stroke]
    for k, torque in enumerate(torques):
        x, stroke = _run_interval(x, stroke, float(torque), k * dt, (k + 1) * dt, c, terrain)
        out.append(x.copy())
        strokes.append(stroke)
    return np.array(out), np.array(strokes)


def energy(states, terrain, **overrides) -> np.ndarray:
    """T + V of §11 at each state row (J)."""
    c = symbols(**overrides)
    R, r, m_c = c["R"], c["r"], c["m_c"]
    m_app = apparent_core_mass(c)
    out = []
    for theta, theta_dot, gamma, gamma_dot, _d, _v, pos in np.atleast_2d(states):
        h, dh, _ = terrain(pos)
        alpha = math.atan(dh)
        phi, phi_dot = theta + gamma, theta_dot + gamma_dot
        kinetic = 0.5 * (c["M_b"] * R**2 + c["I_b"] + m_c * R**2) * theta_dot**2 + 0.5 * m_c * (
            r**2 * phi_dot**2 - 2.0 * R * r * theta_dot * phi_dot * math.cos(phi + alpha))
        out.append(kinetic + (c["M_b"] + m_app) * c["g"] * h - m_app * c["g"] * r * math.cos(phi))
    return np.array(out)


def normal_force(state, torque, stroke, terrain, **overrides) -> float:
    """N of §11 Contact: the ground's push on the carrier along the path normal (N)."""
    c = symbols(**overrides)
    theta_ddot, phi_ddot, alpha, kappa = accelerations(state, torque, stroke, c, terrain)
    R, r, m_c = c["R"], c["r"], c["m_c"]
    phi = state[0] + state[2]
    phi_dot = state[1] + state[3]
    return ((c["M_b"] + m_c) * R**2 * kappa * state[1] ** 2
            + m_c * r * (phi_ddot * math.sin(phi + alpha) + phi_dot**2 * math.cos(phi + alpha))
            + (c["M_b"] + apparent_core_mass(c)) * c["g"] * math.cos(alpha))
