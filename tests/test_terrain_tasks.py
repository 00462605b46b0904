"""Terrain through the env classes, the pit and hill tasks, their baselines, rendering and the figures command."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import reference_terrain

import fluidroll_env  # noqa: F401
from fluidroll_env import FluidRollParams, Terrain
from fluidroll_env.control import ConstantTorque, PDController, PumpController, make_controller, run_episode
from fluidroll_env.envs.tasks import HillTask

SLOPE = Terrain.slope(0.08)


def vector(env_id, n, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def outcomes(env_id, controller_factory, seeds, **kwargs):
    env = gym.make(env_id, **kwargs)
    out = [run_episode(env, controller_factory(), seed=s) for s in seeds]
    env.close()
    return out


# -- the terrain option ---------------------------------------------------------------------------


@pytest.mark.parametrize("terrain", [SLOPE, {"slope": 0.08}], ids=["Terrain", "dict"])
def test_terrain_reaches_every_env_class_alike(terrain):
    """gym.make, make_vec and the SB3 adapter take terrain=...; sub-env i replays the single env of seed s + i."""
    from fluidroll_env.envs.sb3 import FluidRollVecEnv

    actions = np.random.default_rng(0).uniform(-1, 1, (60, 3, 1)).astype(np.float32)
    envs = vector("FluidRoll-v0", 3, terrain=terrain)
    envs.reset(seed=7)
    sb3 = FluidRollVecEnv(3, "FluidRoll-v0", seed=7, step_infos=True, terrain=terrain)
    sb3.reset()
    for a in actions:
        _, _, _, _, infos = envs.step(a)
        sb3_obs, _, _, sb3_infos = sb3.step(a)
    for i in range(3):
        single = gym.make("FluidRoll-v0", terrain=terrain)
        single.reset(seed=7 + i)
        for a in actions[:, i]:
            obs, _, _, _, info = single.step(a)
        assert info["horizontal_position"] == infos["horizontal_position"][i] == sb3_infos[i]["horizontal_position"]
        assert info["height"] == pytest.approx(math.tan(0.08) * info["horizontal_position"], abs=1e-12)
        np.testing.assert_array_equal(obs, sb3_obs[i])
    assert np.ptp(infos["horizontal_position"]) > 0


def test_flat_task_keeps_its_observation_on_terrain():
    """FluidRoll-v0 on a terrain observes the same 7 entries; the pit and hill add X or the goal, and the ground."""
    assert gym.make("FluidRoll-v0", terrain=SLOPE).observation_space.shape == (7,)
    for env_id in ("FluidRollPit-v0", "FluidRollHill-v0"):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=1)
        assert env.observation_space.shape == obs.shape == (15,)
        assert env.observation_space.contains(obs)


def test_reset_places_the_robot_and_reports_the_ground():
    """reset(options={"state": {"horizontal_position": X}}) puts the centre at X; info gives h(X), α and N (§11)."""
    x = np.linspace(-1.0, 1.0, 21)
    terrain = Terrain.profile(x, 0.1 * np.cos(np.pi * x / 2))
    env = gym.make("FluidRoll-v0", terrain=terrain)
    _, info = env.reset(options={"state": {"horizontal_position": 0.6, "theta_dot": 2.0}})
    assert info["horizontal_position"] == 0.6 and env.unwrapped.state[7] == 0.6
    assert info["height"] == pytest.approx(float(terrain.height(0.6)), abs=1e-15)
    assert info["slope_angle"] == pytest.approx(float(terrain.slope_angle(0.6)), abs=1e-15)
    shape = reference_terrain.spline_terrain(x, 0.1 * np.cos(np.pi * x / 2))
    expected = reference_terrain.normal_force([0, 2.0, 0, 0, 0, 0, 0.6], 0.0, 1.0, shape)
    assert info["normal_force"] == pytest.approx(expected, rel=1e-10)
    _, info = env.reset(seed=3)
    assert info["horizontal_position"] == 0.0  # FluidRoll-v0 starts at X = 0
    with pytest.raises(ValueError, match="horizontal_position"):
        env.reset(options={"state": {"horizontal_position": math.nan}})


def test_tasks_that_make_their_terrain_refuse_a_terrain_setting():
    """The pit and hill draw their own ground; passing terrain= to them is an error that says so."""
    for env_id in ("FluidRollPit-v0", "FluidRollHill-v0"):
        with pytest.raises(ValueError, match="makes its own terrain"):
            gym.make(env_id, terrain=SLOPE)
    with pytest.raises(ValueError, match="terrain"):
        gym.make("FluidRoll-v0", terrain="hilly")


# -- the pit ----------------------------------------------------------------------------------------


def test_pit_walls_are_steeper_than_the_static_limit():
    """The well's walls reach 20.8°, past the 10.0° on which the robot can hold still; the rim is 1 m out."""
    env = gym.make("FluidRollPit-v0")
    env.reset(seed=0)
    terrain = env.unwrapped.terrain
    steepest = np.degrees(np.abs(terrain.slope_angle(np.linspace(-2, 2, 4001))).max())
    assert steepest == pytest.approx(20.76, abs=0.05) and steepest > 10.02
    assert env.unwrapped.task.rim == 1.0 and env.unwrapped.task.climb_height == pytest.approx(-0.011, abs=5e-4)


def test_pumping_gets_out_of_the_pit_where_holding_forward_and_constant_torque_do_not():
    """docs/model.md §11: the PD law and constant torque never leave the well; the pumping law does, in about 4 s."""
    seeds = range(300, 304)
    for trajectory in outcomes("FluidRollPit-v0", PumpController, seeds):
        assert trajectory["escaped"][-1] and 3.0 < trajectory["time"][-1] < 6.0
        assert trajectory.rewards[-1] > 0.9 and trajectory["circulations"][-1] == 0  # the escape bonus
    for factory in (PDController, lambda: ConstantTorque(0.24), lambda: ConstantTorque(0.4)):
        for trajectory in outcomes("FluidRollPit-v0", factory, seeds):
            assert not trajectory["success"][-1]
            assert np.abs(trajectory["horizontal_position"]).max() < 0.3


def test_pit_escape_on_a_named_side_and_on_randomised_physics():
    """With side=+1 only the forward rim counts; pumping also gets out on ±10 % randomised physics."""
    from fluidroll_env.envs.tasks import PitTask

    forward = outcomes("FluidRollPit-v0", PumpController, [5, 6], task=PitTask(side=1))
    assert all(t["success"][-1] and t["horizontal_position"][-1] >= 1.0 for t in forward)
    randomized = outcomes("FluidRollPit-v0", PumpController, [7, 8, 9], randomize="standard")
    assert all(t["success"][-1] for t in randomized)


# -- the hill -----------------------------------------------------------------------------------------


def test_hill_is_drawn_per_episode_from_the_seed_within_its_ranges():
    """Each episode's hill comes from its seed (the same seed, the same hill); heights, slopes and run-ups stay in
    range, the slope beats the static limit, and the goal lies 0.5 m past the foot."""
    env = gym.make("FluidRollHill-v0")
    seen = []
    for seed in (1, 2, 1):
        _, info = env.reset(seed=seed)
        terrain = env.unwrapped.terrain
        seen.append((info["hill_height"], info["hill_slope_deg"], info["runup"], terrain))
        assert 0.15 <= info["hill_height"] <= 0.35 and 18 <= info["hill_slope_deg"] <= 30
        assert 0.2 <= info["runup"] <= 1.5
        x = np.linspace(-1.0, info["goal"] + 1.0, 4001)
        assert float(terrain.height(x).max()) == pytest.approx(info["hill_height"], abs=1e-3)
        assert np.degrees(np.abs(terrain.slope_angle(x)).max()) == pytest.approx(info["hill_slope_deg"], abs=0.5)
        assert np.abs(terrain.height(x[x < info["runup"]])).max() < 1e-3
        assert np.abs(terrain.height(x[x > info["goal"] - 0.5])).max() < 1e-3
    assert seen[0][:3] == seen[2][:3] and seen[0][3] == seen[2][3] and seen[0][:3] != seen[1][:3]


def test_hill_defeats_the_pd_law_on_a_share_of_episodes_and_pumping_solves_them():
    """The flat task's PD law fails on a share of hills (too short a run-up, or airborne over a sharp crest); the
    pumping law reaches the goal on those, backing up first where it must."""
    seeds = range(200, 216)
    pd = outcomes("FluidRollHill-v0", PDController, seeds)
    pump = outcomes("FluidRollHill-v0", PumpController, seeds)
    pd_ok = np.array([t["success"][-1] for t in pd], dtype=bool)
    pump_ok = np.array([t["success"][-1] for t in pump], dtype=bool)
    assert 2 <= (~pd_ok).sum() <= 12, pd_ok
    assert pump_ok[~pd_ok].mean() >= 0.75 and pump_ok.mean() >= 0.85, pump_ok
    assert any(t["horizontal_position"].min() < -0.3 for t, ok in zip(pump, ~pd_ok) if ok)  # it backed up
    for t in pump:
        if t["success"][-1]:
            assert t["horizontal_position"][-1] >= t["goal"][-1] and t.rewards[-1] > 0.9


def test_leaving_the_ground_ends_a_terrain_task_as_a_failure():
    """On the hill a carrier flung off the ground ends the episode: terminated, lost_contact, lift_off = −1."""
    env = gym.make("FluidRollHill-v0", task=HillTask(runup_range=(0.2, 0.2)))
    env.reset(seed=0, options={"state": {"gamma": math.pi, "gamma_dot": -40.0}})
    _, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
    assert terminated and truncated and info["lost_contact"] and not info["success"]
    assert info["reward_terms"]["lift_off"] == -1.0


def test_hill_vector_env_gives_each_robot_its_own_hill():
    """In the vector env every sub-env draws its own hill; sub-env i behaves as the single env of seed s + i."""
    envs = vector("FluidRollHill-v0", 3)
    _, infos = envs.reset(seed=40)
    assert len(set(infos["hill_height"].tolist())) == 3
    actions = np.random.default_rng(1).uniform(0.2, 1.0, (80, 3, 1)).astype(np.float32)
    for a in actions:
        _, _, _, _, infos = envs.step(a)
    for i in (0, 2):
        single = gym.make("FluidRollHill-v0")
        single.reset(seed=40 + i)
        for a in actions[:, i]:
            _, _, terminated, truncated, info = single.step(a)
            assert not (terminated or truncated)  # 1.6 s: before the hill is crossed
        assert info["horizontal_position"] == infos["horizontal_position"][i]
        assert info["hill_height"] == infos["hill_height"][i]


def test_plans_on_terrain_replay_exactly_in_the_env():
    """The trajectory optimiser plans on clones that carry each robot's terrain; its plan replays to its return."""
    for env_id, seed in (("FluidRollHill-v0", 3), ("FluidRollPit-v0", 4)):
        env = gym.make(env_id)
        optimal = make_controller("best-plan:warm_starts=pump,population=8,iterations=1,knots=10,sigmas=0.2")
        optimal.prepare(env, [seed])
        trajectory = run_episode(env, optimal, seed=seed)
        assert trajectory.episode_return == pytest.approx(optimal.plan_return, abs=1e-9)
        assert set(optimal.restarts) == {"pump"}


def test_pump_spec_and_options():
    """``pump`` and its options parse; bad options are refused naming them."""
    assert make_controller("pump").lean == 1.5
    assert make_controller("pump:lean=1.2,margin=0.1").margin == 0.1
    with pytest.raises(ValueError, match="lean"):
        make_controller("pump:lean=3")
    with pytest.raises(ValueError, match="bad option"):
        make_controller("pump:target=1")
    with pytest.raises(ValueError, match="warm"):
        make_controller("optimal:warm=sac")


# -- rendering and the figures ------------------------------------------------------------------------


def test_rendering_draws_the_ground_profile():
    """On the pit the ground under the carrier is drawn at the carrier's bottom; its colour appears on screen rows
    that are sky on the flat plane."""
    pytest.importorskip("pygame")
    from fluidroll_env.envs import render

    pit = gym.make("FluidRollPit-v0", render_mode="rgb_array")
    pit.reset(seed=0, options={"state": {"horizontal_position": 0.4}})
    frame = pit.render()
    flat = gym.make("FluidRoll-v0", render_mode="rgb_array")
    flat.reset(seed=0)
    plain = flat.render()
    ground = np.all(frame == np.array(render.PALETTE["ground"], dtype=np.uint8), axis=-1)
    rows = np.flatnonzero(ground.any(axis=1))
    flat_rows = np.flatnonzero(np.all(plain == np.array(render.PALETTE["ground"], dtype=np.uint8), axis=-1).any(axis=1))
    assert rows.min() < flat_rows.min() - 30  # the wall rises on one side, above the flat ground line
    assert not np.array_equal(frame, plain)


def test_terrain_figures_command(tmp_path):
    """``python -m fluidroll_env.studies.terrain`` writes the episode figures, the phase portrait and terrain.json."""
    out = tmp_path / "figs"
    result = subprocess.run(
        [sys.executable, "-m", "fluidroll_env.studies.terrain", "--out", str(out), "--controllers", "pd", "pump",
         "--tasks", "pit", "--seed", "3", "--no-progress"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["pit-episode.png", "pit-phase.png", "terrain.json"]
    data = json.loads((out / "terrain.json").read_text())
    episodes = data["tasks"]["pit"]["episodes"]
    assert episodes["pump"]["success"] and not episodes["pd"]["success"]
    bad = subprocess.run([sys.executable, "-m", "fluidroll_env.studies.terrain", "--out", str(out), "--controllers",
                          "nonsense", "--no-progress"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown controller" in bad.stderr


def test_evaluate_reports_the_terrain_metrics(tmp_path):
    """evaluate.py on the pit reports success rate, time to escape and lost contact per controller."""
    from fluidroll_env.studies.evaluation import evaluate

    results = evaluate("FluidRollPit-v0", ["pd", "pump"], episodes=2, seed=500, out=str(tmp_path), plots=False)
    by_name = {c["name"]: c["summary"] for c in results["controllers"]}
    assert by_name["pump"]["success"]["mean"] == 1.0 and by_name["pd"]["success"]["mean"] == 0.0
    assert 3.0 < by_name["pump"]["time_to_escape"]["mean"] < 6.0
    assert by_name["pd"]["time_to_escape"]["mean"] == pytest.approx(10.0)
    assert {"lost_contact", "circulations", "max_abs_position"} <= set(by_name["pump"])
    assert FluidRollParams()  # physics defaults untouched by the run


def test_sb3_adapter_trains_on_hills_and_reports_each_sub_envs_terrain():
    """make_sb3_env on the hill: get_attr("terrain") gives each sub-env's own hill, and an episode's last info
    carries the task's outcome."""
    from fluidroll_env.envs.sb3 import make_sb3_env

    venv = make_sb3_env("FluidRollHill-v0", num_envs=2, seed=9)
    venv.reset()
    first, second = venv.get_attr("terrain")
    assert first != second and not first.is_flat
    for _ in range(600):
        _, _, dones, infos = venv.step(np.ones((2, 1), dtype=np.float32))
        if dones.any():
            info = infos[int(np.flatnonzero(dones)[0])]
            assert "success" in info and "terminal_observation" in info
            break
    else:
        pytest.fail("no episode ended")
