"""The FluidRoll model's right-hand side: the one source of truth for the physics.

Every function here implements an equation of the paper (numbers in the
comments) as settled by the project's model page, docs/model.md §2–§6. The scalar
functions are compiled with numba and shared by the integrator; the batched
functions at the bottom are the public, testable API.

State layout (batch-first, float64, one row per robot): the columns are
``THETA`` θ (rad), ``THETA_DOT`` θ̇ (rad/s), ``GAMMA`` γ (rad), ``GAMMA_DOT``
γ̇ (rad/s), ``ROD_POSITION`` D_L (m), ``ROD_VELOCITY`` V_L (m/s), ``STROKE``
s (+1 while the rod extends, −1 while it retracts) and ``HORIZONTAL_POSITION``
X (m), the carrier centre's horizontal position on its terrain (docs/model.md §11).

The terrain enters the body dynamics through three numbers at X, from
`terrain.slope_terms`: sin α, cos α of the path's slope angle and α' = dα/dθ = R κ.
On the flat plane they are 0, 1, 0 and every expression below reduces to the
paper's, operation for operation.

Sign convention: positive motor torque T_m pushes the core towards negative γ,
which rolls the carrier forward (θ increasing).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from .kernel_parameters import (
    P_BEND_TERM,
    P_BODY_RADIUS,
    P_CONTACT_INERTIA,
    P_CORE_MASS_ARM,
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
    P_PATH_WEIGHT,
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
    P_ROBOT_WEIGHT,
    P_ROD_GAIN,
    P_STATIC_PRESSURE,
    params_matrix,
)
from .params import FluidRollParams
from .terrain import Terrain, path_profiles, slope_terms, terrain_matrix

__all__ = [
    "THETA", "THETA_DOT", "GAMMA", "GAMMA_DOT", "ROD_POSITION", "ROD_VELOCITY", "STROKE", "HORIZONTAL_POSITION",
    "STATE_SIZE", "KERNEL_OPTIONS", "as_batch", "rest_state", "derivatives", "core_torque", "energy",
    "normal_force", "normal_forces", "terrain_rows",
]

THETA, THETA_DOT, GAMMA, GAMMA_DOT, ROD_POSITION, ROD_VELOCITY, STROKE, HORIZONTAL_POSITION = range(8)
STATE_SIZE = 8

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


@njit(inline="always", **KERNEL_OPTIONS)
def solve_body_rows(b1, b2, c, a, b, inertia_c):
    """(θ̈, γ̈) from the rows of Eqs. (5)–(6), M11 θ̈ + M12 γ̈ = ``b1`` (row γ) and M21 θ̈ + M22 γ̈ = ``b2``
    (row θ), with M11 = M22 = a − b c, M12 = a and M21 = ``inertia_c`` − 2 b c (``c`` the cosine of the
    core's angle to the path's normal; a = m_c r², b = m_c R r); the determinant is always negative."""
    m11 = a - b * c  # = M22
    m21 = inertia_c - 2.0 * b * c
    inv_det = 1.0 / (m11 * m11 - a * m21)
    return (b1 * m11 - a * b2) * inv_det, (m11 * b2 - m21 * b1) * inv_det


@njit(**KERNEL_OPTIONS)
def level_accelerations(theta, theta_dot, gamma, gamma_dot, tau_gamma, p):
    """(θ̈, γ̈, cos φ, sin φ) on level ground: the rolling-body equations (5)–(6), docs/model.md §2.

    Row γ:  M11 θ̈ + M12 γ̈ = τ_γ − G;  row θ:  M21 θ̈ + M22 γ̈ = −N21 − G, with
    M11 = M22 = m_c r² − m_c R r c, M12 = m_c r², M21 = M_b R² + I_b + m_c R² − 2 m_c R r c + m_c r²,
    N21 = m_c R r φ̇² sin φ, G = m' g r sin φ; the determinant is always negative. The flat
    plane's kernels call this small form directly, so that the compiler inlines it.
    """
    phi = theta + gamma
    c = math.cos(phi)
    sn = math.sin(phi)
    phi_dot = theta_dot + gamma_dot
    a = p[P_INERTIA_A]
    b = p[P_INERTIA_B]
    grav = p[P_GRAVITY_TORQUE] * sn  # apparent mass, Eq. (22)
    b1 = tau_gamma - grav  # row of γ
    b2 = -b * phi_dot * phi_dot * sn - grav  # row of θ
    theta_ddot, gamma_ddot = solve_body_rows(b1, b2, c, a, b, p[P_INERTIA_C])
    return theta_ddot, gamma_ddot, c, sn


@njit(inline="always", **KERNEL_OPTIONS)
def body_accelerations(theta, theta_dot, gamma, gamma_dot, tau_gamma, sin_a, cos_a, alpha_rate, p):
    """(θ̈, γ̈) in rad/s² from the rolling-body equations (5)–(6) on a terrain, docs/model.md §2 and §11,
    and c = cos(φ + α), sn = sin(φ + α), which `normal_force` needs too.

    Row γ:  M11 θ̈ + M12 γ̈ = τ_γ − G − K;  row θ:  M21 θ̈ + M22 γ̈ = −N21 − G − K − W, with the
    terms of `level_accelerations` evaluated at φ + α, K = m_c R r sn α' θ̇² (curvature) and
    W = (M_b + m') g R sin α (the weight along the path); G = m' g r sin φ stays on the true
    vertical. ``sin_a``, ``cos_a``, ``alpha_rate`` are sin α, cos α and α' = dα/dθ (rad/rad) at
    the robot's X (`terrain.slope_terms`). Where the path is level (α = α' = 0, the flat plane)
    this is `level_accelerations`, operation for operation.
    """
    if sin_a == 0.0 and alpha_rate == 0.0:  # level ground: §2
        return level_accelerations(theta, theta_dot, gamma, gamma_dot, tau_gamma, p)
    phi = theta + gamma
    cos_phi = math.cos(phi)
    sin_phi = math.sin(phi)
    phi_dot = theta_dot + gamma_dot
    a = p[P_INERTIA_A]
    b = p[P_INERTIA_B]
    grav = p[P_GRAVITY_TORQUE] * sin_phi  # apparent mass, Eq. (22); true vertical
    c = cos_phi * cos_a - sin_phi * sin_a  # cos(φ + α)
    sn = sin_phi * cos_a + cos_phi * sin_a  # sin(φ + α)
    curvature = b * sn * alpha_rate * theta_dot * theta_dot  # K
    weight = p[P_PATH_WEIGHT] * sin_a  # W
    b1 = tau_gamma - grav - curvature
    b2 = -b * phi_dot * phi_dot * sn - grav - curvature - weight
    theta_ddot, gamma_ddot = solve_body_rows(b1, b2, c, a, b, p[P_INERTIA_C])
    return theta_ddot, gamma_ddot, c, sn


@njit(**KERNEL_OPTIONS)
def normal_force(theta_dot, phi_dot, phi_ddot, c, sn, cos_a, alpha_rate, p):
    """N (newtons), the ground's push on the carrier along the path's normal, docs/model.md §11 Contact.

    N = (M_b + m_c) R² κ θ̇² + m_c r (φ̈ sin(φ + α) + φ̇² cos(φ + α)) + (M_b + m') g cos α, with
    R² κ = R α', ``c`` = cos(φ + α) and ``sn`` = sin(φ + α). The model holds while N ≥ 0.
    """
    core = p[P_CORE_MASS_ARM] * (phi_ddot * sn + phi_dot * phi_dot * c)
    return p[P_CONTACT_INERTIA] * alpha_rate * theta_dot * theta_dot + core + p[P_ROBOT_WEIGHT] * cos_a


@njit(inline="always", **KERNEL_OPTIONS)
def body_derivatives_at(theta, theta_dot, gamma, gamma_dot, pressure, pump_flow_speed, torque, sin_a, cos_a,
                        alpha_rate, p):
    """(θ̈, γ̈, c, sn) given the pressure at the core and the slope terms; the integrator's inner right-hand side
    (c, sn as in `body_accelerations`).

    Within a stroke the pressure depends on time only (through the rod velocity), so the
    integrator evaluates it once per stage time and shares it between stages.
    """
    tau = torque_from_pressure(gamma_dot, pressure, pump_flow_speed, torque, p)
    return body_accelerations(theta, theta_dot, gamma, gamma_dot, tau, sin_a, cos_a, alpha_rate, p)


@njit(**KERNEL_OPTIONS)
def level_derivatives_at(theta, theta_dot, gamma, gamma_dot, pressure, pump_flow_speed, torque, p):
    """`body_derivatives_at` on level ground (α = α' = 0): (θ̈, γ̈, cos φ, sin φ)."""
    tau = torque_from_pressure(gamma_dot, pressure, pump_flow_speed, torque, p)
    return level_accelerations(theta, theta_dot, gamma, gamma_dot, tau, p)


@njit(**KERNEL_OPTIONS)
def body_derivatives(theta, theta_dot, gamma, gamma_dot, rod_velocity, stroke, torque, sin_a, cos_a, alpha_rate, p):
    """(θ̈, γ̈, c, sn) for the full model: fluid torque, Eq. (21), into Eqs. (5)–(6) on the terrain (§11)."""
    p_p, v_p = pressure_at_core(torque, rod_velocity, stroke, p)
    return body_derivatives_at(theta, theta_dot, gamma, gamma_dot, p_p, v_p, torque, sin_a, cos_a, alpha_rate, p)


@njit(**KERNEL_OPTIONS)
def contact_force_under(theta, theta_dot, gamma, gamma_dot, x, pressure, pump_flow_speed, drive, p, terrain):
    """N (newtons) of one robot at X = ``x`` (m) on its terrain row, given the pressure P_p (Pa) and the pump
    flow V_p (m/s) at the core and the drive, whose sign is the flow's direction (docs/model.md §6, §11 Contact)."""
    sin_a, cos_a, alpha_rate = slope_terms(x, terrain, p[P_BODY_RADIUS])
    thdd, gadd, c, sn = body_derivatives_at(theta, theta_dot, gamma, gamma_dot, pressure, pump_flow_speed, drive,
                                            sin_a, cos_a, alpha_rate, p)
    return normal_force(theta_dot, theta_dot + gamma_dot, thdd + gadd, c, sn, cos_a, alpha_rate, p)


@njit(**KERNEL_OPTIONS)
def contact_force_at(theta, theta_dot, gamma, gamma_dot, x, rod_velocity, stroke, torque, p, terrain):
    """N (newtons) of one robot at X = ``x`` (m) on its terrain row, under motor torque ``torque`` (N·m) of the
    ideal source, with the rod at ``rod_velocity`` (m/s) on ``stroke``."""
    p_p, v_p = pressure_at_core(torque, rod_velocity, stroke, p)
    return contact_force_under(theta, theta_dot, gamma, gamma_dot, x, p_p, v_p, torque, p, terrain)


# -- batched public API -----------------------------------------------------------


def as_batch(state: np.ndarray, torque, params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(states (N, 8), torques (N,), kernel parameter matrix (N, K))`` as contiguous float64 arrays."""
    state = np.ascontiguousarray(np.atleast_2d(np.asarray(state, dtype=np.float64)))
    if state.shape[-1] != STATE_SIZE:
        raise ValueError(f"state must have {STATE_SIZE} columns (θ, θ̇, γ, γ̇, D_L, V_L, s, X), got shape {state.shape}")
    n = state.shape[0]
    torque = np.ascontiguousarray(np.broadcast_to(np.asarray(torque, dtype=np.float64), (n,)))
    return state, torque, params_matrix(params, n)


def terrain_rows(terrain, n: int) -> np.ndarray:
    """The (n, width) kernel rows of ``terrain``: a `Terrain` (or anything `Terrain.coerce` takes) for every
    robot, or a sequence of n of them."""
    if terrain is None or isinstance(terrain, (Terrain, str, Mapping)):
        row = Terrain.coerce(terrain).row()
        return np.ascontiguousarray(np.broadcast_to(row, (n, row.size)))
    terrains = [Terrain.coerce(t) for t in terrain]
    if len(terrains) != n:
        raise ValueError(f"got {len(terrains)} terrains for a batch of {n} states")
    return terrain_matrix(terrains)


@njit(**KERNEL_OPTIONS)
def _derivatives_kernel(state, torque, p, terrains, out):
    for i in range(state.shape[0]):
        s = state[i]
        row = p[i]
        sin_a, cos_a, alpha_rate = slope_terms(s[HORIZONTAL_POSITION], terrains[i], row[P_BODY_RADIUS])
        thdd, gadd, _, _ = body_derivatives(
            s[THETA], s[THETA_DOT], s[GAMMA], s[GAMMA_DOT], s[ROD_VELOCITY], s[STROKE], torque[i], sin_a, cos_a,
            alpha_rate, row,
        )
        out[i, 0] = s[THETA_DOT]
        out[i, 1] = thdd
        out[i, 2] = s[GAMMA_DOT]
        out[i, 3] = gadd
        out[i, 4] = s[ROD_VELOCITY]
        out[i, 5] = s[STROKE] * row[P_ROD_GAIN] * abs(torque[i])  # Eq. (8), |T_m| drives the pump
        out[i, 6] = row[P_BODY_RADIUS] * s[THETA_DOT] * cos_a  # X' = R θ̇ cos α, docs/model.md §11


def derivatives(state, torque, params: FluidRollParams, terrain=None) -> np.ndarray:
    """Time derivatives of the continuous state, batch-first.

    Args:
        state: (N, 8) or (8,) array of (θ, θ̇, γ, γ̇, D_L, V_L, s, X); the stroke s is discrete
            and has no derivative.
        torque: motor torque T_m (N·m), scalar or (N,).
        params: a `FluidRollParams`, or a sequence of N of them.
        terrain: a `Terrain` (default flat) for every row, or a sequence of N of them.

    Returns:
        (N, 7) array of (θ̇, θ̈, γ̇, γ̈, V_L, V̇_L, Ẋ) in rad/s, rad/s², m/s, m/s², m/s.
    """
    state, torque, p = as_batch(state, torque, params)
    out = np.empty((state.shape[0], 7))
    _derivatives_kernel(state, torque, np.ascontiguousarray(p), terrain_rows(terrain, state.shape[0]), out)
    return out


@njit(**KERNEL_OPTIONS)
def _normal_forces_kernel(state, torque, p, terrains, out):
    for i in range(state.shape[0]):
        s = state[i]
        out[i] = contact_force_at(s[THETA], s[THETA_DOT], s[GAMMA], s[GAMMA_DOT], s[HORIZONTAL_POSITION],
                                  s[ROD_VELOCITY], s[STROKE], torque[i], p[i], terrains[i])


def normal_forces(state, torque, params: FluidRollParams, terrain=None) -> np.ndarray:
    """N (newtons) of each row of ``state`` under motor torque ``torque`` (N·m) on ``terrain``, docs/model.md §11."""
    state, torque, p = as_batch(state, torque, params)
    out = np.empty(state.shape[0])
    _normal_forces_kernel(state, torque, np.ascontiguousarray(p), terrain_rows(terrain, state.shape[0]), out)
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


def energy(state, params: FluidRollParams, terrain=None) -> np.ndarray:
    """Mechanical energy T + V of carrier and core (J), Eqs. (2)–(3) on a terrain (docs/model.md §11).

    T = ½ (M_b R² + I_b) θ̇² + ½ m_c |V_c|², the core's velocity V_c = R θ̇ (cos α, sin α) + r φ̇ (−cos φ, sin φ);
    V = (M_b + m') g h(X) + m' g r (1 − cos φ), zero with the core at the bottom on the flat plane.
    """
    state = np.atleast_2d(np.asarray(state, dtype=np.float64))
    p = params
    th, thd, ga, gad, x = (state[:, k] for k in (THETA, THETA_DOT, GAMMA, GAMMA_DOT, HORIZONTAL_POSITION))
    h, dh, _ = np.moveaxis(path_profiles(terrain_rows(terrain, state.shape[0]), x[:, None])[:, 0], -1, 0)
    cos_a = 1.0 / np.sqrt(1.0 + dh * dh)
    sin_a = dh * cos_a
    phi = th + ga
    phid = thd + gad
    vy = p.body_radius * thd * cos_a - p.pipe_radius * phid * np.cos(phi)
    vz = p.body_radius * thd * sin_a + p.pipe_radius * phid * np.sin(phi)
    kinetic = 0.5 * (p.body_mass * p.body_radius**2 + p.body_inertia) * thd**2 + 0.5 * p.core_mass * (vy**2 + vz**2)
    potential = p.apparent_core_mass * p.gravity * p.pipe_radius * (1.0 - np.cos(phi))
    return kinetic + potential + (p.body_mass + p.apparent_core_mass) * p.gravity * h


def rest_state(n: int | None = None) -> np.ndarray:
    """The paper's initial state: carrier at rest at X = 0, core at the bottom, rod at rest at 0, stroke +1."""
    s = np.zeros(STATE_SIZE)
    s[STROKE] = 1.0
    return s if n is None else np.tile(s, (n, 1))
