"""The prototype's actuator against independent facts: action latency, the DC motor and its energy.

Expected values come from ``reference_hardware.py`` (scipy DOP853 at rtol 1e-12, the motor
transcribed on its own, reversals as events), from exact equivalences (a latency of whole
steps is the undelayed env fed older actions; a half-step latency is two half steps) and from
the ideal torque source as the limit of an unbounded no-load speed.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import reference_hardware

import fluidroll_env  # noqa: F401  (registers the ids)
from fluidroll_env.physics.settings import EnvSettings

STATE_KEYS = ("theta", "theta_dot", "gamma", "gamma_dot", "rod_position", "rod_velocity", "stroke")
NO_LOAD_SPEED = EnvSettings().no_load_speed


def run(commands, **kwargs) -> dict:
    """Step ``gym.make("FluidRoll-v0", **kwargs)`` from the exact rest state; info arrays over the steps."""
    env = gym.make("FluidRoll-v0", reset_noise_scale=0.0, **kwargs)
    obs, info = env.reset(options={"state": {}})
    rows, observations = [info], [obs]
    for u in commands:
        obs, _, _, _, info = env.step(np.array([u], dtype=np.float32))
        rows.append(info)
        observations.append(obs)
    env.close()
    out = {k: np.array([r.get(k, np.nan) for r in rows]) for k in rows[-1] if np.isscalar(rows[-1][k])}
    out["obs"] = np.array(observations)
    out["states"] = np.stack([out[k] for k in STATE_KEYS], axis=1)
    return out


def commands(seed: int, steps: int = 100) -> np.ndarray:
    """Seeded uniform actions in [−1, 1], as the float64 values of their float32 form (what the env applies)."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, steps).astype(np.float32).astype(np.float64)


# -- latency ------------------------------------------------------------------------------------


@pytest.mark.parametrize("motor", ["torque", "dc"])
def test_one_step_latency_is_the_undelayed_env_fed_the_previous_action(motor):
    """With a latency of exactly one control step, step n applies action n − 1 (0 at the start), bit for bit."""
    u = commands(1)
    delayed = run(u, motor=motor, action_delay=0.02)
    direct = run(np.concatenate([[0.0], u[:-1]]), motor=motor)
    assert delayed["states"].tobytes() == direct["states"].tobytes()
    assert delayed["obs"].tobytes() == direct["obs"].tobytes()


def test_two_step_latency_holds_zero_torque_after_a_reset():
    """The commands held at a reset are zero: for two steps of latency the first two steps coast from rest."""
    delayed = run(np.ones(10), action_delay=0.04)
    assert np.all(delayed["states"][:3] == delayed["states"][0])  # at rest, no torque: nothing moves
    assert delayed["rod_velocity"][3] > 0.0


def test_zero_latency_on_the_hardware_path_is_the_paper_model():
    """Sensors on (the hardware kernel), no latency, the torque source: the physics is today's, bit for bit."""
    u = commands(2, 200)
    hardware = run(u, observation="sensors")
    paper = run(u)
    assert hardware["states"].tobytes() == paper["states"].tobytes()
    assert hardware["time"].tobytes() == paper["time"].tobytes()


def test_half_step_latency_splits_the_step_exactly():
    """A latency of dt/2 is the undelayed env at dt/2 fed (previous, current) action pairs, bit for bit."""
    u = commands(3)
    delayed = run(u, action_delay=0.01)
    pairs = np.stack([np.concatenate([[0.0], u[:-1]]), u], axis=1).reshape(-1)
    halves = run(pairs, dt=0.01)
    assert delayed["states"].tobytes() == halves["states"][::2].tobytes()


# -- the DC motor and latency against the scipy reference ----------------------------------------

REFERENCE_CASES = {
    # name: (env kwargs, commands, tolerance on θ and γ in rad, on the electrical energy in J)
    "dc-constant": (dict(motor="dc"), np.full(100, 0.8), 1e-8, 1e-15),
    "dc-random": (dict(motor="dc"), commands(11), 1e-6, 1e-15),
    "dc-lag-5ms": (dict(motor="dc", motor_time_constant=0.005), commands(12), 1e-5, 5e-6),
    "torque-latency-0.3-step": (dict(action_delay=0.006), commands(13), 1e-6, 0.0),
    "dc-latency-1.25-steps-lag-4ms": (dict(motor="dc", action_delay=0.025, motor_time_constant=0.004),
                                      commands(14), 1e-5, 5e-6),
    "dc-pump-variant": (dict(motor="dc", params={"pipe_reynolds_speed": "pump"}), commands(15), 1e-7, 1e-15),
    "dc-long-steps": (dict(motor="dc", dt=0.75), np.ones(6), 1e-6, 1e-15),
}


@pytest.mark.parametrize("case", sorted(REFERENCE_CASES))
def test_latency_and_dc_motor_match_the_scipy_reference(case):
    """θ, γ, the rod, the motor's electrical energy and mechanical work follow the independent reference.

    Tolerances are about ten times the largest errors measured (RK4 with h ≤ 2.5 ms, and ≤ τ/3
    with a lag, whose transient Simpson's rule integrates for the energy); the rod and the
    work have closed forms and match to rounding. "dc-long-steps" puts two reversals in a step.
    """
    kwargs, u, angle_tol, energy_tol = REFERENCE_CASES[case]
    u = np.asarray(u, dtype=np.float32).astype(np.float64)
    got = run(u, **kwargs)
    ref, stroke = reference_hardware.simulate(
        u, dt=kwargs.get("dt", 0.02), delay=kwargs.get("action_delay", 0.0), motor=kwargs.get("motor", "torque"),
        omega0=NO_LOAD_SPEED, tau=kwargs.get("motor_time_constant", 0.0), **kwargs.get("params", {}))
    assert np.abs(got["theta"] - ref[:, 0]).max() <= angle_tol
    assert np.abs(got["gamma"] - ref[:, 2]).max() <= angle_tol
    assert np.abs(got["rod_position"] - ref[:, 4]).max() <= 1e-13
    assert got["stroke"][-1] == stroke
    if kwargs.get("motor") == "dc":
        electrical = np.cumsum(np.nan_to_num(got["motor_electrical_energy"][1:]))
        mechanical = np.cumsum(np.nan_to_num(got["motor_mechanical_work"][1:]))
        assert np.abs(electrical - ref[1:, 7]).max() <= energy_tol
        assert np.abs(mechanical - ref[1:, 8]).max() <= 1e-14


@pytest.mark.parametrize("u", [0.3, 0.7, 1.0, "random"])
def test_dc_motor_without_a_speed_limit_is_the_ideal_torque_source(u):
    """ω_0 → ∞ (1e15 rad/s): the DC motor at voltage fraction u is the torque source at action u.

    The difference shrinks as 1/ω_0 (measured 3.8e-5, 3.8e-8, 3.7e-11 rad at ω_0 = 1e9, 1e12,
    1e15 for u = 0.7): the tolerance is ten times the last.
    """
    u = commands(4, 200) if u == "random" else np.full(200, u)
    dc = run(u, motor="dc", no_load_speed=1e15)
    ideal = run(u)
    assert np.abs(dc["states"] - ideal["states"]).max() <= 4e-10
    assert dc["circulations"][-1] == ideal["circulations"][-1]


def test_dc_motor_torque_falls_with_the_rod_speed_and_never_outruns_the_no_load_speed():
    """At full voltage the mean torque of each step is at most T_stall and falls as the rod speeds up;
    the screw never turns faster than ω_0; the energy drawn exceeds the work done (copper loss ≥ 0)."""
    got = run(np.ones(100), motor="dc")
    stall = EnvSettings().max_torque
    torque = got["motor_torque"][1:]
    assert np.all(torque <= stall * (1 + 1e-12)) and np.all(torque > 0)
    speed = 2.0 * math.pi * np.abs(got["rod_velocity"]) / 0.007
    assert speed.max() < NO_LOAD_SPEED
    reversal = int(np.argmax(got["stroke"] < 0))  # the first reversal happens in step `reversal`
    assert np.all(np.diff(torque[: reversal - 1]) < 0)  # before it the rod only speeds up
    assert torque[reversal] > torque[reversal - 2]  # the rod starts again from rest
    assert np.all(got["motor_electrical_energy"][1:] >= got["motor_mechanical_work"][1:])


def test_a_rod_beyond_the_no_load_speed_fails_the_step_and_changes_nothing():
    """A state the env never produces (the rod faster than the motor's no-load speed) is refused, not integrated."""
    env = gym.make("FluidRoll-v0", motor="dc")
    env.reset(seed=0)
    core = env.unwrapped.core
    core.sim.states[0, 5] = 1.0  # m/s, twice the no-load speed of the screw
    before = core.sim.states.copy()
    _, reward, _, truncated, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["numerical_error"] and truncated and reward == 0.0
    assert core.sim.states.tobytes() == before.tobytes()


def test_every_hardware_entry_is_read_by_a_kernel():
    """Each ``H_*`` entry of the hardware vector is filled and read by a compiled kernel of the physics."""
    import fluidroll_env.physics as physics
    from fluidroll_env.physics import hardware

    constants = [n for n in vars(hardware) if n.startswith("H_")]
    assert sorted(getattr(hardware, n) for n in constants) == list(range(hardware.N_HARDWARE_PARAMETERS))
    folder = physics.__path__[0]
    readers = "".join(open(f"{folder}/{name}", encoding="utf-8").read()
                      for name in ("motor.py", "sensors.py", "hardware_state.py"))
    assert not [n for n in constants if f"[{n}]" not in readers and f", {n}]" not in readers]
