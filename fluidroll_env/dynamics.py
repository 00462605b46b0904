"""The FluidRoll model's right-hand side: the one source of truth for the physics.

Every function here implements an equation of the paper (numbers in the
comments) as settled by the project's model specification. The scalar
functions are compiled with numba and shared by the integrator; the batched
functions at the bottom are the public, testable API.

State layout (batch-first, float64, one row per robot): the columns are
``THETA`` θ (rad), ``THETA_DOT`` θ̇ (rad/s), ``GAMMA`` γ (rad), ``GAMMA_DOT``
γ̇ (rad/s), ``ROD_POSITION`` D_L (m), ``ROD_VELOCITY`` V_L (m/s) and
``STROKE`` s (+1 while the rod extends, −1 while it retracts).

Sign convention: positive motor torque T_m pushes the core towards negative γ,
which rolls the carrier forward (θ increasing).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import (
    P_APPARENT_MASS,
    P_AREA_EXTEND,
    P_AREA_RETRACT,
    P_BEND_LOSS,
    P_BODY_INERTIA,
    P_BODY_MASS,
    P_BODY_RADIUS,
    P_CORE_AREA,
    P_CORE_DIAMETER,
    P_CORE_MASS,
    P_DENSITY,
    P_DRAG,
    P_EXPANSION_LOSS,
    P_FORCE_HEAD_LOSS,
    P_GRAVITY,
    P_INJECTION_AREA,
    P_INJECTION_LINE_DIAMETER,
    P_INJECTION_LINE_HEIGHT,
    P_INJECTION_LINE_LENGTH,
    P_INJECTION_PORT_ANGLE,
    P_PIPE_LENGTH,
    P_PIPE_PORT_HEIGHT,
    P_PIPE_RADIUS,
    P_PUMP_REYNOLDS,
    P_REYNOLDS_MIN,
    P_ROD_GAIN,
    P_SCREW_EFFICIENCY,
    P_SCREW_LEAD,
    P_VISCOSITY,
    FluidRollParams,
    kernel_parameters,
)

__all__ = [
    "THETA", "THETA_DOT", "GAMMA", "GAMMA_DOT", "ROD_POSITION", "ROD_VELOCITY", "STROKE",
    "STATE_SIZE", "rest_state", "derivatives", "core_torque", "energy",
]

THETA, THETA_DOT, GAMMA, GAMMA_DOT, ROD_POSITION, ROD_VELOCITY, STROKE = range(7)
STATE_SIZE = 7

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def pressure_at_core(torque, rod_velocity, stroke, p):
    """P_p, the fluid pressure entering the main pipe (Pa), Eqs. (9), (16)–(17).

    Also returns V_p, the pump-driven flow speed in the main pipe (m/s).
    """
    area_cyl = p[P_AREA_EXTEND] if stroke > 0.0 else p[P_AREA_RETRACT]
    area_il = p[P_INJECTION_AREA]
    rho = p[P_DENSITY]
    g = p[P_GRAVITY]
    v_cl = abs(rod_velocity)  # cylinder fluid speed = rod speed
    v_il = v_cl * area_cyl / area_il  # continuity
    v_p = v_il * area_il / p[P_CORE_AREA]
    p_cl = 2.0 * math.pi * abs(torque) * p[P_SCREW_EFFICIENCY] / (p[P_SCREW_LEAD] * area_cyl)
    re_il = p[P_INJECTION_LINE_LENGTH] * v_il * rho / p[P_VISCOSITY]
    f_il = 0.316 / math.sqrt(math.sqrt(max(re_il, p[P_REYNOLDS_MIN])))  # Blasius, 0.316 / Re^0.25
    h_p = v_il * v_il / (2.0 * g) * (
        f_il * p[P_INJECTION_LINE_LENGTH] / p[P_INJECTION_LINE_DIAMETER] + p[P_EXPANSION_LOSS]
    )  # Eq. (17)
    p_il = p_cl + 0.5 * rho * (v_cl * v_cl - v_il * v_il)  # Eq. (16), h_il = 0
    p_p = p_il + 0.5 * rho * (v_il * v_il - v_p * v_p) + rho * g * (
        p[P_INJECTION_LINE_HEIGHT]
        - p[P_PIPE_PORT_HEIGHT] * (1.0 - math.cos(p[P_INJECTION_PORT_ANGLE]))
        - h_p
    )
    return p_p, v_p


@njit(**_JIT)
def loss_coefficient(gamma_dot, pump_flow_speed, p):
    """k_loss of Eq. (21): head loss plus drag, per ½ r² γ̇|γ̇| (kg/m or, for "paper", as printed).

    The pipe's Reynolds number uses the core's speed r|γ̇| (``pipe_reynolds_speed="core"``)
    or the pump-driven flow V_p (``"pump"``), Eqs. (13)–(14).
    """
    rho = p[P_DENSITY]
    if p[P_PUMP_REYNOLDS] > 0.5:
        v_re = pump_flow_speed
    else:
        v_re = p[P_PIPE_RADIUS] * abs(gamma_dot)
    re_p = p[P_PIPE_LENGTH] * v_re * rho / p[P_VISCOSITY]
    f_p = 64.0 / max(re_p, p[P_REYNOLDS_MIN])  # laminar
    # f_p·L'_P with L'_P = L_P + K_b D_c / f_p, Eq. (14), written without dividing by f_p.
    f_lp = f_p * p[P_PIPE_LENGTH] + p[P_BEND_LOSS] * p[P_CORE_DIAMETER]
    drag = p[P_DRAG] * rho * p[P_CORE_AREA]
    if p[P_FORCE_HEAD_LOSS] > 0.5:
        return f_lp * rho * p[P_CORE_AREA] / p[P_CORE_DIAMETER] + drag  # head × ρ_f g A_c (E3)
    return f_lp / (p[P_CORE_DIAMETER] * p[P_GRAVITY]) + drag  # the paper's Eq. (21)


@njit(**_JIT)
def torque_from_pressure(gamma_dot, pressure, pump_flow_speed, torque, p):
    """τ_γ (N·m), Eq. (21), given the pressure P_p (Pa) and pump flow V_p (m/s) at the core.

    The pressure term carries the drive sign (positive T_m pushes towards −γ);
    the loss term always opposes γ̇ (erratum E1). sign(0) = +1.
    """
    r = p[P_PIPE_RADIUS]
    drive = 1.0 if torque >= 0.0 else -1.0
    k_loss = loss_coefficient(gamma_dot, pump_flow_speed, p)
    return -drive * r * pressure * p[P_CORE_AREA] - 0.5 * r * r * r * k_loss * gamma_dot * abs(gamma_dot)


@njit(**_JIT)
def core_torque_scalar(gamma_dot, rod_velocity, stroke, torque, p):
    """τ_γ, the fluid's torque on the core about the pipe's centre (N·m), Eq. (21)."""
    p_p, v_p = pressure_at_core(torque, rod_velocity, stroke, p)
    return torque_from_pressure(gamma_dot, p_p, v_p, torque, p)


@njit(**_JIT)
def body_accelerations(theta, theta_dot, gamma, gamma_dot, tau_gamma, p):
    """(θ̈, γ̈) in rad/s² from the rolling-body equations (5)–(6) with torque τ_γ on the core."""
    m_c = p[P_CORE_MASS]
    big_r = p[P_BODY_RADIUS]
    r = p[P_PIPE_RADIUS]
    phi = theta + gamma
    c = math.cos(phi)
    sn = math.sin(phi)
    phi_dot = theta_dot + gamma_dot
    m11 = m_c * r * r - m_c * big_r * r * c  # = M22
    m12 = m_c * r * r
    m21 = (
        p[P_BODY_MASS] * big_r * big_r + p[P_BODY_INERTIA] + m_c * big_r * big_r
        - 2.0 * m_c * big_r * r * c + m_c * r * r
    )
    n21 = m_c * big_r * r * phi_dot * phi_dot * sn
    grav = p[P_APPARENT_MASS] * p[P_GRAVITY] * r * sn  # apparent mass, Eq. (22)
    b1 = tau_gamma - grav  # row of γ
    b2 = -n21 - grav  # row of θ
    det = m11 * m11 - m12 * m21  # < 0 always
    theta_ddot = (b1 * m11 - m12 * b2) / det
    gamma_ddot = (m11 * b2 - m21 * b1) / det
    return theta_ddot, gamma_ddot


@njit(**_JIT)
def body_derivatives_at(theta, theta_dot, gamma, gamma_dot, pressure, pump_flow_speed, torque, p):
    """(θ̈, γ̈) given the pressure at the core; the integrator's inner right-hand side.

    Within a stroke the pressure depends on time only (through the rod velocity), so the
    integrator evaluates it once per stage time and shares it between stages.
    """
    tau = torque_from_pressure(gamma_dot, pressure, pump_flow_speed, torque, p)
    return body_accelerations(theta, theta_dot, gamma, gamma_dot, tau, p)


@njit(**_JIT)
def body_derivatives(theta, theta_dot, gamma, gamma_dot, rod_velocity, stroke, torque, p):
    """(θ̈, γ̈) for the full model: fluid torque, Eq. (21), into Eqs. (5)–(6)."""
    p_p, v_p = pressure_at_core(torque, rod_velocity, stroke, p)
    return body_derivatives_at(theta, theta_dot, gamma, gamma_dot, p_p, v_p, torque, p)


# -- batched public API -----------------------------------------------------------


def _as_batch(state: np.ndarray, torque, params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    state = np.ascontiguousarray(np.atleast_2d(np.asarray(state, dtype=np.float64)))
    if state.shape[-1] != STATE_SIZE:
        raise ValueError(f"state must have {STATE_SIZE} columns (θ, θ̇, γ, γ̇, D_L, V_L, s), got shape {state.shape}")
    n = state.shape[0]
    torque = np.ascontiguousarray(np.broadcast_to(np.asarray(torque, dtype=np.float64), (n,)))
    return state, torque, params_matrix(params, n)


def params_matrix(params, n: int) -> np.ndarray:
    """A (n, K) matrix of kernel parameters from one `FluidRollParams` or a sequence of n of them."""
    if isinstance(params, FluidRollParams):
        return np.broadcast_to(kernel_parameters(params), (n, kernel_parameters(params).shape[0]))
    rows = [kernel_parameters(p) for p in params]
    if len(rows) != n:
        raise ValueError(f"got {len(rows)} parameter sets for a batch of {n} states")
    return np.stack(rows)


@njit(**_JIT)
def _derivatives_kernel(state, torque, p, out):
    for i in range(state.shape[0]):
        s = state[i]
        row = p[i]
        thdd, gadd = body_derivatives(
            s[THETA], s[THETA_DOT], s[GAMMA], s[GAMMA_DOT], s[ROD_VELOCITY], s[STROKE], torque[i], row
        )
        out[i, 0] = s[THETA_DOT]
        out[i, 1] = thdd
        out[i, 2] = s[GAMMA_DOT]
        out[i, 3] = gadd
        out[i, 4] = s[ROD_VELOCITY]
        out[i, 5] = s[STROKE] * row[P_ROD_GAIN] * abs(torque[i])  # Eq. (8), |T_m| drives the pump


def derivatives(state, torque, params: FluidRollParams) -> np.ndarray:
    """Time derivatives of the continuous state, batch-first.

    Args:
        state: (N, 7) or (7,) array of (θ, θ̇, γ, γ̇, D_L, V_L, s); the stroke s is discrete
            and has no derivative.
        torque: motor torque T_m (N·m), scalar or (N,).
        params: a `FluidRollParams`, or a sequence of N of them.

    Returns:
        (N, 6) array of (θ̇, θ̈, γ̇, γ̈, V_L, V̇_L) in rad/s, rad/s², m/s, m/s².
    """
    state, torque, p = _as_batch(state, torque, params)
    out = np.empty((state.shape[0], 6))
    _derivatives_kernel(state, torque, np.ascontiguousarray(p), out)
    return out


def core_torque(state, torque, params: FluidRollParams) -> np.ndarray:
    """τ_γ (N·m) for each row of ``state`` under motor torque ``torque`` (N·m), Eq. (21)."""
    state, torque, p = _as_batch(state, torque, params)
    return np.array(
        [
            core_torque_scalar(s[GAMMA_DOT], s[ROD_VELOCITY], s[STROKE], t, row)
            for s, t, row in zip(state, torque, p)
        ]
    )


def energy(state, params: FluidRollParams) -> np.ndarray:
    """Mechanical energy E_k + m' g r (1 − cos φ) of carrier and core (J), Eqs. (2)–(3)."""
    state = np.atleast_2d(np.asarray(state, dtype=np.float64))
    p = params
    th, thd, ga, gad = (state[:, k] for k in (THETA, THETA_DOT, GAMMA, GAMMA_DOT))
    phi = th + ga
    phid = thd + gad
    vy = p.body_radius * thd - p.pipe_radius * phid * np.cos(phi)
    vz = p.pipe_radius * phid * np.sin(phi)
    kinetic = 0.5 * (p.body_mass * p.body_radius**2 + p.body_inertia) * thd**2 + 0.5 * p.core_mass * (vy**2 + vz**2)
    potential = p.apparent_core_mass * p.gravity * p.pipe_radius * (1.0 - np.cos(phi))
    return kinetic + potential


def rest_state(n: int | None = None) -> np.ndarray:
    """The paper's initial state: carrier at rest, core at the bottom, rod at rest at 0, stroke +1."""
    s = np.zeros(STATE_SIZE)
    s[STROKE] = 1.0
    return s if n is None else np.tile(s, (n, 1))
