"""The float64 vector of parameters that the compiled kernels read, one per robot.

`kernel_parameters` packs a `FluidRollParams` and the constants derived from it once (so
that the right-hand side does no repeated work) into a vector whose entries are named by
the index constants below; `params_matrix` stacks one vector per robot. Every entry is read
by a kernel of `dynamics` or `integrate` (the tests check that).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .params import FluidRollParams

__all__ = ["kernel_parameters", "params_matrix", "N_KERNEL_PARAMETERS"]

P_BODY_RADIUS = 0  # R (m)
P_STROKE_LENGTH = 1  # L_T (m)
P_REYNOLDS_MIN = 2  # Re_min
P_PUMP_REYNOLDS = 3  # 1 if Re_p uses the pump flow V_p, 0 for the core speed r|γ̇|
P_ROD_GAIN = 4  # k_rod (m/s² per N·m), Eq. (8)
P_INERTIA_A = 5  # m_c r² (kg·m²)
P_INERTIA_B = 6  # m_c R r (kg·m²)
P_INERTIA_C = 7  # M_b R² + I_b + m_c R² + m_c r² (kg·m²)
P_GRAVITY_TORQUE = 8  # m' g r (N·m), Eq. (22)
P_PRESSURE_ARM = 9  # r A_c (m³): torque per pascal
P_LOSS_ARM = 10  # ½ r³ (m³)
P_RE_CORE_GAIN = 11  # L_P r ρ_f / μ_f (s): Re_p per rad/s of |γ̇|
P_RE_PUMP_GAIN = 12  # L_P ρ_f / μ_f (s/m): Re_p per m/s of V_p
P_PIPE_LENGTH = 13  # L_P (m)
P_BEND_TERM = 14  # K_b D_c (m), so that f_p L'_P = f_p L_P + K_b D_c, Eq. (14)
P_HEAD_GAIN = 15  # 1/(D_c g) ("paper") or ρ_f A_c / D_c ("force"), Eq. (21) and erratum E3
P_DRAG_GAIN = 16  # C_D ρ_f A_c (kg/m)
P_FLUID_DENSITY = 17  # ρ_f (kg/m³)
P_STATIC_PRESSURE = 18  # ρ_f g (Z_il − Z_p (1 − cos γ_il)) (Pa), Eq. (16)
P_RE_IL_GAIN = 19  # L_IL ρ_f / μ_f (s/m): Re_il per m/s of V_il
P_IL_LENGTH_RATIO = 20  # L_IL / D_il
P_EXPANSION_LOSS = 21  # K_S.E.
P_PRESSURE_GAIN_EXTEND = 22  # 2πη / (ℓ A_cl) while extending (Pa per N·m), Eq. (16)
P_PRESSURE_GAIN_RETRACT = 23  # the same while retracting
P_IL_SPEED_EXTEND = 24  # V_il / V_cl = A_cl / A_il while extending
P_IL_SPEED_RETRACT = 25  # the same while retracting
P_PIPE_SPEED_EXTEND = 26  # V_p / V_cl = A_cl / A_c while extending
P_PIPE_SPEED_RETRACT = 27  # the same while retracting
P_PATH_WEIGHT = 28  # (M_b + m') g R (N·m): the weight along the path per unit sin α, docs/model.md §11
P_CONTACT_INERTIA = 29  # (M_b + m_c) R (kg·m): the normal force's curvature term per α' θ̇², §11 Contact
P_CORE_MASS_ARM = 30  # m_c r (kg·m)
P_ROBOT_WEIGHT = 31  # (M_b + m') g (N)
N_KERNEL_PARAMETERS = 32
"""Length of the kernel parameter vector."""


@functools.lru_cache(maxsize=256)
def kernel_parameters(params: FluidRollParams) -> np.ndarray:
    """The read-only (`N_KERNEL_PARAMETERS`,) float64 vector the kernels read for ``params``, cached per value."""
    p = params
    rho, g, r, big_r, m_c = p.fluid_density, p.gravity, p.pipe_radius, p.body_radius, p.core_mass
    a_c = p.core_area
    pump_gain = 2.0 * math.pi * p.screw_efficiency / p.screw_lead
    v = [math.nan] * N_KERNEL_PARAMETERS  # a list, turned into an array once: cheap at every randomised reset
    v[P_BODY_RADIUS] = big_r
    v[P_STROKE_LENGTH] = p.stroke_length
    v[P_REYNOLDS_MIN] = p.reynolds_min
    v[P_PUMP_REYNOLDS] = 1.0 if p.pipe_reynolds_speed == "pump" else 0.0
    v[P_ROD_GAIN] = p.rod_acceleration_gain
    v[P_INERTIA_A] = m_c * r * r
    v[P_INERTIA_B] = m_c * big_r * r
    v[P_INERTIA_C] = p.body_mass * big_r**2 + p.body_inertia + m_c * big_r**2 + m_c * r * r
    v[P_GRAVITY_TORQUE] = p.apparent_core_mass * g * r
    v[P_PRESSURE_ARM] = r * a_c
    v[P_LOSS_ARM] = 0.5 * r**3
    v[P_RE_CORE_GAIN] = p.pipe_length * r * rho / p.fluid_viscosity
    v[P_RE_PUMP_GAIN] = p.pipe_length * rho / p.fluid_viscosity
    v[P_PIPE_LENGTH] = p.pipe_length
    v[P_BEND_TERM] = p.bend_loss_coefficient * p.core_diameter
    v[P_HEAD_GAIN] = rho * a_c / p.core_diameter if p.head_loss == "force" else 1.0 / (p.core_diameter * g)
    v[P_DRAG_GAIN] = p.drag_coefficient * rho * a_c
    v[P_FLUID_DENSITY] = rho
    v[P_STATIC_PRESSURE] = rho * g * (
        p.injection_line_height - p.pipe_port_height * (1.0 - math.cos(p.injection_port_angle))
    )
    v[P_RE_IL_GAIN] = p.injection_line_length * rho / p.fluid_viscosity
    v[P_IL_LENGTH_RATIO] = p.injection_line_length / p.injection_line_diameter
    v[P_EXPANSION_LOSS] = p.expansion_loss_coefficient
    v[P_PRESSURE_GAIN_EXTEND] = pump_gain / p.cylinder_area_extend
    v[P_PRESSURE_GAIN_RETRACT] = pump_gain / p.cylinder_area_retract
    v[P_IL_SPEED_EXTEND] = p.cylinder_area_extend / p.injection_line_area
    v[P_IL_SPEED_RETRACT] = p.cylinder_area_retract / p.injection_line_area
    v[P_PIPE_SPEED_EXTEND] = p.cylinder_area_extend / a_c
    v[P_PIPE_SPEED_RETRACT] = p.cylinder_area_retract / a_c
    weight = (p.body_mass + p.apparent_core_mass) * g
    v[P_PATH_WEIGHT] = weight * big_r
    v[P_CONTACT_INERTIA] = (p.body_mass + m_c) * big_r
    v[P_CORE_MASS_ARM] = m_c * r
    v[P_ROBOT_WEIGHT] = weight
    v = np.array(v)
    if np.isnan(v).any():  # an index constant without its entry
        raise AssertionError(f"kernel parameter entries {np.flatnonzero(np.isnan(v)).tolist()} were not filled")
    v.setflags(write=False)
    return v


def params_matrix(params, n: int) -> np.ndarray:
    """A (n, `N_KERNEL_PARAMETERS`) matrix: one `FluidRollParams` broadcast, or a sequence of n of them stacked."""
    if isinstance(params, FluidRollParams):
        row = kernel_parameters(params)
        return np.broadcast_to(row, (n, row.shape[0]))
    rows = [kernel_parameters(p) for p in params]
    if len(rows) != n:
        raise ValueError(f"got {len(rows)} parameter sets for a batch of {n} states")
    return np.stack(rows)
