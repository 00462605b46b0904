"""Regression guards of the step's cost that cannot be flaky: they count, they do not time.

A vector step is one launch of the compiled step kernel (which writes the info's diagnostics
too), and a single-env step stays within a fixed number of Python-level calls. Speed itself is
measured by ``benchmarks/speed.py`` (``--compare REV`` against a revision), never asserted here.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401
from fluidroll_env import EnvSettings
from fluidroll_env.envs.sb3 import FluidRollVecEnv
from fluidroll_env.envs.tasks import PitTask
from fluidroll_env.physics import simulator
from fluidroll_env.physics.diagnostics import DIAGNOSTICS
from fluidroll_env.physics.simulator import FluidRollSimulator

SINGLE_STEP_CALLS = 15
"""Python-level calls of one ``gym.make("FluidRoll-v0")`` step, its four Gymnasium wrappers included
(the first release made 17)."""


@pytest.fixture
def launches(monkeypatch):
    """Counts the simulator's kernel launches (`run_rows`) and its on-demand diagnostics passes."""
    counts = {"launch": 0, "diagnostics": 0}
    run_rows, diagnostics = simulator.run_rows, simulator._diagnostics_rows

    def counting_run_rows(*args, **kwargs):
        counts["launch"] += 1
        return run_rows(*args, **kwargs)

    def counting_diagnostics(*args):
        counts["diagnostics"] += 1
        return diagnostics(*args)

    monkeypatch.setattr(simulator, "run_rows", counting_run_rows)
    monkeypatch.setattr(simulator, "_diagnostics_rows", counting_diagnostics)
    return counts


@pytest.mark.parametrize("kwargs", [{}, {"terrain": PitTask().terrain},
                                    {"motor": "dc", "observation": "sensors", "action_delay": 0.03}],
                         ids=["flat", "terrain", "prototype-options"])
def test_vector_step_is_one_kernel_launch(launches, kwargs):
    n = 1024  # large enough to be split over the thread pool
    envs = gym.make_vec("FluidRoll-v0", num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    envs.reset(seed=0)
    actions = np.full((n, 1), 0.3, dtype=np.float32)
    launches.update(launch=0, diagnostics=0)
    for _ in range(5):
        _, _, _, _, infos = envs.step(actions)
    assert launches == {"launch": 5, "diagnostics": 0}
    # ... and the info it reports is the state's, as of that step
    state = envs.unwrapped.core.sim.states
    np.testing.assert_array_equal(infos["theta"], state[:, 0])
    assert np.isfinite(infos["normal_force"]).all()


def test_vector_info_arrays_are_not_overwritten_by_later_steps():
    envs = gym.make_vec("FluidRoll-v0", num_envs=4, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    _, _, _, _, first = envs.step(np.full((4, 1), 0.5, dtype=np.float32))
    kept = {k: np.array(v) for k, v in first.items() if isinstance(v, np.ndarray)}
    for _ in range(3):
        envs.step(np.full((4, 1), -0.5, dtype=np.float32))
    for key, value in kept.items():
        np.testing.assert_array_equal(first[key], value, err_msg=key)


def test_sb3_adapter_skips_diagnostics_until_an_episode_ends(launches):
    venv = FluidRollVecEnv(8, seed=0)
    venv.reset()
    launches.update(launch=0, diagnostics=0)
    for _ in range(10):
        venv.step(np.zeros((8, 1), dtype=np.float32))
    assert launches == {"launch": 10, "diagnostics": 0}
    for _ in range(190):  # the 200th step ends every episode: its final info is complete
        _, _, dones, infos = venv.step(np.zeros((8, 1), dtype=np.float32))
    assert dones.all() and launches["diagnostics"] >= 1
    assert all(np.isfinite(info["normal_force"]) and "terminal_observation" in info for info in infos)


def _python_calls(fn, *args) -> int:
    """Python-level calls made by ``fn(*args)``, that call included."""
    count = 0

    def profile(frame, event, arg):
        nonlocal count
        if event == "call":
            count += 1

    sys.setprofile(profile)
    try:
        fn(*args)
    finally:
        sys.setprofile(None)
    return count


def test_single_env_step_makes_few_python_calls():
    env = gym.make("FluidRoll-v0")
    env.reset(seed=0)
    action = np.array([0.5], dtype=np.float32)
    for _ in range(3):
        env.step(action)
    calls = _python_calls(env.step, action)
    assert calls <= SINGLE_STEP_CALLS, f"{calls} Python calls per single-env step (bar {SINGLE_STEP_CALLS})"


def _stepped_twice(sim: FluidRollSimulator, actions: np.ndarray, block: np.ndarray) -> FluidRollSimulator:
    """``sim`` after two steps with the same buffers: from the second on, it calls its kernel directly."""
    for _ in range(2):
        sim.advance_step(actions, block)
    return sim


@pytest.mark.parametrize("change", ["terrain", "settings", "actions"])
def test_a_one_robot_simulator_bound_to_its_buffers_follows_every_change(change):
    """What the direct call skips (the dispatch) never hides a change: a new terrain, new settings or new
    action values step exactly as a fresh simulator from the same state does."""
    actions, block = np.array([0.4]), np.empty((1, len(DIAGNOSTICS)))
    sim = _stepped_twice(FluidRollSimulator(1), actions, block)
    assert sim._bound_step is not None
    fresh = FluidRollSimulator(1)
    fresh.restore(sim.snapshot())
    if change == "terrain":
        for s in (sim, fresh):
            s.set_row_terrain(0, PitTask().terrain)
    elif change == "settings":
        for s in (sim, fresh):
            s.settings = EnvSettings(max_torque=2e-4)
    actions[0] = -0.7 if change == "actions" else actions[0]
    sim.advance_step(actions, block)
    fresh.advance_step(actions.copy(), np.empty((1, len(DIAGNOSTICS))))
    np.testing.assert_array_equal(sim.states, fresh.states)
    np.testing.assert_array_equal(sim.motor_torque, fresh.motor_torque)


def test_the_arrays_a_bound_kernel_reads_cannot_be_rebound():
    sim = FluidRollSimulator(1, settings=EnvSettings(motor="dc", observation="sensors"))
    for owner, name in [(sim, n) for n in ("states", "time", "motor_torque", "circulations", "prev_theta", "passes",
                                           "normal_force", "param_matrix", "radius")] + [
            (sim.hardware, n) for n in ("matrix", "state", "rng")]:
        with pytest.raises(AttributeError):
            setattr(owner, name, np.zeros_like(getattr(owner, name)))
    sim.states[0, 1] = 2.0  # writing into them is how they change
    assert sim.states[0, 1] == 2.0
