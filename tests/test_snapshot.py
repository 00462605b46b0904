"""The simulator owns its state: snapshots, restores and clones continue exactly as the original would."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fluidroll_env  # noqa: F401  (registers the envs)
from fluidroll_env import FluidRollParams
from fluidroll_env.envs.core import FluidRollCore
from fluidroll_env.physics.simulator import FluidRollSimulator, Snapshot


def _drive(core, actions):
    out = []
    for a in actions:
        rewards, terminated, _, failed = core.step(a)
        out.append((rewards.copy(), terminated.copy(), failed.copy(), core.observations()))
    return out


@pytest.fixture
def goal_core():
    """Four robots of the goal task on randomised physics, a few steps into their episodes."""
    core = FluidRollCore(4, task="goal", randomize="standard")
    for i in range(4):
        core.reset_row(i, np.random.default_rng(50 + i))
    rng = np.random.default_rng(1)
    _drive(core, rng.uniform(-1, 1, (15, 4)))
    return core


def test_clone_continues_exactly_like_the_original(goal_core):
    twin = goal_core.clone()
    assert twin.sim is not goal_core.sim and twin.task is goal_core.task
    actions = np.random.default_rng(2).uniform(-1, 1, (60, 4))
    for (r1, t1, f1, o1), (r2, t2, f2, o2) in zip(_drive(goal_core, actions), _drive(twin, actions)):
        assert np.array_equal(r1, r2) and np.array_equal(t1, t2) and np.array_equal(o1, o2)
        assert np.array_equal(f1, f2)
    assert np.array_equal(goal_core.sim.task_state, twin.sim.task_state)


def test_restore_rewinds_every_part_of_the_state(goal_core):
    snap = goal_core.snapshot()
    actions = np.random.default_rng(3).uniform(-1, 1, (30, 4))
    first = _drive(goal_core, actions)
    goal_core.restore(snap)
    again = _drive(goal_core, actions)
    for (r1, _, _, o1), (r2, _, _, o2) in zip(first, again):
        assert np.array_equal(r1, r2) and np.array_equal(o1, o2)
    # The snapshot is a copy: stepping did not change it.
    assert not np.array_equal(snap.states, goal_core.sim.states)


def test_one_row_fills_a_population_and_rows_keep_their_parameters(goal_core):
    rows = goal_core.snapshot([2, 0])
    assert len(rows) == 2 and rows.row_params[0] == goal_core.sim.row_params[2]
    population = goal_core.clone(6)
    population.restore(rows.take([0]))
    assert all(p == goal_core.sim.row_params[2] for p in population.sim.row_params)
    assert np.array_equal(population.sim.states, np.repeat(goal_core.sim.states[[2]], 6, axis=0))
    both = Snapshot.concatenate([rows, rows])
    assert len(both) == 4 and both.key(1) == rows.key(1) != rows.key(0)


def test_restore_refuses_a_snapshot_of_another_size_or_task(goal_core):
    with pytest.raises(ValueError, match="cannot restore 4 robot states into a simulator of 3"):
        goal_core.clone(3).restore(goal_core.snapshot())
    distance = FluidRollCore(4)
    with pytest.raises(ValueError, match="task variables"):
        distance.restore(goal_core.snapshot())


def test_physics_clone_continues_like_the_original():
    params = FluidRollParams(core_mass=0.3)
    sim = FluidRollSimulator(3, params)
    rng = np.random.default_rng(4)
    for a in rng.uniform(-1, 1, (10, 3)):
        sim.step(a)
    twin = sim.clone()
    for a in rng.uniform(-1, 1, (50, 3)):
        sim.step(a)
        twin.step(a)
    assert np.array_equal(sim.states, twin.states) and np.array_equal(sim.circulations, twin.circulations)
    assert twin.params == params


def test_a_plan_from_an_env_snapshot_replays_in_the_env():
    """Actions stepped on a clone from the env's start give the env's own rewards."""
    env = gym.make("FluidRollSpeed-v0")
    env.reset(seed=500)
    core = env.unwrapped.core
    clone = core.clone(1)
    clone.restore(core.snapshot())
    actions = np.random.default_rng(5).uniform(-1, 1, 80).astype(np.float32)
    for a in actions:
        _, reward, *_ = env.step(np.array([a]))
        rewards, *_ = clone.step(np.array([a], dtype=np.float64))
        assert rewards[0] == reward
