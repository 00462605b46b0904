"""An independent reference solution of the FluidRoll model for the test suite.

The right-hand side below is a second, deliberately plain transcription of the
model page, docs/model.md §2–§6 (no shared code with the package), integrated with
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12) over the full six-state
system. Stroke reversals are found as solve_ivp events on D_L, not from the
package's closed form, and the reset is applied there.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

DEFAULTS = dict(
    M_b=1.0, m_c=0.25, R=0.145, r=0.131, I_b=0.0140, g=9.8, D_c=0.028, L_P=0.411, K_b=0.2,
    C_D=0.8, rho=1000.0, mu=1.81e-3, m_L=0.2, mu_L=0.75, eta=0.96, lead=0.007, L_T=0.05,
    D_1=0.0047, D_2=0.0097, D_il=0.00635, L_IL=0.145, K_SE=0.9, gamma_il=math.radians(10.0),
    Z_il=0.0, Z_p=0.0, Re_min=1.0, reynolds="core", head_loss="paper",
)

# Every model variant, as (pipe_reynolds_speed, head_loss), and a test id for each.
VARIANTS = [("core", "paper"), ("core", "force"), ("pump", "paper"), ("pump", "force")]
VARIANT_IDS = [f"{speed}-{loss}" for speed, loss in VARIANTS]

# Map from the package's parameter names to the symbols above.
NAMES = dict(
    body_mass="M_b", core_mass="m_c", body_radius="R", pipe_radius="r", body_inertia="I_b",
    gravity="g", core_diameter="D_c", pipe_length="L_P", bend_loss_coefficient="K_b",
    drag_coefficient="C_D", fluid_density="rho", fluid_viscosity="mu", rod_mass="m_L",
    rod_friction="mu_L", screw_efficiency="eta", screw_lead="lead", stroke_length="L_T",
    rod_diameter="D_1", piston_diameter="D_2", injection_line_diameter="D_il",
    injection_line_length="L_IL", expansion_loss_coefficient="K_SE",
    injection_port_angle="gamma_il", injection_line_height="Z_il", pipe_port_height="Z_p",
    reynolds_min="Re_min", pipe_reynolds_speed="reynolds", head_loss="head_loss",
)


def symbols(**overrides) -> dict:
    """The model's constants by symbol, with overrides given by the package's field names."""
    c = dict(DEFAULTS)
    for name, value in overrides.items():
        c[NAMES[name]] = value
    return c


def fluid_torque(gamma_dot, v_rod, torque, stroke, c):
    """τ_γ (N·m), the fluid's torque on the core under motor torque T_m, transcribed from docs/model.md §3–§6."""
    sign_T = 1.0 if torque >= 0 else -1.0
    return pump_fluid_torque(gamma_dot, v_rod, abs(torque), sign_T, stroke, c)


def pump_fluid_torque(gamma_dot, v_rod, pump_torque, sign_T, stroke, c):
    """τ_γ (N·m) when the screw is driven with ``pump_torque`` (N·m) and the valves send the flow in
    direction ``sign_T`` (the ideal source: |T_m| and sign(T_m)), docs/model.md §3–§6."""
    pi = math.pi
    A_c = pi * (c["R"] - c["r"]) ** 2
    A_cl = pi * c["D_2"] ** 2 / 4.0 if stroke > 0 else pi * (c["D_2"] ** 2 - c["D_1"] ** 2) / 4.0
    A_il = pi * c["D_il"] ** 2 / 4.0

    V_cl = abs(v_rod)
    V_il = V_cl * A_cl / A_il
    V_p = V_il * A_il / A_c
    P_cl = 2.0 * pi * pump_torque * c["eta"] / (c["lead"] * A_cl)
    P_il = P_cl + c["rho"] / 2.0 * (V_cl**2 - V_il**2)
    Re_il = c["L_IL"] * V_il * c["rho"] / c["mu"]
    f_il = 0.316 / max(Re_il, c["Re_min"]) ** 0.25
    h_p = V_il**2 / (2.0 * c["g"]) * (f_il * c["L_IL"] / c["D_il"] + c["K_SE"])
    P_p = P_il + c["rho"] / 2.0 * (V_il**2 - V_p**2) + c["rho"] * c["g"] * (
        c["Z_il"] - c["Z_p"] * (1.0 - math.cos(c["gamma_il"])) - h_p
    )
    V_re = c["r"] * abs(gamma_dot) if c["reynolds"] == "core" else V_p
    Re_p = c["L_P"] * V_re * c["rho"] / c["mu"]
    f_p = 64.0 / max(Re_p, c["Re_min"])
    L_eff = c["L_P"] + c["K_b"] * c["D_c"] / f_p
    if c["head_loss"] == "paper":
        k_loss = f_p * L_eff / (c["D_c"] * c["g"]) + c["C_D"] * c["rho"] * A_c
    else:
        k_loss = f_p * L_eff * c["rho"] * A_c / c["D_c"] + c["C_D"] * c["rho"] * A_c
    return -sign_T * c["r"] * P_p * A_c - 0.5 * c["r"] ** 3 * k_loss * gamma_dot * abs(gamma_dot)


def rod_gain(c) -> float:
    """k_rod = 2π η / (m_L ℓ (1 + μ_L)), Eq. (8) (m/s² per N·m)."""
    return 2.0 * math.pi * c["eta"] / (c["m_L"] * c["lead"] * (1.0 + c["mu_L"]))


def apparent_core_mass(c) -> float:
    """m' = m_c − ρ_f v_c, Eq. (22) (kg)."""
    return c["m_c"] - c["rho"] * 4.0 * math.pi * (c["R"] - c["r"]) ** 3 / 3.0


def rhs(t, x, torque, stroke, c):
    """d/dt of (θ, θ̇, γ, γ̇, D_L, V_L), transcribed from docs/model.md §2–§6."""
    sign_T = 1.0 if torque >= 0 else -1.0
    return [*body_rhs(x, abs(torque), sign_T, stroke, c), x[5], stroke * rod_gain(c) * abs(torque)]


def body_rhs(x, pump_torque, sign_T, stroke, c):
    """d/dt of (θ, θ̇, γ, γ̇) when the screw is driven with ``pump_torque`` and the valves send the flow
    in direction ``sign_T``; ``x`` holds (θ, θ̇, γ, γ̇, D_L, V_L)."""
    theta, theta_dot, gamma, gamma_dot, _d_rod, v_rod = x[:6]
    tau = pump_fluid_torque(gamma_dot, v_rod, pump_torque, sign_T, stroke, c)
    m_app = apparent_core_mass(c)

    phi = theta + gamma
    co, sn = math.cos(phi), math.sin(phi)
    m_c, R, r = c["m_c"], c["R"], c["r"]
    M11 = m_c * r**2 - m_c * R * r * co
    M12 = m_c * r**2
    M21 = c["M_b"] * R**2 + c["I_b"] + m_c * R**2 - 2 * m_c * R * r * co + m_c * r**2
    M22 = M11
    N21 = m_c * R * r * (gamma_dot + theta_dot) ** 2 * sn
    G = m_app * c["g"] * r * sn
    acc = np.linalg.solve(np.array([[M11, M12], [M21, M22]]), np.array([tau - G, -N21 - G]))
    return [theta_dot, acc[0], gamma_dot, acc[1]]


def _run_interval(x, stroke, torque, t0, t1, c, n_top):
    """Integrate from t0 to t1 at constant torque, stopping at every stroke reversal."""
    while t1 - t0 > 1e-15:
        if stroke > 0:
            event = lambda t, y, *a: y[4] - c["L_T"]  # noqa: E731
        else:
            event = lambda t, y, *a: y[4]  # noqa: E731
        event.terminal = True
        event.direction = 1 if stroke > 0 else -1
        top = lambda t, y, *a: math.cos((y[0] + y[2]) / 2.0)  # noqa: E731  zero at φ = ±π, ±3π, ...
        sol = solve_ivp(
            rhs, (t0, t1), x, method="DOP853", rtol=1e-12, atol=1e-12,
            args=(torque, stroke, c), events=(event, top),
        )
        x = sol.y[:, -1].copy()
        n_top[0] += len(sol.t_events[1])
        if sol.status == 1 and len(sol.t_events[0]) > 0:
            t0 = sol.t_events[0][0]
            x = sol.y_events[0][0].copy()
            x[4] = c["L_T"] if stroke > 0 else 0.0
            x[5] = 0.0
            stroke = -stroke
        else:
            t0 = t1
    return x, stroke


def simulate(torques, dt=0.02, x0=None, **overrides):
    """Reference trajectory under zero-order-hold torques (N·m), one per control step.

    Returns the (n+1, 6) states at the control instants, the stroke and the number of top passes.
    """
    c = symbols(**overrides)
    x = np.zeros(6) if x0 is None else np.array(x0, dtype=float)
    stroke = 1.0
    out = [x.copy()]
    n_top = [0]
    for k, torque in enumerate(torques):
        x, stroke = _run_interval(x, stroke, float(torque), k * dt, (k + 1) * dt, c, n_top)
        out.append(x.copy())
    return np.array(out), stroke, n_top[0]


def mechanical_energy(x, **overrides) -> np.ndarray:
    """E_k + m' g r (1 − cos φ) of Eq. (3), from the state rows (θ, θ̇, γ, γ̇, ...) (J).

    The core's speed is expanded from Eq. (1):
    |V_c|² = R² θ̇² − 2 R r θ̇ φ̇ cos φ + r² φ̇², with φ = θ + γ.
    """
    c = symbols(**overrides)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    theta, theta_dot, gamma, gamma_dot = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    phi = theta + gamma
    phi_dot = theta_dot + gamma_dot
    R, r = c["R"], c["r"]
    m_app = c["m_c"] - c["rho"] * 4.0 * math.pi * (R - r) ** 3 / 3.0
    core_speed_sq = R**2 * theta_dot**2 - 2.0 * R * r * theta_dot * phi_dot * np.cos(phi) + r**2 * phi_dot**2
    kinetic = 0.5 * c["M_b"] * R**2 * theta_dot**2 + 0.5 * c["I_b"] * theta_dot**2 + 0.5 * c["m_c"] * core_speed_sq
    return kinetic + m_app * c["g"] * r * (1.0 - np.cos(phi))
