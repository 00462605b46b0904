"""The native vector env against N single envs: bitwise the same episodes under both autoreset modes,
for every registered FluidRoll id, and its reset options, seeding, action checks, rendering and copies."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import fluidroll_env  # noqa: F401  (registers the FluidRoll ids)
from fluidroll_env import FluidRollParams
from fluidroll_env.control import PDController
from fluidroll_env.envs.tasks import GoalTask

VECTOR_ENTRY_POINT = "fluidroll_env.envs.vector:FluidRollVectorEnv"
ENV_IDS = sorted(k for k, spec in gym.registry.items() if spec.vector_entry_point == VECTOR_ENTRY_POINT)
MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]
MODE_IDS = ["next-step", "same-step"]


def test_every_fluidroll_id_has_the_vector_entry_point():
    """The four documented ids are registered with the native vector env."""
    assert {"FluidRoll-v0", "FluidRollSpeed-v0", "FluidRollGoal-v0", "FluidRollRandom-v0"} <= set(ENV_IDS)


def terminates(env_id: str) -> bool:
    return gym.spec(env_id).kwargs.get("task") == "goal"


def scenario(env_id: str) -> tuple[dict, int, int]:
    """Env kwargs, episode length and number of steps that give several episode ends cheaply.

    The goal task gets a goal 0.2-0.3 m ahead, which the pd controller reaches and holds in about
    150 steps, so that its episodes end by termination as well as by the time limit.
    """
    if terminates(env_id):
        return {"task": GoalTask(goal_range=(0.2, 0.3))}, 170, 260
    return {}, 15, 40


class Driver:
    """Random actions, or for the goal task the pd controller's (plus noise), from the batch's observations."""

    def __init__(self, env_id: str, num_envs: int, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.num_envs = num_envs
        self.pd = None
        if terminates(env_id):
            self.pd = PDController()
            self.pd.attach(GoalTask(), FluidRollParams().body_radius)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.pd is None:
            return self.rng.uniform(-1.2, 1.2, (self.num_envs, 1)).astype(np.float32)
        action = self.pd.torques(obs) / 0.4e-3 + self.rng.normal(0.0, 0.05, self.num_envs)
        return np.clip(action, -1, 1).reshape(self.num_envs, 1).astype(np.float32)


def make_vector(env_id, num_envs, **kwargs):
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


class HandStepped:
    """N single ``gym.make`` envs, reset with seeds seed + i and autoreset by hand as Gymnasium's rules say."""

    def __init__(self, env_id, num_envs, mode, max_episode_steps, **kwargs):
        self.envs = [gym.make(env_id, max_episode_steps=max_episode_steps, **kwargs) for _ in range(num_envs)]
        self.mode = mode
        self.pending = np.zeros(num_envs, dtype=bool)

    def reset(self, seed=None, mask=None):
        seeds = [None if seed is None else seed + i for i in range(len(self.envs))]
        out = []
        for i, env in enumerate(self.envs):
            if mask is None or mask[i]:
                out.append(env.reset(seed=seeds[i]))
                self.pending[i] = False
            else:
                out.append(None)
        return out

    def step(self, actions):
        """One step of every env: (obs, reward, terminated, truncated, info, final) per env."""
        results = []
        for i, env in enumerate(self.envs):
            final = None
            if self.mode == AutoresetMode.NEXT_STEP and self.pending[i]:
                obs, info = env.reset()
                reward, term, trunc = 0.0, False, False
            else:
                obs, reward, term, trunc, info = env.step(actions[i])
                if self.mode == AutoresetMode.SAME_STEP and (term or trunc):
                    final = (obs, info)
                    obs, info = env.reset()
            self.pending[i] = term or trunc
            results.append((obs, reward, term, trunc, info, final))
        return results

    def close(self):
        for env in self.envs:
            env.close()


def assert_batch_equals(step_result, singles):
    """The vector env's arrays equal the single envs' values bitwise, dtypes as Gymnasium's."""
    obs, rewards, terminated, truncated, _ = step_result
    assert obs.dtype == np.float32 and rewards.dtype == np.float64
    assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_
    assert obs.tobytes() == np.stack([s[0] for s in singles]).tobytes()
    assert rewards.tobytes() == np.array([s[1] for s in singles], dtype=np.float64).tobytes()
    assert terminated.tolist() == [s[2] for s in singles]
    assert truncated.tolist() == [s[3] for s in singles]


@pytest.mark.parametrize("mode", MODES, ids=MODE_IDS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_env_equals_hand_stepped_single_envs(env_id, mode):
    """Observations, rewards, terminations, truncations and randomised physics equal N hand-reset single envs."""
    num_envs = 4
    kwargs, horizon, steps = scenario(env_id)
    venv = make_vector(env_id, num_envs, max_episode_steps=horizon, autoreset_mode=mode, **kwargs)
    assert venv.metadata["autoreset_mode"] == mode
    singles = HandStepped(env_id, num_envs, mode, horizon, **kwargs)
    obs, infos = venv.reset(seed=21)
    starts = singles.reset(seed=21)
    assert obs.tobytes() == np.stack([s[0] for s in starts]).tobytes()
    drive = Driver(env_id, num_envs)
    ends = terminations = 0
    for _ in range(steps):
        actions = drive(obs)
        result = venv.step(actions)
        expected = singles.step(actions)
        assert_batch_equals(result, expected)
        obs, _, terminated, truncated, infos = result
        if "randomized" in expected[0][4]:
            for name, values in infos["randomized"].items():
                if not name.startswith("_"):
                    assert values.tolist() == [s[4]["randomized"][name] for s in expected]
        if mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            if done.any():
                assert infos["_final_obs"].tolist() == done.tolist()
                for i in np.flatnonzero(done):
                    assert infos["final_obs"][i].tobytes() == expected[i][5][0].tobytes()
        ends += int((terminated | truncated).sum())
        terminations += int(terminated.sum())
    assert ends >= num_envs  # every sub-env went through an autoreset at least once
    if terminates(env_id):
        assert terminations >= 1
    venv.close()
    singles.close()


def assert_infos_equal(got: dict, want: dict, where: str = "infos"):
    """Gymnasium vector infos: the same keys and masks, and the same values (and dtypes) where the mask is set."""
    assert sorted(got) == sorted(want), where
    for key, value in want.items():
        if key.startswith("_"):
            assert got[key].dtype == np.bool_ and got[key].tolist() == value.tolist(), f"{where}[{key!r}]"
            continue
        if isinstance(value, dict):
            assert_infos_equal(got[key], value, f"{where}[{key!r}]")
            continue
        mask = want["_" + key]
        if key == "final_obs":
            for i in np.flatnonzero(mask):
                assert got[key][i].tobytes() == value[i].tobytes(), f"{where}[{key!r}][{i}]"
            continue
        assert got[key].dtype == value.dtype, f"{where}[{key!r}]: {got[key].dtype} != {value.dtype}"
        assert got[key][mask].tobytes() == value[mask].tobytes(), f"{where}[{key!r}]"


@pytest.mark.parametrize("mode", MODES, ids=MODE_IDS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_env_equals_sync_vector_env_including_infos(env_id, mode):
    """Arrays and vector infos (final_obs/final_info included) equal Gymnasium's SyncVectorEnv over gym.make."""
    num_envs = 3
    kwargs, horizon, steps = scenario(env_id)
    venv = make_vector(env_id, num_envs, max_episode_steps=horizon, autoreset_mode=mode, **kwargs)
    oracle = SyncVectorEnv(
        [lambda: gym.make(env_id, max_episode_steps=horizon, **kwargs) for _ in range(num_envs)], autoreset_mode=mode
    )
    obs, infos = venv.reset(seed=5)
    want_obs, want_infos = oracle.reset(seed=5)
    assert obs.tobytes() == want_obs.tobytes()
    assert_infos_equal(infos, want_infos, "reset infos")
    drive = Driver(env_id, num_envs, seed=1)
    ends = terminations = 0
    for t in range(steps):
        actions = drive(obs)
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        want = oracle.step(actions)
        assert obs.tobytes() == want[0].tobytes(), t
        assert rewards.dtype == want[1].dtype and rewards.tobytes() == want[1].tobytes(), t
        assert terminated.tolist() == want[2].tolist() and truncated.tolist() == want[3].tolist(), t
        assert_infos_equal(infos, want[4], f"step {t} infos")
        ends += int((terminated | truncated).sum())
        terminations += int(terminated.sum())
    assert ends >= num_envs
    if terminates(env_id):
        assert terminations >= 1
    venv.close()
    oracle.close()


def test_reset_mask_resets_only_those_sub_envs():
    """reset(options={"reset_mask": m}) restarts exactly the sub-envs in m (their clock and time limit too)."""
    num_envs, horizon = 4, 10
    mode = AutoresetMode.NEXT_STEP
    venv = make_vector("FluidRoll-v0", num_envs, max_episode_steps=horizon, autoreset_mode=mode)
    singles = HandStepped("FluidRoll-v0", num_envs, mode, horizon)
    venv.reset(seed=3)
    singles.reset(seed=3)
    rng = np.random.default_rng(7)

    def run(steps):
        for _ in range(steps):
            actions = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
            assert_batch_equals(venv.step(actions), singles.step(actions))

    run(6)
    before = venv.step(np.zeros((num_envs, 1), np.float32))[0]
    singles.step(np.zeros((num_envs, 1), np.float32))
    mask = np.array([True, False, True, False])
    obs, infos = venv.reset(options={"reset_mask": mask})
    expected = singles.reset(mask=mask)
    for i in range(num_envs):
        want = expected[i][0] if mask[i] else before[i]
        assert obs[i].tobytes() == want.tobytes()
    assert infos["_theta"].tolist() == mask.tolist()
    assert infos["time"][mask].tolist() == [0.0, 0.0]
    # Sub-envs 1 and 3 hit the time limit three steps on, 0 and 2 ten steps after their reset.
    run(16)
    # A masked reset while an autoreset is pending cancels it; a seed seeds the masked sub-envs only (seed + i).
    for _ in range(horizon + 1):
        actions = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
        result = venv.step(actions)
        assert_batch_equals(result, singles.step(actions))
        if result[3].any():
            break
    assert result[3].any()
    mask = result[3].copy()
    mask[np.flatnonzero(mask)[1:]] = False
    obs, _ = venv.reset(seed=100, options={"reset_mask": mask})
    expected = singles.reset(seed=100, mask=mask)
    i = int(np.flatnonzero(mask)[0])
    assert obs[i].tobytes() == expected[i][0].tobytes()
    assert obs[i].tobytes() == gym.make("FluidRoll-v0").reset(seed=100 + i)[0].tobytes()
    run(25)
    # Reset options apply to the masked sub-envs only.
    mask = np.array([False, False, True, True])
    options = {"state": {"gamma": -0.3, "theta_dot": 2.0}}
    before = venv.step(np.zeros((num_envs, 1), np.float32))[0]
    singles.step(np.zeros((num_envs, 1), np.float32))
    obs, _ = venv.reset(options={**options, "reset_mask": mask})
    for i in range(num_envs):
        if mask[i]:
            assert obs[i].tobytes() == singles.envs[i].reset(options=options)[0].tobytes()
            singles.pending[i] = False
        else:
            assert obs[i].tobytes() == before[i].tobytes()
    run(12)
    for bad in (np.array([True, False]), np.ones(num_envs, dtype=int), np.ones((num_envs, 1), dtype=bool)):
        with pytest.raises((ValueError, TypeError)):
            venv.reset(options={"reset_mask": bad})
    venv.close()
    singles.close()


def test_seeds_as_a_list():
    """reset(seed=[s0, None, s2, ...]) seeds each sub-env with its own entry; None keeps that sub-env's generator."""
    num_envs = 4
    venv = make_vector("FluidRollRandom-v0", num_envs)
    obs, infos = venv.reset(seed=[40, 41, 42, 43])
    first = [gym.make("FluidRollRandom-v0") for _ in range(num_envs)]
    starts = [env.reset(seed=40 + i) for i, env in enumerate(first)]
    assert obs.tobytes() == np.stack([s[0] for s in starts]).tobytes()
    assert obs.tobytes() == make_vector("FluidRollRandom-v0", num_envs).reset(seed=40)[0].tobytes()
    obs, infos = venv.reset(seed=[7, None, 1234, 8])
    want = [
        gym.make("FluidRollRandom-v0").reset(seed=7),
        first[1].reset(),  # sub-env 1 goes on with its generator
        gym.make("FluidRollRandom-v0").reset(seed=1234),
        gym.make("FluidRollRandom-v0").reset(seed=8),
    ]
    assert obs.tobytes() == np.stack([w[0] for w in want]).tobytes()
    for name, values in infos["randomized"].items():
        if not name.startswith("_"):
            assert values.tolist() == [w[1]["randomized"][name] for w in want]
    with pytest.raises(ValueError):
        venv.reset(seed=[1, 2, 3])
    venv.close()


def test_same_step_final_obs_and_final_info():
    """In same-step mode the ending step returns the reset observation, the last one in final_obs/final_info."""
    num_envs, horizon = 3, 5
    venv = make_vector("FluidRoll-v0", num_envs, max_episode_steps=horizon, autoreset_mode="SameStep")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    singles = [gym.make("FluidRoll-v0", max_episode_steps=horizon) for _ in range(num_envs)]
    venv.reset(seed=0)
    for i, env in enumerate(singles):
        env.reset(seed=i)
    action = np.full((num_envs, 1), 0.8, np.float32)
    # Restart sub-env 1 two steps late so that the sub-envs end at different steps.
    for t in range(2 * horizon + 2):
        if t == 2:
            venv.reset(options={"reset_mask": np.array([False, True, False])})
            singles[1].reset()
        obs, rewards, terminated, truncated, infos = venv.step(action)
        expected = [env.step(action[i]) for i, env in enumerate(singles)]
        done = np.array([e[3] for e in expected])
        assert truncated.tolist() == done.tolist() and not terminated.any()
        if not done.any():
            assert "final_obs" not in infos and "final_info" not in infos
            continue
        assert infos["_final_obs"].tolist() == done.tolist() and infos["_final_info"].tolist() == done.tolist()
        final = infos["final_info"]
        for i in range(num_envs):
            if not done[i]:
                assert infos["final_obs"][i] is None
                assert obs[i].tobytes() == expected[i][0].tobytes()
                continue
            last_obs, last_reward, _, _, last_info = expected[i]
            assert infos["final_obs"][i].tobytes() == last_obs.tobytes()
            assert rewards[i] == last_reward
            assert final["_time"][i] and final["time"][i] == last_info["time"] == pytest.approx(horizon * 0.02)
            assert final["theta"][i] == last_info["theta"] and final["x"][i] == last_info["x"]
            assert final["reward_terms"]["distance"][i] == last_info["reward_terms"]["distance"]
            reset_obs, reset_info = singles[i].reset()
            assert obs[i].tobytes() == reset_obs.tobytes()
            assert infos["time"][i] == 0.0 and infos["reward_terms"]["distance"][i] == 0.0
            assert infos["theta"][i] == reset_info["theta"]
    venv.close()


BAD_ACTIONS = {
    "nan": lambda n: np.where(np.arange(n)[:, None] == 1, np.nan, 0.5).astype(np.float32),
    "inf": lambda n: np.where(np.arange(n)[:, None] == 0, -np.inf, 0.5),
    "rows": lambda n: np.zeros((n + 1, 1), np.float32),
    "columns": lambda n: np.zeros((n, 2), np.float32),
    "single": lambda n: np.zeros(1, np.float32),
    "scalar": lambda n: np.float32(0.0),
    "3d": lambda n: np.zeros((n, 1, 1), np.float32),
    "strings": lambda n: np.array([["a"]] * n),
}


@pytest.mark.parametrize("mode", MODES, ids=MODE_IDS)
def test_bad_actions_raise_and_change_nothing(mode):
    """NaN, infinite and wrongly shaped actions raise ValueError and leave every sub-env as it was."""
    num_envs, horizon = 3, 6
    venv = make_vector("FluidRollRandom-v0", num_envs, max_episode_steps=horizon, autoreset_mode=mode)
    twin = make_vector("FluidRollRandom-v0", num_envs, max_episode_steps=horizon, autoreset_mode=mode)
    venv.reset(seed=11)
    twin.reset(seed=11)
    rng = np.random.default_rng(3)
    for t in range(3 * horizon):
        # Before the last step of an episode, at its end (autoreset pending) and mid-episode.
        if t % horizon in (0, horizon - 1, 3):
            for bad in BAD_ACTIONS.values():
                with pytest.raises(ValueError):
                    venv.step(bad(num_envs))
        actions = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
        got, want = venv.step(actions), twin.step(actions)
        for a, b in zip(got[:4], want[:4]):
            assert a.tobytes() == b.tobytes(), t
        assert_infos_equal(got[4], want[4], f"step {t}")
    venv.close()
    twin.close()


def test_rgb_array_render_returns_one_frame_per_sub_env():
    """render() in rgb_array mode gives N frames, frame i that of single env i in the same state."""
    num_envs = 3
    venv = make_vector("FluidRoll-v0", num_envs, render_mode="rgb_array")
    venv.reset(seed=2)
    singles = [gym.make("FluidRoll-v0", render_mode="rgb_array") for _ in range(num_envs)]
    for i, env in enumerate(singles):
        env.reset(seed=2 + i)
    actions = np.array([[1.0], [-1.0], [0.3]], np.float32)
    for _ in range(8):
        venv.step(actions)
        for i, env in enumerate(singles):
            env.step(actions[i])
    frames = venv.render()
    assert len(frames) == num_envs
    for i, frame in enumerate(frames):
        assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert np.array_equal(frame, singles[i].render())
    assert not np.array_equal(frames[0], frames[1])
    venv.close()
    for env in singles:
        env.close()


@pytest.mark.parametrize("mode", MODES, ids=MODE_IDS)
@pytest.mark.parametrize("method", ["pickle", "deepcopy"])
def test_copy_mid_episode_continues_identically(method, mode):
    """A vector env pickled or deep-copied mid-episode continues bitwise like the original, through autoresets."""
    num_envs, horizon = 3, 10
    venv = make_vector("FluidRollRandom-v0", num_envs, max_episode_steps=horizon, autoreset_mode=mode,
                       render_mode="rgb_array")
    venv.reset(seed=8)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (40, num_envs, 1)).astype(np.float32)
    for a in actions[:7]:
        venv.step(a)
    venv.render()
    twin = pickle.loads(pickle.dumps(venv)) if method == "pickle" else copy.deepcopy(venv)
    assert twin is not venv

    def record(env):
        out = []
        for a in actions[7:]:
            obs, rewards, terminated, truncated, infos = env.step(a)
            out.append((obs.tobytes(), rewards.tobytes(), terminated.tolist(), truncated.tolist(),
                        infos["time"].tobytes(), {k: v.tobytes() for k, v in infos["randomized"].items()}))
        out.append(env.reset()[0].tobytes())  # the generators were copied too
        return out

    # The copy runs first: had it shared state with the original, the original's run would differ.
    copied = record(twin)
    assert record(venv) == copied
    assert len(twin.render()) == num_envs
    venv.close()
    twin.close()


@pytest.mark.parametrize("env_id", ["FluidRoll-v0", "FluidRollRandom-v0"])
def test_large_batches_equal_small_batches_and_single_envs(env_id):
    """A batch of 600 (split over threads) gives bitwise the results of batches of 1-336 and of single envs."""
    num_envs, horizon, seed = 600, 8, 1000
    sizes = [1, 7, 256, 336]
    mode = AutoresetMode.SAME_STEP
    big = make_vector(env_id, num_envs, max_episode_steps=horizon, autoreset_mode=mode)
    offsets = np.cumsum([0, *sizes])
    parts = [make_vector(env_id, n, max_episode_steps=horizon, autoreset_mode=mode) for n in sizes]
    rows = [0, 299, 599]
    singles = [gym.make(env_id, max_episode_steps=horizon) for _ in rows]
    obs, infos = big.reset(seed=seed)
    part_obs = [p.reset(seed=seed + int(o))[0] for p, o in zip(parts, offsets)]
    assert obs.tobytes() == np.concatenate(part_obs).tobytes()
    for row, env in zip(rows, singles):
        assert obs[row].tobytes() == env.reset(seed=seed + row)[0].tobytes()
    rng = np.random.default_rng(5)
    for _ in range(2 * horizon + 3):
        actions = rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32)
        got = big.step(actions)
        pieces = [p.step(actions[a:b]) for p, a, b in zip(parts, offsets[:-1], offsets[1:])]
        for k in range(4):
            assert got[k].tobytes() == np.concatenate([piece[k] for piece in pieces]).tobytes()
        assert got[4]["theta"].tobytes() == np.concatenate([piece[4]["theta"] for piece in pieces]).tobytes()
        for row, env in zip(rows, singles):
            obs, reward, term, trunc, _ = env.step(actions[row])
            if term or trunc:
                assert got[4]["final_obs"][row].tobytes() == obs.tobytes()
                obs, _ = env.reset()
            assert got[0][row].tobytes() == obs.tobytes() and got[1][row] == reward
    big.close()
    for p in parts:
        p.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_rows_equals_one_reset_row_per_robot(env_id):
    """The autoresets' batched start draws from each robot's generator exactly as one reset per robot does."""
    def core_after(batched):
        venv = gym.make_vec(env_id, num_envs=6, vectorization_mode="vector_entry_point")
        venv.reset(seed=5)
        for k in range(7):
            venv.step(np.full((6, 1), 0.3 + 0.1 * k, dtype=np.float32))
        core = venv.unwrapped.core
        rows = np.array([0, 2, 3, 5])
        rngs = [np.random.default_rng(100 + int(r)) for r in rows]
        if batched:
            core.reset_rows(rows, rngs)
        else:
            for row, rng in zip(rows, rngs):
                core.reset_row(int(row), rng)
        return core, [rng.random() for rng in rngs]

    (batched, after_b), (single, after_s) = core_after(True), core_after(False)
    assert after_b == after_s  # the generators were drawn as far
    a, b = batched.snapshot(), single.snapshot()
    for name in ("states", "time", "motor_torque", "circulations", "task_state", "param_matrix", "terrain_rows"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert np.array_equal(a.normal_force, b.normal_force, equal_nan=True)
    assert batched.observations().tobytes() == single.observations().tobytes()
    assert (a.states[[0, 2, 3, 5], 0] == 0.0).all() and (a.states[[1, 4], 0] != 0.0).all()  # only those restarted


def test_info_masks_are_read_only_and_left_alone_by_the_callers_mask():
    envs = gym.make_vec("FluidRoll-v0", num_envs=4, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    _, _, _, _, infos = envs.step(np.zeros((4, 1), dtype=np.float32))
    masks = [key for key in infos if key.startswith("_")]
    assert len(masks) > 10 and all(infos[key].all() for key in masks)
    with pytest.raises(ValueError, match="read-only"):
        infos["_theta"][0] = False  # would change every key's mask
    reset_mask = np.array([True, False, True, False])
    _, infos = envs.reset(options={"reset_mask": reset_mask})
    assert infos["_theta"].tolist() == [True, False, True, False]
    reset_mask[:] = False  # the info keeps the mask as it was at the reset
    assert infos["_gamma"].tolist() == [True, False, True, False]
