"""The FluidRoll model's right-hand side: the one source of truth for the physics.

Every function here implements an equation of the paper (numbers in the
comments) as settled by the project's model page, docs/model.md §2–§6. The scalar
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

from .kernel_parameters import (
    P_BEND_TERM,
    P_DRAG_GAIN,
    P_EXPANSION_LOSS,
    P_FLUID_DENSITY,
    P_GRAVITY_TORQUE,
    P_HEAD_GAIN,
    P_IL_LENGTH_RATIO,
    P_IL_SPEED_EXTEND,
    P_IL_SPEED_RETRACT,
    P_INERTIA_A,
    P_INERTIA_B,
    P_INERTIA_C,
    P_LOSS_ARM,
    P_PIPE_LENGTH,
    P_PIPE_SPEED_EXTEND,
    P_PIPE_SPEED_RETRACT,
    P_PRESSURE_ARM,
    P_PRESSURE_GAIN_EXTEND,
    P_PRESSURE_GAIN_RETRACT,
    P_PUMP_REYNOLDS,
    P_RE_CORE_GAIN,
    P_RE_IL_GAIN,
    P_RE_PUMP_GAIN,
    P_REYNOLDS_MIN,
    P_ROD_GAIN,
    P_STATIC_PRESSURE,
    params_matrix,
)
from .params import FluidRollParams

__all__ = [
    "THETA", "THETA_DOT", "GAMMA", "GAMMA_DOT", "ROD_POSITION", "ROD_VELOCITY", "STROKE",
    "STATE_SIZE", "KERNEL_OPTIONS", "as_batch", "rest_state", "derivatives", "core_torque", "energy",
]

THETA, THETA_DOT, GAMMA, GAMMA_DOT, ROD_POSITION, ROD_VELOCITY, STROKE = range(7)
STATE_SIZE = 7

KERNEL_OPTIONS = dict(cache=True, nogil=True, error_model="numpy")
"""numba options of every compiled kernel: cached on disk, releasing the GIL, IEEE semantics."""


@njit(**KERNEL_OPTIONS)
def pressure_at_core(torque, rod_velocity, stroke, p):
    """P_p, the fluid pressure entering the main pipe (Pa), Eqs. (9), (16)–(17).

    Also returns V_p, the pump-driven flow speed in the main pipe (m/s). With V_cl = |V_L|,
    V_il = V_cl A_cl / A_il, V_p = V_cl A_cl / A_c and h_il = 0, Eq. (16) collapses to
    P_p = P_cl + ρ/2 (V_cl² − V_p²) + ρ g (Z_il − Z_p (1 − cos γ_il)) − ρ g h_p.
    """
    return pressure_from_pump(abs(torque), rod_velocity, stroke, p)


@njit(**KERNEL_OPTIONS)
def pressure_from_pump(pump_torque, rod_velocity, stroke, p):
    """`pressure_at_core` given the torque on the screw in the stroke direction (N·m, signed), and V_p.

    The ideal torque source drives the screw with |T_m|; a DC motor with the torque its
    speed leaves (negative while it brakes the rod), so that P_cl = 2π η T / (ℓ A_cl), Eq. (16).
    """
    if stroke > 0.0:
        gain, il_speed, pipe_speed = p[P_PRESSURE_GAIN_EXTEND], p[P_IL_SPEED_EXTEND], p[P_PIPE_SPEED_EXTEND]
    else:
        gain, il_speed, pipe_speed = p[P_PRESSURE_GAIN_RETRACT], p[P_IL_SPEED_RETRACT], p[P_PIPE_SPEED_RETRACT]
    v_cl = abs(rod_velocity)  # cylinder fluid speed = rod speed
    v_il = v_cl * il_speed  # continuity
    v_p = v_cl * pipe_speed
    re_il = p[P_RE_IL_GAIN] * v_il
    f_il = 0.316 / math.sqrt(math.sqrt(max(re_il, p[P_REYNOLDS_MIN])))  # Blasius, 0.316 / Re^0.25
    rho = p[P_FLUID_DENSITY]
    head_loss = 0.5 * rho * v_il * v_il * (f_il * p[P_IL_LENGTH_RATIO] + p[P_EXPANSION_LOSS])  # ρ g h_p, Eq. (17)
    p_p = gain * pump_torque + 0.5 * rho * (v_cl * v_cl - v_p * v_p) + p[P_STATIC_PRESSURE] - head_loss
    return p_p, v_p


@njit(**KERNEL_OPTIONS)
def loss_coefficient(gamma_dot, pump_flow_speed, p):
    """k_loss of Eq. (21): head loss plus drag, the factor of ½ r² γ̇|γ̇| in the core's loss force.

    The pipe's Reynolds number uses the core's speed r|γ̇| (``pipe_reynolds_speed="core"``)
    or the pump-driven flow V_p (``"pump"``), Eqs. (13)–(14). The head is turned into a force
    as the paper prints it (÷ D_c g) or dimensionally (× ρ_f A_c / D_c, erratum E3).
    """
    if p[P_PUMP_REYNOLDS] > 0.5:
        re_p = p[P_RE_PUMP_GAIN] * pump_flow_speed
    else:
        re_p = p[P_RE_CORE_GAIN] * abs(gamma_dot)
    f_p = 64.0 / max(re_p, p[P_REYNOLDS_MIN])  # laminar
    f_lp = f_p * p[P_PIPE_LENGTH] + p[P_BEND_TERM]  # f_p L'_P, L'_P = L_P + K_b D_c / f_p, Eq. (14)
    return f_lp * p[P_HEAD_GAIN] + p[P_DRAG_GAIN]


@njit(**KERNEL_OPTIONS)
def torque_from_pressure(gamma_dot, pressure, pump_flow_speed, torque, p):
    """τ_γ (N·m), Eq. (21), given the pressure P_p (Pa) and pump flow V_p (m/s) at the core.

    The pressure term carries the drive sign (positive T_m pushes towards −γ);
    the loss term always opposes γ̇ (erratum E1). sign(0) = +1.
    """
    drive = 1.0 if torque >= 0.0 else -1.0
    k_loss = loss_coefficient(gamma_dot, pump_flow_speed, p)
    return -drive * p[P_PRESSURE_ARM] * pressure - p[P_LOSS_ARM] * k_loss * gamma_dot * abs(gamma_dot)


@njit(**KERNEL_OPTIONS)
def core_torque_scalar(gamma_dot, rod_velocity, stroke, torque, p):
    """τ_γ, the fluid's torque on the core about the pipe's centre (N·m), Eq. (21)."""
    p_p, v_p = pressure_at_core(torque, rod_velocity, stroke, p)
    return torque_from_pressure(gamma_dot, p_p, v_p, torque, p)


@njit(**KERNEL_OPTIONS)
def body_accelerations(theta, theta_dot, gamma, gamma_dot, tau_gamma, p):
    """(θ̈, γ̈) in rad/s² from the rolling-body equations (5)–(6) with torque τ_γ on the core.

    Row γ:  M11 θ̈ + M12 γ̈ = τ_γ − G;  row θ:  M21 θ̈ + M22 γ̈ = −N21 − G, with
    M11 = M22 = m_c r² − m_c R r c, M12 = m_c r², M21 = M_b R² + I_b + m_c R² − 2 m_c R r c + m_c r²,
    N21 = m_c R r φ̇² sin φ, G = m' g r sin φ; the determinant is always negative.
    """
    phi = theta + gamma
    c = math.cos(phi)
    sn = math.sin(phi)
    phi_dot = theta_dot + gamma_dot
    a = p[P_INERTIA_A]
    b = p[P_INERTIA_B]
    m11 = a - b * c  # = M22
    m21 = p[P_INERTIA_C] - 2.0 * b * c
    grav = p[P_GRAVITY_TORQUE] * sn  # apparent mass, Eq. (22)
    b1 = tau_gamma - grav  # row of γ
    b2 = -b * phi_dot * phi_dot * sn - grav  # row of θ
    inv_det = 1.0 / (m11 * m11 - a * m21)
    theta_ddot = (b1 * m11 - a * b2) * inv_det
    gamma_ddot = (m11 * b2 - m21 * b1) * inv_det
    return theta_ddot, gamma_ddot


@njit(**KERNEL_OPTIONS)
def body_derivatives_at(theta, theta_dot, gamma, gamma_dot, pressure, pump_flow_speed, torque, p):
    """(θ̈, γ̈) given the pressure at the core; the integrator's inner right-hand side.

    Within a stroke the pressure depends on time only (through the rod velocity), so the
    integrator evaluates it once per stage time and shares it between stages.
    """
    tau = torque_from_pressure(gamma_dot, pressure, pump_flow_speed, torque, p)
    return body_accelerations(theta, theta_dot, gamma, gamma_dot, tau, p)


@njit(**KERNEL_OPTIONS)
def body_derivatives(theta, theta_dot, gamma, gamma_dot, rod_velocity, stroke, torque, p):
    """(θ̈, γ̈) for the full model: fluid torque, Eq. (21), into Eqs. (5)–(6)."""
    p_p, v_p = pressure_at_core(torque, rod_velocity, stroke, p)
    return body_derivatives_at(theta, theta_dot, gamma, gamma_dot, p_p, v_p, torque, p)


# -- batched public API -----------------------------------------------------------


def as_batch(state: np.ndarray, torque, params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(states (N, 7), torques (N,), kernel parameter matrix (N, K))`` as contiguous float64 arrays."""
    state = np.ascontiguousarray(np.atleast_2d(np.asarray(state, dtype=np.float64)))
    if state.shape[-1] != STATE_SIZE:
        raise ValueError(f"state must have {STATE_SIZE} columns (θ, θ̇, γ, γ̇, D_L, V_L, s), got shape {state.shape}")
    n = state.shape[0]
    torque = np.ascontiguousarray(np.broadcast_to(np.asarray(torque, dtype=np.float64), (n,)))
    return state, torque, params_matrix(params, n)


@njit(**KERNEL_OPTIONS)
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
    state, torque, p = as_batch(state, torque, params)
    out = np.empty((state.shape[0], 6))
    _derivatives_kernel(state, torque, np.ascontiguousarray(p), out)
    return out


def core_torque(state, torque, params: FluidRollParams) -> np.ndarray:
    """τ_γ (N·m) for each row of ``state`` under motor torque ``torque`` (N·m), Eq. (21)."""
    state, torque, p = as_batch(state, torque, params)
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
