"""A task defined in this file alone, plus its two registry lines, runs through everything the package has.

The ``cruise`` task below exists only here: it is added to the registry (``TASKS`` and
``ENV_IDS``) and nothing else of the package is touched, yet it gets the single env, the
vector env, the SB3 adapter, the benchmark with its own metrics, the ``pd`` baseline with its
own outer loop and gains, and planning on clones of the core.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import registry
from gymnasium.utils.env_checker import check_env

from fluidroll_env.control import PDController, make_controller
from fluidroll_env.envs import registry as fluidroll_registry
from fluidroll_env.envs.sb3 import make_sb3_env
from fluidroll_env.envs.tasks import Metric, Task
from fluidroll_env.envs.tasks.base import control_cost
from fluidroll_env.studies.evaluation import evaluate

CRUISE_SPEED = 1.0  # m/s
FINISH = 1.5  # m


class CruiseTask(Task):
    """Roll at 1 m/s; the episode ends once the carrier is 1.5 m beyond where it started."""

    name = "cruise"
    episode_seconds = 3.0
    extra_observations = ("speed_error", "to_go")
    extra_low = np.array([-10.0, -10.0], dtype=np.float32)
    extra_high = np.array([10.0, 10.0], dtype=np.float32)
    variables = ("start_x",)
    terms = ("cruise", "control")
    metrics = (
        Metric("finish_time", "time to finish", "s", "time at which the carrier was 1.5 m on",
               lambda tr: float(tr["time"][-1])),
    )
    baseline_gains = {"cruise_gain": 3.0, "max_lean": 1.4}

    def sample(self, rng, robots, row):
        return np.array([robots.x[row]])

    def observation_extras(self, robots):
        to_go = FINISH - (robots.x - robots.task_state[:, 0])
        return np.stack([CRUISE_SPEED - robots.speed, to_go], axis=1)

    def step(self, robots, action):
        terms = {"cruise": -np.abs(robots.speed - CRUISE_SPEED) * robots.dt,
                 "control": control_cost(robots, action, 0.01 * robots.dt)}
        return terms, robots.x - robots.task_state[:, 0] >= FINISH

    def info(self, robots):
        return {"travelled": robots.x - robots.task_state[:, 0]}

    def lean_target(self, obs, radius, gains):
        error = self.extra(obs, "speed_error")
        return np.clip(-gains["cruise_gain"] * error, -gains["max_lean"], gains["max_lean"])


ENV_ID = "FluidRollCruiseTest-v0"


@pytest.fixture(scope="module")
def cruise_id():
    """The task in the registry's two tables, registered with Gymnasium; removed again afterwards."""
    fluidroll_registry.TASKS["cruise"] = CruiseTask
    fluidroll_registry.ENV_IDS[ENV_ID] = {"task": "cruise"}
    fluidroll_registry.register_envs()
    yield ENV_ID
    del fluidroll_registry.TASKS["cruise"], fluidroll_registry.ENV_IDS[ENV_ID]
    registry.pop(ENV_ID, None)


def test_the_task_is_a_registered_fluidroll_env(cruise_id):
    assert cruise_id in fluidroll_registry.fluidroll_ids()
    assert gym.spec(cruise_id).max_episode_steps == 150  # 3 s at the default 20 ms step
    env = gym.make(cruise_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=100)
    assert obs.shape == (9,) and info["travelled"] == 0.0


def test_vector_env_and_sb3_adapter_agree_with_single_envs(cruise_id):
    n = 3
    singles = [gym.make(cruise_id) for _ in range(n)]
    expected = np.stack([e.reset(seed=200 + i)[0] for i, e in enumerate(singles)])
    vec = gym.make_vec(cruise_id, num_envs=n, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=200)
    sb3 = make_sb3_env(cruise_id, num_envs=n, seed=200)
    assert np.array_equal(obs, expected) and np.array_equal(sb3.reset(), expected)
    rng = np.random.default_rng(0)
    for _ in range(40):
        actions = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        rows = [e.step(actions[i]) for i, e in enumerate(singles)]
        obs, rewards, terminated, truncated, _ = vec.step(actions)
        sb3_obs, sb3_rewards, _, _ = sb3.step(actions)
        assert np.array_equal(obs, np.stack([r[0] for r in rows]))
        assert np.array_equal(rewards, [r[1] for r in rows])
        assert np.array_equal(sb3_rewards, np.float32(rewards))
        assert np.array_equal(sb3_obs, obs)


def test_pd_follows_the_tasks_outer_loop_and_gains(cruise_id):
    env = gym.make(cruise_id)
    pd = make_controller("pd:cruise_gain=2")
    obs, _ = env.reset(seed=300)
    pd.reset(env)
    assert pd.gains == {"cruise_gain": 2.0, "max_lean": 1.4}
    target = pd.targets(obs[None].astype(np.float64))[0]
    assert target == pytest.approx(np.clip(-2.0 * obs[7], -1.4, 1.4))
    with pytest.raises(ValueError, match=r"\['speed_gain'\] do not apply to the cruise task"):
        PDController(speed_gain=1.0).reset(env)


def test_the_benchmark_reports_the_tasks_metric_and_plans_on_it(cruise_id):
    results = evaluate(cruise_id, ["pd", "const:0.2", "optimal:population=8,iterations=2,knots=4,seed=1"],
                       episodes=2, seed=400, progress=False, plots=False)
    assert "finish_time" in results["metrics"]
    by_name = {c["name"]: c for c in results["controllers"]}
    pd = by_name["pd"]
    assert pd["details"]["cruise_gain"] == 3.0
    # pd rolls on towards the finish and ends the episode there; the ends are the task's termination.
    assert all(t < 3.0 for t in pd["episodes"]["finish_time"])
    plan = by_name["optimal:population=8,iterations=2,knots=4,seed=1"]
    assert np.isfinite(plan["summary"]["return"]["mean"])
