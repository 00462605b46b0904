"""Structural identifiability: which fitted parameters the equations can never tell apart, whatever the data.

The compiled kernels read the parameters only through the kernel vector
(`fluidroll_env.physics.kernel_parameters`), and on the flat ground that a measured run is
simulated on, only through some of its entries and some combinations of them (docs/model.md
§2–6; `flat_ground_quantities` lists them). If moving the fitted parameters along some
direction leaves every one of those quantities unchanged, no measurement can determine that
direction: the parameters are structurally unidentifiable and a fit of them is refused up
front, naming the combination that the data do determine.

The test is exact up to rounding: the quantities are smooth algebraic functions of the
parameters, so their Jacobian with respect to relative changes of the parameters (central
differences with a relative step of `STEP`) is accurate to about 1e-10, and a direction whose
relative singular value lies below `STRUCTURAL_TOLERANCE` is a true null direction (the
tests check that every combination of docs/identify.md lies below 1e-8 and that pairs which
the equations do separate lie above 1e-3).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...physics.kernel_parameters import (
    P_BEND_TERM,
    P_CONTACT_INERTIA,
    P_CORE_MASS_ARM,
    P_DRAG_GAIN,
    P_HEAD_GAIN,
    P_PATH_WEIGHT,
    P_PIPE_LENGTH,
    P_RE_CORE_GAIN,
    P_RE_PUMP_GAIN,
    P_ROBOT_WEIGHT,
    kernel_parameters,
)
from ...physics.params import FluidRollParams

__all__ = ["STRUCTURAL_TOLERANCE", "STEP", "KNOWN_COMBINATIONS", "StructuralGroup", "flat_ground_quantities",
           "structural_singular_values", "structural_groups", "describe_group"]

STEP = 1e-6
"""Relative step of the parameters in the central differences of the flat-ground quantities."""

STRUCTURAL_TOLERANCE = 1e-6
"""A direction of the relative parameter changes whose singular value (relative to the largest) of the
quantities' Jacobian lies below this leaves the equations unchanged: a structural combination."""

# Read only off level ground (docs/model.md §11) or only by the contact check, which never changes a trajectory.
_TERRAIN_ONLY = (P_PATH_WEIGHT, P_CONTACT_INERTIA, P_ROBOT_WEIGHT, P_CORE_MASS_ARM)
# Enter the loss coefficient only as f_p L_P h + K_b D_c h + C_D ρ_f A_c with h the head gain (Eq. 21).
_LOSS_TERMS = (P_PIPE_LENGTH, P_BEND_TERM, P_HEAD_GAIN, P_DRAG_GAIN)

KNOWN_COMBINATIONS: list[tuple[frozenset[str], str]] = [
    (frozenset({"rod_mass", "rod_friction"}), "m_L (1 + μ_L), in the rod's gain k_rod (docs/model.md §3)"),
    (frozenset({"screw_efficiency", "screw_lead"}), "η / ℓ, in k_rod and the cylinder pressure (§3–4)"),
    (frozenset({"injection_line_height", "pipe_port_height", "injection_port_angle"}),
     "Z_il − Z_p (1 − cos γ_il), the static pressure at the core (§4)"),
    (frozenset({"drag_coefficient", "bend_loss_coefficient"}),
     "K_b D_c h + C_D ρ_f A_c with h = 1/(D_c g) (head_loss \"paper\") or ρ_f A_c / D_c (\"force\"): the core's "
     "loss coefficient (§5–6)"),
    (frozenset({"body_mass", "body_inertia"}), "M_b R² + I_b, the carrier's inertia about the contact point: on flat "
     "ground the carrier's mass enters only there (§2)"),
]
"""Structural combinations of docs/identify.md: the parameters of each and the quantity the equations see."""


def flat_ground_quantities(params: FluidRollParams) -> np.ndarray:
    """The quantities a flat-ground simulation depends on: the kernel vector's entries the kernels read there,
    with the loss terms replaced by the two combinations the loss coefficient is made of."""
    v = kernel_parameters(params)
    unused = {*_TERRAIN_ONLY, *_LOSS_TERMS, P_RE_CORE_GAIN if params.pipe_reynolds_speed == "pump" else P_RE_PUMP_GAIN}
    kept = [v[i] for i in range(v.size) if i not in unused]
    head = v[P_HEAD_GAIN]
    return np.array([*kept, v[P_PIPE_LENGTH] * head, v[P_BEND_TERM] * head + v[P_DRAG_GAIN]])


class StructuralGroup:
    """Fitted parameters that the equations see only through a combination: their names, the null direction
    (relative changes that leave every equation unchanged) and a description of the combination."""

    def __init__(self, names: list[str], direction: np.ndarray):
        self.names = names
        self.direction = direction

    def __repr__(self) -> str:
        return f"StructuralGroup({self.names})"

    @property
    def description(self) -> str:
        return describe_group(self.names, self.direction)


def structural_singular_values(params: FluidRollParams, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Relative singular values and right singular vectors of d(quantities, relative)/d(parameters, relative)."""
    base = flat_ground_quantities(params)
    cols = []
    for name in names:
        value = getattr(params, name)
        h = STEP * (abs(value) if value != 0.0 else 0.01)
        try:
            up = flat_ground_quantities(params.replace(**{name: value + h}))
            down = flat_ground_quantities(params.replace(**{name: value - h}))
        except ValueError:  # at a validity limit: one-sided
            up = flat_ground_quantities(params.replace(**{name: value + h}))
            down = base
            h = h / 2.0
        scale = value if value != 0.0 else 0.01
        cols.append((up - down) / (2.0 * h) * scale)
    jac = np.array(cols).T
    rows = np.linalg.norm(jac, axis=1)
    jac = jac[rows > 0] / rows[rows > 0, None]  # each quantity's relative sensitivities, unit norm
    norms = np.linalg.norm(jac, axis=0)
    jac = jac / np.where(norms > 0, norms, 1.0)
    if jac.shape[0] < len(names):
        jac = np.vstack([jac, np.zeros((len(names) - jac.shape[0], len(names)))])
    _, s, vt = np.linalg.svd(jac)
    relative = s / s[0] if s[0] > 0 else np.zeros_like(s)
    return relative, vt / np.where(norms > 0, norms, 1.0)


def structural_groups(params: FluidRollParams, names: Sequence[str]) -> list[StructuralGroup]:
    """The groups of ``names`` (numeric `FluidRollParams` fields) that no flat-ground run can tell apart.

    A field that changes none of the quantities is a group of its own; the members of each null direction
    form a group (groups sharing a member are merged).
    """
    names = list(names)
    if not names:
        return []
    relative, vt = structural_singular_values(params, names)
    groups: list[tuple[set[int], np.ndarray]] = []
    for k in np.flatnonzero(relative < STRUCTURAL_TOLERANCE):
        d = vt[k] / np.max(np.abs(vt[k]))
        members = {j for j in range(len(names)) if abs(d[j]) > 1e-3}
        for g in [g for g in groups if g[0] & members]:
            groups.remove(g)
            members |= g[0]
        groups.append((members, d))
    return [StructuralGroup([names[j] for j in sorted(m)], np.array([d[j] for j in sorted(m)])) for m, d in groups]


def describe_group(names: Sequence[str], direction: np.ndarray | None = None) -> str:
    """The combination through which the parameters ``names`` enter the equations, in words."""
    if len(names) == 1:
        within = [text for members, text in KNOWN_COMBINATIONS if names[0] in members]
        return (f"{names[0]} does not change the flat-ground equations at these parameter values"
                + (f" (it enters only through {within[0]})" if within else ""))
    known = [text for members, text in KNOWN_COMBINATIONS if len(members & set(names)) >= 2]
    if known:
        return "; ".join(known)
    parts = []
    if direction is not None:
        parts = [f"{name} {100 * c:+.3g} %" for name, c in zip(names, direction)]
    return "a combination of them" + (f" (changing {', '.join(parts)} together leaves every equation unchanged)"
                                      if parts else "")
