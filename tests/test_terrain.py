"""Terrain in the physics (docs/model.md §11) against independent facts.

Expected values come from the scipy reference of ``reference_terrain.py`` (the Euler–Lagrange
equations of §11's T and V in the coordinates (θ, φ), DOP853 at rtol 1e-12, event-located
stroke reversals), from trajectories of the flat model recorded before terrain existed
(``flat_golden.py``), and from conservation of T + V. None is computed by the package.
"""

from __future__ import annotations

import math

import flat_golden
import gymnasium as gym
import numpy as np
import pytest
import reference_terrain

from fluidroll_env import FluidRollParams, Terrain
from fluidroll_env.physics.dynamics import derivatives, energy, normal_forces, rest_state
from fluidroll_env.physics.integrate import LOST_CONTACT, advance

DT = 0.02
STEPS = 200  # 4 s
ANGLE_TOLERANCE = 1e-6  # rad, θ and γ at every control instant (measured worst case below: 2.4e-7)
POSITION_TOLERANCE = 1e-7  # m, X (measured worst: 7e-9)
CONSERVATIVE = dict(drag_coefficient=0.0, bend_loss_coefficient=0.0, fluid_viscosity=1e-12)


def gaussian(x, height, centre, width):
    return height * np.exp(-((x - centre) ** 2) / (2.0 * width**2))


PIT_X = np.linspace(-1.6, 1.6, 65)
PIT_H = gaussian(PIT_X, -0.25, 0.0, 0.4)
HILL_X = np.linspace(0.0, 2.0, 41)
HILL_H = gaussian(HILL_X, 0.1, 1.0, 0.3)
WAVE_X = np.linspace(-3.0, 6.0, 181)
WAVE_H = 0.02 * np.sin(2.0 * np.pi * WAVE_X / 1.5)


def terrains(name: str, check_contact: bool = False):
    """(package Terrain, reference terrain function) of a named case."""
    if name.startswith("slope"):
        angle = math.radians(float(name[5:]))
        return Terrain.slope(angle, check_contact=check_contact), reference_terrain.slope_terrain(angle)
    x, h = {"pit": (PIT_X, PIT_H), "hill": (HILL_X, HILL_H), "waves": (WAVE_X, WAVE_H)}[name]
    return Terrain.profile(x, h, check_contact=check_contact), reference_terrain.spline_terrain(x, h)


# name: (X(0) m, θ̇(0) rad/s, random torques uniform in [low, high] × 0.4 mN·m). Measured max |Δθ|, |Δγ| (rad):
CASES = {
    "slope+6": (0.0, 8.0, (0.0, 1.0)),  # 1.1e-8, 1.4e-8: climbs 3.4 m
    "slope-8": (0.0, -3.0, (-1.0, 1.0)),  # 4.1e-8, 4.4e-8: rolls back, then down 3.7 m
    "pit": (-0.5, 6.0, (-1.0, 1.0)),  # 4.9e-8, 2.4e-7: across the well and back
    "hill": (0.0, 7.0, (0.0, 1.0)),  # 4.2e-8, 1.9e-7: over a 0.1 m hill and 4.5 m on
    "waves": (0.0, 6.0, (-0.5, 1.0)),  # 4.7e-8, 1.3e-7: over 3 wavelengths
}


def package_run(terrain, torques, x0, theta_dot0, params=None, dt=DT):
    state = rest_state()
    state[7], state[1] = x0, theta_dot0
    states = [state]
    for torque in torques:
        state, passes = advance(state, torque, dt, params or FluidRollParams(), terrain=terrain)
        assert passes >= 0
        states.append(state)
    return np.array(states)


def reference_columns(states: np.ndarray) -> np.ndarray:
    """The package's 8 columns as the reference's 7 (θ, θ̇, γ, γ̇, D_L, V_L, X)."""
    return states[:, [0, 1, 2, 3, 4, 5, 7]]


# -- the flat plane is the paper's model, bit for bit -------------------------------------------


@pytest.fixture(scope="module")
def golden():
    with np.load(flat_golden.GOLDEN_PATH) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("terrain", [None, Terrain.flat()], ids=["default", "explicit-flat"])
def test_flat_trajectories_are_unchanged_bit_for_bit(terrain, golden):
    """Every recorded flat scenario (4 model variants, goal, speed, vector, long steps) replays exactly (==)."""
    now = flat_golden.flatten(flat_golden.scenarios(**({} if terrain is None else {"terrain": terrain})))
    assert set(now) == set(golden)
    differ = [k for k in golden if not np.array_equal(now[k], golden[k])]
    assert not differ, f"{len(differ)} arrays differ from the recorded flat model, e.g. {differ[:3]}"


def test_level_profile_is_the_flat_model_exactly():
    """A profile through heights all zero (α ≡ 0) gives exactly the flat plane's trajectory: §11 reduces to §2."""
    torques = np.random.default_rng(4).uniform(-1.0, 1.0, 100) * 0.4e-3
    level = Terrain.profile([-1.0, 0.0, 2.0, 5.0], [0.0, 0.0, 0.0, 0.0], check_contact=False)
    flat = package_run(Terrain.flat(), torques, 0.0, 2.0)
    on_level = package_run(level, torques, 0.0, 2.0)
    np.testing.assert_array_equal(on_level[:, :7], flat[:, :7])  # θ, θ̇, γ, γ̇, D_L, V_L, s
    np.testing.assert_allclose(on_level[:, 7], flat[:, 7], rtol=0, atol=1e-13)  # X integrated, or R Δθ on flat
    np.testing.assert_allclose(flat[:, 7], 0.145 * flat[:, 0], rtol=0, atol=1e-13)
    assert np.abs(flat[:, 0]).max() > 1.0


# -- accuracy against the independent reference ---------------------------------------------------


@pytest.mark.parametrize("name", list(CASES))
def test_terrain_matches_reference(name):
    """On slopes, a hill, a pit and waves under random torques, θ and γ stay within 1e-6 rad of the reference."""
    x0, theta_dot0, (low, high) = CASES[name]
    terrain, ref_terrain = terrains(name)
    torques = np.random.default_rng(11).uniform(low, high, STEPS) * 0.4e-3
    states = package_run(terrain, torques, x0, theta_dot0)
    ref, strokes = reference_terrain.simulate(torques, ref_terrain, DT, x0=[0.0, theta_dot0, 0.0, 0.0, 0.0, 0.0, x0])
    err = np.abs(reference_columns(states) - ref)
    assert err[:, 0].max() <= ANGLE_TOLERANCE and err[:, 2].max() <= ANGLE_TOLERANCE, (
        f"{name}: max |Δθ| = {err[:, 0].max():.3g}, max |Δγ| = {err[:, 2].max():.3g} rad")
    assert err[:, 6].max() <= POSITION_TOLERANCE, f"{name}: max |ΔX| = {err[:, 6].max():.3g} m"
    assert err[:, 4].max() <= 1e-8 and np.array_equal(states[:, 6], strokes)
    assert np.ptp(states[:, 7]) > 0.9  # the robot really crossed the terrain (the pit: from wall to wall)


@pytest.mark.parametrize("name", ["slope+6", "pit", "hill", "waves"])
def test_energy_is_conserved_without_fluid_torque(name):
    """With τ_γ ≡ 0 (no drive, no losses) T + V of §11, computed independently, stays constant over 4 s."""
    terrain, ref_terrain = terrains(name)
    x0 = {"pit": -0.7, "hill": 0.0}.get(name, 0.0)
    state = rest_state()
    state[[1, 3, 7]] = 4.0, -3.0, x0
    states = [state]
    params = FluidRollParams(**CONSERVATIVE)
    for _ in range(STEPS):
        state, _ = advance(state, 0.0, DT, params, terrain=terrain)
        states.append(state)
    states = np.array(states)
    total = reference_terrain.energy(reference_columns(states), ref_terrain, **CONSERVATIVE)
    assert np.abs(total - total[0]).max() < 1e-7, np.abs(total - total[0]).max()  # measured ≤ 1.1e-8 J
    assert np.ptp(states[:, 7]) > 0.5 and np.ptp(states[:, 2]) > 1.0  # carrier and core both moved
    package = energy(states, params, terrain)  # the package's own T + V, V offset by m' g r
    np.testing.assert_allclose(package - package[0], total - total[0], rtol=0, atol=1e-9)


def test_normal_force_matches_reference():
    """N of §11 Contact at random states on the pit and the hill agrees with the reference's formula."""
    rng = np.random.default_rng(2)
    for name in ("pit", "hill", "slope-8"):
        terrain, ref_terrain = terrains(name)
        states = rest_state(30)
        states[:, :4] = rng.uniform(-4.0, 4.0, (30, 4))
        states[:, 5] = rng.uniform(-0.2, 0.2, 30)
        states[:, 7] = rng.uniform(-1.0, 2.0, 30)
        torques = rng.uniform(-0.4e-3, 0.4e-3, 30)
        package = normal_forces(states, torques, FluidRollParams(), terrain)
        expected = [reference_terrain.normal_force(s[[0, 1, 2, 3, 4, 5, 7]], t, s[6], ref_terrain)
                    for s, t in zip(states, torques)]
        np.testing.assert_allclose(package, expected, rtol=1e-10, atol=1e-10)


def test_balance_angle_below_the_static_limit():
    """At rest on a 9.5° slope, with the core where m' g r sin φ = −(M_b + m') g R sin α and the fluid holding it,
    nothing accelerates: the static limit of §11, sin α ≤ m' r / ((M_b + m') R) = 0.174, from the equations."""
    p = FluidRollParams()
    m_app = p.apparent_core_mass
    limit = m_app * p.pipe_radius / ((p.body_mass + m_app) * p.body_radius)
    assert limit == pytest.approx(0.174, abs=5e-4)
    alpha = math.radians(9.5)
    phi = math.asin(-(p.body_mass + m_app) * p.body_radius * math.sin(alpha) / (m_app * p.pipe_radius))
    state = rest_state()
    state[2] = phi
    # At rest the rod is still, so P_p = 2π η |T| / (ℓ A_cl) and τ_γ = −sign(T) r A_c P_p must equal G = m' g r sin φ.
    gravity_torque = m_app * p.gravity * p.pipe_radius * math.sin(phi)
    torque = -gravity_torque * p.screw_lead * p.cylinder_area_extend / (
        p.pipe_radius * p.core_area * 2.0 * math.pi * p.screw_efficiency)
    d = derivatives(state, torque, p, Terrain.slope(alpha))[0]
    assert abs(d[1]) < 1e-12 and abs(d[3]) < 1e-12, d


@pytest.mark.parametrize(("degrees", "climbs"), [(6.0, True), (11.0, False), (14.0, False)])
def test_pd_law_climbs_gentle_slopes_only(degrees, climbs):
    """The distance task's PD law (φ* = −1.6 rad) climbs 6° from rest and rolls back down 11° and 14° (§11 Statics)."""
    from fluidroll_env.control import PDController, run_episode

    env = gym.make("FluidRoll-v0", terrain=Terrain.slope(math.radians(degrees)), reset_noise_scale=0.0)
    trajectory = run_episode(env, PDController(), seed=0)
    assert (trajectory["horizontal_position"][-1] > 1.0) == climbs
    assert (trajectory["horizontal_position"][-1] < -0.5) == (not climbs)


# -- contact ----------------------------------------------------------------------------------------


def test_lost_contact_is_refused_where_the_reference_normal_force_turns_negative():
    """A core circulating fast at full torque lifts the carrier: the reference's N stays ≥ 0 at every control
    instant before the step the env refuses and turns negative within it; the state is kept, the episode ends."""
    torque = 0.4e-3
    env = gym.make("FluidRoll-v0", terrain=Terrain.flat(check_contact=True), reset_noise_scale=0.0)
    env.reset(seed=0)
    previous = env.unwrapped.state
    k = 0  # steps taken before the refused one
    while True:
        _, _, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
        if info["lost_contact"]:
            break
        assert not truncated, "the carrier never lost contact"
        previous = env.unwrapped.state
        k += 1
    assert truncated and not terminated and not info["numerical_error"]
    np.testing.assert_array_equal(env.unwrapped.state, previous)  # the step was undone
    ground = reference_terrain.slope_terrain(0.0)
    ref, strokes = reference_terrain.simulate([torque] * k, ground, DT)
    before = [reference_terrain.normal_force(x, torque, s, ground) for x, s in zip(ref, strokes)]
    assert min(before) >= 0.0, min(before)
    fine, fine_strokes = reference_terrain.simulate([torque] * 40, ground, DT / 40, x0=ref[-1], stroke=strokes[-1])
    within = [reference_terrain.normal_force(x, torque, s, ground) for x, s in zip(fine, fine_strokes)]
    assert min(within) < 0.0, min(within)


def test_advance_reports_lost_contact_and_keeps_the_state():
    """`advance` on a terrain with the contact check returns LOST_CONTACT and leaves the state untouched."""
    state = rest_state()
    state[2], state[3] = math.pi, -40.0  # the core racing over the top of the pipe
    new, passes = advance(state, 0.0, DT, FluidRollParams(), terrain=Terrain.flat(check_contact=True))
    assert passes == LOST_CONTACT
    np.testing.assert_array_equal(new, state)
    _, free = advance(state, 0.0, DT, FluidRollParams())  # the flat default does not check
    assert free >= 0


# -- the Terrain value ------------------------------------------------------------------------------


def test_profile_interpolates_twice_continuously_and_extends_straight():
    """The profile passes through its points, h, h' and h'' are continuous at the knots, h'' = 0 at the ends and
    the path is a straight line beyond them, against scipy's natural spline through the same points."""
    from scipy.interpolate import CubicSpline

    x = np.array([-1.0, -0.4, 0.0, 0.3, 1.1, 2.0])
    h = np.array([0.0, 0.05, -0.02, 0.04, 0.01, 0.03])
    terrain = Terrain.profile(x, h)
    np.testing.assert_allclose(terrain.height(x), h, rtol=0, atol=1e-15)
    spline = CubicSpline(x, h, bc_type="natural")
    inside = np.linspace(-1.0, 2.0, 301)
    for k, (value, expected) in enumerate(zip(terrain.shape(inside), (spline(inside, d) for d in range(3)))):
        np.testing.assert_allclose(value, expected, rtol=0, atol=1e-12, err_msg=f"derivative {k}")
    eps = 1e-9
    for knot in x[1:-1]:
        left, right = terrain.shape(knot - eps), terrain.shape(knot + eps)
        for k in range(3):
            assert abs(left[k] - right[k]) < 1e-6, (knot, k)
    beyond = np.array([-3.0, -2.0, 3.0, 5.0])
    value, slope, bend = terrain.shape(beyond)
    np.testing.assert_array_equal(bend, 0.0)
    np.testing.assert_allclose(slope, [spline(x[0], 1)] * 2 + [spline(x[-1], 1)] * 2, rtol=0, atol=1e-14)
    line = np.where(beyond < 0, h[0] + slope * (beyond - x[0]), h[-1] + slope * (beyond - x[-1]))
    np.testing.assert_allclose(value, line, rtol=0, atol=1e-14)


def test_slope_is_a_straight_line():
    """Terrain.slope(a): h = X tan a, α = a, κ = 0 everywhere."""
    terrain = Terrain.slope(0.2)
    x = np.linspace(-5.0, 5.0, 11)
    np.testing.assert_allclose(terrain.height(x), x * math.tan(0.2), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(terrain.slope_angle(x), 0.2, rtol=1e-15)
    np.testing.assert_array_equal(terrain.curvature(x), 0.0)


def test_from_ground_puts_the_carrier_one_radius_above_the_ground():
    """The centre path of Terrain.from_ground lies at distance R from the ground's points, along their normals."""
    from scipy.interpolate import CubicSpline

    gx = np.linspace(-1.0, 1.0, 21)
    gy = 0.08 * np.cos(np.pi * gx)  # a hill whose top is convex, with concave feet of radius 1.3 m > R
    terrain = Terrain.from_ground(gx, gy)
    ground = CubicSpline(gx, gy, bc_type="natural")
    u = np.linspace(-0.9, 0.9, 37)
    normal = np.stack([-ground(u, 1), np.ones_like(u)]) / np.sqrt(1.0 + ground(u, 1) ** 2)
    centre_x, centre_h = u + 0.145 * normal[0], ground(u) + 0.145 * normal[1]
    np.testing.assert_allclose(terrain.height(centre_x), centre_h, rtol=0, atol=2e-6)
    back_x, back_y = terrain.ground(centre_x, 0.145)
    np.testing.assert_allclose(back_y, ground(back_x), rtol=0, atol=2e-6)


@pytest.mark.parametrize(("build", "words"), [
    (lambda: Terrain.profile([0.0, 1.0, 1.0], [0.0, 0.1, 0.2]), "strictly increasing"),
    (lambda: Terrain.profile([0.0, 2.0, 1.0], [0.0, 0.1, 0.2]), "strictly increasing"),
    (lambda: Terrain.profile([0.0, 1.0, 2.0], [0.0, math.nan, 0.2]), "h[1]"),
    (lambda: Terrain.profile([0.0, math.inf], [0.0, 0.1]), "x[1]"),
    (lambda: Terrain.profile([0.0, 1.0, 2.0], [0.0, 0.1]), "same length"),
    (lambda: Terrain.profile([0.0], [0.0]), "at least 2"),
    (lambda: Terrain.profile([[0.0, 1.0]], [[0.0, 1.0]]), "one-dimensional"),
    (lambda: Terrain.slope(2.0), "slope angle"),
    (lambda: Terrain.slope(math.nan), "slope angle"),
    (lambda: Terrain.from_ground([-0.2, -0.1, 0.0, 0.1, 0.2], [0.2, 0.05, 0.0, 0.05, 0.2]), "dip"),  # radius 0.1 m
    (lambda: Terrain.coerce({"slope": 0.1, "flat": {}}), "exactly one"),
    (lambda: Terrain.coerce({"profile": {"x": [0.0, 1.0]}}), "needs a dict of x and h"),
    (lambda: Terrain.coerce(3.0), "must be a Terrain"),
])
def test_invalid_terrains_are_refused_with_clear_errors(build, words):
    """Bad points, angles, grounds with dips sharper than the carrier, and malformed dicts raise ValueError."""
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
        build()


def test_a_crest_sharper_than_the_carrier_has_no_ground():
    """A centre path whose convex stretch has curvature radius ≤ R is refused when it meets a robot (§11 Contact):
    at env construction and for a randomised body radius; a gentler crest is accepted."""
    x = np.linspace(-0.5, 0.5, 41)
    sharp = Terrain.profile(x, 0.05 * np.exp(-x**2 / (2 * 0.08**2)))  # crest radius 0.128 m
    assert -1.0 / sharp.min_curvature == pytest.approx(0.128, rel=0.03)  # σ² / height, less the spline's error
    with pytest.raises(ValueError, match="too sharply convex"):
        gym.make("FluidRoll-v0", terrain=sharp)
    gentle = Terrain.profile(x, 0.05 * np.exp(-x**2 / (2 * 0.088**2)))  # crest radius 0.15 m
    assert 0.145 < -1.0 / gentle.min_curvature < 0.16
    env = gym.make("FluidRoll-v0", terrain=gentle, randomize={"body_radius": (0.16, 0.165)})
    with pytest.raises(ValueError, match="too sharply convex"):
        env.reset(seed=0)


def test_terrain_values_compare_round_trip_and_name_themselves():
    """Terrains equal by value, hash, survive to_dict / coerce and pickling, and say what they are."""
    import pickle

    x, h = [0.0, 1.0, 2.0], [0.0, 0.1, 0.0]
    profile = Terrain.profile(x, h)
    assert profile == Terrain.profile(list(x), list(h)) and hash(profile) == hash(Terrain.profile(x, h))
    assert profile != Terrain.profile(x, [0.0, 0.2, 0.0]) and profile != Terrain.profile(x, h, check_contact=False)
    for terrain in (Terrain.flat(), Terrain.flat(check_contact=True), Terrain.slope(-0.1), profile,
                    Terrain.from_ground([0.0, 1.0, 2.0], [0.0, 0.05, 0.0])):
        assert Terrain.coerce(terrain.to_dict()) == terrain
        assert pickle.loads(pickle.dumps(terrain)) == terrain
    assert repr(Terrain.slope(-0.1)) == "Terrain.slope(-0.1)" and repr(Terrain.flat()) == "Terrain.flat()"
    assert "3 knots" in repr(profile)
    assert Terrain.coerce("flat") == Terrain.coerce(None) == Terrain.flat()


def test_knot_search_from_any_hint_finds_the_right_piece():
    """The kernels' knot search gives the last knot at or left of X whatever knot it starts from."""
    from fluidroll_env.physics.terrain import knot_index

    x = np.sort(np.random.default_rng(5).uniform(-2.0, 2.0, 30))
    row = Terrain.profile(x, np.zeros(30)).row(40)
    for point in np.concatenate([np.random.default_rng(6).uniform(-3.0, 3.0, 200), x]):
        expected = int(np.searchsorted(x, point, side="right")) - 1
        for hint in (-1, 0, 5, expected - 1, expected, expected + 1, 29, 35):
            assert knot_index(point, row, hint) == expected, (point, hint)
