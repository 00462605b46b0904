"""Bad input and numerical faults, in process: every env front-end (gym.make, the native vector env, the
SB3 adapter) rejects bad actions, options and parameters with an error that names them and changes
nothing; extreme but legal physics truncates the episode with ``numerical_error`` and never returns
NaN; random legal parameters, starts and actions keep every observation finite and in its space;
atomic writes and the trainer's signal handling keep files whole."""

from __future__ import annotations

import math
import os
import pickle
import signal

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fluidroll_env  # noqa: F401  (registers the FluidRoll ids)
from fluidroll_env import FluidRollParams, FluidRollVectorEnv
from fluidroll_env.envs.sb3 import FluidRollVecEnv
from fluidroll_env.physics.kernel_parameters import kernel_parameters
from fluidroll_env.train.training import stop_signals as _stop_signals
from fluidroll_env.util.atomic import atomic_save, atomic_write, write_json

KINDS = ["single", "vector", "sb3"]
N = 3  # sub-envs of the vector front-ends
STATE_KEYS = ["theta", "theta_dot", "gamma", "gamma_dot"]


# -- one view of the three front-ends --------------------------------------------------------------


class Front:
    """``gym.make("FluidRoll-v0")``, `FluidRollVectorEnv` or `FluidRollVecEnv`, driven the same way."""

    def __init__(self, kind: str, **kwargs):
        self.kind = kind
        if kind == "single":
            self.env = gym.make("FluidRoll-v0", **kwargs)
            self.sim = self.env.unwrapped.core.sim
        elif kind == "vector":
            self.env = FluidRollVectorEnv(N, **kwargs)
            self.sim = self.env.core.sim
        else:
            self.env = FluidRollVecEnv(N, **kwargs)
            self.sim = self.env.venv.core.sim
        self.n = 1 if kind == "single" else N

    def reset(self, seed=0, options=None):
        if self.kind == "sb3":
            self.env.seed(seed)
            if options is not None:
                self.env.set_options(options)
            return self.env.reset()
        return self.env.reset(seed=seed, options=options)[0]

    def action(self, value):
        """An action of the right shape and dtype, ``value`` for every sub-env (a sequence: one each)."""
        values = np.broadcast_to(np.asarray(value, dtype=np.float32), (self.n,))
        return values.copy() if self.kind == "single" else values.reshape(self.n, 1).copy()

    def step(self, action):
        """(observations, rewards, dones, infos) with a leading sub-env axis for every front-end."""
        if self.kind == "single":
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs[None], np.array([reward]), np.array([terminated or truncated]), [info]
        if self.kind == "vector":
            obs, rewards, terminated, truncated, infos = self.env.step(action)
            rows = [{"numerical_error": bool(infos["numerical_error"][i])} for i in range(self.n)]
            return obs, rewards, terminated | truncated, rows
        return self.env.step(action)

    def snapshot(self) -> dict:
        """Everything a step may change: the physics, the clocks, the counters and the random generators."""
        sim = self.sim
        snap = {name: getattr(sim, name).copy()
                for name in ("states", "time", "circulations", "motor_torque", "task_state")}
        if self.kind == "single":
            snap["rng"] = repr(self.env.unwrapped.np_random.bit_generator.state)
            snap["elapsed"] = self.env.get_wrapper_attr("_elapsed_steps")
        else:
            venv = self.env if self.kind == "vector" else self.env.venv
            snap["rng"] = repr([venv._rng(i).bit_generator.state for i in range(self.n)])
            snap["elapsed"] = venv._steps.copy()
        return snap

    def close(self):
        self.env.close()


def assert_same(a: dict, b: dict):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.fixture
def front():
    """A factory of `Front` objects, closed afterwards."""
    made = []

    def factory(kind, **kwargs):
        made.append(Front(kind, **kwargs))
        return made[-1]

    yield factory
    for f in made:
        f.close()


# -- bad actions -------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("kind", KINDS)
def test_non_finite_action_names_the_action_and_changes_nothing(kind, bad, front):
    """A NaN or infinite action (one sub-env's is enough) raises ValueError naming the action; the
    state, clocks, counters and generators are as before, and the episode goes on as if it was never sent."""
    env, twin = front(kind), front(kind)
    env.reset(seed=4)
    twin.reset(seed=4)
    for k in range(5):
        env.step(env.action(0.3 * k - 0.6))
        twin.step(twin.action(0.3 * k - 0.6))
    before = env.snapshot()
    values = np.full(env.n, 0.5)
    values[-1] = bad
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(env.action(values))
    assert_same(env.snapshot(), before)
    for k in range(3):
        got, want = env.step(env.action(-0.2 * k)), twin.step(twin.action(-0.2 * k))
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def bad_shapes(kind):
    if kind == "single":
        return [np.zeros(2, np.float32), np.zeros((1, 1), np.float32), np.zeros(0, np.float32)]
    return [np.zeros((N + 1, 1), np.float32), np.zeros((N, 2), np.float32), np.zeros(1, np.float32),
            np.zeros(N * 2, np.float32)]


@pytest.mark.parametrize("kind", KINDS)
def test_wrong_shapes_and_dtypes_are_named_and_change_nothing(kind, front):
    """A wrong shape names the expected and the given shape; strings, booleans, complex numbers and
    objects name their dtype; neither changes anything."""
    env = front(kind)
    env.reset()
    before = env.snapshot()
    expected = "(1,)" if kind == "single" else f"({N}, 1)"
    for action in bad_shapes(kind):
        with pytest.raises(ValueError, match="action must have shape") as excinfo:
            env.step(action)
        assert expected in str(excinfo.value) and str(action.shape) in str(excinfo.value)
    for dtype, value in (("<U1", "a"), ("bool", True), ("complex128", 1j), ("object", None)):
        action = np.full((env.n,) if kind == "single" else (env.n, 1), value, dtype=dtype)
        with pytest.raises(ValueError, match="action must be real numbers") as excinfo:
            env.step(action)
        assert str(action.dtype) in str(excinfo.value)
    assert_same(env.snapshot(), before)


def test_out_of_range_actions_are_clipped_on_every_front_end(front):
    """Finite actions beyond ±1 (even 1e38) act as ±1 in the vector env and the SB3 adapter too."""
    for kind in ("vector", "sb3"):
        big, unit = front(kind), front(kind)
        big.reset(seed=1)
        unit.reset(seed=1)
        for raw in (1e38, -7.0, 3.0, -1e-30):
            got, want = big.step(big.action(raw)), unit.step(unit.action(float(np.clip(raw, -1, 1))))
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])


# -- bad options and parameters ----------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_unknown_reset_options_list_the_valid_ones(kind, front):
    """An unknown reset option, or an unknown key of options["state"], raises ValueError listing the
    valid ones before anything changes; the SB3 adapter refuses it when set, and keeps no bad options."""
    env = front(kind)
    env.reset(seed=2)
    before = env.snapshot()
    before.pop("elapsed")  # Gymnasium's TimeLimit zeroes its count before it calls reset
    valid = ["state"] if kind == "single" else ["reset_mask", "state"]
    with pytest.raises(ValueError, match="unknown reset option") as excinfo:
        env.reset(seed=9, options={"stat": {"theta": 1.0}})
    assert "'stat'" in str(excinfo.value) and str(valid) in str(excinfo.value)
    with pytest.raises(ValueError, match="phi") as excinfo:
        env.reset(seed=9, options={"state": {"theta": 0.1, "phi": 0.2}})
    assert all(f"'{key}'" in str(excinfo.value) for key in STATE_KEYS)
    after = env.snapshot()
    after.pop("elapsed")
    assert_same(after, before)
    obs = env.reset(seed=2, options={"state": {"theta_dot": 1.0}})  # a good reset still works
    assert np.all(obs[:, 2] == np.float32(0.1)) if obs.ndim == 2 else obs[2] == np.float32(0.1)


@pytest.mark.parametrize("kind", KINDS)
def test_start_rates_beyond_50_rad_s_are_rejected(kind, front):
    """|θ̇(0)|, |γ̇(0)| ≤ 50 rad/s is accepted (inclusive); beyond it, or not finite, is a ValueError naming the key."""
    env = front(kind)
    for key in ("theta_dot", "gamma_dot"):
        for value in (50.000001, -50.5, 1e9):
            with pytest.raises(ValueError, match=key) as excinfo:
                env.reset(options={"state": {key: value}})
            assert "50" in str(excinfo.value)
        obs = env.reset(options={"state": {key: -50.0}})
        assert np.all(np.isfinite(obs))
    for value in (math.nan, math.inf, "fast"):
        with pytest.raises(ValueError, match="theta"):
            env.reset(options={"state": {"theta": value}})


@pytest.mark.parametrize("kind", KINDS)
def test_unknown_parameter_names_list_the_valid_ones(kind):
    """A typo in params (dict form or FluidRollParams.replace), in randomize, or (SB3 adapter) in the env's
    keyword arguments raises an error that names it and lists the valid names."""
    for kwargs, typo, valid in (
        ({"params": {"core_mas": 0.3}}, "core_mas", "core_mass"),
        ({"randomize": {"fluid_viscosty": 0.1}}, "fluid_viscosty", "fluid_viscosity"),
    ):
        with pytest.raises(ValueError) as excinfo:
            Front(kind, **kwargs)
        assert typo in str(excinfo.value) and valid in str(excinfo.value)
    with pytest.raises(ValueError, match="screw_led") as excinfo:
        FluidRollParams().replace(screw_led=0.01)
    assert all(name in str(excinfo.value) for name in FluidRollParams.field_names())
    if kind == "sb3":
        with pytest.raises(TypeError, match="max_torq") as excinfo:
            Front(kind, max_torq=1e-3)
        assert "max_torque" in str(excinfo.value) and "params" in str(excinfo.value)


# -- numerical faults ----------------------------------------------------------------------------------

# Legal but extreme physics. A lead of 1 nm makes the pump pressure ~1e12 Pa; a rod of 1 ng the same
# through its acceleration; a weightless carrier gives the body's mass matrix a near-zero determinant.
# The "pump" variant runs the adaptive integrator, whose step size collapses or whose state blows up.
EXTREME = {
    "lead-1nm": {"screw_lead": 1e-9},
    "rod-1ng": {"rod_mass": 1e-12},
    "weightless-body": {"body_mass": 1e-9, "body_inertia": 0.0},
    "pump-lead-1nm": {"screw_lead": 1e-9, "pipe_reynolds_speed": "pump"},
    "pump-rod-1ng": {"rod_mass": 1e-12, "pipe_reynolds_speed": "pump"},
}


def first_failure(env, steps=60):
    """Step at full torque until a step fails; returns (observation before, the step's result)."""
    obs = env.reset(seed=0, options={"state": {"theta_dot": 0.5, "gamma_dot": -0.5}})
    for _ in range(steps):
        before = env.snapshot()
        result = env.step(env.action(1.0))
        assert np.all(np.isfinite(result[0])) and np.all(np.isfinite(result[1]))
        if any(info["numerical_error"] for info in result[3]):
            return obs, before, result
        obs = result[0]
    pytest.fail(f"no numerical error within {steps} steps")


@pytest.mark.parametrize("case", list(EXTREME), ids=list(EXTREME))
@pytest.mark.parametrize("kind", KINDS)
def test_numerical_error_undoes_the_step_and_truncates(kind, case, front):
    """The documented behaviour (env docstring): the failed step is undone (state, clock and observation as
    before), the episode truncates with info["numerical_error"] True, and nothing is NaN, ever."""
    env = front(kind, params=FluidRollParams(**EXTREME[case]))
    obs, before, (new_obs, rewards, dones, infos) = first_failure(env)
    failed = np.array([info["numerical_error"] for info in infos])
    assert dones[failed].all()
    space = {"single": env.env.observation_space, "vector": getattr(env.env, "single_observation_space", None),
             "sb3": env.env.observation_space}[kind]
    if kind == "sb3":  # the adapter resets at once: the pre-step observation is the terminal one
        for i in np.flatnonzero(failed):
            np.testing.assert_array_equal(infos[i]["terminal_observation"], obs[i])
            assert infos[i]["TimeLimit.truncated"] is True and infos[i]["time"] == before["time"][i]
    else:
        np.testing.assert_array_equal(new_obs[failed], np.atleast_2d(obs)[failed])
        after = env.snapshot()
        np.testing.assert_array_equal(after["states"][failed], before["states"][failed])
        np.testing.assert_array_equal(after["time"][failed], before["time"][failed])
    for row in new_obs:
        assert space.contains(row)
    np.testing.assert_array_equal(rewards[failed], 0.0)  # the control term alone, and its weight is 0
    # The env goes on: later steps (and resets) stay finite.
    for _ in range(3):
        if kind == "single":
            env.reset(seed=1)
        result = env.step(env.action(-1.0))
        assert np.all(np.isfinite(result[0])) and np.all(np.isfinite(result[1]))


def test_one_failing_robot_leaves_the_others_alone():
    """In a batch, only the robot whose integration fails is undone and truncated; the others go on
    exactly as single envs do."""
    extreme = FluidRollParams(screw_lead=1e-9)
    venv = FluidRollVectorEnv(N)
    venv.reset(seed=3)
    venv.core.sim.row_params[1] = extreme  # as domain randomisation would set it
    venv.core.sim.param_matrix[1] = kernel_parameters(extreme)
    singles = [gym.make("FluidRoll-v0") for _ in range(N)]
    for i, env in enumerate(singles):
        env.reset(seed=3 + i)
    obs, rewards, terminated, truncated, infos = venv.step(np.ones((N, 1), np.float32))
    assert infos["numerical_error"].tolist() == [False, True, False]
    assert truncated.tolist() == [False, True, False] and not terminated.any()
    for i in (0, 2):
        single_obs, reward, *_ = singles[i].step(np.ones(1, np.float32))
        np.testing.assert_array_equal(obs[i], single_obs)
        assert rewards[i] == reward
    assert infos["time"].tolist() == [0.02, 0.0, 0.02]
    venv.close()


def test_a_stroke_too_short_to_integrate_fails_instead_of_stopping_short():
    """A stroke of 1e-16 m needs over a million reversals in 20 ms: the step is a numerical error, not a
    silent step that covered only part of dt."""
    env = gym.make("FluidRoll-v0", params=FluidRollParams(stroke_length=1e-16), reset_noise_scale=0.0)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.ones(1, np.float32))
    assert info["numerical_error"] is True and truncated is True
    assert info["time"] == 0.0 and info["theta"] == 0.0 and np.all(np.isfinite(obs))
    env.close()


# -- properties over random legal physics, starts and actions ---------------------------------------

DEFAULTS = FluidRollParams()
# Fields drawn within ±50 % of Table I (the ranges keep 0 < r < R, D_1 < D_2, η ≤ 1 and a sinking core).
VARIED = ("body_mass", "core_mass", "body_inertia", "rod_mass", "fluid_viscosity", "fluid_density", "screw_lead",
          "stroke_length", "piston_diameter", "drag_coefficient")


@st.composite
def physics(draw):
    changes = {}
    for name in draw(st.lists(st.sampled_from(VARIED), max_size=4, unique=True)):
        nominal = getattr(DEFAULTS, name)
        changes[name] = draw(st.floats(0.5 * nominal, 1.5 * nominal))
    changes["screw_efficiency"] = draw(st.floats(0.48, 1.0))
    changes["pipe_radius"] = draw(st.floats(0.125, 0.14))
    changes["pipe_reynolds_speed"] = draw(st.sampled_from(["core", "pump"]))
    changes["head_loss"] = draw(st.sampled_from(["paper", "force"]))
    return DEFAULTS.replace(**changes)


starts = st.fixed_dictionaries({}, optional={
    "theta": st.floats(-10.0, 10.0), "gamma": st.floats(-10.0, 10.0),
    "theta_dot": st.floats(-50.0, 50.0), "gamma_dot": st.floats(-50.0, 50.0),
})
# Finite actions, many outside [-1, 1] (they are clipped).
actions = st.lists(st.floats(-3.0, 3.0, width=32), min_size=1, max_size=25)
PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(params=physics(), start=starts, sequence=actions)
def test_observations_stay_finite_and_in_their_space(params, start, sequence):
    """Any legal physics, any accepted start, any finite actions: every observation is finite and inside
    observation_space, every reward finite, and a step that fails truncates the episode."""
    env = gym.make("FluidRoll-v0", params=params, max_torque=0.6e-3, disable_env_checker=True)
    obs, info = env.reset(seed=0, options={"state": start})
    assert env.observation_space.contains(obs)
    for a in sequence:
        obs, reward, terminated, truncated, info = env.step(np.array([a], np.float32))
        assert env.observation_space.contains(obs) and np.all(np.isfinite(obs))
        assert math.isfinite(reward)
        assert all(math.isfinite(info[k]) for k in STATE_KEYS)
        if info["numerical_error"]:
            assert truncated
        if terminated or truncated:
            break
    env.close()


@PROPERTY
@given(params=physics(), seed=st.integers(0, 2**31 - N), sequence=actions)
def test_vector_env_equals_single_envs(params, seed, sequence):
    """The vector env's sub-env i is bitwise gym.make reset with seed + i, for any legal physics."""
    venv = FluidRollVectorEnv(N, params=params)
    singles = [gym.make("FluidRoll-v0", params=params, disable_env_checker=True) for _ in range(N)]
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    rng = np.random.default_rng(seed)
    for a in sequence:
        per_env = (a * rng.uniform(-1.5, 1.5, N)).astype(np.float32)
        obs, rewards, terminated, truncated, _ = venv.step(per_env.reshape(N, 1))
        for i, env in enumerate(singles):
            single = env.step(per_env[i:i + 1])
            np.testing.assert_array_equal(obs[i], single[0])
            assert (rewards[i], terminated[i], truncated[i]) == single[1:4]
        if (terminated | truncated).any():
            break
    venv.close()


@PROPERTY
@given(params=physics(), start=starts, sequence=actions, cut=st.integers(0, 24))
def test_pickling_mid_episode_continues_identically(params, start, sequence, cut):
    """A pickled copy taken mid-episode (single env with its wrappers, and vector env) continues exactly as
    the original does."""
    env = gym.make("FluidRoll-v0", params=params, disable_env_checker=True)
    venv = FluidRollVectorEnv(2, params=params)
    env.reset(seed=5, options={"state": start})
    venv.reset(seed=5, options={"state": start})
    cut = min(cut, len(sequence))
    for a in sequence[:cut]:
        env.step(np.array([a], np.float32))
        venv.step(np.full((2, 1), a, np.float32))
    env_copy, venv_copy = pickle.loads(pickle.dumps(env)), pickle.loads(pickle.dumps(venv))
    for a in sequence[cut:]:
        got, want = env_copy.step(np.array([a], np.float32)), env.step(np.array([a], np.float32))
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1:4] == want[1:4] and got[4]["theta"] == want[4]["theta"]
        vgot, vwant = venv_copy.step(np.full((2, 1), a, np.float32)), venv.step(np.full((2, 1), a, np.float32))
        for x, y in zip(vgot[:4], vwant[:4]):
            np.testing.assert_array_equal(x, y)
        if want[2] or want[3]:
            break
    for e in (env, env_copy, venv, venv_copy):
        e.close()


# -- files and signals -----------------------------------------------------------------------------------


def test_a_failed_atomic_write_keeps_the_old_file_and_no_temporary(tmp_path):
    """If the writer raises (or is interrupted) midway, the destination keeps its old content and the
    temporary file beside it is removed; a new file gets the permissions plain open() would give."""
    path = tmp_path / "results.json"
    write_json(path, {"old": True})
    old = path.read_bytes()
    for exc in (RuntimeError("disk full"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), atomic_write(path, "w") as f:
            f.write('{"new": ')
            raise exc

        def save(tmp, exc=exc):
            with open(tmp, "wb") as f:
                f.write(b"PK\x03\x04 half a model")
            raise exc

        with pytest.raises(type(exc)):
            atomic_save(save, tmp_path / "model.zip", suffix=".zip")
    assert path.read_bytes() == old
    assert sorted(os.listdir(tmp_path)) == ["results.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~umask


def test_training_turns_sigint_and_sigterm_into_keyboard_interrupt_and_ignores_them_while_saving():
    """The trainer's signal handling: during training both signals raise KeyboardInterrupt (so the run is
    saved), even where SIGINT was ignored; while saving both are ignored; afterwards the old handlers are back."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as in a background job of a script
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            with pytest.raises(KeyboardInterrupt), _stop_signals():
                os.kill(os.getpid(), signum)
                for _ in range(10**5):  # the handler runs between bytecodes
                    pass
            with _stop_signals(signal.SIG_IGN):
                os.kill(os.getpid(), signum)
                for _ in range(10**5):
                    pass
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
