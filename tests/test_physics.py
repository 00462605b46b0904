"""The physics of FluidRoll-v0 against independent facts.

Expected values come from the scipy reference of ``reference.py`` (a separate
transcription of the model, DOP853 at rtol 1e-12 with event-located stroke
reversals), from the reference values of docs/model.md §10, and from
conservation laws and symmetry. None is computed by the package under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference
from reference import VARIANT_IDS, VARIANTS

from fluidroll_env import FluidRollParams
from fluidroll_env.physics.dynamics import energy, rest_state
from fluidroll_env.physics.integrate import advance

DT = 0.02
STEPS = 200  # the paper's 4 s horizon
# Measured over every case below: at most 1.6e-6 rad in θ and γ (the coasting sequence, and the literal
# "pump" variant from θ̇(0) = π), 6.5e-16 m in D_L (closed-form strokes); the tolerances are about 10x that.
ANGLE_TOLERANCE = 2e-5  # rad, in θ and γ at every control instant
ROD_TOLERANCE = 1e-14  # m


def variant_overrides(variant) -> dict:
    speed, loss = variant
    return {"pipe_reynolds_speed": speed, "head_loss": loss}


def assert_matches_reference(theta, gamma, rod_position, ref, label):
    """θ and γ within ANGLE_TOLERANCE of the reference at every instant, the rod within ROD_TOLERANCE."""
    assert theta.shape == ref[:, 0].shape
    err_theta = np.abs(theta - ref[:, 0])
    err_gamma = np.abs(gamma - ref[:, 2])
    err_rod = np.abs(rod_position - ref[:, 4])
    worst = int(np.argmax(np.maximum(err_theta, err_gamma)))
    assert err_theta.max() <= ANGLE_TOLERANCE and err_gamma.max() <= ANGLE_TOLERANCE, (
        f"{label}: max |Δθ| = {err_theta.max():.3g} rad, max |Δγ| = {err_gamma.max():.3g} rad "
        f"(worst at step {worst}: package θ={theta[worst]!r} γ={gamma[worst]!r}, "
        f"reference θ={ref[worst, 0]!r} γ={ref[worst, 2]!r})"
    )
    assert err_rod.max() <= ROD_TOLERANCE, f"{label}: max |ΔD_L| = {err_rod.max():.3g} m"


# -- accuracy against the scipy reference ------------------------------------------------------


@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
@pytest.mark.parametrize("torque", [0.2e-3, 0.3e-3, 0.4e-3], ids=["0.2mNm", "0.3mNm", "0.4mNm"])
def test_constant_torque_matches_reference(variant, torque, constant_run):
    """Under a constant torque from rest the env's θ and γ stay within 2e-5 rad of the scipy reference for 4 s."""
    overrides = variant_overrides(variant)
    episode = constant_run(torque, FluidRollParams(**overrides))
    ref, stroke, n_top = reference.simulate([torque] * STEPS, DT, **overrides)
    assert_matches_reference(episode["theta"], episode["gamma"], episode["rod_position"], ref, f"{variant} {torque}")
    assert episode["stroke"][-1] == stroke
    assert episode["circulations"][-1] == n_top


@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
@pytest.mark.parametrize(
    "theta_dot0", [-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi], ids=["-pi", "-pi/2", "0", "pi/2", "pi"]
)
def test_initial_velocity_runs_match_reference(variant, theta_dot0, make_env, rollout):
    """The paper's second case, T_m = 0.3·exp(−t/4) mN·m with θ̇(0) in [−π, π], matches the reference to 2e-5 rad."""
    overrides = variant_overrides(variant)
    max_torque = 0.3e-3
    env = make_env(FluidRollParams(**overrides), max_torque=max_torque)
    actions = np.array([math.exp(-k * DT / 4.0) for k in range(STEPS)], dtype=np.float32)
    episode = rollout(env, actions, state={"theta_dot": theta_dot0})
    # The reference is driven by the torques the float32 actions stand for.
    torques = [float(a) * max_torque for a in actions]
    ref, stroke, n_top = reference.simulate(torques, DT, x0=[0.0, theta_dot0, 0.0, 0.0, 0.0, 0.0], **overrides)
    label = f"{variant} θ̇(0)={theta_dot0}"
    assert_matches_reference(episode["theta"], episode["gamma"], episode["rod_position"], ref, label)
    assert episode["circulations"][-1] == n_top


def coasting_sequence():
    """Drive, motor off (the rod coasts, erratum E6), reversed drive, off again (also as −0), then drive."""
    return np.array([0.4e-3] * 20 + [0.0] * 40 + [-0.3e-3] * 20 + [0.0] * 30 + [-0.0] * 10 + [0.25e-3] * 80)


@pytest.mark.parametrize("variant", VARIANTS, ids=VARIANT_IDS)
@pytest.mark.parametrize("sequence", [11, 2024, "coasting"])
def test_torque_sequences_match_reference(variant, sequence):
    """Random (seeded, uniform in ±0.4 mN·m) and coasting torque sequences through `advance` match the reference."""
    overrides = variant_overrides(variant)
    params = FluidRollParams(**overrides)
    if sequence == "coasting":
        torques = coasting_sequence()
    else:
        torques = np.random.default_rng(sequence).uniform(-1.0, 1.0, STEPS) * 0.4e-3
    assert len(torques) == STEPS
    state = rest_state()
    states = [state]
    for torque in torques:
        state, _ = advance(state, torque, DT, params)
        states.append(state)
    states = np.array(states)
    ref, stroke, _ = reference.simulate(torques, DT, **overrides)
    assert_matches_reference(states[:, 0], states[:, 2], states[:, 4], ref, f"{variant} {sequence}")
    assert states[-1, 6] == stroke


# Parameter sets away from Table I: the gravity heads Z_il and Z_p (zero by default), the port angle, Re_min,
# and every other field at once.
NON_DEFAULT_PARAMS = {
    "injection-height": dict(injection_line_height=0.145),
    "port-heights": dict(pipe_port_height=0.05, injection_port_angle=0.6, injection_line_height=0.01),
    "all-fields": dict(
        body_mass=1.3, core_mass=0.35, body_radius=0.16, pipe_radius=0.14, body_inertia=0.02, gravity=9.81,
        core_diameter=0.035, pipe_length=0.5, bend_loss_coefficient=0.4, drag_coefficient=0.5, fluid_density=900.0,
        fluid_viscosity=3e-3, rod_mass=0.25, rod_friction=0.5, screw_efficiency=0.9, screw_lead=0.006,
        stroke_length=0.04, rod_diameter=0.004, piston_diameter=0.011, injection_line_diameter=0.007,
        injection_line_length=0.2, expansion_loss_coefficient=1.0, reynolds_min=5.0,
    ),
    "pump-heights-remin10": dict(
        pipe_reynolds_speed="pump", reynolds_min=10.0, injection_line_height=0.02, pipe_port_height=0.01
    ),
    "pump-force-remin0.1": dict(pipe_reynolds_speed="pump", head_loss="force", reynolds_min=0.1, drag_coefficient=1.2),
}


@pytest.mark.parametrize("overrides", list(NON_DEFAULT_PARAMS.values()), ids=list(NON_DEFAULT_PARAMS))
def test_non_default_parameters_match_reference(overrides, constant_run):
    """With parameters away from Table I the env still matches the reference to 2e-5 rad at 0.3 mN·m."""
    torque = 0.3e-3
    episode = constant_run(torque, FluidRollParams(**overrides))
    ref, stroke, n_top = reference.simulate([torque] * STEPS, DT, **overrides)
    assert_matches_reference(episode["theta"], episode["gamma"], episode["rod_position"], ref, str(overrides))
    assert episode["stroke"][-1] == stroke
    assert episode["circulations"][-1] == n_top


@pytest.mark.parametrize("variant", [VARIANTS[0], VARIANTS[2]], ids=[VARIANT_IDS[0], VARIANT_IDS[2]])
@pytest.mark.parametrize("dt", [0.5, 1.0])
def test_long_control_steps_match_reference(variant, dt, constant_run):
    """Control steps that hold one or more stroke reversals each (two or more at 1 s) still match the reference."""
    torque = 0.3e-3
    steps = int(round(4.0 / dt))
    overrides = variant_overrides(variant)
    episode = constant_run(torque, FluidRollParams(**overrides), steps=steps, dt=dt)
    ref, stroke, _ = reference.simulate([torque] * steps, dt, **overrides)
    assert_matches_reference(episode["theta"], episode["gamma"], episode["rod_position"], ref, f"{variant} dt={dt}")
    assert episode["stroke"][-1] == stroke
    # The rod's travel time over one stroke from rest, sqrt(2 L_T / (k_rod T_m)) ≈ 0.37 s, is below dt.
    k_rod = 2 * math.pi * 0.96 / (0.2 * 0.007 * 1.75)
    assert math.sqrt(2 * 0.05 / (k_rod * torque)) < dt


# -- the reference values of docs/model.md §10 ----------------------------------------------------

# T_m (N·m), θ(4 s), γ(4 s), x(4 s), pattern: docs/model.md §10, printed to 4 decimals.
REFERENCE_VALUES = [
    (0.24e-3, 40.9414, -41.4904, 5.9365, "swing"),
    (0.25e-3, 24.2755, -66.7759, 3.5200, "circulation"),
    (0.27e-3, 17.3844, -77.2775, 2.5207, "circulation"),
]


def within_printed_precision(value, printed, decimals):
    return abs(value - printed) <= 0.5 * 10.0**-decimals + 1e-12


@pytest.mark.parametrize(("torque", "theta", "gamma", "x", "pattern"), REFERENCE_VALUES,
                         ids=["0.24mNm", "0.25mNm", "0.27mNm"])
def test_reference_values_of_the_specification(torque, theta, gamma, x, pattern, constant_run):
    """θ(4 s), γ(4 s), x(4 s) and the pattern under a constant torque agree with the table to its printed digits."""
    info = constant_run(torque).infos[-1]
    assert info["time"] == pytest.approx(4.0, abs=1e-9)
    assert within_printed_precision(info["theta"], theta, 4), info["theta"]
    assert within_printed_precision(info["gamma"], gamma, 4), info["gamma"]
    assert within_printed_precision(info["x"], x, 4), info["x"]
    assert (info["circulations"] == 0) == (pattern == "swing"), info["circulations"]


def test_max_core_angle_of_the_swing_at_0_24(constant_run):
    """At 0.24 mN·m the largest |φ| over 4 s is 1.583 rad, as docs/model.md §10's table says."""
    # The torque is constant, so a finer control step samples the same trajectory densely.
    episode = constant_run(0.24e-3, dt=0.0005, steps=8000, max_episode_steps=8000)
    phi = episode["theta"] + episode["gamma"]
    assert within_printed_precision(np.abs(phi).max(), 1.583, 3), np.abs(phi).max()
    assert episode["time"][-1] == pytest.approx(4.0, abs=1e-9)


@pytest.mark.parametrize(
    ("torque", "circulates"),
    [(0.2486e-3, False), (0.24865e-3, False), (0.24875e-3, True), (0.2488e-3, True)],
    ids=["0.2486", "0.24865", "0.24875", "0.2488"],
)
def test_critical_torque_bracket(torque, circulates, constant_run):
    """The critical torque rounds to 0.2487 mN·m: the core swings up to 0.24865 and circulates from 0.24875."""
    episode = constant_run(torque)
    phi = episode["theta"] + episode["gamma"]
    if circulates:
        assert episode["circulations"][-1] > 0
        assert np.abs(phi).max() > math.pi
    else:
        assert episode["circulations"][-1] == 0
        assert np.abs(phi).max() < math.pi


# -- mirror symmetry ----------------------------------------------------------------------------

MIRRORED_STARTS = [{}, {"theta": 0.3, "theta_dot": 1.2, "gamma": -0.4, "gamma_dot": 0.7}]


@pytest.mark.parametrize("variant", [VARIANTS[0], VARIANTS[3]], ids=[VARIANT_IDS[0], VARIANT_IDS[3]])
@pytest.mark.parametrize("start", MIRRORED_STARTS, ids=["rest", "moving"])
@pytest.mark.parametrize("low", [-0.3, 0.5], ids=["mixed-sign", "circulating"])
def test_mirror_symmetry(variant, start, low, make_env, rollout):
    """Negating the actions and the start negates θ, θ̇, γ, γ̇ and the rewards and leaves the pump untouched."""
    env = make_env(FluidRollParams(**variant_overrides(variant)))
    # Random actions in [low, 1], biased forward so that the carrier travels; never exactly zero.
    actions = np.random.default_rng(7).uniform(low, 1.0, (STEPS, 1)).astype(np.float32)
    assert np.all(actions != 0)
    forward = rollout(env, actions, state=start)
    mirrored = rollout(env, -actions, state={k: -v for k, v in start.items()})
    np.testing.assert_allclose(mirrored.body, -forward.body, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mirrored.rewards, -forward.rewards, rtol=0, atol=1e-12)
    for key in ("rod_position", "rod_velocity", "stroke", "circulations"):
        np.testing.assert_array_equal(mirrored[key], forward[key], err_msg=key)
    assert np.abs(forward["theta"]).max() > 1.0  # not trivially symmetric
    if low > 0:
        assert forward["circulations"][-1] > 0


# -- energy ------------------------------------------------------------------------------------

CONSERVATIVE = dict(drag_coefficient=0.0, bend_loss_coefficient=0.0, fluid_viscosity=1e-12)


def free_motion(params, start, steps=STEPS):
    """States at the control instants under zero torque from ``start`` (θ, θ̇, γ, γ̇), rod at rest."""
    state = rest_state()
    state[:4] = start
    states = [state]
    for _ in range(steps):
        state, _ = advance(state, 0.0, DT, params)
        states.append(state)
    return np.array(states)


def test_energy_function_is_equation_3():
    """`dynamics.energy` equals E_k + m' g r (1 − cos φ) derived independently from Eq. (3)."""
    rng = np.random.default_rng(3)
    states = rest_state(50)
    states[:, :4] = rng.uniform(-5.0, 5.0, (50, 4))
    for overrides in ({}, {"core_mass": 0.3, "body_radius": 0.16, "body_inertia": 0.02}):
        np.testing.assert_allclose(
            energy(states, FluidRollParams(**overrides)), reference.mechanical_energy(states, **overrides),
            rtol=1e-12, atol=1e-15,
        )


def test_energy_is_conserved_without_losses():
    """With no drive and no losses the mechanical energy stays constant to 1e-6 relative over 4 s."""
    params = FluidRollParams(**CONSERVATIVE)
    states = free_motion(params, [0.0, 2.0, 0.5, -3.0])
    independent = reference.mechanical_energy(states, **CONSERVATIVE)
    package = energy(states, params)
    assert np.abs(independent / independent[0] - 1.0).max() < 1e-6, independent
    assert np.abs(package / package[0] - 1.0).max() < 1e-6, package
    phi = states[:, 0] + states[:, 2]
    assert np.ptp(phi) > 1.0 and np.ptp(states[:, 0]) > 1.0  # the bodies really moved


def test_losses_only_dissipate():
    """With the motor off and the rod at rest the default losses never increase the mechanical energy."""
    states = free_motion(FluidRollParams(), [0.0, 2.0, 0.5, -3.0])
    e = reference.mechanical_energy(states)
    assert np.all(np.diff(e) <= 1e-9 * e[0]), np.diff(e).max()  # 1e-9: the integrator's conservation error
    assert e[-1] < 0.5 * e[0]


# -- swing and circulation ------------------------------------------------------------------------


def test_core_swings_at_0_24(constant_run):
    """At 0.24 mN·m from rest the core never passes the top: no circulations and |φ| < π throughout."""
    episode = constant_run(0.24e-3)
    phi = episode["theta"] + episode["gamma"]
    assert np.all(episode["circulations"] == 0)
    assert np.abs(phi).max() < math.pi


def test_core_circulates_at_0_25(constant_run):
    """At 0.25 mN·m from rest the core goes over the top and round the pipe."""
    episode = constant_run(0.25e-3)
    phi = episode["theta"] + episode["gamma"]
    assert episode["circulations"][-1] > 0
    assert np.abs(phi).max() > 2 * math.pi


def test_distance_falls_past_the_critical_torque(constant_run):
    """Past the critical torque the distance at 4 s falls strictly as the torque rises from 0.25 to 0.4 mN·m."""
    torques = [0.25e-3, 0.27e-3, 0.30e-3, 0.35e-3, 0.40e-3]
    distances = [constant_run(t).infos[-1]["x"] for t in torques]
    assert all(d > 0 for d in distances)
    assert all(a > b for a, b in zip(distances, distances[1:])), distances


@pytest.mark.parametrize("torque", [0.24e-3, 0.3e-3])
def test_carrier_and_core_turn_opposite_ways(torque, constant_run):
    """A positive constant torque rolls the carrier forward (θ > 0) while the core turns backwards (γ < 0)."""
    info = constant_run(torque).infos[-1]
    assert info["theta"] > 1.0 and info["gamma"] < -1.0


def test_initial_velocity_trends_of_the_paper(make_env, rollout):
    """Case 2: the carrier ends up moving forward, goes less far and circulates more as θ̇(0) goes from π to −π."""
    rates = [-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi]
    env = make_env(max_torque=0.3e-3)
    actions = np.array([math.exp(-k * DT / 4.0) for k in range(STEPS)], dtype=np.float32)
    finals = [rollout(env, actions, state={"theta_dot": w}).infos[-1] for w in rates]
    assert all(f["theta_dot"] > 0 and f["theta"] > 0 for f in finals)
    thetas = [f["theta"] for f in finals]
    assert all(a < b for a, b in zip(thetas, thetas[1:])), thetas
    passes = [f["circulations"] for f in finals]
    assert all(a >= b for a, b in zip(passes, passes[1:])) and passes[0] > passes[-1], passes


# -- parameters reach the physics -------------------------------------------------------------------


def test_core_mass_parameter_changes_the_physics(constant_run):
    """`params=FluidRollParams(core_mass=0.3)` gives the reference's core_mass=0.3 trajectory, not the default one."""
    torque = 0.27e-3
    heavy = constant_run(torque, FluidRollParams(core_mass=0.3))
    default = constant_run(torque)
    ref, _, _ = reference.simulate([torque] * STEPS, DT, core_mass=0.3)
    assert_matches_reference(heavy["theta"], heavy["gamma"], heavy["rod_position"], ref, "core_mass=0.3")
    assert np.abs(heavy["theta"] - default["theta"]).max() > 0.1


def test_params_as_mapping_equal_params_object(constant_run):
    """A dict of field overrides as `params` gives exactly the physics of the equivalent FluidRollParams."""
    as_dict = constant_run(0.3e-3, {"core_mass": 0.3, "head_loss": "force"})
    as_object = constant_run(0.3e-3, FluidRollParams(core_mass=0.3, head_loss="force"))
    np.testing.assert_array_equal(as_dict.body, as_object.body)
